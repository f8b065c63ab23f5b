"""``erosion validate --scheduler``: chunks as tasks of a Dask LocalCluster started in the suite."""

from __future__ import annotations

import os
import shutil
import signal
import socket
import sys
from dataclasses import fields

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from erosion_cli.simulate import cluster
from erosion_cli.simulate import montecarlo as mc
from erosion_cli.cli.app import app
from erosion_cli.io.results import load_result

# A double integrator whose declared rate is far too fast: a thin tube, so that some paths collide
# and most, not all, leave the tube; both counts then say something when compared.
SCENARIO = """
name: cluster_small
model: {type: double_integrator, axes: 2, mass: 1.0}
feedback:
  type: linear
  K: [[-10.0, 0.0, -5.0, 0.0], [0.0, -10.0, 0.0, -5.0]]
noise: {g: 0.08}
start: [0.0, 0.0, 0.0, 0.0]
goal: {state: [2.0, 0.0, 0.0, 0.0], terminal: equality}
horizon: {T: 2.0, intervals: 100}
inputs: {lower: [-10.0, -10.0], upper: [10.0, 10.0]}
cost: {guess: 1.0, input: 0.5, reference: 1.0}
obstacles:
  - {name: rock, shape: sphere, axes: [px, py], center: [1.0, 0.05], radius: 0.3}
workspace: {axes: [px, py], lower: [-1.0, -1.5], upper: [3.0, 1.5]}
tube:
  delta: 1.0e-3
  epsilon: 0.9
  window: 0.001
  rate: {method: declared, value: -10.0}
"""

CHUNKS, CHUNK_SIZE, SUBSTEPS, SEED = 16, 500, 20, 11

runner = CliRunner()


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cluster")
    (folder / "scenario.yaml").write_text(SCENARIO)
    result = invoke("solve", folder / "scenario.yaml", "-o", folder / "plan.h5")
    assert result.exit_code == 0, result.output
    return folder / "plan.h5"


@pytest.fixture(scope="module")
def reference(solved):
    """The simulation, its chunks and their in-process result."""
    s = load_result(solved)
    sim = mc.prepare_simulation(s.loop, s.plan, s.cost, s.obstacles, s.workspace, s.contraction.metric,
                                s.tube, SUBSTEPS, s.rk4_steps)
    chunks = mc.plan_chunks(CHUNKS * CHUNK_SIZE, SEED, CHUNK_SIZE, 30)
    local = mc.run_chunks(sim, chunks, 1)
    assert 0 < local.collisions and 0 < local.tube_exits < local.paths
    return sim, chunks, local


@pytest.fixture(scope="module")
def client():
    with cluster.connect(cluster.Scheduler.parse("local:2")) as c:
        yield c


def assert_identical(a: mc.ChunkResult, b: mc.ChunkResult) -> None:
    """Every counter and sum bit for bit (not the memory diagnostic)."""
    for field in fields(mc.ChunkResult):
        if field.name != "peak_rss_mib":
            np.testing.assert_array_equal(getattr(a, field.name), getattr(b, field.name), err_msg=field.name)


def test_cluster_gives_the_in_process_counts(client, reference):
    sim, chunks, local = reference
    workers = client.scheduler_info()["workers"]
    assert len(workers) == 2 and all(a.startswith(f"tcp://{cluster.LOCAL_HOST}:") for a in workers)
    done = []
    result = cluster.run_on_cluster(client, sim, chunks, done.append)
    assert done == chunks.sizes  # one progress report per chunk, all of the same size here
    assert_identical(result, local)


def test_a_worker_killed_mid_run_changes_nothing(client, reference):
    sim, chunks, local = reference
    before = client.run(os.getpid)
    killed = []

    def kill_a_busy_worker(paths: int) -> None:
        if killed:
            return
        busy = [w for w, keys in client.processing().items() if keys]
        assert busy, "no chunk left running to interrupt"
        os.kill(before[busy[0]], signal.SIGKILL)
        killed.append(busy[0])

    done = []
    result = cluster.run_on_cluster(client, sim, chunks, lambda paths: (done.append(paths), kill_a_busy_worker(paths)))
    assert killed and len(done) == CHUNKS  # progress counted every chunk once
    assert_identical(result, local)
    client.wait_for_workers(2, timeout=60)
    after = client.run(os.getpid)
    assert before[killed[0]] not in after.values()  # the nanny started a new worker process


def test_cli_local_scheduler_matches_the_local_run(solved, tmp_path):
    attrs = []
    for name, option in (("processes", ("--workers", 1)), ("cluster", ("--scheduler", "local:2"))):
        path = tmp_path / f"{name}.h5"
        shutil.copyfile(solved, path)
        result = invoke("validate", path, "-n", 6000, "--substeps", 4, "--seed", 5, *option)
        assert result.exit_code == 4, result.output  # the declared rate is far too fast: violated
        with h5py.File(path, "r") as f:
            attrs.append(dict(f["validation"].attrs))
            attrs[-1]["sample"] = f["validation/sample_paths"][()]
    processes, on_cluster = attrs
    assert "2 worker(s) of the Dask cluster local:2" in result.output
    assert (processes["scheduler"], on_cluster["scheduler"]) == ("none", "local:2")
    assert on_cluster["workers"] == 2
    for key in ("collisions", "tube_exits", "cost_mean", "cost_std", "verdict", "tube_verdict"):
        assert processes[key] == on_cluster[key], key
    np.testing.assert_array_equal(processes["sample"], on_cluster["sample"])


def test_unreachable_scheduler_exits_2(solved, tmp_path, monkeypatch):
    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT_S", 1.0)
    with socket.socket() as s:  # a loopback port that nothing listens on once closed
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    path = tmp_path / "plan.h5"
    shutil.copyfile(solved, path)
    before = path.read_bytes()
    result = invoke("validate", path, "-n", 100, "--scheduler", f"tcp://127.0.0.1:{port}")
    assert result.exit_code == 2
    assert f"--scheduler: cannot connect to the scheduler at tcp://127.0.0.1:{port}" in result.output
    assert path.read_bytes() == before


def test_without_the_extra_the_message_says_what_to_install(solved, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # `import distributed` now raises ImportError
    result = invoke("validate", solved, "-n", 100, "--scheduler", "local:2")
    assert result.exit_code == 2
    assert "install the cluster extra: pip install -e '.[cluster]' in the clone of erosion" in result.output


@pytest.mark.parametrize("args, message", [
    (["--scheduler", "local:0"], "expected local:N with N a positive number of workers"),
    (["--scheduler", "local:two"], "expected local:N with N a positive number of workers"),
    (["--scheduler", " "], "--scheduler: is empty"),
    (["--scheduler", "local:2", "--workers", 2], "--workers: cannot be combined with --scheduler"),
])
def test_bad_scheduler_options_exit_2(solved, args, message):
    result = invoke("validate", solved, "-n", 100, *args)
    assert result.exit_code == 2 and message in result.output
