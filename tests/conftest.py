"""Shared fixtures: the paper scenarios solved once per session, scenario editing helpers."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
import yaml

from erosion_cli.pipeline.solving import run_solve
from erosion_cli.io.results import load_result
from erosion_cli.scenario.schema import load_scenario

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"


def scenario_dict(name: str) -> dict:
    """A scenario file of scenarios/ as a plain dict, to be edited by a test."""
    return yaml.safe_load((SCENARIOS / name).read_text())


#: The tracking-error box of the paper's unicycle (Sec. IV-B), set by hand before ``reference_error: auto``:
#: the figures of issue 10 (rate 0.33094, corner (−0.6, 0.6)) refer to it.
PAPER_ERROR_BOX = {"lower": [-0.6, -0.6, -0.6], "upper": [0.6, 0.6, 0.6]}


def with_paper_box(data: dict) -> dict:
    """A unicycle scenario dict with the paper's hand-set tracking-error box in place of ``auto``."""
    data["tube"]["rate"]["region"]["reference_error"] = copy.deepcopy(PAPER_ERROR_BOX)
    return data


def write_scenario(path: Path, data: dict) -> Path:
    """Dump a scenario dict to ``path`` and return it."""
    path.write_text(yaml.safe_dump(copy.deepcopy(data), sort_keys=False))
    return path


def radius_by_hand(t, c: float, sigma: float, n: int, T: float, delta: float, epsilon: float, window: float):
    """docs/theory.md §2's tube radius written out independently of erosion_cli.tube.radius (both branches, c > 0 or < 0)."""
    t = np.asarray(t, float)
    e1 = np.log(1 / (1 - epsilon**2)) / epsilon**2
    e2 = 2 / epsilon**2
    if c > 0:
        return np.exp(c * t) * sigma * np.sqrt((1 - np.exp(-2 * c * T)) / (2 * c) * (e1 * n + e2 * np.log(1 / delta)))
    assert c < 0
    return (sigma * (np.sqrt(1 - np.exp(2 * c * t)) + np.sqrt(np.exp(-2 * c * window) - 1)) / np.sqrt(-2 * c)
            * np.sqrt(e1 * n + e2 * np.log(2 * T / (delta * window))))


def metric_gains(P: np.ndarray, g: np.ndarray, C: np.ndarray) -> tuple[float, float]:
    """``(σ_P, extent)`` by hand from a Cholesky factor ``P = ΘᵀΘ``: the largest singular values of ``Θ g``
    (the noise in the metric's coordinates) and of ``C Θ⁻¹`` (the unit P-ball's extent along ``z = C x``)."""
    theta = np.linalg.cholesky(P).T
    sigma = float(np.linalg.svd(theta @ g, compute_uv=False)[0])
    extent = float(np.linalg.svd(np.linalg.solve(theta.T, C.T).T, compute_uv=False)[0])
    return sigma, extent


@pytest.fixture(scope="session")
def solved_paper(tmp_path_factory):
    """Both paper scenarios solved once: {name: (result, result_path)}, the result as returned by the solve."""
    out = {}
    folder = tmp_path_factory.mktemp("paper")
    for name in ("double_integrator_3d", "unicycle"):
        path = SCENARIOS / f"{name}.yaml"
        s = load_scenario(path)
        result = run_solve(s)
        target = folder / f"{name}.h5"
        result.save(target, overwrite=False)
        out[name] = (result, target)
    return out


@pytest.fixture(scope="session")
def stored_paper(solved_paper):
    """The paper results read back from their HDF5 files: {name: Result}."""
    return {name: load_result(path) for name, (_, path) in solved_paper.items()}
