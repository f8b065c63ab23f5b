"""`erosion export` (issue 25 item 4): the plan a tracking controller runs, as CSV, npz and JSON."""

from __future__ import annotations

import dataclasses
import json
import re
import subprocess
import sys

import h5py
import numpy as np
import pytest
import yaml

import erosion_cli as er

from .conftest import ROOT


@pytest.fixture(scope="module")
def result_file(tmp_path_factory):
    """The minimal scenario of docs/scenario.md at 40 intervals, solved and saved."""
    text = (ROOT / "docs" / "scenario.md").read_text()
    data = yaml.safe_load(re.search(r"```yaml\n(.*?)```", text[text.index("## Scenario files"):], re.S).group(1))
    data["horizon"]["intervals"] = 40
    path = tmp_path_factory.mktemp("export") / "plan.h5"
    er.solve(data).save(path)
    return path


def _export(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "erosion_cli", "export", *args], capture_output=True, text=True,
                          cwd=ROOT)


def test_the_csv_reads_back_with_loadtxt_to_the_stored_plan(result_file, tmp_path):
    out = tmp_path / "plan.csv"
    done = _export(str(result_file), "-o", str(out))
    assert done.returncode == 0, done.stderr
    stored = er.load_result(result_file)
    n, p = stored.loop.n, stored.loop.p
    table = np.loadtxt(out, delimiter=",")
    names = [line for line in out.read_text().splitlines() if line.startswith("# t,")][0][2:].split(",")
    assert table.shape == (stored.plan.t.size, len(names)) == (41, 1 + n + 1 + p + n)
    column = {name: table[:, i] for i, name in enumerate(names)}
    np.testing.assert_array_equal(column["t"], stored.plan.t)
    np.testing.assert_array_equal(table[:-1, names.index("u_ux"):names.index("u_ux") + p], stored.plan.u)
    np.testing.assert_array_equal(table[:-1, names.index("x_ref_px"):], stored.plan.x_ref)
    np.testing.assert_array_equal(table[:, 1:1 + n], stored.plan.x)
    np.testing.assert_array_equal(column["r_P"], stored.radius)
    with h5py.File(result_file, "r") as f:  # the file itself, not through load_result
        np.testing.assert_array_equal(table[:-1, names.index("u_ux"):names.index("u_ux") + p], f["nominal/u"][()])
        np.testing.assert_array_equal(table[:-1, names.index("x_ref_px"):], f["nominal/x_ref"][()])
        np.testing.assert_array_equal(column["t"], f["nominal/t"][()])
    assert np.isnan(table[-1, names.index("u_ux"):]).all()  # nothing is held after t_N
    header = out.read_text()
    K = json.loads(re.search(r"^# K \(rows ux, uy; columns px, py, vx, vy\): (.*)$", header, re.M).group(1))
    np.testing.assert_array_equal(K, stored.loop.parameters["K"])
    assert "w(t) = u_k + K (x(t) - x_ref_k)" in header and "guarantee: certified" in header
    with h5py.File(result_file, "r") as f:  # the radius's line names the bound the file says is in use
        bound, statement = f["tube"].attrs["bound"], f["tube"].attrs["bound_statement"]
    assert f"bound: {bound} ({statement})" in re.search(r"^# r_P: (.*)$", header, re.M).group(1)


def test_npz_and_json_hold_the_same_arrays(result_file, tmp_path):
    stored = er.load_result(result_file)
    for fmt in ("npz", "json"):
        out = tmp_path / f"plan.{fmt}"
        assert _export(str(result_file), "-o", str(out), "--format", fmt).returncode == 0
        data = np.load(out) if fmt == "npz" else json.loads(out.read_text())
        for key, want in (("t", stored.plan.t), ("x", stored.plan.x), ("u", stored.plan.u),
                          ("x_ref", stored.plan.x_ref), ("K", stored.loop.parameters["K"]),
                          ("radius", stored.radius), ("metric", stored.contraction.metric)):
            np.testing.assert_array_equal(np.asarray(data[key]), want, err_msg=f"{fmt} {key}")
        assert str(data["status"]) == "solved" and list(data["input_names"]) == ["ux", "uy"]


def test_export_refuses_to_overwrite_and_a_failed_plan(result_file, tmp_path):
    out = tmp_path / "plan.csv"
    out.write_text("mine")
    done = _export(str(result_file), "-o", str(out))
    assert done.returncode == 2 and "--overwrite" in done.stderr and out.read_text() == "mine"
    bad = _export(str(result_file), "-o", str(tmp_path / "x.txt"), "--format", "xlsx")
    assert bad.returncode == 2 and "csv, npz, json" in bad.stderr and not (tmp_path / "x.txt").exists()
    failed = dataclasses.replace(er.load_result(result_file), status="failed", status_reason="no convergence")
    failed.save(tmp_path / "failed.h5")
    refused = _export(str(tmp_path / "failed.h5"), "-o", str(tmp_path / "f.csv"))
    assert refused.returncode == 2 and "--force" in refused.stderr and not (tmp_path / "f.csv").exists()
    forced = _export(str(tmp_path / "failed.h5"), "-o", str(tmp_path / "f.csv"), "--force")
    assert forced.returncode == 0 and "status failed; guarantee: none" in (tmp_path / "f.csv").read_text()


def test_the_tracking_law_of_a_nonlinear_loop_is_written_out(stored_paper, tmp_path):
    from erosion_cli.report.export import gain, tracking_law

    r = stored_paper["unicycle"]
    assert gain(r) is None
    law = tracking_law(r)
    for key in ("kx", "ky", "ktheta"):
        assert f"{r.loop.parameters[key]:g}" in law


def test_the_readme_x_ref_example_is_the_solved_one():
    """docs/cli.md quotes x_ref_0 of the minimal scenario of docs/scenario.md: it is what solve gives."""
    text = (ROOT / "docs" / "cli.md").read_text()
    quoted = re.search(r"`x_ref_0 = \(([^)]*)\)`", text[text.index("## Running the plan"):]).group(1)
    numbers = [float(v.replace("−", "-")) for v in quoted.split(",")]
    text = (ROOT / "docs" / "scenario.md").read_text()
    data = yaml.safe_load(re.search(r"```yaml\n(.*?)```", text[text.index("## Scenario files"):], re.S).group(1))
    result = er.solve(data)
    np.testing.assert_allclose(result.plan.x_ref[0], numbers, atol=0.006)
    np.testing.assert_allclose(result.plan.x[0], 0.0, atol=1e-9)
