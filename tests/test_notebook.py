"""Habits from python-control, CVXPY and notebooks (issue 25 item 3): arrays, overrides by name, messages that
point at the override, short summaries, figures one at a time, progress, xarray."""

from __future__ import annotations

import re

import numpy as np
import pytest
import yaml

import erosion_cli as er

from .conftest import ROOT, SCENARIOS


def _minimal() -> dict:
    """The README's minimal scenario (a planar double integrator past a post), 40 intervals: solves in a second."""
    text = (ROOT / "README.md").read_text()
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
    assert K == -5.0  # kd of the README's scenario
    assert ds.sizes["path"] == validated.validation.sample_paths.shape[0]
    assert ds.attrs["validation_kind"] == "Monte-Carlo estimate" and ds.attrs["guarantee"] == "certified"
    ds.to_netcdf(tmp_path / "plan.nc", engine="scipy")
    with xr.open_dataset(tmp_path / "plan.nc", engine="scipy") as back:
        np.testing.assert_array_equal(back["x_ref"].values, plan.x_ref)
