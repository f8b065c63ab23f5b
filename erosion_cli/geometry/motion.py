"""Known motion of an obstacle: a translation ``o(t)`` of its shape (docs/theory.md §14).

The obstacle at time t is ``O + o(t)``: its points are those of the stored shape
shifted by ``o(t)``, so its signed distance is ``dist(z − o(t), O)``. The motion
is piecewise linear in t through breakpoints ``(t_i, o_i)`` and held constant
before the first and after the last; a constant velocity v is the motion
``o(t) = v t`` (two breakpoints at 0 and the horizon, extended linearly beyond).

Between two nodes the obstacle moves: :meth:`Motion.node_motion` is, for each
interval, the largest distance of ``o(t)`` from its value at the node nearer in
time. It is exact for a piecewise-linear motion (the displacement is piecewise
linear in t, its norm convex on each piece, so the maximum is at a breakpoint or
at the interval's midpoint) and it enters the between-node margin (§14.2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Motion:
    """A piecewise-linear translation ``o(t)`` through breakpoints.

    Attributes
    ----------
    times : ndarray, shape (K,)
        Breakpoint times, seconds, strictly increasing.
    offsets : ndarray, shape (K, d)
        Translation at each breakpoint, in the obstacle's coordinates.
    velocity : ndarray, shape (d,) or None
        For a constant velocity (units per second): ``o(t) = v t`` for every t,
        with no breakpoint to hold at; None for a path.
    """

    times: np.ndarray
    offsets: np.ndarray
    velocity: np.ndarray | None = None

    @staticmethod
    def constant_velocity(velocity: np.ndarray) -> "Motion":
        """``o(t) = v t``."""
        v = np.asarray(velocity, float)
        return Motion(np.array([0.0, 1.0]), np.vstack([np.zeros_like(v), v]), v)

    @staticmethod
    def path(times: np.ndarray, offsets: np.ndarray) -> "Motion":
        """Through ``(times[i], offsets[i])``, held before the first and after the last."""
        return Motion(np.asarray(times, float), np.atleast_2d(np.asarray(offsets, float)))

    @property
    def dim(self) -> int:
        """Number of coordinates d."""
        return self.offsets.shape[1]

    def offset(self, t: np.ndarray | float) -> np.ndarray:
        """``o(t)``, (d, k) for times of shape (k,) (a scalar t gives (d, 1))."""
        t = np.atleast_1d(np.asarray(t, float))
        if self.velocity is not None:
            return self.velocity[:, None] * t[None, :]
        return np.vstack([np.interp(t, self.times, self.offsets[:, j]) for j in range(self.dim)])

    def kinks(self, t0: float, t1: float) -> np.ndarray:
        """Breakpoints strictly inside ``(t0, t1)`` where the motion may change its velocity."""
        if self.velocity is not None:
            return np.zeros(0)
        return self.times[(self.times > t0) & (self.times < t1)]

    def node_motion(self, t: np.ndarray) -> np.ndarray:
        """For each interval ``[t_k, t_{k+1}]`` of the nodes t (N+1,), ``max_s ‖o(s) − o(t_near(s))‖``, (N,).

        ``t_near(s)`` is the node nearer to s in time. Exact (see the module docstring).
        """
        t = np.asarray(t, float)
        out = np.zeros(t.size - 1)
        mid = 0.5 * (t[:-1] + t[1:])
        o_left, o_right, o_mid = self.offset(t[:-1]), self.offset(t[1:]), self.offset(mid)
        out[:] = np.maximum(np.linalg.norm(o_mid - o_left, axis=0), np.linalg.norm(o_mid - o_right, axis=0))
        if self.velocity is None:
            inner = self.times[(self.times > t[0]) & (self.times < t[-1])]
            k = np.searchsorted(t, inner, side="right") - 1
            near = np.where(inner - t[k] <= t[k + 1] - inner, t[k], t[k + 1])
            moved = np.linalg.norm(self.offset(inner) - self.offset(near), axis=0)
            np.maximum.at(out, k, moved)
        return out

    def attributes(self) -> dict:
        """What the result file stores to rebuild the motion."""
        if self.velocity is not None:
            return {"motion": "velocity", "motion_velocity": self.velocity}
        return {"motion": "path", "motion_times": self.times, "motion_offsets": self.offsets}

    @staticmethod
    def from_attributes(attrs: dict) -> "Motion | None":
        """The motion stored by :meth:`attributes` (None for a static set)."""
        kind = attrs.get("motion")
        if kind is None:
            return None
        kind = kind.decode() if isinstance(kind, bytes) else str(kind)
        if kind == "velocity":
            return Motion.constant_velocity(np.asarray(attrs["motion_velocity"], float))
        return Motion.path(np.asarray(attrs["motion_times"], float), np.asarray(attrs["motion_offsets"], float))
