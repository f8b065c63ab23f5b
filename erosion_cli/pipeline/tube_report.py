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

from ..model.models import ClosedLoop
from ..simulate.montecarlo import ou_transition, psd_factor
from ..tube.radius import Tube
from .solving import set_up
from .tube_design import coordinate_sets
from ..scenario.schema import Scenario
from ..tube.radius import TubeRadius, best_epsilon, log_term, selector, tube_radius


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
    radius : ndarray, shape (N+1,), or (k, N+1) per agent
        ``r_P(t)``, or each agent's ``r_a(t)``.
    erosion : ndarray, shape (N+1,)
        The largest erosion depth in obstacle coordinates.
    coordinates : tuple of int
        State indices of the obstacle coordinates with the largest erosion scale (per agent: of the
        set with the largest depth).
    sweep : list of (epsilon, window, radius_T)
        The radius at T over a grid of ε (and Δt for c < 0); per agent, agent 0's.
    best_epsilon : float
        The ε minimising the radius for the scenario's window (what ``epsilon: auto`` takes); per
        agent, agent 0's.
    tightness : Tightness or None
    bound : str
        The bound in use (``tube.bound``, docs/theory.md §13): ``theorem1`` or ``gaussian`` (``mixed`` when
        per-agent tubes use different ones).
    bound_erosions : dict
        The erosion at T in ``coordinates`` (per agent: of the widest set) under each bound computed, by name.
    """

    design: Tube
    t: np.ndarray
    radius: np.ndarray
    erosion: np.ndarray
    coordinates: tuple[int, ...]
    sweep: list[tuple[float, float, float]]
    best_epsilon: float
    tightness: Tightness | None
    bound: str
    bound_erosions: dict[str, float]

    def as_json(self) -> dict:
        """The keys documented for ``erosion tube --json``."""
        d = self.design
        out = {
            "rate": d.contraction.rate,
            "method": d.contraction.method,
            "certified": d.contraction.certified,
            "structure": d.contraction.structure,
            "metric_condition": float(np.linalg.cond(d.contraction.metric)),
        }
        if d.agents is None:
            out |= {"split": "none", "sigma": d.radius.sigma, "n": d.radius.n, "delta": d.radius.delta,
                    "epsilon": d.radius.epsilon, "window": d.radius.window}
        else:  # one entry per agent
            a = d.agents
            out |= {"split": "agents", "delta": a.delta, "agent_delta": a.radii[0].delta,
                    "rates": [r.c for r in a.radii], "sigma": [r.sigma for r in a.radii], "n": [r.n for r in a.radii],
                    "epsilon": [r.epsilon for r in a.radii], "window": [r.window for r in a.radii],
                    "position_depth_max": a.position_depth(self.t[-1]).tolist()}
        out |= {
            "radius_start": float(self.radius[..., 0].min()),
            "radius_min": float(self.radius.min()),
            "radius_max": float(self.radius.max()),
            "erosion_start": float(self.erosion[0]),
            "erosion_min": float(self.erosion.min()),
            "erosion_max": float(self.erosion.max()),
            "erosion_final": float(self.erosion[-1]),
            "best_epsilon": self.best_epsilon,
            "bound": self.bound,
            "bound_erosions": dict(self.bound_erosions),
        }
        if self.tightness is not None:
            k = self.tightness
            out["tightness"] = {"ratio": k.ratio, "statistic": k.statistic, "statistic_kind": k.statistic_kind,
                                "paths": k.paths, "substeps": k.substeps, "tube_exits": k.exits,
                                "ratios": {b: v / k.statistic for b, v in self.bound_erosions.items()}}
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
    blocks : list of tuple of int
        The states of each tube: one block of all states for a joint tube, one per agent otherwise.
    thetas : list of ndarray, shape (n_a, n_a)
        ``‖e_a‖_{P_a} = ‖Θ_a e_a‖`` for each block.
    C : ndarray, shape (k, n)
        Selector of the obstacle coordinates.
    radius : ndarray, shape (blocks, M + 1)
        Each tube's radius r_P at the steps.
    """

    Phi: np.ndarray
    L: np.ndarray
    blocks: list
    thetas: list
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
            Paths that leave a tube (any block's ‖e_a‖_{P_a} > r_a) at some step.
        norms_P, norms_C : ndarray, shape (record, M + 1)
            Of the first ``record`` paths: ‖e‖_P for a joint tube, or the largest ratio ‖e_a‖_{P_a} / r_a over
            the agents; and the deviation in obstacle coordinates.
        """
        M = self.radius.shape[1] - 1
        e = np.zeros((self.Phi.shape[0], size))
        sup = np.zeros(size)
        out = np.zeros(size, bool)
        norms_P = np.zeros((record, M + 1))
        norms_C = np.zeros((record, M + 1))
        for j in range(1, M + 1):
            e = self.Phi @ e + self.L @ rng.standard_normal((self.L.shape[1], size))
            Ce = self.C @ e
            dev = np.sqrt(np.einsum("ij,ij->j", Ce, Ce))
            norms = [np.linalg.norm(theta @ e[list(b)], axis=0) for b, theta in zip(self.blocks, self.thetas)]
            np.maximum(sup, dev, out=sup)
            for a, norm in enumerate(norms):
                out |= norm > self.radius[a, j]
            normP = norms[0] if len(norms) == 1 else np.max([v / self.radius[a, j] for a, v in enumerate(norms)], axis=0)
            norms_P[:, j] = normP[:record]
            norms_C[:, j] = dev[:record]
        return sup, int(out.sum()), norms_P, norms_C


def _deviation_process(loop: ClosedLoop, design: Tube, C: np.ndarray, t: np.ndarray, step: float) -> _DeviationProcess:
    """The exact deviation process of a linear loop on the grid t (M+1,) of ``step`` s, with the tube it is held to."""
    Phi, Q = ou_transition(loop.A_cl, loop.noise, step)
    if design.agents is None:
        blocks = [tuple(range(loop.n))]
        thetas = [np.linalg.cholesky(design.contraction.metric).T]  # ‖e‖_P = ‖Θ e‖
        r = np.asarray(design.radius(t), float)[None, :]
    else:  # each agent's ‖e_a‖_{P_a} against its own r_a(t)
        blocks = list(design.agents.states)
        thetas = [np.linalg.cholesky(c.metric).T for c in design.agents.contractions]
        r = design.agents.radius(t)
    return _DeviationProcess(Phi, psd_factor(Q), blocks, thetas, C, r)


def _simulate_chunks(deviation: _DeviationProcess, paths: int, seed: int, keep: int,
                     chunk: int) -> tuple[np.ndarray, int, list, list]:
    """``paths`` paths in chunks, chunk c seeded by the c-th child of ``SeedSequence(seed)``: the sups (paths,),
    the exits, and the norms of the first ``keep`` paths (lists of (k, M+1) arrays, in P and in C)."""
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
    return sups, exits, kept_P, kept_C


def deviation_tightness(
    loop: ClosedLoop,
    design: Tube,
    C: np.ndarray,
    erosion_max: float,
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
        For per-agent tubes a path exits when any agent leaves its own tube.
    C : ndarray, shape (d, n)
        Coordinates in which the deviation is measured.
    erosion_max : float
        The erosion there at T, compared with the simulated deviation.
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
    deviation = _deviation_process(loop, design, C, t, T / M)
    sups, exits, kept_P, kept_C = _simulate_chunks(deviation, paths, seed, keep, chunk)
    delta = design.radius.delta if design.agents is None else design.agents.delta
    if paths >= 10 / delta:
        statistic, kind = float(np.quantile(sups, 1 - delta)), "quantile"
    else:
        statistic, kind = float(sups.max()), "maximum"
    return Tightness(paths, substeps, statistic, kind, erosion_max / statistic, exits, t,
                     np.vstack(kept_P) if kept_P else np.zeros((0, M + 1)),
                     np.vstack(kept_C) if kept_C else np.zeros((0, M + 1)))


def explore(s: Scenario, paths: int | None = None, substeps: int = 2, seed: int = 0) -> TubeReport:
    """Tube report of a validated scenario, with the tightness when ``paths`` is given."""
    setup = set_up(s)
    loop, obstacles, workspace, design = setup.loop, setup.obstacles, setup.workspace, setup.tube
    T = float(s.horizon.T)
    t = np.linspace(0.0, s.horizon.T, s.horizon.intervals + 1)
    if design.agents is None:
        sets = coordinate_sets(obstacles, workspace)
        axes = max(sets.values(), key=lambda a: design.scales_for(a)) if sets else tuple(range(loop.n))
        C, erosion_max = selector(axes, loop.n), float(design.radius(T)) * design.scales_for(axes)
        settings, radius = design.radius, design.radius(t)
    else:  # the set with the largest depth at T, in its own coordinates; the sweep of agent 0's radius
        widest = max(setup.problem.sets, key=lambda st: float(design.depth(st.name, T)))
        axes, C, erosion_max = widest.axes, widest.selector(loop.n), float(design.depth(widest.name, T))
        settings, radius = design.agents.radii[0], design.agents.radius(t)
    tightness = None
    if paths:
        tightness = deviation_tightness(loop, design, C, erosion_max, T, s.horizon.intervals, paths,
                                        substeps, seed, keep=min(paths, KEEP_FOR_PLOTS))
    best = best_epsilon(settings.n, log_term(settings.c, settings.T, settings.delta, settings.window))
    bound, erosions = bound_erosions(design, T, axes if design.agents is None else widest.name)
    return TubeReport(design, t, radius, design.erosion(t), axes, radius_sweep(settings), best, tightness,
                      bound, erosions)


def bound_erosions(design: Tube, T: float, where: tuple[int, ...] | str) -> tuple[str, dict[str, float]]:
    """The bound in use and the erosion at T under each bound computed (docs/theory.md §13).

    ``where``: the state coordinates of a joint tube's erosion, or the set whose depth per-agent tubes give.
    The Gaussian figure is given only when every tube has one.
    """
    radii = [design.radius] if design.agents is None else list(design.agents.radii)
    if design.agents is None:
        weights = [design.scales_for(where)]
    else:
        weights = list(np.asarray(design.agents.scales[where], float))
    out = {"theorem1": float(sum(w * float(r.theorem1(T)) for w, r in zip(weights, radii)))}
    if all(r.gaussian is not None for r in radii):
        out["gaussian"] = float(sum(w * float(r.gaussian(T)) for w, r in zip(weights, radii)))
    used = {r.bound for r in radii}
    return (used.pop() if len(used) == 1 else "mixed"), out
