"""Interval arithmetic over CasADi SX functions: enclosures, rounding, domains and dependencies."""

from __future__ import annotations

import math
from decimal import Decimal, getcontext, localcontext
from fractions import Fraction

import casadi as ca
import numpy as np
import pytest
import yaml

from erosion_cli.tube.certify import MetricMeasure
from erosion_cli.model.expressions import FUNCTIONS, parse, compile_program
from erosion_cli.tube.interval import LIBM_RELATIVE, IntervalFunction, enclose, norm_bound
from erosion_cli.model.models import CasadiOps, NumpyOps
from erosion_cli.scenario.build import build_closed_loop
from erosion_cli.scenario.schema import Scenario

from .conftest import SCENARIOS

x, y = ca.SX.sym("x"), ca.SX.sym("y")


def one(expr, lo, hi):
    """Enclosure of a scalar expression of x over [lo, hi]."""
    a, b = enclose(ca.Function("f", [x], [expr]), [lo], [hi])
    return float(a[0]), float(b[0])


def two(expr, box):
    """Enclosure of a scalar expression of (x, y) over box ((x_lo, x_hi), (y_lo, y_hi))."""
    (a, b), (c, d) = box
    lo, hi = enclose(ca.Function("f", [x, y], [expr]), [a, c], [b, d])
    return float(lo[0]), float(hi[0])


def close(got, want, rel=1e-11):
    """An enclosure contains the exact range and is within ``rel`` of it."""
    lo, hi = got
    a, b = want
    scale = max(1.0, abs(a), abs(b))
    assert lo <= a and hi >= b, (got, want)
    assert a - lo <= rel * scale and hi - b <= rel * scale, (got, want)


@pytest.mark.parametrize("expr, lo, hi, want", [
    (ca.sin(x), 0.0, math.pi, (0.0, 1.0)),
    (ca.sin(x), -0.3, 0.4, (math.sin(-0.3), math.sin(0.4))),
    (ca.sin(x), 2.0, 5.0, (-1.0, math.sin(2.0))),
    (ca.cos(x), -0.1, 0.2, (math.cos(0.2), 1.0)),
    (ca.cos(x), 3.0, 3.5, (-1.0, math.cos(3.5))),
    (ca.cos(x), -10.0, 10.0, (-1.0, 1.0)),
    (ca.tan(x), -1.0, 1.2, (math.tan(-1.0), math.tan(1.2))),
    (ca.exp(x), -2.0, 3.0, (math.exp(-2.0), math.exp(3.0))),
    (ca.log(x), 0.5, 4.0, (math.log(0.5), math.log(4.0))),
    (ca.sqrt(x), 0.0, 2.0, (0.0, math.sqrt(2.0))),
    (ca.asin(x), -0.5, 1.0, (math.asin(-0.5), math.pi / 2)),
    (ca.acos(x), -0.5, 1.0, (0.0, math.acos(-0.5))),
    (ca.atan(x), -3.0, 2.0, (math.atan(-3.0), math.atan(2.0))),
    (ca.sinh(x), -1.0, 2.0, (math.sinh(-1.0), math.sinh(2.0))),
    (ca.cosh(x), -1.0, 2.0, (1.0, math.cosh(2.0))),
    (ca.tanh(x), -1.0, 2.0, (math.tanh(-1.0), math.tanh(2.0))),
    (ca.fabs(x), -2.0, 1.0, (0.0, 2.0)),
    (x**2, -1.0, 2.0, (0.0, 4.0)),
    (x**3, 0.5, 2.0, (0.125, 8.0)),
    (ca.power(x, 2.5), 1.0, 4.0, (1.0, 32.0)),
    (ca.power(x, -2), 1.0, 2.0, (0.25, 1.0)),
    (1 / x, 1.0, 2.0, (0.5, 1.0)),
    (-x, 1.0, 2.0, (-2.0, -1.0)),
    (2 * x, 1.0, 2.0, (2.0, 4.0)),
    (ca.sign(x), -1.0, 2.0, (-1.0, 1.0)),
    (ca.floor(x), -1.5, 2.5, (-2.0, 2.0)),
])
def test_exact_range_of_one_operation(expr, lo, hi, want):
    close(one(expr, lo, hi), want)


@pytest.mark.parametrize("expr, box, want", [
    (x * y, ((-1.0, 2.0), (-3.0, 1.0)), (-6.0, 3.0)),
    (x / y, ((1.0, 2.0), (-4.0, -1.0)), (-2.0, -0.25)),
    (x - y, ((1.0, 2.0), (0.0, 5.0)), (-4.0, 2.0)),
    (ca.fmin(x, y), ((1.0, 3.0), (0.0, 2.0)), (0.0, 2.0)),
    (ca.fmax(x, y), ((1.0, 3.0), (0.0, 2.0)), (1.0, 3.0)),
    (ca.power(x, y), ((1.0, 2.0), (1.0, 2.0)), (1.0, 4.0)),
    (ca.power(x, y), ((0.5, 2.0), (-1.0, 2.0)), (0.25, 4.0)),
    (ca.atan2(y, x), ((1.0, 2.0), (-1.0, 1.0)), (-math.pi / 4, math.pi / 4)),
    (ca.atan2(y, x), ((-2.0, -1.0), (1.0, 2.0)), (math.atan2(2.0, -1.0), math.atan2(1.0, -2.0))),
    (ca.atan2(y, x), ((-2.0, -1.0), (-1.0, 1.0)), (-math.pi, math.pi)),  # across the cut
    (ca.atan2(y, x), ((-1.0, 1.0), (-1.0, 1.0)), (-math.pi, math.pi)),  # around the origin
])
def test_exact_range_of_two_argument_operations(expr, box, want):
    close(two(expr, box), want)


def test_natural_extension_overestimates_but_contains():
    # x² − x over [0, 1] has range [−1/4, 0]; evaluated term by term it is [0, 1] − [0, 1] = [−1, 1].
    lo, hi = one(x**2 - x, 0.0, 1.0)
    assert lo <= -0.25 and hi >= 0.0
    assert lo == pytest.approx(-1.0) and hi == pytest.approx(1.0)


@pytest.mark.parametrize("op, a, b", [("+", "0.1", "0.2"), ("-", "0.1", "0.3"), ("*", "0.1", "3"),
                                      ("/", "1", "3"), ("/", "2", "7")])
def test_arithmetic_is_rounded_outwards(op, a, b):
    fa, fb = float(a), float(b)
    expr = {"+": x + y, "-": x - y, "*": x * y, "/": x / y}[op]
    lo, hi = two(expr, ((fa, fa), (fb, fb)))
    exact = {"+": Fraction(fa) + Fraction(fb), "-": Fraction(fa) - Fraction(fb),
             "*": Fraction(fa) * Fraction(fb), "/": Fraction(fa) / Fraction(fb)}[op]
    assert Fraction(lo) <= exact <= Fraction(hi)
    assert lo < hi  # the computed value alone is not an enclosure of a rounded result


def test_sqrt_is_rounded_outwards():
    lo, hi = one(ca.sqrt(x), 2.0, 2.0)
    with localcontext() as ctx:
        ctx.prec = 60
        exact = Decimal(2).sqrt()
    assert Decimal(lo) <= exact <= Decimal(hi)


# ----------------------------------------------------------- library functions
def _pi() -> Decimal:
    """π to the context's precision (the recipe of the decimal module's documentation)."""
    getcontext().prec += 2
    three = Decimal(3)
    last, t, s, n, na, d, da = 0, three, 3, 1, 0, 0, 24
    while s != last:
        last = s
        n, na = n + na, na + 8
        d, da = d + da, da + 32
        t = (t * n) / d
        s += t
    getcontext().prec -= 2
    return +s


def _sin_cos(v: Decimal) -> tuple[Decimal, Decimal]:
    """Taylor series after reduction modulo 2π, at the context's precision plus 10 digits."""
    getcontext().prec += 10
    two_pi = 2 * _pi()
    v = v - two_pi * (v / two_pi).to_integral_value()
    s, c = Decimal(0), Decimal(0)
    term, k = Decimal(1), 0
    while True:  # term = v^k / k!
        if k % 4 == 0:
            c += term
        elif k % 4 == 1:
            s += term
        elif k % 4 == 2:
            c -= term
        else:
            s -= term
        k += 1
        term = term * v / k
        if abs(term) < Decimal(10) ** (-getcontext().prec):
            break
    getcontext().prec -= 10
    return +s, +c


def _atan(v: Decimal) -> Decimal:
    """Newton's method on tan(y) = v from the double-precision value."""
    y_ = Decimal(math.atan(float(v)))
    for _ in range(6):
        s, c = _sin_cos(y_)
        y_ = y_ - (s - v * c) * c  # d/dy (s − v c) = c + v s = 1/c at the root (v = s/c)
    return y_


def _reference(name: str, v: float) -> Decimal:
    d = Decimal(v)
    if name == "exp":
        return d.exp()
    if name == "log":
        return d.ln()
    if name in ("sin", "cos", "tan"):
        s, c = _sin_cos(d)
        return {"sin": s, "cos": c, "tan": s / c}[name]
    if name in ("sinh", "cosh", "tanh"):
        e, f = d.exp(), (-d).exp()
        return {"sinh": (e - f) / 2, "cosh": (e + f) / 2, "tanh": (e - f) / (e + f)}[name]
    if name == "atan":
        return _atan(d)
    if name == "asin":
        return _atan(d / (1 - d * d).sqrt())
    if name == "acos":
        return _pi() / 2 - _atan(d / (1 - d * d).sqrt())
    raise ValueError(name)


@pytest.mark.parametrize("name, lo, hi", [("exp", -20, 20), ("log", 1e-3, 1e3), ("sin", -20, 20), ("cos", -20, 20),
                                          ("tan", -1.5, 1.5), ("sinh", -5, 5), ("cosh", -5, 5), ("tanh", -5, 5),
                                          ("atan", -20, 20), ("asin", -0.99, 0.99), ("acos", -0.99, 0.99)])
def test_numpy_library_functions_are_well_within_the_stated_tolerance(name, lo, hi):
    # The enclosures widen library results by LIBM_RELATIVE; numpy must be far more accurate than that.
    f = {"exp": np.exp, "log": np.log, "sin": np.sin, "cos": np.cos, "tan": np.tan, "sinh": np.sinh,
         "cosh": np.cosh, "tanh": np.tanh, "atan": np.arctan, "asin": np.arcsin, "acos": np.arccos}[name]
    points = np.random.default_rng(7).uniform(lo, hi, 300)
    values = f(points)  # vectorised, as in the interval code
    with localcontext() as ctx:
        ctx.prec = 50
        worst = max(abs((Decimal(float(v)) - _reference(name, float(p))) / _reference(name, float(p)))
                    for p, v in zip(points, values))
        assert worst < Decimal(LIBM_RELATIVE) / 1000


# ------------------------------------------------------------- dense sampling
#: Formulas in the expression language over x and y, with their derivatives taken by CasADi.
FORMULAS = [
    "sin(x) * cos(y) + x^2",
    "exp(-x^2) * tanh(y) - atan(x * y)",
    "sqrt(1 + x^2) / (2 + cos(y))",
    "log(2 + sin(x * y)) + abs(x - y)",
    "min(x, y^2) - max(sin(x), y)",
    "atan2(y + 3, x + 4) * cosh(y / 2)",
    "tan(x / 3) + sinh(y / 2) - asin(x / 4) + acos(y / 5)",
    "(x + 5)^2.5 - (y + 5)^(x / 4)",
    "x * sin(1 / (3 + y))",
]


def _function(text: str):
    expr = parse(text, ["x", "y"])
    program = compile_program([expr.tree])
    z = ca.SX.sym("z", 2)
    f = program.run({"x": z[0], "y": z[1]}, CasadiOps)[0]
    numpy_f = lambda a, b: program.run({"x": a, "y": b}, NumpyOps)[0]  # noqa: E731
    return z, f, numpy_f


@pytest.mark.parametrize("text", FORMULAS)
def test_enclosure_contains_dense_samples_of_values_and_derivatives(text):
    z, f, _ = _function(text)
    grad = ca.jacobian(f, z)
    hess = ca.jacobian(grad, z)
    F = ca.Function("F", [z], [ca.densify(ca.vertcat(f, ca.vec(grad), ca.vec(hess)))])
    interval = IntervalFunction(F)
    rng = np.random.default_rng(11)
    centres = rng.uniform(-3.0, 3.0, (40, 2))
    widths = rng.uniform(0.0, 1.0, (40, 2)) ** 2
    lower, upper = centres - widths, centres + widths
    lo, hi = interval(lower, upper)
    points = lower[:, None, :] + (upper - lower)[:, None, :] * rng.random((40, 500, 2))
    values = np.asarray(F.map(40 * 500)(points.reshape(-1, 2).T)).T.reshape(40, 500, -1)
    finite = np.isfinite(values)
    assert np.all((values >= lo[:, None, :]) | ~finite)
    assert np.all((values <= hi[:, None, :]) | ~finite)
    # The values match numpy's evaluation of the same formula (one tree, two back ends).
    _, _, numpy_f = _function(text)
    np.testing.assert_allclose(values[..., 0], numpy_f(points[..., 0], points[..., 1]), rtol=1e-12, atol=1e-12)


def test_degenerate_boxes_give_tight_point_enclosures():
    z, f, numpy_f = _function(FORMULAS[1])
    p = np.random.default_rng(2).uniform(-2, 2, (100, 2))
    lo, hi = enclose(ca.Function("F", [z], [f]), p, p)
    exact = numpy_f(p[:, 0], p[:, 1])
    assert np.all(lo[:, 0] <= exact) and np.all(hi[:, 0] >= exact)
    assert np.all(hi[:, 0] - lo[:, 0] <= 1e-10 * np.maximum(1, np.abs(exact)))


# -------------------------------------------------------------------- domains
@pytest.mark.parametrize("expr, lo, hi", [(ca.sqrt(x), -1.0, 1.0), (ca.log(x), 0.0, 1.0), (1 / x, -1.0, 1.0),
                                          (ca.tan(x), 1.0, 2.0), (ca.asin(x), 0.0, 1.5), (ca.acos(x), -1.5, 0.0),
                                          (ca.power(x, 0.5), -1.0, 1.0), (ca.sin(1 / x), -1.0, 1.0)])
def test_possibly_undefined_values_are_unbounded(expr, lo, hi):
    assert one(expr, lo, hi) == (-math.inf, math.inf)


def test_undefinedness_stays_with_the_outputs_that_depend_on_it():
    lo, hi = enclose(ca.Function("f", [x, y], [ca.vertcat(ca.sqrt(x), ca.sin(y))]), [-1.0, 0.0], [1.0, 1.0])
    assert (lo[0], hi[0]) == (-math.inf, math.inf)
    close((float(lo[1]), float(hi[1])), (0.0, math.sin(1.0)))


def test_unsupported_operation_is_named():
    with pytest.raises(ValueError, match="erf"):
        IntervalFunction(ca.Function("f", [x], [ca.erf(x)]))


def test_mx_functions_are_expanded():
    m = ca.MX.sym("m", 2)
    lo, hi = enclose(ca.Function("f", [m], [m[0] * ca.cos(m[1])]), [1.0, 0.0], [2.0, 0.5])
    close((float(lo[0]), float(hi[0])), (math.cos(0.5), 2.0))


def test_bad_boxes_are_refused():
    F = IntervalFunction(ca.Function("f", [x], [x]))
    with pytest.raises(ValueError):
        F([1.0], [0.0])
    with pytest.raises(ValueError):
        F([math.nan], [0.0])


def test_continuity_flag():
    assert IntervalFunction(ca.Function("f", [x], [ca.sin(x) * ca.fabs(x)])).continuous
    for expr in (ca.sign(x), ca.atan2(x, 1 + x**2), ca.if_else(x < 0, x, 2 * x), ca.floor(x)):
        assert not IntervalFunction(ca.Function("f", [x], [expr])).continuous


# --------------------------------------------------------------- dependencies
def test_dependencies_of_the_paper_unicycle_jacobian():
    s = Scenario.model_validate(yaml.safe_load((SCENARIOS / "unicycle.yaml").read_text()))
    loop = build_closed_loop(s)
    F = IntervalFunction(loop.jacobian_function())
    # Inputs (px, py, theta, v, omega, ref_px, ref_py, ref_theta): ∂f/∂x uses theta, v and the position errors.
    np.testing.assert_array_equal(F.depends_on(0), [1, 1, 1, 1, 0, 1, 1, 0])
    # In the coordinates (x, u, e) with e = x_ref − x: theta, v, e_x, e_y only.
    measure = MetricMeasure(loop, np.eye(3))
    np.testing.assert_array_equal(np.flatnonzero(measure.active), [2, 3, 5, 6])
    # J is affine in (v, e_x, e_y) jointly: the maximum of μ over their box is at its 8 vertices.
    np.testing.assert_array_equal(np.flatnonzero(measure.affine), [3, 5, 6])


def test_every_function_of_the_language_and_its_derivatives_is_supported():
    for name, arity in FUNCTIONS.items():
        args = "x" if arity == 1 else "x, y"
        z, f, _ = _function(f"{name}({args})")
        g = ca.jacobian(f, z)
        IntervalFunction(ca.Function("F", [z], [f, g, ca.jacobian(g, z)]))


def test_dense_output_layout():
    F = IntervalFunction(ca.Function("f", [x], [ca.sparsify(ca.DM([[1.0, 0.0], [0.0, 2.0]])) * x]))
    lo, hi = F([[1.0]], [[2.0]])
    np.testing.assert_allclose(F.dense(lo)[0], [[1.0, 0.0], [0.0, 2.0]], rtol=1e-15)
    np.testing.assert_allclose(F.dense(hi)[0], [[2.0, 0.0], [0.0, 4.0]], rtol=1e-15)
    assert F.dense(lo)[0, 0, 1] == 0.0 and F.dense(hi)[0, 1, 0] == 0.0  # structural zeros are exact


def test_norm_bound_holds_for_every_vector_in_the_box():
    rng = np.random.default_rng(9)
    lo = rng.normal(size=(20, 4))
    hi = lo + rng.uniform(0, 2, (20, 4))
    bound = norm_bound(lo, hi)
    points = lo[:, None] + (hi - lo)[:, None] * rng.random((20, 1000, 4))
    assert np.all(np.linalg.norm(points, axis=-1) <= bound[:, None])
    corners = np.where(np.abs(lo) > np.abs(hi), lo, hi)  # the farthest corner attains the bound
    np.testing.assert_allclose(bound, np.linalg.norm(corners, axis=-1), rtol=1e-14)
