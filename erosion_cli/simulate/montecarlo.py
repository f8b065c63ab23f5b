"""Monte-Carlo re-simulation of the stochastic closed loop (docs/theory.md §8).

The closed loop ``dX = f(X, u, x_ref) dt + g dW`` is simulated on a fine grid
of step ``h = Δt / K`` (Δt the control interval, K substeps), from the stored
plan only: ``u`` and ``x_ref`` are held on each control interval.

Two samplers:

``exact-ou`` (linear closed loops)
    The deviation ``e = X − x`` from the deterministic closed loop ``x`` is an
    Ornstein–Uhlenbeck process ``de = A_cl e dt + g dW`` whatever the plan, and
    ``e_{j+1} = Φ e_j + L ξ_j`` with ``Φ = expm(A_cl h)``,
    ``L Lᵀ = ∫_0^h e^{A s} g gᵀ e^{Aᵀ s} ds`` (Van Loan) is exact in
    distribution on the grid.
``euler-maruyama`` (any closed loop)
    ``X_{j+1} = X_j + h f(X_j, u_k, x_ref_k) + √h g ξ_j``.

Both work in *metric coordinates* ``y = T e`` with ``Tᵀ T = P`` (the tube's
metric), rotated so that the Hessian of the running cost is diagonal there.
Then the P-norm is ``‖e‖_P² = Σ y_i²`` and the quadratic part of the cost
``eᵀ W e = Σ λ_i y_i²``: one squared array gives both. Collisions are screened
with a Lipschitz bound: a point deviating by ``e`` from the deterministic state
can only be in an obstacle ``O`` (coordinates ``C``) if
``‖C e‖ ≥ dist(C x, O)``, and ``‖C e‖ ≤ s_O ‖e‖_P`` with
``s_O = sqrt(λmax(C P⁻¹ Cᵀ))``; only paths that come that close in a block of
steps (and every path that may leave the tube) are checked exactly, with the
obstacles' own signed distances.

Collisions, tube exits and applied-input limits are checked at the grid
times. Between grid times, the paths that came near a set (the screen keeps
a margin of ``BRIDGE_SIGMAS`` standard deviations of one step for this) get a
Brownian-bridge estimate of the crossings the grid missed
(:mod:`erosion_cli.simulate.bridge`), summed per path and reported apart.

The simulation is prepared here (:func:`prepare_simulation`, a picklable :class:`Simulation`); the
screening thresholds and applied-input checks are in :mod:`erosion_cli.simulate.screen`, the
stepping and the sums of a chunk of paths in :mod:`erosion_cli.simulate.chunks`, and the worker
processes in :mod:`erosion_cli.simulate.pool`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

import numpy as np

from ..geometry.sets import Obstacle, Workspace, every_set
from ..model.cost import CostModel
from ..model.integrate import replay_closed_loop
from ..model.models import ClosedLoop, NumpyOps, make_closed_loop
from .bridge import BridgeSet
from .screen import path_checks

if TYPE_CHECKING:  # worker processes only simulate: they need neither the OCP nor scipy
    from ..tube.agents import AgentTubes
    from ..ocp.solver import Plan

EXACT_OU = "exact-ou"
EULER_MARUYAMA = "euler-maruyama"
SAMPLERS = (EXACT_OU, EULER_MARUYAMA)


# ------------------------------------------------------------------ math namespace
def _float32_trig(f: Callable[[np.ndarray], np.ndarray]) -> Callable[[np.ndarray], np.ndarray]:
    def trig(x: np.ndarray) -> np.ndarray:
        return f(np.asarray(x, dtype=np.float32)).astype(np.float64)

    trig.__doc__ = f"``{f.__name__}`` evaluated in float32, returned as float64."
    return trig


class SimulationOps(NumpyOps):
    """The numpy math namespace of the Euler–Maruyama drift (the model's one definition, evaluated faster).

    * ``stack`` stacks rows of one shape directly (the usual case) and
      broadcasts only when they differ.
    * ``sin`` and ``cos`` are evaluated in float32: numpy computes them with
      SIMD there (about 0.8 ns a value on this machine) but with scalar libm in
      float64 (about 6 ns), a third of the unicycle's drift. Rounding the
      argument and the result to float32 moves each value by at most
      ``2⁻²⁴ (|θ| + 2)`` (``test_float32_trig_error_is_bounded``): about 1e-7
      for the angles of the paper's unicycle, a drift error of ``|v|`` times
      that, against the ``√h σ`` ≈ 1e-3 of noise in every step (500 unicycle
      paths over 3 s move by at most 2.2e-8, with the same counts:
      ``test_float32_trig_paths``). The nominal path and the applied-input
      checks stay in float64.
    """

    sin = staticmethod(_float32_trig(np.sin))
    cos = staticmethod(_float32_trig(np.cos))

    @staticmethod
    def stack(rows: list) -> np.ndarray:
        """Stack per-component rows into an (n, ...) array."""
        shapes = {np.shape(row) for row in rows}
        if len(shapes) == 1:
            return np.stack(rows, axis=0)
        return np.stack(np.broadcast_arrays(*rows), axis=0)


# ------------------------------------------------------------------ linear algebra
def ou_transition(A: np.ndarray, g: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact one-step transition of ``de = A e dt + g dW`` (Van Loan's method).

    Parameters
    ----------
    A : ndarray, shape (n, n)
        Drift matrix, 1/s.
    g : ndarray, shape (n, m)
        Diffusion matrix, state units / sqrt(s).
    h : float
        Step, seconds.

    Returns
    -------
    (Phi, Q) : ndarray, shape (n, n) each
        ``e_{t+h} = Phi e_t + w`` with ``w ~ N(0, Q)``, ``Phi = expm(A h)`` and
        ``Q = ∫_0^h e^{A s} g gᵀ e^{Aᵀ s} ds`` (symmetrised).
    """
    from scipy.linalg import expm  # the parent prepares the simulation; workers do not need scipy

    n = A.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -A
    M[:n, n:] = g @ g.T
    M[n:, n:] = A.T
    E = expm(M * h)
    Phi = E[n:, n:].T
    Q = Phi @ E[:n, n:]
    return Phi, 0.5 * (Q + Q.T)


def psd_factor(Q: np.ndarray) -> np.ndarray:
    """A factor ``L`` (n, r) with ``L Lᵀ = Q`` for a symmetric PSD ``Q``, r = its numerical rank.

    Eigenvalues below ``n · eps · λmax`` are treated as zero, so a rank-deficient
    covariance needs only r normal variates per sample.
    """
    w, V = np.linalg.eigh(0.5 * (Q + Q.T))
    top = float(w.max()) if w.size else 0.0
    keep = w > Q.shape[0] * np.finfo(float).eps * max(top, 0.0)
    return V[:, keep] * np.sqrt(w[keep])


def cost_expansion(cost: CostModel, x: np.ndarray, u: np.ndarray, r: np.ndarray,
                   t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact expansion ``ℓ(x + e, u, r, t) = ℓ₀ + aᵀ e + Σ_i W_i e_i²`` of the running cost.

    The running cost of :class:`~erosion_cli.model.cost.CostModel` is quadratic in
    the state with a diagonal Hessian ``2 W``, so the expansion is exact.

    Parameters
    ----------
    cost : CostModel
    x : ndarray, shape (k, n)
        Expansion points.
    u : ndarray, shape (k, p)
    r : ndarray, shape (k, n)
        Inputs and references at those points.
    t : ndarray, shape (k,)
        Times, seconds.

    Returns
    -------
    (l0, a, W) : ndarray, shapes (k,), (k, n), (n,)
        Value, gradient and half the Hessian diagonal.
    """
    dg = x - cost.guess_path(t).T
    l0 = dg * dg @ cost.guess + u * u @ cost.input
    a = 2.0 * cost.guess * dg
    W = np.array(cost.guess, dtype=float)
    if cost.uses_reference:
        dr = x - r
        l0 = l0 + dr * dr @ cost.reference
        a = a + 2.0 * cost.reference * dr
        W = W + cost.reference
    return l0, a, W


def metric_coordinates(P: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Coordinates ``y = T e`` with ``‖e‖_P² = ‖y‖²`` and ``eᵀ diag(W) e = Σ λ_i y_i²``.

    Parameters
    ----------
    P : ndarray, shape (n, n)
        Symmetric positive definite metric.
    W : ndarray, shape (n,)
        Diagonal of the quadratic form.

    Returns
    -------
    (T, T_inv, lam) : ndarray, shapes (n, n), (n, n), (n,)
    """
    Theta = np.linalg.cholesky(0.5 * (P + P.T)).T  # Θᵀ Θ = P
    Theta_inv = np.linalg.inv(Theta)
    H = Theta_inv.T @ np.diag(W) @ Theta_inv
    lam, V = np.linalg.eigh(0.5 * (H + H.T))
    return V.T @ Theta, Theta_inv @ V, lam


def agent_metric_coordinates(P: np.ndarray, W: np.ndarray,
                             states: tuple[tuple[int, ...], ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`metric_coordinates` agent by agent, for a metric P (n, n) block-diagonal over the agents' states.

    Agent a's coordinates ``y[states_a] = T_a e_a`` come from its own block, so
    ``‖y[states_a]‖² = ‖e_a‖²_{P_a}`` (one rotation over all agents could mix
    agents whose cost weights coincide).
    """
    n = P.shape[0]
    T, T_inv, lam = np.zeros((n, n)), np.zeros((n, n)), np.zeros(n)
    for members in states:
        ix = np.ix_(members, members)
        T[ix], T_inv[ix], lam[list(members)] = metric_coordinates(P[ix], W[list(members)])
    return T, T_inv, lam


# --------------------------------------------------------------------- the problem
@dataclass(frozen=True)
class Simulation:
    """Everything a worker needs to simulate paths of one plan (picklable).

    Times are in seconds; ``M = S + 1`` fine-grid nodes, ``S = N K`` steps.

    Attributes
    ----------
    sampler : {'exact-ou', 'euler-maruyama'}
    h : float
        Fine step, seconds.
    substeps : int
        K, fine steps per control interval.
    t : ndarray, shape (M,)
        Fine-grid times.
    x_fine : ndarray, shape (M, n)
        Deterministic closed-loop states on the fine grid.
    T, T_inv : ndarray, shape (n, n)
        Metric coordinates ``y = T (X − x)`` (see :func:`metric_coordinates`).
    lam : ndarray, shape (n,)
        Quadratic cost weights in metric coordinates.
    b : ndarray, shape (M, n)
        Gradient of the running cost (input of the interval starting at the
        node; the last interval's at ``t = T``) in metric coordinates.
    weights : ndarray, shape (M,)
        Trapezoid weights of the fine grid, seconds.
    boundary : ndarray of int, shape (q,)
        Interior control-interval boundaries where the input switches.
    boundary_coef : ndarray, shape (q, n)
        ``(h/2)(a_left − a_right)`` there, in metric coordinates: the trapezoid
        correction for the switch of ``x_ref``.
    running_nominal : ndarray, shape (M,)
        ``ℓ`` along the deterministic path (input as for ``b``).
    running_fine : float
        Trapezoid integral of ``ℓ`` along the deterministic path.
    terminal_nominal : float
        ``Φ(x_T)`` of the deterministic path.
    radius2 : ndarray, shape (M,), or (M, k) per agent
        Squared tube radius ``r_P(t)²``; per agent (``agent_rows``), each ``r_a(t)²``.
    threshold : ndarray, shape (M,), or (M, k) per agent
        Screening threshold on ``‖e‖_P²``: a path is checked exactly on a block
        of steps when ``‖e‖_P²`` reaches the smallest threshold of the block
        there (below it the path is inside the tube and no obstacle is reachable).
        Per agent: the same on each agent's ``‖e_a‖²_{P_a}``, checked when any agent reaches its own.
    obstacles : list of Sphere or Box
    workspace : Workspace or None
    cost : CostModel
    F : ndarray, shape (n, n + r) or None
        ``[Φ_y | L_y]``, the exact step in metric coordinates (exact-ou).
    noise_step : ndarray, shape (n, m) or None
        ``√h g`` (euler-maruyama).
    loop_spec : tuple
        Arguments of :func:`~erosion_cli.model.models.make_closed_loop` (the loop rebuilt in a worker).
    u, x_ref : ndarray, shapes (N, p), (N, n)
        The plan's held input and reference.
    bridge : list of BridgeSet
        The obstacles and the workspace for the crossing estimate between grid times.
    tube_noise : ndarray, shape (n, n)
        Covariance rate ``(T g)(T g)ᵀ`` of y, 1/s.
    applied_mode : {'none', 'affine', 'law'}
        How applied-input limits are checked (``none``: there are none).
    applied_lower, applied_upper : ndarray, shape (p,)
        Limits of the applied input, ±inf where unbounded.
    applied_gain : ndarray, shape (p, n) or None
        ``K_e T⁻¹``, the applied input's deviation per unit of y (affine mode).
    applied_low, applied_high : ndarray, shape (M, p) or None
        Range allowed to that deviation at each grid time, for the inputs of
        both intervals that meet there (affine mode).
    agent_rows : ndarray, shape (k, n) or None
        Per-agent tubes (``tube.split: agents``): row a is 1 on the coordinates of y that hold
        agent a's ``Θ_a e_a`` (so ``‖e_a‖²_{P_a}`` is the sum of their squares); None for one joint tube.
    """

    sampler: str
    h: float
    substeps: int
    t: np.ndarray
    x_fine: np.ndarray
    T: np.ndarray
    T_inv: np.ndarray
    lam: np.ndarray
    b: np.ndarray
    weights: np.ndarray
    boundary: np.ndarray
    boundary_coef: np.ndarray
    running_nominal: np.ndarray
    running_fine: float
    terminal_nominal: float
    radius2: np.ndarray
    threshold: np.ndarray
    obstacles: list[Obstacle]
    workspace: Workspace | None
    cost: CostModel
    F: np.ndarray | None
    noise_step: np.ndarray | None
    loop_spec: tuple
    u: np.ndarray
    x_ref: np.ndarray
    bridge: list[BridgeSet]
    tube_noise: np.ndarray
    applied_mode: str
    applied_lower: np.ndarray
    applied_upper: np.ndarray
    applied_gain: np.ndarray | None
    applied_low: np.ndarray | None
    applied_high: np.ndarray | None
    agent_rows: np.ndarray | None = None

    @property
    def n(self) -> int:
        """State dimension."""
        return self.x_fine.shape[1]

    @property
    def steps(self) -> int:
        """Number S of fine steps."""
        return self.t.size - 1

    @property
    def noise_dim(self) -> int:
        """Normal variates drawn per path and step."""
        return self.F.shape[1] - self.n if self.F is not None else self.noise_step.shape[1]

    @property
    def cost_fine(self) -> float:
        """Deterministic cost on the fine grid (trapezoid running cost plus terminal cost)."""
        return self.running_fine + self.terminal_nominal

    def drift(self) -> Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
        """The closed-loop drift ``f(x, u, r)`` on (n, batch) arrays (euler-maruyama), with :class:`SimulationOps`."""
        loop = make_closed_loop(*self.loop_spec)
        return lambda x, u, r: loop.drift(x, u, r, SimulationOps)

    def law(self) -> Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
        """The applied input ``w(x, u, r)`` (p, batch) on (n, batch) arrays."""
        loop = make_closed_loop(*self.loop_spec)
        return lambda x, u, r: loop.applied(x, u, r, NumpyOps)


def fine_nominal(loop: ClosedLoop, plan: Plan, substeps: int, rk4_steps: int) -> np.ndarray:
    """Deterministic closed loop on the fine grid, (N K + 1, n).

    Exact for a linear closed loop; otherwise RK4 with ``rk4_steps`` steps per
    fine step, i.e. ``K · rk4_steps`` per control interval: the optimiser's
    integrator, K times finer.
    """
    dt = float(plan.t[1] - plan.t[0])
    if loop.is_linear:
        return replay_closed_loop(loop, plan.x[0], plan.u, plan.x_ref, dt, substeps)
    return replay_closed_loop(loop, plan.x[0], plan.u, plan.x_ref, dt, substeps * rk4_steps)[::rk4_steps]


def prepare_simulation(loop: ClosedLoop, plan: Plan, cost: CostModel, obstacles: list[Obstacle],
                       workspace: Workspace | None, metric: np.ndarray, radius: Callable[[np.ndarray], np.ndarray],
                       substeps: int, rk4_steps: int = 1, sampler: str | None = None,
                       applied_limits: tuple[np.ndarray, np.ndarray] | None = None,
                       agents: AgentTubes | None = None) -> Simulation:
    """Precompute the fine grid, the sampler's matrices and the check thresholds.

    Parameters
    ----------
    loop : ClosedLoop
    plan : Plan
        Uniform node grid ``t`` (N+1,), ``u`` (N, p), ``x_ref`` (N, n) held on intervals.
    cost : CostModel
    obstacles : list of Sphere or Box
        The original (not inflated) obstacles.
    workspace : Workspace or None
    metric : ndarray, shape (n, n)
        The tube's metric P.
    radius : callable or None
        ``r_P(t)`` for an array of times; None with ``agents``.
    substeps : int
        K ≥ 1 fine steps per control interval.
    rk4_steps : int
        RK4 steps per fine step for the deterministic path.
    sampler : {'exact-ou', 'euler-maruyama'} or None
        Default: exact-ou for a linear closed loop, euler-maruyama otherwise.
    applied_limits : (ndarray, ndarray) or None
        Lower and upper limits (p,) of the applied input ``w = law(X, u, x_ref)``
        that every path must respect at all times (±inf where unbounded); None
        for none.
    agents : AgentTubes or None
        Per-agent tubes: a path leaves the tube when any agent leaves its own, ``metric`` is
        block-diagonal over the agents (``AgentTubes.metric``) and ``radius`` is not used.

    Raises
    ------
    ValueError
        For an unknown sampler, exact-ou on a nonlinear loop, or K < 1.
    """
    sampler = _chosen_sampler(loop, sampler, substeps)
    N, K = plan.u.shape[0], substeps
    h = float(plan.t[1] - plan.t[0]) / K
    x_fine = fine_nominal(loop, plan, K, rk4_steps)
    t = plan.t[0] + h * np.arange(N * K + 1)
    t[-1] = plan.t[-1]
    c = _cost_terms(cost, plan, x_fine, t, K, metric, agents)
    checks = path_checks(loop, plan, x_fine, t, K, c["T"], c["T_inv"], metric, radius,
                         every_set(obstacles, workspace), applied_limits, agents)
    F, noise_step = _sampler_step(loop, sampler, h, c["T"], c["T_inv"])
    loop_spec = (loop.model, loop.feedback, loop.state_names, loop.input_names, loop.noise, loop.parameters)
    return Simulation(sampler=sampler, h=h, substeps=K, t=t, x_fine=x_fine, **c, **checks,
                      obstacles=list(obstacles), workspace=workspace, cost=cost, F=F, noise_step=noise_step,
                      loop_spec=loop_spec, u=np.asarray(plan.u, float), x_ref=np.asarray(plan.x_ref, float))


def _sampler_step(loop: ClosedLoop, sampler: str, h: float, T: np.ndarray, T_inv: np.ndarray
                  ) -> tuple[np.ndarray | None, np.ndarray | None]:
    """``(F, None)`` for the exact sampler (``[T Φ T⁻¹, factor of T Q Tᵀ]`` over one step of ``h`` s, in the
    whitened coordinates ``T``), or ``(None, sqrt(h) g)`` for Euler–Maruyama."""
    if sampler == EXACT_OU:
        Phi, Q = ou_transition(loop.A_cl, loop.noise, h)
        return np.hstack([T @ Phi @ T_inv, psd_factor(T @ Q @ T.T)]), None
    return None, math.sqrt(h) * loop.noise


def _chosen_sampler(loop: ClosedLoop, sampler: str | None, substeps: int) -> str:
    """The sampler to use: exact-ou for a linear loop, euler-maruyama otherwise, unless one is named.

    Raises
    ------
    ValueError
        For an unknown sampler, exact-ou on a nonlinear loop, or fewer than one substep.
    """
    if substeps < 1:
        raise ValueError(f"substeps must be >= 1, got {substeps}")
    sampler = sampler or (EXACT_OU if loop.is_linear else EULER_MARUYAMA)
    if sampler not in SAMPLERS:
        raise ValueError(f"unknown sampler {sampler!r}, expected one of {SAMPLERS}")
    if sampler == EXACT_OU and not loop.is_linear:
        raise ValueError("the exact Ornstein-Uhlenbeck sampler needs a linear closed loop")
    return sampler


def _cost_terms(cost: CostModel, plan: Plan, x_fine: np.ndarray, t: np.ndarray, K: int,
                metric: np.ndarray, agents: AgentTubes | None = None) -> dict:
    """The running cost's expansion about the nominal path on the fine grid, in the metric's coordinates.

    Interval ``k(i) = min(i // K, N − 1)`` acts at grid point i (the "right" input); where the
    input switches (the nodes), the interval ending there ("left") gets half a step of its own.
    With per-agent tubes the coordinates are taken agent by agent (:func:`agent_metric_coordinates`).

    Returns
    -------
    dict
        The :class:`Simulation` fields ``T``, ``T_inv``, ``lam``, ``b``, ``weights``, ``boundary``,
        ``boundary_coef``, ``running_nominal``, ``running_fine`` and ``terminal_nominal``.
    """
    N, M = plan.u.shape[0], t.size
    h = float(t[1] - t[0])
    k_right = np.minimum(np.arange(M) // K, N - 1)
    l_right, a_right, W = cost_expansion(cost, x_fine, plan.u[k_right], plan.x_ref[k_right], t)
    if agents is None:
        T, T_inv, lam = metric_coordinates(metric, W)
    else:
        T, T_inv, lam = agent_metric_coordinates(metric, W, agents.states)
    weights = np.full(M, h)
    weights[[0, -1]] = 0.5 * h
    boundary = np.arange(1, N) * K
    l_left, a_left, _ = cost_expansion(cost, x_fine[boundary], plan.u[np.arange(N - 1)],
                                       plan.x_ref[np.arange(N - 1)], t[boundary])
    coef = 0.5 * h * (a_left - a_right[boundary]) @ T_inv
    switch = np.any(coef != 0.0, axis=1)
    return {"T": T, "T_inv": T_inv, "lam": lam, "b": a_right @ T_inv, "weights": weights,
            "boundary": boundary[switch], "boundary_coef": coef[switch], "running_nominal": l_right,
            "running_fine": float(weights @ l_right + 0.5 * h * np.sum(l_left - l_right[boundary])),
            "terminal_nominal": float(cost.terminal_cost(x_fine[-1][:, None])[0])}
