"""Free space between two sets: the gaps between obstacles and to the workspace's faces.

``erosion check`` (before any optimisation) and a failed solve set the erosion
depth of both sides next to the narrowest gaps: a gap narrower than the sum of
the two depths is closed at the largest erosion.

Every distance is the exact Euclidean distance between the two closed convex
sets (0 when they touch or overlap):

* a sphere ``B(a, ρ)`` and any convex set ``S``: ``max(dist(a, S) − ρ, 0)``,
  with the other set's exact point distance;
* two boxes: the norm of the per-axis separations;
* a box and a polytope, two polytopes: a small second-order cone program
  (Clarabel), ``min t`` subject to both sets' constraints and ``‖x − y‖ ≤ t``;
* an obstacle and a face of the workspace box: the face is a box of zero
  thickness along its axis, so the same pairs apply. For an obstacle inside the
  workspace this is the room ``upper_i − max_{z∈O} z_i`` (or ``min z_i − lower_i``)
  between the obstacle and that face.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations
from typing import Sequence

import clarabel
import numpy as np
import scipy.sparse as sp

from .sets import Box, Obstacle, Polytope, Sphere, Workspace, moves

#: Convex sets whose distances are computed here (a pairwise separation is not one).
ConvexSet = Sphere | Box | Polytope

#: Relative accuracy asked of the cone program.
_TOLERANCE = 1e-10
#: Distances below this, relative to the sets' distance from the origin (at least 1), count as touching:
#: the cone program's accuracy with a margin, and rounding in the closed forms.
TOUCHING = 1e-8


@dataclass(frozen=True)
class Gap:
    """Free space between two sets in the same coordinates.

    Attributes
    ----------
    first, second : str
        Obstacle names, or ``'workspace'`` for a face of the workspace box.
    width : float
        Euclidean distance between the two sets (0 when they touch or overlap), in
        the coordinates' units.
    face : str
        For the workspace, the face, e.g. ``'py = 3'``; empty otherwise.
    time : float or None
        When a side moves: the sampled time (seconds) at which the gap is narrowest; None when
        neither moves.
    """

    first: str
    second: str
    width: float
    face: str = ""
    time: float | None = None

    def between(self) -> str:
        """The two sides in words, e.g. ``'centre' and 'slab'`` or ``'gate' and the workspace face py = 3``."""
        other = f"the workspace face {self.face}" if self.second == "workspace" else repr(self.second)
        return f"{self.first!r} and {other}"


def _min_norm(A: np.ndarray, b: np.ndarray, S: np.ndarray) -> float:
    """``min ‖S v‖`` subject to ``A v ≤ b``, by a second-order cone program.

    Parameters
    ----------
    A : ndarray, shape (m, k)
    b : ndarray, shape (m,)
    S : ndarray, shape (r, k)

    Returns
    -------
    float
        The optimal value, to the solver's accuracy.

    Raises
    ------
    RuntimeError
        If the solver does not report an optimal solution (the sets here are
        non-empty and bounded, so it always exists).
    """
    m, k = A.shape
    r = S.shape[0]
    # Variables (v, t): A v + s1 = b with s1 ≥ 0, and (t, S v) in the second-order cone.
    A_full = sp.vstack([
        sp.hstack([sp.csc_matrix(A), sp.csc_matrix((m, 1))]),
        sp.hstack([sp.csc_matrix((1, k)), -sp.eye(1)]),
        sp.hstack([-sp.csc_matrix(S), sp.csc_matrix((r, 1))]),
    ]).tocsc()
    b_full = np.concatenate([b, np.zeros(1 + r)])
    q = np.concatenate([np.zeros(k), [1.0]])
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = _TOLERANCE
    cones = [clarabel.NonnegativeConeT(m), clarabel.SecondOrderConeT(r + 1)]
    solution = clarabel.DefaultSolver(sp.csc_matrix((k + 1, k + 1)), q, A_full, b_full, cones, settings).solve()
    if solution.status not in (clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved):
        raise RuntimeError(f"the distance between two sets could not be computed ({solution.status})")
    return float(solution.x[-1])


def _box_polytope(box: Box, poly: Polytope) -> float:
    """Distance between a box and a polytope.

    ``min ‖s‖`` over x in the polytope and ``s ≥ max(lower − x, x − upper, 0)``: at the optimum
    s is the box's per-axis excess of x, so ``‖s‖ = dist(x, box)``.
    """
    G, h = poly.G, poly.h
    d = len(box.lower)
    eye, zero = np.eye(d), np.zeros((G.shape[0], d))
    A = np.block([[G, zero], [-eye, -eye], [eye, -eye], [np.zeros((d, d)), -eye]])
    b = np.concatenate([h, -box.lower, box.upper, np.zeros(d)])
    return _min_norm(A, b, np.hstack([np.zeros((d, d)), eye]))


def _polytope_polytope(a: Polytope, b: Polytope) -> float:
    """Distance between two polytopes: ``min ‖x − y‖`` with ``G_a x ≤ h_a``, ``G_b y ≤ h_b``."""
    d = a.G.shape[1]
    A = np.block([[a.G, np.zeros((a.G.shape[0], d))], [np.zeros((b.G.shape[0], d)), b.G]])
    return _min_norm(A, np.concatenate([a.h, b.h]), np.hstack([np.eye(d), -np.eye(d)]))


def _reach(S: ConvexSet) -> float:
    """How far the set's describing data reach from the origin (the scale of rounding errors)."""
    if isinstance(S, Sphere):
        return float(np.abs(S.center).max() + S.radius)
    if isinstance(S, Box):
        return float(max(np.abs(S.lower).max(), np.abs(S.upper).max()))
    return float(np.max(np.abs(S.h) / np.linalg.norm(S.G, axis=1)))


def _distance(a: ConvexSet, b: ConvexSet) -> float:
    """The distance of :func:`set_distance`, before touching sets are rounded to 0."""
    if isinstance(b, Sphere):
        a, b = b, a
    if isinstance(a, Sphere):
        return float(b.distance(a.center[:, None])[0]) - a.radius
    if isinstance(a, Box) and isinstance(b, Box):
        separation = np.maximum(np.maximum(b.lower - a.upper, a.lower - b.upper), 0.0)
        return float(np.linalg.norm(separation))
    if isinstance(b, Box):
        a, b = b, a
    if isinstance(a, Box):
        return _box_polytope(a, b)
    return _polytope_polytope(a, b)


def set_distance(a: ConvexSet, b: ConvexSet) -> float:
    """Euclidean distance between two convex sets in the same coordinates, 0 when they meet.

    Parameters
    ----------
    a, b : Sphere, Box or Polytope
        Sets of the same dimension d (their ``axes`` are not compared here).

    Returns
    -------
    float
        ``min ‖x − y‖`` over ``x ∈ a``, ``y ∈ b``, in the coordinates' units;
        exactly 0 for sets closer than :data:`TOUCHING` times their reach from
        the origin (at least 1).
    """
    value = _distance(a, b)
    return value if value > TOUCHING * max(1.0, _reach(a), _reach(b)) else 0.0


def workspace_faces(w: Workspace, state_names: Sequence[str]) -> list[tuple[str, Box]]:
    """The 2d faces of the workspace box, each as a box of zero thickness with its label.

    Returns
    -------
    list of (str, Box)
        Labels such as ``'px = -1'`` (the lower face along px) and the face's box.
    """
    out = []
    for j, axis in enumerate(w.axes):
        for value in (w.lower[j], w.upper[j]):
            lower, upper = w.lower.copy(), w.upper.copy()
            lower[j] = upper[j] = value
            out.append((f"{state_names[axis]} = {value:g}", Box("workspace", w.axes, lower, upper)))
    return out


#: Uniform sample times over the horizon at which the gaps of moving obstacles are measured.
GAP_SAMPLES = 41


def gap_times(obstacles: list[Obstacle], T: float) -> np.ndarray:
    """Times (seconds) at which gaps are measured: 0 alone for a fixed scene; with a moving obstacle,
    :data:`GAP_SAMPLES` uniform times over ``[0, T]`` and every breakpoint of a motion inside it."""
    moving = [o for o in obstacles if moves(o)]
    if not moving:
        return np.zeros(1)
    kinks = [o.motion.kinks(0.0, T) for o in moving]
    return np.unique(np.concatenate([np.linspace(0.0, T, GAP_SAMPLES), *kinks]))


def _narrowest(a, b, times: np.ndarray) -> tuple[float, float | None]:
    """The smallest distance between two sets over the times, and its time (None when neither moves)."""
    if not (moves(a) or moves(b)):
        return set_distance(a, b), None
    widths = [set_distance(a.at(t) if moves(a) else a, b.at(t) if moves(b) else b) for t in times]
    k = int(np.argmin(widths))
    return float(widths[k]), float(times[k])


def gaps(obstacles: list[Obstacle], workspace: Workspace | None, state_names: Sequence[str],
         times: np.ndarray | None = None) -> list[Gap]:
    """Gaps between every pair of obstacles in the same coordinates, and to each face of the workspace.

    Pairwise separations of agents are not sets and are left out. An obstacle
    entirely outside the workspace leaves no passage inside it and gets no
    workspace gaps. A pair with a moving side gets its narrowest width over ``times``
    (sampled, see :func:`gap_times`), with the time.

    Parameters
    ----------
    obstacles : list of Obstacle
    workspace : Workspace or None
    state_names : sequence of str
        Names of the state components (for the faces' labels).
    times : ndarray, optional
        Sample times, seconds, for moving obstacles (default: t = 0 only).

    Returns
    -------
    list of Gap
        Sorted from the narrowest.
    """
    times = np.zeros(1) if times is None else np.asarray(times, float)
    sets = [o for o in obstacles if isinstance(o, (Sphere, Box, Polytope))]
    out = [Gap(a.name, b.name, *_pair(a, b, times)) for a, b in combinations(sets, 2) if a.axes == b.axes]
    if workspace is not None:
        box = Box("workspace", workspace.axes, workspace.lower, workspace.upper)
        for o in (o for o in sets if o.axes == workspace.axes and _narrowest(o, box, times)[0] == 0.0):
            for label, face in workspace_faces(workspace, state_names):
                width, when = _narrowest(o, face, times)
                out.append(Gap(o.name, "workspace", width, label, when))
    return sorted(out, key=lambda g: g.width)


def _pair(a, b, times: np.ndarray) -> tuple[float, str, float | None]:
    """``(width, face, time)`` of the gap between two obstacles."""
    width, when = _narrowest(a, b, times)
    return width, "", when


def blocked_gaps(found: list[Gap], depth: dict[str, float], limit: int = 3) -> list[str]:
    """The narrowest gaps too narrow for the tube: the erosion of both sides exceeds the gap.

    Touching or overlapping sets (gap 0) are not passages and are left out, and so are gaps with a
    moving side: one that is narrow for a while need not block the way (the path may pass before or after).

    Parameters
    ----------
    found : list of Gap
        Sorted from the narrowest.
    depth : dict
        Largest erosion depth per obstacle name and ``'workspace'``.
    limit : int
        How many to describe.
    """
    blocked = [g for g in found if g.width > 0 and g.time is None
               and depth.get(g.first, 0.0) + depth.get(g.second, 0.0) > g.width]
    lines = [
        f"the erosion depths {depth.get(g.first, 0.0):.3g} + {depth.get(g.second, 0.0):.3g} exceed the gap "
        f"{g.width:.3g} between {g.between()}: at the largest erosion no path passes between them"
        for g in blocked[:limit]
    ]
    if len(blocked) > limit:
        lines.append(f"... and {len(blocked) - limit} more gaps narrower than the erosion")
    return lines
