"""Obstacles and the workspace: one description, a CasADi constraint and a numpy test.

Obstacles live in a subset of the state coordinates (their ``axes``). The
optimiser keeps the nominal state at a distance of at least the erosion depth
``d_k`` from every obstacle at every node:

* sphere with centre a and radius ρ: ``‖z − a‖² ≥ (ρ + d)²`` (exact);
* box ``{z : lower ≤ z ≤ upper}``, written ``G z ≤ h``: ``dist(z, box) ≥ d`` holds
  iff some ``λ ≥ 0`` has ``‖Gᵀλ‖ ≤ 1`` and ``λᵀ(G z − h) ≥ d`` (the dual
  distance formulation, exact, one λ per node);
* workspace box: ``lower + d ≤ z ≤ upper − d``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .scenario import BoxObstacle, Scenario, SphereObstacle


@dataclass(frozen=True)
class Sphere:
    """A ball in coordinates ``axes`` (state indices)."""

    name: str
    axes: tuple[int, ...]
    center: np.ndarray
    radius: float
    shape = "sphere"

    def distance(self, z: np.ndarray) -> np.ndarray:
        """Signed distance of points z (d, k) to the ball: negative inside."""
        return np.linalg.norm(z - self.center[:, None], axis=0) - self.radius

    def add_constraints(self, opti: ca.Opti, Z: ca.MX, depth: ca.MX) -> None:
        """``‖z_k − a‖² ≥ (ρ + d_k)²`` for every column of Z (d, N+1)."""
        diff = Z - ca.repmat(ca.DM(self.center), 1, Z.shape[1])
        opti.subject_to(ca.sum1(diff * diff) >= (self.radius + depth) ** 2)

    def attributes(self) -> dict:
        """HDF5 attributes."""
        return {"center": self.center, "radius": self.radius}


@dataclass(frozen=True)
class Box:
    """An axis-aligned box in coordinates ``axes`` (state indices)."""

    name: str
    axes: tuple[int, ...]
    lower: np.ndarray
    upper: np.ndarray
    shape = "box"

    def distance(self, z: np.ndarray) -> np.ndarray:
        """Signed distance of points z (d, k) to the box: negative inside (minus the depth)."""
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

    def dual_guess(self, z: np.ndarray) -> np.ndarray:
        """A feasible-looking λ (2d, k) for points z (d, k): the outward unit normal split by sign."""
        G, h = self.halfspaces()
        below = self.lower[:, None] - z
        above = z - self.upper[:, None]
        w = np.maximum(above, 0.0) - np.maximum(below, 0.0)
        norm = np.linalg.norm(w, axis=0)
        inside = norm == 0
        if inside.any():
            # Inside: push out through the nearest face.
            slack = h[:, None] - G @ z[:, inside]
            face = np.argmin(slack, axis=0)
            lam_in = np.zeros((G.shape[0], int(inside.sum())))
            lam_in[face, np.arange(face.size)] = 1.0
        lam = np.vstack([np.maximum(w, 0.0), np.maximum(-w, 0.0)]) / np.where(norm > 0, norm, 1.0)
        if inside.any():
            lam[:, inside] = lam_in
        return lam

    def add_constraints(self, opti: ca.Opti, Z: ca.MX, depth: ca.MX) -> ca.MX:
        """Dual distance constraints for every column of Z (d, N+1); returns the λ variable."""
        G, h = self.halfspaces()
        lam = opti.variable(G.shape[0], Z.shape[1])
        opti.subject_to(ca.vec(lam) >= 0)
        normal = ca.mtimes(ca.DM(G.T), lam)
        opti.subject_to(ca.sum1(normal * normal) <= 1)
        slack = ca.mtimes(ca.DM(G), Z) - ca.repmat(ca.DM(h), 1, Z.shape[1])
        opti.subject_to(ca.sum1(lam * slack) >= depth)
        return lam

    def attributes(self) -> dict:
        """HDF5 attributes."""
        return {"lower": self.lower, "upper": self.upper}


Obstacle = Sphere | Box


@dataclass(frozen=True)
class Workspace:
    """The box the state must stay in, in coordinates ``axes``."""

    axes: tuple[int, ...]
    lower: np.ndarray
    upper: np.ndarray

    def clearance(self, z: np.ndarray) -> np.ndarray:
        """Distance of points z (d, k) to the workspace boundary, negative outside."""
        return np.minimum(z - self.lower[:, None], self.upper[:, None] - z).min(axis=0)

    def add_constraints(self, opti: ca.Opti, Z: ca.MX, depth: ca.MX) -> None:
        """``lower + d_k ≤ z_k ≤ upper − d_k`` for every column of Z."""
        k = Z.shape[1]
        d = ca.repmat(depth, Z.shape[0], 1)
        # Opti reads an inequality between non-vector matrices as a matrix inequality: vectorise.
        opti.subject_to(ca.vec(Z - ca.repmat(ca.DM(self.lower), 1, k) - d) >= 0)
        opti.subject_to(ca.vec(ca.repmat(ca.DM(self.upper), 1, k) - Z - d) >= 0)


def build_obstacles(s: Scenario, state_names: tuple[str, ...]) -> list[Obstacle]:
    """Obstacles of a validated scenario, with axes as state indices."""
    out: list[Obstacle] = []
    for o in s.obstacles:
        axes = tuple(state_names.index(a) for a in o.axes)
        if isinstance(o, SphereObstacle):
            out.append(Sphere(o.name, axes, np.asarray(o.center, float), float(o.radius)))
        elif isinstance(o, BoxObstacle):
            out.append(Box(o.name, axes, np.asarray(o.lower, float), np.asarray(o.upper, float)))
    return out


def build_workspace(s: Scenario, state_names: tuple[str, ...]) -> Workspace | None:
    """Workspace of a validated scenario, or None."""
    if s.workspace is None:
        return None
    w = s.workspace
    return Workspace(tuple(state_names.index(a) for a in w.axes), np.asarray(w.lower, float), np.asarray(w.upper, float))
