"""``erosion validate``: Monte-Carlo check of a stored plan (docs/theory.md §8).

Reads a result file, re-simulates the stochastic closed loop from the stored
plan (see :mod:`erosion_cli.montecarlo`), counts collisions with the original
obstacles and exits from the tube, estimates the expected cost, compares them
with δ and with the deterministic cost, and appends a ``/validation`` group to
the file (atomically).
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator

import h5py
import numpy as np

from . import cluster
from . import montecarlo as mc
from . import stats
from .contraction import metric_measure
from .cost import CostModel
from .errors import InputError, OutputExists
from .models import ClosedLoop
from .results import Result, load_result, update_file
from .tube import sigma_in_metric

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

ESTIMATE_NOTE = (
    "All probabilities and costs in this group are Monte-Carlo estimates from {paths} simulated paths "
    "on a grid of step {step:g} s; verdicts are 95 % confidence statements (one-sided Clopper-Pearson "
    "bounds), not proofs."
)


#: How the Euler–Maruyama drift is evaluated (montecarlo.SimulationOps).
EULER_NOTE = "the drift's sin and cos in float32: each within 2^-24 (|angle| + 2) of the float64 value"

BETWEEN_GRID_NOTE = (
    "{what} are checked at the {grid} fine-grid times only (step {step:g} s); events between grid times are not "
    "counted. collision_bridge_estimate and tube_exit_bridge_estimate ESTIMATE the paths that have one between "
    "grid times and none at them (Brownian-bridge crossing probability p = exp(-2ab/(sigma_nu^2 h)) per step and "
    "set, summed over the sets, combined over the steps of a path as 1 - prod(1 - p); for obstacles an upper "
    "estimate, for the tube an estimate); applied inputs are not estimated between grid times."
)


def percent(level: float) -> str:
    """A confidence level as a whole percentage, ``0.95`` -> ``'95 %'``."""
    return f"{100.0 * level:.0f} %"


#: What the stored pair of bounds is (attribute ``cp_bounds``).
CP_BOUNDS_NOTE = (
    f"*_cp_upper: one-sided {percent(stats.CONFIDENCE)} Clopper-Pearson upper confidence bound; *_cp_low: one-sided "
    f"{percent(stats.CONFIDENCE)} lower bound; the pair [cp_low, cp_upper] is a "
    f"{percent(2.0 * stats.CONFIDENCE - 1.0)} two-sided interval"
)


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
        processes (see :mod:`erosion_cli.cluster`). None for local worker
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


@dataclass(frozen=True)
class BinomialSummary:
    """Failures among the paths, with one-sided 95 % Clopper–Pearson bounds and the verdict.

    Each bound holds with 95 % confidence on its own; ``[cp_low, cp_upper]``
    together is a 90 % two-sided interval.

    Attributes
    ----------
    count, paths : int
    rate : float
        ``count / paths``.
    cp_low, cp_upper : float
        One-sided 95 % lower and upper confidence bounds.
    verdict : {'certified', 'inconclusive', 'violated'}
        Against ``δ``.
    """

    count: int
    paths: int
    rate: float
    cp_low: float
    cp_upper: float
    verdict: str

    @classmethod
    def of(cls, count: int, paths: int, delta: float) -> "BinomialSummary":
        """Summarise ``count`` failures in ``paths`` paths against ``delta``."""
        return cls(count, paths, count / paths, stats.cp_lower(count, paths), stats.cp_upper(count, paths),
                   stats.verdict(count, paths, delta))


@dataclass(frozen=True)
class ValidationOutcome:
    """Everything a validation found, for the report and the result file.

    Attributes
    ----------
    path : Path or None
        The result file validated (None for a result that was never saved).
    name : str
    paths, seed, workers, substeps, chunk_size : int
        ``workers``: processes that simulated, or the cluster's workers when the run started.
    scheduler : str
        The Dask scheduler's address or ``local:N``; ``"none"`` for local worker processes.
    paths_note : str
        How the number of paths was chosen.
    sampler : {'exact-ou', 'euler-maruyama'}
    step : float
        Fine step h, seconds.
    delta : float
    rate_certified : bool
    rate_method : {'lmi', 'sampled', 'interval', 'declared'}
    collisions, tube_exits : BinomialSummary
    first_collision_times : ndarray, shape (c,)
        Seconds.
    cost : MeanEstimate
        Monte-Carlo mean cost with its 95 % interval.
    cost_deterministic : float
        J_d stored by the solver.
    cost_deterministic_fine : float
        J_d recomputed on the fine grid (trapezoid).
    cost_gap_bound : float
        Paper Corollary 1 bound on ``E[J_s] − J_d``; NaN when it does not apply.
    gap_rate : float
        Rate c used in the bound (``μ_P(A_cl)``); NaN when it does not apply.
    sample_t : ndarray, shape (M,)
    nominal_fine_x : ndarray, shape (M, n)
    sample_paths : ndarray, shape (k, M, n)
    path_costs_sample : ndarray, shape (k,)
    running_cost_mean, running_cost_std, running_cost_nominal : ndarray, shape (M,)
    terminal_deviation_mean : ndarray, shape (n,)
    terminal_deviation_cov : ndarray, shape (n, n)
    replay_error : float
        Largest difference between the fine deterministic path at the nodes and the stored states.
    screened : int
        Path-blocks checked exactly after screening.
    applied : BinomialSummary or None
        Paths whose applied input left its limits at a grid time; None when the
        file sets no applied-input limits.
    applied_lower, applied_upper : ndarray, shape (p,)
        Those limits (±inf where unbounded; all infinite when there are none).
    collision_bridge, tube_exit_bridge : float
        Brownian-bridge estimates of the paths that collide (leave the tube)
        between grid times without doing so at a grid time (expected counts).
    worker_peak_rss_mib : float
        Peak resident memory of the largest simulating process, MiB.
    wall_time_s : float
        Simulation wall time, seconds.
    agents : int
        k for per-agent tubes (a path counts as a tube exit when any agent leaves its own tube); 0 for one
        joint tube.
    """

    path: Path | None
    name: str
    paths: int
    seed: int
    workers: int
    substeps: int
    chunk_size: int
    scheduler: str
    paths_note: str
    sampler: str
    step: float
    delta: float
    rate_certified: bool
    rate_method: str
    collisions: BinomialSummary
    tube_exits: BinomialSummary
    first_collision_times: np.ndarray
    cost: stats.MeanEstimate
    cost_deterministic: float
    cost_deterministic_fine: float
    cost_gap_bound: float
    gap_rate: float
    sample_t: np.ndarray
    nominal_fine_x: np.ndarray
    sample_paths: np.ndarray
    path_costs_sample: np.ndarray
    running_cost_mean: np.ndarray
    running_cost_std: np.ndarray
    running_cost_nominal: np.ndarray
    terminal_deviation_mean: np.ndarray
    terminal_deviation_cov: np.ndarray
    replay_error: float
    screened: int
    applied: BinomialSummary | None
    applied_lower: np.ndarray
    applied_upper: np.ndarray
    collision_bridge: float
    tube_exit_bridge: float
    worker_peak_rss_mib: float
    wall_time_s: float
    agents: int = 0

    @property
    def summaries(self) -> list[BinomialSummary]:
        """The counted events: collisions, tube exits and, with limits, applied inputs out of range."""
        return [self.collisions, self.tube_exits] + ([self.applied] if self.applied is not None else [])

    @property
    def violated(self) -> bool:
        """True when the probability of a collision, a tube exit or an applied input out of range is shown to exceed δ."""
        return any(s.verdict == stats.VIOLATED for s in self.summaries)

    @property
    def between_grid_note(self) -> str:
        """What the grid checks do not see, and how it is estimated."""
        what = "collisions, tube exits and applied inputs" if self.applied is not None else "collisions and tube exits"
        return BETWEEN_GRID_NOTE.format(what=what, grid=self.sample_t.size, step=self.step)

    @property
    def estimate_note(self) -> str:
        """A sentence saying that the figures are Monte-Carlo estimates."""
        return ESTIMATE_NOTE.format(paths=self.paths, step=self.step)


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
    needed = stats.paths_to_certify(delta)
    if requested is not None:
        if requested < needed:
            return requested, f"requested; at least {needed} paths are needed to certify delta = {delta:g}"
        return requested, "requested"
    default = stats.round_up(needed)
    if default > max_paths:
        return max_paths, (f"capped by --max-paths; {needed} paths are needed to certify delta = {delta:g}, "
                           f"so the verdict cannot be 'certified'")
    return default, f"default: zero collisions in {default} paths certify delta = {delta:g} at 95 %"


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


# --------------------------------------------------------------------- progress
@contextlib.contextmanager
def progress_bar(total: int, enabled: bool) -> Iterator[Callable[[int], None]]:
    """A transient rich progress bar on stderr (off when stderr is not a terminal); yields ``advance(paths)``."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    show = enabled and sys.stderr.isatty()
    with Progress(TextColumn("simulating paths"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
                  console=Console(stderr=True), transient=True, disable=not show) as bar:
        task = bar.add_task("paths", total=total)
        yield lambda n: bar.advance(task, n)


# -------------------------------------------------------------------------- run
def run_validation(source: str | Path | Result, options: ValidationOptions = ValidationOptions(),
                   progress: bool = False) -> ValidationOutcome:
    """Simulate a stored plan and summarise; nothing is written.

    Parameters
    ----------
    source : str, Path or Result
        Result file written by ``erosion solve``, or a result already in memory.
    options : ValidationOptions
    progress : bool
        Show a progress bar on stderr (only when it is a terminal).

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
        workers = min(options.workers or os.cpu_count() or 1, len(chunks.sizes))
        start = time.perf_counter()
        with progress_bar(paths, progress) as advance:
            total = mc.run_chunks(sim, chunks, workers, advance)
        wall = time.perf_counter() - start
    else:
        with cluster.connect(scheduler) as client:
            workers = cluster.worker_count(client)
            start = time.perf_counter()
            with progress_bar(paths, progress) as advance:
                total = cluster.run_chunks(client, sim, chunks, advance)
            wall = time.perf_counter() - start
    return summarise(stored, sim, total, options, paths, note, workers, wall)


def summarise(stored: Result, sim: mc.Simulation, total: mc.ChunkResult, options: ValidationOptions,
              paths: int, note: str, workers: int, wall: float) -> ValidationOutcome:
    """Turn merged chunk results into a :class:`ValidationOutcome`.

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
    return ValidationOutcome(
        path=stored.path, name=stored.name, paths=paths, seed=options.seed, workers=workers,
        substeps=options.substeps, chunk_size=options.chunk_size, scheduler=options.scheduler or "none",
        paths_note=note, sampler=sim.sampler,
        step=sim.h, delta=delta, rate_certified=stored.contraction.certified, rate_method=stored.contraction.method,
        collisions=BinomialSummary.of(total.collisions, N, delta),
        tube_exits=BinomialSummary.of(total.tube_exits, N, delta),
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
                 else BinomialSummary.of(total.applied_violations, N, delta)),
        applied_lower=sim.applied_lower, applied_upper=sim.applied_upper,
        collision_bridge=total.collision_bridge, tube_exit_bridge=total.tube_exit_bridge,
        worker_peak_rss_mib=total.peak_rss_mib, wall_time_s=wall, agents=stored.agents.k if stored.agents else 0,
    )


# ------------------------------------------------------------------------ write
def write_group(f: h5py.File, outcome: ValidationOutcome) -> None:
    """Write (or replace) the ``/validation`` group of an open result file."""
    if "validation" in f:
        del f["validation"]
    g = f.create_group("validation")
    c, e = outcome.collisions, outcome.tube_exits
    attrs = {
        "paths": outcome.paths, "seed": outcome.seed, "substeps": outcome.substeps, "sampler": outcome.sampler,
        "step": outcome.step, "chunk_size": outcome.chunk_size, "workers": outcome.workers,
        "scheduler": outcome.scheduler,
        "paths_note": outcome.paths_note,
        "collisions": c.count, "collision_rate": c.rate, "collision_cp_low": c.cp_low,
        "collision_cp_upper": c.cp_upper, "verdict": c.verdict,
        "tube_exits": e.count, "tube_exit_rate": e.rate, "tube_exit_cp_low": e.cp_low,
        "tube_exit_cp_upper": e.cp_upper, "tube_verdict": e.verdict,
        "tube_exit_event": (f"some agent a left its own tube ||X_a - x_a||_(P_a) <= r_a(t) ({outcome.agents} tubes)"
                            if outcome.agents else "||X - x||_P > r_P(t)"),
        "cp_bounds": CP_BOUNDS_NOTE,
        "cost_mean": outcome.cost.mean, "cost_ci_low": outcome.cost.low, "cost_ci_high": outcome.cost.high,
        "cost_std": outcome.cost.std, "cost_deterministic": outcome.cost_deterministic,
        "cost_deterministic_fine": outcome.cost_deterministic_fine, "cost_gap_bound": outcome.cost_gap_bound,
        "cost_gap_rate": outcome.gap_rate, "delta": outcome.delta, "rate_certified": bool(outcome.rate_certified),
        "rate_method": outcome.rate_method, "estimate_note": outcome.estimate_note,
        "sampler_note": EULER_NOTE if outcome.sampler == mc.EULER_MARUYAMA else "exact in distribution on the grid",
        "replay_error": outcome.replay_error, "wall_time_s": outcome.wall_time_s,
        "screened_path_blocks": outcome.screened, "worker_peak_rss_mib": outcome.worker_peak_rss_mib,
        "between_grid_note": outcome.between_grid_note,
        "collision_bridge_estimate": outcome.collision_bridge,
        "collision_bridge_rate": outcome.collision_bridge / outcome.paths,
        "tube_exit_bridge_estimate": outcome.tube_exit_bridge,
        "tube_exit_bridge_rate": outcome.tube_exit_bridge / outcome.paths,
    }
    if outcome.applied is not None:
        a = outcome.applied
        attrs.update({
            "applied_lower": outcome.applied_lower, "applied_upper": outcome.applied_upper,
            "applied_violations": a.count, "applied_rate": a.rate, "applied_cp_low": a.cp_low,
            "applied_cp_upper": a.cp_upper, "applied_verdict": a.verdict,
        })
    for key, value in attrs.items():
        g.attrs[key] = value
    g.create_dataset("sample_t", data=outcome.sample_t)
    g.create_dataset("nominal_fine_x", data=outcome.nominal_fine_x)
    g.create_dataset("sample_paths", data=outcome.sample_paths.astype(np.float32),
                     compression="gzip", compression_opts=1, shuffle=True)
    g.create_dataset("path_costs_sample", data=outcome.path_costs_sample)
    g.create_dataset("running_cost_mean", data=outcome.running_cost_mean)
    g.create_dataset("running_cost_std", data=outcome.running_cost_std)
    g.create_dataset("running_cost_nominal", data=outcome.running_cost_nominal)
    g.create_dataset("first_collision_times", data=outcome.first_collision_times)
    g.create_dataset("terminal_deviation_mean", data=outcome.terminal_deviation_mean)
    g.create_dataset("terminal_deviation_cov", data=outcome.terminal_deviation_cov)


def write_validation(path: str | Path, outcome: ValidationOutcome) -> None:
    """Append ``/validation`` to a result file atomically (an interrupted write leaves it as it was)."""
    update_file(Path(path), lambda f: write_group(f, outcome))


def existing_validation(path: str | Path) -> str | None:
    """A description of the ``/validation`` group a result file holds (paths, seed), or None.

    None also for a file that is missing or not HDF5: reading it as a result
    file reports that.
    """
    try:
        with h5py.File(path, "r") as f:
            if "validation" not in f:
                return None
            a = f["validation"].attrs
            return f"{a.get('paths', '?')} paths, seed {a.get('seed', '?')}"
    except OSError:
        return None


def validate_file(path: str | Path, options: ValidationOptions = ValidationOptions(),
                  progress: bool = False) -> ValidationOutcome:
    """Run the validation and write ``/validation`` into the result file.

    Raises
    ------
    OutputExists
        When the file already holds a ``/validation`` group and ``options.overwrite``
        is not set; checked before simulating, and the file is left unchanged.
    """
    held = existing_validation(path)
    if held is not None and not options.overwrite:
        raise OutputExists(f"{path}: already holds a validation (/validation, {held}); "
                           "pass --overwrite to replace it")
    outcome = run_validation(path, options, progress)
    write_validation(path, outcome)
    return outcome


def exit_code(outcome: ValidationOutcome) -> int:
    """0, or :data:`EXIT_VIOLATED` when the collision or tube-exit probability is shown to exceed δ."""
    return EXIT_VIOLATED if outcome.violated else 0
