"""A geometric initial path through the eroded free space (docs/theory.md §7.1).

The eroded OCP is non-convex; started from the straight line it can stall on an
obstacle whose centre lies on that line (zero gradient) or on a wall of
overlapping obstacles. This module finds, before any optimisation, a polyline
from the start to the goal that stays out of every inflated obstacle, in the
obstacles' own coordinates z (d = 1, 2 or 3), or says why there is none.

Free space. Each keepout k has a signed distance ``dist_k`` (negative inside,
1-Lipschitz) and a clearance ``c_k``; the box ``[lower, upper]`` has the
clearance ``b``. The *margin* ``m(z) = min_k (dist_k(z) − c_k)`` is 1-Lipschitz,
and the free space is ``F = {z ∈ [lower + b, upper − b] : m(z) ≥ 0}``.

Cells. The eroded box ``[lower + b, upper − b]`` is tiled by boxes (cells),
refined by halving. With ``r`` the half-diagonal of a cell and ``m(centre)`` its
margin, the cell is *free* if ``m(centre) ≥ r`` (every point of the cell has
``m ≥ 0``), *blocked* if ``m(centre) < −r`` (no point has), *mixed* otherwise.
Two cells *touch* if their closed boxes intersect; then their centres are at
most ``r_a + r_b`` apart, so the segment between the centres of two touching
free cells keeps ``m ≥ 0`` (Lipschitz), and stays in the eroded box (convex).

Search. Each round asks, on the graph of touching cells with the endpoints:
are the start and the goal joined by free cells (a path)? separated even by
the free and mixed cells (a proof that no path exists)? separated by the cells
that may hold a point with margin ≥ ε, the resolution (a proof that no path
has ε to spare)? Otherwise it halves mixed cells that can join two groups of
free cells, the narrowest crossings first, and asks again, down to cells of
diameter ε. The guarantees are argued in docs/theory.md §7.1.

Path. The cheapest chain of touching free cells (Dijkstra; an edge costs its
length times a factor that grows as the margin falls below ``comfort``),
shortened by line-of-sight shortcuts that are certified by bisection with the
Lipschitz bound and keep at least half the margin of the vertices they replace.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import product
from typing import Callable, Literal, Sequence

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, dijkstra

#: Cells of the coarsest grid, per dimension d.
COARSE_CELLS = {1: 64, 2: 1024, 3: 4096}
#: The finest level is the first whose cells' diameter is at most the resolution;
#: the default resolution is this fraction of the eroded box's diagonal.
DEFAULT_RESOLUTION = 1.0 / 256.0
#: Default ``comfort``: this fraction of the eroded box's diagonal.
DEFAULT_COMFORT = 0.05
#: An edge at zero margin costs ``1 + PENALTY`` times its length.
PENALTY = 2.0
#: Candidate free cells an endpoint is tried against.
ENDPOINT_CANDIDATES = 32
#: Keepouts named in a description of an obstruction (all are in its ``keepouts``).
NAMED = 8
#: A round refines the candidates whose crossing costs at most BRIDGE_SLACK times the cheapest
#: (plus two half-diagonals of the cheapest's cells); beyond BRIDGE_GROUPS free groups, all candidates.
BRIDGE_SLACK = 1.5
BRIDGE_GROUPS = 8
#: A free path costing DETOUR times more than the cheapest chain through cells that may be free
#: has that chain's cells refined, at most DETOURS times.
DETOUR = 1.25
DETOURS = 6
#: Rounds spent seeking a path thinner than the resolution, or a proof that there is none, once no
#: path with the resolution to spare can exist.
THIN_ROUNDS = 4
#: Longest span (in vertices of the cell path) a shortcut may replace.
SHORTCUT_SPAN = 96


@dataclass(frozen=True)
class Keepout:
    """A set the path must keep ``clearance`` away from.

    Attributes
    ----------
    name : str
    distance : callable
        Signed distance of points z (d, k) to the set, shape (k,), negative
        inside; it must be 1-Lipschitz (a true signed distance is), which is
        what every certificate of this module rests on.
    clearance : float
        Required distance (the erosion depth plus any margin), ≥ 0.
    """

    name: str
    distance: Callable[[np.ndarray], np.ndarray]
    clearance: float


@dataclass(frozen=True)
class PlannedPath:
    """A polyline from the start to the goal through the eroded free space.

    Attributes
    ----------
    waypoints : ndarray, shape (d, m)
        Vertices, the start first and the goal last.
    margin : float
        Certified lower bound of ``min (dist_k(z) − c_k)`` and of the clearance
        to the eroded box faces over every segment that is not an escape; ≥ 0.
    start_margin, goal_margin : float
        ``min_k (dist_k − c_k)`` (and the box faces') at the start and the goal;
        negative when the endpoint lies inside an inflated set.
    start_escape, goal_escape : bool
        The first (last) segment connects an endpoint that lies inside, or
        closer than the resolution to, an inflated set to the nearest free
        cell; that one segment is not certified.
    """

    waypoints: np.ndarray
    margin: float
    start_margin: float
    goal_margin: float
    start_escape: bool
    goal_escape: bool

    @property
    def length(self) -> float:
        """Euclidean length of the polyline, in the units of z."""
        return float(np.linalg.norm(np.diff(self.waypoints, axis=1), axis=0).sum())

    def sample(self, s: np.ndarray | float) -> np.ndarray:
        """Points at arc-length fractions ``s ∈ [0, 1]`` (clipped); shape (d, len(s))."""
        s = np.clip(np.atleast_1d(np.asarray(s, float)), 0.0, 1.0)
        steps = np.linalg.norm(np.diff(self.waypoints, axis=1), axis=0)
        arc = np.concatenate([[0.0], np.cumsum(steps)])
        if arc[-1] == 0.0:
            return np.repeat(self.waypoints[:, :1], s.size, axis=1)
        return np.vstack([np.interp(s * arc[-1], arc, row) for row in self.waypoints])


Kind = Literal["separated", "unresolved", "budget", "empty"]


@dataclass(frozen=True)
class Obstruction:
    """Why no path was returned.

    Attributes
    ----------
    kind : str
        ``'separated'``: proven, no path at these clearances exists; the named
        inflated sets and box faces wall in the start's side.
        ``'unresolved'``: proven, no path keeps ``resolution`` more than the
        clearances; a thinner passage may exist; the named sets bound the
        region the start reaches through cells that are free.
        ``'budget'``: the cell budget ran out before either was decided (named
        sets as for ``'unresolved'``).
        ``'empty'``: the box is narrower than twice its clearance along ``faces``.
    keepouts : tuple of str
        Keepouts whose inflated sets form the barrier, in input order.
    faces : tuple of (int, str)
        Box faces that are part of it, as (axis, ``'lower'`` or ``'upper'``).
    resolution : float
        The completeness threshold of the search, in the units of z.
    start_margin, goal_margin : float
        As in :class:`PlannedPath`.
    """

    kind: Kind
    keepouts: tuple[str, ...]
    faces: tuple[tuple[int, str], ...]
    resolution: float
    start_margin: float
    goal_margin: float

    def describe(self, axis_names: Sequence[str] | None = None) -> str:
        """One sentence for a user; ``axis_names`` name the coordinates (default z0, z1, ...)."""
        faces = [f"{side} {axis_names[axis] if axis_names else f'z{axis}'}" for axis, side in self.faces]
        if self.kind == "empty":
            return f"the box is narrower than twice its clearance between its {_join(faces)} faces"
        wall = []
        if self.keepouts:
            names = [repr(k) for k in self.keepouts[:NAMED]]
            if len(self.keepouts) > NAMED:
                names.append(f"{len(self.keepouts) - NAMED} more")
            wall.append(f"the inflated sets of {_join(names)}")
        if faces:
            wall.append(f"the box's {_join(faces)} face{'s' if len(faces) > 1 else ''}")
        wall = _join(wall) or "the inflated sets"
        ends = "".join(f"; the {which} lies {-m:.3g} inside the inflated sets"
                       for which, m in (("start", self.start_margin), ("goal", self.goal_margin)) if m < 0)
        if self.kind == "separated":
            return f"no passage at this clearance: {wall} separate the start from the goal{ends}"
        if self.kind == "unresolved":
            return (f"no passage with {self.resolution:.3g} to spare beyond the clearance (a thinner one may "
                    f"exist); the start's free region is bounded by {wall}{ends}")
        return f"no passage found within the cell budget; the start's free region is bounded by {wall}{ends}"


def _join(items: Sequence[str]) -> str:
    """``'a'``, ``'a and b'``, ``'a, b and c'``."""
    return ", ".join(items[:-1]) + " and " + items[-1] if len(items) > 1 else "".join(items)


@dataclass(frozen=True)
class Planning:
    """The outcome of :func:`plan_path`: a path, or why there is none.

    Attributes
    ----------
    path : PlannedPath or None
    obstruction : Obstruction or None
        Set exactly when ``path`` is None.
    cells : int
        Cells at the end of the search.
    finest : float
        Diameter of the finest cells used.
    """

    path: PlannedPath | None
    obstruction: Obstruction | None
    cells: int
    finest: float


@dataclass(frozen=True)
class _Scene:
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


def certify_segments(
    scene: _Scene, a: np.ndarray, b: np.ndarray, tau: np.ndarray, min_length: float, gap: float = np.inf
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
    ok = np.ones(S, bool)
    bound = np.full(S, np.inf)
    if S == 0:
        return ok, bound
    m_a, _ = scene.margins(a)
    m_b, _ = scene.margins(b)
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


def _touching(unit: np.ndarray, level: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pairs (i, j), i < j, of cells whose closed boxes intersect.

    ``unit`` (n, d) are centres in units of the coarse half-size, measured
    from the grid's lower corner, where a cell of level ℓ is a cube of
    half-size 2^−ℓ with integer index ``(unit·2^ℓ − 1)/2``. A cell touches
    another of its level or coarser iff that one contains one of its 3^d − 1
    same-level neighbours: each neighbour index is looked up among the cells of
    its level, and, failing that, its ancestors' among the coarser levels
    (cells finer than a cell find it from their side).
    """
    d = unit.shape[1]
    n = level.size
    levels = np.unique(level)
    offsets = np.array([o for o in product((-1, 0, 1), repeat=d) if any(o)])
    # The coarsest level has no coarser cells to find: half the offsets find each of its pairs once.
    half = offsets[[o > (0,) * d for o in map(tuple, offsets)]]
    tables = {}
    for lv in levels:
        group = np.flatnonzero(level == lv)
        tables[lv] = _LevelTable(group, np.rint((unit[group] * 2.0**lv - 1.0) / 2.0).astype(np.int64))
    first, second, across = [], [], []
    for lv in levels:
        table = tables[lv]
        steps = half if lv == levels[0] else offsets
        cells = np.repeat(table.cells, steps.shape[0])
        target = (table.index[:, None, :] + steps[None]).reshape(-1, d)
        found, match = table.find(target)
        # With all offsets, a pair of one level is found from both sides: keep it once.
        once = (cells[found] < match) | (lv == levels[0])
        first.append(cells[found][once])
        second.append(match[once])
        cells, target = cells[~found], target[~found]
        for up in levels[levels < lv][::-1]:
            found, match = tables[up].find(target >> (lv - up))
            across.append(cells[found] * n + match)
            cells, target = cells[~found], target[~found]
    pairs = np.unique(np.concatenate(across + [np.zeros(0, np.int64)]))
    i = np.concatenate(first + [pairs // n]).astype(int)
    j = np.concatenate(second + [pairs % n]).astype(int)
    return np.minimum(i, j), np.maximum(i, j)


class _LevelTable:
    """The cells of one level, found by integer index (m, d): a dense array where compact, else sorted keys."""

    def __init__(self, cells: np.ndarray, index: np.ndarray) -> None:
        self.cells, self.index = cells, index
        self.origin = index.min(axis=0)
        self.shape = index.max(axis=0) - self.origin + 1
        flat = np.ravel_multi_index((index - self.origin).T, self.shape)
        if np.prod(self.shape) <= max(8 * cells.size, 1 << 16):
            self.dense = np.full(int(np.prod(self.shape)), -1, np.int64)
            self.dense[flat] = cells
        else:
            self.dense = None
            order = np.argsort(flat)
            self.keys, self.sorted_cells = flat[order], cells[order]

    def find(self, index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Which indices (m, d) are cells of this level, and those cells' numbers."""
        inside = np.ones(index.shape[0], bool)
        flat = np.zeros(index.shape[0], np.int64)
        for k in range(index.shape[1]):
            column = index[:, k] - self.origin[k]
            inside &= (column >= 0) & (column < self.shape[k])
            flat = flat * self.shape[k] + column
        found = np.zeros(index.shape[0], bool)
        flat = flat[inside]
        if self.dense is not None:
            match = self.dense[flat]
            hit = match >= 0
        else:
            at = np.minimum(np.searchsorted(self.keys, flat), self.keys.size - 1)
            hit = self.keys[at] == flat
            match = self.sorted_cells[at]
        found[np.flatnonzero(inside)[hit]] = True
        return found, match[hit]


def _components(n: int, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Connected-component labels (n,) of the undirected graph with edges (i, j)."""
    graph = csr_matrix((np.ones(i.size), (i, j)), shape=(n, n))
    return connected_components(graph, directed=False)[1]


@dataclass
class _Cells:
    """The current leaves.

    Attributes
    ----------
    unit : ndarray, shape (N, d)
        Centres in units of the coarse half-size, measured from the eroded box's
        lower corner (dyadic rationals: exact in floating point).
    level : ndarray of int, shape (N,)
    margin : ndarray, shape (N,)
        ``min_k (dist_k − c_k)`` at the centres.
    nearest : ndarray of int, shape (N,)
        The keepout attaining it (−1 without keepouts).
    """

    unit: np.ndarray
    level: np.ndarray
    margin: np.ndarray
    nearest: np.ndarray


@dataclass(frozen=True)
class _Endpoint:
    """The start or the goal.

    ``free`` endpoints (margin at least the resolution) join the cells that
    contain them; the others are joined to the cells within ``reach``, which is
    their depth inside the inflated sets plus two coarse half-diagonals.
    """

    z: np.ndarray
    margin: float
    free: bool
    reach: float


def plan_path(
    keepouts: Sequence[Keepout],
    lower: np.ndarray,
    upper: np.ndarray,
    start: np.ndarray,
    goal: np.ndarray,
    box_clearance: float = 0.0,
    *,
    resolution: float | None = None,
    comfort: float | None = None,
    max_cells: int = 200_000,
) -> Planning:
    """A collision-free polyline from ``start`` to ``goal``, or why there is none.

    Parameters
    ----------
    keepouts : sequence of Keepout
        The obstacles, each with its signed distance in z and its clearance.
    lower, upper : array_like, shape (d,)
        The box the path stays in (d = 1, 2 or 3).
    start, goal : array_like, shape (d,)
    box_clearance : float
        Required distance to the box faces (0 for a box that is no constraint).
    resolution : float, optional
        Completeness threshold, in the units of z: if some path keeps every
        distance at least its clearance plus ``resolution``, a path is returned
        (unless ``max_cells`` runs out). Default: 1/256 of the eroded box's
        diagonal.
    comfort : float, optional
        Margin beyond the clearance that the path seeks where the detour is
        cheap. Default: 5 % of the eroded box's diagonal.
    max_cells : int
        Budget of cells; the search stops, unresolved, beyond it.

    Returns
    -------
    Planning
        ``path`` (certified, see :class:`PlannedPath`) or ``obstruction``.

    Raises
    ------
    ValueError
        For inconsistent shapes, a box with ``lower ≥ upper``, a negative
        clearance or a non-positive resolution or comfort.
    """
    lower, upper = np.asarray(lower, float).reshape(-1), np.asarray(upper, float).reshape(-1)
    start, goal = np.asarray(start, float).reshape(-1), np.asarray(goal, float).reshape(-1)
    d = lower.size
    if d not in COARSE_CELLS or not (upper.size == start.size == goal.size == d):
        raise ValueError(f"lower, upper, start and goal must have the same length 1, 2 or 3; got "
                         f"{lower.size}, {upper.size}, {start.size}, {goal.size}")
    if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper)) and np.all(lower < upper)):
        raise ValueError(f"the box needs finite lower < upper, got {lower} and {upper}")
    if box_clearance < 0 or any(o.clearance < 0 for o in keepouts):
        raise ValueError("clearances must be ≥ 0")
    if resolution is not None and not resolution > 0 or comfort is not None and not comfort > 0:
        raise ValueError("resolution and comfort must be > 0")
    lo, hi = lower + box_clearance, upper - box_clearance
    scene = _Scene(tuple(keepouts), lo, hi)
    if np.any(lo >= hi):
        faces = tuple((int(a), side) for a in np.flatnonzero(lo >= hi) for side in ("lower", "upper"))
        margins = [_margin_at(scene, p) for p in (start, goal)]
        return Planning(None, Obstruction("empty", (), faces, resolution or 0.0, *margins), 0, 0.0)
    diagonal = float(np.linalg.norm(hi - lo))
    eps = DEFAULT_RESOLUTION * diagonal if resolution is None else float(resolution)
    comfort = DEFAULT_COMFORT * diagonal if comfort is None else float(comfort)
    return _Search(scene, start, goal, eps, comfort, max_cells).run()


def _margin_at(scene: _Scene, p: np.ndarray) -> float:
    """Margin of one point (d,), the eroded box's faces included."""
    m, _ = scene.margins(p[:, None])
    return float(min(m[0], scene.face_margin(p[:, None])[0]))


class _Search:
    """Adaptive cell decomposition, refined until decided (see the module docstring)."""

    def __init__(self, scene: _Scene, start: np.ndarray, goal: np.ndarray, eps: float, comfort: float,
                 max_cells: int) -> None:
        self.scene, self.eps, self.comfort, self.max_cells = scene, eps, comfort, max_cells
        d = scene.lo.size
        extent = scene.hi - scene.lo
        side = (np.prod(extent) / COARSE_CELLS[d]) ** (1.0 / d)
        self.counts = np.maximum(1, np.round(extent / side)).astype(int)
        self.half0 = extent / self.counts / 2.0
        self.r0 = float(np.linalg.norm(self.half0))
        # Finest level: cells of diameter at most the resolution.
        self.finest = max(0, int(np.ceil(np.log2(2.0 * self.r0 / eps))))
        self.tol = 1e-9 * float(np.linalg.norm(extent) + np.abs(scene.lo).max() + np.abs(scene.hi).max())
        self.min_length = self.radius(self.finest) / 16.0
        self.ends = []
        for p in (start, goal):
            m = _margin_at(scene, p)
            self.ends.append(_Endpoint(p, m, m >= eps, max(-m, 0.0) + 2.0 * self.r0))
        grid = np.meshgrid(*[2.0 * np.arange(n) + 1.0 for n in self.counts], indexing="ij")
        unit = np.stack([g.ravel() for g in grid], axis=1)
        self.cells = self._evaluate(unit, np.zeros(unit.shape[0], int))

    def radius(self, level: np.ndarray | int) -> np.ndarray:
        """Half-diagonal of the cells of a level, in the units of z."""
        return self.r0 * 2.0 ** -np.asarray(level, float)

    def real(self, unit: np.ndarray) -> np.ndarray:
        """Centres (N, d) in coarse half-size units -> points (d, N) in z."""
        return (self.scene.lo + unit * self.half0).T

    def _evaluate(self, unit: np.ndarray, level: np.ndarray) -> _Cells:
        margin, nearest = self.scene.margins(self.real(unit))
        return _Cells(unit, level, margin, nearest)

    def run(self) -> Planning:
        """Refine until a path is found, no path is proven, or the finest level or the budget is reached.

        Graph nodes are the cells 0..n−1, the start n and the goal n + 1. The
        search first refines towards paths with ε to spare (which it is bound
        to find); once none can exist (``thin``), it refines the cover for at
        most ``THIN_ROUNDS`` more rounds, seeking a thinner path or a proof of
        separation, and reports ``'unresolved'`` if it reaches neither.
        """
        detours, thin, thin_rounds = 0, False, 0
        while True:
            c = self.cells
            n = c.level.size
            s, g = n, n + 1
            r = self.radius(c.level)
            free = c.margin >= r + self.tol
            blocked = c.margin < -r - self.tol
            mixed = ~free & ~blocked
            i, j = _touching(c.unit, c.level)
            # The free and mixed cells cover the free space: apart there, apart for every path.
            o_label = self._cover_components(~blocked, i, j)
            if o_label[s] != o_label[g]:
                return self._obstruction("separated", o_label[:n] == o_label[s], i, j)
            both = free[i] & free[j]
            cell_label = _components(n, i[both], j[both])
            links = [self._free_links(e, node, free, cell_label) for e, node in zip(self.ends, (s, g))]
            f_i = np.concatenate([i[both]] + [x[0] for x in links])
            f_j = np.concatenate([j[both]] + [x[1] for x in links])
            f_label = _components(n + 2, f_i, f_j)
            # The cells that may hold a point with margin ≥ ε cover every path with that much to spare.
            spare = c.margin + r >= self.eps
            if f_label[s] == f_label[g]:
                points, margin, weight = self._vertices()
                cost, chain = _cheapest(f_i, f_j, points, weight, s, g)
                shorter = self._detour(free | spare, i, j, points, weight, cost) & mixed & (c.level < self.finest)
                if (detours == DETOURS or not shorter.any()
                        or n + shorter.sum() * (2 ** c.unit.shape[1] - 1) > self.max_cells):
                    return self._path(chain, points, margin)
                detours += 1
                self._refine(shorter)
                continue
            cover = [self._cover_links(e, node, ~blocked) for e, node in zip(self.ends, (s, g))]
            refine = np.zeros(n, bool)
            if not thin:
                e_label = self._cover_components(spare, i, j)
                if e_label[s] == e_label[g]:
                    refine = self._to_refine(mixed, free, i, j, cover, f_label, spare & (e_label[:n] == e_label[s]))
                # Apart in the ε-cover, or nothing left to refine in it: no path has ε to spare.
                thin = not refine.any()
            if thin and thin_rounds < THIN_ROUNDS:
                # Seek a thinner path, or the proof that there is none, in the cover (a few rounds).
                thin_rounds += 1
                refine = self._to_refine(mixed, free, i, j, cover, f_label, o_label[:n] == o_label[s])
            over = n + refine.sum() * (2 ** c.unit.shape[1] - 1) > self.max_cells
            if not refine.any() or over:
                kind = "unresolved" if thin else "budget"
                return self._obstruction(kind, f_label[:n] == f_label[s], i, j)
            self._refine(refine)

    def _cover_components(self, cover: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        """Component labels (n + 2,) of the ``cover`` cells, touching pairs (i, j) and the endpoints' links."""
        n = cover.size
        keep = cover[i] & cover[j]
        links = [self._cover_links(e, node, cover) for e, node in zip(self.ends, (n, n + 1))]
        return _components(n + 2, np.concatenate([i[keep]] + [x[0] for x in links]),
                           np.concatenate([j[keep]] + [x[1] for x in links]))

    def _contains(self, z: np.ndarray) -> np.ndarray:
        """Cells whose closed box contains the point z (d,)."""
        c = self.cells
        u = (z - self.scene.lo) / self.half0
        return np.max(np.abs(c.unit - u), axis=1) <= 2.0 ** -c.level.astype(float) * (1 + 1e-9)

    def _within(self, z: np.ndarray, reach: float) -> np.ndarray:
        """Cells that may meet the ball of radius ``reach`` around z (centre within reach + half-diagonal)."""
        c = self.cells
        dist = np.linalg.norm(self.real(c.unit) - z[:, None], axis=0)
        return dist <= reach + self.radius(c.level) + self.tol

    def _cover_links(self, end: _Endpoint, node: int, cover: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Edges (cells, node) from an endpoint to the ``cover`` cells containing it or, if not free, in reach."""
        near = self._contains(end.z) if end.free else self._within(end.z, end.reach)
        cells = np.flatnonzero(cover & near)
        return cells, np.full(cells.size, node)

    def _free_links(self, end: _Endpoint, node: int, free: np.ndarray,
                    cell_label: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Edges (cells, node) from an endpoint to free cells.

        A free endpoint joins the free cell that contains it (a convex free set)
        or, failing that, nearby free cells along certified segments; an endpoint
        that is not free escapes, uncertified, to free cells within its reach.
        Candidates: the nearest cells overall and the nearest of each group of
        touching free cells, so that a near pocket cannot hide a far passage.
        """
        c = self.cells
        if end.free:
            inside = np.flatnonzero(free & self._contains(end.z))
            if inside.size:
                return inside, np.full(inside.size, node)
            near = np.flatnonzero(free & self._within(end.z, 2.0 * self.r0))
        else:
            near = np.flatnonzero(free & self._within(end.z, end.reach))
        centres = self.real(c.unit[near])
        order = np.argsort(np.linalg.norm(centres - end.z[:, None], axis=0), kind="stable")
        _, first_of_group = np.unique(cell_label[near[order]], return_index=True)
        pick = np.union1d(order[:ENDPOINT_CANDIDATES], order[first_of_group])
        near, centres = near[pick], centres[:, pick]
        if end.free:
            ok, _ = certify_segments(self.scene, np.repeat(end.z[:, None], near.size, axis=1), centres,
                                     np.zeros(near.size), self.min_length)
            near = near[ok]
        return near, np.full(near.size, node)

    def _to_refine(self, mixed: np.ndarray, free: np.ndarray, i: np.ndarray, j: np.ndarray,
                   cover: list[tuple[np.ndarray, np.ndarray]], f_label: np.ndarray,
                   region: np.ndarray) -> np.ndarray:
        """Mixed cells to halve in this round.

        Candidates: refining a connected group of mixed cells can only join the
        free groups (an endpoint with its links counts as one) that it touches,
        so only groups touching two are candidates; within them, only cells
        below the finest level and in ``region`` (while seeking paths with ε to
        spare: the start's and the goal's part of the cells whose centre margin
        plus half-diagonal reaches ε, the only cells that can hold a point of
        such a path).

        Order: a candidate's cost is the length of mixed cells to cross from the
        nearest free group to it plus from it to the nearest other one (multi-
        source Dijkstra in the mixed cells, one run per free group). The round
        refines the candidates within ``BRIDGE_SLACK`` of the cheapest, so that
        work goes to the narrowest crossings first; every round refines at
        least one candidate, so the search ends where refining all candidates
        would have (the completeness argument of docs/theory.md §7.1).
        """
        c = self.cells
        n = c.level.size
        pair = mixed[i] & mixed[j]
        m_label = _components(n, i[pair], j[pair])
        a = np.concatenate([i, j] + [x[0] for x in cover])
        b = np.concatenate([j, i] + [x[1] for x in cover])
        beside = np.concatenate([free, [True, True]])[b] & mixed[a]
        span = n + 2
        touches = np.unique(a[beside] * span + f_label[b[beside]])
        touches = np.stack([touches // span, touches % span])
        group_touches = np.unique(m_label[touches[0]] * span + touches[1]) // span
        groups, count = np.unique(group_touches, return_counts=True)
        joining = np.zeros(n, bool)
        joining[groups[count >= 2]] = True
        candidate = mixed & joining[m_label] & (c.level < self.finest) & region
        if not candidate.any():
            return candidate
        touches = touches[:, joining[m_label[touches[0]]]]
        sides = np.unique(touches[1])
        if sides.size > BRIDGE_GROUPS:
            return candidate
        length = np.linalg.norm(self.real(c.unit[i[pair]]) - self.real(c.unit[j[pair]]), axis=0)
        graph = csr_matrix((length, (i[pair], j[pair])), shape=(n, n))
        crossing = np.stack([dijkstra(graph, directed=False, indices=np.unique(touches[0, touches[1] == side]),
                                      min_only=True) for side in sides])
        crossing.sort(axis=0)
        cost = crossing[0] + crossing[1]
        cheapest = np.flatnonzero(candidate)[np.argmin(cost[candidate])]
        limit = BRIDGE_SLACK * cost[cheapest] + 2.0 * float(self.radius(c.level[cheapest]))
        return candidate & (cost <= limit)

    def _refine(self, which: np.ndarray) -> None:
        """Replace the selected cells by their 2^d halves."""
        c = self.cells
        d = c.unit.shape[1]
        signs = np.array(list(product((-1.0, 1.0), repeat=d)))
        parents = np.flatnonzero(which)
        step = 2.0 ** -(c.level[parents] + 1.0)
        unit = (c.unit[parents][:, None, :] + step[:, None, None] * signs[None]).reshape(-1, d)
        level = np.repeat(c.level[parents] + 1, signs.shape[0])
        children = self._evaluate(unit, level)
        kept = ~which
        self.cells = _Cells(np.concatenate([c.unit[kept], children.unit]), np.concatenate([c.level[kept], level]),
                            np.concatenate([c.margin[kept], children.margin]),
                            np.concatenate([c.nearest[kept], children.nearest]))

    def _vertices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Graph nodes as points (d, n + 2), their margins (box faces included) and cost weights (n + 2,).

        The weight is ``1 + PENALTY·clip(1 − m/comfort, 0, 1)``: an edge costs
        its length times the mean weight of its ends.
        """
        c = self.cells
        n = c.level.size
        points = np.concatenate([self.real(c.unit), self.ends[0].z[:, None], self.ends[1].z[:, None]], axis=1)
        margin = np.concatenate([np.minimum(c.margin, self.scene.face_margin(points[:, :n])),
                                 [self.ends[0].margin, self.ends[1].margin]])
        return points, margin, 1.0 + PENALTY * np.clip(1.0 - margin / self.comfort, 0.0, 1.0)

    def _detour(self, cover: np.ndarray, i: np.ndarray, j: np.ndarray, points: np.ndarray, weight: np.ndarray,
                cost: float) -> np.ndarray:
        """Cells on the cheapest chain through ``cover`` if the free path costs ``DETOUR`` times more.

        A much cheaper chain through cells that are not all free may hide a
        shorter passage: its cells are refined (at most ``DETOURS`` rounds).
        """
        n = cover.size
        keep = cover[i] & cover[j]
        links = [self._cover_links(e, node, cover) for e, node in zip(self.ends, (n, n + 1))]
        o_cost, o_chain = _cheapest(np.concatenate([i[keep]] + [x[0] for x in links]),
                                    np.concatenate([j[keep]] + [x[1] for x in links]), points, weight, n, n + 1)
        on = np.zeros(n, bool)
        if cost > DETOUR * o_cost:
            on[o_chain[o_chain < n]] = True
        return on

    def _path(self, chain: np.ndarray, points: np.ndarray, margin: np.ndarray) -> Planning:
        """The chain of free cells from the start to the goal, shortened by certified shortcuts."""
        c = self.cells
        n = c.level.size
        escape = [not e.free for e in self.ends]
        head, tail = int(escape[0]), chain.size - int(escape[1])
        core, core_margin = _drop_collinear(points[:, chain[head:tail]], margin[chain[head:tail]])
        vertices = np.concatenate([points[:, chain[:head]], self._shortcut(core, core_margin),
                                   points[:, chain[tail:]]], axis=1)
        # An endpoint outside the inflated sets but closer than the resolution may still join certifiably.
        for k, (a, b) in enumerate(((0, 1), (-1, -2))):
            if escape[k] and self.ends[k].margin >= 0:
                ok, _ = certify_segments(self.scene, vertices[:, [a]], vertices[:, [b]], np.zeros(1), self.min_length)
                escape[k] = not ok[0]
        part = vertices[:, int(escape[0]):vertices.shape[1] - int(escape[1])]
        _, bound = certify_segments(self.scene, part[:, :-1], part[:, 1:], np.zeros(part.shape[1] - 1),
                                    self.min_length, gap=self.min_length)
        certified = float(min(bound.min(initial=np.inf), self.scene.face_margin(part).min()))
        path = PlannedPath(vertices, certified, self.ends[0].margin, self.ends[1].margin, escape[0], escape[1])
        return Planning(path, None, n, 2.0 * float(self.radius(c.level.max())))

    def _shortcut(self, v: np.ndarray, m: np.ndarray) -> np.ndarray:
        """Shortest sub-polyline of v (d, V) whose new segments keep half the margin they replace.

        A segment from vertex i to vertex k may replace the vertices between
        them if it keeps ``m ≥ min(comfort, m_i, ..., m_k)/2`` (bisection) and
        its ends keep that much from the box faces (the face margin is linear
        along a segment); consecutive vertices stay joined as they are
        (certified already). Spans are limited to ``SHORTCUT_SPAN`` vertices.
        """
        V = v.shape[1]
        face = self.scene.face_margin(v)
        first, second, tau = [], [], []
        for i in range(V - 2):
            top = min(V - 1, i + SHORTCUT_SPAN)
            first.append(np.full(top - i - 1, i))
            second.append(np.arange(i + 2, top + 1))
            tau.append(np.minimum.accumulate(np.minimum(m[i:top + 1], self.comfort))[2:] / 2.0)
        a = b = span = np.zeros(0, int)
        if first:
            a, b, t = np.concatenate(first), np.concatenate(second), np.concatenate(tau)
            ok, _ = certify_segments(self.scene, v[:, a], v[:, b], t, self.min_length)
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

    def _obstruction(self, kind: Kind, side: np.ndarray, i: np.ndarray, j: np.ndarray) -> Planning:
        """Name the sets that wall in the start's side (a boolean mask over the cells; touching pairs i, j).

        The wall is made of the cells outside the start's side that touch it and
        lie in the goal's connected part of the rest (every cell touching the
        side, if that leaves none). For a separation they are all blocked, each
        lying inside the inflated set of its centre's arg-min keepout; a wall
        cell at the eroded box's boundary names that face. A start with no cell
        in reach is walled in by the cells around it.
        """
        c = self.cells
        n = c.level.size
        goal = self.ends[1]
        g_cells = np.flatnonzero((self._contains(goal.z) if goal.free else self._within(goal.z, goal.reach)) & ~side)
        if side.any():
            rest = ~side[i] & ~side[j]
            label = _components(n + 1, np.concatenate([i[rest], g_cells]),
                                np.concatenate([j[rest], np.full(g_cells.size, n)]))
            goal_part = label[:n] == label[n]
            wall = np.zeros(n, bool)
            for a, b in ((i, j), (j, i)):
                wall[b[side[a] & ~side[b] & goal_part[b]]] = True
            if not wall.any():
                for a, b in ((i, j), (j, i)):
                    wall[b[side[a] & ~side[b]]] = True
        else:
            wall = self._within(self.ends[0].z, self.ends[0].reach)
        names = sorted({int(k) for k in c.nearest[wall] if k >= 0})
        half = 2.0 ** -c.level[wall].astype(float)
        unit = c.unit[wall]
        faces = []
        for axis in range(unit.shape[1]):
            if np.any(unit[:, axis] - half <= 1e-9):
                faces.append((axis, "lower"))
            if np.any(unit[:, axis] + half >= 2.0 * self.counts[axis] - 1e-9):
                faces.append((axis, "upper"))
        finest = 2.0 * float(self.radius(c.level.max()))
        obstruction = Obstruction(kind, tuple(self.scene.keepouts[k].name for k in names), tuple(faces), self.eps,
                                  self.ends[0].margin, self.ends[1].margin)
        return Planning(None, obstruction, n, finest)


def _cheapest(e_i: np.ndarray, e_j: np.ndarray, points: np.ndarray, weight: np.ndarray, s: int,
              g: int) -> tuple[float, np.ndarray]:
    """Cost and node chain of the cheapest path from s to g over the undirected edges (e_i, e_j).

    An edge costs its length (at least a tiny positive amount) times the mean
    weight of its ends.
    """
    length = np.maximum(np.linalg.norm(points[:, e_i] - points[:, e_j], axis=0), 1e-300)
    cost = length * (weight[e_i] + weight[e_j]) / 2.0
    n = points.shape[1]
    graph = csr_matrix((np.concatenate([cost, cost]), (np.concatenate([e_i, e_j]), np.concatenate([e_j, e_i]))),
                       shape=(n, n))
    total, previous = dijkstra(graph, indices=s, return_predecessors=True)
    chain = [g]
    while chain[-1] != s:
        chain.append(int(previous[chain[-1]]))
    return float(total[g]), np.array(chain[::-1])


def _drop_collinear(v: np.ndarray, m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Remove interior vertices of v (d, V) that lie on the segment between their neighbours (same point set)."""
    if v.shape[1] <= 2:
        return v, m
    u = np.diff(v, axis=1)
    norm = np.linalg.norm(u, axis=0)
    direction = u / np.where(norm > 0, norm, 1.0)
    straight = np.linalg.norm(direction[:, 1:] - direction[:, :-1], axis=0) < 1e-9
    keep = np.concatenate([[True], ~straight, [True]])
    return v[:, keep], m[keep]
