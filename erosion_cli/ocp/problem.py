"""The typed optimal control problem: what the transcription and the solver take, schema-free.

Built from a scenario by :mod:`erosion_cli.scenario.build`; read by
:mod:`erosion_cli.ocp.transcription`, :mod:`erosion_cli.ocp.clearance` and
:mod:`erosion_cli.ocp.solver`. Arrays use ±inf for absent bounds.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..model.cost import CostModel
from ..geometry.sets import ConstraintSet
from ..tube.region import Region


@dataclass(frozen=True)
class OcpProblem:
    """Everything the transcription needs, schema-free.

    Attributes
    ----------
    t : ndarray, shape (N+1,)
        Node times, seconds (uniform).
    start, goal : ndarray, shape (n,)
    fixed : tuple of int
        Components of the goal imposed by equality at T.
    input_lower, input_upper : ndarray, shape (p,)
        Bounds on the feed-forward input (±inf where unbounded).
    applied_lower, applied_upper : ndarray, shape (p,)
        Bounds on the applied input ``w = law(x, u, r)`` (±inf where unbounded).
    cost : CostModel
    sets : tuple of ConstraintSet
        Obstacles, separations and the workspace.
    region : Region or None
        Where the rate holds (the tube must stay inside it), for sampled or certified rates.
    """

    t: np.ndarray
    start: np.ndarray
    goal: np.ndarray
    fixed: tuple[int, ...]
    input_lower: np.ndarray
    input_upper: np.ndarray
    applied_lower: np.ndarray
    applied_upper: np.ndarray
    cost: CostModel
    sets: tuple[ConstraintSet, ...]
    region: Region | None = None

    @property
    def N(self) -> int:
        """Number of intervals."""
        return self.t.size - 1

    @property
    def h(self) -> float:
        """Interval length, seconds."""
        return float(self.t[1] - self.t[0])

    @property
    def applied_bounded(self) -> np.ndarray:
        """Indices of the inputs with a finite applied-input bound (p',)."""
        return np.flatnonzero(np.isfinite(self.applied_lower) | np.isfinite(self.applied_upper))


@dataclass(frozen=True)
class Erosion:
    """How far the stochastic closed loop may be from the plan on the tube event, per node.

    Attributes
    ----------
    sets : ndarray, shape (n_sets, N+1)
        Erosion depth of each set (in the order of ``OcpProblem.sets``) at each node,
        the largest over the node's two intervals.
    states : ndarray, shape (n, N+1)
        Extent of the tube along each state component at each node (for the region).
    applied : ndarray, shape (p', N)
        Deviation of each bounded applied input (``OcpProblem.applied_bounded``) on each
        interval (its largest over the interval).
    """

    sets: np.ndarray
    states: np.ndarray
    applied: np.ndarray

    def scaled(self, factor: float) -> "Erosion":
        """The same erosion times ``factor`` (a homotopy step)."""
        return Erosion(self.sets * factor, self.states * factor, self.applied * factor)


@dataclass(frozen=True)
class TubeBounds:
    """How far the stochastic closed loop may be from the plan at any time, on the tube event.

    Attributes
    ----------
    depth : callable
        ``depth(name, t)``: the erosion depth of a set at an array of times, (len t,).
    states : callable
        ``states(t)``: the extent of the tube along each state at times t, (n, len t).
    applied : callable
        ``applied(t)``: the deviation of each applied input at times t, (p, len t) (NaN for a nonlinear law).
    """

    depth: Callable[[str, np.ndarray], np.ndarray]
    states: Callable[[np.ndarray], np.ndarray]
    applied: Callable[[np.ndarray], np.ndarray]
