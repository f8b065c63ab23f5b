"""Benchmark of ``erosion validate`` against the cost of its random numbers.

For the paper's double integrator (``scenarios/double_integrator_3d.yaml``,
exact Ornstein–Uhlenbeck sampler) and the unicycle (``scenarios/unicycle.yaml``,
Euler–Maruyama), both with the default 10 substeps, the end-to-end validation
(read the file, prepare, start the workers, simulate, write ``/validation``;
``validation.validate_file``) is timed against the *floor*: the time numpy
needs to draw the same number of standard normal variates (paths × fine steps ×
normals per step) in the same chunks on the same number of worker processes,
started before the clock runs. Two floors are measured, interleaved with the
validations in the same run:

* ``numpy default``: ``np.random.default_rng`` (PCG64), float64 — the goal's
  reference (issue 15: at most 1.2× for the double integrator, 2× for the
  unicycle);
* ``same generator``: the generator the validation draws from
  (``montecarlo.BIT_GENERATOR``), i.e. what is left besides the random numbers.

Medians over the runs are printed in one table with the ratios and the peak
resident memory (parent plus every simulating process). The result files are
solved into ``results/`` first when missing.

CPU-time ratios (every process of the validation, start-up included, against
the CPU time of the floor's draws) are printed too: on a machine shared with
other work they move much less than the wall-time ratios.

Run: ``.venv/bin/python bench/validate_bench.py [--paths-di N] [--paths-uni N] [--runs R] [--workers W]``.
The defaults, 3e4 double-integrator paths (the default count for δ = 1e-4) and
1e5 unicycle paths, are 9e8 normals each, about 10 s of floor on 2 cores, so
the fixed costs (reading, preparing, starting the workers, writing: about 1 s)
weigh the same in both; with 2 runs the benchmark takes about 2.5 minutes on an
otherwise idle 2-core machine. At 3e4 unicycle paths (2.7e8 normals) those
fixed costs alone add about 0.4 to its ratio.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import resource
import shutil
import statistics
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from erosion_cli.simulate import montecarlo as mc

# Spawned workers import this module again: the heavier modules (CasADi and SciPy's
# optimisers through erosion_cli.io.results) are imported inside the functions that need them.

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results"

#: Issue 15's goals: end-to-end validate time over the numpy-default floor.
GOALS = {"double_integrator_3d": 1.2, "unicycle": 2.0}

#: Peak memory goal, MiB.
MEMORY_GOAL_MIB = 1024.0


@dataclass(frozen=True)
class Case:
    """One benchmarked scenario."""

    name: str
    paths: int

    @property
    def scenario(self) -> Path:
        return ROOT / "scenarios" / f"{self.name}.yaml"

    @property
    def result(self) -> Path:
        return RESULTS / f"{self.name}.h5"


def ensure_result(case: Case) -> Path:
    """The case's result file, solving its scenario if it is missing."""
    if not case.result.exists():
        from erosion_cli.scenario.schema import load_scenario
        from erosion_cli.pipeline.solving import run_solve

        RESULTS.mkdir(exist_ok=True)
        s = load_scenario(case.scenario)
        run_solve(s).save(case.result)
    return case.result


def _draw(paths: int, steps: int, dim: int, seed: np.random.SeedSequence, generator: str) -> float:
    """Draw ``steps`` blocks of (dim, paths) standard normals, as the samplers do per step; returns the CPU seconds."""
    start = time.process_time()
    bit_generator = np.random.PCG64 if generator == "default" else mc.BIT_GENERATOR
    rng = np.random.Generator(bit_generator(seed))
    buf = np.empty((dim, paths))
    for _ in range(steps):
        rng.standard_normal(out=buf)
    return time.process_time() - start


def children_cpu_s() -> float:
    """CPU seconds (user + system) of the terminated children of this process."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _ready() -> None:
    """A no-op task: returns once the worker has started."""


def normal_floor(paths: int, steps: int, dim: int, workers: int, chunk_size: int,
                 generator: str) -> tuple[float, float]:
    """Wall time and CPU time (s) to draw ``paths × steps × dim`` normals in chunks on ``workers`` started processes.

    ``generator``: ``"default"`` for numpy's default (PCG64), ``"same"`` for :data:`montecarlo.BIT_GENERATOR`.
    The CPU time is that of the draws alone (no process start).
    """
    chunks = mc.plan_chunks(paths, 0, chunk_size, 0)
    count = len(chunks.sizes)
    args = (chunks.sizes, [steps] * count, [dim] * count, chunks.seeds, [generator] * count)
    if workers == 1:
        start = time.perf_counter()
        cpu = sum(map(_draw, *args))
        return time.perf_counter() - start, cpu
    context = multiprocessing.get_context("spawn")
    with mc.single_threaded_children(), ProcessPoolExecutor(workers, mp_context=context) as pool:
        for future in [pool.submit(_ready) for _ in range(workers)]:
            future.result()
        start = time.perf_counter()
        cpu = sum(pool.map(_draw, *args))
        return time.perf_counter() - start, cpu


def measure(case: Case, runs: int, workers: int, source: Path | None = None,
            generators: tuple[str, ...] = ("default", "same")) -> dict:
    """Interleaved floors and validations of one case; medians, ratios and memory.

    ``source``: the result file to validate (copied first; default: :func:`ensure_result`'s);
    ``generators``: the floors to measure (``"default"`` and/or ``"same"``, see :func:`normal_floor`).
    """
    from erosion_cli.io.results import load_result
    from erosion_cli.pipeline.validation import ValidationOptions, validate_file

    source = ensure_result(case) if source is None else source
    stored = load_result(source)
    options = ValidationOptions()
    sim = mc.prepare_simulation(stored.loop, stored.plan, stored.cost, stored.obstacles, stored.workspace,
                                stored.contraction.metric, stored.tube, options.substeps, stored.rk4_steps)
    steps, dim = sim.steps, sim.noise_dim
    times: dict[str, list[float]] = {k: [] for k in (*generators, "validate", "simulate")}
    cpu: dict[str, list[float]] = {k: [] for k in (*generators, "validate")}
    memory, counts = [], []
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / source.name
        for run in range(runs):
            for generator in generators:
                wall, used = normal_floor(case.paths, steps, dim, workers, options.chunk_size, generator)
                times[generator].append(wall)
                cpu[generator].append(used)
            shutil.copyfile(source, copy)
            start, own, children = time.perf_counter(), time.process_time(), children_cpu_s()
            outcome = validate_file(copy, ValidationOptions(paths=case.paths, seed=run, workers=workers,
                                                            overwrite=True))
            times["validate"].append(time.perf_counter() - start)
            # Everything: this process (read, prepare, write) and the workers (start, imports, simulation).
            cpu["validate"].append(time.process_time() - own + children_cpu_s() - children)
            times["simulate"].append(outcome.wall_time_s)
            memory.append(outcome.worker_peak_rss_mib)
            counts.append((outcome.collisions.count, outcome.tube_exits.count))
    median = {k: statistics.median(v) for k, v in times.items()}
    cpu_ratio = {k: statistics.median(v / f for v, f in zip(cpu["validate"], cpu[k])) for k in generators}
    parent, child = mc.peak_rss_mib(), max(memory)
    return {
        "case": case, "sampler": sim.sampler, "variates": case.paths * steps * dim, "median": median,
        **{f"ratio_{k}": median["validate"] / median[k] for k in generators},
        "cpu_ratio": cpu_ratio, "cpu_validate": statistics.median(cpu["validate"]),
        "per_run": [v / f for v, f in zip(times["validate"], times[generators[0]])],
        "memory": parent + (workers * child if workers > 1 else 0.0), "counts": counts,
    }


def table(rows: list[dict], workers: int) -> list[str]:
    """The benchmark table (markdown)."""
    lines = [
        f"validate end to end against the numpy floor, {workers} worker process(es), medians of the runs",
        "",
        "| scenario | sampler | paths | normals | validate [s] | floor numpy default [s] | ratio (goal) "
        "| floor same generator [s] | ratio | peak memory [MiB] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        m, name = r["median"], r["case"].name
        goal = GOALS.get(name)
        mark = "" if goal is None else f" ({'met' if r['ratio_default'] <= goal else 'NOT met'}, <= {goal:g})"
        lines.append(
            f"| {name} | {r['sampler']} | {r['case'].paths} | {r['variates']:.3g} | {m['validate']:.2f} "
            f"| {m['default']:.2f} | {r['ratio_default']:.2f}{mark} | {m['same']:.2f} | {r['ratio_same']:.2f} "
            f"| {r['memory']:.0f} ({'below' if r['memory'] < MEMORY_GOAL_MIB else 'ABOVE'} 1 GiB) |")
    lines.append("")
    for r in rows:
        per_run = ", ".join(f"{v:.2f}" for v in r["per_run"])
        lines.append(f"{r['case'].name}: wall ratio per run {per_run}; simulation alone {r['median']['simulate']:.2f} s; "
                     f"CPU-time ratio {r['cpu_ratio']['default']:.2f} to the numpy-default floor, "
                     f"{r['cpu_ratio']['same']:.2f} to the same generator ({r['cpu_validate']:.1f} CPU s, every "
                     f"process of the validation); (collisions, tube exits) per run {r['counts']}")
    lines.append("CPU-time ratios hardly depend on other load on the machine; wall-time ratios do (load average "
                 f"{os.getloadavg()[0]:.1f} at the end on {os.cpu_count()} cores).")
    return lines


def main(argv: list[str] | None = None) -> None:
    """Run the benchmark and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--paths-di", type=int, default=30_000)
    parser.add_argument("--paths-uni", type=int, default=100_000)
    parser.add_argument("--runs", type=int, default=2)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args(argv)
    cases = [Case("double_integrator_3d", args.paths_di), Case("unicycle", args.paths_uni)]
    rows = [measure(case, args.runs, args.workers) for case in cases]
    for line in table(rows, args.workers):
        print(line)


if __name__ == "__main__":
    main()
