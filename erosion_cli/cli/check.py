"""``erosion check``: everything ``solve`` would face, without optimising.

Validates the scenario, builds the closed loop, computes the contraction rate
and the tube, checks the start and goal against the inflated obstacles and sets
the erosion depth next to the narrowest gaps between obstacles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.gaps import Gap, blocked_gaps, gap_times, gaps
from ..geometry.sets import moves
from ..model.models import ClosedLoop
from ..report.wording import agent_tube_lines, bound_lines, describe_method, rate_detail_lines, synthesis_lines
from ..scenario.schema import Scenario
from ..pipeline.solving import set_up
from ..tube.radius import Tube


@dataclass(frozen=True)
class CheckReport:
    """What ``check`` found.

    Attributes
    ----------
    tube : Tube
    loop : ClosedLoop
    erosion : ndarray, shape (N+1,)
        Largest erosion depth at the nodes.
    gaps : list of Gap
        Narrowest first.
    blocked : list of str
        Gaps narrower than the erosion of both sides, in words.
    notes : list of str
        Warnings about the set-up (e.g. an unstable closed loop).
    lines : list of str
        The report.
    """

    tube: Tube
    loop: ClosedLoop
    erosion: np.ndarray
    gaps: list[Gap]
    blocked: list[str]
    notes: list[str]
    lines: list[str]


def run_check(s: Scenario) -> CheckReport:
    """Run every check that needs no optimisation.

    Raises
    ------
    InputError
        For a start or goal inside an obstacle or its inflated version.
    """
    setup = set_up(s)
    loop, obstacles, workspace, tube = setup.loop, setup.obstacles, setup.workspace, setup.tube
    t = np.linspace(0.0, s.horizon.T, s.horizon.intervals + 1)
    erosion = tube.erosion(t)
    found = gaps(obstacles, workspace, loop.state_names, gap_times(obstacles, float(s.horizon.T)))
    largest = {st.name: float(tube.depth(st.name, s.horizon.T)) for st in setup.problem.sets}
    blocked = blocked_gaps(found, largest)
    c = tube.contraction
    how = describe_method(c)
    lines = [
        f"scenario        {s.name}: {loop.model} with {loop.feedback} feedback, n = {loop.n} states, p = {loop.p} inputs",
        f"grid            T = {s.horizon.T:g} s, {s.horizon.intervals} intervals of {s.horizon.T / s.horizon.intervals:g} s",
        f"contraction     c = {c.rate:+.6f} 1/s ({how}), cond(P) = {np.linalg.cond(c.metric):.3g}",
        *rate_detail_lines(c),
        *(agent_tube_lines(tube.agents, float(s.horizon.T)) if tube.split else
          [f"tube            sigma_P = {tube.radius.sigma:.6g}, radius {tube.radius(0.0):.4f} at t = 0 to "
           f"{tube.radius(s.horizon.T):.4f} at T ("
           + (f"Theorem 1, {'c<0' if c.rate < 0 else 'c>=0'} branch)" if tube.radius.bound == "theorem1" else
              "gaussian bound)"),
           *bound_lines(tube.radius, tube.max_scale)]),
        *(synthesis_lines(c, loop.parameters["K"], loop.input_names) if "K" in loop.parameters else []),
        f"erosion         {erosion[0]:.4f} at t = 0, max {erosion.max():.4f} in obstacle coordinates",
        f"obstacles       {len(obstacles)}" + (", workspace box" if workspace is not None else ""),
    ]
    for g in found[:3]:
        when = f" at t = {g.time:.3g} s" if g.time is not None else ""
        lines.append(f"gap             {g.width:.4g} between {g.between()}{when} "
                     f"(the two sides erode {largest.get(g.first, 0) + largest.get(g.second, 0):.4g})")
    lines += [f"blocked         {b}" for b in blocked]
    lines += [f"warning         {note}" for note in setup.notes]
    lines.append("start and goal  outside every obstacle and its inflated version"
                 + (" (a moving one where it is at t = 0 and at T)" if any(moves(o) for o in obstacles) else ""))
    return CheckReport(tube, loop, erosion, found, blocked, list(setup.notes), lines)
