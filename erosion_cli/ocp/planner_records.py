"""What the geometric planner takes and returns: keepouts, a planned path, an obstruction.

The records of :func:`erosion_cli.ocp.planner.plan_path` (docs/theory.md §7.1).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Literal, Sequence

import numpy as np

#: Keepouts named in a description of an obstruction (all are in its ``keepouts``).
NAMED = 8


@dataclass(frozen=True)
class Keepout:
    """A set the path must keep ``clearance`` away from.

    Attributes
    ----------
    name : str
    distance : callable
        Signed distance of points z (d, k) to the set, shape (k,), negative
        inside; it must be 1-Lipschitz (a true signed distance is), which is
        what every certificate of this module rests on.
    clearance : float
        Required distance (the erosion depth plus any margin), ≥ 0.
    """

    name: str
    distance: Callable[[np.ndarray], np.ndarray]
    clearance: float


@dataclass(frozen=True)
class PlannedPath:
    """A polyline from the start to the goal through the eroded free space.

    Attributes
    ----------
    waypoints : ndarray, shape (d, m)
        Vertices, the start first and the goal last.
    margin : float
        Certified lower bound of ``min (dist_k(z) − c_k)`` and of the clearance
        to the eroded box faces over every segment that is not an escape; ≥ 0.
    start_margin, goal_margin : float
        ``min_k (dist_k − c_k)`` (and the box faces') at the start and the goal;
        negative when the endpoint lies inside an inflated set.
    start_escape, goal_escape : bool
        The first (last) segment connects an endpoint that lies inside, or
        closer than the resolution to, an inflated set to the nearest free
        cell; that one segment is not certified.
    """

    waypoints: np.ndarray
    margin: float
    start_margin: float
    goal_margin: float
    start_escape: bool
    goal_escape: bool

    @property
    def length(self) -> float:
        """Euclidean length of the polyline, in the units of z."""
        return float(np.linalg.norm(np.diff(self.waypoints, axis=1), axis=0).sum())

    def sample(self, s: np.ndarray | float) -> np.ndarray:
        """Points at arc-length fractions ``s ∈ [0, 1]`` (clipped); shape (d, len(s))."""
        s = np.clip(np.atleast_1d(np.asarray(s, float)), 0.0, 1.0)
        steps = np.linalg.norm(np.diff(self.waypoints, axis=1), axis=0)
        arc = np.concatenate([[0.0], np.cumsum(steps)])
        if arc[-1] == 0.0:
            return np.repeat(self.waypoints[:, :1], s.size, axis=1)
        return np.vstack([np.interp(s * arc[-1], arc, row) for row in self.waypoints])


Kind = Literal["separated", "unresolved", "budget", "empty"]


@dataclass(frozen=True)
class Obstruction:
    """Why no path was returned.

    Attributes
    ----------
    kind : str
        ``'separated'``: proven, no path at these clearances exists; the named
        inflated sets and box faces wall in the start's side.
        ``'unresolved'``: proven, no path keeps ``resolution`` more than the
        clearances; a thinner passage may exist; the named sets bound the
        region the start reaches through cells that are free.
        ``'budget'``: the cell budget ran out before either was decided (named
        sets as for ``'unresolved'``).
        ``'empty'``: the box is narrower than twice its clearance along ``faces``.
    keepouts : tuple of str
        Keepouts whose inflated sets form the barrier, in input order.
    faces : tuple of (int, str)
        Box faces that are part of it, as (axis, ``'lower'`` or ``'upper'``).
    resolution : float
        The completeness threshold of the search, in the units of z.
    start_margin, goal_margin : float
        As in :class:`PlannedPath`.
    """

    kind: Kind
    keepouts: tuple[str, ...]
    faces: tuple[tuple[int, str], ...]
    resolution: float
    start_margin: float
    goal_margin: float

    def describe(self, axis_names: Sequence[str] | None = None) -> str:
        """One sentence for a user; ``axis_names`` name the coordinates (default z0, z1, ...)."""
        faces = [f"{side} {axis_names[axis] if axis_names else f'z{axis}'}" for axis, side in self.faces]
        if self.kind == "empty":
            return f"the box is narrower than twice its clearance between its {_join(faces)} faces"
        wall = []
        if self.keepouts:
            names = [repr(k) for k in self.keepouts[:NAMED]]
            if len(self.keepouts) > NAMED:
                names.append(f"{len(self.keepouts) - NAMED} more")
            wall.append(f"the inflated sets of {_join(names)}")
        if faces:
            wall.append(f"the box's {_join(faces)} face{'s' if len(faces) > 1 else ''}")
        wall = _join(wall) or "the inflated sets"
        ends = "".join(f"; the {which} lies {-m:.3g} inside the inflated sets"
                       for which, m in (("start", self.start_margin), ("goal", self.goal_margin)) if m < 0)
        if self.kind == "separated":
            return f"no passage at this clearance: {wall} separate the start from the goal{ends}"
        if self.kind == "unresolved":
            return (f"no passage with {self.resolution:.3g} to spare beyond the clearance (a thinner one may "
                    f"exist); the start's free region is bounded by {wall}{ends}")
        return f"no passage found within the cell budget; the start's free region is bounded by {wall}{ends}"


def _join(items: Sequence[str]) -> str:
    """``'a'``, ``'a and b'``, ``'a, b and c'``."""
    return ", ".join(items[:-1]) + " and " + items[-1] if len(items) > 1 else "".join(items)


@dataclass(frozen=True)
class Planning:
    """The outcome of :func:`plan_path`: a path, or why there is none.

    Attributes
    ----------
    path : PlannedPath or None
    obstruction : Obstruction or None
        Set exactly when ``path`` is None.
    cells : int
        Cells at the end of the search.
    finest : float
        Diameter of the finest cells used.
    """

    path: PlannedPath | None
    obstruction: Obstruction | None
    cells: int
    finest: float
