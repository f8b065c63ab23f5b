"""Integration of the closed loop over a control interval, with its running cost.

Two ways, one per kind of closed loop:

* classical Runge–Kutta (RK4), for any closed loop: the same step serves the
  optimiser (CasADi expressions) and the replays (numpy batches), because it
  only uses arithmetic on its arguments;
* exact discretisation, for linear closed loops: ``x_{k+1} = Φ x_k + Γ w_k``
  from a matrix exponential, and the running cost over the interval as an
  exact quadratic form (:class:`IntervalCost`), so the nodes are the
  continuous-time solution itself.
"""

from __future__ import annotations

from dataclasses import dataclass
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


def replay_linear(A: np.ndarray, B_u: np.ndarray, B_r: np.ndarray, x0: np.ndarray, u: np.ndarray, r: np.ndarray,
                  h: float, steps: int) -> np.ndarray:
    """The exact solution of ``ẋ = A x + B_u u + B_r r`` at ``steps`` equal substeps of every interval.

    Within an interval the held inputs give ``x(t_k + j h/steps) = Φ_j x_k + Γ_j w_k`` with
    ``Φ_j = e^{A j h/steps}``; the states at all substeps of an interval are one batched product.

    Parameters
    ----------
    A, B_u, B_r : ndarray, shapes (n, n), (n, p), (n, n)
    x0 : ndarray, shape (n,)
    u : ndarray, shape (N, p)
    r : ndarray, shape (N, n)
    h : float
        Control interval, seconds.
    steps : int

    Returns
    -------
    ndarray, shape (N * steps + 1, n)
        States at times ``k h / steps``.
    """
    n, N = x0.size, u.shape[0]
    Phi1, Gamma1 = exact_step(A, np.hstack([B_u, B_r]), h / steps)
    Phi, Gamma = np.empty((steps, n, n)), np.empty((steps, n, Gamma1.shape[1]))
    Phi[0], Gamma[0] = Phi1, Gamma1
    for j in range(1, steps):
        Phi[j], Gamma[j] = Phi1 @ Phi[j - 1], Phi1 @ Gamma[j - 1] + Gamma1
    out = np.empty((N * steps + 1, n))
    out[0] = x = np.asarray(x0, float)
    held = np.hstack([u, r])
    for k in range(N):
        block = Phi @ x + Gamma @ held[k]
        out[k * steps + 1:(k + 1) * steps + 1] = block
        x = block[-1]
    return out


def replay_closed_loop(loop, x0: np.ndarray, u: np.ndarray, r: np.ndarray, h: float, steps: int) -> np.ndarray:
    """The deterministic closed loop at ``steps`` substeps of every interval: exact if linear, else RK4 substeps.

    Parameters are those of :func:`replay`; ``loop`` is a :class:`~erosion_cli.model.models.ClosedLoop`.
    """
    if loop.is_linear:
        return replay_linear(loop.A_cl, loop.B_u, loop.B_r, x0, u, r, h, steps)
    return replay(loop.f_numpy, x0, u, r, h, steps)


def coupled_components(M: np.ndarray) -> list[np.ndarray]:
    """Index sets of the connected components of the pattern of a square matrix M (m, m).

    ``i`` and ``j`` are in one component when a chain of nonzeros ``M[a, b]`` or
    ``M[b, a]`` links them. Permuted to these components M is block-diagonal,
    and so is every power of M and its exponential.

    Returns
    -------
    list of ndarray of int
        Increasing indices of each component, in order of their first index.
    """
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    count, labels = connected_components(csr_matrix(M != 0), directed=True, connection="weak")
    order = np.argsort(labels, kind="stable")
    starts = np.searchsorted(labels[order], np.arange(count + 1))
    blocks = [order[a:b] for a, b in zip(starts[:-1], starts[1:])]
    return sorted(blocks, key=lambda b: int(b[0]))


def block_expm(M: np.ndarray) -> np.ndarray:
    """``e^M`` (m, m) from the exponentials of the decoupled blocks of M (:func:`coupled_components`).

    Exact, not an approximation: ``e^M`` is block-diagonal over the components, and each
    block is the exponential of M's block. k decoupled agents cost k small exponentials
    instead of one of size k times theirs.
    """
    from scipy.linalg import expm  # here: the Monte-Carlo workers import this module but never discretise

    E = np.zeros_like(M, dtype=float)
    for b in coupled_components(M):
        E[np.ix_(b, b)] = expm(M[np.ix_(b, b)])
    return E


def exact_step(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation of ``ẋ = A x + B w`` over a step h.

    Parameters
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, q)
        Input matrix of the held inputs (for a closed loop, ``[B_u, B_r]``).
    h : float
        Step, seconds.

    Returns
    -------
    (Phi, Gamma) : ndarray, shapes (n, n) and (n, q)
        ``x(t + h) = Phi x(t) + Gamma w`` with w constant on the step:
        ``Phi = e^{A h}``, ``Gamma = ∫_0^h e^{A s} ds B``, from one matrix
        exponential of the augmented matrix ``[[A, B], [0, 0]]`` (:func:`block_expm`).
    """
    n, q = B.shape
    M = np.zeros((n + q, n + q))
    M[:n, :n] = A
    M[:n, n:] = B
    E = block_expm(M * h)
    return E[:n, :n], E[:n, n:]


#: Gauss–Legendre nodes used for the exact interval cost; the integrand is analytic
#: (matrix exponentials), so 16 nodes are exact to rounding for ‖A‖ h up to about 5.
_COST_NODES = 16


@dataclass(frozen=True)
class IntervalCost:
    """The running cost over one interval of a linear closed loop, as an exact quadratic form.

    With ``z = (x_k, u_k, r_k)`` (2n + p) held on ``[t_k, t_k + h]`` and the
    straight-line guess ``x_guess(t_k + s) = g_k + s ġ``, the integral
    ``∫_0^h ℓ(x(s), u_k, r_k, t_k + s) ds = zᵀ H z − 2 zᵀ (G0 g_k + G1 ġ) + c(g_k)``
    exactly (up to the quadrature's rounding), with ``c(g) = h gᵀW g + h² gᵀW ġ + h³/3 ġᵀW ġ``.

    Attributes
    ----------
    H : ndarray, shape (2n + p, 2n + p)
    G0, G1 : ndarray, shape (2n + p, n)
    W : ndarray, shape (n,)
        Weights of the guess term.
    slope : ndarray, shape (n,)
        ġ, the straight line's velocity.
    h : float
    """

    H: np.ndarray
    G0: np.ndarray
    G1: np.ndarray
    W: np.ndarray
    slope: np.ndarray
    h: float

    def offset(self, g_k: np.ndarray) -> tuple[np.ndarray, float]:
        """The linear coefficient ``G0 g_k + G1 ġ`` (2n + p,) and the constant c(g_k) of an interval."""
        lin = self.G0 @ g_k + self.G1 @ self.slope
        W, d, h = self.W, self.slope, self.h
        const = h * g_k @ (W * g_k) + h * h * g_k @ (W * d) + h**3 / 3.0 * d @ (W * d)
        return lin, float(const)


def linear_interval_cost(A: np.ndarray, B_u: np.ndarray, B_r: np.ndarray, guess_w: np.ndarray,
                         input_w: np.ndarray, reference_w: np.ndarray, uses_reference: bool,
                         slope: np.ndarray, h: float) -> IntervalCost:
    """The exact quadratic form of :class:`IntervalCost` for ``ẋ = A x + B_u u + B_r r``.

    The weights are diagonal, so the form splits over the components of ``z = (x, u, r)``
    that the dynamics and the reference term ``x_i − r_i`` couple (:func:`coupled_components`):
    each component's part is computed from its own small exponentials, and the parts are
    placed in H, G0 and G1, which are zero between components.

    Parameters
    ----------
    A, B_u, B_r : ndarray, shapes (n, n), (n, p), (n, n)
    guess_w, input_w, reference_w : ndarray, shapes (n,), (p,), (n,)
        Weights of ``(x − x_guess)²``, ``u²`` and ``(x − r)²``.
    uses_reference : bool
        Whether the reference term is present.
    slope : ndarray, shape (n,)
        Velocity of the straight-line guess.
    h : float
        Interval, seconds.
    """
    n, p = B_u.shape
    size = 2 * n + p
    pattern = np.zeros((size, size), bool)
    pattern[:n, :n] = A != 0
    pattern[:n, n:n + p] = B_u != 0
    pattern[:n, n + p:] = B_r != 0
    if uses_reference:
        pattern[np.arange(n), n + p + np.arange(n)] = True
    H = np.zeros((size, size))
    G0 = np.zeros((size, n))
    G1 = np.zeros((size, n))
    for b in coupled_components(pattern):
        bx, bu, br = b[b < n], b[(b >= n) & (b < n + p)] - n, b[b >= n + p] - n - p
        if bx.size == 0:  # inputs or references that reach no state: only the input term below
            continue
        Hb, G0b, G1b = _interval_cost_terms(A[np.ix_(bx, bx)], B_u[np.ix_(bx, bu)], B_r[np.ix_(bx, br)],
                                            guess_w[bx], reference_w[bx], uses_reference, br, bx, h)
        H[np.ix_(b, b)] = Hb
        G0[np.ix_(b, bx)] = G0b
        G1[np.ix_(b, bx)] = G1b
    H[n:n + p, n:n + p] += h * np.diag(input_w)
    return IntervalCost(0.5 * (H + H.T), G0, G1, np.asarray(guess_w, float), np.asarray(slope, float), h)


#: Components' cost terms already computed, by their inputs: a swarm's agents (and its sub-problems) share them.
_COST_TERMS: dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

#: At most this many components' terms are kept.
_COST_TERMS_KEPT = 256


def _interval_cost_terms(A: np.ndarray, B_u: np.ndarray, B_r: np.ndarray, guess_w: np.ndarray,
                         reference_w: np.ndarray, uses_reference: bool, refs: np.ndarray, states: np.ndarray,
                         h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_cost_terms` of one component, computed once for equal inputs (copies of the kept arrays).

    The terms depend on the states' indices only through where each reference sits among them.
    """
    arrays = [np.asarray(a, float) for a in (A, B_u, B_r, guess_w, reference_w)]
    key = (tuple(a.shape for a in arrays), tuple(a.tobytes() for a in arrays), bool(uses_reference),
           np.searchsorted(states, refs).tobytes(), float(h))
    if key not in _COST_TERMS:
        if len(_COST_TERMS) >= _COST_TERMS_KEPT:
            _COST_TERMS.clear()
        _COST_TERMS[key] = _cost_terms(*arrays, uses_reference, refs, states, h)
    return tuple(a.copy() for a in _COST_TERMS[key])


def _cost_terms(A: np.ndarray, B_u: np.ndarray, B_r: np.ndarray, guess_w: np.ndarray, reference_w: np.ndarray,
                uses_reference: bool, refs: np.ndarray, states: np.ndarray,
                h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The guess and reference terms of H, G0, G1 for one component, by Gauss–Legendre quadrature.

    Parameters
    ----------
    A, B_u, B_r : ndarray, shapes (nb, nb), (nb, pb), (nb, qb)
        The component's blocks; its z is ``(x_b, u_b, r_b)``.
    guess_w, reference_w : ndarray, shape (nb,)
    uses_reference : bool
    refs, states : ndarray of int, shapes (qb,), (nb,)
        Global state indices of the component's references and states: reference ``refs[j]``
        enters the term of state ``refs[j]``.
    h : float
    """
    nb, pb = B_u.shape
    nodes, weights = np.polynomial.legendre.leggauss(_COST_NODES)
    size = nb + pb + refs.size
    H = np.zeros((size, size))
    G0 = np.zeros((size, nb))
    G1 = np.zeros((size, nb))
    pick_r = np.zeros((nb, size))
    if uses_reference:  # then every reference shares the component of its state
        pick_r[np.searchsorted(states, refs), nb + pb + np.arange(refs.size)] = 1.0
    for s, w in zip(0.5 * h * (nodes + 1.0), 0.5 * h * weights):
        Phi, Gamma = exact_step(A, np.hstack([B_u, B_r]), s)
        M = np.hstack([Phi, Gamma])  # x(s) = M z
        H += w * M.T @ (guess_w[:, None] * M)
        G0 += w * M.T * guess_w[None, :]
        G1 += w * s * M.T * guess_w[None, :]
        if uses_reference:
            D = M - pick_r
            H += w * D.T @ (reference_w[:, None] * D)
    return H, G0, G1
