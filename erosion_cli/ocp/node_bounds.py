"""What the NLP's node rows take from the tube and the model: the erosion at the nodes and the motion
groups that bound the path between them (docs/theory.md §5, §14.2)."""

from __future__ import annotations

from typing import Callable

import numpy as np

from ..geometry.sets import moves
from ..model.models import ClosedLoop
from .clearance import MotionGroup, linear_groups, selector_of, state_groups
from .problem import Erosion, OcpProblem, TubeBounds


def motion_groups(problem: OcpProblem, loop: ClosedLoop, acceleration: Callable[[np.ndarray], float] | None,
                  law_acceleration: np.ndarray | None = None) -> tuple[list[MotionGroup], list[MotionGroup]]:
    """Motion groups of the sets' coordinates and of the bounded applied inputs.

    Parameters
    ----------
    problem : OcpProblem
    loop : ClosedLoop
    acceleration : callable or None
        For nonlinear loops, ``acceleration(C)``: a bound on ``‖C ẍ‖`` over the region.
    law_acceleration : ndarray, shape (p,), optional
        For a nonlinear law with applied limits: bounds on ``|d²w_i/dt²|`` over the region
        (:mod:`erosion_cli.tube.law_bounds`).

    Raises
    ------
    ValueError
        For a nonlinear loop without an acceleration bound, or applied-input limits on a nonlinear law
        without ``law_acceleration``.
    """
    n, h = loop.n, problem.h
    matrices = [selector_of(axes, n) for axes in state_groups(list(problem.sets))]
    bounded = problem.applied_bounded
    if loop.is_linear:
        K = _gain(loop)
        return linear_groups(loop, matrices, h), linear_groups(loop, [K[[i]] for i in bounded], h)
    if acceleration is None:
        raise ValueError("no bound on the path's acceleration between nodes for this nonlinear closed loop: "
                         "declare the region where the rate holds (tube.rate.region)")
    if bounded.size and law_acceleration is None:
        raise ValueError("applied-input limits (inputs.applied) of a nonlinear law need the law's bounds over the "
                         "region (tube.rate.region)")
    applied = [MotionGroup(np.zeros((1, n)), float("nan"), float(law_acceleration[i])) for i in bounded]
    return [MotionGroup(C, float("nan"), acceleration(C)) for C in matrices], applied


def _gain(loop: ClosedLoop) -> np.ndarray:
    """``∂w/∂x`` of a linear law (p, n): K, or zeros without feedback."""
    K = loop.parameters.get("K")
    return np.asarray(K, float) if K is not None else np.zeros((loop.p, loop.n))


def node_erosion(problem: OcpProblem, bounds: TubeBounds) -> Erosion:
    """The erosion of every set, state and bounded applied input at the nodes.

    Every depth is non-decreasing in time: a non-negative combination of tube
    radii (one joint radius, or one per agent), each non-decreasing (both
    branches of the tube formula). So its largest value on interval k is at
    ``t_{k+1}`` and a node, which serves two intervals, takes the larger of its
    neighbours'.

    A set that moves adds its own motion between the nodes: the largest
    distance of ``o(t)`` from its value at the nearer node on each of the
    node's two intervals (:meth:`erosion_cli.geometry.motion.Motion.node_motion`,
    docs/theory.md §14.2).

    Parameters
    ----------
    problem : OcpProblem
    bounds : TubeBounds
        The depth of every set, the tube's extent along every state and the deviation of every
        applied input, at any times.
    """
    t, depth, states, applied = problem.t, bounds.depth, bounds.states, bounds.applied

    def node_max(v: np.ndarray) -> np.ndarray:
        padded = np.concatenate([v[:, :1], v, v[:, -1:]], axis=1)
        return np.maximum(np.maximum(padded[:, :-2], padded[:, 1:-1]), padded[:, 2:])

    sets = node_max(np.vstack([depth(s.name, t) for s in problem.sets])) if problem.sets else np.zeros((0, t.size))
    for i, s in enumerate(problem.sets):
        if moves(s):
            moved = s.motion.node_motion(t)
            sets[i] += np.maximum(np.concatenate([moved[:1], moved]), np.concatenate([moved, moved[-1:]]))
    bounded = problem.applied_bounded
    return Erosion(sets, node_max(states(t)), applied(t)[bounded][:, 1:])
