"""``erosion plot``: the figures of a solved and validated result file."""

from __future__ import annotations

import os
import shutil
import stat
from pathlib import Path

import h5py
import matplotlib.image as mpimg
import matplotlib.pyplot as plt
import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from erosion_cli.cli.app import app
from erosion_cli.errors import InputError
from erosion_cli.report.figure_data import applied_inputs, clearance_series, held_interval
from erosion_cli.geometry.sets import Box, Polytope, Sphere
from erosion_cli.geometry.outlines import projected_outline, rounded_box
from erosion_cli.report.figures import parse_times, snapshot_times
from erosion_cli.report.scene import build_scene, closest_approaches, draw_section, widest_plane
from erosion_cli.report.scene_figures import scene_figure
from erosion_cli.report.style import PAPER_WIDTH, STYLES
from erosion_cli.io.results import load_result
from .conftest import with_paper_box

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()
#: The figures of a validated file without applied-input limits.
BASIC = ("scene", "snapshots", "tube", "cost")


def _scenario(tmp: Path, source: Path, **changes) -> Path:
    """A copy of a scenario file with a coarser grid (and other changes, ``a__b=value`` for ``a.b``) for speed."""
    data = yaml.safe_load(source.read_text())
    data["horizon"]["intervals"] = changes.pop("intervals")
    if data.get("tube", {}).get("rate", {}).get("region", {}).get("reference_error") == "auto":
        with_paper_box(data)  # coarse grids leave auto no box; the figures are what these tests check
    for dotted, value in changes.items():
        *parents, key = dotted.split("__")
        node = data
        for p in parents:
            node = node[p]
        node[key] = value
    path = tmp / source.name
    path.write_text(yaml.safe_dump(data))
    return path


def _invoke(*args: str):
    return runner.invoke(app, [str(a) for a in args])


def _solved(tmp: Path, scenario: Path, paths: int | None = None, code: int = 0) -> Path:
    result = tmp / "result.h5"
    solved = _invoke("solve", scenario, "-o", result)
    assert solved.exit_code == code, solved.output
    if paths:
        checked = _invoke("validate", result, "-n", str(paths), "--seed", "1", "--workers", "1")
        assert checked.exit_code == 0, checked.output
    return result


@pytest.fixture(scope="session")
def validated(tmp_path_factory) -> Path:
    """The double integrator with 100 intervals (T = 5 s), solved and validated with few paths."""
    tmp = tmp_path_factory.mktemp("di")
    return _solved(tmp, _scenario(tmp, ROOT / "scenarios" / "double_integrator_3d.yaml", intervals=100), paths=300)


@pytest.fixture(scope="session")
def planar(tmp_path_factory) -> Path:
    """A unicycle-like 2-D scenario, solved but not validated."""
    tmp = tmp_path_factory.mktemp("uni")
    return _solved(tmp, _scenario(tmp, ROOT / "scenarios" / "unicycle.yaml", intervals=60,
                                  tube__rate__method="sampled", tube__rate__samples=5000))


@pytest.fixture(scope="session")
def applied(tmp_path_factory) -> Path:
    """A 2-D double integrator whose applied inputs are limited to ±5 (nearly active), solved and validated."""
    tmp = tmp_path_factory.mktemp("applied")
    scenario = _scenario(tmp, ROOT / "tests" / "data" / "feasible" / "di2d_applied_limits.yaml", intervals=60,
                         inputs__applied={"lower": [-5.0, -5.0], "upper": [5.0, 5.0]})
    return _solved(tmp, scenario, paths=300)


@pytest.fixture(scope="session")
def failed(tmp_path_factory) -> Path:
    """A solve that fails (input bounds too tight for the horizon): its last iterate does not start at the start."""
    tmp = tmp_path_factory.mktemp("failed")
    return _solved(tmp, ROOT / "tests" / "data" / "infeasible" / "input_bounds_too_tight.yaml", code=3)


def _image(path: Path) -> np.ndarray:
    assert path.stat().st_size > 0
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 200
    # Not a blank canvas: some pixels differ from the background.
    assert float(img[..., :3].std()) > 0.01
    return img


def test_all_figures(validated, tmp_path):
    out = tmp_path / "figs"
    res = _invoke("plot", validated, "-o", out)
    assert res.exit_code == 0, res.output
    for name in BASIC:
        _image(out / f"{name}.png")
        assert f"{out / name}.png" in res.output
    # No applied-input limits in this scenario: no inputs figure.
    assert sorted(p.name for p in out.iterdir()) == sorted(f"{n}.png" for n in BASIC)


def test_pdf_and_times(validated, tmp_path):
    out = tmp_path / "figs"
    res = _invoke("plot", validated, "-o", out, "--pdf", "--times", "0.5,9", "--dpi", "60")
    assert res.exit_code == 0, res.output
    for name in BASIC:
        assert (out / f"{name}.pdf").read_bytes().startswith(b"%PDF")


@pytest.mark.parametrize("mask,expected", [(0o022, 0o644), (0o027, 0o640)])
def test_figures_get_the_permissions_of_the_umask(validated, tmp_path, mask, expected):
    before = os.umask(mask)
    try:
        res = _invoke("plot", validated, "-o", tmp_path / "figs", "--pdf", "--dpi", "40")
    finally:
        os.umask(before)
    assert res.exit_code == 0, res.output
    files = list((tmp_path / "figs").iterdir())
    assert len(files) == 2 * len(BASIC)
    assert {stat.S_IMODE(p.stat().st_mode) for p in files} == {expected}


def test_refuses_to_overwrite(validated, tmp_path):
    out = tmp_path / "figs"
    assert _invoke("plot", validated, "-o", out, "--dpi", "40").exit_code == 0
    before = {p: p.stat().st_mtime_ns for p in out.iterdir()}
    again = _invoke("plot", validated, "-o", out)
    assert again.exit_code == 2
    assert "--overwrite" in again.output
    assert {p: p.stat().st_mtime_ns for p in out.iterdir()} == before
    assert _invoke("plot", validated, "-o", out, "--overwrite", "--dpi", "40").exit_code == 0


def test_dpi_scales_the_pixels(planar, tmp_path):
    """The same figure at twice the dpi has twice the pixels along each side (the trimmed size is in inches)."""
    sizes = {}
    for dpi in (50, 100):
        out = tmp_path / str(dpi)
        res = _invoke("plot", planar, "-o", out, "--dpi", str(dpi))
        assert res.exit_code == 0, res.output
        sizes[dpi] = np.array(mpimg.imread(out / "scene.png").shape[:2])
    np.testing.assert_allclose(sizes[100], 2 * sizes[50], atol=3)


def test_paper_style_is_one_column_wide(validated, applied, tmp_path):
    """Every paper figure is exactly PAPER_WIDTH inches wide: PAPER_WIDTH × dpi pixels."""
    dpi = 80
    for source, names in ((validated, BASIC), (applied, BASIC + ("inputs",))):
        out = tmp_path / source.parent.name
        res = _invoke("plot", source, "-o", out, "--style", "paper", "--dpi", str(dpi))
        assert res.exit_code == 0, res.output
        for name in names:
            height, width = _image(out / f"{name}.png").shape[:2]
            assert width == round(PAPER_WIDTH * dpi), name
            assert height > width / 2, name


@pytest.mark.parametrize("args, field", [(("--style", "papr"), "--style"), (("--dpi", "0"), "--dpi"),
                                         (("--dpi", "5000"), "--dpi")])
def test_bad_style_and_dpi(planar, tmp_path, args, field):
    res = _invoke("plot", planar, "-o", tmp_path / "figs", *args)
    assert res.exit_code == 2 and field in res.output
    assert not (tmp_path / "figs").exists()


def test_bad_result_files(tmp_path):
    missing = _invoke("plot", tmp_path / "missing.h5", "-o", tmp_path / "figs")
    assert missing.exit_code == 2 and "no such file" in missing.output
    text = tmp_path / "notes.h5"
    text.write_text("not hdf5")
    assert _invoke("plot", text, "-o", tmp_path / "figs").exit_code == 2
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f.attrs["format"] = "something-else"
    res = _invoke("plot", foreign, "-o", tmp_path / "figs")
    assert res.exit_code == 2 and "not an erosion result" in res.output
    assert not (tmp_path / "figs").exists()


def test_incomplete_validation_group(validated, tmp_path):
    broken = tmp_path / "broken.h5"
    shutil.copyfile(validated, broken)
    with h5py.File(broken, "r+") as f:
        del f["validation/sample_paths"]
    res = _invoke("plot", broken, "-o", tmp_path / "figs")
    assert res.exit_code == 2 and "sample_paths" in res.output


@pytest.mark.parametrize("style", ["default", "paper"])
def test_titles_say_how_the_rate_was_obtained(validated, planar, solved_paper, style):
    stored = load_result(validated)
    certified = build_scene(stored, stored.validation).title("x", STYLES[style])
    assert "certified" in certified and "ESTIMATE" not in certified
    sampled = build_scene(load_result(planar), None).title("x", STYLES[style])
    assert "ESTIMATE" in sampled and "not certified" in sampled
    assert ("\n" in sampled) == (style == "default")  # the paper style's titles are one line
    unicycle = load_result(solved_paper["unicycle"][1])
    interval = build_scene(unicycle, None).title("x", STYLES[style])
    # The paper's unicycle re-solves with the rate certified along its plan's tube (docs/theory.md §4.7).
    assert unicycle.contraction.details["rate_basis"] == "along the plan"
    assert "certified along the plan" in interval and "ESTIMATE" not in interval


def test_bad_times(validated, tmp_path):
    res = _invoke("plot", validated, "-o", tmp_path, "--times", "1,x")
    assert res.exit_code == 2 and "--times" in res.output


def test_planar_scene_without_validation(planar, tmp_path):
    out = tmp_path / "figs"
    res = _invoke("plot", planar, "-o", out, "--dpi", "60")
    assert res.exit_code == 0, res.output
    _image(out / "scene.png")
    assert [p.name for p in out.iterdir()] == ["scene.png"]
    assert "no /validation" in res.output


def test_parse_and_clip_times():
    assert parse_times("1, 3,5") == (1.0, 3.0, 5.0)
    assert snapshot_times((1.0, 3.0, 5.0), 3.0) == [1.0, 3.0]
    with pytest.raises(InputError, match="non-negative"):
        parse_times("-1")


# ------------------------------------------------------------------ the start marker
@pytest.mark.parametrize("style", ["default", "paper"])
def test_start_marker_is_the_scenarios_start(failed, style):
    """A failed solve's last iterate starts elsewhere; the marker sits at the scenario's start in every panel."""
    result = load_result(failed)
    with h5py.File(failed, "r") as f:
        start = np.asarray(yaml.safe_load(f["scenario"][()].decode())["start"], float)
        assert f.attrs["status"] == "failed"
    assert not np.allclose(result.plan.x[0], start, atol=1e-3)  # else the test could not tell them apart
    scene = build_scene(result, None)
    fig = scene_figure(scene, STYLES[style])
    try:
        markers = [c for ax in fig.axes for c in ax.collections if c.get_gid() == "start"]
        assert len(markers) == 1  # one plane: px, vx
        np.testing.assert_allclose(markers[0].get_offsets()[0], start[list(scene.axes)], atol=1e-12)
    finally:
        plt.close(fig)


@pytest.mark.parametrize("style", ["default", "full"])
def test_start_marker_in_every_projection(validated, style):
    """A 3-D scene: the 3-D view and its projections (default: the one of the largest spread; full: all three)
    all put the start at the scenario's start."""
    result = load_result(validated)
    start = np.asarray(yaml.safe_load(result.scenario_text)["start"], float)[:3]
    fig = scene_figure(build_scene(result, load_result(validated).validation), STYLES[style])
    try:
        markers = {ax: c for ax in fig.axes for c in ax.collections if c.get_gid() == "start"}
        planes = []
        for ax, marker in markers.items():
            if hasattr(marker, "_offsets3d"):
                np.testing.assert_allclose(np.ravel(marker._offsets3d), start, atol=1e-12)
            else:
                planes.append(marker.get_offsets()[0])
        shown = [(0, 1), (0, 2), (1, 2)] if style == "full" else [widest_plane(result.plan.x[:, :3])]
        assert len(markers) == 1 + len(shown)
        np.testing.assert_allclose(planes, [start[list(dims)] for dims in shown], atol=1e-12)
    finally:
        plt.close(fig)


def test_widest_plane_drops_the_least_spread_coordinate():
    t = np.linspace(0, 1, 50)
    assert widest_plane(np.column_stack([t, 0.1 * t, 3 * t])) == (0, 2)
    assert widest_plane(np.column_stack([0.0 * t, t, -t])) == (1, 2)
    assert widest_plane(np.column_stack([t, 2 * t, np.sin(t) * 0.01])) == (0, 1)


@pytest.mark.parametrize("style", ["default", "full", "paper"])
def test_the_workspace_is_always_in_view(validated, style):
    """Every space panel holds the whole workspace box (its faces were cut off when the path was far from them)."""
    result = load_result(validated)
    lower, upper = result.workspace.lower, result.workspace.upper
    fig = scene_figure(build_scene(result, None), STYLES[style])
    try:
        panels = [ax for ax in fig.axes if any(c.get_gid() == "start" for c in ax.collections)]
        assert panels
        for ax in panels:
            names = [ax.get_xlabel().split(" ")[0], ax.get_ylabel().split(" ")[0]]
            limits = [ax.get_xlim(), ax.get_ylim()]
            if hasattr(ax, "get_zlim"):
                names.append(ax.get_zlabel().split(" ")[0])
                limits.append(ax.get_zlim())
            for name, (lo, hi) in zip(names, limits):
                i = result.loop.state_names.index(name)
                assert lo <= lower[i] and upper[i] <= hi, (style, name)
    finally:
        plt.close(fig)


# ------------------------------------------------------------------ the clearance panel
@pytest.mark.parametrize("which", ["validated", "planar"])
def test_clearance_reproduces_the_stored_witness(which, request):
    """The panel's smallest gap to the depth is the solver's dense witness, at the same set and time."""
    path = request.getfixturevalue(which)
    r = load_result(path)
    series = clearance_series(r)
    approach = closest_approaches(series)
    gaps = series.slack[np.arange(len(series.names)), approach]
    least = int(np.argmin(gaps))
    np.testing.assert_allclose(gaps[least], r.dense.min_clearance, rtol=1e-9, atol=1e-12)
    assert series.names[least] == r.dense.worst
    assert series.t[approach[least]] == pytest.approx(r.dense.worst_time, abs=1e-9)
    assert r.status == "solved" and np.all(series.slack >= 0)


def test_clearance_at_the_nodes_is_the_stored_plans(planar):
    """At the nodes the replay is the stored plan: distances computed from /nominal/x and /obstacles by hand."""
    r = load_result(planar)
    series = clearance_series(r)
    nodes = series.t[::series.substeps]
    with h5py.File(planar, "r") as f:
        x = f["nominal/x"][()]
        radius = f["tube/radius"][()]
        for name, o in f["obstacles"].items():
            i = series.names.index(name)
            z = x[:, list(o.attrs["axes"])]
            if o.attrs["shape"] == "sphere":
                d = np.linalg.norm(z - o.attrs["center"], axis=1) - o.attrs["radius"]
            else:  # box, the point outside it
                d = np.linalg.norm(np.maximum(np.maximum(o.attrs["lower"] - z, z - o.attrs["upper"]), 0.0), axis=1)
            np.testing.assert_allclose(series.distance[i, ::series.substeps], d, atol=1e-6)
            np.testing.assert_allclose(series.depth[i, ::series.substeps], o.attrs["erosion_scale"] * radius,
                                       rtol=1e-12)
    np.testing.assert_allclose(nodes, r.plan.t, atol=1e-12)


# ------------------------------------------------------------------ applied inputs
def test_inputs_figure_only_with_applied_limits(applied, tmp_path):
    out = tmp_path / "figs"
    res = _invoke("plot", applied, "-o", out, "--dpi", "50")
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in out.iterdir()) == sorted(f"{n}.png" for n in BASIC + ("inputs",))
    _image(out / "inputs.png")


def test_inputs_figure_states_validates_count(applied):
    """The inputs figure reports validate's count of applied-input exits over every simulated path."""
    from erosion_cli.report.series_figures import inputs_figure

    r = load_result(applied)
    v = r.validation
    fig = inputs_figure(build_scene(r, v))
    try:
        title = fig.legends[0].get_title().get_text()
        assert title.startswith(f"{v.applied.count} of {v.paths} simulated paths leave a limit")
        assert f"{v.applied.cp_upper:.3g}" in title and "Monte Carlo" in title
    finally:
        plt.close(fig)


def test_applied_input_is_u_plus_K_deviation(applied):
    """The drawn applied input, nominal and sampled, is u + K(x − x_ref) with the stored K, u and x_ref held."""
    r = load_result(applied)
    v = r.validation
    with h5py.File(applied, "r") as f:
        K, u, ref, t = f["closed_loop/K"][()], f["nominal/u"][()], f["nominal/x_ref"][()], f["nominal/t"][()]
    h = t[1] - t[0]
    k = np.minimum((v.sample_t / h + 1e-9).astype(int), len(u) - 1)
    expected = u[k][None] + (v.sample_paths - ref[k][None]) @ K.T
    np.testing.assert_allclose(applied_inputs(r, v.sample_t, v.sample_paths), expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(held_interval(t, t), np.r_[np.arange(len(u)), len(u) - 1])


def test_nominal_applied_input_keeps_the_tightened_limits(applied):
    """By construction the nominal applied input stays within the limits tightened by /tube/input_erosion."""
    r = load_result(applied)
    limits = r.inputs
    series = clearance_series(r)
    w = applied_inputs(r, series.t, series.x)
    e = np.column_stack([np.interp(series.t, r.plan.t, r.input_erosion[:, i]) for i in range(r.loop.p)])
    assert list(limits.applied_bounded) == [0, 1]
    assert np.all(w >= limits.applied_lower + e - 1e-7) and np.all(w <= limits.applied_upper - e + 1e-7)
    # The limits matter here: the tightened lower limit is within 5 % of the range of the nominal input.
    assert np.min(w - limits.applied_lower - e) < 0.05 * 10.0


# ------------------------------------------------------------------ outlines and sections
@pytest.mark.parametrize("lower, upper, depth",
                         [([0.0, 0.0], [1.0, 2.0], 0.3), ([0.0, 0.0, 0.0], [1.0, 2.0, 0.5], 0.2)])
def test_rounded_box_is_at_the_depth(lower, upper, depth):
    """Every boundary point lies at distance ``depth`` from the box, and the faces are covered."""
    pts = rounded_box(np.array(lower), np.array(upper), depth)
    pts = pts.reshape(len(lower), -1) if pts.ndim == 3 else pts.T
    outside = np.maximum(np.maximum(np.array(lower)[:, None] - pts, pts - np.array(upper)[:, None]), 0.0)
    np.testing.assert_allclose(np.linalg.norm(outside, axis=0), depth, rtol=1e-9)
    np.testing.assert_allclose(pts.min(axis=1), np.array(lower) - depth, atol=1e-2)
    np.testing.assert_allclose(pts.max(axis=1), np.array(upper) + depth, atol=1e-2)


def test_shadows_of_grown_obstacles():
    """Shadow on (x, z) of a sphere, a box and the same box as a polytope, grown by d: every outline point is at
    distance d from the shadow of the obstacle itself (a disk of the same radius, the projected rectangle)."""
    d = 0.25
    sphere = Sphere("s", (0, 1, 2), np.array([1.0, 2.0, 3.0]), 0.5)
    ring = projected_outline(sphere, (0, 2), d)
    np.testing.assert_allclose(np.linalg.norm(ring - [1.0, 3.0], axis=1), 0.5 + d, rtol=1e-12)
    lower, upper = np.array([0.0, 1.0, -1.0]), np.array([2.0, 1.5, 0.5])
    G = np.vstack([np.eye(3), -np.eye(3)])
    for o in (Box("b", (0, 1, 2), lower, upper), Polytope("p", (0, 1, 2), G, np.r_[upper, -lower])):
        ring = projected_outline(o, (0, 2), d)
        outside = np.maximum(np.maximum(lower[[0, 2]] - ring, ring - upper[[0, 2]]), 0.0)
        # The polytope's rounded corners are polygons inscribed in the circle: within (1 − cos(π/96)) d.
        np.testing.assert_allclose(np.linalg.norm(outside, axis=1), d, atol=d * (1 - np.cos(np.pi / 96)) + 1e-12)
        np.testing.assert_allclose(ring.min(axis=0), lower[[0, 2]] - d, atol=1e-3)
        np.testing.assert_allclose(ring.max(axis=0), upper[[0, 2]] + d, atol=1e-3)


def test_cross_section_of_a_grown_sphere():
    """The section through a point at height z of a sphere of radius ρ grown by d is the circle of radius
    sqrt((ρ + d)² − (z − c_z)²); the sphere itself (radius ρ) is filled where the plane cuts it."""
    rho, d = 0.5, 0.3
    sphere = Sphere("s", (0, 1, 2), np.array([1.0, 2.0, 3.0]), rho)
    point = np.array([0.0, 0.0, 3.4])  # 0.4 above the centre: cuts the sphere and the grown sphere
    fig, ax = plt.subplots()
    try:
        draw_section(ax, sphere, point, (0, 1), d, "blue", 1.0)
        sets = {c.filled: c for c in ax.collections}
        assert set(sets) == {True, False}
        vertices = {filled: np.vstack([p.vertices for p in c.get_paths() if len(p.vertices)])
                    for filled, c in sets.items()}
        spacing = (2 * (rho + d) * 1.16) / 240  # the grid's spacing
        np.testing.assert_allclose(np.linalg.norm(vertices[False] - [1.0, 2.0], axis=1),
                                   np.sqrt((rho + d) ** 2 - 0.4 ** 2), atol=spacing)
        np.testing.assert_allclose(np.linalg.norm(vertices[True] - [1.0, 2.0], axis=1).max(),
                                   np.sqrt(rho ** 2 - 0.4 ** 2), atol=spacing)
    finally:
        plt.close(fig)


def test_clearance_panel_labels_the_sets_nearest_their_depth(planar, monkeypatch):
    """With many sets (a swarm's separations) only the LABELLED nearest their depth are labelled."""
    import erosion_cli.report.clearance as clearance

    monkeypatch.setattr(clearance, "LABELLED", 2)
    r = load_result(planar)
    series = clearance_series(r)
    gaps = series.slack[np.arange(len(series.names)), closest_approaches(series)]
    expected = {series.names[i] for i in np.argsort(gaps)[:2]}
    fig = scene_figure(build_scene(r, None))
    try:
        strip = fig.axes[1]
        assert {t.get_text() for t in strip.texts} == expected
        legend = [t.get_text() for t in fig.legends[0].get_texts()]
        assert f"{len(series.names) - 2} other sets, farther from their depth" in legend
    finally:
        plt.close(fig)


def test_solve_report_states_the_feedbacks_share_of_each_applied_limit(applied):
    """The share printed is max_t r_P(t)·sqrt(k_i P⁻¹ k_iᵀ) over the half-range, from the file's K, P and r_P."""
    from erosion_cli.report.wording import applied_input_lines

    with h5py.File(applied) as f:
        K, P, r = f["closed_loop/K"][()], f["contraction/metric"][()], f["tube/radius"][()]
    deviation = r.max() * np.sqrt(np.einsum("ij,jk,ik->i", K, np.linalg.inv(P), K))
    [line] = applied_input_lines(load_result(applied))
    for name, d in zip(("ux", "uy"), deviation):
        assert f"{name} {d:.4g} ({d / 5.0:.0%} of the half-range)" in line
