"""The obstacle, motion, workspace and separation sections of a scenario, and their checks.

The checks need the model's state names (the axes are named by them) and run from
:func:`erosion_cli.scenario.checks.dimension_problems`; the sets themselves are built in
:mod:`erosion_cli.scenario.build` (geometry in :mod:`erosion_cli.geometry.sets`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Annotated, Literal, Union

import numpy as np
from pydantic import Field

from ..geometry.halfspaces import DegenerateHull, chebyshev_ball, hull_halfspaces, support
from ..geometry.motion import Motion
from ..geometry.sets import Box, Polytope, Sphere
from .schema_errors import Problems, matrix_problem
from .specs import FiniteFloat, Matrix, NonNegativeFloat, PositiveFloat, Strict

if TYPE_CHECKING:
    from .schema import Scenario

class PathPoint(Strict):
    """One breakpoint of a piecewise-linear motion: the translation ``offset`` at time ``t`` (seconds)."""

    t: NonNegativeFloat
    offset: list[FiniteFloat]


class MotionSpec(Strict):
    """Known motion of an obstacle, a translation without rotation: exactly one of

    * ``velocity``: constant, one value per axis (units per second), ``o(t) = velocity · t``;
    * ``path``: breakpoints ``{t, offset}`` with increasing t, ``o(t)`` linear between them and
      held before the first and after the last.

    The obstacle at time t is its shape shifted by ``o(t)`` (docs/theory.md §14).
    """

    velocity: list[FiniteFloat] | None = None
    path: list[PathPoint] | None = None


class SphereObstacle(Strict):
    """A ball (disk in 2-D) in the named state coordinates, fixed or moving (``motion``)."""

    name: str
    shape: Literal["sphere"]
    axes: list[str]
    center: list[FiniteFloat]
    radius: PositiveFloat
    motion: MotionSpec | None = None

    def shape_problems(self, loc: tuple, d: int) -> Problems:
        """One centre coordinate per axis."""
        if len(self.center) != d:
            return [(loc + ("center",), f"expected {d} values (one per axis), found {len(self.center)}")]
        return []

    def build(self, axes: tuple[int, ...], motion: Motion | None) -> Sphere:
        """The ball of a checked obstacle, in the state coordinates ``axes``."""
        return Sphere(self.name, axes, np.asarray(self.center, float), float(self.radius), motion)


class BoxObstacle(Strict):
    """An axis-aligned box in the named state coordinates."""

    name: str
    shape: Literal["box"]
    axes: list[str]
    lower: list[FiniteFloat]
    upper: list[FiniteFloat]
    motion: MotionSpec | None = None

    def shape_problems(self, loc: tuple, d: int) -> Problems:
        """d values in each corner, lower below upper."""
        return box_order_problems(loc, self.lower, self.upper, d)

    def build(self, axes: tuple[int, ...], motion: Motion | None) -> Box:
        """The box of a checked obstacle, in the state coordinates ``axes``."""
        return Box(self.name, axes, np.asarray(self.lower, float), np.asarray(self.upper, float), motion)


class PolytopeObstacle(Strict):
    """A bounded convex polytope in the named state coordinates, fixed or moving (``motion``):
    ``{z : G z ≤ h}``, or the hull of ``vertices``.

    Each row of ``G`` is a face's outward normal (``G z ≤ h`` inside); ``vertices``
    (one point per row, at least d + 1 not on one hyperplane) give the same set
    through their convex hull (:meth:`faces`).
    """

    name: str
    shape: Literal["polytope"]
    axes: list[str]
    G: Matrix | None = None
    h: list[FiniteFloat] | None = None
    vertices: Matrix | None = None
    motion: MotionSpec | None = None

    def shape_problems(self, loc: tuple, d: int) -> Problems:
        """Either G, h or vertices; shape, boundedness and a non-empty interior (:func:`polytope_problems`)."""
        return polytope_problems(loc, self, d)

    def faces(self) -> tuple[np.ndarray, np.ndarray]:
        """``(G, h)`` of a checked polytope obstacle: as given, or the faces of its vertices' convex hull.

        Raises
        ------
        DegenerateHull
            For vertices without an interior (reported by :meth:`shape_problems` first).
        """
        if self.vertices is not None:
            return hull_halfspaces(np.asarray(self.vertices, float))
        return np.asarray(self.G, float), np.asarray(self.h, float)

    def build(self, axes: tuple[int, ...], motion: Motion | None) -> Polytope:
        """The polytope of a checked obstacle, in the state coordinates ``axes``."""
        return Polytope(self.name, axes, *self.faces(), motion)


ObstacleSpec = Annotated[Union[SphereObstacle, BoxObstacle, PolytopeObstacle], Field(discriminator="shape")]


class SeparationSpec(Strict):
    """Pairwise separation of agents: ``‖p_i − p_j‖ ≥ distance`` for every pair.

    ``agents`` lists each agent's position coordinates (state names, the same
    number for every agent).
    """

    agents: list[list[str]]
    distance: PositiveFloat


class WorkspaceSpec(Strict):
    """Axis-aligned box the state must stay in, in the named coordinates."""

    axes: list[str]
    lower: list[FiniteFloat]
    upper: list[FiniteFloat]


#: What every G, h message says: the sign convention that a wrong sign breaks.
_OUTWARD = ("each row of G is a face's outward normal, so G z <= h holds inside (a row with the wrong sign "
            "points inward; or give the corners as vertices: [[...], ...])")


def polytope_problems(loc: tuple, o: PolytopeObstacle, d: int) -> list[tuple[tuple, str]]:
    """Either G, h or vertices; shape, boundedness and a non-empty interior of ``{z : G z ≤ h}``."""
    if o.vertices is not None:
        if o.G is not None or o.h is not None:
            return [(loc + ("vertices",), "give either vertices or G and h, not both")]
        wrong = [(loc + ("vertices", i), f"expected {d} values (one per axis), found {len(v)}")
                 for i, v in enumerate(o.vertices) if len(v) != d]
        if wrong:
            return wrong
        try:
            hull_halfspaces(np.asarray(o.vertices, float).reshape(-1, d))
        except DegenerateHull as exc:
            return [(loc + ("vertices",), f"{exc}")]
        return []
    if o.G is None or o.h is None:
        return [(loc + ("G" if o.G is None else "h",), "a polytope needs G and h (G z <= h inside, one row per face) "
                                                       "or vertices (its corners, one per row)")]
    m = len(o.G)
    if (p := matrix_problem(o.G, m, d, f"one row per face, one column per axis ({d})")) or m == 0:
        return [(loc + ("G",), p or "expected at least one face")]
    if len(o.h) != m:
        return [(loc + ("h",), f"expected {m} values (one per row of G), found {len(o.h)}")]
    G, h = np.asarray(o.G, float), np.asarray(o.h, float)
    norms = np.linalg.norm(G, axis=1)
    if np.any(norms == 0):
        return [(loc + ("G", int(np.argmin(norms))), "a face normal is zero")]
    # The Chebyshev ball (its radius capped, so that an unbounded polytope has one): radius > 0 means an interior.
    ball = chebyshev_ball(G, h, radius_cap=1e9)
    if ball is None or ball[1] <= 1e-12:
        return [(loc + ("h",), f"the polytope {{z : G z <= h}} is empty or has no interior; {_OUTWARD}")]
    for i in range(d):
        for sign in (1.0, -1.0):
            if math.isinf(support(G, h, sign * np.eye(d)[i])[0]):
                return [(loc + ("G",), f"the polytope is unbounded along {o.axes[i]}; expected a bounded obstacle: "
                                       f"{_OUTWARD}")]
    return []


def axes_problems(loc: tuple, axes: list[str], states: list[str]) -> Problems:
    """A non-empty list of distinct state names."""
    bad = [a for a in axes if a not in states]
    if bad:
        return [(loc + ("axes",), f"unknown coordinate(s) {bad}; the model's states are {states}")]
    if len(set(axes)) != len(axes) or not axes:
        return [(loc + ("axes",), "expected a non-empty list of distinct state names")]
    return []


def box_order_problems(loc: tuple, lower: list[float], upper: list[float], d: int) -> Problems:
    """``lower`` and ``upper`` have d values each and lower < upper."""
    out = [(loc + (key,), f"expected {d} values (one per axis), found {len(v)}")
           for key, v in (("lower", lower), ("upper", upper)) if len(v) != d]
    if not out:
        out = [(loc + ("lower", j), f"lower {lo} must be below upper {hi}")
               for j, (lo, hi) in enumerate(zip(lower, upper)) if not lo < hi]
    return out


def obstacle_problems(s: Scenario, states: list[str]) -> Problems:
    """Axes and shape data of every obstacle."""
    out: Problems = []
    for i, o in enumerate(s.obstacles):
        loc = ("obstacles", i)
        if (bad := axes_problems(loc, o.axes, states)):
            out += bad
            continue
        d = len(o.axes)
        out += o.shape_problems(loc, d)
        if o.motion is not None:
            out += _motion_problems(loc + ("motion",), o.motion, d)
    return out


def _motion_problems(loc: tuple, m: MotionSpec, d: int) -> Problems:
    """Exactly one of velocity and path, one value per axis, path times increasing."""
    if (m.velocity is None) == (m.path is None):
        return [(loc, "expected exactly one of 'velocity' (one value per axis) and 'path' (a list of "
                      "{t, offset} breakpoints)")]
    if m.velocity is not None:
        if len(m.velocity) != d:
            return [(loc + ("velocity",), f"expected {d} values (one per axis), found {len(m.velocity)}")]
        return []
    if not m.path:
        return [(loc + ("path",), "expected at least one breakpoint {t, offset}")]
    out: Problems = [(loc + ("path", i, "offset"), f"expected {d} values (one per axis), found {len(q.offset)}")
                     for i, q in enumerate(m.path) if len(q.offset) != d]
    out += [(loc + ("path", i, "t"), f"times must increase: {q.t:g} s does not come after {m.path[i - 1].t:g} s")
            for i, q in enumerate(m.path) if i > 0 and not q.t > m.path[i - 1].t]
    return out


def workspace_problems(s: Scenario, states: list[str]) -> Problems:
    """Axes and bounds of the workspace box."""
    w = s.workspace
    if w is None:
        return []
    return axes_problems(("workspace",), w.axes, states) or box_order_problems(("workspace",), w.lower, w.upper,
                                                                                   len(w.axes))


def separation_problems(s: Scenario, states: list[str]) -> Problems:
    """At least two agents, each with the same number of distinct, unshared state names."""
    if s.separation is None:
        return []
    agents = s.separation.agents
    if len(agents) < 2:
        return [(("separation", "agents"), f"expected at least 2 agents, found {len(agents)}")]
    if len({len(a) for a in agents}) != 1:
        return [(("separation", "agents"), "every agent needs the same number of coordinates")]
    out: Problems = []
    for i, a in enumerate(agents):
        bad = [x for x in a if x not in states]
        if bad or not a or len(set(a)) != len(a):
            out.append((("separation", "agents", i), f"expected distinct state names, found {a}"
                        + (f"; unknown: {bad}" if bad else "")))
    used = [x for a in agents for x in a]
    if len(set(used)) != len(used):
        out.append((("separation", "agents"), "agents must not share coordinates"))
    return out
