"""The result file (HDF5, layout version 1), written: :func:`write_result`, ``/validation``, ``/receding``.

The layout is documented in docs/result-file.md, dataset by dataset in :mod:`erosion_cli.io.file_format`; what is written here
:mod:`erosion_cli.io.hdf5_read` reads back. Every write goes to a temporary file in the destination
folder that is renamed over the destination only when complete (:func:`erosion_cli.io.file_lock.atomic_path`),
so an interrupted write leaves nothing half-written and an existing file as it was.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import importlib.metadata
import platform
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import h5py
import numpy as np

from .. import __version__
from . import file_format
from ..ocp.premises import Premises
from ..tube.radius import TubeRadius
from ..simulate.montecarlo import EULER_MARUYAMA
from ..simulate.validation_data import CP_BOUNDS_NOTE, EULER_NOTE, Validation
from ..simulate.receding_data import RECEDING_ESTIMATE_NOTE, RecedingRuns
from .file_lock import atomic_path

if TYPE_CHECKING:
    from ..tube.contraction import Contraction
    from .result import Result


FORMAT = "erosion-result"
FORMAT_VERSION = 1

#: The attributes and dataset of ``/contraction`` that are not method details: a detail of the same name is refused.
CONTRACTION_FIELDS = ("rate", "method", "certified", "kind", "metric")

#: Distributions whose versions are stored with every write (those installed; cvxpy is a test extra).
RECORDED_PACKAGES = ("numpy", "scipy", "casadi", "h5py", "clarabel", "pydantic", "cvxpy")


def _set_attrs(group: h5py.Group, attrs: dict) -> None:
    for key, value in attrs.items():
        if value is None:
            continue
        if isinstance(value, (list, tuple)) and value and all(isinstance(v, str) for v in value):
            group.attrs[key] = np.array(value, dtype=h5py.string_dtype())
        elif isinstance(value, (bool, np.bool_)):
            group.attrs[key] = bool(value)
        else:
            group.attrs[key] = value


def save_result(path: Path, r: Result, overwrite: bool) -> None:
    """Write a result (and its validation, if any) to an HDF5 file atomically (:meth:`Result.save`).

    Raises
    ------
    OutputExists
        If the file exists and ``overwrite`` is False.
    """
    with atomic_path(path, overwrite) as tmp:
        with h5py.File(tmp, "w") as f:
            write_result(f, r)
            if r.validation is not None:
                write_validation_group(f, r.validation)


# -------------------------------------------------------------- self-description
def save_receding(path: str | Path, first: Result, runs: RecedingRuns, overwrite: bool = False) -> None:
    """Write an ``erosion mpc`` file atomically: the first plan as a result, and ``/receding``.

    Raises
    ------
    OutputExists
        If the file exists and ``overwrite`` is False.
    """
    path = Path(path)
    with atomic_path(path, overwrite) as tmp:
        with h5py.File(tmp, "w") as f:
            write_result(f, first)
            g = f.create_group("receding")
            c = runs.collisions
            warm = runs.warm_s
            _set_attrs(g, {"replan_every": runs.replan_every, "runs": runs.runs, "plans_per_run": runs.plan_start.size,
                           "window": runs.window,
                           "delta": runs.delta, "delta_per_plan": runs.delta_plan, "substeps": runs.substeps,
                           "seed": runs.seed, "collisions": c.count, "collisions_cp_upper": c.cp_upper,
                           "collisions_cp_lower": c.cp_low, "collisions_verdict": c.verdict,
                           "tube_exits": int(runs.tube_exit.sum()),
                           "warm_solve_median_s": float(np.median(warm)) if warm.size else float("nan"),
                           "warm_solve_max_s": float(np.max(warm)) if warm.size else float("nan"),
                           "warm_solve_cpu_median_s": float(np.median(runs.warm_cpu_s)) if warm.size else float("nan"),
                           "warm_solve_cpu_max_s": float(np.max(runs.warm_cpu_s)) if warm.size else float("nan"),
                           "cold_solve_median_s": float(np.median(runs.cold_s)) if runs.cold_s.size else float("nan"),
                           "cold_solve_cpu_median_s": float(np.median(runs.cold_cpu_s)) if runs.cold_s.size
                           else float("nan"),
                           "warm_start_gain": runs.warm_start_gain(), "warm_start_gain_cpu": runs.warm_start_gain(True),
                           "guarantee": runs.guarantee, "estimate_note": RECEDING_ESTIMATE_NOTE})
            for name, data in (("t", runs.t), ("plan_start", runs.plan_start), ("executed_x", runs.executed_x),
                               ("plan_x", runs.plan_x), ("plan_u", runs.plan_u), ("plan_x_ref", runs.plan_x_ref),
                               ("accepted", runs.accepted), ("solve_time_s", runs.solve_s),
                               ("iterations", runs.iterations), ("collided", runs.collided),
                               ("tube_exit", runs.tube_exit), ("cold_solve_time_s", runs.cold_s),
                               ("solve_cpu_time_s", runs.solve_cpu_s), ("cold_solve_cpu_time_s", runs.cold_cpu_s)):
                g.create_dataset(name, data=data, compression="gzip" if np.asarray(data).size > 1000 else None)
            annotate(f)


def provenance(command_line: str) -> dict[str, str]:
    """Attributes saying what wrote a group: the command line and the versions of erosion, Python and its libraries.

    A library that is not installed is left out (cvxpy is only a test extra).
    """
    out = {"command_line": command_line, "erosion_version": __version__, "python_version": platform.python_version()}
    for name in RECORDED_PACKAGES:
        try:
            out[f"{name}_version"] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            continue
    return out


def _file_context(f: h5py.File) -> file_format.Context:
    """The model, names and set coordinates the units of the file's datasets depend on, read from the file."""
    cl = f["closed_loop"].attrs
    model, states = scalar(cl["model"]), strings(cl["state_names"])
    axes = [int(a) for g in list(f["obstacles"].values()) + ([f["workspace"]] if "workspace" in f else [])
            for a in g.attrs["axes"]]
    return file_format.Context(model, states, strings(cl["input_names"]),
                               file_format.set_axes_units(model, states, axes))


def annotate(f: h5py.File) -> None:
    """Give every dataset of an open result file its ``description`` and ``units``, columns, dimension scales and labels.

    Idempotent: run after each write (solve, validate) over the whole file.

    Raises
    ------
    KeyError
        For a dataset that :data:`erosion_cli.io.file_format.DATASETS` does not describe.
    """
    context = _file_context(f)
    datasets: list[str] = []
    f.visititems(lambda name, obj: datasets.append(name) if isinstance(obj, h5py.Dataset) else None)
    for name in datasets:
        description, units = file_format.describe(name, context)
        f[name].attrs["description"], f[name].attrs["units"] = description, units
    for name, scale in file_format.SCALES.items():
        if name in f and not f[name].is_scale:
            f[name].make_scale(scale)
    names = {"state": list(context.state_names), "input": list(context.input_names)}
    for name in datasets:
        ds = f[name]
        axes = file_format.axes_of(name, ds.ndim)
        if axes is None:
            continue
        for i, (label, scale) in enumerate(axes):
            ds.dims[i].label = label
            if scale is not None and scale in f and not ds.dims[i]:  # files of older versions lack t_interval
                ds.dims[i].attach_scale(f[scale])
        if axes[-1][0] in names:
            ds.attrs["columns"] = np.array(names[axes[-1][0]], dtype=h5py.string_dtype())


# ------------------------------------------------------------------------- write
def write_result(group: h5py.File, r: Result) -> None:
    """Write a result into an open, empty HDF5 file (layout version 1, see docs/result-file.md)."""
    group.attrs["format"] = FORMAT
    group.attrs["format_version"] = FORMAT_VERSION
    for key, value in provenance(r.command_line).items():
        group.attrs[key] = value
    group.attrs["scenario_sha256"] = hashlib.sha256(r.scenario_text.encode("utf-8")).hexdigest()
    group.attrs["created"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    group.attrs["status"] = r.status
    if r.status_reason:
        group.attrs["status_reason"] = r.status_reason
    group.attrs["name"] = r.name
    group.create_dataset("scenario", data=r.scenario_text, dtype=h5py.string_dtype())
    _write_plan(group, r)
    _write_contraction_and_tube(group, r)
    _write_sets(group, r)
    cost = r.cost
    cg = group.create_group("cost")
    _set_attrs(cg, {"guess": cost.guess, "input": cost.input, "reference": cost.reference,
                    "terminal": cost.terminal, "start": cost.start, "goal": cost.goal, "T": cost.T,
                    "uses_reference": cost.uses_reference})
    report, dense = r.report, r.dense
    sv = group.create_group("solver")
    _set_attrs(sv, {"return_status": report.return_status, "success": report.success,
                    "iterations": report.iterations, "solve_time_s": report.solve_time_s,
                    "objective": report.objective, "solves": report.solves,
                    "variables": report.variables, "constraints": report.constraints,
                    "transcription_s": report.transcription_s, "solver": report.solver,
                    "attempts": list(report.attempts) or None, "rk4_steps": r.rk4_steps,
                    "pair_items": report.pair_items, "pair_rows": report.pair_rows,
                    "pair_min_slack": report.pair_min_slack, "decomposition": report.decomposition,
                    "dense_substeps": dense.substeps, "dense_min_clearance": dense.min_clearance,
                    "dense_worst": dense.worst, "dense_worst_time": dense.worst_time,
                    "diagnosis": list(r.diagnosis) or None,
                    **_premise_attrs(r.premises),
                    **{f"time_{k}": v for k, v in r.timings.items()}})
    annotate(group)


def _premise_attrs(premises: Premises | None) -> dict:
    """``/solver`` attributes of the re-checked premises: one entry per premise in each ``premise_*`` list."""
    if premises is None:
        return {}
    checks = premises.checks
    return {"premise_reference": premises.reference, "premise_substeps": premises.substeps,
            "premise_node_error": premises.node_error, "premise_replay_error": premises.replay_error,
            "premises_passed": premises.passed,
            "premise_names": [c.key for c in checks] or None,
            "premise_margins": np.array([c.margin for c in checks], float) if checks else None,
            "premise_passed": np.array([c.passed for c in checks], bool) if checks else None,
            "premise_where": [c.where for c in checks] or None,
            "premise_times": np.array([c.time for c in checks], float) if checks else None,
            "premise_estimate": np.array([c.estimate for c in checks], bool) if checks else None}


def _write_plan(group: h5py.File, r: Result) -> None:
    """``/nominal``, ``/closed_loop`` and ``/inputs``."""
    loop, plan = r.loop, r.plan
    nominal = group.create_group("nominal")
    for key in ("t", "x", "u", "x_ref"):
        nominal.create_dataset(key, data=getattr(plan, key))
    nominal.create_dataset("t_interval", data=plan.t[:-1])
    _set_attrs(nominal, {"state_names": list(loop.state_names), "input_names": list(loop.input_names),
                         "uses_reference": loop.uses_reference, "hold": "zero-order hold of u and x_ref on [t_k, t_k+1)"})
    cl = group.create_group("closed_loop")
    _set_attrs(cl, {"model": loop.model, "feedback": loop.feedback,
                    "state_names": list(loop.state_names), "input_names": list(loop.input_names)})
    cl.create_dataset("noise", data=loop.noise)
    for key, value in loop.parameters.items():
        if isinstance(value, np.ndarray):
            cl.create_dataset(key, data=value)
        else:
            _set_attrs(cl, {key: value})  # expression models: tuples of strings become string arrays
    if loop.is_linear:
        cl.create_dataset("A_cl", data=loop.A_cl)
    b = r.inputs
    ig = group.create_group("inputs")
    _set_attrs(ig, {"lower": b.lower, "upper": b.upper, "applied_lower": b.applied_lower,
                    "applied_upper": b.applied_upper, "input_names": list(loop.input_names),
                    "note": "lower/upper bound the feed-forward u; applied_lower/applied_upper the applied input "
                            "u + feedback(X, x_ref), to hold for all t with the tube's probability 1 - delta; "
                            "+-inf where unbounded"})


def detail_attrs(c: Contraction) -> dict:
    """A contraction's records as ``/contraction`` attributes, in their order (:attr:`Contraction.records`).

    No record has a field named like one of :data:`CONTRACTION_FIELDS`, and no two records share a name
    (tests/test_contraction_file.py), so no attribute overwrites another.
    """
    return {name: value for record in c.records for name, value in record.items()}


def _write_contraction_and_tube(group: h5py.File, r: Result) -> None:
    """``/contraction`` and ``/tube``."""
    c, radius = r.contraction, r.tube
    con = group.create_group("contraction", track_order=True)  # the details read back in their order
    _set_attrs(con, {"rate": c.rate, "method": c.method, "certified": bool(c.certified), "kind": c.kind,
                     **detail_attrs(c)})
    con.create_dataset("metric", data=c.metric)
    tb = group.create_group("tube")
    if r.agents is not None:
        _write_agent_tube(tb, r)
        return
    tb.create_dataset("radius", data=r.radius)
    tb.create_dataset("erosion", data=r.erosion)
    if r.input_erosion is not None:
        tb.create_dataset("input_erosion", data=r.input_erosion)
    _set_attrs(tb, {"sigma": radius.sigma, "delta": radius.delta, "epsilon": radius.epsilon,
                    "window": radius.window, "n": radius.n, "T": radius.T, "rate": radius.c,
                    "branch": "c<0" if radius.c < 0 else "c>=0", "norm": "P-norm of /contraction/metric",
                    "erosion_scale": r.erosion_scale, "guarantee": r.tube_guarantee,
                    "split": "none", "bound": radius.bound, "bound_requested": radius.requested,
                    "bound_note": radius.note, "bound_statement": radius.statement(),
                    "theorem1_radius_T": float(radius.theorem1(radius.T))})
    _write_gaussian(tb, "gaussian", radius)


def _write_gaussian(tb: h5py.Group, name: str, radius: TubeRadius) -> None:
    """``/tube/<name>``: the Gaussian tube's parameters and step function (docs/theory.md §13), when computed."""
    g = radius.gaussian
    if g is None:
        return
    group = tb.create_group(name)
    _set_attrs(group, {"knots": np.asarray(g.knots, dtype=np.int64), "values": np.asarray(g.values, float),
                       "grid": g.grid, "split": g.split, "delta": g.delta, "T": g.T, "increment": g.increment,
                       "factor": g.factor,
                       "note": "r(t) = values[i] on [knots[i] h, knots[i+1] h), h = T/grid: Boole over grid intervals, "
                               "split*delta/grid per grid point (Chernoff or chi-square dominance of Sigma at the "
                               "segment's last grid point), (1-split)*delta/grid per increment (Doob or Levy: increment), "
                               "factor e^(c+ h) with c = mu_P(A_cl); docs/theory.md section 13"})


def _write_agent_tube(tb: h5py.Group, r: Result) -> None:
    """``/tube`` of per-agent tubes: one radius per agent, (k, N+1), and the agents' parameters as (k,) arrays."""
    a = r.agents
    tb.create_dataset("radius", data=r.radius)
    tb.create_dataset("erosion", data=r.erosion)
    tb.create_dataset("agent_of_state", data=a.agent_of_state())
    tb.create_dataset("agent_positions", data=np.asarray(a.positions, dtype=np.int64))
    if r.input_erosion is not None:
        tb.create_dataset("input_erosion", data=r.input_erosion)
    radii = a.radii
    per_agent = tb.create_group("agent_details")
    stored = [detail_attrs(c) for c in a.contractions]
    for key in sorted({k for d in stored for k in d}):
        values = [d.get(key) for d in stored]
        if any(v is None for v in values):
            raise ValueError(f"/tube/agent_details: the detail {key!r} is not given for every agent")
        per_agent.attrs[key] = (np.array(values, dtype=h5py.string_dtype()) if isinstance(values[0], str)
                                else np.stack([np.asarray(v) for v in values]))
    _set_attrs(tb, {"split": "agents", "agents": a.k, "delta": a.delta, "agent_delta": radii[0].delta,
                    "sigma": np.array([x.sigma for x in radii]), "n": np.array([x.n for x in radii], dtype=np.int64),
                    "rate": np.array([x.c for x in radii]), "epsilon": np.array([x.epsilon for x in radii]),
                    "window": np.array([x.window for x in radii]), "T": radii[0].T,
                    "branch": ["c<0" if x.c < 0 else "c>=0" for x in radii],
                    "bound": [x.bound for x in radii], "bound_requested": radii[0].requested,
                    "bound_statement": [x.statement() for x in radii],
                    "norm": "row a of radius: the P_a-norm of agent a's states (agent_of_state == a), P_a the block "
                            "of /contraction/metric on them",
                    "guarantee": r.tube_guarantee})
    for i, x in enumerate(radii):
        _write_gaussian(tb, f"gaussian_{i}", x)


def _write_sets(group: h5py.File, r: Result) -> None:
    """``/obstacles/<name>`` and ``/workspace``."""
    names = r.loop.state_names
    obs = group.create_group("obstacles", track_order=True)  # read back in the scenario's order
    for o in r.obstacles:
        og = obs.create_group(o.name)
        _set_attrs(og, {"shape": o.shape, "axes": np.asarray(o.axes, dtype=np.int64),
                        "axis_names": [names[i] for i in o.axes], "erosion_scale": _set_scale(r, o.name),
                        **o.attributes()})
    if r.workspace is not None:
        w = r.workspace
        wg = group.create_group("workspace")
        _set_attrs(wg, {"axes": np.asarray(w.axes, dtype=np.int64), "lower": w.lower, "upper": w.upper,
                        "axis_names": [names[i] for i in w.axes], "erosion_scale": _set_scale(r, "workspace")})


def _set_scale(r: Result, name: str) -> float | np.ndarray:
    """A set's ``erosion_scale``: its depth per unit radius, one per agent (k,) for per-agent tubes."""
    return r.agents.scales[name] if r.agents is not None else r.scales[name]


# -------------------------------------------------------------------- validation
def write_validation_group(f: h5py.File, outcome: Validation) -> None:
    """Write (or replace) the ``/validation`` group of an open result file."""
    if "validation" in f:
        del f["validation"]
    g = f.create_group("validation")
    c, e = outcome.collisions, outcome.tube_exits
    attrs = {
        "paths": outcome.paths, "seed": outcome.seed, "substeps": outcome.substeps, "sampler": outcome.sampler,
        "step": outcome.step, "chunk_size": outcome.chunk_size, "workers": outcome.workers,
        "scheduler": outcome.scheduler,
        "paths_note": outcome.paths_note,
        "collisions": c.count, "collision_rate": c.rate, "collision_cp_low": c.cp_low,
        "collision_cp_upper": c.cp_upper, "verdict": c.verdict,
        "tube_exits": e.count, "tube_exit_rate": e.rate, "tube_exit_cp_low": e.cp_low,
        "tube_exit_cp_upper": e.cp_upper, "tube_verdict": e.verdict,
        "cp_bounds": CP_BOUNDS_NOTE,
        "cost_mean": outcome.cost.mean, "cost_ci_low": outcome.cost.low, "cost_ci_high": outcome.cost.high,
        "cost_std": outcome.cost.std, "cost_deterministic": outcome.cost_deterministic,
        "cost_deterministic_fine": outcome.cost_deterministic_fine, "cost_gap_bound": outcome.cost_gap_bound,
        "cost_gap_rate": outcome.gap_rate, "delta": outcome.delta, "rate_certified": bool(outcome.rate_certified),
        "rate_method": outcome.rate_method, "tube_bound": outcome.tube_bound, "estimate_note": outcome.estimate_note,
        "sampler_note": EULER_NOTE if outcome.sampler == EULER_MARUYAMA else "exact in distribution on the grid",
        "replay_error": outcome.replay_error, "wall_time_s": outcome.wall_time_s,
        "screened_path_blocks": outcome.screened, "worker_peak_rss_mib": outcome.worker_peak_rss_mib,
        "between_grid_note": outcome.between_grid_note,
        "collision_bridge_estimate": outcome.collision_bridge,
        "collision_bridge_rate": outcome.collision_bridge / outcome.paths,
        "tube_exit_bridge_estimate": outcome.tube_exit_bridge,
        "tube_exit_bridge_rate": outcome.tube_exit_bridge / outcome.paths,
    }
    if outcome.agents:
        attrs.update({"agents": outcome.agents, "tube_exit_event": outcome.tube_exit_event})
    if outcome.applied is not None:
        a = outcome.applied
        attrs.update({
            "applied_lower": outcome.applied_lower, "applied_upper": outcome.applied_upper,
            "applied_violations": a.count, "applied_rate": a.rate, "applied_cp_low": a.cp_low,
            "applied_cp_upper": a.cp_upper, "applied_verdict": a.verdict,
        })
    for key, value in attrs.items():
        g.attrs[key] = value
    g.create_dataset("sample_t", data=outcome.sample_t)
    g.create_dataset("nominal_fine_x", data=outcome.nominal_fine_x)
    g.create_dataset("sample_paths", data=outcome.sample_paths.astype(np.float32),
                     compression="gzip", compression_opts=1, shuffle=True)
    g.create_dataset("path_costs_sample", data=outcome.path_costs_sample)
    g.create_dataset("running_cost_mean", data=outcome.running_cost_mean)
    g.create_dataset("running_cost_std", data=outcome.running_cost_std)
    g.create_dataset("running_cost_nominal", data=outcome.running_cost_nominal)
    g.create_dataset("first_collision_times", data=outcome.first_collision_times)
    g.create_dataset("terminal_deviation_mean", data=outcome.terminal_deviation_mean)
    g.create_dataset("terminal_deviation_cov", data=outcome.terminal_deviation_cov)
    for key, value in provenance(outcome.command_line).items():
        g.attrs[key] = value
    annotate(f)


def update_file(path: Path, writer: Callable[[h5py.File], None]) -> None:
    """Apply ``writer`` to a copy of an existing result file and rename it over the original."""
    with atomic_path(path, overwrite=True, copy_existing=True) as tmp:
        with h5py.File(tmp, "r+") as f:
            writer(f)


# -------------------------------------------------------------------------- read
def strings(value) -> tuple[str, ...]:
    """Strings from an attribute holding ``str`` or ``bytes`` values (as h5py reads them back)."""
    return tuple(v.decode() if isinstance(v, bytes) else str(v) for v in value)


def scalar(value):
    """An attribute as a plain Python value: ``bytes`` decoded, numpy scalars as Python scalars."""
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.generic):
        return value.item()
    return value
