"""The sections of a scenario file: pydantic models of the model, feedback, noise, goal, tube and solver.

Every section is :class:`Strict` (unknown keys are errors, values are frozen). The obstacle,
workspace and separation sections are in :mod:`erosion_cli.scenario.obstacles`; the scenario
itself, its loading and its JSON Schema in :mod:`erosion_cli.scenario.schema`.
"""

from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field

FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegativeFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]
UnitInterval = Annotated[float, Field(gt=0, lt=1, allow_inf_nan=False)]
Matrix = list[list[FiniteFloat]]


def _number_as_text(value: object) -> object:
    """Let a plain YAML number (``0``, ``1.5``) stand for the expression of that number."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return repr(float(value))
    return value


#: The text of an arithmetic expression (see :mod:`erosion_cli.model.expressions`); a number is accepted.
ExpressionText = Annotated[str, BeforeValidator(_number_as_text, json_schema_input_type=Union[str, float])]


class Strict(BaseModel):
    """Base of all scenario sections: unknown keys are errors, values are frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True)


# ----------------------------------------------------------------------------- model
class DoubleIntegratorModel(Strict):
    """``k`` decoupled double integrators: positions then velocities, ``v̇ = u / m``."""

    type: Literal["double_integrator"]
    axes: Annotated[int, Field(ge=1, le=300)] = 3
    mass: PositiveFloat = 1.0


class UnicycleModel(Strict):
    """Kinematic unicycle, state ``(px, py, theta)``, input ``(v, omega)``."""

    type: Literal["unicycle"]


class LinearModel(Strict):
    """General linear model ``ẋ = A x + B w`` with optional state and input names."""

    type: Literal["linear"]
    A: Matrix
    B: Matrix
    states: list[str] | None = None
    inputs: list[str] | None = None


class ExpressionModel(Strict):
    """A model given by one expression per state derivative.

    ``dynamics`` maps every state name to the expression of its derivative in
    the states, the applied inputs (by their names) and the ``parameters``.
    """

    type: Literal["expression"]
    states: Annotated[list[str], Field(min_length=1)]
    inputs: Annotated[list[str], Field(min_length=1)]
    parameters: dict[str, FiniteFloat] = {}
    dynamics: dict[str, ExpressionText]


ModelSpec = Annotated[
    Union[DoubleIntegratorModel, UnicycleModel, LinearModel, ExpressionModel], Field(discriminator="type")
]


# -------------------------------------------------------------------------- feedback
class LinearFeedback(Strict):
    """``w = u + K (x - x_ref)`` with ``K`` of shape (inputs, states)."""

    type: Literal["linear"]
    K: Matrix


class PdFeedback(Strict):
    """For the double integrator: ``w = u + kp (p − p_ref) + kd (v − v_ref)`` on every axis.

    The same law as ``linear`` with ``K = [kp·I, kd·I]``; the paper's is kp = −10, kd = −5.
    """

    type: Literal["pd"]
    kp: FiniteFloat
    kd: FiniteFloat


class UnicycleTracking(Strict):
    """The paper's unicycle tracking law with gains ``kx``, ``ky``, ``ktheta``."""

    type: Literal["unicycle_tracking"]
    kx: FiniteFloat
    ky: FiniteFloat
    ktheta: FiniteFloat


class NoFeedback(Strict):
    """Open loop: ``w = u``."""

    type: Literal["none"]


class ExpressionFeedback(Strict):
    """A feedback law given by one expression per input, for an expression model.

    ``law`` maps every input name to the applied input, an expression in the
    states, the feed-forward inputs (by their names), the references
    ``ref_<state>``, the model's parameters and the law's own ``parameters``.
    """

    type: Literal["expression"]
    law: dict[str, ExpressionText]
    parameters: dict[str, FiniteFloat] = {}


class CompareWithSpec(Strict):
    """A user's gain ``K`` (inputs × states) whose erosion and input share are reported next to the synthesized one."""

    K: Matrix


class SynthesizeFeedback(Strict):
    """For linear models: the gain ``K`` of ``w = u + K (x − x_ref)`` designed together with the metric.

    It minimises the largest erosion depth in the obstacles' coordinates while
    the feedback's deviation on the tube's edge uses at most ``input_share`` of
    every applied input's half-range (``inputs.applied``), docs/theory.md §6.2.
    ``gain_bound`` optionally bounds the spectral norm ``‖K‖₂``.
    """

    type: Literal["synthesize"]
    input_share: UnitInterval
    compare_with: CompareWithSpec | None = None
    gain_bound: PositiveFloat | None = None


FeedbackSpec = Annotated[
    Union[LinearFeedback, PdFeedback, UnicycleTracking, NoFeedback, ExpressionFeedback, SynthesizeFeedback],
    Field(discriminator="type"),
]


# ---------------------------------------------------- noise, goal, horizon, inputs, cost
class NoiseSpec(Strict):
    """Constant diffusion ``g``: a scalar (``g·I``), a diagonal list, or an (n, m) matrix."""

    g: FiniteFloat | list[FiniteFloat] | Matrix


TerminalMode = Literal["equality", "cost", "free"]


class GoalSpec(Strict):
    """Goal state and, per component, how it is imposed at ``T``."""

    state: list[FiniteFloat]
    terminal: TerminalMode | list[TerminalMode] = "equality"


class HorizonSpec(Strict):
    """Horizon ``T`` in seconds, split into ``intervals`` equal control intervals."""

    T: PositiveFloat
    intervals: Annotated[int, Field(gt=0, le=100000)]


class AppliedBoundsSpec(Strict):
    """Bounds on the applied input ``w = u + feedback(x, x_ref)`` that must hold for all t with probability 1 − δ."""

    lower: list[FiniteFloat | None] | None = None
    upper: list[FiniteFloat | None] | None = None


class InputsSpec(Strict):
    """Elementwise bounds on the feed-forward input ``u`` (``null`` entries are unbounded), and on the applied input."""

    lower: list[FiniteFloat | None] | None = None
    upper: list[FiniteFloat | None] | None = None
    applied: AppliedBoundsSpec | None = None


class CostSpec(Strict):
    """Weights of ``w_g‖x−x_guess‖² + w_u‖u‖² + w_r‖x−x_ref‖²`` and ``w_T‖x_T−goal‖²``."""

    guess: NonNegativeFloat | list[NonNegativeFloat] = 1.0
    input: NonNegativeFloat | list[NonNegativeFloat] = 0.5
    reference: NonNegativeFloat | list[NonNegativeFloat] = 1.0
    terminal: NonNegativeFloat | list[NonNegativeFloat] = 10.0


# ------------------------------------------------------------------ tube and solver
class LmiRate(Strict):
    """Contraction rate of a linear closed loop from the LMI.

    ``objective: erosion`` (default) picks (c, P) minimising the erosion depth in
    the obstacles' coordinates; ``objective: rate`` the fastest rate.
    """

    method: Literal["lmi"]
    objective: Literal["erosion", "rate"] = "erosion"


class BoxSpec(Strict):
    """Lower and upper corner of a box."""

    lower: list[FiniteFloat]
    upper: list[FiniteFloat]


class RegionSpec(Strict):
    """Region over which the closed-loop Jacobian's matrix measure is sampled.

    ``state`` bounds the state, ``input`` the feed-forward input and
    ``reference_error`` the tracking error ``x_ref − x``: a box, or ``auto`` for the
    smallest symmetric box that holds the tube of the rate certified over it
    (docs/theory.md §4.8).
    """

    state: BoxSpec
    input: BoxSpec
    reference_error: BoxSpec | Literal["auto"] | None = None


class SampledRate(Strict):
    """A sampled (not certified) bound on the matrix measure over a declared region."""

    method: Literal["sampled"]
    region: RegionSpec
    samples: Annotated[int, Field(ge=100, le=10_000_000)] = 200_000
    seed: Annotated[int, Field(ge=0)] = 0


class IntervalRate(Strict):
    """A certified bound on the matrix measure over a declared region (interval branch and bound).

    ``region`` as for ``sampled`` (``reference_error`` is required when the feedback
    law reads the reference). ``metric``: ``identity`` (Euclidean) or ``search``
    (an SDP over Jacobians at points of the region picks a constant metric for
    the erosion; the certified one with the smaller erosion is kept).
    ``tolerance``: the branch and bound stops when the bound is within
    ``tolerance · max(|best|, 1/T)`` of the best value found at a point.
    ``samples`` and ``seed``: the random points of that best value (the local ascent
    and the region's corners refine it; the certified bound does not depend on them,
    only the time to reach it: 2e4 find the same best point as 2e5 for the scenarios).
    ``max_boxes``: budget of boxes (the bound reached is still a proof).
    ``along_plan``: how many times the plan is re-solved with the rate certified along
    the previous plan's tube (docs/theory.md §4.7); 0 keeps the region's rate.
    """

    method: Literal["interval"]
    region: RegionSpec
    tolerance: Annotated[float, Field(gt=0, le=1)] = 0.02
    metric: Literal["identity", "search"] = "identity"
    samples: Annotated[int, Field(ge=100, le=10_000_000)] = 20_000
    seed: Annotated[int, Field(ge=0)] = 0
    max_boxes: Annotated[int, Field(ge=1, le=100_000_000)] = 200_000
    along_plan: Annotated[int, Field(ge=0, le=10)] = 3


class DeclaredRate(Strict):
    """A rate the user vouches for, optionally with its metric ``P``."""

    method: Literal["declared"]
    value: FiniteFloat
    metric: Matrix | None = None


RateSpec = Annotated[Union[LmiRate, SampledRate, IntervalRate, DeclaredRate], Field(discriminator="method")]


class TubeSpec(Strict):
    """Probabilistic-tube parameters (docs/theory.md §2): δ, ε, the window Δt, the rate.

    ``epsilon`` and ``window`` may be ``auto``: the values minimising the radius
    at T (any fixed values give a valid bound, so the best ones do too).
    ``split: agents`` gives every agent of ``separation.agents`` its own tube at
    level δ/k (docs/theory.md §12); ``none`` (default) one joint tube.
    ``bound``: ``theorem1`` (docs/theory.md §2), ``gaussian`` (the exact Gaussian
    tube of a linear loop with additive noise, §13; Theorem 1, with the reason,
    where it does not apply) or ``auto`` (default: the smaller radius at T of
    the two where both apply).
    """

    delta: UnitInterval
    epsilon: UnitInterval | Literal["auto"]
    window: PositiveFloat | Literal["auto"] = 0.01
    rate: RateSpec
    split: Literal["none", "agents"] = "none"
    bound: Literal["theorem1", "gaussian", "auto"] = "auto"


class SolverSpec(Strict):
    """Transcription and solver settings.

    ``name`` picks the NLP solver (IPOPT, or FATROP, which exploits the stage
    structure); ``initial_guess`` where it starts: ``auto`` (a path planned on
    the eroded free space when the straight line is blocked), ``straight``, or
    ``waypoints`` (through the scenario's ``waypoints``). ``mumps_pivot_order``
    is IPOPT's MUMPS ordering, ``auto`` by problem size (7 = MUMPS's choice,
    5 = METIS, 4 = PORD, 3 = SCOTCH). ``decomposition``: ``auto`` solves a swarm
    whose agents are coupled only by their separations agent by agent first
    (falling back to the joint NLP when that finds no plan), ``joint`` always
    solves one NLP; either way the plan must pass the same joint checks.
    """

    name: Literal["ipopt", "fatrop"] = "ipopt"
    rk4_steps: Annotated[int, Field(ge=1, le=100)] = 1
    dense_substeps: Annotated[int, Field(ge=1, le=1000)] = 10
    max_iter: Annotated[int, Field(ge=1)] = 3000
    tol: PositiveFloat = 1e-8
    print_level: Annotated[int, Field(ge=0, le=12)] = 0
    initial_guess: Literal["auto", "straight", "waypoints"] = "auto"
    mumps_pivot_order: Literal["auto", 0, 2, 3, 4, 5, 6, 7] = "auto"
    decomposition: Literal["auto", "joint"] = "auto"


class WaypointsSpec(Strict):
    """Points an initial guess passes through, in the named state coordinates (a guess, not a constraint)."""

    axes: list[str]
    points: Annotated[list[list[FiniteFloat]], Field(min_length=1)]


def model_dimensions(
    model: DoubleIntegratorModel | UnicycleModel | LinearModel | ExpressionModel,
) -> tuple[list[str], list[str]]:
    """State and input names of a model specification (before it is built)."""
    if isinstance(model, DoubleIntegratorModel):
        letters = "xyz" if model.axes <= 3 else None
        pos = [f"p{letters[i]}" if letters else f"p{i + 1}" for i in range(model.axes)]
        vel = [f"v{letters[i]}" if letters else f"v{i + 1}" for i in range(model.axes)]
        inp = [f"u{letters[i]}" if letters else f"u{i + 1}" for i in range(model.axes)]
        return pos + vel, inp
    if isinstance(model, UnicycleModel):
        return ["px", "py", "theta"], ["v", "omega"]
    if isinstance(model, ExpressionModel):
        return list(model.states), list(model.inputs)
    n = len(model.A)
    p = len(model.B[0]) if model.B and model.B[0] else 0
    states = model.states or [f"x{i + 1}" for i in range(n)]
    inputs = model.inputs or [f"u{i + 1}" for i in range(p)]
    return states, inputs
