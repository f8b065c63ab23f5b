"""Cross-field checks of a scenario: what needs the model's dimensions, and the semantic checks.

Each section has one checker returning ``(location, message)`` pairs; :func:`dimension_problems`
runs those whose sections parsed, so that one run reports every problem.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..model.expressions import Binary, Call, Name, ParseError, Unary, name_problem, parse
from .obstacles import axes_problems, obstacle_problems, separation_problems, workspace_problems
from .schema_errors import Problems, matrix_problem
from .specs import (
    DeclaredRate,
    DoubleIntegratorModel,
    ExpressionFeedback,
    ExpressionModel,
    FeedbackSpec,
    LinearFeedback,
    LinearModel,
    LmiRate,
    ModelSpec,
    PdFeedback,
    SynthesizeFeedback,
    UnicycleModel,
    UnicycleTracking,
    model_dimensions,
)

if TYPE_CHECKING:
    from .schema import Scenario

def _linear_model_problems(m: LinearModel) -> Problems:
    """Shapes of ``A``, ``B`` and the optional names of a linear model."""
    n = len(m.A)
    if n == 0:
        return [(("model", "A"), "expected a non-empty square matrix")]
    out: Problems = []
    if (p := matrix_problem(m.A, n, n, "A is n x n")):
        out.append((("model", "A"), p))
    if not m.B or not m.B[0]:
        return out + [(("model", "B"), "expected a non-empty n x p matrix")]
    if (p := matrix_problem(m.B, n, len(m.B[0]), f"B has n = {n} rows")):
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
        if (q := matrix_problem(fb.K, p, n, f"K maps the {n} states to the {p} inputs")):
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
    if fb.compare_with is not None and (q := matrix_problem(fb.compare_with.K, len(inputs), len(states),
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
    if (bad := axes_problems(("waypoints",), w.axes, states)):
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
        if (q := matrix_problem(rate.metric, n, n, "the metric P is n x n")):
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
    ok = set(type(s).model_fields) if parsed is None else parsed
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
        ({"separation"}, lambda: separation_problems(s, states)),
        ({"obstacles"}, lambda: obstacle_problems(s, states)),
        ({"workspace"}, lambda: workspace_problems(s, states)),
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
