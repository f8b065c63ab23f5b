"""The cells of the planner's decomposition: which touch, their groups (docs/theory.md §7.1).

Cells are boxes of a dyadic refinement of the eroded box, described in
:mod:`erosion_cli.ocp.planner`.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import product

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components


def touching(unit: np.ndarray, level: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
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


def components(n: int, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Connected-component labels (n,) of the undirected graph with edges (i, j)."""
    graph = csr_matrix((np.ones(i.size), (i, j)), shape=(n, n))
    return connected_components(graph, directed=False)[1]



@dataclass
class Cells:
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
