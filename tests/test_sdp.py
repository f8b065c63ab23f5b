"""The conic-form SDP layer against analytic answers and an independent modelling layer."""

import numpy as np
import pytest

from erosion_cli.tube.sdp import Affine, ConicProgram, bmat, svec, svec_indices, trace


def test_svec_order_and_scaling_is_clarabels_triangle():
    # Clarabel's PSDTriangleConeT: upper triangle stacked by columns, off-diagonal entries times sqrt(2).
    rows, cols, w = svec_indices(3)
    assert list(zip(rows.tolist(), cols.tolist())) == [(0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2)]
    X = np.array([[1.0, 2.0, 4.0], [2.0, 3.0, 5.0], [4.0, 5.0, 6.0]])
    r2 = np.sqrt(2.0)
    np.testing.assert_allclose(svec(X), [1.0, 2 * r2, 3.0, 4 * r2, 5 * r2, 6.0])
    # The scaling makes the inner product the trace inner product.
    Y = np.arange(9.0).reshape(3, 3)
    Y = Y + Y.T
    assert svec(X) @ svec(Y) == pytest.approx(np.trace(X @ Y))


def test_schur_complement_gives_the_square():
    # [[t, a], [a, 1]] >= 0 exactly when t >= a^2: only the off-diagonal entry (the sqrt(2) slot) binds.
    for a in (-1.7, 0.3, 2.5):
        prog = ConicProgram()
        t = prog.variable()
        prog.psd(bmat([[t, np.array([[a]])], [np.array([[a]]), np.eye(1)]]))
        sol = prog.minimize(t)
        assert sol.ok
        assert sol.value(t)[0, 0] == pytest.approx(a * a, rel=1e-7, abs=1e-8)


@pytest.mark.parametrize("seed", range(3))
def test_largest_eigenvalue_of_a_dense_matrix(seed):
    # min t s.t. t I - M >= 0 is lambda_max(M): every entry's position in the triangle matters for n = 4.
    rng = np.random.default_rng(seed)
    M = rng.normal(size=(4, 4))
    M = M + M.T
    prog = ConicProgram()
    t = prog.variable()
    prog.psd(t * np.eye(4) - M)
    sol = prog.minimize(t)
    assert sol.ok
    assert sol.objective == pytest.approx(np.linalg.eigvalsh(M).max(), abs=1e-7)


@pytest.mark.parametrize("seed", range(3))
def test_matrix_variable_minimising_a_trace_inner_product(seed):
    # min tr(C X) s.t. X >= 0, tr X = 1 is lambda_min(C), attained at X = v v^T (off-diagonal entries non-zero).
    rng = np.random.default_rng(10 + seed)
    C = rng.normal(size=(3, 3))
    C = C + C.T
    prog = ConicProgram()
    X = prog.symmetric(3)
    prog.psd(X)
    prog.equal(trace(X), 1.0)
    sol = prog.minimize(trace(Affine.constant(C) @ X))
    w, V = np.linalg.eigh(C)
    assert sol.objective == pytest.approx(w[0], abs=1e-7)
    np.testing.assert_allclose(sol.value(X), np.outer(V[:, 0], V[:, 0]), atol=1e-4)


def test_inequalities_equalities_and_rectangular_expressions():
    # min x1 + 2 x2 s.t. x1 + x2 = 1, x >= 0.2: the answer is x = (0.8, 0.2).
    prog = ConicProgram()
    x = prog.variable(2, 1)
    prog.equal(np.ones((1, 2)) @ x, 1.0)
    prog.at_least(x, 0.2)
    sol = prog.minimize(np.array([[1.0, 2.0]]) @ x)
    np.testing.assert_allclose(sol.value(x).ravel(), [0.8, 0.2], atol=1e-7)
    assert sol.value(x[1:2, :])[0, 0] == pytest.approx(0.2, abs=1e-7)


def test_infeasible_lmi_is_reported():
    # A^T P + P A <= 2 c P with c below the spectral abscissa (-2.5) has no P >= I.
    A = np.array([[0.0, 1.0], [-10.0, -5.0]])
    prog = ConicProgram()
    P = prog.symmetric(2)
    prog.psd(P - np.eye(2))
    prog.psd(2 * -2.6 * P - A.T @ P - P @ A)
    assert not prog.minimize(trace(P)).ok


def test_asymmetric_lmi_is_refused():
    prog = ConicProgram()
    P = prog.symmetric(2)
    with pytest.raises(ValueError, match="symmetric"):
        prog.psd(np.array([[0.0, 1.0], [0.0, 0.0]]) @ P)


def test_agrees_with_cvxpy_on_the_erosion_metric_sdp():
    # The erosion-optimal metric SDP of docs/theory.md §3.6 at one rate, stated in both layers.
    cp = pytest.importorskip("cvxpy")
    A = np.array([[0.0, 1.0], [-10.0, -5.0]])
    C = np.array([[1.0, 0.0]])
    c = -1.5
    prog = ConicProgram()
    P = prog.symmetric(2)
    t = prog.variable()
    prog.psd(np.eye(2) - P)
    prog.psd(2 * c * P - A.T @ P - P @ A)
    prog.psd(bmat([[P, C.T], [C, t * np.eye(1)]]))
    ours = prog.minimize(t)
    Pv, tv = cp.Variable((2, 2), symmetric=True), cp.Variable()
    problem = cp.Problem(cp.Minimize(tv), [Pv << np.eye(2), A.T @ Pv + Pv @ A - 2 * c * Pv << 0,
                                           cp.bmat([[Pv, C.T], [C, cp.reshape(tv, (1, 1), order="C")]]) >> 0])
    problem.solve(solver=cp.CLARABEL)
    assert ours.objective == pytest.approx(problem.value, rel=1e-6)


def test_product_of_two_variable_expressions_is_refused():
    prog = ConicProgram()
    P, Q = prog.symmetric(2), prog.symmetric(2)
    with pytest.raises(TypeError, match="not affine"):
        P @ Q


def test_the_command_line_does_not_import_cvxpy():
    # cvxpy is a test-only dependency now: the package must run without it.
    import subprocess
    import sys

    code = "import sys, erosion_cli.cli.app, erosion_cli.pipeline.solving; sys.exit('cvxpy' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0
