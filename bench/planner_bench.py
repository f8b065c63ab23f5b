"""Benchmark of the geometric initial path (erosion_cli/ocp/planner.py).

Scenes: the two paper scenarios, with each obstacle's clearance its erosion
depth at T plus 0.01 (the tube designed by ``set_up``), and synthetic scenes:
a sphere centred on the straight line, walls of overlapping spheres with a gap
or a hole just wide enough (margin 0.05 at its centre) and the same hole
plugged (no passage). Each scene is planned several times; the table gives the
median and the fastest wall time, the outcome and the number of cells.
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

import numpy as np

from erosion_cli.geometry.sets import Sphere
from erosion_cli.ocp.planner import Keepout, plan_path
from erosion_cli.scenario.schema import load_scenario
from erosion_cli.pipeline.solving import set_up

ROOT = Path(__file__).resolve().parent.parent


def _sphere(name: str, centre, radius: float, clearance: float) -> Keepout:
    o = Sphere(name, tuple(range(len(centre))), np.asarray(centre, float), radius)
    return Keepout(name, o.distance, clearance)


def _paper(name: str) -> tuple:
    path = ROOT / "scenarios" / f"{name}.yaml"
    s = load_scenario(path)
    setup = set_up(s)
    radius = float(setup.tube.radius(s.horizon.T))
    keepouts = [Keepout(o.name, o.distance, setup.tube.scales[o.name] * radius + 0.01) for o in setup.obstacles]
    axes = list(setup.workspace.axes)
    box = setup.tube.scales["workspace"] * radius + 0.01
    return (keepouts, setup.workspace.lower, setup.workspace.upper, np.asarray(s.start)[axes],
            np.asarray(s.goal.state)[axes], box)


def _wall_3d(plug: float | None) -> tuple:
    rho, c = 0.3, 0.3
    ys = -1.0 + (rho + c + 0.05) * np.arange(7)
    keepouts = [_sphere(f"s{a}{b}", [1.0, ya, yb], rho, c) for a, ya in enumerate(ys) for b, yb in enumerate(ys)
                if (a, b) != (3, 3)]
    if plug is not None:
        keepouts.append(_sphere("plug", [1.0, ys[3], ys[3]], 0.0, plug))
    return keepouts, np.full(3, -1.0), np.full(3, 3.0), np.zeros(3), np.full(3, 2.0), 0.0


def _wall_2d() -> tuple:
    rho, c = 0.2, 0.3
    spacing, half = 1.5 * (rho + c), rho + c + 0.05
    ys = np.concatenate([np.arange(1.7 - half, -1.0 - spacing, -spacing)[::-1], np.arange(1.7 + half, 3.0 + spacing, spacing)])
    keepouts = [_sphere(f"w{k}", [1.0, y], rho, c) for k, y in enumerate(ys)]
    return keepouts, np.full(2, -1.0), np.full(2, 3.0), np.zeros(2), np.array([2.0, 0.2]), 0.0


def scenes() -> dict[str, tuple]:
    """Name -> (keepouts, lower, upper, start, goal, box_clearance)."""
    return {
        "double_integrator_3d (paper, erosion at T)": _paper("double_integrator_3d"),
        "unicycle (paper, erosion at T)": _paper("unicycle"),
        "2-D circle on the straight line": ([_sphere("c", [1.0, 1.0], 0.3, 0.45)], np.full(2, -1.0), np.full(2, 3.0),
                                            np.zeros(2), np.full(2, 2.0), 0.2),
        "2-D wall, gap 2c + 0.1": _wall_2d(),
        "3-D sphere on the straight line": ([_sphere("c", [1.0, 1.0, 1.0], 0.3, 0.45)], np.full(3, -1.0),
                                            np.full(3, 3.0), np.zeros(3), np.full(3, 2.0), 0.2),
        "3-D wall of 48 spheres, hole 2c + 0.1": _wall_3d(None),
        "3-D wall, hole plugged (clearance 0.2)": _wall_3d(0.2),
    }


def main(runs: int = 5) -> list[dict]:
    """Plan every scene ``runs`` times and print a markdown table."""
    rows = []
    for name, (keepouts, lower, upper, start, goal, box) in scenes().items():
        times = []
        for _ in range(runs):
            begin = time.perf_counter()
            planning = plan_path(keepouts, lower, upper, start, goal, box)
            times.append(time.perf_counter() - begin)
        outcome = (f"path, length {planning.path.length:.3f}, margin {planning.path.margin:.3f}"
                   if planning.path is not None else planning.obstruction.kind)
        rows.append({"scene": name, "median_s": statistics.median(times), "min_s": min(times),
                     "outcome": outcome, "cells": planning.cells})
    print(f"\n## planner (wall time over {runs} runs)\n")
    print("| scene | median [s] | fastest [s] | outcome | cells |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['scene']} | {r['median_s']:.4f} | {r['min_s']:.4f} | {r['outcome']} | {r['cells']} |")
    return rows


if __name__ == "__main__":
    main()
