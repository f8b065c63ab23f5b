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

from .expressions import Expression, compile_program, parse


class NumpyOps:
    """Math namespace for vectorised numpy evaluation (columns are samples).

    Besides ``stack`` and ``matmul`` it provides every function of
    :data:`erosion_cli.model.expressions.FUNCTIONS` (elementwise) and ``power``.
    """

    sin = staticmethod(np.sin)
    cos = staticmethod(np.cos)
    tan = staticmethod(np.tan)
    asin = staticmethod(np.arcsin)
    acos = staticmethod(np.arccos)
    atan = staticmethod(np.arctan)
    sinh = staticmethod(np.sinh)
    cosh = staticmethod(np.cosh)
    tanh = staticmethod(np.tanh)
    exp = staticmethod(np.exp)
    log = staticmethod(np.log)
    sqrt = staticmethod(np.sqrt)
    abs = staticmethod(np.abs)
    atan2 = staticmethod(np.arctan2)
    min = staticmethod(np.minimum)
    max = staticmethod(np.maximum)
    power = staticmethod(np.power)
    constant = staticmethod(np.float64)

    @staticmethod
    def broadcast(value: Any, like: np.ndarray) -> np.ndarray:
        """``value`` (a scalar or an array) broadcast to the shape of ``like``."""
        return np.broadcast_to(value, np.shape(like))

    @staticmethod
    def stack(rows: list) -> np.ndarray:
        """Stack per-component rows into an (n, ...) array."""
        return np.stack(np.broadcast_arrays(*rows), axis=0)

    @staticmethod
    def matmul(A: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Matrix times a vector or a batch of column vectors."""
        return A @ x


class CasadiOps:
    """Math namespace producing CasADi symbolic expressions (SX or MX alike).

    Provides the same functions as :class:`NumpyOps`; ``abs``, ``min`` and
    ``max`` are CasADi's ``fabs``, ``fmin`` and ``fmax``.
    """

    sin = staticmethod(ca.sin)
    cos = staticmethod(ca.cos)
    tan = staticmethod(ca.tan)
    asin = staticmethod(ca.asin)
    acos = staticmethod(ca.acos)
    atan = staticmethod(ca.atan)
    sinh = staticmethod(ca.sinh)
    cosh = staticmethod(ca.cosh)
    tanh = staticmethod(ca.tanh)
    exp = staticmethod(ca.exp)
    log = staticmethod(ca.log)
    sqrt = staticmethod(ca.sqrt)
    abs = staticmethod(ca.fabs)
    atan2 = staticmethod(ca.atan2)
    min = staticmethod(ca.fmin)
    max = staticmethod(ca.fmax)
    power = staticmethod(ca.power)
    constant = staticmethod(ca.DM)

    @staticmethod
    def broadcast(value: Any, like: Any) -> Any:
        """``value`` as an expression of the type of ``like`` (a constant ``DM`` becomes SX or MX)."""
        return value + 0 * like if isinstance(value, (ca.DM, float, int)) else value

    @staticmethod
    def stack(rows: list) -> Any:
        """Stack scalar expressions into a column."""
        return ca.vertcat(*rows)

    @staticmethod
    def matmul(A: np.ndarray, x: Any) -> Any:
        """Constant matrix times a symbolic column; zeros of A are structural (sparse Jacobians)."""
        return ca.mtimes(ca.sparsify(ca.DM(A)), x)


Drift = Callable[[Any, Any, Any, Any], Any]

#: Feedback names of the law ``w = u + K (x − x_ref)``: a gain the user gave, or one designed
#: together with the metric (``feedback: synthesize``, stored as ``synthesized``).
LINEAR_LAWS = ("linear", "synthesized")


@dataclass(frozen=True)
class ClosedLoop:
    """A closed-loop system ``dX = f(X, u, x_ref) dt + g dW``.

    Attributes
    ----------
    model : str
        Name of the open-loop model (``double_integrator``, ``unicycle``, ``linear``, ``expression``).
    feedback : str
        Name of the feedback law (``linear``, ``synthesized``, ``unicycle_tracking``, ``expression``, ``none``).
    state_names, input_names : tuple of str
        Names of the n states and the p feed-forward inputs.
    uses_reference : bool
        Whether the feedback law reads a reference state ``x_ref``.
    noise : ndarray, shape (n, m)
        Constant diffusion matrix ``g``.
    drift : callable
        ``drift(x, u, r, ops)`` returning ẋ with the shape of ``x``.
    law : callable
        ``law(x, u, r, ops)`` returning the applied input ``w`` (the feedback law's value,
        what the actuators receive), shape (p,) or (p, batch).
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
    law: Drift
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

    def applied(self, x: Any, u: Any, r: Any, ops: Any = NumpyOps) -> Any:
        """Applied input ``w = law(x, u, r)``: numpy arrays (n, batch), (p, batch), (n, batch) or CasADi columns."""
        return self.law(x, u, r, ops)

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


def _linear_law(K: np.ndarray | None) -> Drift:
    """``w = u + K (x − r)``, or ``w = u`` without a gain."""
    def law(x: Any, u: Any, r: Any, ops: Any) -> Any:
        return u if K is None else u + ops.matmul(K, x - r)

    return law


def _unicycle_applied(x: Any, u: Any, r: Any, c: Any, s: Any, gains: tuple[float, float, float] | None) -> tuple:
    """The paper's tracking law: applied speed and turn rate, given ``c, s = cos θ, sin θ``."""
    v, omega = u[0], u[1]
    if gains is None:
        return v, omega
    kx, ky, kth = gains
    ex, ey, eth = r[0] - x[0], r[1] - x[1], r[2] - x[2]
    return v + kx * (c * ex + s * ey), omega + ky * (-s * ex + c * ey) + kth * eth


def _unicycle_drift(gains: tuple[float, float, float] | None) -> tuple[Drift, Drift]:
    """Drift and law of the kinematic unicycle under the tracking law with ``gains`` (or none)."""
    def drift(x: Any, u: Any, r: Any, ops: Any) -> Any:
        c, s = ops.cos(x[2]), ops.sin(x[2])
        v, omega = _unicycle_applied(x, u, r, c, s, gains)
        return ops.stack([v * c, v * s, omega])

    def law(x: Any, u: Any, r: Any, ops: Any) -> Any:
        return ops.stack(list(_unicycle_applied(x, u, r, ops.cos(x[2]), ops.sin(x[2]), gains)))

    return drift, law


def _expression_drift(
    states: tuple[str, ...],
    inputs: tuple[str, ...],
    dynamics: tuple[Expression, ...],
    law: tuple[Expression, ...] | None,
    K: np.ndarray | None,
    parameters: dict[str, float],
) -> tuple[Drift, Drift]:
    """Drift and law of an expression model under an expression, a linear or no feedback law.

    The applied input ``w`` is the law's value (expression feedback), ``u + K (x − r)``
    (linear feedback) or ``u``; the dynamics are evaluated at ``(x, w)``. An
    expression law is substituted into the dynamics and both are compiled into
    one program, so subexpressions they share are computed once.

    Parameters
    ----------
    states, inputs : tuple of str
    dynamics : tuple of Expression
        One per state, in state order.
    law : tuple of Expression or None
        One per input, in input order, for expression feedback.
    K : ndarray, shape (p, n), or None
        Gain of linear feedback.
    parameters : dict
        Values of the model's and the law's parameters.
    """
    substitutions = dict(zip(inputs, (e.tree for e in law))) if law is not None else {}
    program = compile_program([e.tree for e in dynamics], substitutions)
    law_program = compile_program([e.tree for e in law]) if law is not None else None
    linear_law = _linear_law(K)

    def environment(x: Any, u: Any, r: Any, ops: Any) -> dict:
        env = {name: ops.constant(value) for name, value in parameters.items()}
        env.update((name, x[i]) for i, name in enumerate(states))
        if law is not None:
            env.update((name, u[j]) for j, name in enumerate(inputs))
            env.update((f"ref_{name}", r[i]) for i, name in enumerate(states))
        else:
            w = linear_law(x, u, r, ops)
            env.update((name, w[j]) for j, name in enumerate(inputs))
        return env

    def drift(x: Any, u: Any, r: Any, ops: Any) -> Any:
        return ops.stack([ops.broadcast(value, x[0]) for value in program.run(environment(x, u, r, ops), ops)])

    def applied(x: Any, u: Any, r: Any, ops: Any) -> Any:
        if law_program is None:
            return linear_law(x, u, r, ops)
        values = law_program.run(environment(x, u, r, ops), ops)
        return ops.stack([ops.broadcast(value, x[0]) for value in values])

    return drift, applied


def _linear_part(drift: Drift, n: int, p: int) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``(A_cl, B_u, B_r)`` when the drift is exactly linear, ``f = A_cl x + B_u u + B_r r``, else None.

    Exact symbolic test: the CasADi Jacobian with respect to ``(x, u, r)`` must
    not depend on them and the drift must vanish at zero.
    """
    x, u, r = ca.SX.sym("x", n), ca.SX.sym("u", p), ca.SX.sym("r", n)
    z = ca.vertcat(x, u, r)
    f = drift(x, u, r, CasadiOps)
    J = ca.jacobian(f, z)
    if ca.depends_on(J, z):
        return None
    f0, J0 = ca.Function("affine", [x, u, r], [f, J])(np.zeros(n), np.zeros(p), np.zeros(n))
    J0 = np.asarray(J0, float).reshape(n, 2 * n + p)
    if not (np.all(np.isfinite(J0)) and np.all(np.asarray(f0, float) == 0.0)):
        return None
    return J0[:, :n], J0[:, n:n + p], J0[:, n + p:]


def _expression_loop(
    feedback: str,
    state_names: tuple[str, ...],
    input_names: tuple[str, ...],
    noise: np.ndarray,
    params: dict,
) -> ClosedLoop:
    """Closed loop of an expression model (see :func:`make_closed_loop` for ``params``).

    The loop's ``parameters`` are stored in one canonical form (tuples of
    strings and of floats, ``K`` an array) whether they come from a scenario
    or from a result file, so a rebuilt loop writes the same attributes.
    """
    canonical: dict = {"dynamics": _texts(params["dynamics"])}
    for key in ("model", "feedback"):
        names = _texts(params.get(f"{key}_parameter_names", ()))
        if names and (key == "model" or feedback == "expression"):
            canonical[f"{key}_parameter_names"] = names
            canonical[f"{key}_parameter_values"] = tuple(float(v) for v in params[f"{key}_parameter_values"])
    model_parameters = dict(zip(canonical.get("model_parameter_names", ()), canonical.get("model_parameter_values", ())))
    allowed = [*state_names, *input_names, *model_parameters]
    dynamics = tuple(parse(text, allowed) for text in canonical["dynamics"])
    law, K, feedback_parameters, uses_reference = None, None, {}, False
    if feedback == "expression":
        canonical["law"] = _texts(params["law"])
        feedback_parameters = dict(zip(canonical.get("feedback_parameter_names", ()),
                                       canonical.get("feedback_parameter_values", ())))
        references = [f"ref_{name}" for name in state_names]
        law = tuple(parse(text, [*allowed, *references, *feedback_parameters]) for text in canonical["law"])
        uses_reference = any(e.names & set(references) for e in law)
    elif feedback in LINEAR_LAWS:
        K = canonical["K"] = np.asarray(params["K"], dtype=float)
        uses_reference = True
    elif feedback != "none":
        raise ValueError(f"an expression model does not support feedback {feedback!r}")
    if len(dynamics) != len(state_names) or (law is not None and len(law) != len(input_names)):
        raise ValueError("an expression model needs one expression per state and one law per input")
    drift, applied = _expression_drift(state_names, input_names, dynamics, law, K,
                                       {**model_parameters, **feedback_parameters})
    linear = _linear_part(drift, len(state_names), len(input_names))
    A_cl, B_u, B_r = linear if linear is not None else (None, None, None)
    return ClosedLoop("expression", feedback, state_names, input_names, uses_reference, noise, drift, applied,
                      A_cl=A_cl, B_u=B_u, B_r=B_r, parameters=canonical)


def _texts(values: Any) -> tuple[str, ...]:
    """Strings from a sequence of ``str`` or ``bytes`` (as read back from HDF5)."""
    return tuple(v.decode() if isinstance(v, bytes) else str(v) for v in values)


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
    model : {'double_integrator', 'linear', 'unicycle', 'expression'}
    feedback : {'linear', 'synthesized', 'unicycle_tracking', 'expression', 'none'}
        ``synthesized`` is the linear law with a gain designed by :mod:`erosion_cli.tube.synthesis`.
    state_names, input_names : tuple of str
    noise : ndarray, shape (n, m)
    parameters : dict
        ``A`` (n, n) and ``B`` (n, p) for linear models, ``K`` (p, n) for linear
        feedback, ``kx``, ``ky``, ``ktheta`` for the unicycle tracking law. For
        an expression model: ``dynamics`` (n strings, in state order),
        ``model_parameter_names`` and ``model_parameter_values`` (optional),
        and for expression feedback ``law`` (p strings, in input order),
        ``feedback_parameter_names`` and ``feedback_parameter_values`` (optional).

    Raises
    ------
    ValueError
        For an unsupported model/feedback pair.
    ParseError
        For an expression that does not parse (a scenario is checked before).

    Notes
    -----
    An expression closed loop is linear (``A_cl`` set, LMI and the exact
    Ornstein–Uhlenbeck sampler available) exactly when its symbolic Jacobian
    is constant and its drift vanishes at zero; otherwise it is nonlinear.
    """
    n = len(state_names)
    params = dict(parameters)
    if model == "expression":
        return _expression_loop(feedback, state_names, input_names, noise, params)
    if model == "unicycle":
        if feedback not in ("unicycle_tracking", "none"):
            raise ValueError(f"the unicycle does not support feedback {feedback!r}")
        tracking = feedback == "unicycle_tracking"
        gains = (float(params["kx"]), float(params["ky"]), float(params["ktheta"])) if tracking else None
        drift, law = _unicycle_drift(gains)
        return ClosedLoop(model, feedback, state_names, input_names, tracking, noise, drift, law, parameters=params)
    A = np.asarray(params["A"], dtype=float)
    B = np.asarray(params["B"], dtype=float)
    if feedback in LINEAR_LAWS:
        K = np.asarray(params["K"], dtype=float)
        A_cl, B_u, B_r, uses_reference = A + B @ K, B, -B @ K, True
    elif feedback == "none":
        K, A_cl, B_u, B_r, uses_reference = None, A, B, np.zeros((n, n)), False
    else:
        raise ValueError(f"a linear model does not support feedback {feedback!r}")
    return ClosedLoop(model, feedback, state_names, input_names, uses_reference, noise,
                      _linear_drift(A_cl, B_u, B_r), _linear_law(K), A_cl=A_cl, B_u=B_u, B_r=B_r, parameters=params)
