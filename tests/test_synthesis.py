"""Gain and metric designed together (docs/theory.md §6), checked by independent computations."""

import numpy as np
import pytest

from erosion_cli.tube.certify import ROUNDING
from erosion_cli.tube.synthesis import (
    SynthesisError,
    SynthesisProblem,
    _Blocks,
    _candidate,
    assess_gain,
    synthesize,
)
from erosion_cli.tube.radius import ErosionObjective, applied_input_scales, selector, tube_radius

from .conftest import SCENARIOS, metric_gains

A_DI = np.kron(np.array([[0.0, 1.0], [0.0, 0.0]]), np.eye(3))  # (px, py, pz, vx, vy, vz)
B_DI = np.vstack([np.zeros((3, 3)), np.eye(3)])
K_PAPER = np.hstack([-10.0 * np.eye(3), -5.0 * np.eye(3)])
OBJECTIVE = ErosionObjective(0.08 * np.eye(6), 6, 5.0, 1e-4, 0.9, 0.01, [selector([0, 1, 2], 6)])


def di_problem(share: float, gain_bound: float | None = None) -> SynthesisProblem:
    """The paper's double integrator with applied inputs within ±10."""
    return SynthesisProblem(A_DI, B_DI, OBJECTIVE, np.full(3, 10.0), share, gain_bound)


def independent_shares(K, P, c):
    """r_P(T) sqrt(k_i P^-1 k_i^T) / h_i from the tube formula and an explicit inverse."""
    g = OBJECTIVE.noise
    sigma = np.sqrt(np.linalg.eigvalsh(g.T @ P @ g).max())
    r_T = tube_radius(5.0, c, sigma, 6, 5.0, 1e-4, 0.9, 0.01)
    return r_T * np.sqrt(np.diag(K @ np.linalg.inv(P) @ K.T)) / 10.0


def test_applied_input_scale_is_the_largest_deviation_on_the_unit_ellipsoid():
    rng = np.random.default_rng(0)
    M = rng.normal(size=(3, 3))
    P = M @ M.T + 0.5 * np.eye(3)
    K = rng.normal(size=(2, 3))
    scales = applied_input_scales(K, P)
    # Points with ||z||_P = 1: z = L^-T w with P = L L^T and ||w|| = 1.
    w = rng.normal(size=(3, 200_000))
    z = np.linalg.solve(np.linalg.cholesky(P).T, w / np.linalg.norm(w, axis=0))
    reached = np.abs(K @ z).max(axis=1)
    assert np.all(reached <= scales * (1 + 1e-12))
    assert np.all(reached >= 0.999 * scales)


def test_the_papers_gain_uses_63_percent_of_the_range():
    # Issue 12: r_P(T) sqrt(k_i P^-1 k_i^T) = 0.3845 x 16.35 = 6.3 of the +-10 range with the stored metric.
    given = assess_gain(di_problem(0.65), K_PAPER)
    assert given.erosion == pytest.approx(0.4647, abs=2e-4)
    assert given.rate == pytest.approx(-1.566, abs=2e-3)
    np.testing.assert_allclose(given.input_shares, 0.6285, atol=1e-3)
    np.testing.assert_allclose(given.input_shares, independent_shares(K_PAPER, given.P, given.rate), rtol=1e-9)


def test_synthesis_at_65_percent_beats_the_papers_gain_and_rechecks():
    result = synthesize(di_problem(0.65))
    d = result.design
    # The paper's K (63 %) is feasible at this share, so the optimum is no worse than its 0.4647.
    assert d.erosion < 0.4647
    assert d.erosion == pytest.approx(0.4023, abs=1e-3)  # reference value of this implementation's search
    # Independent LMI re-check at the rate searched: P A_cl + A_cl^T P - 2 c P <= 0.
    A_cl = A_DI + B_DI @ d.K
    worst = np.linalg.eigvalsh(d.P @ A_cl + A_cl.T @ d.P - 2 * result.rate_searched * d.P).max()
    assert worst <= 1e-9 * np.linalg.norm(d.P, 2)
    assert np.linalg.eigvalsh(d.P).min() > 0
    # The stored rate is the least one for this P raised by its rounding allowance (at least ROUNDING, for a
    # metric this well conditioned not more), and not above the rate searched.
    L = np.linalg.cholesky(d.P)
    S = L.T @ A_cl @ np.linalg.inv(L.T)
    assert d.rate - np.linalg.eigvalsh(S + S.T).max() / 2 == pytest.approx(ROUNDING, rel=1e-3)
    assert d.rate <= result.rate_searched
    # Input shares recomputed independently, within the bound, and the bound is active.
    shares = independent_shares(d.K, d.P, d.rate)
    np.testing.assert_allclose(d.input_shares, shares, rtol=1e-9)
    assert np.all(shares <= 0.65) and shares.max() > 0.649
    # The three axes are identical blocks: the gain is [kp I, kd I].
    np.testing.assert_allclose(d.K[:, :3], d.K[0, 0] * np.eye(3), atol=1e-12)
    np.testing.assert_allclose(d.K[:, 3:], d.K[0, 3] * np.eye(3), atol=1e-12)
    assert "3 decoupled blocks of size 2, 1 distinct" in result.blocks


def test_the_trade_off_is_monotone_in_the_share():
    erosions = [synthesize(di_problem(s)).design.erosion for s in (0.2, 0.4, 0.8)]
    assert erosions[0] > erosions[1] > erosions[2]


def test_block_sdp_matches_the_coupled_sdp_in_cvxpy():
    # At one rate the decoupled 2-state SDP must reach the optimum of the full 6-state SDP stated independently.
    cp = pytest.importorskip("cvxpy")
    problem = di_problem(0.65)
    c = -2.0
    ours = _candidate(problem, _Blocks.of(problem), c)
    f = OBJECTIVE.radius_per_sigma(c)
    Q, Y, t = cp.Variable((6, 6), symmetric=True), cp.Variable((3, 6)), cp.Variable()
    g, C = OBJECTIVE.noise, selector([0, 1, 2], 6)
    M = A_DI @ Q + B_DI @ Y
    bound = 0.65 * 10.0 / f
    cons = [M + M.T << 2 * c * Q, cp.bmat([[np.eye(6), g.T], [g, Q]]) >> 0, C @ Q @ C.T << t * np.eye(3)]
    cons += [cp.bmat([[np.array([[bound ** 2]]), Y[i:i + 1, :]], [Y[i:i + 1, :].T, Q]]) >> 0 for i in range(3)]
    full = cp.Problem(cp.Minimize(t), cons)
    full.solve(solver=cp.CLARABEL)
    assert ours.erosion == pytest.approx(f * np.sqrt(full.value), rel=1e-4)


def test_gain_bound_is_respected():
    free = synthesize(di_problem(0.65)).design
    bounded = synthesize(di_problem(0.65, gain_bound=12.0)).design
    assert np.linalg.norm(bounded.K, 2) <= 12.0
    assert np.linalg.norm(free.K, 2) > 12.0
    assert bounded.erosion > free.erosion


def test_unreachable_unstable_mode_has_no_design():
    A = np.array([[0.0, 1.0], [0.0, 0.5]])
    objective = ErosionObjective(0.1 * np.eye(2), 2, 5.0, 1e-3, 0.9, 0.01, [selector([0], 2)])
    problem = SynthesisProblem(A, np.zeros((2, 1)), objective, np.array([1.0]), 0.5)
    with pytest.raises(SynthesisError, match="no gain meets the input share") as info:
        synthesize(problem)
    assert info.value.field == ("feedback", "input_share")


def test_expression_model_is_synthesized_like_the_built_in_one():
    # The double integrator written as expressions: the same open loop, so the same gain and erosion.
    import yaml

    from erosion_cli.scenario.schema import parse_scenario
    from erosion_cli.pipeline.solving import set_up

    data = yaml.safe_load((SCENARIOS / "double_integrator_3d_synth.yaml").read_text())
    data["horizon"]["intervals"] = 50
    built_in = set_up(parse_scenario(yaml.safe_dump(data)))
    data["model"] = {"type": "expression", "states": ["px", "py", "pz", "vx", "vy", "vz"],
                     "inputs": ["ux", "uy", "uz"],
                     "dynamics": {"px": "vx", "py": "vy", "pz": "vz", "vx": "ux", "vy": "uy", "vz": "uz"}}
    expression = set_up(parse_scenario(yaml.safe_dump(data)))
    assert expression.loop.feedback == built_in.loop.feedback == "synthesized"
    np.testing.assert_allclose(expression.loop.parameters["K"], built_in.loop.parameters["K"], rtol=1e-9)
    assert expression.tube.contraction.details["max_erosion"] == pytest.approx(
        built_in.tube.contraction.details["max_erosion"], rel=1e-12)
    details = built_in.tube.contraction.details
    assert details["synthesized"] and details["compare_with_erosion"] == pytest.approx(0.4647, abs=2e-4)


def test_result_file_keeps_the_synthesized_law_and_its_certificate(tmp_path):
    import yaml

    from erosion_cli.tube.contraction import metric_measure
    from erosion_cli.io.results import load_result
    from erosion_cli.scenario.schema import parse_scenario
    from erosion_cli.pipeline.solving import run_solve

    data = yaml.safe_load((SCENARIOS / "double_integrator_3d_synth.yaml").read_text())
    data["horizon"]["intervals"] = 100
    text = yaml.safe_dump(data)
    result = run_solve(parse_scenario(text))
    path = tmp_path / "synth.h5"
    result.save(path, overwrite=False)
    stored = load_result(path)
    assert stored.loop.feedback == "synthesized" and stored.loop.is_linear
    K = stored.loop.parameters["K"]
    np.testing.assert_allclose(K, result.loop.parameters["K"])
    np.testing.assert_allclose(stored.loop.A_cl, A_DI + B_DI @ K)
    # The tube uses the synthesized (c, P) itself, re-checkable from the file alone.
    c, P = stored.contraction, stored.contraction.metric
    assert c.certified and c.details["synthesized"]
    assert stored.tube.c == c.rate == c.details["measure_raw"] + c.details["rounding_allowance"]
    assert c.details["measure_raw"] == pytest.approx(metric_measure(stored.loop.A_cl, P), abs=1e-12)
    assert c.details["rounding_allowance"] >= ROUNDING
    assert c.rate <= c.details["synthesis_rate_searched"]
    shares = independent_shares(K, P, c.rate)
    np.testing.assert_allclose(c.details["synthesis_input_share_achieved"], shares, rtol=1e-9)
    # The synthesis scores gains by Theorem 1's erosion in their metric (docs/theory.md §6); the tube in use
    # is the exact Gaussian one, smaller at T under tube.bound: auto (§13.2).
    extent = metric_gains(P, stored.loop.noise, np.hstack([np.eye(3), np.zeros((3, 3))]))[1]
    assert c.details["max_erosion"] == pytest.approx(float(stored.tube.theorem1(stored.tube.T)) * extent, rel=1e-9)
    assert stored.tube.bound == "gaussian" and stored.erosion.max() < c.details["max_erosion"]


def test_tradeoff_figure_draws_the_synthesized_curve_and_the_given_gain(tmp_path):
    from erosion_cli.report.command_figures import tradeoff_figure
    from erosion_cli.report.figures import save_figure
    from erosion_cli.tube.synthesis import tradeoff

    given = assess_gain(di_problem(0.65), K_PAPER)
    shares = np.array([0.3, float(given.input_shares.max()), 0.8])
    designs = tradeoff(di_problem(0.65), shares)
    fig = tradeoff_figure(shares, designs, given, "di", "paper's K")
    curve, marker = fig.axes[0].lines[:2]
    np.testing.assert_allclose(curve.get_ydata(), [d.design.erosion for d in designs])
    assert marker.get_ydata()[0] == pytest.approx(given.erosion)
    # At the paper's own share the synthesized gain erodes less, and the figure says by how much.
    assert designs[1].design.erosion < given.erosion
    assert any("smaller" in t.get_text() for t in fig.axes[0].texts)
    path = save_figure(fig, tmp_path / "tradeoff.png", overwrite=False)
    assert path.stat().st_size > 10_000
