"""The result file describes itself: units and descriptions, dimension scales, columns, provenance; older files still read."""

from __future__ import annotations

import ast
import hashlib
import importlib.metadata
import platform
import subprocess
import sys

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from erosion_cli import api
from erosion_cli.cli.app import app
from erosion_cli.io.file_format import DATASETS
from erosion_cli.io.results import RECORDED_PACKAGES, load_result
from erosion_cli.pipeline.validation import ValidationOptions, validate_file

from .conftest import ROOT

runner = CliRunner()
LISTER = ROOT / "scripts" / "list_datasets.py"
#: What the self-describing layout added to layout 1: stripped to make a file of the earlier layout.
NEW_ROOT = {"command_line", "scenario_sha256", "python_version", *(f"{p}_version" for p in RECORDED_PACKAGES)}
NEW_DATASET = {"units", "description", "columns", "DIMENSION_LIST", "REFERENCE_LIST", "DIMENSION_LABELS", "CLASS",
               "NAME"}


def datasets(f: h5py.File) -> list[str]:
    out: list[str] = []
    f.visititems(lambda name, obj: out.append(name) if isinstance(obj, h5py.Dataset) else None)
    return out


@pytest.fixture(scope="module")
def validated(tmp_path_factory):
    """The double-integrator template solved and validated through the CLI (with the process's argv set to match)."""
    folder = tmp_path_factory.mktemp("format")
    scenario, out = folder / "di.yaml", folder / "di.h5"
    assert runner.invoke(app, ["init", "-o", str(scenario)]).exit_code == 0
    for args in (["solve", str(scenario), "-o", str(out), "-q"], ["validate", str(out), "-n", "1000", "--workers", "1",
                                                                  "-q"]):
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(sys, "argv", ["erosion", *args])
            assert runner.invoke(app, args).exit_code == 0
    return scenario, out


def test_every_dataset_has_units_and_a_description(validated):
    _, out = validated
    with h5py.File(out, "r") as f:
        names = datasets(f)
        assert "validation/sample_paths" in names and "nominal/t_interval" in names
        for name in names:
            assert f[name].attrs["units"] and f[name].attrs["description"], name
        assert set(names) <= set(DATASETS)


def test_the_h5py_only_lister_passes_and_lists_every_dataset(validated):
    _, out = validated
    tree = ast.parse(LISTER.read_text())
    imported = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    imported |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert imported == {"__future__", "sys", "h5py"}  # h5py only: no erosion, no numpy
    done = subprocess.run([sys.executable, str(LISTER), str(out)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    with h5py.File(out, "r") as f:
        listed = [line.split()[0] for line in done.stdout.splitlines() if line.startswith("/")]
        assert listed == [f"/{name}" for name in datasets(f)]
    assert "[px m, py m, vx m/s, vy m/s]" in done.stdout


def test_the_lister_fails_on_a_dataset_without_units(validated, tmp_path):
    _, out = validated
    copy = tmp_path / "copy.h5"
    copy.write_bytes(out.read_bytes())
    with h5py.File(copy, "r+") as f:
        del f["tube/radius"].attrs["units"]
    done = subprocess.run([sys.executable, str(LISTER), str(copy)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 1 and "tube/radius" in done.stderr


def test_time_axes_carry_their_dimension_scales(validated):
    _, out = validated
    with h5py.File(out, "r") as f:
        t, t_interval = f["nominal/t"], f["nominal/t_interval"]
        assert t.is_scale and t_interval.is_scale
        np.testing.assert_array_equal(t_interval[()], t[()][:-1])
        for name in ("nominal/x", "tube/radius", "tube/erosion", "tube/input_erosion"):
            assert f[name].dims[0].label == "t" and f[name].dims[0][0] == t, name
            assert f[name].shape[0] == t.shape[0]
        for name in ("nominal/u", "nominal/x_ref"):
            assert f[name].dims[0][0] == t_interval and f[name].shape[0] == t_interval.shape[0], name
        paths, fine = f["validation/sample_paths"], f["validation/sample_t"]
        assert [d.label for d in paths.dims] == ["path", "t_fine", "state"]
        assert paths.dims[1][0] == fine and paths.shape[1] == fine.shape[0]
        names = [s.decode() if isinstance(s, bytes) else s for s in f["closed_loop"].attrs["state_names"]]
        for name in ("nominal/x", "nominal/x_ref", "validation/sample_paths", "validation/nominal_fine_x"):
            assert [c.decode() if isinstance(c, bytes) else c for c in f[name].attrs["columns"]] == names
        assert f["nominal/x"].attrs["units"] == "px m, py m, vx m/s, vy m/s"
        assert f["nominal/u"].attrs["units"] == "ux N, uy N"
        assert f["tube/erosion"].attrs["units"] == "m"


def test_root_records_the_versions_the_command_and_the_scenario_hash(validated):
    scenario, out = validated
    with h5py.File(out, "r") as f:
        a = f.attrs
        text = f["scenario"][()].decode()
        assert a["scenario_sha256"] == hashlib.sha256(scenario.read_bytes()).hexdigest()
        assert a["scenario_sha256"] == hashlib.sha256(text.encode()).hexdigest()
        assert a["python_version"] == platform.python_version()
        for package in ("numpy", "scipy", "casadi", "h5py", "cvxpy"):
            assert a[f"{package}_version"] == importlib.metadata.version(package)
        assert a["command_line"] == f"erosion solve {scenario} -o {out} -q"
        assert f["validation"].attrs["command_line"] == f"erosion validate {out} -n 1000 --workers 1 -q"
        assert f["validation"].attrs["numpy_version"] == importlib.metadata.version("numpy")


def test_command_line_reads_back_and_the_api_says_so(validated, tmp_path):
    _, out = validated
    stored = load_result(out)
    with h5py.File(out, "r") as f:
        assert stored.command_line == f.attrs["command_line"]
        assert stored.validation.command_line == f["validation"].attrs["command_line"]
    again = stored.save(tmp_path / "api.h5")
    with h5py.File(again.path, "r") as f:
        assert f.attrs["command_line"] == stored.command_line  # what solved it, kept through a re-save
    fresh = api.solve(api.load_scenario(ROOT / "erosion_cli" / "scenario" / "templates" / "linear.yaml")).save(tmp_path / "l.h5")
    with h5py.File(fresh.path, "r") as f:
        assert f.attrs["command_line"] == "python api"
        assert f["nominal/x"].attrs["units"].startswith("model units (px, py, vx, vy")  # a linear model declares none
        assert "model units" in f["tube/erosion"].attrs["units"]


def strip_to_first_layout(source, target) -> None:
    """Copy a result file without what the self-describing layout added (attributes, t_interval, dimension scales)."""
    with h5py.File(source, "r") as src, h5py.File(target, "w") as dst:
        for key, value in src.attrs.items():
            if key not in NEW_ROOT:
                dst.attrs[key] = value

        def copy(name, obj):
            if name == "nominal/t_interval":
                return
            if isinstance(obj, h5py.Group):
                g = dst.require_group(name)
            else:
                g = dst.create_dataset(name, data=obj[()], dtype=obj.dtype)
            for key, value in obj.attrs.items():
                if key not in NEW_DATASET and not (isinstance(obj, h5py.Group) and name == "validation"
                                                   and key in NEW_ROOT):
                    g.attrs[key] = value

        src.visititems(copy)


def test_files_of_the_first_layout_still_read_and_validate(validated, tmp_path):
    _, out = validated
    old = tmp_path / "old.h5"
    strip_to_first_layout(out, old)
    with h5py.File(old, "r") as f:
        assert "command_line" not in f.attrs and "units" not in f["nominal/x"].attrs
        assert "nominal/t_interval" not in f and not f["nominal/t"].is_scale
    before, now = load_result(old), load_result(out)
    assert before.command_line == "unknown" and before.validation.command_line == "unknown"
    for key in ("t", "x", "u", "x_ref"):
        np.testing.assert_array_equal(getattr(before.plan, key), getattr(now.plan, key))
    assert before.validation.collisions == now.validation.collisions
    # Validating it again annotates what the old file has (it keeps its layout: no t_interval is invented).
    validate_file(old, ValidationOptions(paths=1000, workers=1, overwrite=True))
    done = subprocess.run([sys.executable, str(LISTER), str(old)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    with h5py.File(old, "r") as f:
        assert "nominal/t_interval" not in f and f["nominal/x"].dims[0][0] == f["nominal/t"]
        assert len(f["nominal/u"].dims[0]) == 0
