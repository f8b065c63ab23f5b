"""Solving the eroded optimal control problem: solver set-up, initial guesses, retries, the witness.

The NLP is built once (:mod:`erosion_cli.ocp.transcription`); its erosion is a
parameter, so retries (another initial guess, a homotopy from zero erosion) and
other tightening rules reuse the built solver. A plan is accepted only when the
solver converged *and* the independent dense replay
(:func:`erosion_cli.ocp.clearance.dense_check`) keeps it outside every inflated set
*and* every other premise of the guarantee holds on it
(:func:`erosion_cli.ocp.premises.check_premises`); a converged plan that fails
either is ``unverified``, never certified.

Converged means the solver met its own tolerance (:data:`~erosion_cli.ocp.solver_options.CONVERGED`), not
CasADi's ``success``, which is also true at IPOPT's acceptable level
(:data:`~erosion_cli.ocp.solver_options.ACCEPTABLE`: a constraint violation up to 10⁻²). An acceptable-level
plan is accepted only when the re-checks pass with their full margins, and
its status reason says so.
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from dataclasses import dataclass, replace
from typing import Iterator

import casadi as ca
import numpy as np

from .acceptance import PlanChecks, plan_checks
from .clearance import DenseCheck, MotionGroup, dense_check
from .initial_guess import InitialGuess
from ..model.models import ClosedLoop
from .problem import Erosion, OcpProblem, TubeBounds
from ..geometry.sets import relative
from .premises import Premises
from .solver_options import FATROP_BOUND_RELAX, WARM_START, SolverSettings, classify, solver_options
from . import screening
from .transcription import SMOOTHING, Nlp, Transcription, node_offsets, parameter_vector

@dataclass(frozen=True)
class Plan:
    """The nominal solution.

    Attributes
    ----------
    t : ndarray, shape (N+1,)
        Node times, seconds.
    x : ndarray, shape (N+1, n)
        Deterministic closed-loop states at the nodes.
    u : ndarray, shape (N, p)
        Feed-forward input, constant on ``[t_k, t_{k+1})``.
    x_ref : ndarray, shape (N, n)
        Reference of the feedback law, constant on ``[t_k, t_{k+1})`` (zeros when unused).
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    x_ref: np.ndarray


@dataclass(frozen=True)
class SolverReport:
    """What the solver said, summed over the attempts.

    Attributes
    ----------
    return_status : str
        The accepted (or last) attempt's status.
    success : bool
        The accepted attempt converged.
    iterations : int
        Iterations over all attempts.
    solve_time_s : float
        Wall time inside the solver, seconds.
    objective : float
        J_d of the returned plan.
    solves : int
        Solver calls.
    variables, constraints : int
        Size of the NLP.
    transcription_s : float
        Time to build the NLP and the solver, seconds.
    solver : str
    attempts : tuple of str
        One line per attempt: initial guess, erosion factor, status, iterations.
    pair_items, pair_rows : int
        Screened (pair, node) items (pairs × (N+1)), and those with rows in the last NLP
        (:mod:`erosion_cli.ocp.screening`); 0 and 0 without screened pairs.
    pair_min_slack : float
        Least node slack of every screened pair on the returned plan, rows or not
        (:attr:`erosion_cli.ocp.screening.PairCheck.min_slack`); ``inf`` without screened pairs.
    decomposition : {'joint', 'sequential'}
        How the plan was found: one NLP of the whole problem, or agent by agent
        (:mod:`erosion_cli.ocp.decomposition`; then ``attempts`` holds one line per agent, and
        ``variables``, ``constraints`` and ``transcription_s`` are summed over the agents' NLPs).
        Either way the plan passed the same joint checks.
    """

    return_status: str
    success: bool
    iterations: int
    solve_time_s: float
    objective: float
    solves: int
    variables: int
    constraints: int
    transcription_s: float
    solver: str = "ipopt"
    attempts: tuple[str, ...] = ()
    pair_items: int = 0
    pair_rows: int = 0
    pair_min_slack: float = float("inf")
    decomposition: str = "joint"


@dataclass(frozen=True)
class OcpSolution:
    """Plan, solver report, witness and the verdict on the plan.

    Attributes
    ----------
    plan : Plan
    report : SolverReport
    dense : DenseCheck
    status : {'solved', 'unverified', 'failed'}
        ``solved``: converged, clear on the dense replay and every premise holds (with screened
        pairs, every pair meets its node rule at every node); ``unverified``: converged (or at the
        acceptable level) but the replay enters an inflated set or a premise fails (no guarantee);
        ``failed``: not converged.
    reason : str
        Why the status is not ``solved``; for a plan accepted at the solver's acceptable level, that
        it was (empty otherwise).
    premises : Premises or None
        The premises re-checked on the plan (None for a plan shown infeasible before any solve).
    """

    plan: Plan
    report: SolverReport
    dense: DenseCheck
    status: str
    reason: str = ""
    premises: Premises | None = None


@contextlib.contextmanager
def interrupts_recorded() -> Iterator[dict]:
    """Record Ctrl-C during a solve, which CasADi turns into an ordinary solver failure.

    Yields a dict whose ``'hit'`` entry becomes True on SIGINT; the caller
    re-raises KeyboardInterrupt so that nothing is written for an interrupted solve.
    """
    state = {"hit": False}
    if threading.current_thread() is not threading.main_thread():
        yield state
        return
    previous = signal.getsignal(signal.SIGINT)

    def handler(signum, frame):  # noqa: ARG001 - signal handler signature
        state["hit"] = True
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, handler)
    try:
        yield state
    finally:
        signal.signal(signal.SIGINT, previous)


@dataclass
class Attempt:
    """One solver call.

    ``seconds`` is the wall time of the call, ``cpu_seconds`` the CPU time this process spent in it
    (all its threads): on a machine shared with other work the wall time grows with the load, the
    CPU time hardly.

    ``success``: the solver met its own tolerance (:data:`CONVERGED`); ``acceptable``: it stopped at
    its acceptable level (:data:`ACCEPTABLE`) instead.

    ``lam_x`` (variables,) and ``lam_g`` (rows of g,) are the multipliers of the (last) call, on the
    NLP it solved. With screened pairs :meth:`OcpSolver.run` may make several calls (``calls``):
    its attempt sums their iterations and times and keeps the last call's point and multipliers.
    """

    label: str
    v: np.ndarray
    status: str
    success: bool
    iterations: int
    seconds: float
    objective: float
    acceptable: bool = False
    lam_x: np.ndarray | None = None
    lam_g: np.ndarray | None = None
    cpu_seconds: float = float("nan")
    calls: int = 1


def _shrunk(lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Variable bounds moved inwards by ``2·FATROP_BOUND_RELAX·max(1, |bound|)`` where the box has room."""
    lo, hi = lower.copy(), upper.copy()
    room_lo = np.where(np.isfinite(lo), 2 * FATROP_BOUND_RELAX * np.maximum(1.0, np.abs(lo)), 0.0)
    room_hi = np.where(np.isfinite(hi), 2 * FATROP_BOUND_RELAX * np.maximum(1.0, np.abs(hi)), 0.0)
    wide = lo + room_lo < hi - room_hi
    lo[wide] += room_lo[wide]
    hi[wide] -= room_hi[wide]
    return lo, hi


class OcpSolver:
    """The eroded OCP of one problem, built once and solved for any erosion and initial guess.

    Parameters
    ----------
    problem : OcpProblem
    loop : ClosedLoop
    groups : list of MotionGroup
        Motion groups of the sets' coordinates (see :func:`motion_groups`).
    applied_groups : list of MotionGroup
        One per bounded applied input.
    settings : SolverSettings
    length_scale : float
        Length of the scene, for the smoothing of the margins.
    screen : bool
        Screen the pairwise separations with IPOPT (default); False puts every pair's rows in every stage.

    With IPOPT the pairwise separations are screened (:mod:`erosion_cli.ocp.screening`): their rows
    are in the NLP only at the (pair, node) items near activity, and :meth:`run` adds items and
    solves again until every pair meets its node rule at every node. FATROP, which needs every
    row in its stage, gets every pair at every node, and so does IPOPT with ``screen=False``
    (``erosion mpc``, whose warm start takes the tail of the previous NLP, :meth:`Nlp.tail`).
    """

    def __init__(self, problem: OcpProblem, loop: ClosedLoop, groups: list[MotionGroup],
                 applied_groups: list[MotionGroup], settings: SolverSettings, length_scale: float,
                 screen: bool = True) -> None:
        started = time.perf_counter()
        self.problem, self.loop, self.settings = problem, loop, settings
        self._checks = plan_checks(problem, loop, groups, SMOOTHING * length_scale, settings.dense_substeps,
                                   settings.rk4_steps, screen and settings.name == "ipopt")
        self.groups, self.group_of_set, self.screened = groups, self._checks.group_of_set, self._checks.screened
        self.transcription = Transcription(problem, loop, groups, self.group_of_set, applied_groups,
                                           settings.rk4_steps, length_scale, self.screened)
        self.items = np.zeros((0, 2), np.int64)
        self.warm = False
        self._build(self.items)
        self.offsets = node_offsets(problem)
        self.last: Attempt | None = None  # the latest call of run()
        self.build_s = time.perf_counter() - started

    def _build(self, items: np.ndarray, warm: bool = False) -> None:
        """The NLP and its solver with the screened sets' rows at ``items`` (P, 2).

        ``warm``: IPOPT starts from the given multipliers with a small barrier parameter
        (:data:`WARM_START`), for a re-solve from a converged plan.
        """
        self.items = items
        self.nlp = self.transcription.nlp(items)
        plugin, options = solver_options(self.settings, self.nlp)
        if warm and plugin == "ipopt":
            options["ipopt"].update(WARM_START)
        nlp = self.nlp.nlp
        self.solver = ca.nlpsol("eroded_ocp", plugin, {"x": nlp.x, "p": nlp.p, "f": nlp.f, "g": nlp.g}, options)
        # IPOPT projects its result onto the original bounds (honor_original_bounds); FATROP does not.
        self.lbx, self.ubx = _shrunk(self.nlp.lbx, self.nlp.ubx) if plugin == "fatrop" else \
            (self.nlp.lbx, self.nlp.ubx)

    @property
    def checks(self) -> PlanChecks:
        """The acceptance checks of the solver's current ``problem`` and ``loop`` (a caller may swap the problem
        the checks see, e.g. a narrower region, while the NLP keeps the one it was built with)."""
        return replace(self._checks, problem=self.problem, loop=self.loop)

    @property
    def pair_count(self) -> tuple[int, int]:
        """Screened (set, node) items with rows in the NLP, and all of them."""
        return int(self.items.shape[0]), len(self.screened) * (self.problem.N + 1)

    def pair_check(self, erosion: Erosion, v: np.ndarray) -> screening.PairCheck:
        """Every screened pair's node rule at every node of the plan in ``v``, recomputed from the plan
        (:meth:`erosion_cli.ocp.acceptance.PlanChecks.pair_check`), whatever rows the solver had."""
        return self.checks.pair_check(erosion, self.plan(v), self.pair_count[0])

    def screen(self, erosion: Erosion, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Node slack of every screened set (len screened, N+1) at a variable vector, and the items near activity."""
        return self.checks.screen(erosion, self.plan(v))

    def initial_vector(self, guess: InitialGuess) -> np.ndarray:
        """The NLP variables for an initial guess of states, inputs and references."""
        L, N, problem = self.nlp.layout, self.nlp.N, self.problem
        stages = np.zeros((L.stage_size, N))
        last = np.zeros(L.last_size)
        stages[L.blocks["x"]] = guess.x[:N].T
        last[L.last["x"]] = guess.x[N]
        stages[L.blocks["u"]] = np.clip(guess.u.T, self.nlp.lbx[L.blocks["u"]][:, None],
                                        self.nlp.ubx[L.blocks["u"]][:, None])
        if L.reference:
            stages[L.blocks["r"]] = guess.x_ref.T
        margins = self._guess_margins(guess)  # (g, N)
        if L.groups:
            stages[L.blocks["s"]][:, 1:] = margins[:, :-1]
            last[L.last["s"]] = margins[:, -1]
            node = np.maximum(np.hstack([np.zeros((L.groups, 1)), margins]), np.hstack([margins, margins[:, -1:]]))
            stages[L.blocks["M"]] = node[:, :N]
            last[L.last["M"]] = node[:, N]
        for i, set_index in enumerate(self.nlp.dual_sets):
            st = problem.sets[set_index]
            lam = st.dual_guess(relative(st, guess.x[:, list(st.axes)].T, problem.t))
            stages[L.blocks[f"dual{i}"]] = lam[:, :N]
            last[L.last[f"dual{i}"]] = lam[:, N]
        return self.nlp.join(stages, last)

    def _guess_margins(self, guess: InitialGuess) -> np.ndarray:
        """Chord halves of the guess per motion group and interval, (g, N) (a starting point only)."""
        if not self.groups:
            return np.zeros((0, self.nlp.N))
        step = np.diff(guess.x, axis=0)  # (N, n)
        return np.vstack([0.5 * np.linalg.norm(step @ grp.C.T, axis=1) for grp in self.groups])

    def run(self, erosion: Erosion, v0: np.ndarray, label: str, x0: np.ndarray | None = None,
            offsets: np.ndarray | None = None, duals: tuple[np.ndarray, np.ndarray] | None = None,
            goal: np.ndarray | None = None) -> Attempt:
        """Solve from ``v0`` with the given erosion; with screened pairs, until every pair meets its node rule.

        Without screened pairs this is one solver call, without rebuilding the NLP. With them, the
        rows near activity on ``v0`` are added first. After a converged call, a violated (pair, node)
        adds the rows near activity on the new plan and the solve repeats from it and its multipliers,
        at most :data:`~erosion_cli.ocp.screening.MAX_ROUNDS` times. The attempt says whether the last call
        converged (its ``lam_x``, ``lam_g`` are the last call's, on the rows of the final ``self.nlp``;
        iterations, wall and CPU seconds are summed over the calls); whether its plan meets every
        pair's node rule is decided by :func:`solve`, which re-checks it (:meth:`pair_check`) before
        accepting it. The attempt is also kept as :attr:`last`.

        Parameters
        ----------
        erosion : Erosion
        v0 : ndarray
            Initial guess of the NLP's variables.
        label : str
        x0 : ndarray, shape (n,), optional
            Another start state (the problem's start by default).
        offsets : ndarray, shape (D, N+1), optional
            Other translations of the moving obstacles at the nodes (their motion at the
            problem's node times by default, :func:`erosion_cli.ocp.transcription.node_offsets`).
        duals : (ndarray, ndarray), optional
            Multipliers ``(lam_x, lam_g)`` on the current ``self.nlp`` to start from (a warm start,
            see ``SolverSettings.warm_start``).
        goal : ndarray, shape (len(problem.fixed),), optional
            Other values of the goal's fixed components (the problem's by default): the end state of
            a receding-horizon window (:mod:`erosion_cli.pipeline.receding`).
        """
        offsets = self.offsets if offsets is None else offsets
        ends = (x0, goal)
        if not self.screened:
            self.last = self._call(erosion, v0, label, ends, offsets, duals)
            return self.last
        calls = self._screened_calls(erosion, v0, label, ends, offsets, duals)
        a = calls[-1]
        rows, total = self.pair_count
        note = f" ({rows} of {total} pair-node rows, {len(calls)} call(s))"
        self.last = Attempt(label + note, a.v, a.status, a.success, sum(c.iterations for c in calls),
                            sum(c.seconds for c in calls), a.objective, a.acceptable, a.lam_x, a.lam_g,
                            sum(c.cpu_seconds for c in calls), calls=len(calls))
        return self.last

    def _screened_calls(self, erosion: Erosion, v0: np.ndarray, label: str, ends: tuple, offsets: np.ndarray,
                        duals: tuple[np.ndarray, np.ndarray] | None) -> list[Attempt]:
        """The solver calls of :meth:`run` with screened pairs: rows near activity added until every
        pair meets its node rule, no row is added, or a call fails (at most ``MAX_ROUNDS + 1`` calls)."""
        _, near = self.screen(erosion, v0)
        calls: list[Attempt] = []
        v, multipliers = v0, duals
        for _ in range(screening.MAX_ROUNDS + 1):
            items = screening.merge(self.items, near)
            resolve = bool(calls)  # a re-solve from a converged plan of this loop
            if items.shape[0] != self.items.shape[0] or resolve != self.warm:
                started = time.perf_counter()
                previous = self.nlp
                self._build(items, warm=resolve)
                self.warm = resolve
                if multipliers is not None:
                    multipliers = (multipliers[0], self._moved_rows(previous, multipliers[1]))
                self.build_s += time.perf_counter() - started
            elif calls:  # a violated pair whose rows are in already: no new rows, no progress
                break
            calls.append(self._call(erosion, v, label, ends, offsets, multipliers))
            a = calls[-1]
            if not (a.success or a.acceptable):
                break
            slack, near = self.screen(erosion, a.v)
            if slack.min(initial=np.inf) >= 0.0:
                break
            v, multipliers = a.v, (a.lam_x, a.lam_g)
        return calls

    def _moved_rows(self, previous: Nlp, lam_g: np.ndarray) -> np.ndarray:
        """Constraint multipliers of ``previous`` placed on the current NLP's rows (0 on new rows).

        The stages' rows keep their places; a screened item's rows move with the item.
        """
        base = self.transcription.lbg.size
        out = np.zeros(self.nlp.lbg.size)
        out[:base] = lam_g[:base]
        if previous.items.size:
            rows = {tuple(item): base + i for i, item in enumerate(self.nlp.items.tolist())}
            for i, item in enumerate(previous.items.tolist()):
                out[rows[tuple(item)]] = lam_g[base + i]
        return out

    def _call(self, erosion: Erosion, v0: np.ndarray, label: str, ends: tuple, offsets: np.ndarray,
              duals: tuple[np.ndarray, np.ndarray] | None) -> Attempt:
        """One solver call on the current NLP from ``v0``, with ``ends = (x0, goal)``: the start and the
        goal's fixed components (the problem's where None), the obstacles' translations ``offsets``
        (D, N+1) and the multipliers ``(lam_x, lam_g)`` to start from."""
        nlp = self.nlp
        x0, goal = ends
        lbg, ubg = nlp.with_start(self.problem.start if x0 is None else x0, goal)
        warm = {"lam_x0": duals[0], "lam_g0": duals[1]} if duals is not None else {}
        start, start_cpu = time.perf_counter(), time.process_time()
        with interrupts_recorded() as interrupt:
            result = self.solver(x0=v0, p=parameter_vector(erosion, offsets), lbx=self.lbx, ubx=self.ubx,
                                 lbg=lbg, ubg=ubg, **warm)
        if interrupt["hit"]:
            raise KeyboardInterrupt
        seconds, cpu_seconds = time.perf_counter() - start, time.process_time() - start_cpu
        stats = self.solver.stats()
        return self.attempt(label, np.asarray(result["x"], float).ravel(), stats, seconds, float(result["f"]),
                            np.asarray(result["lam_x"], float).ravel(), np.asarray(result["lam_g"], float).ravel(),
                            cpu_seconds)

    def attempt(self, label: str, v: np.ndarray, stats: dict, seconds: float, objective: float,
                lam_x: np.ndarray | None = None, lam_g: np.ndarray | None = None,
                cpu_seconds: float = float("nan")) -> Attempt:
        """The record of a solver call from its variables, multipliers and the solver's ``stats()``.

        The verdict is read from the return status alone (:func:`classify`), never from CasADi's
        ``success``, which is also true at IPOPT's acceptable level.
        """
        status = str(stats.get("return_status", "unknown"))
        converged, acceptable = classify(self.settings.name, status)
        iterations = int(stats.get("iter_count", 0) or 0)
        return Attempt(label, v, status, converged, iterations, seconds, objective, acceptable, lam_x, lam_g,
                       cpu_seconds)

    def plan(self, v: np.ndarray) -> Plan:
        """The plan stored in a variable vector."""
        L, N = self.nlp.layout, self.nlp.N
        head, _ = self.nlp.split(v)
        x = self.nlp.states(v)
        x_ref = head[L.blocks["r"]].T if L.reference else np.zeros((N, L.n))
        return Plan(self.problem.t, x, head[L.blocks["u"]].T, x_ref)


def solve(solver: OcpSolver, erosion: Erosion, guesses: list[InitialGuess], bounds: TubeBounds) -> OcpSolution:
    """Solve from each initial guess in turn until a plan converges, passes the witness and keeps every premise.

    When no guess gives such a plan, a homotopy from zero erosion is tried from
    the first guess (solve without erosion, then with it, warm-started). The
    first plan that converged (or stopped at the acceptable level), is clear on
    the dense replay and keeps every premise (:func:`erosion_cli.ocp.premises.check_premises`)
    is returned; otherwise the converged plan that comes closest to clear
    (``unverified``, the reason naming what failed) or the last iterate (``failed``).

    Parameters
    ----------
    solver : OcpSolver
    erosion : Erosion
        The erosion at the nodes (the NLP's parameters).
    guesses : list of InitialGuess
    bounds : TubeBounds
        The tube's depth, state extent and applied deviation at any times, for the re-checks.
    """
    attempts: list[Attempt] = []
    accepted: tuple[Attempt, DenseCheck, Premises] | None = None
    converged: list[tuple[Attempt, DenseCheck, Premises]] = []

    def consider(a: Attempt) -> bool:
        nonlocal accepted
        attempts.append(a)
        if not (a.success or a.acceptable):
            return False
        dense, premises = solver.checks.check(solver.plan(a.v), erosion, bounds, solver.pair_count[0])
        converged.append((a, dense, premises))
        if dense.clear and premises.passed:
            accepted = (a, dense, premises)
        return accepted is not None

    for guess in guesses:
        if consider(solver.run(erosion, solver.initial_vector(guess), guess.label)):
            break
    if accepted is None and guesses:
        first = solver.initial_vector(guesses[0])
        relaxed = solver.run(erosion.scaled(0.0), first, f"{guesses[0].label}, without erosion")
        attempts.append(relaxed)
        consider(solver.run(erosion, relaxed.v, f"{guesses[0].label}, homotopy from zero erosion"))
    if accepted is not None:
        best, dense, premises = accepted
        status = "solved"
        reason = "" if best.success else (
            f"the solver stopped at its acceptable level ({best.status}), not at its tolerance; every premise "
            f"re-checked on the plan holds with its full margin (see /solver premise_*)")
    elif converged:
        best, dense, premises = min(converged, key=lambda item: (not item[2].passed, -item[1].min_clearance))
        status, reason = "unverified", unverified_reason(best, dense, premises)
    else:
        best, premises = attempts[-1], None
        dense = solver.checks.witness(solver.plan(best.v), bounds)
        status, reason = "failed", f"the solver did not converge ({best.status})"
    return OcpSolution(solver.plan(best.v), _report(solver, erosion, attempts, best), dense, status, reason, premises)


def _report(solver: OcpSolver, erosion: Erosion, attempts: list[Attempt], best: Attempt) -> SolverReport:
    """The solver report of :func:`solve`: ``best``'s status and objective, sums over ``attempts``."""
    pairs = solver.pair_check(erosion, best.v)
    return SolverReport(
        return_status=best.status, success=best.success, iterations=sum(a.iterations for a in attempts),
        solve_time_s=sum(a.seconds for a in attempts), objective=best.objective,
        solves=sum(a.calls for a in attempts),
        variables=solver.nlp.size, constraints=int(solver.nlp.lbg.size), transcription_s=solver.build_s,
        solver=solver.settings.name,
        attempts=tuple(f"{a.label}: {a.status}, {a.iterations} iterations, {a.seconds:.2f} s" for a in attempts),
        pair_items=pairs.items, pair_rows=pairs.rows, pair_min_slack=pairs.min_slack)


def unverified_reason(a: Attempt, dense: DenseCheck, premises: Premises) -> str:
    """Why a plan the solver returned is not verified: the witness's entry into a set, the failed premises."""
    how = "the solver converged" if a.success else \
        f"the solver stopped at its acceptable level ({a.status}), not at its tolerance,"
    parts = []
    if not dense.clear:
        parts.append(f"the plan replayed on a grid {dense.substeps} times finer enters the inflated set "
                     f"{dense.worst!r} by {-dense.min_clearance:.3g} at t = {dense.worst_time:.3f} s")
    if not premises.passed:
        parts.append(f"re-checked on that grid, a premise of the guarantee fails: {premises.reason()}")
    return f"{how} but " + "; and ".join(parts)


def not_solved(solver: OcpSolver, guess: InitialGuess, bounds: TubeBounds, reason: str) -> OcpSolution:
    """The outcome of a problem shown infeasible before any solve: the guess as the plan, status ``failed``."""
    plan = Plan(solver.problem.t, guess.x, guess.u, guess.x_ref)
    s = solver.settings
    dense = dense_check(solver.loop, plan.t, plan.x[0], plan.u, plan.x_ref, list(solver.problem.sets), bounds.depth,
                        s.dense_substeps, s.rk4_steps)
    report = SolverReport("Not_Solved", False, 0, 0.0, float("nan"), 0, solver.nlp.size, int(solver.nlp.lbg.size),
                          solver.build_s, s.name, ())
    return OcpSolution(plan, report, dense, "failed", reason)
