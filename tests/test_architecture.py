"""The folder contract of docs/architecture.md: folders in layer order, no cycle, no schema in the numerics."""

from __future__ import annotations

import ast
import re

from .conftest import ROOT

PACKAGE = ROOT / "erosion_cli"

#: The package's folders in layer order. Modules at the top of the package: the base ones come first,
#: ``api`` sits above the folders, ``cli/`` uses it, and the entry points are last.
BASE = {"errors", "display"}
ENTRY = {"__init__", "__main__"}
ORDER = ["base", "model", "geometry", "tube", "ocp", "simulate", "io", "scenario", "pipeline", "report", "api", "cli",
         "entry"]
#: Folders that hold numerics: none of them may reach the schema, directly or not.
NUMERICS = ("model", "geometry", "tube", "ocp", "simulate")


def _folder(module: str) -> str:
    """The layer of a module named ``folder.name`` (or ``name`` at the top of the package)."""
    folder, _, name = module.rpartition(".")
    if folder:
        return folder
    return "base" if name in BASE else "entry" if name in ENTRY else "api" if name == "api" else "?"


def _layer(module: str) -> int:
    return ORDER.index(_folder(module))


def _is_type_checking(node: ast.If) -> bool:
    return isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING"


def _resolve(importer: str, level: int, target: str | None) -> list[str]:
    """Package-relative names an import may refer to (a module, or a package whose names are modules)."""
    parts = importer.split(".")[:-1]  # the importer's package, relative to erosion_cli
    base = parts[:len(parts) - (level - 1)] if level > 1 else parts
    return [".".join([*base, *(target.split(".") if target else [])])]


def _imports(source: str, importer: str = "x") -> set[str]:
    """Package modules imported at run time by ``importer`` (``folder.name``), anywhere in the file."""
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.ImportFrom) and node.level >= 1:
            (where,) = _resolve(importer, node.level, node.module)
            for alias in node.names:  # `from .pkg import module` names a module; `from .module import f` does not
                found.add(f"{where}.{alias.name}".lstrip("."))
            found.add(where)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(ast.parse(source))
    return found


def _modules() -> dict[str, object]:
    """Every module of the package as ``folder.name`` (``name`` at the top), with its path."""
    out = {}
    for p in PACKAGE.rglob("*.py"):
        rel = p.relative_to(PACKAGE).with_suffix("")
        if rel.name == "__init__" and len(rel.parts) > 1:
            continue  # a folder's docstring
        out[".".join(rel.parts)] = p
    return out


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    return {m: _imports(p.read_text(), m) & set(modules) - {m} for m, p in modules.items()}


def test_every_module_has_a_layer_and_a_line_in_the_architecture_note():
    note = (ROOT / "docs" / "architecture.md").read_text()
    for module in _graph():
        assert _folder(module) in ORDER, f"{module} is in no folder of the contract"
        path = module.replace(".", "/") + ".py"
        assert re.search(rf"`{re.escape(path)}`", note), f"docs/architecture.md does not describe {path}"


def test_every_folder_says_what_it_holds():
    for folder in ORDER:
        if folder in ("base", "api", "entry"):
            continue
        init = PACKAGE / folder / "__init__.py"
        assert ast.get_docstring(ast.parse(init.read_text())), f"{folder}/__init__.py has no docstring"
        assert f"`{folder}/`" in (ROOT / "docs" / "architecture.md").read_text(), f"docs/architecture.md: {folder}/"


def test_imports_go_only_to_the_same_or_an_earlier_folder():
    bad = [f"{m} ({_folder(m)}) imports {d} ({_folder(d)})"
           for m, deps in _graph().items() for d in deps if _layer(d) > _layer(m)]
    assert not bad, "\n".join(bad)


def test_the_numerics_never_see_the_schema():
    graph = _graph()
    for module in (m for m in graph if _folder(m) in NUMERICS):
        seen, todo = set(), [module]
        while todo:  # everything the module imports, directly or not
            for d in graph[todo.pop()] - seen:
                seen.add(d)
                todo.append(d)
        assert not {d for d in seen if _folder(d) == "scenario"}, f"{module} reaches the schema: {sorted(seen)}"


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
    assert _cycles({"model.models": {"scenario.schema"}, "scenario.schema": {"errors", "model.models"},
                    "errors": set()}) == [["model.models", "scenario.schema", "model.models"]]
    found = _imports("from ..scenario import schema\nfrom .radius import x\nif TYPE_CHECKING:\n"
                     "    from ..ocp.solver import Plan\nfrom .. import errors\n", "tube.contraction")
    assert {"scenario.schema", "tube.radius", "errors"} <= found and "ocp.solver" not in found
    assert _layer("scenario.schema") > _layer("ocp.solver") > _layer("errors")
    assert _layer("cli.app") > _layer("api") > _layer("report.figures")


#: The size rules of docs/architecture.md (issue 24): a module is read in one sitting, a function on one screen.
MODULE_LINES, FUNCTION_LINES = 600, 60


def _long_functions(source: str) -> list[tuple[str, int]]:
    """(name, lines from the def line to the last line) of every function over FUNCTION_LINES, nested included."""
    return [(node.name, node.end_lineno - node.lineno + 1) for node in ast.walk(ast.parse(source))
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
            and node.end_lineno - node.lineno + 1 > FUNCTION_LINES]


def test_no_module_is_over_600_lines_and_no_function_over_60():
    paths = sorted(PACKAGE.rglob("*.py"))
    big = {p.relative_to(PACKAGE).as_posix(): n for p in paths if (n := len(p.read_text().splitlines())) > MODULE_LINES}
    long = {f"{p.relative_to(PACKAGE).as_posix()}:{name}": n for p in paths for name, n in _long_functions(p.read_text())}
    assert len(paths) > 60 and not big and not long, (big, long)


def test_the_size_rule_counts_from_the_def_line_to_the_last():
    body = "".join(f"    x{i} = {i}\n" for i in range(FUNCTION_LINES - 1))
    assert _long_functions(f"def fits():\n{body}") == []
    assert _long_functions(f"def over():\n{body}    return 0\n") == [("over", FUNCTION_LINES + 1)]


def test_no_folder_shadows_a_public_name():
    """Importing a folder sets it as an attribute of the package: a folder named like a public name
    (``er.validate``) would replace the function once anything imported the folder."""
    import importlib

    import erosion_cli

    folders = [f for f in ORDER if (PACKAGE / f / "__init__.py").exists()]
    for folder in folders:
        importlib.import_module(f"erosion_cli.{folder}")
    assert not set(folders) & set(erosion_cli.__all__)
    assert callable(erosion_cli.validate) and erosion_cli.validate is importlib.import_module("erosion_cli.api").validate
