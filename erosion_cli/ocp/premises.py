"""Every premise of the guarantee, re-checked on an accepted plan independently of the solver (docs/theory.md §5.7).

The solver's word (its return status, its constraint values) is not evidence:
an acceptable-level exit of IPOPT allows a constraint violation of 10⁻², and
the optimal control problem's constraints are evaluated on RK4 nodes. After a
solve the plan (``x_0``, the held u and ``x_ref``) is replayed on the witness's
fine grid (:func:`erosion_cli.ocp.clearance.witness_path`, the same replay) and each premise the
tube's statement rests on is measured there, from the tube's own extent:

* **region** (when the rate holds over a region): the tube ``x(t) ± extent(t)``
  inside the state box, the held input inside the input box and the tracking
  error ``x_ref − x(t) ± extent(t)`` inside the error box;
* **input bounds**: the held input within ``inputs.lower``/``inputs.upper``;
* **applied limits**: the nominal applied input ``law(x(t), u, x_ref)`` ± the
  tube's deviation of it within ``inputs.applied``;
* **terminal equality**: ``|x(T) − goal|`` of the replayed path within
  :data:`TERMINAL_TOLERANCE` (relative to ``max(1, |goal|)``) in the components
  imposed by equality;
* **integration error**: the witness's clearance to every inflated set minus
  the error of the nodes and of the replay against a reference path. For a
  linear loop the replay is exact and the nodes' error is how far the solver
  left them from it (its equality gaps). For a nonlinear loop, whose nodes and
  replay are RK4 values, the reference is DOP853 at rtol :data:`REFERENCE_RTOL`,
  atol :data:`REFERENCE_ATOL` per interval (:func:`reference_path`): an
  estimate, an accurate integration and not a bound.

With IPOPT, :func:`erosion_cli.ocp.solver.solve` adds **screened pairs**: every pairwise
separation's node rule at every node (docs/theory.md §16.1), its margin the least
slack in the pair's coordinates, at the node's time.

Every margin is ``≥ 0`` exactly when its premise holds; no tolerance is allowed
except for the terminal equality (an equality cannot be met with a margin).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.sets import ConstraintSet
from ..model.models import ClosedLoop
from .problem import OcpProblem, TubeBounds

#: Allowed ``|x_N,i − goal_i| / max(1, |goal_i|)`` in the components imposed by equality.
TERMINAL_TOLERANCE = 1e-6

#: Tolerances of the reference integration of nonlinear loops (scipy's DOP853).
REFERENCE_RTOL = 1e-10
REFERENCE_ATOL = 1e-12

#: Premise keys, in the order they are checked and stored, with their wording.
LABELS = {
    "region_state": "the tube inside the region's state box",
    "region_input": "the held input inside the region's input box",
    "region_error": "the tracking error with the tube inside the region's error box",
    "input_bounds": "the held input within the input bounds",
    "applied_limits": "the applied input with the tube's deviation within the applied-input limits",
    "terminal_equality": "the terminal equality",
    "integration_error": "the clearance to the inflated sets after subtracting the nodes' and the replay's error",
    "screened_pairs": "every pair's separation rule at every node, its rows in the NLP or not",
}


@dataclass(frozen=True)
class PremiseCheck:
    """One premise, measured on the plan.

    Attributes
    ----------
    key : str
        One of :data:`LABELS`.
    margin : float
        The worst slack, in the units of ``where`` (states, inputs, or the set's coordinates);
        ``≥ 0`` exactly when the premise holds.
    where : str
        The state, input or set where it is attained.
    time : float
        When, seconds.
    estimate : bool
        Whether the margin rests on an estimate (the integration error).
    """

    key: str
    margin: float
    where: str
    time: float
    estimate: bool = False

    @property
    def passed(self) -> bool:
        """True when the premise holds (its margin is ≥ 0)."""
        return bool(self.margin >= 0.0)

    @property
    def label(self) -> str:
        return LABELS[self.key]


@dataclass(frozen=True)
class Premises:
    """What the post-check found on a plan.

    Attributes
    ----------
    checks : tuple of PremiseCheck
        The premises that apply to the problem, in the order of :data:`LABELS`.
    substeps : int
        Fine points per interval at which they were measured (the witness's grid).
    node_error : float
        Largest ``‖x̂(t_k) − x_k‖₂`` over the nodes, x̂ the reference path: for a linear loop (x̂ the exact
        replay) the solver's gaps, for a nonlinear one also RK4's error, an estimate.
    replay_error : float
        Largest ``‖x̂(t) − x_witness(t)‖₂`` over the fine grid (0 for a linear loop); an estimate.
    reference : str
        How the reference path was obtained.
    """

    checks: tuple[PremiseCheck, ...]
    substeps: int
    node_error: float
    replay_error: float
    reference: str

    @property
    def passed(self) -> bool:
        """True when every premise holds."""
        return all(c.passed for c in self.checks)

    @property
    def failed(self) -> tuple[PremiseCheck, ...]:
        return tuple(c for c in self.checks if not c.passed)

    def reason(self) -> str:
        """The failed premises with their margins, in words (empty when all hold)."""
        return "; ".join(f"{c.label} fails by {-c.margin:.3g} ({c.where} at t = {c.time:.3f} s)" for c in self.failed)


def reference_path(loop: ClosedLoop, t: np.ndarray, x0: np.ndarray, u: np.ndarray, x_ref: np.ndarray,
                   substeps: int) -> np.ndarray:
    """The closed loop from ``x0`` with the held inputs, by DOP853 interval by interval, at the fine grid.

    Parameters
    ----------
    loop : ClosedLoop
    t : ndarray, shape (N+1,)
        Node times, seconds (uniform).
    x0 : ndarray, shape (n,)
    u : ndarray, shape (N, p)
    x_ref : ndarray, shape (N, n)
    substeps : int
        Fine points per interval.

    Returns
    -------
    ndarray, shape (N * substeps + 1, n)
        States at ``t_0 + j h / substeps``, each interval started from the previous one's reference
        end state (not from the plan's node), at rtol :data:`REFERENCE_RTOL`, atol :data:`REFERENCE_ATOL`.
    """
    from scipy.integrate import solve_ivp

    N, n = u.shape[0], x0.size
    h = float(t[1] - t[0])
    out = np.empty((N * substeps + 1, n))
    out[0] = x = np.asarray(x0, float)
    fractions = np.arange(1, substeps + 1) / substeps
    for k in range(N):
        uk, rk = u[k][:, None], x_ref[k][:, None]
        times = t[0] + (k + fractions) * h
        solution = solve_ivp(lambda _, y: loop.f_numpy(y[:, None], uk, rk)[:, 0], (t[0] + k * h, times[-1]), x,
                             method="DOP853", rtol=REFERENCE_RTOL, atol=REFERENCE_ATOL, t_eval=times)
        if not solution.success:
            raise ArithmeticError(f"the reference integration failed on interval {k}: {solution.message}")
        out[k * substeps + 1:(k + 1) * substeps + 1] = solution.y.T
        x = solution.y[:, -1]
    return out


def _worst(slack: np.ndarray, times: np.ndarray, names: list[str]) -> tuple[float, str, float]:
    """Minimum of ``slack`` (M, c) with the column's name and the time of its row."""
    j, i = np.unravel_index(int(np.argmin(slack)), slack.shape)
    return float(slack[j, i]), names[i], float(times[j])


def _per_interval(values: np.ndarray, N: int, substeps: int) -> np.ndarray:
    """The fine points of each interval, both ends included: (N, substeps + 1, ...) of values (N·substeps + 1, ...)."""
    index = np.arange(N)[:, None] * substeps + np.arange(substeps + 1)[None, :]
    return values[index]


def _limit_checks(problem: OcpProblem, loop: ClosedLoop, plan_t: np.ndarray, plan_u: np.ndarray,
                  plan_x_ref: np.ndarray, bounds: TubeBounds, times: np.ndarray, x: np.ndarray) -> list[PremiseCheck]:
    """The region, input-bound, applied-limit and terminal premises of :func:`check_premises` (same arguments)."""
    N, n = plan_u.shape[0], loop.n
    substeps = (times.size - 1) // N
    checks: list[PremiseCheck] = []
    tx = _per_interval(times, N, substeps)                       # (N, s+1)
    xs = _per_interval(x, N, substeps)                           # (N, s+1, n)
    extent = _per_interval(np.asarray(bounds.states(times), float).T, N, substeps)  # (N, s+1, n)
    flat_t = tx.reshape(-1)
    names_x, names_u = list(loop.state_names), list(loop.input_names)
    held_u = np.broadcast_to(plan_u[:, None, :], xs.shape[:2] + (loop.p,))
    held_r = np.broadcast_to(plan_x_ref[:, None, :], xs.shape)
    region = problem.region
    if region is not None:
        slack = np.minimum(xs - extent - region.state_lower, region.state_upper - xs - extent)
        checks.append(PremiseCheck("region_state", *_worst(slack.reshape(-1, n), flat_t, names_x)))
        slack = np.minimum(plan_u - region.input_lower, region.input_upper - plan_u)
        checks.append(PremiseCheck("region_input", *_worst(slack, plan_t[:-1], names_u)))
        if loop.uses_reference and region.error_lower is not None:
            e = held_r - xs
            slack = np.minimum(e - extent - region.error_lower, region.error_upper - e - extent)
            checks.append(PremiseCheck("region_error", *_worst(slack.reshape(-1, n), flat_t, names_x)))
    if np.isfinite(problem.input_lower).any() or np.isfinite(problem.input_upper).any():
        slack = np.minimum(plan_u - problem.input_lower, problem.input_upper - plan_u)
        checks.append(PremiseCheck("input_bounds", *_worst(slack, plan_t[:-1], names_u)))
    bounded = problem.applied_bounded
    if bounded.size:
        w = loop.applied(xs.reshape(-1, n).T, held_u.reshape(-1, loop.p).T, held_r.reshape(-1, n).T)  # (p, M')
        dev = _per_interval(np.asarray(bounds.applied(times), float).T, N, substeps).reshape(-1, loop.p).T
        w, dev = np.asarray(w, float)[bounded], dev[bounded]
        lo, hi = problem.applied_lower[bounded][:, None], problem.applied_upper[bounded][:, None]
        slack = np.minimum(w - dev - lo, hi - w - dev).T
        checks.append(PremiseCheck("applied_limits", *_worst(slack, flat_t, [names_u[i] for i in bounded])))
    if problem.fixed:
        fixed = list(problem.fixed)
        miss = np.abs(x[-1, fixed] - problem.goal[fixed]) / np.maximum(1.0, np.abs(problem.goal[fixed]))
        i = int(np.argmax(miss))
        checks.append(PremiseCheck("terminal_equality",
                                   float(TERMINAL_TOLERANCE - miss[i]) * max(1.0, abs(float(problem.goal[fixed[i]]))),
                                   names_x[fixed[i]], float(plan_t[-1])))
    return checks


def check_premises(problem: OcpProblem, loop: ClosedLoop, plan_t: np.ndarray, plan_x: np.ndarray,
                   plan_u: np.ndarray, plan_x_ref: np.ndarray, bounds: TubeBounds, times: np.ndarray,
                   x: np.ndarray) -> Premises:
    """Measure every premise that applies to the problem on the plan (see the module docstring).

    Parameters
    ----------
    problem : OcpProblem
    loop : ClosedLoop
    plan_t : ndarray, shape (N+1,)
    plan_x : ndarray, shape (N+1, n)
        The plan's nodes: the replay starts from ``x_0``; the others enter the nodes' error only.
    plan_u : ndarray, shape (N, p)
    plan_x_ref : ndarray, shape (N, n)
    bounds : TubeBounds
        The tube's depth per set, extent per state and applied deviation per input, at any times.
    times : ndarray, shape (N·s + 1,)
        The witness's fine times (s points per interval), seconds.
    x : ndarray, shape (N·s + 1, n)
        The plan replayed from ``x_0`` there (:func:`erosion_cli.ocp.clearance.witness_path`).
    """
    N = plan_u.shape[0]
    substeps = (times.size - 1) // N
    checks = _limit_checks(problem, loop, plan_t, plan_u, plan_x_ref, bounds, times, x)
    if loop.is_linear:  # the replay is exact: the nodes' error is their distance to it (the solver's gaps)
        accurate = x
        reference = "the exact replay (linear closed loop, matrix exponentials)"
    else:
        try:
            accurate = reference_path(loop, plan_t, plan_x[0], plan_u, plan_x_ref, substeps)
        except ArithmeticError as exc:  # no reference, no estimate: the premise is not shown
            checks.append(PremiseCheck("integration_error", float("-inf"), str(exc), float(plan_t[0]), True))
            return Premises(tuple(checks), substeps, float("inf"), float("inf"), "none: " + str(exc))
        reference = (f"scipy DOP853 at rtol {REFERENCE_RTOL:g}, atol {REFERENCE_ATOL:g}, interval by interval from "
                     f"x_0 with the held inputs (an estimate)")
    at_nodes = accurate[::substeps] - plan_x                                 # (N+1, n)
    along = accurate - x                                                     # (M, n)
    node_error = float(np.linalg.norm(at_nodes, axis=1).max())
    replay_error = float(np.linalg.norm(along, axis=1).max())
    if problem.sets:
        checks.append(PremiseCheck("integration_error",
                                   *_integration_margin(list(problem.sets), bounds, times, x, along, at_nodes,
                                                        N, substeps), estimate=not loop.is_linear))
    return Premises(tuple(checks), substeps, node_error, replay_error, reference)


def _integration_margin(sets: list[ConstraintSet], bounds: TubeBounds, times: np.ndarray, x: np.ndarray,
                        along: np.ndarray, at_nodes: np.ndarray, N: int, substeps: int) -> tuple[float, str, float]:
    """Least ``distance − depth − error`` over the sets and the fine grid.

    The error of a set at a fine time is the larger of the replay's deviation from the reference
    there and the nodes' error at both ends of the interval, in the set's coordinates (a distance
    is 1-Lipschitz in them).
    """
    worst, name, when = np.inf, "none", 0.0
    interval = np.minimum(np.arange(times.size) // substeps, N - 1)
    for s in sets:
        axes = list(s.axes)
        node = np.linalg.norm(at_nodes[:, axes], axis=1)                     # (N+1,)
        error = np.maximum(np.linalg.norm(along[:, axes], axis=1), np.maximum(node[interval], node[interval + 1]))
        margin = s.distance(x[:, axes].T, times) - np.asarray(bounds.depth(s.name, times), float) - error
        j = int(np.argmin(margin))
        if margin[j] < worst:
            worst, name, when = float(margin[j]), s.name, float(times[j])
    return worst, name, when
