"""Scenarios of the kinds users write, solved and checked independently (issue: solve the scenarios users write).

Every scenario of ``tests/data/feasible`` must solve, be clear of every inflated
set on a grid 100 times finer than the nodes (integrated here independently of
the solver, with exact distances), and pass a small seeded Monte Carlo. Every
scenario of ``tests/data/infeasible`` must exit 3 and name its cause.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.integrate import solve_ivp
from scipy.linalg import expm
from typer.testing import CliRunner

from erosion_cli.cli.app import app
from erosion_cli.io.results import load_result
from erosion_cli.scenario.schema import load_scenario
from erosion_cli.pipeline.solving import run_solve
from erosion_cli.pipeline.validation import ValidationOptions, run_validation

DATA = Path(__file__).resolve().parent / "data"
FEASIBLE = sorted((DATA / "feasible").glob("*.yaml"))
INFEASIBLE = yaml.safe_load((DATA / "infeasible" / "cases.yaml").read_text())
SUBSTEPS = 100
runner = CliRunner()


def fine_path(loop, plan) -> tuple[np.ndarray, np.ndarray]:
    """The nominal closed loop at SUBSTEPS points per interval, integrated here, not by the package.

    Linear loops: the matrix exponential of each sub-step; nonlinear ones: scipy's RK45 with tight tolerances.
    """
    h = float(plan.t[1] - plan.t[0])
    t = np.linspace(plan.t[0], plan.t[-1], plan.u.shape[0] * SUBSTEPS + 1)
    x = np.empty((t.size, loop.n))
    x[0] = plan.x[0]
    for k in range(plan.u.shape[0]):
        u, r = plan.u[k], plan.x_ref[k]
        if loop.is_linear:
            n = loop.n
            M = np.zeros((n + 1, n + 1))
            M[:n, :n] = loop.A_cl
            M[:n, n] = loop.B_u @ u + loop.B_r @ r
            E = expm(M * h / SUBSTEPS)
            for j in range(SUBSTEPS):
                i = k * SUBSTEPS + j
                x[i + 1] = E[:n, :n] @ x[i] + E[:n, n]
        else:
            f = lambda _t, y: loop.f_numpy(y[:, None], u[:, None], r[:, None])[:, 0]  # noqa: E731
            sol = solve_ivp(f, (0.0, h), x[k * SUBSTEPS], t_eval=np.linspace(0, h, SUBSTEPS + 1)[1:],
                            rtol=1e-11, atol=1e-12)
            x[k * SUBSTEPS + 1:(k + 1) * SUBSTEPS + 1] = sol.y.T
    return t, x


def translation(spec: dict | None, t: np.ndarray, d: int) -> np.ndarray:
    """The translation (d, k) of an obstacle at times t from its YAML ``motion`` (written out here)."""
    if spec is None:
        return np.zeros((d, t.size))
    if "velocity" in spec:
        return np.outer(spec["velocity"], t)
    times = np.array([q["t"] for q in spec["path"]], float)
    offsets = np.array([q["offset"] for q in spec["path"]], float)
    return np.vstack([np.interp(t, times, offsets[:, j]) for j in range(d)])


def exact_distance(o, z: np.ndarray) -> np.ndarray:
    """Signed distances (k,) of points z (d, k), written out here for spheres, boxes, separations, workspaces
    (z already in the frame of a moving obstacle)."""
    if o.shape == "sphere":
        return np.linalg.norm(z - o.center[:, None], axis=0) - o.radius
    if o.shape == "box":
        excess = np.maximum(o.lower[:, None] - z, z - o.upper[:, None])
        return np.where(np.all(excess <= 0, axis=0), excess.max(axis=0),
                        np.linalg.norm(np.maximum(excess, 0.0), axis=0))
    if o.shape == "separation":
        d = len(o.axes) // 2
        return (np.linalg.norm(z[:d] - z[d:], axis=0) - o.distance_min) / np.sqrt(2.0)
    if o.shape == "workspace":
        return np.minimum(z - o.lower[:, None], o.upper[:, None] - z).min(axis=0)
    return type(o)(o.name, o.axes, o.G, o.h).distance(z)  # polytopes: the exact projection (test_polytopes)


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    """Every feasible scenario solved once: {name: (result, result path)}."""
    folder = tmp_path_factory.mktemp("corpus")
    out = {}
    for path in FEASIBLE:
        s = load_scenario(path)
        result = run_solve(s)
        target = folder / f"{path.stem}.h5"
        result.save(target, overwrite=False)
        out[path.stem] = (result, target)
    return out


def test_the_corpus_covers_the_kinds_of_scenario():
    names = {p.stem for p in FEASIBLE}
    assert len(names) >= 10
    kinds = [yaml.safe_load(p.read_text()) for p in FEASIBLE]
    assert any(k["model"]["type"] == "linear" and isinstance(k["noise"]["g"], list) for k in kinds)
    assert any(o["shape"] == "polytope" and len(o["axes"]) == 3 for k in kinds for o in k.get("obstacles", []))
    assert any(o["shape"] == "polytope" and len(o["axes"]) == 2 for k in kinds for o in k.get("obstacles", []))
    assert any(k["model"]["type"] == "expression" for k in kinds)
    assert any(k["model"]["type"] == "unicycle" for k in kinds)


@pytest.mark.parametrize("name", [p.stem for p in FEASIBLE])
def test_feasible_scenario_solves_and_is_clear_between_nodes(solved, name):
    result, _ = solved[name]
    assert result.status == "solved", (result.status_reason, result.diagnosis)
    assert result.dense.min_clearance >= 0
    plan, tube = result.plan, result.tube
    t, x = fine_path(result.loop, plan)
    # The nodes are the closed loop's own trajectory, not only the solver's discretisation of it.
    np.testing.assert_allclose(x[::SUBSTEPS], plan.x, atol=1e-6)
    motions = {o["name"]: o.get("motion") for o in yaml.safe_load(result.scenario_text).get("obstacles", [])}
    for o in result.sets:
        z = x[:, list(o.axes)].T - translation(motions.get(o.name), t, len(o.axes))
        clearance = exact_distance(o, z) - result.scales[o.name] * tube(t)
        assert clearance.min() >= -1e-9, (o.name, float(clearance.min()), float(t[np.argmin(clearance)]))


@pytest.mark.parametrize("name", [p.stem for p in FEASIBLE])
def test_feasible_scenario_passes_a_small_monte_carlo(solved, name):
    result, path = solved[name]
    v = run_validation(path, ValidationOptions(paths=600, seed=3, workers=1))
    # A sound tube makes each count Binomial(600, p) with p <= δ: more than δ·n + 5 standard errors would contradict
    # it. (Zero is not the property: a tight tube at a large δ, such as the exact Gaussian tube at δ = 0.1, leaves
    # room for a few exits; single_integrator_no_workspace has 3 of 600, and 17 of 20 000 with the same seed.)
    delta = result.delta
    allowed = delta * v.paths + 5 * np.sqrt(delta * (1 - delta) * v.paths)
    assert v.collisions.count <= allowed and v.tube_exits.count <= allowed, (v.collisions.count, v.tube_exits.count)


def test_every_linear_scenario_uses_the_smaller_bound(solved):
    # tube.bound: auto (the default): the exact Gaussian tube where it is smaller at T, Theorem 1 otherwise
    # (docs/theory.md §13.2); a nonlinear loop says why the Gaussian tube does not apply.
    for name, (result, _) in solved.items():
        radii = [result.tube] if result.agents is None else list(result.agents.radii)
        for r in radii:
            if result.loop.is_linear:
                assert r.gaussian is not None, name
                assert float(r(r.T)) == min(float(r.theorem1(r.T)), float(r.gaussian(r.T))), name
            else:
                assert r.bound == "theorem1" and "not linear" in r.note, name


def test_no_plan_with_a_negative_clearance_is_certified(solved):
    for _, path in solved.values():
        stored = load_result(path)
        if stored.dense.min_clearance < 0:
            assert stored.status != "solved"


@pytest.mark.parametrize("name", sorted(INFEASIBLE))
def test_infeasible_scenario_exits_3_and_names_its_cause(name, tmp_path):
    out = tmp_path / "r.h5"
    result = runner.invoke(app, ["solve", str(DATA / "infeasible" / name), "-o", str(out)])
    assert result.exit_code == 3, result.output
    assert INFEASIBLE[name] in result.stderr, result.stderr
    assert load_result(out).status == "failed"
