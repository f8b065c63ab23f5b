"""Reproduce the paper's two case studies, and the cases beyond it, end to end (``make reproduce``).

For the 3-D double integrator and the unicycle (the paper's), and the double
integrator with a synthesized gain and applied-input limits, the unicycle
written as an expression model and the kinematic car (beyond it), this solves the scenario,
validates the plan by Monte Carlo and draws the figures, each step through the
``erosion`` command line, then prints one markdown table read back from the
result files and writes it to ``results/reproduce.md``.

Usage::

    python bench/reproduce.py [--paths N] [--paper-only] [--workers W] [--docs]
    python bench/reproduce.py --ci

With ``--docs`` the figures docs/results.md shows (``docs/figures/<case>_<figure>.png``)
are replaced by the ones just drawn, so that they come from this run.

With ``--ci`` (``make reproduce-ci``, run by ``.ci/run`` after the tests) the
paper's two plans are validated with `erosion validate`'s default number of paths, the
smallest that certifies δ when nothing collides (3e4 for the double
integrator's δ = 1e-4, 3e3 for the unicycle's 1e-3), no figure is drawn, and
the run fails unless both plans are ``solved``, clear on the dense replay and
certified by the Monte Carlo.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from erosion_cli.report.wording import level, rate_words

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results"
FIGURES = ROOT / "figures"


@dataclass(frozen=True)
class Case:
    """One case study: its scenario file, short name and number of Monte-Carlo paths."""

    name: str
    scenario: Path
    paths: int


def erosion(*args: str, accept: tuple[int, ...] = (0,)) -> float:
    """Run one ``erosion`` command, echo its output and return how long it took (s).

    Parameters
    ----------
    *args : str
        The command and its arguments, e.g. ``"solve", "scenario.yaml", ...``.
    accept : tuple of int
        Exit codes that count as success.

    Raises
    ------
    SystemExit
        With the command's exit code when it is not accepted.
    """
    command = [sys.executable, "-m", "erosion_cli.cli.app", *args]
    print("$ erosion " + " ".join(args), flush=True)
    start = time.perf_counter()
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True)
    elapsed = time.perf_counter() - start
    for stream in (done.stdout, done.stderr):
        if stream.strip():
            print("  " + stream.strip().replace("\n", "\n  "), flush=True)
    if done.returncode not in accept:
        print(f"reproduce: `erosion {args[0]}` failed with exit code {done.returncode}", file=sys.stderr)
        raise SystemExit(done.returncode)
    return elapsed


def _text(value) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


def summary_row(case: Case, result: Path, timings: dict[str, float]) -> list[str]:
    """One table row read from a solved and validated result file."""
    with h5py.File(result, "r") as f:
        con, v = f["contraction"].attrs, f["validation"].attrs
        how = rate_words(_text(con["method"]), _text(con.get("rate_basis", "")) == "along the plan")
        return [
            _text(f.attrs["name"]),
            f"{float(con['rate']):+.4f} 1/s",
            how,
            f"{float(np.linalg.cond(f['contraction/metric'][()])):.3g}",
            f"{float(np.max(f['tube/erosion'][()])):.4f}",
            f"{float(f['solver'].attrs['objective']):.4f}",
            f"{float(v['cost_mean']):.4f} [{float(v['cost_ci_low']):.4f}, {float(v['cost_ci_high']):.4f}]",
            f"{int(v['collisions'])} / {int(v['paths'])}",
            f"{float(v['collision_cp_upper']):.2e}",
            (f"{int(v['applied_violations'])} / {float(v['applied_cp_upper']):.2e}"
             if "applied_violations" in v else "no limits"),
            _text(v["verdict"]),
            *(f"{timings[step]:.1f}" for step in ("solve", "validate", "plot")),
        ]


PAPER = ["double_integrator_3d", "unicycle"]
BEYOND = ["double_integrator_3d_applied", "double_integrator_3d_synth", "unicycle_expr", "kinematic_car"]

def header() -> list[str]:
    """The table's column names (the confidence level as :mod:`erosion_cli.report.wording` words it)."""
    return ["scenario", "contraction rate c", "obtained by", "cond(P)", "max erosion", "J_d",
            f"mean stochastic cost [{level()} CI]", "collisions / paths", f"{level()} CP upper bound",
            "applied-input exits / CP upper bound", "verdict (Monte Carlo)",
            "solve (s)", "validate (s)", "plot (s)"]


def markdown(rows: list[list[str]]) -> str:
    """A markdown table of the rows under :func:`header`."""
    columns = header()
    lines = ["| " + " | ".join(columns) + " |", "|" + "|".join("---" for _ in columns) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def run(case: Case, workers: int | None, ci: bool = False) -> list[str]:
    """Solve, validate and (unless ``ci``) plot one case; return its table row.

    ``case.paths`` of 0 takes `erosion validate`'s default number of paths.
    """
    result = RESULTS / f"{case.name}.h5"
    paths = ("-n", str(case.paths)) if case.paths else ()
    timings = {
        "solve": erosion("solve", str(case.scenario.relative_to(ROOT)), "-o", str(result.relative_to(ROOT)),
                         "--overwrite"),
        # Exit code 4 (the Monte Carlo shows a violation) still writes /validation: report it in the table.
        "validate": erosion("validate", str(result.relative_to(ROOT)), *paths,
                            *(("--workers", str(workers)) if workers else ()), accept=(0, 4)),
        "plot": 0.0 if ci else erosion("plot", str(result.relative_to(ROOT)), "-o",
                                       str((FIGURES / case.name).relative_to(ROOT)), "--pdf", "--overwrite"),
    }
    return summary_row(case, result, timings)


def update_docs_figures(names: list[str]) -> list[Path]:
    """Copy this run's PNG figures over those of ``docs/figures`` that the repository already shows.

    Only files that exist there are replaced (``<case>_<figure>.png``), so the
    documentation keeps its choice of figures and gets this run's numbers.
    """
    docs = ROOT / "docs" / "figures"
    replaced = []
    for name in names:
        for png in sorted((FIGURES / name).glob("*.png")):
            target = docs / f"{name}_{png.name}"
            if target.exists():
                shutil.copyfile(png, target)
                replaced.append(target)
    return replaced


def ci_problems(result: Path) -> list[str]:
    """What keeps a reproduced case from passing CI: not solved, not clear, not confirmed by the Monte Carlo."""
    with h5py.File(result, "r") as f:
        out = []
        if _text(f.attrs["status"]) != "solved":
            out.append(f"status {_text(f.attrs['status'])!r}")
        if float(f["solver"].attrs["dense_min_clearance"]) < 0:
            out.append(f"dense clearance {float(f['solver'].attrs['dense_min_clearance']):+.3g}")
        for key in ("verdict", "tube_verdict"):
            if _text(f["validation"].attrs[key]) != "confirmed":
                out.append(f"{key} {_text(f['validation'].attrs[key])!r}")
        return out


def main(argv: list[str] | None = None) -> int:
    """Parse the options, run both cases and write the summary table."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--paths", type=int, default=100_000,
                        help="Monte-Carlo paths per case (default 1e5; the paper used 1e5 for the double "
                             "integrator and 1e4 for the unicycle).")
    parser.add_argument("--paper-only", action="store_true", help="only the paper's two cases")
    parser.add_argument("--docs", action="store_true",
                        help="replace the figures of docs/results.md (docs/figures/<case>_<figure>.png) by this run's")
    parser.add_argument("--workers", type=int, default=None,
                        help="Worker processes of `erosion validate` (its default when omitted).")
    parser.add_argument("--ci", action="store_true",
                        help="validate with the default number of paths, draw nothing, and fail unless both cases "
                             "are solved, clear on the dense replay and certified")
    args = parser.parse_args(argv)
    paths = 0 if args.ci else args.paths
    names = PAPER if args.ci or args.paper_only else PAPER + BEYOND
    cases = [Case(name, ROOT / "scenarios" / f"{name}.yaml", paths) for name in names]
    RESULTS.mkdir(exist_ok=True)
    rows = [run(case, args.workers, args.ci) for case in cases]
    if args.ci:
        print("\n" + markdown(rows), end="")
        failing = {c.name: problems for c in cases if (problems := ci_problems(RESULTS / f"{c.name}.h5"))}
        for name, problems in failing.items():
            print(f"reproduce-ci: {name}: " + ", ".join(problems), file=sys.stderr)
        return 1 if failing else 0
    table = markdown(rows)
    (RESULTS / "reproduce.md").write_text(table)
    if args.docs:
        for written in update_docs_figures([c.name for c in cases]):
            print(f"replaced {written.relative_to(ROOT)}")
    print()
    print(table, end="")
    print(f"\nwritten {(RESULTS / 'reproduce.md').relative_to(ROOT)}; figures in "
          f"{', '.join(str((FIGURES / c.name).relative_to(ROOT)) for c in cases)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
