"""Ctrl-C leaves no partial file and an existing file byte-for-byte as it was."""

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

SCENARIO = Path(__file__).resolve().parent.parent / "scenarios" / "double_integrator_3d.yaml"


@pytest.mark.parametrize("stage", ["designing the tube", "solving the eroded OCP"])
def test_sigint_during_solve_keeps_the_existing_file(tmp_path, stage):
    # The signal is sent as soon as `solve` announces the stage on stderr, whatever the machine's load.
    target = tmp_path / "result.h5"
    target.write_bytes(b"the previous result")
    proc = subprocess.Popen([sys.executable, "-m", "erosion_cli.cli.app", "solve", str(SCENARIO), "-o", str(target),
                             "--overwrite"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    seen = []
    for line in proc.stderr:
        seen.append(line)
        if line.startswith(stage):
            break
    proc.send_signal(signal.SIGINT)
    _, rest = proc.communicate(timeout=120)
    err = "".join(seen) + rest
    assert proc.returncode == 130, err
    assert "interrupted: nothing was written" in err
    assert target.read_bytes() == b"the previous result"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.h5"]


def test_sigint_during_validate_leaves_the_result_file_byte_for_byte(solved_paper, tmp_path):
    _, source = solved_paper["double_integrator_3d"]
    target = tmp_path / "di.h5"
    target.write_bytes(source.read_bytes())
    before = target.read_bytes()
    proc = subprocess.Popen([sys.executable, "-m", "erosion_cli.cli.app", "validate", str(target), "-n", "400000"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(6.0)  # imported, workers started and simulating
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert target.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["di.h5"]
