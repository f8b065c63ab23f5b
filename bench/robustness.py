"""Seeded random scenes of the kinds users write, solved end to end: does every one solve or say why not?

Each scene is a planar or spatial double integrator, a coupled linear model or
the unicycle, with spheres, boxes and polytopes placed at random (some centred
on the straight line, some forming a wall with one passage). A scene must end
in one of two ways: ``solved`` with a dense clearance ≥ 0, or ``failed`` with
a cause named. Anything else (an exception, an ``unverified`` plan, a failure
without a cause) is reported.

Run: ``python bench/robustness.py [--scenes N] [--seed S]``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import yaml

from erosion_cli.errors import ErosionError
from erosion_cli.scenario.schema import parse_scenario
from erosion_cli.pipeline.solving import run_solve

TUBE = {"delta": 1.0e-3, "epsilon": 0.9, "window": 0.01, "rate": {"method": "lmi"}}


def _obstacle(rng: np.random.Generator, name: str, center: np.ndarray, size: float, axes: list[str]) -> dict:
    kind = rng.choice(["sphere", "box", "polytope"])
    if kind == "sphere":
        return {"name": name, "shape": "sphere", "axes": axes, "center": center.tolist(), "radius": float(size)}
    if kind == "box":
        half = size * rng.uniform(0.5, 1.2, center.size)
        return {"name": name, "shape": "box", "axes": axes, "lower": (center - half).tolist(),
                "upper": (center + half).tolist()}
    d = center.size
    normals = np.vstack([np.eye(d), -np.eye(d), rng.normal(size=(2, d))])  # the first 2d faces bound it
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return {"name": name, "shape": "polytope", "axes": axes, "G": normals.tolist(),
            "h": (normals @ center + size).tolist()}


def double_integrator_scene(rng: np.random.Generator, index: int) -> dict:
    """A 2-D or 3-D double integrator with random obstacles, one often on the straight line."""
    d = int(rng.choice([2, 3]))
    names = ["px", "py", "pz"][:d]
    goal = np.zeros(d)
    goal[0] = rng.uniform(3.0, 5.0)
    goal[1:] = rng.uniform(-1.0, 1.0, d - 1)
    obstacles = []
    for j in range(int(rng.integers(1, 5))):
        on_line = j == 0 and rng.random() < 0.6
        c = goal * rng.uniform(0.3, 0.7) if on_line else np.concatenate([[rng.uniform(0.8, goal[0] - 0.8)],
                                                                          rng.uniform(-1.5, 1.5, d - 1)])
        obstacles.append(_obstacle(rng, f"o{j}", c, rng.uniform(0.2, 0.5), names))
    return {
        "name": f"random_di_{index}",
        "model": {"type": "double_integrator", "axes": d},
        "feedback": {"type": "pd", "kp": float(-rng.uniform(4, 12)), "kd": float(-rng.uniform(3, 6))},
        "noise": {"g": float(rng.uniform(0.02, 0.07))},
        "start": [0.0] * (2 * d),
        "goal": {"state": goal.tolist() + [0.0] * d, "terminal": "equality"},
        "horizon": {"T": float(rng.uniform(4, 6)), "intervals": int(rng.choice([60, 150, 300]))},
        "inputs": {"lower": [-10.0] * d, "upper": [10.0] * d},
        "obstacles": obstacles,
        "workspace": {"axes": names, "lower": [-1.5] * d, "upper": [goal[0] + 1.5] + [2.5] * (d - 1)},
        "tube": TUBE,
    }


def wall_scene(rng: np.random.Generator, index: int) -> dict:
    """A planar wall of overlapping disks with one passage, sometimes too narrow."""
    erosion = 0.33  # about the largest erosion of this system
    width = rng.choice([2 * erosion + rng.uniform(0.1, 0.4), 2 * erosion * rng.uniform(0.3, 0.9)])
    gap_center = rng.uniform(-1.5, 1.5)
    obstacles, y = [], -3.0
    k = 0
    while y < 3.0:
        if abs(y - gap_center) > width / 2 + 0.4:
            obstacles.append({"name": f"w{k}", "shape": "sphere", "axes": ["px", "py"], "center": [2.0, float(y)],
                              "radius": 0.4})
            k += 1
        y += 0.5
    scene = double_integrator_scene(rng, index)
    scene.update(name=f"random_wall_{index}", model={"type": "double_integrator", "axes": 2},
                 start=[0.0] * 4, goal={"state": [4.0, 0.0, 0.0, 0.0], "terminal": "equality"},
                 inputs={"lower": [-10.0] * 2, "upper": [10.0] * 2}, obstacles=obstacles,
                 workspace={"axes": ["px", "py"], "lower": [-1.0, -3.0], "upper": [5.0, 3.0]},
                 feedback={"type": "pd", "kp": -10.0, "kd": -5.0}, noise={"g": 0.06})
    return scene


def coupled_scene(rng: np.random.Generator, index: int) -> dict:
    """A coupled linear model (rotation and drag in the velocity block) with non-diagonal noise."""
    w, drag = rng.uniform(0.2, 1.0), rng.uniform(0.1, 0.5)
    scene = double_integrator_scene(rng, index)
    scene.update(
        name=f"random_coupled_{index}",
        model={"type": "linear", "states": ["px", "py", "vx", "vy"], "inputs": ["ax", "ay"],
               "A": [[0, 0, 1, 0], [0, 0, 0, 1], [0, 0, -drag, w], [0, 0, -w, -drag]],
               "B": [[0, 0], [0, 0], [1, 0], [0, 1]]},
        feedback={"type": "linear", "K": [[-8.0, 0.0, -5.0, float(rng.uniform(-1, 1))],
                                          [0.0, -8.0, float(rng.uniform(-1, 1)), -5.0]]},
        noise={"g": rng.uniform(-0.02, 0.06, (4, 2)).round(3).tolist()},
        start=[0.0] * 4, goal={"state": [4.0, float(rng.uniform(-1, 1)), 0.0, 0.0], "terminal": "equality"},
        inputs={"lower": [-8.0, -8.0], "upper": [8.0, 8.0]},
        obstacles=[o for o in scene["obstacles"] if len(o["axes"]) == 2] or
        [_obstacle(rng, "o0", np.array([2.0, 0.0]), 0.4, ["px", "py"])],
        workspace={"axes": ["px", "py"], "lower": [-1.5, -2.5], "upper": [5.5, 2.5]})
    return scene


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--scenes", type=int, default=24)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    makers = [double_integrator_scene, wall_scene, coupled_scene]
    print("| scene | outcome | iterations | solve [s] | dense clearance | cause |")
    print("|---|---|---|---|---|---|")
    bad = 0
    for i in range(args.scenes):
        data = json.loads(json.dumps(makers[i % len(makers)](rng, i), default=lambda v: v.item()))
        text = yaml.safe_dump(data, sort_keys=False)
        start = time.perf_counter()
        try:
            result = run_solve(parse_scenario(text, data["name"]))
        except ErosionError as exc:  # e.g. a start inside an inflated obstacle: an input error, said so
            print(f"| {data['name']} | input error | – | {time.perf_counter() - start:.1f} | – | "
                  f"{str(exc).splitlines()[0][:90]} |")
            continue
        ok = ((result.status == "solved" and result.dense.min_clearance >= 0)
              or (result.status == "failed" and result.diagnosis))
        bad += not ok
        cause = result.diagnosis[0][:90] if result.diagnosis else ""
        print(f"| {data['name']} | {result.status}{'' if ok else ' (!)'} | {result.report.iterations} | "
              f"{time.perf_counter() - start:.1f} | {result.dense.min_clearance:+.3g} | {cause} |", flush=True)
    print(f"\n{bad} of {args.scenes} scenes ended neither solved and clear nor failed with a cause")


if __name__ == "__main__":
    main()
