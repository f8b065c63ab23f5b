"""The result file (HDF5, layout version 1), read back: :func:`load_result` and ``/validation``.

Attributes and datasets added within layout 1 after its first files are optional here, each with the value
that older files meant; the rules are next to each read.
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np

from ..simulate import stats
from ..tube.contraction import Contraction
from ..tube.details import (METHOD_DETAILS, AlongPlanDetails, BoxSearchDetails, DeclaredDetails, LawGainDetails,
                            SynthesisDetails)
from ..model.cost import CostModel
from ..errors import InputError
from ..model.expressions import ParseError
from ..geometry.set_files import set_from_attributes
from ..geometry.sets import Obstacle, Workspace
from ..model.models import ClosedLoop, make_closed_loop
from ..ocp.clearance import DenseCheck
from ..ocp.solver import Plan, SolverReport
from ..ocp.premises import PremiseCheck, Premises
from ..tube.agents import AgentTubes
from ..tube.gaussian import GaussianRadius
from ..tube.radius import TubeRadius
from ..simulate.validation_data import Validation
from .hdf5_write import CONTRACTION_FIELDS, FORMAT, FORMAT_VERSION, scalar, strings
from .result import InputBounds, Result


def _is_text_array(value) -> bool:
    """True for an attribute holding an array of strings (an expression model's formulas and names)."""
    return isinstance(value, np.ndarray) and value.dtype.kind in "OSU"


def load_result(path: str | Path) -> Result:
    """Read a result file written by :meth:`Result.save`.

    Raises
    ------
    InputError
        If the file is missing, not HDF5, not an erosion result, of another
        layout version, or truncated (a required group or dataset is missing).
    """
    path = Path(path)
    if not path.exists():
        raise InputError(str(path), "no such file")
    if path.is_dir():
        raise InputError(str(path), "is a directory, expected an erosion result file (.h5)")
    try:
        f = h5py.File(path, "r")
    except OSError:
        raise InputError(str(path), "is not a readable HDF5 file (truncated or not HDF5)") from None
    with f:
        fmt = scalar(f.attrs.get("format"))
        if fmt != FORMAT:
            raise InputError(str(path), f"is not an erosion result file (attribute format = {fmt!r}, expected {FORMAT!r})")
        version = scalar(f.attrs.get("format_version"))
        if version != FORMAT_VERSION:
            raise InputError(str(path), f"has layout version {version}, this erosion reads version {FORMAT_VERSION}")
        try:
            return _read(path, f)
        except KeyError as exc:
            raise InputError(str(path), f"is incomplete: {exc.args[0] if exc.args else exc}") from None


def _read_loop(path: Path, cl: h5py.Group) -> ClosedLoop:
    """``/closed_loop``: the loop rebuilt from its model, feedback, names, noise and parameters.

    Raises
    ------
    InputError
        For an expression that does not parse, or parameters the model cannot be built from.
    """
    state_names, input_names = strings(cl.attrs["state_names"]), strings(cl.attrs["input_names"])
    params: dict = {k: strings(v) if _is_text_array(v) else scalar(v) for k, v in cl.attrs.items()
                    if k not in ("model", "feedback", "state_names", "input_names")}
    for key in ("A", "B", "K"):
        if key in cl:
            params[key] = cl[key][()]
    try:
        return make_closed_loop(scalar(cl.attrs["model"]), scalar(cl.attrs["feedback"]), state_names, input_names,
                                cl["noise"][()], params)
    except ParseError as exc:
        raise InputError(str(path), f"/closed_loop holds an expression that does not parse: {exc}") from None
    except ValueError as exc:
        raise InputError(str(path), f"/closed_loop cannot be rebuilt: {exc}") from None


def _read_tube(tb: h5py.Group) -> TubeRadius:
    """``/tube`` of one joint tube. The bound was added within layout 1: a file without it used Theorem 1."""
    return TubeRadius(
        c=float(tb.attrs["rate"]), sigma=float(tb.attrs["sigma"]), n=int(tb.attrs["n"]), T=float(tb.attrs["T"]),
        delta=float(tb.attrs["delta"]), epsilon=float(tb.attrs["epsilon"]), window=float(tb.attrs["window"]),
        gaussian=_read_gaussian(tb.get("gaussian")), bound=scalar(tb.attrs.get("bound", "theorem1")),
        requested=scalar(tb.attrs.get("bound_requested", "theorem1")), note=scalar(tb.attrs.get("bound_note", "")))


def _read_sets(path: Path, f: h5py.File) -> tuple[list[Obstacle], Workspace | None, dict]:
    """``/obstacles`` and ``/workspace``: the sets and each one's stored ``erosion_scale`` (as read), by name.

    Raises
    ------
    InputError
        For an obstacle of unknown shape.
    """
    obstacles: list[Obstacle] = []
    scales: dict = {}
    for name, og in f["obstacles"].items():
        axes = tuple(int(a) for a in og.attrs["axes"])
        try:
            obstacles.append(set_from_attributes(name, scalar(og.attrs["shape"]), axes, og.attrs))
        except ValueError as err:
            raise InputError(str(path), str(err)) from None
        scales[name] = og.attrs["erosion_scale"]
    workspace = None
    if "workspace" in f:
        wg = f["workspace"]
        workspace = Workspace(tuple(int(a) for a in wg.attrs["axes"]), wg.attrs["lower"], wg.attrs["upper"])
        scales["workspace"] = wg.attrs["erosion_scale"]
    return obstacles, workspace, scales


def _read_solver(sv: h5py.Group) -> tuple[SolverReport, DenseCheck]:
    """``/solver``: the solver's report and the dense check of the plan."""
    report = SolverReport(scalar(sv.attrs["return_status"]), bool(sv.attrs["success"]), int(sv.attrs["iterations"]),
                          float(sv.attrs["solve_time_s"]), float(sv.attrs["objective"]), int(sv.attrs["solves"]),
                          # NLP size, transcription time, solver and attempts were added within layout 1: optional.
                          int(sv.attrs.get("variables", -1)), int(sv.attrs.get("constraints", -1)),
                          float(sv.attrs.get("transcription_s", np.nan)), scalar(sv.attrs.get("solver", "ipopt")),
                          strings(sv.attrs["attempts"]) if "attempts" in sv.attrs else (),
                          # The screened pairs' counts were added within layout 1: optional.
                          int(sv.attrs.get("pair_items", 0)), int(sv.attrs.get("pair_rows", 0)),
                          float(sv.attrs.get("pair_min_slack", np.inf)),
                          # How the plan was found was added within layout 1: optional.
                          scalar(sv.attrs.get("decomposition", "joint")))
    dense = DenseCheck(int(sv.attrs["dense_substeps"]), float(sv.attrs["dense_min_clearance"]),
                       scalar(sv.attrs["dense_worst"]), float(sv.attrs["dense_worst_time"]))
    return report, dense


def _read(path: Path, f: h5py.File) -> Result:
    nominal, cl, con, tb, cg, sv = (f[k] for k in ("nominal", "closed_loop", "contraction", "tube", "cost", "solver"))
    loop = _read_loop(path, cl)
    plan = Plan(nominal["t"][()], nominal["x"][()], nominal["u"][()], nominal["x_ref"][()])
    contraction = _read_contraction(path, con)
    split = scalar(tb.attrs.get("split", "none")) == "agents"  # written within layout 1: absent means joint
    tube = None if split else _read_tube(tb)
    obstacles, workspace, scales = _read_sets(path, f)
    agents = _read_agent_tubes(tb, contraction, scales) if split else None
    scales = {} if split else {name: float(v) for name, v in scales.items()}
    cost = CostModel(guess=cg.attrs["guess"], input=cg.attrs["input"], reference=cg.attrs["reference"],
                     terminal=cg.attrs["terminal"], start=cg.attrs["start"], goal=cg.attrs["goal"],
                     T=float(cg.attrs["T"]), uses_reference=bool(cg.attrs["uses_reference"]))
    report, dense = _read_solver(sv)
    return Result(
        name=scalar(f.attrs.get("name", "")), scenario_text=scalar(f["scenario"][()]),
        status=scalar(f.attrs["status"]), status_reason=scalar(f.attrs.get("status_reason", "")),
        loop=loop, plan=plan, contraction=contraction, tube=tube, scales=scales,
        erosion_scale=float("nan") if split else float(tb.attrs["erosion_scale"]), obstacles=obstacles,
        workspace=workspace, cost=cost,
        inputs=_read_inputs(path, f, loop.p), report=report, dense=dense, rk4_steps=int(sv.attrs["rk4_steps"]),
        diagnosis=strings(sv.attrs["diagnosis"]) if "diagnosis" in sv.attrs else (),
        timings={k[5:]: float(v) for k, v in sv.attrs.items() if k.startswith("time_")},
        validation=(read_validation_group(path, f["validation"], scalar(f.attrs.get("name", "")), loop.p)
                    if "validation" in f else None),
        path=path, command_line=str(scalar(f.attrs.get("command_line", "unknown"))), agents=agents,
        premises=_read_premises(sv),
    )


def _read_contraction(path: Path, con: h5py.Group) -> Contraction:
    """``/contraction``: the fields of :data:`CONTRACTION_FIELDS` (``kind`` follows from the method), every other
    attribute a detail in the form :func:`erosion_cli.tube.details.detail_value` gives.

    Files written before ``certified_bound`` existed (interval rates of earlier versions) hold the certified
    bound in ``certified`` itself, over the boolean: that writer set the boolean True for every interval rate
    and made the rate that bound, so such a file reads as certified, with the number as ``certified_bound``
    (it must equal the rate). Any other non-boolean ``certified`` is refused.

    Raises
    ------
    InputError
        For a ``certified`` that is neither a boolean nor such an old interval bound.
    """
    rate, method = float(con.attrs["rate"]), scalar(con.attrs["method"])
    stored = {k: strings(v) if _is_text_array(v) else scalar(v) for k, v in con.attrs.items()
              if k not in CONTRACTION_FIELDS}
    flag = con.attrs["certified"]
    if isinstance(flag, (bool, np.bool_)):
        certified = bool(flag)
    elif (method == "interval" and isinstance(flag, (float, np.floating)) and float(flag) == rate
          and "certified_bound" not in stored):
        certified, stored["certified_bound"] = True, float(flag)
    else:
        raise InputError(str(path), f"must be a boolean, got {flag!r} (method {method!r}, rate {rate!r})",
                         field="/contraction.certified")
    return contraction_of(rate, method, con["metric"][()], certified, stored)


def contraction_of(rate: float, method: str, metric: np.ndarray, certified: bool, stored: dict) -> Contraction:
    """A contraction from its fields and its other attributes ``stored`` (name → value as read), split into records.

    The method's record (:data:`erosion_cli.tube.details.METHOD_DETAILS`; an LMI rate with ``synthesized`` a
    :class:`~erosion_cli.tube.details.SynthesisDetails`) takes the attributes named like its fields, and so do
    the later stages' records, each set only when one of its attributes is stored. A field a file does not hold
    (files of layout 1 written before it) is None; an attribute that no record names is not read.
    """
    kind = SynthesisDetails if method == "lmi" and "synthesized" in stored else METHOD_DETAILS.get(method,
                                                                                                    DeclaredDetails)
    return Contraction(rate, method, metric, certified, kind.from_items(stored) or kind(),
                       box=BoxSearchDetails.from_items(stored), law=LawGainDetails.from_items(stored),
                       plan=AlongPlanDetails.from_items(stored))


def _read_agent_tubes(tb: h5py.Group, joint: Contraction, scales: dict[str, np.ndarray]) -> AgentTubes:
    """Per-agent tubes from ``/tube`` (see :func:`_write_agent_tube`); each metric is its block of the joint one.

    Each agent's contraction details are ``/tube/agent_details`` (one array over the agents per detail;
    absent in files written before it, which read as no details)."""
    owner = np.asarray(tb["agent_of_state"][()], dtype=np.int64)
    k = int(tb.attrs["agents"])
    states = tuple(tuple(int(i) for i in np.flatnonzero(owner == a)) for a in range(k))
    arrays = {key: np.asarray(tb.attrs[key]).reshape(-1) for key in ("rate", "sigma", "n", "epsilon", "window")}
    T, level = float(tb.attrs["T"]), float(tb.attrs["agent_delta"])
    bounds = strings(tb.attrs["bound"]) if "bound" in tb.attrs else ("theorem1",) * k
    radii = tuple(TubeRadius(c=float(arrays["rate"][a]), sigma=float(arrays["sigma"][a]), n=int(arrays["n"][a]), T=T,
                             delta=level, epsilon=float(arrays["epsilon"][a]), window=float(arrays["window"][a]),
                             gaussian=_read_gaussian(tb.get(f"gaussian_{a}")), bound=bounds[a],
                             requested=scalar(tb.attrs.get("bound_requested", "theorem1")))
                  for a in range(k))
    stored = tb["agent_details"].attrs if "agent_details" in tb else {}
    per_agent = [{key: scalar(value[a]) if np.ndim(value[a]) == 0 else np.asarray(value[a])
                  for key, value in stored.items()} for a in range(k)]
    contractions = tuple(contraction_of(float(arrays["rate"][a]), joint.method, joint.metric[np.ix_(m, m)],
                                        joint.certified, per_agent[a]) for a, m in enumerate(states))
    positions = tuple(tuple(int(i) for i in row) for row in tb["agent_positions"][()])
    return AgentTubes(states, contractions, radii, {name: np.asarray(v, float).reshape(k) for name, v in scales.items()},
                      float(tb.attrs["delta"]), positions)


def _read_inputs(path: Path, f: h5py.File, p: int) -> InputBounds:
    """``/inputs`` (added within layout 1: absent in older files, which had no applied limits).

    Raises
    ------
    InputError
        For bounds that are not p numbers each, or a lower applied limit above an upper one.
    """
    group = f.get("inputs")
    if group is None:
        return InputBounds.unbounded(p)
    values = []
    for key, fill in (("lower", -np.inf), ("upper", np.inf), ("applied_lower", -np.inf), ("applied_upper", np.inf)):
        if key not in group.attrs:
            values.append(np.full(p, fill))
            continue
        value = np.asarray(group.attrs[key], dtype=float).reshape(-1)
        if value.shape != (p,) or np.isnan(value).any():
            raise InputError(str(path), f"must hold {p} numbers (one per input, +-inf where unbounded), "
                                        f"got {group.attrs[key]!r}", field=f"/inputs.{key}")
        values.append(value)
    bounds = InputBounds(*values)
    if np.any(bounds.applied_lower > bounds.applied_upper):
        raise InputError(str(path), f"lower limits {bounds.applied_lower.tolist()} exceed the upper limits "
                                    f"{bounds.applied_upper.tolist()}", field="/inputs.applied_lower")
    return bounds


def _read_premises(sv: h5py.Group) -> Premises | None:
    """The premises stored in ``/solver`` (None for a file without them)."""
    if "premise_reference" not in sv.attrs:
        return None
    a = sv.attrs
    names = strings(a["premise_names"]) if "premise_names" in a else ()
    checks = tuple(PremiseCheck(key, float(m), where, float(t), bool(e)) for key, m, where, t, e in
                   zip(names, a.get("premise_margins", []), strings(a.get("premise_where", [])),
                       a.get("premise_times", []), a.get("premise_estimate", [])))
    return Premises(checks, int(a["premise_substeps"]), float(a["premise_node_error"]),
                    float(a["premise_replay_error"]), scalar(a["premise_reference"]))


def _read_gaussian(group: h5py.Group | None) -> GaussianRadius | None:
    """The Gaussian tube of :func:`_write_gaussian` (None where absent)."""
    if group is None:
        return None
    return GaussianRadius(T=float(group.attrs["T"]), delta=float(group.attrs["delta"]), grid=int(group.attrs["grid"]),
                          split=float(group.attrs["split"]), knots=np.asarray(group.attrs["knots"], dtype=np.int64),
                          values=np.asarray(group.attrs["values"], float), increment=float(group.attrs["increment"]),
                          factor=float(group.attrs["factor"]))


_VALIDATION_DATASETS = ("sample_t", "nominal_fine_x", "sample_paths", "path_costs_sample", "running_cost_mean",
             "running_cost_std", "running_cost_nominal", "first_collision_times", "terminal_deviation_mean",
             "terminal_deviation_cov")


#: The verdict files written before 'confirmed' replaced it (a Monte-Carlo verdict is not a certificate).
_FORMER_CONFIRMED = "certified"


def _summary(a: dict, count: str, prefix: str, verdict: str, paths: int) -> stats.BinomialSummary:
    found = str(a[verdict])
    return stats.BinomialSummary(int(a[count]), paths, float(a[f"{prefix}_rate"]), float(a[f"{prefix}_cp_low"]),
                                 float(a[f"{prefix}_cp_upper"]),
                                 stats.CONFIRMED if found == _FORMER_CONFIRMED else found)


def read_validation_group(path: Path, g: h5py.Group, name: str, p: int) -> Validation:
    """Read a ``/validation`` group written by :func:`write_validation_group`.

    ``name`` is the result's name and ``p`` its number of inputs (the shape of
    the applied-input limits when the group has none).

    Attributes added within layout 1 after its first files (the Brownian-bridge
    estimates, the screening and memory figures, the applied-input counts, the
    command line) are optional: NaN, 0, absent or ``"unknown"`` when missing.

    Raises
    ------
    KeyError
        For a missing attribute or dataset that every validation has (the caller reports the file as incomplete).
    """
    a = {k: scalar(v) for k, v in g.attrs.items()}
    paths = int(a["paths"])
    data = {k: np.asarray(g[k][()], dtype=float) for k in _VALIDATION_DATASETS if k in g}
    missing = [k for k in _VALIDATION_DATASETS if k not in data and not k.startswith("terminal_")]
    if missing:
        raise KeyError(f"/validation/{missing[0]}")
    n = data["nominal_fine_x"].shape[-1]
    applied = _summary(a, "applied_violations", "applied", "applied_verdict", paths) \
        if "applied_violations" in a else None
    unbounded = np.full(p, np.inf)
    return Validation(
        path=path, name=name, paths=paths, seed=int(a["seed"]), workers=int(a["workers"]),
        substeps=int(a["substeps"]), chunk_size=int(a["chunk_size"]), scheduler=str(a.get("scheduler", "none")),
        paths_note=str(a.get("paths_note", "")), sampler=str(a["sampler"]), step=float(a["step"]),
        delta=float(a["delta"]), rate_certified=bool(a["rate_certified"]), rate_method=str(a["rate_method"]),
        tube_bound=str(a.get("tube_bound", "theorem1")),  # added within layout 1
        collisions=_summary(a, "collisions", "collision", "verdict", paths),
        tube_exits=_summary(a, "tube_exits", "tube_exit", "tube_verdict", paths),
        first_collision_times=data["first_collision_times"],
        cost=stats.MeanEstimate(float(a["cost_mean"]), float(a["cost_ci_low"]), float(a["cost_ci_high"]),
                                float(a["cost_std"]), paths),
        cost_deterministic=float(a["cost_deterministic"]), cost_deterministic_fine=float(a["cost_deterministic_fine"]),
        cost_gap_bound=float(a["cost_gap_bound"]), gap_rate=float(a["cost_gap_rate"]),
        sample_t=data["sample_t"], nominal_fine_x=data["nominal_fine_x"], sample_paths=data["sample_paths"],
        path_costs_sample=data["path_costs_sample"], running_cost_mean=data["running_cost_mean"],
        running_cost_std=data["running_cost_std"], running_cost_nominal=data["running_cost_nominal"],
        terminal_deviation_mean=data.get("terminal_deviation_mean", np.full(n, np.nan)),
        terminal_deviation_cov=data.get("terminal_deviation_cov", np.full((n, n), np.nan)),
        replay_error=float(a.get("replay_error", np.nan)), screened=int(a.get("screened_path_blocks", 0)),
        applied=applied,
        applied_lower=np.asarray(a.get("applied_lower", -unbounded), float),
        applied_upper=np.asarray(a.get("applied_upper", unbounded), float),
        collision_bridge=float(a.get("collision_bridge_estimate", np.nan)),
        tube_exit_bridge=float(a.get("tube_exit_bridge_estimate", np.nan)),
        worker_peak_rss_mib=float(a.get("worker_peak_rss_mib", np.nan)), wall_time_s=float(a.get("wall_time_s", np.nan)),
        command_line=str(a.get("command_line", "unknown")),
        agents=int(a.get("agents", 0)),
    )
