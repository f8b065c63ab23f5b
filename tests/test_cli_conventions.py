"""The command line's conventions: --version, -h, python -m, completion, --debug anywhere, --json, --quiet."""

from __future__ import annotations

import importlib.metadata
import json
import subprocess
import sys
import tomllib

import h5py
import pytest
from typer.testing import CliRunner

import erosion_cli
from erosion_cli.cli.app import app
from erosion_cli.errors import InputError

from .conftest import ROOT, scenario_dict, write_scenario

runner = CliRunner()
BAD_START = ROOT / "tests" / "data" / "bad" / "start_in_obstacle.yaml"
COMMANDS = sorted(c.name or c.callback.__name__ for c in app.registered_commands)


def test_version_is_written_once_and_is_the_packages():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "version" not in project["project"] and "version" in project["project"]["dynamic"]
    assert project["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "erosion_cli.__version__"}
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0
    assert result.stdout == f"erosion {erosion_cli.__version__}\n"
    assert importlib.metadata.version("erosion-cli") == erosion_cli.__version__


def test_python_m_runs_the_same_cli():
    done = subprocess.run([sys.executable, "-m", "erosion_cli", "--version"], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0 and done.stdout == f"erosion {erosion_cli.__version__}\n"


@pytest.mark.parametrize("command", [None, *COMMANDS])
def test_h_is_help(command):
    args = [] if command is None else [command]
    short, long = runner.invoke(app, [*args, "-h"]), runner.invoke(app, [*args, "--help"])
    assert short.exit_code == long.exit_code == 0
    assert short.stdout == long.stdout and "Usage" in short.stdout


def test_commands_listed():
    assert set(COMMANDS) == {"check", "compare", "export", "init", "mpc", "plot", "schema", "solve", "tube", "validate"}


def test_shell_completion_is_on():
    result = runner.invoke(app, ["--show-completion", "bash"], prog_name="erosion")
    assert result.exit_code == 0 and "_EROSION_COMPLETE=complete_bash" in result.stdout


@pytest.mark.parametrize("args", [["--debug", "check", str(BAD_START)], ["check", str(BAD_START), "--debug"],
                                  ["check", "--debug", str(BAD_START)]])
def test_debug_before_or_after_the_command_shows_the_exception(args):
    result = runner.invoke(app, args)
    assert isinstance(result.exception, InputError) and "inside obstacle 'centre'" in str(result.exception)


def test_without_debug_one_line_and_exit_2():
    result = runner.invoke(app, ["check", str(BAD_START)])
    assert result.exit_code == 2 and not isinstance(result.exception, InputError)
    assert result.stderr.startswith("error: ") and "Traceback" not in result.stderr


# ------------------------------------------------------------------------- --json
@pytest.fixture(scope="module")
def solved_small(tmp_path_factory):
    """The paper's double integrator on 100 intervals, solved and validated through the CLI with --json."""
    folder = tmp_path_factory.mktemp("cli_json")
    data = scenario_dict("double_integrator_3d.yaml")
    data["horizon"]["intervals"] = 100
    scenario = write_scenario(folder / "di.yaml", data)
    out = folder / "di.h5"
    solve = runner.invoke(app, ["solve", str(scenario), "-o", str(out), "--json"])
    validate = runner.invoke(app, ["validate", str(out), "-n", "2000", "--workers", "1", "--json"])
    return scenario, out, solve, validate


def test_solve_json_is_one_object_matching_the_file(solved_small):
    scenario, out, solve, _ = solved_small
    assert solve.exit_code == 0, solve.output
    data = json.loads(solve.stdout)  # the whole of stdout is one JSON object
    assert "certified by LMI" in solve.stderr and "J_d" in solve.stderr  # the human report moved to stderr
    with h5py.File(out, "r") as f:
        assert data["status"] == f.attrs["status"] == "solved"
        assert data["output"] == str(out) and data["scenario"] == str(scenario)
        assert data["guarantee"] == f["tube"].attrs["guarantee"] == "certified"
        assert data["contraction"]["rate"] == f["contraction"].attrs["rate"]
        assert data["contraction"]["certified"] is True and data["contraction"]["kind"] == f["contraction"].attrs["kind"]
        assert data["objective"] == f["solver"].attrs["objective"]
        assert data["solver"]["iterations"] == f["solver"].attrs["iterations"]
        assert data["dense_check"]["min_clearance"] == f["solver"].attrs["dense_min_clearance"]
        assert data["erosion"]["max"] == pytest.approx(f["tube/erosion"][()].max(), rel=1e-12)
        radius = f["tube/radius"][()]
        for name, entry in data["erosion_per_set"].items():
            group = f["workspace"] if name == "workspace" else f["obstacles"][name]
            assert entry["scale"] == group.attrs["erosion_scale"]
            assert entry["max"] == pytest.approx(radius.max() * group.attrs["erosion_scale"], rel=1e-12)
        assert set(data["timings_s"]) == {k[5:] for k in f["solver"].attrs if k.startswith("time_")}
    assert data["exit_code"] == 0


def test_validate_json_matches_the_validation_group(solved_small):
    _, out, _, validate = solved_small
    assert validate.exit_code == 0, validate.output
    data = json.loads(validate.stdout)
    assert "Clopper-Pearson" in validate.stderr
    with h5py.File(out, "r") as f:
        a = f["validation"].attrs
        assert data["paths"] == a["paths"] == 2000 and data["results"] == str(out)
        assert data["collisions"]["count"] == a["collisions"]
        assert data["collisions"]["cp_upper"] == a["collision_cp_upper"]
        assert data["collisions"]["cp_low"] == a["collision_cp_low"]
        assert data["tube_exits"]["count"] == a["tube_exits"]
        assert data["verdict"] == a["verdict"]
        assert data["cost"]["mean"] == a["cost_mean"] and data["cost"]["deterministic"] == a["cost_deterministic"]
        assert data["between_grid_estimate"]["collisions"] == a["collision_bridge_estimate"]
    # 2000 paths cannot certify delta = 1e-4 even with no collision: the bound 1 - 0.05^(1/2000) is above it.
    assert data["collisions"]["cp_upper"] == pytest.approx(1 - 0.05 ** (1 / 2000), rel=1e-9)
    assert data["verdict"] == "inconclusive" and "estimate" in data["kind"].lower()
    assert data["applied_input_exits"] is None  # this scenario sets no applied-input limits


def test_errors_with_json_are_json_too(tmp_path):
    result = runner.invoke(app, ["solve", str(BAD_START), "-o", str(tmp_path / "x.h5"), "--json"])
    assert result.exit_code == 2
    data = json.loads(result.stdout)
    assert data["exit_code"] == 2 and "inside obstacle 'centre'" in data["error"]
    assert "inside obstacle 'centre'" in result.stderr
    missing = runner.invoke(app, ["validate", str(tmp_path / "none.h5"), "--json"])
    assert missing.exit_code == 2 and json.loads(missing.stdout) == {
        "error": f"{tmp_path / 'none.h5'}: no such file", "exit_code": 2}


def test_validate_exit_4_keeps_its_code_in_json(tmp_path):
    # The nominal plan without erosion: most paths collide and the verdict is VIOLATED (exit 4).
    data = scenario_dict("double_integrator_3d.yaml")
    data["horizon"]["intervals"] = 100
    data["tube"]["rate"] = {"method": "declared", "value": -50.0}  # a tiny (unchecked) tube: the plan grazes
    scenario = write_scenario(tmp_path / "graze.yaml", data)
    out = tmp_path / "graze.h5"
    assert runner.invoke(app, ["solve", str(scenario), "-o", str(out), "-q"]).exit_code == 0
    result = runner.invoke(app, ["validate", str(out), "-n", "2000", "--workers", "1", "--json", "-q"])
    assert result.exit_code == 4 and result.stderr == ""
    data = json.loads(result.stdout)
    assert data["exit_code"] == 4 and data["violated"] is True and data["verdict"] == "violated"
    assert data["collisions"]["cp_low"] > data["delta"]
    assert data["rate_certified"] is False and data["rate_method"] == "declared"


def test_check_json_has_the_figures_and_the_problems():
    path = ROOT / "tests" / "data" / "feasible" / "di2d_wall_one_passage.yaml"
    result = runner.invoke(app, ["check", str(path), "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    blocked = [line[16:] for line in result.stderr.splitlines() if line.startswith("blocked")]
    assert blocked and [p["message"] for p in data["problems"] if p["kind"] == "blocked gap"] == blocked
    assert data["gaps"] == sorted(data["gaps"], key=lambda g: g["width"])
    paper = runner.invoke(app, ["check", str(ROOT / "scenarios" / "double_integrator_3d.yaml"), "--json", "-q"])
    d = json.loads(paper.stdout)
    assert paper.stderr == ""
    # README's reference figures: under tube.bound auto the exact Gaussian tube, in the metric it scores best
    # (docs/theory.md §13.3-13.4); Theorem 1's own figures are 0.4647 at c = -1.5661 (tube.bound: theorem1).
    assert d["tube"]["bound"] == "gaussian" and d["tube"]["bound_requested"] == "auto"
    assert d["erosion"]["max"] == pytest.approx(0.3489, abs=1e-4)
    assert d["contraction"]["rate"] == pytest.approx(-1.1935, abs=1e-4) and d["contraction"]["certified"]
    plain = runner.invoke(app, ["check", str(ROOT / "scenarios" / "double_integrator_3d.yaml")])
    assert [p["message"] for p in d["problems"]] == [line[16:] for line in plain.stdout.splitlines()
                                                      if line.startswith(("blocked", "warning"))]


def test_tube_json_goes_with_its_report_on_stderr():
    result = runner.invoke(app, ["tube", str(ROOT / "scenarios" / "unicycle.yaml"), "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["command"] == "tube" and data["method"] == "interval" and data["certified"] is True
    assert "certified over the region" in result.stderr


def test_quiet_prints_nothing_but_errors(tmp_path, solved_small):
    scenario, _, _, _ = solved_small
    out = tmp_path / "q.h5"
    result = runner.invoke(app, ["solve", str(scenario), "-o", str(out), "-q"])
    assert result.exit_code == 0 and result.stdout == "" and result.stderr == ""
    result = runner.invoke(app, ["validate", str(out), "-n", "2000", "--workers", "1", "--quiet"])
    assert result.exit_code == 0 and result.stdout == "" and result.stderr == ""
    again = runner.invoke(app, ["validate", str(out), "-n", "2000", "--quiet"])
    assert again.exit_code == 2 and again.stdout == "" and "--overwrite" in again.stderr


def test_compare_json_has_one_entry_per_rule(tmp_path):
    data = scenario_dict("double_integrator_3d.yaml")
    data["horizon"]["intervals"] = 100
    scenario = write_scenario(tmp_path / "di.yaml", data)
    result = runner.invoke(app, ["compare", str(scenario), "-n", "1000", "--workers", "1", "--rules",
                                 "none,erosion,synthesized", "--json"])
    assert result.exit_code == 0, result.output
    rows = {r["rule"]: r for r in json.loads(result.stdout)["rules"]}
    assert list(rows) == ["none", "erosion", "synthesized"]
    table = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[1:-1]]
             for line in result.stderr.splitlines() if line.startswith("| ") and not line.startswith("| rule")}
    for rule in ("none", "erosion"):
        v = rows[rule]["validation"]
        assert table[rule][4] == f"{v['collisions']['count']} / {v['paths']}"
        assert table[rule][2] == f"{rows[rule]['objective']:.5g}"
    assert rows["erosion"]["validation"]["collisions"]["count"] == 0
    assert rows["none"]["validation"]["collisions"]["count"] > 100  # the nominal plan grazes the obstacles
    assert rows["synthesized"]["validation"] is None and rows["synthesized"]["guarantee"].startswith("not applicable")
    assert rows["synthesized"]["max_tightening"] is None  # NaN (not run) is written as null: strict JSON
