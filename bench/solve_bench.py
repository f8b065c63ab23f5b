"""Benchmark of ``erosion solve``: the eroded OCP against the same OCP without erosion.

For each paper scenario, the contraction/tube stage and the IPOPT solve are
timed over several runs; the solve with the erosion is reported next to the
same transcription solved with zero erosion, measured in the same run, as a
ratio of medians.
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

import numpy as np

from erosion_cli.ocp import solve_ocp
from erosion_cli.solving import set_up
from erosion_cli.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ("double_integrator_3d", "unicycle")


def _time_case(name: str, runs: int) -> dict:
    path = ROOT / "scenarios" / f"{name}.yaml"
    s = load_scenario(path)
    tube_times, eroded, plain, iters = [], [], [], []
    for _ in range(runs):
        start = time.perf_counter()
        setup = set_up(s)
        tube_times.append(time.perf_counter() - start)
        loop, obstacles, workspace, cost, tube = setup.loop, setup.obstacles, setup.workspace, setup.cost, setup.tube
        extent = setup.extent
        start = time.perf_counter()
        sol = solve_ocp(s, loop, cost, obstacles, workspace, tube.radius, tube.scales, extent)
        eroded.append(time.perf_counter() - start)
        iters.append(sol.report.iterations)
        zero = lambda t: np.zeros_like(np.asarray(t, float))  # noqa: E731
        start = time.perf_counter()
        base = solve_ocp(s, loop, cost, obstacles, workspace, zero, tube.scales, extent)
        plain.append(time.perf_counter() - start)
        assert sol.report.success and base.report.success
    med = statistics.median
    return {
        "scenario": name,
        "contraction_tube_s": med(tube_times),
        "solve_eroded_s": med(eroded),
        "solve_zero_erosion_s": med(plain),
        "ratio": med(eroded) / med(plain),
        "iterations": med(iters),
    }


def main(runs: int = 5) -> list[dict]:
    """Time both paper scenarios and print a markdown table of medians."""
    rows = [_time_case(name, runs) for name in SCENARIOS]
    print(f"\n## solve (median of {runs} runs; includes transcription and the dense re-check)\n")
    print("| scenario | contraction + tube [s] | solve, eroded [s] | solve, zero erosion [s] | ratio | IPOPT iterations |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['scenario']} | {r['contraction_tube_s']:.3f} | {r['solve_eroded_s']:.3f} | "
              f"{r['solve_zero_erosion_s']:.3f} | {r['ratio']:.2f} | {r['iterations']:.0f} |")
    return rows


if __name__ == "__main__":
    main()
