"""The set protocol of geometry/sets.py against independent computations, and no shape dispatch outside geometry/.

Bounding boxes, Chebyshev centres, outlines and convex forms of every shape are checked against what
they must be: a ball's box is its centre ± its radius, a polytope's Chebyshev ball is the optimum of
an LP written here (in another form: unit rows, HiGHS's interior-point method), the box of a hull is
the box of the points, and every outline point lies on the boundary of the grown set.
"""

from __future__ import annotations

import ast
import math

import numpy as np
import pytest
from scipy.optimize import linprog

from erosion_cli.geometry.halfspaces import chebyshev_ball, hull_halfspaces, support
from erosion_cli.geometry.motion import Motion
from erosion_cli.geometry.set_files import set_from_attributes
from erosion_cli.geometry.sets import Box, PairSeparation, Polytope, Sphere, Workspace, separation_indices, workspace_of
from erosion_cli.geometry.surfaces import nearest_point, surface

from .conftest import ROOT


def _random_polytopes(d: int, count: int, seed: int) -> list[tuple[np.ndarray, Polytope]]:
    """``count`` hulls of random point clouds in d coordinates, with the points that span them."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        points = rng.normal(size=(int(rng.integers(d + 2, 14)), d)) * rng.uniform(0.2, 5.0) + rng.normal(size=d) * 3
        out.append((points, Polytope(f"p{i}", tuple(range(d)), *hull_halfspaces(points))))
    return out


def test_a_ball_s_box_and_centre_are_its_centre_and_radius():
    s = Sphere("s", (0, 1, 2), np.array([1.0, -2.0, 0.5]), 0.75)
    lower, upper = s.bounding_box(0.25)
    np.testing.assert_array_equal(lower, s.center - 1.0)
    np.testing.assert_array_equal(upper, s.center + 1.0)
    centre, radius = s.chebyshev_centre()
    np.testing.assert_array_equal(centre, s.center)
    assert radius == 0.75


def test_a_box_s_box_grows_by_the_depth_and_its_centre_is_its_middle():
    b = Box("b", (0, 1), np.array([0.0, 1.0]), np.array([4.0, 2.0]))
    lower, upper = b.bounding_box(0.5)
    np.testing.assert_array_equal(lower, [-0.5, 0.5])
    np.testing.assert_array_equal(upper, [4.5, 2.5])
    centre, radius = b.chebyshev_centre()
    np.testing.assert_array_equal(centre, [2.0, 1.5])
    assert radius == 0.5
    # The same radius as the LP's over its faces (the LP's centre is one of many on the segment y = 1.5).
    assert chebyshev_ball(*b.halfspaces())[1] == pytest.approx(0.5, abs=1e-12)


@pytest.mark.parametrize("d", [2, 3])
def test_a_polytope_s_chebyshev_ball_is_the_optimum_of_an_independent_lp(d):
    for _, p in _random_polytopes(d, 25, seed=d):
        centre, radius = p.chebyshev_centre()
        norms = np.linalg.norm(p.G, axis=1)
        G, h = p.G / norms[:, None], p.h / norms  # unit rows: max s with G z + s ≤ h
        ref = linprog(np.r_[np.zeros(d), -1.0], A_ub=np.c_[G, np.ones(len(h))], b_ub=h,
                      bounds=[(None, None)] * (d + 1), method="highs-ipm")
        assert ref.status == 0
        assert radius == pytest.approx(-ref.fun, rel=1e-7, abs=1e-9)
        # The ball lies inside: every face is at least the radius away from the centre (the centre may
        # differ from the reference's where the optimum is not unique).
        assert np.all(h - G @ centre >= radius - 1e-9)


@pytest.mark.parametrize("d", [2, 3])
def test_a_polytope_s_bounding_box_is_the_box_of_the_points_it_is_the_hull_of(d):
    for points, p in _random_polytopes(d, 25, seed=10 + d):
        lower, upper = p.bounding_box(0.3)
        np.testing.assert_allclose(lower, points.min(axis=0) - 0.3, atol=1e-9)
        np.testing.assert_allclose(upper, points.max(axis=0) + 0.3, atol=1e-9)


def test_support_is_the_largest_value_or_infinite_along_an_unbounded_direction():
    b = Box("b", (0, 1), np.array([0.0, 1.0]), np.array([4.0, 2.0]))
    value, point = support(*b.halfspaces(), np.array([1.0, 1.0]))
    assert value == pytest.approx(6.0)
    np.testing.assert_allclose(point, [4.0, 2.0])
    half_plane = (np.array([[1.0, 0.0]]), np.array([1.0]))  # x <= 1: unbounded along -x and along ±y
    assert support(*half_plane, np.array([1.0, 0.0]))[0] == pytest.approx(1.0)
    assert support(*half_plane, np.array([0.0, 1.0])) == (math.inf, None)
    empty = (np.array([[1.0], [-1.0]]), np.array([0.0, -1.0]))  # x <= 0 and x >= 1
    assert math.isnan(support(*empty, np.array([1.0]))[0])
    assert chebyshev_ball(*empty)[1] == pytest.approx(-0.5)  # both faces move out by 1/2 to meet
    with pytest.raises(ValueError, match="no interior"):
        Polytope("e", (0,), *empty).chebyshev_centre()


@pytest.mark.parametrize("depth", [0.0, 0.4])
def test_every_outline_point_lies_on_the_boundary_of_the_grown_set(depth):
    """In the plane of the set, each point is at distance ``depth`` from it (its exact signed distance)."""
    _, p = _random_polytopes(2, 1, seed=3)[0]
    sets = [Sphere("s", (0, 1), np.array([1.0, 2.0]), 0.5), Box("b", (0, 1), np.array([0.0, 1.0]),
                                                                 np.array([2.0, 1.5])), p]
    for o in sets:
        ring = o.outline((0, 1), depth)
        assert ring.shape[1] == 2 and np.array_equal(ring[0], ring[-1])  # closed
        dist = o.distance(ring.T)
        # A polytope's rounded corners are polygons inscribed in circles of 96 points a turn.
        slack = depth * (1 - np.cos(np.pi / 96)) if o.shape == "polytope" else 0.0
        assert np.all(dist <= depth + 1e-9) and np.all(dist >= depth - slack - 1e-9), o.name


def test_the_shadow_of_a_3d_set_is_the_grown_shadow_of_the_set():
    """Projected on (x, z), a ball is a disk of the same radius and a box the rectangle of its two coordinates."""
    s = Sphere("s", (0, 1, 2), np.array([1.0, 2.0, 3.0]), 0.5)
    np.testing.assert_allclose(np.linalg.norm(s.outline((0, 2), 0.25) - [1.0, 3.0], axis=1), 0.75, rtol=1e-12)
    b = Box("b", (0, 1, 2), np.array([0.0, 1.0, -1.0]), np.array([2.0, 1.5, 0.5]))
    flat = Box("f", (0, 1), np.array([0.0, -1.0]), np.array([2.0, 0.5]))
    np.testing.assert_allclose(b.outline((0, 2), 0.25), flat.outline((0, 1), 0.25))


def test_the_convex_form_tells_the_free_side_as_the_distance_does():
    """A point is in the form's ball or half-spaces exactly when its distance says it is not free (workspace:
    free inside), at random points of each shape."""
    rng = np.random.default_rng(7)
    _, p = _random_polytopes(2, 1, seed=5)[0]
    sets = [Sphere("s", (0, 1), np.array([1.0, 2.0]), 1.5), Box("b", (0, 1), np.array([0.0, 1.0]),
                                                                 np.array([2.0, 1.5])), p,
            Workspace((0, 1), np.array([-1.0, 0.0]), np.array([3.0, 2.0])), PairSeparation("sep", (0, 1, 2, 3), 1.0)]
    for o in sets:
        z = rng.uniform(-4.0, 4.0, size=(len(o.axes), 4000))
        form = o.convex_form()
        w = o.selector(len(o.axes)) @ z  # the form's coordinates C x (the state is z here)
        if form.radius is not None:
            inside = np.linalg.norm(w - form.center[:, None], axis=0) < form.radius
        else:
            inside = np.all(form.G @ w <= form.h[:, None], axis=0)
        dist = o.distance(z)
        keep = np.abs(dist) > 1e-9  # away from the boundary
        blocked = inside != form.free_inside
        np.testing.assert_array_equal(blocked[keep], dist[keep] < 0, err_msg=o.name)
        assert o.solid == (o.shape in ("sphere", "box", "polytope"))


def test_a_set_rebuilt_from_its_stored_attributes_is_the_set():
    """What a result file stores of a set (its shape name and attributes, its motion's too) gives the same set
    back: the same class and the same distance at random points and times; an unknown shape is refused."""
    rng = np.random.default_rng(11)
    _, p = _random_polytopes(3, 1, seed=8)[0]
    walk = Motion.path(np.array([0.0, 1.0, 2.0]), rng.normal(size=(3, 3)))
    sets = [Sphere("s", (0, 1, 2), np.array([1.0, -1.0, 0.5]), 0.7, walk),
            Box("b", (0, 1, 2), np.array([0.0, 1.0, -1.0]), np.array([2.0, 1.5, 0.5]),
                Motion.constant_velocity(np.array([0.3, 0.0, -0.2]))),
            Polytope("p", (0, 1, 2), p.G, p.h), PairSeparation("sep", (0, 1, 2, 3, 4, 5), 0.4)]
    for o in sets:
        attrs = {**o.attributes(), **(o.motion.attributes() if getattr(o, "motion", None) else {})}
        back = set_from_attributes(o.name, o.shape, o.axes, attrs)
        assert type(back) is type(o) and back.axes == o.axes
        z, t = rng.uniform(-3.0, 3.0, size=(len(o.axes), 200)), rng.uniform(0.0, 3.0, size=200)
        np.testing.assert_array_equal(back.distance(z, t), o.distance(z, t), err_msg=o.name)
    with pytest.raises(ValueError, match="unknown shape 'cone'"):
        set_from_attributes("c", "cone", (0, 1), {})


def test_a_solid_s_surface_lies_on_its_boundary_and_its_nearest_point_is_at_its_distance():
    """Every point of a surface is at distance 0 from the solid; from points outside, the nearest point of a ball
    or a box is on the boundary at exactly the point's distance, a polytope's (sampled) no nearer than it."""
    rng = np.random.default_rng(12)
    _, p = _random_polytopes(3, 1, seed=9)[0]
    sets = [Sphere("s", (0, 1, 2), np.array([1.0, 2.0, 3.0]), 0.5),
            Box("b", (0, 1, 2), np.array([0.0, 1.0, -1.0]), np.array([2.0, 1.5, 0.5])), p]
    for o in sets:
        mesh = surface(o)
        points = (np.stack([a.ravel() for a in mesh.grid]) if mesh.grid is not None else mesh.vertices.T)
        np.testing.assert_allclose(o.distance(points), 0.0, atol=1e-9, err_msg=o.name)
        if mesh.triangles is not None:
            assert mesh.triangles.shape[1] == 3 and mesh.triangles.max() < len(mesh.vertices)
        centre = o.chebyshev_centre()[0]
        for z in centre + rng.normal(size=(20, 3)) * 4.0:
            d = float(o.distance(z[:, None])[0])
            if d <= 0:
                continue
            q = nearest_point(o, z)
            assert float(o.distance(q[:, None])[0]) <= 1e-9, o.name  # in the solid
            gap = float(np.linalg.norm(z - q))
            if o.shape == "polytope":
                assert gap >= d - 1e-9
            else:
                assert gap == pytest.approx(d, rel=1e-12, abs=1e-12)


def test_the_sentences_and_roles_of_the_sets():
    """A breach of an obstacle is inside it, of the workspace outside; the finders pick the workspace and the
    separations by their class."""
    ws = Workspace((0, 1), np.array([-1.0, 0.0]), np.array([3.0, 2.0]))
    ball, sep = Sphere("a", (0, 1), np.array([1.0, 1.0]), 0.2), PairSeparation("sep", (0, 1, 2, 3), 1.0)
    assert f"{ball.breach} {ball.label(ball.grown)}" == "inside the inflated obstacle 'a'"
    assert f"{ws.breach} {ws.label(ws.grown)}" == "outside the eroded workspace"
    assert (ball.label(), ws.label()) == ("obstacle 'a'", "the workspace")
    assert (ball.legend(), sep.legend(), ws.legend()) == ("a", "sep (separation)", "workspace")
    assert workspace_of([ball, sep, ws]) is ws and workspace_of([ball, sep]) is None
    assert separation_indices([ball, sep, ws, sep]) == (1, 3)


_SHAPES = ("sphere", "box", "polytope", "separation", "workspace")
_CLASSES = ("Sphere", "Box", "Polytope", "PairSeparation", "Workspace")


def _shape_dispatches(source: str) -> int:
    """How many comparisons of a ``shape`` with a shape name, and ``isinstance`` tests against a set class."""
    count = 0
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Compare):
            sides = [node.left, *node.comparators]
            asks = any(isinstance(c, ast.Attribute) and c.attr == "shape" or isinstance(c, ast.Name) and c.id == "shape"
                       for c in sides)
            names = [c.value for c in sides if isinstance(c, ast.Constant)]
            names += [e.value for c in sides if isinstance(c, (ast.Tuple, ast.List, ast.Set))
                      for e in c.elts if isinstance(e, ast.Constant)]
            count += asks and any(n in _SHAPES for n in names)
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "isinstance":
            kinds = node.args[1:]
            names = [k.id for k in kinds if isinstance(k, ast.Name)]
            names += [e.id for k in kinds if isinstance(k, ast.Tuple) for e in k.elts if isinstance(e, ast.Name)]
            count += any(n in _CLASSES for n in names)
    return count


def test_no_module_outside_geometry_dispatches_on_a_set_s_shape():
    found = {}
    for path in sorted((ROOT / "erosion_cli").rglob("*.py")):
        rel = path.relative_to(ROOT / "erosion_cli").as_posix()
        if rel.startswith("geometry/"):
            continue
        if (count := _shape_dispatches(path.read_text())):
            found[rel] = count
    assert not found, f"shape dispatch outside geometry/ (use the set protocol of geometry/sets.py): {found}"


def test_the_dispatch_finder_sees_both_kinds():
    assert _shape_dispatches('if o.shape == "sphere":\n    pass\n') == 1
    assert _shape_dispatches('x = [s for s in sets if s.shape not in ("workspace", "separation")]\n') == 1
    assert _shape_dispatches("if isinstance(o, (Box, Polytope)):\n    pass\n") == 1
    assert _shape_dispatches('if kind == "box" and isinstance(o, dict) and "workspace" in f:\n    pass\n') == 0
