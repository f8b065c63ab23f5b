"""Polytope obstacles: the dual distance formulation is exact and never more conservative than balls."""

import cvxpy as cp
import numpy as np
import pytest
import yaml

from erosion_cli.geometry import Box, Polytope, dual_guess
from erosion_cli.solving import run_solve
from erosion_cli.errors import InputError
from erosion_cli.scenario import parse_scenario

from .conftest import scenario_dict

HEXAGON_G = np.array([[np.cos(a), np.sin(a)] for a in np.linspace(0, 2 * np.pi, 7)[:-1]])
HEXAGON_H = np.full(6, 0.5)


def euclidean_distance(G, h, z):
    y = cp.Variable(G.shape[1])
    problem = cp.Problem(cp.Minimize(cp.norm(y - z)), [G @ y <= h])
    problem.solve(solver=cp.CLARABEL)
    return problem.value


def dual_distance(G, h, z):
    lam = cp.Variable(G.shape[0], nonneg=True)
    problem = cp.Problem(cp.Maximize(lam @ (G @ z - h)), [cp.norm(G.T @ lam) <= 1])
    problem.solve(solver=cp.CLARABEL)
    return problem.value


def test_dual_formulation_equals_the_euclidean_distance():
    rng = np.random.default_rng(0)
    for z in rng.uniform(-2, 2, size=(20, 2)):
        if np.all(HEXAGON_G @ z <= HEXAGON_H):
            continue
        assert dual_distance(HEXAGON_G, HEXAGON_H, z) == pytest.approx(euclidean_distance(HEXAGON_G, HEXAGON_H, z),
                                                                      abs=1e-6)


def test_polytope_distance_is_the_euclidean_distance():
    hexagon = Polytope("hex", (0, 1), HEXAGON_G, HEXAGON_H)
    rng = np.random.default_rng(1)
    z = rng.uniform(-2, 2, size=(2, 400))
    d = hexagon.distance(z)
    inside = np.all(HEXAGON_G @ z <= HEXAGON_H[:, None], axis=0)
    assert np.array_equal(d <= 0, inside)
    for k in np.flatnonzero(~inside)[:40]:
        assert d[k] == pytest.approx(euclidean_distance(HEXAGON_G, HEXAGON_H, z[:, k]), abs=1e-6)
    # A box written as a polytope has the box's exact distance, corners included.
    box = Box("b", (0, 1, 2), np.array([0.0, 0.0, 0.0]), np.array([1.0, 2.0, 0.5]))
    as_polytope = Polytope("p", (0, 1, 2), *box.halfspaces())
    pts = rng.uniform(-2, 3, size=(3, 2000))
    np.testing.assert_allclose(as_polytope.distance(pts), box.distance(pts), atol=1e-12)
    # Inside a regular hexagon with apothem 0.5 the depth at the centre is 0.5.
    assert hexagon.distance(np.zeros((2, 1)))[0] == pytest.approx(-0.5)


def test_dual_guess_is_feasible():
    rng = np.random.default_rng(2)
    z = rng.uniform(-2, 2, size=(2, 50))
    lam = dual_guess(HEXAGON_G, HEXAGON_H, z)
    assert np.all(lam >= 0)
    np.testing.assert_allclose(np.linalg.norm(HEXAGON_G.T @ lam, axis=0), 1.0)


def small_di(obstacles, **solver):
    data = scenario_dict("double_integrator_3d.yaml")
    data["horizon"]["intervals"] = 100
    data["obstacles"] = obstacles
    data["solver"] = solver
    return parse_scenario(yaml.safe_dump(data))


SLAB = {"name": "slab", "shape": "box", "axes": ["px", "py", "pz"], "lower": [0.7, 0.7, 0.6], "upper": [1.3, 1.3, 1.4]}


def box_as_polytope(box):
    b = Box("b", (0, 1, 2), np.array(box["lower"]), np.array(box["upper"]))
    G, h = b.halfspaces()
    return {"name": box["name"], "shape": "polytope", "axes": box["axes"], "G": G.tolist(), "h": h.tolist()}


def ball_cover(box, k=2):
    """k³ balls covering the box: each sub-box's circumscribed ball."""
    lo, hi = np.array(box["lower"]), np.array(box["upper"])
    step = (hi - lo) / k
    radius = float(np.linalg.norm(step) / 2)
    balls = []
    for i in range(k):
        for j in range(k):
            for m in range(k):
                centre = lo + step * (np.array([i, j, m]) + 0.5)
                balls.append({"name": f"ball{i}{j}{m}", "shape": "sphere", "axes": box["axes"],
                              "center": centre.tolist(), "radius": radius})
    return balls


def test_box_and_its_polytope_give_the_same_plan():
    # Without the dense re-solve (which uses each shape's own distance function) the two
    # transcriptions are identical.
    as_box = run_solve(small_di([SLAB]))
    as_polytope = run_solve(small_di([box_as_polytope(SLAB)]))
    assert as_box.report.success and as_polytope.report.success
    assert as_polytope.report.objective == pytest.approx(as_box.report.objective, rel=1e-8)
    np.testing.assert_allclose(as_polytope.plan.x, as_box.plan.x, atol=1e-6)
    # With it, the polytope's conservative distance still gives a path outside the inflated box.
    full = run_solve(small_di([box_as_polytope(SLAB)]))
    assert full.dense.min_clearance >= 0


def test_exact_polytope_is_never_more_conservative_than_a_ball_cover():
    exact = run_solve(small_di([box_as_polytope(SLAB)]))
    for k in (1, 2):
        cover = run_solve(small_di(ball_cover(SLAB, k)))
        assert cover.report.success
        assert exact.report.objective <= cover.report.objective + 1e-9
    # Geometrically: every point the ball cover allows, the exact constraint allows.
    rng = np.random.default_rng(3)
    z = rng.uniform(-1, 3, size=(3, 5000))
    depth = 0.3
    balls = ball_cover(SLAB, 2)
    allowed_by_cover = np.all([np.linalg.norm(z - np.array(b["center"])[:, None], axis=0) >= b["radius"] + depth
                               for b in balls], axis=0)
    box = Box("slab", (0, 1, 2), np.array(SLAB["lower"]), np.array(SLAB["upper"]))
    assert np.all(box.distance(z[:, allowed_by_cover]) >= depth - 1e-12)


@pytest.mark.parametrize("G,h,fragment", [
    ([[1.0, 0.0], [-1.0, 0.0]], [1.0, 1.0], "unbounded along py"),
    ([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]], [1.0, -2.0, 1.0, 1.0], "empty or has no interior"),
    ([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]], [1.0, 1.0, 1.0], "face normal is zero"),
    ([[1.0, 0.0, 0.0]], [1.0], "expected a 1x2 matrix"),
])
def test_bad_polytopes_are_refused(G, h, fragment):
    data = scenario_dict("unicycle.yaml")
    data["obstacles"] = [{"name": "p", "shape": "polytope", "axes": ["px", "py"], "G": G, "h": h}]
    with pytest.raises(InputError, match=fragment):
        parse_scenario(yaml.safe_dump(data))
