"""What a validation found (:class:`Validation`), and the notes stored with it.

:mod:`erosion_cli.pipeline.validation` computes it; :mod:`erosion_cli.io.results` writes it
as the ``/validation`` group and reads it back, so that a result loaded from a
file carries its validation (``Result.validation``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import stats
from ..display import html_table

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


#: What the stored pair of bounds is (attribute ``cp_bounds``).
CP_BOUNDS_NOTE = (
    f"*_cp_upper: one-sided {stats.percent(stats.CONFIDENCE)} Clopper-Pearson upper confidence bound; *_cp_low: one-sided "
    f"{stats.percent(stats.CONFIDENCE)} lower bound; the pair [cp_low, cp_upper] is a "
    f"{stats.percent(2.0 * stats.CONFIDENCE - 1.0)} two-sided interval"
)


@dataclass(frozen=True, repr=False)
class Validation:
    """Everything a validation found: what ``erosion validate`` reports and writes to ``/validation``.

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
    command_line : str
        The command that ran it (``"python api"`` from Python; ``"unknown"`` for a file that does not say).
    agents : int
        k for per-agent tubes (a path counts as a tube exit when any agent leaves its own tube);
        0 for one joint tube.
    tube_bound : str
        The bound of the tube the exits are counted against (``/tube`` ``bound``: ``theorem1``, ``gaussian``,
        or per agent joined by commas); ``theorem1`` for files written before ``tube.bound``.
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
    collisions: stats.BinomialSummary
    tube_exits: stats.BinomialSummary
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
    applied: stats.BinomialSummary | None
    applied_lower: np.ndarray
    applied_upper: np.ndarray
    collision_bridge: float
    tube_exit_bridge: float
    worker_peak_rss_mib: float
    wall_time_s: float
    command_line: str = "python api"
    agents: int = 0
    tube_bound: str = "theorem1"

    @property
    def verdict(self) -> str:
        """The collision verdict against δ: ``'confirmed'`` (at 95 %), ``'inconclusive'`` or ``'violated'``."""
        return self.collisions.verdict

    @property
    def summaries(self) -> list[stats.BinomialSummary]:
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
    def tube_exit_event(self) -> str:
        """What counts as a tube exit, in words (attribute ``tube_exit_event``)."""
        if self.agents:
            return (f"some agent a leaves its own tube, ||X_a - x_a||_(P_a) > r_a(t) at some grid time "
                    f"(any of {self.agents} per-agent tubes)")
        return "||X - x||_P > r_P(t) at some grid time"

    @property
    def headline(self) -> str:
        """One line: the paths, the collision count with its upper bound and verdict, labelled as an estimate."""
        c = self.collisions
        return (f"Monte-Carlo estimate from {self.paths} paths: {c.count} collisions (95 % upper bound "
                f"{c.cp_upper:.3g} against delta = {self.delta:g}: {c.verdict})")

    def _summary(self) -> list[tuple[str, object]]:
        """The rows of :meth:`__repr__` and :meth:`_repr_html_` (Monte-Carlo estimates, labelled so)."""
        rows = [("collisions", self.headline)]
        for what, s in (("tube exits", self.tube_exits), ("applied-input exits", self.applied)):
            if s is not None:
                rows.append((what, f"{s.count} (95 % upper bound {s.cp_upper:.3g}: {s.verdict})"))
        return rows + [("mean cost", f"{self.cost.mean:.6g}, 95 % interval [{self.cost.low:.6g}, {self.cost.high:.6g}]"
                                     f" (J_d = {self.cost_deterministic:.6g})"),
                       ("simulation", f"{self.sampler}, step {self.step:g} s, seed {self.seed}, {self.workers} "
                                      f"worker(s), {self.wall_time_s:.3g} s")]

    def __repr__(self) -> str:
        return f"Validation({self.name!r}: " + "; ".join(f"{k} {v}" for k, v in self._summary()) + ")"

    def _repr_html_(self) -> str:
        return html_table(f"Validation of {self.name} (Monte-Carlo estimates)", self._summary())

    @property
    def estimate_note(self) -> str:
        """A sentence saying that the figures are Monte-Carlo estimates."""
        return ESTIMATE_NOTE.format(paths=self.paths, step=self.step)
