"""The repository stands on its own: every file it names exists, and docs/theory.md has its sections.

Three checks over the repository's text files (git's tracked and untracked-but-not-ignored
files, or the tree without hidden, cache and output folders when git is not available):

* every path under one of the repository's folders (``docs``, ``scenarios``, ``erosion_cli``,
  ``bench``, ``tests``) names a file or folder that exists; ``{a,b}`` is expanded, ``<k>`` and
  ``{k}`` are placeholders that must match at least one file;
* every document name (``*.md``, ``*.tex``, ...) in the prose (Markdown, YAML and Makefile text,
  Python docstrings and comments) names a document of the repository, or an output of it;
* every ``docs/theory.md §N`` reference, and every ``§N`` inside docs/theory.md, names one of
  its section headings.
"""

from __future__ import annotations

import ast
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

PATH = re.compile(r"(?<![\w./\-])(?:docs|scenarios|erosion_cli|bench|tests)/[\w./{},<>*\-]*")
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


FILES = repository_files()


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
