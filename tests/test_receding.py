"""Receding-horizon replanning (``erosion mpc``, docs/theory.md §15), on a small moving scene.

* every accepted plan of every run is clear of its own inflated sets (its own tube: level δ/J,
  horizon T − t_j, radius 0 at its start) on a grid 100 times finer, computed here;
* each plan starts at the executed state of its node, the executed path at the start;
* a re-solve of the built NLP from another start equals a solver built for that start;
* the tail of a solution, with the multipliers ``Nlp.tail`` gives it, is stationary for the
  problem over the remaining horizon (the costate carries over to the fixed first node);
* a window's warm re-solve equals a cold solve of a solver built for that window (its start and
  end state in the problem itself), and the joined plan keeps the replaced plan's tail;
* a joined plan that fails its check (its tail leaves the workspace) is not accepted, though
  its window converged;
* the file holds the runs; bad input is refused with a message.
"""

from __future__ import annotations

import dataclasses

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from erosion_cli.cli.app import app
from erosion_cli.ocp.initial_guess import straight
from erosion_cli.ocp.node_bounds import motion_groups
from erosion_cli.ocp.solver import OcpSolver, Plan
from erosion_cli.ocp.problem import Erosion
from erosion_cli.ocp.transcription import parameter_vector
from erosion_cli.pipeline.receding import _horizon, _Point, _replan, _Sampler, run_mpc
from erosion_cli.simulate.receding_data import RECEDING_GUARANTEE
from erosion_cli.io.hdf5_write import save_receding
from erosion_cli.pipeline.solving import length_scale, set_up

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
    # window K: plan 1 re-solves nodes K … 2K and keeps plan 0 after them, plan 2 runs to T
    return run_mpc(scenario_of(scene), EVERY, runs=3, seed=4, cold_runs=1, window=EVERY)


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
    assert np.all(np.isfinite(data.solve_cpu_s[:, 1:])) and np.all(data.solve_cpu_s[:, 1:] > 0)
    assert data.cold_s.size == data.cold_cpu_s.size == data.plan_start.size - 1
    assert np.isfinite(data.warm_start_gain()) and np.isfinite(data.warm_start_gain(cpu=True))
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


def test_the_tail_of_a_solution_is_stationary_for_the_remaining_horizon(scene):
    """Stationarity of the Lagrangian involves a node only through the rows next to it; the tail's
    first rows take the multipliers of the gap rows they replace, so ∇f + J_gᵀ λ_g + λ_x vanishes at
    the tail as it did at the solution (the primal start and the erosion do not enter)."""
    s = scenario_of(scene)
    setup = set_up(s)
    hz0 = _horizon(setup, s, 0, 1e-4, cold=False)
    hz1 = _horizon(setup, s, EVERY, 1e-4, cold=False)
    line = straight(hz0.problem.t, setup.problem.start, hz0.problem.goal, setup.loop.p)
    solved = hz0.solver.run(hz0.erosion, hz0.solver.initial_vector(line), "cold")
    assert solved.success
    v, lam_x, lam_g = hz0.solver.nlp.tail(solved.v, solved.lam_x, solved.lam_g, EVERY)
    e = hz0.erosion
    tail_erosion = Erosion(e.sets[:, EVERY:], e.states[:, EVERY:], e.applied[:, EVERY:])
    nlp = hz1.solver.nlp
    p = parameter_vector(tail_erosion, hz1.solver.offsets)
    _, grad_f = nlp.nlp.grad_f(v, p)
    _, jac_g = nlp.nlp.jac_g(v, p)

    def residual(lam: np.ndarray) -> float:
        return float(np.abs(np.asarray(grad_f, float).ravel() + np.asarray(jac_g.T @ lam, float).ravel()
                            + lam_x).max())

    scale = max(1.0, np.abs(lam_g).max())
    assert residual(lam_g) <= 1e-6 * scale, residual(lam_g)
    costate = lam_g[nlp.start_rows]
    without = lam_g.copy()
    without[nlp.start_rows] = 0.0
    assert np.abs(costate).max() > 1e-3  # a real costate: zero first-row multipliers leave it as the residual
    assert residual(without) >= 0.5 * np.abs(costate).max()


def test_the_file_holds_the_runs(mpc, tmp_path):
    first, data = mpc
    path = tmp_path / "mpc.h5"
    save_receding(path, first, data)
    with h5py.File(path) as f:
        g = f["receding"]
        assert g["executed_x"].shape == data.executed_x.shape
        assert g["plan_x"].shape == data.plan_x.shape
        np.testing.assert_array_equal(g["solve_cpu_time_s"][()], data.solve_cpu_s)
        assert g.attrs["warm_solve_cpu_median_s"] == pytest.approx(np.median(data.warm_cpu_s))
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


def test_mpc_reports_and_writes(scene, tmp_path):
    import yaml

    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(scene, sort_keys=False))
    out = tmp_path / "mpc.h5"
    result = runner.invoke(app, ["mpc", str(path), "--replan-every", str(EVERY), "--runs", "2", "-o", str(out)])
    assert result.exit_code == 0, result.stderr
    for key in ("warm re-solve", "CPU", "warm-start gain", "Clopper-Pearson", "guarantee"):
        assert key in result.stdout + result.stderr, key
    with h5py.File(out) as f:
        assert f["receding"].attrs["runs"] == 2


@pytest.fixture(scope="module")
def window_case(scene):
    """Plan 0 solved over the whole horizon, and the window of plan 1 (nodes K … 2K) with its sampler."""
    s = scenario_of(scene)
    setup = set_up(s)
    delta_plan = scene["tube"]["delta"] / 3
    hz0 = _horizon(setup, s, 0, delta_plan, cold=False)
    hz1 = _horizon(setup, s, EVERY, delta_plan, cold=False, end=2 * EVERY)
    line = straight(hz0.problem.t, setup.problem.start, hz0.problem.goal, setup.loop.p)
    solved = hz0.solver.run(hz0.erosion, hz0.solver.initial_vector(line), "cold")
    assert solved.success
    x_now = hz0.solver.plan(solved.v).x[EVERY] + np.random.default_rng(7).normal(0.0, 0.02, setup.loop.n)
    return setup, hz0, hz1, solved, x_now, _Sampler(setup, 10)


def test_a_window_re_solve_equals_a_cold_solve_of_the_same_window(window_case):
    setup, hz0, hz1, solved, x_now, sim = window_case
    plan0 = hz0.solver.plan(solved.v)
    point = _Point(hz0.solver.nlp, solved.v, solved.lam_x, solved.lam_g)
    _, warm = _replan(hz1, (plan0, hz0, point), x_now, setup, sim)
    end = plan0.x[2 * EVERY]
    assert warm.success and hz1.solver.settings.warm_start
    # independent: the window's problem with its start and end state in the problem, from the straight line
    problem = dataclasses.replace(hz1.window, start=x_now, goal=end)
    groups, applied = motion_groups(problem, setup.loop, None)
    fresh = OcpSolver(problem, setup.loop, groups, applied, setup.settings, length_scale(setup.problem),
                      screen=False)
    cold = fresh.run(hz1.erosion, fresh.initial_vector(straight(problem.t, x_now, end, setup.loop.p)), "cold")
    assert cold.success
    assert warm.objective == pytest.approx(cold.objective, rel=1e-6)
    window = hz1.solver.plan(warm.v)
    np.testing.assert_allclose(window.x, fresh.plan(cold.v).x, atol=1e-5)
    np.testing.assert_allclose(window.u, fresh.plan(cold.v).u, atol=1e-4)
    np.testing.assert_allclose(window.x[0], x_now, atol=1e-9)
    np.testing.assert_allclose(window.x[-1], end, atol=1e-9)


def test_a_joined_plan_is_checked_in_full_and_its_window_equals_the_replaced_tail(window_case):
    setup, hz0, hz1, solved, x_now, sim = window_case
    plan0 = hz0.solver.plan(solved.v)
    point = _Point(hz0.solver.nlp, solved.v, solved.lam_x, solved.lam_g)
    plan, attempt = _replan(hz1, (plan0, hz0, point), x_now, setup, sim)
    assert attempt.success and plan is not None
    W = 2 * EVERY - EVERY
    np.testing.assert_array_equal(plan.u[W:], plan0.u[2 * EVERY:])
    np.testing.assert_array_equal(plan.x[W + 1:], plan0.x[2 * EVERY + 1:])
    np.testing.assert_allclose(plan.t, setup.problem.t[EVERY:])
    # the replaced plan's tail pushed to the input bound: the window still converges (its end state is
    # unchanged) but the joined plan leaves the workspace after the window, so it is not accepted
    bad_u = plan0.u.copy()
    bad_u[2 * EVERY:] = setup.problem.input_upper
    bad = Plan(plan0.t, plan0.x, bad_u, plan0.x_ref)
    bad_point = _Point(hz0.solver.nlp, solved.v, solved.lam_x, solved.lam_g)  # the window reads only its own stages
    refused, attempt = _replan(hz1, (bad, hz0, bad_point), x_now, setup, sim)
    assert attempt.success and refused is None


def test_the_point_of_a_window_reads_back_what_an_accepted_window_wrote(window_case):
    """_Point keeps the active plan's point on the first plan's NLP: a window's stages written in read back
    unchanged, the stages after it are still the replaced plan's, and over the whole horizon it is Nlp.tail."""
    setup, hz0, hz1, solved, x_now, sim = window_case
    nlp0, nlp1 = hz0.solver.nlp, hz1.solver.nlp
    point = _Point(nlp0, solved.v, solved.lam_x, solved.lam_g)
    to_T = dataclasses.replace(nlp0, N=nlp0.N - EVERY)  # the shape of an NLP over nodes K … N
    for a, b in zip(point.window(to_T, EVERY), nlp0.tail(solved.v, solved.lam_x, solved.lam_g, EVERY)):
        np.testing.assert_array_equal(a, b)
    rng = np.random.default_rng(3)
    fake = dataclasses.replace(solved, v=rng.normal(size=nlp1.size), lam_x=rng.normal(size=nlp1.size),
                               lam_g=rng.normal(size=nlp1.lbg.size))
    point.update(fake, EVERY, nlp1.N)
    v, lam_x, lam_g = point.window(nlp1, EVERY)
    ns, m, mf = nlp1.layout.stage_size, nlp1.stage_rows, nlp1.first_rows
    W = nlp1.N
    np.testing.assert_array_equal(v[:W * ns], fake.v[:W * ns])
    np.testing.assert_array_equal(lam_x[:W * ns], fake.lam_x[:W * ns])
    np.testing.assert_array_equal(lam_g[:m], fake.lam_g[:m])
    np.testing.assert_array_equal(lam_g[m + mf:m + mf + (W - 1) * m], fake.lam_g[m + mf:m + mf + (W - 1) * m])
    assert v.size == nlp1.size and lam_g.size == nlp1.lbg.size and not lam_g[m * W + mf:].any()
    # after the window: the first plan's stages, untouched
    tail, lam_tail, _ = nlp0.tail(point.v, point.lam_x, point.lam_g, EVERY + W)
    ref, lam_ref, _ = nlp0.tail(solved.v, solved.lam_x, solved.lam_g, EVERY + W)
    np.testing.assert_array_equal(tail, ref)
    np.testing.assert_array_equal(lam_tail, lam_ref)
