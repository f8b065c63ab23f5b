"""Two writers of one output never lose work: ``validate`` and ``plot -o`` in real processes (issue 25).

The races are made deterministic by holding the file's write lock in this
process while the other writer runs: it waits (and says for which process),
and when the lock is released it finds what was written meanwhile and
refuses with exit 2. Every child process is bounded by a timeout.
"""

from __future__ import annotations

import fcntl
import os
import queue
import shutil
import subprocess
import sys
import threading
from pathlib import Path

import h5py
import numpy as np
import pytest

from erosion_cli.io import file_lock
from erosion_cli.pipeline import validation
from erosion_cli.scenario.schema import parse_scenario
from erosion_cli.pipeline.solving import run_solve

from .conftest import ROOT
from .test_validate import SAFE

#: Bounds every child process and every wait for its output (far above the seconds they take).
TIMEOUT_S = 180


@pytest.fixture(scope="module")
def solved(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("writers") / "solved.h5"
    run_solve(parse_scenario(SAFE, "safe.yaml")).save(path)
    return path


@pytest.fixture
def result_file(solved, tmp_path) -> Path:
    """A fresh copy of the solved file, alone in its folder."""
    folder = tmp_path / "run"
    folder.mkdir()
    return Path(shutil.copy(solved, folder / "safe.h5"))


def _start(*args) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen([sys.executable, "-m", "erosion_cli", *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)


def _wait_for_line(stream, text: str) -> str:
    """The first line of ``stream`` containing ``text`` (read in a thread, so that a silent child cannot hang us)."""
    lines: queue.Queue = queue.Queue()

    def read() -> None:
        for line in stream:
            lines.put(line)
            if text in line:
                return
        lines.put(None)

    threading.Thread(target=read, daemon=True).start()
    while True:
        line = lines.get(timeout=TIMEOUT_S)
        assert line is not None, f"the process ended without printing {text!r}"
        if text in line:
            return line


def _validation_attrs(path: Path) -> dict:
    with h5py.File(path, "r") as f:
        return dict(f["validation"].attrs)


def test_a_second_validate_waits_and_keeps_the_validation_written_meanwhile(result_file):
    ours = validation.run_validation(result_file, validation.ValidationOptions(paths=200, seed=1, workers=1,
                                                                                substeps=2))
    with h5py.File(result_file, "r") as f:
        nominal = f["nominal/x"][()]
    with file_lock.exclusive(result_file):
        other = _start("validate", result_file, "-n", 300, "--seed", 2, "--workers", 1, "--substeps", 2)
        note = _wait_for_line(other.stderr, "waiting for it to finish")
        assert f"process {os.getpid()} is writing it" in note
        validation.write_validation(result_file, ours)  # this process is the first writer
    out, err = other.communicate(timeout=TIMEOUT_S)
    assert other.returncode == 2, out + err
    assert ("another process wrote a validation (/validation, 200 paths, seed 1) while this run simulated; it is "
            "kept and nothing was written; pass --overwrite to replace it") in err
    assert "written" not in out
    a = _validation_attrs(result_file)
    assert (a["paths"], a["seed"]) == (200, 1)
    with h5py.File(result_file, "r") as f:
        np.testing.assert_array_equal(f["nominal/x"][()], nominal)
    assert sorted(p.name for p in result_file.parent.iterdir()) == [result_file.name]  # no lock, no temporary


def test_with_overwrite_the_second_validate_waits_and_replaces(result_file):
    with file_lock.exclusive(result_file):
        other = _start("validate", result_file, "-n", 300, "--seed", 2, "--workers", 1, "--substeps", 2,
                       "--overwrite")
        _wait_for_line(other.stderr, "waiting for it to finish")
        validation.write_validation(result_file, validation.run_validation(
            result_file, validation.ValidationOptions(paths=200, seed=1, workers=1, substeps=2)))
    out, err = other.communicate(timeout=TIMEOUT_S)
    assert other.returncode == 0, out + err
    a = _validation_attrs(result_file)
    assert (a["paths"], a["seed"]) == (300, 2)


def test_two_concurrent_validates_exactly_one_writes(result_file):
    runs = {seed: _start("validate", result_file, "-n", 2000, "--seed", seed, "--workers", 1, "--substeps", 2)
            for seed in (1, 2)}
    done = {seed: (p.communicate(timeout=TIMEOUT_S), p.returncode) for seed, p in runs.items()}
    codes = sorted(code for _, code in done.values())
    assert codes == [0, 2], done
    winner = next(seed for seed, (_, code) in done.items() if code == 0)
    (out, _), _ = done[winner]
    (_, err), _ = done[3 - winner]
    assert f"written         {result_file} (/validation)" in out
    assert "already holds a validation" in err or "another process wrote a validation" in err
    a = _validation_attrs(result_file)
    assert (a["seed"], a["paths"]) == (winner, 2000)
    assert sorted(p.name for p in result_file.parent.iterdir()) == [result_file.name]


def test_a_second_plot_waits_and_keeps_the_figures_written_meanwhile(result_file):
    figures = result_file.parent / "figures"
    figures.mkdir()
    with file_lock.exclusive(figures):
        other = _start("plot", result_file, "-o", figures)
        note = _wait_for_line(other.stderr, "waiting for it to finish")
        assert f"process {os.getpid()} is writing it" in note
        (figures / "scene.png").write_bytes(b"the first writer's figure")
    out, err = other.communicate(timeout=TIMEOUT_S)
    assert other.returncode == 2, out + err
    assert f"{figures / 'scene.png'}: exists; pass --overwrite to replace" in err
    assert (figures / "scene.png").read_bytes() == b"the first writer's figure"
    assert [p.name for p in figures.iterdir()] == ["scene.png"]  # nothing of the second set
    assert sorted(p.name for p in result_file.parent.iterdir()) == ["figures", result_file.name]


def test_a_lock_held_too_long_is_reported_with_its_holder(tmp_path, monkeypatch):
    target = tmp_path / "r.h5"
    monkeypatch.setattr(file_lock, "WAIT_S", 0.2)
    fd = os.open(file_lock.lock_path(target), os.O_RDWR | os.O_CREAT)
    try:  # held through another descriptor, as another process would hold it
        fcntl.flock(fd, fcntl.LOCK_EX)
        os.write(fd, b"4242\n")
        notes = []
        with pytest.raises(file_lock.OutputBusy, match=r"r\.h5: process 4242 has been writing it for more than "
                                                       r"0\.2 s .*nothing was written"):
            with file_lock.exclusive(target, notes.append):
                pytest.fail("the lock was taken twice")
        assert notes == [f"{target}: process 4242 is writing it; waiting for it to finish "
                         f"({file_lock.lock_path(target)})"]
    finally:
        os.close(fd)
    with file_lock.exclusive(target):  # a lock file left behind by a holder that died does not block
        assert file_lock.holder(target) == str(os.getpid())
    assert not file_lock.lock_path(target).exists()
