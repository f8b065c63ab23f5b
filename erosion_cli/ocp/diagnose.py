"""Why a solve failed: its causes, and the constraint families the last iterate violates.

Three kinds of cause are named here: a rate region or applied-input limits
narrower than the tube (found before any solve, the region's at the scenario field), bounds too tight for the
horizon and an unreachable terminal equality (found by solving relaxations of
the problem), and the constraints a last iterate violates. The gaps between
obstacles that are narrower than the erosion are in :mod:`erosion_cli.geometry.gaps`,
passages closed by walls of obstacles in :mod:`erosion_cli.ocp.planner`.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Callable

import numpy as np

from ..model.integrate import rk4_interval
from ..model.models import ClosedLoop
from .solver import Plan
from .problem import Erosion, OcpProblem
from ..tube.region import Region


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
            where = f"{st.breach} its {st.grown} version"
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


def _widened(lower: float, upper: float, half: float) -> str:
    """A box ``[lower, upper]`` widened about its centre to half-width ``half`` (rounded outward), as text."""
    centre, step = 0.5 * (lower + upper), 10.0 ** (np.floor(np.log10(max(half, 1e-12))) - 2)
    return f"[{np.floor((centre - half) / step) * step:.6g}, {np.ceil((centre + half) / step) * step:.6g}]"


def region_problems(problem: OcpProblem, loop: ClosedLoop, erosion: Erosion) -> list[tuple[tuple, str]]:
    """Causes of infeasibility in the rate's region that need no solve, each at its scenario field.

    The OCP keeps the tube, and the motion between the nodes, inside the region
    where the rate holds (see the constraints of :mod:`erosion_cli.ocp.transcription`):
    ``x ± pad`` within the state box shrunk by ``speed·h/2`` at every node, and the
    tracking error ``x_ref − x ± pad`` within the error box shrunk by the bow
    ``acceleration·h²/8``. So no plan exists when a box is narrower than the tube
    needs, or when the start, or a goal component imposed by equality, is nearer a
    face of the state box than the tube's extent there.

    Returns
    -------
    list of (location, message)
        Locations in the scenario (``('tube', 'rate', 'region', 'state')``, ``('start', i)``, ...);
        each message says what room the tube needs and how much is missing.
    """
    out: list[tuple[tuple, str]] = []
    h, reg = problem.h, problem.region
    if reg is None:
        return out
    names = loop.state_names
    pad = erosion.states.max(axis=1)
    half = reg.speed * h / 2
    need = pad + half
    short = [f"{names[i]} in [{reg.state_lower[i]:.4g}, {reg.state_upper[i]:.4g}] is "
             f"{reg.state_upper[i] - reg.state_lower[i]:.4g} wide and needs 2 x ({pad[i]:.4g} tube + {half[i]:.2g} "
             f"motion between nodes) = {2 * need[i]:.4g}, "
             f"{2 * need[i] - (reg.state_upper[i] - reg.state_lower[i]):.3g} more "
             f"(e.g. {_widened(reg.state_lower[i], reg.state_upper[i], need[i])})"
             for i in np.flatnonzero(reg.state_upper - reg.state_lower < 2 * need)]
    if short:
        out.append((("tube", "rate", "region", "state"), "the rate's state region is too small for the tube: "
                    + "; ".join(short) + "; widen the box or shrink the tube"))
    imposed = [(("start",), problem.start, erosion.states[:, 0], range(loop.n), "start", "t = 0"),
               (("goal", "state"), problem.goal, erosion.states[:, -1], problem.fixed, "goal", "T")]
    for loc, point, extent, components, what, when in imposed:
        for i in components:
            lo, hi = reg.state_lower[i] + half[i] + extent[i], reg.state_upper[i] - half[i] - extent[i]
            if lo <= hi and not lo <= point[i] <= hi:
                out.append((loc + (int(i),), (
                    f"{what}'s {names[i]} = {point[i]:.4g} is too near a face of tube.rate.region.state "
                    f"[{reg.state_lower[i]:.4g}, {reg.state_upper[i]:.4g}]: the tube there reaches "
                    f"{extent[i]:.4g} (+ {half[i]:.2g} motion between nodes) from it, so {names[i]} must lie in "
                    f"[{lo:.4g}, {hi:.4g}] at {when} (move the {what} or widen the region by "
                    f"{max(lo - point[i], point[i] - hi):.3g})")))
    if reg.error_lower is not None and loop.uses_reference:
        bow = reg.acceleration * h * h / 8
        need = pad + bow
        short = [f"{names[i]} in [{reg.error_lower[i]:.4g}, {reg.error_upper[i]:.4g}] is "
                 f"{reg.error_upper[i] - reg.error_lower[i]:.4g} wide and needs 2 x ({pad[i]:.4g} tube + "
                 f"{bow[i]:.2g} bow between nodes) = {2 * need[i]:.4g}, "
                 f"{2 * need[i] - (reg.error_upper[i] - reg.error_lower[i]):.3g} more "
                 f"(e.g. {_widened(reg.error_lower[i], reg.error_upper[i], need[i])})"
                 for i in np.flatnonzero(reg.error_upper - reg.error_lower < 2 * need)]
        if short:
            out.append((("tube", "rate", "region", "reference_error"), (
                "the rate's region is too small for the tube: the tracking error x_ref - x must stay within "
                "tube.rate.region.reference_error, but " + "; ".join(short) + "; widen the box or shrink the tube")))
    return out


def applied_problems(problem: OcpProblem, loop: ClosedLoop, erosion: Erosion) -> list[str]:
    """Applied-input limits narrower than the tube's deviation of the input: no plan exists then."""
    lines: list[str] = []
    for j, i in enumerate(problem.applied_bounded):
        half = 0.5 * (problem.applied_upper[i] - problem.applied_lower[i])
        dev = float(erosion.applied[j].max())
        if dev >= half:
            lines.append(f"the applied-input limits are narrower than the tube: input {loop.input_names[i]} may "
                         f"deviate by {dev:.4g} from its nominal value on the tube's edge, but half its range "
                         f"[{problem.applied_lower[i]:.4g}, {problem.applied_upper[i]:.4g}] is {half:.4g}")
    return lines


#: How a diagnosis that names the rate's region as the cause begins (no other fix is advised then).
REGION_CAUSE = "the rate's region is the cause"


def widened_region(region: Region) -> Region:
    """The region with every box ten times its width about its centre, the motion bounds kept.

    Only a relaxation: it poses the problem (the bounds between nodes stay those of the
    declared region) to tell whether the region's boxes are what keeps a plan from existing.
    """
    centre, half = 0.5 * (region.lower + region.upper), 0.5 * (region.upper - region.lower)
    return replace(region, lower=centre - 10 * half, upper=centre + 10 * half)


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
        named by the gaps); otherwise whether the input bounds are too tight for the horizon,
        the rate's region is the cause (a wider one gives a plan: the only cause named then),
        or the terminal equality cannot be reached at all.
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
    if problem.region is not None and attempt(replace(unbounded, region=widened_region(problem.region))):
        return [f"{REGION_CAUSE}: even without obstacles and input bounds no trajectory keeps the "
                "tube inside tube.rate.region and reaches the goal, but one does in a wider region (widen "
                "tube.rate.region.state, input or reference_error where the plan must go; the rate is then "
                "recomputed over the wider region)"]
    region = " and inside the rate's region" if problem.region is not None else ""
    return [f"the terminal equality cannot be met: even without obstacles and input bounds{region} no trajectory "
            f"reaches the goal's equality components at T = {problem.t[-1]:g} s (they are not steerable there; "
            f"make them 'free' or 'cost' in goal.terminal)"]
