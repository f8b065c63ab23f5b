"""Erosion against input share for the gain synthesized with its metric (docs/theory.md §6.2).

Usage::

    .venv/bin/python bench/synthesis_tradeoff.py [SCENARIO] [-o FIGURE] [--overwrite]

For a ``feedback: synthesize`` scenario (default
``scenarios/double_integrator_3d_synth.yaml``) the gain is synthesized at the
input shares 0.1, 0.2, ..., 0.9 and at the share of the ``compare_with`` gain,
whose own erosion-optimal design is marked. Prints one markdown table (erosion,
achieved share, certified rate, ||K||, cond(P), synthesis time) and writes the
figure (default ``docs/figures/double_integrator_3d_synth_tradeoff.png``).
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from erosion_cli.report.command_figures import tradeoff_figure
from erosion_cli.report.figures import save_figure
from erosion_cli.scenario.build import build_obstacles, build_workspace
from erosion_cli.scenario.schema import load_scenario
from erosion_cli.scenario.specs import SynthesizeFeedback, model_dimensions
from erosion_cli.pipeline.tube_design import scenario_synthesis
from erosion_cli.tube.synthesis import assess_gain, synthesize

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", default=ROOT / "scenarios" / "double_integrator_3d_synth.yaml")
    parser.add_argument("-o", "--output", default=ROOT / "docs" / "figures" / "double_integrator_3d_synth_tradeoff.png")
    parser.add_argument("--overwrite", action="store_true")
    args = parser.parse_args()
    if Path(args.output).exists() and not args.overwrite:  # before minutes of SDPs, not after
        print(f"error: {args.output}: exists; pass --overwrite to replace it", file=sys.stderr)
        raise SystemExit(2)
    s = load_scenario(args.scenario)
    if not isinstance(s.feedback, SynthesizeFeedback):
        raise SystemExit(f"{args.scenario}: expected feedback: synthesize")
    states = tuple(model_dimensions(s.model)[0])
    problem = scenario_synthesis(s, build_obstacles(s, states), build_workspace(s, states))
    given = None
    shares = np.round(np.linspace(0.1, 0.9, 9), 10)
    if s.feedback.compare_with is not None:
        given = assess_gain(problem, np.asarray(s.feedback.compare_with.K, float))
        shares = np.unique(np.append(shares, given.input_shares.max()))
    print("| share | erosion | achieved share (max) | c [1/s] | c searched | ||K|| | cond(P) | time [s] |")
    print("|---|---|---|---|---|---|---|---|")
    designs = []
    for x in shares:
        start = time.perf_counter()
        result = synthesize(replace(problem, share=float(x)))
        elapsed = time.perf_counter() - start
        d = result.design
        designs.append(result)
        print(f"| {x:.4f} | {d.erosion:.4f} | {d.input_shares.max():.4f} | {d.rate:+.4f} | {result.rate_searched:+.4f} "
              f"| {np.linalg.norm(d.K, 2):.3f} | {np.linalg.cond(d.P):.3g} | {elapsed:.2f} |")
    if given is not None:
        print(f"| given K: {given.input_shares.max():.4f} | {given.erosion:.4f} | {given.input_shares.max():.4f} "
              f"| {given.rate:+.4f} | – | {np.linalg.norm(given.K, 2):.3f} | {np.linalg.cond(given.P):.3g} | – |")
    fig = tradeoff_figure(shares, designs, given, s.name, "compare_with K")
    print(f"written {save_figure(fig, args.output, args.overwrite)}")


if __name__ == "__main__":
    main()
