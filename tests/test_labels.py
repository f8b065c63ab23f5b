"""A plan that is not clear between nodes is never certified: status, guarantee, validate and plot say so."""

from __future__ import annotations

from dataclasses import replace

import h5py
import numpy as np
from typer.testing import CliRunner

from erosion_cli.cli.app import app
from erosion_cli.ocp.solver import solve as ocp_solve
from erosion_cli.io.results import load_result
from erosion_cli.scenario.schema import parse_scenario
from erosion_cli.pipeline.solving import build_solver, initial_guesses, make_result, set_up

from .conftest import SCENARIOS

runner = CliRunner()


def test_a_plan_the_witness_rejects_is_unverified_and_carries_no_guarantee(tmp_path):
    text = (SCENARIOS / "double_integrator_3d.yaml").read_text().replace("intervals: 500", "intervals: 60")
    s = parse_scenario(text)
    setup = set_up(s)
    solver = build_solver(setup)
    guesses, _ = initial_guesses(setup)
    bounds = setup.bounds()
    # A witness that demands 5 cm more than the optimiser was given: the converged plan fails it.
    stricter = replace(bounds, depth=lambda name, t: bounds.depth(name, t) + 0.05)
    ocp = ocp_solve(solver, setup.erosion(), guesses, stricter)
    assert ocp.report.success and ocp.status == "unverified"
    assert ocp.dense.min_clearance < 0 and "enters the inflated set" in ocp.reason
    path = tmp_path / "unverified.h5"
    make_result(s, setup, ocp).save(path)
    stored = load_result(path)
    assert stored.status == "unverified" and "enters the inflated set" in stored.status_reason
    with h5py.File(path, "r") as f:
        assert f["tube"].attrs["guarantee"].startswith("none")
    before = path.read_bytes()
    refused = runner.invoke(app, ["validate", str(path), "-n", "100"])
    assert refused.exit_code == 2 and "'unverified'" in refused.stderr and "--force" in refused.stderr
    assert path.read_bytes() == before
    drawn = runner.invoke(app, ["plot", str(path), "-o", str(tmp_path / "fig")])
    assert drawn.exit_code == 0 and "carries no guarantee" in drawn.stderr


def test_the_coarse_grid_that_was_certified_inside_an_obstacle_is_now_clear_by_construction(tmp_path):
    # Before: intervals 40 without the margin loop gave status 'solved', guarantee 'certified' and a dense
    # replay 1.3 mm inside an inflated obstacle. Now the clearance between nodes is a constraint.
    text = (SCENARIOS / "double_integrator_3d.yaml").read_text().replace("intervals: 500", "intervals: 40")
    scenario = tmp_path / "coarse.yaml"
    scenario.write_text(text)
    out = tmp_path / "coarse.h5"
    result = runner.invoke(app, ["solve", str(scenario), "-o", str(out)])
    assert result.exit_code == 0, result.output
    stored = load_result(out)
    assert stored.status == "solved" and stored.dense.min_clearance >= 0
    # An independent replay 200 times finer than the nodes agrees.
    from erosion_cli.model.integrate import replay

    plan = stored.plan
    x = replay(stored.loop.f_numpy, plan.x[0], plan.u, plan.x_ref, float(plan.t[1] - plan.t[0]), 200)
    t = np.linspace(0.0, plan.t[-1], x.shape[0])
    for o in stored.obstacles:
        assert np.all(o.distance(x[:, list(o.axes)].T) - stored.scales[o.name] * stored.tube(t) >= -1e-9)
