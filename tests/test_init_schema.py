"""`erosion init` writes commented scenarios that check and solve; `erosion schema` describes every scenario file."""

from __future__ import annotations

import json

import jsonschema
import pytest
import yaml
from typer.testing import CliRunner

from erosion_cli import api
from erosion_cli.cli.check import run_check
from erosion_cli.cli.app import app
from erosion_cli.errors import InputError
from erosion_cli.scenario.schema import SCHEMA_DIALECT, Scenario, json_schema, load_scenario, parse_scenario
from erosion_cli.scenario.templates import MODELS

from .conftest import ROOT

runner = CliRunner()
DATA = ROOT / "tests" / "data"
GOOD = sorted([*(ROOT / "scenarios").glob("*.yaml"), *(DATA / "feasible").glob("*.yaml"),
               *(p for p in (DATA / "infeasible").glob("*.yaml") if p.name != "cases.yaml")])
#: Bad files whose problem is one of structure (keys, types, choices, ranges): the schema sees it.
STRUCTURAL = ["delta_out_of_range", "delta_zero", "epsilon_out_of_range", "horizon_negative", "intervals_zero",
              "missing_key", "misspelt_feedback_type", "misspelt_model_type", "misspelt_obstacle_shape",
              "misspelt_rate_method", "several_errors", "unknown_key", "unknown_model_type", "unknown_nested_key",
              "wrong_type", "list", "scalar", "empty"]


@pytest.fixture(scope="module")
def validator():
    schema = json.loads(runner.invoke(app, ["schema"]).stdout)
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


@pytest.mark.parametrize("model", MODELS)
def test_init_writes_a_commented_scenario_that_passes_check(tmp_path, model):
    out = tmp_path / f"{model}.yaml"
    result = runner.invoke(app, ["init", "--model", model, "-o", str(out)])
    assert result.exit_code == 0, result.output
    text = out.read_text()
    assert text.splitlines()[0] == "# yaml-language-server: $schema=./erosion.schema.json"
    commented = [line for line in text.splitlines() if "#" in line and not line.lstrip().startswith("#")]
    assert len(commented) >= 10  # fields explained where they stand
    report = run_check(load_scenario(out))
    assert report.blocked == [] and report.notes == []
    s = load_scenario(out)
    assert s.horizon.intervals <= 60  # small: it solves in seconds


@pytest.mark.parametrize("model", ["double_integrator", "linear"])
def test_linear_templates_solve_with_a_certified_guarantee(tmp_path, model):
    out = tmp_path / f"{model}.yaml"
    assert runner.invoke(app, ["init", "--model", model, "-o", str(out)]).exit_code == 0
    result = api.solve(load_scenario(out))
    assert result.status == "solved" and result.contraction.certified
    assert result.dense.min_clearance >= 0.0


def test_template_gains_follow_the_sign_convention(tmp_path):
    out = tmp_path / "di.yaml"
    runner.invoke(app, ["init", "-o", str(out)])
    text = out.read_text()
    assert "STABILISING GAINS ARE NEGATIVE" in text
    s = load_scenario(out)
    assert s.feedback.kp < 0 and s.feedback.kd < 0


def test_init_refuses_to_overwrite(tmp_path):
    out = tmp_path / "s.yaml"
    out.write_text("mine\n")
    result = runner.invoke(app, ["init", "-o", str(out)])
    assert result.exit_code == 2 and "--overwrite" in result.stderr and out.read_text() == "mine\n"
    assert runner.invoke(app, ["init", "-o", str(out), "--overwrite", "--model", "unicycle"]).exit_code == 0
    assert load_scenario(out).model.type == "unicycle"
    assert runner.invoke(app, ["init", "-o", str(tmp_path)]).exit_code == 2  # a folder


def test_schema_has_title_dialect_and_every_section():
    schema = json_schema()
    assert schema["$schema"] == SCHEMA_DIALECT and schema["title"] == "erosion scenario" and schema["description"]
    assert set(schema["properties"]) == set(Scenario.model_fields)
    assert set(schema["required"]) == {k for k, f in Scenario.model_fields.items() if f.is_required()}
    assert schema["additionalProperties"] is False


def test_schema_to_a_file(tmp_path):
    out = tmp_path / "erosion.schema.json"
    assert runner.invoke(app, ["schema", "-o", str(out)]).exit_code == 0
    assert json.loads(out.read_text()) == json_schema()
    again = runner.invoke(app, ["schema", "-o", str(out)])
    assert again.exit_code == 2 and "--overwrite" in again.stderr


@pytest.mark.parametrize("path", GOOD, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_every_scenario_validates_against_the_schema(validator, path):
    errors = list(validator.iter_errors(yaml.safe_load(path.read_text())))
    assert errors == [], [e.message for e in errors]


@pytest.mark.parametrize("model", MODELS)
def test_templates_validate_against_the_schema(validator, model):
    from erosion_cli.scenario.templates import template_text

    assert list(validator.iter_errors(yaml.safe_load(template_text(model)))) == []


@pytest.mark.parametrize("name", STRUCTURAL)
def test_structural_errors_are_seen_by_the_schema(validator, name):
    data = yaml.safe_load((DATA / "bad" / f"{name}.yaml").read_text())
    assert not validator.is_valid(data)


@pytest.mark.parametrize("path", sorted((DATA / "bad").glob("*.yaml")), ids=lambda p: p.name)
def test_the_schema_rejects_nothing_the_loader_accepts(validator, path):
    # The schema is never stricter than erosion: a file it rejects is one erosion refuses too.
    try:
        data = yaml.safe_load(path.read_text())
    except (UnicodeDecodeError, yaml.YAMLError):
        pytest.skip("not YAML text")
    if isinstance(data, dict) and "cases" in data:
        pytest.skip("an index of cases, not a scenario")
    if not validator.is_valid(data):
        with pytest.raises(InputError):
            parse_scenario(path.read_text(), str(path))
