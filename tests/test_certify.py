"""Certified contraction rates over a region: the matrix bound, box bounds, branch and bound, metric search."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from scipy.optimize import minimize

from erosion_cli.tube.certify import allowed_gap, branch_and_bound, certified_rate, metric_sdp, sampled_supremum
from erosion_cli.tube.measure import ROUNDING, MetricMeasure, interval_lambda_max
from erosion_cli.tube.rewrite import rewritten_jacobian
from erosion_cli.tube.contraction import metric_measure, sampled_contraction
from erosion_cli.model.models import make_closed_loop
from erosion_cli.scenario.build import build_closed_loop, build_region
from erosion_cli.tube.region import Region
from erosion_cli.pipeline.tube_design import rate_from_spec
from erosion_cli.tube.radius import ErosionObjective
from erosion_cli.scenario.schema import Scenario
from erosion_cli.scenario.specs import IntervalRate

from .conftest import SCENARIOS, with_paper_box


def scenario(name: str) -> Scenario:
    """A scenario of scenarios/; the unicycle with the paper's hand-set box, which the figures below refer to."""
    data = yaml.safe_load((SCENARIOS / name).read_text())
    return Scenario.model_validate(with_paper_box(data) if name == "unicycle.yaml" else data)


def expression_loop(dynamics: dict[str, str], states=("a", "b"), parameters=None):
    params = {"dynamics": tuple(dynamics[s] for s in states)}
    if parameters:
        params.update(model_parameter_names=tuple(parameters), model_parameter_values=tuple(parameters.values()))
    return make_closed_loop("expression", "none", tuple(states), ("w",), 0.1 * np.eye(len(states)), params)


def box_region(lower, upper, p=1):
    return Region.of_boxes((np.asarray(lower, float), np.asarray(upper, float)), (np.zeros(p), np.zeros(p)), None)


def measures_at(loop, P, z: np.ndarray, jacobian=None) -> np.ndarray:
    """μ_P(J) at points z (k, 2n + p) from the loop's own Jacobian and the LMI form, vectorised.

    Independent of MetricMeasure: the smallest c with JᵀP + PJ ⪯ 2cP is the largest generalized
    eigenvalue of (JᵀP + PJ)/2 relative to P, computed here as λmax(L⁻¹ ((JᵀP + PJ)/2) L⁻ᵀ), P = LLᵀ.
    """
    n, p = loop.n, loop.p
    k = z.shape[0]
    x, u, e = z[:, :n].T, z[:, n:n + p].T, z[:, n + p:].T
    f = jacobian if jacobian is not None else loop.jacobian_function()
    J = np.asarray((f if k == 1 else f.map(k))(x, u, x + e)).reshape(n, k, n).transpose(1, 0, 2)
    S = 0.5 * (np.swapaxes(J, 1, 2) @ P + P @ J)
    Linv = np.linalg.inv(np.linalg.cholesky(P))
    return np.linalg.eigvalsh(Linv @ S @ Linv.T)[:, -1]


def independent_supremum(loop, P, region: Region, samples: int, seed: int) -> float:
    """sup of μ_P(J) estimated without MetricMeasure: random points, then Nelder–Mead from the 10 best."""
    rng = np.random.default_rng(seed)
    z = region.lower + (region.upper - region.lower) * rng.random((samples, region.lower.size))
    mu = measures_at(loop, P, z)

    jacobian = loop.jacobian_function()

    def negative(q):
        return -float(measures_at(loop, P, np.clip(q, region.lower, region.upper)[None], jacobian)[0])

    best = float(mu.max())
    for i in np.argsort(mu)[::-1][:10]:
        res = minimize(negative, z[i], method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-12,
                                                                       "maxiter": 4000})
        best = max(best, -float(res.fun))
    return best


# ------------------------------------------------------------- matrix bound
def test_interval_lambda_max_is_the_maximum_over_the_matrix_box():
    rng = np.random.default_rng(0)
    n, q = 3, 6
    i, j = np.triu_indices(n)
    mid = rng.normal(size=(50, q))
    rad = rng.uniform(0, 0.5, (50, q))
    bound = interval_lambda_max(mid - rad, mid + rad, n)
    # Independent: every one of the 2^6 vertices, the diagonal included.
    signs = np.array(np.meshgrid(*[[-1.0, 1.0]] * q, indexing="ij")).reshape(q, -1).T
    best = np.full(50, -np.inf)
    for s in signs:
        M = np.zeros((50, n, n))
        M[:, i, j] = mid + s * rad
        M[:, j, i] = mid + s * rad
        best = np.maximum(best, np.linalg.eigvalsh(M)[:, -1])
    assert np.all(bound >= best)
    np.testing.assert_allclose(bound, best, rtol=0, atol=1e-12)
    # Random matrices inside the box stay below.
    for _ in range(200):
        e = mid + rad * rng.uniform(-1, 1, (50, q))
        M = np.zeros((50, n, n))
        M[:, i, j] = e
        M[:, j, i] = e
        assert np.all(np.linalg.eigvalsh(M)[:, -1] <= bound)


def test_weyl_bound_alone_is_valid_and_unbounded_entries_give_inf():
    rng = np.random.default_rng(1)
    mid, rad = rng.normal(size=(20, 6)), rng.uniform(0, 1, (20, 6))
    weyl = interval_lambda_max(mid - rad, mid + rad, 3, above=np.inf)  # no vertices
    assert np.all(weyl >= interval_lambda_max(mid - rad, mid + rad, 3) - 1e-12)
    lo, hi = mid - rad, mid + rad
    hi[3, 2] = np.inf
    assert interval_lambda_max(lo, hi, 3)[3] == np.inf


# ------------------------------------------------------------------ box bounds
@pytest.mark.parametrize("name", ["unicycle.yaml", "kinematic_car.yaml"])
def test_box_bounds_hold_at_dense_points_in_a_random_metric(name):
    s = scenario(name)
    loop = build_closed_loop(s)
    region = build_region(s, loop)
    rng = np.random.default_rng(3)
    A = rng.normal(size=(3, 3))
    P = A @ A.T + np.eye(3)
    measure = MetricMeasure(loop, P)
    centres = region.sample(rng, 30)
    half = 0.5 * rng.uniform(0.01, 0.3, (30, 1)) * (region.upper - region.lower)
    lower, upper = np.maximum(centres - half, region.lower), np.minimum(centres + half, region.upper)
    bound, centre_value, _ = measure.bounds(lower, upper)
    for b in range(30):
        z = lower[b] + (upper[b] - lower[b]) * rng.random((2000, lower.shape[1]))
        assert measures_at(loop, P, z).max() <= bound[b]
    np.testing.assert_allclose(centre_value, measure.values(0.5 * (lower + upper)), rtol=1e-9, atol=1e-12)


def test_rewritten_jacobian_is_the_loops_jacobian():
    loop = build_closed_loop(scenario("kinematic_car.yaml"))
    J, R = loop.jacobian_function(), rewritten_jacobian(loop)
    rng = np.random.default_rng(4)
    for _ in range(50):
        x, u, r = rng.normal(size=3), rng.uniform(-0.5, 0.5, 2) + [1.0, 0.0], rng.normal(size=3)
        np.testing.assert_allclose(np.asarray(R(x, u, r)), np.asarray(J(x, u, r)), rtol=1e-13, atol=1e-14)
    # The identity tan(atan(y)) = y is gone from the rebuilt drift: no atan remains in its Jacobian.
    assert "atan" not in str(R(*[__import__("casadi").SX.sym(k, d) for k, d in (("x", 3), ("u", 2), ("r", 3))]))


# ---------------------------------------------------------- branch and bound
def test_certified_bound_of_an_analytic_example():
    # f = (−a + k sin b, −b): J = [[−1, k cos b], [0, −1]], μ₂ = −1 + k|cos b|/2, largest at the smallest |b|.
    k = 3.0
    loop = expression_loop({"a": "-a + k * sin(b)", "b": "-b + w"}, parameters={"k": k})
    region = box_region([-1.0, 0.5], [1.0, 1.0])
    exact = -1 + k * math.cos(0.5) / 2
    measure = MetricMeasure(loop, np.eye(2))
    found = sampled_supremum(measure, region, 2000, 0)
    assert found.refined == pytest.approx(exact, abs=1e-9)
    cert = branch_and_bound(measure, region, found.refined, found.point, 0.02, 1 / 3.0, 100_000)
    assert cert.converged
    assert exact <= cert.bound <= exact + allowed_gap(exact, 0.02, 1 / 3.0) + ROUNDING


def test_linear_loop_is_certified_at_its_metric_measure():
    A = np.array([[0.0, 1.0], [-10.0, -5.0]])
    loop = expression_loop({"a": "b", "b": "-10 * a - 5 * b + w"})
    P = np.array([[10.0, 1.0], [1.0, 1.0]])
    region = box_region([-1.0, -1.0], [1.0, 1.0])
    measure = MetricMeasure(loop, P)
    cert = branch_and_bound(measure, region, metric_measure(A, P), region.lower, 0.02, 1.0, 10)
    assert cert.boxes == 1 and cert.converged
    assert metric_measure(A, P) <= cert.bound <= metric_measure(A, P) + 2 * ROUNDING


def test_a_jacobian_with_a_switch_enumerates_it_and_stays_sound():
    loop = expression_loop({"a": "-a + 0.8 * abs(b)", "b": "-b + 0.3 * a + w"})
    measure = MetricMeasure(loop, np.eye(2))
    assert measure.switches == 1 and measure.continuous  # J holds sign(b), fixed at ±1 per box
    region = box_region([-1.0, -1.0], [1.0, 1.0])
    found = sampled_supremum(measure, region, 5000, 0)
    cert = branch_and_bound(measure, region, found.refined, found.point, 0.02, 1.0, 50_000)
    assert cert.converged and cert.bound >= independent_supremum(loop, np.eye(2), region, 5000, 1)


def test_box_budget_gives_a_sound_unconverged_bound():
    s = scenario("kinematic_car.yaml")
    loop = build_closed_loop(s)
    region = build_region(s, loop)
    measure = MetricMeasure(loop, np.eye(3))
    found = sampled_supremum(measure, region, 2000, 0)
    cert = branch_and_bound(measure, region, found.refined, found.point, 0.02, 0.2, 3000)
    assert not cert.converged and cert.boxes <= 3000 + 2048
    assert cert.bound > found.refined + allowed_gap(found.refined, 0.02, 0.2)
    assert cert.bound >= independent_supremum(loop, np.eye(3), region, 2000, 5)


# -------------------------------------------------------------- paper unicycle
@pytest.fixture(scope="module")
def unicycle_problem():
    s = scenario("unicycle.yaml")
    loop = build_closed_loop(s)
    problem = ErosionObjective(noise=loop.noise, n=3, T=3.0, delta=1e-3, epsilon=0.9, window=0.01,
                          selectors=[np.eye(3)[:2]])
    return s, loop, problem


def test_sampled_rate_of_the_unicycle_is_refined_to_the_corner(unicycle_problem):
    # Issue 10 item 3: 2e5 samples give 0.32185; the supremum is at least 0.32693 (v = 1.5, e = (−0.6, 0.6)).
    s, loop, _ = unicycle_problem
    c = sampled_contraction(loop, build_region(s, loop), samples=200_000, seed=0)
    assert c.details.sampled_raw == pytest.approx(0.32185, abs=5e-6)
    assert c.rate == c.details.sampled_refined >= 0.32693
    assert not c.certified and c.method == "sampled"
    worst = c.details.worst
    x, u, r = (np.asarray(v) for v in (worst.worst_state, worst.worst_input, worst.worst_reference))
    e = r - x
    assert u[0] == pytest.approx(1.5) and abs(e[0]) == pytest.approx(0.6) and abs(e[1]) == pytest.approx(0.6)


def test_unicycle_rate_is_certified_within_the_issue_bounds(unicycle_problem):
    s, loop, problem = unicycle_problem
    c = rate_from_spec(s, loop, build_region(s, loop), problem)
    assert isinstance(s.tube.rate, IntervalRate) and c.method == "interval" and c.certified
    P = c.metric
    region = build_region(s, loop)
    reference = independent_supremum(loop, P, region, 20_000, 99)
    assert reference >= 0.3269  # the corner of issue 10
    assert c.rate >= reference
    assert c.rate <= 1.2 * reference + 0.02
    assert c.details.converged and c.rate <= c.details.best + allowed_gap(c.details.best, 0.02, 1 / 3) \
        + ROUNDING
    assert c.details.sampled_raw <= c.details.sampled_refined <= c.details.best <= c.rate


# ----------------------------------------------------------------- metrics
def test_metric_sdp_satisfies_its_constraints():
    rng = np.random.default_rng(5)
    base = np.array([[0.0, 1.0], [-2.0, -3.0]])
    J = base + 0.2 * rng.normal(size=(20, 2, 2))
    C = np.array([[1.0, 0.0]])
    solve = metric_sdp(J, [C], 1e4)
    c = 0.9 * max(float(np.linalg.eigvalsh(0.5 * (Ji + Ji.T))[-1]) for Ji in J)
    P = solve(c)
    assert P is not None
    assert np.linalg.eigvalsh(P).max() <= 1 + 1e-6
    assert max(metric_measure(Ji, P) for Ji in J) <= c + 1e-5
    assert solve(-50.0) is None  # below every spectral abscissa: infeasible


def test_certified_rate_keeps_the_metric_with_the_smaller_certified_erosion():
    loop = expression_loop({"a": "b", "b": "-10 * sin(a) - 5 * b + w"})
    problem = ErosionObjective(noise=loop.noise, n=2, T=5.0, delta=1e-3, epsilon=0.9, window=0.01,
                          selectors=[np.array([[1.0, 0.0]])])
    region = Region.of_boxes((np.array([-0.5, -1.0]), np.array([0.5, 1.0])), (np.zeros(1), np.zeros(1)), None)
    found = certified_rate(loop, region, problem.max_erosion, problem.selectors, 5.0, samples=5000, seed=0,
                           tolerance=0.02, metric="search", max_boxes=200_000)
    d, search = found.details, found.details.search
    # A damped pendulum: the Euclidean measure is positive, a metric makes it contract.
    assert search.identity_sampled_refined > 2.0 and found.rate < 0
    assert search.metric_chosen == "searched" and search.search_erosion < 0.5 * search.identity_erosion
    assert found.rate == d.certified_bound == search.search_certified and d.converged
    assert found.rate >= independent_supremum(loop, found.metric, region, 3000, 8)
    assert d.cond == pytest.approx(np.linalg.cond(found.metric))
