"""Non-smooth models in the interval certificate (issue 23): kinks, Clarke gradients, jumps, and a fuzz test.

The false certificate this guards against: ``py' = vy + a (|py + 1| − |py − 1|)/2`` with a = 2 and the law
``vy + (ref_py − py)`` has ``J = diag(−1, 2 sat'(py) − 1)``, so sup μ₂ = +1 on |py| < 1. CasADi's derivative of
``abs`` is ``sign``, whose own derivative is a structural zero; ``py`` was taken for an affine coordinate, fixed
at the ends of its box where sat' = 0, and the rate "certified" at −1.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import minimize

from erosion_cli.tube.certify import branch_and_bound, drift_discontinuity, sampled_supremum
from erosion_cli.tube.measure import MetricMeasure
from erosion_cli.tube.rewrite import rewritten_jacobian
from erosion_cli.errors import InputError, InternalError
from erosion_cli.tube.interval import IntervalFunction

from .test_certify import box_region, expression_loop, measures_at

SATURATION_ABS = "(abs({s} + 1) - abs({s} - 1)) / 2"
SATURATION_MINMAX = "max(-1, min(1, {s}))"


def saturating_loop(saturation: str, a: float = 2.0):
    """The issue's model with the proportional law folded in: a' = −a + w, b' = −b + a·sat(b)."""
    return expression_loop({"a": "-a + w", "b": f"-b + k * {saturation.format(s='b')}"}, parameters={"k": a})


def certify(loop, region, P=None, tolerance=0.02, max_boxes=50_000, samples=2000, seed=0, starts=20):
    measure = MetricMeasure(loop, np.eye(loop.n) if P is None else P)
    found = sampled_supremum(measure, region, samples, seed, starts)
    return measure, found, branch_and_bound(measure, region, found.refined, found.point, tolerance, 1.0, max_boxes)


# ------------------------------------------------------------ the model
@pytest.mark.parametrize("saturation", [SATURATION_ABS, SATURATION_MINMAX], ids=["abs", "min-max"])
def test_the_saturating_model_is_certified_at_its_true_supremum(saturation):
    loop = saturating_loop(saturation)
    region = box_region([-1.0, -1.5], [1.0, 1.5])
    measure, found, cert = certify(loop, region)
    # b reaches a kink: it may not be taken for an affine coordinate, fixed at the ends of its box.
    assert not measure.affine[1]
    assert found.refined == pytest.approx(1.0, abs=1e-12)
    assert 1.0 <= cert.bound <= 1.0 + 0.02 + 1e-6 and cert.converged


def test_the_saturating_scenario_is_certified_at_plus_one(tmp_path):
    from erosion_cli.scenario.schema import load_scenario
    from erosion_cli.pipeline.solving import set_up

    path = tmp_path / "saturating.yaml"
    path.write_text(SATURATING_SCENARIO)
    c = set_up(load_scenario(path)).tube.contraction
    assert c.method == "interval" and c.certified
    assert 1.0 <= c.rate <= 1.02 + 1e-6
    assert c.details.certified_bound >= c.details.best >= c.details.sampled_refined - 1e-12
    assert c.details.gap >= 0


SCENARIO_DRIFTS = {  # the py dynamics of SATURATING_SCENARIO, other kinks of the same kind
    "dead zone": "vy + a * (py - (abs(py + 0.3) - abs(py - 0.3)) / 2)",
    "hat": "vy + a * max(0, 1 - abs(py))",
    "leaky switch": "vy + max(a * py, 0.2 * py)",
    "oblique kink": "vy + 0.8 * abs(py - px)",
}


@pytest.mark.parametrize("drift", SCENARIO_DRIFTS.values(), ids=SCENARIO_DRIFTS.keys())
def test_kinked_scenarios_are_certified_at_least_at_their_sampled_supremum(tmp_path, drift):
    from erosion_cli.scenario.schema import load_scenario
    from erosion_cli.pipeline.solving import set_up
    from erosion_cli.scenario.build import build_closed_loop, build_region

    path = tmp_path / "kinked.yaml"
    path.write_text(SATURATING_SCENARIO.replace("vy + a * (abs(py + 1) - abs(py - 1)) / 2", drift))
    s = load_scenario(path)
    c = set_up(s).tube.contraction
    loop = build_closed_loop(s)
    region = build_region(s, loop)
    z = region.lower + (region.upper - region.lower) * np.random.default_rng(7).random((20_000, region.lower.size))
    sampled = measures_at(loop, np.eye(2), z).max()
    assert c.certified and c.details.gap >= 0
    assert sampled - 1e-9 <= c.rate <= sampled + 0.02 * max(abs(sampled), 1.0) + 1e-6


def test_a_bound_below_a_value_found_is_refused_as_an_internal_error(monkeypatch):
    loop = saturating_loop(SATURATION_ABS)
    region = box_region([-1.0, -1.5], [1.0, 1.5])
    measure = MetricMeasure(loop, np.eye(2))
    real = measure.bounds

    def too_low(lower, upper, above=-np.inf, allowance=0.0):
        bound, value, score = real(lower, upper, above, allowance)
        return bound - 3.0, value, score

    monkeypatch.setattr(measure, "bounds", too_low)
    with pytest.raises(InternalError, match="below the value"):
        branch_and_bound(measure, region, 1.0, np.zeros(5), 0.02, 1.0, 1000)


# -------------------------------------------------- closed enclosures of jumps
def _enclosure(expr, symbols, lower, upper):
    return IntervalFunction(ca.Function("f", symbols, [expr]))(np.array(lower, float), np.array(upper, float))


def test_sign_floor_ceil_and_comparisons_enclose_their_limits():
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    assert tuple(np.ravel(_enclosure(ca.sign(x), [x], [0.0], [1.0]))) == (-1.0, 1.0)  # sign(0⁻) = −1
    assert tuple(np.ravel(_enclosure(ca.sign(x), [x], [0.0], [0.0]))) == (-1.0, 1.0)
    assert tuple(np.ravel(_enclosure(ca.sign(x), [x], [0.5], [1.0]))) == (1.0, 1.0)
    assert tuple(np.ravel(_enclosure(ca.floor(x), [x], [2.0], [2.5]))) == (1.0, 2.0)
    assert tuple(np.ravel(_enclosure(ca.ceil(x), [x], [1.5], [2.0]))) == (2.0, 3.0)
    for expr in (x < y, x <= y, x == y, x != y):  # touching at x = y = 1: undecided
        assert tuple(np.ravel(_enclosure(expr, [x, y], [0.0, 1.0], [1.0, 2.0]))) == (0.0, 1.0)
    assert tuple(np.ravel(_enclosure(x < y, [x, y], [0.0, 1.5], [1.0, 2.0]))) == (1.0, 1.0)
    assert tuple(np.ravel(_enclosure(x < y, [x, y], [2.5, 1.5], [3.0, 2.0]))) == (0.0, 0.0)


def test_the_derivative_of_a_kink_encloses_its_clarke_gradient_on_a_box_ending_at_it():
    # |x| on [0, 1]: the Clarke gradient at 0 is [−1, 1]; max(x, 2 − x) on [1, 2]: at 1 it is [−1, 1].
    loop = expression_loop({"a": "abs(a) + w", "b": "max(b, 2 - b)"})
    J = IntervalFunction(rewritten_jacobian(loop))  # inputs x (2), u (1), r (2)
    lo, hi = J(np.array([0.0, 1.0, 0.0, 0.0, 0.0]), np.array([1.0, 2.0, 0.0, 0.0, 0.0]))
    dense = J.dense(np.vstack([lo, hi]))
    assert dense[0, 0, 0] == -1.0 and dense[1, 0, 0] == 1.0
    assert dense[0, 1, 1] == -1.0 and dense[1, 1, 1] == 1.0


# ----------------------------------------------------------------------- jumps
def test_a_drift_through_atan2_across_its_cut_is_refused_and_off_it_is_not():
    loop = expression_loop({"a": "atan2(b, a) + w", "b": "-b"})
    assert drift_discontinuity(loop, box_region([-1.0, -1.0], [1.0, 1.0])) == ("atan2",)
    assert drift_discontinuity(loop, box_region([0.5, -1.0], [1.0, 1.0])) == ()  # a > 0: no cut
    assert drift_discontinuity(saturating_loop(SATURATION_ABS), box_region([-1.0, -1.5], [1.0, 1.5])) == ()


def test_a_jump_in_the_input_alone_is_not_a_discontinuity_in_the_state():
    loop = expression_loop({"a": "-a + atan2(w, -1)", "b": "-b"})
    assert drift_discontinuity(loop, box_region([-1.0, -1.0], [1.0, 1.0], p=1)) == ()


def test_solve_refuses_an_interval_rate_for_a_drift_that_jumps(tmp_path):
    from erosion_cli.scenario.schema import load_scenario
    from erosion_cli.pipeline.solving import set_up

    path = tmp_path / "jump.yaml"
    path.write_text(SATURATING_SCENARIO.replace('"vy + a * (abs(py + 1) - abs(py - 1)) / 2"',
                                                '"vy + 0.1 * atan2(py, px)"'))
    with pytest.raises(InputError) as caught:
        set_up(load_scenario(path))
    assert caught.value.field == "tube.rate.method" and "atan2" in caught.value.message
    assert "Lipschitz" in caught.value.message and caught.value.exit_code == 2


def test_the_motion_bound_between_nodes_refuses_a_drift_that_jumps():
    """atan2 across its cut (a < 0, b = 0): the Jacobian is bounded there but the velocity jumps."""
    from erosion_cli.ocp.clearance import region_bounds

    loop = expression_loop({"a": "-a + w", "b": "-b + 0.1 * atan2(b, a)"})
    with pytest.raises(ValueError, match="atan2"):
        region_bounds(loop, box_region([-1.0, -1.0], [-0.5, 1.0]))
    assert np.all(np.isfinite(region_bounds(loop, box_region([0.5, -1.0], [1.0, 1.0])).acceleration))


def test_a_min_max_saturation_has_a_finite_motion_bound_that_holds(tmp_path):
    """fmin/fmax in the drift: |ẍ| is enclosed through the Clarke gradient, not refused as unbounded."""
    from erosion_cli.ocp.clearance import region_bounds
    from erosion_cli.scenario.schema import load_scenario
    from erosion_cli.scenario.build import build_closed_loop, build_region

    path = tmp_path / "minmax.yaml"
    path.write_text(SATURATING_SCENARIO.replace("(abs(py + 1) - abs(py - 1)) / 2", "max(-1, min(1, py))"))
    s = load_scenario(path)
    loop = build_closed_loop(s)
    region = region_bounds(loop, build_region(s, loop))
    assert np.all(np.isfinite(region.acceleration))
    # Independent check: |J f| at random points of the region, with x_ref = x + e held.
    rng = np.random.default_rng(3)
    z = region.lower + (region.upper - region.lower) * rng.random((4000, region.lower.size))
    x, u, e = z[:, :2], z[:, 2:4], z[:, 4:]
    a = 2.0
    sat_slope = (np.abs(x[:, 1]) < 1.0).astype(float)
    vy = u[:, 1] + e[:, 1]  # the law vy + kp (ref_py − py) with kp = 1 and ref = x + e
    fy = vy + a * np.clip(x[:, 1], -1, 1)
    accel_y = (a * sat_slope - 1.0) * fy  # ∂f_y/∂py · f_y (f_y does not depend on px)
    assert np.abs(accel_y).max() <= region.acceleration[1] + 1e-9


# ------------------------------------------------------------------- fuzz test
KINKS = (
    lambda s, r: SATURATION_ABS.format(s=s),
    lambda s, r: SATURATION_MINMAX.format(s=s),
    lambda s, r: f"({s} - {SATURATION_ABS.format(s=s)})",  # dead zone
    lambda s, r: f"(max(0, {s} - {r:.3f}) + min(0, {s} + {r:.3f}))",  # dead zone of half-width r
    lambda s, r: f"max(0, 1 - abs({s}))",  # hat
    lambda s, r: f"abs({s})",
    lambda s, r: f"max({s}, {r:.3f} * {s})",  # leaky switch
    lambda s, r: f"min({s}, -{r:.3f})",
)
SMOOTH = (
    lambda s, r: f"tanh({s})",
    lambda s, r: f"sin({s})",
    lambda s, r: f"({s}) * ({s}) / (1 + ({s}) * ({s}))",
)


def random_model(rng: np.random.Generator) -> dict[str, str]:
    """Two states a, b and the input w: a linear part and one to three kinked or smooth terms per state."""
    states = ("a", "b")
    out = {}
    for name in states:
        terms = [f"{rng.uniform(-2, 0.5):.3f} * {name}", f"{rng.uniform(-1, 1):.3f} * {states[1 - (name == 'b')]}"]
        if name == "a":
            terms.append("w")
        for _ in range(rng.integers(1, 4)):
            pick = KINKS if rng.random() < 0.75 else SMOOTH
            phi = pick[rng.integers(len(pick))]
            argument = f"({rng.uniform(-1.5, 1.5):.3f} * a + {rng.uniform(-1.5, 1.5):.3f} * b + " \
                       f"{rng.uniform(-0.5, 0.5):.3f})"
            terms.append(f"{rng.uniform(-2, 2):.3f} * {phi(argument, rng.uniform(0.1, 0.8))}")
        out[name] = " + ".join(terms)
    return out


def independent_maximum(loop, P, region, rng: np.random.Generator) -> float:
    """Largest μ_P(J) found by dense sampling and a short local ascent, without MetricMeasure (an estimate)."""
    z = region.lower + (region.upper - region.lower) * rng.random((3000, region.lower.size))
    grid = np.stack(np.meshgrid(np.linspace(region.lower[0], region.upper[0], 41),
                                np.linspace(region.lower[1], region.upper[1], 41)), -1).reshape(-1, 2)
    z_grid = np.tile(0.5 * (region.lower + region.upper), (grid.shape[0], 1))
    z_grid[:, :2] = grid
    z = np.vstack([z, z_grid])
    mu = measures_at(loop, P, z)
    best = float(mu.max())
    jacobian = loop.jacobian_function()
    for i in np.argsort(mu)[::-1][:1]:
        res = minimize(lambda q: -float(measures_at(loop, P, np.clip(q, region.lower, region.upper)[None],
                                                    jacobian)[0]),
                       z[i], method="Nelder-Mead", options={"maxiter": 100, "xatol": 1e-9, "fatol": 1e-12})
        best = max(best, -float(res.fun))
    return best


FUZZ_MODELS = 200


def test_fuzz_the_certificate_is_never_below_the_sampled_maximum():
    rng = np.random.default_rng(20261220)
    region = box_region([-2.0, -2.0], [2.0, 2.0])
    region = type(region)(region.lower.copy(), region.upper.copy(), region.n, region.p, region.has_error)
    region.lower[2], region.upper[2] = -1.0, 1.0  # the input w
    below, unbounded, converged = [], 0, 0
    for k in range(FUZZ_MODELS):
        loop = expression_loop(random_model(rng))
        if k % 2:
            A = rng.normal(size=(2, 2))
            P = A @ A.T + 0.5 * np.eye(2)
        else:
            P = np.eye(2)
        measure = MetricMeasure(loop, P)
        z = region.sample(rng, 300)  # the search's starting value: the best of a few samples, no ascent
        mu = measure.values(z)
        cert = branch_and_bound(measure, region, float(mu.max()), z[int(np.argmax(mu))], 0.05, 1.0, 1000)
        reference = independent_maximum(loop, P, region, rng)
        if not cert.bound >= reference:
            below.append((k, cert.bound, reference))
        unbounded += not np.isfinite(cert.bound)
        converged += cert.converged
    assert not below, f"certified bounds below the sampled maximum: {below}"
    assert unbounded == 0
    # Not only sound but useful: within 1000 boxes nearly every bound is within 5 % of the best value found
    # (before the split score compared a box's widths with each other, only a quarter were).
    assert converged >= 0.9 * FUZZ_MODELS


SATURATING_SCENARIO = """\
name: saturating
description: planar model with a destabilising saturation written with abs (issue 23)
model:
  type: expression
  states: [px, py]
  inputs: [vx, vy]
  parameters: {a: 2.0}
  dynamics:
    px: "vx"
    py: "vy + a * (abs(py + 1) - abs(py - 1)) / 2"
feedback:
  type: expression
  parameters: {kp: 1.0}
  law:
    vx: "vx + kp * (ref_px - px)"
    vy: "vy + kp * (ref_py - py)"
noise:
  g: 0.05
start: [0.0, 0.0]
goal:
  state: [2.5, 0.0]
  terminal: [equality, equality]
horizon:
  T: 1.0
  intervals: 50
inputs:
  lower: [-3.0, -3.0]
  upper: [3.0, 3.0]
cost:
  input: 1.0
  reference: 1.0
obstacles:
  - {name: pillar, shape: sphere, axes: [px, py], center: [1.0, 0.0], radius: 0.15}
workspace:
  axes: [px, py]
  lower: [-1.0, -1.6]
  upper: [3.5, 1.6]
tube:
  delta: 1.0e-3
  epsilon: 0.9
  window: 0.01
  rate:
    method: interval
    samples: 5000
    seed: 0
    region:
      state: {lower: [-1.0, -1.5], upper: [3.5, 1.5]}
      input: {lower: [-3.0, -3.0], upper: [3.0, 3.0]}
      reference_error: {lower: [-0.5, -0.5], upper: [0.5, 0.5]}
"""
