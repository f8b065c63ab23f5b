"""`erosion solve` through the CLI: success, refusals, clear errors and exit codes."""

import h5py
import pytest
from typer.testing import CliRunner

from erosion_cli.cli.app import app

from .conftest import scenario_dict, with_paper_box, write_scenario

runner = CliRunner()


@pytest.fixture
def small_di(tmp_path):
    data = scenario_dict("double_integrator_3d.yaml")
    data["horizon"]["intervals"] = 100
    return write_scenario(tmp_path / "di.yaml", data)


def test_solve_writes_a_result_and_a_summary(small_di, tmp_path):
    out = tmp_path / "r.h5"
    result = runner.invoke(app, ["solve", str(small_di), "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert "certified by LMI" in result.stdout and "Solve_Succeeded" in result.stdout
    assert "min clearance" in result.stdout
    with h5py.File(out, "r") as f:
        assert f.attrs["status"] == "solved"
    again = runner.invoke(app, ["solve", str(small_di), "-o", str(out)])
    assert again.exit_code == 2 and "--overwrite" in again.stderr
    assert runner.invoke(app, ["solve", str(small_di), "-o", str(out), "--overwrite"]).exit_code == 0


def test_sampled_rate_is_labelled_as_an_estimate(tmp_path):
    data = with_paper_box(scenario_dict("unicycle.yaml"))
    data["horizon"]["intervals"] = 150  # coarser grids leave no room in the region for the motion between nodes
    data["tube"]["rate"].update(method="sampled", samples=2000)
    path = write_scenario(tmp_path / "u.yaml", data)
    result = runner.invoke(app, ["solve", str(path), "-o", str(tmp_path / "u.h5")])
    assert result.exit_code == 0, result.output
    assert "ESTIMATE" in result.stdout and "not a certificate" in result.stdout
    assert "refined" in result.stdout and "(both ESTIMATES)" in result.stdout
    with h5py.File(tmp_path / "u.h5", "r") as f:
        a = f["contraction"].attrs
        assert a["method"] == "sampled" and not a["certified"] and "estimate" in a["kind"]
        assert a["sampled_raw"] <= a["sampled_refined"] == a["rate"]


def test_failed_solve_exits_3_and_writes_a_failed_file(tmp_path):
    data = scenario_dict("double_integrator_3d.yaml")
    data["horizon"]["intervals"] = 50
    data["obstacles"] = [{"name": "wall", "shape": "box", "axes": ["px", "py", "pz"],
                          "lower": [-2.0, -2.0, 0.9], "upper": [4.0, 4.0, 1.1]}]
    data["solver"] = {"max_iter": 100}
    path = write_scenario(tmp_path / "wall.yaml", data)
    out = tmp_path / "wall.h5"
    result = runner.invoke(app, ["solve", str(path), "-o", str(out)])
    assert result.exit_code == 3
    assert "no verified plan" in result.stderr and "status = 'failed'" in result.stderr
    assert "by construction" not in result.stdout and "the plan is not verified (status failed)" in result.stdout
    with h5py.File(out, "r") as f:
        assert f.attrs["status"] == "failed"
        assert not f["solver"].attrs["success"]


@pytest.mark.parametrize("edit,fragment", [
    (lambda d: d["tube"].__setitem__("delta", 1.5), "tube.delta"),
    (lambda d: d["tube"].__setitem__("epsilon", 0.0), "tube.epsilon"),
    (lambda d: d["feedback"].__setitem__("K", [[1.0, 2.0]]), "feedback.K"),
    (lambda d: d.__setitem__("horizn", d["horizon"]), "horizn"),
    (lambda d: d.pop("start"), "start"),
    (lambda d: d["obstacles"][1].__setitem__("radius", -1.0), "obstacles[1].radius"),
    (lambda d: d["obstacles"][0].__setitem__("axes", ["px", "qq", "pz"]), "obstacles[0].axes"),
    (lambda d: d["noise"].__setitem__("g", [[0.1, 0.0]]), "noise.g"),
    (lambda d: d.__setitem__("start", [1.0, 1.05, 0.95, 0, 0, 0]), "inside obstacle 'centre'"),
])
def test_bad_scenarios_give_one_line_and_exit_2(tmp_path, edit, fragment):
    data = scenario_dict("double_integrator_3d.yaml")
    edit(data)
    path = write_scenario(tmp_path / "bad.yaml", data)
    out = tmp_path / "never.h5"
    result = runner.invoke(app, ["solve", str(path), "-o", str(out)])
    assert result.exit_code == 2, result.output
    assert fragment in result.stderr
    assert str(path) in result.stderr
    assert "Traceback" not in result.output
    assert len([line for line in result.stderr.strip().splitlines() if not line.endswith(" ...")]) == 1
    assert not out.exists()


def test_missing_file_and_invalid_yaml(tmp_path):
    result = runner.invoke(app, ["solve", str(tmp_path / "nope.yaml"), "-o", str(tmp_path / "o.h5")])
    assert result.exit_code == 2 and "no such file" in result.stderr
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nmodel: [unclosed\n")
    result = runner.invoke(app, ["solve", str(bad), "-o", str(tmp_path / "o.h5")])
    assert result.exit_code == 2 and "invalid YAML" in result.stderr and f"{bad}:" in result.stderr
    assert not (tmp_path / "o.h5").exists()
