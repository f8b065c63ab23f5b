"""``validate`` from a script never hangs: real Python processes, each bounded by a timeout (issue 25).

Workers are spawned: each re-runs the main script first. A script without the
``__main__`` guard is refused before any worker starts; a script read from
stdin (which spawn cannot re-import) is simulated in-process, with the same
numbers as two workers; a worker that dies or does not start stops the run
with a message naming the guard.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from erosion_cli.scenario.schema import parse_scenario
from erosion_cli.pipeline.solving import run_solve

from .conftest import ROOT
from .test_validate import SAFE

#: Bounds every child process: far above the few seconds each takes, so a regression fails instead of hanging.
TIMEOUT_S = 180

#: The script's body: 4000 paths are two chunks of 2000, one per worker.
BODY = """\
import multiprocessing
import sys
import numpy as np
import erosion_cli as er
print("top level of the script runs", flush=True)
result = er.load_result(sys.argv[1])
v = er.validate(result, paths=4000, seed=5, workers=2, substeps=2)
np.savez(sys.argv[2], counts=[v.collisions.count, v.tube_exits.count, v.screened], workers=v.workers,
         cost=[v.cost.mean, v.cost.std], paths=v.sample_paths, running=v.running_cost_mean,
         running_std=v.running_cost_std, cov=v.terminal_deviation_cov, mean=v.terminal_deviation_mean)
"""


@pytest.fixture(scope="module")
def small_result(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("workers") / "safe.h5"
    run_solve(parse_scenario(SAFE, "safe.yaml")).save(path)
    return path


def _guarded(body: str, before: str = "") -> str:
    """``body`` under the ``__main__`` guard, after top-level code ``before``."""
    return before + 'if __name__ == "__main__":\n' + textwrap.indent(body, "    ")


def _python(args: list[str], cwd: Path, stdin: str | None = None) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, *args], input=stdin, capture_output=True, text=True, cwd=cwd, env=env,
                          timeout=TIMEOUT_S)


def test_an_unguarded_script_is_refused_before_any_worker_starts(small_result, tmp_path):
    script = tmp_path / "unguarded.py"
    script.write_text(BODY)
    run = _python([str(script), str(small_result), str(tmp_path / "out.npz")], tmp_path)
    assert run.returncode == 1
    line = BODY.splitlines().index(next(s for s in BODY.splitlines() if s.startswith("v = er.validate"))) + 1
    assert f"{script}:{line}: this line runs validate with 2 worker processes outside " \
           'if __name__ == "__main__":' in run.stderr
    assert run.stdout.count("top level of the script runs") == 1  # no worker re-ran the script
    assert not (tmp_path / "out.npz").exists()


def test_stdin_runs_in_process_with_the_numbers_of_two_workers(small_result, tmp_path):
    piped = _python(["-", str(small_result), str(tmp_path / "stdin.npz")], tmp_path, stdin=BODY)
    assert piped.returncode == 0, piped.stderr
    assert "<stdin>:7: RuntimeWarning: validate: the main module is '<stdin>'" in piped.stderr
    assert "simulating in this process instead" in piped.stderr
    script = tmp_path / "guarded.py"
    script.write_text(_guarded(BODY))
    spawned = _python([str(script), str(small_result), str(tmp_path / "two.npz")], tmp_path)
    assert spawned.returncode == 0, spawned.stderr
    assert spawned.stdout.count("top level of the script runs") == 1
    one, two = np.load(tmp_path / "stdin.npz"), np.load(tmp_path / "two.npz")
    assert int(one["workers"]) == 1 and int(two["workers"]) == 2
    for key in ("counts", "cost", "paths", "running", "running_std", "cov", "mean"):
        np.testing.assert_array_equal(one[key], two[key], err_msg=key)  # bit for bit: seeds per chunk
    assert one["paths"].shape == (200, 81, 4) and np.ptp(one["paths"][:, -1, 0]) > 0  # real, distinct paths


STUCK = """\
import time
if __name__ == "__mp_main__":  # in a spawned worker only: top-level code that never ends
    time.sleep(600)
"""

DIES = """\
if __name__ == "__mp_main__":  # in a spawned worker only
    raise SystemExit("this worker refuses to start")
"""

CATCH = """\
import multiprocessing
import sys
import erosion_cli as er
from erosion_cli.simulate import montecarlo
from erosion_cli.errors import ErosionError
montecarlo.STARTUP_TIMEOUT_S = 2.0
try:
    er.validate(er.load_result(sys.argv[1]), paths=4000, seed=5, workers=2, substeps=2)
except ErosionError as exc:
    print(type(exc).__name__, exc)
print("children left:", len(multiprocessing.active_children()))
"""


@pytest.mark.parametrize("top, cause", [(STUCK, "did not start within 2 s (0 of 2 ready)"),
                                        (DIES, "died while starting")])
def test_workers_that_do_not_start_stop_the_run_with_the_cause(small_result, tmp_path, top, cause):
    script = tmp_path / "workers.py"
    script.write_text(_guarded(CATCH, before=top))
    run = _python([str(script), str(small_result)], tmp_path)
    assert run.returncode == 0, run.stderr
    assert f"WorkerStartError Monte-Carlo worker processes {cause}" in run.stdout
    assert f'Each worker first re-runs {script}' in run.stdout and 'if __name__ == "__main__":' in run.stdout
    assert "children left: 0" in run.stdout  # stopped, none left running
