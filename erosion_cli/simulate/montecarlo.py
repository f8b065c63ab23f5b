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

Paths are simulated in chunks of columns; a chunk's result holds counters and
streaming sums only (plus a few recorded paths), so memory does not grow with
the number of paths. Chunk ``c`` draws from its own generator seeded by
``SeedSequence(seed).spawn(...)[c]``, so results do not depend on how chunks
are spread over worker processes.
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing
import os
import pickle
import queue
import signal
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, Iterator

import casadi as ca
import numpy as np

from .bridge import BridgeSet, bridge_sets, tube_crossing
from ..model.cost import CostModel
from ..geometry.sets import Obstacle, Workspace, every_set
from ..model.integrate import replay_closed_loop
from ..model.models import CasadiOps, ClosedLoop, NumpyOps, make_closed_loop
from .workers import IN_PROCESS, WorkerStartError, check_guard, start_mode, worker_failure

if TYPE_CHECKING:  # worker processes only simulate: they need neither the OCP nor scipy
    from ..tube.agents import AgentTubes
    from ..ocp.solver import Plan

EXACT_OU = "exact-ou"
EULER_MARUYAMA = "euler-maruyama"
SAMPLERS = (EXACT_OU, EULER_MARUYAMA)

#: numpy bit generator of every chunk. SFC64 draws normals about 1.4x faster than PCG64 here. Its state
#: holds a 64-bit counter, so streams started from distinct SeedSequence children cannot overlap for at
#: least 2^64 draws (numpy's SFC64 notes); a chunk draws fewer than 2^40.
BIT_GENERATOR = np.random.SFC64

#: Fine steps simulated between two rounds of checks (keeps the working set in cache).
BLOCK_STEPS = 8

#: Relative safety factor of the screening thresholds against rounding.
_SCREEN_SLACK = 1e-9

#: Margin of the screen for the crossing estimate, in standard deviations ``σ √h`` of one step: a
#: path-step whose two ends stay farther than that (plus half the nominal step) from every set and from
#: the tube's boundary is not evaluated; under the bridge approximation it would contribute about
#: ``exp(−2 · 10²)`` along any direction.
BRIDGE_SIGMAS = 10.0

#: How the applied input is checked: not at all, as ``w_nominal + K_e (X − x)`` with a constant
#: ``K_e = ∂w/∂x`` (screened like the obstacles), or by evaluating the law on every path.
APPLIED_NONE, APPLIED_AFFINE, APPLIED_LAW = "none", "affine", "law"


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


def prepare_simulation(
    loop: ClosedLoop,
    plan: Plan,
    cost: CostModel,
    obstacles: list[Obstacle],
    workspace: Workspace | None,
    metric: np.ndarray,
    radius: Callable[[np.ndarray], np.ndarray],
    substeps: int,
    rk4_steps: int = 1,
    sampler: str | None = None,
    applied_limits: tuple[np.ndarray, np.ndarray] | None = None,
    agents: AgentTubes | None = None,
) -> Simulation:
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
    T, T_inv = c["T"], c["T_inv"]
    tube_noise = (T @ loop.noise) @ (T @ loop.noise).T
    sets = every_set(obstacles, workspace)
    bridge = bridge_sets(sets, loop.noise)
    applied = _applied_checks(loop, x_fine, plan, K, T_inv, applied_limits)
    if agents is None:
        r = np.asarray(radius(t), dtype=float)
        radius2, agent_rows = r * r, None
        threshold = _screen_threshold(x_fine, t, r, h, tube_noise, metric, sets, bridge, applied)
    else:
        radius2, threshold = _agent_screen(agents, t, x_fine, h, tube_noise, sets, bridge, applied)
        agent_rows = _agent_rows(agents, loop.n)
    F, noise_step = _sampler_step(loop, sampler, h, T, T_inv)
    loop_spec = (loop.model, loop.feedback, loop.state_names, loop.input_names, loop.noise, loop.parameters)
    return Simulation(
        sampler=sampler, h=h, substeps=K, t=t, x_fine=x_fine, **c,
        radius2=radius2, threshold=threshold, obstacles=list(obstacles), workspace=workspace, cost=cost,
        F=F, noise_step=noise_step, loop_spec=loop_spec,
        u=np.asarray(plan.u, float), x_ref=np.asarray(plan.x_ref, float),
        bridge=bridge, tube_noise=tube_noise, **applied, agent_rows=agent_rows,
    )


def _agent_rows(agents: AgentTubes, n: int) -> np.ndarray:
    """Indicator (k, n) of each agent's states."""
    rows = np.zeros((agents.k, n))
    for a, members in enumerate(agents.states):
        rows[a, list(members)] = 1.0
    return rows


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


def _nominal_clearance(o, b_set: BridgeSet, x_fine: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, float]:
    """The nominal's distance to a set at each grid time (M,), ≥ 0, and its largest step in the set's frame.

    A set that moves is met where it is at each time, and its frame moves with it: the step is
    that of ``C x − o(t)``.
    """
    clearance = np.maximum(o.distance(x_fine[:, list(o.axes)].T, t), 0.0)
    Z = x_fine @ b_set.C.T
    if b_set.motion is not None:
        Z = Z - b_set.motion.offset(t).T
    return clearance, float(np.linalg.norm(np.diff(Z, axis=0), axis=1).max(initial=0.0))


def _screen_threshold(x_fine: np.ndarray, t: np.ndarray, r: np.ndarray, h: float, tube_noise: np.ndarray,
                      metric: np.ndarray, sets: list, bridge: list[BridgeSet], applied: dict) -> np.ndarray:
    """The screening threshold (M,) on ``‖e‖_P²``: below it a path is inside the tube and reaches no set.

    Each margin keeps BRIDGE_SIGMAS one-step standard deviations (plus half a nominal step) for the
    crossing estimate between grid times. Each set's distance is 1-Lipschitz in its own coordinates C,
    so a path can only reach the set once ``‖C e‖ ≤ sqrt(λmax(C P⁻¹ Cᵀ)) ‖e‖_P`` exceeds the clearance;
    with affine applied-input limits, ``|Δw_i| ≤ ‖(K_e T⁻¹)_i‖ ‖y‖`` bounds each input's move.
    """
    from ..tube.radius import erosion_scale  # not in the workers, which only simulate (scipy.optimize)

    tube_margin = BRIDGE_SIGMAS * math.sqrt(h * max(float(np.linalg.eigvalsh(tube_noise).max()), 0.0))
    threshold = _squared_margin(r, tube_margin + 0.5 * float(np.abs(np.diff(r)).max(initial=0.0)), 1.0)
    for o, b_set in zip(sets, bridge):
        clearance, step = _nominal_clearance(o, b_set, x_fine, t)
        margin = BRIDGE_SIGMAS * b_set.sigma_max * math.sqrt(h) + 0.5 * step
        threshold = np.minimum(threshold, _squared_margin(clearance, margin, erosion_scale(metric, b_set.C)))
    if applied["applied_mode"] == APPLIED_AFFINE:
        room = np.minimum(-applied["applied_low"], applied["applied_high"])  # (M, p)
        scale = np.linalg.norm(applied["applied_gain"], axis=1)
        for i in range(room.shape[1]):
            threshold = np.minimum(threshold, _squared_margin(room[:, i], 0.0, scale[i]))
    return threshold


def _agent_screen(agents: AgentTubes, t: np.ndarray, x_fine: np.ndarray, h: float, tube_noise: np.ndarray,
                  sets: list, bridge: list[BridgeSet], applied: dict) -> tuple[np.ndarray, np.ndarray]:
    """Squared per-agent radii and screening thresholds, both (M, k), for per-agent tubes.

    A path is checked exactly on a block once some agent's ``q_a = ‖e_a‖²_{P_a}``
    reaches its threshold. Below every threshold each agent is inside its tube
    (with the crossing margin), and no set is reachable: a set with per-agent
    scales ``s_a`` (the extent of agent a's unit P_a-ball in its coordinates C)
    moves by ``‖C e‖ ≤ Σ_a s_a sqrt(q_a)``, which stays below its clearance when
    every agent it reads has ``sqrt(q_a) < (clearance − margin)/Σ_b s_b``; the
    same for an applied input, ``|Δw_i| ≤ Σ_a ‖(K_e T⁻¹)_{i,a}‖ sqrt(q_a)``.
    """
    tube_margin = BRIDGE_SIGMAS * math.sqrt(h * max(float(np.linalg.eigvalsh(tube_noise).max()), 0.0))
    r = agents.radius(t).T  # (M, k)
    step_r = np.abs(np.diff(r, axis=0)).max(axis=0, initial=0.0)  # (k,)
    threshold = np.column_stack([_squared_margin(r[:, a], tube_margin + 0.5 * float(step_r[a]), 1.0)
                                 for a in range(agents.k)])
    for o, b_set in zip(sets, bridge):
        clearance, step = _nominal_clearance(o, b_set, x_fine, t)
        margin = BRIDGE_SIGMAS * b_set.sigma_max * math.sqrt(h) + 0.5 * step
        scales = agents.extents(b_set.C)
        limit = _squared_margin(clearance, margin, float(scales.sum()))
        for a in np.flatnonzero(scales):
            threshold[:, a] = np.minimum(threshold[:, a], limit)
    if applied["applied_mode"] == APPLIED_AFFINE:
        room = np.minimum(-applied["applied_low"], applied["applied_high"])  # (M, p)
        gain = applied["applied_gain"]
        for i in range(room.shape[1]):
            parts = np.array([np.linalg.norm(gain[i, list(members)]) for members in agents.states])
            limit = _squared_margin(room[:, i], 0.0, float(parts.sum()))
            for a in np.flatnonzero(parts):
                threshold[:, a] = np.minimum(threshold[:, a], limit)
    return r * r, threshold


def _squared_margin(room: np.ndarray, margin: float, scale: float) -> np.ndarray:
    """``((room − margin)/scale)²`` where positive, 0 elsewhere, shrunk by the rounding slack; inf for scale 0."""
    left = np.asarray(room, float) - margin
    with np.errstate(divide="ignore"):
        value = np.where(left > 0.0, (left / scale) ** 2 if scale > 0 else np.inf, 0.0)
    return value * (1.0 - _SCREEN_SLACK)


def applied_jacobian(loop: ClosedLoop) -> np.ndarray | None:
    """``K_e = ∂w/∂x`` (p, n) of the applied input when it is constant (the law is affine in x), else None."""
    x, u, r = ca.SX.sym("x", loop.n), ca.SX.sym("u", loop.p), ca.SX.sym("r", loop.n)
    J = ca.jacobian(loop.applied(x, u, r, CasadiOps), x)
    if ca.depends_on(J, ca.vertcat(x, u, r)):
        return None
    return np.asarray(ca.evalf(J), float).reshape(loop.p, loop.n)


def _applied_checks(loop: ClosedLoop, x_fine: np.ndarray, plan: Plan, K: int, T_inv: np.ndarray,
                    limits: tuple[np.ndarray, np.ndarray] | None) -> dict:
    """The ``applied_*`` fields of :class:`Simulation`.

    With an affine law, the deviation of the applied input from its nominal
    value is ``K_e e = (K_e T⁻¹) y``; at grid time j it must stay in
    ``[lower − w_nom, upper − w_nom]`` for the nominal ``w_nom`` under the
    input of every interval that contains t_j (two at a switch).
    """
    p = loop.p
    none = {"applied_mode": APPLIED_NONE, "applied_lower": np.full(p, -np.inf), "applied_upper": np.full(p, np.inf),
            "applied_gain": None, "applied_low": None, "applied_high": None}
    if limits is None:
        return none
    lower, upper = (np.asarray(v, float).reshape(p) for v in limits)
    if not (np.isfinite(lower).any() or np.isfinite(upper).any()):
        return none
    gain = applied_jacobian(loop)
    if gain is None:
        return none | {"applied_mode": APPLIED_LAW, "applied_lower": lower, "applied_upper": upper}
    N, M = plan.u.shape[0], x_fine.shape[0]
    low, high = np.full((M, p), -np.inf), np.full((M, p), np.inf)
    for k, nodes in ((np.minimum(np.arange(M) // K, N - 1), np.arange(M)),   # the interval starting at t_j
                     (np.arange(N - 1), np.arange(1, N) * K)):               # the one ending at a switch
        w = np.asarray(loop.applied(x_fine[nodes].T, plan.u[k].T, plan.x_ref[k].T, NumpyOps), float)
        w = np.broadcast_to(w, (p, nodes.size)).T
        low[nodes] = np.maximum(low[nodes], lower - w)
        high[nodes] = np.minimum(high[nodes], upper - w)
    return {"applied_mode": APPLIED_AFFINE, "applied_lower": lower, "applied_upper": upper,
            "applied_gain": gain @ T_inv, "applied_low": low, "applied_high": high}


# ------------------------------------------------------------------ chunk results
@dataclass(frozen=True)
class ChunkResult:
    """Counters and streaming sums over a set of paths (one chunk, or merged chunks).

    Attributes
    ----------
    paths : int
    collisions : int
        Paths that entered an obstacle or left the workspace at a grid node.
    tube_exits : int
        Paths with ``‖X_t − x_t‖_P > r_P(t)`` at a grid node.
    first_collision_times : ndarray, shape (collisions,)
        First grid time in an obstacle (or outside the workspace) per colliding path, seconds.
    sum_d, sum_d2 : ndarray, shape (M,)
        ``Σ_paths d`` and ``Σ_paths d²`` with ``d = ℓ(X_t) − ℓ(x_t)``.
    cost_sum, cost_sum2 : float
        ``Σ_paths (J − J_fine)`` and its square sum, J the path's cost.
    terminal_sum : ndarray, shape (n,)
        ``Σ_paths (X_T − x_T)``.
    terminal_outer : ndarray, shape (n, n)
        ``Σ_paths (X_T − x_T)(X_T − x_T)ᵀ``.
    sample_paths : ndarray, shape (k, M, n)
        Recorded paths.
    sample_costs : ndarray, shape (k,)
        Their costs J.
    screened : int
        Path-blocks that needed an exact check (a diagnostic of the screening).
    applied_violations : int
        Paths whose applied input left its limits at some grid time.
    collision_bridge, tube_exit_bridge : float
        Estimated number of paths, among those without a collision (tube exit)
        at the grid times, that have one between grid times: the sum over
        those paths of ``1 − Π_steps (1 − p)``, p the bridge crossing estimate
        of a step (summed over the sets for collisions).
    peak_rss_mib : float
        Largest peak resident memory of the processes that simulated the paths, MiB
        (NaN where the platform does not report it).
    """

    paths: int
    collisions: int
    tube_exits: int
    first_collision_times: np.ndarray
    sum_d: np.ndarray
    sum_d2: np.ndarray
    cost_sum: float
    cost_sum2: float
    terminal_sum: np.ndarray
    terminal_outer: np.ndarray
    sample_paths: np.ndarray
    sample_costs: np.ndarray
    screened: int
    applied_violations: int
    collision_bridge: float
    tube_exit_bridge: float
    peak_rss_mib: float


def peak_rss_mib() -> float:
    """Peak resident memory of this process since it started its program, MiB (NaN if unknown).

    Linux: ``VmHWM`` of ``/proc/self/status``, which belongs to the current
    program (``getrusage`` would also count the parent's pages that a spawned
    child shares between fork and exec). Elsewhere: ``getrusage``.
    """
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0  # kB
    except OSError:
        pass
    try:
        import resource
    except ImportError:  # Windows
        return math.nan
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / 2**20 if sys.platform == "darwin" else peak / 2**10  # bytes on macOS, KiB elsewhere


def merge(results: list[ChunkResult]) -> ChunkResult:
    """Combine chunk results, in the given order (deterministic sums)."""
    if not results:
        raise ValueError("nothing to merge")
    return ChunkResult(
        paths=sum(r.paths for r in results),
        collisions=sum(r.collisions for r in results),
        tube_exits=sum(r.tube_exits for r in results),
        first_collision_times=np.concatenate([r.first_collision_times for r in results]),
        sum_d=np.sum([r.sum_d for r in results], axis=0),
        sum_d2=np.sum([r.sum_d2 for r in results], axis=0),
        cost_sum=float(sum(r.cost_sum for r in results)),
        cost_sum2=float(sum(r.cost_sum2 for r in results)),
        terminal_sum=np.sum([r.terminal_sum for r in results], axis=0),
        terminal_outer=np.sum([r.terminal_outer for r in results], axis=0),
        sample_paths=np.concatenate([r.sample_paths for r in results]),
        sample_costs=np.concatenate([r.sample_costs for r in results]),
        screened=sum(r.screened for r in results),
        applied_violations=sum(r.applied_violations for r in results),
        collision_bridge=float(sum(r.collision_bridge for r in results)),
        tube_exit_bridge=float(sum(r.tube_exit_bridge for r in results)),
        peak_rss_mib=max(r.peak_rss_mib for r in results),
    )


class _Accumulator:
    """Checks and sums over blocks of fine steps for one chunk of paths."""

    def __init__(self, sim: Simulation, paths: int, sample_columns: np.ndarray) -> None:
        self.sim = sim
        B, n = BLOCK_STEPS, sim.n
        self.G = np.vstack([np.ones(n), sim.lam])  # rows: ‖y‖², Σ λ y²
        if sim.agent_rows is not None:  # and ‖e_a‖²_{P_a} of every agent
            self.G = np.vstack([self.G, sim.agent_rows])
        self.squares = np.empty((B, n, paths))
        self.forms = np.empty((B, self.G.shape[0], paths))
        # ‖y‖² (one joint tube) or every ‖e_a‖²_{P_a} (k, paths) at the node before the block (y = 0 at t = 0)
        self.q_last = np.zeros(paths) if sim.agent_rows is None else np.zeros((sim.agent_rows.shape[0], paths))
        self.sum_d = np.zeros(sim.t.size)
        self.sum_d2 = np.zeros(sim.t.size)
        self.cost = np.zeros(paths)
        self.exited = np.zeros(paths, dtype=bool)
        self.collided = np.zeros(paths, dtype=bool)
        self.first_hit = np.full(paths, np.nan)
        self.applied_bad = np.zeros(paths, dtype=bool)
        self.collision_clear = np.zeros(paths)  # log P(no crossing between grid times | grid values)
        self.tube_clear = np.zeros(paths)
        self.law = sim.law() if sim.applied_mode == APPLIED_LAW else None
        self.columns = np.asarray(sample_columns, dtype=np.intp)
        self.samples = np.empty((self.columns.size, sim.t.size, n))
        self.samples[:, 0, :] = sim.x_fine[0]
        self.screened = 0
        x0 = sim.x_fine[0][None, :, None]
        if self._hits(x0, sim.t[:1])[0, 0]:
            self.collided[:] = True
            self.first_hit[:] = sim.t[0]
        if sim.applied_mode == APPLIED_AFFINE:
            self.applied_bad[:] = bool(np.any((sim.applied_low[0] > 0.0) | (sim.applied_high[0] < 0.0)))
        elif sim.applied_mode == APPLIED_LAW:
            self._check_law(0, x0)

    def _hits(self, X: np.ndarray, times: np.ndarray) -> np.ndarray:
        """In an obstacle (where it is at each time) or outside the workspace, (B, k) for states X (B, n, k)
        at grid times ``times`` (B,)."""
        B, _, k = X.shape
        hit = np.zeros((B, k), dtype=bool)
        at = np.repeat(times, k)
        for o in every_set(self.sim.obstacles, self.sim.workspace):
            z = X[:, list(o.axes), :].transpose(1, 0, 2).reshape(len(o.axes), B * k)
            hit |= (o.distance(z, at) < 0.0).reshape(B, k)
        return hit

    def _check_law(self, first: int, X: np.ndarray, cols: np.ndarray | slice = slice(None)) -> None:
        """Evaluate the applied input at nodes ``first, first+1, …`` of states X (nb, n, k), both sides of a switch."""
        sim, K, N = self.sim, self.sim.substeps, self.sim.u.shape[0]
        lo, hi = sim.applied_lower[:, None], sim.applied_upper[:, None]
        for j in range(X.shape[0]):
            node = first + j
            intervals = {min(node // K, N - 1)} | ({node // K - 1} if node % K == 0 and 0 < node < N * K else set())
            for k in intervals:
                w = self.law(X[j], sim.u[k][:, None], sim.x_ref[k][:, None])
                self.applied_bad[cols] |= np.any((w < lo) | (w > hi), axis=0)

    def block(self, i0: int, nb: int, Y: np.ndarray, lin: np.ndarray, X: np.ndarray | None = None) -> None:
        """Account for nodes ``i0+1 … i0+nb``.

        Parameters
        ----------
        i0 : int
            Node before the block.
        nb : int
            Nodes in the block.
        Y : ndarray, shape (nb + 1, n, paths)
            Deviations in metric coordinates at nodes ``i0 … i0+nb`` (the node
            before the block first: the crossing estimate needs both ends of a step).
        lin : ndarray, shape (nb, paths)
            ``bᵀ y`` at nodes ``i0+1 … i0+nb``.
        X : ndarray, shape (nb + 1, n, paths), optional
            The states at the same nodes, when the sampler has them.
        """
        sim, nodes = self.sim, slice(i0 + 1, i0 + nb + 1)
        S = np.square(Y[1:], out=self.squares[:nb])
        forms = np.matmul(self.G, S, out=self.forms[:nb])
        q, d = forms[:, 0], forms[:, 1]
        if sim.agent_rows is not None:  # per-agent tubes: each agent against its own threshold
            q = forms[:, 2:]  # (nb, k, paths)
            reach = np.maximum(q.max(axis=0), self.q_last, out=self.q_last)
            flagged = np.flatnonzero((reach >= sim.threshold[i0:i0 + nb + 1].min(axis=0)[:, None]).any(axis=0))
        else:
            reach = np.maximum(q.max(axis=0), self.q_last, out=self.q_last)
            flagged = np.flatnonzero(reach >= sim.threshold[i0:i0 + nb + 1].min())
        self.q_last[:] = q[nb - 1]
        if flagged.size:
            self._exact(i0, nb, Y, q, flagged, X)
        if self.law is not None:
            self._check_law(i0 + 1, X[1:] if X is not None else self._states(i0, Y)[1:])
        d += lin  # d = ℓ(X) − ℓ(x) = bᵀy + Σ λ y²
        self.sum_d[nodes] += d.sum(axis=1)
        self.sum_d2[nodes] += np.einsum("bc,bc->b", d, d)
        self.cost += sim.weights[nodes] @ d
        lo, hi = np.searchsorted(sim.boundary, [i0 + 1, i0 + nb + 1])
        for coef, node in zip(sim.boundary_coef[lo:hi], sim.boundary[lo:hi]):
            self.cost += coef @ Y[node - i0]
        if self.columns.size:
            Xs = sim.x_fine[nodes, :, None] + np.matmul(sim.T_inv, Y[1:, :, self.columns])
            self.samples[:, nodes, :] = Xs.transpose(2, 0, 1)

    def _states(self, i0: int, Y: np.ndarray, cols: np.ndarray | slice = slice(None)) -> np.ndarray:
        """States X = x + T⁻¹ y (nb + 1, n, k) at nodes ``i0 …`` of paths ``cols``."""
        return self.sim.x_fine[i0:i0 + Y.shape[0], :, None] + np.matmul(self.sim.T_inv, Y[:, :, cols])

    def _exact(self, i0: int, nb: int, Y: np.ndarray, q: np.ndarray, cols: np.ndarray,
               X: np.ndarray | None) -> None:
        """Exact tube, obstacle and applied-input checks of paths ``cols`` on a block, and the crossing estimate."""
        sim, nodes = self.sim, slice(i0 + 1, i0 + nb + 1)
        self.screened += cols.size
        # q (nb, paths) against r² (nb,), or per agent (nb, k, paths) against (nb, k): any node, any agent.
        self.exited[cols] |= (q[..., cols] > sim.radius2[nodes][..., None]).reshape(-1, cols.size).any(axis=0)
        Xc = X[:, :, cols] if X is not None else self._states(i0, Y, cols)
        hit = self._hits(Xc[1:], sim.t[nodes])
        new = hit.any(axis=0) & ~self.collided[cols]
        if new.any():
            first = np.argmax(hit[:, new], axis=0)
            self.collided[cols[new]] = True
            self.first_hit[cols[new]] = sim.t[i0 + 1 + first]
        if sim.applied_mode == APPLIED_AFFINE:
            dw = np.matmul(sim.applied_gain, Y[1:, :, cols])  # (nb, p, k)
            out = (dw < sim.applied_low[nodes, :, None]) | (dw > sim.applied_high[nodes, :, None])
            self.applied_bad[cols] |= out.any(axis=(0, 1))
        self._bridge(i0, nb, Y[:, :, cols], Xc, cols)

    def _bridge(self, i0: int, nb: int, Y: np.ndarray, X: np.ndarray, cols: np.ndarray) -> None:
        """Add the crossing estimates of the steps ``i0 → i0+1 … → i0+nb`` of paths ``cols``."""
        sim, k = self.sim, cols.size
        n = sim.n

        def ends(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # (n, nb k) each: the two ends of every step
            return (A[:-1].transpose(1, 0, 2).reshape(n, nb * k), A[1:].transpose(1, 0, 2).reshape(n, nb * k))

        # Given the grid values the bridges of different steps are independent (X is Markov): a path
        # misses none with probability Π_steps (1 − p_step); within a step the sets are combined by Boole.
        X0, X1 = ends(X)
        t0, t1 = np.repeat(sim.t[i0:i0 + nb], k), np.repeat(sim.t[i0 + 1:i0 + nb + 1], k)
        p = np.zeros(nb * k)
        for b_set in sim.bridge:
            p += b_set.crossing(X0, X1, sim.h, t0, t1)
        r = np.sqrt(sim.radius2[i0:i0 + nb + 1])
        Y0, Y1 = ends(Y)
        if sim.agent_rows is None:
            pt = tube_crossing(Y0, Y1, np.repeat(r[:-1], k), np.repeat(r[1:], k), sim.tube_noise, sim.h)
        else:  # any agent's tube, combined by Boole within a step like the sets
            pt = np.zeros(nb * k)
            for a, row in enumerate(sim.agent_rows):
                m = np.flatnonzero(row)
                pt += tube_crossing(Y0[m], Y1[m], np.repeat(r[:-1, a], k), np.repeat(r[1:, a], k),
                                    sim.tube_noise[np.ix_(m, m)], sim.h)
        with np.errstate(divide="ignore"):  # p = 1: log 0 = −inf, the path is missed for sure
            self.collision_clear[cols] += np.log1p(-np.minimum(p, 1.0)).reshape(nb, k).sum(axis=0)
            self.tube_clear[cols] += np.log1p(-np.minimum(pt, 1.0)).reshape(nb, k).sum(axis=0)

    def finish(self, y_final: np.ndarray) -> ChunkResult:
        """Add the terminal cost from the final deviations y (n, paths) and summarise."""
        sim = self.sim
        e = sim.T_inv @ y_final
        terminal = sim.cost.terminal_cost(sim.x_fine[-1][:, None] + e)
        cost = self.cost + (terminal - sim.terminal_nominal)
        return ChunkResult(
            paths=cost.size,
            collisions=int(self.collided.sum()),
            tube_exits=int(self.exited.sum()),
            first_collision_times=self.first_hit[self.collided],
            sum_d=self.sum_d,
            sum_d2=self.sum_d2,
            cost_sum=float(cost.sum()),
            cost_sum2=float(cost @ cost),
            terminal_sum=e.sum(axis=1),
            terminal_outer=e @ e.T,
            sample_paths=self.samples,
            sample_costs=cost[self.columns] + sim.cost_fine,
            screened=self.screened,
            applied_violations=int(self.applied_bad.sum()),
            collision_bridge=float(-np.expm1(self.collision_clear[~self.collided]).sum()),
            tube_exit_bridge=float(-np.expm1(self.tube_clear[~self.exited]).sum()),
            peak_rss_mib=peak_rss_mib(),
        )


def _run_exact_ou(sim: Simulation, rng: np.random.Generator, acc: _Accumulator, paths: int) -> np.ndarray:
    """Exact OU steps in metric coordinates; returns the final deviations y (n, paths).

    Buffer row layout per node: ``[bᵀy ; y (n rows) ; ξ (r rows)]``, so one
    matrix product ``[b_{i+1}ᵀ F ; F] @ [y_i ; ξ_i]`` writes ``[bᵀy ; y]`` of
    the next node without temporaries.
    """
    n, r, B = sim.n, sim.noise_dim, BLOCK_STEPS
    buf = np.zeros((B + 1, 1 + n + r, paths))
    step = np.empty((B, 1 + n, n + r))
    step[:, 1:, :] = sim.F
    for i0 in range(0, sim.steps, B):
        nb = min(B, sim.steps - i0)
        step[:nb, 0, :] = sim.b[i0 + 1:i0 + nb + 1] @ sim.F
        for j in range(nb):
            rng.standard_normal(out=buf[j, 1 + n:])
            np.matmul(step[j], buf[j, 1:], out=buf[j + 1, :1 + n])
        acc.block(i0, nb, buf[:nb + 1, 1:1 + n], buf[1:nb + 1, 0])
        buf[0, 1:1 + n] = buf[nb, 1:1 + n]
    return buf[0, 1:1 + n].copy()


def _run_euler(sim: Simulation, rng: np.random.Generator, acc: _Accumulator, paths: int) -> np.ndarray:
    """Euler–Maruyama steps of X; returns the final deviations y (n, paths).

    The normals of a block of steps are drawn in one call and turned into the
    noise increments ``√h g ξ`` by one batched product (the stream is the one
    per-step draws would give); each step then adds the drift.
    """
    n, B, K = sim.n, BLOCK_STEPS, sim.substeps
    f = sim.drift()
    u, r = sim.u[:, :, None], sim.x_ref[:, :, None]
    Tx = sim.x_fine @ sim.T.T  # T x on the fine grid, (M, n)
    X = np.empty((B + 1, n, paths))
    X[0] = sim.x_fine[0][:, None]
    xi = np.empty((B, sim.noise_dim, paths))
    Y = np.zeros((B + 1, n, paths))
    lin = np.empty((B, paths))
    for i0 in range(0, sim.steps, B):
        nb = min(B, sim.steps - i0)
        rng.standard_normal(out=xi[:nb])
        np.matmul(sim.noise_step, xi[:nb], out=X[1:nb + 1])
        for j in range(nb):
            k = (i0 + j) // K
            X[j + 1] += X[j]
            X[j + 1] += sim.h * f(X[j], u[k], r[k])
        nodes = slice(i0 + 1, i0 + nb + 1)
        np.matmul(sim.T, X[1:nb + 1], out=Y[1:nb + 1])
        Y[1:nb + 1] -= Tx[nodes, :, None]
        np.einsum("bn,bnc->bc", sim.b[nodes], Y[1:nb + 1], out=lin[:nb])
        acc.block(i0, nb, Y[:nb + 1], lin[:nb], X[:nb + 1])
        X[0] = X[nb]
        Y[0] = Y[nb]
    return Y[0].copy()


def chunk_generator(seed: np.random.SeedSequence) -> np.random.Generator:
    """The generator of one chunk: :data:`BIT_GENERATOR` seeded by the chunk's ``SeedSequence`` child."""
    return np.random.Generator(BIT_GENERATOR(seed))


def simulate_chunk(sim: Simulation, paths: int, seed: np.random.SeedSequence,
                   sample_columns: np.ndarray | None = None) -> ChunkResult:
    """Simulate ``paths`` independent paths with the generator seeded by ``seed``.

    Parameters
    ----------
    sim : Simulation
    paths : int
        Number of paths (columns), ≥ 1.
    seed : SeedSequence
        Seeds this chunk's generator (:func:`chunk_generator`).
    sample_columns : ndarray of int, shape (k,), optional
        Columns whose full paths are recorded (none by default).
    """
    rng = chunk_generator(seed)
    acc = _Accumulator(sim, paths, np.empty(0, np.intp) if sample_columns is None else sample_columns)
    run = _run_exact_ou if sim.sampler == EXACT_OU else _run_euler
    return acc.finish(run(sim, rng, acc, paths))


# ------------------------------------------------------------------- many chunks
@dataclass(frozen=True)
class ChunkPlan:
    """How the paths are split: chunk sizes, seeds and recorded columns.

    Attributes
    ----------
    sizes : list of int
        Paths per chunk (all ``chunk_size`` but the last).
    seeds : list of SeedSequence
        ``SeedSequence(seed).spawn(len(sizes) + 1)[:-1]``.
    columns : list of ndarray
        Recorded columns per chunk; the recorded paths are a uniform random
        subset of all paths drawn with the last spawned seed.
    """

    sizes: list[int]
    seeds: list[np.random.SeedSequence]
    columns: list[np.ndarray]


def plan_chunks(paths: int, seed: int, chunk_size: int, samples: int) -> ChunkPlan:
    """Split ``paths`` into fixed-size chunks with independent seeds."""
    if paths < 1 or chunk_size < 1:
        raise ValueError("need paths >= 1 and chunk_size >= 1")
    count = -(-paths // chunk_size)
    sizes = [chunk_size] * (count - 1) + [paths - chunk_size * (count - 1)]
    children = np.random.SeedSequence(seed).spawn(count + 1)
    picked = np.sort(np.random.default_rng(children[-1]).choice(paths, size=min(samples, paths), replace=False))
    starts = np.arange(count) * chunk_size
    columns = [picked[(picked >= s) & (picked < s + size)] - s for s, size in zip(starts, sizes)]
    return ChunkPlan(sizes, children[:-1], columns)


#: Seconds allowed for every worker process to start (interpreter, imports, the simulation loaded) before
#: the run is stopped: far above the 1-3 s it takes, even on a loaded machine.
STARTUP_TIMEOUT_S = 60.0

_WORKER: dict = {}


def _init_worker(sim_file: str, ready: "multiprocessing.queues.Queue") -> None:
    # Ctrl-C is handled by the parent, which cancels the pending chunks.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    with open(sim_file, "rb") as f:  # written by this run's parent (_shared_file), read once
        _WORKER["sim"] = pickle.load(f)
    ready.put(os.getpid())  # the start-up handshake the parent waits for


def _run_in_worker(paths: int, seed: np.random.SeedSequence, columns: np.ndarray) -> ChunkResult:
    return simulate_chunk(_WORKER["sim"], paths, seed, columns)


@contextlib.contextmanager
def _shared_file(sim: Simulation) -> Iterator[str]:
    """The pickled simulation in a private temporary file (removed at the end), for the workers to load.

    Handing it to a spawned worker as an argument would send it through the
    pipe the worker reads only after re-importing the main module; the parent
    blocks writing anything larger than the pipe's buffer, so a worker that
    dies before reading it (an unguarded script) would leave the parent
    waiting forever.
    """
    fd, name = tempfile.mkstemp(prefix="erosion-simulation-", suffix=".pickle")
    try:
        with os.fdopen(fd, "wb") as f:
            pickle.dump(sim, f, protocol=pickle.HIGHEST_PROTOCOL)
        yield name
    finally:
        os.unlink(name)


def usable_workers(workers: int) -> int:
    """``workers``, or 1 where spawned workers cannot re-import the main module (a notice says so).

    Raises
    ------
    InputError
        When the calling script's top-level code is not under the ``__main__``
        guard, so that every worker would re-run it (:func:`erosion_cli.simulate.workers.check_guard`).
    """
    if workers <= 1 or start_mode() == IN_PROCESS:
        return 1
    check_guard(workers)
    return workers


def _await_start(ready: "multiprocessing.queues.Queue", workers: int, futures: dict) -> None:
    """Wait until ``workers`` processes have loaded the simulation; stop at a failed chunk or the time limit.

    Raises
    ------
    BrokenProcessPool
        When a worker died (the pool fails every chunk).
    WorkerStartError
        When they have not all started within :data:`STARTUP_TIMEOUT_S` seconds.
    """
    deadline = time.monotonic() + STARTUP_TIMEOUT_S
    started = 0
    while started < workers:
        try:
            ready.get(timeout=0.1)
            started += 1
            continue
        except queue.Empty:
            pass
        for future in futures:
            if future.done() and not future.cancelled() and future.exception() is not None:
                future.result()
        if time.monotonic() > deadline:
            raise worker_failure(f"did not start within {STARTUP_TIMEOUT_S:g} s ({started} of {workers} "
                                 "ready)", starting=True)


@contextlib.contextmanager
def single_threaded_children() -> Iterator[None]:
    """Let processes started inside the block use one BLAS/OpenMP thread each.

    Worker processes already run in parallel; threaded BLAS inside each would
    oversubscribe the cores. The variables are read by the libraries when a
    child process loads them, so they are set only while workers start.
    """
    keys = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
    saved = {k: os.environ.get(k) for k in keys}
    os.environ.update({k: "1" for k in keys})
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@contextlib.contextmanager
def sigint_deferred() -> Iterator[None]:
    """Hold back SIGINT (Ctrl-C) inside the block; one that arrived is delivered when it ends.

    The workers are started while the chunks are submitted. A KeyboardInterrupt
    raised in the middle of starting one leaves a child that waits for the rest
    of its start-up data, and the pool's shutdown then waits for that child
    forever. With SIGINT held back, every child starts completely and the
    interrupt is raised just after, where the pool cancels the pending chunks.
    Without ``signal.pthread_sigmask`` (Windows) the block is unchanged.
    """
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def run_chunks(
    sim: Simulation,
    chunks: ChunkPlan,
    workers: int,
    progress: Callable[[int], None] | None = None,
) -> ChunkResult:
    """Simulate all chunks, in this process (``workers == 1``) or in worker processes.

    Workers are started with the ``spawn`` method (no fork of a process that
    may hold threads) and load the simulation once. Where they cannot start
    (:func:`usable_workers`) the chunks run in this process. Each worker
    reports when it has started; one that dies, or does not start within
    :data:`STARTUP_TIMEOUT_S`, stops the run with a
    :class:`~erosion_cli.simulate.workers.WorkerStartError` that says why. Results are
    merged in chunk order, each chunk from its own seed, so the counts and sums
    do not depend on ``workers``.

    Parameters
    ----------
    sim : Simulation
    chunks : ChunkPlan
    workers : int
        Processes, ≥ 1.
    progress : callable, optional
        Called with the number of paths of every finished chunk.

    Raises
    ------
    InputError
        From a script whose top-level code would be re-run by every worker (no ``__main__`` guard).
    WorkerStartError
        When worker processes die or do not start.
    """
    tasks = list(zip(chunks.sizes, chunks.seeds, chunks.columns))
    results: list[ChunkResult | None] = [None] * len(tasks)
    workers = usable_workers(max(1, min(workers, len(tasks))))
    if workers == 1:
        for c, task in enumerate(tasks):
            results[c] = simulate_chunk(sim, *task)
            if progress:
                progress(task[0])
        return merge(results)
    context = multiprocessing.get_context("spawn")
    ready = context.Queue()
    ours = set(multiprocessing.active_children())
    with _shared_file(sim) as sim_file, ProcessPoolExecutor(workers, mp_context=context, initializer=_init_worker,
                                                            initargs=(sim_file, ready)) as pool:
        futures = {}
        started = False
        try:
            with single_threaded_children(), sigint_deferred():
                for c, task in enumerate(tasks):
                    futures[pool.submit(_run_in_worker, *task)] = c
            _await_start(ready, workers, futures)
            started = True
            for future in as_completed(futures):
                c = futures[future]
                results[c] = future.result()
                if progress:
                    progress(tasks[c][0])
        except BrokenProcessPool as exc:
            raise worker_failure(f"died {'while simulating' if started else 'while starting'} ({exc})",
                                 starting=not started) from None
        except BaseException as exc:
            for future in futures:
                future.cancel()
            if isinstance(exc, WorkerStartError):  # alive but stuck: the pool's shutdown would wait for them
                for process in set(multiprocessing.active_children()) - ours:
                    process.terminate()
            raise
    return merge(results)
