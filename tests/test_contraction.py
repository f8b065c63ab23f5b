"""Contraction rates against analytic truths (docs/theory.md §3–4)."""

import numpy as np
import pytest

from erosion_cli.tube.contraction import (
    ErosionObjective,
    euclidean_measure,
    fastest_rate,
    lmi_contraction,
    metric_measure,
    sampled_contraction,
    spectral_abscissa,
)
from erosion_cli.model.models import make_closed_loop
from erosion_cli.tube.region import Region
from erosion_cli.tube.radius import selector

DI_AXIS = np.array([[0.0, 1.0], [-10.0, -5.0]])
DI_3D = np.kron(DI_AXIS, np.eye(3))  # states ordered (px, py, pz, vx, vy, vz)


def lmi_residual(A, P, c):
    """Largest eigenvalue of A^T P + P A - 2 c P, relative to ||P||."""
    return np.linalg.eigvalsh(A.T @ P + P @ A - 2 * c * P).max() / np.linalg.norm(P, 2)


@pytest.mark.parametrize("seed", range(4))
def test_fastest_rate_approaches_spectral_abscissa(seed):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(4, 4)) - 2.5 * np.eye(4)
    c, P = fastest_rate(A)
    alpha = spectral_abscissa(A)
    assert c >= alpha - 1e-9  # no metric beats the spectral abscissa
    assert c - alpha < 5e-3 * max(1.0, abs(alpha))
    assert lmi_residual(A, P, c) <= 1e-9


def test_double_integrator_fastest_rate_and_its_erosion():
    problem = ErosionObjective(0.08 * np.eye(6), 6, 5.0, 1e-4, 0.9, 0.01, [selector([0, 1, 2], 6)])
    c, P = fastest_rate(DI_3D)
    assert c == pytest.approx(-2.5, abs=1e-4)
    assert euclidean_measure(DI_3D) == pytest.approx(2.6478, abs=1e-4)
    assert problem.max_erosion(c, P) == pytest.approx(0.534, abs=2e-3)


def test_double_integrator_erosion_optimal_metric():
    problem = ErosionObjective(0.08 * np.eye(6), 6, 5.0, 1e-4, 0.9, 0.01, [selector([0, 1, 2], 6)])
    result = lmi_contraction(DI_3D, "erosion", problem)
    # docs/theory.md §3.6: the best trade-off is about 0.465, found near c = -1.5, better than the
    # fastest rate's 0.534.
    assert result.details["max_erosion"] == pytest.approx(0.465, abs=3e-3)
    assert -1.8 < result.rate < -1.3
    assert result.certified and result.method == "lmi"
    assert lmi_residual(DI_3D, result.metric, result.rate) <= 1e-9
    # It must stay above the empirical 0.9999-quantile of the sup of the position deviation (about 0.27).
    assert result.details["max_erosion"] > 0.27


def test_metric_measure_is_the_least_rate_for_a_metric():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(3, 3))
    assert metric_measure(A, np.eye(3)) == pytest.approx(float(euclidean_measure(A)))
    M = rng.normal(size=(3, 3))
    P = M @ M.T + np.eye(3)
    c = metric_measure(A, P)
    assert lmi_residual(A, P, c) <= 1e-10
    assert lmi_residual(A, P, c - 1e-6) > 0


def unicycle():
    return make_closed_loop("unicycle", "unicycle_tracking", ("px", "py", "theta"), ("v", "omega"),
                            0.04 * np.eye(3), dict(kx=0.5, ky=0.5, ktheta=0.8))


def test_unicycle_sampled_rate_matches_theory():
    # docs/theory.md §4.2: over tracking errors within ±0.4 and speeds in [0, 1.5], about 0.29.
    region = Region.of_boxes((np.array([-1.0, -1.0, -np.pi]), np.array([3.0, 3.0, np.pi])),
                             (np.array([0.0, -2.0]), np.array([1.5, 2.0])), (np.full(3, -0.4), np.full(3, 0.4)))
    result = sampled_contraction(unicycle(), region, samples=100_000, seed=1)
    assert result.rate == pytest.approx(0.29, abs=0.015)
    assert not result.certified and result.method == "sampled"


def test_unicycle_measure_at_zero_error_is_nonnegative_and_zero_at_v_equal_ky():
    loop = unicycle()
    J = loop.jacobian_function()
    speeds = np.linspace(0.0, 1.5, 31)
    thetas = np.linspace(-np.pi, np.pi, 13)
    mu = np.array([[euclidean_measure(np.asarray(J([0.3, 0.2, th], [v, 0.1], [0.3, 0.2, th])))
                    for th in thetas] for v in speeds])
    assert mu.min() >= -1e-12
    at_ky = mu[np.argmin(np.abs(speeds - 0.5))]
    np.testing.assert_allclose(at_ky, 0.0, atol=1e-12)
    # docs/theory.md §4.2: about 0.06 at v = 0.94 with zero error.
    assert mu[np.argmin(np.abs(speeds - 0.94))].max() == pytest.approx(0.06, abs=0.01)


def test_block_structure_of_the_double_integrator():
    from erosion_cli.tube.contraction import BlockStructure, decoupled_blocks

    g = 0.08 * np.eye(6)
    assert decoupled_blocks(DI_3D, g) == [(0, 3), (1, 4), (2, 5)]
    structure = BlockStructure.of(DI_3D, g, [selector([0, 1, 2], 6)])
    assert structure.distinct == [0] and structure.selected == [(0,), (0,), (0,)]
    # A coupling noise term merges blocks.
    g2 = g.copy()
    g2[0, 1] = 0.01
    assert decoupled_blocks(DI_3D, g2) == [(0, 1, 3, 4), (2, 5)]


def test_block_diagonal_metric_loses_nothing_against_the_full_sdp():
    from erosion_cli.tube.contraction import _erosion_metric

    C = selector([0, 1, 2], 6)
    problem = ErosionObjective(0.08 * np.eye(6), 6, 5.0, 1e-4, 0.9, 0.01, [C])
    result = lmi_contraction(DI_3D, "erosion", problem)
    assert "3 decoupled blocks" in result.details["structure"]
    full = _erosion_metric(DI_3D, result.rate, [C])
    full_erosion = problem.max_erosion(metric_measure(DI_3D, full), full)
    assert result.details["max_erosion"] <= full_erosion + 1e-4


def test_many_identical_agents_solve_one_small_lmi():
    k = 20
    A = np.kron(np.eye(k), DI_3D)
    n = 6 * k
    selectors = [selector([6 * i, 6 * i + 1, 6 * i + 2], n) for i in range(k)]
    problem = ErosionObjective(0.08 * np.eye(n), n, 5.0, 1e-4, 0.9, 0.01, selectors)
    result = lmi_contraction(A, "erosion", problem)
    assert "60 decoupled blocks of size 2, 1 distinct" in result.details["structure"]
    assert lmi_residual(A, result.metric, result.rate) <= 1e-9
    # Same rate as one agent; the radius grows with n only through the theorem's eps1*n term.
    assert result.rate == pytest.approx(-1.566, abs=2e-3)


def lmi_holds_exactly(A: np.ndarray, P: np.ndarray, c: float) -> bool:
    """``2cP − AᵀP − PA ≻ 0`` in exact rational arithmetic of the given floats (all pivots of its elimination > 0)."""
    from fractions import Fraction

    n = A.shape[0]
    a = [[Fraction(float(v)) for v in row] for row in A]
    p = [[Fraction(float(v)) for v in row] for row in P]
    rate = Fraction(float(c))
    M = [[2 * rate * p[i][j] - sum(a[k][i] * p[k][j] + p[i][k] * a[k][j] for k in range(n)) for j in range(n)]
         for i in range(n)]
    for k in range(n):
        if M[k][k] <= 0:
            return False
        for i in range(k + 1, n):
            factor = M[i][k] / M[k][k]
            M[i] = [M[i][j] - factor * M[k][j] for j in range(n)]
    return True


def test_the_lmi_rate_is_a_bound_in_exact_arithmetic_and_the_raw_measure_is_not():
    """lmi_bound's rate satisfies the LMI exactly for the stored P; plain floating-point μ_P(A) sometimes does not."""
    from erosion_cli.tube.certify import ROUNDING
    from erosion_cli.tube.contraction import lmi_bound

    rng = np.random.default_rng(11)
    raw_fails = 0
    for _ in range(30):
        A = rng.normal(size=(4, 4))
        M = rng.normal(size=(4, 4))
        P = M @ M.T + 0.1 * np.eye(4)
        b = lmi_bound(A, P)
        assert abs(b.raw - metric_measure(A, P)) < 1e-13 * max(1, abs(b.raw))
        assert b.allowance >= ROUNDING and b.rate == b.raw + b.allowance
        assert lmi_holds_exactly(A, P, b.rate)
        # Shave the allowance off: at the raw value the exact LMI fails about half the time (rounding either way).
        raw_fails += not lmi_holds_exactly(A, P, b.raw)
    assert raw_fails > 0


def test_the_allowance_grows_with_the_metrics_condition():
    from erosion_cli.tube.certify import ROUNDING
    from erosion_cli.tube.contraction import lmi_bound

    A = np.array([[0.0, 1.0], [-10.0, -5.0]])
    well = lmi_bound(A, np.eye(2))
    assert well.allowance == ROUNDING
    P = np.diag([1.0, 1e7])
    skewed = lmi_bound(A, P)
    assert skewed.allowance > 10 * ROUNDING  # 10 × (n ε cond(P) ‖A‖_F + ...) > 1e-8
    assert lmi_holds_exactly(A, P, skewed.rate)
    # μ_P(A) for P = diag(1, q) by hand: Θ = diag(1, √q), sym(Θ A Θ⁻¹) = [[0, b], [b, −5]], b = (1/√q − 10√q)/2.
    b = 0.5 * (1 / np.sqrt(1e7) - 10 * np.sqrt(1e7))
    assert skewed.raw == pytest.approx((-5 + np.sqrt(25 + 4 * b * b)) / 2, rel=1e-9)


def test_lmi_contraction_stores_the_raw_measure_and_its_allowance():
    problem = ErosionObjective(0.08 * np.eye(6), 6, 5.0, 1e-4, 0.9, 0.01, [selector([0, 1, 2], 6)])
    for objective in ("rate", "erosion"):
        c = lmi_contraction(DI_3D, objective, problem)
        d = c.details
        assert c.rate == d["measure_raw"] + d["rounding_allowance"]
        assert d["measure_raw"] == pytest.approx(metric_measure(DI_3D, c.metric), abs=1e-13)
        assert d["max_erosion"] == pytest.approx(problem.max_erosion(c.rate, c.metric), rel=1e-12)
