"""Swarms solved agent by agent (docs/theory.md §16.4): accepted only by the joint checks.

The swarms are the seeded random ones of tests/test_screening.py (nothing from ``scenarios/``)
and two built here: agents in lanes far apart (the agent-by-agent plan must be the joint NLP's),
and an agent parked in the only window of another agent's wall (planned first, it blocks the
window, so the agent-by-agent solve must fail and the joint solve must find the plan).
Every pair is checked on an exact dense replay and by the node rule written out independently
(:func:`tests.test_screening.dense_pair_gaps`, :func:`tests.test_screening.node_rule_slack`).
"""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from erosion_cli.ocp.decomposition import NotDecomposable, agent_split
from erosion_cli.pipeline.solving import run_solve, set_up
from erosion_cli.scenario.schema import parse_scenario

from .test_screening import AGENTS, DISTANCE, dense_pair_gaps, failing_pair_check, node_rule_slack, random_swarm


def solve(data: dict):
    return run_solve(parse_scenario(yaml.safe_dump(data), data["name"]))


@pytest.fixture(scope="module")
def swarms():
    return {seed: solve(random_swarm(seed, decomposition="auto")) for seed in (31, 32, 33)}


@pytest.mark.parametrize("seed", (31, 32, 33))
def test_a_random_swarm_planned_agent_by_agent_is_clear_on_independent_checks(swarms, seed):
    result = swarms[seed]
    r = result.report
    assert result.status == "solved" and r.decomposition == "sequential"
    assert len(r.attempts) == AGENTS and all(line.startswith(f"agent {a}:") for a, line in enumerate(r.attempts))
    assert dense_pair_gaps(result).min() >= -1e-9
    assert node_rule_slack(result).min() >= -1e-9
    assert result.dense.clear and result.premises.passed
    assert r.pair_min_slack >= 0.0 and r.pair_items == AGENTS * (AGENTS - 1) // 2 * result.plan.t.size


def test_how_the_plan_was_found_is_stored(swarms, tmp_path):
    from erosion_cli.io.hdf5_read import load_result

    result = swarms[31]
    path = tmp_path / "swarm.h5"
    result.save(path)
    stored = load_result(path).report
    assert stored.decomposition == "sequential" and stored.attempts == result.report.attempts


def test_the_assembled_plan_passes_only_through_the_joint_pair_check(monkeypatch):
    """A pair check that fails on every plan: the agent-by-agent plan is refused, the joint solve runs
    and is refused too; nothing is ``solved``, and the report says the decomposition was tried."""
    failing_pair_check(monkeypatch)
    result = solve(random_swarm(34, intervals=20, decomposition="auto"))
    assert result.status == "unverified" and result.report.decomposition == "joint"
    assert result.report.attempts[0].startswith("agent by agent: the assembled plan fails the joint checks")


def lanes(k: int = 3, decomposition: str = "auto") -> dict:
    """k agents in parallel lanes 4 m apart, each crossing 3 m: no pair ever comes near."""
    names = [f"p{j + 1}" for j in range(3 * k)]
    start = np.concatenate([[0.0, 4.0 * a, 1.0] for a in range(k)])
    goal = np.concatenate([[3.0, 4.0 * a + 0.5 * (a % 2), 1.0 + 0.2 * a] for a in range(k)])
    return {
        "name": "lanes", "model": {"type": "double_integrator", "axes": 3 * k, "mass": 1.0},
        "feedback": {"type": "pd", "kp": -10.0, "kd": -5.0}, "noise": {"g": 0.05},
        "start": start.tolist() + [0.0] * (3 * k),
        "goal": {"state": goal.tolist() + [0.0] * (3 * k), "terminal": "equality"},
        "horizon": {"T": 4.0, "intervals": 30},
        "inputs": {"lower": [-10.0] * (3 * k), "upper": [10.0] * (3 * k)},
        "cost": {"guess": 1.0, "input": 0.5, "reference": 1.0},
        "separation": {"agents": [names[3 * a:3 * a + 3] for a in range(k)], "distance": DISTANCE},
        "tube": {"delta": 1.0e-3, "epsilon": "auto", "window": "auto", "rate": {"method": "lmi"}},
        "solver": {"decomposition": decomposition},
    }


def test_agents_that_never_meet_get_the_joint_nlps_plan():
    """No obstacle and no pair near activity: the OCP is convex and separable, so the agents' own NLPs
    and the one joint NLP (an independent computation) have the same optimum."""
    sequential, joint = solve(lanes()), solve(lanes(decomposition="joint"))
    assert sequential.report.decomposition == "sequential" and joint.report.decomposition == "joint"
    assert sequential.status == joint.status == "solved"
    np.testing.assert_allclose(sequential.plan.x, joint.plan.x, atol=1e-5)
    np.testing.assert_allclose(sequential.plan.u, joint.plan.u, atol=1e-4)
    assert sequential.report.objective == pytest.approx(joint.report.objective, rel=1e-6)


def parked(decomposition: str = "auto") -> dict:
    """Agent 0 starts and ends in the only window of agent 1's wall; agent 1 must pass through it.

    The wall is the plane x = 0 (0.4 m thick) with a square window |y| < 0.5, |z − 1| < 0.5, four
    boxes on agent 1's positions. The depths here are at most 0.23 m, so agent 1 alone passes the
    window within 0.27 m of its centre; agent 0, planned first, has nothing to avoid and stays at
    the centre, and agent 1 would need D + √2·0.23 = 0.62 m from it. Together, agent 0 steps aside
    and comes back.
    """
    names = [f"p{j + 1}" for j in range(6)]
    boxes = [([-0.2, 0.5, -9.0], [0.2, 9.0, 11.0]), ([-0.2, -9.0, -9.0], [0.2, -0.5, 11.0]),
             ([-0.2, -0.5, 1.5], [0.2, 0.5, 11.0]), ([-0.2, -0.5, -9.0], [0.2, 0.5, 0.5])]
    return {
        "name": "parked", "model": {"type": "double_integrator", "axes": 6, "mass": 1.0},
        "feedback": {"type": "pd", "kp": -10.0, "kd": -5.0}, "noise": {"g": 0.05},
        "start": [0.0, 0.0, 1.0, -2.0, 0.0, 1.0] + [0.0] * 6,
        "goal": {"state": [0.0, 0.0, 1.0, 2.0, 0.0, 1.0] + [0.0] * 6, "terminal": "equality"},
        "horizon": {"T": 6.0, "intervals": 40},
        "inputs": {"lower": [-10.0] * 6, "upper": [10.0] * 6},
        "cost": {"guess": 1.0, "input": 0.5, "reference": 1.0},
        "obstacles": [{"name": f"wall{i}", "shape": "box", "axes": names[3:], "lower": lo, "upper": hi}
                      for i, (lo, hi) in enumerate(boxes)],
        "separation": {"agents": [names[:3], names[3:]], "distance": DISTANCE},
        "tube": {"delta": 1.0e-3, "epsilon": "auto", "window": "auto", "rate": {"method": "lmi"}},
        "solver": {"decomposition": decomposition},
    }


def test_an_agent_boxed_in_by_the_one_before_it_falls_back_to_the_joint_solve():
    result = solve(parked())
    r = result.report
    assert r.decomposition == "joint"
    assert r.attempts[0].startswith("agent by agent: agent 1 found no sub-plan")
    assert result.status == "solved"
    assert dense_pair_gaps(result).min() >= -1e-9 and node_rule_slack(result).min() >= -1e-9


def test_agents_coupled_by_their_feedback_are_not_split():
    data = lanes(k=2)
    K = np.hstack([-10.0 * np.eye(6), -5.0 * np.eye(6)])
    K[0, 3] = -1.0  # agent 0's first input reads agent 1's position
    data["feedback"] = {"type": "linear", "K": K.tolist()}
    setup = set_up(parse_scenario(yaml.safe_dump(data), "coupled"))
    with pytest.raises(NotDecomposable):
        agent_split(setup.problem, setup.loop)
