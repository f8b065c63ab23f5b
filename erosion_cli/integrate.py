"""Classical Runge–Kutta (RK4) integration of the closed loop and its running cost.

The same step serves the optimiser (CasADi expressions) and the replay and
dense checks (numpy batches): it only uses arithmetic on its arguments.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np


def rk4_interval(
    drift: Callable[[Any, Any, Any], Any],
    running_cost: Callable[[Any, Any, Any, Any], Any],
    x: Any,
    u: Any,
    r: Any,
    t0: Any,
    h: float,
    steps: int,
) -> tuple[Any, Any]:
    """Integrate one control interval of length h with ``steps`` RK4 steps.

    ``u`` and ``r`` are held constant over the interval (zero-order hold).

    Parameters
    ----------
    drift : callable
        ``drift(x, u, r) -> ẋ``.
    running_cost : callable
        ``running_cost(x, u, r, t) -> ℓ``.
    x : array or CasADi column, shape (n,) or (n, batch)
        State at ``t0``.
    u, r : arrays or CasADi columns
        Feed-forward input and reference on the interval.
    t0 : float or CasADi scalar
        Start of the interval, seconds.
    h : float
        Interval length, seconds.
    steps : int
        Number of RK4 steps in the interval.

    Returns
    -------
    (x_next, q)
        The state at ``t0 + h`` and ``∫ ℓ dt`` over the interval, both by RK4.
    """
    dt = h / steps
    q = 0.0
    for j in range(steps):
        t = t0 + j * dt
        k1 = drift(x, u, r)
        l1 = running_cost(x, u, r, t)
        x2 = x + 0.5 * dt * k1
        k2 = drift(x2, u, r)
        l2 = running_cost(x2, u, r, t + 0.5 * dt)
        x3 = x + 0.5 * dt * k2
        k3 = drift(x3, u, r)
        l3 = running_cost(x3, u, r, t + 0.5 * dt)
        x4 = x + dt * k3
        k4 = drift(x4, u, r)
        l4 = running_cost(x4, u, r, t + dt)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        q = q + dt / 6.0 * (l1 + 2 * l2 + 2 * l3 + l4)
    return x, q


def replay(
    drift: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray],
    x0: np.ndarray,
    u: np.ndarray,
    r: np.ndarray,
    h: float,
    steps: int,
) -> np.ndarray:
    """Deterministic closed-loop states at ``steps`` equal substeps of every interval.

    Parameters
    ----------
    drift : callable
        Numpy drift on (n, 1) columns.
    x0 : ndarray, shape (n,)
    u : ndarray, shape (N, p)
    r : ndarray, shape (N, n)
    h : float
        Control interval, seconds.
    steps : int
        RK4 steps per interval; the output has one row per step.

    Returns
    -------
    ndarray, shape (N * steps + 1, n)
        States at times ``k h / steps``.
    """
    N = u.shape[0]
    out = np.empty((N * steps + 1, x0.size))
    out[0] = x0
    x = x0[:, None].astype(float)
    zero = lambda *_: 0.0  # noqa: E731 - the replay needs no cost
    for k in range(N):
        uk, rk = u[k][:, None], r[k][:, None]
        for j in range(steps):
            x, _ = rk4_interval(drift, zero, x, uk, rk, 0.0, h / steps, 1)
            out[k * steps + j + 1] = x[:, 0]
    return out
