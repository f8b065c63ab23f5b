"""`erosion tube` and `erosion compare` through the CLI."""

import json

import matplotlib.image as mpimg
import numpy as np
import pytest
from typer.testing import CliRunner

from erosion_cli.cli.app import app
from erosion_cli.scenario.schema import load_scenario
from erosion_cli.pipeline.solving import set_up
from erosion_cli.pipeline.tightening import euclidean_shortcut
from erosion_cli.report.wording import guarantee_words

from .conftest import SCENARIOS, scenario_dict, write_scenario

runner = CliRunner()


def test_tube_json_has_the_documented_keys():
    result = runner.invoke(app, ["tube", str(SCENARIOS / "double_integrator_3d.yaml"), "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    for key in ("rate", "method", "sigma", "n", "window", "erosion_max", "erosion_final"):
        assert key in data
    assert data["method"] == "lmi" and data["n"] == 6
    # auto: the Gaussian tube in its metric (docs/theory.md §13.4), Theorem 1's erosion in the same metric alongside
    assert data["bound"] == "gaussian"
    assert data["erosion_max"] == pytest.approx(0.3489, abs=1e-4)
    assert data["bound_erosions"]["gaussian"] == pytest.approx(0.3489, abs=1e-4)
    assert data["bound_erosions"]["theorem1"] == pytest.approx(0.4789, abs=1e-4)
    assert "tightness" not in data


def test_tube_paths_and_plot(tmp_path):
    figure = tmp_path / "fig1.png"
    args = ["tube", str(SCENARIOS / "paper_fig1_stable.yaml"), "--paths", "2000", "--plot", str(figure), "--json"]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["tightness"]["statistic_kind"] == "maximum" and data["tightness"]["paths"] == 2000
    assert data["rate"] == pytest.approx(-0.5)
    assert mpimg.imread(figure).ndim == 3
    again = runner.invoke(app, args)
    assert again.exit_code == 2 and "--overwrite" in again.stderr


def test_tube_refusals(tmp_path):
    result = runner.invoke(app, ["tube", str(SCENARIOS / "unicycle.yaml"), "--paths", "10"])
    assert result.exit_code == 2 and "linear closed loop" in result.stderr
    result = runner.invoke(app, ["tube", str(SCENARIOS / "unicycle.yaml"), "--plot", str(tmp_path / "x.png")])
    assert result.exit_code == 2 and "--plot needs --paths" in result.stderr
    assert not (tmp_path / "x.png").exists()


def test_compare_table(tmp_path):
    data = scenario_dict("double_integrator_3d.yaml")
    data["horizon"]["intervals"] = 100
    path = write_scenario(tmp_path / "di.yaml", data)
    result = runner.invoke(app, ["compare", str(path), "-n", "4000", "--workers", "1"])
    assert result.exit_code == 0, result.output
    rows = {line.split("|")[1].strip(): line for line in result.stdout.splitlines()
            if line.startswith("| ") and not line.startswith("| rule")}
    assert set(rows) == {"none", "erosion", "gaussian", "gaussian-pointwise", "euclidean-shortcut", "synthesized",
                         "compare-with"}
    # Without inputs.applied there is no input share to synthesize at, and no compare_with gain.
    assert "not applicable: needs finite inputs.applied" in rows["synthesized"]
    assert "not applicable: compare-with needs feedback: synthesize" in rows["compare-with"]
    collisions = {rule: int(line.split("|")[5].split("/")[0]) for rule, line in rows.items()
                  if rule not in ("synthesized", "compare-with")}
    # The nominal plan grazes the obstacles: about half of the paths collide. The sound tube: none.
    assert collisions["none"] > 1000
    assert collisions["erosion"] == 0
    assert collisions["gaussian"] == 0
    assert float(rows["gaussian"].split("|")[2]) < float(rows["erosion"].split("|")[2])  # a thinner tube
    assert "nothing between nodes" in rows["gaussian-pointwise"]
    assert "not sound" in rows["euclidean-shortcut"] or "does not hold" in rows["euclidean-shortcut"]


def _rows(stdout: str) -> dict[str, list[str]]:
    return {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[1:-1]] for line in stdout.splitlines()
            if line.startswith("| ") and not line.startswith("| rule")}


def test_compare_sets_the_synthesized_gain_next_to_the_given_one(tmp_path):
    # The paper's gain with applied limits +-10: the synthesized row uses the same input share (63 %).
    data = scenario_dict("double_integrator_3d.yaml")
    data["horizon"]["intervals"] = 100
    data["inputs"]["applied"] = {"lower": [-10.0] * 3, "upper": [10.0] * 3}
    path = write_scenario(tmp_path / "di.yaml", data)
    result = runner.invoke(app, ["compare", str(path), "-n", "2000", "--workers", "1", "--rules", "erosion,synthesized"])
    assert result.exit_code == 0, result.output
    rows = _rows(result.stdout)
    assert float(rows["erosion"][1]) == pytest.approx(0.4647, abs=1e-3)
    assert float(rows["synthesized"][1]) < float(rows["erosion"][1])
    assert "input share 0.629" in rows["synthesized"][-1]
    assert rows["synthesized"][4].startswith("0 /")
    # The synthesize scenario: its compare_with row is the paper's gain with its own metric.
    data = scenario_dict("double_integrator_3d_synth.yaml")
    data["horizon"]["intervals"] = 100
    path = write_scenario(tmp_path / "synth.yaml", data)
    result = runner.invoke(app, ["compare", str(path), "-n", "2000", "--workers", "1",
                                 "--rules", "erosion,synthesized,compare-with"])
    assert result.exit_code == 0, result.output
    rows = _rows(result.stdout)
    assert float(rows["erosion"][1]) == pytest.approx(0.4023, abs=1e-3)
    # The rows that change the gain take the scenario's tube.bound (auto): the paper's gain gets the Gaussian tube
    assert float(rows["compare-with"][1]) == pytest.approx(0.3489, abs=1e-3)
    assert "gaussian bound" in rows["compare-with"][-1]
    assert "the scenario's own gain is the synthesized one" in rows["synthesized"][-1]


def test_compare_rejects_unknown_rules():
    result = runner.invoke(app, ["compare", str(SCENARIOS / "double_integrator_3d.yaml"), "--rules", "none,magic"])
    assert result.exit_code == 2 and "magic" in result.stderr


def test_tube_paths_report_says_the_grid_is_checked_only():
    result = runner.invoke(app, ["tube", str(SCENARIOS / "paper_fig1_unstable.yaml"), "--paths", "200"])
    assert result.exit_code == 0, result.output
    assert "exact OU, 2 steps per interval" in result.stdout
    assert "taken at these 401 grid times only" in result.stdout and "validate uses 10 substeps" in result.stdout


def test_the_shortcut_is_the_sound_tube_when_the_metric_is_the_identity():
    """With P = I (the unicycle's certified rate) the Euclidean formula is the erosion itself: same radius, and the
    guarantee column says so instead of "none"."""
    setup = set_up(load_scenario(SCENARIOS / "unicycle.yaml"))
    rule = euclidean_shortcut(setup.loop, setup.tube)
    t = np.linspace(0.0, 3.0, 31)
    np.testing.assert_allclose(rule.radius(t), setup.tube.radius(t), rtol=1e-12)
    assert rule.guarantee.kind == "as erosion" and guarantee_words(rule.guarantee).startswith("as erosion's")
    paper = set_up(load_scenario(SCENARIOS / "double_integrator_3d.yaml"))
    shortcut = euclidean_shortcut(paper.loop, paper.tube).guarantee
    assert shortcut.kind == "unsound" and guarantee_words(shortcut).startswith("none")
