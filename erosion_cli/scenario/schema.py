"""The scenario file: schema, loading and validation.

A scenario is one experiment: the model, its feedback law, the noise, start and
goal, horizon and grid, input bounds, cost weights, obstacles, the tube
parameters and the solver options. It is read with ``yaml.safe_load`` only and
validated with pydantic; every error names the file, the YAML line, the dotted
field path, what was found and what was expected.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal, Union

import numpy as np
import yaml
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    PrivateAttr,
    TypeAdapter,
    ValidationError,
    field_validator,
)
from scipy.optimize import linprog

from ..display import html_table
from ..errors import InputError, combine
from ..geometry.sets import DegenerateHull, hull_halfspaces
from ..model.expressions import Binary, Call, Name, ParseError, Unary, name_problem, parse
from .schema_errors import format_loc, parse_loc, schema_problems, yaml_position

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


# ------------------------------------------------------------------------ the rest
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


class PathPoint(Strict):
    """One breakpoint of a piecewise-linear motion: the translation ``offset`` at time ``t`` (seconds)."""

    t: NonNegativeFloat
    offset: list[FiniteFloat]


class MotionSpec(Strict):
    """Known motion of an obstacle, a translation without rotation: exactly one of

    * ``velocity``: constant, one value per axis (units per second), ``o(t) = velocity · t``;
    * ``path``: breakpoints ``{t, offset}`` with increasing t, ``o(t)`` linear between them and
      held before the first and after the last.

    The obstacle at time t is its shape shifted by ``o(t)`` (docs/theory.md §14).
    """

    velocity: list[FiniteFloat] | None = None
    path: list[PathPoint] | None = None


class SphereObstacle(Strict):
    """A ball (disk in 2-D) in the named state coordinates, fixed or moving (``motion``)."""

    name: str
    shape: Literal["sphere"]
    axes: list[str]
    center: list[FiniteFloat]
    radius: PositiveFloat
    motion: MotionSpec | None = None


class BoxObstacle(Strict):
    """An axis-aligned box in the named state coordinates."""

    name: str
    shape: Literal["box"]
    axes: list[str]
    lower: list[FiniteFloat]
    upper: list[FiniteFloat]
    motion: MotionSpec | None = None


class PolytopeObstacle(Strict):
    """A bounded convex polytope in the named state coordinates, fixed or moving (``motion``):
    ``{z : G z ≤ h}``, or the hull of ``vertices``.

    Each row of ``G`` is a face's outward normal (``G z ≤ h`` inside); ``vertices``
    (one point per row, at least d + 1 not on one hyperplane) give the same set
    through their convex hull (:func:`polytope_faces`).
    """

    name: str
    shape: Literal["polytope"]
    axes: list[str]
    G: Matrix | None = None
    h: list[FiniteFloat] | None = None
    vertices: Matrix | None = None
    motion: MotionSpec | None = None


ObstacleSpec = Annotated[Union[SphereObstacle, BoxObstacle, PolytopeObstacle], Field(discriminator="shape")]


class SeparationSpec(Strict):
    """Pairwise separation of agents: ``‖p_i − p_j‖ ≥ distance`` for every pair.

    ``agents`` lists each agent's position coordinates (state names, the same
    number for every agent).
    """

    agents: list[list[str]]
    distance: PositiveFloat


class WorkspaceSpec(Strict):
    """Axis-aligned box the state must stay in, in the named coordinates."""

    axes: list[str]
    lower: list[FiniteFloat]
    upper: list[FiniteFloat]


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


class Scenario(Strict):
    """One experiment, as read from a scenario file.

    Besides its fields it remembers where it came from (the file name and the
    YAML node tree), so that problems found later, when the model is built or
    the tube designed, are reported at their line and column: see :func:`error_at`.
    """

    _source: str = PrivateAttr(default="<scenario>")
    _text: str = PrivateAttr(default="")
    _root: yaml.Node | None = PrivateAttr(default=None)
    _origin: "Origin | None" = PrivateAttr(default=None)

    name: str
    description: str = ""
    model: ModelSpec
    feedback: FeedbackSpec
    noise: NoiseSpec
    start: list[FiniteFloat]
    goal: GoalSpec
    horizon: HorizonSpec
    inputs: InputsSpec = InputsSpec()
    cost: CostSpec = CostSpec()
    obstacles: list[ObstacleSpec] = []
    workspace: WorkspaceSpec | None = None
    separation: "SeparationSpec | None" = None
    waypoints: WaypointsSpec | None = None
    tube: TubeSpec
    solver: SolverSpec = SolverSpec()

    @property
    def source(self) -> str:
        """Where the scenario was read from: the file name, or ``<scenario>``, in error messages."""
        return self._source

    @property
    def text(self) -> str:
        """The YAML text it was parsed from (stored in the result file)."""
        return self._text

    @property
    def origin(self) -> "Origin | None":
        """Where its fields come from when some were changed from Python (:func:`erosion_cli.with_overrides`)."""
        return self._origin

    def __setattr__(self, name: str, value) -> None:
        if name in type(self).model_fields:
            raise TypeError(f"a Scenario cannot be changed in place (scenario.{name} = ...); make a changed copy "
                            f"with erosion_cli.with_overrides(scenario, {name}=...), which validates it again")
        super().__setattr__(name, value)

    def _summary(self) -> list[tuple[str, object]]:
        """The rows of :meth:`__repr__` and :meth:`_repr_html_`."""
        return [("model", f"{self.model.type}, feedback {self.feedback.type}"), ("start", self.start),
                ("goal", f"{self.goal.state} ({self.goal.terminal})"),
                ("horizon", f"T = {self.horizon.T:g} s, {self.horizon.intervals} intervals"),
                ("obstacles", ", ".join(o.name for o in self.obstacles) or "none"),
                ("tube", f"delta = {self.tube.delta:g}, rate method {self.tube.rate.method}"),
                ("source", self.source)]

    def __repr__(self) -> str:
        return f"Scenario({self.name!r}: " + "; ".join(f"{k} {v}" for k, v in self._summary()) + ")"

    def _repr_html_(self) -> str:
        return html_table(f"Scenario {self.name}", self._summary())

    @field_validator("obstacles")
    @classmethod
    def _unique_names(cls, obstacles: list) -> list:
        names = [o.name for o in obstacles]
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise ValueError(f"obstacle names must be unique, repeated: {duplicates}")
        return obstacles


# ---------------------------------------------------------------------- JSON Schema
#: The dialect of :func:`json_schema` (pydantic writes JSON Schema 2020-12).
SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"


def json_schema() -> dict:
    """The JSON Schema of the scenario format, from the pydantic models, for editors and other tools.

    It checks the structure: sections, keys (unknown ones are errors), types,
    choices and ranges. The checks that need the model (lengths of ``start``,
    shapes of ``K`` and ``A``, expressions that parse, a start outside the
    obstacles) are made by ``erosion check`` only.

    Returns
    -------
    dict
        A JSON Schema (draft 2020-12) with ``title`` and ``description``.
    """
    schema = Scenario.model_json_schema()
    schema.pop("title", None)
    schema.pop("description", None)
    return {
        "$schema": SCHEMA_DIALECT,
        "title": "erosion scenario",
        "description": "A scenario file of erosion (trajectory optimisation under trajectory-level chance "
                       "constraints by set erosion): model, feedback, noise, start, goal, horizon, inputs, cost, "
                       "obstacles, workspace, tube and solver. Units: seconds for times, the states' own units "
                       "elsewhere. This schema checks the structure; `erosion check FILE` checks the rest.",
        **schema,
    }


# ------------------------------------------------------------------------- loading
def _field_names() -> set[str]:
    """Every field name of every scenario section (for spelling suggestions)."""
    names: set[str] = set()
    stack = [Strict]
    while stack:
        cls = stack.pop()
        stack.extend(cls.__subclasses__())
        names.update(getattr(cls, "model_fields", {}).keys())
    return names


_KINDS = {list: "a list", int: "an integer", float: "a number", str: "a string", bool: "a boolean"}


def load_text(path: Path) -> str:
    """Read a scenario file's text, turning OS and encoding problems into InputError."""
    path = Path(path)
    if not path.exists():
        raise InputError(str(path), "no such file")
    if path.is_dir():
        raise InputError(str(path), "is a directory, expected a YAML scenario file")
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise InputError(str(path), f"cannot be read: {exc.strerror}") from None
    if b"\x00" in raw:
        raise InputError(str(path), "is a binary file, expected a YAML scenario file")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(str(path), "is not UTF-8 text, expected a YAML scenario file") from None


@dataclass(frozen=True)
class Origin:
    """Where the fields of a scenario changed from Python come from, for messages that point at them.

    Attributes
    ----------
    source : str
        The file (or ``<text>``, ``<dict>``) the scenario was first read from.
    root : yaml.Node or None
        Its YAML node tree (positions of the fields that were not changed).
    changed : dict
        Location of every changed field (``("tube", "delta")``, ``("obstacles", 1, "center")``) -> where
        messages say it comes from, e.g. ``lab.yaml, overridden by with_overrides(tube=...)``.
    """

    source: str
    root: yaml.Node | None
    changed: dict

    def locate(self, loc: tuple) -> tuple[str, int | None, int | None]:
        """``(source, line, column)`` of the field at ``loc``: the override that set it, or its place in the file.

        A location inside a changed field, or one that contains it (a section that a change made
        invalid), is the override's; the others are in the file, at their line and column.
        """
        for where, call in self.changed.items():
            if loc[:len(where)] == where or where[:len(loc)] == loc:
                return call, None, None
        line, column = yaml_position(self.root, loc) if self.root is not None else (None, None)
        return self.source, line, column


def _relocated(problem: InputError, origin: Origin) -> InputError:
    """``problem`` (found in the text of a scenario with overrides) at its place: the override or the file."""
    source, line, column = origin.locate(parse_loc(problem.field))
    return InputError(source, problem.message, field=problem.field, line=line, column=column)


def parse_scenario(text: str, source: str = "<scenario>", origin: Origin | None = None) -> Scenario:
    """Parse and validate scenario YAML text.

    Parameters
    ----------
    text : str
        The YAML document.
    source : str
        File name used in error messages.
    origin : Origin, optional
        For a scenario changed from Python: errors then point at the override or at the original file.

    Returns
    -------
    Scenario
        The validated scenario, with dimensions checked against the model.

    Raises
    ------
    InputError
        On invalid YAML, a document that is not a mapping, or any schema error.
    """
    if not text.strip():
        raise InputError(source, "is empty, expected a YAML mapping describing a scenario")
    try:
        data = yaml.safe_load(text)
        root = yaml.compose(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise InputError(
            source,
            f"invalid YAML: {problem}",
            line=mark.line + 1 if mark else None,
            column=mark.column + 1 if mark else None,
        ) from None
    if not isinstance(data, dict):
        raise InputError(
            source, f"the document is {_KINDS.get(type(data), 'a ' + type(data).__name__)}, "
            "expected a mapping of scenario fields"
        )
    try:
        scenario = Scenario.model_validate(data)
    except ValidationError as exc:
        problems = schema_problems(exc.errors(), data, root, source, _field_names())
        if origin is not None:
            problems = [_relocated(p, origin) for p in problems]
        partial, parsed = _parsed_sections(data, exc.errors())
        partial._source, partial._text, partial._root, partial._origin = source, text, root, origin
        problems += [error_at(partial, loc, message) for loc, message in dimension_problems(partial, parsed)]
        raise combine(problems) from None
    scenario._source, scenario._text, scenario._root, scenario._origin = source, text, root, origin
    problems = dimension_problems(scenario)
    if problems:
        raise combine([error_at(scenario, loc, message) for loc, message in problems])
    return scenario


def _parsed_sections(data: dict, errors: list[dict]) -> tuple[Scenario, set[str]]:
    """The top-level sections of a document that failed validation which are valid on their own.

    So that one run reports every problem: the semantic checks of the sections that
    parsed run next to the schema errors of the others (:func:`dimension_problems`).

    Returns
    -------
    Scenario
        Built without validation from the valid sections (and the defaults of absent ones);
        only the fields named in the set may be read.
    set of str
        The names of those fields.
    """
    if any(not e["loc"] for e in errors):  # a problem of the whole document: nothing is known to be valid
        return Scenario.model_construct(), set()
    failed = {e["loc"][0] for e in errors}
    values = {}
    for name, info in Scenario.model_fields.items():
        if name in failed or name not in data:
            continue
        try:
            values[name] = TypeAdapter(info.annotation).validate_python(data[name])
        except ValidationError:  # a check of the whole scenario failed on it
            failed.add(name)
    if "model" in failed and (model := _model_dimensions_only(data, errors)) is not None:
        values["model"] = model
    parsed = {name for name, info in Scenario.model_fields.items()
              if name in values or (name not in failed and not info.is_required())}
    return Scenario.model_construct(**values), parsed


#: The model fields that set the states and inputs.
_DIMENSION_FIELDS = ("axes", "A", "B", "states", "inputs")


def _model_dimensions_only(data: dict, errors: list[dict]) -> ModelSpec | None:
    """The model section without its unknown keys, when they are its only problem and none is a dimension's typo.

    Its states and inputs are then known, so the other sections can be checked against them.
    """
    found = [e for e in errors if e["loc"][0] == "model"]
    section = data.get("model")
    if not isinstance(section, dict) or not found or any(e["type"] != "extra_forbidden" for e in found):
        return None
    unknown = {e["loc"][-1] for e in found}
    if any(difflib.get_close_matches(str(key), _DIMENSION_FIELDS, cutoff=0.6) for key in unknown):
        return None
    try:
        return TypeAdapter(Scenario.model_fields["model"].annotation).validate_python(
            {k: v for k, v in section.items() if k not in unknown})
    except ValidationError:
        return None


def error_at(s: Scenario, loc: tuple, message: str) -> InputError:
    """An :class:`InputError` for the field at ``loc`` of a parsed scenario, with its file, line and column.

    Parameters
    ----------
    s : Scenario
        A scenario returned by :func:`parse_scenario` (one built otherwise has no positions).
    loc : tuple
        Location of the field, e.g. ``("tube", "rate", "method")`` or ``("obstacles", 2, "radius")``.
    message : str
        What was found and what was expected.
    """
    if s._origin is not None:
        source, line, column = s._origin.locate(tuple(loc))
        return InputError(source, message, field=format_loc(loc), line=line, column=column)
    line, column = yaml_position(s._root, loc) if s._root is not None else (None, None)
    return InputError(s._source, message, field=format_loc(loc), line=line, column=column)


def load_scenario(path: str | Path) -> Scenario:
    """Load and validate a scenario file; its text is kept as ``Scenario.text`` (stored in the result file).

    Raises
    ------
    InputError
        For a missing or unreadable file, invalid YAML or any schema error.
    """
    return parse_scenario(load_text(Path(path)), str(path))


# ----------------------------------------------------------------- dimension checks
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


def _matrix_problem(value: list, rows: int, cols: int, what: str) -> str | None:
    arr_rows = len(value)
    widths = {len(r) for r in value}
    if arr_rows != rows or widths != {cols}:
        found = f"{arr_rows} rows of lengths {sorted(widths)}" if arr_rows else "an empty matrix"
        return f"expected a {rows}x{cols} matrix ({what}), found {found}"
    return None


def polytope_faces(o: PolytopeObstacle) -> tuple[np.ndarray, np.ndarray]:
    """``(G, h)`` of a checked polytope obstacle: as given, or the faces of its vertices' convex hull.

    Raises
    ------
    DegenerateHull
        For vertices without an interior (reported by :func:`dimension_problems` first).
    """
    if o.vertices is not None:
        return hull_halfspaces(np.asarray(o.vertices, float))
    return np.asarray(o.G, float), np.asarray(o.h, float)


#: What every G, h message says: the sign convention that a wrong sign breaks.
_OUTWARD = ("each row of G is a face's outward normal, so G z <= h holds inside (a row with the wrong sign "
            "points inward; or give the corners as vertices: [[...], ...])")


def _polytope_problems(loc: tuple, o: PolytopeObstacle, d: int) -> list[tuple[tuple, str]]:
    """Either G, h or vertices; shape, boundedness and a non-empty interior of ``{z : G z ≤ h}``."""
    if o.vertices is not None:
        if o.G is not None or o.h is not None:
            return [(loc + ("vertices",), "give either vertices or G and h, not both")]
        wrong = [(loc + ("vertices", i), f"expected {d} values (one per axis), found {len(v)}")
                 for i, v in enumerate(o.vertices) if len(v) != d]
        if wrong:
            return wrong
        try:
            hull_halfspaces(np.asarray(o.vertices, float).reshape(-1, d))
        except DegenerateHull as exc:
            return [(loc + ("vertices",), f"{exc}")]
        return []
    if o.G is None or o.h is None:
        return [(loc + ("G" if o.G is None else "h",), "a polytope needs G and h (G z <= h inside, one row per face) "
                                                       "or vertices (its corners, one per row)")]
    m = len(o.G)
    if (p := _matrix_problem(o.G, m, d, f"one row per face, one column per axis ({d})")) or m == 0:
        return [(loc + ("G",), p or "expected at least one face")]
    if len(o.h) != m:
        return [(loc + ("h",), f"expected {m} values (one per row of G), found {len(o.h)}")]
    G, h = np.asarray(o.G, float), np.asarray(o.h, float)
    norms = np.linalg.norm(G, axis=1)
    if np.any(norms == 0):
        return [(loc + ("G", int(np.argmin(norms))), "a face normal is zero")]
    # Chebyshev ball: max s with G z + s ‖G_i‖ ≤ h; s > 0 means a non-empty interior.
    res = linprog(np.r_[np.zeros(d), -1.0], A_ub=np.c_[G, norms], b_ub=h,
                  bounds=[(None, None)] * d + [(None, 1e9)], method="highs")
    if res.status != 0 or -res.fun <= 1e-12:
        return [(loc + ("h",), f"the polytope {{z : G z <= h}} is empty or has no interior; {_OUTWARD}")]
    for i in range(d):
        for sign in (1.0, -1.0):
            ray = linprog(-sign * np.eye(d)[i], A_ub=G, b_ub=h, bounds=[(None, None)] * d, method="highs")
            if ray.status == 3:
                return [(loc + ("G",), f"the polytope is unbounded along {o.axes[i]}; expected a bounded obstacle: "
                                       f"{_OUTWARD}")]
    return []


Problems = list[tuple[tuple, str]]


def _linear_model_problems(m: LinearModel) -> Problems:
    """Shapes of ``A``, ``B`` and the optional names of a linear model."""
    n = len(m.A)
    if n == 0:
        return [(("model", "A"), "expected a non-empty square matrix")]
    out: Problems = []
    if (p := _matrix_problem(m.A, n, n, "A is n x n")):
        out.append((("model", "A"), p))
    if not m.B or not m.B[0]:
        return out + [(("model", "B"), "expected a non-empty n x p matrix")]
    if (p := _matrix_problem(m.B, n, len(m.B[0]), f"B has n = {n} rows")):
        out.append((("model", "B"), p))
    if m.states is not None and len(m.states) != n:
        out.append((("model", "states"), f"expected {n} names, found {len(m.states)}"))
    if m.inputs is not None and len(m.inputs) != len(m.B[0]):
        out.append((("model", "inputs"), f"expected {len(m.B[0])} names, found {len(m.inputs)}"))
    return out


def _feedback_problems(s: Scenario, states: list[str], inputs: list[str]) -> Problems:
    """The feedback law against the model: its type and the shape of ``K``."""
    m, fb = s.model, s.feedback
    n, p = len(states), len(inputs)
    out = _expression_problems(m, fb)
    if isinstance(fb, LinearFeedback):
        if (q := _matrix_problem(fb.K, p, n, f"K maps the {n} states to the {p} inputs")):
            out.append((("feedback", "K"), q))
        if isinstance(m, UnicycleModel):
            out.append((("feedback", "type"),
                        "the unicycle takes feedback type 'unicycle_tracking' or 'none', found 'linear'"))
    if isinstance(fb, UnicycleTracking) and not isinstance(m, UnicycleModel):
        out.append((("feedback", "type"), "unicycle_tracking needs model.type: unicycle"))
    if isinstance(fb, PdFeedback) and not isinstance(m, DoubleIntegratorModel):
        out.append((("feedback", "type"), "pd feedback needs model.type: double_integrator"))
    return out


def _noise_problems(s: Scenario, n: int) -> Problems:
    """``noise.g``: a scalar, a diagonal of length n or an n x m matrix."""
    g = s.noise.g
    if isinstance(g, list) and g and isinstance(g[0], list):
        widths = {len(r) for r in g}
        if len(g) != n or len(widths) != 1 or 0 in widths:
            return [(("noise", "g"), f"expected a matrix with n = {n} rows (n x m), found {len(g)} rows of "
                                     f"lengths {sorted(widths)}")]
    elif isinstance(g, list) and len(g) != n:
        return [(("noise", "g"), f"expected a diagonal of length n = {n}, found length {len(g)}")]
    return []


def _length_problems(loc: tuple, values: list, states: list[str]) -> Problems:
    """One value per state."""
    if len(values) != len(states):
        return [(loc, f"expected {len(states)} values ({', '.join(states)}), found {len(values)}")]
    return []


def _goal_problems(s: Scenario, states: list[str]) -> Problems:
    """Lengths of ``goal.state`` and ``goal.terminal``."""
    out = _length_problems(("goal", "state"), s.goal.state, states)
    if isinstance(s.goal.terminal, list) and len(s.goal.terminal) != len(states):
        out.append((("goal", "terminal"), f"expected {len(states)} modes, found {len(s.goal.terminal)}"))
    return out


#: The functions whose argument is an angle: a state read through them is one.
_ANGLE_FUNCTIONS = frozenset({"sin", "cos", "tan"})


def angle_states(m: ModelSpec) -> set[str]:
    """States that are angles in radians: the unicycle's heading, a state an expression model reads through sin/cos/tan."""
    if isinstance(m, UnicycleModel):
        return {"theta"}
    if not isinstance(m, ExpressionModel):
        return set()
    found: set[str] = set()

    def visit(node: object, inside: bool) -> None:
        if isinstance(node, Name) and inside and node.name in m.states:
            found.add(node.name)
        elif isinstance(node, Unary):
            visit(node.operand, inside)
        elif isinstance(node, Binary):
            visit(node.left, inside)
            visit(node.right, inside)
        elif isinstance(node, Call):
            for a in node.arguments:
                visit(a, inside or node.function in _ANGLE_FUNCTIONS)

    for text in m.dynamics.values():
        try:
            visit(parse(text).tree, False)
        except ParseError:  # reported at its field by the expression checks
            continue
    return found


def _state_value_problems(s: Scenario, states: list[str]) -> Problems:
    """Values of start, goal and the rate's state region: angles in radians, start and goal inside the region.

    An angle beyond ±2π is almost always in degrees. The tube has to stay inside
    ``tube.rate.region.state``, where the rate holds (the optimiser keeps it
    there), so a start, or a goal imposed by equality, outside that box has no plan;
    how far inside they must be, given the tube, is checked when the tube is
    designed (:func:`erosion_cli.ocp.diagnose.region_problems`).
    """
    n, out = len(states), []
    angles = angle_states(s.model)
    modes = s.goal.terminal if isinstance(s.goal.terminal, list) else [s.goal.terminal] * n
    region = getattr(s.tube.rate, "region", None)
    box = region.state if region is not None and len(region.state.lower) == n == len(region.state.upper) else None
    points = [(("start",), s.start, "start", [True] * n), (("goal", "state"), s.goal.state, "goal",
                                                            [mode == "equality" for mode in modes])]
    if box is not None:
        points += [(("tube", "rate", "region", "state", side), getattr(box, side), f"the region's {side} corner",
                    [False] * n) for side in ("lower", "upper")]
    for loc, values, what, imposed in points:
        if len(values) != n or len(imposed) != n:
            continue  # reported as a length problem
        for i, (name, v) in enumerate(zip(states, values)):
            if name in angles and abs(v) > 2 * np.pi:
                out.append((loc + (i,), f"{name} = {v:g} is beyond ±2π = ±6.283: angles are in radians "
                                        f"(degrees? {v:g}° is {np.radians(v):.6g} rad)"))
            elif box is not None and imposed[i] and not box.lower[i] <= v <= box.upper[i]:
                out.append((loc + (i,), f"{what}'s {name} = {v:g} lies outside tube.rate.region.state, "
                                        f"[{box.lower[i]:g}, {box.upper[i]:g}] for {name}: the contraction rate "
                                        f"holds only there and the tube must stay inside it (widen "
                                        f"tube.rate.region.state or move the {what})"))
    return out


def _bound_problems(loc: tuple, lower: list | None, upper: list | None, inputs: list[str]) -> Problems:
    """Lengths and order of one pair of input bounds at ``loc``."""
    p, out = len(inputs), []
    for key, b in (("lower", lower), ("upper", upper)):
        if b is not None and len(b) != p:
            out.append((loc + (key,), f"expected {p} values ({', '.join(inputs)}), found {len(b)}"))
    if lower is not None and upper is not None and len(lower) == len(upper):
        for i, (lo, hi) in enumerate(zip(lower, upper)):
            if lo is not None and hi is not None and lo > hi:
                out.append((loc + ("lower", i), f"lower bound {lo} exceeds upper bound {hi} for input "
                                                f"{inputs[i] if i < p else i}"))
    return out


def _synthesis_problems(s: Scenario, states: list[str], inputs: list[str]) -> Problems:
    """``feedback: synthesize``: a linear model, finite applied bounds on every input, an LMI rate, K's shape."""
    fb = s.feedback
    if not isinstance(fb, SynthesizeFeedback):
        return []
    if isinstance(s.model, UnicycleModel):
        return [(("feedback", "type"), "synthesize needs a linear model (double_integrator, linear, or an "
                                       "expression model that is linear); found the unicycle")]
    out: Problems = []
    applied = s.inputs.applied
    for key in ("lower", "upper"):
        values = getattr(applied, key) if applied is not None else None
        if values is None or len(values) != len(inputs) or any(v is None for v in values):
            out.append((("inputs", "applied", key) if applied is not None else ("inputs",),
                        f"synthesize needs finite inputs.applied.{key} bounds on every input "
                        f"({', '.join(inputs)}): the input share is a fraction of the applied input's half-range"))
    if applied is not None and not out:
        for i, (lo, hi) in enumerate(zip(applied.lower, applied.upper)):
            if not lo < hi:
                out.append((("inputs", "applied", "lower", i), f"synthesize needs lower < upper, found {lo} and "
                                                               f"{hi} for input {inputs[i]}"))
    if not isinstance(s.tube.rate, LmiRate) or s.tube.rate.objective != "erosion":
        out.append((("tube", "rate"), "synthesize designs the metric with the gain: expected "
                                      "{method: lmi, objective: erosion}"))
    if fb.compare_with is not None and (q := _matrix_problem(fb.compare_with.K, len(inputs), len(states),
                                                             f"K maps the {len(states)} states to the "
                                                             f"{len(inputs)} inputs")):
        out.append((("feedback", "compare_with", "K"), q))
    return out


def _input_problems(s: Scenario, inputs: list[str]) -> Problems:
    """The feed-forward and the applied input bounds."""
    out = _bound_problems(("inputs",), s.inputs.lower, s.inputs.upper, inputs)
    if s.inputs.applied is not None:
        out += _bound_problems(("inputs", "applied"), s.inputs.applied.lower, s.inputs.applied.upper, inputs)
    return out


def _waypoint_problems(s: Scenario, states: list[str]) -> Problems:
    """Waypoints in known coordinates, one value per axis, and the initial guess that uses them."""
    w = s.waypoints
    if w is None:
        if s.solver.initial_guess == "waypoints":
            return [(("solver", "initial_guess"), "'waypoints' needs a top-level 'waypoints' section "
                                                  "{axes: [...], points: [[...], ...]}")]
        return []
    if (bad := _axes_problems(("waypoints",), w.axes, states)):
        return bad
    return [(("waypoints", "points", i), f"expected {len(w.axes)} values (one per axis), found {len(pt)}")
            for i, pt in enumerate(w.points) if len(pt) != len(w.axes)]


def _cost_problems(s: Scenario, n: int, p: int) -> Problems:
    """Every weight list has one entry per component."""
    out = []
    for key, size in (("guess", n), ("input", p), ("reference", n), ("terminal", n)):
        w = getattr(s.cost, key)
        if isinstance(w, list) and len(w) != size:
            out.append((("cost", key), f"expected a scalar or {size} weights, found {len(w)}"))
    return out


def _axes_problems(loc: tuple, axes: list[str], states: list[str]) -> Problems:
    """A non-empty list of distinct state names."""
    bad = [a for a in axes if a not in states]
    if bad:
        return [(loc + ("axes",), f"unknown coordinate(s) {bad}; the model's states are {states}")]
    if len(set(axes)) != len(axes) or not axes:
        return [(loc + ("axes",), "expected a non-empty list of distinct state names")]
    return []


def _box_order_problems(loc: tuple, lower: list[float], upper: list[float], d: int) -> Problems:
    """``lower`` and ``upper`` have d values each and lower < upper."""
    out = [(loc + (key,), f"expected {d} values (one per axis), found {len(v)}")
           for key, v in (("lower", lower), ("upper", upper)) if len(v) != d]
    if not out:
        out = [(loc + ("lower", j), f"lower {lo} must be below upper {hi}")
               for j, (lo, hi) in enumerate(zip(lower, upper)) if not lo < hi]
    return out


def _obstacle_problems(s: Scenario, states: list[str]) -> Problems:
    """Axes and shape data of every obstacle."""
    out: Problems = []
    for i, o in enumerate(s.obstacles):
        loc = ("obstacles", i)
        if (bad := _axes_problems(loc, o.axes, states)):
            out += bad
            continue
        d = len(o.axes)
        if isinstance(o, SphereObstacle):
            if len(o.center) != d:
                out.append((loc + ("center",), f"expected {d} values (one per axis), found {len(o.center)}"))
        elif isinstance(o, PolytopeObstacle):
            out += _polytope_problems(loc, o, d)
        else:
            out += _box_order_problems(loc, o.lower, o.upper, d)
        if o.motion is not None:
            out += _motion_problems(loc + ("motion",), o.motion, d)
    return out


def _motion_problems(loc: tuple, m: MotionSpec, d: int) -> Problems:
    """Exactly one of velocity and path, one value per axis, path times increasing."""
    if (m.velocity is None) == (m.path is None):
        return [(loc, "expected exactly one of 'velocity' (one value per axis) and 'path' (a list of "
                      "{t, offset} breakpoints)")]
    if m.velocity is not None:
        if len(m.velocity) != d:
            return [(loc + ("velocity",), f"expected {d} values (one per axis), found {len(m.velocity)}")]
        return []
    if not m.path:
        return [(loc + ("path",), "expected at least one breakpoint {t, offset}")]
    out: Problems = [(loc + ("path", i, "offset"), f"expected {d} values (one per axis), found {len(q.offset)}")
                     for i, q in enumerate(m.path) if len(q.offset) != d]
    out += [(loc + ("path", i, "t"), f"times must increase: {q.t:g} s does not come after {m.path[i - 1].t:g} s")
            for i, q in enumerate(m.path) if i > 0 and not q.t > m.path[i - 1].t]
    return out


def _workspace_problems(s: Scenario, states: list[str]) -> Problems:
    """Axes and bounds of the workspace box."""
    w = s.workspace
    if w is None:
        return []
    return _axes_problems(("workspace",), w.axes, states) or _box_order_problems(("workspace",), w.lower, w.upper,
                                                                                   len(w.axes))


def _separation_problems(s: Scenario, states: list[str]) -> Problems:
    """At least two agents, each with the same number of distinct, unshared state names."""
    if s.separation is None:
        return []
    agents = s.separation.agents
    if len(agents) < 2:
        return [(("separation", "agents"), f"expected at least 2 agents, found {len(agents)}")]
    if len({len(a) for a in agents}) != 1:
        return [(("separation", "agents"), "every agent needs the same number of coordinates")]
    out: Problems = []
    for i, a in enumerate(agents):
        bad = [x for x in a if x not in states]
        if bad or not a or len(set(a)) != len(a):
            out.append((("separation", "agents", i), f"expected distinct state names, found {a}"
                        + (f"; unknown: {bad}" if bad else "")))
    used = [x for a in agents for x in a]
    if len(set(used)) != len(used):
        out.append((("separation", "agents"), "agents must not share coordinates"))
    return out


def _tube_problems(s: Scenario, n: int, p: int) -> Problems:
    """The window against the horizon, the rate's region and metric against the dimensions."""
    out: Problems = []
    if s.tube.window != "auto" and not s.tube.window < s.horizon.T:
        out.append((("tube", "window"), f"the window {s.tube.window} s must be shorter than horizon.T = "
                                        f"{s.horizon.T} s"))
    rate = s.tube.rate
    region = getattr(rate, "region", None)
    for key, size in (("state", n), ("input", p), ("reference_error", n)) if region is not None else ():
        box = getattr(region, key)
        if box is None or box == "auto":
            continue
        loc = ("tube", "rate", "region", key)
        wrong = [(loc + (side,), f"expected {size} values, found {len(getattr(box, side))}")
                 for side in ("lower", "upper") if len(getattr(box, side)) != size]
        out += wrong or [(loc + ("lower", j), f"lower {lo} must be below upper {hi}")
                         for j, (lo, hi) in enumerate(zip(box.lower, box.upper)) if not lo < hi]
    if isinstance(rate, DeclaredRate) and rate.metric is not None:
        if (q := _matrix_problem(rate.metric, n, n, "the metric P is n x n")):
            out.append((("tube", "rate", "metric"), q))
        else:
            P = np.asarray(rate.metric)
            if not np.allclose(P, P.T) or np.linalg.eigvalsh((P + P.T) / 2).min() <= 0:
                out.append((("tube", "rate", "metric"), "expected a symmetric positive definite matrix"))
    if isinstance(rate, LmiRate) and isinstance(s.model, UnicycleModel):
        out.append((("tube", "rate", "method"),
                    "lmi needs a linear closed loop; use 'interval', 'sampled' or 'declared' for the unicycle"))
    return out + _split_problems(s)


def _split_problems(s: Scenario) -> Problems:
    """``tube.split: agents``: a separation section naming the agents, an LMI rate, a given gain.

    Whether the closed loop splits into one block per agent is checked when the
    tube is designed (:mod:`erosion_cli.tube.agents`).
    """
    if s.tube.split != "agents":
        return []
    loc = ("tube", "split")
    out: Problems = []
    if s.separation is None:
        out.append((loc, "agents needs a separation section: separation.agents names each agent's position "
                         "coordinates, and every agent gets its own tube"))
    if not isinstance(s.tube.rate, LmiRate):
        out.append((loc, f"agents needs tube.rate.method: lmi (a linear closed loop whose LMI splits into one "
                         f"block per agent), found {s.tube.rate.method!r}"))
    if isinstance(s.feedback, SynthesizeFeedback):
        out.append((loc, "agents cannot be combined with feedback: synthesize yet (the gain is designed for one "
                         "joint tube); give the gain (feedback: linear or pd)"))
    return out


def dimension_problems(s: Scenario, parsed: set[str] | None = None) -> Problems:
    """Cross-field checks that need the model's dimensions, one checker per section, and semantic checks.

    Whether an expression model is linear (for ``rate: {method: lmi}``) is
    checked when the closed loop is built (:mod:`erosion_cli.scenario.build`).

    Parameters
    ----------
    s : Scenario
    parsed : set of str, optional
        The top-level fields that are valid (default: all). A checker runs only when
        every section it reads is among them, so that a document with schema errors
        still gets the checks of its other sections.

    Returns
    -------
    list of (location, message)
        Empty when the scenario is consistent.
    """
    ok = set(Scenario.model_fields) if parsed is None else parsed
    if "model" not in ok:
        return []
    m = s.model
    if isinstance(m, LinearModel) and (out := _linear_model_problems(m)):
        return out
    states, inputs = model_dimensions(m)
    n, p = len(states), len(inputs)
    out = [(("model", "states"), "state names must be unique")] if len(set(states)) != n else []
    checks = (
        ({"feedback"}, lambda: _feedback_problems(s, states, inputs)),
        ({"noise"}, lambda: _noise_problems(s, n)),
        ({"start"}, lambda: _length_problems(("start",), s.start, states)),
        ({"goal"}, lambda: _goal_problems(s, states)),
        ({"start", "goal", "tube"}, lambda: _state_value_problems(s, states)),
        ({"inputs"}, lambda: _input_problems(s, inputs)),
        ({"feedback", "inputs", "tube"}, lambda: _synthesis_problems(s, states, inputs)),
        ({"cost"}, lambda: _cost_problems(s, n, p)),
        ({"separation"}, lambda: _separation_problems(s, states)),
        ({"obstacles"}, lambda: _obstacle_problems(s, states)),
        ({"workspace"}, lambda: _workspace_problems(s, states)),
        ({"waypoints", "solver"}, lambda: _waypoint_problems(s, states)),
        ({"tube", "horizon", "separation", "feedback"}, lambda: _tube_problems(s, n, p)),
    )
    for needs, check in checks:
        if needs <= ok:
            out += check()
    return out


def _expression_problems(m: ModelSpec, fb: FeedbackSpec) -> list[tuple[tuple, str]]:
    """Names and formulas of an expression model and an expression feedback law.

    Every expression is parsed with the names it may use, so that a syntax
    error or an unknown name is reported at its field, e.g. ``model.dynamics.px``.
    """
    if isinstance(fb, ExpressionFeedback) and not isinstance(m, ExpressionModel):
        return [(("feedback", "type"), f"feedback type 'expression' needs model.type: expression, found {m.type!r}")]
    if not isinstance(m, ExpressionModel):
        return []
    out: list[tuple[tuple, str]] = []
    for key in ("states", "inputs"):
        for i, name in enumerate(getattr(m, key)):
            if (q := name_problem(name)) is not None:
                out.append((("model", key, i), q))
    if len(set(m.inputs)) != len(m.inputs):
        out.append((("model", "inputs"), "input names must be unique"))
    if (both := sorted(set(m.states) & set(m.inputs))):
        out.append((("model", "inputs"), f"names used for both a state and an input: {both}"))
    variables = set(m.states) | set(m.inputs)
    for name in m.parameters:
        if (q := name_problem(name)) is not None:
            out.append((("model", "parameters", name), q))
        elif name in variables:
            out.append((("model", "parameters", name), f"parameter {name!r} has the name of a state or an input"))
    if isinstance(fb, ExpressionFeedback):
        for name in fb.parameters:
            if (q := name_problem(name)) is not None:
                out.append((("feedback", "parameters", name), q))
            elif name in variables or name in m.parameters:
                out.append((("feedback", "parameters", name),
                            f"parameter {name!r} has the name of a state, an input or a model parameter"))
    if out:
        return out
    out += _formula_problems(("model", "dynamics"), m.dynamics, m.states, "state",
                             [*m.states, *m.inputs, *m.parameters])
    if isinstance(fb, ExpressionFeedback):
        references = [f"ref_{x}" for x in m.states]
        out += _formula_problems(("feedback", "law"), fb.law, m.inputs, "input",
                                 [*m.states, *m.inputs, *references, *m.parameters, *fb.parameters])
    return out


def _formula_problems(loc: tuple, formulas: dict[str, str], keys: list[str], what: str,
                      allowed: list[str]) -> list[tuple[tuple, str]]:
    """One parsable expression per key, no expression for anything else."""
    out: list[tuple[tuple, str]] = []
    missing = [k for k in keys if k not in formulas]
    if missing:
        out.append((loc, f"no expression for {what}(s) {missing}; expected one per {what}: {keys}"))
    for key, text in formulas.items():
        if key not in keys:
            out.append((loc + (key,), f"{key!r} is not {'an' if what[0] in 'aeiou' else 'a'} {what}; "
                                      f"expected one expression per {what}: {keys}"))
            continue
        try:
            parse(text, allowed)
        except ParseError as exc:
            out.append((loc + (key,), str(exc)))
    return out

