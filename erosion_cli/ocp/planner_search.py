"""The planner's search: cells refined until a path is found or none is proven (docs/theory.md §7.1).

Each round joins touching free cells and the endpoints into a graph and asks
whether the start and the goal are joined (a path), separated even by the free
and mixed cells (a proof), or separated in the cells that may hold a point with
the resolution to spare; otherwise it halves the mixed cells that can join two
groups of free cells, narrowest crossings first. The argument is in
:mod:`erosion_cli.ocp.planner`.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import product

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from .planner_cells import Cells, components, touching
from .planner_records import Kind, Obstruction, PlannedPath, Planning
from .planner_space import FreeSpace, certify_segments, drop_collinear, shortcut

#: Cells of the coarsest grid, per dimension d.
COARSE_CELLS = {1: 64, 2: 1024, 3: 4096}
#: An edge at zero margin costs ``1 + PENALTY`` times its length.
PENALTY = 2.0
#: Candidate free cells an endpoint is tried against.
ENDPOINT_CANDIDATES = 32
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


class CellSearch:
    """Adaptive cell decomposition, refined until decided (see :mod:`erosion_cli.ocp.planner`)."""

    def __init__(self, scene: FreeSpace, start: np.ndarray, goal: np.ndarray, eps: float, comfort: float,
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
            m = scene.margin_at(p)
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

    def _evaluate(self, unit: np.ndarray, level: np.ndarray) -> Cells:
        margin, nearest = self.scene.margins(self.real(unit))
        return Cells(unit, level, margin, nearest)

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
            i, j = touching(c.unit, c.level)
            # The free and mixed cells cover the free space: apart there, apart for every path.
            o_label = self._cover_components(~blocked, i, j)
            if o_label[s] != o_label[g]:
                return self._obstruction("separated", o_label[:n] == o_label[s], i, j)
            both = free[i] & free[j]
            cell_label = components(n, i[both], j[both])
            links = [self._free_links(e, node, free, cell_label) for e, node in zip(self.ends, (s, g))]
            f_i = np.concatenate([i[both]] + [x[0] for x in links])
            f_j = np.concatenate([j[both]] + [x[1] for x in links])
            f_label = components(n + 2, f_i, f_j)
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
        return components(n + 2, np.concatenate([i[keep]] + [x[0] for x in links]),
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
        m_label = components(n, i[pair], j[pair])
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
        self.cells = Cells(np.concatenate([c.unit[kept], children.unit]), np.concatenate([c.level[kept], level]),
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
        core, core_margin = drop_collinear(points[:, chain[head:tail]], margin[chain[head:tail]])
        vertices = np.concatenate([points[:, chain[:head]], shortcut(self.scene, core, core_margin, self.comfort, self.min_length),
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
            label = components(n + 1, np.concatenate([i[rest], g_cells]),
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
