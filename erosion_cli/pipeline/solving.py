"""``erosion solve`` end to end: scenario → closed loop → contraction → tube → OCP.

The data flow is one-directional; this module only composes the pieces and
records how long each stage took.
"""

from __future__ import annotations

import time
from pathlib import Path
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from ..ocp.acceptance import plan_checks
from ..ocp.clearance import MotionGroup, region_acceleration, region_bounds
from ..ocp.decomposition import NotDecomposable, Sequential, agent_split, sequential_solve
from ..tube.certify import allowed_gap
from ..tube.contraction import Contraction
from ..tube.details import AlongPlanDetails, LawGainDetails, PlanWindowDetails
from ..model.cost import CostModel
from ..ocp.diagnose import REGION_CAUSE, applied_problems, region_problems, relaxed_causes, violations
from ..errors import InputError, combine
from ..geometry.sets import Obstacle, Workspace, every_set
from ..ocp.initial_guess import InitialGuess, PlannedGuess, from_plan, held, planned, straight
from ..model.models import ClosedLoop
from ..ocp.node_bounds import motion_groups, node_erosion
from ..ocp.solver import OcpSolution, OcpSolver, not_solved
from ..ocp.solver_options import SolverSettings
from ..ocp.solver import solve as ocp_solve
from ..geometry.gaps import blocked_gaps, gap_times, gaps
from ..tube.law_bounds import LawBounds, law_bounds
from ..ocp.plan_rate import PlanRate, plan_rate
from ..scenario.build import (build_closed_loop, build_cost, build_obstacles, build_ocp_problem, build_region,
                      build_workspace, solver_settings, terminal_modes,
                      waypoint_guess)
from ..io.hdf5_read import load_result
from ..io.result import InputBounds, Result
from ..scenario.schema import Scenario, error_at
from ..scenario.specs import IntervalRate, SynthesizeFeedback, model_dimensions
from ..scenario.schema_errors import format_loc
from ..ocp.problem import Erosion, OcpProblem, TubeBounds
from ..ocp.transcription import SMOOTHING
from ..tube.radius import (Tube, applied_input_scales)
from .tube_design import auto_error_region, design_tube, synthesized_design, unstable_note


def check_endpoints(s: Scenario, loop: ClosedLoop, obstacles: list[Obstacle], workspace: Workspace | None,
                    tube: Tube) -> list[tuple[tuple, str, bool]]:
    """Refuse an unusable tube; find an erosion the workspace cannot hold and a start or goal inside an (inflated) set.

    Returns
    -------
    list of (location, message, from_depth)
        The problems at their scenario fields; ``from_depth`` tells those the erosion depth
        causes (a point inside a set itself is not one).

    Raises
    ------
    InputError
        For a radius that overflows (at ``feedback`` when the linear closed loop is unstable,
        see :func:`unstable_note`).
    """
    T = float(s.horizon.T)
    with np.errstate(over="ignore", invalid="ignore"):
        r_T = tube.agents.radius(T) if tube.split else np.asarray(tube.radius(T), float)
    if not np.all(np.isfinite(r_T)):
        note = unstable_note(loop)
        sigma = ", ".join(f"{r.sigma:.4g}" for r in tube.agents.radii) if tube.split else f"{tube.radius.sigma:.4g}"
        if note:
            raise error_at(s, ("feedback",), f"{note}: the tube radius is not finite at T = {T:g} s")
        raise error_at(s, ("tube",), f"the tube radius is not finite at T = {T:g} s (contraction rate "
                                     f"c = {tube.contraction.rate:.4g} 1/s, sigma_P = {sigma}): "
                                     f"expected a closed loop whose rate times the horizon stays moderate")
    modes = terminal_modes(s)
    problems: list[tuple[tuple, str, bool]] = []
    if workspace is not None:
        depth = float(tube.depth(workspace.name, T))
        narrow = np.flatnonzero(workspace.upper - workspace.lower <= 2 * depth)
        if narrow.size:
            axes = ", ".join(loop.state_names[workspace.axes[i]] for i in narrow)
            problems.append((("workspace",), f"the erosion at T, {depth:.4g}, leaves no room in the workspace "
                                             f"along {axes}", True))
    for loc, point, time_s in ((("start",), np.asarray(s.start, float), 0.0),
                               (("goal", "state"), np.asarray(s.goal.state, float), T)):
        for o in every_set(obstacles, workspace):
            if loc == ("goal", "state") and any(modes[i] != "equality" for i in o.axes):
                continue  # the goal is not imposed in this set's coordinates
            d = float(o.distance(point[list(o.axes)][:, None], np.array([time_s]))[0])
            depth = float(tube.depth(o.name, time_s))
            what = o.label()
            if d < 0:
                where = f"{o.breach} {what}"
                problems.append((loc, f"lies {where} by {-d:.4g}", False))
            elif d < depth:
                where = f"{o.breach} {o.label(o.grown)}"
                problems.append((loc, f"lies {where}: its distance {d:.4g} to {what} is below the erosion depth "
                                      f"{depth:.4g} at t = {time_s:g} s by {depth - d:.4g}", True))
    return problems


def setup_errors(s: Scenario, loop: ClosedLoop, problems: list[tuple[tuple, str, bool]],
                 largest_depth: float | None) -> list[InputError]:
    """The set-up problems as errors; those an unstable linear loop causes become one error at ``feedback``.

    A mis-signed gain makes the tube grow like e^(ct), and then every depth check fails
    with a huge depth: the cause is reported once, first, naming what it causes.
    ``largest_depth`` is the largest erosion depth, or None when it could not be computed.
    """
    note = unstable_note(loop)
    caused = [p for p in problems if p[2]]
    if note is None or not caused:
        return [error_at(s, loc, message) for loc, message, _ in problems]
    fields = sorted({format_loc(loc) for loc, _, _ in caused})
    depth = "its erosion depth" if largest_depth is None else f"its largest erosion depth, {largest_depth:.4g},"
    cause = error_at(s, ("feedback",), f"{note}: {depth} fails the checks of {', '.join(fields)}")
    return [cause] + [error_at(s, loc, message) for loc, message, depth in problems if not depth]


@dataclass(frozen=True)
class Setup:
    """Everything before the OCP: the closed loop, the sets, the cost, the tube and the typed problem.

    Attributes
    ----------
    loop : ClosedLoop
    obstacles : list of Obstacle
    workspace : Workspace or None
    cost : CostModel
    tube : Tube
    problem : OcpProblem
        With the obstacles and the workspace as its sets.
    settings : SolverSettings
    waypoints : InitialGuess or None
        The guess through the scenario's waypoints.
    notes : tuple of str
        Warnings for the user (an unstable closed loop).
    law : LawBounds or None
        A nonlinear law's gains and accelerations over the region, for its applied-input limits
        (docs/theory.md §6.3); None otherwise.
    """

    loop: ClosedLoop
    obstacles: list[Obstacle]
    workspace: Workspace | None
    cost: CostModel
    tube: Tube
    problem: OcpProblem
    settings: SolverSettings
    waypoints: InitialGuess | None = None
    notes: tuple[str, ...] = ()
    law: LawBounds | None = None

    @property
    def extent(self) -> np.ndarray:
        """Extent of the unit tube along each state component, ``sqrt(diag P⁻¹)`` (n,)."""
        return np.sqrt(np.diag(np.linalg.inv(self.tube.contraction.metric)))

    def bounds(self, radius: Callable[[np.ndarray], np.ndarray] | None = None,
               scales: dict[str, float] | None = None) -> TubeBounds:
        """The tube's depth per set, extent per state and applied deviation at any times (or those of another
        rule's radius and scales, with the tube's metric)."""
        K = _gain_matrix(self.loop)
        if radius is None and scales is None and self.law is None:
            tube = self.tube
            return TubeBounds(tube.depth, tube.state_extent, lambda t: tube.applied_deviation(K, t))
        radius, scales = radius or self.tube.radius, scales or self.tube.scales
        applied = self.law.gains if self.law is not None else applied_input_scales(K, self.tube.contraction.metric)
        return TubeBounds(lambda name, times: scales[name] * np.asarray(radius(times), float),
                          lambda t: np.outer(self.extent, np.asarray(radius(t), float)),
                          lambda t: np.outer(applied, np.asarray(radius(t), float)))

    def erosion(self, radius: Callable[[np.ndarray], np.ndarray] | None = None,
                scales: dict[str, float] | None = None) -> Erosion:
        """The node erosion of the tube (or of another rule's radius and scales, with the tube's metric)."""
        return node_erosion(self.problem, self.bounds(radius, scales))

    def depth(self, radius: Callable[[np.ndarray], np.ndarray] | None = None,
              scales: dict[str, float] | None = None) -> Callable[[str, np.ndarray], np.ndarray]:
        """``depth(name, times)`` of every set, for the dense check."""
        return self.bounds(radius, scales).depth


def _gain_matrix(loop: ClosedLoop) -> np.ndarray:
    """``∂w/∂x`` of a linear law (p, n) (zeros without feedback); NaN for a nonlinear law."""
    if not loop.is_linear:
        return np.full((loop.p, loop.n), np.nan)
    K = loop.parameters.get("K")
    return np.asarray(K, float) if K is not None else np.zeros((loop.p, loop.n))


def set_up(s: Scenario) -> Setup:
    """Build the closed loop, obstacles and cost of a validated scenario, design its tube, type its OCP.

    With ``feedback: synthesize`` the gain is designed first, together with the
    metric, and the tube uses that same (c, P).

    Raises
    ------
    InputError
        For an unusable tube, a start or goal inside an obstacle or its inflated version, or a
        rate region that leaves the tube no room (:func:`erosion_cli.ocp.diagnose.region_problems`),
        all at once.
    """
    states = tuple(model_dimensions(s.model)[0])
    obstacles = build_obstacles(s, states)
    workspace = build_workspace(s, states)
    given, given_s, gain = None, 0.0, None
    if isinstance(s.feedback, SynthesizeFeedback):
        start = time.perf_counter()
        gain, given = synthesized_design(s, obstacles, workspace)
        given_s = time.perf_counter() - start
    loop = build_closed_loop(s, gain)
    cost = build_cost(s, loop)
    region = build_region(s, loop)
    if region is not None and loop.uses_reference and s.tube.rate.region.reference_error == "auto":
        region, given, given_s = auto_error_region(s, loop, obstacles, workspace, region)
    tube = design_tube(s, loop, obstacles, workspace, region, given, given_s)
    problems = check_endpoints(s, loop, obstacles, workspace, tube)
    try:
        bounds = region_bounds(loop, region) if region is not None else None
    except ValueError as exc:  # no problem can be built: report this with the problems found so far
        problems.append((("tube", "rate", "region"), str(exc), False))
        raise combine(setup_errors(s, loop, problems, None)) from None
    problem = build_ocp_problem(s, loop, every_set(obstacles, workspace), cost, bounds)
    law = None
    if problem.applied_bounded.size and not loop.is_linear:
        tube, law = _law_limits(s, loop, problem, tube)
    note = unstable_note(loop)
    setup = Setup(loop, obstacles, workspace, cost, tube, problem, solver_settings(s),
                  waypoint_guess(s, problem, loop), (note,) if note else (), law)
    erosion = setup.erosion()
    problems += [(loc, message, True) for loc, message in region_problems(problem, loop, erosion)]
    if problems:
        raise combine(setup_errors(s, loop, problems, float(erosion.sets.max(initial=0.0))))
    return setup


def _law_limits(s: Scenario, loop: ClosedLoop, problem: OcpProblem, tube: Tube) -> tuple[Tube, LawBounds]:
    """A nonlinear law's gains and accelerations over the region (§6.3), also recorded in the contraction's details.

    Raises
    ------
    InputError
        At ``inputs.applied`` without a rate region, or when the law has no bound over it.
    """
    if problem.region is None:
        raise error_at(s, ("inputs", "applied"), "limits on a nonlinear law's applied input need the region where "
                                                 "the rate holds (tube.rate.region): the law is bounded over it")
    try:
        law = law_bounds(loop, tube.contraction.metric, problem.region, problem.applied_bounded, problem.h)
    except ValueError as exc:
        raise error_at(s, ("inputs", "applied"), str(exc)) from None
    c = tube.contraction
    found = LawGainDetails(law_gains=law.gains.tolist(), law_gains_found=law.gains_found.tolist(),
                           law_accelerations=law.accelerations.tolist(), law_boxes=law.boxes)
    return replace(tube, contraction=replace(c, law=found)), law


def length_scale(problem: OcpProblem) -> float:
    """A length of the scene: the largest spread of start and goal over the state components (at least 1)."""
    return max(1.0, float(np.abs(problem.goal - problem.start).max()))


def initial_guesses(setup: Setup, warm: InitialGuess | None = None) -> tuple[list[InitialGuess], PlannedGuess | None]:
    """The initial guesses to try, in order, for the scenario's ``solver.initial_guess``, and what was planned.

    ``auto`` plans a path around the inflated obstacles where the straight line is
    blocked (:func:`erosion_cli.ocp.initial_guess.planned`) and tries it before the line.
    """
    problem, loop = setup.problem, setup.loop
    line = straight(problem.t, problem.start, problem.goal, loop.p)
    first = [warm] if warm is not None else []
    # A goal that is not imposed in every component may lie beyond a wall: holding the start is a guess then.
    last = [held(problem.t, problem.start, loop.p)] if len(problem.fixed) < loop.n else []
    mode = setup.settings.initial_guess
    if mode == "waypoints" and setup.waypoints is not None:
        return first + [setup.waypoints, line] + last, None
    if mode == "straight":
        return first + [line] + last, None
    ends = problem.t[[0, -1]]
    depth = {st.name: float(setup.tube.depth(st.name, ends)[-1]) for st in problem.sets}
    plan = planned(problem.t, problem.start, problem.goal, problem.fixed, loop.p, list(problem.sets), depth,
                   setup.tube.start_fraction(ends), loop.state_names)
    if plan.guess is None:
        return first + [line] + last, plan
    # A path that keeps the largest erosion avoids the line's traps (an obstacle centred on it, a wall);
    # one that fits only a smaller erosion is a compromise that may take a worse way round: the line first.
    return first + ([plan.guess, line] if plan.complete else [line, plan.guess]) + last, plan


def solver_groups(setup: Setup) -> tuple[list[MotionGroup], list[MotionGroup]]:
    """The motion groups of a set-up problem's sets and bounded applied inputs (:func:`erosion_cli.ocp.node_bounds.motion_groups`).

    Raises
    ------
    ValueError
        When the closed loop gives no bound on the motion between nodes.
    """
    problem, loop = setup.problem, setup.loop
    acceleration = None
    if problem.region is not None:
        acceleration = lambda C: region_acceleration(loop, problem.region, C)  # noqa: E731
    law = setup.law.accelerations if setup.law is not None else None
    return motion_groups(problem, loop, acceleration, law)


def build_solver(setup: Setup) -> OcpSolver:
    """The OCP solver of a set-up problem (built once, solved for any erosion).

    Raises
    ------
    ValueError
        When the closed loop gives no bound on the motion between nodes.
    """
    groups, applied_groups = solver_groups(setup)
    return OcpSolver(setup.problem, setup.loop, groups, applied_groups, setup.settings, length_scale(setup.problem))


def sequential(s: Scenario, setup: Setup, guesses: list[InitialGuess],
               say: Callable[[str], None]) -> tuple[OcpSolution | None, str]:
    """The plan found agent by agent (:mod:`erosion_cli.ocp.decomposition`), or None and why not ('' when the
    problem does not split into agents, or the scenario or its rate asks for the joint solve)."""
    settings, problem = setup.settings, setup.problem
    if settings.decomposition != "auto" or settings.name != "ipopt" or _rate_along_plan(s, setup):
        return None, ""
    try:
        split = agent_split(problem, setup.loop)
        groups, _ = solver_groups(setup)
        checks = plan_checks(problem, setup.loop, groups, SMOOTHING * length_scale(problem),
                             settings.dense_substeps, settings.rk4_steps)
        sequence = Sequential(problem, split, checks, setup.erosion(), settings, length_scale(problem))
    except NotDecomposable:
        return None, ""
    say(f"solving agent by agent ({len(split.parts)} agents, each against the ones planned before it) ...")
    return sequential_solve(sequence, guesses, setup.bounds(), say)


def run_solve(s: Scenario, warm: InitialGuess | None = None,
              notify: Callable[[str], None] | None = None) -> Result:
    """Solve a validated scenario.

    A swarm whose agents are coupled only by their separations is solved agent by agent first
    (:func:`sequential`); when that finds no plan, or for any other problem, one joint NLP.

    Parameters
    ----------
    s : Scenario
    warm : InitialGuess, optional
        A stored plan to start from (``--warm-start``), tried first.
    notify : callable, optional
        Called with a short line as each stage starts (the command line prints them on stderr).
    """
    say = notify or (lambda _: None)
    timings: dict[str, float] = {}
    start = time.perf_counter()
    say("designing the tube: contraction rate, metric, radius ...")
    setup = set_up(s)
    for note in setup.notes:
        say(f"warning: {note}")
    timings.update(setup.tube.timings)  # contraction_s (the rate and metric alone), tube_s
    timings["setup_s"] = time.perf_counter() - start
    start = time.perf_counter()
    guesses, plan = initial_guesses(setup, warm)
    causes = applied_problems(setup.problem, setup.loop, setup.erosion()) + list(plan.blocked if plan else ())
    ocp, fallback = sequential(s, setup, guesses, say) if not causes else (None, "")
    if fallback:
        say(f"the agent-by-agent solve gave no plan ({fallback}); solving the joint OCP")
    if ocp is None:
        ocp, solver = _joint_solve(s, setup, guesses, causes, say)
        if fallback:
            ocp = replace(ocp, report=replace(ocp.report, attempts=(f"agent by agent: {fallback}",)
                                              + ocp.report.attempts))
    timings["ocp_s"] = time.perf_counter() - start
    if _rate_along_plan(s, setup) and ocp.status == "solved":
        start = time.perf_counter()
        setup, ocp = along_plan(s, setup, solver, ocp, say)
        timings["along_plan_s"] = time.perf_counter() - start
    diagnosis = diagnose(setup, ocp) if ocp.status != "solved" else ()
    return make_result(s, setup, ocp, timings, diagnosis)


def _joint_solve(s: Scenario, setup: Setup, guesses: list[InitialGuess], causes: list[str],
                 say: Callable[[str], None]) -> tuple[OcpSolution, OcpSolver]:
    """The joint NLP's solution (or the problem shown infeasible by ``causes``) and its solver."""
    try:
        solver = build_solver(setup)
    except ValueError as exc:
        raise error_at(s, ("tube", "rate"), str(exc)) from None
    if causes:
        return not_solved(solver, guesses[-1], setup.bounds(), "no plan exists: " + "; ".join(causes)), solver
    say(f"solving the eroded OCP ({solver.nlp.size} variables, {solver.settings.name}) ...")
    return ocp_solve(solver, setup.erosion(), guesses, setup.bounds()), solver


#: Each check along the plan gets this fraction 1/PLAN_BOX_SHARE of ``tube.rate.max_boxes`` (its bound is a proof
#: whenever it stops; near a zero rate the branch and bound rarely converges and would spend the whole budget).
PLAN_BOX_SHARE = 4


def _rate_along_plan(s: Scenario, setup: Setup) -> bool:
    """Whether the scenario asks for the rate along the plan: a certified region rate of one joint tube."""
    spec = s.tube.rate
    return (isinstance(spec, IntervalRate) and spec.along_plan > 0 and not setup.tube.split
            and setup.problem.region is not None and setup.tube.contraction.method == "interval")


def with_rate(s: Scenario, setup: Setup, contraction: Contraction) -> Setup:
    """The same problem with the tube of another certified rate (same metric), its endpoints checked.

    Raises
    ------
    InputError
        As :func:`check_endpoints`.
    """
    tube = design_tube(s, setup.loop, setup.obstacles, setup.workspace, setup.problem.region, contraction,
                       setup.tube.timings.get("contraction_s", 0.0))
    check_endpoints(s, setup.loop, setup.obstacles, setup.workspace, tube)
    return replace(setup, tube=tube)


def _check_plan(s: Scenario, setup: Setup, ocp: OcpSolution) -> PlanRate:
    """The rate certified over the neighbourhood of the plan that the set-up tube visits."""
    spec = s.tube.rate
    return plan_rate(setup.loop, setup.tube.contraction.metric, ocp.plan, setup.problem.region,
                     setup.tube.state_extent(ocp.plan.t), tolerance=spec.tolerance,
                     max_boxes=max(1, spec.max_boxes // PLAN_BOX_SHARE))


def along_plan(s: Scenario, setup: Setup, solver: OcpSolver, ocp: OcpSolution,
               say: Callable[[str], None]) -> tuple[Setup, OcpSolution]:
    """Re-solve with the rate certified along the plan's tube, keeping only plans the rate covers (§4.7).

    Iteration k certifies ``c'_k`` over the neighbourhood of plan k that plan k's own tube
    (rate ``c_k``) visits. Plan k is accepted when ``c'_k ≤ c_k``: then μ_P ≤ c_k wherever its tube
    goes, which is all §4.1 asks. Plan 0 is the region's (``c_0`` holds over the whole region, which
    contains its tube). While the check lowers the rate by more than the branch and bound's
    tolerance, plan k+1 is solved with ``c_{k+1} = c'_k``, warm-started from plan k, at most
    ``tube.rate.along_plan`` times. The last accepted plan is returned, with every iteration's
    rates in its contraction's details.
    """
    spec = s.tube.rate
    region_c = setup.tube.contraction
    accepted, solved_with, checks, windows = (setup, ocp), [region_c.rate], [], None
    note = "the region's rate: no lower rate was certified along the plan"
    current_setup, current = setup, ocp
    for k in range(spec.along_plan + 1):
        check = _check_plan(s, current_setup, current)
        checks.append(check.rate)
        c_k = solved_with[-1]
        say(f"rate along plan {k}: certified {check.rate:+.5f} 1/s over its tube (solved with {c_k:+.5f}) "
            f"in {check.seconds:.2f} s")
        if check.rate > c_k:  # plan 0 needs no check (the region's rate covers it); a later plan is dropped
            note = (f"plan {k} was rejected: its tube reaches rates up to {check.rate:+.5g} > {c_k:+.5g}; "
                    f"plan {k - 1} is kept" if k else
                    f"the bound along plan 0 ({check.rate:+.5g}) is not below the region's rate {c_k:+.5g}, "
                    "which plan 0 keeps")
            break
        accepted, windows = (current_setup, current), check
        note = f"plan {k} accepted" if k else note
        gap = allowed_gap(c_k, spec.tolerance, 1.0 / float(s.horizon.T))
        if k == spec.along_plan or check.rate >= c_k - gap:
            break
        contraction = replace(region_c, rate=check.rate)
        try:
            candidate = with_rate(s, setup, contraction)
        except InputError:
            note = f"plan {k} accepted; the rate {check.rate:+.5g} gives a tube whose ends do not fit"
            break
        warm = from_plan(f"plan {k}", current.plan.t, current.plan.t, current.plan.x, current.plan.u,
                         current.plan.x_ref)
        say(f"re-solving with the rate along plan {k}, c = {check.rate:+.5f} 1/s ...")
        solution = ocp_solve(solver, candidate.erosion(), [warm], candidate.bounds())
        if solution.status != "solved":
            note = f"plan {k} accepted; the re-solve with c = {check.rate:+.5g} ended {solution.status}"
            break
        solved_with.append(check.rate)
        current_setup, current = candidate, solution
    final_setup, final = accepted
    return _with_along_plan(final_setup, region_c, solved_with, checks, note, windows), final


def _with_along_plan(final_setup: Setup, region_c: Contraction, solved_with: list[float], checks: list[float],
                     note: str, windows) -> Setup:
    """The accepted plan's set-up with the iterations of :func:`along_plan` recorded on its contraction
    (``windows``: the last accepted plan's check, or None when no plan's check was accepted)."""
    used = final_setup.tube.contraction.rate
    window = None if windows is None else PlanWindowDetails(
        plan_window_edges=windows.edges.tolist(), plan_window_rates=windows.window_rates.tolist(),
        plan_certified=windows.rate, plan_best=windows.best, plan_boxes=windows.boxes, plan_converged=windows.converged)
    along = AlongPlanDetails(rate_basis="region" if used == region_c.rate else "along the plan",
                             region_rate=region_c.rate, plan_rates_solved=solved_with, plan_rates_certified=checks,
                             plan_note=note, plan_iterations=len(checks), windows=window)
    contraction = replace(final_setup.tube.contraction, details=region_c.details, box=region_c.box,
                          law=region_c.law, plan=along)
    return replace(final_setup, tube=replace(final_setup.tube, contraction=contraction))


def make_result(s: Scenario, setup: Setup, ocp: OcpSolution, timings: dict | None = None,
                diagnosis: tuple[str, ...] = ()) -> Result:
    """The :class:`~erosion_cli.io.result.Result` of a solve of a set-up problem (not yet saved)."""
    p = setup.problem
    return Result(name=s.name, scenario_text=s.text, status=ocp.status, status_reason=ocp.reason, loop=setup.loop,
                  plan=ocp.plan, contraction=setup.tube.contraction, tube=setup.tube.radius,
                  scales=dict(setup.tube.scales),
                  erosion_scale=float("nan") if setup.tube.split else setup.tube.max_scale, obstacles=list(setup.obstacles),
                  workspace=setup.workspace, cost=setup.cost,
                  inputs=InputBounds(p.input_lower, p.input_upper, p.applied_lower, p.applied_upper),
                  report=ocp.report, dense=ocp.dense, rk4_steps=setup.settings.rk4_steps, timings=dict(timings or {}),
                  diagnosis=tuple(diagnosis), agents=setup.tube.agents, premises=ocp.premises)


def diagnose(setup: Setup, ocp: OcpSolution) -> tuple[str, ...]:
    """Why a solve failed: the reason, what relaxations of the problem say, violated constraints, narrow gaps."""
    erosion = setup.erosion()
    largest = {st.name: float(setup.tube.depth(st.name, setup.problem.t[-1])) for st in setup.problem.sets}
    lines = [ocp.reason] if ocp.reason else []
    if ocp.report.solves:  # the solver ran and failed: relaxations, and the constraints its last iterate violates
        causes = relaxed_causes(setup.problem, lambda relaxed: _converges(setup, relaxed))
        if any(c.startswith(REGION_CAUSE) for c in causes):  # the one fix: no gap or violation to chase
            return tuple(lines + causes)
        lines += causes
        lines += violations(setup.problem, setup.loop, ocp.plan, erosion, setup.settings.rk4_steps)
    lines += blocked_gaps(gaps(setup.obstacles, setup.workspace, setup.loop.state_names,
                               gap_times(setup.obstacles, setup.problem.t[-1])), largest)
    return tuple(lines)


def _converges(setup: Setup, relaxed: OcpProblem) -> bool:
    """Whether a relaxation of the set-up problem (fewer sets or bounds) solves from the straight line."""
    candidate = replace(setup, problem=relaxed)
    try:
        solver = build_solver(candidate)
    except ValueError:  # the relaxation cannot be posed: it tells nothing
        return True
    line = straight(relaxed.t, relaxed.start, relaxed.goal, setup.loop.p)
    attempt = solver.run(candidate.erosion(), solver.initial_vector(line), "relaxation")
    return attempt.success or attempt.acceptable


def warm_start_guess(s: Scenario, source: Path | str | Result) -> InitialGuess:
    """The plan of a result (or result file) as an initial guess for scenario s (``warm_start=``, ``--warm-start``).

    A plan of another grid is interpolated onto the scenario's nodes; a plan of another horizon is
    stretched in time first (node k of the stored plan at ``t_k T / T_stored``): only a guess, its
    path kept and its speeds not.

    Raises
    ------
    InputError
        When the file is not a usable result file, or its states or inputs differ from the scenario's.
    """
    stored = source if isinstance(source, Result) else load_result(source)
    path = stored.path or stored.name
    states, inputs = model_dimensions(s.model)
    if list(stored.loop.state_names) != list(states) or list(stored.loop.input_names) != list(inputs):
        raise InputError(str(path), f"warm start: its states {list(stored.loop.state_names)} and inputs "
                                    f"{list(stored.loop.input_names)} differ from the scenario's {states} and {inputs}")
    T = float(s.horizon.T)
    t = np.linspace(0.0, T, s.horizon.intervals + 1)
    plan = stored.plan
    T_stored = float(plan.t[-1])
    label = f"warm start from {path}"
    if abs(T_stored - T) > 1e-9 * max(1.0, T):
        label += f" (its horizon {T_stored:g} s stretched to {T:g} s)"
    return from_plan(label, t, plan.t * (T / T_stored), plan.x, plan.u, plan.x_ref)
