"""Every premise of the guarantee is re-checked on the plan, independently of the solver's word (issue 23)."""

from __future__ import annotations

import copy
import json
import re
from dataclasses import replace

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from erosion_cli.ocp import solver as ocp
from erosion_cli.pipeline import solving
from erosion_cli.cli.app import app
from erosion_cli.ocp.clearance import witness_path
from erosion_cli.ocp.initial_guess import from_plan
from erosion_cli.model.integrate import replay
from erosion_cli.ocp.solver import solve as ocp_solve
from erosion_cli.ocp.solver_options import classify
from erosion_cli.ocp.premises import TERMINAL_TOLERANCE, check_premises, reference_path
from erosion_cli.io.hdf5_read import load_result
from erosion_cli.scenario.schema import parse_scenario
from erosion_cli.pipeline.solving import build_solver, initial_guesses, make_result, set_up

from .conftest import PAPER_ERROR_BOX, SCENARIOS

runner = CliRunner()


def coarse(name: str, intervals: int) -> str:
    """A scenario of scenarios/ on a coarser grid (a fast solve), with the paper's hand-set tracking-error box:
    on this grid ``auto`` finds no box (the motion between nodes is larger), and these tests are of premises."""
    text = re.sub(r"intervals: \d+", f"intervals: {intervals}", (SCENARIOS / name).read_text())
    return text.replace("reference_error: auto", f"reference_error: {json.dumps(PAPER_ERROR_BOX)}")


def solved(text: str):
    """``(scenario, setup, solver, solution)`` of a scenario text."""
    s = parse_scenario(text)
    setup = set_up(s)
    solver = build_solver(setup)
    guesses, _ = initial_guesses(setup)
    return s, setup, solver, ocp_solve(solver, setup.erosion(), guesses, setup.bounds())


@pytest.fixture(scope="module")
def unicycle():
    """The paper's unicycle (nonlinear, certified over a region) on 60 intervals, solved."""
    return solved(coarse("unicycle.yaml", 60))


@pytest.fixture(scope="module")
def applied():
    """The double integrator with applied-input limits (linear) on 50 intervals, solved."""
    return solved(coarse("double_integrator_3d_applied.yaml", 50))


def recheck(setup, solver, plan, **changes):
    """The premises of a (perturbed) plan, optionally against a changed problem."""
    problem = replace(setup.problem, **changes)
    s = solver.settings
    times, x = witness_path(setup.loop, plan.t, plan.x[0], plan.u, plan.x_ref, s.dense_substeps, s.rk4_steps)
    return check_premises(problem, setup.loop, plan.t, plan.x, plan.u, plan.x_ref, setup.bounds(), times, x)


def by_key(premises) -> dict:
    return {c.key: c for c in premises.checks}


def solve_unverified(tmp_path):
    """``erosion solve`` of the paper's unicycle on 60 intervals, which must exit 3 with an unverified plan:
    the result file's path and the stored result."""
    scenario, out = tmp_path / "unicycle.yaml", tmp_path / "unverified.h5"
    scenario.write_text(coarse("unicycle.yaml", 60))
    done = runner.invoke(app, ["solve", str(scenario), "-o", str(out)])
    assert done.exit_code == 3, done.output
    stored = load_result(out)
    assert stored.status == "unverified"
    return out, stored


def assert_validate_refuses(out):
    """``erosion validate`` refuses an unverified result without ``--force`` (exit 2, naming the status)."""
    refused = runner.invoke(app, ["validate", str(out), "-n", "100"])
    assert refused.exit_code == 2 and "'unverified'" in refused.stderr and "--force" in refused.stderr


def test_the_status_gate_reads_the_return_status_not_casadis_success(applied):
    _, _, solver, _ = applied
    v = np.zeros(solver.nlp.size)
    # CasADi's success is True at the acceptable level; the gate does not read it.
    loose = solver.attempt("faked", v, {"return_status": "Solved_To_Acceptable_Level", "success": True,
                                        "iter_count": 7}, 0.0, 1.0)
    assert not loose.success and loose.acceptable and loose.iterations == 7
    tight = solver.attempt("faked", v, {"return_status": "Solve_Succeeded", "success": True}, 0.0, 1.0)
    assert tight.success and not tight.acceptable
    stopped = solver.attempt("faked", v, {"return_status": "Maximum_Iterations_Exceeded", "success": False}, 0.0, 1.0)
    assert not stopped.success and not stopped.acceptable
    assert classify("fatrop", "0") == (True, False) and classify("fatrop", "1") == (False, False)
    assert classify("ipopt", "Search_Direction_Becomes_Too_Small") == (False, False)


def test_good_plans_keep_every_premise(unicycle, applied):
    for _, setup, _, sol in (unicycle, applied):
        assert sol.status == "solved" and sol.reason == "" and sol.premises.passed, sol.premises.checks
    assert set(by_key(unicycle[3].premises)) == {"region_state", "region_input", "region_error", "input_bounds",
                                                 "terminal_equality", "integration_error"}
    assert set(by_key(applied[3].premises)) == {"input_bounds", "applied_limits", "terminal_equality",
                                                "integration_error"}


def test_the_region_and_applied_margins_agree_with_a_computation_by_hand(unicycle, applied):
    # Unicycle: the tracking error x_ref,k - x(t) +- r_P(t) sqrt(diag P^-1) against the error box, interval by interval.
    _, setup, solver, sol = unicycle
    plan, region, s = sol.plan, setup.problem.region, solver.settings.dense_substeps
    N, h = plan.u.shape[0], float(plan.t[1] - plan.t[0])
    x = replay(setup.loop.f_numpy, plan.x[0], plan.u, plan.x_ref, h, s)
    times = np.linspace(0.0, plan.t[-1], N * s + 1)
    extent = np.sqrt(np.diag(np.linalg.inv(setup.tube.contraction.metric)))
    lo, hi = region.error_lower, region.error_upper
    worst = min(min(np.min(plan.x_ref[k] - x[j] - extent * setup.tube.radius(times[j]) - lo),
                    np.min(hi - (plan.x_ref[k] - x[j]) - extent * setup.tube.radius(times[j])))
                for k in range(N) for j in range(k * s, (k + 1) * s + 1))
    assert by_key(sol.premises)["region_error"].margin == pytest.approx(worst, rel=1e-9, abs=1e-12)
    # ... and the tube x(t) +- r_P(t) sqrt(diag P^-1) against the state box.
    lo, hi = region.state_lower, region.state_upper
    worst = min(min(np.min(x[j] - extent * setup.tube.radius(times[j]) - lo),
                    np.min(hi - x[j] - extent * setup.tube.radius(times[j]))) for j in range(times.size))
    assert by_key(sol.premises)["region_state"].margin == pytest.approx(worst, rel=1e-9, abs=1e-12)
    # Double integrator: the applied input u_k + K (x(t) - x_ref,k) +- r_P(t) sqrt(diag K P^-1 K') against +-10.
    _, setup, solver, sol = applied
    plan, loop = sol.plan, setup.loop
    N, h = plan.u.shape[0], float(plan.t[1] - plan.t[0])
    x = replay(loop.f_numpy, plan.x[0], plan.u, plan.x_ref, h, s)  # RK4 on a fine grid: close to the exact replay
    times = np.linspace(0.0, plan.t[-1], N * s + 1)
    K, P = loop.parameters["K"], setup.tube.contraction.metric
    share = np.sqrt(np.diag(K @ np.linalg.solve(P, K.T)))
    worst = min(float(np.min(10.0 - np.abs(plan.u[k] + K @ (x[j] - plan.x_ref[k])) - share * setup.tube.radius(times[j])))
                for k in range(N) for j in range(k * s, (k + 1) * s + 1))
    assert by_key(sol.premises)["applied_limits"].margin == pytest.approx(worst, abs=1e-6)


def test_an_acceptable_level_plan_that_breaks_a_premise_is_unverified_exits_3_and_validate_refuses_it(
        tmp_path, monkeypatch):
    # IPOPT stopped at the first iterate whose constraint violation is below 1e-2 (its acceptable level,
    # with every other acceptable tolerance out of the way): the plan's gaps are far above the margins.
    plain = ocp.solver_options

    def acceptable(settings, nlp):
        plugin, options = plain(settings, nlp)
        options["ipopt"].update({"tol": 1e-30, "acceptable_iter": 1, "acceptable_tol": 1e20,
                                 "acceptable_constr_viol_tol": 1e-2, "acceptable_dual_inf_tol": 1e20,
                                 "acceptable_compl_inf_tol": 1e20, "acceptable_obj_change_tol": 1e20})
        return plugin, options

    monkeypatch.setattr(ocp, "solver_options", acceptable)
    out, stored = solve_unverified(tmp_path)
    assert stored.report.return_status == "Solved_To_Acceptable_Level"
    assert "acceptable level" in stored.status_reason and "premise of the guarantee fails" in stored.status_reason
    failed = {c.key: c for c in stored.premises.checks if not c.passed}
    assert "terminal_equality" in failed and failed["terminal_equality"].margin < -1e-3  # a 1e-2 gap, not 1e-9
    assert "the terminal equality fails by" in stored.status_reason
    with h5py.File(out, "r") as f:
        assert f["tube"].attrs["guarantee"].startswith("none")
        assert not f["solver"].attrs["premises_passed"]
        names = list(f["solver"].attrs["premise_names"])
        assert not f["solver"].attrs["premise_passed"][names.index("terminal_equality")]
    assert_validate_refuses(out)


def test_a_nonlinear_plan_whose_tube_leaves_its_region_is_unverified_naming_the_region(unicycle):
    _, setup, solver, sol = unicycle
    region = setup.problem.region
    worst = by_key(sol.premises)["region_error"]
    # The same converged plan against an error box narrower by twice the plan's worst slack: the tube leaves it.
    narrower = replace(region, lower=region.lower.copy(), upper=region.upper.copy())
    n, p = region.n, region.p
    narrower.lower[n + p:] += 2 * worst.margin
    narrower.upper[n + p:] -= 2 * worst.margin
    strict = copy.copy(solver)
    strict.problem = replace(setup.problem, region=narrower)  # the NLP keeps the scenario's box
    plan = sol.plan  # warm-started from the converged plan: the solver returns it at once
    warm = from_plan("the converged plan", plan.t, plan.t, plan.x, plan.u, plan.x_ref)
    again = ocp_solve(strict, setup.erosion(), [warm], setup.bounds())
    assert again.report.success and again.dense.clear
    assert again.status == "unverified" and "region's error box fails by" in again.reason
    margin = by_key(again.premises)["region_error"].margin
    assert margin == pytest.approx(-worst.margin, rel=1e-6)  # the plan moved nowhere: exactly the shrinkage


def test_perturbed_plans_are_caught_by_the_named_premise(applied, unicycle):
    _, setup, solver, sol = applied
    plan = sol.plan
    base = by_key(sol.premises)
    # Input bounds: one held input 1e-6 beyond its bound (IPOPT's relaxed bounds would allow 1e-7).
    u = plan.u.copy()
    u[3, 1] = setup.problem.input_upper[1] + 1e-6
    found = by_key(recheck(setup, solver, replace(plan, u=u)))
    assert found["input_bounds"].margin == pytest.approx(-1e-6, rel=1e-6) and found["input_bounds"].where == "uy"
    # Applied limits: both limits moved inwards by the plan's worst slack plus 0.01.
    inwards = base["applied_limits"].margin + 0.01
    found = by_key(recheck(setup, solver, plan, applied_upper=setup.problem.applied_upper - inwards,
                           applied_lower=setup.problem.applied_lower + inwards))
    assert not found["applied_limits"].passed and found["applied_limits"].margin == pytest.approx(-0.01, rel=1e-6)
    assert found["input_bounds"].passed and found["terminal_equality"].passed
    # Terminal equality: a goal moved by 10 tolerances in one imposed component.
    goal = setup.problem.goal.copy()
    goal[0] += 10 * TERMINAL_TOLERANCE * max(1.0, abs(goal[0]))
    found = by_key(recheck(setup, solver, plan, goal=goal))
    assert not found["terminal_equality"].passed and found["terminal_equality"].where == "px"
    assert found["applied_limits"].passed
    # Region input box of the unicycle: the held speed above the box by 1e-3.
    _, setup_u, solver_u, sol_u = unicycle
    u = sol_u.plan.u.copy()
    u[10, 0] = setup_u.problem.region.input_upper[0] + 1e-3
    found = by_key(recheck(setup_u, solver_u, replace(sol_u.plan, u=u)))
    assert found["region_input"].margin == pytest.approx(-1e-3, rel=1e-6) and found["region_input"].where == "v"
    # Region state box of the unicycle: both faces moved inwards by the plan's worst slack plus 0.01.
    region, n = setup_u.problem.region, setup_u.loop.n
    inwards = by_key(sol_u.premises)["region_state"].margin + 0.01
    lower, upper = region.lower.copy(), region.upper.copy()
    lower[:n] += inwards
    upper[:n] -= inwards
    found = by_key(recheck(setup_u, solver_u, sol_u.plan, region=replace(region, lower=lower, upper=upper)))
    assert found["region_state"].margin == pytest.approx(-0.01, rel=1e-6)
    assert found["region_input"].passed and found["region_error"].passed


def test_a_node_off_the_replay_is_caught_by_the_integration_error(applied):
    # The node nearest the worst clearance moved off the (exact) replay by the worst margin plus 0.01,
    # in the coordinates of that set: the witness's path is unchanged, its allowance grows by the move.
    _, setup, solver, sol = applied
    plan, base = sol.plan, by_key(sol.premises)["integration_error"]
    k = int(round(base.time / float(plan.t[1] - plan.t[0])))
    assert 0 < k < plan.u.shape[0]  # not x_0 (the replay's start) and not the terminal node
    axes = list(next(s for s in setup.problem.sets if s.name == base.where).axes)
    x = plan.x.copy()
    x[k, axes] += (base.margin + 0.01) / np.sqrt(len(axes))
    found = by_key(recheck(setup, solver, replace(plan, x=x)))
    assert found["integration_error"].margin == pytest.approx(-0.01, abs=1e-6)
    assert found["integration_error"].where == base.where
    assert found["terminal_equality"].passed and found["applied_limits"].passed


def test_the_node_error_estimate_agrees_with_an_independent_fine_integration(unicycle, applied):
    _, setup, _, sol = unicycle
    plan, loop = sol.plan, setup.loop
    h = float(plan.t[1] - plan.t[0])
    fine = replay(loop.f_numpy, plan.x[0], plan.u, plan.x_ref, h, 100)[::100]  # RK4, 100 steps per interval
    independent = float(np.linalg.norm(fine - plan.x, axis=1).max())
    assert independent > 1e-9  # RK4 at one step per interval is measurably off
    assert sol.premises.node_error == pytest.approx(independent, rel=1e-3)
    accurate = reference_path(loop, plan.t, plan.x[0], plan.u, plan.x_ref, 2)
    assert np.abs(accurate[::2] - fine).max() < 1e-9
    # A linear loop: the reference is the exact replay, and a converged plan's nodes lie on it.
    _, setup_l, _, sol_l = applied
    assert sol_l.premises.replay_error == 0.0 and sol_l.premises.node_error < 1e-9
    lin = sol_l.plan
    exact = reference_path(setup_l.loop, lin.t, lin.x[0], lin.u, lin.x_ref, 1)
    assert np.abs(exact - lin.x).max() < 1e-7


def test_the_premises_are_stored_and_read_back(applied, tmp_path):
    s, setup, _, sol = applied
    path = tmp_path / "applied.h5"
    make_result(s, setup, sol).save(path)
    assert load_result(path).premises == sol.premises
    with h5py.File(path, "r") as f:
        a = f["solver"].attrs
        assert list(a["premise_names"]) == [c.key for c in sol.premises.checks]
        assert np.array_equal(a["premise_margins"], [c.margin for c in sol.premises.checks])
        assert bool(a["premises_passed"]) and a["premise_substeps"] == 10


def test_solve_exits_3_on_a_plan_whose_tube_leaves_its_region_and_validate_refuses_it(tmp_path, monkeypatch):
    # The NLP is built with the scenario's region; the post-check is handed an error box narrower by 0.05
    # on each side. The tube's extent reaches within 0.0063 of the scenario's box (0.5937 of 0.6), so no
    # plan the solver may return keeps the narrower one: the post-check alone must catch it.
    plain = solving.build_solver

    def narrower_check(setup):
        solver = plain(setup)
        region = solver.problem.region
        lower, upper, start = region.lower.copy(), region.upper.copy(), region.n + region.p
        lower[start:] += 0.05
        upper[start:] -= 0.05
        solver.problem = replace(solver.problem, region=replace(region, lower=lower, upper=upper))
        return solver

    monkeypatch.setattr(solving, "build_solver", narrower_check)
    out, stored = solve_unverified(tmp_path)
    assert stored.report.return_status == "Solve_Succeeded"
    assert "the tracking error with the tube inside the region's error box fails by" in stored.status_reason
    failed = {c.key for c in stored.premises.checks if not c.passed}
    assert failed == {"region_error"}
    with h5py.File(out, "r") as f:
        assert f["tube"].attrs["guarantee"].startswith("none") and not f["solver"].attrs["premises_passed"]
    assert_validate_refuses(out)
