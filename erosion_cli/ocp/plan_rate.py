"""A contraction rate certified along a plan: over the neighbourhood its tube visits (docs/theory.md §4.7).

The region's rate bounds ``μ_P(J(x, u, x + e))`` over a whole box of states,
inputs and tracking errors; a plan visits a thin part of it. On interval k of
a plan every point the bound of §4.1 needs lies in the box

* states: the hull of ``x_k`` and ``x_{k+1}``, widened by the nominal's bow
  between the nodes (``min(a h²/8, speed h/2)`` from the region's motion
  bounds, §4.5) and by the tube's extent at ``t_{k+1}`` (the radius is
  non-decreasing);
* input: the held ``u_k``;
* tracking error: ``x_ref,k`` minus that state box,

each intersected with the region (the optimiser keeps the tube inside it).
Consecutive intervals are grouped into windows and the windows' hulls are
bounded by one branch and bound (:func:`erosion_cli.tube.certify.branch_and_bound`
over the pieces): the largest bound is the rate along the plan, certified over
that neighbourhood only. It is only a rate for a tube that stays in that
neighbourhood: :func:`plan_rate` of a plan's own tube must not exceed the rate the
plan was solved with (the acceptance test of :mod:`erosion_cli.pipeline.solving`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..tube.certify import MetricMeasure, allowed_gap, branch_and_bound
from ..model.models import ClosedLoop
from .solver import Plan
from ..tube.region import Region

#: Intervals per window of the neighbourhood (the last window may be shorter).
WINDOW_INTERVALS = 10


@dataclass(frozen=True)
class PlanRate:
    """The rate certified over a plan's neighbourhood.

    Attributes
    ----------
    rate : float
        ``sup μ_P ≤ rate`` over the neighbourhood (1/s).
    edges : ndarray, shape (m + 1,)
        Window boundaries, seconds.
    window_rates : ndarray, shape (m,)
        A certified bound of μ_P over each window's box (1/s); ``rate`` is their maximum.
    best : float
        The largest μ_P found at a point of the neighbourhood (an estimate, a lower bound), 1/s.
    boxes : int
    seconds : float
    converged : bool
    """

    rate: float
    edges: np.ndarray
    window_rates: np.ndarray
    best: float
    boxes: int
    seconds: float
    converged: bool


def interval_boxes(plan: Plan, region: Region, extent: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The box of ``z = (x, u, e)`` that the tube visits on each interval of the plan.

    Parameters
    ----------
    plan : Plan
        Nodes ``x`` (N+1, n), held ``u`` (N, p) and ``x_ref`` (N, n).
    region : Region
        With its motion bounds (``speed``, ``acceleration``), which hold over it.
    extent : ndarray, shape (n, N+1)
        The tube's extent along each state at the nodes, ``r_P(t_k) sqrt((P⁻¹)_ii)``.

    Returns
    -------
    lower, upper : ndarray, shape (N, 2n + p)
    """
    h = float(plan.t[1] - plan.t[0])
    bow = np.minimum(region.acceleration * h * h / 8, region.speed * h / 2)
    a, b = plan.x[:-1], plan.x[1:]
    pad = extent[:, 1:].T + bow
    x_lo, x_hi = np.minimum(a, b) - pad, np.maximum(a, b) + pad
    lower = np.hstack([x_lo, plan.u, plan.x_ref - x_hi])
    upper = np.hstack([x_hi, plan.u, plan.x_ref - x_lo])
    return np.clip(lower, region.lower, region.upper), np.clip(upper, region.lower, region.upper)


def plan_rate(loop: ClosedLoop, metric: np.ndarray, plan: Plan, region: Region, extent: np.ndarray, *,
              tolerance: float, max_boxes: int, window: int = WINDOW_INTERVALS) -> PlanRate:
    """The rate certified over the neighbourhood of ``plan`` that the tube with ``extent`` visits.

    Parameters
    ----------
    loop : ClosedLoop
    metric : ndarray, shape (n, n)
        The tube's metric P.
    plan, region, extent
        As in :func:`interval_boxes`.
    tolerance, max_boxes
        As for the region's branch and bound (``tube.rate``); the gap allowance near a zero
        rate is ``tolerance / T``.
    window : int
        Intervals per window.
    """
    start = time.perf_counter()
    lower, upper = interval_boxes(plan, region, extent)
    N = lower.shape[0]
    cuts = list(range(0, N, window)) + [N]
    pieces = [Region(lower[a:b].min(axis=0), upper[a:b].max(axis=0), region.n, region.p, region.has_error)
              for a, b in zip(cuts[:-1], cuts[1:])]
    measure = MetricMeasure(loop, metric)
    centres = np.array([0.5 * (piece.lower + piece.upper) for piece in pieces])
    values = measure.values(centres)
    k = int(np.argmax(values))
    T = float(plan.t[-1])
    cert = branch_and_bound(measure, region, float(values[k]), centres[k], tolerance, 1.0 / T, max_boxes,
                            pieces=pieces)
    return PlanRate(cert.bound, plan.t[cuts], cert.parts, cert.best, cert.boxes, time.perf_counter() - start,
                    bool(cert.bound <= cert.best + allowed_gap(cert.best, tolerance, 1.0 / T)))
