"""Samplers and path checks of the Monte-Carlo validation (docs/theory.md §8).

Statistical tolerances are 4 standard errors of the estimates (plus, for
Euler–Maruyama, its known discretisation bias, computed exactly from the
discrete recursion); every generator is seeded.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad_vec
from scipy.linalg import expm

from erosion_cli.simulate import bridge
from erosion_cli.simulate import montecarlo as mc
from erosion_cli.model.cost import CostModel
from erosion_cli.geometry.sets import Box, Sphere, Workspace
from erosion_cli.model.integrate import replay
from erosion_cli.model.models import make_closed_loop
from erosion_cli.ocp.solver import Plan

# ------------------------------------------------------------------ fixtures
A_OU = np.array([[-1.0, 2.0], [-2.0, -1.5]])
G_OU = np.array([[0.3, 0.0], [0.1, 0.2]])
X0_OU = np.array([1.0, -0.5])
T_OU = 1.0


def linear_loop(A, B, g, K=None):
    n, p = A.shape[0], B.shape[1]
    params = {"A": A, "B": B} | ({"K": K} if K is not None else {})
    return make_closed_loop("linear", "linear" if K is not None else "none", tuple(f"x{i}" for i in range(n)),
                            tuple(f"u{i}" for i in range(p)), g, params)


def make_plan(loop, x0, T, N, u=None, x_ref=None):
    u = np.zeros((N, loop.p)) if u is None else u
    x_ref = np.zeros((N, loop.n)) if x_ref is None else x_ref
    return Plan(np.linspace(0.0, T, N + 1), replay(loop.f_numpy, x0, u, x_ref, T / N, 1), u, x_ref)


def zero_cost(n, p, T):
    z = np.zeros(n)
    return CostModel(z, np.zeros(p), z, z, z, z, T, False)


def ou_simulation(sampler, substeps, intervals=10):
    loop = linear_loop(A_OU, np.zeros((2, 1)), G_OU)
    plan = make_plan(loop, X0_OU, T_OU, intervals)
    return mc.prepare_simulation(loop, plan, zero_cost(2, 1, T_OU), [], None, np.eye(2),
                                 lambda t: np.full(np.shape(t), 1e3), substeps, sampler=sampler)


def terminal_moments(sim, paths, seed):
    """Monte-Carlo mean (n,) and covariance (n, n) of X_T."""
    total = mc.run_chunks(sim, mc.plan_chunks(paths, seed, 2000, 0), workers=1)
    e_mean = total.terminal_sum / paths
    cov = (total.terminal_outer - paths * np.outer(e_mean, e_mean)) / (paths - 1)
    return sim.x_fine[-1] + e_mean, cov


def exact_moments(T=T_OU):
    mean = expm(A_OU * T) @ X0_OU
    cov, _ = quad_vec(lambda s: expm(A_OU * s) @ G_OU @ G_OU.T @ expm(A_OU.T * s), 0.0, T, epsabs=1e-13)
    return mean, cov


def euler_moments(h, steps):
    """Exact moments of the Euler–Maruyama recursion itself."""
    M = np.eye(2) + h * A_OU
    mean, cov = X0_OU.copy(), np.zeros((2, 2))
    for _ in range(steps):
        mean, cov = M @ mean, M @ cov @ M.T + h * G_OU @ G_OU.T
    return mean, cov


def standard_errors(cov, paths):
    """Standard errors of a sample mean (n,) and of a Gaussian sample covariance (n, n)."""
    d = np.diag(cov)
    return np.sqrt(d / paths), np.sqrt((np.outer(d, d) + cov**2) / paths)


# -------------------------------------------------------------- linear algebra
def test_ou_transition_scalar_closed_form():
    a, s, h = -1.7, 0.4, 0.05
    Phi, Q = mc.ou_transition(np.array([[a]]), np.array([[s]]), h)
    assert Phi[0, 0] == pytest.approx(np.exp(a * h), rel=1e-13)
    assert Q[0, 0] == pytest.approx(s * s * np.expm1(2 * a * h) / (2 * a), rel=1e-12)


def test_ou_transition_matches_quadrature():
    Phi, Q = mc.ou_transition(A_OU, G_OU, 0.3)
    _, cov = exact_moments(0.3)
    np.testing.assert_allclose(Phi, expm(A_OU * 0.3), rtol=1e-13)
    np.testing.assert_allclose(Q, cov, rtol=1e-10, atol=1e-15)


def test_psd_factor_of_rank_deficient_covariance():
    v = np.array([[1.0], [2.0], [-1.0]])
    Q = v @ v.T
    L = mc.psd_factor(Q)
    assert L.shape == (3, 1)
    np.testing.assert_allclose(L @ L.T, Q, atol=1e-14)


def test_metric_coordinates():
    rng = np.random.default_rng(0)
    R = rng.normal(size=(3, 3))
    P = R @ R.T + 3 * np.eye(3)
    W = np.array([1.0, 0.0, 2.5])
    T, T_inv, lam = mc.metric_coordinates(P, W)
    e = rng.normal(size=(3, 50))
    y = T @ e
    np.testing.assert_allclose(T @ T_inv, np.eye(3), atol=1e-13)
    np.testing.assert_allclose((y * y).sum(0), np.einsum("ik,ij,jk->k", e, P, e), rtol=1e-12)
    np.testing.assert_allclose(lam @ (y * y), W @ (e * e), rtol=1e-11, atol=1e-14)


def test_cost_expansion_is_exact():
    rng = np.random.default_rng(1)
    n, p, k, T = 4, 2, 30, 3.0
    cost = CostModel(guess=rng.random(n), input=rng.random(p), reference=rng.random(n), terminal=rng.random(n),
                     start=rng.normal(size=n), goal=rng.normal(size=n), T=T, uses_reference=True)
    x, u, r = rng.normal(size=(k, n)), rng.normal(size=(k, p)), rng.normal(size=(k, n))
    t, e = rng.random(k) * T, rng.normal(size=(k, n))
    l0, a, W = mc.cost_expansion(cost, x, u, r, t)
    for i in range(k):
        direct = cost.running((x[i] + e[i])[:, None], u[i][:, None], r[i][:, None], float(t[i]))[0]
        base = cost.running(x[i][:, None], u[i][:, None], r[i][:, None], float(t[i]))[0]
        assert l0[i] == pytest.approx(base, rel=1e-12)
        assert l0[i] + a[i] @ e[i] + W @ e[i] ** 2 == pytest.approx(direct, rel=1e-12)


# ------------------------------------------------------------------- samplers
PATHS = 20_000


def test_euler_maruyama_matches_exact_ou_moments():
    sim = ou_simulation(mc.EULER_MARUYAMA, substeps=100)  # h = 1e-3
    mean, cov = terminal_moments(sim, PATHS, seed=11)
    exact_mean, exact_cov = exact_moments()
    bias_mean, bias_cov = (m - x for m, x in zip(euler_moments(sim.h, sim.steps), exact_moments()))
    se_mean, se_cov = standard_errors(exact_cov, PATHS)
    assert np.all(np.abs(mean - exact_mean) <= 4 * se_mean + np.abs(bias_mean))
    assert np.all(np.abs(cov - exact_cov) <= 4 * se_cov + np.abs(bias_cov))


def test_exact_ou_is_exact_even_on_a_coarse_grid():
    exact_mean, exact_cov = exact_moments()
    se_mean, se_cov = standard_errors(exact_cov, PATHS)
    mean, cov = terminal_moments(ou_simulation(mc.EXACT_OU, substeps=1), PATHS, seed=12)  # h = 0.1
    assert np.all(np.abs(mean - exact_mean) <= 4 * se_mean)
    assert np.all(np.abs(cov - exact_cov) <= 4 * se_cov)
    # At this step Euler-Maruyama is measurably biased: its variance is off by many standard errors.
    em = ou_simulation(mc.EULER_MARUYAMA, substeps=1)
    em_mean, em_cov = euler_moments(em.h, em.steps)
    assert np.abs(em_cov - exact_cov).max() > 10 * se_cov.max()
    mean_em, cov_em = terminal_moments(em, PATHS, seed=13)  # ... and matches its own recursion
    assert np.all(np.abs(mean_em - em_mean) <= 4 * se_mean)
    assert np.all(np.abs(cov_em - em_cov) <= 4 * se_cov)


def test_exact_ou_agrees_with_euler_maruyama():
    fine_em = ou_simulation(mc.EULER_MARUYAMA, substeps=100)
    mean_em, cov_em = terminal_moments(fine_em, PATHS, seed=21)
    mean_ou, cov_ou = terminal_moments(ou_simulation(mc.EXACT_OU, substeps=100), PATHS, seed=22)
    bias_mean, bias_cov = (m - x for m, x in zip(euler_moments(fine_em.h, fine_em.steps), exact_moments()))
    se_mean, se_cov = standard_errors(cov_ou, PATHS)
    assert np.all(np.abs(mean_em - mean_ou) <= 4 * np.sqrt(2) * se_mean + np.abs(bias_mean))
    assert np.all(np.abs(cov_em - cov_ou) <= 4 * np.sqrt(2) * se_cov + np.abs(bias_cov))


# ------------------------------------------------------- checks against brute force
def tight_problem(sampler, applied_limits=None):
    """A 2-D double integrator tracking a line past obstacles and a wall, with a small tube."""
    A = np.zeros((4, 4))
    A[:2, 2:] = np.eye(2)
    B = np.vstack([np.zeros((2, 2)), np.eye(2)])
    K = np.hstack([-10 * np.eye(2), -5 * np.eye(2)])
    loop = linear_loop(A, B, 0.08 * np.eye(4), K)
    T, N = 2.0, 40
    t = np.linspace(0, T, N + 1)[:-1]
    x_ref = np.column_stack([t, 0.02 * np.sin(3 * t), np.ones(N), 0.06 * np.cos(3 * t)])
    u = np.column_stack([np.zeros(N), -0.18 * np.sin(3 * t)])
    plan = make_plan(loop, np.zeros(4), T, N, u, x_ref)
    obstacles = [Sphere("s", (0, 1), np.array([1.0, 0.13]), 0.06),
                 Box("b", (0, 1), np.array([1.4, -0.3]), np.array([1.6, -0.1]))]
    workspace = Workspace((0, 1), np.array([-1.0, -1.0]), np.array([3.0, 0.14]))
    cost = CostModel(guess=np.array([1.0, 1.0, 0.0, 0.2]), input=np.array([0.5, 0.5]),
                     reference=np.full(4, 1.0), terminal=np.array([2.0, 2.0, 0.0, 0.0]),
                     start=np.zeros(4), goal=np.array([2.0, 0.0, 1.0, 0.0]), T=T, uses_reference=True)
    P = np.array([[2.0, 0.0, 0.3, 0.0], [0.0, 2.0, 0.0, 0.3], [0.3, 0.0, 0.5, 0.0], [0.0, 0.3, 0.0, 0.5]])
    sim = mc.prepare_simulation(loop, plan, cost, obstacles, workspace, P,
                                lambda s: 0.12 + 0.04 * np.asarray(s), 4, sampler=sampler,
                                applied_limits=applied_limits)
    return sim, plan, cost, obstacles, workspace, P


@pytest.mark.parametrize("sampler", mc.SAMPLERS)
def test_screened_checks_and_costs_match_brute_force(sampler):
    sim, plan, cost, obstacles, workspace, P = tight_problem(sampler)
    paths = 300
    res = mc.simulate_chunk(sim, paths, np.random.SeedSequence(5), np.arange(paths))
    X = res.sample_paths  # (paths, M, n): every path was recorded
    k, M, n = X.shape
    hit = np.zeros((k, M), dtype=bool)
    for o in obstacles:
        hit |= (o.distance(X[:, :, list(o.axes)].reshape(-1, 2).T) < 0).reshape(k, M)
    hit |= (workspace.distance(X[:, :, [0, 1]].reshape(-1, 2).T) < 0).reshape(k, M)
    collided = hit.any(axis=1)
    E = X - sim.x_fine
    exits = (np.einsum("kmi,ij,kmj->km", E, P, E) > (0.12 + 0.04 * sim.t) ** 2).any(axis=1)
    assert 0 < collided.sum() < paths and 0 < exits.sum() < paths  # the problem is tight enough to test
    assert 0 < res.screened < paths * sim.steps / mc.BLOCK_STEPS  # screening is used, and it screens
    assert res.collisions == collided.sum()
    assert res.tube_exits == exits.sum()
    np.testing.assert_array_equal(np.sort(res.first_collision_times), np.sort(sim.t[np.argmax(hit, 1)[collided]]))

    # Path costs: trapezoid of the running cost per control interval (input and reference held) + terminal.
    Kc = sim.substeps
    J = cost.terminal_cost(X[:, -1, :].T)
    for i in range(plan.u.shape[0]):
        ell = np.array([cost.running(X[:, j, :].T, plan.u[i][:, None], plan.x_ref[i][:, None], sim.t[j])
                        for j in range(i * Kc, (i + 1) * Kc + 1)])
        J = J + sim.h * (ell.sum(axis=0) - 0.5 * (ell[0] + ell[-1]))
    np.testing.assert_allclose(res.sample_costs, J, rtol=1e-10)
    assert res.cost_sum == pytest.approx(float(np.sum(J - sim.cost_fine)), rel=1e-9)

    # Running-cost sums per grid time (input of the interval starting there).
    k_right = np.minimum(np.arange(M) // Kc, plan.u.shape[0] - 1)
    ell = np.array([cost.running(X[:, j, :].T, plan.u[k_right[j]][:, None], plan.x_ref[k_right[j]][:, None],
                                 sim.t[j]) for j in range(M)])  # (M, paths)
    d = ell - sim.running_nominal[:, None]
    np.testing.assert_allclose(res.sum_d, d.sum(axis=1), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(res.sum_d2, (d * d).sum(axis=1), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(res.terminal_sum, E[:, -1, :].sum(axis=0), rtol=1e-9, atol=1e-12)


def test_deterministic_cost_on_the_fine_grid():
    sim, plan, cost, *_ = tight_problem(mc.EXACT_OU)
    Kc, x = sim.substeps, sim.x_fine
    J = float(cost.terminal_cost(x[-1][:, None])[0])
    for i in range(plan.u.shape[0]):
        ell = [cost.running(x[j][:, None], plan.u[i][:, None], plan.x_ref[i][:, None], sim.t[j])[0]
               for j in range(i * Kc, (i + 1) * Kc + 1)]
        J += sim.h * (sum(ell) - 0.5 * (ell[0] + ell[-1]))
    assert sim.cost_fine == pytest.approx(J, rel=1e-12)


# ---------------------------------------------------------------- reproducibility
def test_plan_chunks():
    chunks = mc.plan_chunks(4500, seed=3, chunk_size=2000, samples=50)
    assert chunks.sizes == [2000, 2000, 500]
    assert sum(c.size for c in chunks.columns) == 50
    assert all(np.all((c >= 0) & (c < s)) for c, s in zip(chunks.columns, chunks.sizes))
    again = mc.plan_chunks(4500, seed=3, chunk_size=2000, samples=50)
    assert all(np.array_equal(a, b) for a, b in zip(chunks.columns, again.columns))
    assert [s.spawn_key for s in chunks.seeds] == [(0,), (1,), (2,)]


@pytest.mark.parametrize("sampler", mc.SAMPLERS)
def test_one_and_two_workers_give_identical_results(sampler):
    sim = tight_problem(sampler)[0]
    chunks = mc.plan_chunks(1200, seed=9, chunk_size=400, samples=5)
    one = mc.run_chunks(sim, chunks, workers=1)
    two = mc.run_chunks(sim, chunks, workers=2)
    assert (one.collisions, one.tube_exits, one.screened) == (two.collisions, two.tube_exits, two.screened)
    assert one.collisions > 0
    np.testing.assert_array_equal(one.first_collision_times, two.first_collision_times)
    np.testing.assert_allclose(one.sum_d, two.sum_d, rtol=1e-12)
    np.testing.assert_allclose(one.sample_paths, two.sample_paths, rtol=1e-12)
    assert one.cost_sum == pytest.approx(two.cost_sum, rel=1e-12)


def test_expected_cost_gap_matches_the_ou_covariance():
    # Linear loop, quadratic cost: E[ℓ(X_t)] − ℓ(x_t) = tr(W Σ_t) exactly (E[X_t] = x_t), with Σ_t the
    # OU covariance; the same for the terminal cost.
    sim, plan, cost, *_ = tight_problem(mc.EXACT_OU)
    paths = 6000
    total = mc.run_chunks(sim, mc.plan_chunks(paths, 4, 2000, 0), workers=1)
    A_cl = np.block([[np.zeros((2, 2)), np.eye(2)], [-10 * np.eye(2), -5 * np.eye(2)]])  # A + B K of tight_problem
    Phi, Q = mc.ou_transition(A_cl, 0.08 * np.eye(4), sim.h)
    W = cost.guess + cost.reference
    traces, S = [0.0], np.zeros((4, 4))
    for _ in range(sim.steps):
        S = Phi @ S @ Phi.T + Q
        traces.append(W @ np.diag(S))
    traces = np.array(traces)
    exact_gap = sim.weights @ traces + cost.terminal @ np.diag(S)
    mean = total.cost_sum / paths
    se = np.sqrt((total.cost_sum2 / paths - mean**2) / paths)
    assert abs(mean - exact_gap) <= 4 * se
    # Per grid time: the running-cost mean across paths.
    d_mean = total.sum_d / paths
    d_se = np.sqrt(np.maximum(total.sum_d2 / paths - d_mean**2, 0) / paths)
    assert np.all(np.abs(d_mean - traces)[1:] <= 4.5 * d_se[1:])


# ------------------------------------------------------------- applied-input limits
APPLIED = (np.array([-1.2, -0.8]), np.array([6.2, 0.8]))


def applied_out_of_range(loop, plan, sim, X, lower, upper):
    """Brute force: paths (k,) whose w = law(X_j, u_k, r_k) leaves [lower, upper] at a grid time, for every
    interval k containing t_j (both sides of a switch)."""
    K, N = sim.substeps, plan.u.shape[0]
    bad = np.zeros(X.shape[0], dtype=bool)
    for j in range(sim.t.size):
        for k in {min(j // K, N - 1), max(j // K - 1, 0) if j % K == 0 else min(j // K, N - 1)}:
            w = loop.applied(X[:, j, :].T, plan.u[k][:, None], plan.x_ref[k][:, None])
            bad |= np.any((w < lower[:, None]) | (w > upper[:, None]), axis=0)
    return bad


@pytest.mark.parametrize("sampler", mc.SAMPLERS)
def test_applied_limits_counted_like_brute_force(sampler):
    sim, plan, *_ = tight_problem(sampler, APPLIED)
    assert sim.applied_mode == mc.APPLIED_AFFINE  # u + K (x - r): screened with the gain
    paths = 300
    res = mc.simulate_chunk(sim, paths, np.random.SeedSequence(5), np.arange(paths))
    loop = make_closed_loop(*sim.loop_spec)
    bad = applied_out_of_range(loop, plan, sim, res.sample_paths, *APPLIED)
    assert 0 < bad.sum() < paths  # tight enough to say something
    assert res.applied_violations == bad.sum()
    # Without limits nothing is counted, and the other counts do not change.
    free = mc.simulate_chunk(tight_problem(sampler)[0], paths, np.random.SeedSequence(5))
    assert free.applied_violations == 0 and (free.collisions, free.tube_exits) == (res.collisions, res.tube_exits)


def test_applied_limits_of_a_nonlinear_law_are_evaluated_on_every_path():
    loop = make_closed_loop("unicycle", "unicycle_tracking", ("px", "py", "theta"), ("v", "omega"),
                            0.1 * np.eye(3), {"kx": 0.5, "ky": 0.5, "ktheta": 0.8})
    assert mc.applied_jacobian(loop) is None
    T, N = 2.0, 20
    u = np.column_stack([np.full(N, 1.0), 0.3 * np.sin(np.linspace(0, 3, N))])
    x0 = np.array([0.0, 0.0, 0.3])
    plan0 = make_plan(loop, x0, T, N, u, np.zeros((N, 3)))
    plan = make_plan(loop, x0, T, N, u, plan0.x[:-1])  # the reference follows the plan's own states
    limits = (np.array([0.0, -0.45]), np.array([1.08, 0.45]))
    sim = mc.prepare_simulation(loop, plan, zero_cost(3, 2, T), [], None, np.eye(3),
                                lambda t: np.full(np.shape(t), 1e3), 5, applied_limits=limits)
    assert sim.applied_mode == mc.APPLIED_LAW
    paths = 200
    res = mc.simulate_chunk(sim, paths, np.random.SeedSequence(2), np.arange(paths))
    bad = applied_out_of_range(loop, plan, sim, res.sample_paths, *limits)
    assert 0 < bad.sum() < paths
    assert res.applied_violations == bad.sum()


# ------------------------------------------------------- crossings between grid times
def test_halfspace_crossing_matches_simulated_brownian_bridges():
    a, b, sigma, dt = 0.3, 0.2, 1.0, 0.1
    steps, bridges = 10_000, 4000
    rng = np.random.default_rng(7)
    s = np.linspace(0.0, dt, steps + 1)
    crossed = np.zeros(bridges, dtype=bool)
    for rows in np.array_split(np.arange(bridges), 8):
        W = np.concatenate([np.zeros((rows.size, 1)),
                            np.cumsum(rng.normal(0.0, sigma * np.sqrt(dt / steps), (rows.size, steps)), axis=1)], 1)
        path = a + (b - a) * s / dt + W - np.outer(W[:, -1], s / dt)  # bridge from a to b (distance to the line)
        crossed[rows] = path.min(axis=1) < 0.0
    p = float(bridge.halfspace_crossing(np.array(a), np.array(b), sigma**2, dt))
    assert p == pytest.approx(np.exp(-2 * a * b / (sigma**2 * dt)))
    # Monitoring the simulated bridge at 1e4 points misses about 0.58 sigma sqrt(dt/steps) of barrier, 1.1 % of p.
    assert abs(crossed.mean() - p) <= 4 * np.sqrt(p * (1 - p) / bridges) + 0.02 * p
    assert bridge.halfspace_crossing(np.array(-0.1), np.array(b), 1.0, dt) == 1.0  # an end on the wrong side


def crossing_problem(substeps):
    """A 2-D OU process between a ball, a box and the walls of a workspace, and a tube it often leaves."""
    A, g = np.array([[-1.0, 0.3], [-0.3, -1.0]]), np.diag([0.5, 0.4])
    loop = linear_loop(A, np.zeros((2, 1)), g)
    plan = make_plan(loop, np.zeros(2), 1.0, 10)
    obstacles = [Sphere("s", (0, 1), np.array([1.0, 0.0]), 0.25),
                 Box("b", (0, 1), np.array([-1.2, -0.3]), np.array([-0.8, 0.3]))]
    workspace = Workspace((0, 1), np.array([-2.0, -0.85]), np.array([2.0, 0.85]))
    return mc.prepare_simulation(loop, plan, zero_cost(2, 1, 1.0), obstacles, workspace, np.eye(2),
                                 lambda t: np.full(np.shape(t), 0.75), substeps)


def test_bridge_estimate_recovers_what_a_much_finer_grid_sees():
    paths = 10_000
    coarse = mc.run_chunks(crossing_problem(1), mc.plan_chunks(paths, 31, 2000, 0), workers=1)    # h = 0.1 s
    fine = mc.run_chunks(crossing_problem(100), mc.plan_chunks(paths, 32, 2000, 0), workers=1)    # h = 1e-3 s
    for grid, extra, grid_fine, extra_fine in ((coarse.collisions, coarse.collision_bridge, fine.collisions,
                                               fine.collision_bridge),
                                              (coarse.tube_exits, coarse.tube_exit_bridge, fine.tube_exits,
                                               fine.tube_exit_bridge)):
        continuous = grid_fine + extra_fine  # the fine grid, plus its own (much smaller) estimate
        p = continuous / paths
        se = np.sqrt(2 * paths * p * (1 - p))  # two independent runs
        assert grid_fine - grid > 6 * se  # the coarse grid alone misses many: the test can fail
        assert abs(grid + extra - continuous) <= 4 * se  # the estimate accounts for them
        assert extra_fine < extra / 5  # and shrinks with the step


# ------------------------------------------------------------------ float32 trig
def test_float32_trig_error_is_bounded():
    theta = np.linspace(-50.0, 50.0, 2_000_001)
    for fast, exact in ((mc.SimulationOps.sin, np.sin), (mc.SimulationOps.cos, np.cos)):
        value = fast(theta)
        assert value.dtype == np.float64
        assert np.all(np.abs(value - exact(theta)) <= 2.0**-24 * (np.abs(theta) + 2.0))


def test_float32_trig_paths(monkeypatch):
    loop = make_closed_loop("unicycle", "unicycle_tracking", ("px", "py", "theta"), ("v", "omega"),
                            0.04 * np.eye(3), {"kx": 0.5, "ky": 0.5, "ktheta": 0.8})
    T, N = 3.0, 30
    u = np.column_stack([np.full(N, 1.0), 0.4 * np.sin(np.linspace(0, 3, N))])
    x0 = np.array([0.0, 0.0, 0.78])
    plan = make_plan(loop, x0, T, N, u, make_plan(loop, x0, T, N, u, np.zeros((N, 3))).x[:-1])
    sim = mc.prepare_simulation(loop, plan, zero_cost(3, 2, T), [Sphere("s", (0, 1), plan.x[15, :2] + [0.0, 0.1], 0.08)],
                                None, np.eye(3), lambda t: np.full(np.shape(t), 0.05), 10)
    fast = mc.simulate_chunk(sim, 500, np.random.SeedSequence(4), np.arange(500))
    monkeypatch.setattr(mc.SimulationOps, "sin", staticmethod(np.sin))
    monkeypatch.setattr(mc.SimulationOps, "cos", staticmethod(np.cos))
    exact = mc.simulate_chunk(sim, 500, np.random.SeedSequence(4), np.arange(500))
    assert 0 < exact.collisions < 500 and 0 < exact.tube_exits < 500
    assert 0 < np.abs(fast.sample_paths - exact.sample_paths).max() < 1e-6
    assert abs(fast.collisions - exact.collisions) + abs(fast.tube_exits - exact.tube_exits) <= 1
