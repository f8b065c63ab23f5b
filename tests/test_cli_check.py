"""`erosion check`: the pre-flight report without optimisation."""

import re

import pytest
from typer.testing import CliRunner

from erosion_cli.cli.app import app

from .conftest import SCENARIOS, scenario_dict, with_paper_box, write_scenario

runner = CliRunner()


def test_check_reports_rate_tube_and_gaps():
    result = runner.invoke(app, ["check", str(SCENARIOS / "double_integrator_3d.yaml")])
    assert result.exit_code == 0, result.output
    out = result.stdout
    assert "certified by LMI" in out
    # tube.bound: auto takes the exact Gaussian tube in the metric it scores best (docs/theory.md §13.4), and
    # both bounds are printed in that metric
    assert "max 0.3489" in out and "gaussian in use" in out
    assert "r_P(T) = 0.3147, erosion 0.3489" in out
    assert "r_P(T) = 0.4318, erosion 0.4789" in out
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


def test_a_failed_solve_names_the_region_when_a_wider_one_gives_a_plan():
    """relaxed_causes: when only the widened region lets the obstacle-free, unbounded problem converge,
    the region is the one cause named (no advice about the terminal equality)."""
    from dataclasses import replace

    import numpy as np

    from erosion_cli.ocp.diagnose import REGION_CAUSE, relaxed_causes, widened_region
    from erosion_cli.pipeline.solving import set_up
    from erosion_cli.scenario.schema import load_scenario

    problem = set_up(load_scenario(SCENARIOS / "unicycle.yaml")).problem
    declared = problem.region
    wide = widened_region(declared)
    np.testing.assert_allclose(wide.upper - wide.lower, 10 * (declared.upper - declared.lower))
    np.testing.assert_allclose(wide.upper + wide.lower, declared.upper + declared.lower)
    np.testing.assert_array_equal(wide.speed, declared.speed)

    def only_wide(relaxed):  # a stand-in solver: a plan exists only in the widened region
        return relaxed.region is not None and np.all(relaxed.region.upper > declared.upper)

    [cause] = relaxed_causes(problem, only_wide)
    assert cause.startswith(REGION_CAUSE) and "widen tube.rate.region" in cause and "terminal" not in cause
    [cause] = relaxed_causes(problem, lambda relaxed: False)
    assert cause.startswith("the terminal equality cannot be met")
    assert relaxed_causes(replace(problem, region=None), lambda relaxed: False)[0].startswith("the terminal")


BAD = SCENARIOS.parent / "tests" / "data" / "bad"
#: The mistakes of issue 25 that solve used to meet after minutes of optimisation, with the wrong advice.
MISTAKES = ("angle_in_degrees.yaml", "goal_outside_region.yaml", "goal_near_region_face.yaml",
            "reference_error_too_small.yaml", "mis_signed_feedback.yaml", "three_mistakes.yaml")


@pytest.mark.parametrize("name", MISTAKES)
def test_check_reports_the_real_cause_in_one_run(name):
    import yaml

    expected = yaml.safe_load((BAD / "cases.yaml").read_text())[name]
    result = runner.invoke(app, ["check", str(BAD / name)])
    assert result.exit_code == 2, result.output
    fragments = expected["fragment"] if isinstance(expected["fragment"], list) else [expected["fragment"]]
    assert all(f in result.stderr for f in fragments), result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == expected["lines"] and all(line.startswith("error: ") for line in lines)
    assert "terminal equality" not in result.stderr and "inflated obstacle" not in result.stderr


def test_an_expression_models_angle_is_the_state_it_reads_through_sin_and_cos(tmp_path):
    data = scenario_dict("unicycle_expr.yaml")
    data["goal"]["state"][2] = -135.0
    result = runner.invoke(app, ["check", str(write_scenario(tmp_path / "deg.yaml", data))])
    assert result.exit_code == 2
    assert "goal.state[2]: theta = -135 is beyond ±2π = ±6.283: angles are in radians (degrees? -135° is -2.35619 rad)" \
        in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1  # px and py, read only as factors, are not angles
