"""``erosion validate``: Monte-Carlo check of a stored plan (docs/theory.md §8).

Reads a result file, re-simulates the stochastic closed loop from the stored
plan (see :mod:`erosion_cli.simulate.montecarlo`), counts collisions with the original
obstacles and exits from the tube, estimates the expected cost, compares them
with δ and with the deterministic cost, and appends a ``/validation`` group to
the file (atomically).
"""

from __future__ import annotations

import hashlib
import math
import os
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

import h5py
import numpy as np

from ..simulate import cluster
from ..io import file_lock
from ..simulate import montecarlo as mc
from ..simulate import stats
from ..tube.contraction import metric_measure
from ..model.cost import CostModel
from ..errors import InputError, OutputExists
from ..model.models import ClosedLoop
from .progress import Progress, reporter
from ..io.results import Result, load_result, update_file, write_validation_group
from ..tube.radius import sigma_in_metric
from ..simulate.validation_data import Validation

#: Paths per chunk: the unit of seeding and of work handed to a worker.
CHUNK_SIZE = 2000

#: Paths recorded for plots.
SAMPLE_PATHS = 200

#: Memory allowed for the recorded paths (float64), bytes; fewer are kept on very fine grids.
SAMPLE_BUDGET = 128 * 2**20

#: Relative difference between the replayed and the stored node states above which the report warns.
REPLAY_TOLERANCE = 1e-3

#: Exit code when a probability is shown to exceed δ.
EXIT_VIOLATED = 4

@dataclass(frozen=True)
class ValidationOptions:
    """What ``erosion validate`` was asked to do.

    Attributes
    ----------
    paths : int or None
        Number of paths; None for the smallest count that certifies δ when
        nothing fails, rounded up to two significant digits.
    seed : int
        Seed of ``numpy.random.SeedSequence``, ≥ 0.
    workers : int or None
        Worker processes; None for ``os.cpu_count()``. Not with ``scheduler``.
    substeps : int
        Fine steps per control interval.
    max_paths : int
        Cap on the default number of paths; an explicit ``paths`` may not exceed it.
    force : bool
        Validate a file whose optimisation failed.
    chunk_size : int
        Paths per chunk.
    samples : int
        Paths recorded for plots; fewer on grids so fine that they would need
        more than :data:`SAMPLE_BUDGET` bytes.
    scheduler : str or None
        Run the chunks as tasks of a Dask cluster: a scheduler address
        (``tcp://host:port``) or ``local:N`` for a local cluster of N worker
        processes (see :mod:`erosion_cli.simulate.cluster`). None for local worker
        processes (``workers``).
    overwrite : bool
        Replace a ``/validation`` group the file already holds (without it,
        :func:`validate_file` refuses such a file before simulating).
    """

    paths: int | None = None
    seed: int = 0
    workers: int | None = None
    substeps: int = 10
    max_paths: int = 1_000_000
    force: bool = False
    chunk_size: int = CHUNK_SIZE
    samples: int = SAMPLE_PATHS
    scheduler: str | None = None
    overwrite: bool = False


# -------------------------------------------------------------------------- inputs
def _check_options(source: str, o: ValidationOptions) -> None:
    for flag, value, least in (("--paths", o.paths, 1), ("--seed", o.seed, 0), ("--workers", o.workers, 1),
                               ("--substeps", o.substeps, 1), ("--max-paths", o.max_paths, 1)):
        if value is not None and value < least:
            raise InputError(source, f"must be at least {least}, got {value}", field=flag)
    if o.scheduler is not None and o.workers is not None:
        raise InputError(source, "cannot be combined with --scheduler: the cluster's workers simulate the chunks "
                                 "(local:N starts N of them)", field="--workers")
    if o.paths is not None and o.paths > o.max_paths:
        raise InputError(source, f"{o.paths} paths exceed --max-paths {o.max_paths}; raise --max-paths",
                         field="--paths")


def choose_paths(delta: float, requested: int | None, max_paths: int) -> tuple[int, str]:
    """Number of paths and a sentence saying how it was chosen.

    By default, the smallest N for which zero collisions certify ``p < δ`` at
    95 % (``1 − 0.05^{1/N} < δ``, about 3/δ), rounded up to two significant
    digits and capped at ``max_paths``.
    """
    needed, level = stats.paths_to_confirm(delta), stats.percent(stats.CONFIDENCE)
    if requested is not None:
        if requested < needed:
            return requested, f"requested; at least {needed} paths are needed to confirm delta = {delta:g} at {level}"
        return requested, "requested"
    default = stats.round_up(needed)
    if default > max_paths:
        return max_paths, (f"capped by --max-paths; {needed} paths are needed to confirm delta = {delta:g} at "
                           f"{level}, so the verdict cannot be 'confirmed'")
    return default, f"default: zero collisions in {default} paths confirm delta = {delta:g} at {level}"


def cost_gap_bound(loop: ClosedLoop, cost: CostModel, metric: np.ndarray, sigma_P: float,
                   T: float) -> tuple[float, float]:
    """Paper Corollary 1 bound on ``E[J_s] − J_d`` for a linear closed loop with the quadratic cost.

    ``E[J_s] − J_d ≤ (L/2) ∫_0^T E‖X_t − x_t‖² dt + (L_T/2) E‖X_T − x_T‖²`` with
    ``L = 2 max(w_guess + w_reference)``, ``L_T = 2 max(w_terminal)`` and
    ``E‖X_t − x_t‖² ≤ λmax(P⁻¹) n σ_P² (e^{2ct} − 1)/(2c)`` (``n σ_P² t`` at c = 0),
    with ``c = μ_P(A_cl)``, the exact rate of the linear loop in the metric P
    (the LMI rate when P came from the LMI; a sound rate whatever P is).

    Returns
    -------
    (bound, c) : float
        NaN for both when the closed loop is not linear.
    """
    if not loop.is_linear:
        return math.nan, math.nan
    c = metric_measure(loop.A_cl, metric)
    W = cost.guess + (cost.reference if cost.uses_reference else 0.0)
    L, L_T = 2.0 * float(np.max(W)), 2.0 * float(np.max(cost.terminal))
    k = float(np.linalg.eigvalsh(np.linalg.inv(metric)).max()) * loop.n * sigma_P**2
    x = 2.0 * c * T
    if abs(x) < 1e-6:
        at_T, integral = k * T * (1.0 + x / 2.0), k * T * T / 2.0 * (1.0 + x / 3.0)
    else:
        at_T, integral = k * math.expm1(x) / (2.0 * c), k * (math.expm1(x) - x) / (4.0 * c * c)
    return 0.5 * L * integral + 0.5 * L_T * at_T, c


# -------------------------------------------------------------------------- run
def run_validation(source: str | Path | Result, options: ValidationOptions = ValidationOptions(),
                   progress: Progress = False) -> Validation:
    """Simulate a stored plan and summarise; nothing is written.

    Parameters
    ----------
    source : str, Path or Result
        Result file written by ``erosion solve``, or a result already in memory.
    options : ValidationOptions
    progress : bool or callable
        True: a bar on stderr when it is a terminal, tqdm-style lines otherwise; a callable gets
        ``(paths done, paths in all)`` after each chunk (:func:`erosion_cli.pipeline.progress.reporter`).

    Raises
    ------
    InputError
        For a bad option, an unreadable result file, a failed optimisation without ``force``, or a
        ``scheduler`` that cannot be used (no cluster extra installed, or not reachable).
    """
    stored = source if isinstance(source, Result) else load_result(source)
    where = str(stored.path or stored.name)
    _check_options(where, options)
    scheduler = None if options.scheduler is None else cluster.Scheduler.parse(options.scheduler)
    if stored.status != "solved" and not options.force:
        why = stored.status_reason or "the optimisation did not converge"
        raise InputError(where, f"has status {stored.status!r} ({why}), so the stored plan carries no "
                                    "guarantee; pass --force to validate it anyway")
    delta = stored.delta
    paths, note = choose_paths(delta, options.paths, options.max_paths)
    sim = mc.prepare_simulation(stored.loop, stored.plan, stored.cost, stored.obstacles, stored.workspace,
                                stored.contraction.metric, stored.tube, options.substeps, stored.rk4_steps,
                                applied_limits=stored.inputs.applied_limits(), agents=stored.agents)
    samples = min(options.samples, max(1, SAMPLE_BUDGET // (sim.t.size * sim.n * 8)))
    chunks = mc.plan_chunks(paths, options.seed, options.chunk_size, samples)
    if scheduler is None:
        workers = mc.usable_workers(min(options.workers or os.cpu_count() or 1, len(chunks.sizes)))
        start = time.perf_counter()
        with reporter(paths, progress) as advance:
            total = mc.run_chunks(sim, chunks, workers, advance)
        wall = time.perf_counter() - start
    else:
        with cluster.connect(scheduler) as client:
            workers = cluster.worker_count(client)
            start = time.perf_counter()
            with reporter(paths, progress) as advance:
                total = cluster.run_on_cluster(client, sim, chunks, advance)
            wall = time.perf_counter() - start
    return summarise(stored, sim, total, options, paths, note, workers, wall)


def summarise(stored: Result, sim: mc.Simulation, total: mc.ChunkResult, options: ValidationOptions,
              paths: int, note: str, workers: int, wall: float) -> Validation:
    """Turn merged chunk results into a :class:`Validation`.

    ``wall`` is the simulation's wall time (seconds), without starting or
    connecting to a cluster.
    """
    delta = stored.delta
    N = total.paths
    mean_d = total.sum_d / N
    var_d = np.maximum(total.sum_d2 - N * mean_d * mean_d, 0.0) / max(N - 1, 1)
    # The bound needs σ_P of the metric it is stated in: the tube's, or for per-agent tubes that of the
    # block-diagonal metric of the agents' metrics.
    sigma = stored.tube.sigma if stored.agents is None else sigma_in_metric(stored.loop.noise, stored.contraction.metric)
    bound, c = cost_gap_bound(stored.loop, stored.cost, stored.contraction.metric, sigma,
                              float(stored.plan.t[-1] - stored.plan.t[0]))
    e_mean = total.terminal_sum / N
    e_cov = (total.terminal_outer - N * np.outer(e_mean, e_mean)) / max(N - 1, 1)
    return Validation(
        path=stored.path, name=stored.name, paths=paths, seed=options.seed, workers=workers,
        substeps=options.substeps, chunk_size=options.chunk_size, scheduler=options.scheduler or "none",
        paths_note=note, sampler=sim.sampler,
        step=sim.h, delta=delta, rate_certified=stored.contraction.certified, rate_method=stored.contraction.method,
        tube_bound=",".join(dict.fromkeys(r.bound for r in ([stored.tube] if stored.agents is None
                                                              else stored.agents.radii))),
        collisions=stats.BinomialSummary.of(total.collisions, N, delta),
        tube_exits=stats.BinomialSummary.of(total.tube_exits, N, delta),
        first_collision_times=np.sort(total.first_collision_times),
        cost=stats.mean_interval(total.cost_sum, total.cost_sum2, N, offset=sim.cost_fine),
        cost_deterministic=stored.report.objective, cost_deterministic_fine=sim.cost_fine,
        cost_gap_bound=bound, gap_rate=c,
        sample_t=sim.t, nominal_fine_x=sim.x_fine, sample_paths=total.sample_paths,
        path_costs_sample=total.sample_costs, running_cost_mean=sim.running_nominal + mean_d,
        running_cost_std=np.sqrt(var_d), running_cost_nominal=sim.running_nominal,
        terminal_deviation_mean=e_mean, terminal_deviation_cov=e_cov,
        replay_error=float(np.abs(sim.x_fine[::sim.substeps] - stored.plan.x).max()),
        screened=total.screened,
        applied=(None if sim.applied_mode == mc.APPLIED_NONE
                 else stats.BinomialSummary.of(total.applied_violations, N, delta)),
        applied_lower=sim.applied_lower, applied_upper=sim.applied_upper,
        collision_bridge=total.collision_bridge, tube_exit_bridge=total.tube_exit_bridge,
        worker_peak_rss_mib=total.peak_rss_mib, wall_time_s=wall, agents=stored.agents.k if stored.agents else 0,
    )


# ------------------------------------------------------------------------ write
def write_validation(path: str | Path, outcome: Validation) -> None:
    """Append ``/validation`` to a result file atomically (an interrupted write leaves it as it was).

    Any ``/validation`` the file holds is replaced; :func:`validate_file`
    checks first, under the file's write lock.
    """
    update_file(Path(path), lambda f: write_validation_group(f, outcome))


@dataclass(frozen=True)
class FileState:
    """What a result file holds that a validation depends on.

    Attributes
    ----------
    validation : str or None
        A description of its ``/validation`` group (paths, seed), or None.
    plan : str or None
        SHA-256 of the plan (``/nominal`` t, x, u, x_ref, ``/tube/radius`` and the scenario's
        hash); None for a file that is missing or not HDF5 (reading it as a result file reports that).
    """

    validation: str | None
    plan: str | None


def file_state(path: str | Path) -> FileState:
    """The :class:`FileState` of a result file now."""
    try:
        with h5py.File(path, "r") as f:
            held = None
            if "validation" in f:
                a = f["validation"].attrs
                held = f"{a.get('paths', '?')} paths, seed {a.get('seed', '?')}"
            digest = hashlib.sha256(str(f.attrs.get("scenario_sha256", "")).encode())
            for key in ("nominal/t", "nominal/x", "nominal/u", "nominal/x_ref", "tube/radius"):
                if key in f:
                    digest.update(np.ascontiguousarray(f[key][()]).tobytes())
            return FileState(held, digest.hexdigest())
    except OSError:
        return FileState(None, None)


def _write_checked(path: str | Path, outcome: Validation, read: FileState, overwrite: bool,
                   notify: Callable[[str], None] | None) -> None:
    """Write ``outcome`` under the file's write lock, if the file still holds the plan simulated.

    ``read`` is the file's state when the run started. Checked and written
    under one lock, so that of two runs without ``overwrite`` one writes and
    the other refuses.

    Raises
    ------
    OutputExists
        When another process replaced the plan, or (without ``overwrite``) wrote a
        validation, while this run simulated; the file is left as that process wrote it.
    """
    with file_lock.exclusive(path, notify):
        now = file_state(path)
        if now.plan != read.plan:
            raise OutputExists(f"{path}: another process replaced the plan while this run simulated it; nothing "
                               "was written (validate the new file again)")
        if now.validation is not None and not overwrite:
            raise OutputExists(f"{path}: another process wrote a validation (/validation, {now.validation}) while "
                               "this run simulated; it is kept and nothing was written; pass --overwrite to "
                               "replace it")
        write_validation(path, outcome)


def validate_file(path: str | Path, options: ValidationOptions = ValidationOptions(),
                  progress: Progress = False, command_line: str = "python api") -> Validation:
    """Run the validation and write ``/validation`` into the result file.

    ``command_line`` is stored with it (``/validation.command_line``). The
    check for an existing ``/validation`` is made twice: before simulating
    (to fail fast) and again with the write, under the file's write lock
    (:func:`erosion_cli.io.file_lock.exclusive`; a notice on stderr with
    ``progress`` when another process holds it), so that a validation another
    process wrote meanwhile is never replaced without ``overwrite``.

    Raises
    ------
    OutputExists
        When the file already holds a ``/validation`` group and ``options.overwrite``
        is not set, or another process changed the file's plan while this run
        simulated; the file is left unchanged.
    """
    read = file_state(path)
    if read.validation is not None and not options.overwrite:
        raise OutputExists(f"{path}: already holds a validation (/validation, {read.validation}); "
                           "pass --overwrite to replace it")
    outcome = replace(run_validation(path, options, progress), command_line=command_line)
    _write_checked(path, outcome, read, options.overwrite, _notice if progress else None)
    return outcome


def _notice(line: str) -> None:
    print(f"note: {line}", file=sys.stderr, flush=True)


def exit_code(outcome: Validation) -> int:
    """0, or :data:`EXIT_VIOLATED` when the collision or tube-exit probability is shown to exceed δ."""
    return EXIT_VIOLATED if outcome.violated else 0
