"""One home for every sentence the user reads (report/wording.py), its confidence level from stats.CONFIDENCE."""

from __future__ import annotations

import ast
import importlib.util
import math
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

from erosion_cli.pipeline.tightening import Guarantee
from erosion_cli.report import wording
from erosion_cli.simulate import stats

from .conftest import ROOT

HOME = "erosion_cli/report/wording.py"
#: Words of the home's sentences: the confidence level, how a rate was obtained, what a plan is guaranteed.
PHRASES = ("95 %", "95%", "certified over the region", "certified along the plan", "ESTIMATE from sampling",
           "declared, not checked", "certified (LMI)", "certified by LMI", "P(collision over [0, T])",
           "Clopper-Pearson upper bound", "confirmed at", "CI of the mean")
#: Files below report/ (which may not import it) or owned by other work, that still hold such words, with the
#: phrases they hold. The words stored in the result file (the rate's kind, the validation's notes) are written
#: by the layer that writes them; the others are to move. An entry that no longer holds its phrase fails too.
ELSEWHERE = {
    "erosion_cli/tube/contraction.py": {"certified over the region", "certified along the plan"},
    "erosion_cli/simulate/stats.py": {"95 %", "confirmed at"},
    "erosion_cli/simulate/validation_data.py": {"95 %"},
    "erosion_cli/simulate/receding_data.py": {"95 %"},
    "erosion_cli/pipeline/receding.py": {"95 %", "Clopper-Pearson upper bound"},
    "erosion_cli/pipeline/solving.py": {"certified along the plan"},
    "erosion_cli/cli/app.py": {"95 %"},
    "bench/bounds.py": {"95 %"},
    "bench/corpus.py": {"95 %"},
}


def _strings(source: str) -> list[str]:
    """Every string literal of a module (f-string parts included) that is not a docstring."""
    tree = ast.parse(source)
    docstrings = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                docstrings.add(id(first.value))
    return [node.value for node in ast.walk(tree)
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docstrings]


def _phrases_by_file() -> dict[str, set[str]]:
    files = [*ROOT.glob("erosion_cli/**/*.py"), *ROOT.glob("bench/**/*.py"), *ROOT.glob("scripts/**/*.py")]
    found = {}
    for path in files:
        held = {p for s in _strings(path.read_text()) for p in PHRASES if p in s}
        if held:
            found[path.relative_to(ROOT).as_posix()] = held
    return found


def test_the_scan_sees_string_literals_and_skips_docstrings():
    source = '"""95 % in a docstring."""\nx = f"at {1} 95 %"\ndef f():\n    """certified by LMI"""\n    return "y"\n'
    assert _strings(source) == ["at ", " 95 %", "y"]


def test_every_sentence_has_one_home():
    found = _phrases_by_file()
    assert HOME in found, "the scan finds the home's own sentences"
    strays = {path: held - ELSEWHERE.get(path, set()) for path, held in found.items() if path != HOME}
    strays = {path: sorted(held) for path, held in strays.items() if held}
    assert not strays, f"sentences outside {HOME}: {strays}"
    stale = {path: sorted(held - found.get(path, set())) for path, held in ELSEWHERE.items()}
    stale = {path: held for path, held in stale.items() if held}
    assert not stale, f"ELSEWHERE lists words a file no longer holds: {stale}"


def _count(count: int, paths: int, delta: float) -> stats.BinomialSummary:
    return stats.BinomialSummary.of(count, paths, delta)


def _validation(count: int, paths: int, delta: float) -> SimpleNamespace:
    s = _count(count, paths, delta)
    return SimpleNamespace(collisions=s, applied=s, tube_exits=s, paths=paths)


def _sentences(delta: float = 1e-3) -> list[str]:
    """One of each sentence that states the confidence level."""
    confirmed, open_ = _count(0, 5000, delta), _count(3, 1000, delta)
    v = _validation(0, 5000, delta)
    return [wording.level(), wording.verdict_words(stats.CONFIRMED), wording.verdict_words(stats.VIOLATED),
            wording.verdict_kind(), wording.upper_bound_text(confirmed, 3), wording.mean_interval_text(1.0, 2.0, 4),
            wording.bounds_text(confirmed), wording.verdict_line("collision", confirmed, delta, ""),
            wording.verdict_line("collision", open_, delta, ""), wording.collision_text(v, True),
            wording.collision_text(v, False), wording.applied_exits_text(v, 0, 200, True),
            wording.applied_exits_text(v, 0, 200, False), wording.compare_table([], delta)]


def test_the_sentences_state_the_level_of_stats():
    assert stats.CONFIDENCE == 0.95 and wording.level() == "95 %"
    assert all("95 %" in s for s in _sentences())


def test_the_sentences_follow_the_confidence_level_when_it_changes(monkeypatch):
    monkeypatch.setattr(stats, "CONFIDENCE", 0.99)
    sentences = _sentences()
    assert all("99 %" in s for s in sentences), [s for s in sentences if "99 %" not in s]
    assert not [s for s in sentences if "95 %" in s]
    # The pair of one-sided bounds at 99 % is a 98 % two-sided interval.
    assert "[L, U] is a 98 % two-sided interval" in wording.bounds_text(_count(0, 5000, 1e-3))


def test_the_reproduce_table_follows_the_confidence_level(monkeypatch):
    spec = importlib.util.spec_from_file_location("reproduce", ROOT / "bench" / "reproduce.py")
    reproduce = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "reproduce", reproduce)  # its dataclass looks itself up there
    spec.loader.exec_module(reproduce)
    assert "95 % CP upper bound" in reproduce.header()
    monkeypatch.setattr(stats, "CONFIDENCE", 0.99)
    assert "99 % CP upper bound" in reproduce.header() and "mean stochastic cost [99 % CI]" in reproduce.header()


def test_a_normal_band_is_labelled_with_its_own_level():
    """The running cost's band of ± 1.96 standard errors is a 95 % band; ± 2.576 a 99 % one (normal quantiles)."""
    assert wording.normal_band_text(1.96).startswith("95 % CI of the mean (± 1.96 std/")
    assert wording.normal_band_text(2.576).startswith("99 % CI of the mean (± 2.576 std/")


@pytest.mark.parametrize("method, along, words, short", [
    ("lmi", False, "certified (LMI)", "c certified"),
    ("interval", False, "certified over the region (interval branch and bound)", "c certified over the region"),
    ("interval", True, "certified along the plan's tube (interval branch and bound)", "c certified along the plan"),
    ("sampled", False, "ESTIMATE from sampling, not certified", "c: sampled ESTIMATE, not certified"),
    ("declared", False, "declared, not checked", "c declared, not checked"),
])
def test_the_rate_words_call_only_a_certificate_certified(method, along, words, short):
    c = SimpleNamespace(rate=-0.5, method=method, certified=method in ("lmi", "interval"),
                        details={"rate_basis": "along the plan"} if along else {})
    assert wording.rate_words(method, along) == words
    assert wording.rate_text(c) == f"contraction rate c = -0.5 1/s, {words}"
    assert wording.rate_short(c) == short
    assert ("ESTIMATE" in words) == (method == "sampled") and words.startswith("certified") == (method in ("lmi", "interval"))
    if method == "lmi":  # an LMI rate that is not certified (a file that says so) is not called certified
        assert "certified" not in wording.rate_text(SimpleNamespace(rate=-0.5, method="lmi", certified=False, details={}))


@pytest.mark.parametrize("guarantee, words", [
    (Guarantee("none"), "none"),
    (Guarantee("horizon", bound="theorem1", rate="lmi"), "P(collision over [0, T]) <= delta (certified, theorem1 bound)"),
    (Guarantee("horizon", bound="theorem1", rate="interval"),
     "P(collision over [0, T]) <= delta (rate certified over the region, theorem1 bound)"),
    (Guarantee("horizon", bound="theorem1", rate="sampled"),
     "P(collision over [0, T]) <= delta (conditional on the sampled contraction rate, theorem1 bound)"),
    (Guarantee("horizon", bound="gaussian", grid=400),
     "P(collision over [0, T]) <= delta (certified, gaussian bound: exact covariance, M = 400 intervals)"),
    (Guarantee("horizon", bound="gaussian", gain="synthesized", share=0.4321),
     "P(collision over [0, T]) <= delta (certified, gaussian bound); gain synthesized at the given gain's input "
     "share 0.432"),
    (Guarantee("horizon", bound="theorem1", gain="compare_with"),
     "P(collision over [0, T]) <= delta (certified, theorem1 bound); the compare_with gain"),
    (Guarantee("nodes", nodes=101), "P(collision at a node) <= delta by Boole over the 101 nodes; nothing between nodes"),
    (Guarantee("unsound"), "none: the metric's rate does not hold in the Euclidean norm (docs/theory.md §3.5)"),
    (Guarantee("not applicable", reason="needs a linear loop"), "not applicable: needs a linear loop"),
    (Guarantee("unverified", reason="failed"), "none: no verified plan (failed)"),
])
def test_a_rules_guarantee_in_words(guarantee, words):
    assert wording.guarantee_words(guarantee) == words


def test_the_figure_sentences_count_what_they_say():
    """Counts and bounds in the legends are the validation's: the Clopper–Pearson upper bound of 0 in 5000."""
    v = _validation(0, 5000, 1e-3)
    bound = stats.cp_upper(0, 5000)
    assert math.isclose(bound, 1 - 0.05 ** (1 / 5000), rel_tol=1e-9)
    assert wording.collision_text(v, True) == f"0 collisions in 5000 paths (95 % upper bound {bound:.2g}, Monte Carlo)"
    assert wording.exits_text(v, 1e-3) == "0 of 5000 paths leave the tube (δ allows 5)"
    old = SimpleNamespace(applied=None, paths=5000)
    assert wording.applied_exits_text(old, 3, 200, False) == "3 of the 200 stored sample paths leave a limit"


def test_the_home_is_one_module_under_the_limit():
    assert len(Path(ROOT / HOME).read_text().splitlines()) <= 600
