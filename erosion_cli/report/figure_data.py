"""What the figures show, computed from a result file alone: clearances and applied inputs.

* :func:`clearance_series`: the stored plan replayed on the grid of the solver's
  witness (``/solver`` ``dense_substeps`` per interval, the same replay as
  :func:`erosion_cli.ocp.clearance.dense_check`), with its signed distance to every
  set (obstacles, separations, the workspace) in the set's own coordinates and
  the set's erosion depth ``erosion_scale · r_P(t)``. The optimiser keeps the
  distance above the depth at every node with the motion between nodes as a
  margin, so on a ``solved`` plan the distance stays above the depth for all t;
  the smallest gap is the stored witness ``dense_min_clearance``.
* :func:`applied_inputs`: the applied input ``w = law(x, u, x_ref)``
  (``u + K(x − x_ref)`` for a linear law) along a path, with u and x_ref held
  on every control interval.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.integrate import replay_closed_loop
from ..io.result import Result


@dataclass(frozen=True)
class ClearanceSeries:
    """The replayed nominal path and its distance to every set against the set's erosion depth.

    Attributes
    ----------
    t : ndarray, shape (M,)
        Time grid, seconds: ``substeps`` points per control interval.
    x : ndarray, shape (M, n)
        Replayed nominal states.
    names, legends : tuple of str
        Name of each set and its name in a legend (``legend()`` of the set).
    axes : tuple of tuple of int
        State indices of each set's coordinates.
    distance : ndarray, shape (s, M)
        Signed distance of the path to each set in its coordinates (positive in the free space).
    depth : ndarray, shape (s, M)
        Erosion depth of each set, ``erosion_scale · r_P(t)``, same units.
    substeps : int
        Grid points per control interval.
    """

    t: np.ndarray
    x: np.ndarray
    names: tuple[str, ...]
    legends: tuple[str, ...]
    axes: tuple[tuple[int, ...], ...]
    distance: np.ndarray
    depth: np.ndarray
    substeps: int

    @property
    def slack(self) -> np.ndarray:
        """``distance − depth`` (s, M): ≥ 0 where the path is outside the inflated set."""
        return self.distance - self.depth


def clearance_series(r: Result) -> ClearanceSeries:
    """Replay the stored plan on the witness's grid and measure its distance to every set.

    The replay starts at the stored ``x_0`` with the stored held ``u`` and
    ``x_ref`` exactly as the solver's witness (:func:`erosion_cli.ocp.clearance.dense_check`)
    does, exact at the grid points for a linear closed loop and ``rk4_steps`` RK4 steps
    per grid step otherwise, so ``min(slack)`` reproduces ``/solver`` ``dense_min_clearance``.
    """
    sets = r.sets
    h = float(r.plan.t[1] - r.plan.t[0])
    substeps = r.dense.substeps
    plan = (r.plan.x[0], r.plan.u, r.plan.x_ref, h)
    if r.loop.is_linear:
        x = replay_closed_loop(r.loop, *plan, substeps)
    else:
        x = replay_closed_loop(r.loop, *plan, substeps * r.rk4_steps)[::r.rk4_steps]
    t = np.linspace(r.plan.t[0], r.plan.t[-1], x.shape[0])
    distance = np.array([s.distance(x[:, list(s.axes)].T, t) for s in sets]).reshape(len(sets), t.size)
    depth = np.array([r.depth(s.name, t) for s in sets]).reshape(len(sets), t.size)
    return ClearanceSeries(t, x, tuple(s.name for s in sets), tuple(s.legend() for s in sets),
                           tuple(tuple(s.axes) for s in sets), distance, depth, substeps)


def held_interval(t: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """Index (M,) of the control interval whose held u and x_ref act at each time: right-continuous, the last at T."""
    h = float(nodes[1] - nodes[0])
    k = np.floor((np.asarray(t, float) - nodes[0]) / h + 1e-9).astype(int)
    return np.clip(k, 0, nodes.size - 2)


def applied_inputs(r: Result, t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The applied input ``w = law(x, u, x_ref)`` along states x at times t.

    Parameters
    ----------
    r : Result
    t : ndarray, shape (M,)
        Times, seconds; the held u and x_ref of :func:`held_interval` act at each.
    x : ndarray, shape (..., M, n)
        States (one path, or a batch of paths).

    Returns
    -------
    ndarray, shape (..., M, p)
    """
    k = held_interval(t, r.plan.t)
    lead = x.shape[:-2]
    u = np.broadcast_to(r.plan.u[k], lead + (t.size, r.loop.p))
    ref = np.broadcast_to(r.plan.x_ref[k], lead + (t.size, r.loop.n))
    flat = lambda a: a.reshape(-1, a.shape[-1]).T  # noqa: E731 - (batch, d) -> (d, batch)
    w = np.asarray(r.loop.applied(flat(x), flat(u), flat(ref)), float)
    return w.T.reshape(lead + (t.size, r.loop.p))
