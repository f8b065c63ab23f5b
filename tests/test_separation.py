"""Pairwise separation of agents: the erosion along p_i − p_j, the OCP, the Monte Carlo and the file."""

import h5py
import numpy as np
import pytest
import yaml

from erosion_cli.geometry.sets import PairSeparation
from erosion_cli.model.integrate import replay
from erosion_cli.pipeline.solving import run_solve
from erosion_cli.io.results import load_result
from erosion_cli.scenario.schema import parse_scenario
from erosion_cli.tube.radius import selector
from erosion_cli.pipeline.validation import ValidationOptions, run_validation

from .conftest import SCENARIOS


@pytest.fixture(scope="module")
def swarm2(tmp_path_factory):
    data = yaml.safe_load((SCENARIOS / "swarm_2.yaml").read_text())
    data["horizon"]["intervals"] = 80
    s = parse_scenario(yaml.safe_dump(data))
    result = run_solve(s)
    path = tmp_path_factory.mktemp("swarm") / "swarm2.h5"
    result.save(path, overwrite=False)
    return result, path


def test_pair_distance_is_one_lipschitz_and_signed():
    pair = PairSeparation("p", (0, 1, 2, 3, 4, 5), 0.3)
    z = np.array([[0.0], [0.0], [0.0], [0.2], [0.0], [0.0]])
    assert pair.distance(z)[0] == pytest.approx((0.2 - 0.3) / np.sqrt(2))
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(6, 500)), rng.normal(size=(6, 500))
    assert np.all(np.abs(pair.distance(a) - pair.distance(b)) <= np.linalg.norm(a - b, axis=0) + 1e-12)


def test_pair_erosion_is_the_tube_extent_along_the_difference(swarm2):
    result, _ = swarm2
    P = result.contraction.metric
    n = result.loop.n
    C = selector([0, 1, 2], n) - selector([3, 4, 5], n)  # p_0 − p_1
    extent = np.sqrt(np.linalg.eigvalsh(C @ np.linalg.solve(P, C.T)).max())
    assert result.scales["separation[0,1]"] * np.sqrt(2) == pytest.approx(extent, rel=1e-10)
    # The agents are identical and decoupled: the extent along the difference is sqrt(2) times one
    # agent's, not twice it.
    single = result.scales["sphere0_agent0"]
    assert extent == pytest.approx(np.sqrt(2) * single, rel=1e-6)


def test_agents_keep_their_eroded_separation_on_a_dense_grid(swarm2):
    result, _ = swarm2
    plan = result.plan
    assert result.report.success
    fine = replay(result.loop.f_numpy, plan.x[0], plan.u, plan.x_ref, plan.t[1] - plan.t[0], 20)
    t = np.linspace(0, plan.t[-1], fine.shape[0])
    gap = np.linalg.norm(fine[:, 0:3] - fine[:, 3:6], axis=1)
    need = 0.3 + np.sqrt(2) * result.scales["separation[0,1]"] * result.tube(t)
    assert np.all(gap >= need - 1e-7)


def test_round_trip_and_validation_count_separation(swarm2, tmp_path):
    result, path = swarm2
    stored = load_result(path)
    pairs = [o for o in stored.obstacles if isinstance(o, PairSeparation)]
    assert [p.name for p in pairs] == ["separation[0,1]"] and pairs[0].distance_min == 0.3
    v = run_validation(path, ValidationOptions(paths=2000, workers=1))
    assert v.collisions.count == 0
    # A separation larger than the agents' starting distance is violated by every path, and the Monte Carlo
    # says so (the file is edited in place of a scenario: the start would be refused by `solve`).
    start = stored.plan.x[0]
    apart = float(np.linalg.norm(start[0:3] - start[3:6]))
    strict = tmp_path / "strict.h5"
    strict.write_bytes(path.read_bytes())
    with h5py.File(strict, "r+") as f:
        f["obstacles/separation[0,1]"].attrs["distance"] = apart + 1.0
    v = run_validation(strict, ValidationOptions(paths=500, workers=1))
    assert v.collisions.count == 500 and v.collisions.verdict == "violated"
