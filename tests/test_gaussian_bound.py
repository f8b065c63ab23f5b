"""tube.bound through the tool: which bound is used, the metric it is scored by, the file, Monte Carlo (§13)."""

from __future__ import annotations

import dataclasses

import h5py
import numpy as np
import pytest
import yaml
from scipy.linalg import cholesky, expm

from erosion_cli.tube.gaussian import covariance, gaussian_radius
from erosion_cli.report.wording import solve_summary, validation_lines
from erosion_cli.scenario.schema import parse_scenario
from erosion_cli.pipeline.solving import set_up
from erosion_cli.tube.radius import TubeRadius, with_bound
from erosion_cli.io.results import load_result
from erosion_cli.pipeline.validation import ValidationOptions, run_validation, write_validation

from .conftest import scenario_dict


def _setup(name: str, **tube):
    data = scenario_dict(name)
    data["tube"].update(tube)
    return set_up(parse_scenario(yaml.safe_dump(data)))


def test_a_reader_rederives_the_stored_radius_from_the_file(solved_paper, tmp_path):
    result, path = solved_paper["double_integrator_3d"]
    with h5py.File(path, "r") as f:
        tb, g = f["tube"], f["tube/gaussian"]
        assert tb.attrs["bound"] == "gaussian" and tb.attrs["bound_requested"] == "auto"
        assert tb.attrs["bound_statement"].startswith("proof for this linear loop")
        A, noise, P = f["closed_loop/A_cl"][()], f["closed_loop/noise"][()], f["contraction/metric"][()]
        again = gaussian_radius(A, noise, P, float(tb.attrs["T"]), float(tb.attrs["delta"]), int(g.attrs["grid"]),
                                float(g.attrs["split"]))
        np.testing.assert_array_equal(np.asarray(again.knots), g.attrs["knots"])
        np.testing.assert_allclose(np.asarray(again.values), g.attrs["values"], rtol=1e-12)
        t = f["nominal/t"][()]
        np.testing.assert_allclose(f["tube/radius"][()], again(t), rtol=1e-12)
        # Theorem 1's radius at T in the same metric is stored next to it, and is larger (auto took the smaller).
        assert float(tb.attrs["theorem1_radius_T"]) > float(again(t[-1]))
    assert result.tube.bound == "gaussian" and float(result.tube(t[-1])) == pytest.approx(again.values[-1])
    assert any("gaussian in use" in line for line in solve_summary(result))
    # Validation counts the exits against the stored tube and says which bound it is.
    v = run_validation(path, ValidationOptions(paths=200, seed=1, workers=1))
    assert v.tube_bound == "gaussian" and v.tube_exits.count == 0
    assert any("(gaussian bound)" in line for line in validation_lines(v))
    # The file records it; a file written before tube.bound (no attribute) counted against Theorem 1's tube.
    copy = tmp_path / "copy.h5"
    copy.write_bytes(path.read_bytes())
    write_validation(copy, v)
    assert load_result(copy).validation.tube_bound == "gaussian"
    with h5py.File(copy, "a") as f:
        assert f["validation"].attrs["tube_bound"] == "gaussian"
        del f["validation"].attrs["tube_bound"]
    assert load_result(copy).validation.tube_bound == "theorem1"


def test_a_nonlinear_loop_falls_back_to_theorem1_with_the_reason(solved_paper):
    result, path = solved_paper["unicycle"]
    assert result.tube.bound == "theorem1" and result.tube.gaussian is None
    assert "does not apply" in result.tube.note and "not linear" in result.tube.note
    assert any("does not apply" in line and "not linear" in line for line in solve_summary(result))
    with h5py.File(path, "r") as f:
        assert f["tube"].attrs["bound"] == "theorem1" and "not linear" in f["tube"].attrs["bound_note"]
        assert "gaussian" not in f["tube"]


def test_with_bound_uses_the_smaller_radius_only_under_auto():
    A = np.array([[0.0, 1.0], [-10.0, -5.0]])
    g, P = 0.08 * np.eye(2), np.eye(2)
    theorem1 = TubeRadius(c=float(np.linalg.eigvalsh((A + A.T) / 2).max()), sigma=0.08, n=2, T=5.0, delta=1e-4,
                          epsilon=0.9, window=0.01)
    assert with_bound(theorem1, "theorem1", A, g, P) is theorem1
    auto = with_bound(theorem1, "auto", A, g, P)
    smaller = "gaussian" if float(auto.gaussian(5.0)) < float(theorem1(5.0)) else "theorem1"
    assert auto.bound == smaller and float(auto(5.0)) == min(float(auto.gaussian(5.0)), float(theorem1(5.0)))
    # An artificially tiny Theorem 1 radius: auto keeps it, gaussian is used only when asked for.
    tiny = dataclasses.replace(theorem1, sigma=1e-12)
    assert with_bound(tiny, "auto", A, g, P).bound == "theorem1"
    assert with_bound(tiny, "gaussian", A, g, P).bound == "gaussian"
    refused = with_bound(theorem1, "gaussian", None, g, P, "the closed loop is not linear")
    assert refused.bound == "theorem1" and "not linear" in refused.note


def test_a_loop_whose_covariance_overflows_falls_back_to_theorem1():
    # ẋ = 800 x: e^{800·5} overflows float64, so no grid of the Gaussian tube has a finite covariance; the
    # Gaussian bound is dropped with its reason, never used with an inf or nan radius.
    A, g, P = np.array([[800.0]]), np.array([[0.08]]), np.eye(1)
    assert not np.isfinite(covariance(A, g, 5.0)).all()
    theorem1 = TubeRadius(c=800.0, sigma=0.08, n=1, T=5.0, delta=1e-4, epsilon=0.9, window=0.01)
    for requested in ("auto", "gaussian"):
        out = with_bound(theorem1, requested, A, g, P)
        assert out.bound == "theorem1" and out.gaussian is None and "overflows" in out.note
    with pytest.raises(ValueError, match="overflow"):
        gaussian_radius(A, g, P, 5.0, 1e-4)
    # Van Loan's block exponential has the eigenvalues ±800 for ẋ = -800 x as well: that stiff stable loop
    # falls back too, while a moderately stable one keeps the Gaussian tube.
    assert with_bound(theorem1, "gaussian", -A, g, P).bound == "theorem1"
    assert with_bound(theorem1, "gaussian", -A / 100, g, P).bound == "gaussian"


def test_auto_scores_the_metric_by_the_bound_it_uses():
    theorem1 = _setup("double_integrator_3d.yaml", bound="theorem1")
    auto = _setup("double_integrator_3d.yaml")
    t = np.array([5.0])
    # The Gaussian tube in Theorem 1's metric: auto's metric certifies no more erosion (it was scored too).
    loop, old = theorem1.loop, theorem1.tube
    in_theorem1_metric = with_bound(old.radius, "gaussian", loop.A_cl, loop.noise, old.contraction.metric)
    assert auto.tube.radius.bound == "gaussian"
    assert float(auto.tube.erosion(t)[0]) <= float(in_theorem1_metric(5.0)) * max(old.scales.values()) * (1 + 1e-9)
    assert float(auto.tube.erosion(t)[0]) < 0.36 < float(old.erosion(t)[0])  # issue 19's target; 0.4647 before
    assert auto.tube.contraction.details["metric_scored_by"] == "auto"
    assert old.radius.bound == "theorem1" and old.radius.gaussian is None


def test_monte_carlo_exits_of_the_gaussian_tube_stay_below_delta():
    # An independent check at a δ that a few thousand paths resolve: one axis of the double integrator,
    # simulated exactly (transition e^{Ah}, Cholesky of Σ(h)) on a grid 20x finer than the tube's segments.
    A, g, P, T, delta = np.array([[0.0, 1.0], [-10.0, -5.0]]), 0.08 * np.eye(2), np.array([[1.0, 0.2], [0.2, 0.1]]), \
        2.0, 0.05
    tube = gaussian_radius(A, g, P, T, delta)
    steps, paths = 4000, 4000
    h = T / steps
    Phi, L = expm(A * h), cholesky(covariance(A, g, h), lower=True)
    t = np.arange(1, steps + 1) * h
    r = tube(t)
    rng = np.random.default_rng(19)
    d = np.zeros((paths, 2))
    worst = np.zeros(paths)
    for k in range(steps):
        d = d @ Phi.T + rng.standard_normal((paths, 2)) @ L.T
        worst = np.maximum(worst, np.sqrt(np.einsum("pi,ij,pj->p", d, P, d)) / r[k])
    exits = int(np.sum(worst > 1.0))
    # Exits are Binomial(paths, p) with p <= δ: more than δ·paths + 5 standard errors would contradict the bound.
    assert exits <= delta * paths + 5 * np.sqrt(delta * (1 - delta) * paths)
    # The tube is not vacuous: the sampled (1 − δ)-quantile of sup_t ‖d_t‖_P / r(t) is above 1/2 (0.65 here).
    assert np.quantile(worst, 1 - delta) > 0.5
