"""The scenario file: the scenario, its loading and its JSON Schema.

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

import yaml
from pydantic import PrivateAttr, TypeAdapter, ValidationError, field_validator

from ..display import html_table
from ..errors import InputError, combine
from .checks import dimension_problems
from .obstacles import ObstacleSpec, SeparationSpec, WorkspaceSpec
from .schema_errors import format_loc, parse_loc, schema_problems, yaml_position
from .specs import (
    CostSpec,
    FeedbackSpec,
    FiniteFloat,
    GoalSpec,
    HorizonSpec,
    InputsSpec,
    ModelSpec,
    NoiseSpec,
    SolverSpec,
    Strict,
    TubeSpec,
    WaypointsSpec,
)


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
