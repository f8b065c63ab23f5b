"""Benchmark of the eroded OCP against the same OCP without erosion (what the erosion costs the solver).

For each paper scenario the set-up (contraction rate, metric, tube, planning the
guesses) and the solver build are timed, then the one built solver is called
from the same first initial guess twice: with the tube's node erosion and with
zero erosion (``Erosion.scaled(0.0)``, the same transcription and parameters).
Medians over the runs and the ratio of the two solver times, measured in the
same run. ``bench/run.py`` (``make bench``) times ``erosion solve`` end to end
against a hand-written baseline; this script isolates the solver calls.

Run: ``.venv/bin/python bench/solve_bench.py [--runs R]``.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from erosion_cli.scenario.schema import load_scenario
from erosion_cli.pipeline.solving import build_solver, initial_guesses, set_up

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ("double_integrator_3d", "unicycle")


def _time_case(name: str, runs: int) -> dict:
    """Medians of the set-up, build and both solver calls of one scenario."""
    s = load_scenario(ROOT / "scenarios" / f"{name}.yaml")
    setup_s, build_s, eroded, plain = [], [], [], []
    for _ in range(runs):
        start = time.perf_counter()
        setup = set_up(s)
        guesses, _ = initial_guesses(setup)
        setup_s.append(time.perf_counter() - start)
        start = time.perf_counter()
        solver = build_solver(setup)
        build_s.append(time.perf_counter() - start)
        erosion, v0 = setup.erosion(), solver.initial_vector(guesses[0])
        eroded.append(solver.run(erosion, v0, guesses[0].label))
        plain.append(solver.run(erosion.scaled(0.0), v0, guesses[0].label + ", without erosion"))
    med = statistics.median
    return {
        "scenario": name, "solver": setup.settings.name, "guess": guesses[0].label,
        "setup_s": med(setup_s), "build_s": med(build_s),
        "eroded_s": med(a.seconds for a in eroded), "plain_s": med(a.seconds for a in plain),
        "eroded": eroded[-1], "plain": plain[-1],
    }


def main(argv: list[str] | None = None) -> list[dict]:
    """Time both paper scenarios and print a markdown table of medians."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args(argv)
    rows = [_time_case(name, args.runs) for name in SCENARIOS]
    print(f"\n## the eroded OCP against zero erosion (median of {args.runs} runs, one solver call each)\n")
    print("| scenario | solver | first guess | set-up + guesses [s] | build [s] | eroded: status, iterations, [s] "
          "| zero erosion: status, iterations, [s] | ratio |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        e, p = r["eroded"], r["plain"]
        print(f"| {r['scenario']} | {r['solver']} | {r['guess']} | {r['setup_s']:.2f} | {r['build_s']:.2f} "
              f"| {e.status}, {e.iterations}, {r['eroded_s']:.2f} | {p.status}, {p.iterations}, {r['plain_s']:.2f} "
              f"| {r['eroded_s'] / r['plain_s']:.2f} |")
    return rows


if __name__ == "__main__":
    main()
