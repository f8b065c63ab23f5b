"""Contraction rate and metric of the closed loop (THEORY.md §3–4).

Three ways to obtain ``c`` with ``μ_P(D_x f) ≤ c``:

* ``lmi`` (linear closed loops, a certificate): bisection on ``c`` of
  ``A_clᵀ P + P A_cl ⪯ 2 c P, P ≻ 0`` for the fastest rate, then a 1-D search
  over ``c`` of the small SDP that picks the metric minimising the erosion in
  the obstacles' coordinates. The stored ``c`` is recomputed exactly from the
  returned ``P`` (``μ_P(A_cl)``), so ``(c, P)`` satisfies the LMI whatever the
  SDP solver's tolerance.
* ``sampled`` (nonlinear closed loops, an estimate): the maximum of the matrix
  measure of the Jacobian over random points of a declared region.
* ``declared``: a value the user vouches for.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import warnings

import cvxpy as cp
import numpy as np
from scipy.optimize import minimize_scalar

from .models import ClosedLoop
from .scenario import DeclaredRate, LmiRate, SampledRate
from .tube import erosion_scale, sigma_in_metric, tube_radius

#: Largest condition number allowed for the metric in the LMIs.
MAX_CONDITION = 1e6


@dataclass(frozen=True)
class Contraction:
    """A contraction rate with its metric and how it was obtained.

    Attributes
    ----------
    rate : float
        ``c`` in 1/s, with ``μ_P(D_x f) ≤ c`` (certified only for ``lmi``).
    method : {'lmi', 'sampled', 'declared'}
    metric : ndarray, shape (n, n)
        The metric ``P`` (identity for sampled and undeclared rates).
    certified : bool
        True when ``rate`` is a proven bound (LMI on a linear closed loop).
    details : dict
        Method-specific facts stored as HDF5 attributes (fastest rate,
        Euclidean measure, number of samples, region, ...).
    """

    rate: float
    method: str
    metric: np.ndarray
    certified: bool
    details: dict = field(default_factory=dict)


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


def _lmi_metric(A: np.ndarray, c: float) -> np.ndarray | None:
    """A metric P with ``I ⪯ P ⪯ MAX_CONDITION·I`` and ``AᵀP + PA ⪯ 2cP``, or None."""
    n = A.shape[0]
    P = cp.Variable((n, n), symmetric=True)
    constraints = [P >> np.eye(n), P << MAX_CONDITION * np.eye(n), A.T @ P + P @ A - 2 * c * P << 0]
    problem = cp.Problem(cp.Minimize(cp.trace(P)), constraints)
    if not _solve_quietly(problem):
        return None
    if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or P.value is None:
        return None
    return _symmetrise(P.value)


def _solve_quietly(problem: cp.Problem) -> bool:
    """Solve with Clarabel; inaccurate solutions are accepted because c is recomputed from P."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        try:
            problem.solve(solver=cp.CLARABEL)
        except cp.error.SolverError:
            return False
    return True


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
    P = cp.Variable((n, n), symmetric=True)
    t = cp.Variable()
    constraints = [P << np.eye(n), P >> np.eye(n) / MAX_CONDITION, A.T @ P + P @ A - 2 * c * P << 0]
    for C in selectors:
        d = C.shape[0]
        constraints.append(cp.bmat([[P, C.T], [C, t * np.eye(d)]]) >> 0)
    problem = cp.Problem(cp.Minimize(t), constraints)
    if not _solve_quietly(problem):
        return None
    if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or P.value is None:
        return None
    return _symmetrise(P.value)


@dataclass(frozen=True)
class TubeProblem:
    """What the erosion depends on besides (c, P): used to score candidate metrics."""

    noise: np.ndarray
    n: int
    T: float
    delta: float
    epsilon: float
    window: float
    selectors: list[np.ndarray]

    def max_erosion(self, c: float, P: np.ndarray) -> float:
        """Largest erosion over the horizon and over the obstacle coordinate sets."""
        sigma = sigma_in_metric(self.noise, P)
        r_T = float(tube_radius(self.T, c, sigma, self.n, self.T, self.delta, self.epsilon, self.window))
        return r_T * max(erosion_scale(P, C) for C in self.selectors)


def _search_erosion_metric(
    A: np.ndarray, c_fast: float, P_fast: np.ndarray, problem: TubeProblem
) -> tuple[float, float, np.ndarray]:
    """1-D search over c of the erosion-optimal metric; returns (erosion, c, P).

    Candidates are the fastest rate with its metric, the Euclidean measure with
    ``P = I``, a grid between them refined by a bounded scalar search around its
    best point. Every candidate's c is recomputed exactly from its metric.
    """
    n = A.shape[0]
    mu2 = float(euclidean_measure(A))
    cache: dict[float, tuple[float, float, np.ndarray]] = {
        c_fast: (problem.max_erosion(c_fast, P_fast), c_fast, P_fast),
        mu2: (problem.max_erosion(mu2, np.eye(n)), mu2, np.eye(n)),
    }
    span = mu2 - c_fast
    if span > 1e-9:

        def score(c: float) -> float:
            if c not in cache:
                P = _erosion_metric(A, c, problem.selectors)
                if P is None:
                    cache[c] = (np.inf, c, np.eye(n))
                else:
                    c_exact = metric_measure(A, P)
                    cache[c] = (problem.max_erosion(c_exact, P), c_exact, P)
            return cache[c][0]

        grid = c_fast + span * (np.linspace(0.0, 1.0, 17)[1:-1] ** 2)
        values = [score(float(c)) for c in grid]
        k = int(np.argmin(values))
        lo = grid[k - 1] if k > 0 else c_fast + 1e-6 * span
        hi = grid[k + 1] if k + 1 < len(grid) else mu2
        minimize_scalar(score, bounds=(float(lo), float(hi)), method="bounded", options={"xatol": 1e-4 * span})
    return min(cache.values(), key=lambda item: item[0])


def lmi_contraction(A: np.ndarray, spec: LmiRate, problem: TubeProblem) -> Contraction:
    """Certified rate and metric of a linear closed loop.

    With ``spec.objective == 'rate'`` the fastest rate's metric is returned;
    with ``'erosion'`` the (c, P) pair that minimises the largest erosion depth
    over the horizon, searched over ``c`` between the fastest rate and the
    Euclidean measure.
    """
    c_fast, P_fast = fastest_rate(A)
    mu2 = float(euclidean_measure(A))
    details = {
        "fastest_rate": c_fast,
        "spectral_abscissa": spectral_abscissa(A),
        "euclidean_measure": mu2,
        "objective": spec.objective,
    }
    if spec.objective == "rate":
        value, c, P = problem.max_erosion(c_fast, P_fast), c_fast, P_fast
    else:
        value, c, P = _search_erosion_metric(A, c_fast, P_fast, problem)
    details["max_erosion"] = value
    return Contraction(rate=c, method="lmi", metric=P, certified=True, details=details)


def sampled_contraction(loop: ClosedLoop, spec: SampledRate) -> Contraction:
    """Largest Euclidean matrix measure of the closed-loop Jacobian over random region points.

    This is an estimate, not a certificate: the true supremum over the region
    may be larger than the sampled maximum.
    """
    rng = np.random.default_rng(spec.seed)
    region = spec.region
    k = spec.samples

    def uniform(box, size: int) -> np.ndarray:
        lo, hi = np.asarray(box.lower, float), np.asarray(box.upper, float)
        return lo[:, None] + (hi - lo)[:, None] * rng.random((size, k))

    x = uniform(region.state, loop.n)
    u = uniform(region.input, loop.p)
    r = x + uniform(region.reference_error, loop.n) if region.reference_error is not None else x.copy()
    jac = loop.jacobian_function().map(k, "thread", 2)
    J = np.asarray(jac(x, u, r)).reshape(loop.n, k, loop.n).transpose(1, 0, 2)
    mu = euclidean_measure(J)
    worst = int(np.argmax(mu))
    details = {
        "samples": k,
        "seed": spec.seed,
        "region_state_lower": list(region.state.lower),
        "region_state_upper": list(region.state.upper),
        "region_input_lower": list(region.input.lower),
        "region_input_upper": list(region.input.upper),
        "worst_state": x[:, worst].tolist(),
        "worst_input": u[:, worst].tolist(),
        "worst_reference": r[:, worst].tolist(),
    }
    if region.reference_error is not None:
        details["region_error_lower"] = list(region.reference_error.lower)
        details["region_error_upper"] = list(region.reference_error.upper)
    return Contraction(rate=float(mu[worst]), method="sampled", metric=np.eye(loop.n), certified=False, details=details)


def contraction(loop: ClosedLoop, spec: LmiRate | SampledRate | DeclaredRate, problem: TubeProblem) -> Contraction:
    """Dispatch on the scenario's ``tube.rate.method``."""
    if isinstance(spec, LmiRate):
        if not loop.is_linear:
            raise ValueError("the lmi method needs a linear closed loop")
        return lmi_contraction(loop.A_cl, spec, problem)
    if isinstance(spec, SampledRate):
        return sampled_contraction(loop, spec)
    P = np.asarray(spec.metric, float) if spec.metric is not None else np.eye(loop.n)
    return Contraction(rate=float(spec.value), method="declared", metric=P, certified=False,
                       details={"note": "rate declared by the user, not checked"})
