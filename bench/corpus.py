"""The scenario corpus solved and validated end to end: the table of the robustness issue.

Every scenario of ``tests/data/feasible`` (written as users write them: coupled
linear models, walls with one passage, spheres on the straight line, polytopes,
coarse grids, applied-input limits, two agents, an expression model, stiff
unicycle gains) is solved and its plan validated by Monte Carlo against the
original sets; every scenario of ``tests/data/infeasible`` is solved and must
fail with the cause named in its ``cases.yaml``.

Run: ``python bench/corpus.py [--paths N] [--seed S]`` (at least 1e4 paths per
plan, and at least the number that certifies the scenario's δ when none collides); prints a markdown table and writes it to ``results/corpus.md``. The
solve times are divided by the paper double integrator's, solved in the same run.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import yaml

import erosion_cli as er
from erosion_cli.errors import ErosionError
from erosion_cli.simulate.stats import paths_to_confirm, round_up

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"

HEADER = ["scenario", "status", "guarantee", "iterations", "solve (s)", "÷ paper DI", "dense clearance (m)", "max erosion", "J_d",
          "collisions / paths", "95 % CP upper", "verdict", "validate (s)"]


PAPER_DI = ROOT / "scenarios" / "double_integrator_3d.yaml"


def solve_time(path: Path) -> float:
    """Wall time of one solve from the file, s (the reference the corpus's times are divided by)."""
    start = time.perf_counter()
    er.solve(er.load_scenario(path))
    return time.perf_counter() - start


def feasible_row(path: Path, paths: int, seed: int, reference_s: float) -> tuple[list[str], bool]:
    """Solve and validate one scenario; the row, and whether it ended solved, clear and not violated."""
    start = time.perf_counter()
    result = er.solve(er.load_scenario(path))
    solve_s = time.perf_counter() - start
    row = [path.stem, result.status, result.guarantee, str(result.report.iterations),
           f"{solve_s:.1f}", f"{solve_s / reference_s:.2f}", f"{result.dense.min_clearance:+.4f}", f"{float(np.max(result.erosion)):.4f}",
           f"{result.objective:.4f}"]
    if result.status != "solved":
        return row + ["–", "–", result.status_reason[:60], "–"], False
    start = time.perf_counter()
    v = er.validate(result, paths=max(paths, round_up(paths_to_confirm(result.tube.delta))), seed=seed)
    ok = result.dense.min_clearance >= 0 and v.verdict != "violated"
    return row + [f"{v.collisions.count} / {v.paths}", f"{v.collisions.cp_upper:.2e}", v.verdict,
                  f"{time.perf_counter() - start:.1f}"], ok


def infeasible_row(path: Path, cause: str) -> tuple[list[str], bool]:
    """Solve one scenario that has no plan; the row, and whether it failed naming ``cause``."""
    start = time.perf_counter()
    try:
        result = er.solve(er.load_scenario(path))
    except ErosionError as exc:
        named = cause in str(exc)
        return [path.stem, "input error", "none", "–", f"{time.perf_counter() - start:.1f}", "–", "–", "–", "–", "–",
                "–",
                ("cause named" if named else f"other cause: {str(exc)[:50]}"), "–"], named
    named = result.status == "failed" and any(cause in d for d in result.diagnosis)
    return [path.stem, result.status, "none", str(result.report.iterations), f"{time.perf_counter() - start:.1f}",
            "–", "–", "–", "–", "–", "–", "cause named" if named else "cause NOT named", "–"], named


def markdown(rows: list[list[str]]) -> str:
    """A markdown table of the rows under :data:`HEADER`."""
    lines = ["| " + " | ".join(HEADER) + " |", "|" + "|".join("---" for _ in HEADER) + "|"]
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows]) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Run the corpus; exit 1 when a scenario ends otherwise than expected."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--paths", type=int, default=10_000, help="Monte-Carlo paths per plan, at least (default 1e4; raised to what certifies δ)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    rows, bad = [], []
    reference_s = solve_time(PAPER_DI)
    print(f"paper double integrator: solve {reference_s:.1f} s (the reference of the ÷ column)", flush=True)
    for path in sorted((DATA / "feasible").glob("*.yaml")):
        row, ok = feasible_row(path, args.paths, args.seed, reference_s)
        rows.append(row)
        bad += [] if ok else [path.stem]
        print("| " + " | ".join(row) + " |", flush=True)
    causes = yaml.safe_load((DATA / "infeasible" / "cases.yaml").read_text())
    for name, cause in causes.items():
        row, ok = infeasible_row(DATA / "infeasible" / name, cause)
        rows.append(row)
        bad += [] if ok else [Path(name).stem]
        print("| " + " | ".join(row) + " |", flush=True)
    table = markdown(rows)
    (ROOT / "results").mkdir(exist_ok=True)
    (ROOT / "results" / "corpus.md").write_text(table)
    print("\n" + table + f"\npaper double integrator solve: {reference_s:.1f} s in the same run\n"
          f"{len(rows) - len(bad)} of {len(rows)} scenarios ended as expected"
          + (f"; not: {', '.join(bad)}" if bad else ""))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
