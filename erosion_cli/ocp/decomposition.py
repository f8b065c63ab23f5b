"""A swarm's OCP solved agent by agent, accepted only by the joint checks (docs/theory.md §16.4).

When the agents are coupled only through their pairwise separations (the
closed loop, the noise, the input map, the cost and every other set split into
one block per agent), agent a's OCP is its own sub-problem (its states, inputs,
start, goal, cost, obstacles and the joint erosion of its sets) plus the
separations from the agents planned before it, whose plans are fixed data: at
node k

    ‖p_a(t_k) − p_b(t_k)‖ ≥ D + √2·E_ab,k + M_a,k + M_b,k,

with E_ab the joint node erosion of the pair (``(d_a + d_b)/√2`` in the pair's
coordinates), M_a agent a's node margin (a variable of its NLP, as in the
joint transcription) and M_b agent b's node margin recomputed from b's plan (a
number). In agent a's NLP each partner is a point moving through ``p_b(t_k)``
with the depth ``D + √2·E_ab,k + M_b,k``; only the partners that come near (on
the guess, then on each solution) get rows, and every planned partner is
re-checked at every node after each solve (the screening of
:mod:`erosion_cli.ocp.screening`, per partner).

The order is the agents' order. An agent tries its own guesses (the joint
guesses restricted to it), then guesses bent away from the planned agents,
then a continuation over the partners' depths; one that still fails is retried
once after the others. The assembled plan is then given to the joint checks
unchanged (:class:`erosion_cli.ocp.acceptance.PlanChecks`): the dense replay, every
premise and every pair's node rule at every node. The guarantee rests on those
checks alone; the decomposition is a heuristic that may fail (an agent boxed in
by the ones before it), and then the joint solve runs.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from ..geometry.motion import Motion
from ..geometry.sets import Sphere, separation_indices
from ..model.cost import CostModel
from ..model.models import ClosedLoop, make_closed_loop
from ..tube.agents import AgentSplitError, agent_blocks
from . import screening
from .acceptance import PlanChecks
from .clearance import MotionGroup, state_groups
from .initial_guess import InitialGuess
from .problem import Erosion, OcpProblem, TubeBounds
from .solver import Attempt, OcpSolution, OcpSolver, Plan, SolverReport
from .solver_options import SolverSettings


class NotDecomposable(ValueError):
    """The problem does not split into agents coupled only by their separations (the message says why)."""


@dataclass(frozen=True)
class AgentPart:
    """One agent's block of the joint problem.

    Attributes
    ----------
    states, inputs : tuple of int
        Its state and input indices in the joint problem (increasing).
    positions : tuple of int
        Its position coordinates (joint state indices), in the order of the separations' axes.
    sets : tuple of int
        Indices into the joint ``problem.sets`` of its own sets (obstacles, workspace).
    loop : ClosedLoop
        Its own closed loop on ``states`` and ``inputs``.
    """

    states: tuple[int, ...]
    inputs: tuple[int, ...]
    positions: tuple[int, ...]
    sets: tuple[int, ...]
    loop: ClosedLoop

    def local(self, joint: tuple[int, ...]) -> tuple[int, ...]:
        """Joint state indices as indices among this agent's states."""
        return tuple(self.states.index(i) for i in joint)


@dataclass(frozen=True)
class AgentSplit:
    """The agents of a problem and the set index of each pair's separation.

    Attributes
    ----------
    parts : tuple of AgentPart
    pairs : dict
        ``(a, b)`` with a < b → index into ``problem.sets`` of their separation.
    distance : float
        The separation distance D (the same for every pair).
    """

    parts: tuple[AgentPart, ...]
    pairs: dict[tuple[int, int], int]
    distance: float

    def pair(self, a: int, b: int) -> int:
        """The set index of the separation of agents a and b (either order)."""
        return self.pairs[(min(a, b), max(a, b))]


def _positions(problem: OcpProblem) -> tuple[list[tuple[int, ...]], dict[tuple[int, int], int], float]:
    """The agents' positions in order of first appearance in the separations, the pairs and D."""
    positions: list[tuple[int, ...]] = []
    pairs: dict[tuple[int, int], int] = {}
    distances = set()
    separations = set(separation_indices(list(problem.sets)))
    for i, st in enumerate(problem.sets):
        if i in separations:
            halves = (st.axes[:st.half], st.axes[st.half:])
            ids = []
            for h in halves:
                if h not in positions:
                    positions.append(h)
                ids.append(positions.index(h))
            pairs[(min(ids), max(ids))] = i
            distances.add(float(st.distance_min))
    if len(positions) < 2:
        raise NotDecomposable("there are no pairwise separations, so no agents to solve one by one")
    if len(distances) != 1:
        raise NotDecomposable("the separations have different distances")
    k = len(positions)
    if len(pairs) != k * (k - 1) // 2:
        raise NotDecomposable("not every pair of agents has a separation")
    return positions, pairs, distances.pop()


def _owner(columns: np.ndarray, states: list[tuple[int, ...]], what: str) -> int:
    """The one agent whose states hold every non-zero of ``columns`` (n,)."""
    nonzero = set(np.flatnonzero(columns).tolist())
    owners = [a for a, s in enumerate(states) if nonzero & set(s)]
    if len(owners) != 1 or not nonzero <= set(states[owners[0]]):
        raise NotDecomposable(f"{what} acts on the states of {len(owners)} agents, not of one")
    return owners[0]


def _agent_loop(loop: ClosedLoop, states: tuple[int, ...], inputs: tuple[int, ...]) -> ClosedLoop:
    """The closed loop of one agent's states and inputs (a linear loop of a model with ``A``, ``B``)."""
    params = loop.parameters
    if "A" not in params or "B" not in params:
        raise NotDecomposable(f"the {loop.model} model has no matrices A, B to split by agent")
    ix = np.ix_(states, states)
    part = {"A": np.asarray(params["A"], float)[ix], "B": np.asarray(params["B"], float)[np.ix_(states, inputs)]}
    if "K" in params:
        part["K"] = np.asarray(params["K"], float)[np.ix_(inputs, states)]
    noise = loop.noise[list(states)]
    return make_closed_loop(loop.model, loop.feedback, tuple(loop.state_names[i] for i in states),
                            tuple(loop.input_names[i] for i in inputs), noise[:, np.any(noise != 0, axis=0)], part)


def agent_split(problem: OcpProblem, loop: ClosedLoop) -> AgentSplit:
    """The agents of a problem, when nothing but the separations couples them.

    Raises
    ------
    NotDecomposable
        When the closed loop, the noise, an input, a set, a rate region or an applied-input
        bound couples the agents (or there are no agents).
    """
    if not loop.is_linear:
        raise NotDecomposable("the closed loop is not linear")
    if problem.region is not None or problem.applied_bounded.size:
        raise NotDecomposable("a rate region or applied-input limits are not split by agent")
    positions, pairs, distance = _positions(problem)
    try:
        blocks = agent_blocks(loop.A_cl, loop.noise, positions, loop.state_names)
    except AgentSplitError as exc:
        raise NotDecomposable(str(exc)) from None
    K = loop.parameters.get("K")
    gain = np.abs(np.asarray(K, float)) if K is not None else np.zeros((loop.p, loop.n))
    # The law w = u + K (x − r) reads K's row, the input drives B's column: both on one agent's states.
    owner = [_owner(np.abs(loop.B_u[:, i]) + gain[i], blocks, f"input {loop.input_names[i]}") for i in range(loop.p)]
    sets = [[] for _ in blocks]
    separations = set(separation_indices(list(problem.sets)))
    for i, st in enumerate(problem.sets):
        if i not in separations:
            sets[_owner(np.isin(np.arange(loop.n), st.axes), blocks, f"set {st.name!r}")].append(i)
    parts = []
    for a, block in enumerate(blocks):
        inputs = tuple(i for i in range(loop.p) if owner[i] == a)
        parts.append(AgentPart(block, inputs, positions[a], tuple(sets[a]), _agent_loop(loop, block, inputs)))
    return AgentSplit(tuple(parts), pairs, distance)


def _restricted(part: AgentPart, grp: MotionGroup) -> MotionGroup:
    """A joint motion group of an agent's coordinates on the agent's own states."""
    if not set(grp.support) <= set(part.states):
        raise NotDecomposable("a motion bound reads the states of several agents")
    return MotionGroup(grp.C[:, list(part.states)], grp.curvature, grp.acceleration, part.local(grp.support))


def agent_groups(part: AgentPart, sets: list, joint_sets: list, groups: list[MotionGroup]) -> list[MotionGroup]:
    """The joint motion groups of an agent's coordinates, restricted to its states, in the order of its sets.

    ``sets`` are the agent's sets in its own coordinates, ``joint_sets`` and ``groups`` the joint
    problem's sets and motion groups (:func:`erosion_cli.ocp.clearance.state_groups` order).
    """
    joint_axes = state_groups(joint_sets)
    return [_restricted(part, groups[joint_axes.index(tuple(part.states[i] for i in axes))])
            for axes in state_groups(sets)]


def _agent_cost(cost: CostModel, part: AgentPart) -> CostModel:
    """The joint cost's terms on one agent's states and inputs (the cost is a sum of per-component terms)."""
    s, u = list(part.states), list(part.inputs)
    return CostModel(cost.guess[s], cost.input[u], cost.reference[s], cost.terminal[s], cost.start[s], cost.goal[s],
                     cost.T, cost.uses_reference)


def agent_problem(problem: OcpProblem, part: AgentPart, partners: list[Sphere]) -> OcpProblem:
    """Agent a's sub-problem: its own states, inputs, cost and sets, plus the spheres of its partners."""
    s, u = list(part.states), list(part.inputs)
    own = tuple(replace(problem.sets[i], axes=part.local(problem.sets[i].axes)) for i in part.sets)
    fixed = tuple(part.states.index(i) for i in problem.fixed if i in part.states)
    return OcpProblem(problem.t, problem.start[s], problem.goal[s], fixed, problem.input_lower[u],
                      problem.input_upper[u], problem.applied_lower[u], problem.applied_upper[u],
                      _agent_cost(problem.cost, part), own + tuple(partners), None)


@dataclass(frozen=True)
class AgentPlan:
    """One agent's accepted sub-plan, as data for the agents after it.

    Attributes
    ----------
    x : ndarray, shape (N+1, n_a)
    u : ndarray, shape (N, p_a)
    x_ref : ndarray, shape (N, n_a)
    positions : ndarray, shape (N+1, d)
        Its positions at the nodes.
    margin : ndarray, shape (N+1,)
        Its positions' node margin M (:func:`erosion_cli.ocp.screening.node_margins`, the joint η).
    """

    x: np.ndarray
    u: np.ndarray
    x_ref: np.ndarray
    positions: np.ndarray
    margin: np.ndarray


@dataclass(frozen=True)
class AgentOutcome:
    """What one agent's sequential solve gave.

    Attributes
    ----------
    agent : int
    plan : AgentPlan or None
        None when no sub-plan converged clear of every planned partner.
    attempt : Attempt
        Its last solver call (iterations and times summed over its calls).
    partners : int
        Planned partners with rows in its last NLP.
    variables, constraints : int
        Size of its last NLP.
    build_s : float
        Time to build its NLPs, seconds.
    line : str
        One line for the report.
    """

    agent: int
    plan: AgentPlan | None
    attempt: Attempt
    partners: int
    variables: int
    constraints: int
    build_s: float
    line: str


#: Bent guesses an agent tries after its own ones fail (:meth:`Sequential.detours`).
DETOURS = 4

#: The partners' depth scales of the continuation that follows failed guesses (the last is the problem itself).
CONTINUATION = (0.0, 0.25, 0.5, 0.75, 1.0)


def partners_scaled(erosion: Erosion, partners: int, scale: float) -> Erosion:
    """``erosion`` with its last ``partners`` set rows (an agent's partners, :meth:`Sequential.agent_solver`) × scale."""
    sets = erosion.sets.copy()
    if partners:
        sets[-partners:] *= scale
    return Erosion(sets, erosion.states, erosion.applied)


class Sequential:
    """The agents of one split problem, planned one after another against the ones planned before.

    Parameters
    ----------
    problem : OcpProblem
        The joint problem.
    split : AgentSplit
    checks : PlanChecks
        The joint checks (their motion groups and η are the sub-problems' too).
    erosion : Erosion
        The joint node erosion.
    settings : SolverSettings
    length_scale : float
        The joint problem's length scale (the margins' smoothing).
    """

    def __init__(self, problem: OcpProblem, split: AgentSplit, checks: PlanChecks, erosion: Erosion,
                 settings: SolverSettings, length_scale: float) -> None:
        self.problem, self.split, self.checks, self.erosion = problem, split, checks, erosion
        self.settings, self.length_scale = settings, length_scale
        self.planned: dict[int, AgentPlan] = {}
        joint_axes = state_groups(list(problem.sets))
        self.position_groups = [[_restricted(part, checks.groups[joint_axes.index(part.positions)])]
                                for part in split.parts]

    def margin(self, a: int, x: np.ndarray, u: np.ndarray, x_ref: np.ndarray) -> np.ndarray:
        """Agent a's position node margin (N+1,) on its plan, with the joint motion bound and η."""
        part = self.split.parts[a]
        return screening.node_margins(part.loop, self.position_groups[a], self.problem.h, self.checks.eta,
                                      x, u, x_ref)[0]

    def partner_rule(self, a: int, positions: np.ndarray, margin: np.ndarray) -> tuple[list[int], np.ndarray,
                                                                                     np.ndarray]:
        """The planned partners of agent a, the node slack and the required gap at each node, (B, N+1) each.

        slack = ``‖p_a − p_b‖ − D − √2·E_ab − M_a − M_b``, required = ``D + √2·E_ab + M_a + M_b``: the
        joint pair node rule times √2 (:func:`erosion_cli.ocp.screening.node_slack`), so the slack is ≥ 0
        exactly where the joint check passes the pair at the node.
        """
        others = sorted(self.planned)
        if not others:
            return others, np.zeros((0, positions.shape[0])), np.zeros((0, positions.shape[0]))
        p_b = np.stack([self.planned[b].positions for b in others])  # (B, N+1, d)
        M_b = np.stack([self.planned[b].margin for b in others])
        E = np.stack([self.erosion.sets[self.split.pair(a, b)] for b in others])
        required = self.split.distance + np.sqrt(2.0) * E + margin[None] + M_b
        return others, np.linalg.norm(positions[None] - p_b, axis=2) - required, required

    def near(self, a: int, positions: np.ndarray, margin: np.ndarray) -> tuple[set[int], float]:
        """The planned partners that come near agent a (slack below SCREEN_FACTOR × required), and the least slack."""
        others, slack, required = self.partner_rule(a, positions, margin)
        near = (slack < screening.SCREEN_FACTOR * required).any(axis=1)
        return {b for b, hit in zip(others, near) if hit}, float(slack.min(initial=np.inf))

    def agent_solver(self, a: int, partners: set[int]) -> tuple[OcpSolver, Erosion]:
        """Agent a's NLP with the moving spheres of ``partners`` (planned agents), and its node erosion.

        A partner b is a point moving through ``p_b(t_k)`` (a piecewise-linear motion through the
        nodes, read only at the nodes) with the depth ``D + √2·E_ab,k + M_b,k``; its rows are the
        erosion's last ``len(partners)`` rows (so :func:`partners_scaled` can shrink them).
        """
        part, t, E = self.split.parts[a], self.problem.t, self.erosion
        local = part.local(part.positions)
        spheres, rows = [], [E.sets[list(part.sets)]]
        for b in sorted(partners):
            p_b = self.planned[b].positions
            spheres.append(Sphere(f"agent {b}", local, p_b[0].copy(), 0.0, Motion.path(t, p_b - p_b[0])))
            rows.append((self.split.distance + np.sqrt(2.0) * E.sets[self.split.pair(a, b)]
                         + self.planned[b].margin)[None])
        problem = agent_problem(self.problem, part, spheres)
        groups = agent_groups(part, list(problem.sets), list(self.problem.sets), self.checks.groups)
        erosion = Erosion(np.vstack(rows), E.states[list(part.states)], np.zeros((0, self.problem.N)))
        return OcpSolver(problem, part.loop, groups, [], self.settings, self.length_scale), erosion

    def detours(self, a: int, guess: InitialGuess) -> list[InitialGuess]:
        """Agent a's guess bent away from the planned agents: the first :data:`DETOURS` of the bumps
        ``± s·sin(π t/T)`` along each position axis (s = 1 and 2 times the largest required gap), those
        that keep the planned agents farthest first (least node slack on the bent guess, largest first).

        Only initial guesses: tried after the given ones fail (an agent whose straight way is taken
        may pass above, below or beside the others).
        """
        part, t = self.split.parts[a], self.problem.t
        local = list(part.local(part.positions))
        margin = self.margin(a, guess.x, guess.u, guess.x_ref)
        others, slack, required = self.partner_rule(a, guess.x[:, local], margin)
        if not others:
            return []
        bump = np.sin(np.pi * (t - t[0]) / (t[-1] - t[0]))
        ranked = []
        for size in (1.0, 2.0):
            for axis, sign in ((axis, sign) for axis in range(len(local)) for sign in (1.0, -1.0)):
                x, x_ref = guess.x.copy(), guess.x_ref.copy()
                x[:, local[axis]] += sign * size * float(required.max()) * bump
                x_ref[:, local[axis]] += sign * size * float(required.max()) * bump[:-1]
                least = self.partner_rule(a, x[:, local], margin)[1].min()
                label = f"{guess.label} bent by {sign * size:+g} gaps along its position axis {axis}"
                ranked.append((-least, label, InitialGuess(label, x, guess.u, x_ref)))
        return [g for _, _, g in sorted(ranked, key=lambda item: item[:2])[:DETOURS]]

    def _converged(self, solver: OcpSolver, erosion: Erosion, guesses: list[InitialGuess],
                   partners: int) -> list[Attempt]:
        """Solver calls from each guess in turn until one converges (or stops at the acceptable level).

        When none does, a continuation from the first guess: the partners' depths scaled by
        :data:`CONTINUATION` in turn, each solve from the last one's plan (the last scale is 1).
        """
        calls = []
        for guess in guesses:
            calls.append(solver.run(erosion, solver.initial_vector(guess), guess.label))
            if calls[-1].success or calls[-1].acceptable:
                return calls
        if not partners or not guesses:
            return calls
        v = solver.initial_vector(guesses[0])
        for scale in CONTINUATION:
            calls.append(solver.run(partners_scaled(erosion, partners, scale), v,
                                    f"{guesses[0].label}, partners' depths × {scale:g}"))
            if not (calls[-1].success or calls[-1].acceptable):
                break
            v = calls[-1].v
        return calls

    def solve_agent(self, a: int, guesses: list[InitialGuess]) -> AgentOutcome:
        """Agent a's sub-plan clear of every planned agent at every node (node rule), or None.

        The partners that come near on a guess get rows; after each converged solve every planned
        agent is re-checked, the ones that come near are added and the solve repeats from the
        sub-plan, at most :data:`~erosion_cli.ocp.screening.MAX_ROUNDS` times.
        """
        part = self.split.parts[a]
        local = list(part.local(part.positions))
        partners: set[int] = set()
        for g in guesses:
            partners |= self.near(a, g.x[:, local], self.margin(a, g.x, g.u, g.x_ref))[0]
        calls: list[Attempt] = []
        build_s, start = 0.0, guesses + self.detours(a, guesses[0]) if guesses else guesses
        for _ in range(screening.MAX_ROUNDS + 1):
            began = time.perf_counter()
            solver, erosion = self.agent_solver(a, partners)
            build_s += time.perf_counter() - began
            calls += self._converged(solver, erosion, start, len(partners))
            last = calls[-1]
            size = (solver.nlp.size, int(solver.nlp.lbg.size))
            if not (last.success or last.acceptable):
                return self._outcome(a, None, calls, partners, size, build_s, f"did not converge ({last.status})")
            plan = solver.plan(last.v)
            margin = self.margin(a, plan.x, plan.u, plan.x_ref)
            more, least = self.near(a, plan.x[:, local], margin)
            if least >= 0.0:
                done = AgentPlan(plan.x, plan.u, plan.x_ref, plan.x[:, local], margin)
                return self._outcome(a, done, calls, partners, size, build_s, "clear of every planned agent")
            if more <= partners:
                return self._outcome(a, None, calls, partners, size, build_s,
                                     f"a planned agent is {-least:.3g} too close with its rows in the NLP")
            partners |= more
            start = [InitialGuess("its previous sub-plan", plan.x, plan.u, plan.x_ref)]
        return self._outcome(a, None, calls, partners, size, build_s, "still too close after the last round")

    def _outcome(self, a: int, plan: AgentPlan | None, calls: list[Attempt], partners: set[int],
                 size: tuple[int, int], build_s: float, why: str) -> AgentOutcome:
        """The record of agent a's solve over its calls."""
        last = calls[-1]
        summed = Attempt(f"agent {a}", last.v, last.status, last.success, sum(c.iterations for c in calls),
                         sum(c.seconds for c in calls), last.objective, last.acceptable,
                         cpu_seconds=sum(c.cpu_seconds for c in calls), calls=sum(c.calls for c in calls))
        line = (f"agent {a}: {why}; {summed.iterations} iterations in {summed.calls} call(s), {summed.seconds:.2f} s, "
                f"{len(partners)} of {len(self.planned)} planned agents with rows, J = {last.objective:.6g}")
        return AgentOutcome(a, plan, summed, len(partners), size[0], size[1], build_s, line)

    def plan_all(self, guesses: list[InitialGuess], say: Callable[[str], None]) -> tuple[list[AgentOutcome], str]:
        """Plan every agent in order (a failed one retried once after the others); the reason of a failure or ''.

        ``guesses`` are joint initial guesses, each restricted to every agent's states and inputs.
        """
        queue, retried, outcomes = list(range(len(self.split.parts))), set(), []
        while queue:
            a = queue.pop(0)
            part = self.split.parts[a]
            own = [InitialGuess(g.label, g.x[:, list(part.states)], g.u[:, list(part.inputs)],
                                g.x_ref[:, list(part.states)]) for g in guesses]
            outcomes.append(self.solve_agent(a, own))
            say(outcomes[-1].line)
            if outcomes[-1].plan is not None:
                self.planned[a] = outcomes[-1].plan
            elif a in retried:
                return outcomes, f"agent {a} found no sub-plan, first in order and again after the others"
            else:
                retried.add(a)
                queue.append(a)
        return outcomes, ""

    def joint_plan(self) -> Plan:
        """The planned agents' sub-plans side by side: the joint plan (every agent planned)."""
        N, n, p = self.problem.N, self.checks.loop.n, self.checks.loop.p
        x, u, x_ref = np.zeros((N + 1, n)), np.zeros((N, p)), np.zeros((N, n))
        for a, done in self.planned.items():
            part = self.split.parts[a]
            x[:, list(part.states)], u[:, list(part.inputs)] = done.x, done.u
            x_ref[:, list(part.states)] = done.x_ref
        return Plan(self.problem.t, x, u, x_ref)


def sequential_solve(sequence: Sequential, guesses: list[InitialGuess], bounds: TubeBounds,
                     say: Callable[[str], None]) -> tuple[OcpSolution | None, str]:
    """The agents planned one by one, then the assembled plan given to the joint checks unchanged.

    Returns ``(solution, '')`` when every agent converged and the joint plan passes every check
    (status ``solved``, the report's ``decomposition`` 'sequential'), else ``(None, reason)``: the
    caller runs the joint solve.
    """
    outcomes, failure = sequence.plan_all(guesses, say)
    if failure:
        return None, failure
    plan = sequence.joint_plan()
    checks, erosion = sequence.checks, sequence.erosion
    rows = sum(o.partners for o in outcomes) * (sequence.problem.N + 1)
    dense, premises = checks.check(plan, erosion, bounds, rows)
    if not (dense.clear and premises.passed):
        why = "the dense replay enters an inflated set" if not dense.clear else premises.reason()
        return None, f"the assembled plan fails the joint checks: {why}"
    attempts = [o.attempt for o in outcomes]
    pairs = checks.pair_check(erosion, plan, rows)
    last = {o.agent: o for o in outcomes}  # a retried agent's last outcome is the one planned
    success = all(o.attempt.success for o in last.values())
    report = SolverReport(
        return_status="Solve_Succeeded" if success else "Solved_To_Acceptable_Level", success=success,
        iterations=sum(a.iterations for a in attempts), solve_time_s=sum(a.seconds for a in attempts),
        objective=sum(o.attempt.objective for o in last.values()), solves=sum(a.calls for a in attempts),
        variables=sum(o.variables for o in last.values()), constraints=sum(o.constraints for o in last.values()),
        transcription_s=sum(o.build_s for o in outcomes), solver=sequence.settings.name,
        attempts=tuple(o.line for o in outcomes), pair_items=pairs.items, pair_rows=pairs.rows,
        pair_min_slack=pairs.min_slack, decomposition="sequential")
    reason = "" if success else ("an agent's solver stopped at its acceptable level, not at its tolerance; every "
                                 "premise re-checked on the joint plan holds with its full margin")
    return OcpSolution(plan, report, dense, "solved", reason, premises), ""
