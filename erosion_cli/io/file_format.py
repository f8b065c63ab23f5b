"""What every dataset of the result file holds: its description and units, in one table.

:mod:`erosion_cli.io.results` writes these as the ``description`` and ``units``
attributes of each dataset (and ``columns`` where a dataset's last axis is the
states or the inputs), so that a file explains itself to h5py alone
(``scripts/list_datasets.py``).

Units of states and inputs come from the model: the built-in models declare
them (double integrator: positions in m, velocities in m/s, forces in N with
the mass in kg; unicycle: m, rad, m/s and rad/s); linear and expression models
declare none, and their datasets say ``model units`` rather than guess.
Matrices give the units of entry (i, j) in the notation ``[x_i]`` for the units
of state i and ``[w_j]`` for those of input j.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

#: What a quantity without declared units is said to be in.
MODEL_UNITS = "model units"


def state_units(model: str, names: Sequence[str]) -> list[str] | None:
    """The unit of each state of a built-in model, or None when the model declares none (linear, expression)."""
    if model == "double_integrator":
        return ["m" if name.startswith("p") else "m/s" for name in names]
    if model == "unicycle":
        return [{"px": "m", "py": "m", "theta": "rad"}[name] for name in names]
    return None


def input_units(model: str, names: Sequence[str]) -> list[str] | None:
    """The unit of each input of a built-in model, or None when the model declares none."""
    if model == "double_integrator":
        return ["N" for _ in names]
    if model == "unicycle":
        return [{"v": "m/s", "omega": "rad/s"}[name] for name in names]
    return None


def per_column(units: list[str] | None, names: Sequence[str]) -> str:
    """``"px m, py m, vx m/s"``, or ``"model units (px, py, vx)"`` when there are none."""
    if units is None:
        return f"{MODEL_UNITS} ({', '.join(names)}; the model declares none)"
    return ", ".join(f"{name} {unit}" for name, unit in zip(names, units))


@dataclass(frozen=True)
class Context:
    """What the units of a file's datasets depend on.

    Attributes
    ----------
    model : str
        ``/closed_loop.model``.
    state_names, input_names : tuple of str
    set_axes_units : tuple of str
        Units of the coordinates the obstacles, separations and workspace are stated in
        (one entry per axis used; empty when there are no sets).
    """

    model: str
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    set_axes_units: tuple[str, ...] = ()

    @property
    def x(self) -> str:
        """Units of a state-valued last axis."""
        return per_column(state_units(self.model, self.state_names), self.state_names)

    @property
    def w(self) -> str:
        """Units of an input-valued last axis."""
        return per_column(input_units(self.model, self.input_names), self.input_names)

    @property
    def sets(self) -> str:
        """Units of a depth or distance in the sets' coordinates."""
        found = sorted(set(self.set_axes_units))
        if len(found) == 1:
            return found[0]
        if not found:
            return f"{MODEL_UNITS} of the sets' coordinates"
        return "units of each set's coordinates (" + ", ".join(found) + ")"


def set_axes_units(model: str, state_names: Sequence[str], axes: Sequence[int]) -> tuple[str, ...]:
    """Units of the given state axes (``MODEL_UNITS`` for a model that declares none)."""
    units = state_units(model, state_names)
    return tuple(MODEL_UNITS if units is None else units[i] for i in axes)


COST = "cost units: the objective's weighted squares of state and input units, integrated over s"

#: dataset path -> (description, units: a string, or the name of a Context property in braces).
DATASETS: dict[str, tuple[str, str]] = {
    "scenario": ("the scenario's YAML text, as read", "none (text)"),
    "nominal/t": ("node times t_k of the plan, k = 0..N (dimension scale of the node axis)", "s"),
    "nominal/t_interval": ("start t_k of each hold interval [t_k, t_k+1), k = 0..N-1 (dimension scale of the "
                           "interval axis of u and x_ref)", "s"),
    "nominal/x": ("deterministic closed-loop state at the nodes (N+1, n), columns in state_names", "{x}"),
    "nominal/u": ("feed-forward input, held constant on [t_k, t_k+1) (N, p), columns in input_names", "{w}"),
    "nominal/x_ref": ("reference of the feedback law, held constant on [t_k, t_k+1) (N, n); zeros when the law "
                      "reads none", "{x}"),
    "closed_loop/noise": ("noise gain g of dX = f(X, u, x_ref) dt + g dW (n, m)", "entry (i, j): [x_i] / sqrt(s)"),
    "closed_loop/A": ("state matrix A of the model dx/dt = A x + B w (n, n)", "entry (i, j): [x_i] / ([x_j] s)"),
    "closed_loop/B": ("input matrix B of the model dx/dt = A x + B w (n, p)", "entry (i, j): [x_i] / ([w_j] s)"),
    "closed_loop/K": ("feedback gain K of the applied input w = u + K (x - x_ref) (p, n); stabilising gains "
                      "are negative", "entry (i, j): [w_i] / [x_j]"),
    "closed_loop/A_cl": ("closed-loop matrix A + B K of the deviation x - x_ref (n, n)",
                         "entry (i, j): [x_i] / ([x_j] s)"),
    "contraction/metric": ("contraction metric P (n, n), symmetric positive definite: ||v||_P = sqrt(v' P v)",
                           "entry (i, j): 1 / ([x_i] [x_j]), so that ||v||_P is a number"),
    "tube/radius": ("tube radius r_P(t_k) at the nodes (N+1,): bounds ||X_t - x_t||_P for all t with "
                    "probability 1 - delta (see /tube.guarantee for what is certified); with tube.split: agents "
                    "one row per agent (k, N+1), agent a's in the P_a-norm of its own states at level delta/k",
                    "1 (P-norm)"),
    "tube/agent_of_state": ("with tube.split: agents, the agent each state belongs to (n,)", "none (index)"),
    "tube/agent_positions": ("with tube.split: agents, the state indices of each agent's position (k, d)",
                             "none (index)"),
    "tube/erosion": ("largest erosion depth over the sets at the nodes (N+1,): r_P(t_k) times the largest "
                     "/obstacles/*.erosion_scale", "{sets}"),
    "tube/input_erosion": ("largest deviation of each applied input on the tube's edge, r_P(t_k) sqrt(k_i P^-1 "
                           "k_i') (N+1, p), columns in input_names", "{w}"),
    "validation/sample_t": ("times of the fine simulation grid (M,) (dimension scale of the fine time axis)", "s"),
    "validation/nominal_fine_x": ("the deterministic plan replayed on the fine grid (M, n)", "{x}"),
    "validation/sample_paths": ("a stored sample of the simulated stochastic paths (k, M, n), float32: "
                                "path, fine-grid time, state", "{x}"),
    "validation/path_costs_sample": ("stochastic cost J_s of each stored path (k,)", COST),
    "validation/running_cost_mean": ("Monte-Carlo ESTIMATE of the mean running cost at each fine-grid time (M,)",
                                     "cost units per s"),
    "validation/running_cost_std": ("Monte-Carlo ESTIMATE of the running cost's standard deviation at each "
                                    "fine-grid time (M,)", "cost units per s"),
    "validation/running_cost_nominal": ("running cost of the deterministic plan at each fine-grid time (M,)",
                                        "cost units per s"),
    "validation/first_collision_times": ("first grid time at which each colliding path touched a set, sorted (c,)",
                                         "s"),
    "validation/terminal_deviation_mean": ("Monte-Carlo ESTIMATE of E[X_T - x_T] (n,)", "{x}"),
    "validation/terminal_deviation_cov": ("Monte-Carlo ESTIMATE of Cov[X_T - x_T] (n, n)",
                                          "entry (i, j): [x_i] [x_j]"),
    "receding/t": ("node times of the closed-loop runs (N+1,) (erosion mpc)", "s"),
    "receding/plan_start": ("node at which each plan of a run starts (J,)", "none (index)"),
    "receding/executed_x": ("executed stochastic state of each run at the nodes (R, N+1, n)", "{x}"),
    "receding/plan_x": ("nominal states of each plan of each run (R, J, N+1, n), NaN before the plan's start and "
                        "for a replan that was not accepted", "{x}"),
    "receding/plan_u": ("held feed-forward input of each plan of each run (R, J, N, p), NaN as for plan_x", "{w}"),
    "receding/plan_x_ref": ("held reference of each plan of each run (R, J, N, n), NaN as for plan_x", "{x}"),
    "receding/accepted": ("whether each plan of each run was solved with a clear witness (R, J); a plan not "
                          "accepted leaves the previous one in force", "none (flag)"),
    "receding/solve_time_s": ("IPOPT wall time of each plan's solve (R, J); column 0 is the cold first plan",
                              "s"),
    "receding/iterations": ("IPOPT iterations of each plan's solve (R, J)", "none (count)"),
    "receding/collided": ("whether each run's executed path entered a set at a fine grid time (R,): a "
                          "Monte-Carlo ESTIMATE", "none (flag)"),
    "receding/tube_exit": ("whether each run left the tube of the plan it followed at a fine grid time (R,)",
                           "none (flag)"),
    "receding/cold_solve_time_s": ("IPOPT wall time of the same replans of the first run solved cold (straight-line "
                                   "start, default options), for the warm-start gain (c,)", "s"),
    "receding/solve_cpu_time_s": ("CPU time of the process in each plan's solve (R, J), which the machine's load "
                                  "hardly changes; column 0 NaN when the first plan took several solver calls", "s"),
    "receding/cold_solve_cpu_time_s": ("CPU time of the cold solves of cold_solve_time_s (c,)", "s"),
}


def describe(path: str, context: Context) -> tuple[str, str]:
    """``(description, units)`` of the dataset at ``path`` (without the leading slash).

    Raises
    ------
    KeyError
        For a dataset the table does not know (every written dataset must be in it).
    """
    description, units = DATASETS[path]
    if units.startswith("{"):
        units = getattr(context, units.strip("{}"))
    return description, units


#: The axes of each dataset, in order: a label, and the dimension scale attached to it (None: no scale).
#: A last axis labelled ``state`` or ``input`` also gets a ``columns`` attribute with the names.
AXES: dict[str, tuple[tuple[str, str | None], ...]] = {
    "nominal/x": (("t", "nominal/t"), ("state", None)),
    "nominal/u": (("t_interval", "nominal/t_interval"), ("input", None)),
    "nominal/x_ref": (("t_interval", "nominal/t_interval"), ("state", None)),
    "tube/radius": (("t", "nominal/t"),),
    "tube/erosion": (("t", "nominal/t"),),
    "tube/input_erosion": (("t", "nominal/t"), ("input", None)),
    "validation/nominal_fine_x": (("t_fine", "validation/sample_t"), ("state", None)),
    "validation/sample_paths": (("path", None), ("t_fine", "validation/sample_t"), ("state", None)),
    "validation/running_cost_mean": (("t_fine", "validation/sample_t"),),
    "validation/running_cost_std": (("t_fine", "validation/sample_t"),),
    "validation/running_cost_nominal": (("t_fine", "validation/sample_t"),),
    "validation/terminal_deviation_mean": (("state", None),),
}

#: The axes of the datasets that have one row per agent with ``tube.split: agents`` (they replace :data:`AXES`).
AGENT_AXES: dict[str, tuple[tuple[str, str | None], ...]] = {
    "tube/radius": (("agent", None), ("t", "nominal/t")),
    "tube/agent_of_state": (("state", None),),
    "tube/agent_positions": (("agent", None), ("position", None)),
}


def axes_of(name: str, ndim: int) -> tuple[tuple[str, str | None], ...] | None:
    """The axes of dataset ``name`` with ``ndim`` dimensions: its per-agent layout when that matches, else
    :data:`AXES`'s, else None (a dataset without labelled axes)."""
    agent = AGENT_AXES.get(name)
    if agent is not None and len(agent) == ndim:
        return agent
    joint = AXES.get(name)
    return joint if joint is not None and len(joint) == ndim else None


#: The datasets that are dimension scales, with their scale names.
SCALES = {"nominal/t": "t", "nominal/t_interval": "t_interval", "validation/sample_t": "t_fine"}
