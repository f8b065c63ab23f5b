"""Polytope obstacles: the dual distance formulation is exact and never more conservative than balls."""

import cvxpy as cp
import numpy as np
import pytest
import yaml

from erosion_cli.geometry.sets import Box, Polytope, dual_guess, hull_halfspaces
from erosion_cli.pipeline.solving import run_solve
from erosion_cli.errors import InputError
from erosion_cli.scenario.schema import parse_scenario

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


# ------------------------------------------------------------------ polytopes given by their vertices
TRIANGLE = [[0.8, 0.1], [1.5, 0.3], [1.0, 0.9]]
TETRAHEDRON = [[0.7, 0.7, 0.6], [1.4, 0.8, 0.7], [0.9, 1.4, 0.8], [1.0, 1.0, 1.5]]


def faces_by_hand(vertices):
    """Outward unit normals and offsets of a simplex, each face from the cross product of its edges."""
    V = np.asarray(vertices, float)
    d = V.shape[1]
    G, h = [], []
    for far in range(d + 1):  # the face opposite vertex `far`
        face = np.delete(V, far, axis=0)
        edges = face[1:] - face[0]
        normal = np.array([-edges[0, 1], edges[0, 0]]) if d == 2 else np.cross(edges[0], edges[1])
        normal /= np.linalg.norm(normal)
        if normal @ (V[far] - face[0]) > 0:  # point away from the opposite vertex
            normal = -normal
        G.append(normal)
        h.append(normal @ face[0])
    return np.array(G), np.array(h)


@pytest.mark.parametrize("vertices", [TRIANGLE, TETRAHEDRON], ids=["triangle", "tetrahedron"])
def test_hull_faces_are_the_simplex_faces_with_outward_normals(vertices):
    G, h = hull_halfspaces(np.array(vertices + [np.mean(vertices, axis=0).tolist()]))  # an inner point is ignored
    G_ref, h_ref = faces_by_hand(vertices)
    assert G.shape == G_ref.shape
    for g, c in zip(G_ref, h_ref):  # every face by hand is one of the hull's (in its own order)
        match = np.flatnonzero(np.all(np.abs(G - g) < 1e-9, axis=1))
        assert match.size == 1 and h[match[0]] == pytest.approx(c, abs=1e-9)
    V = np.array(vertices)
    assert np.all(G @ V.T <= h[:, None] + 1e-9)  # every vertex inside ...
    assert np.all((np.abs(G @ V.T - h[:, None]) < 1e-9).sum(axis=0) == len(vertices[0]))  # ... on d faces


def test_coplanar_facets_of_a_box_merge_into_six_faces():
    corners = [[x, y, z] for x in (0.0, 1.0) for y in (0.0, 2.0) for z in (0.0, 0.5)]
    G, h = hull_halfspaces(np.array(corners))
    box = Box("b", (0, 1, 2), np.zeros(3), np.array([1.0, 2.0, 0.5]))
    pts = np.random.default_rng(4).uniform(-1, 3, size=(3, 500))
    np.testing.assert_allclose(Polytope("p", (0, 1, 2), G, h).distance(pts), box.distance(pts), atol=1e-12)
    assert G.shape == (6, 3)


def small_di_2d(obstacle):
    return parse_scenario(yaml.safe_dump({
        "name": "di2", "model": {"type": "double_integrator", "axes": 2},
        "feedback": {"type": "pd", "kp": -10.0, "kd": -5.0}, "noise": {"g": 0.05},
        "start": [0.0, 0.0, 0.0, 0.0], "goal": {"state": [2.2, 1.2, 0.0, 0.0]},
        "horizon": {"T": 4.0, "intervals": 80}, "obstacles": [obstacle],
        "tube": {"delta": 1e-3, "epsilon": 0.9, "window": 0.01, "rate": {"method": "lmi"}}}))


@pytest.mark.parametrize("vertices", [TRIANGLE, TETRAHEDRON], ids=["triangle", "tetrahedron"])
def test_vertices_solve_as_their_G_h_twin(vertices):
    d = len(vertices[0])
    axes = ["px", "py", "pz"][:d]
    G, h = faces_by_hand(vertices)
    twin = {"name": "p", "shape": "polytope", "axes": axes, "G": G.tolist(), "h": h.tolist()}
    given = {"name": "p", "shape": "polytope", "axes": axes, "vertices": vertices}
    make = small_di_2d if d == 2 else (lambda o: small_di([o]))
    by_vertices, by_faces = run_solve(make(given)), run_solve(make(twin))
    assert by_vertices.report.success and by_faces.report.success
    assert by_vertices.report.objective == pytest.approx(by_faces.report.objective, rel=1e-7)
    np.testing.assert_allclose(by_vertices.plan.x, by_faces.plan.x, atol=1e-5)
    assert by_vertices.dense.min_clearance == pytest.approx(by_faces.dense.min_clearance, abs=1e-6)
    # The obstacle is in the way: the plan bends around it (the straight line crosses it).
    line = np.linspace(0, 1, 50)[:, None] * np.array(by_faces.plan.x[-1, :d])[None, :]
    assert np.any(np.all(G @ line.T <= h[:, None], axis=0))


@pytest.mark.parametrize("obstacle,fragment", [
    ({"axes": ["px", "py"], "vertices": [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]},
     "obstacles[0].vertices: the 3 vertices are all on one line: a polytope in 2-D needs at least 3 vertices"),
    ({"axes": ["px", "py"], "vertices": [[0.0, 0.0], [1.0, 1.0]]}, "the 2 vertices are all on one line"),
    ({"axes": ["px", "py"], "vertices": [[0.0, 0.0], [1.0, 0.0], [0.0]]}, "obstacles[0].vertices[2]: expected 2 values"),
    ({"axes": ["px", "py"], "vertices": [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]], "G": [[1.0, 0.0]], "h": [1.0]},
     "give either vertices or G and h, not both"),
    ({"axes": ["px", "py"]}, "a polytope needs G and h"),
    ({"axes": ["px", "py"], "G": [[-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]], "h": [-1.0, -1.0, -1.0, -1.0]},
     "is empty or has no interior; each row of G is a face's outward normal, so G z <= h holds inside"),
    ({"axes": ["px", "py"], "G": [[-1.0, 0.0], [0.0, -1.0]], "h": [1.0, 1.0]},
     "unbounded along px; expected a bounded obstacle: each row of G is a face's outward normal"),
])
def test_bad_vertices_and_faces_are_refused_with_the_reason(obstacle, fragment):
    data = scenario_dict("unicycle.yaml")
    data["obstacles"] = [{"name": "p", "shape": "polytope", **obstacle}]
    with pytest.raises(InputError) as err:
        parse_scenario(yaml.safe_dump(data))
    assert fragment in str(err.value) or any(fragment in m for m in err.value.messages())


def test_tetrahedron_in_coplanar_vertices_is_refused():
    data = scenario_dict("double_integrator_3d.yaml")
    data["obstacles"] = [{"name": "flat", "shape": "polytope", "axes": ["px", "py", "pz"],
                          "vertices": [[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [0.0, 1.0, 1.0], [1.0, 1.0, 1.0]]}]
    with pytest.raises(InputError, match="the 4 vertices are all in one plane"):
        parse_scenario(yaml.safe_dump(data))
