"""Probabilistic-tube radius and erosion depth (docs/theory.md §2–3, §13).

With ``μ(D_x f) ≤ c`` in the norm of a metric ``P`` and ``σ_P`` bounding the
noise in that metric, ``P(‖X_t − x_t‖_P ≤ r(t) ∀ t ≤ T) ≥ 1 − δ`` for the radius
below (Theorem 1); for a linear loop with additive noise, also for the exact
Gaussian tube of :mod:`erosion_cli.tube.gaussian`, in the same metric. The erosion in a set of coordinates ``z = C x`` is the extent of that
ellipsoid along them, ``r(t) · sqrt(λmax(C P⁻¹ Cᵀ))``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np
from scipy.optimize import minimize_scalar

from .gaussian import GaussianRadius, best_parameters, gaussian_radius

if TYPE_CHECKING:  # annotations only: contraction.py and agents.py import this module
    from .agents import AgentTubes
    from .contraction import Contraction


def epsilon_constants(epsilon: float) -> tuple[float, float]:
    """``(ε1, ε2) = (log(1/(1−ε²))/ε², 2/ε²)`` for ``ε ∈ (0, 1)``."""
    if not 0 < epsilon < 1:
        raise ValueError(f"epsilon must be in (0, 1), got {epsilon}")
    e2 = epsilon**2
    return float(np.log(1.0 / (1.0 - e2)) / e2), float(2.0 / e2)


def log_term(c: float, T: float, delta: float, window: float) -> float:
    """The logarithm under the radius's square root: ``log(1/δ)`` (c ≥ 0) or ``log(2T/(δΔt))`` (c < 0)."""
    return float(np.log(1.0 / delta) if c >= 0 else np.log(2.0 * T / (delta * window)))


def best_epsilon(n: int, log_value: float) -> float:
    """The ε ∈ (0, 1) minimising ``ε1 n + ε2 L``, the radius's only dependence on ε.

    The radius factorises into a part that depends on (c, σ, t, Δt) and
    ``sqrt(ε1 n + ε2 L)`` with ``L`` from :func:`log_term`, so the best ε
    depends on n and L only; ε is a free parameter of the bound chosen before
    any data, so every choice, the best included, gives a valid tube.
    """
    def f(eps: float) -> float:
        e1, e2 = epsilon_constants(eps)
        return e1 * n + e2 * log_value

    return float(minimize_scalar(f, bounds=(1e-3, 1 - 1e-9), method="bounded", options={"xatol": 1e-10}).x)


def resolve_bound(epsilon: float | str, window: float | str, c: float, n: int, T: float,
                  delta: float) -> tuple[float, float]:
    """The bound's free parameters ``(ε, Δt)``, with ``'auto'`` ones chosen to minimise ``r(T)``.

    Both are parameters of the bound fixed before any data: every value in
    (0, 1) × (0, T) gives a valid tube, so the one with the smallest radius does
    too. The radius is largest at T (it grows with t), hence the criterion. For
    c ≥ 0 the window does not enter the radius; ``'auto'`` then gives T/100.
    """
    def eps_for(w: float) -> float:
        return best_epsilon(n, log_term(c, T, delta, w)) if epsilon == "auto" else float(epsilon)

    if window != "auto":
        return eps_for(float(window)), float(window)
    if c >= 0:
        return eps_for(T / 100), T / 100

    def radius_T(log_w: float) -> float:
        w = float(np.exp(log_w))
        return float(tube_radius(T, c, 1.0, n, T, delta, eps_for(w), w))

    best = minimize_scalar(radius_T, bounds=(np.log(T * 1e-7), np.log(T / 2)), method="bounded",
                           options={"xatol": 1e-6})
    w = float(np.exp(best.x))
    return eps_for(w), w


def tube_radius(
    t: np.ndarray | float,
    c: float,
    sigma: float,
    n: int,
    T: float,
    delta: float,
    epsilon: float,
    window: float,
) -> np.ndarray:
    """Radius of the probabilistic tube, paper Theorem 1 as corrected in docs/theory.md §2.

    Parameters
    ----------
    t : float or ndarray, shape (k,)
        Times in [0, T], seconds.
    c : float
        Bound on the matrix measure of the closed-loop Jacobian, 1/s. The
        ``c < 0`` branch is used for negative ``c``, the ``c ≥ 0`` branch (with
        its ``c → 0`` limit) otherwise.
    sigma : float
        Noise bound ``g gᵀ ⪯ σ² I`` in the norm of the tube.
    n : int
        State dimension.
    T : float
        Horizon, seconds.
    delta : float
        Failure probability of the tube, in (0, 1).
    epsilon : float
        Tuning parameter in (0, 1).
    window : float
        Δt of the union bound (only used for ``c < 0``), seconds, in (0, T).

    Returns
    -------
    ndarray
        ``r(t)`` with the shape of ``t``, in the units of the state.
    """
    if not 0 < delta < 1:
        raise ValueError(f"delta must be in (0, 1), got {delta}")
    if sigma < 0 or T <= 0 or n < 1:
        raise ValueError("need sigma >= 0, T > 0 and n >= 1")
    t = np.asarray(t, dtype=float)
    e1, e2 = epsilon_constants(epsilon)
    if c >= 0:
        # (1 - e^{-2cT}) / (2c) -> T as c -> 0; expm1 keeps it accurate for small c.
        factor = T if c == 0 else -np.expm1(-2.0 * c * T) / (2.0 * c)
        with np.errstate(over="ignore"):  # a huge c T gives inf, which callers report as unusable
            return np.exp(c * t) * sigma * np.sqrt(factor * (e1 * n + e2 * np.log(1.0 / delta)))
    if not 0 < window < T:
        raise ValueError(f"window must be in (0, T), got {window}")
    growth = np.sqrt(-np.expm1(2.0 * c * t)) + np.sqrt(np.expm1(-2.0 * c * window))
    return sigma * growth / np.sqrt(-2.0 * c) * np.sqrt(e1 * n + e2 * np.log(2.0 * T / (delta * window)))


def sigma_in_metric(g: np.ndarray, P: np.ndarray) -> float:
    """``σ_P = sqrt(λmax(Θ g gᵀ Θᵀ)) = sqrt(λmax(gᵀ P g))`` for ``P = ΘᵀΘ``.

    Parameters
    ----------
    g : ndarray, shape (n, m)
    P : ndarray, shape (n, n), symmetric positive definite
    """
    M = g.T @ P @ g
    return float(np.sqrt(max(np.linalg.eigvalsh((M + M.T) / 2).max(), 0.0)))


def erosion_scale(P: np.ndarray, C: np.ndarray) -> float:
    """``sqrt(λmax(C P⁻¹ Cᵀ))``: extent along ``z = C x`` of the unit P-ball.

    Parameters
    ----------
    P : ndarray, shape (n, n)
    C : ndarray, shape (d, n)
    """
    M = C @ np.linalg.solve(P, C.T)
    return float(np.sqrt(np.linalg.eigvalsh((M + M.T) / 2).max()))


def largest_erosion_scale(P: np.ndarray, selectors: list[np.ndarray]) -> float:
    """``max over C of sqrt(λmax(C P⁻¹ Cᵀ))`` (:func:`erosion_scale`) with one inverse of P for every C.

    Parameters
    ----------
    P : ndarray, shape (n, n), symmetric positive definite
    selectors : list of ndarray, each (d, n)
    """
    P_inv = np.linalg.inv(P)
    largest = 0.0
    for C in selectors:
        M = C @ P_inv @ C.T
        largest = max(largest, float(np.linalg.eigvalsh((M + M.T) / 2).max()))
    return float(np.sqrt(largest))


def applied_input_scales(K: np.ndarray, P: np.ndarray) -> np.ndarray:
    """``sqrt(diag(K P⁻¹ Kᵀ))``: each applied input's largest deviation per unit P-radius (docs/theory.md §6.1).

    On the tube event ``‖X_t − x_t‖_P ≤ r_P(t)`` the linear law's applied input
    ``u + K (X_t − x_ref)`` deviates from its nominal value by at most
    ``r_P(t) · scales[i]`` in component i.

    Parameters
    ----------
    K : ndarray, shape (p, n)
        Gain of ``w = u + K (x − x_ref)``.
    P : ndarray, shape (n, n), symmetric positive definite
        The tube's metric.

    Returns
    -------
    ndarray, shape (p,)
        In the applied input's units per unit of the P-norm.
    """
    M = K @ np.linalg.solve(P, K.T)
    return np.sqrt(np.maximum(np.diag(M), 0.0))


def selector(axes: list[int] | tuple[int, ...], n: int) -> np.ndarray:
    """Selector matrix ``C`` (d, n) picking the state components ``axes``."""
    C = np.zeros((len(axes), n))
    C[np.arange(len(axes)), list(axes)] = 1.0
    return C


#: The tube bounds of ``tube.bound``: paper Theorem 1 (docs/theory.md §2) and the exact Gaussian tube (§13).
BOUNDS = ("theorem1", "gaussian")


@dataclass(frozen=True)
class TubeRadius:
    """Everything the radius depends on besides time, for the bound in use.

    Attributes
    ----------
    c : float
        Contraction rate in the metric, 1/s.
    sigma : float
        σ_P, noise bound in the metric.
    n : int
        State dimension.
    T, delta, epsilon, window : float
        As in :func:`tube_radius` (Theorem 1's parameters).
    gaussian : GaussianRadius or None
        The exact Gaussian tube of a linear loop in the same metric at the same δ (docs/theory.md §13),
        when it was computed (``tube.bound: gaussian`` or ``auto`` on a linear loop).
    bound : {'theorem1', 'gaussian'}
        The bound ``r(t)`` is: both bound ``P(∃ t ≤ T: ‖X_t − x_t‖_P > r(t)) ≤ δ``, one is used.
    requested : {'theorem1', 'gaussian', 'auto'}
        What ``tube.bound`` asked for.
    note : str
        Why the Gaussian bound does not apply (empty where it does, or was not asked for).
    """

    c: float
    sigma: float
    n: int
    T: float
    delta: float
    epsilon: float
    window: float
    gaussian: GaussianRadius | None = None
    bound: str = "theorem1"
    requested: str = "theorem1"
    note: str = ""

    def __post_init__(self) -> None:
        if self.bound not in BOUNDS or (self.bound == "gaussian" and self.gaussian is None):
            raise ValueError(f"bound must be one of {BOUNDS} (gaussian with its radius), got {self.bound!r}")

    def __call__(self, t: np.ndarray | float) -> np.ndarray:
        """``r_P(t)`` of the bound in use, in the metric's norm, for a time or an array of times (s)."""
        return self.gaussian(t) if self.bound == "gaussian" else self.theorem1(t)

    def theorem1(self, t: np.ndarray | float) -> np.ndarray:
        """Theorem 1's radius at times t (s), whichever bound is in use."""
        return tube_radius(t, self.c, self.sigma, self.n, self.T, self.delta, self.epsilon, self.window)

    def statement(self) -> str:
        """What the bound in use proves, in words (``/tube`` attribute ``bound_statement``)."""
        if self.bound == "gaussian":
            return ("proof for this linear loop with additive noise: P(exists t <= T: ||X_t - x_t||_P > r(t)) <= delta "
                    "from the exact covariance of its Gaussian deviation (docs/theory.md section 13); it does not "
                    "use the contraction rate")
        return ("paper Theorem 1: P(exists t <= T: ||X_t - x_t||_P > r(t)) <= delta given the contraction rate in "
                "the metric P (a proof when the rate is certified)")

    def using(self, bound: str) -> TubeRadius:
        """The same tube with ``bound`` in use (``'gaussian'`` needs its radius)."""
        return replace(self, bound=bound)


def with_bound(radius: TubeRadius, requested: str, A: np.ndarray | None, noise: np.ndarray, P: np.ndarray,
               not_linear: str = "") -> TubeRadius:
    """Theorem 1's radius with the bound ``tube.bound`` asks for (docs/theory.md §13.2).

    Parameters
    ----------
    radius : TubeRadius
        Theorem 1's radius (its ``bound`` is ``'theorem1'``).
    requested : {'theorem1', 'gaussian', 'auto'}
        ``auto``: the bound with the smaller ``r(T)`` where both apply.
    A : ndarray, shape (n, n), or None
        The closed-loop matrix of a linear loop with additive noise; None where the Gaussian tube does
        not apply (``not_linear`` says why). Where its covariances overflow floating point, Theorem 1 is
        used with that note (docs/theory.md §13.2).
    noise : ndarray, shape (n, m)
    P : ndarray, shape (n, n)
        The tube's metric.
    """
    if requested == "theorem1":
        return radius
    if A is None:
        return replace(radius, requested=requested,
                       note=f"the gaussian bound does not apply: {not_linear}; Theorem 1 is used")
    at_T, grid, split = best_parameters(A, noise, P, radius.T, radius.delta)
    if not np.isfinite(at_T):
        return replace(radius, requested=requested,
                       note="the gaussian bound does not apply: its covariance over the horizon overflows floating "
                            "point (a strongly unstable or very stiff loop); Theorem 1 is used")
    gaussian = gaussian_radius(A, noise, P, radius.T, radius.delta, grid, split)
    out = replace(radius, gaussian=gaussian, requested=requested)
    if requested == "gaussian" or float(gaussian(radius.T)) < float(radius.theorem1(radius.T)):
        return out.using("gaussian")
    return out


@dataclass(frozen=True)
class ErosionObjective:
    """What the erosion depends on besides (c, P): used to score candidate metrics.

    Attributes
    ----------
    noise : ndarray, shape (n, m)
    n : int
    T, delta : float
    epsilon, window : float or 'auto'
        Theorem 1's parameters.
    selectors : list of ndarray, shape (d, n)
        The distinct coordinate maps of the sets.
    bound : {'theorem1', 'gaussian', 'auto'}
        ``tube.bound``: the radius a candidate metric is scored by (docs/theory.md §13.4).
    A : ndarray, shape (n, n), or None
        The closed-loop matrix of a linear loop, for the Gaussian score; None scores by Theorem 1.
    """

    noise: np.ndarray
    n: int
    T: float
    delta: float
    epsilon: float | str
    window: float | str
    selectors: list[np.ndarray]
    bound: str = "theorem1"
    A: np.ndarray | None = None

    def radius_per_sigma(self, c: float) -> float:
        """``f(c) = r_P(T) / σ_P``: the radius at T for σ_P = 1, with ε and Δt resolved at ``c`` (1/s)."""
        eps, window = resolve_bound(self.epsilon, self.window, c, self.n, self.T, self.delta)
        return float(tube_radius(self.T, c, 1.0, self.n, self.T, self.delta, eps, window))

    @property
    def scores_gaussian(self) -> bool:
        """Whether candidate metrics are scored by the Gaussian tube too (a linear loop, ``bound`` not theorem1)."""
        return self.bound != "theorem1" and self.A is not None

    def radius_at_T(self, c: float, P: np.ndarray) -> float:
        """``r(T)`` in the P-norm of the bound :func:`with_bound` would use for the metric ``P`` of rate ``c``."""
        theorem1 = sigma_in_metric(self.noise, P) * self.radius_per_sigma(c)
        if not self.scores_gaussian:
            return theorem1
        gaussian = best_parameters(self.A, self.noise, P, self.T, self.delta)[0]
        return gaussian if self.bound == "gaussian" else min(theorem1, gaussian)

    def max_erosion(self, c: float, P: np.ndarray) -> float:
        """Largest erosion over the horizon and over the obstacle coordinate sets (both radii grow in time)."""
        return self.radius_at_T(c, P) * largest_erosion_scale(P, self.selectors)


@dataclass(frozen=True)
class Tube:
    """The contraction, the tube it gives and the erosion depth per set.

    Two forms (``tube.split``): one joint tube, ``‖X_t − x_t‖_P ≤ r_P(t)``, whose depth in a set's
    coordinates is ``scales[set] · r_P(t)``; or one tube per agent (``agents``), whose depth in a
    set is a sum of per-agent terms (:class:`erosion_cli.tube.agents.AgentTubes`). Read depths through
    :meth:`depth`, :meth:`erosion`, :meth:`state_extent` and :meth:`applied_deviation`, which
    serve both.

    Attributes
    ----------
    contraction : Contraction
        The joint rate and metric (for per-agent tubes: the block-diagonal metric of the agents'
        metrics and its exact rate, the largest agent rate).
    radius : TubeRadius or None
        Rate, σ_P and the bound's parameters of the joint tube; None for per-agent tubes.
    scales : dict
        ``sqrt(λmax(C P⁻¹ Cᵀ))`` per obstacle name and ``'workspace'``: erosion
        depth per unit P-norm radius in that set's coordinates (joint tube; empty per agent).
    timings : dict
        ``contraction_s`` and ``tube_s``, seconds.
    agents : AgentTubes or None
        The per-agent tubes (``tube.split: agents``).
    """

    contraction: Contraction
    radius: TubeRadius | None
    scales: dict[str, float]
    timings: dict[str, float] = field(default_factory=dict)
    agents: AgentTubes | None = None

    @property
    def split(self) -> bool:
        """True for one tube per agent."""
        return self.agents is not None

    @property
    def max_scale(self) -> float:
        """Largest erosion scale over the obstacles and the workspace (joint tube).

        Without any, the extent of the unit P-ball in all state coordinates.
        """
        if not self.scales:
            return self.scales_for(tuple(range(self.radius.n)))
        return max(self.scales.values())

    def scales_for(self, axes: tuple[int, ...]) -> float:
        """Erosion depth per unit radius in the state coordinates ``axes`` (joint tube)."""
        return erosion_scale(self.contraction.metric, selector(axes, self.radius.n))

    def depth(self, name: str, t: np.ndarray | float) -> np.ndarray:
        """Erosion depth of the set ``name`` at times t (non-decreasing in t), in its coordinates."""
        if self.agents is not None:
            return self.agents.depth(name, t)
        return self.scales[name] * np.asarray(self.radius(t), float)

    def erosion(self, t: np.ndarray) -> np.ndarray:
        """Largest erosion depth over the sets at times t."""
        if self.agents is not None:
            return np.max([self.agents.depth(name, t) for name in self.agents.scales], axis=0)
        return self.radius(t) * self.max_scale

    def start_fraction(self, ends: np.ndarray) -> float:
        """A lower bound on every set's ``depth(t0)/depth(T)`` for ``ends = [t0, T]``: ``r(t0)/r(T)``, or its
        smallest over the agents (a set's depth is ``Σ_a s_a r_a(t)`` with ``s_a ≥ 0``); 1 for a zero radius."""
        r = self.agents.radius(ends) if self.agents is not None else np.asarray(self.radius(ends), float)[None, :]
        ratios = [float(a[0] / a[-1]) for a in r if a[-1] > 0]
        return min(ratios) if ratios else 1.0

    def state_extent(self, t: np.ndarray) -> np.ndarray:
        """Extent of the tube along each state component at times t, shape (n, len t)."""
        if self.agents is not None:
            return self.agents.state_extent(t)
        extent = np.sqrt(np.diag(np.linalg.inv(self.contraction.metric)))
        return np.outer(extent, np.asarray(self.radius(t), float))

    def applied_deviation(self, K: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Largest deviation of each applied input of the linear law with gain K (p, n) on the tube, (p, len t)."""
        if self.agents is not None:
            return self.agents.applied_deviation(K, t)
        return np.outer(applied_input_scales(K, self.contraction.metric), np.asarray(self.radius(t), float))
