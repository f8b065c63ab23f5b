"""``erosion tube``: the contraction rate, the tube and how tight it is.

Reports the rate and how it was obtained, the metric, σ_P, the radius and the
erosion over time, how the radius depends on the bound's free parameters ε and
Δt, and, for linear closed loops, the tightness of the erosion against the
simulated deviation process ``e = X − x`` (an Ornstein–Uhlenbeck process
``de = A_cl e dt + g dW``, sampled exactly on the grid).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .models import ClosedLoop
from .montecarlo import ou_transition, psd_factor
from .solving import Tube, coordinate_sets, set_up
from .scenario import Scenario
from .tube import TubeRadius, best_epsilon, log_term, selector, tube_radius


#: Paths whose norms are kept for the figure (the paper's Fig. 1 shows 5000).
KEEP_FOR_PLOTS = 5000


@dataclass(frozen=True)
class Tightness:
    """The erosion against the simulated deviation.

    Attributes
    ----------
    paths : int
    substeps : int
        Simulation steps per control interval.
    statistic : float
        Empirical (1−δ)-quantile of ``sup_t ‖C e_t‖`` (or the maximum over the
        paths when there are fewer than 10/δ of them).
    statistic_kind : str
        ``'quantile'`` or ``'maximum'``.
    ratio : float
        Largest erosion divided by ``statistic``: ≥ 1 for a sound tube.
    exits : int
        Paths with ``‖e_t‖_P > r_P(t)`` at some simulated time.
    t : ndarray, shape (M,)
        Simulation times, s.
    norms_P, norms_C : ndarray, shape (k, M)
        ``‖e_t‖_P`` and ``‖C e_t‖`` of the first k paths, for plots.
    """

    paths: int
    substeps: int
    statistic: float
    statistic_kind: str
    ratio: float
    exits: int
    t: np.ndarray
    norms_P: np.ndarray
    norms_C: np.ndarray


@dataclass(frozen=True)
class TubeReport:
    """Everything ``erosion tube`` reports.

    Attributes
    ----------
    design : Tube
    t : ndarray, shape (N+1,)
        Node times, s.
    radius, erosion : ndarray, shape (N+1,)
        ``r_P(t)`` and the largest erosion depth in obstacle coordinates.
    coordinates : tuple of int
        State indices of the obstacle coordinates with the largest erosion scale.
    sweep : list of (epsilon, window, radius_T)
        The radius at T over a grid of ε (and Δt for c < 0).
    best_epsilon : float
        The ε minimising the radius for the scenario's window (what ``epsilon: auto`` takes).
    tightness : Tightness or None
    """

    design: Tube
    t: np.ndarray
    radius: np.ndarray
    erosion: np.ndarray
    coordinates: tuple[int, ...]
    sweep: list[tuple[float, float, float]]
    best_epsilon: float
    tightness: Tightness | None

    def as_json(self) -> dict:
        """The keys documented for ``erosion tube --json``."""
        d = self.design
        out = {
            "rate": d.contraction.rate,
            "method": d.contraction.method,
            "certified": d.contraction.certified,
            "structure": d.contraction.details.get("structure"),
            "metric_condition": float(np.linalg.cond(d.contraction.metric)),
            "sigma": d.radius.sigma,
            "n": d.radius.n,
            "delta": d.radius.delta,
            "epsilon": d.radius.epsilon,
            "window": d.radius.window,
            "radius_start": float(self.radius[0]),
            "radius_min": float(self.radius.min()),
            "radius_max": float(self.radius.max()),
            "erosion_start": float(self.erosion[0]),
            "erosion_min": float(self.erosion.min()),
            "erosion_max": float(self.erosion.max()),
            "erosion_final": float(self.erosion[-1]),
            "best_epsilon": self.best_epsilon,
        }
        if self.tightness is not None:
            k = self.tightness
            out["tightness"] = {"ratio": k.ratio, "statistic": k.statistic, "statistic_kind": k.statistic_kind,
                                "paths": k.paths, "substeps": k.substeps, "tube_exits": k.exits}
        return out


def radius_sweep(settings: TubeRadius) -> list[tuple[float, float, float]]:
    """``r(T)`` over ε ∈ {0.5, …, 0.99} and, for c < 0, Δt from T/1e4 to T/10."""
    epsilons = [0.5, 0.7, 0.8, 0.9, 0.95, 0.99]
    windows = [settings.window] if settings.c >= 0 else sorted(
        {settings.window, *np.geomspace(settings.T * 1e-4, settings.T / 10, 5).tolist()})
    return [(eps, w, float(tube_radius(settings.T, settings.c, settings.sigma, settings.n, settings.T,
                                       settings.delta, eps, w)))
            for w in windows for eps in epsilons]


@dataclass(frozen=True)
class _DeviationProcess:
    """The exact discretisation of a linear loop's deviation e = X − x, and what is measured of it.

    Attributes
    ----------
    Phi : ndarray, shape (n, n)
        Transition matrix over one step.
    L : ndarray, shape (n, m)
        Factor of the step's noise covariance, ``L Lᵀ = Q``.
    Theta : ndarray, shape (n, n)
        ``‖e‖_P = ‖Θ e‖``.
    C : ndarray, shape (k, n)
        Selector of the obstacle coordinates.
    radius : ndarray, shape (M + 1,)
        Tube radius r_P at the steps.
    """

    Phi: np.ndarray
    L: np.ndarray
    Theta: np.ndarray
    C: np.ndarray
    radius: np.ndarray

    def simulate(self, rng: np.random.Generator, size: int, record: int
                 ) -> tuple[np.ndarray, int, np.ndarray, np.ndarray]:
        """Simulate ``size`` paths from e(0) = 0.

        Returns
        -------
        sup : ndarray, shape (size,)
            Largest deviation in the obstacle coordinates over the steps, m.
        exits : int
            Paths with ‖e‖_P > r_P at some step.
        norms_P, norms_C : ndarray, shape (record, M + 1)
            ‖e‖_P and the deviation in obstacle coordinates of the first ``record`` paths.
        """
        M = self.radius.size - 1
        e = np.zeros((self.Phi.shape[0], size))
        sup = np.zeros(size)
        out = np.zeros(size, bool)
        norms_P = np.zeros((record, M + 1))
        norms_C = np.zeros((record, M + 1))
        for j in range(1, M + 1):
            e = self.Phi @ e + self.L @ rng.standard_normal((self.L.shape[1], size))
            Ce = self.C @ e
            dev = np.sqrt(np.einsum("ij,ij->j", Ce, Ce))
            normP = np.linalg.norm(self.Theta @ e, axis=0)
            np.maximum(sup, dev, out=sup)
            out |= normP > self.radius[j]
            norms_P[:, j] = normP[:record]
            norms_C[:, j] = dev[:record]
        return sup, int(out.sum()), norms_P, norms_C



def deviation_tightness(
    loop: ClosedLoop,
    design: Tube,
    axes: tuple[int, ...],
    T: float,
    intervals: int,
    paths: int,
    substeps: int = 2,
    seed: int = 0,
    keep: int = 200,
    chunk: int = 5000,
) -> Tightness:
    """Simulate the deviation process exactly and compare it with the tube.

    Parameters
    ----------
    loop : ClosedLoop
        A linear closed loop.
    design : Tube
    axes : tuple of int
        Obstacle coordinates in which the deviation is measured.
    T : float
        Horizon, s.
    intervals : int
        Control intervals; the simulation takes ``substeps`` steps in each.
    paths : int
    substeps : int
    seed : int
        Seed of ``numpy.random.SeedSequence``; chunk c uses the c-th spawned child.
    keep : int
        Paths whose norms are kept for plotting.
    chunk : int
        Paths simulated at once.
    """
    if not loop.is_linear:
        raise ValueError("--paths simulates the deviation process exactly, which needs a linear closed loop; for a "
                         "nonlinear one the deviation depends on the plan: solve, then `erosion validate` counts "
                         "the tube exits and `erosion plot` draws them")
    M = intervals * substeps
    t = np.linspace(0.0, T, M + 1)
    Phi, Q = ou_transition(loop.A_cl, loop.noise, T / M)
    deviation = _DeviationProcess(Phi, psd_factor(Q), np.linalg.cholesky(design.contraction.metric).T,
                                  selector(axes, loop.n), design.radius(t))
    sups = np.empty(paths)
    exits = 0
    kept_P, kept_C = [], []
    children = np.random.SeedSequence(seed).spawn(-(-paths // chunk))
    for c, child in enumerate(children):
        size = min(chunk, paths - c * chunk)
        record = min(max(keep - c * chunk, 0), size)
        sup, chunk_exits, nP, nC = deviation.simulate(np.random.default_rng(child), size, record)
        sups[c * chunk:c * chunk + size] = sup
        exits += chunk_exits
        if record:
            kept_P.append(nP)
            kept_C.append(nC)
    delta = design.radius.delta
    if paths >= 10 / delta:
        statistic, kind = float(np.quantile(sups, 1 - delta)), "quantile"
    else:
        statistic, kind = float(sups.max()), "maximum"
    erosion_max = float(design.radius(T)) * design.scales_for(axes)
    return Tightness(paths, substeps, statistic, kind, erosion_max / statistic, exits, t,
                     np.vstack(kept_P) if kept_P else np.zeros((0, M + 1)),
                     np.vstack(kept_C) if kept_C else np.zeros((0, M + 1)))


def explore(s: Scenario, paths: int | None = None, substeps: int = 2, seed: int = 0) -> TubeReport:
    """Tube report of a validated scenario, with the tightness when ``paths`` is given."""
    setup = set_up(s)
    loop, obstacles, workspace, design = setup.loop, setup.obstacles, setup.workspace, setup.tube
    t = np.linspace(0.0, s.horizon.T, s.horizon.intervals + 1)
    sets = coordinate_sets(obstacles, workspace)
    axes = max(sets.values(), key=lambda a: design.scales_for(a)) if sets else tuple(range(loop.n))
    settings = design.radius
    tightness = None
    if paths:
        tightness = deviation_tightness(loop, design, axes, float(s.horizon.T), s.horizon.intervals, paths,
                                        substeps, seed, keep=min(paths, KEEP_FOR_PLOTS))
    best = best_epsilon(settings.n, log_term(settings.c, settings.T, settings.delta, settings.window))
    return TubeReport(design, t, settings(t), design.erosion(t), axes, radius_sweep(settings), best,
                       tightness)
