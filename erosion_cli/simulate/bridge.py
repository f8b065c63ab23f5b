"""Crossings between Monte-Carlo grid points (docs/theory.md §8).

``erosion validate`` checks collisions and tube exits at the fine-grid times
only. Between two grid times ``Δ`` apart, a path of ``dX = f dt + g dW``
conditioned on its two grid values is, to leading order in ``Δ``, a Brownian
bridge with covariance rate ``g gᵀ``: exactly so for the Euler–Maruyama chain
with the drift frozen over the step, up to terms of relative order ``Δ`` for
the exact Ornstein–Uhlenbeck sampler. Along a unit direction ``ν`` (in the
coordinates ``z = C x`` of a set) a 1-D Brownian bridge with variance rate
``σ_ν² = νᵀ C g gᵀ Cᵀ ν`` that starts at distance ``a > 0`` and ends at distance
``b > 0`` from a line crosses it within ``Δ`` with probability

    p = exp(−2 a b / (σ_ν² Δ)).

The events a grid-only check misses are estimated with it:

* obstacle ball (a sphere; a separation is the ball ``‖p_i − p_j‖ < D`` in
  difference coordinates): the ball lies beyond its tangent plane at the point
  nearest to the step's midpoint, so that plane's ``p`` is an upper estimate;
* obstacle polytope (a box is one): the polytope lies beyond the plane of every
  face, so the smallest face ``p`` is an upper estimate;
* workspace box (the path must stay inside): the sum over its faces (Boole);
* tube ball ``‖y‖ ≤ r_P(t)`` (inside; metric coordinates): the tangent plane at
  the point nearest to the midpoint, distances measured radially: an estimate.

An obstacle that moves (a translation ``o(t)``, linear within a step unless a
breakpoint falls inside it) is met in its own frame: ``C X − o(t)`` given its two
grid values is the same bridge shifted by a linear function of time, which is a
bridge between the shifted ends, so the estimates above apply to the ends
``C X_0 − o(t_0)`` and ``C X_1 − o(t_1)``.

These are estimates under the bridge approximation, not bounds of the
simulated process; the report labels them so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.sets import Box, ConstraintSet, PairSeparation, Polytope, Sphere, Workspace
from ..geometry.motion import Motion

OUTSIDE_BALL = "outside-ball"
OUTSIDE_POLYTOPE = "outside-polytope"
INSIDE_BOX = "inside-box"


def halfspace_crossing(a: np.ndarray, b: np.ndarray, var: np.ndarray, dt: float) -> np.ndarray:
    """Probability that a Brownian bridge crosses a line within ``dt``.

    Parameters
    ----------
    a, b : ndarray
        Signed distances of the bridge's two ends from the line, positive on
        the allowed side (units of the coordinate).
    var : ndarray or float
        Variance rate of the bridge across the line, units² / s.
    dt : float
        Duration of the bridge, seconds.

    Returns
    -------
    ndarray
        ``exp(−2ab/(var dt))`` where both ends are on the allowed side, 1 where
        either is not (the grid check sees that end), 0 where ``var = 0``.
    """
    a, b = np.broadcast_arrays(np.asarray(a, float), np.asarray(b, float))
    var = np.broadcast_to(np.asarray(var, float), a.shape)
    allowed = (a > 0.0) & (b > 0.0)
    exponent = np.full(a.shape, -np.inf)
    noisy = allowed & (var > 0.0)
    exponent[noisy] = -2.0 * a[noisy] * b[noisy] / (var[noisy] * dt)
    return np.where(allowed, np.exp(exponent), 1.0)


def _unit(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """Columns of v (d, k) scaled to unit length; ``fallback`` columns where v vanishes."""
    norm = np.linalg.norm(v, axis=0)
    small = norm == 0.0
    if small.any():
        v = np.where(small, fallback, v)
        norm = np.linalg.norm(v, axis=0)
    return v / np.where(norm == 0.0, 1.0, norm)


def ball_crossing(Z0: np.ndarray, Z1: np.ndarray, center: np.ndarray, radius: float, S: np.ndarray,
                  dt: float) -> np.ndarray:
    """Tangent-plane crossing estimate (k,) of a forbidden ball for steps from Z0 to Z1 (d, k) each.

    The plane touches the ball (centre ``center``, radius ``radius``) at the
    point nearest to each step's midpoint; ``S`` (d, d) is the covariance rate of z.
    """
    c = np.asarray(center, float).reshape(-1, 1)
    nu = _unit(0.5 * (Z0 + Z1) - c, np.eye(Z0.shape[0])[:, :1])
    var = np.einsum("ik,ij,jk->k", nu, S, nu)
    a = np.einsum("ik,ik->k", nu, Z0 - c) - radius
    b = np.einsum("ik,ik->k", nu, Z1 - c) - radius
    return halfspace_crossing(a, b, var, dt)


@dataclass(frozen=True)
class BridgeSet:
    """A set of the grid checks, as the crossing estimate sees it, in coordinates ``z = C x``.

    Attributes
    ----------
    kind : {'outside-ball', 'outside-polytope', 'inside-box'}
    C : ndarray, shape (d, n)
        Coordinates of the set.
    S : ndarray, shape (d, d)
        Covariance rate ``C g gᵀ Cᵀ`` of z, units² / s.
    center : ndarray, shape (d,)
        Ball centre (outside-ball).
    radius : float
        Ball radius (outside-ball).
    G, h : ndarray, shapes (m, d), (m,)
        Faces ``G z ≤ h`` with unit rows (outside-polytope), or the faces of the
        box ``G z ≤ h`` that must hold (inside-box).
    motion : Motion or None
        The set's translation ``o(t)`` when it moves.
    """

    kind: str
    C: np.ndarray
    S: np.ndarray
    center: np.ndarray | None = None
    radius: float = 0.0
    G: np.ndarray | None = None
    h: np.ndarray | None = None
    motion: Motion | None = None

    @property
    def sigma_max(self) -> float:
        """Largest standard deviation rate of z in any direction, units / sqrt(s)."""
        return float(np.sqrt(max(np.linalg.eigvalsh(self.S).max(), 0.0)))

    def crossing(self, X0: np.ndarray, X1: np.ndarray, dt: float, t0: np.ndarray | None = None,
                 t1: np.ndarray | None = None) -> np.ndarray:
        """Estimated probability (k,) that the step from states X0 to X1 (n, k) enters the forbidden side.

        ``t0``, ``t1`` (k,): the times of the two ends, needed when the set moves.
        """
        Z0, Z1 = self.C @ X0, self.C @ X1
        if self.motion is not None:
            Z0, Z1 = Z0 - self.motion.offset(t0), Z1 - self.motion.offset(t1)
        if self.kind == OUTSIDE_BALL:
            return ball_crossing(Z0, Z1, self.center, self.radius, self.S, dt)
        var = np.einsum("fi,ij,fj->f", self.G, self.S, self.G)[:, None]
        a, b = self.h[:, None] - self.G @ Z0, self.h[:, None] - self.G @ Z1  # > 0 on the polytope's side
        if self.kind == OUTSIDE_POLYTOPE:
            return halfspace_crossing(-a, -b, var, dt).min(axis=0)
        return halfspace_crossing(a, b, var, dt).sum(axis=0)


def _unit_faces(G: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    norms = np.linalg.norm(G, axis=1)
    return G / norms[:, None], h / norms


def bridge_sets(sets: list[ConstraintSet], noise: np.ndarray) -> list[BridgeSet]:
    """The obstacles and the workspace as :class:`BridgeSet`, with the diffusion matrix ``noise`` (n, m)."""
    n = noise.shape[0]
    gg = noise @ noise.T
    out = []
    for o in sets:
        C = o.selector(n)
        S = C @ gg @ C.T
        if isinstance(o, Workspace):
            d = len(o.axes)
            G = np.vstack([np.eye(d), -np.eye(d)])
            h = np.concatenate([np.asarray(o.upper, float), -np.asarray(o.lower, float)])
            out.append(BridgeSet(INSIDE_BOX, C, S, G=G, h=h))
        elif isinstance(o, Sphere):
            out.append(BridgeSet(OUTSIDE_BALL, C, S, center=np.asarray(o.center, float), radius=float(o.radius),
                                 motion=o.motion))
        elif isinstance(o, PairSeparation):
            # C gives (p_i − p_j)/√2, in which the forbidden set is the ball of radius D/√2 about 0.
            out.append(BridgeSet(OUTSIDE_BALL, C, S, center=np.zeros(C.shape[0]),
                                 radius=o.distance_min / np.sqrt(2.0)))
        elif isinstance(o, (Box, Polytope)):
            G, h = _unit_faces(*o.halfspaces())
            out.append(BridgeSet(OUTSIDE_POLYTOPE, C, S, G=G, h=h, motion=o.motion))
        else:
            raise TypeError(f"no crossing estimate for {type(o).__name__}")
    return out


def tube_crossing(Y0: np.ndarray, Y1: np.ndarray, r0: np.ndarray | float, r1: np.ndarray | float,
                  S: np.ndarray, dt: float) -> np.ndarray:
    """Estimated probability (k,) that a step from Y0 to Y1 (n, k) leaves the ball ``‖y‖ ≤ r`` between them.

    ``r0``, ``r1``: the radius at the two ends; ``S`` (n, n): covariance rate of y.
    """
    n = Y0.shape[0]
    nu = _unit(0.5 * (Y0 + Y1), np.eye(n)[:, :1])
    var = np.einsum("ik,ij,jk->k", nu, S, nu)
    a = r0 - np.linalg.norm(Y0, axis=0)
    b = r1 - np.linalg.norm(Y1, axis=0)
    return halfspace_crossing(a, b, var, dt)
