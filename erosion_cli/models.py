"""Closed-loop models: one definition of each vector field, two back ends.

Each model's closed-loop drift ``f(x, u, x_ref)`` is written once against a
small math namespace (:class:`NumpyOps` or :class:`CasadiOps`), so the same
code yields the CasADi expression used by the optimal control problem and the
vectorised numpy function used by Monte Carlo.

Conventions
-----------
``x`` has shape (n,) or (n, batch), ``u`` (p,) or (p, batch) is the feed-forward
input chosen by the optimiser and ``r`` (n,) or (n, batch) the reference state
used by the feedback law. Time is in seconds.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import casadi as ca
import numpy as np

from .scenario import (
    DoubleIntegratorModel,
    LinearFeedback,
    LinearModel,
    Scenario,
    UnicycleModel,
    UnicycleTracking,
    model_dimensions,
)


class NumpyOps:
    """Math namespace for vectorised numpy evaluation (columns are samples)."""

    sin = staticmethod(np.sin)
    cos = staticmethod(np.cos)

    @staticmethod
    def stack(rows: list) -> np.ndarray:
        """Stack per-component rows into an (n, ...) array."""
        return np.stack(np.broadcast_arrays(*rows), axis=0)

    @staticmethod
    def matmul(A: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Matrix times a vector or a batch of column vectors."""
        return A @ x


class CasadiOps:
    """Math namespace producing CasADi symbolic expressions."""

    sin = staticmethod(ca.sin)
    cos = staticmethod(ca.cos)

    @staticmethod
    def stack(rows: list) -> Any:
        """Stack scalar expressions into a column."""
        return ca.vertcat(*rows)

    @staticmethod
    def matmul(A: np.ndarray, x: Any) -> Any:
        """Constant matrix times a symbolic column."""
        return ca.mtimes(ca.DM(A), x)


Drift = Callable[[Any, Any, Any, Any], Any]


@dataclass(frozen=True)
class ClosedLoop:
    """A closed-loop system ``dX = f(X, u, x_ref) dt + g dW``.

    Attributes
    ----------
    model : str
        Name of the open-loop model (``double_integrator``, ``unicycle``, ``linear``).
    feedback : str
        Name of the feedback law (``linear``, ``unicycle_tracking``, ``none``).
    state_names, input_names : tuple of str
        Names of the n states and the p feed-forward inputs.
    uses_reference : bool
        Whether the feedback law reads a reference state ``x_ref``.
    noise : ndarray, shape (n, m)
        Constant diffusion matrix ``g``.
    drift : callable
        ``drift(x, u, r, ops)`` returning ẋ with the shape of ``x``.
    A_cl, B_u, B_r : ndarray or None
        For a linear closed loop ``ẋ = A_cl x + B_u u + B_r r``; None otherwise.
    parameters : dict
        Model and feedback parameters, stored as HDF5 attributes.
    """

    model: str
    feedback: str
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    uses_reference: bool
    noise: np.ndarray
    drift: Drift
    A_cl: np.ndarray | None = None
    B_u: np.ndarray | None = None
    B_r: np.ndarray | None = None
    parameters: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        """Number of states."""
        return len(self.state_names)

    @property
    def p(self) -> int:
        """Number of feed-forward inputs."""
        return len(self.input_names)

    @property
    def is_linear(self) -> bool:
        """True when the closed-loop drift is affine in (x, u, x_ref)."""
        return self.A_cl is not None

    def f_numpy(self, x: np.ndarray, u: np.ndarray, r: np.ndarray) -> np.ndarray:
        """Vectorised drift; arrays of shape (n, batch), (p, batch), (n, batch)."""
        return self.drift(x, u, r, NumpyOps)

    def casadi_function(self) -> ca.Function:
        """CasADi ``f(x, u, r) -> xdot`` with column-vector arguments."""
        x = ca.MX.sym("x", self.n)
        u = ca.MX.sym("u", self.p)
        r = ca.MX.sym("r", self.n)
        return ca.Function("f", [x, u, r], [self.drift(x, u, r, CasadiOps)], ["x", "u", "r"], ["xdot"])

    def jacobian_function(self) -> ca.Function:
        """CasADi ``J(x, u, r) -> ∂f/∂x`` (n, n)."""
        x = ca.SX.sym("x", self.n)
        u = ca.SX.sym("u", self.p)
        r = ca.SX.sym("r", self.n)
        fx = self.drift(x, u, r, CasadiOps)
        return ca.Function("J", [x, u, r], [ca.jacobian(fx, x)], ["x", "u", "r"], ["J"])


def noise_matrix(g: float | list, n: int) -> np.ndarray:
    """Diffusion matrix (n, m) from a scalar, a diagonal or a full matrix."""
    if isinstance(g, (int, float)):
        return float(g) * np.eye(n)
    arr = np.asarray(g, dtype=float)
    if arr.ndim == 1:
        return np.diag(arr)
    return arr


def _linear_drift(A_cl: np.ndarray, B_u: np.ndarray, B_r: np.ndarray) -> Drift:
    def drift(x: Any, u: Any, r: Any, ops: Any) -> Any:
        return ops.matmul(A_cl, x) + ops.matmul(B_u, u) + ops.matmul(B_r, r)

    return drift


def _unicycle_drift(gains: tuple[float, float, float] | None) -> Drift:
    def drift(x: Any, u: Any, r: Any, ops: Any) -> Any:
        theta = x[2]
        c, s = ops.cos(theta), ops.sin(theta)
        v, omega = u[0], u[1]
        if gains is not None:
            kx, ky, kth = gains
            ex, ey, eth = r[0] - x[0], r[1] - x[1], r[2] - x[2]
            v = v + kx * (c * ex + s * ey)
            omega = omega + ky * (-s * ex + c * ey) + kth * eth
        return ops.stack([v * c, v * s, omega])

    return drift


def open_loop_matrices(model: DoubleIntegratorModel | LinearModel) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of a linear open-loop model."""
    if isinstance(model, DoubleIntegratorModel):
        k = model.axes
        A = np.zeros((2 * k, 2 * k))
        A[:k, k:] = np.eye(k)
        B = np.zeros((2 * k, k))
        B[k:, :] = np.eye(k) / model.mass
        return A, B
    return np.asarray(model.A, dtype=float), np.asarray(model.B, dtype=float)


def make_closed_loop(
    model: str,
    feedback: str,
    state_names: tuple[str, ...],
    input_names: tuple[str, ...],
    noise: np.ndarray,
    parameters: dict,
) -> ClosedLoop:
    """Assemble a closed loop from its names and parameters.

    This is the one place where a model and a feedback law are combined; it is
    used both for scenarios and for re-simulating from a result file.

    Parameters
    ----------
    model : {'double_integrator', 'linear', 'unicycle'}
    feedback : {'linear', 'unicycle_tracking', 'none'}
    state_names, input_names : tuple of str
    noise : ndarray, shape (n, m)
    parameters : dict
        ``A`` (n, n) and ``B`` (n, p) for linear models, ``K`` (p, n) for linear
        feedback, ``kx``, ``ky``, ``ktheta`` for the unicycle tracking law.
    """
    n = len(state_names)
    params = dict(parameters)
    if model == "unicycle":
        if feedback == "unicycle_tracking":
            gains = (float(params["kx"]), float(params["ky"]), float(params["ktheta"]))
            return ClosedLoop(model, feedback, state_names, input_names, True, noise,
                              _unicycle_drift(gains), parameters=params)
        if feedback == "none":
            return ClosedLoop(model, feedback, state_names, input_names, False, noise,
                              _unicycle_drift(None), parameters=params)
        raise ValueError(f"the unicycle does not support feedback {feedback!r}")
    A = np.asarray(params["A"], dtype=float)
    B = np.asarray(params["B"], dtype=float)
    if feedback == "linear":
        K = np.asarray(params["K"], dtype=float)
        A_cl, B_u, B_r, uses_reference = A + B @ K, B, -B @ K, True
    elif feedback == "none":
        A_cl, B_u, B_r, uses_reference = A, B, np.zeros((n, n)), False
    else:
        raise ValueError(f"a linear model does not support feedback {feedback!r}")
    return ClosedLoop(model, feedback, state_names, input_names, uses_reference, noise,
                      _linear_drift(A_cl, B_u, B_r), A_cl=A_cl, B_u=B_u, B_r=B_r, parameters=params)


def build_closed_loop(s: Scenario) -> ClosedLoop:
    """Build the closed loop described by a validated scenario."""
    states, inputs = model_dimensions(s.model)
    g = noise_matrix(s.noise.g, len(states))
    params: dict = {}
    if isinstance(s.model, UnicycleModel):
        if isinstance(s.feedback, UnicycleTracking):
            params.update(kx=s.feedback.kx, ky=s.feedback.ky, ktheta=s.feedback.ktheta)
    else:
        A, B = open_loop_matrices(s.model)
        params.update(A=A, B=B)
        if isinstance(s.model, DoubleIntegratorModel):
            params.update(axes=s.model.axes, mass=s.model.mass)
        if isinstance(s.feedback, LinearFeedback):
            params.update(K=np.asarray(s.feedback.K, dtype=float))
    return make_closed_loop(s.model.type, s.feedback.type, tuple(states), tuple(inputs), g, params)
