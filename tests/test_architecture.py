"""The import rule of docs/architecture.md: layers in order, no cycle, no schema in the numerics."""

from __future__ import annotations

import ast
import re

from .conftest import ROOT

PACKAGE = ROOT / "erosion_cli"
LAYERS = {
    "numerics": {"errors", "expressions", "models", "integrate", "geometry", "region", "sdp", "interval", "certify",
                 "contraction", "synthesis", "tube", "gaussian_tube", "cost", "ocp_problem", "stagewise", "transcription",
                 "clearance", "screening", "premises", "acceptance", "planner", "initial_guess", "ocp", "decomposition",
                 "diagnose", "gaps", "bridge",
                 "montecarlo", "stats", "validation_data", "outlines", "agents", "plan_rate", "auto_region",
                 "law_bounds", "workers", "display", "motion", "receding_data"},
    "files": {"file_lock", "file_format", "results", "figure_data"},
    "schema": {"scenario", "schema_errors"},
    "builders": {"problem", "solving"},
    "commands": {"check", "compare", "tightening", "tube_report", "validation", "cluster", "plots", "report", "export",
                 "progress", "json_report", "templates", "receding", "animation"},
    "front ends": {"api", "cli", "__init__", "__main__"},
}
ORDER = list(LAYERS)


def _layer(module: str) -> int:
    return next(i for i, name in enumerate(ORDER) if module in LAYERS[name])


def _is_type_checking(node: ast.If) -> bool:
    return isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING"


def _imports(source: str) -> set[str]:
    """Sibling modules imported at run time (``from .x import …`` and ``from . import x``), anywhere in the file."""
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            if node.module:
                found.add(node.module.split(".")[0])
            else:
                found.update(alias.name for alias in node.names)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(ast.parse(source))
    return found


def _graph() -> dict[str, set[str]]:
    modules = {p.stem: p for p in PACKAGE.glob("*.py")}
    return {m: _imports(p.read_text()) & set(modules) for m, p in modules.items()}


def test_every_module_has_a_layer_and_a_line_in_the_architecture_note():
    note = (ROOT / "docs" / "architecture.md").read_text()
    for module in _graph():
        assert any(module in members for members in LAYERS.values()), f"{module}.py has no layer in this test"
        assert re.search(rf"`{re.escape(module)}\.py`", note), f"docs/architecture.md does not describe {module}.py"


def test_imports_go_only_to_the_same_or_an_earlier_layer():
    bad = [f"{m} ({ORDER[_layer(m)]}) imports {d} ({ORDER[_layer(d)]})"
           for m, deps in _graph().items() for d in deps if _layer(d) > _layer(m)]
    assert not bad, "\n".join(bad)


def test_the_numerics_never_see_the_schema():
    graph = _graph()
    for module in ("ocp", "montecarlo", "contraction", "tube", "geometry"):
        seen, todo = set(), [module]
        while todo:  # everything the module imports, directly or not
            for d in graph[todo.pop()] - seen:
                seen.add(d)
                todo.append(d)
        assert not seen & LAYERS["schema"], f"{module} reaches the schema through {sorted(seen)}"


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The import cycles a depth-first walk of ``graph`` meets, each as the chain of modules that closes it."""
    state: dict[str, str] = {}
    cycles: list[list[str]] = []

    def walk(m: str, stack: list[str]) -> None:
        state[m] = "open"
        stack.append(m)
        for d in sorted(graph[m]):
            if state.get(d) == "open":
                cycles.append(stack[stack.index(d):] + [d])
            elif d not in state:
                walk(d, stack)
        stack.pop()
        state[m] = "done"

    for m in sorted(graph):
        if m not in state:
            walk(m, [])
    return cycles


def test_there_is_no_import_cycle():
    cycles = _cycles(_graph())
    assert not cycles, cycles


def test_the_checker_sees_a_cycle_and_a_layer_breach():
    """The rule's checks are not vacuous: a planted cycle, a planted breach and a type-only import are told apart."""
    assert _cycles({"models": {"scenario"}, "scenario": {"errors", "models"}, "errors": set()}) \
        == [["models", "scenario", "models"]]
    assert _imports("from . import scenario\nfrom .tube import x\nif TYPE_CHECKING:\n    from .ocp import Plan\n") \
        == {"scenario", "tube"}
    assert _layer("scenario") > _layer("ocp")


def test_no_function_is_longer_than_80_lines():
    long = []
    for path in sorted(PACKAGE.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.end_lineno - node.lineno >= 80:
                long.append(f"{path.name}:{node.lineno} {node.name} ({node.end_lineno - node.lineno + 1} lines)")
    assert not long, long
