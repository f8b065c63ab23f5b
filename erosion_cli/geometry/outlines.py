"""Outlines of the sets for the figures: obstacles grown by a depth, and their projections.

The erosion depth ``d`` keeps the nominal path at distance ``≥ d`` from an
obstacle O, i.e. outside ``O ⊕ B(d)`` (its Minkowski sum with a ball of
radius d). These functions draw that set exactly:

* a sphere of radius ρ grown by d is a sphere of radius ρ + d;
* a box grown by d is a box with rounded edges and corners (:func:`rounded_box`);
* a polytope grown by d is the convex hull of the balls of radius d around its
  vertices (:func:`grown_hull` of :func:`polytope_vertices`).

The projection of a Minkowski sum onto coordinates is the Minkowski sum of the
projections, and the projection of a ball is a disk of the same radius, so the
shadow of ``O ⊕ B(d)`` on a coordinate plane is the shadow of O grown by d in
the plane (:func:`projected_outline`): a disk, a rounded rectangle, or the
grown convex hull of the projected vertices.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, HalfspaceIntersection


def rounded_box(lower: np.ndarray, upper: np.ndarray, depth: float, resolution: int = 48) -> np.ndarray:
    """Boundary of the box ``[lower, upper]`` grown by ``depth`` (its Minkowski sum with a ball).

    A point of the boundary with outward normal ``ν`` is ``m + h·sign(ν) + depth·ν``
    (``m`` the centre, ``h`` the half-widths). Sampling ``ν`` on a grid that
    avoids the zeros of its components except at the poles makes the flat faces
    single quads between sign changes. A sphere of radius ρ is the case
    ``lower = upper = centre``, ``depth = ρ``; the box itself is ``depth = 0``.

    Parameters
    ----------
    lower, upper : ndarray, shape (d,)
        Corners, d = 2 or 3.
    depth : float
        Growth, ≥ 0.
    resolution : int
        Grid points per turn, a multiple of 4.

    Returns
    -------
    ndarray
        d = 2: a closed polygon, shape (resolution + 1, 2). d = 3: surface
        coordinates, shape (3, resolution // 2 + 2, resolution + 1).
    """
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    mid, half = (lower + upper) / 2, (upper - lower) / 2
    u = (np.arange(resolution + 1) + 0.5) * 2 * np.pi / resolution
    if lower.size == 2:
        normal = np.stack([np.cos(u), np.sin(u)])
    else:
        v = np.linspace(0.0, np.pi, resolution // 2 + 2)
        normal = np.stack([np.outer(np.sin(v), np.cos(u)), np.outer(np.sin(v), np.sin(u)),
                           np.outer(np.cos(v), np.ones_like(u))])
    sign = np.where(np.abs(normal) < 1e-9, 0.0, np.sign(normal))
    shape = (-1,) + (1,) * (normal.ndim - 1)
    points = mid.reshape(shape) + half.reshape(shape) * sign + depth * normal
    return points.T if lower.size == 2 else points


def polytope_vertices(G: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Vertices (v, d) of the bounded polytope ``{z : G z ≤ h}`` (with an interior)."""
    norms = np.linalg.norm(G, axis=1)
    d = G.shape[1]
    centre = linprog(np.r_[np.zeros(d), -1.0], A_ub=np.c_[G, norms], b_ub=h,
                     bounds=[(None, None)] * d + [(None, None)], method="highs").x[:d]
    return HalfspaceIntersection(np.c_[G, -h], centre).intersections


def _ball_offsets(d: int, depth: float, resolution: int) -> np.ndarray:
    """Points (k, d) on the sphere of radius ``depth`` (d = 2: a circle of ``resolution`` points)."""
    if d == 2:
        a = np.linspace(0, 2 * np.pi, resolution, endpoint=False)
        return depth * np.c_[np.cos(a), np.sin(a)]
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, resolution), np.linspace(0, np.pi, resolution // 2))
    return depth * np.c_[(np.sin(v) * np.cos(u)).ravel(), (np.sin(v) * np.sin(u)).ravel(), np.cos(v).ravel()]


def grown_hull(points: np.ndarray, depth: float, resolution: int = 24) -> np.ndarray:
    """Boundary points of the convex hull of ``points`` (k, d) grown by ``depth``.

    The grown hull is the convex hull of balls of radius ``depth`` around the
    points. Returns the hull's points: (m, 2) in counter-clockwise order for
    d = 2, (m, 3) for d = 3.
    """
    points = np.asarray(points, float)
    d = points.shape[1]
    if depth > 0:
        points = (points[:, None, :] + _ball_offsets(d, depth, resolution)[None]).reshape(-1, d)
    hull = ConvexHull(points)
    return points[hull.vertices] if d == 2 else points[np.unique(hull.simplices)]


def projected_outline(o, dims: tuple[int, int], depth: float, resolution: int = 96) -> np.ndarray:
    """The shadow on two of its coordinates of an obstacle grown by ``depth``: a closed polygon (k, 2).

    Parameters
    ----------
    o : Sphere, Box or Polytope
        In 2 or 3 coordinates.
    dims : tuple of int
        The two positions in ``o.axes`` to project on (``(0, 1)`` for a planar obstacle: no projection).
    depth : float
        Growth, ≥ 0 (in the obstacle's coordinates).
    resolution : int
        Points per turn of a rounded part.
    """
    dims = list(dims)
    if o.shape == "sphere":
        return rounded_box(o.center[dims], o.center[dims], o.radius + depth, resolution)
    if o.shape == "box":
        return rounded_box(o.lower[dims], o.upper[dims], depth, resolution)
    if o.shape == "polytope":
        ring = grown_hull(polytope_vertices(o.G, o.h)[:, dims], depth, resolution)
        return np.vstack([ring, ring[:1]])
    raise ValueError(f"obstacle {o.name!r} of shape {o.shape!r} has no outline")


def extent(o, depth: float) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper corners (d,) of an obstacle grown by ``depth``."""
    if o.shape == "sphere":
        return o.center - o.radius - depth, o.center + o.radius + depth
    if o.shape == "polytope":
        v = polytope_vertices(o.G, o.h)
        return v.min(axis=0) - depth, v.max(axis=0) + depth
    return o.lower - depth, o.upper + depth
