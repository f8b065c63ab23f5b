"""Contraction rate and metric of the closed loop (docs/theory.md §3–4).

Three ways to obtain ``c`` with ``μ_P(D_x f) ≤ c``:

* ``lmi`` (linear closed loops, a certificate): bisection on ``c`` of
  ``A_clᵀ P + P A_cl ⪯ 2 c P, P ≻ 0`` for the fastest rate, then a 1-D search
  over ``c`` of the small SDP that picks the metric minimising the erosion in
  the obstacles' coordinates. The stored ``c`` is recomputed exactly from the
  returned ``P`` and raised by an outward allowance for the floating-point
  evaluation (:func:`lmi_bound`), so ``(c, P)`` satisfies the LMI whatever the
  SDP solver's tolerance and the rounding.
* ``sampled`` (nonlinear closed loops, an estimate): the maximum of the matrix
  measure of the Jacobian over random points of a declared region, refined by
  a bounded local ascent from the best of them and the region's corners.
* ``interval`` (nonlinear closed loops, a certificate over the region): a
  branch and bound with interval arithmetic (:mod:`erosion_cli.tube.certify`).
* ``declared``: a value the user vouches for.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np
from scipy.optimize import minimize_scalar

from .certify import ROUNDING, MetricMeasure, interval_lambda_max, metric_factor, point_details, sampled_supremum
from ..model.models import ClosedLoop
from .region import Region
from .sdp import ConicProgram, bmat, trace
from .radius import ErosionObjective, selector, sigma_in_metric

#: Largest condition number allowed for the metric in the LMIs.
MAX_CONDITION = 1e6


@dataclass(frozen=True)
class Contraction:
    """A contraction rate with its metric and how it was obtained.

    Attributes
    ----------
    rate : float
        ``c`` in 1/s, with ``μ_P(D_x f) ≤ c`` (certified only for ``lmi`` and, over its region, ``interval``).
    method : {'lmi', 'sampled', 'interval', 'declared'}
    metric : ndarray, shape (n, n)
        The metric ``P`` (identity for sampled and undeclared rates).
    certified : bool
        True when ``rate`` is a proven bound (LMI on a linear closed loop, or
        interval branch and bound over the declared region).
    details : dict
        Method-specific facts stored as HDF5 attributes (fastest rate,
        Euclidean measure, number of samples, region, ...), each value in the one
        form the result file gives back (:func:`detail_value`): ``bool``, ``int``,
        ``float``, ``str``, a tuple of ``str``, or a numeric ndarray.

    Raises
    ------
    TypeError
        For a detail that has no such form (None, a dict, a mixed sequence).
    """

    rate: float
    method: str
    metric: np.ndarray
    certified: bool
    details: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "certified", bool(self.certified))
        object.__setattr__(self, "details", {str(k): detail_value(k, v) for k, v in self.details.items()})

    @property
    def kind(self) -> str:
        """What the rate is, in the words stored in the result file (``/contraction.kind``)."""
        if self.method == "interval" and self.details.get("rate_basis") == "along the plan":
            return "certified along the plan (interval branch and bound over the plan's tube)"
        return {"lmi": "certificate (LMI)",
                "interval": "certified over the region (interval branch and bound)",
                "sampled": "estimate: sampled bound over a region, not a certificate"}.get(
                    self.method, "declared by the user, not checked")


def detail_value(key: str, value: object) -> bool | int | float | str | tuple[str, ...] | np.ndarray:
    """A contraction detail in the form an HDF5 attribute reads back as (see :class:`Contraction`).

    Numpy scalars become Python scalars, sequences of strings a tuple of ``str``, other sequences
    an ndarray; an empty sequence a float ndarray of shape (0,).

    Raises
    ------
    TypeError
        For None, a mapping, or a sequence mixing strings and other values (``key`` names the detail).
    """
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    if isinstance(value, (str, bytes)):
        return value.decode() if isinstance(value, bytes) else value
    if isinstance(value, (list, tuple, np.ndarray)):
        items = list(np.asarray(value, dtype=object).reshape(-1)) if isinstance(value, np.ndarray) else list(value)
        if items and all(isinstance(v, (str, bytes)) for v in items):
            return tuple(v.decode() if isinstance(v, bytes) else v for v in items)
        array = np.asarray(value) if items else np.zeros(0)
        if array.dtype.kind in "biuf":
            return array
    raise TypeError(f"contraction detail {key!r}: {value!r} cannot be stored as an HDF5 attribute "
                    "(expected a bool, number, string, or a sequence of numbers or of strings)")


def spectral_abscissa(A: np.ndarray) -> float:
    """``max Re λ(A)``, the infimum of feasible LMI rates for one matrix."""
    return float(np.linalg.eigvals(A).real.max())


def euclidean_measure(J: np.ndarray) -> np.ndarray:
    """2-norm matrix measure ``λmax((J + Jᵀ)/2)`` of one (n, n) or a batch (k, n, n)."""
    S = 0.5 * (J + np.swapaxes(J, -1, -2))
    return np.linalg.eigvalsh(S)[..., -1]


def metric_measure(A: np.ndarray, P: np.ndarray) -> float:
    """``μ_P(A) = λmax(Θ A Θ⁻¹ + (Θ A Θ⁻¹)ᵀ)/2`` with ``P = ΘᵀΘ``: the least ``c`` of the LMI for this P."""
    L = np.linalg.cholesky(P)  # P = L Lᵀ, Θ = Lᵀ
    M = L.T @ A @ np.linalg.inv(L.T)
    return float(euclidean_measure(M))


@dataclass(frozen=True)
class LmiBound:
    """A certified rate of a linear loop in a given metric: ``μ_P(A) ≤ rate``.

    Attributes
    ----------
    rate : float
        ``raw + allowance`` (1/s), the rate that is stored and used.
    raw : float
        ``μ_P(A)`` evaluated in floating point (1/s), not a bound.
    allowance : float
        ``max(ROUNDING, 10 × estimate)`` (1/s), the estimate bounding the floating-point error of ``raw``.
    """

    rate: float
    raw: float
    allowance: float

    def details(self) -> dict:
        """The figures stored with the contraction: ``measure_raw`` and ``rounding_allowance``."""
        return {"measure_raw": self.raw, "rounding_allowance": self.allowance}


def lmi_bound(A: np.ndarray, P: np.ndarray) -> LmiBound:
    """The certified rate ``μ_P(A) + allowance`` of ``A`` (n, n) in the metric ``P`` (n, n): the one LMI rate.

    ``μ_P(A) = λmax(sym(Θ A Θ⁻¹))`` is evaluated as ``λmax(sym(Θ A W))`` with
    :func:`erosion_cli.tube.certify.metric_factor`'s ``Θ`` and ``W ≈ Θ⁻¹``. Its error
    is estimated as in the interval path (docs/theory.md §4.1): the factor's and
    the stored metric's, ``relative · ‖A‖_F`` (:func:`~erosion_cli.tube.certify.metric_factor`),
    plus the rounding of the two products and the symmetrisation, entrywise
    ``E = γ_{2n} |Θ||A||W| + ε|S|`` (``γ_k = kε/(1 − kε)``), enclosed together with the
    eigenvalue solver's backward error by :func:`~erosion_cli.tube.certify.interval_lambda_max`
    over the matrix box ``S ± E``. The allowance is ``max(ROUNDING, 10 × estimate)``,
    as in :meth:`~erosion_cli.tube.certify.MetricMeasure.rounding_allowance`.
    """
    A = np.asarray(A, float)
    n = A.shape[0]
    theta, inverse, relative = metric_factor(np.asarray(P, float))
    M = theta @ A @ inverse
    S = 0.5 * (M + M.T)
    raw = float(np.linalg.eigvalsh(S)[-1])
    eps = float(np.finfo(float).eps)
    gamma = 2 * n * eps / (1 - 2 * n * eps)
    E_M = gamma * (np.abs(theta) @ np.abs(A) @ np.abs(inverse))
    E = 0.5 * (E_M + E_M.T) + eps * np.abs(S)
    i, j = np.triu_indices(n)
    top = float(interval_lambda_max((S - E)[None, i, j], (S + E)[None, i, j], n)[0])
    estimate = max(top - raw, 0.0) + relative * float(np.linalg.norm(A))
    allowance = max(ROUNDING, 10 * estimate)
    return LmiBound(raw + allowance, raw, allowance)


def _lmi_metric(A: np.ndarray, c: float) -> np.ndarray | None:
    """A metric P with ``I ⪯ P ⪯ MAX_CONDITION·I`` and ``AᵀP + PA ⪯ 2cP``, or None.

    Inaccurate solutions are accepted because the caller recomputes c from P (:func:`lmi_bound`).
    """
    n = A.shape[0]
    prog = ConicProgram()
    P = prog.symmetric(n)
    prog.psd(P - np.eye(n))
    prog.psd(MAX_CONDITION * np.eye(n) - P)
    prog.psd(2 * c * P - A.T @ P - P @ A)
    sol = prog.minimize(trace(P))
    return _symmetrise(sol.value(P)) if sol.ok else None


def _symmetrise(P: np.ndarray) -> np.ndarray:
    P = 0.5 * (P + P.T)
    w, V = np.linalg.eigh(P)
    return (V * np.maximum(w, w.max() / MAX_CONDITION)) @ V.T


def fastest_rate(A: np.ndarray, tol: float = 1e-6) -> tuple[float, np.ndarray]:
    """Bisection on c of the LMI for the fastest certified rate.

    Returns
    -------
    (c, P)
        ``c = μ_P(A)`` recomputed from the metric found at the last feasible
        bisection point, so the pair satisfies the LMI exactly.
    """
    n = A.shape[0]
    lo = spectral_abscissa(A)
    hi = float(euclidean_measure(A))
    best = (hi, np.eye(n))
    scale = max(1.0, abs(lo), abs(hi))
    while hi - lo > tol * scale:
        mid = 0.5 * (lo + hi)
        P = _lmi_metric(A, mid)
        if P is None:
            lo = mid
            continue
        c = metric_measure(A, P)
        if c < best[0]:
            best = (c, P)
        hi = mid
    return best


def _erosion_metric(A: np.ndarray, c: float, selectors: list[np.ndarray]) -> np.ndarray | None:
    """Metric minimising ``max_i λmax(C_i P⁻¹ C_iᵀ)`` with ``P ⪯ I`` and the LMI at rate c."""
    n = A.shape[0]
    prog = ConicProgram()
    P = prog.symmetric(n)
    t = prog.variable()
    prog.psd(np.eye(n) - P)
    prog.psd(P - np.eye(n) / MAX_CONDITION)
    prog.psd(2 * c * P - A.T @ P - P @ A)
    for C in selectors:
        prog.psd(bmat([[P, C.T], [C, t * np.eye(C.shape[0])]]))
    sol = prog.minimize(t)
    return _symmetrise(sol.value(P)) if sol.ok else None


def decoupled_blocks(A: np.ndarray, noise: np.ndarray) -> list[tuple[int, ...]]:
    """Groups of states that the closed loop and the noise do not couple.

    The connected components of the graph with an edge ``i — j`` wherever
    ``A[i, j]``, ``A[j, i]`` or ``(g gᵀ)[i, j]`` is non-zero. A block-diagonal
    metric over these blocks loses nothing for the rate: the LMI decouples.

    Returns
    -------
    list of tuple of int
        State indices of each block, in increasing order of their first index.
    """
    n = A.shape[0]
    coupled = (np.abs(A) + np.abs(A.T) + np.abs(noise @ noise.T)) > 0
    seen = np.zeros(n, bool)
    blocks = []
    for root in range(n):
        if seen[root]:
            continue
        stack, members = [root], []
        seen[root] = True
        while stack:
            i = stack.pop()
            members.append(i)
            for j in np.flatnonzero(coupled[i] & ~seen):
                seen[j] = True
                stack.append(int(j))
        blocks.append(tuple(sorted(members)))
    return blocks


@dataclass(frozen=True)
class BlockStructure:
    """A closed loop split into decoupled blocks, identical blocks solved once.

    Attributes
    ----------
    blocks : list of tuple of int
        State indices of each block.
    representative : list of int
        For each block, the index of the first identical block (same dynamics,
        noise and selected coordinates), whose metric it reuses.
    selected : list of tuple of int
        For each block, its positions (within the block) that an obstacle's
        coordinates select.
    """

    blocks: list[tuple[int, ...]]
    representative: list[int]
    selected: list[tuple[int, ...]]

    @classmethod
    def of(cls, A: np.ndarray, noise: np.ndarray, selectors: list[np.ndarray]) -> "BlockStructure":
        """Decompose ``A`` (n, n) with noise ``g`` (n, m) and obstacle selectors (d, n)."""
        blocks = decoupled_blocks(A, noise)
        used = np.zeros(A.shape[0], bool)
        for C in selectors:
            used |= np.any(C != 0, axis=0)
        gg = noise @ noise.T
        selected = [tuple(k for k, i in enumerate(b) if used[i]) for b in blocks]
        representative: list[int] = []
        for k, b in enumerate(blocks):
            ix = np.ix_(b, b)
            match = next((r for r in sorted(set(representative))
                          if len(blocks[r]) == len(b) and selected[r] == selected[k]
                          and np.array_equal(A[np.ix_(blocks[r], blocks[r])], A[ix])
                          and np.array_equal(gg[np.ix_(blocks[r], blocks[r])], gg[ix])), k)
            representative.append(match)
        return cls(blocks, representative, selected)

    @property
    def distinct(self) -> list[int]:
        """Indices of the blocks that are solved."""
        return sorted(set(self.representative))

    def describe(self) -> str:
        """In words, for the output and the result file."""
        if len(self.blocks) == 1:
            return "one coupled block"
        sizes = sorted({len(b) for b in self.blocks})
        return (f"block-diagonal: {len(self.blocks)} decoupled blocks of size {'/'.join(map(str, sizes))}, "
                f"{len(self.distinct)} distinct LMI(s)")

    def assemble(self, metrics: dict[int, np.ndarray], n: int) -> np.ndarray:
        """Block-diagonal metric (n, n) from one metric per distinct block."""
        P = np.zeros((n, n))
        for b, r in zip(self.blocks, self.representative):
            P[np.ix_(b, b)] = metrics[r]
        return P


def _equalise_noise(P: np.ndarray, noise: np.ndarray, sigma: float) -> np.ndarray:
    """Scale a block's metric so that its noise bound is ``sigma`` (the best common choice)."""
    s = sigma_in_metric(noise, P)
    return P * (sigma / s) ** 2 if s > 0 else P / np.linalg.eigvalsh(P).max()


def _block_metrics(
    A: np.ndarray,
    noise: np.ndarray,
    structure: BlockStructure,
    make: Callable[[int, np.ndarray, tuple[int, ...]], np.ndarray | None],
) -> dict[int, np.ndarray] | None:
    """One metric per distinct block r from ``make(r, A_b, selected_b)``, noise-equalised; None if any fails."""
    sigma = float(np.sqrt(np.linalg.eigvalsh(noise @ noise.T).max()))
    out = {}
    for r in structure.distinct:
        b = structure.blocks[r]
        P_b = make(r, A[np.ix_(b, b)], structure.selected[r])
        if P_b is None:
            return None
        out[r] = _equalise_noise(P_b, noise[list(b), :], sigma)
    return out


def _search_erosion_metric(
    A: np.ndarray, structure: BlockStructure, c_fast: float, P_fast: np.ndarray, problem: ErosionObjective
) -> tuple[float, float, np.ndarray]:
    """1-D search over c of the erosion-optimal block-diagonal metric; returns (erosion, c, P).

    Candidates are the fastest rate with its metric, the Euclidean measure with
    ``P = I``, a grid between them refined by a bounded scalar search around its
    best point. For each c, every distinct block solves its own small SDP.
    Every candidate's c is recomputed from its metric (:func:`lmi_bound`).
    """
    n = A.shape[0]
    mu2 = float(euclidean_measure(A))
    c_identity = lmi_bound(A, np.eye(n)).rate
    cache: dict[float, tuple[float, float, np.ndarray]] = {
        c_fast: (problem.max_erosion(c_fast, P_fast), c_fast, P_fast),
        mu2: (problem.max_erosion(c_identity, np.eye(n)), c_identity, np.eye(n)),
    }
    span = mu2 - c_fast
    if span > 1e-9:

        def block_metric(A_b: np.ndarray, selected: tuple[int, ...], c: float) -> np.ndarray | None:
            if not selected:
                return _lmi_metric(A_b, c)
            return _erosion_metric(A_b, c, [selector(selected, A_b.shape[0])])

        def score(c: float) -> float:
            if c not in cache:
                metrics = _block_metrics(A, problem.noise, structure, lambda _, A_b, sel: block_metric(A_b, sel, c))
                if metrics is None:
                    cache[c] = (np.inf, c, np.eye(n))
                else:
                    P = structure.assemble(metrics, n)
                    c_bound = lmi_bound(A, P).rate
                    cache[c] = (problem.max_erosion(c_bound, P), c_bound, P)
            return cache[c][0]

        grid = c_fast + span * (np.linspace(0.0, 1.0, 17)[1:-1] ** 2)
        values = [score(float(c)) for c in grid]
        k = int(np.argmin(values))
        lo = grid[k - 1] if k > 0 else c_fast + 1e-6 * span
        hi = grid[k + 1] if k + 1 < len(grid) else mu2
        minimize_scalar(score, bounds=(float(lo), float(hi)), method="bounded", options={"xatol": 1e-4 * span})
    return min(cache.values(), key=lambda item: item[0])


def fastest_block_metric(A: np.ndarray, problem: ErosionObjective) -> tuple[BlockStructure, float, np.ndarray]:
    """The block structure of ``A`` (n, n) and the fastest certified rate with its block-diagonal metric.

    Returns
    -------
    (structure, c, P)
        ``c = lmi_bound(A, P).rate`` recomputed from the assembled metric ``P`` (n, n).
    """
    structure = BlockStructure.of(A, problem.noise, problem.selectors)
    metrics = _block_metrics(A, problem.noise, structure, lambda _, A_b, sel: fastest_rate(A_b)[1])
    P_fast = structure.assemble(metrics, A.shape[0])
    return structure, lmi_bound(A, P_fast).rate, P_fast


def lmi_details(A: np.ndarray, structure: BlockStructure, c_fast: float, objective: str) -> dict:
    """Facts about a linear closed loop ``A`` (n, n) stored with its LMI contraction."""
    return {
        "fastest_rate": c_fast,
        "spectral_abscissa": spectral_abscissa(A),
        "euclidean_measure": float(euclidean_measure(A)),
        "objective": objective,
        "structure": structure.describe(),
    }


def lmi_contraction(A: np.ndarray, objective: str, problem: ErosionObjective) -> Contraction:
    """Certified rate and metric of a linear closed loop.

    The closed loop is split into decoupled blocks (identical blocks solved
    once). With ``objective == 'rate'`` the fastest rate's metric is
    returned; with ``'erosion'`` the (c, P) pair that minimises the largest
    erosion depth over the horizon, searched over ``c`` between the fastest
    rate and the Euclidean measure. Every rate is :func:`lmi_bound`'s; the
    details hold its ``measure_raw`` and ``rounding_allowance``.
    """
    structure, c_fast, P_fast = fastest_block_metric(A, problem)
    details = lmi_details(A, structure, c_fast, objective)
    if objective == "rate":
        value, c, P = problem.max_erosion(c_fast, P_fast), c_fast, P_fast
    else:
        value, c, P = _search_erosion_metric(A, structure, c_fast, P_fast, problem)
        if problem.scores_gaussian:
            # The search scored by the radius tube.bound uses, and Theorem 1's own optimum scored the same
            # way: whichever certifies the smaller erosion (docs/theory.md §13.4).
            _, c1, P1 = _search_erosion_metric(A, structure, c_fast, P_fast, replace(problem, bound="theorem1"))
            value, c, P = min((value, c, P), (problem.max_erosion(c1, P1), c1, P1), key=lambda item: item[0])
    details.update(max_erosion=value, metric_scored_by=problem.bound if problem.scores_gaussian else "theorem1",
                   **lmi_bound(A, P).details())
    return Contraction(rate=c, method="lmi", metric=P, certified=True, details=details)


def sampled_contraction(loop: ClosedLoop, region: Region, samples: int, seed: int) -> Contraction:
    """Largest Euclidean matrix measure of the closed-loop Jacobian at points of the region.

    The maximum over ``samples`` random points (``sampled_raw``, generator seeded
    by ``seed``), then over the region's corners and a bounded local ascent from
    the best points (``sampled_refined``, the rate). This is an estimate, not a
    certificate: the true supremum over the region may be larger.
    """
    found = sampled_supremum(MetricMeasure(loop, np.eye(loop.n)), region, samples, seed)
    details = {"samples": samples, "seed": seed, "sampled_raw": found.raw,
               "sampled_refined": found.refined, **region.details(), **point_details(region, found.point)}
    return Contraction(rate=found.refined, method="sampled", metric=np.eye(loop.n), certified=False, details=details)
