"""Per-agent tubes (``tube.split: agents``, docs/theory.md §12): radii, depths, file, Monte Carlo."""

from __future__ import annotations

import dataclasses
import json

import h5py
import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from erosion_cli.cli.app import app
from erosion_cli.model.integrate import replay
from erosion_cli.io.results import load_result
from erosion_cli.scenario.schema import parse_scenario
from erosion_cli.pipeline.solving import run_solve, set_up
from erosion_cli.tube.radius import TubeRadius, selector
from erosion_cli.pipeline.validation import ValidationOptions, run_validation

from .conftest import SCENARIOS, metric_gains, radius_by_hand
from .same import differences

#: Noise of agent 0 and agent 1 (positions and velocities): two different tubes.
SIGMAS = (0.08, 0.11)
DELTA = 1e-4


def _two_agents() -> dict:
    """swarm_2 on a coarser grid, with a different noise per agent and one tube per agent."""
    data = yaml.safe_load((SCENARIOS / "swarm_2.yaml").read_text())
    data["horizon"]["intervals"] = 80
    g = [SIGMAS[0]] * 3 + [SIGMAS[1]] * 3
    data["noise"] = {"g": g + g}  # states p1..p6, v1..v6: agent 0 owns p1-p3, v1-v3
    data["tube"]["split"] = "agents"
    return data


AGENT_STATES = ((0, 1, 2, 6, 7, 8), (3, 4, 5, 9, 10, 11))


def _single_agent(data: dict, a: int) -> dict:
    """Agent a alone (3-D double integrator, its obstacles, no separation), one joint tube at δ/2."""
    states = list(AGENT_STATES[a])
    one = {key: value for key, value in data.items() if key not in ("separation", "obstacles", "noise")}
    one["name"] = f"agent{a}"
    one["model"] = {"type": "double_integrator", "axes": 3, "mass": 1.0}
    one["start"] = [data["start"][i] for i in states]
    one["goal"] = {"state": [data["goal"]["state"][i] for i in states], "terminal": "equality"}
    one["noise"] = {"g": [data["noise"]["g"][i] for i in states]}
    one["inputs"] = {"lower": [-10.0] * 3, "upper": [10.0] * 3}
    one["obstacles"] = [dict(o, axes=["px", "py", "pz"]) for o in data["obstacles"]
                        if o["name"].endswith(f"agent{a}")]
    one["tube"] = dict(data["tube"], delta=data["tube"]["delta"] / 2)
    one["tube"].pop("split")
    return one


@pytest.fixture(scope="module")
def split_solved(tmp_path_factory):
    s = parse_scenario(yaml.safe_dump(_two_agents()))
    result = run_solve(s)
    path = tmp_path_factory.mktemp("agents") / "split.h5"
    result.save(path, overwrite=False)
    return result, path


def test_each_agent_radius_is_the_single_agent_radius_at_delta_over_k():
    data = _two_agents()
    tubes = set_up(parse_scenario(yaml.safe_dump(data))).tube.agents
    assert tubes.states == AGENT_STATES
    t = np.linspace(0.0, 8.0, 33)
    for a in range(2):
        alone = set_up(parse_scenario(yaml.safe_dump(_single_agent(data, a)))).tube
        mine = tubes.radii[a]
        assert (mine.n, mine.delta) == (6, DELTA / 2)
        assert mine.c == pytest.approx(alone.radius.c, rel=1e-6)
        assert mine.sigma == pytest.approx(alone.radius.sigma, rel=1e-6)
        np.testing.assert_allclose(mine(t), alone.radius(t), rtol=1e-6)
        # and Theorem 1 written out by hand, with the agent's own n = 6 and level δ/2 (auto: the Gaussian tube
        # when smaller, each agent's at δ/2)
        assert mine.bound == alone.radius.bound == "gaussian" and float(mine(8.0)) < float(mine.theorem1(8.0))
        np.testing.assert_allclose(mine.theorem1(t), radius_by_hand(t, mine.c, mine.sigma, 6, 8.0, DELTA / 2, mine.epsilon,
                                                           mine.window), rtol=1e-12)
        # the obstacle depth is the single agent's depth
        name = f"sphere0_agent{a}"
        np.testing.assert_allclose(tubes.depth(name, t), alone.depth(name, t), rtol=1e-6)
    # a noisier agent has a wider tube
    assert tubes.radii[1](8.0) > tubes.radii[0](8.0) * 1.2


def test_separation_depth_is_the_sum_of_the_two_agents_depths(split_solved):
    result, _ = split_solved
    tubes, t = result.agents, np.linspace(0.0, 8.0, 41)
    S = selector((0, 1, 2), 6)  # an agent's positions among its own states (p, v)
    d = []
    for a, states in enumerate(AGENT_STATES):
        P_a = result.contraction.metric[np.ix_(states, states)]
        sigma, extent = metric_gains(P_a, np.diag([SIGMAS[a]] * 6), S)
        r = tubes.radii[a]
        assert sigma == pytest.approx(r.sigma, rel=1e-9)
        np.testing.assert_allclose(r.theorem1(t), radius_by_hand(t, r.c, sigma, 6, 8.0, DELTA / 2, r.epsilon, r.window),
                                   rtol=1e-12)
        d.append(np.asarray(r(t), float) * extent)
        np.testing.assert_allclose(result.depth(f"sphere1_agent{a}", t), d[a], rtol=1e-9)
    np.testing.assert_allclose(np.sqrt(2) * result.depth("separation[0,1]", t), d[0] + d[1], rtol=1e-9)
    # The plan keeps the pair D + d_0 + d_1 apart, between the nodes too.
    plan = result.plan
    fine = replay(result.loop.f_numpy, plan.x[0], plan.u, plan.x_ref, plan.t[1] - plan.t[0], 20)
    tf = np.linspace(0, plan.t[-1], fine.shape[0])
    depth = tubes.position_depth(tf)
    gap = np.linalg.norm(fine[:, 0:3] - fine[:, 3:6], axis=1)
    assert result.status == "solved"
    assert np.all(gap >= 0.3 + depth[0] + depth[1] - 1e-7)


def test_per_agent_tubes_round_trip_through_the_result_file(split_solved):
    result, path = split_solved
    back = load_result(path)
    assert back.tube is None and back.agents.k == 2
    assert back.agents.states == AGENT_STATES
    t = np.linspace(0.0, 8.0, 17)
    np.testing.assert_array_equal(back.agents.radius(t), result.agents.radius(t))
    for st in result.sets:
        np.testing.assert_array_equal(back.depth(st.name, t), result.depth(st.name, t))
    np.testing.assert_array_equal(back.radius, result.radius)
    assert back.radius.shape == (2, result.plan.t.size)
    np.testing.assert_array_equal(back.input_erosion, result.input_erosion)
    # Everything else too: each agent's contraction with its details, and the joint one.
    assert differences(result, back) == []
    for solved, stored in zip(result.agents.contractions, back.agents.contractions):
        assert {k: type(v) for k, v in stored.details.items()} == {k: type(v) for k, v in solved.details.items()}
        assert stored.rate == stored.details["measure_raw"] + stored.details["rounding_allowance"]
    with h5py.File(path, "r") as f:
        assert isinstance(f["contraction"].attrs["certified"], np.bool_) and f["contraction"].attrs["certified"]


def test_joint_depths_are_the_scale_times_the_radius_exactly():
    """split: none keeps the joint tube's arithmetic: depth = scale · r_P(t), bit for bit."""
    data = _two_agents()
    data["tube"]["split"] = "none"
    tube = set_up(parse_scenario(yaml.safe_dump(data))).tube
    assert tube.agents is None
    t = np.linspace(0.0, 8.0, 33)
    for name, scale in tube.scales.items():
        assert np.array_equal(tube.depth(name, t), scale * np.asarray(tube.radius(t), float))
    assert tube.radius.n == 12 and tube.radius.delta == DELTA


def _exits_by_hand(v, agents) -> np.ndarray:
    """Per path and agent (paths, k): whether ‖X_a − x_a‖_{P_a} > r_a(t) at some grid time of the recorded paths."""
    e = v.sample_paths - v.nominal_fine_x[None]
    r = agents.radius(v.sample_t)  # (k, M)
    out = []
    for a, (states, c) in enumerate(zip(agents.states, agents.contractions)):
        e_a = e[..., list(states)]
        q = np.einsum("pmi,ij,pmj->pm", e_a, c.metric, e_a)
        out.append((q > r[a] ** 2).any(axis=1))
    return np.stack(out, axis=1)


def test_validate_counts_a_path_once_when_any_agent_leaves_its_own_tube(split_solved):
    """Shrink the tubes so that paths leave them, record every path, and count exits by hand."""
    result, _ = split_solved
    a = result.agents
    # Agent 0's tube at 0.35 and agent 1's at 0.45 of their radii: both are left by some paths, some
    # paths leave both (counted once).
    shrunk = tuple(dataclasses.replace(r, sigma=r.sigma * f, bound="theorem1") for r, f in zip(a.radii, (0.35, 0.45)))
    assert all(isinstance(r, TubeRadius) for r in shrunk)
    narrow = dataclasses.replace(result, agents=dataclasses.replace(a, radii=shrunk), validation=None, path=None)
    paths = 300
    v = run_validation(narrow, ValidationOptions(paths=paths, seed=3, workers=1, samples=paths, substeps=2))
    assert v.sample_paths.shape[0] == paths and v.agents == 2
    by_hand = _exits_by_hand(v, narrow.agents)
    per_agent = by_hand.sum(axis=0)
    assert np.all(per_agent > 0) and np.any(by_hand.all(axis=1))  # the case exercises both agents and both at once
    assert v.tube_exits.count == int(by_hand.any(axis=1).sum())
    assert v.tube_exits.count < int(per_agent.sum())


def test_validate_writes_the_agent_count_and_the_exit_event(split_solved, tmp_path):
    _, path = split_solved
    copy = tmp_path / "v.h5"
    copy.write_bytes(path.read_bytes())
    res = CliRunner().invoke(app, ["validate", str(copy), "--paths", "400", "--workers", "1", "--substeps", "2"])
    assert res.exit_code == 0, res.output
    assert "had an agent leave its own tube" in res.output
    v = load_result(copy).validation
    assert v.agents == 2 and v.collisions.count == 0
    with h5py.File(copy, "r") as f:
        assert f["validation"].attrs["agents"] == 2
        assert "own tube" in f["validation"].attrs["tube_exit_event"]
        assert f["tube"].attrs["split"] == "agents"
        assert f["tube"]["radius"].shape == (2, 81)
    res = CliRunner().invoke(app, ["plot", str(copy), "-o", str(tmp_path / "figs")])
    assert res.exit_code == 0, res.output
    assert {p.name for p in (tmp_path / "figs").iterdir()} == {"scene.png", "snapshots.png", "tube.png", "cost.png"}


def test_compare_refuses_the_split(tmp_path):
    path = tmp_path / "split.yaml"
    path.write_text(yaml.safe_dump(_two_agents()))
    res = CliRunner().invoke(app, ["compare", str(path)])
    assert res.exit_code == 2
    assert "tube.split" in res.output and "split: none" in res.output


def test_coupled_agents_are_refused_with_the_coupling(tmp_path):
    data = _two_agents()
    K = np.zeros((6, 12))
    K[:, :6], K[:, 6:] = -10 * np.eye(6), -5 * np.eye(6)
    K[0, 3] = -1.0  # agent 0's x force reads agent 1's position
    data["feedback"] = {"type": "linear", "K": K.tolist()}
    path = tmp_path / "coupled.yaml"
    path.write_text(yaml.safe_dump(data))
    res = CliRunner().invoke(app, ["check", str(path)])
    assert res.exit_code == 2
    assert "coupled" in res.output and "p1" in res.output and "p4" in res.output


def test_solve_and_check_json_give_each_agents_tube(tmp_path):
    """--json on a split scenario: one entry per agent, the depths those of the file (the joint keys would crash)."""
    path = tmp_path / "split.yaml"
    path.write_text(yaml.safe_dump(_two_agents()))
    out = tmp_path / "split.h5"
    res = CliRunner().invoke(app, ["solve", str(path), "-o", str(out), "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert data["tube"]["split"] == "agents" and len(data["tube"]["per_agent"]) == 2
    stored = load_result(out)
    for a, entry in enumerate(data["tube"]["per_agent"]):
        assert entry["delta"] == pytest.approx(stored.delta / 2, rel=1e-12)
        assert entry["radius_max"] == pytest.approx(stored.radius[a].max(), rel=1e-12)
    for name, entry in data["erosion_per_set"].items():
        assert entry["max"] == pytest.approx(stored.depth(name, stored.plan.t).max(), rel=1e-12)
    check = CliRunner().invoke(app, ["check", str(path), "--json"])
    assert check.exit_code == 0, check.output
    checked = json.loads(check.stdout)["tube"]["per_agent"]
    assert [e["sigma"] for e in checked] == pytest.approx([r.sigma for r in stored.agents.radii], rel=1e-12)
