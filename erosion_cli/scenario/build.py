"""From a validated scenario to the typed objects the numerics take.

This is the only module besides the command layer that reads the schema
(:mod:`erosion_cli.scenario.schema`): it builds the closed loop, the obstacle sets,
the workspace and the cost, and expands the schema's shorthands (one terminal
mode for all components, ``null`` bounds, scalar weights) once, so that the
numerical modules never see a raw schema field.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np

from ..model.cost import CostModel
from ..geometry.sets import Obstacle, PairSeparation, Workspace
from ..ocp.initial_guess import InitialGuess, through
from ..model.models import ClosedLoop, make_closed_loop, noise_matrix
from ..geometry.motion import Motion
from ..ocp.solver_options import SolverSettings
from ..ocp.problem import OcpProblem
from ..tube.region import Region
from ..tube.synthesis import SynthesisProblem
from ..tube.radius import ErosionObjective
from .obstacles import MotionSpec
from .schema import Scenario, error_at
from .specs import (
    DoubleIntegratorModel,
    ExpressionFeedback,
    ExpressionModel,
    LinearFeedback,
    LinearModel,
    LmiRate,
    PdFeedback,
    SynthesizeFeedback,
    UnicycleModel,
    UnicycleTracking,
    model_dimensions,
)


def open_loop_matrices(model: DoubleIntegratorModel | LinearModel) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of a linear open-loop model: shapes (n, n) and (n, p)."""
    if isinstance(model, DoubleIntegratorModel):
        k = model.axes
        A = np.zeros((2 * k, 2 * k))
        A[:k, k:] = np.eye(k)
        B = np.zeros((2 * k, k))
        B[k:, :] = np.eye(k) / model.mass
        return A, B
    return np.asarray(model.A, dtype=float), np.asarray(model.B, dtype=float)


def _loop_parameters(s: Scenario, states: list[str], inputs: list[str],
                     gain: np.ndarray | None = None) -> tuple[str, dict]:
    """The feedback name and the parameters :func:`~erosion_cli.model.models.make_closed_loop` takes."""
    params: dict = {}
    feedback = s.feedback.type
    if isinstance(s.feedback, SynthesizeFeedback):
        feedback = "none" if gain is None else "synthesized"
    if isinstance(s.model, ExpressionModel):
        params.update(dynamics=tuple(s.model.dynamics[x] for x in states))
        if s.model.parameters:
            params.update(model_parameter_names=tuple(s.model.parameters),
                          model_parameter_values=tuple(s.model.parameters.values()))
        if isinstance(s.feedback, ExpressionFeedback):
            params.update(law=tuple(s.feedback.law[w] for w in inputs))
            if s.feedback.parameters:
                params.update(feedback_parameter_names=tuple(s.feedback.parameters),
                              feedback_parameter_values=tuple(s.feedback.parameters.values()))
    elif isinstance(s.model, UnicycleModel):
        if isinstance(s.feedback, UnicycleTracking):
            params.update(kx=s.feedback.kx, ky=s.feedback.ky, ktheta=s.feedback.ktheta)
    else:
        A, B = open_loop_matrices(s.model)
        params.update(A=A, B=B)
        if isinstance(s.model, DoubleIntegratorModel):
            params.update(axes=s.model.axes, mass=s.model.mass)
        if isinstance(s.feedback, PdFeedback):
            # The pd law is the linear law with K = [kp I, kd I]: stored and rebuilt as such.
            k = s.model.axes
            params.update(K=np.hstack([s.feedback.kp * np.eye(k), s.feedback.kd * np.eye(k)]))
            feedback = "linear"
    if isinstance(s.feedback, LinearFeedback):
        params.update(K=np.asarray(s.feedback.K, dtype=float))
    if gain is not None:
        params.update(K=np.asarray(gain, dtype=float))
    return feedback, params


def build_closed_loop(s: Scenario, gain: np.ndarray | None = None) -> ClosedLoop:
    """The closed loop described by a validated scenario.

    Parameters
    ----------
    s : Scenario
    gain : ndarray, shape (p, n), optional
        The synthesized gain, for ``feedback: synthesize`` (stored as feedback ``synthesized``).

    Raises
    ------
    InputError
        For ``tube.rate.method: lmi`` on an expression model whose closed loop is not linear, and for
        a rate region without ``reference_error`` when the feedback law reads the reference.
    """
    states, inputs = model_dimensions(s.model)
    feedback, params = _loop_parameters(s, states, inputs, gain)
    loop = make_closed_loop(s.model.type, feedback, tuple(states), tuple(inputs),
                            noise_matrix(s.noise.g, len(states)), params)
    # Any rate taken over a region (sampled, interval): without the tracking errors it would assume x_ref = x.
    region = getattr(s.tube.rate, "region", None)
    if region is not None and region.reference_error is None and loop.uses_reference:
        raise error_at(s, ("tube", "rate", "region", "reference_error"),
                       "required: the feedback law reads the reference x_ref, so the rate must hold for the "
                       "tracking errors x_ref - x the tube will stay in; declare that box {lower, upper} with "
                       f"{len(states)} values each, e.g. ± the largest tube radius (left out, the rate would "
                       "assume perfect tracking, x_ref = x)")
    if isinstance(s.tube.rate, LmiRate) and not loop.is_linear:
        raise error_at(s, ("tube", "rate", "method"),
                       "lmi needs a linear closed loop, and this expression model's closed-loop drift is not "
                       "linear in the states, inputs and references (its Jacobian is not constant, or the drift "
                       "is not zero at zero); use 'interval', 'sampled' or 'declared'")
    return loop


def open_loop(s: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of ``ẋ = A x + B w`` for a linear model, an expression model included: shapes (n, n), (n, p).

    Raises
    ------
    InputError
        For an expression model whose dynamics are not linear in the states and inputs.
    """
    if not isinstance(s.model, ExpressionModel):
        return open_loop_matrices(s.model)
    states, inputs = model_dimensions(s.model)
    _, params = _loop_parameters(s, states, inputs)
    loop = make_closed_loop("expression", "none", tuple(states), tuple(inputs), noise_matrix(s.noise.g, len(states)),
                            params)
    if not loop.is_linear:
        raise error_at(s, ("feedback", "type"), "synthesize needs a linear model, and this expression model's "
                                                "dynamics are not linear in the states and inputs")
    return loop.A_cl, loop.B_u


def applied_half_ranges(s: Scenario) -> np.ndarray:
    """``(upper − lower)/2`` of each applied input, shape (p,).

    Raises
    ------
    ValueError
        Without finite ``inputs.applied`` bounds on every input.
    """
    applied = s.inputs.applied
    if applied is None or applied.lower is None or applied.upper is None or None in applied.lower + applied.upper:
        raise ValueError("needs finite inputs.applied bounds on every input")
    return 0.5 * (np.asarray(applied.upper, float) - np.asarray(applied.lower, float))


def synthesis_problem(s: Scenario, A: np.ndarray, B: np.ndarray, objective: ErosionObjective,
                      share: float | None = None) -> SynthesisProblem:
    """The synthesis for the open loop ``(A, B)`` and the scenario's erosion objective.

    ``share`` defaults to ``feedback.input_share`` (``feedback: synthesize``); the gain bound is
    ``feedback.gain_bound`` when the scenario has one.
    """
    fb = s.feedback
    synthesizing = isinstance(fb, SynthesizeFeedback)
    return SynthesisProblem(A, B, objective, applied_half_ranges(s),
                            float(fb.input_share if share is None else share),
                            fb.gain_bound if synthesizing else None)


def build_obstacles(s: Scenario, state_names: tuple[str, ...]) -> list[Obstacle]:
    """Obstacles and pairwise separations of a validated scenario, with axes as state indices."""
    out: list[Obstacle] = []
    for o in s.obstacles:
        axes = tuple(state_names.index(a) for a in o.axes)
        out.append(o.build(axes, build_motion(o.motion)))
    if s.separation is not None:
        agents = [tuple(state_names.index(a) for a in agent) for agent in s.separation.agents]
        for i, j in combinations(range(len(agents)), 2):
            out.append(PairSeparation(f"separation[{i},{j}]", agents[i] + agents[j], float(s.separation.distance)))
    return out


def build_motion(m: MotionSpec | None) -> Motion | None:
    """The motion of a validated obstacle (None for a fixed one)."""
    if m is None:
        return None
    if m.velocity is not None:
        return Motion.constant_velocity(np.asarray(m.velocity, float))
    return Motion.path(np.array([q.t for q in m.path]), np.array([q.offset for q in m.path]))


def build_workspace(s: Scenario, state_names: tuple[str, ...]) -> Workspace | None:
    """Workspace of a validated scenario, or None."""
    if s.workspace is None:
        return None
    w = s.workspace
    return Workspace(tuple(state_names.index(a) for a in w.axes), np.asarray(w.lower, float), np.asarray(w.upper, float))


def terminal_modes(s: Scenario) -> list[str]:
    """``goal.terminal`` expanded to one mode per state component."""
    n = len(s.start)
    return list(s.goal.terminal) if isinstance(s.goal.terminal, list) else [s.goal.terminal] * n


def _weights(value: float | list[float], size: int) -> np.ndarray:
    return np.full(size, float(value)) if not isinstance(value, list) else np.asarray(value, float)


def build_cost(s: Scenario, loop: ClosedLoop) -> CostModel:
    """The cost of a validated scenario for its closed loop (weights per component)."""
    n, p = loop.n, loop.p
    terminal = _weights(s.cost.terminal, n) * np.array([m == "cost" for m in terminal_modes(s)], float)
    return CostModel(
        guess=_weights(s.cost.guess, n),
        input=_weights(s.cost.input, p),
        reference=_weights(s.cost.reference, n),
        terminal=terminal,
        start=np.asarray(s.start, float),
        goal=np.asarray(s.goal.state, float),
        T=float(s.horizon.T),
        uses_reference=loop.uses_reference,
    )


def _bounds(values: list | None, size: int, fill: float) -> np.ndarray:
    """A bound list with ``null`` entries (or no list) as ±inf."""
    if values is None:
        return np.full(size, fill)
    return np.array([fill if v is None else float(v) for v in values])


def build_ocp_problem(s: Scenario, loop: ClosedLoop, sets: list, cost: CostModel, region: Region | None) -> OcpProblem:
    """The typed OCP of a validated scenario: grid, ends, bounds as arrays with ±inf, the sets and the region."""
    p = loop.p
    applied = s.inputs.applied
    modes = terminal_modes(s)
    return OcpProblem(
        t=np.linspace(0.0, float(s.horizon.T), s.horizon.intervals + 1),
        start=np.asarray(s.start, float),
        goal=np.asarray(s.goal.state, float),
        fixed=tuple(i for i, mode in enumerate(modes) if mode == "equality"),
        input_lower=_bounds(s.inputs.lower, p, -np.inf),
        input_upper=_bounds(s.inputs.upper, p, np.inf),
        applied_lower=_bounds(applied.lower if applied else None, p, -np.inf),
        applied_upper=_bounds(applied.upper if applied else None, p, np.inf),
        cost=cost,
        sets=tuple(sets),
        region=region,
    )


def solver_settings(s: Scenario) -> SolverSettings:
    """The solver settings of a validated scenario."""
    o = s.solver
    return SolverSettings(name=o.name, rk4_steps=o.rk4_steps, dense_substeps=o.dense_substeps, max_iter=o.max_iter,
                          tol=o.tol, print_level=o.print_level, initial_guess=o.initial_guess,
                          mumps_pivot_order=None if o.mumps_pivot_order == "auto" else int(o.mumps_pivot_order),
                          decomposition=o.decomposition)


def waypoint_guess(s: Scenario, problem: OcpProblem, loop: ClosedLoop) -> InitialGuess | None:
    """The initial guess through the scenario's waypoints, or None without waypoints."""
    if s.waypoints is None:
        return None
    axes = tuple(loop.state_names.index(a) for a in s.waypoints.axes)
    return through(problem.t, problem.start, problem.goal, loop.p, axes, np.asarray(s.waypoints.points, float),
                   "through the scenario's waypoints")


def build_region(s: Scenario, loop: ClosedLoop) -> Region | None:
    """The box where the scenario's rate holds (a rate spec with a ``region``), without motion bounds yet.

    The tracking-error box is part of it when the law reads the reference (it is then required,
    see :func:`build_closed_loop`). The speed and acceleration bounds are filled in by
    :func:`erosion_cli.ocp.clearance.region_bounds`.
    """
    spec = getattr(s.tube.rate, "region", None)
    if spec is None:
        return None
    error = spec.reference_error if loop.uses_reference else None
    if error == "auto":  # sized by erosion_cli.tube.auto_region once the rate can be certified: zero for now
        box = (np.zeros(loop.n), np.zeros(loop.n))
    else:
        box = (np.asarray(error.lower, float), np.asarray(error.upper, float)) if error else None
    return Region.of_boxes((np.asarray(spec.state.lower, float), np.asarray(spec.state.upper, float)),
                           (np.asarray(spec.input.lower, float), np.asarray(spec.input.upper, float)), box)
