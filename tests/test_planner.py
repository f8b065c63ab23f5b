"""The geometric initial path: certified clearance, endpoints, obstructions, against a brute-force grid.

Independent checks: every returned segment is sampled densely against the
obstacles' exact distances; the existence of a passage is compared with a
flood fill of a fine uniform grid (scipy.ndimage.label), which decides
connectivity up to its own spacing: with δ its nodes' half-diagonal,

* grid nodes with margin ≥ ε + δ joining the start's and the goal's nearest
  nodes prove a path with margin ≥ ε (so the planner must find one),
* the nodes with margin ≥ −δ not joining them prove that no path with
  margin ≥ 0 exists (so the planner must not return one),

and the cases in between are left to the planner.
"""

from __future__ import annotations

from itertools import product
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from erosion_cli.geometry.sets import Box, Polytope, Sphere
from erosion_cli.ocp.planner import DEFAULT_RESOLUTION, Keepout, _Scene, _touching, certify_segments, plan_path
from erosion_cli.scenario.build import build_obstacles
from erosion_cli.scenario.schema import load_scenario

ROOT = Path(__file__).resolve().parent.parent


def sphere(name, centre, radius, clearance):
    o = Sphere(name, tuple(range(len(centre))), np.asarray(centre, float), float(radius))
    return Keepout(name, o.distance, clearance)


def box(name, lower, upper, clearance):
    o = Box(name, tuple(range(len(lower))), np.asarray(lower, float), np.asarray(upper, float))
    return Keepout(name, o.distance, clearance)


def polytope(name, G, h, clearance):
    o = Polytope(name, tuple(range(np.shape(G)[1])), np.asarray(G, float), np.asarray(h, float))
    return Keepout(name, o.distance, clearance)


def margin(keepouts, lo, hi, z):
    """min over keepouts of distance − clearance, and of the distance to the eroded box [lo, hi]; z (d, k)."""
    faces = np.minimum(z - lo[:, None], hi[:, None] - z).min(axis=0)
    if not keepouts:
        return faces
    return np.minimum(np.min([k.distance(z) - k.clearance for k in keepouts], axis=0), faces)


def dense_margins(path, keepouts, lo, hi, spacing):
    """Margins along every certified segment of the path, sampled at most ``spacing`` apart."""
    v = path.waypoints
    first, last = int(path.start_escape), v.shape[1] - 1 - int(path.goal_escape)
    out = [np.array([np.inf])]
    for k in range(first, last):
        a, b = v[:, k], v[:, k + 1]
        t = np.linspace(0.0, 1.0, max(50, int(np.ceil(np.linalg.norm(b - a) / spacing)) + 1))
        out.append(margin(keepouts, lo, hi, a[:, None] + t * (b - a)[:, None]))
    return np.concatenate(out)


def grid_connected(keepouts, lo, hi, a, b, tau, nodes):
    """Brute force: are the grid nodes nearest to a and b joined by nodes with margin ≥ tau?

    A uniform grid with ``nodes`` per axis over [lo, hi], 3^d-neighbour flood fill.
    Returns (connected, δ) with δ the half-diagonal of the grid spacing.
    """
    d = lo.size
    axes = [np.linspace(lo[k], hi[k], nodes) for k in range(d)]
    z = np.stack(np.meshgrid(*axes, indexing="ij"), axis=0).reshape(d, -1)
    ok = (margin(keepouts, lo, hi, z) >= tau).reshape((nodes,) * d)
    labels, _ = ndimage.label(ok, structure=np.ones((3,) * d))
    step = (hi - lo) / (nodes - 1)

    def nearest(p):
        return tuple(np.clip(np.rint((p - lo) / step), 0, nodes - 1).astype(int))

    la, lb = labels[nearest(a)], labels[nearest(b)]
    return bool(la != 0 and la == lb), float(np.linalg.norm(step)) / 2.0


def grid_geodesic(keepouts, lo, hi, a, b, nodes):
    """Brute force: length of the shortest 3^d-neighbour chain of grid nodes with margin ≥ 0 from a to b.

    An over-estimate of the shortest path by at most the grid metric's error (8 % in 2-D) plus
    a node spacing, when the passages are wide compared to the spacing.
    """
    d = lo.size
    axes = [np.linspace(lo[k], hi[k], nodes) for k in range(d)]
    z = np.stack(np.meshgrid(*axes, indexing="ij"), axis=0).reshape(d, -1)
    ok = margin(keepouts, lo, hi, z) >= 0
    index = np.arange(z.shape[1]).reshape((nodes,) * d)
    step = (hi - lo) / (nodes - 1)
    rows, cols, weights = [], [], []
    for o in product((-1, 0, 1), repeat=d):
        if o <= (0,) * d:
            continue
        p = index[tuple(slice(max(0, -k), nodes - max(0, k)) for k in o)].ravel()
        q = index[tuple(slice(max(0, k), nodes - max(0, -k)) for k in o)].ravel()
        keep = ok[p] & ok[q]
        rows.append(p[keep])
        cols.append(q[keep])
        weights.append(np.full(keep.sum(), np.linalg.norm(np.asarray(o) * step)))
    graph = csr_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
                       shape=(z.shape[1],) * 2)

    def nearest(p):
        return np.ravel_multi_index(tuple(np.rint((p - lo) / step).astype(int)), (nodes,) * d)

    return float(dijkstra(graph, directed=False, indices=nearest(a))[nearest(b)])


def check_path(planning, keepouts, lower, upper, b, start, goal):
    """The properties every returned path has."""
    path = planning.path
    assert path is not None and planning.obstruction is None
    lo, hi = np.asarray(lower, float) + b, np.asarray(upper, float) - b
    np.testing.assert_array_equal(path.waypoints[:, 0], start)
    np.testing.assert_array_equal(path.waypoints[:, -1], goal)
    assert path.margin >= 0.0
    dense = dense_margins(path, keepouts, lo, hi, 1e-3 * np.linalg.norm(hi - lo))
    assert dense.min() >= -1e-9
    assert dense.min() >= path.margin - 1e-9  # the margin is a lower bound
    return path


# -- the segment certificate ------------------------------------------------------------------------------------


def test_certified_segments_keep_their_margin_and_failures_come_close():
    rng = np.random.default_rng(1)
    keepouts = [sphere("a", [1.0, 1.0], 0.4, 0.1), box("b", [2.0, 0.0], [2.5, 1.5], 0.2),
                polytope("c", [[1, 1], [-1, 0], [0, -1]], [3.5, -1.0, -2.0], 0.05)]
    scene = _Scene(tuple(keepouts), np.array([-10.0, -10.0]), np.array([10.0, 10.0]))
    a, b = rng.uniform(-0.5, 3.5, (2, 200)), rng.uniform(-0.5, 3.5, (2, 200))
    tau = rng.uniform(-0.3, 0.3, 200)
    min_length = 1e-3
    ok, bound = certify_segments(scene, a, b, tau, min_length, gap=1e-3)
    t = np.linspace(0.0, 1.0, 4001)
    for k in range(200):
        z = a[:, k, None] + t * (b[:, k] - a[:, k])[:, None]
        sampled = np.min([o.distance(z) - o.clearance for o in keepouts], axis=0).min()
        spacing = np.linalg.norm(b[:, k] - a[:, k]) / 4000
        if ok[k]:
            assert sampled >= tau[k] - 1e-12
            assert bound[k] <= sampled + 1e-12
            assert bound[k] >= sampled - spacing - 2e-3  # within the gap of the true minimum
        else:
            assert sampled < tau[k] + min_length / 2 + spacing / 2
    assert 25 < ok.sum() < 175  # both outcomes occur


def test_touching_cells_match_a_brute_force_box_intersection():
    rng = np.random.default_rng(2)
    for d, count in ((1, 16), (2, 8), (3, 4)):
        unit = np.stack(np.meshgrid(*[2.0 * np.arange(count) + 1.0] * d, indexing="ij"), -1).reshape(-1, d)
        level = np.zeros(unit.shape[0], int)
        signs = np.array(list(product((-1.0, 1.0), repeat=d)))
        for _ in range(3):
            pick = rng.random(level.size) < 0.3
            parents = np.flatnonzero(pick)
            step = 2.0 ** -(level[parents] + 1.0)
            children = (unit[parents][:, None, :] + step[:, None, None] * signs[None]).reshape(-1, d)
            unit = np.concatenate([unit[~pick], children])
            level = np.concatenate([level[~pick], np.repeat(level[parents] + 1, signs.shape[0])])
        i, j = _touching(unit, level)
        half = 2.0 ** -level.astype(float)
        gap = np.max(np.abs(unit[:, None] - unit[None]), axis=2) - (half[:, None] + half[None])
        expected = {(p, q) for p, q in zip(*np.nonzero(gap <= 1e-12)) if p < q}
        assert set(zip(i.tolist(), j.tolist())) == expected
        assert len(expected) == i.size  # no duplicates


# -- a corpus of scenes -----------------------------------------------------------------------------------------


def tangent_arc_length(a, b, centre, radius):
    """Shortest path from a to b around a disc (both outside it, the disc in the way)."""
    da, db = np.linalg.norm(a - centre), np.linalg.norm(b - centre)
    ta, tb = np.sqrt(da**2 - radius**2), np.sqrt(db**2 - radius**2)
    between = np.arccos(np.clip(np.dot(a - centre, b - centre) / (da * db), -1.0, 1.0))
    return ta + tb + radius * (between - np.arccos(radius / da) - np.arccos(radius / db))


@pytest.mark.parametrize("d", [2, 3])
def test_a_sphere_centred_on_the_straight_line_is_bypassed(d):
    start, goal = np.zeros(d), np.full(d, 2.0)
    ks = [sphere("centre", np.full(d, 1.0), 0.3, 0.45)]
    planning = plan_path(ks, np.full(d, -1.0), np.full(d, 3.0), start, goal, 0.2)
    path = check_path(planning, ks, np.full(d, -1.0), np.full(d, 3.0), 0.2, start, goal)
    shortest = tangent_arc_length(start, goal, np.full(d, 1.0), 0.75)
    assert shortest <= path.length <= 1.25 * shortest
    assert not (path.start_escape or path.goal_escape)


def wall_2d(clearance, radius, gap_centre=None, gap=None, x=1.0, y=(-1.0, 3.0)):
    """Circles along x = const whose inflated sets overlap, from y[0] to y[1], with an optional gap.

    The gap is the distance between the two circles around ``gap_centre`` (their surfaces).
    """
    spacing = 1.5 * (radius + clearance)
    if gap_centre is None:
        ys = np.arange(y[0], y[1] + 1e-9, spacing)
    else:
        half = radius + gap / 2.0
        below = np.arange(gap_centre - half, y[0] - spacing, -spacing)
        above = np.arange(gap_centre + half, y[1] + spacing, spacing)
        ys = np.concatenate([below[::-1], above])
    return [sphere(f"w{k}", [x, yk], radius, clearance) for k, yk in enumerate(ys)]


def crossing(path, axis, value):
    """Points where the polyline crosses the plane z[axis] = value, (d, k)."""
    v = path.waypoints
    out = []
    for k in range(v.shape[1] - 1):
        a, b = v[axis, k] - value, v[axis, k + 1] - value
        if a * b <= 0 and a != b:
            out.append(v[:, k] + a / (a - b) * (v[:, k + 1] - v[:, k]))
    return np.array(out).T


def test_a_wall_of_overlapping_circles_is_crossed_through_its_only_gap():
    c, rho = 0.3, 0.2
    ks = wall_2d(c, rho, gap_centre=1.7, gap=2 * c + 0.1)
    start, goal = np.array([0.0, 0.0]), np.array([2.0, 0.2])
    planning = plan_path(ks, [-1, -1], [3, 3], start, goal)
    path = check_path(planning, ks, [-1, -1], [3, 3], 0.0, start, goal)
    cross = crossing(path, 0, 1.0)
    assert cross.shape[1] == 1 and abs(cross[1, 0] - 1.7) <= 0.05
    assert path.length <= 1.15 * grid_geodesic(ks, np.full(2, -1.0), np.full(2, 3.0), start, goal, 801)


def test_the_gap_is_crossed_in_its_middle():
    # A gap of free width 0.6 (margin up to 0.3); the straight line would cross it 0.2 off centre.
    c, rho = 0.2, 0.3
    ks = [sphere("low", [1.0, 0.4 - 0.3 - rho - c], rho, c), sphere("high", [1.0, 0.4 + 0.3 + rho + c], rho, c)]
    ks += [box("below", [0.8, -1.0], [1.2, 0.4 - 0.3 - rho - c], c), box("above", [0.8, 0.4 + 0.3 + rho + c], [1.2, 3.0], c)]
    start, goal = np.array([0.0, 0.6]), np.array([2.0, 0.6])
    planning = plan_path(ks, [-1, -1], [3, 3], start, goal)
    path = check_path(planning, ks, [-1, -1], [3, 3], 0.0, start, goal)
    cross = crossing(path, 0, 1.0)
    assert abs(cross[1, 0] - 0.4) < 0.1


def test_a_hole_just_wide_enough_in_a_3d_wall_of_spheres():
    rho, c = 0.3, 0.3
    spacing = rho + c + 0.05  # the hole: margin 0.05 at its centre (a gap of 2c + 0.1 between opposite spheres)
    ys = -1.0 + spacing * np.arange(7)
    ks = [sphere(f"s{a}{b}", [1.0, ya, yb], rho, c) for a, ya in enumerate(ys) for b, yb in enumerate(ys)
          if (a, b) != (3, 3)]
    start, goal = np.zeros(3), np.full(3, 2.0)
    planning = plan_path(ks, np.full(3, -1.0), np.full(3, 3.0), start, goal)
    path = check_path(planning, ks, np.full(3, -1.0), np.full(3, 3.0), 0.0, start, goal)
    cross = crossing(path, 0, 1.0)
    assert cross.shape[1] == 1 and np.linalg.norm(cross[1:, 0] - ys[3]) <= 0.05
    # Plugged deeply, no path remains; the barrier is the wall and the four faces it spans.
    plugged = ks + [sphere("plug", [1.0, ys[3], ys[3]], 0.0, 0.2)]
    result = plan_path(plugged, np.full(3, -1.0), np.full(3, 3.0), start, goal)
    assert result.path is None and result.obstruction.kind == "separated"
    assert "plug" in result.obstruction.keepouts
    assert set(result.obstruction.faces) == {(1, "lower"), (1, "upper"), (2, "lower"), (2, "upper")}


def test_a_passage_that_exists_only_around_the_outside():
    c, rho = 0.3, 0.2
    ks = wall_2d(c, rho, y=(-1.0, 2.0))
    line = np.stack([np.ones(3001), np.linspace(-1.0, 3.0, 3001)])
    wall_top = line[1, margin(ks, np.full(2, -1.0), np.full(2, 3.0), line) < 0].max()
    assert wall_top < 3.0 - 0.1  # open above, closed below (the wall reaches below the box)
    start, goal = np.array([0.0, 0.0]), np.array([2.0, 0.0])
    planning = plan_path(ks, [-1, -1], [3, 3], start, goal)
    path = check_path(planning, ks, [-1, -1], [3, 3], 0.0, start, goal)
    assert path.waypoints[1].max() > wall_top


def test_a_closed_wall_names_its_obstacles_and_the_faces_it_joins():
    c, rho = 0.3, 0.2
    ks = wall_2d(c, rho) + [sphere("aside", [-0.5, 2.5], 0.2, c)]
    planning = plan_path(ks, [-1, -1], [3, 3], [0, 0], [2, 2])
    assert planning.path is None
    o = planning.obstruction
    assert o.kind == "separated"
    assert set(o.keepouts) == {k.name for k in ks if k.name != "aside"}
    assert set(o.faces) == {(1, "lower"), (1, "upper")}
    text = o.describe(["px", "py"])
    assert "'w0'" in text and "lower py" in text and "upper py" in text and "aside" not in text


def test_a_start_walled_in_by_a_ring():
    c = 0.1
    ring = [sphere(f"r{k}", [np.cos(a), np.sin(a)], 0.25, c) for k, a in enumerate(np.linspace(0, 2 * np.pi, 13)[:-1])]
    others = [sphere("far", [2.5, 2.5], 0.2, c)]
    planning = plan_path(ring + others, [-2, -2], [3, 3], [0, 0], [2, 2])
    o = planning.obstruction
    assert planning.path is None and o.kind == "separated"
    assert set(o.keepouts) == {k.name for k in ring} and o.faces == ()


def test_boxes_and_polytopes_in_2d_and_3d():
    hexagon = np.array([[np.cos(a), np.sin(a)] for a in np.linspace(0, 2 * np.pi, 7)[:-1]])
    ks = [box("slab", [0.3, -0.2], [0.7, 0.9], 0.2), polytope("hex", hexagon, np.full(6, 0.3) + hexagon @ [1.5, 1.5], 0.2)]
    start, goal = np.array([0.0, 0.0]), np.array([2.2, 2.4])
    check_path(plan_path(ks, [-1, -1], [3, 3], start, goal, 0.1), ks, [-1, -1], [3, 3], 0.1, start, goal)
    octahedron = np.array(list(product((-1.0, 1.0), repeat=3)))
    ks3 = [polytope("octa", octahedron, np.full(8, 0.5) + octahedron @ [1, 1, 1], 0.3),
           box("cube", [0.2, 0.2, -0.5], [0.6, 0.6, 0.4], 0.3)]
    start, goal = np.zeros(3), np.full(3, 2.0)
    check_path(plan_path(ks3, np.full(3, -1.0), np.full(3, 3.0), start, goal, 0.2), ks3, np.full(3, -1.0),
               np.full(3, 3.0), 0.2, start, goal)


def test_endpoints_inside_the_inflated_sets_escape_to_the_nearest_free_cells():
    ks = [sphere("a", [0.3, 0.3], 0.3, 0.4), sphere("b", [1.8, 1.9], 0.3, 0.4), sphere("mid", [1.0, 1.0], 0.2, 0.4)]
    start, goal = np.array([0.0, 0.0]), np.array([2.0, 2.0])
    planning = plan_path(ks, [-1, -1], [3, 3], start, goal, 0.2)
    path = check_path(planning, ks, [-1, -1], [3, 3], 0.2, start, goal)
    assert path.start_escape and path.goal_escape
    assert path.start_margin == pytest.approx(np.linalg.norm([0.3, 0.3]) - 0.7)
    assert path.goal_margin == pytest.approx(np.linalg.norm([0.2, 0.1]) - 0.7)
    # The escapes are short: they end within the depth plus two coarse cells of the endpoint.
    for end, nxt in ((0, 1), (-1, -2)):
        depth = -(path.start_margin if end == 0 else path.goal_margin)
        assert np.linalg.norm(path.waypoints[:, nxt] - path.waypoints[:, end]) <= depth + 0.4
    # A free endpoint is not an escape.
    free = plan_path(ks[2:], [-1, -1], [3, 3], start, goal, 0.2)
    assert not free.path.start_escape and not free.path.goal_escape


def test_a_start_outside_the_eroded_box_escapes():
    planning = plan_path([], [0, 0], [4, 4], [0.05, 2.0], [3.5, 2.0], 0.3)
    path = check_path(planning, [], [0, 0], [4, 4], 0.3, np.array([0.05, 2.0]), np.array([3.5, 2.0]))
    assert path.start_escape and path.start_margin == pytest.approx(-0.25)
    assert not path.goal_escape


def test_one_dimension():
    start, goal = np.array([0.0]), np.array([2.0])
    ks = [sphere("blocker", [1.0], 0.2, 0.1)]
    o = plan_path(ks, [-1.0], [3.0], start, goal).obstruction
    assert o.kind == "separated" and o.keepouts == ("blocker",) and o.faces == ()
    path = check_path(plan_path([sphere("aside", [2.6], 0.2, 0.1)], [-1.0], [3.0], start, goal),
                      [sphere("aside", [2.6], 0.2, 0.1)], [-1.0], [3.0], 0.0, start, goal)
    assert path.waypoints.shape == (1, 2)  # the straight segment


def test_a_box_narrower_than_its_clearance_is_empty():
    planning = plan_path([], [0, 0], [4, 0.5], [1, 0.25], [3, 0.25], 0.3)
    assert planning.path is None and planning.obstruction.kind == "empty"
    assert set(planning.obstruction.faces) == {(1, "lower"), (1, "upper")}
    assert "lower y" in planning.obstruction.describe(["x", "y"])


def test_a_passage_thinner_than_the_resolution_is_reported_unresolved():
    # Two circles whose inflated sets overlap by far less than the resolution: closed, but too thinly to prove.
    c, rho = 0.3, 0.2
    eps = DEFAULT_RESOLUTION * np.linalg.norm([4.0, 4.0])
    ys = np.arange(-1.0, 1.0, 1.5 * (rho + c))
    ys = np.concatenate([ys, np.arange(ys[-1] + 2 * (rho + c) - eps / 20, 3.5, 1.5 * (rho + c))])
    ks = [sphere(f"k{n}", [1.0, y], rho, c) for n, y in enumerate(ys)]
    planning = plan_path(ks, [-1, -1], [3, 3], [0, 0], [2, 0])
    o = planning.obstruction
    assert planning.path is None and o.kind == "unresolved" and o.resolution == pytest.approx(eps)
    assert "thinner" in o.describe()
    # The claim: no path with ε to spare, which the brute-force grid confirms.
    lo, hi = np.array([-1.0, -1.0]), np.array([3.0, 3.0])
    joined, delta = grid_connected(ks, lo, hi, np.zeros(2), np.array([2.0, 0.0]), eps + 0.004, 1001)
    assert delta < 0.004 and not joined


def test_the_cell_budget_is_reported():
    c, rho = 0.3, 0.2
    ks = wall_2d(c, rho, gap_centre=1.7, gap=2 * c + 0.1)
    planning = plan_path(ks, [-1, -1], [3, 3], [0, 0], [2, 0.2], max_cells=1100)
    assert planning.path is None and planning.obstruction.kind == "budget"
    assert "budget" in planning.obstruction.describe()


def test_the_paper_double_integrator_scene():
    s = load_scenario(ROOT / "scenarios" / "double_integrator_3d.yaml")
    obstacles = build_obstacles(s, ("px", "py", "pz", "vx", "vy", "vz"))
    ks = [Keepout(o.name, o.distance, 0.475) for o in obstacles]  # the erosion at T, plus 0.01
    start, goal = np.zeros(3), np.full(3, 2.0)
    planning = plan_path(ks, s.workspace.lower, s.workspace.upper, start, goal, 0.475)
    path = check_path(planning, ks, s.workspace.lower, s.workspace.upper, 0.475, start, goal)
    assert path.length <= 1.5 * np.linalg.norm(goal - start)


def test_sampling_is_uniform_in_arc_length():
    ks = [sphere("centre", [1.0, 1.0], 0.3, 0.45)]
    path = plan_path(ks, [-1, -1], [3, 3], [0, 0], [2, 2]).path
    assert path.waypoints.shape[1] >= 3
    z = path.sample(np.linspace(0.0, 1.0, 1001))
    np.testing.assert_array_equal(z[:, 0], [0, 0])
    np.testing.assert_allclose(z[:, -1], [2, 2], atol=1e-12)
    steps = np.linalg.norm(np.diff(z, axis=1), axis=0)
    # Chords shorter than the arc only where a sample interval spans a vertex.
    assert np.allclose(np.sort(steps)[len(path.waypoints[0]):], path.length / 1000, rtol=1e-9)
    assert steps.max() <= path.length / 1000 * (1 + 1e-9)
    assert path.sample(0.5).shape == (2, 1)


def test_bad_input_is_refused():
    ks = [sphere("a", [1.0, 1.0], 0.3, 0.1)]
    with pytest.raises(ValueError, match="same length"):
        plan_path(ks, [0, 0], [3, 3, 3], [0, 0], [2, 2])
    with pytest.raises(ValueError, match="lower < upper"):
        plan_path(ks, [0, 3], [3, 3], [0, 0], [2, 2])
    with pytest.raises(ValueError, match="≥ 0"):
        plan_path([sphere("a", [1.0, 1.0], 0.3, -0.1)], [0, 0], [3, 3], [0, 0], [2, 2])
    with pytest.raises(ValueError, match="> 0"):
        plan_path(ks, [0, 0], [3, 3], [0, 0], [2, 2], resolution=0.0)
    with pytest.raises(ValueError, match="'bad'"):
        plan_path([Keepout("bad", lambda z: np.zeros(1), 0.1)], [0, 0], [3, 3], [0, 0], [2, 2])


# -- randomised scenes against the brute-force grid --------------------------------------------------------------


def random_scene(rng, d):
    """Spheres and boxes in [0, 4]^d with random clearances, a random box clearance, start and goal.

    Three scenes in four have a start and a goal with margin ≥ 0.05 (drawn until they have), the
    fourth anywhere in the box.
    """
    count = rng.integers(4, 13) if d == 2 else rng.integers(10, 25)
    keepouts = []
    for k in range(count):
        clearance = float(rng.uniform(0.05, 0.5))
        if rng.random() < 0.6:
            keepouts.append(sphere(f"s{k}", rng.uniform(0.0, 4.0, d), rng.uniform(0.1, 0.8), clearance))
        else:
            corner = rng.uniform(0.0, 3.5, d)
            keepouts.append(box(f"b{k}", corner, corner + rng.uniform(0.1, 1.5, d), clearance))
    b = float(rng.choice([0.0, 0.2]))
    lo, hi = np.full(d, b), np.full(d, 4.0 - b)
    ends = rng.uniform(b, 4.0 - b, (d, 2))
    if rng.random() < 0.75:
        for k in range(2):
            while margin(keepouts, lo, hi, ends[:, k:k + 1])[0] < 0.05:
                ends[:, k] = rng.uniform(b, 4.0 - b, d)
    return keepouts, np.zeros(d), np.full(d, 4.0), b, ends[:, 0], ends[:, 1]


@pytest.mark.parametrize("d, seed", [(2, k) for k in range(40)] + [(3, k) for k in range(6)])
def test_random_scenes_agree_with_the_brute_force_grid(d, seed):
    rng = np.random.default_rng(seed)
    keepouts, lower, upper, b, start, goal = random_scene(rng, d)
    lo, hi = lower + b, upper - b
    eps = DEFAULT_RESOLUTION * float(np.linalg.norm(hi - lo))
    nodes = 601 if d == 2 else 81
    delta = float(np.linalg.norm((hi - lo) / (nodes - 1))) / 2.0
    planning = plan_path(keepouts, lower, upper, start, goal, b)
    ends = margin(keepouts, lo, hi, np.stack([start, goal], axis=1))
    if planning.path is not None:
        path = check_path(planning, keepouts, lower, upper, b, start, goal)
        assert path.start_escape == (ends[0] < 0) or ends[0] < eps
        assert path.goal_escape == (ends[1] < 0) or ends[1] < eps
    if ends.min() < eps:
        return  # escapes: the statements below are about free endpoints
    if planning.path is None:
        kind = planning.obstruction.kind
        assert kind in ("separated", "unresolved")
        if kind == "separated":  # no path with margin ≥ 0: nothing joins at +δ
            assert not grid_connected(keepouts, lo, hi, start, goal, delta, nodes)[0]
        else:  # no path with margin ≥ ε: nothing joins at ε + δ
            assert not grid_connected(keepouts, lo, hi, start, goal, eps + delta, nodes)[0]
    else:  # a certified path exists: the grid joins at −δ
        assert grid_connected(keepouts, lo, hi, start, goal, -delta, nodes)[0]


def test_the_random_corpus_has_every_outcome():
    outcomes = {"path": 0, "escape": 0, "separated": 0}
    for d, seeds in ((2, 40), (3, 6)):
        for seed in range(seeds):
            keepouts, lower, upper, b, start, goal = random_scene(np.random.default_rng(seed), d)
            planning = plan_path(keepouts, lower, upper, start, goal, b)
            if planning.path is None:
                outcomes[planning.obstruction.kind] = outcomes.get(planning.obstruction.kind, 0) + 1
            else:
                outcomes["escape" if planning.path.start_escape or planning.path.goal_escape else "path"] += 1
    assert outcomes["path"] >= 10 and outcomes["escape"] >= 3 and outcomes["separated"] >= 5
