"""The tube radius against docs/theory.md §2's reference numbers and its limits."""

import numpy as np
import pytest

from erosion_cli.tube.radius import epsilon_constants, erosion_scale, selector, sigma_in_metric, tube_radius


def test_contractive_branch_reference_numbers():
    r = tube_radius([0.0, 1.0, 5.0], c=-2.5, sigma=0.08, n=6, T=5.0, delta=1e-4, epsilon=0.9, window=0.01)
    np.testing.assert_allclose(r, [0.058473, 0.315841, 0.316712], atol=5e-7)


def test_zero_rate_reference_number():
    r = tube_radius(np.linspace(0, 3, 7), c=0.0, sigma=0.04, n=3, T=3.0, delta=1e-3, epsilon=0.9, window=0.01)
    np.testing.assert_allclose(r, 0.333757, atol=5e-7)


def test_nonnegative_branch_is_continuous_at_zero():
    args = dict(sigma=0.04, n=3, T=3.0, delta=1e-3, epsilon=0.9, window=0.01)
    r0 = tube_radius([0.0, 3.0], c=0.0, **args)
    r_small = tube_radius([0.0, 3.0], c=1e-9, **args)
    np.testing.assert_allclose(r_small, r0, rtol=1e-8)


def test_nonnegative_branch_closed_form():
    # e^{ct} sigma sqrt((1 - e^{-2cT})/(2c) (eps1 n + eps2 log(1/delta))) written out independently.
    c, sigma, n, T, delta, eps = 0.3, 0.05, 4, 2.0, 1e-5, 0.7
    e1 = np.log(1 / (1 - eps**2)) / eps**2
    e2 = 2 / eps**2
    t = np.array([0.0, 0.5, 2.0])
    expected = np.exp(c * t) * sigma * np.sqrt((1 - np.exp(-2 * c * T)) / (2 * c) * (e1 * n + e2 * np.log(1 / delta)))
    np.testing.assert_allclose(tube_radius(t, c, sigma, n, T, delta, eps, 0.01), expected, rtol=1e-12)


def test_contractive_radius_grows_with_time_and_shrinks_with_delta():
    t = np.linspace(0, 5, 101)
    r = tube_radius(t, -1.0, 0.1, 2, 5.0, 1e-4, 0.9, 0.01)
    assert np.all(np.diff(r) > 0)
    assert np.all(tube_radius(t, -1.0, 0.1, 2, 5.0, 1e-6, 0.9, 0.01) > r)


@pytest.mark.parametrize("bad", [dict(delta=0.0), dict(delta=1.0), dict(epsilon=1.0), dict(window=5.0)])
def test_invalid_parameters_are_refused(bad):
    args = dict(t=1.0, c=-1.0, sigma=0.1, n=2, T=5.0, delta=1e-3, epsilon=0.9, window=0.01) | bad
    with pytest.raises(ValueError):
        tube_radius(**args)


def test_epsilon_constants():
    e1, e2 = epsilon_constants(0.9)
    assert e1 == pytest.approx(np.log(1 / 0.19) / 0.81)
    assert e2 == pytest.approx(2 / 0.81)


def test_sigma_in_metric_and_erosion_scale_invariants():
    rng = np.random.default_rng(1)
    M = rng.normal(size=(4, 4))
    P = M @ M.T + 0.5 * np.eye(4)
    g = rng.normal(size=(4, 3))
    # sigma_P^2 = lambda_max(Theta g g^T Theta^T) with P = Theta^T Theta, Theta = chol(P)^T.
    theta = np.linalg.cholesky(P).T
    expected = np.sqrt(np.linalg.eigvalsh(theta @ g @ g.T @ theta.T).max())
    assert sigma_in_metric(g, P) == pytest.approx(expected, rel=1e-12)
    assert sigma_in_metric(g, P) <= np.sqrt(np.linalg.eigvalsh(g @ g.T).max() * np.linalg.eigvalsh(P).max()) + 1e-12
    C = selector([0, 2], 4)
    # Scaling P scales sigma_P by sqrt(alpha) and the erosion scale by 1/sqrt(alpha): erosion is invariant.
    for alpha in (0.01, 7.0):
        assert sigma_in_metric(g, alpha * P) * erosion_scale(alpha * P, C) == pytest.approx(
            sigma_in_metric(g, P) * erosion_scale(P, C), rel=1e-10)
    # The extent of {z: z^T P z <= 1} along C: max over the ellipsoid of ||C z||, by sampling its boundary.
    z = rng.normal(size=(4, 200000))
    z /= np.sqrt(np.einsum("ik,ij,jk->k", z, P, z))
    assert np.linalg.norm(C @ z, axis=0).max() <= erosion_scale(P, C) + 1e-12
    assert np.linalg.norm(C @ z, axis=0).max() > 0.98 * erosion_scale(P, C)


def test_auto_bound_parameters_beat_every_grid_point():
    from erosion_cli.tube.radius import resolve_bound

    for c, n, T, delta in ((-2.5, 6, 5.0, 1e-4), (-0.5, 1, 5.0, 1e-3), (0.3, 3, 3.0, 1e-3)):
        eps, window = resolve_bound("auto", "auto", c, n, T, delta)
        best = float(tube_radius(T, c, 1.0, n, T, delta, eps, window))
        for e in np.linspace(0.3, 0.99, 15):
            for w in np.geomspace(T * 1e-6, T / 3, 15):
                assert best <= float(tube_radius(T, c, 1.0, n, T, delta, e, w)) * (1 + 1e-6)
        # A fixed value is kept as it is.
        assert resolve_bound(0.9, 0.01, c, n, T, delta) == (0.9, 0.01)
        # Only epsilon automatic: the window stays.
        assert resolve_bound("auto", 0.02, c, n, T, delta)[1] == 0.02


def test_auto_tube_is_stored_with_the_values_it_used():
    import yaml

    from erosion_cli.pipeline.tube_report import explore
    from erosion_cli.scenario.schema import parse_scenario

    from .conftest import radius_by_hand, scenario_dict

    data = scenario_dict("double_integrator_3d.yaml")
    data["tube"]["epsilon"] = "auto"
    data["tube"]["window"] = "auto"
    data["tube"]["bound"] = "theorem1"
    e = explore(parse_scenario(yaml.safe_dump(data)))
    settings = e.design.radius
    eps, window = settings.epsilon, settings.window
    assert 0 < eps < 1 and 0 < window < 5.0

    def radius_T(epsilon, w):
        return float(radius_by_hand(5.0, settings.c, settings.sigma, 6, 5.0, 1e-4, epsilon, w))

    # The radius is docs/theory.md §2's with the stored (ε, Δt) ...
    np.testing.assert_allclose(e.radius, radius_by_hand(e.t, settings.c, settings.sigma, 6, 5.0, 1e-4, eps, window),
                               rtol=1e-10)
    # ... and they minimise r(T): no nearby pair and not the paper's (0.9, 0.01) does better.
    for other in ((eps * 0.99, window), (eps * 1.01, window), (eps, window * 0.95), (eps, window * 1.05), (0.9, 0.01)):
        assert radius_T(eps, window) <= radius_T(*other) * (1 + 1e-9), other
    assert e.erosion.max() < 0.4647  # better than the paper's epsilon = 0.9, window = 0.01
