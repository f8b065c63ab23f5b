"""The eroded optimal control problem as one structured NLP (CasADi, stage-wise).

Multiple shooting over N intervals. Stage k (0 ≤ k < N) holds, in this order,

* the states ``x_k`` (n) and the carried margins ``s_k`` (one per motion group:
  the margin of interval k − 1, see below) — the NLP's "states";
* the feed-forward input ``u_k`` (p), the reference ``r_k`` (n, when the law
  reads it), the node margins ``M_k`` (one per motion group) and the dual
  multipliers of the polytopes at node k — the stage's "controls";

stage N holds ``x_N, s_N, M_N`` and its multipliers. Its constraints come in
stage order, the gap-closing ``x_{k+1} = F(x_k, u_k, r_k)`` first, so that a
structure-exploiting solver (FATROP) sees an optimal control problem, and IPOPT
sees a sparse NLP.

``F`` is the exact discretisation of a linear closed loop (then the running
cost is an exact quadratic form), or RK4 otherwise. Between the nodes
(:mod:`erosion_cli.ocp.clearance`): every motion group (coordinates ``z = C x``)
has, on interval k, the margin

    m_k = sqrt(‖C (F(x_k, u_k, r_k) − x_k)‖² + η²)/2 + h²/8 · a_k,

``a_k = κ sqrt(‖ẋ_k‖² + η²)`` (linear loops) or a constant bound; the small η
(see :data:`SMOOTHING`) keeps the square roots smooth and only adds to the
margin. ``s_{k+1} = m_k`` carries it to the next node, and ``M_k ≥ s_k,
M_k ≥ m_k`` is the margin at node k, which serves both of its intervals.
Every set then keeps ``distance(C x_k) ≥ depth_k + Σ weight · M_k`` at every
node, with ``depth_k`` (a parameter) the largest erosion on both intervals.

An obstacle that moves is met in its own frame, ``distance(C x_k − o(t_k))``,
with its translations ``o(t_k)`` a parameter too; its motion between the nodes
is in its ``depth_k`` (see :func:`erosion_cli.ocp.node_bounds.node_erosion`). The start
``x_0`` is the bound of the first node's rows, so a re-solve from another state
changes bounds only (:meth:`Nlp.with_start`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .clearance import MotionGroup
from ..model.cost import CostModel
from ..model.integrate import IntervalCost, exact_step, linear_interval_cost, rk4_interval
from ..model.models import CasadiOps, ClosedLoop
from ..geometry.sets import moves
from .problem import Erosion, OcpProblem
from .stagewise import NodeFamily, StagewiseNlp, assemble

#: Relative smoothing of the norms in the between-node margin (times the scene's length scale).
SMOOTHING = 1e-4

#: A margin added to every clearance constraint, in the sets' coordinates, so that the
#: solver's tolerance cannot turn a constraint met at 1e-9 into a negative dense clearance.
#: The region's and the applied-input limits' rows keep ``SAFETY · max(1, |bound|)`` (:func:`_room`)
#: inside their bounds, so that the post-check (:mod:`erosion_cli.ocp.premises`) can demand them exactly.
SAFETY = 1e-7


def _room(bound: np.ndarray) -> np.ndarray:
    """``SAFETY · max(1, |bound|)``: how far inside a bound a row keeps (0 for an infinite bound)."""
    bound = np.asarray(bound, float)
    return np.where(np.isfinite(bound), SAFETY * np.maximum(1.0, np.abs(bound)), 0.0)


@dataclass
class Layout:
    """Where each block sits in a stage's slice of the NLP's variable vector."""

    n: int
    groups: int
    p: int
    reference: bool
    duals: list[int]
    blocks: dict[str, slice] = field(default_factory=dict)
    last: dict[str, slice] = field(default_factory=dict)

    def __post_init__(self) -> None:
        sizes = [("x", self.n), ("s", self.groups), ("u", self.p), ("r", self.n if self.reference else 0),
                 ("M", self.groups)] + [(f"dual{i}", d) for i, d in enumerate(self.duals)]
        offset = 0
        for name, size in sizes:
            self.blocks[name] = slice(offset, offset + size)
            offset += size
        self.stage_size = offset
        offset = 0
        for name, size in [("x", self.n), ("s", self.groups), ("M", self.groups)] + sizes[5:]:
            self.last[name] = slice(offset, offset + size)
            offset += size
        self.last_size = offset


@dataclass(frozen=True)
class Nlp:
    """The NLP and what is needed to fill and read it.

    Attributes
    ----------
    nlp : StagewiseNlp
        Variables, objective, constraints and their assembled derivatives.
    lbx, ubx, lbg, ubg : ndarray
    equality : list of bool
        Which rows of g are equalities (for FATROP's structure detection).
    layout : Layout
    N : int
    dual_sets : list of int
        Index (into the problem's sets) of the set of each dual block.
    start_rows : slice
        The rows of g whose bounds are the start ``x_0``.
    stage_rows, first_rows : int
        Rows of g per stage and of the first node.
    items : ndarray of int, shape (P, 2)
        ``(set index, node)`` of every row of a screened set (:class:`Transcription`), after the
        stages' rows in this order.
    goal_rows : slice
        The rows of g whose bounds are the goal's fixed components ``goal[fixed]`` at the last node.
    """

    nlp: StagewiseNlp
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    equality: list[bool]
    layout: Layout
    N: int
    dual_sets: list[int]
    start_rows: slice
    stage_rows: int
    first_rows: int
    items: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.int64))
    goal_rows: slice = field(default_factory=lambda: slice(0, 0))

    def with_start(self, x0: np.ndarray, goal: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(lbg, ubg)`` with the first node fixed at ``x0`` (n,) instead of the problem's start, and
        the goal's fixed components at ``goal`` (len(fixed),) instead of the problem's when given."""
        lbg, ubg = self.lbg.copy(), self.ubg.copy()
        lbg[self.start_rows] = x0
        ubg[self.start_rows] = x0
        if goal is not None:
            goal = np.asarray(goal, float)
            if goal.size != self.goal_rows.stop - self.goal_rows.start:
                raise ValueError(f"Nlp.with_start: goal has {goal.size} components, the NLP fixes "
                                 f"{self.goal_rows.stop - self.goal_rows.start} at its last node")
            lbg[self.goal_rows] = goal
            ubg[self.goal_rows] = goal
        return lbg, ubg

    def tail(self, v: np.ndarray, lam_x: np.ndarray, lam_g: np.ndarray,
             skip: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A solution's variables and multipliers from stage ``skip`` on: the point of the same problem
        over the last ``N − skip`` intervals (a receding-horizon warm start).

        The new first node's rows fix ``(x, s)`` of stage ``skip``, which the old problem tied to stage
        ``skip − 1`` by its gap-closing rows (the first ``n + g`` rows of a stage). Both enter the
        Lagrangian as ``λᵀ (x, s)`` of that node, so the gap rows' multipliers are the first rows':
        stationarity in stage ``skip`` then holds at the tail as it held in the old solution (the
        costate carries over), and only the changed start and erosion remain for the re-solve.
        ``skip = 0`` returns the point itself.

        Raises
        ------
        ValueError
            For an NLP with screened (pair, node) rows (:class:`Transcription`): they follow the
            stages in g, and the re-solved problem screens its own items, so there is no tail of them.
        """
        if self.items.size:
            raise ValueError(f"Nlp.tail: this NLP has {self.items.shape[0]} screened (pair, node) rows after its "
                             "stages, which have no counterpart in the shorter problem: build it without "
                             "screening (OcpSolver(..., screen=False)) to take its tail")
        L, m, mf = self.layout, self.stage_rows, self.first_rows
        if skip == 0:
            return v.copy(), lam_x.copy(), lam_g.copy()
        cut = skip * L.stage_size
        stages_g = np.concatenate([lam_g[:m], lam_g[m + mf:m + mf + (self.N - 1) * m]])
        last_g = lam_g[m + mf + (self.N - 1) * m:]
        kept = stages_g[skip * m:]
        costate = stages_g[(skip - 1) * m:(skip - 1) * m + mf]
        g = np.concatenate([kept[:m], costate, kept[m:], last_g])
        return v[cut:].copy(), lam_x[cut:].copy(), g

    @property
    def size(self) -> int:
        """Number of variables."""
        return self.lbx.size

    def split(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The stage blocks (stage_size, N) and the last stage (last_size,) of a variable vector."""
        L = self.layout
        head = np.asarray(v[:L.stage_size * self.N], float).reshape(self.N, L.stage_size).T
        return head, np.asarray(v[L.stage_size * self.N:], float)

    def join(self, stages: np.ndarray, last: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`split`."""
        return np.concatenate([stages.T.reshape(-1), last])

    def states(self, v: np.ndarray) -> np.ndarray:
        """The states (N+1, n) of a variable vector."""
        head, last = self.split(v)
        L = self.layout
        return np.vstack([head[L.blocks["x"]].T, last[L.last["x"]][None, :]])


def _discretisation(loop: ClosedLoop, cost: CostModel, h: float, rk4_steps: int):
    """``step(x, u, r, t_k) -> (x_next, q)`` in CasADi, exact for linear loops, RK4 otherwise."""
    if loop.is_linear:
        Phi, Gamma = exact_step(loop.A_cl, np.hstack([loop.B_u, loop.B_r]), h)
        ic: IntervalCost = linear_interval_cost(loop.A_cl, loop.B_u, loop.B_r, cost.guess, cost.input,
                                                cost.reference, cost.uses_reference,
                                                (cost.goal - cost.start) / cost.T, h)
        Phi_dm, Gamma_dm, H = ca.DM(Phi), ca.DM(Gamma), ca.DM(ic.H)
        Phi_dm, Gamma_dm, H = ca.sparsify(Phi_dm), ca.sparsify(Gamma_dm), ca.sparsify(H)

        def step(x, u, r, lin, const):
            z = ca.vertcat(x, u, r)
            x_next = ca.mtimes(Phi_dm, x) + ca.mtimes(Gamma_dm, ca.vertcat(u, r))
            return x_next, ca.bilin(H, z, z) - 2 * ca.dot(z, lin) + const

        return step, ic

    def step_rk4(x, u, r, t0):
        return rk4_interval(lambda a, b, c: loop.drift(a, b, c, CasadiOps), cost.running, x, u, r, t0, h, rk4_steps)

    return step_rk4, None


class _Rows:
    """Constraint rows collected in order: expressions with their bounds and equality flags."""

    def __init__(self) -> None:
        self.items: list[tuple[object, np.ndarray, np.ndarray]] = []

    def add(self, expr, lower, upper) -> None:
        size = expr.shape[0]
        self.items.append((expr, np.broadcast_to(np.asarray(lower, float), (size,)),
                           np.broadcast_to(np.asarray(upper, float), (size,))))

    def expression(self):
        return ca.vertcat(*[e for e, _, _ in self.items]) if self.items else ca.SX.zeros(0, 1)

    def bounds(self) -> tuple[np.ndarray, np.ndarray, list[bool]]:
        if not self.items:
            return np.zeros(0), np.zeros(0), []
        lo = np.concatenate([lo for _, lo, _ in self.items])
        hi = np.concatenate([hi for _, _, hi in self.items])
        return lo, hi, [bool(a == b) for a, b in zip(lo, hi)]


class _Stages:
    """The symbolic stage, first-node and last-stage functions of the eroded OCP (see the module docstring)."""

    def __init__(self, problem: OcpProblem, loop: ClosedLoop, groups: list[MotionGroup],
                 group_of_set: list[list[tuple[int, float]]], applied_groups: list[MotionGroup], rk4_steps: int,
                 length_scale: float, screened: tuple[int, ...] = ()) -> None:
        self.problem, self.loop, self.groups, self.group_of_set = problem, loop, groups, group_of_set
        self.applied_groups = applied_groups
        self.sets = list(problem.sets)
        self.screened = frozenset(screened)
        self.offset_rows = offset_rows(problem)
        self.layout = Layout(loop.n, len(groups), loop.p, loop.uses_reference,
                             [st.dual_size() for st in self.sets if st.dual_size()])
        self.eta = SMOOTHING * length_scale
        self.step, self.interval_cost = _discretisation(loop, problem.cost, problem.h, rk4_steps)

    def _bow(self, grp: MotionGroup, xdot) -> object:
        """``a h²/8``: how far the path bows away from its chord in the group's coordinates."""
        h = self.problem.h
        accel = grp.curvature * ca.sqrt(ca.sumsqr(xdot[list(grp.support)]) + self.eta**2) if grp.linear \
            else grp.acceleration
        return h * h / 8 * accel

    def _node_sets(self, rows: _Rows, x, M, duals, depth, offset) -> None:
        """``distance(C x − o) ≥ depth + Σ weight · M`` for every set at one node (o = 0 for a fixed set)."""
        dual_iter = iter(duals)
        for i, st in enumerate(self.sets):
            if i in self.screened:
                continue
            margin = depth[i] + SAFETY + sum((w * M[gi] for gi, w in self.group_of_set[i]), ca.SX(0))
            lam = next(dual_iter) if st.dual_size() else None
            z = x[list(st.axes)]
            if i in self.offset_rows:
                z = z - offset[self.offset_rows[i]]
            for expr, lo, hi in st.constraints(z, margin, lam):
                rows.add(expr, lo, hi)

    def _state_box(self, rows: _Rows, x, pad) -> None:
        """The tube inside the region's state box, with the motion to the nearer node."""
        reg = self.problem.region
        half = reg.speed * self.problem.h / 2
        rows.add(x - pad, reg.state_lower + half + _room(reg.state_lower), np.inf)
        rows.add(x + pad, -np.inf, reg.state_upper - half - _room(reg.state_upper))

    def _applied_rows(self, rows: _Rows, x, x_next, u, r, xdot, dev) -> None:
        """Applied-input limits at both ends of the interval, shrunk by the tube's deviation and the bow.

        The bounds form a box (convex): both ends of the interval inside it, shrunk by how far the
        applied input bows away from their interpolation, keep the whole interval inside.
        """
        problem, loop = self.problem, self.loop
        bounded = list(problem.applied_bounded)
        w_start = loop.applied(x, u, r, CasadiOps)[bounded]
        w_end = loop.applied(x_next, u, r, CasadiOps)[bounded]
        for j, i in enumerate(bounded):
            mw = self._bow(self.applied_groups[j], xdot) + dev[j]
            lo, hi = problem.applied_lower[i], problem.applied_upper[i]
            for w in (w_start[j], w_end[j]):
                rows.add(w - mw, lo + _room(lo), np.inf)
                rows.add(w + mw, -np.inf, hi - _room(hi))

    def _error_rows(self, rows: _Rows, x, x_next, r, pad, pad_next) -> None:
        """The tracking error ``x_ref − x`` with the tube inside the region's error box, at both ends plus the bow."""
        reg = self.problem.region
        bow = reg.acceleration * self.problem.h ** 2 / 8
        for xe, pe in ((x, pad), (x_next, pad_next)):
            rows.add(r - xe - pe, reg.error_lower + bow + _room(reg.error_lower), np.inf)
            rows.add(r - xe + pe, -np.inf, reg.error_upper - bow - _room(reg.error_upper))

    def stage(self) -> tuple[ca.Function, _Rows]:
        """``stage([v_k; v_{k+1}[:n+g]], data) -> (rows, q_k)`` and its rows' bounds."""
        L, n, p, problem, loop = self.layout, self.loop.n, self.loop.p, self.problem, self.loop
        v = ca.SX.sym("v", L.stage_size)
        v_next = ca.SX.sym("v_next", n + L.groups)
        depth, pad, pad_next = ca.SX.sym("depth", len(self.sets)), ca.SX.sym("pad", n), ca.SX.sym("pad_next", n)
        dev, lin = ca.SX.sym("dev", problem.applied_bounded.size), ca.SX.sym("lin", 2 * n + p)
        const, t0 = ca.SX.sym("const"), ca.SX.sym("t0")
        offset = ca.SX.sym("offset", offset_size(self.offset_rows))
        x, s, u, M = v[L.blocks["x"]], v[L.blocks["s"]], v[L.blocks["u"]], v[L.blocks["M"]]
        r = v[L.blocks["r"]] if loop.uses_reference else ca.SX.zeros(n)
        x_next, q = self.step(x, u, r, lin, const) if self.interval_cost is not None else self.step(x, u, r, t0)
        xdot = loop.drift(x, u, r, CasadiOps)
        m = ca.vertcat(*[ca.sqrt(ca.sumsqr(ca.mtimes(ca.DM(grp.C), x_next - x)) + self.eta**2) / 2
                         + self._bow(grp, xdot) for grp in self.groups]) if self.groups else ca.SX.zeros(0)
        rows = _Rows()
        rows.add(v_next - ca.vertcat(x_next, m), 0.0, 0.0)
        if L.groups:
            rows.add(M - s, 0.0, np.inf)
            rows.add(M - m, 0.0, np.inf)
        self._node_sets(rows, x, M, [v[L.blocks[f"dual{i}"]] for i in range(len(L.duals))], depth, offset)
        if problem.applied_bounded.size:
            self._applied_rows(rows, x, x_next, u, r, xdot, dev)
        if problem.region is not None:
            self._state_box(rows, x, pad)
            if loop.uses_reference and problem.region.error_lower is not None:
                self._error_rows(rows, x, x_next, r, pad, pad_next)
        data = ca.vertcat(depth, pad, pad_next, dev, lin, const, t0, offset)
        return ca.Function("stage", [ca.vertcat(v, v_next), data], [rows.expression(), q]), rows

    def node_rows(self, index: int) -> tuple[ca.Function, _Rows]:
        """``rows(w, depth)`` of set ``index`` at one node, ``w = (z, M of its margin groups)``.

        The same rows as :meth:`_node_sets` gives the set inside a stage.
        """
        st = self.sets[index]
        weights = [w for _, w in self.group_of_set[index]]
        z, M, depth = ca.SX.sym("z", len(st.axes)), ca.SX.sym("M", len(weights)), ca.SX.sym("depth")
        margin = depth + SAFETY + sum((w * M[j] for j, w in enumerate(weights)), ca.SX(0))
        rows = _Rows()
        for expr, lo, hi in st.constraints(z, margin, None):
            rows.add(expr, lo, hi)
        return ca.Function(f"node_rows_{index}", [ca.vertcat(z, M), depth], [rows.expression()]), rows

    def first(self) -> tuple[ca.Function, _Rows]:
        """The first node's rows: ``x_0 = start`` and ``s_0 = 0``, the start as the rows' bounds."""
        g = self.layout.groups
        head = ca.SX.sym("head", self.loop.n + g)
        rows = _Rows()
        fixed = np.concatenate([self.problem.start, np.zeros(g)])
        rows.add(head, fixed, fixed)
        return ca.Function("first", [head, ca.SX.zeros(0, 1)], [rows.expression()]), rows

    def last(self) -> tuple[ca.Function, _Rows]:
        """``last(v_N, [depth; pad; offset]) -> (rows, terminal cost)``: the last node's sets, region and goal."""
        L, problem = self.layout, self.problem
        w = ca.SX.sym("w_last", L.last_size)
        depth, pad = ca.SX.sym("depth", len(self.sets)), ca.SX.sym("pad", self.loop.n)
        offset = ca.SX.sym("offset", offset_size(self.offset_rows))
        x, s, M = w[L.last["x"]], w[L.last["s"]], w[L.last["M"]]
        rows = _Rows()
        if L.groups:
            rows.add(M - s, 0.0, np.inf)
        self._node_sets(rows, x, M, [w[L.last[f"dual{i}"]] for i in range(len(L.duals))], depth, offset)
        if problem.region is not None:
            self._state_box(rows, x, pad)
        if problem.fixed:
            fixed = list(problem.fixed)
            rows.add(x[fixed], problem.goal[fixed], problem.goal[fixed])
        return ca.Function("last", [w, ca.vertcat(depth, pad, offset)],
                           [rows.expression(), problem.cost.terminal_cost(x)]), rows


class Transcription:
    """The eroded OCP's stage functions, built once, and the NLP for any choice of screened rows.

    Sets listed in ``screened`` (dual-free sets, the pairwise separations) have no rows in
    the stages: :meth:`nlp` places their rows at the ``(set, node)`` items it is given, as
    node families (:class:`~erosion_cli.ocp.stagewise.NodeFamily`). Re-assembling with other
    items differentiates nothing again.

    Every NLP it gives has the parameters of :func:`transcribe` (the erosion, then the moving
    obstacles' translations at the nodes, :func:`parameter_vector`) and the same stage rows, so
    ``start_rows`` (the bounds :meth:`Nlp.with_start` replaces) and ``stage_rows``/``first_rows``
    address the same rows of g whatever the items; the items' rows come after the stages'.
    A screened set must neither move nor have auxiliary variables.

    Parameters are those of :func:`transcribe`, and ``screened``: indices into ``problem.sets``.
    """

    def __init__(self, problem: OcpProblem, loop: ClosedLoop, groups: list[MotionGroup],
                 group_of_set: list[list[tuple[int, float]]], applied_groups: list[MotionGroup],
                 rk4_steps: int, length_scale: float, screened: tuple[int, ...] = ()) -> None:
        if any(problem.sets[i].dual_size() for i in screened):
            raise ValueError("a screened set must have no auxiliary variables")
        if any(moves(problem.sets[i]) for i in screened):
            raise ValueError("a screened set must not move (its node rows take no translation)")
        n, p, N = loop.n, loop.p, problem.N
        self.problem, self.N, self.screened = problem, N, tuple(screened)
        self.group_of_set = group_of_set
        self.stages = _Stages(problem, loop, groups, group_of_set, applied_groups, rk4_steps, length_scale, screened)
        self.layout = self.stages.layout
        (self.stage_fn, stage_rows), (self.first_fn, first_rows), (self.last_fn, last_rows) = \
            self.stages.stage(), self.stages.first(), self.stages.last()
        self.node_fns = {i: self.stages.node_rows(i) for i in screened}
        P_sets = ca.MX.sym("P_sets", len(problem.sets), N + 1)
        P_states = ca.MX.sym("P_states", n, N + 1)
        P_applied = ca.MX.sym("P_applied", problem.applied_bounded.size, N)
        P_offsets = ca.MX.sym("P_offsets", offset_size(self.stages.offset_rows), N + 1)
        self.P_sets = P_sets
        self.params = ca.vertcat(ca.vec(P_sets), ca.vec(P_states), ca.vec(P_applied), ca.vec(P_offsets))
        lin_data, const_data = _cost_data(problem, self.stages.interval_cost, n, p)
        self.stage_data = ca.vertcat(P_sets[:, :N], P_states[:, :N], P_states[:, 1:], P_applied, lin_data,
                                     const_data, ca.DM(problem.t[:N]).T, P_offsets[:, :N])
        self.last_data = ca.vertcat(P_sets[:, N], P_states[:, N], P_offsets[:, N])
        (slo, shi, seq), (flo, fhi, feq), (llo, lhi, leq) = stage_rows.bounds(), first_rows.bounds(), \
            last_rows.bounds()
        self.lbg = np.concatenate([slo, flo, np.tile(slo, N - 1), llo])
        self.ubg = np.concatenate([shi, fhi, np.tile(shi, N - 1), lhi])
        self.equality = seq + feq + seq * (N - 1) + leq
        self.start_rows, self.stage_rows, self.first_rows = slice(slo.size, slo.size + n), slo.size, flo.size
        goal_end = slo.size * N + flo.size + llo.size  # the goal's rows close the last node's rows
        self.goal_rows = slice(goal_end - len(problem.fixed), goal_end)
        self.lbx, self.ubx = _variable_bounds(problem, self.layout, N)
        self.dual_sets = [i for i, st in enumerate(problem.sets) if st.dual_size()]
        self.cache: dict = {}

    def item_index(self, index: int, nodes: np.ndarray) -> np.ndarray:
        """Global variable indices (P, q) of set ``index``'s ``w = (z, M of its groups)`` at ``nodes`` (P,)."""
        L, N = self.layout, self.N
        axes = np.asarray(self.problem.sets[index].axes, np.int64)
        groups = np.asarray([g for g, _ in self.group_of_set[index]], np.int64)
        nodes = np.asarray(nodes, np.int64)[:, None]
        stage_x = nodes * L.stage_size + L.blocks["x"].start + axes[None, :]
        stage_m = nodes * L.stage_size + L.blocks["M"].start + groups[None, :]
        last_x = N * L.stage_size + L.last["x"].start + axes[None, :]
        last_m = N * L.stage_size + L.last["M"].start + groups[None, :]
        return np.hstack([np.where(nodes < N, stage_x, last_x), np.where(nodes < N, stage_m, last_m)])

    def nlp(self, items: np.ndarray | None = None) -> Nlp:
        """The NLP with the screened sets' rows at ``items`` ((P, 2) of (set index, node); none by default)."""
        items = np.zeros((0, 2), np.int64) if items is None else np.asarray(items, np.int64).reshape(-1, 2)
        families, lo, hi, ordered = [], [], [], []
        for index in self.screened:
            nodes = np.sort(items[items[:, 0] == index, 1])
            if nodes.size == 0:
                continue
            fn, rows = self.node_fns[index]
            rlo, rhi, _ = rows.bounds()
            data = ca.vec(self.P_sets)[(nodes * len(self.problem.sets) + index).tolist()].T
            families.append(NodeFamily(fn, self.item_index(index, nodes), data, rlo, rhi))
            lo.append(np.tile(rlo, nodes.size))
            hi.append(np.tile(rhi, nodes.size))
            ordered.append(np.column_stack([np.full(nodes.size, index), nodes]))
        L, N = self.layout, self.N
        nlp = assemble(self.stage_fn, self.first_fn, self.last_fn, N, L.n + L.groups, self.stage_data,
                       self.last_data, self.params, L.stage_size, L.last_size, tuple(families), self.cache)
        extra = sum(a.size for a in lo)
        return Nlp(nlp, self.lbx, self.ubx, np.concatenate([self.lbg, *lo]), np.concatenate([self.ubg, *hi]),
                   self.equality + [False] * extra, L, N, self.dual_sets, self.start_rows, self.stage_rows,
                   self.first_rows, np.vstack(ordered) if ordered else np.zeros((0, 2), np.int64),
                   self.goal_rows)


def transcribe(problem: OcpProblem, loop: ClosedLoop, groups: list[MotionGroup],
               group_of_set: list[list[tuple[int, float]]], applied_groups: list[MotionGroup],
               rk4_steps: int, length_scale: float) -> Nlp:
    """Build the NLP of the eroded OCP, every set's rows in every stage.

    Parameters
    ----------
    problem : OcpProblem
    loop : ClosedLoop
    groups : list of MotionGroup
        The coordinate groups whose margins the sets use.
    group_of_set : list of list of (int, float)
        For each set, ``(group index, weight)`` pairs: its margin is Σ weight · M_group.
    applied_groups : list of MotionGroup
        One per bounded applied input (rows of the gain, linear laws), in the order of
        ``problem.applied_bounded``.
    rk4_steps : int
        RK4 steps per interval (nonlinear loops).
    length_scale : float
        A length of the scene (e.g. the workspace's diagonal) for the smoothing η.

    Returns
    -------
    Nlp
        Parameters ``p`` are the erosion and the translations of the moving obstacles, flattened as
        ``[vec(sets) ; vec(states) ; vec(applied) ; vec(offsets)]`` (column-major), see
        :func:`parameter_vector`.
    """
    return Transcription(problem, loop, groups, group_of_set, applied_groups, rk4_steps, length_scale).nlp()


def _cost_data(problem: OcpProblem, ic: IntervalCost | None, n: int, p: int) -> tuple[ca.DM, ca.DM]:
    """Per-interval linear coefficients (2n + p, N) and constants (1, N) of the exact cost (zeros for RK4)."""
    N = problem.N
    if ic is None:
        return ca.DM.zeros(2 * n + p, N), ca.DM.zeros(1, N)
    g = problem.cost.guess_path(problem.t[:N])  # (n, N)
    pairs = [ic.offset(g[:, k]) for k in range(N)]
    return ca.DM(np.column_stack([a for a, _ in pairs])), ca.DM(np.array([[c for _, c in pairs]]))


def _variable_bounds(problem: OcpProblem, L: Layout, N: int) -> tuple[np.ndarray, np.ndarray]:
    """Simple bounds: inputs (and the region's input box), multipliers ≥ 0, margins ≥ 0."""
    lo = np.full(L.stage_size, -np.inf)
    hi = np.full(L.stage_size, np.inf)
    u_lo, u_hi = problem.input_lower.copy(), problem.input_upper.copy()
    if problem.region is not None:
        u_lo, u_hi = np.maximum(u_lo, problem.region.input_lower), np.minimum(u_hi, problem.region.input_upper)
    lo[L.blocks["u"]], hi[L.blocks["u"]] = u_lo, u_hi
    lo[L.blocks["M"]] = 0.0
    last_lo = np.full(L.last_size, -np.inf)
    last_lo[L.last["M"]] = 0.0
    for i in range(len(L.duals)):
        lo[L.blocks[f"dual{i}"]] = 0.0
        last_lo[L.last[f"dual{i}"]] = 0.0
    return (np.concatenate([np.tile(lo, N), last_lo]),
            np.concatenate([np.tile(hi, N), np.full(L.last_size, np.inf)]))


def offset_rows(problem: OcpProblem) -> dict[int, slice]:
    """For each moving set (by index into the problem's sets), its rows in the stacked translations."""
    out, row = {}, 0
    for i, st in enumerate(problem.sets):
        if moves(st):
            out[i] = slice(row, row + len(st.axes))
            row += len(st.axes)
    return out


def offset_size(rows: dict[int, slice]) -> int:
    """Number of stacked translation coordinates."""
    return max((r.stop for r in rows.values()), default=0)


def node_offsets(problem: OcpProblem, t: np.ndarray | None = None) -> np.ndarray:
    """The translations ``o(t_k)`` of the moving sets at the nodes, stacked (D, N+1); t defaults to the nodes."""
    t = problem.t if t is None else np.asarray(t, float)
    rows = offset_rows(problem)
    out = np.zeros((offset_size(rows), t.size))
    for i, r in rows.items():
        out[r] = problem.sets[i].motion.offset(t)
    return out


def parameter_vector(erosion: Erosion, offsets: np.ndarray) -> np.ndarray:
    """The NLP's parameter values for an erosion and the translations (D, N+1) (see :func:`transcribe`)."""
    return np.concatenate([erosion.sets.T.reshape(-1), erosion.states.T.reshape(-1), erosion.applied.T.reshape(-1),
                           offsets.T.reshape(-1)])
