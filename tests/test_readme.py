"""The README's Python block runs as written, and the API's objects hold what it says."""

from __future__ import annotations

import importlib
import re
import subprocess
import sys

import matplotlib.pyplot as plt
import numpy as np
import pytest
import yaml

import erosion_cli

from .conftest import ROOT


def _python_block() -> str:
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## From Python"):]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_the_readme_python_block_runs(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    block = _python_block().replace('"results/python_api.h5"', repr(str(tmp_path / "python_api.h5")))
    namespace: dict = {}
    exec(compile(block, "README.md", "exec"), namespace)  # the README's own code, not data read from a user
    result, validation, figures = namespace["result"], namespace["validation"], namespace["figures"]
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("solved ")
    assert out[1] == "(101,) (101, 6)"
    assert validation.paths == 2000 and validation.collisions.count == 0 and validation.verdict == "inconclusive"
    # Saved with its validation and read back the same.
    stored = erosion_cli.load_result(tmp_path / "python_api.h5")
    assert stored.validation.collisions == validation.collisions and stored.validation.cost == validation.cost
    np.testing.assert_array_equal(stored.plan.x, result.plan.x)
    assert set(figures) == {"scene", "snapshots", "tube", "cost"}
    for fig in figures.values():
        plt.close(fig)


def test_the_api_is_listed_and_loads_lazily():
    assert {"load_scenario", "solve", "load_result", "validate", "plot"} <= set(erosion_cli.__all__)
    assert set(erosion_cli.__all__) <= set(dir(erosion_cli))
    for name, module in erosion_cli._EXPORTS.items():  # each name is its defining module's object
        assert getattr(erosion_cli, name) is getattr(importlib.import_module(f"erosion_cli.{module}"), name)
    # ``import erosion_cli`` alone loads neither CasADi nor matplotlib (a fresh interpreter).
    probe = "import sys, erosion_cli; print(sorted({'casadi', 'matplotlib', 'h5py'} & set(sys.modules)))"
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True, cwd=ROOT)
    assert done.stdout.strip() == "[]"


def test_a_scenario_from_a_dict_text_or_file_is_the_same():
    path = ROOT / "scenarios" / "unicycle.yaml"
    from_file = erosion_cli.load_scenario(path)
    from_text = erosion_cli.load_scenario(path.read_text())
    from_dict = erosion_cli.load_scenario(yaml.safe_load(path.read_text()))
    assert from_file.model_dump() == from_text.model_dump() == from_dict.model_dump()
    assert from_file.source == str(path) and from_text.source == "<text>" and from_dict.source == "<dict>"


def test_overrides_merge_into_sections_and_are_validated():
    s = erosion_cli.load_scenario(ROOT / "scenarios" / "double_integrator_3d.yaml")
    changed = erosion_cli.with_overrides(s, horizon={"intervals": 50}, tube={"delta": 1e-4})
    assert changed.horizon.intervals == 50 and changed.horizon.T == s.horizon.T
    assert changed.tube.delta == 1e-4 and changed.tube.epsilon == s.tube.epsilon
    with pytest.raises(erosion_cli.InputError, match=r"overridden by with_overrides\(horizon=\.\.\.\)") as caught:
        erosion_cli.with_overrides(s, horizon={"intervals": -3})
    assert "horizon.intervals" in str(caught.value) and caught.value.line is None  # no line of a text never seen


def test_the_minimal_scenario_of_the_docs_solves_and_is_clear(tmp_path):
    text = (ROOT / "docs" / "scenario.md").read_text()
    section = text[text.index("## Scenario files"):]
    block = re.search(r"```yaml\n(.*?)```", section, re.S).group(1)
    result = erosion_cli.solve(yaml.safe_load(block))
    assert result.status == "solved" and result.guarantee == "certified"
    assert result.dense.min_clearance >= 0.0
    assert result.loop.state_names == ("px", "py", "vx", "vy")  # the names the scenario's comment gives
