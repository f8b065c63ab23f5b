"""The result of a solve (:class:`Result`), what its plan is guaranteed to do, and its input bounds.

No HDF5 here: :mod:`erosion_cli.io.hdf5_write` writes the result file (:meth:`Result.save`) and
:mod:`erosion_cli.io.hdf5_read` reads it (:func:`~erosion_cli.io.hdf5_read.load_result`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import file_format
from ..tube.contraction import Contraction
from ..model.cost import CostModel
from ..geometry.sets import Obstacle, Workspace, every_set
from ..model.models import ClosedLoop
from ..ocp.clearance import DenseCheck
from ..display import html_table
from ..ocp.solver import Plan, SolverReport
from ..ocp.premises import Premises
from ..tube.agents import AgentTubes
from ..tube.radius import TubeRadius, applied_input_scales
from ..simulate.validation_data import Validation
from .hdf5_write import save_result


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
            law = self.contraction.law
            return None if law is None else np.outer(self.radius, np.asarray(law.law_gains, float))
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

    @property
    def tube_guarantee(self) -> str:
        """The sentence stored as ``/tube.guarantee``: :attr:`guarantee`, with per-agent tubes their argument."""
        if self.agents is not None:
            return agent_guarantee(self.contraction.certified, self.status, self.agents)
        return self.guarantee

    def _summary(self) -> list[tuple[str, object]]:
        """The rows of :meth:`__repr__` and :meth:`_repr_html_`."""
        plan, c = self.plan, self.contraction
        rows = [("status", self.status + (f" ({self.status_reason})" if self.status_reason else "")),
                ("guarantee", self.guarantee), ("objective J_d", f"{self.objective:.6g}"),
                ("plan", f"{plan.t.size - 1} intervals over {plan.t[-1] - plan.t[0]:g} s, {self.loop.n} states "
                         f"({', '.join(self.loop.state_names)}), {self.loop.p} inputs"),
                ("contraction", f"c = {c.rate:.4g} 1/s, {c.kind}"),
                ("erosion", f"max {self.erosion.max():.4g} at delta = {self.delta:g}"),
                ("validation", "none (erosion_cli.validate(result))" if self.validation is None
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
        save_result(path, self, overwrite)
        self.path = path
        return self
