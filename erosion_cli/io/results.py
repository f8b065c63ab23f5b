"""The result file (HDF5, layout version 1): written and read in one place.

The layout is documented in docs/result-file.md. Every write goes to a temporary file
in the destination folder that is renamed over the destination only when
complete, so an interrupted write leaves nothing half-written and an existing
file as it was.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import hashlib
import importlib.metadata
import os
import platform
import shutil
import stat
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator

import h5py
import numpy as np

from .. import __version__
from . import file_format
from . import file_lock
from ..simulate import stats
from ..tube.contraction import Contraction
from ..model.cost import CostModel
from ..errors import InputError, OutputExists
from ..model.expressions import ParseError
from ..geometry.sets import Box, Obstacle, PairSeparation, Polytope, Sphere, Workspace, every_set
from ..geometry.motion import Motion
from ..model.models import ClosedLoop, make_closed_loop
from ..ocp.clearance import DenseCheck
from ..display import html_table
from ..ocp.solver import Plan, SolverReport
from ..ocp.premises import PremiseCheck, Premises
from ..tube.agents import AgentTubes
from ..tube.gaussian import GaussianRadius
from ..tube.radius import TubeRadius, applied_input_scales
from ..simulate.montecarlo import EULER_MARUYAMA
from ..simulate.validation_data import CP_BOUNDS_NOTE, EULER_NOTE, Validation
from ..simulate.receding_data import RECEDING_ESTIMATE_NOTE, RecedingRuns

FORMAT = "erosion-result"
FORMAT_VERSION = 1

#: The attributes and dataset of ``/contraction`` that are not method details: a detail of the same name is refused.
CONTRACTION_FIELDS = ("rate", "method", "certified", "kind", "metric")

#: Distributions whose versions are stored with every write (those installed; cvxpy is a test extra).
RECORDED_PACKAGES = ("numpy", "scipy", "casadi", "h5py", "clarabel", "pydantic", "cvxpy")


# ------------------------------------------------------------------ atomic writes
def _plain_write_mode(path: Path) -> int:
    """The permission bits ``open(path, "w")`` would leave: the existing file's, or 0666 minus the umask."""
    if path.exists():
        return stat.S_IMODE(path.stat().st_mode)
    umask = os.umask(0)  # the only portable way to read the umask is to set it
    os.umask(umask)
    return 0o666 & ~umask


@contextlib.contextmanager
def atomic_path(path: Path, overwrite: bool, copy_existing: bool = False) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; rename it over ``path`` on success.

    The write lock of ``path`` (:func:`erosion_cli.io.file_lock.exclusive`) is
    held from the check of ``overwrite`` to the rename, so of two writers
    without ``overwrite`` exactly one writes; a copy of the destination is
    taken under it too, so an update never loses another one.

    The file gets the permissions a plain write would give it (an existing
    file's, or ``0666`` minus the umask), not the ``0600`` of a temporary file.

    Parameters
    ----------
    path : Path
        Destination.
    overwrite : bool
        Whether an existing destination may be replaced.
    copy_existing : bool
        Start the temporary file as a copy of the destination (to append to it).

    Raises
    ------
    OutputExists
        If ``path`` exists and neither ``overwrite`` nor ``copy_existing`` is set.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with file_lock.exclusive(path):  # from the check to the rename: a second writer sees the first one's file
        if path.exists() and not (overwrite or copy_existing):
            raise OutputExists(f"{path}: exists; pass --overwrite to replace it")
        fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        os.close(fd)
        tmp = Path(tmp_name)
        try:
            os.chmod(tmp, _plain_write_mode(path))
            if copy_existing:
                shutil.copyfile(path, tmp)
            yield tmp
            os.replace(tmp, path)
        finally:
            # On any exception (including KeyboardInterrupt) the destination is untouched.
            if tmp.exists():
                tmp.unlink()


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


def guarantee_text(rate_certified: bool, status: str) -> str:
    """What the stored plan is guaranteed to do, in the words of the result file's ``tube/guarantee``.

    Only a plan that converged and whose dense replay stays outside every
    inflated set carries the tube's guarantee; the guarantee is a certificate
    only when the contraction rate is.
    """
    if status != "solved":
        return "none: the plan is not a verified solution (status " + status + ")"
    return "certified" if rate_certified else "conditional on the contraction rate (not certified)"


def agent_guarantee(rate_certified: bool, status: str, agents: AgentTubes) -> str:
    """``tube/guarantee`` for per-agent tubes: :func:`guarantee_text` and the argument (docs/theory.md §12)."""
    base = guarantee_text(rate_certified, status)
    if status != "solved":
        return base
    return (f"{base}: {agents.k} per-agent tubes, agent a's deviation ||X_a - x_a||_{{P_a}} <= r_a(t) for all t with "
            f"probability >= 1 - delta/k = 1 - {agents.delta / agents.k:g} each; by Boole's inequality all hold "
            f"together with probability >= 1 - delta = 1 - {agents.delta:g}. On that event every set is cleared by "
            "the sum over the agents it reads of r_a(t) times the extent of agent a's unit P_a-ball in the set's "
            "coordinates (triangle inequality): an obstacle of agent a by d_a(t), and agents i and j, planned at "
            "least distance + d_i(t) + d_j(t) apart, stay at least distance apart")


@dataclass(frozen=True)
class InputBounds:
    """Bounds on the feed-forward and on the applied input, ±inf where unbounded.

    Attributes
    ----------
    lower, upper : ndarray, shape (p,)
        On the feed-forward ``u``.
    applied_lower, applied_upper : ndarray, shape (p,)
        On the applied input ``u + feedback(X, x_ref)``, to hold for all t with probability 1 − δ.
    """

    lower: np.ndarray
    upper: np.ndarray
    applied_lower: np.ndarray
    applied_upper: np.ndarray

    @classmethod
    def unbounded(cls, p: int) -> "InputBounds":
        """No bounds at all (files written before the bounds were stored)."""
        return cls(*(np.full(p, sign * np.inf) for sign in (-1, 1, -1, 1)))

    @property
    def applied_bounded(self) -> np.ndarray:
        """Indices of the inputs with a finite applied lower or upper limit."""
        return np.flatnonzero(np.isfinite(self.applied_lower) | np.isfinite(self.applied_upper))

    def applied_limits(self) -> tuple[np.ndarray, np.ndarray] | None:
        """``(applied_lower, applied_upper)``, or None when every applied limit is infinite."""
        if not (np.isfinite(self.applied_lower).any() or np.isfinite(self.applied_upper).any()):
            return None
        return self.applied_lower, self.applied_upper


@dataclass(repr=False)
class Result:
    """A solve's result: what ``erosion solve`` writes and ``load_result`` reads back.

    Everything needed to re-simulate the closed loop with the plan and to draw it,
    without the scenario.

    Attributes
    ----------
    name : str
    scenario_text : str
        The scenario's YAML text.
    status : {'solved', 'unverified', 'failed'}
        ``solved``: converged and clear on the dense replay; ``unverified``: converged but
        the replay enters an inflated set; ``failed``: no convergence, or shown infeasible.
    status_reason : str
        Why the status is not ``solved``; for a plan accepted at the solver's acceptable level, that it
        was (empty otherwise).
    loop : ClosedLoop
    plan : Plan
        Node times (s), states, held inputs and references.
    contraction : Contraction
        Rate, metric and how they were obtained.
    tube : TubeRadius or None
        The radius ``r_P(t)`` (callable) and its parameters; None for per-agent tubes (``agents``).
    scales : dict
        Erosion depth per unit radius of every set, by name (``'workspace'`` included); empty for
        per-agent tubes, whose scales are ``agents.scales``.
    erosion_scale : float
        The largest of them (the extent of the unit tube in all states without any set); NaN for
        per-agent tubes.
    obstacles : list of Obstacle
        Obstacles and pairwise separations.
    workspace : Workspace or None
    cost : CostModel
    inputs : InputBounds
    report : SolverReport
    dense : DenseCheck
    rk4_steps : int
    timings : dict
        Seconds per stage of the solve.
    diagnosis : tuple of str
        Why no verified plan was found (empty for a solved plan).
    validation : Validation or None
        The Monte-Carlo validation of the plan, once run (saved with the result as ``/validation``).
    path : Path or None
        The file it was read from or saved to.
    command_line : str
        The command that solved it (``"python api"`` from Python; ``"unknown"`` for a file that does not say).
    agents : AgentTubes or None
        One tube per agent (``tube.split: agents``); None for one joint tube.
    premises : Premises or None
        The premises of the guarantee re-checked on the plan after the solve (None when no solver ran,
        or for a file written before they were).
    """

    name: str
    scenario_text: str
    status: str
    status_reason: str
    loop: ClosedLoop
    plan: Plan
    contraction: Contraction
    tube: TubeRadius | None
    scales: dict[str, float]
    erosion_scale: float
    obstacles: list[Obstacle]
    workspace: Workspace | None
    cost: CostModel
    inputs: InputBounds
    report: SolverReport
    dense: DenseCheck
    rk4_steps: int
    timings: dict = field(default_factory=dict)
    diagnosis: tuple[str, ...] = ()
    validation: Validation | None = None
    path: Path | None = None
    command_line: str = "python api"
    agents: AgentTubes | None = None
    premises: Premises | None = None

    @property
    def radius(self) -> np.ndarray:
        """``r_P(t_k)`` at the nodes (N+1,); for per-agent tubes each agent's ``r_a(t_k)``, (k, N+1)."""
        if self.agents is not None:
            return self.agents.radius(self.plan.t)
        return np.asarray(self.tube(self.plan.t), float)

    @property
    def erosion(self) -> np.ndarray:
        """The largest erosion depth over the sets at the nodes (N+1,)."""
        if self.agents is not None:
            return np.max([self.agents.depth(st.name, self.plan.t) for st in self.sets], axis=0)
        return self.radius * self.erosion_scale

    @property
    def delta(self) -> float:
        """δ, the failure probability the tube (all the agents' tubes together) is designed for."""
        return self.agents.delta if self.agents is not None else self.tube.delta

    def depth(self, name: str, t: np.ndarray) -> np.ndarray:
        """Erosion depth of the set ``name`` at times t (s), (len t,)."""
        if self.agents is not None:
            return self.agents.depth(name, t)
        return self.scales[name] * np.asarray(self.tube(t), float)

    @property
    def input_erosion(self) -> np.ndarray | None:
        """The applied input's largest deviation on the tube's edge at the nodes (N+1, p); None for a nonlinear law
        without applied limits.

        The feedback's share of the applied input within the tube: a linear law
        ``u + K(X − x_ref)`` with ``‖X − x‖_P ≤ r_P`` moves input i by at most
        ``r_P · sqrt((K P⁻¹ Kᵀ)_ii)`` (docs/theory.md §6.1), which the plan keeps away from the applied limits;
        with per-agent tubes, ``Σ_a r_a · sqrt((K_a P_a⁻¹ K_aᵀ)_ii)`` over the agents' blocks ``K_a`` of K.
        A nonlinear law moves it by at most ``r_P · L_i``, ``L_i`` its gain in the metric over the region
        (``/contraction.law_gains``, §6.3; 0 for inputs without limits).
        """
        if not self.loop.is_linear:
            gains = self.contraction.details.get("law_gains")
            return None if gains is None else np.outer(self.radius, np.asarray(gains, float))
        K = self.loop.parameters.get("K")
        gain = np.asarray(K, float) if K is not None else np.zeros((self.loop.p, self.loop.n))
        if self.agents is not None:
            return self.agents.applied_deviation(gain, self.plan.t).T
        return np.outer(self.radius, applied_input_scales(gain, self.contraction.metric))

    def applied_shares(self) -> list[tuple[str, float, float]]:
        """Per input with an applied limit: its name, the feedback's largest deviation on the tube's edge, and
        that deviation as a share of the limits' half-range (NaN for a one-sided limit); empty without limits."""
        erosion = self.input_erosion
        if erosion is None:
            return []
        out = []
        for i in self.inputs.applied_bounded:
            half = (self.inputs.applied_upper[i] - self.inputs.applied_lower[i]) / 2
            deviation = float(erosion[:, i].max())
            out.append((self.loop.input_names[i], deviation, deviation / half if np.isfinite(half) else float("nan")))
        return out

    @property
    def objective(self) -> float:
        """J_d, the plan's deterministic cost."""
        return self.report.objective

    @property
    def sets(self) -> list:
        """Obstacles, separations and the workspace: every set the plan keeps clear of."""
        return every_set(self.obstacles, self.workspace)

    @property
    def guarantee(self) -> str:
        """What the plan is guaranteed to do (``tube/guarantee``): ``'certified'``, conditional on the rate, or none."""
        return guarantee_text(self.contraction.certified, self.status)

    def _summary(self) -> list[tuple[str, object]]:
        """The rows of :meth:`__repr__` and :meth:`_repr_html_`."""
        plan, c = self.plan, self.contraction
        rows = [("status", self.status + (f" ({self.status_reason})" if self.status_reason else "")),
                ("guarantee", self.guarantee), ("objective J_d", f"{self.objective:.6g}"),
                ("plan", f"{plan.t.size - 1} intervals over {plan.t[-1] - plan.t[0]:g} s, {self.loop.n} states "
                         f"({', '.join(self.loop.state_names)}), {self.loop.p} inputs"),
                ("contraction", f"c = {c.rate:.4g} 1/s, {c.kind}"),
                ("erosion", f"max {self.erosion.max():.4g} at delta = {self.delta:g}"),
                ("validation", "none (erosion_cli.simulate(result))" if self.validation is None
                 else self.validation.headline)]
        return rows + ([("file", str(self.path))] if self.path is not None else [])

    def __repr__(self) -> str:
        return f"Result({self.name!r}: " + "; ".join(f"{k} {v}" for k, v in self._summary()) + ")"

    def _repr_html_(self) -> str:
        return html_table(f"Result {self.name}", self._summary())

    def to_xarray(self):
        """The plan (and its validation, if any) as an :class:`xarray.Dataset` with labelled axes and units.

        Needs xarray (``pip install xarray``). Coordinates: ``t`` (node times, s), ``t_interval`` (start of
        each hold interval), ``state``, ``input`` (names) and, after a validation, ``t_fine`` and ``path``.
        Variables: ``x`` (t, state), ``u`` and ``x_ref`` (t_interval, ·), ``radius`` and ``erosion`` (t),
        ``K`` (input, state_j) for a linear law, ``metric`` (state, state_j); after a validation
        ``nominal_fine_x``, ``sample_paths`` and the running costs. Every variable has the ``description``
        and ``units`` of the result file; Monte-Carlo figures are labelled as estimates. The dataset
        holds numbers and strings only, so ``ds.to_netcdf(...)`` writes it.
        """
        import xarray as xr

        loop, plan = self.loop, self.plan
        context = file_format.Context(loop.model, loop.state_names, loop.input_names,
                                      file_format.set_axes_units(loop.model, loop.state_names,
                                                                 sorted({a for st in self.sets for a in st.axes})))

        def var(dims: tuple, data, path: str | None, description: str = "", units: str = ""):
            if path is not None:
                description, units = file_format.describe(path, context)
            return xr.Variable(dims, np.asarray(data), {"description": description, "units": units})

        radius_dims = ("agent", "t") if self.agents is not None else ("t",)
        data = {"x": var(("t", "state"), plan.x, "nominal/x"), "u": var(("t_interval", "input"), plan.u, "nominal/u"),
                "x_ref": var(("t_interval", "state"), plan.x_ref, "nominal/x_ref"),
                "radius": var(radius_dims, self.radius, "tube/radius"),
                "erosion": var(("t",), self.erosion, "tube/erosion"),
                "metric": var(("state", "state_j"), self.contraction.metric, "contraction/metric")}
        if "K" in loop.parameters:
            data["K"] = var(("input", "state_j"), np.asarray(loop.parameters["K"], float), "closed_loop/K")
        coords = {"t": var(("t",), plan.t, "nominal/t"), "t_interval": var(("t_interval",), plan.t[:-1],
                                                                           "nominal/t_interval"),
                  "state": list(loop.state_names), "state_j": list(loop.state_names), "input": list(loop.input_names)}
        attrs = {"name": self.name, "status": self.status, "guarantee": self.guarantee, "delta": self.delta,
                 "objective_J_d": self.objective, "contraction_rate": self.contraction.rate,
                 "contraction_kind": self.contraction.kind}
        v = self.validation
        if v is not None:
            coords["t_fine"] = var(("t_fine",), v.sample_t, "validation/sample_t")
            for name, dims in (("nominal_fine_x", ("t_fine", "state")), ("sample_paths", ("path", "t_fine", "state")),
                               ("running_cost_mean", ("t_fine",)), ("running_cost_std", ("t_fine",)),
                               ("running_cost_nominal", ("t_fine",))):
                data[name] = var(dims, getattr(v, name), f"validation/{name}")
            attrs.update({"validation": v.headline, "validation_kind": "Monte-Carlo estimate",
                          "validation_note": v.estimate_note})
        return xr.Dataset(data, coords=coords, attrs=attrs)

    def save(self, path: str | Path, overwrite: bool = False) -> "Result":
        """Write the result (and its validation, if any) to an HDF5 file atomically; sets and returns ``path``.

        Raises
        ------
        OutputExists
            If the file exists and ``overwrite`` is False.
        """
        path = Path(path)
        with atomic_path(path, overwrite) as tmp:
            with h5py.File(tmp, "w") as f:
                write_result(f, self)
                if self.validation is not None:
                    write_validation_group(f, self.validation)
        self.path = path
        return self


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
    model, states = _scalar(cl["model"]), _strings(cl["state_names"])
    axes = [int(a) for g in list(f["obstacles"].values()) + ([f["workspace"]] if "workspace" in f else [])
            for a in g.attrs["axes"]]
    return file_format.Context(model, states, _strings(cl["input_names"]),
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


def _read_premises(sv: h5py.Group) -> Premises | None:
    """The premises stored in ``/solver`` (None for a file without them)."""
    if "premise_reference" not in sv.attrs:
        return None
    a = sv.attrs
    names = _strings(a["premise_names"]) if "premise_names" in a else ()
    checks = tuple(PremiseCheck(key, float(m), where, float(t), bool(e)) for key, m, where, t, e in
                   zip(names, a.get("premise_margins", []), _strings(a.get("premise_where", [])),
                       a.get("premise_times", []), a.get("premise_estimate", [])))
    return Premises(checks, int(a["premise_substeps"]), float(a["premise_node_error"]),
                    float(a["premise_replay_error"]), _scalar(a["premise_reference"]))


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


def _detail_attrs(details: dict, reserved: tuple[str, ...], where: str) -> dict:
    """Contraction details as attributes; a detail named like a field of the group is a programming error.

    Raises
    ------
    ValueError
        For a detail key in ``reserved`` (it would overwrite that field in the file).
    """
    clash = sorted(set(details) & set(reserved))
    if clash:
        raise ValueError(f"{where}: the contraction details {clash} have the names of its fields {list(reserved)}; "
                         "a detail must not overwrite them")
    return details


def _write_contraction_and_tube(group: h5py.File, r: Result) -> None:
    """``/contraction`` and ``/tube``."""
    c, radius = r.contraction, r.tube
    con = group.create_group("contraction", track_order=True)  # the details read back in their order
    _set_attrs(con, {"rate": c.rate, "method": c.method, "certified": bool(c.certified), "kind": c.kind,
                     **_detail_attrs(c.details, CONTRACTION_FIELDS, "/contraction")})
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
                    "erosion_scale": r.erosion_scale, "guarantee": r.guarantee,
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


def _read_gaussian(group: h5py.Group | None) -> GaussianRadius | None:
    """The Gaussian tube of :func:`_write_gaussian` (None where absent)."""
    if group is None:
        return None
    return GaussianRadius(T=float(group.attrs["T"]), delta=float(group.attrs["delta"]), grid=int(group.attrs["grid"]),
                          split=float(group.attrs["split"]), knots=np.asarray(group.attrs["knots"], dtype=np.int64),
                          values=np.asarray(group.attrs["values"], float), increment=float(group.attrs["increment"]),
                          factor=float(group.attrs["factor"]))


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
    for key in sorted({k for c in a.contractions for k in c.details}):
        values = [c.details.get(key) for c in a.contractions]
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
                    "guarantee": agent_guarantee(r.contraction.certified, r.status, a)})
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
    a = {k: _scalar(v) for k, v in g.attrs.items()}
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


def update_file(path: Path, writer: Callable[[h5py.File], None]) -> None:
    """Apply ``writer`` to a copy of an existing result file and rename it over the original."""
    with atomic_path(path, overwrite=True, copy_existing=True) as tmp:
        with h5py.File(tmp, "r+") as f:
            writer(f)


# -------------------------------------------------------------------------- read
def _strings(value) -> tuple[str, ...]:
    return tuple(v.decode() if isinstance(v, bytes) else str(v) for v in value)


def _is_text_array(value) -> bool:
    """True for an attribute holding an array of strings (an expression model's formulas and names)."""
    return isinstance(value, np.ndarray) and value.dtype.kind in "OSU"


def _scalar(value):
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.generic):
        return value.item()
    return value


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
        fmt = _scalar(f.attrs.get("format"))
        if fmt != FORMAT:
            raise InputError(str(path), f"is not an erosion result file (attribute format = {fmt!r}, expected {FORMAT!r})")
        version = _scalar(f.attrs.get("format_version"))
        if version != FORMAT_VERSION:
            raise InputError(str(path), f"has layout version {version}, this erosion reads version {FORMAT_VERSION}")
        try:
            return _read(path, f)
        except KeyError as exc:
            raise InputError(str(path), f"is incomplete: {exc.args[0] if exc.args else exc}") from None


def _read(path: Path, f: h5py.File) -> Result:
    nominal, cl, con, tb, cg, sv = (f[k] for k in ("nominal", "closed_loop", "contraction", "tube", "cost", "solver"))
    state_names = _strings(cl.attrs["state_names"])
    input_names = _strings(cl.attrs["input_names"])
    params: dict = {k: _strings(v) if _is_text_array(v) else _scalar(v) for k, v in cl.attrs.items()
                    if k not in ("model", "feedback", "state_names", "input_names")}
    for key in ("A", "B", "K"):
        if key in cl:
            params[key] = cl[key][()]
    try:
        loop = make_closed_loop(_scalar(cl.attrs["model"]), _scalar(cl.attrs["feedback"]), state_names, input_names,
                                cl["noise"][()], params)
    except ParseError as exc:
        raise InputError(str(path), f"/closed_loop holds an expression that does not parse: {exc}") from None
    except ValueError as exc:
        raise InputError(str(path), f"/closed_loop cannot be rebuilt: {exc}") from None
    plan = Plan(nominal["t"][()], nominal["x"][()], nominal["u"][()], nominal["x_ref"][()])
    contraction = _read_contraction(path, con)
    split = _scalar(tb.attrs.get("split", "none")) == "agents"  # written within layout 1: absent means joint
    # The bound was added within layout 1: a file without it used Theorem 1.
    tube = None if split else TubeRadius(
        c=float(tb.attrs["rate"]), sigma=float(tb.attrs["sigma"]), n=int(tb.attrs["n"]), T=float(tb.attrs["T"]),
        delta=float(tb.attrs["delta"]), epsilon=float(tb.attrs["epsilon"]), window=float(tb.attrs["window"]),
        gaussian=_read_gaussian(tb.get("gaussian")), bound=_scalar(tb.attrs.get("bound", "theorem1")),
        requested=_scalar(tb.attrs.get("bound_requested", "theorem1")), note=_scalar(tb.attrs.get("bound_note", "")))
    obstacles: list[Obstacle] = []
    scales: dict[str, float] = {}
    for name, og in f["obstacles"].items():
        axes = tuple(int(a) for a in og.attrs["axes"])
        shape = _scalar(og.attrs["shape"])
        motion = Motion.from_attributes(dict(og.attrs))
        if shape == "sphere":
            obstacles.append(Sphere(name, axes, og.attrs["center"], float(og.attrs["radius"]), motion))
        elif shape == "box":
            obstacles.append(Box(name, axes, og.attrs["lower"], og.attrs["upper"], motion))
        elif shape == "separation":
            obstacles.append(PairSeparation(name, axes, float(og.attrs["distance"])))
        elif shape == "polytope":
            obstacles.append(Polytope(name, axes, og.attrs["G"], og.attrs["h"], motion))
        else:
            raise InputError(str(path), f"obstacle {name!r} has unknown shape {shape!r}")
        scales[name] = og.attrs["erosion_scale"]
    workspace = None
    if "workspace" in f:
        wg = f["workspace"]
        workspace = Workspace(tuple(int(a) for a in wg.attrs["axes"]), wg.attrs["lower"], wg.attrs["upper"])
        scales["workspace"] = wg.attrs["erosion_scale"]
    agents = _read_agent_tubes(tb, contraction, scales) if split else None
    scales = {} if split else {name: float(v) for name, v in scales.items()}
    cost = CostModel(guess=cg.attrs["guess"], input=cg.attrs["input"], reference=cg.attrs["reference"],
                     terminal=cg.attrs["terminal"], start=cg.attrs["start"], goal=cg.attrs["goal"],
                     T=float(cg.attrs["T"]), uses_reference=bool(cg.attrs["uses_reference"]))
    report = SolverReport(_scalar(sv.attrs["return_status"]), bool(sv.attrs["success"]), int(sv.attrs["iterations"]),
                          float(sv.attrs["solve_time_s"]), float(sv.attrs["objective"]), int(sv.attrs["solves"]),
                          # NLP size, transcription time, solver and attempts were added within layout 1: optional.
                          int(sv.attrs.get("variables", -1)), int(sv.attrs.get("constraints", -1)),
                          float(sv.attrs.get("transcription_s", np.nan)), _scalar(sv.attrs.get("solver", "ipopt")),
                          _strings(sv.attrs["attempts"]) if "attempts" in sv.attrs else (),
                          # The screened pairs' counts were added within layout 1: optional.
                          int(sv.attrs.get("pair_items", 0)), int(sv.attrs.get("pair_rows", 0)),
                          float(sv.attrs.get("pair_min_slack", np.inf)),
                          # How the plan was found was added within layout 1: optional.
                          _scalar(sv.attrs.get("decomposition", "joint")))
    dense = DenseCheck(int(sv.attrs["dense_substeps"]), float(sv.attrs["dense_min_clearance"]),
                       _scalar(sv.attrs["dense_worst"]), float(sv.attrs["dense_worst_time"]))
    return Result(
        name=_scalar(f.attrs.get("name", "")), scenario_text=_scalar(f["scenario"][()]),
        status=_scalar(f.attrs["status"]), status_reason=_scalar(f.attrs.get("status_reason", "")),
        loop=loop, plan=plan, contraction=contraction, tube=tube, scales=scales,
        erosion_scale=float("nan") if split else float(tb.attrs["erosion_scale"]), obstacles=obstacles,
        workspace=workspace, cost=cost,
        inputs=_read_inputs(path, f, loop.p), report=report, dense=dense, rk4_steps=int(sv.attrs["rk4_steps"]),
        diagnosis=_strings(sv.attrs["diagnosis"]) if "diagnosis" in sv.attrs else (),
        timings={k[5:]: float(v) for k, v in sv.attrs.items() if k.startswith("time_")},
        validation=(read_validation_group(path, f["validation"], _scalar(f.attrs.get("name", "")), loop.p)
                    if "validation" in f else None),
        path=path, command_line=str(_scalar(f.attrs.get("command_line", "unknown"))), agents=agents,
        premises=_read_premises(sv),
    )


def _read_contraction(path: Path, con: h5py.Group) -> Contraction:
    """``/contraction``: the fields of :data:`CONTRACTION_FIELDS` (``kind`` follows from the method), every other
    attribute a detail in the form :func:`erosion_cli.tube.contraction.detail_value` gives.

    Files written before ``certified_bound`` existed (interval rates of earlier versions) hold the certified
    bound in ``certified`` itself, over the boolean: that writer set the boolean True for every interval rate
    and made the rate that bound, so such a file reads as certified, with the number as ``certified_bound``
    (it must equal the rate). Any other non-boolean ``certified`` is refused.

    Raises
    ------
    InputError
        For a ``certified`` that is neither a boolean nor such an old interval bound.
    """
    rate, method = float(con.attrs["rate"]), _scalar(con.attrs["method"])
    details = {k: _strings(v) if _is_text_array(v) else _scalar(v) for k, v in con.attrs.items()
               if k not in CONTRACTION_FIELDS}
    flag = con.attrs["certified"]
    if isinstance(flag, (bool, np.bool_)):
        certified = bool(flag)
    elif (method == "interval" and isinstance(flag, (float, np.floating)) and float(flag) == rate
          and "certified_bound" not in details):
        certified, details["certified_bound"] = True, float(flag)
    else:
        raise InputError(str(path), f"must be a boolean, got {flag!r} (method {method!r}, rate {rate!r})",
                         field="/contraction.certified")
    return Contraction(rate, method, con["metric"][()], certified, details)


def _read_agent_tubes(tb: h5py.Group, joint: Contraction, scales: dict[str, np.ndarray]) -> AgentTubes:
    """Per-agent tubes from ``/tube`` (see :func:`_write_agent_tube`); each metric is its block of the joint one.

    Each agent's contraction details are ``/tube/agent_details`` (one array over the agents per detail;
    absent in files written before it, which read as no details)."""
    owner = np.asarray(tb["agent_of_state"][()], dtype=np.int64)
    k = int(tb.attrs["agents"])
    states = tuple(tuple(int(i) for i in np.flatnonzero(owner == a)) for a in range(k))
    arrays = {key: np.asarray(tb.attrs[key]).reshape(-1) for key in ("rate", "sigma", "n", "epsilon", "window")}
    T, level = float(tb.attrs["T"]), float(tb.attrs["agent_delta"])
    bounds = _strings(tb.attrs["bound"]) if "bound" in tb.attrs else ("theorem1",) * k
    radii = tuple(TubeRadius(c=float(arrays["rate"][a]), sigma=float(arrays["sigma"][a]), n=int(arrays["n"][a]), T=T,
                             delta=level, epsilon=float(arrays["epsilon"][a]), window=float(arrays["window"][a]),
                             gaussian=_read_gaussian(tb.get(f"gaussian_{a}")), bound=bounds[a],
                             requested=_scalar(tb.attrs.get("bound_requested", "theorem1")))
                  for a in range(k))
    stored = tb["agent_details"].attrs if "agent_details" in tb else {}
    details = [{key: _scalar(value[a]) if np.ndim(value[a]) == 0 else np.asarray(value[a])
                for key, value in stored.items()} for a in range(k)]
    contractions = tuple(Contraction(float(arrays["rate"][a]), joint.method, joint.metric[np.ix_(m, m)],
                                     joint.certified, details[a]) for a, m in enumerate(states))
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
