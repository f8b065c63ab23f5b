"""`erosion check`: the pre-flight report without optimisation."""

import re

import pytest
from typer.testing import CliRunner

from erosion_cli.cli import app

from .conftest import SCENARIOS, scenario_dict, with_paper_box, write_scenario

runner = CliRunner()


def test_check_reports_rate_tube_and_gaps():
    result = runner.invoke(app, ["check", str(SCENARIOS / "double_integrator_3d.yaml")])
    assert result.exit_code == 0, result.output
    out = result.stdout
    assert "certified by LMI" in out
    assert "max 0.4647" in out  # docs/theory.md §3.6's erosion-optimal depth
    # The narrowest gap, between the sphere 'centre' and the box 'slab', is 0.3 by construction.
    assert "gap             0.3 between 'centre' and 'slab'" in out
    assert "blocked" in out


def test_check_labels_the_unicycle_rate_certified_over_the_region(tmp_path):
    # The paper's hand-set box, which the figures of issue 10 refer to (the file sizes its box with auto).
    path = write_scenario(tmp_path / "u.yaml", with_paper_box(scenario_dict("unicycle.yaml")))
    result = runner.invoke(app, ["check", str(path)])
    assert result.exit_code == 0, result.output
    assert "certified over the region" in result.stdout and "c>=0 branch" in result.stdout
    assert "ESTIMATE" not in result.stdout
    # The figures in their order: sampled <= refined (a local ascent from the best sample) <= certified.
    found = re.search(r"sampled ([+-][\d.]+), refined ([+-][\d.]+), best point ([+-][\d.]+); "
                      r"certified ([+-][\d.]+)", result.stdout)
    sampled, refined, best, certified = map(float, found.groups())
    assert sampled <= refined <= best <= certified
    assert refined == pytest.approx(0.32693, abs=2e-5) and certified == pytest.approx(0.33094, abs=2e-5)


def test_check_labels_a_sampled_rate(tmp_path):
    data = scenario_dict("unicycle.yaml")
    data["tube"]["rate"].update(method="sampled", samples=2000)
    result = runner.invoke(app, ["check", str(write_scenario(tmp_path / "u.yaml", data))])
    assert result.exit_code == 0, result.output
    assert "ESTIMATE" in result.stdout and "c>=0 branch" in result.stdout


def test_check_refuses_a_start_inside_an_inflated_obstacle():
    bad = SCENARIOS.parent / "tests" / "data" / "bad" / "start_in_inflated_obstacle.yaml"
    result = runner.invoke(app, ["check", str(bad)])
    assert result.exit_code == 2
    assert "inflated obstacle 'low'" in result.stderr and "by 0.02035" in result.stderr
