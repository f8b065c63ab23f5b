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

from typing import Sequence

import numpy as np

from .planner_records import Keepout, Obstruction, Planning
from .planner_search import COARSE_CELLS, CellSearch
from .planner_space import FreeSpace

#: The finest level of the search is the first whose cells' diameter is at most the resolution;
#: the default resolution is this fraction of the eroded box's diagonal.
DEFAULT_RESOLUTION = 1.0 / 256.0
#: Default ``comfort``: this fraction of the eroded box's diagonal.
DEFAULT_COMFORT = 0.05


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
        ``path`` (certified, see :class:`~erosion_cli.ocp.planner_records.PlannedPath`) or ``obstruction``.

    Raises
    ------
    ValueError
        For inconsistent shapes, a box with ``lower ≥ upper``, a negative
        clearance or a non-positive resolution or comfort.
    """
    lower, upper, start, goal = _checked(keepouts, lower, upper, start, goal, box_clearance, resolution, comfort)
    lo, hi = lower + box_clearance, upper - box_clearance
    scene = FreeSpace(tuple(keepouts), lo, hi)
    if np.any(lo >= hi):
        faces = tuple((int(a), side) for a in np.flatnonzero(lo >= hi) for side in ("lower", "upper"))
        margins = [scene.margin_at(p) for p in (start, goal)]
        return Planning(None, Obstruction("empty", (), faces, resolution or 0.0, *margins), 0, 0.0)
    diagonal = float(np.linalg.norm(hi - lo))
    eps = DEFAULT_RESOLUTION * diagonal if resolution is None else float(resolution)
    comfort = DEFAULT_COMFORT * diagonal if comfort is None else float(comfort)
    return CellSearch(scene, start, goal, eps, comfort, max_cells).run()


def _checked(keepouts: Sequence[Keepout], lower: np.ndarray, upper: np.ndarray, start: np.ndarray, goal: np.ndarray,
             box_clearance: float, resolution: float | None,
             comfort: float | None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``lower``, ``upper``, ``start``, ``goal`` as flat float arrays (d,), after the checks of :func:`plan_path`.

    Raises
    ------
    ValueError
        As :func:`plan_path` describes.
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
    return lower, upper, start, goal
