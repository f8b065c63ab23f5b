"""The cost of a plan: one definition for the optimiser and for Monte Carlo.

Running cost (the paper's, with configurable weights)::

    ℓ(x, u, x_ref, t) = Σ w_g (x − x_guess(t))² + Σ w_u u² + Σ w_r (x − x_ref)²

with ``x_guess(t)`` the straight line from start to goal (the initial guess of
the state trajectory), and terminal cost ``Φ(x_T) = Σ w_T (x_T − goal)²`` over
the goal components whose terminal mode is ``cost``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class CostModel:
    """Weights and reference data of the cost.

    Attributes
    ----------
    guess, reference : ndarray, shape (n,)
        Weights on ``(x − x_guess)²`` and ``(x − x_ref)²``.
    input : ndarray, shape (p,)
        Weights on ``u²``.
    terminal : ndarray, shape (n,)
        Weights on ``(x_T − goal)²``, zero for components not in ``cost`` mode.
    start, goal : ndarray, shape (n,)
        Ends of the straight-line guess ``x_guess``.
    T : float
        Horizon, seconds.
    uses_reference : bool
        Whether the ``(x − x_ref)²`` term is present.
    """

    guess: np.ndarray
    input: np.ndarray
    reference: np.ndarray
    terminal: np.ndarray
    start: np.ndarray
    goal: np.ndarray
    T: float
    uses_reference: bool

    def guess_path(self, t: Any) -> Any:
        """Straight-line guess ``x_guess(t)``, (n,) for scalar t or (n, k) for t of shape (k,)."""
        if isinstance(t, np.ndarray) and t.ndim == 1:
            return self.start[:, None] + (t / self.T)[None, :] * (self.goal - self.start)[:, None]
        return self.start + (t / self.T) * (self.goal - self.start)

    def running(self, x: Any, u: Any, r: Any, t: Any) -> Any:
        """ℓ(x, u, x_ref, t) for numpy columns (batch) or CasADi columns.

        Numpy arrays have shape (n, batch), (p, batch), (n, batch) and t is a
        scalar; the result has shape (batch,). CasADi gives a scalar.
        """
        g = x - _column(self.guess_path(t), x)
        total = _weighted_square(self.guess, g) + _weighted_square(self.input, u)
        if self.uses_reference:
            total = total + _weighted_square(self.reference, x - r)
        return total

    def terminal_cost(self, x: Any) -> Any:
        """Φ(x_T) for a numpy (n, batch) array or a CasADi column."""
        return _weighted_square(self.terminal, x - _column(self.goal, x))


def _column(v: np.ndarray, like: Any) -> Any:
    """Shape a length-n vector to broadcast against ``like`` (numpy batch or CasADi column)."""
    if isinstance(like, np.ndarray) and like.ndim == 2:
        return v[:, None]
    return v


def _weighted_square(w: np.ndarray, z: Any) -> Any:
    if isinstance(z, np.ndarray):
        return np.tensordot(w, z * z, axes=(0, 0))
    return ca.dot(ca.DM(w), z * z)
