"""Margins in the planner's coordinates z, and certificates on segments (docs/theory.md §7.1).

The margin ``m(z) = min_k (dist_k(z) − c_k)`` of :mod:`erosion_cli.ocp.planner` is
1-Lipschitz; :func:`certify_segments` proves a bound on it along segments by
bisection, and :func:`shortcut` shortens a polyline by segments it has proven.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .planner_records import Keepout

#: Longest span (in vertices of the cell path) a shortcut may replace.
SHORTCUT_SPAN = 96


@dataclass(frozen=True)
class FreeSpace:
    """Margins in the coordinates z; the eroded box is ``[lo, hi]``."""

    keepouts: tuple[Keepout, ...]
    lo: np.ndarray
    hi: np.ndarray

    def margins(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``min_k (dist_k(z) − c_k)`` (k,) and the arg-min keepout (k,) (−1 without keepouts)."""
        k = z.shape[1]
        if not self.keepouts:
            return np.full(k, np.inf), np.full(k, -1)
        values = np.empty((len(self.keepouts), k))
        for i, o in enumerate(self.keepouts):
            d = np.asarray(o.distance(z), float).reshape(-1)
            if d.size != k:
                raise ValueError(f"keepout {o.name!r}: distance returned {d.size} values for {k} points")
            values[i] = d - o.clearance
        arg = np.argmin(values, axis=0)
        return values[arg, np.arange(k)], arg

    def face_margin(self, z: np.ndarray) -> np.ndarray:
        """Distance of points z (d, k) to the eroded box's faces (k,), negative outside."""
        return np.minimum(z - self.lo[:, None], self.hi[:, None] - z).min(axis=0)

    def margin_at(self, p: np.ndarray) -> float:
        """Margin of one point (d,), the eroded box's faces included."""
        m, _ = self.margins(p[:, None])
        return float(min(m[0], self.face_margin(p[:, None])[0]))


def certify_segments(
    scene: FreeSpace, a: np.ndarray, b: np.ndarray, tau: np.ndarray, min_length: float, gap: float = np.inf
) -> tuple[np.ndarray, np.ndarray]:
    """Prove ``m(z) ≥ τ`` on segments by bisection with the Lipschitz bound.

    On a piece of length L with end margins m0, m1, a 1-Lipschitz m is at
    least ``(m0 + m1 − L)/2``; a piece where that falls short of τ is halved,
    and a segment fails when a sample is below τ or a piece shorter than
    ``min_length`` still falls short. With a finite ``gap``, pieces are also
    halved until the bound is within ``gap`` of the smallest margin sampled on
    the segment (or they are shorter than ``min_length``), so that the bound is
    close to the true minimum. The box faces are not included (their margin is
    linear along a segment: check the endpoints).

    Parameters
    ----------
    a, b : ndarray, shape (d, S)
        Segment ends.
    tau : ndarray, shape (S,)
        Required margin per segment.
    min_length : float
        Shortest piece, in the units of z.
    gap : float
        Accuracy sought for the bound.

    Returns
    -------
    ok : ndarray of bool, shape (S,)
    bound : ndarray, shape (S,)
        Certified lower bound of the margin on each segment that passed (−inf otherwise).
    """
    S = a.shape[1]
    ok, bound = np.ones(S, bool), np.full(S, np.inf)
    if S == 0:
        return ok, bound
    (m_a, _), (m_b, _) = scene.margins(a), scene.margins(b)
    sampled = np.minimum(m_a, m_b)
    length = np.linalg.norm(b - a, axis=0)
    seg, t0, t1, m0, m1 = np.arange(S), np.zeros(S), np.ones(S), m_a, m_b
    while seg.size:
        piece = length[seg] * (t1 - t0)
        lower = np.minimum((m0 + m1 - piece) / 2.0, np.minimum(m0, m1))
        safe = lower >= tau[seg]
        short = piece < min_length
        close = True if np.isinf(gap) else lower >= sampled[seg] - gap
        done = safe & (close | short)
        np.minimum.at(bound, seg[done], lower[done])
        ok[seg[(np.minimum(m0, m1) < tau[seg]) | (~safe & short)]] = False
        keep = ~done & ok[seg]
        seg, t0, t1, m0, m1 = seg[keep], t0[keep], t1[keep], m0[keep], m1[keep]
        if not seg.size:
            break
        tm = (t0 + t1) / 2.0
        mm, _ = scene.margins(a[:, seg] + tm * (b[:, seg] - a[:, seg]))
        np.minimum.at(sampled, seg, mm)
        seg, t0, t1, m0, m1 = (np.concatenate([seg, seg]), np.concatenate([t0, tm]), np.concatenate([tm, t1]),
                               np.concatenate([m0, mm]), np.concatenate([mm, m1]))
    bound[~ok] = -np.inf
    return ok, bound


def shortcut(space: FreeSpace, v: np.ndarray, m: np.ndarray, comfort: float, min_length: float) -> np.ndarray:
    """Shortest sub-polyline of v (d, V) whose new segments keep half the margin they replace.

    A segment from vertex i to vertex k may replace the vertices between
    them if it keeps ``m ≥ min(comfort, m_i, ..., m_k)/2`` (bisection) and
    its ends keep that much from the box faces (the face margin is linear
    along a segment); consecutive vertices stay joined as they are
    (certified already). Spans are limited to ``SHORTCUT_SPAN`` vertices.

    Parameters
    ----------
    space : FreeSpace
    v : ndarray, shape (d, V)
        A polyline whose consecutive vertices are joined by certified segments.
    m : ndarray, shape (V,)
        Margins at its vertices.
    comfort : float
        Margin beyond which a vertex asks no more of a shortcut, in the units of z.
    min_length : float
        Shortest piece of the bisection (:func:`certify_segments`).

    Returns
    -------
    ndarray, shape (d, V')
        The kept vertices, in order, the first and the last included.
    """
    V = v.shape[1]
    face = space.face_margin(v)
    first, second, tau = [], [], []
    for i in range(V - 2):
        top = min(V - 1, i + SHORTCUT_SPAN)
        first.append(np.full(top - i - 1, i))
        second.append(np.arange(i + 2, top + 1))
        tau.append(np.minimum.accumulate(np.minimum(m[i:top + 1], comfort))[2:] / 2.0)
    a = b = span = np.zeros(0, int)
    if first:
        a, b, t = np.concatenate(first), np.concatenate(second), np.concatenate(tau)
        ok, _ = certify_segments(space, v[:, a], v[:, b], t, min_length)
        ok &= (face[a] >= t) & (face[b] >= t)
        order = np.argsort(b[ok], kind="stable")
        a, b = a[ok][order], b[ok][order]
        span = np.linalg.norm(v[:, b] - v[:, a], axis=0)
    bounds = np.searchsorted(b, np.arange(V + 1))
    step = np.linalg.norm(np.diff(v, axis=1), axis=0)
    best = np.zeros(V)
    previous = np.arange(V) - 1
    for k in range(1, V):
        best[k] = best[k - 1] + step[k - 1]
        lo, hi = bounds[k], bounds[k + 1]
        if hi > lo:
            candidate = best[a[lo:hi]] + span[lo:hi]
            x = int(np.argmin(candidate))
            if candidate[x] < best[k]:
                best[k], previous[k] = candidate[x], a[lo + x]
    keep = [V - 1]
    while keep[-1] > 0:
        keep.append(int(previous[keep[-1]]))
    return v[:, keep[::-1]]


def drop_collinear(v: np.ndarray, m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Remove interior vertices of v (d, V) that lie on the segment between their neighbours (same point set)."""
    if v.shape[1] <= 2:
        return v, m
    u = np.diff(v, axis=1)
    norm = np.linalg.norm(u, axis=0)
    direction = u / np.where(norm > 0, norm, 1.0)
    straight = np.linalg.norm(direction[:, 1:] - direction[:, :-1], axis=0) < 1e-9
    keep = np.concatenate([[True], ~straight, [True]])
    return v[:, keep], m[keep]
