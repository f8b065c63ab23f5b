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
(``margin_groups``): its own axes, or both agents' positions for a separation,
and what it is in those coordinates (``convex_form``: a ball or half-spaces).
The obstacles with a body (sphere, box, polytope: ``solid``) also give their
bounding box, their Chebyshev centre and their outline grown by a depth
(:class:`Solid`), so that no caller needs to ask which shape a set has.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import casadi as ca
import numpy as np

from .halfspaces import Block, chebyshev_ball, dual_distance_constraints, dual_guess, face_sets
from .motion import Motion


@dataclass(frozen=True)
class ConvexForm:
    """A set in the coordinates ``z = C x`` of its selector: a ball or an intersection of half-spaces.

    Attributes
    ----------
    free_inside : bool
        Whether the free space is the inside of the set (the workspace) or its outside (an obstacle).
    center : ndarray, shape (d,), or None
    radius : float or None
        The ball ``‖z − center‖ ≤ radius``, for a ball.
    G : ndarray, shape (m, d), or None
    h : ndarray, shape (m,), or None
        The half-spaces ``G z ≤ h`` (rows as the set gives them, not normalised), for a polytope.
    """

    free_inside: bool
    center: np.ndarray | None = None
    radius: float | None = None
    G: np.ndarray | None = None
    h: np.ndarray | None = None


class ConstraintSet(Protocol):
    """What the optimiser, the dense check, the planner and Monte Carlo need of a set."""

    name: str
    axes: tuple[int, ...]
    shape: str
    #: Whether the set is an obstacle with a body (a :class:`Solid`): not a separation, not the workspace.
    solid: bool
    #: Where a point that breaks the set lies, and what the set grown by its depth is, in sentences:
    #: ``inside``/``inflated`` for what the plan keeps out of, ``outside``/``eroded`` for the workspace.
    breach: str
    grown: str

    def label(self, grown: str = "") -> str:
        """The set in a sentence (``obstacle 'a'``, ``the workspace``), ``grown`` (e.g. "inflated") if given."""

    def legend(self) -> str:
        """The set in a figure's legend: its name, ``workspace``, or ``<name> (separation)``."""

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

    def convex_form(self) -> ConvexForm:
        """The set in the coordinates of ``selector``: a ball or half-spaces, and which side is free."""


class Solid(ConstraintSet, Protocol):
    """An obstacle with a body (sphere, box, polytope): its box, its centre and its outline."""

    def bounding_box(self, depth: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper corners (d,) of the obstacle grown by ``depth`` ≥ 0 (its Minkowski sum with a ball)."""

    def chebyshev_centre(self) -> tuple[np.ndarray, float]:
        """The centre (d,) and the radius of the largest ball inside the obstacle."""

    def outline(self, dims: tuple[int, int], depth: float, resolution: int = 96) -> np.ndarray:
        """The shadow on two of its coordinates (``dims``, positions in ``axes``) of the obstacle grown by
        ``depth`` ≥ 0: a closed polygon (k, 2), ``resolution`` points per turn of a rounded part."""


def _unit_axes(axes: tuple[int, ...], n: int) -> np.ndarray:
    C = np.zeros((len(axes), n))
    C[np.arange(len(axes)), list(axes)] = 1.0
    return C


class _KeptOut:
    """The words of a set whose free space is its outside (an obstacle, a separation)."""

    breach = "inside"
    grown = "inflated"

    def label(self, grown: str = "") -> str:
        """``obstacle 'name'``, or ``the <grown> obstacle 'name'``."""
        return f"the {grown} obstacle {self.name!r}" if grown else f"obstacle {self.name!r}"

    def legend(self) -> str:
        """Its name."""
        return self.name


@dataclass(frozen=True)
class Sphere(_KeptOut):
    """A ball in coordinates ``axes`` (state indices)."""

    name: str
    axes: tuple[int, ...]
    center: np.ndarray
    radius: float
    motion: Motion | None = None
    shape = "sphere"
    solid = True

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

    def convex_form(self) -> ConvexForm:
        """The ball."""
        return ConvexForm(False, center=np.asarray(self.center, float), radius=float(self.radius))

    def bounding_box(self, depth: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """``centre ∓ (ρ + depth)``."""
        return self.center - self.radius - depth, self.center + self.radius + depth

    def chebyshev_centre(self) -> tuple[np.ndarray, float]:
        """Its centre and radius."""
        return np.asarray(self.center, float), float(self.radius)

    def outline(self, dims: tuple[int, int], depth: float, resolution: int = 96) -> np.ndarray:
        """A circle of radius ρ + depth: the shadow of a ball is a disk of the same radius."""
        from .outlines import rounded_box  # scipy: not in the Monte-Carlo workers

        dims = list(dims)
        return rounded_box(self.center[dims], self.center[dims], self.radius + depth, resolution)


@dataclass(frozen=True)
class Polytope(_KeptOut):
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
    solid = True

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
        for active in face_sets(G):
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

    def convex_form(self) -> ConvexForm:
        """Its half-spaces."""
        return ConvexForm(False, G=self.G, h=self.h)

    def vertices(self) -> np.ndarray:
        """Its vertices (v, d) (it is bounded, with an interior): the half-spaces intersected about its Chebyshev
        centre."""
        from scipy.spatial import HalfspaceIntersection  # not in the Monte-Carlo workers

        return HalfspaceIntersection(np.c_[self.G, -self.h], self.chebyshev_centre()[0]).intersections

    def bounding_box(self, depth: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """The box of its vertices, grown by ``depth``."""
        v = self.vertices()
        return v.min(axis=0) - depth, v.max(axis=0) + depth

    def chebyshev_centre(self) -> tuple[np.ndarray, float]:
        """The centre and radius of the largest ball inside (one linear program).

        Raises
        ------
        ValueError
            When the polytope has no interior, or holds arbitrarily large balls.
        """
        ball = chebyshev_ball(self.G, self.h)
        if ball is None or ball[1] <= 0:
            raise ValueError(f"polytope {self.name!r} has no interior or is unbounded: it has no Chebyshev centre")
        return ball

    def outline(self, dims: tuple[int, int], depth: float, resolution: int = 96) -> np.ndarray:
        """The grown convex hull of its projected vertices, closed."""
        from .outlines import grown_hull  # scipy: not in the Monte-Carlo workers

        ring = grown_hull(self.vertices()[:, list(dims)], depth, resolution)
        return np.vstack([ring, ring[:1]])


@dataclass(frozen=True)
class Box(_KeptOut):
    """An axis-aligned box in coordinates ``axes`` (state indices): a polytope with exact distance."""

    name: str
    axes: tuple[int, ...]
    lower: np.ndarray
    upper: np.ndarray
    motion: Motion | None = None
    shape = "box"
    solid = True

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

    def convex_form(self) -> ConvexForm:
        """Its half-spaces (:meth:`halfspaces`)."""
        G, h = self.halfspaces()
        return ConvexForm(False, G=G, h=h)

    def bounding_box(self, depth: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Its corners, moved out by ``depth``."""
        return self.lower - depth, self.upper + depth

    def chebyshev_centre(self) -> tuple[np.ndarray, float]:
        """The middle of the box and its smallest half-width."""
        return (self.lower + self.upper) / 2, float(np.min(self.upper - self.lower)) / 2

    def outline(self, dims: tuple[int, int], depth: float, resolution: int = 96) -> np.ndarray:
        """The rectangle of its two coordinates with corners rounded by ``depth``."""
        from .outlines import rounded_box  # scipy: not in the Monte-Carlo workers

        dims = list(dims)
        return rounded_box(self.lower[dims], self.upper[dims], depth, resolution)


@dataclass(frozen=True)
class PairSeparation(_KeptOut):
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
    solid = False

    def legend(self) -> str:
        """``<name> (separation)``."""
        return f"{self.name} (separation)"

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

    def convex_form(self) -> ConvexForm:
        """The ball ``‖p_i − p_j‖ < D``: radius ``D/√2`` about 0 in the coordinates ``(p_i − p_j)/√2``."""
        return ConvexForm(False, center=np.zeros(self.half), radius=self.distance_min / np.sqrt(2.0))


@dataclass(frozen=True)
class Workspace:
    """The box the state must stay in, in coordinates ``axes``; its free space is the inside."""

    axes: tuple[int, ...]
    lower: np.ndarray
    upper: np.ndarray
    name = "workspace"
    shape = "workspace"
    solid = False
    breach = "outside"
    grown = "eroded"

    def label(self, grown: str = "") -> str:
        """``the workspace``, or ``the <grown> workspace``."""
        return f"the {grown} workspace" if grown else "the workspace"

    def legend(self) -> str:
        """``workspace``."""
        return "workspace"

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

    def convex_form(self) -> ConvexForm:
        """Its faces ``[I; −I] z ≤ [upper; −lower]``, the free space inside."""
        d = len(self.axes)
        return ConvexForm(True, G=np.vstack([np.eye(d), -np.eye(d)]),
                          h=np.concatenate([np.asarray(self.upper, float), -np.asarray(self.lower, float)]))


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


def workspace_of(sets: list) -> Workspace | None:
    """The workspace among ``sets``, None if there is none."""
    return next((s for s in sets if isinstance(s, Workspace)), None)


def separation_indices(sets: list) -> tuple[int, ...]:
    """Indices of the pairwise separations among ``sets``."""
    return tuple(i for i, s in enumerate(sets) if isinstance(s, PairSeparation))


def every_set(obstacles: list[Obstacle], workspace: Workspace | None) -> list[ConstraintSet]:
    """Every set a plan keeps clear of: the obstacles and separations, then the workspace if there is one."""
    return [*obstacles, *([workspace] if workspace is not None else [])]
