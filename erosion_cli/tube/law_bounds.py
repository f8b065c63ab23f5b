"""Applied-input limits for nonlinear laws: how far the law moves on the tube, and between nodes (docs/theory.md §6.3).

For a law ``w(x, u, x_ref)`` the applied input of the process is ``w(X_t, u, x_ref)``
and its nominal value ``w(x_t, u, x_ref)``. Along the segment from ``x_t`` to
``X_t = x_t + d`` (u and x_ref held),

    |w_i(X_t) − w_i(x_t)| ≤ sup_s ‖∇_x w_i(x_t + s d) Θ⁻¹‖ · ‖d‖_P ≤ L_i · r_P(t),

with ``L_i`` the supremum of ``‖∇_x w_i Θ⁻¹‖₂`` over the region, which holds the
segment on the tube (§4.1, §4.5). Between the nodes the nominal applied input
``w_i(x(t), u_k, x_ref,k)`` bows away from its chord by at most ``a_i h²/8``,
``a_i ≥ |d²w_i/dt²|`` over the region (u and x_ref held). Both bounds are suprema over
the region by a branch and bound with interval arithmetic (:func:`supremum_bound`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import casadi as ca
import numpy as np
from scipy.linalg import solve_triangular

from .certify import rewritten_drift, rewritten_law
from .interval import IntervalFunction, norm_bound
from ..model.models import ClosedLoop
from .region import Region


@dataclass(frozen=True)
class LawBounds:
    """Per applied input: the law's gain in the metric and its acceleration between nodes.

    Attributes
    ----------
    gains : ndarray, shape (p,)
        ``L_i ≥ sup ‖∇_x w_i Θ⁻¹‖₂`` over the region (applied units per unit P-norm).
    gains_found : ndarray, shape (p,)
        The largest value found at a point (an estimate, a lower bound of the supremum).
    accelerations : ndarray, shape (p,)
        ``a_i`` with the nominal applied input within ``a_i h²/8`` of its chord on every interval:
        ``sup |d²w_i/dt²|`` over the region, u and x_ref held (applied units/s²), or ``4 sup |dw_i/dt| / h``
        where ``dw_i/dt`` may jump (:func:`law_bounds`).
    boxes : int
        Boxes evaluated by all the branch and bounds.
    """

    gains: np.ndarray
    gains_found: np.ndarray
    accelerations: np.ndarray
    boxes: int


def law_functions(loop: ClosedLoop, P: np.ndarray) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX, ca.SX]:
    """Expressions in ``z = (x, u, e)`` (2n + p): the rows ``∇_x w_i Θ⁻¹`` (p, n), ``d²w/dt²`` (p,), ``w`` (p,)
    and ``dw/dt`` (p,), along the flow with u and x_ref held.

    The reference ``x_ref = x + e`` is held while differentiating in x (the segment
    and the flow between nodes move x with u and x_ref fixed). The law and the drift are
    rebuilt for interval arithmetic (:func:`erosion_cli.tube.certify.rewritten_drift`): the same
    functions, with derivative enclosures that contain the Clarke gradient at kinks.
    """
    n = loop.n
    theta = np.linalg.cholesky(np.asarray(P, float)).T
    inverse = solve_triangular(theta, np.eye(n), lower=False)
    x, u, r, f = rewritten_drift(loop)
    w = rewritten_law(loop, x, u, r)
    e = ca.SX.sym("e", n)
    rows = ca.mtimes(ca.jacobian(w, x), ca.DM(inverse))
    speed = ca.jtimes(w, x, f)
    accel = ca.jtimes(speed, x, f)
    at = lambda expr: ca.densify(ca.substitute(expr, r, x + e))  # noqa: E731
    return ca.vertcat(x, u, e), at(rows), at(accel), at(w), at(speed)


def supremum_bound(function: ca.Function, bound: Callable[[np.ndarray, np.ndarray], np.ndarray],
                   value: Callable[[np.ndarray], np.ndarray], region: Region, tolerance: float,
                   max_boxes: int, batch: int = 256) -> tuple[float, float, int]:
    """An upper bound of a scalar ``g(z) ≥ 0`` over the region by branch and bound.

    Parameters
    ----------
    function : casadi.Function
        Of z (2n + p), with the outputs that g is made of.
    bound : callable
        ``bound(lo, hi)``: an upper bound of g over each box from the outputs' enclosures (k, q) -> (k,).
    value : callable
        ``value(outputs)``: g at points from the outputs there (k, q) -> (k,).
    tolerance : float
        Boxes within ``tolerance · max(best, tiny)`` above the best point value are not split.
    max_boxes : int
        Budget; the bound is sound whenever it stops.

    Returns
    -------
    (bound, best, boxes)
        The largest bound over the final boxes, the largest value at a box centre, boxes evaluated.
    """
    enclosure = IntervalFunction(function)
    active = enclosure.depends.any(axis=0)
    width = np.where(active, region.upper - region.lower, 0.0)
    scale = np.where(width > 0, width, 1.0)

    def evaluate(lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, float]:
        lo, hi = enclosure(lower, upper)
        centre = 0.5 * (lower + upper)
        outputs = np.asarray(function.map(centre.shape[0])(centre.T)).T.reshape(centre.shape[0], -1)
        return bound(lo, hi), float(np.max(value(outputs)))

    lower, upper = region.lower[None, :].copy(), region.upper[None, :].copy()
    b, best = evaluate(lower, upper)
    closed, boxes = 0.0, 1  # g ≥ 0: 0 is below every bound
    while True:
        keep = b > best * (1 + tolerance) + np.finfo(float).tiny
        if (~keep).any():
            closed = max(closed, float(b[~keep].max()))
        lower, upper, b = lower[keep], upper[keep], b[keep]
        if not keep.any() or boxes >= max_boxes:
            return max(closed, float(b.max()) if b.size else closed), best, boxes
        order = np.argsort(b)[::-1]
        take, rest = order[:batch], order[batch:]
        lo_t, hi_t = lower[take], upper[take]
        dim = np.argmax(np.where(active, (hi_t - lo_t) / scale, -1.0), axis=1)
        rows = np.arange(take.size)
        mid = 0.5 * (lo_t[rows, dim] + hi_t[rows, dim])
        left_hi, right_lo = hi_t.copy(), lo_t.copy()
        left_hi[rows, dim] = mid
        right_lo[rows, dim] = mid
        new_lower, new_upper = np.vstack([lo_t, right_lo]), np.vstack([left_hi, hi_t])
        new_b, found = evaluate(new_lower, new_upper)
        best, boxes = max(best, found), boxes + new_b.size
        lower, upper = np.vstack([lower[rest], new_lower]), np.vstack([upper[rest], new_upper])
        b = np.concatenate([b[rest], new_b])


def law_bounds(loop: ClosedLoop, P: np.ndarray, region: Region, inputs: np.ndarray, h: float,
               tolerance: float = 0.02, max_boxes: int = 20_000) -> LawBounds:
    """:class:`LawBounds` of the applied inputs ``inputs`` (indices) over the region; 0 for the others.

    Where ``dw_i/dt`` is continuous (no operation that can jump, e.g. no ``sign`` from a kink of the
    law), ``a_i ≥ sup |d²w_i/dt²|``: a function whose derivative is ``a_i``-Lipschitz stays within
    ``a_i h²/8`` of its chord. Otherwise only ``|dw_i/dt| ≤ v_i`` is used, which keeps it within
    ``v_i h/2`` of its chord (``|g(t) − chord(t)| ≤ 2 v_i t (1 − t/h)``), stored as ``a_i = 4 v_i / h``.

    Raises
    ------
    ValueError
        When the law may jump in the state over the region (its Lipschitz bound would not bound its
        differences), or a bound is not finite (the law or its derivatives undefined somewhere).
    """
    n, p = loop.n, loop.p
    z, rows, accel, w, speed = law_functions(loop, P)
    jumps, names = IntervalFunction(ca.Function("w", [z], [w])).may_jump(
        region.lower, region.upper, np.r_[np.ones(n, bool), np.zeros(n + p, bool)])
    if np.any(jumps):
        raise ValueError(f"the feedback law may jump in the state over the region (through {', '.join(names)}), so "
                         f"no Lipschitz bound holds for its applied input")
    gains, found, accelerations = np.zeros(p), np.zeros(p), np.zeros(p)
    boxes = 0
    for i in inputs:
        gains[i], found[i], k1 = supremum_bound(
            ca.Function("row", [z], [rows[i, :].T]), norm_bound, lambda v: np.linalg.norm(v, axis=1), region,
            tolerance, max_boxes)
        rate = ca.Function("v", [z], [speed[i]])
        smooth = IntervalFunction(rate).continuous
        accelerations[i], _, k2 = supremum_bound(
            ca.Function("a", [z], [accel[i]]) if smooth else rate,
            lambda lo, hi: np.maximum(np.abs(lo), np.abs(hi))[:, 0], lambda v: np.abs(v[:, 0]), region,
            tolerance, max_boxes)
        if not smooth:
            accelerations[i] *= 4 / h
        boxes += k1 + k2
    if not (np.all(np.isfinite(gains)) and np.all(np.isfinite(accelerations))):
        raise ValueError("the feedback law or its derivatives are not bounded over the region (a singularity or "
                         "an unbounded box): no bound on the applied input's deviation")
    return LawBounds(gains, found, accelerations, boxes)
