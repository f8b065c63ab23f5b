"""Polytopes ``{z : G z ≤ h}``: their linear programs, the hull of points, the dual distance constraints.

Every LP over a polytope goes through :func:`_lp` (HiGHS): the Chebyshev ball (the largest ball
inside, whose radius says whether the polytope has an interior) and the support function (the
largest value of a linear function over it, infinite along a direction in which it is unbounded).
"""

from __future__ import annotations

import math
from itertools import combinations
from typing import Any

import casadi as ca
import numpy as np

#: One constraint block: an expression (column) and its lower and upper bounds.
Block = tuple[Any, np.ndarray, np.ndarray]


def _lp(c: np.ndarray, A: np.ndarray, b: np.ndarray, bounds: list[tuple[float | None, float | None]]):
    """``min cᵀx`` subject to ``A x ≤ b`` and the bounds, with HiGHS: scipy's ``OptimizeResult``."""
    from scipy.optimize import linprog  # not in Monte-Carlo workers, which never solve an LP

    return linprog(c, A_ub=A, b_ub=b, bounds=bounds, method="highs")


def chebyshev_ball(G: np.ndarray, h: np.ndarray, radius_cap: float | None = None) -> tuple[np.ndarray, float] | None:
    """The centre (d,) and radius of the largest ball in ``{z : G z ≤ h}``: ``max s`` with ``G z + s ‖G_i‖ ≤ h``.

    Parameters
    ----------
    G : ndarray, shape (m, d)
        Face normals, non-zero rows.
    h : ndarray, shape (m,)
    radius_cap : float, optional
        An upper bound on the radius, so that an unbounded polytope still gets a ball (of that radius).

    Returns
    -------
    (ndarray, float) or None
        The centre and the radius: ≤ 0 when the polytope is empty or has no interior (then minus how far
        the faces must move out for a point to satisfy them all); None when the LP has no solution
        (without ``radius_cap``, a polytope that holds arbitrarily large balls).
    """
    d = G.shape[1]
    res = _lp(np.r_[np.zeros(d), -1.0], np.c_[G, np.linalg.norm(G, axis=1)], h,
              [(None, None)] * d + [(None, radius_cap)])
    if res.status != 0:
        return None
    return res.x[:d], -res.fun


def support(G: np.ndarray, h: np.ndarray, direction: np.ndarray) -> tuple[float, np.ndarray | None]:
    """``max cᵀz`` over ``{z : G z ≤ h}`` for ``c = direction`` (d,), and a point (d,) where it is reached.

    Returns
    -------
    (float, ndarray or None)
        The value and the point; ``(inf, None)`` when the polytope is unbounded along ``direction``,
        ``(nan, None)`` when the LP has no solution otherwise (an empty polytope, or numerical trouble).
    """
    d = G.shape[1]
    res = _lp(-np.asarray(direction, float), G, h, [(None, None)] * d)
    if res.status == 3:
        return math.inf, None
    if res.status != 0:
        return math.nan, None
    return -res.fun, res.x


def dual_guess(G: np.ndarray, h: np.ndarray, z: np.ndarray) -> np.ndarray:
    """A feasible λ (m, k) of the dual distance formulation for points z (d, k).

    The unit multiplier ``e_i / ‖G_i‖`` of the face whose hyperplane is farthest
    from each point; it satisfies ``λ ≥ 0`` and ``‖Gᵀλ‖ = 1``.
    """
    norms = np.linalg.norm(G, axis=1)
    face = np.argmax((G @ z - h[:, None]) / norms[:, None], axis=0)
    lam = np.zeros((G.shape[0], z.shape[1]))
    lam[face, np.arange(z.shape[1])] = 1.0 / norms[face]
    return lam


def dual_distance_constraints(G: np.ndarray, h: np.ndarray, z: Any, margin: Any, lam: Any) -> list[Block]:
    """``dist(z, {z : G z ≤ h}) ≥ m`` at one node, exactly, with the multipliers ``lam`` (m,) ≥ 0.

    By duality, the distance of z to the polytope is ``max λᵀ(G z − h)`` over
    ``λ ≥ 0, ‖Gᵀλ‖ ≤ 1``; so the constraint holds iff some such λ has
    ``λᵀ(G z − h) ≥ m``. The bounds ``λ ≥ 0`` are the variables' own
    (simple bounds of the NLP), not constraints here.
    """
    normal = ca.mtimes(ca.DM(G.T), lam)
    slack = ca.mtimes(ca.DM(G), z) - ca.DM(h)
    return [(ca.sumsqr(normal), np.full(1, -np.inf), np.ones(1)),
            (ca.dot(lam, slack) - margin, np.zeros(1), np.full(1, np.inf))]


def face_sets(G: np.ndarray) -> list[tuple[int, ...]]:
    """Sets of at most d linearly independent rows of G (m, d): the candidate active sets."""
    m, d = G.shape
    return [a for size in range(1, d + 1) for a in combinations(range(m), size)
            if np.linalg.matrix_rank(G[list(a)]) == size]


class DegenerateHull(ValueError):
    """Vertices whose convex hull has no interior (too few, or all on one line or plane)."""


def hull_halfspaces(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The faces ``G z ≤ h`` of the convex hull of points, with outward unit normals.

    Parameters
    ----------
    vertices : ndarray, shape (k, d)
        Points in d coordinates (d ≥ 1); points inside the hull are allowed and ignored.

    Returns
    -------
    G : ndarray, shape (m, d)
        Outward unit normals, one row per face (coplanar facets of the triangulated hull merged),
        in lexicographic order.
    h : ndarray, shape (m,)
        Offsets: ``G_i z = h_i`` on face i.

    Raises
    ------
    DegenerateHull
        When the hull has no interior: fewer than d + 1 distinct points, or all of them on one
        hyperplane (a line in 2-D, a plane in 3-D).
    """
    from scipy.spatial import ConvexHull, QhullError

    points = np.asarray(vertices, float)
    k, d = points.shape
    spread = points - points.mean(axis=0)
    scale = max(1.0, float(np.abs(points).max()))
    rank = np.linalg.matrix_rank(spread, tol=1e-9 * scale) if k > 1 else 0
    if rank < d:
        flat = {0: "all at one point", 1: "all on one line", 2: "all in one plane"}.get(rank, f"in a {rank}-D subspace")
        raise DegenerateHull(f"the {k} vertices are {flat}: a polytope in {d}-D needs at least {d + 1} vertices "
                             f"not all on one {'line' if d == 2 else 'plane' if d == 3 else 'hyperplane'}")
    if d == 1:
        return np.array([[-1.0], [1.0]]), np.array([-points.min(), points.max()])
    try:
        equations = ConvexHull(points).equations  # rows (normal, offset): normal · z + offset <= 0 inside
    except QhullError as exc:
        raise DegenerateHull(f"the convex hull of the vertices cannot be formed: {str(exc).splitlines()[0]}") from None
    faces = np.unique(np.round(equations / np.linalg.norm(equations[:, :d], axis=1, keepdims=True), 10), axis=0)
    return faces[:, :d] + 0.0, 0.0 - faces[:, d]  # + 0.0: no negative zeros
