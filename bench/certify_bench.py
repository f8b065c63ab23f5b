"""Benchmark of the certified contraction rate (``tube.rate.method: interval``) of the nonlinear scenarios.

For each scenario and metric option, the contraction stage is timed over
several runs (median): the sampled, refined and certified rates, the boxes the
branch and bound evaluated, its time and the whole stage's time (sampling,
local ascent, metric search, branch and bound). Issue 11 asks for at most
30 s for ``scenarios/unicycle.yaml``.
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

from erosion_cli.pipeline.solving import set_up
from erosion_cli.scenario.schema import load_scenario

ROOT = Path(__file__).resolve().parent.parent
CASES = (("unicycle", "identity"), ("unicycle", "search"), ("kinematic_car", "identity"),
         ("kinematic_car", "search"))


def _time_case(name: str, metric: str, runs: int) -> dict:
    path = ROOT / "scenarios" / f"{name}.yaml"
    s = load_scenario(path)
    s = s.model_copy(update={"tube": s.tube.model_copy(update={"rate": s.tube.rate.model_copy(
        update={"metric": metric})})})
    stage, details = [], None
    for _ in range(runs):
        start = time.perf_counter()
        details = set_up(s).tube.contraction.details
        stage.append(time.perf_counter() - start)
    return {"scenario": name, "metric": metric, "stage_s": statistics.median(stage), **details}


def main(runs: int = 3) -> list[dict]:
    """Time the cases and print a markdown table of medians."""
    rows = [_time_case(name, metric, runs) for name, metric in CASES]
    print(f"\n## certified contraction rate (median of {runs} runs)\n")
    print("| scenario | metric | sampled | refined | certified | cond(P) | boxes | B&B [s] | stage [s] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['scenario']} | {r['metric']} | {r['sampled_raw']:.5f} | {r['sampled_refined']:.5f} | "
              f"{r['certified_bound']:.5f} | {r['cond']:.3g} | {r['boxes']} | {r['seconds']:.2f} | {r['stage_s']:.2f} |")
    return rows


if __name__ == "__main__":
    main()
