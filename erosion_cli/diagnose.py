"""Why a solve failed: its causes, and the constraint families the last iterate violates.

Three kinds of cause are named here: a rate region or applied-input limits
narrower than the tube (found before any solve), bounds too tight for the
horizon and an unreachable terminal equality (found by solving relaxations of
the problem), and the constraints a last iterate violates. The gaps between
obstacles that are narrower than the erosion are in :mod:`erosion_cli.gaps`,
passages closed by walls of obstacles in :mod:`erosion_cli.planner`.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Callable

import numpy as np

from .integrate import rk4_interval
from .models import ClosedLoop
from .ocp import Plan
from .ocp_problem import Erosion, OcpProblem


def violations(problem: OcpProblem, loop: ClosedLoop, plan: Plan, erosion: Erosion, rk4_steps: int) -> list[str]:
    """Constraint families violated by a (last) iterate at the nodes, each with its worst violation.

    Parameters
    ----------
    problem : OcpProblem
    loop : ClosedLoop
    plan : Plan
        The last iterate.
    erosion : Erosion
        The node erosion the solver was given.
    rk4_steps : int
        RK4 steps per interval for the dynamics check.
    """
    lines: list[str] = []
    h = problem.h
    # Dynamics: integrate every interval from its own start node at once (intervals as columns).
    x_next, _ = rk4_interval(loop.f_numpy, lambda *_: 0.0, plan.x[:-1].T, plan.u.T, plan.x_ref.T, 0.0, h,
                             max(rk4_steps, 4))
    defect = float(np.abs(x_next.T - plan.x[1:]).max())
    if defect > 1e-6:
        lines.append(f"dynamics: largest defect between shooting nodes {defect:.3g}")
    for i, st in enumerate(problem.sets):
        clearance = st.distance(plan.x[:, list(st.axes)].T, plan.t) - erosion.sets[i]
        k = int(np.argmin(clearance))
        if clearance[k] < -1e-6:
            where = "outside its eroded version" if st.shape == "workspace" else "inside its inflated version"
            lines.append(f"{st.shape} {st.name!r}: {where} by {-clearance[k]:.3g} at t = {plan.t[k]:.3f} s")
    if problem.fixed:
        fixed = list(problem.fixed)
        miss = np.abs(plan.x[-1, fixed] - problem.goal[fixed])
        if miss.max() > 1e-6:
            name = loop.state_names[fixed[int(np.argmax(miss))]]
            lines.append(f"terminal: {name} misses the goal by {miss.max():.3g}")
    for side, bound in (("lower", problem.input_lower), ("upper", problem.input_upper)):
        excess = (bound[None, :] - plan.u) if side == "lower" else (plan.u - bound[None, :])
        excess = np.where(np.isfinite(excess), excess, -np.inf).max(axis=0)
        for i in np.flatnonzero(excess > 1e-6):
            lines.append(f"input bound: {loop.input_names[i]} beyond its {side} bound by {excess[i]:.3g}")
    return lines


def region_problems(problem: OcpProblem, loop: ClosedLoop, erosion: Erosion) -> list[str]:
    """Causes of infeasibility that need no solve: a rate region or applied-input limits narrower than the tube.

    The OCP keeps the tube, and the motion between the nodes, inside the region
    where the rate holds and inside the applied-input limits; when the room a
    box leaves is negative somewhere, no plan exists (see the constraints of
    :mod:`erosion_cli.transcription`).
    """
    lines: list[str] = []
    h, reg = problem.h, problem.region
    names = loop.state_names
    if reg is not None:
        pad = erosion.states.max(axis=1)
        room = reg.state_upper - reg.state_lower - 2 * (pad + reg.speed * h / 2)
        if np.any(room < 0):
            short = ", ".join(f"{names[i]} in [{reg.state_lower[i]:.4g}, {reg.state_upper[i]:.4g}] against the tube's "
                              f"{pad[i]:.4g} on each side" for i in np.flatnonzero(room < 0))
            lines.append(f"the rate's state region is too small for the tube (and the motion between nodes): {short}")
        if reg.error_lower is not None and loop.uses_reference:
            bow = reg.acceleration * h * h / 8
            room = reg.error_upper - reg.error_lower - 2 * (pad + bow)
            if np.any(room < 0):
                short = ", ".join(f"{names[i]} in [{reg.error_lower[i]:.4g}, {reg.error_upper[i]:.4g}] against the "
                                  f"tube's {pad[i]:.4g} on each side" for i in np.flatnonzero(room < 0))
                lines.append("the rate's region is too small for the tube: the tracking error x_ref - x must stay "
                             f"within tube.rate.region.reference_error, {short} (widen the box or shrink the tube)")
    for j, i in enumerate(problem.applied_bounded):
        half = 0.5 * (problem.applied_upper[i] - problem.applied_lower[i])
        dev = float(erosion.applied[j].max())
        if dev >= half:
            lines.append(f"the applied-input limits are narrower than the tube: input {loop.input_names[i]} may "
                         f"deviate by {dev:.4g} from its nominal value on the tube's edge, but half its range "
                         f"[{problem.applied_lower[i]:.4g}, {problem.applied_upper[i]:.4g}] is {half:.4g}")
    return lines


def relaxed_causes(problem: OcpProblem, attempt: Callable[[OcpProblem], bool]) -> list[str]:
    """Name why a failed problem has no solution by solving relaxations of it.

    Parameters
    ----------
    problem : OcpProblem
    attempt : callable
        ``attempt(relaxed) -> bool``: solves a relaxed problem (no erosion needed: it has
        no sets) and says whether it converged.

    Returns
    -------
    list of str
        Empty when the problem without any obstacle is solvable (the obstacles are the cause,
        named by the gaps); otherwise whether the input bounds (and the region) are too tight
        for the horizon or the terminal equality cannot be reached at all.
    """
    free = replace(problem, sets=())
    if attempt(free):
        return []
    # The region stays: a nonlinear loop's motion between nodes is only bounded inside it.
    unbounded = replace(free, input_lower=np.full_like(problem.input_lower, -np.inf),
                        input_upper=np.full_like(problem.input_upper, np.inf),
                        applied_lower=np.full_like(problem.applied_lower, -np.inf),
                        applied_upper=np.full_like(problem.applied_upper, np.inf))
    if attempt(unbounded):
        return ["even without obstacles no plan reaches the goal within the input bounds"
                + f" in T = {problem.t[-1]:g} s: the bounds are too tight for the horizon"
                + " (widen inputs.lower/upper or inputs.applied, or lengthen horizon.T)"]
    region = " and inside the rate's region" if problem.region is not None else ""
    return [f"the terminal equality cannot be met: even without obstacles and input bounds{region} no trajectory "
            f"reaches the goal's equality components at T = {problem.t[-1]:g} s (they are not steerable there; "
            f"make them 'free' or 'cost' in goal.terminal)"]
