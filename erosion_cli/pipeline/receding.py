"""``erosion mpc``: receding-horizon replanning in closed loop, with δ shared over the plans (docs/theory.md §15).

Every K intervals the stochastic closed loop's state is taken as the start of a
new plan to T. Its solver re-solves a window of W intervals (default 2K; all up
to T with W = 0) from the sampled state to the replaced plan's state at the
window's end, and the plan follows the replaced plan after the window
(docs/theory.md §15.4). The window's NLP is built once per plan start and reused
by every run: only the start and end (bounds), the erosion and the obstacles'
translations (parameters) change. It starts from the replaced plan replayed from
the sampled state, and from its multipliers too (:meth:`Nlp.tail`) where both
windows run to T. A swarm's pairwise separations are in every stage of these
NLPs, not screened (docs/theory.md §16).

The plans are ``J = ceil(N / K)``, fixed before any noise is drawn, and each is
certified at ``δ_j = δ / J`` by its own tube, which starts at the sampled state
(radius 0 there) and runs to T: the whole joined plan (window and kept tail) is
re-checked. A replan whose solve fails, whose witness is not clear or whose
re-checked premises fail is dropped: the previous plan goes on, still certified
by its tube. Linear closed loops with one joint tube only (the deviation from any
plan is then the same Ornstein–Uhlenbeck process, sampled exactly).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from ..ocp.clearance import witness_clearance, witness_path
from ..errors import InputError
from ..geometry.sets import every_set
from ..ocp.initial_guess import straight
from ..model.integrate import replay_closed_loop
from ..simulate.montecarlo import fine_nominal, ou_transition, psd_factor
from ..ocp.node_bounds import motion_groups, node_erosion
from ..ocp.solver import Attempt, OcpSolution, OcpSolver, Plan
from ..ocp.solver import solve as ocp_solve
from ..ocp.problem import Erosion, OcpProblem, TubeBounds
from ..ocp.premises import check_premises
from ..simulate.receding_data import RecedingRuns
from ..io.result import Result
from ..scenario.schema import Scenario, error_at
from .solving import Setup, initial_guesses, length_scale, make_result, set_up
from ..tube.radius import Tube, TubeRadius, resolve_bound


@dataclass
class _Horizon:
    """The plan that starts at node ``start``: its solver plans the window of nodes ``start … end``, and
    the plan follows the plan it replaces after ``end`` (nothing follows when ``end = N``).

    ``problem`` spans the plan (nodes ``start … N``), for its witness and premises; ``window`` is the
    solver's problem (nodes ``start … end``; every state is fixed at ``end < N``, to the replaced plan's
    state there). ``tube`` is the plan's (level δ_j, horizon ``T − t_start``), ``erosion`` its depths at
    the window's nodes, ``bounds`` the tube's at absolute times; ``cold`` the same window solved cold.
    """

    start: int
    end: int
    problem: OcpProblem
    window: OcpProblem
    tube: Tube
    erosion: Erosion
    bounds: TubeBounds
    solver: OcpSolver
    cold: OcpSolver | None = None


def plan_starts(N: int, every: int) -> np.ndarray:
    """The nodes at which plans start: ``0, K, 2K, …`` below N."""
    return np.arange(0, N, every)


def plan_tube(setup: Setup, s: Scenario, t0: float, delta_plan: float) -> Tube:
    """The tube of a plan that starts at time t0 from a known state: horizon ``T − t0``, level δ_j.

    The contraction and the metric are the scenario's (they do not depend on the plan); ε and Δt
    are resolved for this horizon and level like the scenario's (``auto`` minimises ``r(T − t0)``).
    """
    c = setup.tube.contraction
    T = float(s.horizon.T) - t0
    r = setup.tube.radius
    epsilon, window = resolve_bound(s.tube.epsilon, s.tube.window, c.rate, r.n, T, delta_plan)
    return Tube(c, TubeRadius(r.c, r.sigma, r.n, T, delta_plan, epsilon, window), dict(setup.tube.scales))


def window_ends(starts: np.ndarray, N: int, window: int) -> np.ndarray:
    """The last node of each plan's window: ``min(start + W, N)``, and N for the first plan and for W = 0."""
    ends = np.minimum(starts + window, N) if window > 0 else np.full(starts.shape, N)
    ends[0] = N
    return ends


def _horizon(setup: Setup, s: Scenario, start: int, delta_plan: float, cold: bool, end: int | None = None,
             duals: bool | None = None) -> _Horizon:
    """Problem, window, tube, erosion and solvers of the plan starting at node ``start`` (times are
    absolute); its solver plans nodes ``start … end`` (``end = N`` by default). ``duals``: its solver
    starts from given multipliers (IPOPT's warm start, ``SolverSettings.warm_start``); by default
    when ``start > 0``."""
    N, n = setup.problem.N, setup.loop.n
    end = N if end is None else end
    t = setup.problem.t
    t0 = float(t[start])
    problem = replace(setup.problem, t=t[start:])
    window = problem if end == N else replace(problem, t=t[start:end + 1], fixed=tuple(range(n)))
    tube = plan_tube(setup, s, t0, delta_plan)

    K = setup.loop.parameters.get("K")
    K = np.asarray(K, float) if K is not None else np.zeros((setup.loop.p, setup.loop.n))
    bounds = TubeBounds(lambda name, times: tube.depth(name, np.asarray(times, float) - t0),
                        lambda times: tube.state_extent(np.asarray(times, float) - t0),
                        lambda times: tube.applied_deviation(K, np.asarray(times, float) - t0))
    erosion = node_erosion(window, bounds)
    groups, applied_groups = motion_groups(window, setup.loop, None)
    # Every pair's separation rows in every stage (no screening): a re-solve is one call of a solver
    # built once, whatever the plan it starts from.
    scale = length_scale(setup.problem)
    duals = start > 0 if duals is None else duals
    warm = OcpSolver(window, setup.loop, groups, applied_groups, replace(setup.settings, warm_start=duals), scale,
                     screen=False)
    cold_solver = OcpSolver(window, setup.loop, groups, applied_groups, setup.settings, scale,
                            screen=False) if cold and start > 0 else None
    return _Horizon(start, end, problem, window, tube, erosion, bounds, warm, cold_solver)


def _refuse(s: Scenario, setup: Setup, every: int, runs: int, window: int) -> None:
    """Clear errors for what ``mpc`` does not do."""
    if not setup.loop.is_linear:
        raise error_at(s, ("model",), "erosion mpc simulates linear closed loops only (the deviation from every "
                                      "plan is then one Ornstein-Uhlenbeck process, sampled exactly): expected a "
                                      "linear model with a linear feedback law")
    if setup.tube.split:
        raise error_at(s, ("tube", "split"), "erosion mpc needs one joint tube: expected tube.split: none")
    if not 1 <= every < s.horizon.intervals:
        raise InputError(s.source, f"--replan-every {every}: expected a number of intervals from 1 to "
                                   f"{s.horizon.intervals - 1} (horizon.intervals = {s.horizon.intervals})")
    if runs < 1:
        raise InputError(s.source, f"--runs {runs}: expected at least 1 closed-loop run")
    if not 0 <= window <= s.horizon.intervals:
        raise InputError(s.source, f"--window {window}: expected 0 (the whole remaining horizon) or a number of "
                                   f"intervals from 1 to {s.horizon.intervals}")


def run_mpc(s: Scenario, replan_every: int, runs: int, seed: int = 0, substeps: int = 10,
            cold_runs: int = 1, notify: Callable[[str], None] | None = None,
            window: int | None = None) -> tuple[Result, RecedingRuns]:
    """Simulate the receding-horizon closed loop ``runs`` times.

    Parameters
    ----------
    s : Scenario
    replan_every : int
        K, control intervals between replans.
    runs : int
        R, closed-loop runs (independent noise, one seed).
    seed : int
    substeps : int
        Fine steps per interval of the simulation and of the collision check.
    cold_runs : int
        Runs that also solve each replan cold (straight line, default options), for the warm-start gain.
    notify : callable, optional
        Called with a progress line.
    window : int, optional
        W, intervals a replan re-solves (its window); the plan follows the plan it replaces after
        them (docs/theory.md §15.4). 0: the whole remaining horizon. Default ``2 K``.

    Returns
    -------
    (Result, RecedingRuns)
        The first plan as a result (its tube at δ_0 = δ/J) and the closed-loop runs.

    Raises
    ------
    InputError
        For a nonlinear loop, per-agent tubes, K, R or W out of range, or a first plan that cannot be solved.
    """
    say = notify or (lambda _: None)
    setup = set_up(s)
    window = 2 * replan_every if window is None else window
    _refuse(s, setup, replan_every, runs, window)
    starts = plan_starts(setup.problem.N, replan_every)
    delta_plan = s.tube.delta / starts.size
    say(f"building {starts.size} horizons (delta_j = {delta_plan:.3g}, window {window or 'to T'}) ...")
    horizons = _horizons(setup, s, starts, window, delta_plan, cold_runs > 0)
    result, ocp, first_cpu = _first_plan(s, setup, horizons[0], delta_plan, say)
    last = horizons[0].solver.last  # the accepted attempt: a solved plan is the last one tried
    first_point = _Point(horizons[0].solver.nlp, last.v, last.lam_x, last.lam_g)
    rng = np.random.default_rng(seed)
    sim = _Sampler(setup, substeps)
    out = _Arrays(runs, starts.size, setup.problem.N, setup.loop.n, setup.loop.p)
    cold_s: list[tuple[float, float]] = []
    for run in range(runs):
        if run % max(1, runs // 20) == 0:
            say(out.progress(run))
        _one_run(run, setup, horizons, (ocp.plan, first_point), ocp.report, first_cpu, sim, rng, out,
                 cold_s if run < cold_runs else None)
    cold = np.asarray(cold_s, float).reshape(-1, 2)
    data = RecedingRuns(setup.problem.t, replan_every, starts, s.tube.delta, delta_plan, out.executed, out.plan_x,
                        out.plan_u, out.plan_x_ref, out.accepted, out.solve_s, out.iterations, out.collided,
                        out.tube_exit, cold[:, 0], substeps, seed, setup.tube.contraction.certified,
                        out.solve_cpu_s, cold[:, 1], window)
    return result, data


def _horizons(setup: Setup, s: Scenario, starts: np.ndarray, window: int, delta_plan: float,
              cold: bool) -> list[_Horizon]:
    """Every plan's horizon, the first over the whole horizon and the replans' over their windows."""
    ends = window_ends(starts, setup.problem.N, window)
    return [_horizon(setup, s, int(k), delta_plan, cold, int(e)) for k, e in zip(starts, ends)]


def _first_plan(s: Scenario, setup: Setup, first: _Horizon, delta_plan: float,
                say: Callable[[str], None]) -> tuple[Result, OcpSolution, float]:
    """The first plan, solved cold over the whole horizon: its result, solution and CPU seconds (NaN
    when it took more than one solver call)."""
    say("solving the first plan ...")
    first_setup = replace(setup, tube=first.tube, problem=first.problem)
    guesses, _ = initial_guesses(first_setup)
    ocp = ocp_solve(first.solver, first.erosion, guesses, first.bounds)
    if ocp.status != "solved":
        raise InputError(s.source, f"the first plan at delta_0 = {delta_plan:.3g} is not solved ({ocp.status}: "
                                   f"{ocp.reason}): no closed loop to simulate")
    result = make_result(s, first_setup, ocp, {"ocp_s": ocp.report.solve_time_s})
    last = first.solver.last  # the accepted attempt: a solved plan is the last one tried
    return result, ocp, last.cpu_seconds if ocp.report.solves == 1 else float("nan")


class _Arrays:
    """The per-run arrays, filled in place."""

    def __init__(self, R: int, J: int, N: int, n: int, p: int) -> None:
        self.executed = np.full((R, N + 1, n), np.nan)
        self.plan_x = np.full((R, J, N + 1, n), np.nan, dtype=np.float32)
        self.plan_u = np.full((R, J, N, p), np.nan, dtype=np.float32)
        self.plan_x_ref = np.full((R, J, N, n), np.nan, dtype=np.float32)
        self.accepted = np.zeros((R, J), dtype=bool)
        self.solve_s = np.full((R, J), np.nan)
        self.solve_cpu_s = np.full((R, J), np.nan)
        self.iterations = np.zeros((R, J), dtype=np.int64)
        self.collided = np.zeros(R, dtype=bool)
        self.tube_exit = np.zeros(R, dtype=bool)

    def progress(self, run: int) -> str:
        """A progress line before run ``run`` (0-based)."""
        R = self.collided.size
        return (f"closed-loop run {run + 1}/{R}: {int(self.collided[:run].sum())} collisions so far"
                + (f", warm re-solve median {np.nanmedian(self.solve_s[:run, 1:]):.3f} s" if run else "") + " ...")


class _Sampler:
    """Exact sampling of the deviation ``de = A_cl e dt + g dW`` on the fine grid, and the checks."""

    def __init__(self, setup: Setup, substeps: int) -> None:
        self.loop, self.K = setup.loop, substeps
        self.dt = setup.problem.h / substeps
        Phi, Q = ou_transition(setup.loop.A_cl, setup.loop.noise, self.dt)
        self.Phi, self.L = Phi, psd_factor(Q)
        self.sets = every_set(setup.obstacles, setup.workspace)
        self.P = setup.tube.contraction.metric
        self.rk4 = setup.settings.rk4_steps

    def segment(self, e0: np.ndarray, steps: int, rng: np.random.Generator) -> np.ndarray:
        """Deviations (steps + 1, n) from e0 over ``steps`` fine steps."""
        xi = rng.standard_normal((steps, self.L.shape[1]))
        e = np.empty((steps + 1, e0.size))
        e[0] = e0
        for j in range(steps):
            e[j + 1] = self.Phi @ e[j] + self.L @ xi[j]
        return e

    def collides(self, x: np.ndarray, t: np.ndarray) -> bool:
        """Whether states x (M, n) at times t (M,) enter a set (a moving one where it is at each time)."""
        return any(bool(np.any(st.distance(x[:, list(st.axes)].T, t) < 0.0)) for st in self.sets)

    def outside(self, e: np.ndarray, r: np.ndarray) -> bool:
        """Whether deviations e (M, n) leave the tube ``‖e‖_P ≤ r`` (M,)."""
        return bool(np.any(np.einsum("ij,jk,ik->i", e, self.P, e) > r * r))


def _one_run(run: int, setup: Setup, horizons: list[_Horizon], first: tuple[Plan, tuple], report, first_cpu: float,
             sim: _Sampler, rng: np.random.Generator, out: _Arrays, cold_s: list[tuple[float, float]] | None) -> None:
    """One closed-loop run: follow plan 0, replan every K intervals from the sampled state, check collisions.

    ``first``: the first plan and its solution point."""
    N = setup.problem.N
    t_nodes = setup.problem.t
    (active, point), active_h = (first[0], first[1].copy()), horizons[0]
    fine_active = fine_nominal(sim.loop, active, sim.K, sim.rk4)
    out.accepted[run, 0], out.solve_s[run, 0], out.iterations[run, 0] = True, report.solve_time_s, report.iterations
    out.solve_cpu_s[run, 0] = first_cpu
    _store_plan(out, run, 0, active, 0)
    e = np.zeros(setup.loop.n)
    for j, hz in enumerate(horizons):
        if j > 0:  # replan from the sampled state at node hz.start
            x_now = out.executed[run, hz.start]
            plan, attempt = _replan(hz, (active, active_h, point), x_now, setup, sim, cold_s)
            out.solve_s[run, j], out.iterations[run, j] = attempt.seconds, attempt.iterations
            out.solve_cpu_s[run, j] = attempt.cpu_seconds
            if plan is not None:  # else the previous plan goes on, certified by its own tube
                active, active_h = plan, hz
                point.update(attempt, hz.start, hz.end - hz.start)
                fine_active = fine_nominal(sim.loop, plan, sim.K, sim.rk4)
                e = np.zeros(setup.loop.n)
                out.accepted[run, j] = True
                _store_plan(out, run, j, plan, hz.start)
        end = horizons[j + 1].start if j + 1 < len(horizons) else N
        steps = (end - hz.start) * sim.K
        offset = (hz.start - active_h.start) * sim.K  # fine index of now in the active plan
        e_seg = sim.segment(e, steps, rng)
        x_seg = fine_active[offset:offset + steps + 1] + e_seg
        t_seg = t_nodes[hz.start] + sim.dt * np.arange(steps + 1)
        out.collided[run] |= sim.collides(x_seg, t_seg)
        r = np.asarray(active_h.tube.radius(t_seg - t_nodes[active_h.start]), float)
        out.tube_exit[run] |= sim.outside(e_seg, r)
        out.executed[run, hz.start:end + 1] = x_seg[::sim.K]
        e = e_seg[-1]


def joined(window_plan: Plan, active: Plan, offset: int, t: np.ndarray) -> Plan:
    """The plan of a window followed by the active plan after the window's end (node times t, (M+1,)).

    ``offset``: nodes from the active plan's start to the window's; the window's last state is the
    active plan's state at that node (the window's terminal rows), so the tail's held inputs and
    references carry it on as before.
    """
    cut = offset + window_plan.u.shape[0]  # the window's end in the active plan's nodes
    return Plan(t, np.vstack([window_plan.x, active.x[cut + 1:]]), np.vstack([window_plan.u, active.u[cut:]]),
                np.vstack([window_plan.x_ref, active.x_ref[cut:]]))


def _from_state(solver: OcpSolver, v: np.ndarray, x_now: np.ndarray, sim: _Sampler) -> np.ndarray:
    """The previous plan's tail ``v`` with its states replaced by the closed loop's from x_now under the same
    held inputs and references: ``x_k + Φ^k (x_now − x_0)``, which meets every shooting constraint."""
    nlp, L = solver.nlp, solver.nlp.layout
    stages, last = nlp.split(v)
    u = stages[L.blocks["u"]].T
    x_ref = stages[L.blocks["r"]].T if L.reference else np.zeros((nlp.N, L.n))
    x = replay_closed_loop(sim.loop, x_now, u, x_ref, solver.problem.h, 1)
    stages[L.blocks["x"]] = x[:-1].T
    last[L.last["x"]] = x[-1]
    if L.groups:  # a plan's first node carries no margin from before it
        stages[L.blocks["s"], 0] = 0.0
    return nlp.join(stages, last)


class _Point:
    """The solution point ``(v, lam_x, lam_g)`` of the active (joined) plan, on the first plan's NLP (nodes
    0 … N): each accepted window overwrites its stages, the rest is the plan it replaced (its tail).

    A window's warm start is read from it: its stages' variables and multipliers, the costate of the
    gap rows before it on the first node's rows (:meth:`Nlp.tail`) and, for a window that ends before N,
    its last node's variables from that node's stage, with zero multipliers on the last node's rows
    (the window's end state and that node's sets, which the full NLP has in the next stage).
    """

    def __init__(self, nlp, v: np.ndarray, lam_x: np.ndarray, lam_g: np.ndarray) -> None:
        self.nlp, self.v, self.lam_x, self.lam_g = nlp, v.copy(), lam_x.copy(), lam_g.copy()

    def copy(self) -> _Point:
        return _Point(self.nlp, self.v, self.lam_x, self.lam_g)

    def _stage_rows(self, lam_g: np.ndarray, N: int) -> np.ndarray:
        """Rows of g of the N stages (m, N) of an NLP's multipliers, the first node's rows left out."""
        m, mf = self.nlp.stage_rows, self.nlp.first_rows
        return np.concatenate([lam_g[:m], lam_g[m + mf:m + mf + (N - 1) * m]]).reshape(N, m).T

    def window(self, target, start: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The point of ``target`` (an Nlp over nodes ``start … start + target.N``)."""
        v, lam_x, lam_g = self.nlp.tail(self.v, self.lam_x, self.lam_g, start)
        W, L = target.N, target.layout
        if start + W == self.nlp.N:
            return v, lam_x, lam_g
        out = []
        for vec in (v, lam_x):
            stages = vec[:(self.nlp.N - start) * L.stage_size].reshape(-1, L.stage_size).T
            last = np.zeros(L.last_size)
            for name, where in L.last.items():
                last[where] = stages[L.blocks[name], W]
            out.append(target.join(stages[:, :W], last))
        m, mf = target.stage_rows, target.first_rows
        g = np.concatenate([lam_g[:m + mf + (W - 1) * m], np.zeros(target.lbg.size - m * W - mf)])
        return out[0], out[1], g

    def update(self, solved, start: int, W: int) -> None:
        """Write an accepted window's solution (over nodes ``start … start + W``) in."""
        L, N, m = self.nlp.layout, self.nlp.N, self.nlp.stage_rows
        for full, part in ((self.v, solved.v), (self.lam_x, solved.lam_x)):
            full[start * L.stage_size:(start + W) * L.stage_size] = part[:W * L.stage_size]
            if start + W == N:
                full[N * L.stage_size:] = part[W * L.stage_size:]
        rows = self._stage_rows(solved.lam_g, W)
        g = self._stage_rows(self.lam_g, N)
        g[:, start:start + W] = rows
        last = self.lam_g[m * N + self.nlp.first_rows:]
        if start + W == N:
            last = solved.lam_g[m * W + self.nlp.first_rows:]
        mf = self.nlp.first_rows
        self.lam_g = np.concatenate([g[:, 0], self.lam_g[m:m + mf], g[:, 1:].T.reshape(-1), last])


def _store_plan(out: _Arrays, run: int, j: int, plan: Plan, start: int) -> None:
    out.plan_x[run, j, start:] = plan.x
    out.plan_u[run, j, start:] = plan.u
    out.plan_x_ref[run, j, start:] = plan.x_ref


def _replan(hz: _Horizon, following: tuple[Plan, _Horizon, _Point], x_now: np.ndarray, setup: Setup,
            sim: _Sampler, cold_s: list[tuple[float, float]] | None = None) -> tuple[Plan | None, Attempt]:
    """Solve the window of the plan starting at ``hz.start`` from the state x_now, warm from the active plan,
    and join the active plan's tail after the window.

    ``following = (active plan, its horizon, its solution point)``: the start is the point's window
    (:meth:`_Point.window`) with its states replayed from x_now under the same inputs and references.

    Returns the joined plan (None when the solver does not meet its own tolerance, or the joined plan's
    witness is not clear or a premise of its guarantee fails on it, under the plan's own tube,
    :func:`erosion_cli.ocp.premises.check_premises`) and the solver call (its wall and CPU seconds, its
    iterations, its solution point). With ``cold_s`` the same window is also solved cold and its seconds appended.
    """
    solver = hz.solver
    active, active_h, point = following
    offset = hz.start - active_h.start
    goal = active.x[offset + hz.end - hz.start] if hz.end < setup.problem.N else None
    v, lam_x, lam_g = point.window(solver.nlp, hz.start)
    attempt = solver.run(hz.erosion, _from_state(solver, v, x_now, sim), "warm re-solve", x0=x_now, goal=goal,
                         duals=(lam_x, lam_g))
    if cold_s is not None and hz.cold is not None:
        cold_s.append(_cold_seconds(hz, x_now, hz.problem.goal if goal is None else goal))
    if not attempt.success:
        return None, attempt
    plan = joined(solver.plan(attempt.v), active, offset, hz.problem.t)
    st = setup.settings
    times, x = witness_path(sim.loop, plan.t, x_now, plan.u, plan.x_ref, st.dense_substeps, st.rk4_steps)
    dense = witness_clearance(times, x, list(hz.problem.sets), hz.bounds.depth, st.dense_substeps)
    if not dense.clear or not check_premises(hz.problem, sim.loop, plan.t, plan.x, plan.u, plan.x_ref, hz.bounds,
                                             times, x).passed:
        return None, attempt
    return plan, attempt


def _cold_seconds(hz: _Horizon, x_now: np.ndarray, goal: np.ndarray) -> tuple[float, float]:
    """Wall and CPU time of the same window solved cold: from the straight line x_now → goal (n,)."""
    line = straight(hz.window.t, x_now, goal, hz.solver.loop.p)
    fixed = list(hz.window.fixed)
    attempt = hz.cold.run(hz.erosion, hz.cold.initial_vector(line), "cold re-solve", x0=x_now, goal=goal[fixed])
    return attempt.seconds, attempt.cpu_seconds


def summary_lines(result: Result, data: RecedingRuns) -> list[str]:
    """The report of ``erosion mpc``."""
    from ..simulate.receding_data import RECEDING_ESTIMATE_NOTE

    c = data.collisions
    warm = data.warm_s
    accepted = data.accepted[:, 1:]
    lines = [
        f"scenario        {result.name}: replan every {data.replan_every} intervals, re-solving "
        f"{f'{data.window} of them' if data.window else 'all up to T'} (the previous plan after them), "
        f"{data.plan_start.size} plans per run, delta_j = {data.delta_plan:.3g} each (sum {data.delta:.3g})",
        f"first plan      J_d = {result.report.objective:.6g}, {result.report.iterations} iterations in "
        f"{result.report.solve_time_s:.2f} s (cold), witness min clearance {result.dense.min_clearance:+.3g}",
        f"replans         {int(accepted.sum())} / {accepted.size} accepted (converged, clear on the witness, every premise "
        f"holds); a failed one keeps the previous plan",
    ]
    if warm.size:
        cpu = data.warm_cpu_s
        lines.append(f"warm re-solve   median {np.median(warm):.3f} s, max {np.max(warm):.3f} s IPOPT wall time; CPU "
                     f"median {np.median(cpu):.3f} s, max {np.max(cpu):.3f} s; over {warm.size} replans (median "
                     f"{np.median(data.iterations[:, 1:]):.0f} iterations)")
    if data.cold_s.size:
        lines.append(f"cold re-solve   median {np.median(data.cold_s):.3f} s wall, {np.median(data.cold_cpu_s):.3f} s "
                     f"CPU over the same {data.cold_s.size} replans (straight-line start, default options): "
                     f"warm-start gain {data.warm_start_gain():.2f}x wall, {data.warm_start_gain(True):.2f}x CPU "
                     f"in the median")
    lines += [
        f"collisions      {c.count} / {c.paths} runs; one-sided 95 % Clopper-Pearson upper bound "
        f"{c.cp_upper:.3g} (lower {c.cp_low:.3g}); verdict against delta = {data.delta:g}: {c.verdict}",
        f"tube exits      {int(data.tube_exit.sum())} / {data.runs} runs left the tube of the plan they followed",
        f"guarantee       {data.guarantee}",
        f"note            {RECEDING_ESTIMATE_NOTE}",
    ]
    return lines
