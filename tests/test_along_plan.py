"""Issue 20: the rate along the plan, the error box sized automatically, applied limits of nonlinear laws.

Held-out models (not the files of scenarios/): a unicycle with other gains, a
pendulum-like loop, a single integrator whose law's bounds are known in closed form.
"""

from __future__ import annotations

import numpy as np
import pytest

from erosion_cli.tube.auto_region import GROWTH, ROOM, size_error_box
from erosion_cli.tube.certify import MetricMeasure, branch_and_bound, sampled_supremum
from erosion_cli.tube.contraction import Contraction
from erosion_cli.errors import InputError
from erosion_cli.model.integrate import replay_closed_loop
from erosion_cli.tube.law_bounds import law_bounds, law_functions
from erosion_cli.model.models import make_closed_loop
from erosion_cli.ocp.solver import Plan
from erosion_cli.ocp.plan_rate import interval_boxes, plan_rate
from erosion_cli.tube.region import Region
from erosion_cli.ocp.clearance import region_bounds
from erosion_cli.scenario.schema import parse_scenario
from erosion_cli.pipeline.solving import run_solve
from erosion_cli.tube.radius import sigma_in_metric, tube_radius

import casadi as ca
import yaml

UNICYCLE = ("px", "py", "theta"), ("v", "omega")


def _unicycle(gains=(0.7, 0.6, 1.0), g=0.04):
    kx, ky, kt = gains
    return make_closed_loop("unicycle", "unicycle_tracking", *UNICYCLE, g * np.eye(3),
                            {"kx": kx, "ky": ky, "ktheta": kt})


def _region(error: float, n=3) -> Region:
    return Region.of_boxes((np.array([-1.0, -1.0, -np.pi]), np.array([3.0, 3.0, np.pi])),
                           (np.array([0.0, -2.0]), np.array([1.5, 2.0])), (np.full(n, -error), np.full(n, error)))


def _plan(loop, T=2.0, N=40, offset=0.05) -> Plan:
    """A closed-loop plan whose reference is its own state shifted by ``offset`` (a tracking error)."""
    t = np.linspace(0.0, T, N + 1)
    u = np.column_stack([np.full(N, 0.9), 0.5 * np.sin(np.linspace(0.0, 2.0, N))])
    x0 = np.array([0.0, 0.0, 0.3])
    x = replay_closed_loop(loop, x0, u, np.zeros((N, 3)), T / N, 1)
    r = x[:-1] + offset
    x = replay_closed_loop(loop, x0, u, r, T / N, 1)
    return Plan(t, x, u, r)


# ----------------------------------------------------------------- the neighbourhood of a plan
def test_interval_boxes_hold_every_point_the_tube_reaches_between_the_nodes():
    loop = _unicycle()
    region = region_bounds(loop, _region(0.6))
    plan = _plan(loop)
    N = plan.u.shape[0]
    extent = np.tile(np.linspace(0.05, 0.2, N + 1), (3, 1))
    lower, upper = interval_boxes(plan, region, extent)
    rng = np.random.default_rng(3)
    fine = replay_closed_loop(loop, plan.x[0], plan.u, plan.x_ref, plan.t[1] - plan.t[0], 10)
    for k in range(N):
        for j in range(11):
            x = fine[10 * k + j]
            d = extent[:, k + 1] * rng.uniform(-1, 1, (50, 3))
            z = np.hstack([x + d, np.tile(plan.u[k], (50, 1)), plan.x_ref[k] - x - d])
            assert np.all(z >= lower[k] - 1e-12) and np.all(z <= upper[k] + 1e-12)


def test_pieces_bounds_are_sound_and_cover_each_piece():
    loop = _unicycle()
    region = _region(0.4)
    measure = MetricMeasure(loop, np.eye(3))
    rng = np.random.default_rng(0)
    centres = region.sample(rng, 3)
    width = 0.15 * (region.upper - region.lower)
    pieces = [Region(np.maximum(c - width, region.lower), np.minimum(c + width, region.upper), 3, 2) for c in centres]
    cert = branch_and_bound(measure, region, float(measure.values(centres).max()), centres[0], 0.02, 0.5, 50_000,
                            pieces=pieces)
    assert cert.parts.shape == (3,) and cert.bound == pytest.approx(cert.parts.max())
    for piece, bound in zip(pieces, cert.parts):
        assert measure.values(piece.sample(rng, 2000)).max() <= bound
    whole = sampled_supremum(measure, region, 2000, 1)
    assert cert.bound <= branch_and_bound(measure, region, whole.refined, whole.point, 0.02, 0.5, 50_000).bound + 0.02


def test_plan_rate_is_below_the_region_rate_and_above_every_point_of_the_neighbourhood():
    loop = _unicycle()
    region = region_bounds(loop, _region(0.6))
    plan = _plan(loop)
    extent = np.full((3, plan.t.size), 0.15)
    rate = plan_rate(loop, np.eye(3), plan, region, extent, tolerance=0.02, max_boxes=50_000)
    measure = MetricMeasure(loop, np.eye(3))
    found = sampled_supremum(measure, region, 5000, 0)
    over_region = branch_and_bound(measure, region, found.refined, found.point, 0.02, 0.5, 50_000).bound
    assert rate.rate < over_region
    lower, upper = interval_boxes(plan, region, extent)
    rng = np.random.default_rng(5)
    z = lower + (upper - lower) * rng.random(lower.shape)
    assert measure.values(z).max() <= rate.rate
    assert rate.window_rates.max() == pytest.approx(rate.rate) and rate.edges[-1] == plan.t[-1]


# ------------------------------------------------------------------- the error box, automatically
def _certify(loop):
    def certify(region: Region) -> Contraction:
        measure = MetricMeasure(loop, np.eye(loop.n))
        found = sampled_supremum(measure, region, 500, 0)
        cert = branch_and_bound(measure, region, found.refined, found.point, 0.02, 0.5, 20_000)
        return Contraction(cert.bound, "interval", np.eye(loop.n), True, {})
    return certify


def test_auto_box_closes_on_its_own_tube():
    loop = _unicycle(g=0.02)
    T, h = 2.0, 0.05

    def radius_T(c: Contraction) -> float:
        return float(tube_radius(T, c.rate, sigma_in_metric(loop.noise, c.metric), 3, T, 1e-3, 0.9, 0.01))

    sized = size_error_box(_region(0.0), h, _certify(loop), radius_T, lambda r: region_bounds(loop, r))
    assert sized.closed
    b = np.asarray(sized.half_widths[-1])
    moving = region_bounds(loop, sized.region)
    # Half the motion over an interval: a reference held at the chord's midpoint is that close to both ends.
    need = (1 + ROOM) * radius_T(sized.contraction) + moving.speed * h / 2 + moving.acceleration * h * h / 8
    assert np.all(need <= b) and np.allclose(sized.region.error_upper, b)
    assert sized.ratios[-1] <= 1 and all(np.isinf(sized.ratios[0]) or r > 1 for r in sized.ratios[:-1])
    assert sized.rates == sorted(sized.rates)  # the box only grows, and the rate with it
    assert np.all(np.diff(np.asarray(sized.half_widths).max(axis=1)) > 0) and GROWTH > 1


def test_auto_box_reports_that_no_box_closes_when_the_noise_is_too_large():
    loop = _unicycle(g=0.3)
    T = 3.0

    def radius_T(c: Contraction) -> float:
        return float(tube_radius(T, c.rate, sigma_in_metric(loop.noise, c.metric), 3, T, 1e-3, 0.9, 0.01))

    sized = size_error_box(_region(0.0), 0.05, _certify(loop), radius_T)
    assert not sized.closed and sized.best_ratio > 1


def test_auto_box_falls_back_to_the_box_where_the_tube_alone_fits():
    # A made-up map b -> pad(b) = 0.23 + b^2: pad/b is at least 2 sqrt(0.23) = 0.959, so the room of 5 %
    # never fits (1.05 x 0.959 > 1), while the tube alone does for b^2 - b + 0.23 <= 0, b in [0.358, 0.642].
    def certify(region: Region) -> Contraction:
        return Contraction(float(np.max(region.error_upper)), "interval", np.eye(3), True, {})

    def radius_T(c: Contraction) -> float:
        return 0.23 + c.rate ** 2

    sized = size_error_box(_region(0.0), 0.05, certify, radius_T)
    assert sized.closed and not sized.room and min(sized.ratios) > 1
    b = np.asarray(sized.half_widths[sized.index])
    assert np.all(0.23 + b.max() ** 2 <= b) and 0.358 <= b.max() <= 0.642
    assert sized.tube_ratios[sized.index] == min(sized.tube_ratios)
    assert np.allclose(sized.region.error_upper, b) and sized.contraction.rate == b.max()
    d = sized.details()
    assert d["error_box_room"] is False and d["error_box_half_width"] == b.tolist()


# ------------------------------------------------------------------ applied limits of nonlinear laws
def test_law_gain_of_a_linear_row_is_its_norm_in_the_metric():
    k = 1.5
    loop = _scenario_loop(k)
    region = Region.of_boxes((np.array([-1.0, -1.0]), np.array([1.0, 1.0])), (np.array([-1.0, -1.0]),
                             np.array([1.0, 1.0])), (np.full(2, -0.3), np.full(2, 0.3)))
    P = np.array([[2.0, 0.3], [0.3, 1.0]])
    bounds = law_bounds(loop, P, region, np.array([0, 1]), 0.05)
    theta_inv = np.linalg.inv(np.linalg.cholesky(P).T)
    assert bounds.gains[0] == pytest.approx(np.linalg.norm(np.array([-k, 0.0]) @ theta_inv), rel=1e-9)
    # the second row, (0.5 cos a, -k), is largest at a = 0: the bound is within the 2 % tolerance of it
    exact = np.linalg.norm(np.array([0.5, -k]) @ theta_inv)
    assert exact <= bounds.gains[1] <= exact * 1.02 + 1e-12
    # w1 = u + k(r − x) on ẋ = w: d²w1/dt² = k² ẋ1 = k² (u1 + k e1), at most k²(1 + 0.3 k) over the box
    assert k * k * (1 + 0.3 * k) <= bounds.accelerations[0] <= k * k * (1 + 0.3 * k) * 1.02


def test_law_bounds_of_the_unicycle_hold_at_random_points():
    loop = _unicycle()
    region = _region(0.5)
    P = np.diag([1.0, 1.2, 0.8])
    bounds = law_bounds(loop, P, region, np.array([0, 1]), 0.05)
    z, rows, accel, _, _ = law_functions(loop, P)
    f = ca.Function("f", [z], [ca.vec(rows.T), accel])
    pts = region.sample(np.random.default_rng(1), 3000)
    g, a = (np.asarray(v) for v in f.map(pts.shape[0])(pts.T))
    norms = np.linalg.norm(g.reshape(3, 2, -1, order="F"), axis=0)  # (p, k)
    assert np.all(norms.max(axis=1) <= bounds.gains) and np.all(np.abs(a).max(axis=1) <= bounds.accelerations)
    assert np.all(bounds.gains <= 1.02 * bounds.gains_found + 1e-12)


def test_kinked_law_bows_at_most_the_lipschitz_bound_between_nodes():
    data = _integrator_scenario(1.0)
    data["feedback"]["law"]["w1"] = "w1 + k * (ref_a - a) + 0.8 * abs(a - 0.3)"
    from erosion_cli.scenario.build import build_closed_loop
    loop = build_closed_loop(parse_scenario(yaml.safe_dump(data)))
    region = Region.of_boxes((np.array([-1.0, -1.0]), np.array([1.0, 1.0])), (np.array([-1.0, -1.0]),
                             np.array([1.0, 1.0])), (np.full(2, -0.3), np.full(2, 0.3)))
    h = 0.2
    bounds = law_bounds(loop, np.eye(2), region, np.array([0]), h)
    # intervals whose state crosses the kink a = 0.3: the applied input along them against its chord
    worst = 0.0
    for a0, u1 in ((0.1, 1.0), (0.2, 0.8), (0.5, -1.0), (0.35, -0.6)):
        x0, u, r = np.array([a0, 0.0]), np.array([[u1, 0.0]]), np.array([[a0 + 0.2 * np.sign(u1), 0.0]])
        x = replay_closed_loop(loop, x0, u, r, h, 400)
        w = loop.applied(x.T, np.tile(u.T, (1, x.shape[0])), np.tile(r.T, (1, x.shape[0])))[0]
        s = np.linspace(0.0, 1.0, x.shape[0])
        worst = max(worst, float(np.max(np.abs(w - (w[0] + s * (w[-1] - w[0]))))))
    assert worst > 0.01  # the kink is crossed: the chord is visibly off
    assert worst <= bounds.accelerations[0] * h * h / 8


def _scenario_loop(k: float):
    text = yaml.safe_dump(_integrator_scenario(k))
    from erosion_cli.scenario.build import build_closed_loop
    return build_closed_loop(parse_scenario(text))


def _integrator_scenario(k: float, applied: float | None = None, error="auto") -> dict:
    s = {
        "name": "integrator", "model": {"type": "expression", "states": ["a", "b"], "inputs": ["w1", "w2"],
                                        "dynamics": {"a": "w1", "b": "w2"}},
        "feedback": {"type": "expression", "parameters": {"k": k},
                     "law": {"w1": "w1 + k * (ref_a - a)", "w2": "w2 + k * (ref_b - b) + 0.5 * sin(a)"}},
        "noise": {"g": 0.05}, "start": [0.0, 0.0], "goal": {"state": [1.5, 1.0]},
        "horizon": {"T": 2.0, "intervals": 30},
        "inputs": {"lower": [-1.5, -1.5], "upper": [1.5, 1.5]},
        "obstacles": [{"name": "disk", "shape": "sphere", "axes": ["a", "b"], "center": [0.8, 0.4], "radius": 0.2}],
        "tube": {"delta": 1e-3, "epsilon": 0.9, "window": 0.01, "rate": {
            "method": "interval", "samples": 500,
            "region": {"state": {"lower": [-1.0, -1.0], "upper": [2.5, 2.5]},
                       "input": {"lower": [-1.5, -1.5], "upper": [1.5, 1.5]}, "reference_error": error}}},
    }
    if applied is not None:
        s["inputs"]["applied"] = {"lower": [-applied, -applied], "upper": [applied, applied]}
    return s


# --------------------------------------------------------------------------- end to end
def test_solve_with_auto_box_applied_limits_and_the_rate_along_the_plan():
    s = parse_scenario(yaml.safe_dump(_integrator_scenario(2.0, applied=1.6)))
    result = run_solve(s)
    assert result.status == "solved"
    d = result.contraction.details
    assert d["error_box"] == "auto" and d["error_box_ratios"][-1] <= 1
    # the rate used was certified over the accepted plan's own tube, and never exceeds the region's
    assert result.contraction.rate <= d["region_rate"]
    accepted = list(d["plan_rates_solved"]).index(result.contraction.rate)
    assert d["plan_rates_certified"][accepted] <= result.contraction.rate
    assert result.tube.c == result.contraction.rate
    # applied limits: the nominal keeps L_i r_P(t) inside the limits at every node
    w = np.column_stack([result.loop.applied(result.plan.x[:-1].T, result.plan.u.T, result.plan.x_ref.T)]).T
    dev = result.input_erosion[1:]
    assert np.all(np.abs(w) + dev <= 1.6 + 1e-6)


def test_auto_box_that_cannot_close_names_the_field_and_the_levers():
    data = {
        "name": "loose unicycle", "model": {"type": "unicycle"},
        "feedback": {"type": "unicycle_tracking", "kx": 0.8, "ky": 0.7, "ktheta": 1.1},
        "noise": {"g": 0.04}, "start": [0.0, 0.0, 0.0], "goal": {"state": [3.0, 1.5, 0.0],
                                                                "terminal": ["equality", "equality", "free"]},
        "horizon": {"T": 5.0, "intervals": 50}, "inputs": {"lower": [0.0, -2.0], "upper": [1.5, 2.0]},
        "tube": {"delta": 1e-3, "epsilon": 0.9, "window": 0.01, "rate": {
            "method": "interval", "samples": 500,
            "region": {"state": {"lower": [-1.0, -1.5, -3.2], "upper": [4.5, 3.0, 3.2]},
                       "input": {"lower": [0.0, -2.0], "upper": [1.5, 2.0]}, "reference_error": "auto"}}},
    }
    with pytest.raises(InputError) as info:
        run_solve(parse_scenario(yaml.safe_dump(data)))
    text = str(info.value)
    assert "reference_error" in text and "no tracking-error box holds its own tube" in text
    assert "noise" in text and "horizon" in text
