"""Obstacles with known motion (docs/theory.md §14): seeded random moving scenes, checked independently.

* the obstacle's largest move from its position at the nearer node (the between-node margin's
  extra term) against a dense evaluation of the motion;
* solved moving scenes clear of the moving inflated sets on a grid 100 times finer than the
  nodes, with the path integrated here (matrix exponential) and the motion interpolated here;
* Monte Carlo counts collisions against the obstacle where it is at each time;
* the file keeps the motion; gaps over time; the animation writes frames;
* the corpus's moving blocker meets the straight line only because it moves.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import yaml
from PIL import Image

from erosion_cli.report.animation import write_animation
from erosion_cli.geometry.gaps import gaps
from erosion_cli.geometry.sets import Box, Polytope, Sphere
from erosion_cli.geometry.motion import Motion
from erosion_cli.io.results import load_result
from erosion_cli.scenario.build import build_obstacles
from erosion_cli.scenario.schema import load_scenario, model_dimensions, parse_scenario
from erosion_cli.pipeline.solving import run_solve
from erosion_cli.pipeline.validation import ValidationOptions, run_validation

from .test_corpus import FEASIBLE, SUBSTEPS, exact_distance, fine_path, translation

T = 4.0


def random_motion(rng: np.random.Generator, kind: str) -> dict:
    """A motion that carries an obstacle from below the line y = 0 across it around t = T/2."""
    if kind == "velocity":
        return {"velocity": [float(rng.uniform(-0.2, 0.2)), float(rng.uniform(0.6, 0.9))]}
    inner = np.sort(rng.uniform(0.3, T - 0.3, size=2))  # breakpoints off the nodes (almost surely)
    rise = np.cumsum(rng.uniform(0.5, 1.3, size=3))
    times = [0.0, *inner.tolist(), T]
    offsets = [[0.0, 0.0]] + [[float(rng.uniform(-0.2, 0.2)), float(y)] for y in rise]
    return {"path": [{"t": t, "offset": o} for t, o in zip(times, offsets)]}


def random_scene(seed: int) -> dict:
    """A 2-D double integrator from (0, 0) to (4, 0) on a coarse grid, one obstacle moving across its line."""
    rng = np.random.default_rng(seed)
    shape = ("sphere", "box")[seed % 2]
    kind = ("velocity", "path")[(seed // 2) % 2]
    x0 = float(rng.uniform(1.6, 2.4))
    if shape == "sphere":
        obstacle = {"name": "mover", "shape": "sphere", "axes": ["px", "py"], "center": [x0, -1.5],
                    "radius": float(rng.uniform(0.25, 0.4))}
    else:
        half = float(rng.uniform(0.2, 0.35))
        obstacle = {"name": "mover", "shape": "box", "axes": ["px", "py"], "lower": [x0 - half, -1.5 - half],
                    "upper": [x0 + half, -1.5 + half]}
    obstacle["motion"] = random_motion(rng, kind)
    return {"name": f"moving_{seed}", "model": {"type": "double_integrator", "axes": 2},
            "feedback": {"type": "pd", "kp": -10.0, "kd": -5.0}, "noise": {"g": 0.05},
            "start": [0.0, 0.0, 0.0, 0.0], "goal": {"state": [4.0, 0.0, 0.0, 0.0], "terminal": "equality"},
            "horizon": {"T": T, "intervals": 40}, "inputs": {"lower": [-10.0, -10.0], "upper": [10.0, 10.0]},
            "obstacles": [obstacle], "workspace": {"axes": ["px", "py"], "lower": [-1.0, -3.0], "upper": [5.0, 3.0]},
            "tube": {"delta": 1e-3, "epsilon": 0.9, "window": 0.01, "rate": {"method": "lmi"}}}


def scenario_of(data: dict):
    return parse_scenario(yaml.safe_dump(data, sort_keys=False), f"<{data['name']}>")


@pytest.fixture(scope="module")
def solved_scenes():
    """Four seeded scenes (sphere and box, velocity and path) solved once."""
    return {seed: run_solve(scenario_of(random_scene(seed))) for seed in range(4)}


def test_node_motion_is_the_largest_move_from_the_nearer_node():
    rng = np.random.default_rng(7)
    for _ in range(20):
        times = np.sort(rng.uniform(0.0, 3.0, size=int(rng.integers(2, 6))))
        motion = Motion.path(times, rng.normal(size=(times.size, 3)))
        t = np.linspace(0.0, 3.0, int(rng.integers(4, 12)))
        found = motion.node_motion(t)
        for k in range(t.size - 1):
            s = np.linspace(t[k], t[k + 1], 4001)
            near = np.where(s - t[k] <= t[k + 1] - s, t[k], t[k + 1])
            dense = np.linalg.norm(motion.offset(s) - motion.offset(near), axis=0).max()
            assert dense <= found[k] + 1e-12  # a bound
            assert found[k] <= dense + 2e-3 * np.abs(motion.offsets).max()  # and attained (up to the sampling)
    v = np.array([0.3, -0.4])
    np.testing.assert_allclose(Motion.constant_velocity(v).node_motion(np.linspace(0, 1, 11)), 0.5 * 0.1 * 0.5)


def test_distance_is_the_distance_to_the_obstacle_where_it_is():
    rng = np.random.default_rng(3)
    motion = Motion.path(np.array([0.0, 1.0, 2.5]), rng.normal(size=(3, 2)))
    G = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, -1.0]])
    shapes = [Sphere("s", (0, 1), np.zeros(2), 0.5, motion), Box("b", (0, 1), -np.ones(2), np.ones(2), motion),
              Polytope("p", (0, 1), G, np.ones(3), motion)]
    z, t = rng.normal(size=(2, 50)) * 2, rng.uniform(-0.5, 3.0, size=50)
    for o in shapes:
        one_by_one = np.array([o.at(tk).distance(z[:, [k]])[0] for k, tk in enumerate(t)])
        np.testing.assert_allclose(o.distance(z, t), one_by_one, atol=1e-12)
        with pytest.raises(ValueError, match="moves"):
            o.distance(z)


@pytest.mark.parametrize("seed", range(4))
def test_moving_scenes_are_clear_between_nodes(solved_scenes, seed):
    result = solved_scenes[seed]
    assert result.status == "solved", (result.status_reason, result.diagnosis)
    t, x = fine_path(result.loop, result.plan)
    np.testing.assert_allclose(x[::SUBSTEPS], result.plan.x, atol=1e-6)
    spec = random_scene(seed)["obstacles"][0]["motion"]
    for o in result.sets:
        z = x[:, list(o.axes)].T - (translation(spec, t, 2) if o.name == "mover" else 0.0)
        clearance = exact_distance(o, z) - result.scales[o.name] * result.tube(t)
        assert clearance.min() >= -1e-9, (o.name, float(clearance.min()), float(t[np.argmin(clearance)]))


def test_the_nodes_alone_would_not_see_the_motion(solved_scenes):
    """The obstacle's move between nodes is in the margin: at h = 0.1 s it is 0.03-0.05 m, not nothing."""
    moved = [o.motion.node_motion(r.plan.t).max() for r in solved_scenes.values() for o in r.obstacles]
    assert min(moved) > 0.02


def test_monte_carlo_meets_the_obstacle_where_it_is(solved_scenes, tmp_path):
    result = solved_scenes[0]
    path = tmp_path / "moving.h5"
    result.save(path)
    clear = run_validation(path, ValidationOptions(paths=300, seed=1, workers=1))
    assert clear.collisions.count == 0
    # The same shape on a motion that sits on the nominal path for 0.2 s around T/2 and far away otherwise.
    o = result.obstacles[0]
    k = int(np.argmin(np.abs(result.plan.t - T / 2)))
    on_path = result.plan.x[k, list(o.axes)] - o.center
    far = np.array([0.0, -10.0])
    moved = dataclasses.replace(o, motion=Motion.path(np.array([0.0, T / 2 - 0.1, T / 2, T / 2 + 0.1, T]),
                                                      np.array([far, far, on_path, far, far])))
    crossed = dataclasses.replace(result, obstacles=[moved])
    crossed.path = None
    path2 = tmp_path / "crossed.h5"
    crossed.save(path2)
    hit = run_validation(path2, ValidationOptions(paths=200, seed=1, workers=1))
    assert hit.collisions.count == 200
    first = hit.first_collision_times
    assert first.min() > T / 2 - 0.1 and first.max() < T / 2 + 0.1


def test_the_file_keeps_the_motion(solved_scenes, tmp_path):
    for seed in (0, 2):  # a velocity and a path
        result = solved_scenes[seed]
        path = tmp_path / f"{seed}.h5"
        result.save(path)
        stored = load_result(path).obstacles[0]
        t = np.linspace(-1.0, T + 1.0, 57)
        np.testing.assert_allclose(stored.motion.offset(t), result.obstacles[0].motion.offset(t), atol=1e-15)


def test_gaps_of_a_moving_obstacle_are_the_narrowest_over_time():
    fixed = Sphere("fixed", (0, 1), np.zeros(2), 0.5)
    mover = Sphere("mover", (0, 1), np.array([3.0, 1.0]), 0.2, Motion.constant_velocity(np.array([-1.0, 0.0])))
    (gap,) = gaps([fixed, mover], None, ["px", "py"], np.linspace(0.0, 4.0, 41))
    assert gap.width == pytest.approx(1.0 - 0.7, abs=1e-6)
    assert gap.time == pytest.approx(3.0)


def test_animation_writes_the_scene_over_time(solved_scenes, tmp_path):
    result = solved_scenes[1]
    path = tmp_path / "r.h5"
    result.save(path)
    written = write_animation(path, tmp_path / "figs" / "scene.gif", frames=6, fps=4)
    gif = Image.open(written[0])
    assert gif.format == "GIF" and gif.n_frames == 6
    with pytest.raises(Exception, match="exists"):
        write_animation(path, tmp_path / "figs" / "scene.gif", frames=2)


def test_the_corpus_blocker_blocks_the_straight_line_only_by_moving():
    """The corpus's moving obstacles each meet the straight-line guess where they are, at the time the line
    passes, and would not if they stood still at t = 0: the case tests the motion, not the shape."""
    blockers = 0
    for path in FEASIBLE:
        data = yaml.safe_load(path.read_text())
        motions = {o["name"]: o["motion"] for o in data.get("obstacles", []) if "motion" in o}
        if not motions:
            continue
        s = load_scenario(path)
        T = float(data["horizon"]["T"])
        t = np.linspace(0.0, T, 20001)
        start, goal = np.asarray(data["start"], float), np.asarray(data["goal"]["state"], float)
        line = start[:, None] + np.outer(goal - start, t / T)  # (n, k), the straight-line guess
        for o in build_obstacles(s, tuple(model_dimensions(s.model)[0])):
            if o.name not in motions:
                continue
            z = line[list(o.axes)]
            moving = exact_distance(o, z - translation(motions[o.name], t, len(o.axes)))
            frozen = exact_distance(o, z)
            assert moving.min() < 0 < frozen.min(), (path.stem, o.name, float(moving.min()), float(frozen.min()))
            blockers += 1
    assert blockers >= 1
