"""Scale benchmark: the swarm scenarios (k double integrators in 3-D, 6k states).

For each k, the number of states, NLP variables and constraints, the time of
each stage (contraction, tube, transcription, IPOPT), the IPOPT iterations and
the validation time for 1e4 paths; the same solve without the pairwise
separation shows the part of the growth that is due to the agents alone. The
exponent of solve time against k is fitted by least squares in log-log.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from erosion_cli.pipeline.solving import run_solve
from erosion_cli.scenario.schema import load_scenario, parse_scenario
from erosion_cli.pipeline.validation import ValidationOptions, run_validation

ROOT = Path(__file__).resolve().parent.parent
SIZES = (2, 5, 10, 20)
PATHS = 10_000


def _case(k: int, folder: Path, separation: bool) -> dict:
    path = ROOT / "scenarios" / f"swarm_{k}.yaml"
    if separation:
        s = load_scenario(path)
    else:
        data = yaml.safe_load(path.read_text())
        data.pop("separation")
        text = yaml.safe_dump(data)
        s = parse_scenario(text, str(path))
    result = run_solve(s)
    r = result.report
    row = {
        "k": k, "states": result.loop.n, "variables": r.variables, "constraints": r.constraints,
        "contraction_s": result.timings["contraction_s"], "tube_s": result.timings["tube_s"],
        "transcription_s": r.transcription_s, "ipopt_s": r.solve_time_s, "iterations": r.iterations,
        "success": r.success, "structure": result.contraction.details.get("structure", ""),
        "erosion": float(result.erosion.max()),
        "solve_total_s": result.timings["setup_s"] + result.timings["ocp_s"],
    }
    if separation and r.success:
        target = folder / f"swarm_{k}.h5"
        result.save(target, overwrite=True)
        start = time.perf_counter()
        v = run_validation(target, ValidationOptions(paths=PATHS))
        row["validate_s"] = time.perf_counter() - start
        row["collisions"] = v.collisions.count
    return row


def _exponent(ks: list[int], times: list[float]) -> float:
    return float(np.polyfit(np.log(ks), np.log(times), 1)[0])


def main(sizes: tuple[int, ...] = SIZES) -> list[dict]:
    """Run every size with and without separation; print markdown tables and the fitted exponents."""
    rows, plain = [], []
    with tempfile.TemporaryDirectory() as folder:
        for k in sizes:
            rows.append(_case(k, Path(folder), separation=True))
            plain.append(_case(k, Path(folder), separation=False))
            print(f"swarm_{k}: done", file=sys.stderr, flush=True)
    print(f"\n## swarms (validation with {PATHS} paths)\n")
    print("| k | states | NLP variables | constraints | contraction [s] | tube [s] | transcription [s] | IPOPT [s] "
          "| iterations | max erosion | validate 1e4 [s] | collisions | IPOPT without separation [s] |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r, p in zip(rows, plain):
        print(f"| {r['k']} | {r['states']} | {r['variables']} | {r['constraints']} | {r['contraction_s']:.2f} "
              f"| {r['tube_s']:.3f} | {r['transcription_s']:.2f} | {r['ipopt_s']:.1f} | {r['iterations']} "
              f"| {r['erosion']:.3f} | {r.get('validate_s', float('nan')):.1f} | {r.get('collisions', '–')} "
              f"| {p['ipopt_s']:.1f} |")
    ks = [r["k"] for r in rows]
    print(f"\nstructure: {rows[-1]['structure']}")
    print(f"fitted exponent of the solve time (contraction + transcription + IPOPT) in k: "
          f"{_exponent(ks, [r['solve_total_s'] for r in rows]):.2f} with separation, "
          f"{_exponent(ks, [p['solve_total_s'] for p in plain]):.2f} without")
    print(f"fitted exponent of the IPOPT time per iteration in k: "
          f"{_exponent(ks, [r['ipopt_s'] / r['iterations'] for r in rows]):.2f} with separation, "
          f"{_exponent(ks, [p['ipopt_s'] / p['iterations'] for p in plain]):.2f} without")
    return rows


if __name__ == "__main__":
    main()
