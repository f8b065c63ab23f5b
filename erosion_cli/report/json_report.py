"""What ``--json`` prints: one JSON-ready dict per command (``check``, ``solve``, ``validate``, ``compare``).

The numbers are those the human reports print (:mod:`erosion_cli.report.wording`) and
the result file stores; the labels are the same words, so an estimate is
called one here too: every rate carries its ``kind`` and ``certified`` flag,
every Monte-Carlo figure sits under a key that says it is an estimate.

Floats that are not finite (an unbounded input, a bound that does not apply)
become ``null``: the output is strict JSON (RFC 8259), readable by any parser.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np

from ..simulate import stats
from .wording import describe_method, guarantee_words, verdict_kind
from ..io.result import Result, guarantee_text
from ..simulate.validation_data import CP_BOUNDS_NOTE, Validation

if TYPE_CHECKING:  # only for annotations: importing them would load the solver for every report
    from ..tube.agents import AgentTubes
    from ..cli.check import CheckReport
    from ..pipeline.compare import RuleResult
    from ..tube.contraction import Contraction
    from ..scenario.schema import Scenario
    from ..tube.radius import TubeRadius


def plain(value):
    """``value`` with numpy types turned into Python ones and non-finite floats into None (recursively)."""
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, Path):
        return str(value)
    return value


def dumps(obj: dict) -> str:
    """One JSON object as text (strict: no NaN or Infinity)."""
    return json.dumps(plain(obj), indent=2, allow_nan=False)


def error_object(messages: list[str], exit_code: int) -> dict:
    """The object printed on stdout with ``--json`` when a command fails (the message is also on stderr)."""
    return {"error": "\n".join(messages), "exit_code": exit_code}


def contraction_object(c: "Contraction") -> dict:
    """The rate and how it was obtained: ``certified`` is true only for an LMI or interval certificate."""
    out = {"rate": c.rate, "units": "1/s", "method": c.method, "certified": c.certified, "kind": c.kind,
           "label": describe_method(c), "metric_condition": float(np.linalg.cond(c.metric))}
    if c.method == "interval":
        plan = c.plan
        out["basis"] = "region" if plan is None or plan.rate_basis is None else plan.rate_basis
        out["region_rate"] = c.details.certified_bound if plan is None or plan.region_rate is None else plan.region_rate
        if plan is not None and plan.plan_iterations is not None:
            windows = plan.windows
            out["along_plan"] = {"rates_solved": plan.plan_rates_solved, "rates_certified": plan.plan_rates_certified,
                                 "note": plan.plan_note,
                                 "window_edges": None if windows is None else windows.plan_window_edges,
                                 "window_rates": None if windows is None else windows.plan_window_rates}
    return out


def _erosion_per_set(depth: Callable[[str, np.ndarray], np.ndarray], scales: dict, t: np.ndarray) -> dict:
    """Depth of every set at t = 0 and its largest, in the set's own coordinates (``depth(name, t)``), with its
    depth per unit radius (``scale``: one number for a joint tube, one per agent for per-agent tubes)."""
    out = {}
    for name, scale in scales.items():
        d = np.asarray(depth(name, t), float)
        out[name] = {"scale": np.asarray(scale, float).tolist(), "start": float(d[0]), "max": float(d.max())}
    return out


def _tube_object(radius: "TubeRadius | None", agents: "AgentTubes | None", t: np.ndarray) -> dict:
    """The tube's parameters and radius: one joint tube, or one per agent at level δ/k (``tube.split: agents``)."""
    def one(r: "TubeRadius") -> dict:
        values = np.asarray(r(t), float)
        g = r.gaussian
        return {"rate": r.c, "sigma": r.sigma, "n": r.n, "delta": r.delta, "epsilon": r.epsilon, "window": r.window,
                "radius_start": float(values[0]), "radius_final": float(values[-1]), "radius_max": float(values.max()),
                "bound": r.bound, "bound_requested": r.requested, "bound_note": r.note or None,
                "bound_statement": r.statement(),
                "theorem1_radius_T": float(r.theorem1(r.T)),
                "gaussian": None if g is None else {"radius_T": float(g(r.T)), "grid": g.grid, "split": g.split,
                                                    "increment": g.increment, "factor": g.factor}}
    if agents is None:
        return {"split": "none", **one(radius), "norm": "P-norm of the contraction metric"}
    return {"split": "agents", "agents": agents.k, "delta": agents.delta, "per_agent": [one(r) for r in agents.radii],
            "norm": "agent a's radius in the P_a-norm of its own states, at level delta/k"}


# ------------------------------------------------------------------------ check
def check_object(report: "CheckReport", s: "Scenario") -> dict:
    """``erosion check --json``: the figures ``check`` prints and the problems it found.

    ``problems`` lists the gaps narrower than the erosion of both sides and the
    warnings; a start or goal inside an (inflated) obstacle is an error
    (exit 2), reported as :func:`error_object`.
    """
    tube = report.tube
    t = np.linspace(0.0, s.horizon.T, s.horizon.intervals + 1)
    loop = report.loop
    return {
        "command": "check", "scenario": s.source, "name": s.name, "model": loop.model, "feedback": loop.feedback,
        "states": list(loop.state_names), "inputs": list(loop.input_names),
        "T": s.horizon.T, "intervals": s.horizon.intervals,
        "contraction": contraction_object(tube.contraction),
        "tube": {**_tube_object(tube.radius, tube.agents, t),
                 "guarantee_if_solved": guarantee_text(tube.contraction.certified, "solved")},
        "erosion": {"start": float(report.erosion[0]), "max": float(report.erosion.max())},
        "erosion_per_set": _erosion_per_set(tube.depth, tube.agents.scales if tube.agents else tube.scales, t),
        "gaps": [{"first": g.first, "second": g.second, "face": g.face or None, "width": g.width,
                  "time": g.time,
                  "erosion_of_both_sides": sum(float(tube.depth(name, t[-1])) for name in (g.first, g.second)
                                               if name in tube.scales)}
                 for g in report.gaps],
        "problems": [{"kind": "blocked gap", "message": b} for b in report.blocked]
        + [{"kind": "warning", "message": w} for w in report.notes],
        "exit_code": 0,
    }


# ------------------------------------------------------------------------ solve
def solve_object(result: Result, source: str, output: Path, exit_code: int) -> dict:
    """``erosion solve --json``: status, guarantee, rate and its kind, tube, erosion per set, J_d, solver, timings."""
    report, dense = result.report, result.dense
    return {
        "command": "solve", "scenario": source, "output": output, "name": result.name,
        "status": result.status, "status_reason": result.status_reason or None,
        "guarantee": result.guarantee,
        "contraction": contraction_object(result.contraction),
        "tube": _tube_object(result.tube, result.agents, result.plan.t),
        "erosion": {"start": float(result.erosion[0]), "max": float(result.erosion.max()),
                    "units": "obstacle coordinates"},
        "erosion_per_set": _erosion_per_set(result.depth, result.agents.scales if result.agents else result.scales,
                                            result.plan.t),
        "applied_inputs": [{"input": name, "max_feedback_deviation": deviation, "share_of_half_range": share}
                           for name, deviation, share in result.applied_shares()],
        "objective": report.objective,
        "solver": {"name": report.solver, "return_status": report.return_status, "success": report.success,
                   "iterations": report.iterations, "solve_time_s": report.solve_time_s, "solves": report.solves,
                   "variables": report.variables, "constraints": report.constraints,
                   "attempts": list(report.attempts), "decomposition": report.decomposition},
        "timings_s": dict(result.timings),
        "dense_check": {"min_clearance": dense.min_clearance, "worst": dense.worst,
                        "worst_time_s": dense.worst_time, "substeps": dense.substeps},
        "premises": _premises_object(result.premises),
        "diagnosis": list(result.diagnosis),
        "exit_code": exit_code,
    }


def _premises_object(p) -> dict | None:
    """The premises re-checked after the solve (None when no solver ran)."""
    if p is None:
        return None
    return {"passed": p.passed, "substeps": p.substeps, "node_error": p.node_error, "replay_error": p.replay_error,
            "reference": p.reference,
            "checks": [{"premise": c.key, "passed": c.passed, "margin": c.margin, "where": c.where,
                        "time_s": c.time, "estimate": c.estimate} for c in p.checks]}


# --------------------------------------------------------------------- validate
def _binomial(s: stats.BinomialSummary) -> dict:
    return {"count": s.count, "paths": s.paths, "rate": s.rate, "cp_low": s.cp_low, "cp_upper": s.cp_upper,
            "verdict": s.verdict}


def validation_object(v: Validation) -> dict:
    """The figures of a validation, every one a Monte-Carlo estimate (``kind`` says so)."""
    return {
        "kind": "Monte-Carlo estimate", "estimate_note": v.estimate_note, "verdict_kind": verdict_kind(),
        "cp_bounds": CP_BOUNDS_NOTE,
        "paths": v.paths, "paths_note": v.paths_note, "seed": v.seed, "workers": v.workers,
        "scheduler": v.scheduler, "sampler": v.sampler, "step_s": v.step, "substeps": v.substeps,
        "grid_times": int(v.sample_t.size), "delta": v.delta,
        "rate_certified": v.rate_certified, "rate_method": v.rate_method, "tube_bound": v.tube_bound,
        "collisions": _binomial(v.collisions), "tube_exits": _binomial(v.tube_exits),
        "applied_input_exits": None if v.applied is None else {
            **_binomial(v.applied), "lower": v.applied_lower, "upper": v.applied_upper},
        "verdict": v.verdict, "violated": v.violated,
        "between_grid_estimate": {"note": v.between_grid_note, "collisions": v.collision_bridge,
                                  "collision_rate": v.collision_bridge / v.paths,
                                  "tube_exits": v.tube_exit_bridge,
                                  "tube_exit_rate": v.tube_exit_bridge / v.paths},
        "cost": {"mean": v.cost.mean, "ci95_low": v.cost.low, "ci95_high": v.cost.high, "std": v.cost.std,
                 "deterministic": v.cost_deterministic, "deterministic_fine": v.cost_deterministic_fine,
                 "gap_bound": v.cost_gap_bound},
        "first_collision_times_s": v.first_collision_times,
        "wall_time_s": v.wall_time_s,
    }


def validate_object(v: Validation, results: Path, exit_code: int) -> dict:
    """``erosion validate --json``: the validation and the file it was written to."""
    return {"command": "validate", "results": results, **validation_object(v), "exit_code": exit_code}


# ---------------------------------------------------------------------- compare
def compare_object(rows: list["RuleResult"], source: str, delta: float) -> dict:
    """``erosion compare --json``: one entry per rule, in the order of the table."""
    return {
        "command": "compare", "scenario": source, "delta": delta,
        "rules": [{"rule": r.rule, "guarantee": guarantee_words(r.guarantee), "max_tightening": r.max_tightening,
                   "solved": r.solved, "return_status": r.return_status, "objective": r.objective,
                   "solve_time_s": r.solve_time_s,
                   "validation": None if r.validation is None else validation_object(r.validation)}
                  for r in rows],
        "exit_code": 0,
    }
