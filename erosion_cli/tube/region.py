"""Where a sampled or certified contraction rate holds: a box of states, inputs and tracking errors.

The rate bounds the matrix measure of the closed-loop Jacobian ``J(x, u, x_ref)``
over the points ``z = (x, u, e)``, ``e = x_ref − x``, of a box. The optimiser
keeps the tube inside it (:mod:`erosion_cli.ocp.transcription`); the certified
rate's branch and bound splits it (:mod:`erosion_cli.tube.certify`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np


@dataclass(frozen=True)
class Region:
    """A box of ``z = (x, u, e)``: states (n), feed-forward inputs (p), tracking errors ``x_ref − x`` (n).

    Attributes
    ----------
    lower, upper : ndarray, shape (2n + p,)
        Corners; the error part is 0 when the law does not read the reference.
    n, p : int
    has_error : bool
        Whether the tracking-error box is part of the region (the law reads the reference).
    speed : ndarray, shape (n,), or None
        A bound on ``|ẋ_i|`` over the region, once computed (:func:`erosion_cli.ocp.clearance.region_bounds`):
        the nominal moves at most ``speed·h/2`` from the nearer node.
    acceleration : ndarray, shape (n,), or None
        A bound on ``|ẍ_i|`` over the region (u and x_ref held), once computed: between two nodes each
        component lies within ``acceleration·h²/8`` of their linear interpolation.
    """

    lower: np.ndarray
    upper: np.ndarray
    n: int
    p: int
    has_error: bool = True
    speed: np.ndarray | None = None
    acceleration: np.ndarray | None = None

    @classmethod
    def of_boxes(cls, state: tuple[np.ndarray, np.ndarray], inputs: tuple[np.ndarray, np.ndarray],
                 error: tuple[np.ndarray, np.ndarray] | None) -> "Region":
        """The region of a state box, an input box and a tracking-error box (None: the error is 0)."""
        n, p = len(state[0]), len(inputs[0])
        e_lo, e_hi = error if error is not None else (np.zeros(n), np.zeros(n))
        return cls(np.concatenate([state[0], inputs[0], e_lo]).astype(float),
                   np.concatenate([state[1], inputs[1], e_hi]).astype(float), n, p, error is not None)

    def with_motion(self, speed: np.ndarray, acceleration: np.ndarray) -> "Region":
        """The same region with its speed and acceleration bounds."""
        return replace(self, speed=np.asarray(speed, float), acceleration=np.asarray(acceleration, float))

    @property
    def state_lower(self) -> np.ndarray:
        return self.lower[:self.n]

    @property
    def state_upper(self) -> np.ndarray:
        return self.upper[:self.n]

    @property
    def input_lower(self) -> np.ndarray:
        return self.lower[self.n:self.n + self.p]

    @property
    def input_upper(self) -> np.ndarray:
        return self.upper[self.n:self.n + self.p]

    @property
    def error_lower(self) -> np.ndarray | None:
        """Lower corner of the tracking-error box, or None without one."""
        return self.lower[self.n + self.p:] if self.has_error else None

    @property
    def error_upper(self) -> np.ndarray | None:
        """Upper corner of the tracking-error box, or None without one."""
        return self.upper[self.n + self.p:] if self.has_error else None

    def sample(self, rng: np.random.Generator, k: int) -> np.ndarray:
        """``k`` uniform points (k, 2n + p): states, then inputs, then errors, each drawn as (size, k)."""
        parts = []
        for a, b in ((0, self.n), (self.n, self.n + self.p), (self.n + self.p, 2 * self.n + self.p)):
            lo, hi = self.lower[a:b], self.upper[a:b]
            parts.append(lo[:, None] + (hi - lo)[:, None] * rng.random((b - a, k)))
        return np.vstack(parts).T

    def split(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(x, u, x_ref)`` as columns (n, k), (p, k), (n, k) of points z (k, 2n + p)."""
        n, p = self.n, self.p
        x = z[:, :n].T
        return x, z[:, n:n + p].T, x + z[:, n + p:].T

    def details(self) -> dict:
        """The boxes as result-file attributes."""
        out = {"region_state_lower": list(self.state_lower), "region_state_upper": list(self.state_upper),
               "region_input_lower": list(self.input_lower), "region_input_upper": list(self.input_upper)}
        if self.has_error:
            out["region_error_lower"] = list(self.error_lower)
            out["region_error_upper"] = list(self.error_upper)
        return out
