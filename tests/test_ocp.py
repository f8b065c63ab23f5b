"""The eroded OCP: analytic optima, integrator order, and the paper cases solved soundly."""

import numpy as np
import pytest
import yaml

from erosion_cli.model.integrate import replay, rk4_interval
from erosion_cli.scenario.build import build_closed_loop, build_cost
from erosion_cli.pipeline.solving import run_solve
from erosion_cli.scenario.schema import parse_scenario

from .conftest import SCENARIOS, metric_gains, radius_by_hand, scenario_dict


def minimum_energy_scenario(intervals: int) -> str:
    """One double integrator from rest at 0 to rest at d = 1.5 in T = 2 s, cost ∫ 0.5 u² dt, no noise effect."""
    return f"""
name: min_energy
model: {{type: double_integrator, axes: 1, mass: 1.0}}
feedback: {{type: none}}
noise: {{g: 0.01}}
start: [0.0, 0.0]
goal: {{state: [1.5, 0.0], terminal: equality}}
horizon: {{T: 2.0, intervals: {intervals}}}
cost: {{guess: 0.0, input: 0.5, reference: 0.0, terminal: 0.0}}
tube: {{delta: 1.0e-3, epsilon: 0.9, window: 0.01, rate: {{method: lmi}}}}
"""


def test_minimum_energy_double_integrator_against_closed_form():
    # Continuous optimum of ∫ rho u² with x(0) = 0, x(T) = d, rest at both ends: J* = 12 rho d² / T³.
    rho, d, T = 0.5, 1.5, 2.0
    exact = 12 * rho * d**2 / T**3
    errors = []
    for intervals in (20, 40, 80):
        s = parse_scenario(minimum_energy_scenario(intervals))
        result = run_solve(s)
        assert result.report.success
        errors.append(abs(result.report.objective - exact) / exact)
    # Zero-order-hold inputs converge to the continuous optimum at second order in h.
    assert errors[-1] < 2e-3
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    np.testing.assert_allclose(orders, 2.0, atol=0.2)


def test_rk4_interval_has_fourth_order_in_state_and_cost():
    s = parse_scenario((SCENARIOS / "unicycle.yaml").read_text())
    loop = build_closed_loop(s)
    cost = build_cost(s, loop)
    x0 = np.array([[0.1], [0.2], [0.7]])
    u = np.array([[1.2], [0.9]])
    r = np.array([[0.3], [0.1], [0.2]])
    h = 0.8
    ref_x, ref_q = rk4_interval(loop.f_numpy, cost.running, x0, u, r, 0.0, h, 512)
    errs_x, errs_q = [], []
    for steps in (2, 4, 8, 16):
        x, q = rk4_interval(loop.f_numpy, cost.running, x0, u, r, 0.0, h, steps)
        errs_x.append(np.abs(x - ref_x).max())
        errs_q.append(abs(float(q[0]) - float(ref_q[0])))
    order_x = np.log2(np.array(errs_x[:-1]) / np.array(errs_x[1:]))
    order_q = np.log2(np.array(errs_q[:-1]) / np.array(errs_q[1:]))
    assert np.all(np.abs(order_x - 4) < 0.35), order_x
    assert np.all(np.abs(order_q - 4) < 0.35), order_q


@pytest.mark.parametrize("name", ["double_integrator_3d", "unicycle"])
def test_paper_case_solves_and_replays(solved_paper, name):
    result, _ = solved_paper[name]
    report, plan = result.report, result.plan
    assert report.success and report.return_status == "Solve_Succeeded"
    # Replaying the stored x0, u and x_ref reproduces the nominal states.
    x = replay(result.loop.f_numpy, plan.x[0], plan.u, plan.x_ref, plan.t[1] - plan.t[0],
               result.rk4_steps)
    np.testing.assert_allclose(x, plan.x, atol=1e-7)
    # The path stays outside every inflated obstacle on a grid 20 times finer than the nodes.
    fine = replay(result.loop.f_numpy, plan.x[0], plan.u, plan.x_ref, plan.t[1] - plan.t[0], 20)
    t = np.linspace(0, plan.t[-1], fine.shape[0])
    depth = result.tube(t)
    for o in result.obstacles:
        clearance = o.distance(fine[:, list(o.axes)].T) - result.scales[o.name] * depth
        assert clearance.min() >= -1e-7, o.name
    assert result.dense.min_clearance >= 0
    # Equality goal components are reached.
    goal = np.asarray(parse_scenario(result.scenario_text, name).goal.state)
    np.testing.assert_allclose(plan.x[-1, :2], goal[:2], atol=1e-7)


def test_paper_straight_lines_are_blocked(solved_paper):
    # The scenarios are designed so that the straight line from start to goal crosses an inflated obstacle.
    for result, _ in solved_paper.values():
        line = result.cost.guess_path(result.plan.t)
        t = result.plan.t
        worst = min((o.distance(line[list(o.axes)]) - result.scales[o.name] * result.tube(t)).min()
                    for o in result.obstacles)
        assert worst < 0


def test_double_integrator_stored_tube_is_sound(stored_paper):
    res = stored_paper["double_integrator_3d"]
    P, c = res.contraction.metric, res.contraction.rate
    A_cl = res.loop.A_cl
    # The stored P satisfies the LMI with the stored c.
    assert np.linalg.eigvalsh(A_cl.T @ P + P @ A_cl - 2 * c * P).max() <= 1e-9 * np.linalg.norm(P, 2)
    assert np.linalg.eigvalsh(P).min() > 0
    # sigma_P and the extent along the positions, by hand from a Cholesky factor of P (docs/theory.md §3.3–3.4) ...
    C = np.hstack([np.eye(3), np.zeros((3, 3))])
    sigma, extent = metric_gains(P, res.loop.noise, C)
    assert res.tube.sigma == pytest.approx(sigma, rel=1e-10)
    # ... and by brute force: no unit noise direction has a larger gain in the metric, and no point of
    # the unit P-ball reaches farther along the positions.
    rng = np.random.default_rng(0)
    v = rng.normal(size=(res.loop.noise.shape[1], 100_000))
    v /= np.linalg.norm(v, axis=0)
    theta = np.linalg.cholesky(P).T
    gains = np.linalg.norm(theta @ res.loop.noise @ v, axis=0)
    assert gains.max() <= res.tube.sigma * (1 + 1e-12) and gains.max() > 0.9 * res.tube.sigma
    x = rng.normal(size=(6, 100_000))
    x /= np.sqrt(np.einsum("ik,ij,jk->k", x, P, x))
    reach = np.linalg.norm(C @ x, axis=0).max()
    assert reach <= extent * (1 + 1e-12) and reach > 0.9 * extent
    # Theorem 1's radius kept with the file is docs/theory.md §2's for the stored parameters; the radius in
    # use is the exact Gaussian tube's, the smaller at T under tube.bound: auto (§13.2, re-derived from the
    # file in test_gaussian_bound).
    assert res.tube.n == 6 and res.tube.delta == 1e-4 and res.tube.epsilon == 0.9 and res.tube.window == 0.01
    expected = radius_by_hand(res.plan.t, c, sigma, 6, 5.0, 1e-4, 0.9, 0.01)
    np.testing.assert_allclose(res.tube.theorem1(res.plan.t), expected, rtol=1e-10)
    assert res.tube.bound == "gaussian" and res.radius[-1] < expected[-1]
    np.testing.assert_allclose(res.radius, res.tube(res.plan.t), rtol=1e-12)
    # The erosion in the position coordinates is r_P · (the extent of the unit P-ball along them).
    np.testing.assert_allclose(res.erosion, res.radius * extent, rtol=1e-9)
    assert res.erosion.max() == pytest.approx(0.349, abs=3e-3)


def test_unicycle_rate_is_certified_along_the_plan_inside_its_auto_box(stored_paper):
    res = stored_paper["unicycle"]
    c = res.contraction
    assert c.method == "interval" and c.certified
    assert c.kind == "certified along the plan (interval branch and bound over the plan's tube)"
    d = c.details
    # The box was sized by auto; its rate is the last one the search certified, and bounds the sampled value.
    assert d["error_box"] == "auto" and d["region_rate"] == pytest.approx(d["error_box_rates"][-1], rel=1e-12)
    assert d["error_box_ratios"][-1] <= 1.0
    np.testing.assert_allclose(d["region_error_upper"], d["error_box_half_width"], rtol=1e-12)
    assert d["sampled_refined"] <= d["region_rate"]
    # The rate used is one the plans were solved with, and no larger than the region's (docs/theory.md §4.7).
    assert c.rate in list(d["plan_rates_solved"]) and c.rate <= d["region_rate"] and c.rate == res.tube.c
    assert res.tube.c > 0  # the c >= 0 branch applies (docs/theory.md §4.2)
    # Euclidean metric and g = 0.04 I: sigma = 0.04.
    expected = radius_by_hand(res.plan.t, res.tube.c, 0.04, 3, 3.0, 1e-3, 0.9, 0.01)
    np.testing.assert_allclose(res.radius, expected, rtol=1e-10)


def test_unicycle_tube_stays_in_the_certified_region(solved_paper):
    result, _ = solved_paper["unicycle"]
    region = parse_scenario(result.scenario_text, "unicycle").tube.rate.region
    plan = result.plan
    r = result.tube(plan.t)
    assert region.reference_error == "auto"  # the box the search settled on is stored with the rate
    err_hi = np.asarray(result.contraction.details["region_error_upper"])
    assert np.all(np.abs(plan.x_ref - plan.x[:-1]) + r[:-1, None] <= err_hi + 1e-6)
    assert np.all(plan.u >= np.asarray(region.input.lower) - 1e-6)
    assert np.all(plan.u <= np.asarray(region.input.upper) + 1e-6)


def test_unsolvable_problem_is_reported_as_failed():
    data = scenario_dict("double_integrator_3d.yaml")
    # A wall across the whole workspace separates the start from the goal.
    data["obstacles"] = [{"name": "wall", "shape": "box", "axes": ["px", "py", "pz"],
                          "lower": [-2.0, -2.0, 0.9], "upper": [4.0, 4.0, 1.1]}]
    data["horizon"]["intervals"] = 50
    data["solver"] = {"max_iter": 100}
    s = parse_scenario(yaml.safe_dump(data))
    result = run_solve(s)
    assert not result.report.success
    assert result.report.return_status != "Solve_Succeeded"
