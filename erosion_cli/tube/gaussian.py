"""The exact Gaussian tube of a linear closed loop with additive noise (docs/theory.md §13).

For ``ẋ = A x + (plan terms)`` with a linear law and constant additive noise ``g dW``,
the deviation ``d_t = X_t − x_t = ∫₀ᵗ e^{A(t−s)} g dW_s`` is a zero-mean Gaussian
process, independent of the plan, with covariance
``Σ(t) = ∫₀ᵗ e^{As} g gᵀ e^{Aᵀs} ds`` (non-decreasing in the Loewner order).

The bound, with a grid ``t_k = k h`` (``h = T/M``, ``k < M``) and a split ``s`` of δ:

* grid points: ``‖d(t_k)‖²_P = Σ μ_i z_i²`` with ``μ = eig(Lᵀ Σ(t_k) L)``, ``P = L Lᵀ``;
  Chernoff: ``P(‖d(t_k)‖_P > ρ) ≤ Π(1 − 2λμ_i)^{−1/2} e^{−λρ²}`` for every admissible λ;
* between them: ``d(t_k + τ) = e^{Aτ}(d(t_k) + Y_k(τ))`` with the martingale
  ``Y_k(τ) = ∫₀^τ e^{−As} g dW``; ``exp(λ‖Y_k‖²_P)`` is a submartingale, so Doob's maximal
  inequality gives the same bound for ``sup_{τ≤h} ‖Y_k(τ)‖_P`` with
  ``ν = eig(Lᵀ Cov Y_k(h) L)``, ``Cov Y_k(h) = e^{−Ah} Σ(h) e^{−Aᵀh}``;
* ``sup_{τ≤h} ‖e^{Aτ}‖_P ≤ e^{c⁺h}`` with ``c = μ_P(A)`` (Coppel's inequality), so on the
  interval ``‖d‖_P ≤ e^{c⁺h}(‖d(t_k)‖_P + sup ‖Y_k‖_P)``;
* Boole over the M intervals, budget ``s δ/M`` for each grid event and ``(1 − s) δ/M`` for
  each increment event.

The radius is a right-continuous, non-decreasing step function, constant on segments of
the grid whose ends are the *knots*: a segment's grid points all use ``Σ`` at its last grid
point, which dominates theirs in the Loewner order (so the Chernoff bound of every grid
point of the segment is at most the budget). Then ``P(∃ t ≤ T: ‖d_t‖_P > r(t)) ≤ δ``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.linalg import expm
from scipy.stats import chi2

#: Candidate numbers of grid intervals M of the union bound (the one with the smallest r(T) is used).
GRIDS = (1, 10, 100, 1_000, 3_000, 10_000, 30_000)
#: Candidate shares s of δ spent on the grid-point events (the rest on the increments).
SPLITS = (0.5, 0.7, 0.8, 0.9, 0.95, 0.98)
#: Default number of segments of constant radius (knots spaced geometrically in time).
SEGMENTS = 200
#: Relative upward shift of every eigenvalue (of the largest), covering the floating-point error of the
#: covariance and its eigenvalues: the Chernoff bound increases with every weight, so a larger weight
#: can only enlarge the radius.
WEIGHT_MARGIN = 1e-9
#: Iterations of the golden-section search for the Chernoff parameter (its width shrinks to 0.618^k).
GOLDEN_ITERATIONS = 90


def covariance(A: np.ndarray, g: np.ndarray, t: np.ndarray | float) -> np.ndarray:
    """``Σ(t) = ∫₀ᵗ e^{As} g gᵀ e^{Aᵀs} ds`` by Van Loan's block exponential.

    ``exp([[−A, g gᵀ], [0, Aᵀ]] t) = [[·, F₁₂], [0, F₂₂]]`` and ``Σ(t) = F₂₂ᵀ F₁₂``.

    Parameters
    ----------
    A : ndarray, shape (n, n)
        Closed-loop matrix, 1/s.
    g : ndarray, shape (n, m)
        Noise matrix (state units per sqrt(s)).
    t : float or ndarray, shape (k,)
        Times, s, ≥ 0.

    Returns
    -------
    ndarray, shape (n, n) or (k, n, n)
        Symmetric covariances, in squared state units.
    """
    n = A.shape[0]
    block = np.zeros((2 * n, 2 * n))
    block[:n, :n], block[:n, n:], block[n:, n:] = -A, g @ g.T, A.T
    times = np.atleast_1d(np.asarray(t, float))
    out = np.empty((times.size, n, n))
    with np.errstate(over="ignore", invalid="ignore"):  # an overflow leaves inf/nan, which callers test for
        for i, ti in enumerate(times):
            F = expm(block * ti)
            S = F[n:, n:].T @ F[:n, n:]
            out[i] = (S + S.T) / 2
    return out[0] if np.ndim(t) == 0 else out


def increment_covariance(A: np.ndarray, g: np.ndarray, h: float) -> np.ndarray:
    """``Cov Y_k(h) = ∫₀ʰ e^{−As} g gᵀ e^{−Aᵀs} ds = e^{−Ah} Σ(h) e^{−Aᵀh}``, shape (n, n)."""
    with np.errstate(over="ignore", invalid="ignore"):  # an overflow leaves inf/nan, which callers test for
        E = expm(-A * h)
        S = E @ covariance(A, g, h) @ E.T
    return (S + S.T) / 2


def metric_weights(Sigma: np.ndarray, P: np.ndarray) -> np.ndarray:
    """Eigenvalues ``μ`` of ``Lᵀ Σ L`` (``P = L Lᵀ``): ``‖d‖²_P = Σ μ_i z_i²`` for ``d ~ N(0, Σ)``.

    Parameters
    ----------
    Sigma : ndarray, shape (n, n) or (k, n, n)
    P : ndarray, shape (n, n), symmetric positive definite

    Returns
    -------
    ndarray, shape (n,) or (k, n)
        Non-negative weights, each shifted up by :data:`WEIGHT_MARGIN` times the largest.
    """
    L = np.linalg.cholesky((P + P.T) / 2)
    W = np.swapaxes(L, -1, -2) @ Sigma @ L
    mu = np.maximum(np.linalg.eigvalsh((W + np.swapaxes(W, -1, -2)) / 2), 0.0)
    return mu + WEIGHT_MARGIN * mu.max(axis=-1, keepdims=True)


def chernoff_radius_sq(mu: np.ndarray, theta: np.ndarray | float, budget: np.ndarray | float) -> np.ndarray:
    """``ρ²(λ)`` with ``Π(1 − 2λμ_i)^{−1/2} e^{−λρ²} = budget`` at ``λ = θ / (2 max μ)``.

    For every θ ∈ (0, 1) this is a valid bound: ``P(Σ μ_i z_i² > ρ²) ≤ budget``.

    Parameters
    ----------
    mu : ndarray, shape (k, n)
        Weights, ≥ 0, each row with a positive maximum.
    theta : float or ndarray, shape (k,)
        In (0, 1).
    budget : float or ndarray, shape (k,)
        In (0, 1).
    """
    top = mu.max(axis=-1)
    theta = np.asarray(theta, float)
    log_mgf = -0.5 * np.log1p(-theta[..., None] * mu / top[..., None]).sum(axis=-1)
    return 2.0 * top * (log_mgf + np.log(1.0 / budget)) / theta


def chernoff_radius(mu: np.ndarray, budget: np.ndarray | float) -> np.ndarray:
    """The smallest Chernoff radius ``ρ`` with ``P(Σ μ_i z_i² > ρ²) ≤ budget``, per row of ``mu``.

    ``ρ²(λ)`` is quasi-convex in λ (its derivative changes sign once), so a golden-section
    search finds its minimum; whatever the search's tolerance, the value returned is ``ρ(λ)``
    at a λ it evaluated, which is a valid bound in its own right.

    Parameters
    ----------
    mu : ndarray, shape (k, n) or (n,)
        Weights of the generalised χ², ≥ 0.
    budget : float or ndarray, shape (k,)
        Probability, in (0, 1) (one per row, or one for all).

    Returns
    -------
    ndarray, shape (k,) or scalar
        ρ in the units of ``sqrt(μ)`` (0 for an all-zero row).
    """
    m = np.atleast_2d(np.asarray(mu, float))
    budget = np.broadcast_to(np.asarray(budget, float), m.shape[:1])
    if not np.all((budget > 0) & (budget < 1)):
        raise ValueError(f"budget must be in (0, 1), got {budget}")
    zero = m.max(axis=-1) <= 0
    m = np.where(zero[:, None], 1.0, m)  # placeholder rows; their radius is set to 0 below
    lo, hi = np.zeros(m.shape[0]), np.ones(m.shape[0])
    ratio = (np.sqrt(5.0) - 1.0) / 2.0
    a, b = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
    fa, fb = chernoff_radius_sq(m, a, budget), chernoff_radius_sq(m, b, budget)
    best = np.minimum(fa, fb)
    for _ in range(GOLDEN_ITERATIONS):
        left = fa < fb  # the minimum lies in [lo, b]
        hi = np.where(left, b, hi)
        lo = np.where(left, lo, a)
        a_new = np.where(left, hi - ratio * (hi - lo), b)
        b_new = np.where(left, a, lo + ratio * (hi - lo))
        f_new = chernoff_radius_sq(m, np.where(left, a_new, b_new), budget)
        fa, fb = np.where(left, f_new, fb), np.where(left, fa, f_new)
        a, b = a_new, b_new
        best = np.minimum(best, f_new)
    r = np.where(zero, 0.0, np.sqrt(best))
    return r[0] if np.ndim(mu) == 1 else r


def tail_radius(mu: np.ndarray, budget: np.ndarray | float) -> np.ndarray:
    """A radius ``ρ`` with ``P(Σ μ_i z_i² > ρ²) ≤ budget``: the smaller of two valid ones, per row of ``mu``.

    The Chernoff radius (:func:`chernoff_radius`), and the χ² dominance
    ``Σ μ_i z_i² ≤ max μ · χ²_n``, whose quantile is exact (raised by 1e-9 relative for
    the quantile's rounding). Each bounds the same probability by ``budget``, so the smaller does too.

    Parameters
    ----------
    mu : ndarray, shape (k, n) or (n,)
    budget : float or ndarray, shape (k,)
        In (0, 1).
    """
    mu = np.asarray(mu, float)
    dominance = np.sqrt(mu.max(axis=-1) * chi2.isf(budget, mu.shape[-1]) * (1.0 + 1e-9))
    return np.minimum(chernoff_radius(mu, budget), dominance)


def maximal_radius(nu: np.ndarray, budget: np.ndarray | float) -> np.ndarray:
    """A radius ``a`` with ``P(sup_{τ≤h} ‖Y(τ)‖_P ≥ a) ≤ budget`` for the martingale ``Y`` with ``Cov Y(h)`` weights ν.

    The smaller of Doob's maximal inequality for the submartingale ``exp(λ‖Y‖²_P)`` (the
    Chernoff radius of ν at ``budget``) and Lévy's maximal inequality for a process with
    independent symmetric increments and continuous paths,
    ``P(sup ‖Y(τ)‖ > a) ≤ 2 P(‖Y(h)‖ > a)`` (:func:`tail_radius` at ``budget/2``).

    Parameters
    ----------
    nu : ndarray, shape (n,) or (k, n)
    budget : float or ndarray, shape (k,)
        In (0, 1).
    """
    budget = np.asarray(budget, float)
    return np.minimum(chernoff_radius(nu, budget), tail_radius(nu, budget / 2.0))


def propagator_factor(A: np.ndarray, P: np.ndarray, h: float) -> float:
    """An upper bound on ``sup_{τ∈[0,h]} ‖e^{Aτ}‖_P``: ``e^{c⁺h}`` with ``c ≥ μ_P(A)``.

    ``μ_P(A) = λmax(sym(Lᵀ A L⁻ᵀ))`` for ``P = L Lᵀ``; the eigenvalue is raised by 1e-9 of the
    matrix's norm to cover its rounding, and ``‖e^{Aτ}‖_P ≤ e^{μ_P(A) τ}`` (Coppel).
    """
    L = np.linalg.cholesky((P + P.T) / 2)
    M = L.T @ A @ np.linalg.inv(L.T)
    S = (M + M.T) / 2
    c = float(np.linalg.eigvalsh(S).max()) + 1e-9 * float(np.linalg.norm(S, 2))
    with np.errstate(over="ignore"):  # inf: no finite bound on this interval, a candidate best_parameters drops
        return float(np.exp(max(c, 0.0) * h))


def knot_indices(grid: int, segments: int) -> np.ndarray:
    """Grid indices ``0 = j_0 < … < j_K = M`` of the segment ends, geometrically spaced (Σ grows fastest early)."""
    inner = np.unique(np.round(np.geomspace(1.0, grid, max(segments, 1))).astype(np.int64))
    return np.unique(np.concatenate([[0], inner, [grid]]))


@dataclass(frozen=True)
class GaussianRadius:
    """The Gaussian tube's radius ``r(t)``: a non-decreasing step function in the P-norm.

    Attributes
    ----------
    T : float
        Horizon, s.
    delta : float
        Failure probability of the whole tube, in (0, 1).
    grid : int
        M, the number of intervals of the union bound (``h = T/M``).
    split : float
        s, the share of δ spent on the grid points.
    knots : tuple of int, length K+1
        Grid indices of the segment ends, ``knots[0] = 0``, ``knots[-1] = M`` (arrays are turned into tuples,
        so that the radius compares and hashes by value).
    values : tuple of float, length K
        The radius on each segment ``[t_{knots[i]}, t_{knots[i+1]})``, non-decreasing.
    increment : float
        The Doob term ``a`` (P-norm) and ``factor`` ``e^{c⁺h}``, for reports and re-derivation.
    factor : float
    """

    T: float
    delta: float
    grid: int
    split: float
    knots: tuple[int, ...]
    values: tuple[float, ...]
    increment: float
    factor: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "knots", tuple(int(k) for k in np.asarray(self.knots).reshape(-1)))
        object.__setattr__(self, "values", tuple(float(v) for v in np.asarray(self.values).reshape(-1)))
        if len(self.values) != len(self.knots) - 1 or self.knots[0] != 0 or self.knots[-1] != self.grid:
            raise ValueError("need knots from 0 to grid and one value per segment")

    def __call__(self, t: np.ndarray | float) -> np.ndarray:
        """``r(t)`` for a time or array of times (s); ``r(T)`` is the last segment's value."""
        t = np.asarray(t, float)
        edges = np.asarray(self.knots[1:-1], float) * (self.T / self.grid)
        return np.asarray(self.values)[np.searchsorted(edges, t, side="right")]


def grid_covariances(A: np.ndarray, g: np.ndarray, h: float, indices: np.ndarray) -> np.ndarray:
    """``Σ(j h)`` at the grid indices ``indices`` (non-decreasing, ≥ 0), shape (len, n, n).

    ``Σ(h)`` by Van Loan (:func:`covariance`), then the semigroup identity
    ``Σ((k+1)h) = e^{Ah} Σ(kh) e^{Aᵀh} + Σ(h)``, exact in exact arithmetic; its rounding
    (about k·1e-16 relative) is far below :data:`WEIGHT_MARGIN`.
    """
    Phi, Q = expm(A * h), covariance(A, g, h)
    out = np.empty((len(indices), A.shape[0], A.shape[0]))
    S, k = np.zeros_like(Q), 0
    for i, j in enumerate(indices):
        for _ in range(int(j) - k):
            S = Phi @ S @ Phi.T + Q
        k = int(j)
        out[i] = (S + S.T) / 2
    return out


def _increment_terms(A: np.ndarray, g: np.ndarray, P: np.ndarray, h: float) -> tuple[np.ndarray, float]:
    """The weights ν of ``Cov Y_k(h)`` in the metric, (n,), and the factor ``e^{c⁺h}``."""
    return metric_weights(increment_covariance(A, g, h), P), propagator_factor(A, P, h)


@lru_cache(maxsize=64)
def _final_covariances(A_bytes: bytes, g_bytes: bytes, n: int, T: float,
                       grids: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """``Σ(T − T/M)`` and ``Cov Y(T/M)`` for every M of ``grids``, each (len(grids), n, n).

    They do not depend on the metric, so a search over metrics computes them once (keyed by the
    bytes of A (n, n) and g (n, m)).
    """
    A = np.frombuffer(A_bytes).reshape(n, n)
    g = np.frombuffer(g_bytes).reshape(n, -1)
    last = np.stack([covariance(A, g, T - T / M) for M in grids])
    increments = np.stack([increment_covariance(A, g, T / M) for M in grids])
    return last, increments


def best_parameters(A: np.ndarray, g: np.ndarray, P: np.ndarray, T: float, delta: float,
                    grids: tuple[int, ...] = GRIDS, splits: tuple[float, ...] = SPLITS) -> tuple[float, int, float]:
    """The radius at T, grid M and split s of the candidate (M, s) with the smallest radius at T.

    Both are parameters of the bound chosen from (A, g, P, T, δ) alone, before any data, so every
    candidate gives a valid tube and so does the best. The radius returned is the last segment's value
    of :func:`gaussian_radius` with that (M, s) (before its running maximum): it scores metrics cheaply.
    A grid whose covariances overflow floating point (``e^{A t}`` or ``e^{−A h}`` beyond 1e308, as for a
    strongly unstable or very stiff loop) is no candidate; where no grid is, the radius is ``inf``.
    """
    A, g = np.ascontiguousarray(A, float), np.ascontiguousarray(g, float)
    last, increments = _final_covariances(A.tobytes(), g.tobytes(), A.shape[0], float(T), tuple(grids))
    usable = np.isfinite(last).all(axis=(1, 2)) & np.isfinite(increments).all(axis=(1, 2))
    if not usable.any():
        return float("inf"), int(grids[0]), float(splits[0])
    grids, last, increments = tuple(np.asarray(grids)[usable]), last[usable], increments[usable]
    M = np.repeat(np.asarray(grids, float), len(splits))  # row i: grids[i // len(splits)], splits[i % len(splits)]
    s = np.tile(np.asarray(splits, float), len(grids))
    mu = np.repeat(metric_weights(last, P), len(splits), axis=0)
    nu = np.repeat(metric_weights(increments, P), len(splits), axis=0)
    factor = np.repeat([propagator_factor(A, P, T / m) for m in grids], len(splits))
    r = factor * (tail_radius(mu, s * delta / M) + maximal_radius(nu, (1.0 - s) * delta / M))
    i = int(np.argmin(r))
    return float(r[i]), int(M[i]), float(s[i])


def _overflow_message(grid: int, T: float) -> str:
    """Why no Gaussian tube is given: its covariances over ``T`` (s) on the grid ``grid`` are not finite."""
    return (f"the covariances of this loop overflow floating point on the grid M = {grid} over T = {T} s: "
            "no finite Gaussian tube (best_parameters drops such grids)")


def gaussian_radius(A: np.ndarray, g: np.ndarray, P: np.ndarray, T: float, delta: float, grid: int | None = None,
                    split: float | None = None, segments: int = SEGMENTS) -> GaussianRadius:
    """The Gaussian tube ``P(∃ t ≤ T: ‖d_t‖_P > r(t)) ≤ δ`` of a linear loop (module docstring).

    Parameters
    ----------
    A : ndarray, shape (n, n)
        Closed-loop matrix, 1/s.
    g : ndarray, shape (n, m)
        Additive noise matrix.
    P : ndarray, shape (n, n)
        The tube's metric, symmetric positive definite.
    T : float
        Horizon, s.
    delta : float
        In (0, 1).
    grid : int, optional
        M ≥ 1; by default the best of :data:`GRIDS` (:func:`best_parameters`).
    split : float, optional
        s in (0, 1); by default the best of :data:`SPLITS`.
    segments : int
        Number of segments of constant radius (fewer covariances to compute; more segments follow
        ``Σ(t)`` more closely).

    Raises
    ------
    ValueError
        For parameters out of range, and where the covariances overflow floating point.
    """
    A, g, P = (np.asarray(x, float) for x in (A, g, P))
    if grid is None or split is None:
        at_T, grid, split = best_parameters(A, g, P, T, delta, GRIDS if grid is None else (grid,),
                                            SPLITS if split is None else (split,))
        if not np.isfinite(at_T):
            raise ValueError(_overflow_message(grid, T))
    if not 0 < delta < 1 or not 0 < split < 1 or grid < 1 or T <= 0:
        raise ValueError(f"need 0 < delta < 1, 0 < split < 1, grid >= 1 and T > 0; got {delta}, {split}, {grid}, {T}")
    h = T / grid
    knots = knot_indices(grid, segments)
    # Segment i holds the grid points knots[i] .. knots[i+1] - 1: the last one's Σ dominates the others'.
    rho = tail_radius(metric_weights(grid_covariances(A, g, h, knots[1:] - 1), P), split * delta / grid)
    nu, factor = _increment_terms(A, g, P, h)
    a = float(maximal_radius(nu, (1.0 - split) * delta / grid))
    values = np.maximum.accumulate(factor * (rho + a))  # Σ grows, so this only removes rounding
    if not np.isfinite(values).all():
        raise ValueError(_overflow_message(grid, T))
    return GaussianRadius(T=float(T), delta=float(delta), grid=int(grid), split=float(split), knots=knots,
                          values=values, increment=a, factor=factor)
