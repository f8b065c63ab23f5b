"""One comparison of everything a result holds, for round-trip tests: :func:`differences`.

Dataclasses are compared field by field, dicts key by key, sequences item by
item, ndarrays by dtype kind, shape and values, scalars by type and value
(NaN equals NaN); every difference is reported with the path to it. The closed
loop's ``drift`` and ``law`` are functions: they are compared by their values
at seeded random points (see :func:`_same_loop`).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from erosion_cli.model.models import ClosedLoop


def _numbers_equal(a: float, b: float) -> bool:
    return a == b or (a != a and b != b)


def _scalar_kind(value) -> type:
    """bool, int, float, str, Path or the type itself: numpy scalars count as the Python scalar they hold."""
    if isinstance(value, (bool, np.bool_)):
        return bool
    if isinstance(value, (int, np.integer)):
        return int
    if isinstance(value, (float, np.floating)):
        return float
    return type(value)


def _same_loop(a: ClosedLoop, b: ClosedLoop, where: str, out: list[str]) -> None:
    """Every field of two closed loops; the drift and the law by their values at 7 seeded random points."""
    for f in dataclasses.fields(ClosedLoop):
        if f.name not in ("drift", "law"):
            _compare(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}", out)
    rng = np.random.default_rng(0)
    x, u, r = rng.normal(size=(a.n, 7)), rng.normal(size=(a.p, 7)), rng.normal(size=(a.n, 7))
    for name, fa, fb in (("drift", a.f_numpy, b.f_numpy), ("law", a.applied, b.applied)):
        va, vb = np.asarray(fa(x, u, r), float), np.asarray(fb(x, u, r), float)
        if va.shape != vb.shape or not np.allclose(va, vb, rtol=1e-14, atol=0.0, equal_nan=True):
            out.append(f"{where}.{name}: different values at the same points")


def _compare(a, b, where: str, out: list[str]) -> None:
    if isinstance(a, ClosedLoop) and isinstance(b, ClosedLoop):
        _same_loop(a, b, where, out)
    elif dataclasses.is_dataclass(a) and not isinstance(a, type):
        if type(a) is not type(b):
            out.append(f"{where}: {type(a).__name__} against {type(b).__name__}")
            return
        for f in dataclasses.fields(a):
            _compare(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}", out)
    elif isinstance(a, dict):
        if not isinstance(b, dict):
            out.append(f"{where}: dict against {type(b).__name__}")
            return
        if list(a) != list(b) and set(a) != set(b):
            out.append(f"{where}: keys {sorted(set(a) - set(b))} only in the first, {sorted(set(b) - set(a))} "
                       "only in the second")
        for key in a:
            if key in b:
                _compare(a[key], b[key], f"{where}[{key!r}]", out)
    elif isinstance(a, np.ndarray):
        if not isinstance(b, np.ndarray):
            out.append(f"{where}: ndarray against {type(b).__name__}")
        elif a.dtype.kind != b.dtype.kind or a.shape != b.shape:
            out.append(f"{where}: {a.dtype}{a.shape} against {b.dtype}{b.shape}")
        elif not np.array_equal(a, b, equal_nan=a.dtype.kind in "fc"):
            out.append(f"{where}: values differ (largest difference {np.max(np.abs(a - b)):.3g})"
                       if a.dtype.kind in "biuf" else f"{where}: values differ")
    elif isinstance(a, (list, tuple)):
        if type(a) is not type(b) or len(a) != len(b):
            out.append(f"{where}: {type(a).__name__} of {len(a)} against {type(b).__name__} of "
                       f"{len(b) if isinstance(b, (list, tuple)) else '-'}")
            return
        for i, (x, y) in enumerate(zip(a, b)):
            _compare(x, y, f"{where}[{i}]", out)
    elif isinstance(a, (bool, int, float, str, Path, np.generic)) or a is None:
        if _scalar_kind(a) is not _scalar_kind(b):
            out.append(f"{where}: {type(a).__name__} {a!r} against {type(b).__name__} {b!r}")
        elif isinstance(a, (float, np.floating)):
            if not _numbers_equal(float(a), float(b)):
                out.append(f"{where}: {a!r} against {b!r}")
        elif a != b:
            out.append(f"{where}: {a!r} against {b!r}")
    else:
        raise TypeError(f"{where}: no comparison for {type(a).__name__}")


def differences(a, b, where: str = "result") -> list[str]:
    """Everything that differs between two objects made of dataclasses, containers, arrays and scalars.

    Returns
    -------
    list of str
        One line per difference, ``path: what differs``; empty when they are the same.
    """
    out: list[str] = []
    _compare(a, b, where, out)
    return out
