"""``erosion validate`` end to end on small scenarios solved in the test."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
from scipy.integrate import quad
from scipy.stats import beta, binomtest
from typer.testing import CliRunner

from erosion_cli.pipeline import validation
from erosion_cli.cli.app import app
from erosion_cli.model.cost import CostModel
from erosion_cli.model.models import make_closed_loop
from erosion_cli.io.results import load_result

DI = """
name: {name}
model: {{type: double_integrator, axes: 2, mass: 1.0}}
feedback:
  type: linear
  K: [[-10.0, 0.0, -5.0, 0.0], [0.0, -10.0, 0.0, -5.0]]
noise: {{g: 0.08}}
start: [0.0, 0.0, 0.0, 0.0]
goal: {{state: [2.0, 0.0, 0.0, 0.0], terminal: equality}}
horizon: {{T: 2.0, intervals: 40}}
inputs: {{lower: [-10.0, -10.0], upper: [10.0, 10.0]}}
cost: {{guess: 1.0, input: 0.5, reference: 1.0}}
obstacles:
  - {{name: rock, shape: sphere, axes: [px, py], center: [1.0, 0.05], radius: 0.3}}
workspace: {{axes: [px, py], lower: [-1.0, -1.5], upper: [3.0, 1.5]}}
tube:
  delta: {delta}
  epsilon: 0.9
  window: {window}
  rate: {rate}
"""

SAFE = DI.format(name="safe_small", delta=1e-2, window=0.01, rate="{method: lmi, objective: erosion}")
# A declared rate far faster than the true one: the erosion is tiny and the plan grazes the rock.
UNSAFE = DI.format(name="unsafe_graze", delta=1e-3, window=0.001, rate="{method: declared, value: -200.0}")

UNICYCLE = """
name: unicycle_small
model: {type: unicycle}
feedback: {type: unicycle_tracking, kx: 0.5, ky: 0.5, ktheta: 0.8}
noise: {g: 0.04}
start: [0.0, 0.0, 0.7853981633974483]
goal: {state: [1.5, 1.5, 0.7853981633974483], terminal: [equality, equality, free]}
horizon: {T: 3.0, intervals: 30}
inputs: {lower: [0.0, -2.0], upper: [1.5, 2.0]}
cost: {guess: [1.0, 1.0, 0.0], input: 0.5, reference: 1.0}
obstacles:
  - {name: centre, shape: sphere, axes: [px, py], center: [0.8, 0.7], radius: 0.2}
workspace: {axes: [px, py], lower: [-1.0, -1.0], upper: [3.0, 3.0]}
tube:
  delta: 1.0e-2
  epsilon: 0.9
  window: 0.01
  rate:
    method: sampled
    samples: 2000
    seed: 0
    region:
      state: {lower: [-1.0, -1.0, -3.141592653589793], upper: [3.0, 3.0, 3.141592653589793]}
      input: {lower: [0.0, -2.0], upper: [1.5, 2.0]}
      reference_error: {lower: [-0.6, -0.6, -0.6], upper: [0.6, 0.6, 0.6]}
"""

REQUIRED_ATTRS = {
    "paths", "seed", "substeps", "sampler", "step", "chunk_size", "collisions", "collision_rate",
    "collision_cp_low", "collision_cp_upper", "tube_exits", "tube_exit_rate", "tube_exit_cp_upper", "cost_mean",
    "cost_ci_low", "cost_ci_high", "cost_deterministic", "cost_deterministic_fine", "cost_gap_bound", "verdict",
    "tube_verdict", "delta", "rate_certified", "estimate_note",
}
REQUIRED_DATASETS = {"sample_t", "nominal_fine_x", "sample_paths", "running_cost_mean", "running_cost_std",
                     "running_cost_nominal", "first_collision_times", "path_costs_sample"}

runner = CliRunner()


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def solved(tmp_path_factory) -> dict[str, Path]:
    """Result files of the three scenarios, solved once."""
    folder = tmp_path_factory.mktemp("solved")
    out = {}
    for key, text in (("safe", SAFE), ("unsafe", UNSAFE), ("unicycle", UNICYCLE)):
        scenario = folder / f"{key}.yaml"
        scenario.write_text(text)
        out[key] = folder / f"{key}.h5"
        result = invoke("solve", scenario, "-o", out[key])
        assert result.exit_code == 0, result.output
    return out


@pytest.fixture
def copy_of(solved, tmp_path):
    def make(key: str) -> Path:
        dest = tmp_path / f"{key}.h5"
        shutil.copyfile(solved[key], dest)
        return dest

    return make


def test_validate_writes_the_group_and_reports(copy_of):
    path = copy_of("safe")
    result = invoke("validate", path, "--workers", 1, "--substeps", 4, "--seed", 3)
    assert result.exit_code == 0, result.output
    out = result.output
    assert "300 paths (default" in out  # smallest count certifying delta = 0.01, rounded up
    assert "exact Ornstein-Uhlenbeck" in out and "h = 0.0125 s" in out
    assert "Corollary 1 bound" in out and "the tube rests on" not in out
    # The pair of one-sided 95 % bounds is a 90 % two-sided interval, and the report says so.
    assert "one-sided 95 % Clopper-Pearson upper bound U = " in out and "[L, U] is a 90 % two-sided interval" in out
    assert "95 % Clopper-Pearson bounds (one-sided) [" not in out
    with h5py.File(path, "r") as f:
        g = f["validation"]
        assert REQUIRED_ATTRS <= set(g.attrs) and REQUIRED_DATASETS <= set(g)
        a = g.attrs
        assert (a["paths"], a["seed"], a["substeps"], a["sampler"]) == (300, 3, 4, "exact-ou")
        assert a["step"] == pytest.approx(2.0 / 40 / 4)
        # One-sided 95 % Clopper-Pearson bounds are beta quantiles; the verdict compares them with delta.
        k, e = int(a["collisions"]), int(a["tube_exits"])
        upper = beta.ppf(0.95, k + 1, 300 - k)
        lower = beta.ppf(0.05, k, 300 - k + 1) if k else 0.0
        assert a["collision_cp_upper"] == pytest.approx(upper, rel=1e-10)
        assert a["collision_cp_low"] == pytest.approx(lower, rel=1e-10, abs=0)
        assert a["tube_exit_cp_upper"] == pytest.approx(beta.ppf(0.95, e + 1, 300 - e), rel=1e-10)
        assert a["verdict"] == ("confirmed" if upper < 1e-2 else "violated" if lower > 1e-2 else "inconclusive")
        assert "the pair [cp_low, cp_upper] is a 90 % two-sided interval" in a["cp_bounds"]
        # Independently (scipy's exact binomial interval): the pair is the two-sided 90 % interval.
        exact = binomtest(int(a["tube_exits"]), 300).proportion_ci(confidence_level=0.90, method="exact")
        assert (a["tube_exit_cp_low"], a["tube_exit_cp_upper"]) == pytest.approx((exact.low, exact.high), rel=1e-9)
        assert a["cost_ci_low"] < a["cost_mean"] < a["cost_ci_high"]
        assert a["cost_deterministic"] == pytest.approx(a["cost_deterministic_fine"], rel=1e-3)
        # Corollary 1: the gap is positive (quadratic cost, E[X] = x) and below the bound.
        assert 0 < a["cost_ci_low"] - a["cost_deterministic_fine"] and a["cost_mean"] - a["cost_deterministic_fine"] < a["cost_gap_bound"]
        assert bool(a["rate_certified"]) and "Monte-Carlo estimates" in a["estimate_note"]
        M = 40 * 4 + 1
        assert g["sample_t"].shape == (M,) and g["nominal_fine_x"].shape == (M, 4)
        assert g["sample_paths"].shape == (200, M, 4) and g["path_costs_sample"].shape == (200,)
        for key in ("running_cost_mean", "running_cost_std", "running_cost_nominal"):
            assert g[key].shape == (M,)
        assert g["first_collision_times"].shape == (int(a["collisions"]),)
        np.testing.assert_allclose(g["nominal_fine_x"][::4], f["nominal/x"][()], atol=1e-4)
        np.testing.assert_allclose(g["sample_paths"][:, 0, :], np.broadcast_to(f["nominal/x"][0], (200, 4)))
        # E[ℓ(X_t)] − ℓ(x_t) = tr(W Σ_t) ≥ 0 (quadratic cost, E[X_t] = x_t): never significantly below 0.
        gap = g["running_cost_mean"][1:] - g["running_cost_nominal"][1:]
        assert np.all(gap > -4 * g["running_cost_std"][1:] / math.sqrt(300)) and gap.mean() > 0
        nominal = f["nominal/x"][()]

    # A second validation is refused without --overwrite (file unchanged) ...
    before = path.read_bytes()
    result = invoke("validate", path, "-n", 250, "--workers", 1, "--substeps", 2)
    assert result.exit_code == 2
    assert "already holds a validation (/validation, 300 paths, seed 3); pass --overwrite" in result.output
    assert path.read_bytes() == before
    # ... and with it replaces the group and leaves the rest of the file alone.
    result = invoke("validate", path, "-n", 250, "--workers", 1, "--substeps", 2, "--overwrite")
    assert result.exit_code == 0, result.output
    with h5py.File(path, "r") as f:
        assert f["validation"].attrs["paths"] == 250 and f["validation"].attrs["substeps"] == 2
        assert f["validation/sample_paths"].shape == (200, 81, 4)
        np.testing.assert_array_equal(f["nominal/x"][()], nominal)


def test_a_monte_carlo_verdict_is_confirmed_never_certified(copy_of):
    """'certified' is the word of a proof (the rate's certificate); a Monte-Carlo verdict is 'confirmed at 95 %'."""
    path = copy_of("safe")
    result = invoke("validate", path, "-n", 300, "--workers", 1, "--substeps", 2)
    assert result.exit_code == 0, result.output
    verdicts = [line for line in result.output.splitlines() if "verdict" in line.split("  ")[0]]
    assert len(verdicts) == 2 and not any("CERTIFIED" in v.upper() for v in verdicts)
    assert all(v[16:].startswith(("CONFIRMED at 95 %", "INCONCLUSIVE", "VIOLATED")) for v in verdicts)  # after the label
    with h5py.File(path, "r") as f:
        written = str(f["validation"].attrs["verdict"])
        assert written in ("confirmed", "inconclusive", "violated")
    # A file written before this wording ('certified' as a Monte-Carlo verdict) reads as 'confirmed'.
    with h5py.File(path, "r+") as f:
        f["validation"].attrs["verdict"] = "certified"
    assert load_result(path).validation.collisions.verdict == "confirmed"


def test_workers_do_not_change_the_result(copy_of):
    attrs = []
    for workers in (1, 2):
        path = copy_of("safe")
        result = invoke("validate", path, "-n", 2500, "--workers", workers, "--substeps", 2, "--seed", 8)
        assert result.exit_code == 0, result.output
        with h5py.File(path, "r") as f:
            attrs.append(dict(f["validation"].attrs))
            attrs[-1]["paths_sample"] = f["validation/sample_paths"][()]
    one, two = attrs
    for key in ("collisions", "tube_exits", "verdict", "tube_verdict"):
        assert one[key] == two[key]
    assert one["cost_mean"] == pytest.approx(two["cost_mean"], rel=1e-12)
    np.testing.assert_array_equal(one["paths_sample"], two["paths_sample"])


def test_unsafe_plan_is_reported_violated(copy_of):
    path = copy_of("unsafe")
    result = invoke("validate", path, "-n", 400, "--workers", 1, "--substeps", 5)
    assert result.exit_code == validation.EXIT_VIOLATED, result.output
    assert "VIOLATED" in result.output and "does NOT meet its chance constraint" in result.output
    assert "declared (unchecked) contraction rate" in result.output
    assert "first contact" in result.output
    with h5py.File(path, "r") as f:
        a = f["validation"].attrs
        assert a["verdict"] == "violated" and a["collision_cp_low"] > a["delta"]
        assert not a["rate_certified"]
        times = f["validation/first_collision_times"][()]
        assert times.size == a["collisions"] > 0 and np.all((times > 0) & (times <= 2.0))


def test_nonlinear_loop_uses_euler_maruyama(copy_of):
    path = copy_of("unicycle")
    result = invoke("validate", path, "-n", 200, "--workers", 1, "--substeps", 4)
    assert result.exit_code == 0, result.output
    assert "not applicable (Theorem 3 needs Lipschitz costs; the quadratic cost is not)" in result.output
    assert "sampled (not certified) contraction rate" in result.output
    with h5py.File(path, "r") as f:
        a = f["validation"].attrs
        assert a["sampler"] == "euler-maruyama" and math.isnan(a["cost_gap_bound"])
        assert "sin and cos in float32" in a["sampler_note"] and "sin and cos in float32" in result.output


def test_certified_nonlinear_rate_carries_no_sampling_caveat(solved_paper, tmp_path):
    _, source = solved_paper["unicycle"]  # scenarios/unicycle.yaml: rate certified along the plan
    path = tmp_path / "unicycle.h5"
    shutil.copyfile(source, path)
    result = invoke("validate", path, "-n", 200, "--workers", 1, "--substeps", 2)
    assert result.exit_code == 0, result.output
    assert "contraction rate is certified by interval branch and bound" in result.output
    assert "sampled" not in result.output and "rests on" not in result.output
    with h5py.File(path, "r") as f:
        assert f["validation"].attrs["rate_certified"] and f["validation"].attrs["rate_method"] == "interval"
        assert f["tube"].attrs["guarantee"] == "certified"


def test_failed_optimisation_is_refused_unless_forced(copy_of):
    path = copy_of("safe")
    with h5py.File(path, "r+") as f:
        f.attrs["status"] = "failed"
    before = path.read_bytes()
    result = invoke("validate", path, "-n", 50, "--workers", 1)
    assert result.exit_code == 2
    assert "status 'failed'" in result.output and "--force" in result.output
    assert path.read_bytes() == before
    result = invoke("validate", path, "-n", 50, "--workers", 1, "--substeps", 2, "--force")
    assert result.exit_code == 0, result.output
    with h5py.File(path, "r") as f:
        assert "validation" in f


@pytest.mark.parametrize("args, message", [
    (["-n", 0], "--paths: must be at least 1"),
    (["-n", 20, "--max-paths", 10], "exceed --max-paths"),
    (["--substeps", 0], "--substeps: must be at least 1"),
    (["--workers", 0], "--workers: must be at least 1"),
    (["--seed", -1], "--seed: must be at least 0"),
])
def test_bad_options_exit_2(copy_of, args, message):
    result = invoke("validate", copy_of("safe"), *args)
    assert result.exit_code == 2 and message in result.output


def test_missing_file_exits_2(tmp_path):
    result = invoke("validate", tmp_path / "nope.h5")
    assert result.exit_code == 2 and "no such file" in result.output


def test_interrupted_write_leaves_the_file_intact(copy_of, monkeypatch):
    path = copy_of("safe")
    assert invoke("validate", path, "-n", 40, "--workers", 1, "--substeps", 2).exit_code == 0
    before = path.read_bytes()  # holds a /validation group that the writer deletes first
    outcome = validation.run_validation(path, validation.ValidationOptions(paths=60, workers=1, substeps=2))
    original = h5py.Group.create_dataset

    def failing(self, name, *args, **kwargs):
        if name == "sample_paths":
            raise OSError("disk full")
        return original(self, name, *args, **kwargs)

    monkeypatch.setattr(h5py.Group, "create_dataset", failing)
    with pytest.raises(OSError, match="disk full"):
        validation.write_validation(path, outcome)
    assert path.read_bytes() == before
    assert sorted(p.name for p in path.parent.iterdir()) == [path.name]  # no temporary file left


def test_ctrl_c_during_the_write_leaves_the_file_intact(copy_of, monkeypatch):
    path = copy_of("safe")
    before = path.read_bytes()
    write_group = validation.write_validation_group

    def interrupted(f, outcome):
        write_group(f, outcome)
        raise KeyboardInterrupt

    monkeypatch.setattr(validation, "write_validation_group", interrupted)
    result = invoke("validate", path, "-n", 40, "--workers", 1, "--substeps", 2)
    assert result.exit_code == 130
    assert path.read_bytes() == before
    assert sorted(p.name for p in path.parent.iterdir()) == [path.name]


def test_choose_paths():
    assert validation.choose_paths(1e-4, None, 1_000_000)[0] == 30_000
    assert validation.choose_paths(1e-3, None, 1_000_000)[0] == 3_000
    n, note = validation.choose_paths(1e-4, None, 1_000)
    assert n == 1_000 and "capped" in note
    n, note = validation.choose_paths(1e-4, 500, 1_000)
    assert n == 500 and "29956 paths are needed" in note


@pytest.mark.parametrize("c", [-1.5, 0.0, 0.7])
def test_cost_gap_bound_matches_its_formula(c):
    n, T, sigma = 2, 2.0, 0.3
    loop = make_closed_loop("linear", "none", ("a", "b"), ("u",), sigma * np.eye(n),
                            {"A": c * np.eye(n), "B": np.zeros((n, 1))})
    z = np.zeros(n)
    cost = CostModel(np.array([1.0, 0.5]), np.array([1.0]), np.array([0.25, 2.0]), np.array([3.0, 1.0]), z, z, T, True)
    P = np.diag([2.0, 0.5])
    sigma_P = sigma * math.sqrt(2.0)  # sqrt(λmax(gᵀ P g))
    bound, rate = validation.cost_gap_bound(loop, cost, P, sigma_P, T)
    assert rate == pytest.approx(c, abs=1e-12)

    def second_moment(t):  # λmax(P⁻¹) n σ_P² (e^{2ct} − 1)/(2c), n σ_P² t at c = 0
        growth = t if c == 0 else math.expm1(2 * c * t) / (2 * c)
        return 2.0 * n * sigma_P**2 * growth

    L, L_T = 2 * 2.5, 2 * 3.0
    expected = L / 2 * quad(second_moment, 0, T)[0] + L_T / 2 * second_moment(T)
    assert bound == pytest.approx(expected, rel=1e-9)


def set_applied_limits(path, lower, upper):
    with h5py.File(path, "r+") as f:
        g = f.require_group("inputs")
        g.attrs["applied_lower"] = np.asarray(lower, float)
        g.attrs["applied_upper"] = np.asarray(upper, float)


def test_applied_limits_are_counted_and_judged(copy_of):
    path = copy_of("safe")
    result = invoke("validate", path, "-n", 300, "--workers", 1, "--substeps", 2)
    assert result.exit_code == 0 and "applied input" not in result.output  # no limits: no line, no attributes
    with h5py.File(path, "r") as f:
        assert not any(k.startswith("applied") for k in f["validation"].attrs)

    set_applied_limits(path, [-np.inf, -50.0], [np.inf, 50.0])  # far from anything the loop applies
    result = invoke("validate", path, "-n", 300, "--workers", 1, "--substeps", 2, "--overwrite")
    assert result.exit_code == 0, result.output
    assert "0 / 300 paths had an applied input outside [(-inf, -50), (inf, 50)] at a grid time" in result.output
    assert "checked at the 81 grid times only" in result.output and "collisions, tube exits and applied inputs" in result.output
    with h5py.File(path, "r") as f:
        a = f["validation"].attrs
        assert a["applied_violations"] == 0 and a["applied_verdict"] == "confirmed"
        assert a["applied_cp_upper"] == pytest.approx(1 - 0.05 ** (1 / 300))  # zero failures in 300 paths
        np.testing.assert_array_equal(a["applied_upper"], [np.inf, 50.0])

    set_applied_limits(path, [-0.5, -0.5], [0.5, 0.5])  # the plan itself applies more than that
    result = invoke("validate", path, "-n", 300, "--workers", 1, "--substeps", 2, "--overwrite")
    assert result.exit_code == validation.EXIT_VIOLATED, result.output
    assert "input verdict   VIOLATED" in result.output
    with h5py.File(path, "r") as f:
        a = f["validation"].attrs
        assert a["applied_violations"] == 300 and a["applied_verdict"] == "violated"


def test_bad_applied_limits_exit_2(copy_of):
    path = copy_of("safe")
    set_applied_limits(path, [-1.0, -1.0, -1.0], [1.0, 1.0, 1.0])
    before = path.read_bytes()
    result = invoke("validate", path, "-n", 50, "--workers", 1)
    assert result.exit_code == 2
    assert "/inputs.applied_lower: must hold 2 numbers" in result.output
    assert path.read_bytes() == before
