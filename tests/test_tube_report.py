"""The tube tube_report: tightness against the simulated deviation, the ε sweep, Fig. 1 cases."""

import numpy as np
import pytest

from erosion_cli.pipeline.tube_report import best_epsilon, explore
from erosion_cli.scenario.schema import load_scenario
from erosion_cli.tube.radius import epsilon_constants

from .conftest import SCENARIOS, radius_by_hand


@pytest.mark.parametrize("name", ["paper_fig1_unstable", "paper_fig1_stable"])
def test_fig1_paths_stay_under_the_radius(name):
    s = load_scenario(SCENARIOS / f"{name}.yaml")
    e = explore(s, paths=5000, seed=3)
    k = e.tightness
    # The LMI rate of a scalar loop is its pole, raised by at most the rounding allowance (1e-9) that makes it a
    # bound: never below the pole.
    a = s.model.A[0][0]
    assert a <= e.design.contraction.rate <= a + 2e-9
    assert k.statistic_kind == "maximum"  # 5000 < 10/δ paths
    # The tube fails with probability at most δ = 1e-3: in 5000 paths, 15 or more exits has
    # probability below 1e-4 (binomial tail), so more would contradict the theorem.
    assert k.exits < 15
    assert k.norms_P.shape == (5000, s.horizon.intervals * 2 + 1)  # all paths are kept for the figure
    # For a scalar system with P = 1, ‖e‖_P = |e|: the two recorded norms coincide.
    np.testing.assert_allclose(k.norms_P, k.norms_C, rtol=1e-12)


def test_double_integrator_tightness_matches_theory():
    s = load_scenario(SCENARIOS / "double_integrator_3d.yaml")
    e = explore(s, paths=100_000, substeps=1, seed=0)
    k = e.tightness
    # docs/theory.md §3.6: the empirical 0.9999-quantile of sup_t ‖position deviation‖ is about 0.27,
    # and Theorem 1's tubes give 0.465 or more; the exact Gaussian tube in its metric (§13.4), which auto
    # takes, 0.3489.
    assert k.statistic_kind == "quantile"
    assert 0.24 < k.statistic < 0.30
    assert e.bound == "gaussian"
    assert e.erosion.max() == pytest.approx(0.3489, abs=1e-3)
    assert e.bound_erosions["theorem1"] == pytest.approx(0.4789, abs=1e-3)
    assert 1.5 < e.bound_erosions["theorem1"] / k.statistic < 2.0
    assert 1.1 < k.ratio < 1.5
    assert k.exits <= 10  # the tube event fails with probability at most δ = 1e-4 (CP: 10 of 1e5 is 3.4 σ above)


def test_best_epsilon_minimises_the_radius():
    for n, L in ((6, np.log(2 * 5 / (1e-4 * 0.01))), (3, np.log(1e3)), (120, np.log(1e6))):
        eps = best_epsilon(n, L)
        grid = np.linspace(0.01, 0.999, 5000)
        values = [epsilon_constants(x)[0] * n + epsilon_constants(x)[1] * L for x in grid]
        f = epsilon_constants(eps)[0] * n + epsilon_constants(eps)[1] * L
        assert f <= min(values) + 1e-9


def test_sweep_contains_the_scenario_radius():
    s = load_scenario(SCENARIOS / "double_integrator_3d.yaml")
    e = explore(s)
    d = e.design.radius
    radius_T = {(eps, w): r for eps, w, r in e.sweep}
    # The sweep is Theorem 1's (auto uses the Gaussian tube here, whose radius is smaller)
    assert radius_T[(0.9, 0.01)] == pytest.approx(float(d.theorem1(5.0)), rel=1e-12)
    assert e.radius[-1] < radius_T[(0.9, 0.01)]
    assert len({w for _, w, _ in e.sweep}) > 1  # c < 0: the window is swept too
    # Every entry is docs/theory.md §2's r(T) for its (ε, Δt) and the scenario's rate and σ_P.
    for (eps, w), r in radius_T.items():
        assert r == pytest.approx(float(radius_by_hand(5.0, d.c, d.sigma, 6, 5.0, 1e-4, eps, w)), rel=1e-10)
