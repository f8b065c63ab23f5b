"""Which paths of a Monte-Carlo chunk are checked exactly: screening thresholds and applied-input checks.

A path whose deviation stays below the threshold on ``‖e‖_P²`` (or each agent's) in a block of
steps is inside the tube and reaches no set there, so only the others are checked with the sets'
own distances (see :mod:`erosion_cli.simulate.montecarlo`). The thresholds keep a margin of
:data:`BRIDGE_SIGMAS` one-step standard deviations for the crossing estimate between grid times.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Callable

import casadi as ca
import numpy as np

from ..geometry.sets import ConstraintSet
from ..model.models import CasadiOps, ClosedLoop, NumpyOps
from .bridge import BridgeSet, bridge_sets

if TYPE_CHECKING:  # worker processes only simulate: they need neither the OCP nor scipy
    from ..ocp.solver import Plan
    from ..tube.agents import AgentTubes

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


def path_checks(loop: ClosedLoop, plan: Plan, x_fine: np.ndarray, t: np.ndarray, K: int, T: np.ndarray,
                T_inv: np.ndarray, metric: np.ndarray, radius: Callable[[np.ndarray], np.ndarray] | None,
                sets: list[ConstraintSet], applied_limits: tuple[np.ndarray, np.ndarray] | None,
                agents: AgentTubes | None) -> dict:
    """The check fields of a :class:`~erosion_cli.simulate.montecarlo.Simulation`: tube, sets, applied input.

    Parameters
    ----------
    loop : ClosedLoop
    plan : Plan
    x_fine : ndarray, shape (M, n)
        The deterministic closed loop on the fine grid.
    t : ndarray, shape (M,)
        Fine-grid times, seconds, ``K`` steps per control interval.
    T, T_inv : ndarray, shape (n, n)
        Metric coordinates ``y = T e``.
    metric : ndarray, shape (n, n)
        The tube's metric P.
    radius : callable or None
        ``r_P(t)``; None with ``agents`` (each agent's radius is its own).
    sets : list of ConstraintSet
        The obstacles, then the workspace.
    applied_limits : (ndarray, ndarray) or None
    agents : AgentTubes or None

    Returns
    -------
    dict
        The fields ``radius2``, ``threshold``, ``agent_rows``, ``bridge``, ``tube_noise`` and ``applied_*``.
    """
    h = float(plan.t[1] - plan.t[0]) / K
    tube_noise = (T @ loop.noise) @ (T @ loop.noise).T
    bridge = bridge_sets(sets, loop.noise)
    applied = applied_checks(loop, x_fine, plan, K, T_inv, applied_limits)
    if agents is None:
        r = np.asarray(radius(t), dtype=float)
        radius2, agent_rows = r * r, None
        threshold = screen_threshold(x_fine, t, r, h, tube_noise, metric, sets, bridge, applied)
    else:
        radius2, threshold = agent_screen(agents, t, x_fine, h, tube_noise, sets, bridge, applied)
        agent_rows = _agent_rows(agents, loop.n)
    return {"radius2": radius2, "threshold": threshold, "agent_rows": agent_rows, "bridge": bridge,
            "tube_noise": tube_noise, **applied}


def _agent_rows(agents: AgentTubes, n: int) -> np.ndarray:
    """Indicator (k, n) of each agent's states."""
    rows = np.zeros((agents.k, n))
    for a, members in enumerate(agents.states):
        rows[a, list(members)] = 1.0
    return rows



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


def screen_threshold(x_fine: np.ndarray, t: np.ndarray, r: np.ndarray, h: float, tube_noise: np.ndarray,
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


def agent_screen(agents: AgentTubes, t: np.ndarray, x_fine: np.ndarray, h: float, tube_noise: np.ndarray,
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


def applied_checks(loop: ClosedLoop, x_fine: np.ndarray, plan: Plan, K: int, T_inv: np.ndarray,
                    limits: tuple[np.ndarray, np.ndarray] | None) -> dict:
    """The ``applied_*`` fields of :class:`~erosion_cli.simulate.montecarlo.Simulation`.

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
