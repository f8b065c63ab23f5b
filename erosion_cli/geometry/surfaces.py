"""What a drawing needs of a solid obstacle in three coordinates: its surface and its point nearest to a point.

One function per set class, looked up by the class, so that the figures (report/scene.py) never ask
which shape an obstacle has.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .outlines import rounded_box
from .sets import Box, Polytope, Solid, Sphere


@dataclass(frozen=True)
class Surface:
    """The boundary of a solid in three coordinates: a grid of points, or a triangulated mesh.

    Attributes
    ----------
    grid : tuple of three ndarrays, each shape (a, b), or None
        X, Y and Z of a parametrised surface (as ``plot_surface`` takes them), for a ball or a box.
    vertices : ndarray, shape (v, 3), or None
    triangles : ndarray of int, shape (f, 3), or None
        The hull's vertices and its triangles (rows of vertex indices), for a polytope.
    """

    grid: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    vertices: np.ndarray | None = None
    triangles: np.ndarray | None = None


def _sphere_surface(o: Sphere) -> Surface:
    return Surface(grid=tuple(rounded_box(o.center, o.center, o.radius)))


def _box_surface(o: Box) -> Surface:
    return Surface(grid=tuple(rounded_box(o.lower, o.upper, 0.0)))


def _polytope_surface(o: Polytope) -> Surface:
    from scipy.spatial import ConvexHull

    points = o.vertices()
    return Surface(vertices=points, triangles=ConvexHull(points).simplices)


def _sphere_nearest(o: Sphere, z: np.ndarray) -> np.ndarray:
    away = z - o.center
    return o.center + o.radius * away / max(float(np.linalg.norm(away)), 1e-12)


def _box_nearest(o: Box, z: np.ndarray) -> np.ndarray:
    return np.clip(z, o.lower, o.upper)


def _polytope_nearest(o: Polytope, z: np.ndarray) -> np.ndarray:
    v = o.vertices()
    w = np.random.default_rng(0).dirichlet(np.ones(len(v)), size=4000) @ v
    samples = np.vstack([v, w])
    return samples[np.argmin(np.linalg.norm(samples - z, axis=1))]


_SURFACES = {Sphere: _sphere_surface, Box: _box_surface, Polytope: _polytope_surface}
_NEAREST = {Sphere: _sphere_nearest, Box: _box_nearest, Polytope: _polytope_nearest}


def surface(o: Solid) -> Surface:
    """The surface of a solid obstacle in three coordinates (a box or ball: a grid; a polytope: its hull's mesh)."""
    return _SURFACES[type(o)](o)


def nearest_point(o: Solid, z: np.ndarray) -> np.ndarray:
    """The point (d,) of the solid obstacle ``o`` nearest to the point z (d,).

    Exact for a ball and a box; for a polytope, the nearest of its vertices and 4000 points of its hull
    drawn with a fixed seed (a drawing's mark, not a distance).
    """
    return _NEAREST[type(o)](o, z)
