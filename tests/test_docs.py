"""The repository stands on its own: every file it names exists, and docs/theory.md has its sections.

Three checks over the repository's text files (git's tracked and untracked-but-not-ignored
files, or the tree without hidden, cache and output folders when git is not available):

* every path under one of the repository's folders (``docs``, ``scenarios``, ``erosion_cli``,
  ``bench``, ``scripts``, ``tests``) names a file or folder that exists; ``{a,b}`` is expanded,
  ``<k>`` and ``{k}`` are placeholders that must match at least one file;
* every document name (``*.md``, ``*.tex``, ...) in the prose (Markdown, YAML and Makefile text,
  Python docstrings and comments) names a document of the repository, or an output of it;
* every ``docs/theory.md §N`` reference, and every ``§N`` inside docs/theory.md, names one of
  its section headings.

And the documents themselves: every relative link of README.md and docs/*.md resolves to a file
and, with ``#anchor``, to a heading of it; the README stays short and links every reference
document; the table of datasets of docs/result-file.md is the one generated from the code.
"""

from __future__ import annotations

import ast
import importlib.util
import io
import itertools
import re
import subprocess
import tokenize
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
THEORY = ROOT / "docs" / "theory.md"

#: The sections of docs/theory.md, in order.
SECTIONS = (
    "1. Problem and set erosion",
    "2. Tube radius",
    "3. Contraction rate and the metric",
    "4. Nonlinear closed loops",
    "5. Clearance between nodes",
    "6. Applied-input limits and the gain designed with the metric",
    "7. Initial guesses and infeasibility",
    "8. Monte-Carlo validation",
    "9. Sign conventions and labels",
    "10. What the figures show, and why they are faithful",
    "11. What `--json` and the file's attributes claim",
    "12. Per-agent tubes for swarms (`tube.split: agents`)",
    "13. The exact Gaussian tube of linear loops (`tube.bound`)",
    "14. Obstacles that move (`motion:`)",
    "15. Receding horizon (`erosion mpc`)",
    "16. Pairwise separations only where a pair can meet (screening)",
)

#: Folders that tools write into (git-ignored); a document named there is an output, not a source.
OUTPUTS = ("results/", "figures/", "bench/out/")

PATH = re.compile(r"(?<![\w./\-])(?:docs|scenarios|erosion_cli|bench|scripts|tests)/[\w./{},<>*\-]*")
DOCUMENT = re.compile(r"(?<![\w./\-])[\w./\-]*[\w\-]\.(?:md|rst|tex|txt|pdf)\b")
THEORY_REF = re.compile("docs" r"/theory\.md`?(?:'s)?\s+§(\d+(?:\.\d+)?)(?:–(\d+(?:\.\d+)?))?")
SECTION_REF = re.compile(r"§(\d+(?:\.\d+)?)(?:–(\d+(?:\.\d+)?))?")
HEADING = re.compile(r"^#{2,4} (\d+(?:\.\d+)?)[. ]", re.MULTILINE)
TEXT_SUFFIXES = {".md", ".py", ".yaml", ".yml", ".toml", ".cfg", ".txt", ".sh", ""}


def repository_files(root: Path = ROOT) -> list[Path]:
    """The repository's text files (relative paths), without .gitignore, which names patterns."""
    try:
        out = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"], cwd=root,
                             capture_output=True, text=True, check=True).stdout
        names = [Path(line) for line in out.splitlines() if line]
    except (OSError, subprocess.CalledProcessError):
        skip = {"__pycache__", "results", "figures", "out"}
        names = [p.relative_to(root) for p in root.rglob("*") if p.is_file()
                 and not any(part.startswith(".") or part in skip or part.endswith(".egg-info")
                             for part in p.relative_to(root).parts[:-1])]
    return sorted(p for p in names if p.suffix in TEXT_SUFFIXES and p.name != ".gitignore" and _is_text(root / p))


def _is_text(path: Path) -> bool:
    """A file that exists and reads as UTF-8 (the bad-input corpus holds a binary file on purpose)."""
    try:
        path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return False
    return True


def expand(token: str) -> list[str]:
    """The paths a token stands for: ``{a,b}`` expanded, placeholders (``{k}``, ``<k>``) as ``*``."""
    parts = re.split(r"(\{[^{}]*,[^{}]*\})", token)
    choices = [p[1:-1].split(",") if p.startswith("{") else [p] for p in parts]
    return [re.sub(r"\{[^{}]*\}|<[^<>]*>", "*", "".join(c)) for c in itertools.product(*choices)]


def clean(token: str) -> str:
    """A path token without trailing punctuation of the sentence around it."""
    while token and token[-1] in ".,;:" and token.count("{") == token.count("}"):
        token = token[:-1]
    return token


def missing_paths(text: str, root: Path = ROOT) -> list[str]:
    """Paths under the repository's folders that a text names and that do not exist in ``root``.

    Output folders (:data:`OUTPUTS`) may be named without existing.
    """
    missing = []
    for match in PATH.finditer(text):
        token = clean(match.group(0))
        if token.startswith(OUTPUTS):
            continue
        for path in expand(token):
            found = any(root.glob(path)) if "*" in path else (root / path).exists()
            if not found:
                missing.append(path)
    return missing


def prose(path: Path, text: str) -> str:
    """The prose of a file: all of it, or a Python file's docstrings and comments."""
    if path.suffix != ".py":
        return text
    pieces = [tok.string for tok in tokenize.generate_tokens(io.StringIO(text).readline)
              if tok.type == tokenize.COMMENT]
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            doc = ast.get_docstring(node, clean=False)
            if doc:
                pieces.append(doc)
    return "\n".join(pieces)


def missing_documents(text: str, documents: set[str], root: Path = ROOT) -> list[str]:
    """Document names in a text that are neither a file of ``root`` nor an output.

    A name with a folder must exist from the root (or lie in an output folder); a bare name must
    be the name of one of ``documents``.
    """
    missing = []
    for match in DOCUMENT.finditer(text):
        name = match.group(0)
        if "/" in name:
            if not name.startswith(OUTPUTS) and not (root / name).exists():
                missing.append(name)
        elif name not in documents:
            missing.append(name)
    return missing


def headings(text: str) -> set[str]:
    """Numbers of the numbered section headings (``## 3.`` and ``### 3.2``) of a Markdown text."""
    return set(HEADING.findall(text))


def unresolved_references(text: str, pattern: re.Pattern, known: set[str]) -> list[str]:
    """Section numbers (and range ends) that a text refers to with ``pattern`` but that are not ``known``."""
    return [n for m in pattern.finditer(text) for n in m.groups() if n and n not in known]


FENCE = re.compile(r"^```.*?^```", re.MULTILINE | re.DOTALL)
LINK = re.compile(r"!?\[[^\]]*\]\(([^()\s]+)\)")
MARKDOWN_HEADING = re.compile(r"^#{1,6} (.+?)\s*#*$", re.MULTILINE)

#: The reference documents of docs/ that the README links, each with a heading it must keep.
REFERENCE = {
    "cli.md": "Exit codes and messages",
    "scenario.md": "Scenario files",
    "result-file.md": "Datasets",
    "guarantees.md": "What is computed, and what is guaranteed",
    "results.md": "Performance",
    "cluster.md": "Monte Carlo on a cluster",
}
README_LINES = 250


def slug(heading: str) -> str:
    """The anchor GitHub gives a heading: lower case, punctuation dropped, spaces as hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def anchors(text: str) -> set[str]:
    """The anchors of a Markdown text's headings (outside code blocks), a repeated one also as ``-1``, ``-2``."""
    found: set[str] = set()
    counts: dict[str, int] = {}
    for heading in MARKDOWN_HEADING.findall(FENCE.sub("", text)):
        base = slug(heading)
        n = counts.get(base, 0)
        found.add(base if n == 0 else f"{base}-{n}")
        counts[base] = n + 1
    return found


def broken_links(document: Path, root: Path = ROOT) -> list[str]:
    """The relative links of a Markdown file (outside code blocks) whose file or ``#anchor`` does not exist."""
    text = (root / document).read_text(encoding="utf-8")
    broken = []
    for target in LINK.findall(FENCE.sub("", text)):
        if re.match(r"[a-z][a-z0-9+.\-]*:", target):  # https:, mailto:: not a file of the repository
            continue
        name, _, anchor = target.partition("#")
        path = (root / document).parent / name if name else root / document
        if not path.exists():
            broken.append(target)
        elif anchor and (path.suffix != ".md" or anchor not in anchors(path.read_text(encoding="utf-8"))):
            broken.append(target)
    return broken


FILES = repository_files()
DOCUMENTS = [Path("README.md"), *sorted(p for p in FILES if p.parent == Path("docs") and p.suffix == ".md")]


def test_the_scan_sees_the_repository():
    names = {str(p) for p in FILES}
    assert {"README.md", "docs/theory.md", "erosion_cli/tube/radius.py", "tests/test_docs.py"} <= names
    assert not any(name.startswith((".venv", ".git/")) for name in names)


def test_the_checks_catch_what_they_are_for(tmp_path):
    # A folder with one scenario and one document: names that exist pass, the others are reported.
    (tmp_path / "scenarios").mkdir()
    (tmp_path / "scenarios" / "swarm_2.yaml").write_text("")
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "guide.md").write_text("")
    folder = "scenarios"
    text = (f"see {folder}/swarm_<k>.yaml, {folder}/swarm_{{2,5}}.yaml and {folder}/swarm_2.yaml. "
            f"Also {folder}/ and docs" "/guide.md; not docs" "/gone.md.")
    assert missing_paths(text, tmp_path) == [f"{folder}/swarm_5.yaml", "docs" "/gone.md"]
    documents = {"guide.md"}
    prose_text = "read guide.md, docs" "/guide.md and results/report.md, not " "OTHER" ".md or docs" "/old.md"
    assert missing_documents(prose_text, documents, tmp_path) == ["OTHER" ".md", "docs" "/old.md"]
    assert unresolved_references("docs" "/theory.md §2 and docs" "/theory.md §3.3–3.9", THEORY_REF,
                                 {"2", "3.3"}) == ["3.9"]


def test_prose_of_python_is_docstrings_and_comments():
    source = '"""Module: a.md."""\nX = "b.md"  # c.md\ndef f():\n    """d.md"""\n'
    found = DOCUMENT.findall(prose(Path("m.py"), source))
    assert sorted(found) == ["a.md", "c.md", "d.md"]


def test_every_named_path_exists():
    missing = {str(p): missing_paths((ROOT / p).read_text(encoding="utf-8")) for p in FILES}
    assert {p: names for p, names in missing.items() if names} == {}


def test_every_named_document_is_in_the_repository():
    documents = {p.name for p in FILES if p.suffix in {".md", ".rst", ".tex", ".txt", ".pdf"}}
    missing = {str(p): missing_documents(prose(p, (ROOT / p).read_text(encoding="utf-8")), documents) for p in FILES}
    assert {p: names for p, names in missing.items() if names} == {}


def test_theory_has_its_sections_in_order():
    text = THEORY.read_text(encoding="utf-8")
    found = re.findall(r"^## (.+)$", text, re.MULTILINE)
    assert tuple(found) == SECTIONS


def test_every_reference_to_a_section_of_theory_exists():
    known = headings(THEORY.read_text(encoding="utf-8"))
    assert {"1", "3.5", "5.2", "7.2", "9"} <= known
    bad = {str(p): unresolved_references((ROOT / p).read_text(encoding="utf-8"), THEORY_REF, known) for p in FILES}
    assert {p: refs for p, refs in bad.items() if refs} == {}
    assert unresolved_references(THEORY.read_text(encoding="utf-8"), SECTION_REF, known) == []


def test_anchors_and_links_are_those_github_makes(tmp_path):
    assert slug("Per-agent tubes (`tube.split: agents`)") == "per-agent-tubes-tubesplit-agents"
    assert slug("13. The exact Gaussian tube (`tube.bound`)") == "13-the-exact-gaussian-tube-tubebound"
    assert anchors("# A\n## A\n```\n# not a heading\n```\n### B b\n") == {"a", "a-1", "b-b"}
    d = "docs"  # a folder of the example, not of the repository (the path check reads this file too)
    (tmp_path / d).mkdir()
    (tmp_path / d / "a.md").write_text("# Top\n## Part two\n")
    (tmp_path / "README.md").write_text(
        f"[ok]({d}/a.md#part-two) [ok](#intro) [ok](https://example.org/x#y) ![gone]({d}/b.png)\n"
        f"[bad anchor]({d}/a.md#part-three) [bad file]({d}/c.md)\n```\n[in code](nowhere.md)\n```\n# Intro\n")
    assert broken_links(Path("README.md"), tmp_path) == [f"{d}/b.png", f"{d}/a.md#part-three", f"{d}/c.md"]


def test_every_relative_link_of_the_documents_resolves():
    assert Path("docs/cli.md") in DOCUMENTS and Path("docs/theory.md") in DOCUMENTS
    bad = {str(p): broken_links(p) for p in DOCUMENTS}
    assert {p: links for p, links in bad.items() if links} == {}


def test_the_readme_is_short_and_links_every_reference_document():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(text.splitlines()) <= README_LINES
    assert {"Quick start", "Commands", "From Python"} <= {h for h in MARKDOWN_HEADING.findall(text)}
    linked = {target.partition("#")[0] for target in LINK.findall(FENCE.sub("", text))}
    for name, heading in REFERENCE.items():
        assert f"docs/{name}" in linked, f"the README does not link docs/{name}"
        assert slug(heading) in anchors((ROOT / "docs" / name).read_text(encoding="utf-8")), (name, heading)


def test_every_command_is_in_the_readme_table_and_the_cli_synopsis():
    import typer

    from erosion_cli.cli.app import app

    text = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    commands = set(typer.main.get_command(app).commands)
    assert {"check", "solve", "validate", "plot", "mpc"} <= commands
    assert set(re.findall(r"^\| `erosion (\w+)", readme, re.MULTILINE)) == commands
    for command in commands:
        assert re.search(rf"^erosion {command}\b", text, re.MULTILINE), f"docs/cli.md has no synopsis of {command}"


def test_every_option_of_every_command_is_in_the_cli_reference():
    import typer

    from erosion_cli.cli.app import app

    text = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
    root = typer.main.get_command(app)
    options = {(name, opt) for name, command in root.commands.items() for param in command.params
               for opt in param.opts if opt.startswith("--")}
    options |= {("erosion", opt) for param in root.params for opt in param.opts}
    assert ("solve", "--warm-start") in options and ("erosion", "--debug") in options
    missing = sorted((name, opt) for name, opt in options
                     if not re.search(rf"(?<![\w-]){re.escape(opt)}(?![\w-])", text))
    assert missing == []


def test_every_field_of_a_scenario_has_a_row_in_the_scenario_reference():
    from erosion_cli.scenario.schema import Scenario

    text = (ROOT / "docs" / "scenario.md").read_text(encoding="utf-8")
    first_cells = re.findall(r"^\| ([^|]+) \|", text, re.MULTILINE)
    named = {name.split(".")[0] for cell in first_cells for name in re.findall(r"`([\w.]+)`", cell)}
    assert {"model", "tube", "description"} <= named
    assert set(Scenario.model_fields) - named == set()


def test_every_group_the_writer_creates_has_a_row_in_the_result_file_reference():
    source = (ROOT / "erosion_cli" / "io" / "results.py").read_text(encoding="utf-8")
    groups = set(re.findall(r"create_group\(\"(\w+)\"", source))
    assert {"nominal", "tube", "validation", "receding"} <= groups
    text = (ROOT / "docs" / "result-file.md").read_text(encoding="utf-8")
    rows = text[text.index("## Groups and their attributes"):text.index("## Datasets")]
    # A group without a row of its own is named in its parent's (the per-agent details of /tube).
    missing = [g for g in sorted(groups) if not re.search(rf"^\| `/{g}[`/]", rows, re.MULTILINE) and f"`{g}`" not in rows]
    assert missing == []


def test_the_table_of_datasets_is_the_generated_one():
    spec = importlib.util.spec_from_file_location("result_file_doc", ROOT / "scripts" / "result_file_doc.py")
    generator = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(generator)
    from erosion_cli.io.file_format import DATASETS

    text = generator.DOCUMENT.read_text(encoding="utf-8")
    assert generator.replace_block(text, generator.dataset_table()) == text, "run `make docs`"
    table = text[text.index(generator.START):text.index(generator.END)]
    assert [f"/{path}" for path in DATASETS] == re.findall(r"^\| `([^`]+)` \|", table, re.MULTILINE)
    assert "\\|\\|v\\|\\|_P" in table  # the norm's bars are escaped, so the rows keep their four cells
    assert all(row.count(" | ") == 3 for row in table.splitlines()[1:] if row.startswith("| `"))
