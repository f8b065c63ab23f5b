"""Clearance of the nominal path between the nodes (docs/theory.md §5).

On an interval ``[t_k, t_k + h]`` let ``z(t) = C x(t)`` be the coordinates of a
set, ``L = ‖z(t_k+1) − z(t_k)‖`` the chord and ``a ≥ ‖z̈(t)‖`` on the interval.
The linear interpolation ℓ of the two nodes satisfies ``‖z(t) − ℓ(t)‖ ≤ a h²/8``
and every chord point is within ``L/2`` of the nearer node, so every point of
the path is within

    m = L/2 + a h²/8

of a node. A signed distance is 1-Lipschitz, so if both nodes keep
``distance ≥ depth + m`` the whole path on the interval keeps
``distance ≥ depth``. The optimiser carries ``m`` as a constraint of the
problem (it sees the price of speed), see :mod:`erosion_cli.ocp.transcription`.

The bound ``a`` on the acceleration:

* linear closed loop (``ẋ = A x + B_u u + B_r r`` with u, r held): ``ẍ = A ẋ`` and
  ``ẋ(t_k + s) = e^{A s} ẋ(t_k)``, so ``‖C ẍ‖ ≤ κ ‖ẋ(t_k)‖`` with
  ``κ = max_{s ∈ [0, h]} ‖C A e^{A s}‖₂`` (:func:`linear_curvature`), a constant
  times an expression of the decision variables;
* nonlinear closed loop: a constant bound over the region where the rate holds,
  from interval arithmetic (see :mod:`erosion_cli.tube.interval`).

This module also holds the independent witness: the plan replayed on a grid
``substeps`` times finer than the nodes and its clearance to the inflated sets.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import casadi as ca
import numpy as np
from scipy.linalg import expm

from ..tube.certify import drift_discontinuity, rewritten_drift
from ..geometry.sets import ConstraintSet
from ..model.integrate import coupled_components, replay_closed_loop
from ..model.models import ClosedLoop
from ..tube.region import Region

#: Grid points over [0, h] on which ‖C A e^{As}‖ is evaluated before the remainder is added.
CURVATURE_SAMPLES = 65


def linear_curvature(A: np.ndarray, C: np.ndarray, h: float) -> tuple[float, tuple[int, ...]]:
    """An upper bound on ``max_{s ∈ [0, h]} ‖C A e^{A s}‖₂``, and the states whose rates it reads.

    The maximum over a uniform grid of :data:`CURVATURE_SAMPLES` points plus
    the largest change between a grid point and the time it stands for:
    ``‖d/ds C A e^{As}‖ = ‖C A² e^{As}‖ ≤ ‖C A²‖₂ e^{‖A‖₂ h}``, times half the
    grid spacing. Sound for every s in the interval.

    Parameters
    ----------
    A : ndarray, shape (n, n)
        Closed-loop drift matrix, 1/s.
    C : ndarray, shape (d, n)
        Coordinates.
    h : float
        Interval, seconds.

    Returns
    -------
    (kappa, support)
        κ, and the state components j whose column of ``C A e^{As}`` may be non-zero
        for some s: ``‖C ẍ‖ ≤ κ ‖ẋ_support‖``, so decoupled states stay out of the bound.
        ``C A e^{As} = Σ_k C A^{k+1} s^k / k!`` and, by Cayley–Hamilton, its columns are
        spanned by those of ``C A^{k+1}``, k < n: the support is the union of their
        structural patterns (boolean products of the patterns of C and A, a superset
        of the numerical one).
    """
    n = A.shape[0]
    pattern = (A != 0).astype(int)
    reach = ((C != 0).astype(int) @ pattern) > 0
    used = reach.any(axis=0)
    for _ in range(n - 1):
        reach = (reach.astype(int) @ pattern) > 0
        used |= reach.any(axis=0)
    # A is block-diagonal over its components, so C A e^{As} lives on the components C reads
    # (exactly: its other columns are zero) and ‖A‖₂ is the largest of the blocks' norms.
    components = coupled_components(A)
    read = np.flatnonzero(np.any(C != 0, axis=0))
    S = np.concatenate([b for b in components if np.isin(b, read).any()] + [np.zeros(0, int)])
    A_S, C_S = A[np.ix_(S, S)], C[:, S]
    norm_A = max((float(np.linalg.norm(A[np.ix_(b, b)], 2)) for b in components), default=0.0)
    s = np.linspace(0.0, h, CURVATURE_SAMPLES)
    step = expm(A_S * (s[1] - s[0]))
    E = np.eye(S.size)
    best = 0.0
    CA = C_S @ A_S
    for _ in s:
        best = max(best, float(np.linalg.norm(CA @ E, 2)) if S.size else 0.0)
        E = E @ step
    spacing = s[1] - s[0]
    remainder = (np.linalg.norm(CA @ A_S, 2) if S.size else 0.0) * np.exp(norm_A * h) * spacing / 2.0
    return best + float(remainder), tuple(int(j) for j in np.flatnonzero(used))


@dataclass(frozen=True)
class MotionGroup:
    """Coordinates whose motion between nodes enters a margin, with their acceleration bound.

    Attributes
    ----------
    C : ndarray, shape (d, n)
        Coordinates ``z = C x`` (a selection of states, or a row of the gain for an applied input).
    curvature : float
        κ with ``‖C ẍ‖ ≤ κ ‖ẋ_support(t_k)‖`` on every interval (linear closed loops), else NaN.
    acceleration : float
        A constant bound on ``‖C ẍ‖`` (nonlinear closed loops, over the region), else NaN.
    support : tuple of int
        The states whose rates the linear bound reads (all, for a nonlinear loop).
    """

    C: np.ndarray
    curvature: float
    acceleration: float
    support: tuple[int, ...] = ()

    @property
    def linear(self) -> bool:
        """True when the bound is κ‖ẋ‖ (linear loops), False for a constant bound."""
        return not np.isnan(self.curvature)


def state_groups(sets: list[ConstraintSet]) -> list[tuple[int, ...]]:
    """The distinct coordinate groups (state index tuples) of the sets' margins, in order of appearance."""
    groups: list[tuple[int, ...]] = []
    for s in sets:
        for axes, _ in s.margin_groups():
            if axes not in groups:
                groups.append(axes)
    return groups


def selector_of(axes: tuple[int, ...], n: int) -> np.ndarray:
    """Selector matrix (d, n) of the state components ``axes``."""
    C = np.zeros((len(axes), n))
    C[np.arange(len(axes)), list(axes)] = 1.0
    return C


def linear_groups(loop: ClosedLoop, matrices: list[np.ndarray], h: float) -> list[MotionGroup]:
    """Motion groups of a linear closed loop: κ for each coordinate map."""
    groups = []
    for C in matrices:
        kappa, support = linear_curvature(loop.A_cl, C, h)
        groups.append(MotionGroup(C, kappa, float("nan"), support))
    return groups


@dataclass(frozen=True)
class DenseCheck:
    """Clearance of the nominal path on a grid ``substeps`` times finer than the nodes.

    Attributes
    ----------
    substeps : int
    min_clearance : float
        ``min over t and sets of distance(x_t) − depth(t)``, in each set's
        coordinates (a moving set where it is at t); ≥ 0 means the path stays
        outside every inflated set.
    worst : str
        Name of the set where the minimum is attained.
    worst_time : float
        Time of the minimum, seconds.
    """

    substeps: int
    min_clearance: float
    worst: str
    worst_time: float

    @property
    def clear(self) -> bool:
        """True when the replayed path stays outside every inflated set."""
        return self.min_clearance >= 0.0


def witness_path(loop: ClosedLoop, t: np.ndarray, x0: np.ndarray, u: np.ndarray, x_ref: np.ndarray, substeps: int,
                 rk4_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """The plan replayed from ``x0`` on the witness's grid: times (N·substeps + 1,) and states (N·substeps + 1, n).

    Exact for a linear closed loop; ``rk4_steps`` RK4 steps per fine step otherwise. Parameters as
    :func:`dense_check`.
    """
    h = float(t[1] - t[0])
    if loop.is_linear:  # exact at the substeps
        x = replay_closed_loop(loop, x0, u, x_ref, h, substeps)
    else:
        x = replay_closed_loop(loop, x0, u, x_ref, h, substeps * rk4_steps)[::rk4_steps]
    return np.linspace(t[0], t[-1], x.shape[0]), x


def dense_check(loop: ClosedLoop, t: np.ndarray, x0: np.ndarray, u: np.ndarray, x_ref: np.ndarray,
                sets: list[ConstraintSet], depth: Callable[[str, np.ndarray], np.ndarray], substeps: int,
                rk4_steps: int) -> DenseCheck:
    """Replay a plan on a fine grid and measure its clearance to the inflated sets.

    Parameters
    ----------
    loop : ClosedLoop
    t : ndarray, shape (N+1,)
        Node times, seconds (uniform).
    x0 : ndarray, shape (n,)
    u : ndarray, shape (N, p)
    x_ref : ndarray, shape (N, n)
        The plan's held inputs and references.
    sets : list of ConstraintSet
    depth : callable
        ``depth(name, times)``: the erosion depth of a set at an array of times.
    substeps : int
        Fine steps per interval: exact for a linear closed loop, each of ``rk4_steps`` RK4 steps otherwise.
    rk4_steps : int
    """
    times, x = witness_path(loop, t, x0, u, x_ref, substeps, rk4_steps)
    return witness_clearance(times, x, sets, depth, substeps)


def witness_clearance(times: np.ndarray, x: np.ndarray, sets: list[ConstraintSet],
                      depth: Callable[[str, np.ndarray], np.ndarray], substeps: int) -> DenseCheck:
    """The witness's clearance of a replayed path (:func:`witness_path`) to the inflated sets.

    Parameters
    ----------
    times : ndarray, shape (M,)
        Fine times, seconds.
    x : ndarray, shape (M, n)
        The replayed states there.
    sets, depth, substeps
        As :func:`dense_check`.
    """
    worst, worst_name, worst_time = np.inf, "none", 0.0
    for s in sets:
        clearance = s.distance(x[:, list(s.axes)].T, times) - depth(s.name, times)
        k = int(np.argmin(clearance))
        if clearance[k] < worst:
            worst, worst_name, worst_time = float(clearance[k]), s.name, float(times[k])
    return DenseCheck(substeps, worst, worst_name, worst_time)


def _flow(loop: ClosedLoop, C: np.ndarray | None) -> ca.Function:
    """SX function of ``(x, u, e)``: the drift f (C is None) or ``C ẍ = C J f`` with u and x_ref held.

    The drift is the :func:`erosion_cli.tube.certify.rewritten_drift`, so that where
    it has a kink (``fabs``, ``fmin``, ``fmax``) the enclosure of ``J`` contains
    the Clarke gradient and bounds ``ẍ`` almost everywhere, as the Lipschitz
    argument of docs/theory.md §5.4 needs.
    """
    x, u, r, f_r = rewritten_drift(loop)
    e = ca.SX.sym("e", loop.n)
    if C is None:
        return ca.Function("f", [ca.vertcat(x, u, e)], [ca.substitute(f_r, r, x + e)])
    # x_ref = x + e is held on the interval: differentiate along the flow with x_ref fixed.
    accel = ca.substitute(ca.mtimes(ca.jacobian(f_r, x), f_r), r, x + e)
    return ca.Function("accel", [ca.vertcat(x, u, e)], [ca.mtimes(ca.DM(C), accel)])


def _enclosure_magnitude(function: ca.Function, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """``max(|lo|, |hi|)`` of each output of ``function`` over the box, by interval arithmetic."""
    from ..tube.interval import enclose

    lo, hi = enclose(function, lower[None, :], upper[None, :])
    return np.maximum(np.abs(lo[0]), np.abs(hi[0]))


def region_bounds(loop: ClosedLoop, region: Region) -> Region:
    """The region with its bounds ``|ẋ_i| ≤ speed_i`` and ``|ẍ_i| ≤ acceleration_i`` over it (interval arithmetic).

    Raises
    ------
    ValueError
        When the drift or its derivative along the flow is not bounded over the region
        (an unbounded box, a singularity).
    """
    jumps = drift_discontinuity(loop, region)
    if jumps:
        raise ValueError(f"the drift may jump in the state over the declared region (through {', '.join(jumps)}), "
                         "so the motion between nodes has no bound: expected a drift that is Lipschitz in the "
                         "state over the region (keep atan2 away from its cut, avoid sign, floor, comparisons)")
    lower, upper = region.lower, region.upper
    speed = _enclosure_magnitude(_flow(loop, None), lower, upper)
    acceleration = _enclosure_magnitude(_flow(loop, np.eye(loop.n)), lower, upper)
    if not (np.all(np.isfinite(speed)) and np.all(np.isfinite(acceleration))):
        raise ValueError("the drift is not bounded over the declared region (an unbounded box or a "
                         "singularity): expected finite state, input and tracking-error boxes")
    return region.with_motion(speed, acceleration)


def region_acceleration(loop: ClosedLoop, region: Region, C: np.ndarray) -> float:
    """A bound on ``‖C ẍ‖₂`` over the region, with u and x_ref held (interval arithmetic).

    Raises
    ------
    ValueError
        When it is not bounded there.
    """
    lower, upper = region.lower, region.upper
    bound = float(np.linalg.norm(_enclosure_magnitude(_flow(loop, C), lower, upper)))
    if not np.isfinite(bound):
        raise ValueError("the acceleration of the path between nodes is not bounded over the declared region: "
                         "expected finite state, input and tracking-error boxes")
    return bound
