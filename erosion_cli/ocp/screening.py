"""Pairwise separations only where a pair can meet: screening and constraint generation (docs/theory.md §16).

A swarm of k agents has k(k−1)/2 separations at every node, and most pairs are
far apart at most nodes. The OCP therefore carries a separation's rows only at
its *active* nodes (:class:`~erosion_cli.ocp.transcription.Transcription`), and a
plan is accepted only when **every** pair satisfies, at **every** node k, the
same inequality the rows impose,

    distance(C x_k) ≥ depth_k + Σ weight · M_k,

with ``M_k`` the node margins recomputed here from the plan (the motion bound of
:mod:`erosion_cli.ocp.clearance` on both intervals of the node, with the same
smoothing η as the transcription). By the clearance lemma that inequality keeps
the whole path between the nodes outside the eroded set, so the accepted plan
is clear of every pair for all t whether or not its rows were in the NLP; the
screening only decides which rows the solver sees.

Constraint generation: the first rows are the nodes where a pair comes within
:data:`SCREEN_FACTOR` times its required clearance on the initial guess (and the
:data:`SCREEN_WINDOW` nodes either side); after a converged solve every pair and
node is checked, and when one is violated the rows near activity on the new plan
are added and the solve is repeated from the plan (:meth:`erosion_cli.ocp.solver.OcpSolver.run`).
Whatever rows the last solve had, :func:`erosion_cli.ocp.solver.solve` accepts a plan only
when :class:`PairCheck` finds every pair clear at every node (the premise
``screened_pairs``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .clearance import MotionGroup
from ..model.models import ClosedLoop

#: A (pair, node) gets its rows when its distance is below (1 + SCREEN_FACTOR) times the required one.
SCREEN_FACTOR = 1.0

#: Nodes either side of a near node that get the rows too (the solver may shift when a pair meets).
SCREEN_WINDOW = 3

#: Re-solves with more rows before a plan that still violates a screened pair is given up.
MAX_ROUNDS = 8


@dataclass(frozen=True)
class PairCheck:
    """Every screened pair's node rule on one plan, whether or not its rows were in the NLP.

    Attributes
    ----------
    items : int
        (pair, node) items: screened pairs times N+1 nodes.
    rows : int
        Items whose rows were in the NLP of the last solve.
    min_slack : float
        ``min over pairs and nodes of distance(C x_k) − depth_k − Σ weight · M_k``, in the
        pair's coordinates ((‖p_i − p_j‖ − D)/√2, metres/√2 for a 3-D scene); ≥ 0 means every
        node rule holds, so (clearance lemma, docs/theory.md §5.2) every pair is clear for all t.
        ``inf`` without screened pairs.
    worst : str
        The pair of the minimum ("none" without screened pairs).
    worst_node : int
        Its node index (-1 without screened pairs).
    """

    items: int
    rows: int
    min_slack: float
    worst: str
    worst_node: int

    @property
    def clear(self) -> bool:
        """True when every screened pair meets its node rule at every node."""
        return self.min_slack >= 0.0


def pair_check(sets: list, indices: tuple[int, ...], slack: np.ndarray, rows: int) -> PairCheck:
    """The :class:`PairCheck` of a node slack array (len indices, N+1) (:func:`node_slack`)."""
    if not indices:
        return PairCheck(0, rows, float("inf"), "none", -1)
    row, node = np.unravel_index(int(np.argmin(slack)), slack.shape)
    return PairCheck(int(slack.size), rows, float(slack[row, node]), sets[indices[row]].name, int(node))


def node_margins(loop: ClosedLoop, groups: list[MotionGroup], h: float, eta: float, x: np.ndarray,
                 u: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The node margins ``M`` (g, N+1) of a plan: per motion group the larger of its two intervals' bounds.

    On interval k, ``m_k = sqrt(‖C (x_{k+1} − x_k)‖² + η²)/2 + h²/8 · a_k`` with
    ``a_k = κ sqrt(‖ẋ_k[support]‖² + η²)`` (linear loops) or the group's constant bound,
    exactly as the transcription writes it; ``M_0 = m_0``, ``M_N = m_{N−1}``.

    Parameters
    ----------
    loop : ClosedLoop
    groups : list of MotionGroup
    h, eta : float
        Interval (s) and the smoothing η of the transcription (its units).
    x : ndarray, shape (N+1, n)
    u : ndarray, shape (N, p)
    r : ndarray, shape (N, n)
        The plan's nodes, held inputs and references.
    """
    N = u.shape[0]
    if not groups:
        return np.zeros((0, N + 1))
    step = np.diff(x, axis=0)  # (N, n)
    xdot = np.asarray(loop.f_numpy(x[:N].T, u.T, r.T), float).T  # (N, n)
    m = np.empty((len(groups), N))
    for i, grp in enumerate(groups):
        chord = np.sqrt(np.sum((step @ grp.C.T) ** 2, axis=1) + eta ** 2) / 2
        accel = grp.curvature * np.sqrt(np.sum(xdot[:, list(grp.support)] ** 2, axis=1) + eta ** 2) \
            if grp.linear else np.full(N, grp.acceleration)
        m[i] = chord + h * h / 8 * accel
    padded = np.hstack([m[:, :1], m, m[:, -1:]])
    return np.maximum(padded[:, :-1], padded[:, 1:])


def node_slack(sets: list, indices: tuple[int, ...], group_of_set: list[list[tuple[int, float]]],
               x: np.ndarray, depth: np.ndarray, margins: np.ndarray) -> np.ndarray:
    """``distance(C x_k) − depth_k − Σ weight · M_k`` (len indices, N+1): ≥ 0 where the node rule holds.

    Parameters
    ----------
    sets : list of ConstraintSet
    indices : tuple of int
        The sets to evaluate.
    group_of_set : list of list of (int, float)
        Each set's margin groups and weights.
    x : ndarray, shape (N+1, n)
    depth : ndarray, shape (n_sets, N+1)
        Erosion of every set at the nodes.
    margins : ndarray, shape (g, N+1)
        Node margins (:func:`node_margins`).
    """
    out = np.empty((len(indices), x.shape[0]))
    for row, i in enumerate(indices):
        st = sets[i]
        margin = sum((w * margins[g] for g, w in group_of_set[i]), np.zeros(x.shape[0]))
        out[row] = st.distance(x[:, list(st.axes)].T) - depth[i] - margin
    return out


def near_items(indices: tuple[int, ...], slack: np.ndarray, required: np.ndarray) -> np.ndarray:
    """``(set, node)`` items (P, 2) whose slack is below SCREEN_FACTOR × required, widened by SCREEN_WINDOW nodes.

    Parameters
    ----------
    indices : tuple of int
        The sets of the rows of ``slack``.
    slack, required : ndarray, shape (len indices, N+1)
        Node slack and the required clearance ``depth + Σ weight · M`` plus the set's own
        size (for a separation, ``D/√2``), all in the set's coordinates.
    """
    near = slack < SCREEN_FACTOR * required
    if SCREEN_WINDOW:
        widened = near.copy()
        for shift in range(1, SCREEN_WINDOW + 1):
            widened[:, shift:] |= near[:, :-shift]
            widened[:, :-shift] |= near[:, shift:]
        near = widened
    rows, nodes = np.nonzero(near)
    return np.column_stack([np.asarray(indices, np.int64)[rows], nodes]).astype(np.int64)


def required_clearance(sets: list, indices: tuple[int, ...], group_of_set: list[list[tuple[int, float]]],
                       depth: np.ndarray, margins: np.ndarray) -> np.ndarray:
    """``D/√2 + depth_k + Σ weight · M_k`` (len indices, N+1): how far a pair's distance must reach, in its coordinates."""
    out = np.empty((len(indices), depth.shape[1]))
    for row, i in enumerate(indices):
        margin = sum((w * margins[g] for g, w in group_of_set[i]), np.zeros(depth.shape[1]))
        out[row] = sets[i].distance_min / np.sqrt(2.0) + depth[i] + margin
    return out


def merge(items: np.ndarray, more: np.ndarray) -> np.ndarray:
    """The union of two item arrays (P, 2), sorted, without repeats."""
    both = np.vstack([items.reshape(-1, 2), more.reshape(-1, 2)]).astype(np.int64)
    return np.unique(both, axis=0) if both.size else np.zeros((0, 2), np.int64)
