"""Property-based: mutated scenario files never crash `check` or `solve`.

Each mutation deletes a key, swaps a type, sets a number to NaN, a negative,
huge or zero value, or shrinks or grows a list. The commands must then either
succeed or exit 2 (bad input) or 3 (failed solve) with a message on stderr and
no traceback, and never leave a partial file behind.
"""

from __future__ import annotations

import copy
import math

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from erosion_cli.cli.app import app

from .conftest import scenario_dict, with_paper_box

runner = CliRunner()


def _paths(node, prefix=()):
    """Every (path, value) in a nested dict/list document."""
    yield prefix, node
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, prefix + (i,))


def _small(name: str) -> dict:
    data = scenario_dict(name)
    data["horizon"]["intervals"] = 20
    if data["tube"]["rate"].get("region", {}).get("reference_error") == "auto":
        with_paper_box(data)  # on 20 intervals auto finds no box; these tests mutate other fields
    if data["tube"]["rate"]["method"] in ("sampled", "interval"):
        data["tube"]["rate"]["samples"] = 500
    if data["tube"]["rate"]["method"] == "interval":
        data["tube"]["rate"]["max_boxes"] = 20_000
    data["solver"] = {"max_iter": 60}
    return data


BASES = {"di": _small("double_integrator_3d.yaml"), "uni": _small("unicycle.yaml")}
REPLACEMENTS = [math.nan, math.inf, -1.0, 0.0, 1e12, -1e12, "text", None, [], {}, True]


@st.composite
def mutated(draw):
    base = draw(st.sampled_from(sorted(BASES)))
    data = copy.deepcopy(BASES[base])
    paths = [p for p, _ in _paths(data) if p]
    path = draw(st.sampled_from(paths))
    parent = data
    for key in path[:-1]:
        parent = parent[key]
    last = path[-1]
    value = parent[last]
    kind = draw(st.sampled_from(["delete", "replace", "shrink", "grow"]))
    if kind == "delete":
        del parent[last]
    elif kind == "replace":
        parent[last] = draw(st.sampled_from(REPLACEMENTS))
    elif kind == "shrink" and isinstance(value, list) and value:
        parent[last] = value[:-1]
    elif kind == "grow" and isinstance(value, list):
        parent[last] = value + [value[-1] if value else 0.0]
    else:
        parent[last] = draw(st.sampled_from(REPLACEMENTS))
    return data


def _assert_clean(result, allowed):
    assert result.exit_code in allowed, (result.exit_code, result.output)
    assert "Traceback" not in result.output
    if result.exit_code != 0:
        assert result.stderr.strip(), "an error needs a message"


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=mutated())
def test_check_never_crashes(tmp_path, data):
    path = tmp_path / "mutant.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    _assert_clean(runner.invoke(app, ["check", str(path)]), {0, 2})


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=mutated())
def test_solve_never_crashes_or_leaves_partial_files(tmp_path, data):
    folder = tmp_path / "out"
    folder.mkdir(exist_ok=True)
    for leftover in folder.iterdir():
        leftover.unlink()
    path = tmp_path / "mutant.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    intervals = data.get("horizon", {}).get("intervals") if isinstance(data.get("horizon"), dict) else None
    if isinstance(intervals, (int, float)) and not isinstance(intervals, bool) and intervals > 200:
        return  # a valid but huge grid: not what this test is about
    out = folder / "r.h5"
    result = runner.invoke(app, ["solve", str(path), "-o", str(out)])
    _assert_clean(result, {0, 2, 3})
    names = sorted(p.name for p in folder.iterdir())
    if result.exit_code in (0, 3):
        assert names == ["r.h5"]
    else:
        assert names == []
