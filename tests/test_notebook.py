"""Habits from python-control, CVXPY and notebooks (issue 25 item 3): arrays, overrides by name, messages that
point at the override, short summaries, figures one at a time, progress, xarray."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest
import yaml

import erosion_cli as er

from .conftest import ROOT, SCENARIOS


def _minimal() -> dict:
    """docs/scenario.md's minimal scenario (a planar double integrator past a post), 40 intervals: solves in a second."""
    text = (ROOT / "docs" / "scenario.md").read_text()
    block = re.search(r"```yaml\n(.*?)```", text[text.index("## Scenario files"):], re.S).group(1)
    data = yaml.safe_load(block)
    data["horizon"]["intervals"] = 40
    return data


@pytest.fixture(scope="module")
def validated():
    """The minimal scenario solved and validated with 300 paths in this process."""
    result = er.solve(_minimal())
    er.validate(result, paths=300, seed=1, workers=1)
    return result


def test_numpy_arrays_are_accepted_wherever_lists_are():
    data = _minimal()
    as_arrays = dict(data, start=np.zeros(4), inputs={"lower": np.full(2, -10.0), "upper": np.array([10, 10])},
                     feedback={"type": "linear", "K": np.hstack([-10 * np.eye(2), -5 * np.eye(2)])},
                     noise={"g": np.float64(0.05)})
    from_arrays = er.load_scenario(as_arrays)
    from_lists = er.load_scenario(dict(data, feedback={"type": "linear", "K": [[-10, 0, -5, 0], [0, -10, 0, -5]]}))
    assert from_arrays.model_dump() == from_lists.model_dump()
    moved = er.with_overrides(from_lists, start=np.array([0.0, 0.1, 0.0, 0.0]), goal={"state": np.arange(4.0)})
    assert moved.start == [0.0, 0.1, 0.0, 0.0] and moved.goal.state == [0.0, 1.0, 2.0, 3.0]


def test_an_obstacle_is_changed_by_name_and_a_wrong_name_is_named():
    s = er.load_scenario(SCENARIOS / "double_integrator_3d.yaml")
    changed = er.with_overrides(s, obstacles={"low": {"center": np.array([0.5, 0.3, 0.8]), "radius": 0.2}})
    by_name = {o.name: o for o in changed.obstacles}
    assert by_name["low"].center == [0.5, 0.3, 0.8] and by_name["low"].radius == 0.2
    assert [o for o in changed.obstacles if o.name != "low"] == [o for o in s.obstacles if o.name != "low"]
    with pytest.raises(er.InputError, match=r"no entry named 'lwo' \(did you mean 'low'\?\)"):
        er.with_overrides(s, obstacles={"lwo": {"radius": 0.2}})


def test_override_errors_point_at_the_override_and_other_errors_at_the_file(tmp_path):
    path = tmp_path / "lab.yaml"
    path.write_text(yaml.safe_dump(_minimal(), sort_keys=False))
    s = er.load_scenario(path)
    with pytest.raises(er.InputError) as caught:
        er.with_overrides(s, obstacles={"post": {"radius": -1.0}})
    assert caught.value.file == f"{path}, overridden by with_overrides(obstacles=...)"
    assert caught.value.field == "obstacles[0].radius" and caught.value.line is None
    # Three axes: the override is fine, but the file's start (4 values) no longer fits: reported at its line.
    with pytest.raises(er.InputError) as caught:
        er.with_overrides(s, model={"axes": 3})
    problems = {p.field: p for p in getattr(caught.value, "problems", (caught.value,))}
    start_node = next(v for k, v in yaml.compose(path.read_text()).value if k.value == "start")
    start_line = start_node.start_mark.line + 1
    assert problems["start"].file == str(path) and problems["start"].line == start_line
    # Overrides of overrides keep both the file and the first override.
    twice = er.with_overrides(er.with_overrides(s, tube={"delta": 1e-2}), horizon={"T": 5.0})
    assert twice.tube.delta == 1e-2 and twice.horizon.T == 5.0
    with pytest.raises(er.InputError) as caught:
        er.with_overrides(twice, tube={"epsilon": 3.0})
    assert caught.value.file.endswith("with_overrides(tube=...)") and caught.value.file.startswith(str(path))


def test_a_schema_error_and_a_dimension_error_of_two_overrides_are_reported_together(tmp_path):
    """One run reports every problem (main's checks of the sections that parsed), each at its own override."""
    path = tmp_path / "lab.yaml"
    path.write_text(yaml.safe_dump(_minimal(), sort_keys=False))
    s = er.load_scenario(path)
    with pytest.raises(er.InputError) as caught:
        er.with_overrides(s, tube={"delta": 2.0}, start=[0.0, 0.0, 0.0])
    problems = {p.field: p for p in getattr(caught.value, "problems", (caught.value,))}
    assert set(problems) == {"tube.delta", "start"}
    assert problems["tube.delta"].file == f"{path}, overridden by with_overrides(tube=...)"
    assert problems["start"].file == f"{path}, overridden by with_overrides(start=...)"
    assert "expected 4 values" in problems["start"].message


def test_a_scenario_is_not_changed_in_place():
    s = er.load_scenario(_minimal())
    with pytest.raises(TypeError, match=r"with_overrides\(scenario, horizon=\.\.\.\)"):
        s.horizon = {"T": 2.0}


def test_summaries_are_short_and_say_what_matters(validated):
    s = er.load_scenario(_minimal())
    for obj, words in ((s, ["Scenario('minimal'", "post", "delta = 0.001"]),
                       (validated, ["Result('minimal'", "solved", "certified", "J_d", "300 paths"]),
                       (validated.validation, ["Validation('minimal'", "Monte-Carlo estimate", "300 paths"])):
        text, html = repr(obj), obj._repr_html_()
        assert len(text) < 700 and len(html) < 3000, (len(text), len(html))
        assert all(w in text for w in words), text
        assert html.startswith("<b>") and "<table>" in html
    assert str(validated.validation) == repr(validated.validation)  # print(validation) is the summary too


def test_to_xarray_labels_the_plan_and_survives_a_netcdf_file(validated, tmp_path):
    xr = pytest.importorskip("xarray")
    ds = validated.to_xarray()
    plan = validated.plan
    np.testing.assert_array_equal(ds["x"].sel(state="py").values, plan.x[:, 1])
    np.testing.assert_array_equal(ds["u"].sel(input="uy").values, plan.u[:, 1])
    np.testing.assert_array_equal(ds["t_interval"].values, plan.t[:-1])
    np.testing.assert_allclose(ds["radius"].interp(t=1.234).item(),
                               np.interp(1.234, plan.t, validated.radius))  # linear interpolation by label
    assert ds["x"].attrs["units"] == "px m, py m, vx m/s, vy m/s" and ds["t"].attrs["units"] == "s"
    K = ds["K"].sel(input="ux", state_j="vx").item()
    assert K == -5.0  # kd of the minimal scenario of docs/scenario.md
    assert ds.sizes["path"] == validated.validation.sample_paths.shape[0]
    assert ds.attrs["validation_kind"] == "Monte-Carlo estimate" and ds.attrs["guarantee"] == "certified"
    ds.to_netcdf(tmp_path / "plan.nc", engine="scipy")
    with xr.open_dataset(tmp_path / "plan.nc", engine="scipy") as back:
        np.testing.assert_array_equal(back["x_ref"].values, plan.x_ref)


def test_every_array_of_to_xarray_is_the_stored_one(validated, tmp_path):
    """Each variable and coordinate of ``to_xarray()`` of a *loaded* file equals the HDF5 dataset it names, read
    with h5py directly (not through load_result), with the same dimension labels and the file's units."""
    pytest.importorskip("xarray")
    import h5py

    path = validated.save(tmp_path / "plan.h5").path
    ds = er.load_result(path).to_xarray()
    stored = {"x": "nominal/x", "u": "nominal/u", "x_ref": "nominal/x_ref", "radius": "tube/radius",
              "erosion": "tube/erosion", "metric": "contraction/metric", "K": "closed_loop/K",
              "nominal_fine_x": "validation/nominal_fine_x", "sample_paths": "validation/sample_paths",
              "running_cost_mean": "validation/running_cost_mean", "running_cost_std": "validation/running_cost_std",
              "running_cost_nominal": "validation/running_cost_nominal",
              "t": "nominal/t", "t_interval": "nominal/t_interval", "t_fine": "validation/sample_t"}
    assert set(ds.data_vars) | {"t", "t_interval", "t_fine"} == set(stored)
    with h5py.File(path, "r") as f:
        for name, where in stored.items():
            np.testing.assert_array_equal(ds[name].values, f[where][()], err_msg=name)
            assert ds[name].attrs["units"] == f[where].attrs.get("units", ""), name
            labels = f[where].attrs.get("DIMENSION_LABELS")
            if labels is not None and all(labels):  # the file labels only its own axes (t, t_interval, ...)
                assert ds[name].dims[:len(labels)] == tuple(labels), name
        names = {k: list(f["nominal"].attrs[k]) for k in ("state_names", "input_names")}
    assert list(ds["state"].values) == list(ds["state_j"].values) == names["state_names"]
    assert list(ds["input"].values) == names["input_names"]
    # Label-based selection returns the column the names say: x[:, "vy"] is the file's fourth column.
    np.testing.assert_array_equal(ds["x"].sel(state="vy").values, validated.plan.x[:, 3])
    assert ds.sizes == {"t": 41, "t_interval": 40, "state": 4, "state_j": 4, "input": 2,
                        "t_fine": validated.validation.sample_t.size,
                        "path": validated.validation.sample_paths.shape[0]}  # the stored subset of the 300


# ------------------------------------------------------------------------------ figures
def test_plot_draws_the_figures_named_in_order(validated):
    import matplotlib.pyplot as plt

    figures = er.plot(validated, which=["cost", "scene"])
    assert list(figures) == ["scene", "cost"]
    for fig in figures.values():
        plt.close(fig)
    with pytest.raises(er.InputError, match=r"unknown figure 'tub' \(did you mean 'tube'\?\)"):
        er.plot(validated, which="tub")
    bare = er.solve(_minimal())  # not validated
    with pytest.raises(er.InputError, match=r"'tube' cannot be drawn: .*no /validation group"):
        er.plot(bare, which="tube")


def test_plot_into_a_folder_refuses_existing_files_with_the_api_keyword(validated, tmp_path):
    import matplotlib.pyplot as plt

    for fig in er.plot(validated, tmp_path, which="tube").values():
        plt.close(fig)
    before = (tmp_path / "tube.png").read_bytes()
    with pytest.raises(er.OutputExists, match=r"tube\.png: exists; pass overwrite=True to replace"):
        er.plot(validated, tmp_path, which="tube")
    assert (tmp_path / "tube.png").read_bytes() == before
    for fig in er.plot(validated, tmp_path, which="tube", overwrite=True).values():
        plt.close(fig)


def test_a_snapshot_time_beyond_the_horizon_warns(validated):
    import matplotlib.pyplot as plt

    T = float(validated.plan.t[-1])
    with pytest.warns(UserWarning, match=rf"times 10 s beyond the horizon T = {T:g} s"):
        figures = er.plot(validated, which="snapshots", times=np.array([0.5, 2.0, 10.0]))
    plt.close(figures["snapshots"])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the default times (1, 3, 5 s) are clipped to T = 4 s without a warning
        plt.close(er.plot(validated, which="snapshots")["snapshots"])
    with pytest.raises(er.InputError, match="non-negative"):
        er.plot(validated, which="snapshots", times=[-1.0])


def test_plot_into_a_given_axes_draws_the_main_panel(validated):
    import matplotlib.pyplot as plt

    fig, (left, middle, right) = plt.subplots(1, 3)
    assert er.plot(validated, which="tube", ax=left) == {"tube": fig}
    radius = next(line for line in left.get_lines() if line.get_label() == r"tube radius $r_P(t)$")
    np.testing.assert_array_equal(radius.get_ydata(), validated.radius)
    er.plot(validated, which="cost", ax=middle)
    nominal = next(line for line in middle.get_lines() if line.get_label() == "deterministic path")
    np.testing.assert_array_equal(nominal.get_ydata(), validated.validation.running_cost_nominal)
    er.plot(validated, which="scene", ax=right)
    assert right.get_xlabel().startswith("px") and right.get_ylabel().startswith("py")
    assert len(fig.axes) == 3  # nothing added beside the user's axes
    for which in (None, "snapshots"):
        with pytest.raises(er.InputError, match="ax"):
            er.plot(validated, which=which, ax=left)
    plt.close(fig)


def test_importing_the_figures_keeps_the_users_backend_and_figures():
    """A notebook has pyplot and its backend before erosion draws: switching to Agg would stop it showing figures."""
    import subprocess
    import sys

    code = ("import matplotlib; matplotlib.use('svg'); import matplotlib.pyplot as plt; fig = plt.figure(); "
            "import erosion_cli.report.figures; assert matplotlib.get_backend() == 'svg', matplotlib.get_backend(); "
            "assert plt.fignum_exists(fig.number)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr


def test_the_cli_notes_a_clamped_time_and_draws_only_the_figures_named(validated, tmp_path):
    from typer.testing import CliRunner

    from erosion_cli.cli.app import app

    path = tmp_path / "r.h5"
    validated.save(path)
    done = CliRunner().invoke(app, ["plot", str(path), "-o", str(tmp_path / "figs"), "--which", "snapshots",
                                    "--times", "0.5,2,10", "--dpi", "40"])
    assert done.exit_code == 0, done.output
    assert "note: --times 10 s beyond the horizon T = 4 s" in done.stderr
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == ["snapshots.png"]


# ----------------------------------------------------------------------------- progress
def test_progress_reaches_a_callback_chunk_by_chunk():
    result = er.solve(_minimal())
    seen = []
    er.validate(result, paths=4500, workers=1, progress=lambda done, total: seen.append((done, total)))
    assert seen == [(2000, 4500), (4000, 4500), (4500, 4500)]  # chunks of 2000, in order


def test_progress_without_a_terminal_prints_tqdm_style_lines(capsys):
    from erosion_cli.pipeline.progress import reporter, text_line

    assert text_line("simulating paths", 12000, 30000, 5.0) == \
        "simulating paths:  40%|████      | 12000/30000 [00:05<00:08, 2.4e+03 paths/s]"
    with reporter(4500, True) as advance:  # pytest's stderr is not a terminal
        for n in (2000, 2000, 500):
            advance(n)
    lines = capsys.readouterr().err.splitlines()
    assert [line.split("|")[0] for line in lines] == ["simulating paths:  44%", "simulating paths:  89%",
                                                      "simulating paths: 100%"]
    assert "|██████████| 4500/4500 [" in lines[-1] and lines[-1].endswith(" paths/s]")


# --------------------------------------------------------------------------- warm start
def test_a_warm_start_of_another_horizon_is_stretched_in_time(validated):
    """A 4 s plan starts a 5 s solve: node k at t_k 5/4, the stored path unchanged, and the solve uses it first."""
    from erosion_cli.pipeline.solving import warm_start_guess

    longer = er.with_overrides(er.load_scenario(_minimal()), horizon={"T": 5.0})
    guess = warm_start_guess(longer, validated)
    plan = validated.plan
    np.testing.assert_array_equal(guess.x, plan.x)
    np.testing.assert_array_equal(guess.u, plan.u)
    np.testing.assert_array_equal(guess.x_ref, plan.x_ref)
    assert "its horizon 4 s stretched to 5 s" in guess.label
    finer = warm_start_guess(er.with_overrides(longer, horizon={"intervals": 80}), validated)
    np.testing.assert_allclose(finer.x[::2], plan.x, rtol=0, atol=1e-12)  # every second node is a stored one
    result = er.solve(longer, warm_start=validated)
    assert result.status == "solved" and result.report.attempts[0].startswith(guess.label)
    other = er.load_scenario(SCENARIOS / "unicycle.yaml")
    with pytest.raises(er.InputError, match=r"warm start: its states") as caught:
        warm_start_guess(other, validated)
    assert "--warm-start" not in str(caught.value)
