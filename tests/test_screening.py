"""Screened pairwise separations (docs/theory.md §16): the accepted plan meets every pair's rule, rows or not.

The swarms are random (seeded): k double integrators in 3-D crossing a disc to random goals,
one random sphere, every pair at least D apart. Every property is checked against an
independent computation from the plan: the pair distances on a dense exact replay against
``D + √2 · depth(t)``, and the node rule with the margins of docs/theory.md §5.1 written out here.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from erosion_cli.ocp import acceptance, screening
from erosion_cli.geometry.sets import PairSeparation
from erosion_cli.ocp.initial_guess import straight
from erosion_cli.model.integrate import replay
from erosion_cli.pipeline.receding import _horizon, run_mpc
from erosion_cli.io.hdf5_read import load_result
from erosion_cli.scenario.schema import parse_scenario
from erosion_cli.pipeline.solving import build_solver, run_solve, set_up

#: Agents of the random swarms, and their separation (m).
AGENTS = 4
DISTANCE = 0.3


def random_swarm(seed: int, k: int = AGENTS, intervals: int = 40, decomposition: str = "joint") -> dict:
    """A scenario of k agents from random points of a circle to random points across it, and a random sphere.

    Start angles are uniform, goals are the opposite points turned by a random angle in ±0.4 rad,
    heights are uniform in [0.7, 1.3] m, drawn again until every two starts and every two goals
    are 1 m apart; the sphere (radius 0.3-0.5 m) is within 0.5 m of the centre. Nothing depends
    on the scenarios in ``scenarios/``. ``decomposition`` is ``solver.decomposition``: these tests
    screen the joint NLP's pairs (``joint``); tests/test_decomposition.py solves agent by agent.
    """
    rng = np.random.default_rng(seed)
    radius = 2.0 + 0.2 * k

    def apart(points: np.ndarray) -> bool:
        gaps = np.linalg.norm(points[:, None] - points[None], axis=2)
        return bool(gaps[np.triu_indices(k, 1)].min() >= 1.0)

    while True:
        theta = rng.uniform(0.0, 2 * math.pi, k)
        turn = rng.uniform(-0.4, 0.4, k)
        z = rng.uniform(0.7, 1.3, k)
        start = np.column_stack([radius * np.cos(theta), radius * np.sin(theta), z])
        goal = np.column_stack([radius * np.cos(theta + math.pi + turn), radius * np.sin(theta + math.pi + turn), z])
        if apart(start) and apart(goal):
            break
    start, goal = start.ravel(), goal.ravel()
    names = [f"p{j + 1}" for j in range(3 * k)]
    agents = [names[3 * i:3 * i + 3] for i in range(k)]
    center = [*rng.uniform(-0.5, 0.5, 2).tolist(), 1.0]
    sphere = float(rng.uniform(0.3, 0.5))
    return {
        "name": f"random_swarm_{seed}",
        "model": {"type": "double_integrator", "axes": 3 * k, "mass": 1.0},
        "feedback": {"type": "pd", "kp": -10.0, "kd": -5.0},
        "noise": {"g": 0.05},
        "start": start.round(6).tolist() + [0.0] * (3 * k),
        "goal": {"state": goal.round(6).tolist() + [0.0] * (3 * k), "terminal": "equality"},
        "horizon": {"T": 6.0, "intervals": intervals},
        "inputs": {"lower": [-10.0] * (3 * k), "upper": [10.0] * (3 * k)},
        "cost": {"guess": 1.0, "input": 0.5, "reference": 1.0},
        "obstacles": [{"name": f"sphere_agent{i}", "shape": "sphere", "axes": agents[i], "center": center,
                       "radius": sphere} for i in range(k)],
        "separation": {"agents": agents, "distance": DISTANCE},
        "tube": {"delta": 1.0e-3, "epsilon": "auto", "window": "auto", "rate": {"method": "lmi"}},
        "solver": {"decomposition": decomposition},
    }


def solved(seed: int, **kwargs):
    return run_solve(parse_scenario(yaml.safe_dump(random_swarm(seed, **kwargs)), f"random_swarm_{seed}"))


def pairs_of(result) -> list[PairSeparation]:
    return [s for s in result.sets if isinstance(s, PairSeparation)]


def dense_pair_gaps(result, substeps: int = 40) -> np.ndarray:
    """``‖p_i − p_j‖ − D − √2 · depth(t)`` of every pair on an exact replay (pairs, M)."""
    plan = result.plan
    fine = replay(result.loop.f_numpy, plan.x[0], plan.u, plan.x_ref, plan.t[1] - plan.t[0], substeps)
    t = np.linspace(0.0, plan.t[-1], fine.shape[0])
    out = []
    for pair in pairs_of(result):
        d = pair.half
        a, b = list(pair.axes[:d]), list(pair.axes[d:])
        gap = np.linalg.norm(fine[:, a] - fine[:, b], axis=1)
        out.append(gap - pair.distance_min - np.sqrt(2.0) * result.depth(pair.name, t))
    return np.array(out)


def node_rule_slack(result) -> np.ndarray:
    """The node rule of every pair at every node (pairs, N+1), the margins written out from §5.1.

    Node k keeps ``‖p_i − p_j‖ ≥ D + √2 (depth_k + (M_i,k + M_j,k)/√2)`` with ``depth_k`` the larger
    depth of its two intervals (the radius is non-decreasing: the depth at the later end) and
    ``M_a,k`` the larger of its intervals' ``‖Δp_a‖/2 + h²/8 · max ‖p̈_a‖``, the acceleration bounded
    here by its largest value on a fine exact replay of the interval (the transcription's bound is
    at least that, so this slack is at least the tool's).
    """
    plan = result.plan
    h = float(plan.t[1] - plan.t[0])
    N = plan.u.shape[0]
    sub = 50
    fine = replay(result.loop.f_numpy, plan.x[0], plan.u, plan.x_ref, h, sub)  # (N sub + 1, n)
    n = fine.shape[1]
    # ẍ of the position coordinates: the velocity states' derivative, held inputs and references.
    held_u = np.repeat(plan.u, sub, axis=0)
    held_r = np.repeat(plan.x_ref, sub, axis=0)
    xdot = np.asarray(result.loop.f_numpy(fine[:-1].T, held_u.T, held_r.T), float).T  # (N sub, n)
    half = n // 2
    accel = xdot[:, half:].reshape(N, sub, half)  # the position's second derivative, per interval
    t_end = np.concatenate([plan.t[1:], plan.t[-1:]])  # each node's later interval end
    out = []
    for pair in pairs_of(result):
        d = pair.half
        margins = []
        for axes in (list(pair.axes[:d]), list(pair.axes[d:])):
            chord = np.linalg.norm(np.diff(plan.x[:, axes], axis=0), axis=1) / 2
            a = np.linalg.norm(accel[:, :, axes], axis=2).max(axis=1)
            m = chord + h * h / 8 * a
            margins.append(np.maximum(np.concatenate([m[:1], m]), np.concatenate([m, m[-1:]])))
        depth = result.depth(pair.name, t_end)
        gap = np.linalg.norm(plan.x[:, list(pair.axes[:d])] - plan.x[:, list(pair.axes[d:])], axis=1)
        out.append(gap - pair.distance_min - np.sqrt(2.0) * depth - (margins[0] + margins[1]))
    return np.array(out)


@pytest.fixture(scope="module")
def swarms():
    return {seed: solved(seed) for seed in (11, 12, 13)}


@pytest.mark.parametrize("seed", (11, 12, 13))
def test_every_pair_is_clear_on_a_dense_replay_including_the_screened_ones(swarms, seed):
    result = swarms[seed]
    r = result.report
    assert result.status == "solved"
    assert 0 < r.pair_rows < r.pair_items == math.comb(AGENTS, 2) * (result.plan.t.size)  # it did screen
    assert r.pair_min_slack >= 0.0
    assert dense_pair_gaps(result).min() >= -1e-9


@pytest.mark.parametrize("seed", (11, 12, 13))
def test_every_pair_meets_the_node_rule_recomputed_independently(swarms, seed):
    result = swarms[seed]
    slack = node_rule_slack(result)
    assert slack.shape == (math.comb(AGENTS, 2), result.plan.t.size)
    assert slack.min() >= -1e-9
    # The tool's own least slack (in the pair's coordinates, /√2) is not above the independent one.
    assert result.report.pair_min_slack * np.sqrt(2.0) <= slack.min() + 1e-9


def test_constraint_generation_adds_the_pairs_a_solve_breaks(monkeypatch):
    """Rows only where the guess already breaks a pair: the solver breaks others, and the loop adds them."""
    monkeypatch.setattr(screening, "SCREEN_FACTOR", 0.0)
    monkeypatch.setattr(screening, "SCREEN_WINDOW", 0)
    result = solved(11)
    r = result.report
    assert result.status == "solved"
    assert len(r.attempts) == 1 and r.solves >= 2  # one guess, re-solved with the rows it broke
    assert r.pair_rows < r.pair_items
    assert dense_pair_gaps(result).min() >= -1e-9
    assert node_rule_slack(result).min() >= -1e-9


def test_a_plan_that_breaks_a_screened_pair_is_never_accepted(monkeypatch):
    """Without re-solves, the first plan breaks a pair whose rows it lacked: solve() rejects it and goes on."""
    monkeypatch.setattr(screening, "SCREEN_FACTOR", 0.0)
    monkeypatch.setattr(screening, "SCREEN_WINDOW", 0)
    monkeypatch.setattr(screening, "MAX_ROUNDS", 0)
    result = solved(11)
    r = result.report
    assert r.solves >= 2 and len(r.attempts) >= 2  # the first converged plan was refused
    assert result.status == "solved"  # the next guess starts with the rows the first one broke
    assert r.pair_min_slack >= 0.0
    assert dense_pair_gaps(result).min() >= -1e-9


def failing_pair_check(monkeypatch) -> None:
    """Make the acceptance's pair check fail on every plan by 1e-3 at pair [0,1], node 7."""
    real = acceptance.PlanChecks.pair_check

    def failing(self, erosion, plan, rows):
        check = real(self, erosion, plan, rows)
        return screening.PairCheck(check.items, check.rows, -1e-3, "separation[0,1]", 7)

    monkeypatch.setattr(acceptance.PlanChecks, "pair_check", failing)


def test_the_acceptance_gate_is_the_pair_check(monkeypatch):
    """A pair check that fails on every plan leaves no plan ``solved``: the status and reason say why."""
    failing_pair_check(monkeypatch)
    result = solved(12, intervals=20)
    assert result.status == "unverified"
    reason = result.status_reason
    assert "separation rule at every node" in reason and "fails by 0.001 (separation[0,1]" in reason
    assert f"t = {result.plan.t[7]:.3f} s" in reason
    assert result.report.pair_min_slack == -1e-3
    failed = [c for c in result.premises.checks if not c.passed]
    assert [c.key for c in failed] == ["screened_pairs"]


def test_the_pair_counts_are_stored(swarms, tmp_path):
    result = swarms[13]
    path = tmp_path / "swarm.h5"
    result.save(path)
    stored = load_result(path).report
    assert (stored.pair_items, stored.pair_rows) == (result.report.pair_items, result.report.pair_rows)
    assert stored.pair_min_slack == result.report.pair_min_slack


def swarm_solver(seed: int, **kwargs):
    """The set-up and the IPOPT solver (screened pairs) of a random swarm."""
    setup = set_up(parse_scenario(yaml.safe_dump(random_swarm(seed, **kwargs)), f"random_swarm_{seed}"))
    return setup, build_solver(setup)


def test_screened_rows_follow_the_stages_so_with_start_moves_only_the_start_and_tail_is_refused():
    """g is [stages ; screened items]: with_start replaces the bounds of the first node's x rows only,
    whatever the items; a tail of an NLP with items has no counterpart (docs/theory.md §16.2)."""
    setup, solver = swarm_solver(21, k=3, intervals=12)
    assert solver.screened
    n, N = setup.loop.n, setup.problem.N
    items = np.array([[solver.screened[0], 0], [solver.screened[-1], N], [solver.screened[1], 5]])
    nlp = solver.transcription.nlp(items)
    base = solver.transcription.lbg.size
    assert nlp.lbg.size > base and nlp.items.shape == (3, 2)
    assert nlp.start_rows == solver.transcription.nlp().start_rows and nlp.start_rows.stop <= base
    x0 = setup.problem.start + np.linspace(0.01, 0.02, n)
    lbg, ubg = nlp.with_start(x0)
    np.testing.assert_array_equal(lbg[nlp.start_rows], x0)
    np.testing.assert_array_equal(ubg[nlp.start_rows], x0)
    changed = np.flatnonzero((lbg != nlp.lbg) | (ubg != nlp.ubg))
    assert set(changed) <= set(range(nlp.start_rows.start, nlp.start_rows.stop))
    zeros = np.zeros(nlp.size), np.zeros(nlp.size), np.zeros(nlp.lbg.size)
    with pytest.raises(ValueError, match="screened"):
        nlp.tail(*zeros, 2)
    plain = solver.transcription.nlp()  # no items: the stages alone, whose tail is defined
    v, lam_x, lam_g = plain.tail(np.zeros(plain.size), np.zeros(plain.size), np.zeros(plain.lbg.size), 2)
    assert v.size == plain.size - 2 * plain.layout.stage_size and lam_g.size == plain.lbg.size - 2 * plain.stage_rows


def test_a_screened_solve_from_another_start_starts_there_with_multipliers_of_its_last_nlp():
    """run(x0=...) keeps the start through the screening loop's rebuilds; lam_x, lam_g fit the final NLP."""
    setup, solver = swarm_solver(22, k=3, intervals=16)
    x0 = setup.problem.start.copy()
    x0[:3] += np.array([0.05, -0.05, 0.02])
    line = straight(setup.problem.t, x0, setup.problem.goal, setup.loop.p)
    a = solver.run(setup.erosion(), solver.initial_vector(line), "moved start", x0=x0)
    assert a.success and solver.last is a
    np.testing.assert_allclose(solver.plan(a.v).x[0], x0, atol=1e-7)
    assert a.lam_x.shape == (solver.nlp.size,) and a.lam_g.shape == (solver.nlp.lbg.size,)
    assert a.cpu_seconds > 0.0 and a.calls >= 1


def test_erosion_mpc_on_a_swarm_keeps_every_pair_in_every_stage():
    """Receding horizon on a swarm: no screening (tails are points of the next NLP), every accepted
    plan keeps every pair at least D apart at its nodes (its rows ask for D + √2 (depth + margin))."""
    scenario = parse_scenario(yaml.safe_dump(random_swarm(23, k=2, intervals=20)), "random_swarm_23")
    first, data = run_mpc(scenario, 10, runs=2, seed=5, cold_runs=0)
    assert first.status == "solved" and data.accepted.all()
    agents = random_swarm(23, k=2)["separation"]["agents"]
    axes = [[int(name[1:]) - 1 for name in agent] for agent in agents]
    for run in range(data.runs):
        for j, start in enumerate(data.plan_start):
            x = data.plan_x[run, j, start:]
            gap = np.linalg.norm(x[:, axes[0]] - x[:, axes[1]], axis=1)
            assert gap.min() >= DISTANCE - 1e-7, (run, j, gap.min())
    setup = set_up(scenario)
    assert _horizon(setup, scenario, 10, data.delta_plan, cold=False).solver.screened == ()
