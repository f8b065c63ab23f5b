"""report/ in modules under 600 lines, and its functions (with api.plot and tube_report's) under 60 (issue 24)."""

from __future__ import annotations

import ast

from .conftest import ROOT

PACKAGE = ROOT / "erosion_cli"


def _functions(path):
    """(name, lines from the def line to the last line) of every function of a module, nested ones included."""
    return [(node.name, node.end_lineno - node.lineno + 1) for node in ast.walk(ast.parse(path.read_text()))
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))]


def test_report_modules_are_under_600_lines():
    sizes = {p.name: len(p.read_text().splitlines()) for p in (PACKAGE / "report").glob("*.py")}
    assert len(sizes) >= 10 and not {n: s for n, s in sizes.items() if s > 600}, sizes


def test_report_functions_and_the_plot_api_are_under_60_lines():
    paths = [*(PACKAGE / "report").glob("*.py"), PACKAGE / "pipeline" / "tube_report.py"]
    long = {f"{p.name}:{name}": n for p in paths for name, n in _functions(p) if n > 60}
    long.update({f"api.py:{name}": n for name, n in _functions(PACKAGE / "api.py") if name == "plot" and n > 60})
    assert not long, long
    assert any(name == "plot" for name, _ in _functions(PACKAGE / "api.py"))
