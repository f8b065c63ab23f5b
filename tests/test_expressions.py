"""User-defined models: the expression parser, its two back ends, scenario errors, equivalence, round trip."""

from __future__ import annotations

import ast
import copy
import shutil
from pathlib import Path

import casadi as ca
import h5py
import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from erosion_cli.model import expressions
from erosion_cli.cli.app import app
from erosion_cli.errors import InputError
from erosion_cli.model.expressions import (
    FUNCTIONS,
    MAX_DEPTH,
    MAX_LENGTH,
    Binary,
    Call,
    Name,
    Number,
    ParseError,
    Unary,
    compile_program,
    evaluate,
    parse,
)
from erosion_cli.model.models import CasadiOps, NumpyOps
from erosion_cli.scenario.build import build_closed_loop
from erosion_cli.pipeline.solving import run_solve
from erosion_cli.io.results import load_result
from erosion_cli.scenario.schema import parse_scenario
from erosion_cli.pipeline.validation import ValidationOptions, run_validation

from .conftest import SCENARIOS, scenario_dict, write_scenario

runner = CliRunner()


def value(text: str, **env) -> float:
    return float(evaluate(parse(text).tree, env, NumpyOps))


def shape(node) -> str:
    """Fully parenthesised rendering of a tree."""
    if isinstance(node, Number):
        return repr(node.value)
    if isinstance(node, Name):
        return node.name
    if isinstance(node, Unary):
        return f"({node.op}{shape(node.operand)})"
    if isinstance(node, Binary):
        return f"({shape(node.left)} {node.op} {shape(node.right)})"
    assert isinstance(node, Call)
    return f"{node.function}({', '.join(shape(a) for a in node.arguments)})"


# ------------------------------------------------------------------- the parser
@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("2^3^2", 512.0), ("2**3**2", 512.0), ("-2^2", -4.0), ("1-2-3", -4.0), ("8/4/2", 1.0),
        ("2*3+4*5", 26.0), ("-(1+2)*3", -9.0), ("2^-1", 0.5), ("--3", 3.0), ("+3 - -3", 6.0),
        ("1e-3 * 1E+3", 1.0), (".5 + 2.", 2.5), ("2.5e2", 250.0), ("(((7)))", 7.0),
        ("pi", np.pi), ("e", np.e), ("atan2(1, 0)", np.pi / 2), ("max(1, min(3, 2))", 2.0),
    ],
)
def test_precedence_and_associativity(text, expected):
    assert value(text) == pytest.approx(expected, rel=1e-15)


def test_tree_shape():
    assert shape(parse("-2^2").tree) == "(-(2.0 ^ 2.0))"
    assert shape(parse("1-2-3").tree) == "((1.0 - 2.0) - 3.0)"
    assert shape(parse("a^b^c").tree) == "(a ^ (b ^ c))"
    assert shape(parse("a*-b/c").tree) == "((a * (-b)) / c)"
    assert shape(parse("atan2(y, -x) ** 2").tree) == "(atan2(y, (-x)) ^ 2.0)"
    assert parse("v * cos(theta) + ref_x").names == {"v", "theta", "ref_x"}


def test_common_subexpressions_are_computed_once():
    law = parse("cos(t) * x")
    program = compile_program([parse("cos(t) * w + cos(t)").tree], {"w": law.tree})
    assert sum(1 for kind, payload, _ in program.steps if payload == "cos") == 1
    [out] = program.run({"t": np.array([0.3]), "x": np.array([2.0])}, NumpyOps)
    assert out[0] == pytest.approx(np.cos(0.3) ** 2 * 2.0 + np.cos(0.3), rel=1e-15)


# Arguments drawn inside each function's domain.
DOMAINS = {"asin": (-0.95, 0.95), "acos": (-0.95, 0.95), "log": (0.1, 5.0), "sqrt": (0.1, 5.0)}


@pytest.mark.parametrize("name", sorted(FUNCTIONS) + ["^", "+", "-", "*", "/", "neg"])
def test_numpy_and_casadi_agree(name):
    rng = np.random.default_rng(abs(hash(name)) % 2**32)
    lo, hi = DOMAINS.get(name, (-2.0, 2.0))
    a = rng.uniform(lo, hi, 50)
    b = rng.uniform(0.2, 2.0, 50) * rng.choice([-1.0, 1.0], 50)
    if name == "^":
        text, a = "a ^ b", np.abs(a) + 0.1
    elif name in "+-*/":
        text = f"a {name} b"
    elif name == "neg":
        text = "-a"
    else:
        text = f"{name}(a, b)" if FUNCTIONS[name] == 2 else f"{name}(a)"
    tree = parse(text).tree
    expected = evaluate(tree, {"a": a, "b": b}, NumpyOps)
    assert np.all(np.isfinite(expected))
    for kind in (ca.SX, ca.MX):
        sa, sb = kind.sym("a"), kind.sym("b")
        f = ca.Function("f", [sa, sb], [evaluate(tree, {"a": sa, "b": sb}, CasadiOps)]).map(a.size)
        np.testing.assert_allclose(np.asarray(f(a, b)).ravel(), expected, rtol=1e-13, atol=1e-15)


def test_every_function_exists_on_both_back_ends():
    for name in FUNCTIONS:
        assert callable(getattr(NumpyOps, name)) and callable(getattr(CasadiOps, name))


@pytest.mark.parametrize(
    ("text", "column", "fragment"),
    [
        ("__import__('os')", 12, "strings are not allowed"),
        ("__import__(x)", 1, "not a known function"),
        ("x.real", 2, "attribute access is not allowed"),
        ("open(x)", 1, "not a known function"),
        ("lambda", 1, "unknown name 'lambda'"),
        ("lambda x: x", 9, "unexpected character ':'"),
        ("y + 1", 1, "unknown name 'y'; the names allowed here are: x"),
        ("foo(x)", 1, "the functions are: abs, acos"),
        ("x(2)", 1, "'x' is a variable and cannot be called"),
        ("pi(2)", 1, "'pi' is a constant"),
        ("sin + 1", 1, "'sin' is a function"),
        ("atan2(x)", 1, "atan2 takes 2 arguments, found 1"),
        ("sin(x, x)", 1, "sin takes 1 argument, found 2"),
        ("x + 1 2", 7, "found number '2'"),
        ("x )", 3, "')' without a matching '('"),
        ("", 1, "empty expression"),
        ("   ", 1, "empty expression"),
        ("(x + 1", 7, "expected ')' to close the '(' at column 1"),
        ("sin(x", 6, "in the call of sin opened at column 4"),
        ("x +", 4, "found the end of the expression"),
        ("x * * x", 5, "found '*'"),
        ("x[0]", 2, "indexing is not allowed"),
        ("x == 1", 3, "comparisons and assignments are not allowed"),
        ("1e999", 1, "out of range"),
        ("2x", 2, "found name 'x'"),
        ("x; x", 2, "unexpected character ';'"),
        ("\u0663", 1, "unexpected character"),  # an Arabic-Indic digit is not a number here
    ],
)
def test_refusals(text, column, fragment):
    with pytest.raises(ParseError) as info:
        parse(text, allowed=["x"])
    assert info.value.column == column
    assert fragment in str(info.value)
    # The message shows the expression and a caret under the column.
    lines = str(info.value).splitlines()
    assert len(lines) == 3 and lines[2].index("^") - 4 == column - 1


def test_depth_and_length_limits():
    deep = "(" * (MAX_DEPTH + 1) + "x" + ")" * (MAX_DEPTH + 1)
    with pytest.raises(ParseError, match="nested deeper"):
        parse(deep)
    with pytest.raises(ParseError, match="longer than"):
        parse("x" + "+x" * MAX_LENGTH)
    chain = "x" + "+x" * ((MAX_LENGTH - 1) // 2)  # the longest chain evaluates without deep recursion trouble
    assert value(chain, x=1.0) == (MAX_LENGTH - 1) // 2 + 1
    assert value("-" * (MAX_DEPTH - 1) + "x", x=1.0) == (-1.0) ** (MAX_DEPTH - 1)


TOKENS = ["x", "y", "1", "2.5", "1e-3", "pi", "+", "-", "*", "/", "^", "**", "(", ")", ",", " ",
          "sin(", "atan2(", "max(", "sqrt(", "exp(", ".", "'", "[", "z", "__import__("]


@settings(max_examples=300, deadline=None)
@given(st.lists(st.sampled_from(TOKENS), max_size=14))
def test_random_token_strings_parse_or_fail_cleanly(tokens):
    text = "".join(tokens)
    try:
        tree = parse(text, allowed=["x", "y"]).tree
    except ParseError as exc:
        assert 1 <= exc.column <= len(text) + 1
        return
    env = {"x": np.array([0.7, -1.3]), "y": np.array([2.0, 0.4])}
    with np.errstate(all="ignore"):
        expected = np.broadcast_to(evaluate(tree, env, NumpyOps), (2,))
    sx, sy = ca.SX.sym("x"), ca.SX.sym("y")
    f = ca.Function("f", [sx, sy], [evaluate(tree, {"x": sx, "y": sy}, CasadiOps)])
    got = np.array([float(f(a, b)) for a, b in zip(env["x"], env["y"])])
    finite = np.isfinite(expected) & (np.abs(expected) < 1e100)
    np.testing.assert_allclose(got[finite], expected[finite], rtol=1e-12, atol=1e-300)


def test_the_parser_evaluates_nothing():
    """The module (inspected here with Python's own parser) calls no eval, exec, compile or import."""
    for node in ast.walk(ast.parse(Path(expressions.__file__).read_text())):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            assert node.func.id not in {"eval", "exec", "compile", "__import__"}
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            assert all(alias.name not in {"ast", "builtins"} for alias in node.names)


# --------------------------------------------------------------- scenario errors
def _unicycle_expr() -> dict:
    return scenario_dict("unicycle_expr.yaml")


def _edit(change) -> dict:
    data = copy.deepcopy(_unicycle_expr())
    change(data)
    return data


BAD = {
    "unknown_name": (lambda d: d["model"]["dynamics"].update(px="vv * cos(theta)"),
                     "model.dynamics.px", "unknown name 'vv'"),
    "syntax_in_law": (lambda d: d["feedback"]["law"].update(omega="omega + (ky"),
                      "feedback.law.omega", "expected ')'"),
    "missing_state": (lambda d: d["model"]["dynamics"].pop("theta"), "model.dynamics", "no expression for state(s) ['theta']"),
    "extra_key": (lambda d: d["feedback"]["law"].update(w="1"), "feedback.law.w", "'w' is not an input"),
    "reserved_state": (lambda d: d["model"].update(states=["px", "py", "sin"]), "model.states[2]", "reserved"),
    "ref_state": (lambda d: d["model"].update(states=["px", "py", "ref_theta"]), "model.states[2]", "starts with 'ref_'"),
    "bad_identifier": (lambda d: d["model"].update(inputs=["v", "2w"]), "model.inputs[1]", "is not a name"),
    "parameter_clash": (lambda d: d["feedback"]["parameters"].update(px=1.0), "feedback.parameters.px", "name of a state"),
    "state_input_clash": (lambda d: d["model"].update(inputs=["v", "theta"]), "model.inputs", "both a state and an input"),
    "feedback_needs_expression_model": (lambda d: d.update(model={"type": "unicycle"}), "feedback.type",
                                        "needs model.type: expression"),
    "lmi_on_nonlinear": (lambda d: d["tube"].update(rate={"method": "lmi"}), "tube.rate.method",
                         "closed-loop drift is not linear"),
    "not_text": (lambda d: d["model"]["dynamics"].update(theta=True), "model.dynamics.theta", "valid string"),
}


@pytest.mark.parametrize("case", sorted(BAD))
@pytest.mark.parametrize("command", ["check", "solve"])
def test_scenario_errors_name_the_field_and_exit_2(case, command, tmp_path):
    change, field, fragment = BAD[case]
    path = write_scenario(tmp_path / f"{case}.yaml", _edit(change))
    out = tmp_path / "never.h5"
    args = ["check", str(path)] if command == "check" else ["solve", str(path), "-o", str(out)]
    result = runner.invoke(app, args)
    assert result.exit_code == 2, result.output
    assert f"{case}.yaml:" in result.stderr and f"{field}: " in result.stderr and fragment in result.stderr
    errors = [line for line in result.stderr.strip().splitlines() if not line.endswith(" ...")]
    assert "Traceback" not in result.output and 1 <= len(errors) <= 3
    assert not out.exists()


def test_a_parse_error_shows_the_expression_with_a_caret(tmp_path):
    path = write_scenario(tmp_path / "s.yaml", _edit(lambda d: d["model"]["dynamics"].update(py="v * sin(theta) +")))
    result = runner.invoke(app, ["check", str(path)])
    lines = result.stderr.splitlines()
    assert result.exit_code == 2 and "model.dynamics.py" in lines[0] and "(column 17)" in lines[0]
    assert lines[1] == "    v * sin(theta) +" and lines[2] == "    " + " " * 16 + "^"


def test_numbers_are_accepted_as_expressions():
    data = _edit(lambda d: d["model"]["dynamics"].update(theta=0))
    loop = build_closed_loop(parse_scenario(_dump(data)))
    x, u, r = np.ones((3, 4)), np.ones((2, 4)), np.zeros((3, 4))
    assert np.all(loop.f_numpy(x, u, r)[2] == 0.0)


def _dump(data: dict) -> str:
    return yaml.safe_dump(data, sort_keys=False)


# ------------------------------------------------------ linear and open loops
def _double_integrator(model: dict, feedback: dict, rate: dict | None = None) -> dict:
    return {
        "name": "di1", "model": model, "feedback": feedback, "noise": {"g": 0.05},
        "start": [0.0, 0.0], "goal": {"state": [1.0, 0.0]}, "horizon": {"T": 2.0, "intervals": 40},
        "tube": {"delta": 0.01, "epsilon": 0.9, "rate": rate or {"method": "lmi"}},
    }


EXPR_DI = {"type": "expression", "states": ["p", "vel"], "inputs": ["f"], "parameters": {"m": 2.0},
           "dynamics": {"p": "vel", "vel": "f / m"}}
LINEAR_DI = {"type": "linear", "A": [[0.0, 1.0], [0.0, 0.0]], "B": [[0.0], [0.5]], "states": ["p", "vel"], "inputs": ["f"]}
K_DI = {"type": "linear", "K": [[-4.0, -4.0]]}


def test_a_linear_expression_model_is_detected_and_certified():
    expr = build_closed_loop(parse_scenario(_dump(_double_integrator(EXPR_DI, K_DI))))
    lin = build_closed_loop(parse_scenario(_dump(_double_integrator(LINEAR_DI, K_DI))))
    assert expr.is_linear and expr.uses_reference
    np.testing.assert_array_equal(expr.A_cl, lin.A_cl)
    np.testing.assert_array_equal(expr.B_u, lin.B_u)
    np.testing.assert_array_equal(expr.B_r, lin.B_r)
    law = {"type": "expression", "law": {"f": "f - 4*(p - ref_p) - 4*(vel - ref_vel)"}}
    same = build_closed_loop(parse_scenario(_dump(_double_integrator(EXPR_DI, law))))
    np.testing.assert_allclose(same.A_cl, lin.A_cl, rtol=0, atol=1e-15)
    # A constant term or a nonlinearity makes the loop nonlinear.
    declared = {"method": "declared", "value": 0.0}
    for dynamics in ({"p": "vel", "vel": "f / m - 1"}, {"p": "vel", "vel": "f / m - vel^3"}):
        data = _double_integrator({**EXPR_DI, "dynamics": dynamics}, {"type": "none"}, declared)
        assert not build_closed_loop(parse_scenario(_dump(data))).is_linear


def test_open_loop_expression_model_reads_no_reference():
    loop = build_closed_loop(parse_scenario(_dump(_double_integrator(EXPR_DI, {"type": "none"}))))
    assert not loop.uses_reference and loop.is_linear
    x, u = np.array([[1.0], [3.0]]), np.array([[4.0]])
    np.testing.assert_array_equal(loop.f_numpy(x, u, np.full((2, 1), 9.0)), [[3.0], [2.0]])


def test_linear_expression_model_solves_like_the_linear_model(tmp_path):
    results = {}
    for name, model in (("expr", EXPR_DI), ("lin", LINEAR_DI)):
        s = parse_scenario(_dump(_double_integrator(model, K_DI)))
        results[name] = run_solve(s)
        assert results[name].report.success
    e, lin = results["expr"], results["lin"]
    assert e.contraction.certified and e.contraction.rate == pytest.approx(lin.contraction.rate, rel=1e-9)
    np.testing.assert_allclose(e.plan.u, lin.plan.u, atol=1e-7)
    # The round trip keeps the parameters, the gain and the linear structure.
    e.save(tmp_path / "e.h5", overwrite=False)
    stored = load_result(tmp_path / "e.h5")
    assert stored.loop.is_linear and stored.loop.feedback == "linear"
    np.testing.assert_array_equal(stored.loop.A_cl, e.loop.A_cl)
    with h5py.File(tmp_path / "e.h5") as f:
        assert list(f["closed_loop"].attrs["model_parameter_names"]) == ["m"]
        assert f["closed_loop/K"].shape == (1, 2)


# ------------------------------------------------- the unicycle, built in and as expressions
@pytest.fixture(scope="module")
def unicycle_pair(solved_paper, tmp_path_factory):
    """(built-in result, its file, expression result, its file)."""
    builtin, builtin_path = solved_paper["unicycle"]
    path = SCENARIOS / "unicycle_expr.yaml"
    s = parse_scenario(path.read_text(), str(path))
    result = run_solve(s)
    target = tmp_path_factory.mktemp("expr") / "unicycle_expr.h5"
    result.save(target, overwrite=False)
    return builtin, builtin_path, result, target


def test_expression_unicycle_gives_the_same_plan(unicycle_pair):
    builtin, _, expr, _ = unicycle_pair
    assert expr.loop.model == "expression" and expr.loop.uses_reference and not expr.loop.is_linear
    assert expr.report.success
    for key in ("u", "x_ref", "x"):
        np.testing.assert_allclose(getattr(expr.plan, key), getattr(builtin.plan, key), rtol=0, atol=1e-8)
    assert expr.contraction.method == "interval" and expr.contraction.certified
    assert expr.contraction.rate == pytest.approx(builtin.contraction.rate, rel=1e-12)
    assert expr.report.objective == pytest.approx(builtin.report.objective, rel=1e-9)
    rng = np.random.default_rng(1)
    x, u, r = rng.normal(size=(3, 64)), rng.normal(size=(2, 64)), rng.normal(size=(3, 64))
    np.testing.assert_array_equal(expr.loop.f_numpy(x, u, r), builtin.loop.f_numpy(x, u, r))
    J_e, J_b = expr.loop.jacobian_function(), builtin.loop.jacobian_function()
    np.testing.assert_allclose(np.asarray(J_e(x[:, 0], u[:, 0], r[:, 0])),
                               np.asarray(J_b(x[:, 0], u[:, 0], r[:, 0])), rtol=1e-15, atol=1e-15)


def _same_validation(a: Path, b: Path, paths: int, seed: int) -> tuple:
    options = ValidationOptions(paths=paths, seed=seed, workers=1)
    va, vb = run_validation(a, options), run_validation(b, options)
    assert va.collisions.count == vb.collisions.count
    assert va.tube_exits.count == vb.tube_exits.count
    assert va.cost.mean == pytest.approx(vb.cost.mean, rel=1e-10)
    np.testing.assert_allclose(va.sample_paths, vb.sample_paths, rtol=0, atol=1e-9)
    return va.collisions.count, va.tube_exits.count


def test_expression_unicycle_gives_the_same_validation(unicycle_pair, tmp_path):
    _, builtin_path, _, expr_path = unicycle_pair
    _same_validation(builtin_path, expr_path, paths=3000, seed=5)
    # With the noise tripled in both files the counts are no longer zero, and still the same.
    copies = []
    for path in (builtin_path, expr_path):
        target = tmp_path / path.name
        shutil.copyfile(path, target)
        with h5py.File(target, "r+") as f:
            f["closed_loop/noise"][...] = 3.0 * f["closed_loop/noise"][()]
        copies.append(target)
    collisions, exits = _same_validation(*copies, paths=2000, seed=6)
    assert collisions > 0 and exits > 0


def test_expression_model_round_trip(unicycle_pair):
    _, _, result, path = unicycle_pair
    stored = load_result(path)
    loop = stored.loop
    assert (loop.model, loop.feedback) == ("expression", "expression")
    assert loop.parameters == result.loop.parameters
    assert loop.parameters["dynamics"] == ("v * cos(theta)", "v * sin(theta)", "omega")
    assert loop.uses_reference
    rng = np.random.default_rng(2)
    x, u, r = rng.normal(size=(3, 32)), rng.normal(size=(2, 32)), rng.normal(size=(3, 32))
    np.testing.assert_array_equal(loop.f_numpy(x, u, r), result.loop.f_numpy(x, u, r))
    f_a, f_b = loop.casadi_function(), result.loop.casadi_function()
    np.testing.assert_array_equal(np.asarray(f_a(x[:, 0], u[:, 0], r[:, 0])), np.asarray(f_b(x[:, 0], u[:, 0], r[:, 0])))
    with h5py.File(path) as f:
        cl = f["closed_loop"]
        assert cl.attrs["model"] == "expression"
        assert list(cl.attrs["feedback_parameter_names"]) == ["kx", "ky", "ktheta"]
        np.testing.assert_array_equal(cl.attrs["feedback_parameter_values"], [0.5, 0.5, 0.8])
        assert list(cl.attrs["dynamics"]) == ["v * cos(theta)", "v * sin(theta)", "omega"]


def test_a_tampered_expression_in_a_result_file_is_an_input_error(unicycle_pair, tmp_path):
    _, _, _, path = unicycle_pair
    target = tmp_path / "tampered.h5"
    shutil.copyfile(path, target)
    with h5py.File(target, "r+") as f:
        f["closed_loop"].attrs["dynamics"] = np.array(["v * cos(theta)", "__import__('os')", "omega"],
                                                      dtype=h5py.string_dtype())
    with pytest.raises(InputError, match="does not parse"):
        load_result(target)


# ------------------------------------------------------------ the nonlinear example
def test_kinematic_car_is_solved_and_validated(tmp_path):
    path = SCENARIOS / "kinematic_car.yaml"
    s = parse_scenario(path.read_text(), str(path))
    loop = build_closed_loop(s)
    assert loop.model == "expression" and not loop.is_linear and loop.uses_reference
    # Zero tracking error: the applied input is the feed-forward one.
    x, u = np.array([[1.0], [0.5], [0.3]]), np.array([[1.2], [0.2]])
    np.testing.assert_allclose(loop.f_numpy(x, u, x)[:, 0],
                               [1.2 * np.cos(0.3), 1.2 * np.sin(0.3), 1.2 * np.tan(0.2) / 0.5], rtol=1e-14)
    # The straight line from start to goal runs through the cone.
    cone = next(o for o in s.obstacles if o.name == "cone")
    line = np.linspace(s.start[:2], s.goal.state[:2], 101)
    assert np.min(np.linalg.norm(line - cone.center, axis=1)) < cone.radius
    result = run_solve(s)
    assert result.report.success and result.dense.min_clearance >= 0
    c = result.contraction
    assert c.method == "interval" and c.certified
    # The random samples miss the supremum (their maximum is 0 to rounding); the corners and the local
    # ascent find 0.1078 (steer and the errors at their bounds), and the branch and bound certifies
    # within its gap allowance 0.02 · max(rate, 1/T) of it.
    assert abs(c.details["sampled_raw"]) < 1e-9 and c.details["sampled_refined"] == pytest.approx(0.1078, abs=1e-4)
    region = c.details["certified_bound"]
    assert c.details["best"] <= region <= c.details["best"] + 0.02 / 5.0 + 1e-8
    # The tube uses the rate certified along the accepted plan's own tube (docs/theory.md §4.7): below the
    # region's, and with it the erosion (0.4384 with the region's rate).
    assert c.details["region_rate"] == region and c.details["rate_basis"] == "along the plan" and c.rate < region
    accepted = list(c.details["plan_rates_solved"]).index(c.rate)
    assert c.details["plan_rates_certified"][accepted] <= c.rate
    assert result.erosion.max() <= 0.38
    result.save(tmp_path / "car.h5", overwrite=False)
    v = run_validation(tmp_path / "car.h5", ValidationOptions(paths=1000, seed=0, workers=1))
    assert v.collisions.count == 0 and v.tube_exits.count == 0
