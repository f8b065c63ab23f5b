"""Gaps between sets: exact distances for every pair of set kinds and to the workspace's faces.

Two independent references:

* a construction with a known answer: translate B so that its support point in
  the direction −u lands at A's support point in the direction u, plus g·u;
  the hyperplane ``uᵀz = h_A(u)`` separates them by g and the two support points
  are g apart, so the distance is exactly g (0: touching);
* brute force: seeded uniform samples of both sets and the smallest distance
  between samples (never below the true distance, and close to it).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.spatial import cKDTree
from typer.testing import CliRunner

from erosion_cli.cli.app import app
from erosion_cli.geometry.gaps import Gap, blocked_gaps, gaps, set_distance, workspace_faces
from erosion_cli.geometry.sets import Box, PairSeparation, Polytope, Sphere, Workspace

from .conftest import scenario_dict, write_scenario

KINDS = ("sphere", "box", "polytope")
PAIRS = list(itertools.combinations_with_replacement(KINDS, 2))


def rotation(d: int, rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(d, d)))
    return q * np.sign(np.diag(r))


def make_set(kind: str, d: int, rng: np.random.Generator):
    """A set of the given kind around the origin, of size about 1 (a rotated hexagon or octahedron)."""
    axes = tuple(range(d))
    if kind == "sphere":
        return Sphere("s", axes, np.zeros(d), float(rng.uniform(0.3, 0.8)))
    if kind == "box":
        return Box("b", axes, -rng.uniform(0.2, 0.7, d), rng.uniform(0.2, 0.7, d))
    if d == 2:
        normals = np.array([[np.cos(a), np.sin(a)] for a in np.linspace(0, 2 * np.pi, 7)[:-1]])
    else:
        normals = np.array(list(itertools.product((-1.0, 1.0), repeat=3))) / np.sqrt(3.0)
    G = normals @ rotation(d, rng).T
    return Polytope("p", axes, G, rng.uniform(0.3, 0.7, len(G)))


def support_point(S, u: np.ndarray) -> np.ndarray:
    """argmax of uᵀz over S (unique for a generic direction u)."""
    if isinstance(S, Sphere):
        return S.center + S.radius * u / np.linalg.norm(u)
    if isinstance(S, Box):
        return np.where(u > 0, S.upper, S.lower)
    res = linprog(-u, A_ub=S.G, b_ub=S.h, bounds=[(None, None)] * len(u), method="highs")
    return res.x


def translate(S, v: np.ndarray):
    if isinstance(S, Sphere):
        return Sphere(S.name, S.axes, S.center + v, S.radius)
    if isinstance(S, Box):
        return Box(S.name, S.axes, S.lower + v, S.upper + v)
    return Polytope(S.name, S.axes, S.G, S.h + S.G @ v)


def place_apart(A, B, gap: float, rng: np.random.Generator):
    """B translated to be exactly ``gap`` away from A (see the module docstring); gap 0 touches."""
    u = rng.normal(size=len(A.axes))
    u /= np.linalg.norm(u)
    return translate(B, support_point(A, u) - support_point(B, -u) + gap * u)


def bounds(S) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(S, Sphere):
        return S.center - S.radius, S.center + S.radius
    if isinstance(S, Box):
        return S.lower, S.upper
    d = S.G.shape[1]
    lo = [linprog(np.eye(d)[i], A_ub=S.G, b_ub=S.h, bounds=[(None, None)] * d, method="highs").fun for i in range(d)]
    hi = [-linprog(-np.eye(d)[i], A_ub=S.G, b_ub=S.h, bounds=[(None, None)] * d, method="highs").fun
          for i in range(d)]
    return np.array(lo), np.array(hi)


def contains(S, z: np.ndarray) -> np.ndarray:
    """Membership of points z (k, d)."""
    if isinstance(S, Sphere):
        return np.linalg.norm(z - S.center, axis=1) <= S.radius
    if isinstance(S, Box):
        return np.all((z >= S.lower) & (z <= S.upper), axis=1)
    return np.all(z @ S.G.T <= S.h, axis=1)


def samples(S, count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` uniform points of S (k, d), by rejection from its bounding box."""
    lo, hi = bounds(S)
    out = np.empty((0, len(lo)))
    while len(out) < count:
        z = rng.uniform(lo, hi, size=(4 * count, len(lo)))
        out = np.vstack([out, z[contains(S, z)]])
    return out[:count]


def brute_force(A, B, rng: np.random.Generator, count: int) -> float:
    return float(cKDTree(samples(B, count, rng)).query(samples(A, count, rng))[0].min())


COUNT = 40_000
#: A lower bound on the fraction of a small ball around a boundary point that lies in the set
#: (a box corner: 1/4 in 2-D, 1/8 in 3-D; taken as 1/12 in 3-D for the irregular octahedra's sharper vertices).
BALL_FRACTION = {2: 1 / 4, 3: 1 / 12}


def resolution(S, fraction: float, miss: float = 1e-6) -> float:
    """A radius ρ such that the nearest of COUNT uniform samples of S lies within ρ of any point of S.

    With probability at least ``1 − miss``: in the k dimensions S extends along, the chance
    that none of the samples falls in ``S ∩ B(x, ρ)``, of volume at least
    ``fraction·V_k·ρ^k``, is at most ``exp(−COUNT fraction V_k ρ^k / vol S)``.
    """
    lo, hi = bounds(S)
    extent = (hi - lo)[hi > lo]
    k = len(extent)
    unit_ball = {1: 2.0, 2: np.pi, 3: 4 * np.pi / 3}[k]
    return float((np.prod(extent) * np.log(1 / miss) / (COUNT * fraction * unit_ball)) ** (1 / k))


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("kinds", PAIRS, ids=["-".join(p) for p in PAIRS])
def test_distance_of_every_pair_kind_is_exact(kinds, d):
    rng = np.random.default_rng([d, *map(KINDS.index, kinds)])
    for trial in range(4):
        A, B = make_set(kinds[0], d, rng), make_set(kinds[1], d, rng)
        for gap in (0.0, 0.37, 1.4):
            B_at = place_apart(A, B, gap, rng)
            assert set_distance(A, B_at) == pytest.approx(gap, abs=1e-7), (trial, gap)
            assert set_distance(B_at, A) == pytest.approx(gap, abs=1e-7), (trial, gap)


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("kinds", PAIRS, ids=["-".join(p) for p in PAIRS])
def test_distance_of_every_pair_kind_against_brute_force_sampling(kinds, d):
    rng = np.random.default_rng([10 + d, *map(KINDS.index, kinds)])
    A, B = make_set(kinds[0], d, rng), make_set(kinds[1], d, rng)
    cases = {
        "apart": place_apart(A, B, 0.6, rng),
        "touching": place_apart(A, B, 0.0, rng),
        # B's interior point (the origin, moved) at A's interior point: they overlap.
        "overlapping": translate(B, 0.1 * rng.normal(size=d)),
        "random": translate(B, rng.uniform(-2.0, 2.0, size=d)),
    }
    for name, B_at in cases.items():
        exact = set_distance(A, B_at)
        sampled = brute_force(A, B_at, rng, COUNT)
        # No pair of points of the two sets is closer than the distance ...
        assert exact <= sampled + 1e-9, name
        # ... and the samples come as close as their resolution allows.
        tolerance = resolution(A, BALL_FRACTION[d]) + resolution(B_at, BALL_FRACTION[d])
        assert sampled - exact <= tolerance, (name, exact, sampled)
        if name in ("touching", "overlapping"):
            assert exact == 0.0, name


def test_sets_in_contact_are_at_distance_zero_exactly():
    # A box and a triangle sharing the edge x = 1, and a polytope inside another.
    square = Box("sq", (0, 1), np.zeros(2), np.ones(2))
    triangle = Polytope("tri", (0, 1), np.array([[-1.0, 0.0], [0.0, -1.0], [1.0, 1.0]]), np.array([-1.0, -0.2, 3.0]))
    assert set_distance(square, triangle) == 0.0
    big = Polytope("big", (0, 1), *Box("x", (0, 1), -np.ones(2), 2 * np.ones(2)).halfspaces())
    assert set_distance(big, Polytope("in", (0, 1), *square.halfspaces())) == 0.0
    # Just apart: 1e-6 is resolved, not called touching.
    moved = translate(triangle, np.array([1e-6, 0.0]))
    assert set_distance(square, moved) == pytest.approx(1e-6, rel=1e-4)


def test_boxes_as_polytopes_have_the_boxes_distance():
    rng = np.random.default_rng(4)
    for _ in range(20):
        a = Box("a", (0, 1, 2), *np.sort(rng.uniform(-2, 2, size=(2, 3)), axis=0))
        b = Box("b", (0, 1, 2), *np.sort(rng.uniform(-2, 2, size=(2, 3)), axis=0) + rng.uniform(-3, 3, 3))
        pa, pb = Polytope("pa", a.axes, *a.halfspaces()), Polytope("pb", b.axes, *b.halfspaces())
        closed_form = set_distance(a, b)
        assert set_distance(pa, pb) == pytest.approx(closed_form, abs=1e-8)
        assert set_distance(a, pb) == pytest.approx(closed_form, abs=1e-8)
        assert set_distance(pa, b) == pytest.approx(closed_form, abs=1e-8)


# --------------------------------------------------------------------------- workspace
WORKSPACE = {d: Workspace(tuple(range(d)), -2.0 * np.ones(d), 2.5 * np.ones(d)) for d in (2, 3)}


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("kind", KINDS)
def test_room_between_an_obstacle_and_each_workspace_face(kind, d):
    rng = np.random.default_rng([20 + d, KINDS.index(kind)])
    w = WORKSPACE[d]
    names = [f"x{i}" for i in range(d)]
    S = make_set(kind, d, rng)
    # Put S's highest point along axis j exactly `room` below the upper face, centred on the other axes.
    j, room = int(rng.integers(d)), 0.4
    e = np.eye(d)[j]
    shift = (w.upper[j] - room - support_point(S, e) @ e) * e
    S = translate(S, shift)
    found = gaps([S], w, names)
    assert len(found) == 2 * d and {g.second for g in found} == {"workspace"}
    by_face = {g.face: g.width for g in found}
    assert by_face[f"x{j} = 2.5"] == pytest.approx(room, abs=1e-7)
    # The lower face along j: the room is the lowest point's height above it.
    lowest = support_point(S, -e) @ e
    assert by_face[f"x{j} = -2"] == pytest.approx(lowest - w.lower[j], abs=1e-7)
    # Every face against brute force (the face sampled as a box of zero thickness).
    pts = samples(S, COUNT, rng)
    for label, face in workspace_faces(w, names):
        sampled = float(cKDTree(samples(face, COUNT, rng)).query(pts)[0].min())
        assert by_face[label] <= sampled + 1e-9
        # A face is a box in d - 1 dimensions: a quarter disc (2-D face) or half a segment at its corners.
        tolerance = resolution(S, BALL_FRACTION[d]) + resolution(face, 0.5 ** (d - 1))
        assert sampled - by_face[label] <= tolerance, label


def test_an_obstacle_across_a_face_and_one_outside_the_workspace():
    w = WORKSPACE[2]
    names = ["px", "py"]
    # A polytope across the face px = 2.5: it touches that face (no passage) and leaves room to the others.
    across = Polytope("across", (0, 1), np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]),
                      np.array([3.0, -2.0, 0.5, 0.5]))
    outside = Sphere("outside", (0, 1), np.array([4.0, 0.0]), 0.5)
    found = gaps([across, outside], w, names)
    walls = {g.face: g.width for g in found if g.second == "workspace" and g.first == "across"}
    assert walls["px = 2.5"] == 0.0
    assert walls["px = -2"] == pytest.approx(4.0) and walls["py = 2.5"] == pytest.approx(2.0)
    # The obstacle entirely outside leaves no passage inside the workspace: no workspace gaps for it.
    assert not [g for g in found if g.first == "outside" and g.second == "workspace"]
    assert [g.width for g in found if {g.first, g.second} == {"across", "outside"}] == [pytest.approx(0.5)]


def test_gaps_are_sorted_and_leave_out_separations_and_other_coordinates():
    a = Sphere("a", (0, 1), np.array([0.0, 0.0]), 0.5)
    b = Box("b", (0, 1), np.array([1.0, -0.5]), np.array([2.0, 0.5]))
    c = Polytope("c", (0, 1), *Box("x", (0, 1), np.array([-0.5, 3.0]), np.array([0.5, 4.0])).halfspaces())
    other = Sphere("other", (2, 3), np.zeros(2), 0.1)
    sep = PairSeparation("separation[0,1]", (0, 1, 2, 3), 0.5)
    found = gaps([a, b, c, other, sep], None, ["px", "py", "qx", "qy"])
    assert [(g.first, g.second) for g in found] == [("a", "b"), ("a", "c"), ("b", "c")]
    np.testing.assert_allclose([g.width for g in found], [0.5, 2.5, np.hypot(0.5, 2.5)])


def test_blocked_gaps_names_the_workspace_face():
    found = [Gap("gate", "workspace", 0.2, "py = 3"), Gap("a", "b", 0.0), Gap("a", "c", 5.0)]
    lines = blocked_gaps(found, {"gate": 0.15, "workspace": 0.1, "a": 1.0, "b": 1.0, "c": 1.0})
    assert lines == ["the erosion depths 0.15 + 0.1 exceed the gap 0.2 between 'gate' and the workspace face "
                     "py = 3: at the largest erosion no path passes between them"]


# ------------------------------------------------------------------------------- check
def test_check_reports_gaps_of_a_polytope_next_to_a_sphere_and_the_workspace(tmp_path):
    data = scenario_dict("unicycle.yaml")
    # The triangle {px >= 1.5, py >= 1.5, px + py <= 3.2}; the sphere 'west' at (-0.2, 1.5), radius 0.2.
    data["obstacles"] = [
        {"name": "tri", "shape": "polytope", "axes": ["px", "py"], "G": [[-1, 0], [0, -1], [1, 1]],
         "h": [-0.9, -0.9, 2.55]},
        {"name": "ball", "shape": "sphere", "axes": ["px", "py"], "center": [0.3, 1.5], "radius": 0.2},
    ]
    data["workspace"] = {"axes": ["px", "py"], "lower": [-1.0, -1.0], "upper": [3.0, 3.0]}
    path = write_scenario(tmp_path / "tri.yaml", data)
    result = CliRunner().invoke(app, ["check", str(path)])
    assert result.exit_code == 0, result.output
    # The sphere's centre is 0.6 from the face px = 0.9: the gap is 0.4.
    assert "gap             0.4 between 'tri' and 'ball'" in result.stdout
    # The triangle's lowest point is at py = 0.9, 1.9 above the face py = -1; the sphere's leftmost is 1.1 from px = -1.
    assert "between 'ball' and the workspace face px = -1" in result.stdout
    found = {line.split(" between ")[1].split(" (")[0]: float(line.split()[1])
             for line in result.stdout.splitlines() if line.startswith("gap ")}
    assert found["'tri' and 'ball'"] == pytest.approx(0.4)
    assert found["'ball' and the workspace face px = -1"] == pytest.approx(1.1)
