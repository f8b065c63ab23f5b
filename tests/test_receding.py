"""Receding-horizon replanning (``erosion mpc``, docs/theory.md §14), on a small moving scene.

* every accepted plan of every run is clear of its own inflated sets (its own tube: level δ/J,
  horizon T − t_j, radius 0 at its start) on a grid 100 times finer, computed here;
* each plan starts at the executed state of its node, the executed path at the start;
* a re-solve of the built NLP from another start equals a solver built for that start;
* the file holds the runs; bad input is refused with a message.
"""

from __future__ import annotations

import dataclasses

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from erosion_cli.cli import app
from erosion_cli.initial_guess import straight
from erosion_cli.ocp import OcpSolver, Plan, motion_groups
from erosion_cli.receding import _horizon, run_mpc
from erosion_cli.receding_data import RECEDING_GUARANTEE
from erosion_cli.results import save_receding
from erosion_cli.solving import length_scale, set_up

from .conftest import radius_by_hand
from .test_corpus import exact_distance, fine_path, translation
from .test_moving import random_scene, scenario_of

runner = CliRunner()
EVERY = 10


@pytest.fixture(scope="module")
def scene():
    data = random_scene(0)
    data["horizon"]["intervals"] = 30
    return data


@pytest.fixture(scope="module")
def mpc(scene):
    return run_mpc(scenario_of(scene), EVERY, runs=3, seed=4, cold_runs=1)


def test_every_plan_is_clear_of_its_own_inflated_sets(scene, mpc):
    first, data = mpc
    J = data.plan_start.size
    assert J == 3 and data.delta_plan * J == pytest.approx(scene["tube"]["delta"])
    r = first.tube
    motion = scene["obstacles"][0]["motion"]
    T = scene["horizon"]["T"]
    for run in range(data.runs):
        np.testing.assert_allclose(data.executed_x[run, 0], scene["start"], atol=1e-12)
        for j, s in enumerate(data.plan_start):
            if not data.accepted[run, j]:
                continue
            x_plan = data.plan_x[run, j, s:].astype(float)
            np.testing.assert_allclose(x_plan[0], data.executed_x[run, s], atol=1e-5)  # float32 storage
            plan = Plan(data.t[s:], x_plan, data.plan_u[run, j, s:].astype(float),
                        data.plan_x_ref[run, j, s:].astype(float))
            plan = dataclasses.replace(plan, x=np.vstack([data.executed_x[run, s][None], x_plan[1:]]))
            t, x = fine_path(first.loop, plan)
            t0 = data.t[s]
            radius = radius_by_hand(t - t0, r.c, r.sigma, r.n, T - t0, data.delta_plan, r.epsilon, r.window)
            for o in first.sets:
                z = x[:, list(o.axes)].T - (translation(motion, t, 2) if o.name == "mover" else 0.0)
                clearance = exact_distance(o, z) - first.scales[o.name] * radius
                # the plan's inputs are stored in float32: allow their rounding
                assert clearance.min() >= -1e-4, (run, j, o.name, float(clearance.min()))


def test_replans_are_accepted_and_timed(mpc):
    _, data = mpc
    assert data.accepted[:, 1:].mean() >= 0.5
    assert np.all(np.isfinite(data.solve_s[data.accepted]))
    assert data.cold_s.size == data.plan_start.size - 1
    assert not data.collided.any()


def test_a_re_solve_from_another_start_equals_a_solver_built_for_it(scene):
    s = scenario_of(scene)
    setup = set_up(s)
    hz = _horizon(setup, s, EVERY, 1e-4, cold=True)
    x0 = setup.problem.start + np.array([1.0, 0.05, 0.3, -0.1])
    line = straight(hz.problem.t, x0, hz.problem.goal, setup.loop.p)
    reused = hz.cold.run(hz.erosion, hz.cold.initial_vector(line), "re-solve", x0=x0)
    problem = dataclasses.replace(hz.problem, start=x0)
    groups, applied = motion_groups(problem, setup.loop, None)
    fresh = OcpSolver(problem, setup.loop, groups, applied, setup.settings, length_scale(hz.problem))
    built = fresh.run(hz.erosion, fresh.initial_vector(line), "fresh")
    assert reused.success and built.success
    assert reused.objective == pytest.approx(built.objective, rel=1e-7)
    np.testing.assert_allclose(hz.cold.plan(reused.v).x, fresh.plan(built.v).x, atol=1e-5)


def test_the_file_holds_the_runs(mpc, tmp_path):
    first, data = mpc
    path = tmp_path / "mpc.h5"
    save_receding(path, first, data)
    with h5py.File(path) as f:
        g = f["receding"]
        assert g["executed_x"].shape == data.executed_x.shape
        assert g["plan_x"].shape == data.plan_x.shape
        assert g.attrs["guarantee"] == RECEDING_GUARANTEE == data.guarantee  # an LMI rate: certified
        assert g.attrs["collisions"] == 0 and g.attrs["runs"] == data.runs
        assert "ESTIMATE" in g["collided"].attrs["description"]
        assert f["nominal/x"].shape[0] == data.t.size  # the first plan as a result
    with pytest.raises(Exception, match="exists"):
        save_receding(path, first, data)


def test_without_a_certified_rate_the_closed_loop_has_no_guarantee(scene):
    declared = dict(scene, tube={**scene["tube"], "rate": {"method": "declared", "value": -1.0}})
    _, data = run_mpc(scenario_of(declared), 15, runs=1, cold_runs=0)
    assert data.guarantee.startswith("none:")


def test_mpc_refuses_bad_input(scene, tmp_path):
    path = tmp_path / "s.yaml"
    import yaml

    path.write_text(yaml.safe_dump(scene, sort_keys=False))
    result = runner.invoke(app, ["mpc", str(path), "--replan-every", "0", "--runs", "1"])
    assert result.exit_code == 2 and "--replan-every 0" in result.stderr
    unicycle = tmp_path / "u.yaml"
    runner.invoke(app, ["init", "-o", str(unicycle), "--model", "unicycle"])
    result = runner.invoke(app, ["mpc", str(unicycle), "--replan-every", "5", "--runs", "1"])
    assert result.exit_code == 2 and "linear closed loops only" in result.stderr
    out = tmp_path / "exists.h5"
    out.write_text("x")
    result = runner.invoke(app, ["mpc", str(path), "--replan-every", "10", "--runs", "1", "-o", str(out)])
    assert result.exit_code != 0 and "exists" in result.stderr and out.read_text() == "x"
