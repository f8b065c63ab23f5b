"""The Python API: what the command line does, as functions on objects (see ``erosion_cli.__all__``).

Each command is one call here::

    erosion solve s.yaml -o r.h5       result = solve(load_scenario("s.yaml")); result.save("r.h5")
    erosion validate r.h5              validate(result); result.save("r.h5", overwrite=True)
    erosion plot r.h5 -o figures/      plot(result, "figures")

Errors are :class:`~erosion_cli.errors.InputError` (bad input, naming the
source and the field) and :class:`~erosion_cli.errors.OutputExists`, as on the
command line.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import yaml

from .errors import InputError
from .results import Result
from .scenario import Scenario, parse_scenario
from .scenario import load_scenario as _load_file
from .validation_data import Validation


def load_scenario(source: str | Path | Mapping) -> Scenario:
    """A validated scenario from a file, a YAML text or a dict.

    Parameters
    ----------
    source : str, Path or mapping
        A :class:`~pathlib.Path` is a file. A ``str`` is a file name when it is
        one line ending in ``.yaml`` or ``.yml`` or naming an existing file, and
        YAML text otherwise. A mapping holds the scenario's sections as the
        file would (``{"name": ..., "model": {...}, ...}``).

    Returns
    -------
    Scenario
        Validated against the schema and the model's dimensions; ``.text`` holds its YAML.

    Raises
    ------
    InputError
        For a missing file, invalid YAML or any schema error (with the field and, for text, the line).
    """
    if isinstance(source, Mapping):
        return parse_scenario(yaml.safe_dump(dict(source), sort_keys=False), "<dict>")
    if isinstance(source, Path):
        return _load_file(source)
    if isinstance(source, str):
        one_line = "\n" not in source.strip()
        if one_line and (source.strip().endswith((".yaml", ".yml")) or Path(source).is_file()):
            return _load_file(source)
        return parse_scenario(source, "<text>")
    raise TypeError(f"load_scenario takes a path, YAML text or a dict, not {type(source).__name__}")


def _merged(base: dict, changes: Mapping) -> dict:
    """``base`` with ``changes`` merged in: mappings recursively, anything else replaced."""
    out = dict(base)
    for key, value in changes.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), dict):
            out[key] = _merged(out[key], value)
        else:
            out[key] = value
    return out


def with_overrides(scenario: Scenario, **overrides) -> Scenario:
    """The scenario with some sections changed, validated again.

    Each keyword names a top-level section; a dict is merged into that section
    (recursively), any other value replaces it: ``with_overrides(s,
    horizon={"intervals": 100}, tube={"delta": 1e-4})``.

    Raises
    ------
    InputError
        When the changed scenario is not valid (an unknown section included).
    """
    data = yaml.safe_load(scenario.text) if scenario.text.strip() else scenario.model_dump(mode="json", exclude_none=True)
    changed = _merged(data, overrides)
    return parse_scenario(yaml.safe_dump(changed, sort_keys=False), f"{scenario.source} with overrides "
                                                                     f"{', '.join(sorted(overrides))}")


def solve(scenario: Scenario | str | Path | Mapping, *, warm_start: Result | str | Path | None = None,
          progress: Callable[[str], None] | None = None, **overrides) -> Result:
    """Contraction rate, tube, eroded OCP and its solution: ``erosion solve`` without the file.

    Parameters
    ----------
    scenario : Scenario, or anything :func:`load_scenario` takes
    warm_start : Result, str or Path, optional
        Start the solver from this plan (same states and inputs; another grid is interpolated).
    progress : callable, optional
        Called with a short line as each stage starts.
    **overrides
        Sections to change first, as in :func:`with_overrides`.

    Returns
    -------
    Result
        ``.status`` is ``'solved'`` only for a converged plan clear of every inflated set between
        nodes; otherwise the plan carries no guarantee and ``.diagnosis`` says why.
        ``.plan`` (``t``, ``x``, ``u``, ``x_ref``), ``.tube`` (``r_P(t)``), ``.contraction``,
        ``.objective``; ``.save(path)`` writes the HDF5 file.

    Raises
    ------
    InputError
        For a scenario that cannot be solved as stated (e.g. a start inside an inflated obstacle).
    """
    from .solving import run_solve, warm_start_guess

    s = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    if overrides:
        s = with_overrides(s, **overrides)
    warm = warm_start_guess(s, warm_start) if warm_start is not None else None
    return run_solve(s, warm, notify=progress)


def validate(result: Result, paths: int | None = None, seed: int = 0, workers: int | None = None, *,
             substeps: int = 10, force: bool = False, progress: bool = False) -> Validation:
    """Monte-Carlo simulation of the stochastic closed loop with the plan; attached to the result.

    Parameters
    ----------
    result : Result
        From :func:`solve` or :func:`load_result`.
    paths : int, optional
        Simulated paths; by default enough to certify δ when none fails (about 3/δ).
    seed : int
        Seed of the random streams: the same seed gives the same counts.
    workers : int, optional
        Processes (default: all cores); 1 simulates in this process. They are
        spawned and each first re-runs the main script: call this under
        ``if __name__ == "__main__":`` in a script (an unguarded call is refused
        at once, naming its line). A script read from stdin is simulated in this
        process, with a notice. The results do not depend on ``workers``.
    substeps : int
        Fine simulation steps per control interval.
    force : bool
        Validate a plan whose status is not ``'solved'``.
    progress : bool
        A progress bar on stderr when it is a terminal.

    Returns
    -------
    Validation
        ``.paths``, ``.collisions`` and ``.tube_exits`` (``count``, ``rate``, ``cp_low``, ``cp_upper``,
        ``verdict``), ``.verdict`` (of the collisions), ``.cost``. Monte-Carlo estimates with 95 %
        confidence bounds, not proofs. Also set as ``result.validation``, so that ``result.save``
        writes it as ``/validation``.

    Raises
    ------
    InputError
        For a plan that is not ``'solved'`` (without ``force``), a bad option, or a call outside the
        ``__main__`` guard of a script that worker processes would re-run.
    WorkerStartError
        When worker processes die or do not start (the message says why).
    """
    from .validation import ValidationOptions, run_validation

    options = ValidationOptions(paths=paths, seed=seed, workers=workers, substeps=substeps, force=force)
    result.validation = run_validation(result, options, progress)
    return result.validation


def plot(result: Result, out_dir: str | Path | None = None, *, style: str = "default", dpi: int = 150,
         overwrite: bool = False) -> dict:
    """The figures of a result, as matplotlib Figures; also written as PNG files to ``out_dir`` if given.

    Parameters
    ----------
    result : Result
        Validated or not: ``snapshots``, ``tube`` and ``cost`` need ``result.validation``.
    out_dir : str or Path, optional
        Folder for ``<name>.png`` (created if missing).
    style : {'default', 'full', 'paper'}
        ``full``: a 3-D scene with all three projections (the default draws the one of the largest spread).
    dpi : int
        Resolution of the written files.
    overwrite : bool
        Replace existing figure files.

    Returns
    -------
    dict
        ``{name: matplotlib.figure.Figure}`` for the figures the result can have, among
        ``scene``, ``snapshots``, ``tube``, ``cost`` and ``inputs``; close them when done.

    Raises
    ------
    OutputExists
        If a figure file exists and ``overwrite`` is False: checked before drawing, and again
        with the writes under the folder's write lock (another process may have written them meanwhile).
    """
    from .plots import (check_dpi, draw_figure, figure_choice, figure_folder_lock, parse_style, refuse_existing,
                        save_figure)

    chosen, dpi = parse_style(style), check_dpi(dpi)
    scene, names, _ = figure_choice(result)
    if out_dir is not None:
        out = Path(out_dir)
        if out.exists() and not out.is_dir():
            raise InputError(str(out), "exists and is not a folder")
        refuse_existing([out / f"{n}.png" for n in names], overwrite)
    figures = {name: draw_figure(scene, name, style=chosen) for name in names}
    if out_dir is not None:
        with figure_folder_lock(out):
            refuse_existing([out / f"{n}.png" for n in names], overwrite)  # another writer may have been faster
            for name, fig in figures.items():
                save_figure(fig, out / f"{name}.png", True, dpi, chosen, close=False)
    return figures
