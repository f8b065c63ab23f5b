"""The sets a plan must keep clear of: one protocol, a CasADi constraint and a numpy distance.

Every set lives in coordinates ``z = C x`` of the state (``selector(n)``) in
which its signed distance ``distance(z)`` is 1-Lipschitz, and that distance
is positive in the free space: outside an obstacle, inside the workspace.
The optimiser keeps ``distance(z_k) ≥ margin_k`` at every node, with the
margin the erosion depth plus the motion between nodes (see
:mod:`erosion_cli.ocp.clearance`):

* sphere with centre a and radius ρ: ``‖z − a‖² ≥ (ρ + m)²`` (exact);
* polytope ``{z : G z ≤ h}`` (a box is one): ``dist(z, O) ≥ m`` holds iff some
  ``λ ≥ 0`` has ``‖Gᵀλ‖ ≤ 1`` and ``λᵀ(G z − h) ≥ m`` (the dual distance
  formulation, exact, one λ per node);
* separation of two agents: ``‖p_i − p_j‖ ≥ D + √2 m`` (its distance is
  ``(‖p_i − p_j‖ − D)/√2`` in the combined coordinates, 1-Lipschitz);
* workspace box: ``lower + m ≤ z ≤ upper − m`` (its distance is the distance
  to the nearest face, positive inside).

Each set also says which coordinate groups carry its motion between nodes
(``margin_groups``): its own axes, or both agents' positions for a separation.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations
from typing import Any, Protocol

import casadi as ca
import numpy as np

from .motion import Motion

#: One constraint block: an expression (column) and its lower and upper bounds.
Block = tuple[Any, np.ndarray, np.ndarray]


class ConstraintSet(Protocol):
    """What the optimiser, the dense check, the planner and Monte Carlo need of a set."""

    name: str
    axes: tuple[int, ...]
    shape: str

    def selector(self, n: int) -> np.ndarray:
        """The matrix C (d, n) of the coordinates in which ``distance`` is 1-Lipschitz."""

    def distance(self, z: np.ndarray, t: np.ndarray | None = None) -> np.ndarray:
        """Signed distance (k,) of points z (d, k) at times t (k,), in the state at ``axes``; positive in the free space.

        A set with a motion needs the times (its position depends on them); a fixed set ignores them.
        """

    def margin_groups(self) -> tuple[tuple[tuple[int, ...], float], ...]:
        """``(axes, weight)`` pairs: the between-node margin of the set is Σ weight · margin(axes)."""

    def dual_size(self) -> int:
        """Number of auxiliary variables per node (the dual multipliers of a polytope, all ≥ 0)."""

    def constraints(self, z: Any, margin: Any, dual: Any) -> list[Block]:
        """CasADi constraints for ``distance(z) ≥ margin`` at one node (z a column of the state at ``axes``)."""

    def dual_guess(self, z: np.ndarray) -> np.ndarray:
        """Auxiliary variables (dual_size, k) for points z (d, k), feasible for the constraint's own part."""

    def attributes(self) -> dict:
        """What the result file stores to rebuild the set."""


def _unit_axes(axes: tuple[int, ...], n: int) -> np.ndarray:
    C = np.zeros((len(axes), n))
    C[np.arange(len(axes)), list(axes)] = 1.0
    return C


@dataclass(frozen=True)
class Sphere:
    """A ball in coordinates ``axes`` (state indices)."""

    name: str
    axes: tuple[int, ...]
    center: np.ndarray
    radius: float
    motion: Motion | None = None
    shape = "sphere"

    def selector(self, n: int) -> np.ndarray:
        """The state coordinates ``axes``."""
        return _unit_axes(self.axes, n)

    def distance(self, z: np.ndarray, t: np.ndarray | None = None) -> np.ndarray:
        """Signed distance of points z (d, k) at times t (k,) to the ball: negative inside."""
        return np.linalg.norm(relative(self, z, t) - self.center[:, None], axis=0) - self.radius

    def at(self, t: float) -> "Sphere":
        """The ball where it is at time t, without motion."""
        return Sphere(self.name, self.axes, self.center + offset_at(self, t), self.radius)

    def margin_groups(self) -> tuple[tuple[tuple[int, ...], float], ...]:
        """Its own axes."""
        return ((self.axes, 1.0),)

    def dual_size(self) -> int:
        """No auxiliary variables."""
        return 0

    def constraints(self, z: Any, margin: Any, dual: Any) -> list[Block]:
        """``‖z − a‖² − (ρ + m)² ≥ 0``."""
        diff = z - ca.DM(self.center)
        return [(ca.sumsqr(diff) - (self.radius + margin) ** 2, np.zeros(1), np.full(1, np.inf))]

    def dual_guess(self, z: np.ndarray) -> np.ndarray:
        """Nothing to guess."""
        return np.zeros((0, z.shape[1]))

    def attributes(self) -> dict:
        """HDF5 attributes."""
        return {"center": self.center, "radius": self.radius, **motion_attributes(self)}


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


def _face_sets(G: np.ndarray) -> list[tuple[int, ...]]:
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


@dataclass(frozen=True)
class Polytope:
    """A convex polytope ``{z : G z ≤ h}`` in coordinates ``axes`` (state indices).

    Attributes
    ----------
    G : ndarray, shape (m, d)
    h : ndarray, shape (m,)
    """

    name: str
    axes: tuple[int, ...]
    G: np.ndarray
    h: np.ndarray
    motion: Motion | None = None
    shape = "polytope"

    def selector(self, n: int) -> np.ndarray:
        """The state coordinates ``axes``."""
        return _unit_axes(self.axes, n)

    def halfspaces(self) -> tuple[np.ndarray, np.ndarray]:
        """``(G, h)``."""
        return self.G, self.h

    def at(self, t: float) -> "Polytope":
        """The polytope where it is at time t, without motion: ``{z : G (z − o) ≤ h}``."""
        return Polytope(self.name, self.axes, self.G, self.h + self.G @ offset_at(self, t))

    def distance(self, z: np.ndarray, t: np.ndarray | None = None) -> np.ndarray:
        """Signed Euclidean distance of points z (d, k) at times t (k,): negative inside (minus the depth).

        Inside, the depth is ``min_i (h_i − G_i z)/‖G_i‖``. Outside, the nearest
        point lies on a face of some dimension, the affine set where at most d
        independent constraints are active: every such set is tried (projection
        of z onto it), and the nearest feasible projection is the distance.
        """
        G, h = self.G, self.h
        z = relative(self, z, t)
        norms = np.linalg.norm(G, axis=1)
        signed = np.max((G @ z - h[:, None]) / norms[:, None], axis=0)
        outside = signed > 0
        if not outside.any():
            return signed
        zo = z[:, outside]
        best = np.full(zo.shape[1], np.inf)
        tol = 1e-9 * max(1.0, float(np.abs(h).max()))
        for active in _face_sets(G):
            Ga = G[list(active)]
            y = zo - Ga.T @ np.linalg.solve(Ga @ Ga.T, Ga @ zo - h[list(active), None])
            feasible = np.all(G @ y <= h[:, None] + tol, axis=0)
            dist = np.linalg.norm(zo - y, axis=0)
            best = np.where(feasible & (dist < best), dist, best)
        out = signed.copy()
        out[outside] = best
        return out

    def margin_groups(self) -> tuple[tuple[tuple[int, ...], float], ...]:
        """Its own axes."""
        return ((self.axes, 1.0),)

    def dual_size(self) -> int:
        """One multiplier per face."""
        return self.G.shape[0]

    def constraints(self, z: Any, margin: Any, dual: Any) -> list[Block]:
        """Exact dual distance constraints at one node."""
        return dual_distance_constraints(self.G, self.h, z, margin, dual)

    def dual_guess(self, z: np.ndarray) -> np.ndarray:
        """Initial multipliers (m, k) for points z (d, k)."""
        return dual_guess(self.G, self.h, z)

    def attributes(self) -> dict:
        """HDF5 attributes."""
        return {"G": self.G, "h": self.h, **motion_attributes(self)}


@dataclass(frozen=True)
class Box:
    """An axis-aligned box in coordinates ``axes`` (state indices): a polytope with exact distance."""

    name: str
    axes: tuple[int, ...]
    lower: np.ndarray
    upper: np.ndarray
    motion: Motion | None = None
    shape = "box"

    def selector(self, n: int) -> np.ndarray:
        """The state coordinates ``axes``."""
        return _unit_axes(self.axes, n)

    def at(self, t: float) -> "Box":
        """The box where it is at time t, without motion."""
        o = offset_at(self, t)
        return Box(self.name, self.axes, self.lower + o, self.upper + o)

    def distance(self, z: np.ndarray, t: np.ndarray | None = None) -> np.ndarray:
        """Signed distance of points z (d, k) at times t (k,) to the box: negative inside (minus the depth)."""
        z = relative(self, z, t)
        below = self.lower[:, None] - z
        above = z - self.upper[:, None]
        outside = np.linalg.norm(np.maximum(np.maximum(below, above), 0.0), axis=0)
        inside = np.minimum(np.max(np.maximum(below, above), axis=0), 0.0)
        return outside + inside

    def halfspaces(self) -> tuple[np.ndarray, np.ndarray]:
        """``(G, h)`` with the box = ``{z : G z ≤ h}``; G is (2d, d)."""
        d = len(self.axes)
        G = np.vstack([np.eye(d), -np.eye(d)])
        return G, np.concatenate([self.upper, -self.lower])

    def margin_groups(self) -> tuple[tuple[tuple[int, ...], float], ...]:
        """Its own axes."""
        return ((self.axes, 1.0),)

    def dual_size(self) -> int:
        """One multiplier per face."""
        return 2 * len(self.axes)

    def constraints(self, z: Any, margin: Any, dual: Any) -> list[Block]:
        """Exact dual distance constraints at one node."""
        return dual_distance_constraints(*self.halfspaces(), z, margin, dual)

    def dual_guess(self, z: np.ndarray) -> np.ndarray:
        """Initial multipliers (2d, k) for points z (d, k)."""
        return dual_guess(*self.halfspaces(), z)

    def attributes(self) -> dict:
        """HDF5 attributes."""
        return {"lower": self.lower, "upper": self.upper, **motion_attributes(self)}


@dataclass(frozen=True)
class PairSeparation:
    """Two agents kept ``distance_min`` apart: ``‖p_i − p_j‖ ≥ distance_min``.

    It behaves as an obstacle in the combined coordinates ``axes = axes_i + axes_j``
    (z = (p_i, p_j)) with the signed distance ``(‖p_i − p_j‖ − distance_min)/√2``,
    which is 1-Lipschitz in z like a true distance, so the erosion machinery
    applies unchanged: its erosion scale is the tube's extent along
    ``(p_i − p_j)/√2``, i.e. ``sqrt(λmax(C P⁻¹ Cᵀ))/√2`` with C selecting p_i − p_j.
    Between nodes ``p_i − p_j`` moves by at most the sum of the two agents'
    motions, so its margin is ``(m_i + m_j)/√2`` in these coordinates.
    """

    name: str
    axes: tuple[int, ...]
    distance_min: float
    shape = "separation"

    @property
    def half(self) -> int:
        """Coordinates per agent."""
        return len(self.axes) // 2

    def selector(self, n: int) -> np.ndarray:
        """``(C_i − C_j)/√2`` (d, n): the coordinates in which ``distance`` is 1-Lipschitz."""
        d = self.half
        C = np.zeros((d, n))
        C[np.arange(d), list(self.axes[:d])] = 1.0
        C[np.arange(d), list(self.axes[d:])] -= 1.0
        return C / np.sqrt(2.0)

    def distance(self, z: np.ndarray, t: np.ndarray | None = None) -> np.ndarray:
        """``(‖p_i − p_j‖ − distance)/√2`` for combined points z (2d, k); negative when too close."""
        d = self.half
        return (np.linalg.norm(z[:d] - z[d:], axis=0) - self.distance_min) / np.sqrt(2.0)

    def margin_groups(self) -> tuple[tuple[tuple[int, ...], float], ...]:
        """Each agent's positions, weighted 1/√2."""
        d = self.half
        return ((self.axes[:d], 1.0 / np.sqrt(2.0)), (self.axes[d:], 1.0 / np.sqrt(2.0)))

    def dual_size(self) -> int:
        """No auxiliary variables."""
        return 0

    def constraints(self, z: Any, margin: Any, dual: Any) -> list[Block]:
        """``‖p_i − p_j‖² − (distance + √2 m)² ≥ 0``."""
        d = self.half
        diff = z[:d] - z[d:]
        return [(ca.sumsqr(diff) - (self.distance_min + np.sqrt(2.0) * margin) ** 2, np.zeros(1),
                 np.full(1, np.inf))]

    def dual_guess(self, z: np.ndarray) -> np.ndarray:
        """Nothing to guess."""
        return np.zeros((0, z.shape[1]))

    def attributes(self) -> dict:
        """HDF5 attributes."""
        return {"distance": self.distance_min}


@dataclass(frozen=True)
class Workspace:
    """The box the state must stay in, in coordinates ``axes``; its free space is the inside."""

    axes: tuple[int, ...]
    lower: np.ndarray
    upper: np.ndarray
    name = "workspace"
    shape = "workspace"

    def selector(self, n: int) -> np.ndarray:
        """The state coordinates ``axes``."""
        return _unit_axes(self.axes, n)

    def distance(self, z: np.ndarray, t: np.ndarray | None = None) -> np.ndarray:
        """Distance of points z (d, k) to the workspace boundary, negative outside (it does not move)."""
        return np.minimum(z - self.lower[:, None], self.upper[:, None] - z).min(axis=0)

    def margin_groups(self) -> tuple[tuple[tuple[int, ...], float], ...]:
        """Its own axes."""
        return ((self.axes, 1.0),)

    def dual_size(self) -> int:
        """No auxiliary variables."""
        return 0

    def constraints(self, z: Any, margin: Any, dual: Any) -> list[Block]:
        """``lower + m ≤ z ≤ upper − m``, one row per face pair."""
        d = len(self.axes)
        return [(z - margin, self.lower, np.full(d, np.inf)), (z + margin, np.full(d, -np.inf), self.upper)]

    def dual_guess(self, z: np.ndarray) -> np.ndarray:
        """Nothing to guess."""
        return np.zeros((0, z.shape[1]))

    def attributes(self) -> dict:
        """HDF5 attributes."""
        return {"lower": self.lower, "upper": self.upper}


Obstacle = Sphere | Box | Polytope | PairSeparation


def moves(s: object) -> bool:
    """Whether a set has a motion (an obstacle with known motion, docs/theory.md §14)."""
    return getattr(s, "motion", None) is not None


def offset_at(s: object, t: float) -> np.ndarray:
    """The translation (d,) of a set at time t (zeros for a fixed set)."""
    if not moves(s):
        return np.zeros(len(s.axes))
    return s.motion.offset(float(t))[:, 0]


def relative(s: object, z: np.ndarray, t: np.ndarray | None) -> np.ndarray:
    """Points z (d, k) in the frame of a set that moves, ``z − o(t)``; z itself for a fixed set.

    Raises
    ------
    ValueError
        For a set that moves and no times: its distance depends on them.
    """
    if not moves(s):
        return z
    if t is None:
        raise ValueError(f"obstacle {s.name!r} moves: its distance needs the times of the points")
    t = np.broadcast_to(np.asarray(t, float), (z.shape[1],))
    return z - s.motion.offset(t)


def motion_attributes(s: object) -> dict:
    """The HDF5 attributes of a set's motion (none for a fixed set)."""
    return s.motion.attributes() if moves(s) else {}


def every_set(obstacles: list[Obstacle], workspace: Workspace | None) -> list[ConstraintSet]:
    """Every set a plan keeps clear of: the obstacles and separations, then the workspace if there is one."""
    return [*obstacles, *([workspace] if workspace is not None else [])]
