"""A certified contraction rate of a nonlinear closed loop over a region (docs/theory.md §4.1, §4.3).

The rate the tube needs is ``c ≥ sup μ_P(J(x, u, x + e))`` over the region
``z = (x, u, e)`` in state box × input box × tracking-error box, with
``J = ∂f/∂x (x, u, x_ref)`` and ``μ_P(J) = λmax(sym(Θ J Θ⁻¹))``, ``P = ΘᵀΘ``.

* :class:`~erosion_cli.tube.measure.MetricMeasure` evaluates ``μ_P`` at points
  (estimates, for sampling and local ascent) and bounds it over boxes (rigorously).
* :func:`sampled_supremum` is the estimate: the best of random samples, a
  bounded local ascent from the best of them and the region's corners.
* :func:`branch_and_bound` splits boxes until every box's bound is within the
  tolerance of the best value found at a point: the maximum of the bounds is
  the certified rate.
* :func:`search_metric` picks a constant metric for the erosion by an SDP over
  Jacobians at points of the region, then the branch and bound certifies it.

The argument is in docs/theory.md §4.1 and §4.3.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import casadi as ca
import numpy as np

from ..errors import InternalError
from .details import CertifiedDetails, MetricSearchDetails, WorstPoint
from .interval import IntervalFunction
from ..model.models import ClosedLoop
from .measure import MetricMeasure, top_eigenvalue
from .region import Region
from .rewrite import rewritten_drift
from .sdp import ConicProgram, bmat


def drift_discontinuity(loop: ClosedLoop, region: Region) -> tuple[str, ...]:
    """The operations through which the drift may jump in the state over the region (empty: it cannot).

    A contraction rate is a bound on the Jacobian, and bounds the drift's
    differences only for a drift that is Lipschitz in the state (docs/theory.md
    §4.3): a jump (``atan2`` across its cut ``x ≤ 0, y = 0``, or any operation of
    :data:`erosion_cli.tube.interval_ops.DISCONTINUOUS`) is invisible to the Jacobian.
    The region's states, inputs and references ``x + e`` are enclosed by one box,
    so an operation that may jump there is reported even if the actual states
    never reach its jump.
    """
    x, u, r, drift = rewritten_drift(loop)
    function = IntervalFunction(ca.Function("f", [x, u, r], [drift]))
    lower = np.concatenate([region.state_lower, region.input_lower, region.state_lower + region.lower[loop.n + loop.p:]])
    upper = np.concatenate([region.state_upper, region.input_upper, region.state_upper + region.upper[loop.n + loop.p:]])
    state = np.zeros(function.n_in, bool)
    state[:loop.n] = True
    jumps, names = function.may_jump(lower, upper, state)
    return names if jumps.any() else ()


@dataclass(frozen=True)
class Supremum:
    """The sampled estimate of ``sup μ_P`` over a region.

    Attributes
    ----------
    raw : float
        Largest value over the random samples (1/s).
    refined : float
        Largest over the samples, the corners and the local ascents (1/s).
    point : ndarray, shape (2n + p,)
        Where ``refined`` is attained.
    peaks : ndarray, shape (m, 2n + p)
        End points of the local ascents, best first.
    samples : int
    """

    raw: float
    refined: float
    point: np.ndarray
    peaks: np.ndarray
    samples: int


def sampled_supremum(measure: MetricMeasure, region: Region, samples: int, seed: int,
                     starts: int = 20) -> Supremum:
    """Random samples, the region's corners and a local ascent from the best of both (an estimate).

    The samples are drawn by :meth:`Region.sample` with ``numpy.random.default_rng(seed)``;
    the ascents start from the ``starts`` best samples and the 3 best corners.
    """
    rng = np.random.default_rng(seed)
    z = region.sample(rng, samples)
    mu = measure.values(z)
    corners = measure.corners(region)
    mu_c = measure.values(corners)
    starts_at = np.vstack([z[np.argsort(mu)[::-1][:starts]], corners[np.argsort(mu_c)[::-1][:3]]])
    ascents = [measure.local_maximum(start, region) for start in starts_at]
    values = np.array([v for v, _ in ascents])
    peaks = np.array([at for _, at in ascents])[np.argsort(values)[::-1]]
    candidates = [(float(mu.max()), z[int(np.argmax(mu))]), (float(mu_c.max()), corners[int(np.argmax(mu_c))]),
                  *ascents]
    best, point = max(candidates, key=lambda item: item[0])
    return Supremum(float(mu.max()), best, point, peaks, samples)


@dataclass(frozen=True)
class Certificate:
    """Outcome of :func:`branch_and_bound`.

    Attributes
    ----------
    bound : float
        ``sup μ_P ≤ bound`` over the region (1/s): a proof, also when not ``converged``.
    best : float
        Largest μ_P found at a point (the sampled supremum or a box centre), 1/s.
    best_point : ndarray, shape (2n + p,)
    boxes : int
        Boxes evaluated.
    seconds : float
    converged : bool
        Whether ``bound ≤ best + gap allowance`` was reached within the box budget.
    enclosure : str
        How boxes were bounded.
    parts : ndarray, shape (m,)
        ``sup μ_P ≤ parts[k]`` over the k-th piece (one entry, ``bound``, for a single region).
    """

    bound: float
    best: float
    best_point: np.ndarray
    boxes: int
    seconds: float
    converged: bool
    enclosure: str
    parts: np.ndarray


def allowed_gap(best: float, tolerance: float, scale: float) -> float:
    """``tolerance · max(|best|, scale)``: the stopping gap between the bound and the best value.

    With ``scale = 1/T``, near a zero rate an extra Δc ≤ tolerance/T in the
    rate changes the c ≥ 0 radius r(T) by at most the factor e^{ΔcT} ≤ e^{tolerance}.
    """
    return tolerance * max(abs(best), scale)


def _raised(best: float, best_point: np.ndarray, value: np.ndarray, lower: np.ndarray,
            upper: np.ndarray) -> tuple[float, np.ndarray]:
    """The best value at a point and where: raised to the largest box-centre ``value`` (k,) above it."""
    if value.size and value.max() > best:
        k = int(np.argmax(value))
        return float(value[k]), 0.5 * (lower[k] + upper[k])
    return best, best_point


def _halves(lower: np.ndarray, upper: np.ndarray, dim: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Boxes (m, 2n + p) each cut at the midpoint of coordinate ``dim`` (m,): lower halves, then upper halves."""
    rows = np.arange(lower.shape[0])
    mid = 0.5 * lower[rows, dim] + 0.5 * upper[rows, dim]
    left_hi, right_lo = upper.copy(), lower.copy()
    left_hi[rows, dim] = mid
    right_lo[rows, dim] = mid
    return np.vstack([lower, right_lo]), np.vstack([left_hi, upper])


def _checked(final: float, best: float, best_point: np.ndarray) -> float:
    """The final bound, refused when it is below the best value found at a point (1/s).

    Raises
    ------
    InternalError
        When ``final < best`` (or is NaN): the enclosure is wrong for this model.
    """
    if not final >= best:
        raise InternalError(
            f"the certified bound {final:+.6g} 1/s of the contraction rate is below the value {best:+.6g} 1/s "
            f"found at a point of the region (z = {np.array2string(best_point, precision=4)}): the interval "
            f"enclosure is wrong for this model; no rate is certified (please report it with the scenario)")
    return final


def _enclosure(measure: MetricMeasure) -> str:
    """How :meth:`MetricMeasure.bounds` bounds boxes, in words (stored as ``enclosure``)."""
    return ("interval arithmetic intersected with the mean-value form" if measure.continuous
            else "interval arithmetic") + "; lambda_max by Weyl's inequality, the matrix box's vertices" + \
        (" and the mean-value form in the centre's eigenbasis" if measure.continuous else "")


def branch_and_bound(measure: MetricMeasure, region: Region, best: float, best_point: np.ndarray,
                     tolerance: float, scale: float, max_boxes: int, batch: int = 1024,
                     pieces: list[Region] | None = None) -> Certificate:
    """Certified upper bound of μ_P over ``region`` (or the union of ``pieces``) by branch and bound.

    Boxes whose bound exceeds ``best + allowed_gap(best)`` are split, the
    largest bounds first, ``batch`` at a time, each at the midpoint of the
    coordinate that contributes most to its enclosure's width. Box centres
    raise ``best``. Stops when no box is above the allowance or after
    ``max_boxes`` boxes; the bound is the largest over all final boxes, and
    each piece's bound the largest over the final boxes split from it.

    Parameters
    ----------
    region : Region
        Holds every piece (its rounding allowance is used for all boxes).
    best, best_point : float, ndarray (2n + p,)
        The best value found at a point so far, and where (e.g. from :func:`sampled_supremum`).
    tolerance, scale : float
        See :func:`allowed_gap`.
    max_boxes : int
        Budget of evaluated boxes.
    pieces : list of Region, optional
        Boxes inside ``region`` whose union is bounded instead of ``region`` (e.g. the
        neighbourhood of a plan, :mod:`erosion_cli.ocp.plan_rate`).
    """
    start = time.perf_counter()
    allowance = measure.rounding_allowance(region)
    faces = [measure.faces(piece) for piece in (pieces if pieces is not None else [region])]
    lower, upper = np.vstack([lo for lo, _ in faces]), np.vstack([hi for _, hi in faces])
    owner = np.concatenate([np.full(lo.shape[0], k) for k, (lo, _) in enumerate(faces)])
    bound, value, score = measure.bounds(lower, upper, best + allowed_gap(best, tolerance, scale), allowance)
    boxes = bound.size
    best, best_point = _raised(best, best_point, value, lower, upper)
    closed = np.full(len(faces), -np.inf)  # per piece, the largest bound of its boxes that need no split
    while True:
        target = best + allowed_gap(best, tolerance, scale)
        keep = bound > target
        np.maximum.at(closed, owner[~keep], bound[~keep])
        lower, upper, bound, score, owner = lower[keep], upper[keep], bound[keep], score[keep], owner[keep]
        if not keep.any() or boxes >= max_boxes:
            break
        take = np.argsort(bound)[::-1][:max(1, min(batch, (max_boxes - boxes) // 2))]
        rest = np.setdiff1d(np.arange(bound.size), take)
        new_lower, new_upper = _halves(lower[take], upper[take], np.argmax(score[take], axis=1))
        new_bound, value, new_score = measure.bounds(new_lower, new_upper, target, allowance)
        boxes += new_bound.size
        best, best_point = _raised(best, best_point, value, new_lower, new_upper)
        lower, upper = np.vstack([lower[rest], new_lower]), np.vstack([upper[rest], new_upper])
        bound, score = np.concatenate([bound[rest], new_bound]), np.vstack([score[rest], new_score])
        owner = np.concatenate([owner[rest], owner[take], owner[take]])
    parts = closed.copy()
    np.maximum.at(parts, owner, bound)
    final = _checked(float(parts.max()), best, best_point)
    return Certificate(final, best, best_point, boxes, time.perf_counter() - start,
                       bool(final <= best + allowed_gap(best, tolerance, scale)), _enclosure(measure), parts)


def metric_sdp(jacobians: np.ndarray, selectors: list[np.ndarray],
               max_condition: float) -> Callable[[float], np.ndarray | None]:
    """The erosion-optimal metric for given Jacobians at a rate c, as a function of c.

    ``min t  s.t.  P ⪯ I,  P ⪰ I/max_condition,  J_iᵀP + P J_i ⪯ 2cP (all i),
    [[P, Cᵀ], [C, tI]] ⪰ 0 (all C)``: the metric in which every J_i has rate c
    and the tube's extent in the obstacles' coordinates, ``sqrt(λmax(C P⁻¹ Cᵀ)) ≤ sqrt(t)``,
    is smallest (σ_P ≤ σ by ``P ⪯ I``); stated in Clarabel's conic form by
    :mod:`erosion_cli.tube.sdp`.

    Parameters
    ----------
    jacobians : ndarray, shape (k, n, n)
    selectors : list of ndarray, shape (d, n)
    max_condition : float

    Returns
    -------
    callable
        ``solve(c)``: the metric (n, n), symmetrised with its eigenvalues clipped to
        ``[λmax/max_condition, λmax]``, or None when infeasible or failed.
    """
    n = jacobians.shape[1]

    def solve(c: float) -> np.ndarray | None:
        prog = ConicProgram()
        P = prog.symmetric(n)
        t = prog.variable()
        prog.psd(np.eye(n) - P)
        prog.psd(P - np.eye(n) / max_condition)
        for J in jacobians:
            prog.psd(2 * float(c) * P - J.T @ P - P @ J)
        for C in selectors:
            prog.psd(bmat([[P, C.T], [C, t * np.eye(C.shape[0])]]))
        sol = prog.minimize(t)
        if not sol.ok:
            return None
        S = sol.value(P)
        w, V = np.linalg.eigh(0.5 * (S + S.T))
        if not w.max() > 0:
            return None
        return (V * np.clip(w, w.max() / max_condition, None)) @ V.T

    return solve


@dataclass(frozen=True)
class MetricSearch:
    """A constant metric chosen for the erosion from Jacobians at points of the region.

    Attributes
    ----------
    metric : ndarray, shape (n, n)
    rate : float
        Largest μ_P over the points the SDP saw (1/s), an estimate.
    points : int
        Number of points (Jacobians) in the last SDP.
    rounds : int
        Rounds of adding the worst points found by sampling in the new metric.
    """

    metric: np.ndarray
    rate: float
    points: int
    rounds: int


def _measures(jacobians: np.ndarray, P: np.ndarray) -> np.ndarray:
    theta = np.linalg.cholesky(P).T
    inverse = np.linalg.inv(theta)
    A = theta @ jacobians @ inverse
    return top_eigenvalue(0.5 * (A + np.swapaxes(A, 1, 2)))


def _search_points(euclid: MetricMeasure, region: Region, identity: Supremum, seed: int) -> np.ndarray:
    """The first points of :func:`search_metric`, (m, 2n + p): 400 random ones snapped to vertices in the affine
    coordinates, the corners in the active coordinates and the identity metric's local maxima."""
    rng = np.random.default_rng(seed + 1)
    random = region.sample(rng, 400)
    snap = euclid.affine  # the maximum is at a vertex in these: draw the points there
    random[:, snap] = np.where(rng.random((400, int(snap.sum()))) < 0.5, region.lower[snap], region.upper[snap])
    return np.vstack([random, euclid.corners(region, 256), identity.peaks])


def _best_metric_for(J: np.ndarray, selectors: list[np.ndarray], max_condition: float, identity_rate: float,
                     erosion: Callable[[float, np.ndarray], float], grid: int) -> tuple[float, float, np.ndarray]:
    """``(erosion, rate, P)`` of the best :func:`metric_sdp` metric for the Jacobians ``J`` (k, n, n).

    The rate c runs over a grid between their largest spectral abscissa and the larger of ``identity_rate`` and
    their Euclidean measure; the best grid point is refined by a bounded scalar search. Each metric is scored by
    ``erosion(max_i μ_P(J_i), P)``.
    """
    from scipy.optimize import minimize_scalar

    n = J.shape[1]
    solve = metric_sdp(J, selectors, max_condition)
    low = float(np.max(np.linalg.eigvals(J).real))
    high = max(identity_rate, float(_measures(J, np.eye(n)).max()))
    cache: dict[float, tuple[float, float, np.ndarray]] = {}

    def score(c: float) -> float:
        if c not in cache:
            P = solve(c)
            if P is None:
                cache[c] = (np.inf, c, np.eye(n))
            else:
                rate = float(_measures(J, P).max())
                cache[c] = (erosion(rate, P), rate, P)
        return cache[c][0]

    span = high - low
    cs = low + span * np.linspace(0.0, 1.0, grid + 1)[1:]
    values = [score(float(c)) for c in cs]
    k = int(np.argmin(values))
    if np.isfinite(values[k]) and span > 0:
        lo = cs[k - 1] if k > 0 else low + 1e-6 * span
        hi = cs[k + 1] if k + 1 < len(cs) else high
        minimize_scalar(score, bounds=(float(lo), float(hi)), method="bounded", options={"xatol": 1e-3 * span})
    return min(cache.values(), key=lambda item: item[0])


def search_metric(loop: ClosedLoop, region: Region, identity: Supremum, erosion: Callable[[float, np.ndarray], float],
                  selectors: list[np.ndarray], samples: int, seed: int, max_condition: float = 1e4,
                  rounds: int = 4, grid: int = 9) -> MetricSearch:
    """The metric minimising the erosion over Jacobians at points of the region (an estimate to certify).

    Points: 400 random ones (at random vertices in the affine coordinates, where
    the maximum is), the corners in the active coordinates and the identity
    metric's local maxima. For each candidate rate c on a grid between
    the largest spectral abscissa of the Jacobians and the identity's rate,
    :func:`metric_sdp` gives the erosion-optimal metric P(c), scored by
    ``erosion(max_i μ_P(J_i), P)``; the best grid point is refined by a bounded
    scalar search. The region is then sampled in the chosen metric; where that
    finds a larger μ_P than the points gave, its worst points join the points
    and the search is repeated (at most ``rounds`` times).

    Parameters
    ----------
    identity : Supremum
        The sampled supremum in the identity metric.
    erosion : callable
        ``erosion(c, P)``: the largest erosion over the horizon for rate c in metric P.
    selectors : list of ndarray (d, n)
        The obstacles' coordinate selectors.
    samples, seed : int
        Sampling of the region in each new metric.
    """
    euclid = MetricMeasure(loop, np.eye(loop.n))
    points = _search_points(euclid, region, identity, seed)
    best: tuple[float, float, np.ndarray] = (erosion(identity.refined, np.eye(loop.n)), identity.refined, np.eye(loop.n))
    done = 0
    for done in range(1, rounds + 1):
        _, rate, P = _best_metric_for(euclid.jacobians(points), selectors, max_condition, identity.refined, erosion,
                                      grid)
        found = sampled_supremum(MetricMeasure(loop, P), region, samples, seed + 1 + done)
        best = (erosion(found.refined, P), found.refined, P) if erosion(found.refined, P) < best[0] else best
        if found.refined <= rate + 1e-3 * max(abs(rate), 1.0):
            break
        points = np.vstack([points, found.peaks[:10], found.point])
    return MetricSearch(best[2], best[1], int(points.shape[0]), done)


@dataclass(frozen=True)
class CertifiedRate:
    """A rate certified over a region, its metric and the facts to store.

    Attributes
    ----------
    rate : float
        ``sup μ_P(J) ≤ rate`` over the region (1/s).
    metric : ndarray, shape (n, n)
    details : CertifiedDetails
        The estimates, the certified bound and its gap, the branch and bound's figures, the best point, and
        for ``metric: search`` the identity metric's figures next to the searched one's.
    """

    rate: float
    metric: np.ndarray
    details: CertifiedDetails


def point_details(region: Region, z: np.ndarray) -> WorstPoint:
    """A point ``z`` (2n + p,) of the region as its state, input and reference."""
    x, u, r = region.split(np.atleast_2d(z))
    return WorstPoint(x[:, 0].tolist(), u[:, 0].tolist(), r[:, 0].tolist())


def _certify_metric(loop: ClosedLoop, region: Region, P: np.ndarray, samples: int, seed: int, tolerance: float,
                    scale: float, max_boxes: int) -> tuple[Supremum, Certificate]:
    measure = MetricMeasure(loop, P)
    found = sampled_supremum(measure, region, samples, seed)
    return found, branch_and_bound(measure, region, found.refined, found.point, tolerance, scale, max_boxes)


def certified_rate(loop: ClosedLoop, region: Region, erosion: Callable[[float, np.ndarray], float],
                   selectors: list[np.ndarray], T: float, *, samples: int, seed: int, tolerance: float,
                   metric: str, max_boxes: int) -> CertifiedRate:
    """The certified rate over a region (``tube.rate: {method: interval, ...}``).

    Parameters
    ----------
    loop : ClosedLoop
    region : Region
    erosion : callable
        ``erosion(c, P)``, the largest erosion over the horizon (to compare metrics).
    selectors : list of ndarray (d, n)
        The obstacles' coordinate selectors (for the metric search).
    T : float
        Horizon (s): the gap allowance near a zero rate is ``tolerance / T``.
    samples, seed : int
        Random points for the best value at a point, and their generator's seed.
    tolerance : float
        Relative gap between the certified bound and the best value at which the search stops.
    metric : {'identity', 'search'}
    max_boxes : int
        Budget of the branch and bound (its bound is sound whenever it stops).
    """
    start = time.perf_counter()
    scale = 1.0 / T
    identity = np.eye(loop.n)
    found, cert = _certify_metric(loop, region, identity, samples, seed, tolerance, scale,
                                  max_boxes)
    P, extra = identity, None
    if metric == "search":
        search = search_metric(loop, region, found, erosion, selectors, min(samples, 20_000), seed)
        found_s, cert_s = _certify_metric(loop, region, search.metric, samples, seed, tolerance,
                                          scale, max_boxes)
        e_identity, e_search = erosion(cert.bound, identity), erosion(cert_s.bound, search.metric)
        extra = MetricSearchDetails(
            identity_sampled_refined=found.refined, identity_certified=cert.bound, identity_erosion=e_identity,
            search_certified=cert_s.bound, search_erosion=e_search, search_cond=float(np.linalg.cond(search.metric)),
            search_points=search.points, search_rounds=search.rounds,
            metric_chosen="searched" if e_search < e_identity else "identity (the searched metric's certified "
                                                                   "erosion is not smaller)")
        if e_search < e_identity:
            P, found, cert = search.metric, found_s, cert_s
    details = CertifiedDetails(
        samples=samples, seed=seed, tolerance=tolerance, metric_option=metric, region=region.details(),
        sampled_raw=found.raw, sampled_refined=found.refined, best=cert.best, certified_bound=cert.bound,
        gap=cert.bound - cert.best, relative_gap=(cert.bound - cert.best) / max(abs(cert.best), scale),
        boxes=cert.boxes, seconds=cert.seconds, converged=cert.converged, enclosure=cert.enclosure,
        cond=float(np.linalg.cond(P)), total_seconds=time.perf_counter() - start,
        worst=point_details(region, cert.best_point), search=extra)
    return CertifiedRate(cert.bound, P, details)
