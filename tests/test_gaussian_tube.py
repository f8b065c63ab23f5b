"""The exact Gaussian tube of linear loops (erosion_cli/tube/gaussian.py, docs/theory.md §13)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad, quad_vec
from scipy.linalg import expm, solve_banded, sqrtm
from scipy.optimize import brentq, minimize_scalar
from scipy.stats import chi2

from erosion_cli.tube.gaussian import (chernoff_radius, covariance, gaussian_radius, increment_covariance,
                                       maximal_radius, metric_weights, propagator_factor, tail_radius)
from erosion_cli.tube.radius import erosion_scale, selector

# The paper's double integrator (per axis A = [[0, 1], [-10, -5]], g = 0.08 I6) and the erosion-optimal
# metric its plan stores (docs/theory.md §3), per axis block [[a, b], [b, d]].
DI_A = np.kron(np.array([[0.0, 1.0], [-10.0, -5.0]]), np.eye(3))
DI_G = 0.08 * np.eye(6)
DI_P = np.kron(np.array([[0.9702012869898555, 0.16427152095682512],
                         [0.16427152095682512, 0.09441952784061014]]), np.eye(3))
DI_SCALE = erosion_scale(DI_P, selector((0, 1, 2), 6))


def chernoff_constant(A, g, P, T, delta, M, s):
    """The reference construction of docs/theory.md §13.3: Chernoff with Σ(T) at every grid point, Doob's
    inequality for the increments."""
    rho = chernoff_radius(metric_weights(covariance(A, g, T), P), s * delta / M)
    a = chernoff_radius(metric_weights(increment_covariance(A, g, T / M), P), (1 - s) * delta / M)
    return propagator_factor(A, P, T / M) * (rho + a)


@pytest.mark.parametrize("M, s, radius, erosion", [(1000, 0.9, 0.3054, 0.369), (10_000, 0.9, 0.2935, None),
                                                   (10_000, 0.95, 0.2933, 0.3545)])
def test_reference_numbers_of_the_notes(M, s, radius, erosion):
    r = chernoff_constant(DI_A, DI_G, DI_P, 5.0, 1e-4, M, s)
    assert r == pytest.approx(radius, abs=6e-5)
    if erosion is not None:
        assert r * DI_SCALE == pytest.approx(erosion, abs=6e-4 if M == 1000 else 6e-5)
    # The module's tube (time-varying, with the χ² dominance and Lévy's inequality as alternatives) is never wider.
    tube = gaussian_radius(DI_A, DI_G, DI_P, 5.0, 1e-4, M, s)
    assert float(tube(5.0)) <= r
    assert tube.grid == M and tube.split == s


def test_default_tube_of_the_paper_double_integrator_meets_the_issue_target():
    tube = gaussian_radius(DI_A, DI_G, DI_P, 5.0, 1e-4)
    # Theorem 1 gives r_P(T) = 0.3845 and an erosion of 0.4647 with this metric; the target is <= 0.36.
    assert float(tube(5.0)) * DI_SCALE <= 0.3545
    # 1e5 simulated paths put the process's own 0.9999-quantile of the sup near 0.234 in the metric.
    assert float(tube(5.0)) > 0.234
    t = np.linspace(0.0, 5.0, 2001)
    r = tube(t)
    assert np.all(np.diff(r) >= 0) and r[0] < 0.1 * r[-1]  # non-decreasing, thin early (Σ(0) = 0)
    assert r[-1] == tube.values[-1] and float(tube(7.0)) == tube.values[-1]


def _quadrature_covariance(A, g, t, sign=1.0):
    """``∫₀ᵗ e^{±As} g gᵀ e^{±Aᵀs} ds`` by adaptive quadrature (not the block exponential)."""
    G = g @ g.T
    return quad_vec(lambda u: expm(sign * A * u) @ G @ expm(sign * A.T * u), 0.0, t, epsabs=1e-15, epsrel=1e-12)[0]


def _chernoff_by_root(mu, budget):
    """ρ with ``min_λ Π(1 − 2λμ_i)^{−1/2} e^{−λρ²} = budget``: a root in ρ of the minimised bound."""
    def log_bound(rho):
        f = lambda lam: -0.5 * np.log1p(-2 * lam * mu).sum() - lam * rho**2  # noqa: E731
        top = 1 / (2 * mu.max())
        return minimize_scalar(f, bounds=(1e-12 * top, (1 - 1e-12) * top), method="bounded",
                               options={"xatol": 1e-14 * top}).fun
    return brentq(lambda rho: log_bound(rho) - np.log(budget), 1e-9, 100 * np.sqrt(mu.sum()), xtol=1e-14)


def _weights(S, P):
    R = np.real(sqrtm(P))
    return np.linalg.eigvalsh(R @ S @ R)


def test_independent_rederivation_with_quadrature_covariances():
    rng = np.random.default_rng(7)
    A = rng.normal(size=(3, 3)) - 1.5 * np.eye(3)
    assert np.linalg.eigvals(A).real.max() < 0
    g = rng.normal(size=(3, 2)) * 0.2
    B = rng.normal(size=(3, 3))
    P = B @ B.T + 0.5 * np.eye(3)
    T, delta, M, s = 2.0, 1e-3, 40, 0.8
    tube = gaussian_radius(A, g, P, T, delta, M, s, segments=5)
    h = T / M
    nu = _weights(_quadrature_covariance(A, g, h, sign=-1.0), P)
    doob = _chernoff_by_root(nu, (1 - s) * delta / M)
    levy = np.sqrt(nu.max() * chi2.isf((1 - s) * delta / M / 2, 3))
    R = np.real(sqrtm(P))
    c = np.linalg.eigvalsh((R @ A @ np.linalg.inv(R) + (R @ A @ np.linalg.inv(R)).T) / 2).max()
    factor = np.exp(max(c, 0.0) * h)
    taus = np.linspace(0.0, h, 201)
    assert max(np.linalg.norm(R @ expm(A * u) @ np.linalg.inv(R), 2) for u in taus) <= factor
    assert tube.factor == pytest.approx(factor, rel=1e-8)
    assert tube.increment == pytest.approx(min(doob, levy), rel=1e-7)
    assert tube.knots[0] == 0 and tube.knots[-1] == M and len(tube.values) == len(tube.knots) - 1
    for i, j in enumerate(np.array(tube.knots[1:]) - 1):  # a segment's last grid point
        if j == 0:  # d(0) = 0
            rho = 0.0
        else:
            Sigma = _quadrature_covariance(A, g, j * h)
            np.testing.assert_allclose(covariance(A, g, j * h), Sigma, rtol=1e-9, atol=1e-14)
            mu = _weights(Sigma, P)
            rho = min(_chernoff_by_root(mu, s * delta / M), np.sqrt(mu.max() * chi2.isf(s * delta / M, 3)))
        assert tube.values[i] == pytest.approx(factor * (rho + min(doob, levy)), rel=1e-7)
        # Every time of the segment gets its value.
        assert float(tube((tube.knots[i] + 0.5) * h)) == tube.values[i]


def test_tail_radius_bounds_the_exact_tail_of_a_generalised_chi_square():
    # Equal weights: the χ² dominance is exact, and Chernoff is above it.
    beta = 1e-6
    exact = np.sqrt(2.0 * chi2.isf(beta, 3))
    assert float(tail_radius(np.full(3, 2.0), beta)) == pytest.approx(exact, rel=1e-8)
    assert float(chernoff_radius(np.full(3, 2.0), beta)) > exact
    # Two weights: the exact tail by a one-dimensional integral, below the budget and not far below it.
    mu = np.array([1.0, 0.15])
    rho = float(tail_radius(mu, beta))

    def tail(r):  # P(z₀² > r²) + ∫₀^{r²} f_{χ²₁}(x) P(μ₁ z₁² > r² − μ₀ x) dx
        inner = lambda x: chi2.pdf(x, 1) * chi2.sf((r**2 - mu[0] * x) / mu[1], 1)  # noqa: E731
        return quad(inner, 0.0, r**2, epsabs=1e-18, limit=400, points=[r**2 / 2])[0] + chi2.sf(r**2, 1)

    assert tail(rho) <= beta
    assert tail(rho / 1.1) > beta
    # A zero covariance has a zero radius.
    assert float(tail_radius(np.zeros(3), beta)) == 0.0
    assert float(maximal_radius(np.zeros(3), beta)) == 0.0


def _ou_exit_probability(theta, sigma, r, T, nx=401, nt=2000):
    """``P(sup_{t≤T} |X_t| ≥ r)`` of ``dX = −θ X dt + σ dW``, X₀ = 0, from the backward Kolmogorov equation.

    ``q_t = ½σ² q_xx − θ x q_x`` on (−r, r), ``q(±r) = 1``, ``q(·, 0) = 0``; Crank–Nicolson after four
    implicit Euler steps (Rannacher start), returned at x = 0.
    """
    x = np.linspace(-r, r, nx)[1:-1]
    dx, dt = 2 * r / (nx - 1), T / nt
    D, adv = 0.5 * sigma**2 / dx**2, -theta * x / (2 * dx)
    lo, di, up = D - adv, np.full(x.size, -2 * D), D + adv
    q = np.zeros(x.size)
    for k in range(nt):
        w = 1.0 if k < 4 else 0.5
        Lq = di * q + np.r_[0.0, lo[1:] * q[:-1]] + np.r_[up[:-1] * q[1:], 0.0]
        rhs = q + (1 - w) * dt * Lq
        rhs[0] += dt * lo[0]
        rhs[-1] += dt * up[-1]
        ab = np.zeros((3, x.size))
        ab[0, 1:], ab[1], ab[2, :-1] = -w * dt * up[:-1], 1 - w * dt * di, -w * dt * lo[1:]
        q = solve_banded((1, 1), ab, rhs)
    return q[x.size // 2]


def test_ou_exit_solver_against_the_brownian_series():
    # θ = 0: two-sided exit of σW from (−r, r) has the series 1 − (4/π) Σ (−1)^k/(2k+1) e^{−(2k+1)²π²σ²T/(8r²)}.
    sigma, T, r = 0.5, 3.0, 2.0
    k = np.arange(100)
    series = 1 - 4 / np.pi * np.sum((-1.0) ** k / (2 * k + 1) * np.exp(-(2 * k + 1) ** 2 * np.pi**2 * sigma**2 * T
                                                                          / (8 * r**2)))
    assert _ou_exit_probability(0.0, sigma, r, T) == pytest.approx(series, rel=3e-3)


def test_scalar_ou_tube_against_its_first_passage_probability():
    theta, sigma, T, delta = 2.0, 0.5, 3.0, 1e-3
    tube = gaussian_radius(np.array([[-theta]]), np.array([[sigma]]), np.eye(1), T, delta)
    r = float(tube(T))
    # r(t) <= r(T), so {sup |X_t| >= r(T)} lies in the tube's failure event (up to a null set): at most δ.
    assert _ou_exit_probability(theta, sigma, r, T) <= delta
    # And it is not far from the process: the true δ-quantile of sup |X_t| is above r / 1.3.
    assert _ou_exit_probability(theta, sigma, r / 1.3, T) > delta
    # Early, the tube follows the process's spread sqrt(Σ(t)) (its stationary value is σ²/(2θ)).
    assert float(tube(0.05)) < 0.7 * r
