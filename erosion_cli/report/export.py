"""A plan a robot can run: ``erosion export`` writes the time base, the held inputs and references, the gain,
the nominal states and the tube radius of a result file as CSV, ``.npz`` or JSON.

The plan is executed by tracking: on ``[t_k, t_k+1)`` the controller applies
``w(t) = u_k + K (x(t) − x_ref_k)`` (for a linear law; the other laws are
written out in :func:`tracking_law`), with ``x(t)`` the measured state.
``x_ref`` is a decision variable of the optimiser, not the nominal state ``x``:
the nominal ``x`` is where the deterministic closed loop goes under ``u`` and
``x_ref`` (docs/cli.md, "Running the plan").
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..io import file_format
from ..errors import InputError
from .json_report import plain
from ..io.results import Result, atomic_path, load_result

#: The formats of :func:`export_plan`, by name.
FORMATS = ("csv", "npz", "json")

#: What the times are, in every format.
TIME_BASE = ("t: node times t_k in seconds from the start of the plan (t_0 = 0: the moment the robot leaves the "
             "scenario's start state), k = 0..N. u_k and x_ref_k are held constant on [t_k, t_k+1) (zero-order "
             "hold); x_k and the tube radius are values at t_k. In the CSV the row of t_N has u and x_ref = nan: "
             "the plan ends at t_N.")


def tracking_law(r: Result) -> str:
    """The feedback law the robot applies on ``[t_k, t_k+1)``, in words, with the names of its states and inputs."""
    loop = r.loop
    if loop.feedback == "none":
        return "w(t) = u_k (no feedback: the feed-forward input is applied as it is)"
    if "K" in loop.parameters:
        return ("w(t) = u_k + K (x(t) - x_ref_k) for t in [t_k, t_k+1), with x(t) the measured state; K is "
                "(inputs x states), stabilising gains are negative")
    if loop.feedback == "unicycle_tracking":
        p = loop.parameters
        return (f"with e = x_ref_k - x(t) (ex, ey, etheta): v = u_v + {p['kx']:g} (cos(theta) ex + sin(theta) ey), "
                f"omega = u_omega + {p['ky']:g} (-sin(theta) ex + cos(theta) ey) + {p['ktheta']:g} etheta, for t in "
                "[t_k, t_k+1) (the paper's tracking law)")
    laws = "; ".join(f"{name} = {law}" for name, law in zip(loop.input_names, loop.parameters["law"]))
    return (f"applied inputs {laws}, for t in [t_k, t_k+1), with the states measured, the inputs "
            f"{', '.join(loop.input_names)} the held u_k and ref_<state> the held x_ref_k")


def gain(r: Result) -> np.ndarray | None:
    """K (p, n) of a linear law, zeros without feedback; None for a nonlinear law (see :func:`tracking_law`)."""
    if "K" in r.loop.parameters:
        return np.asarray(r.loop.parameters["K"], float)
    if r.loop.feedback == "none":
        return np.zeros((r.loop.p, r.loop.n))
    return None


def plan_arrays(r: Result) -> dict[str, np.ndarray]:
    """The exported arrays.

    Returns
    -------
    dict
        ``t`` (N+1,) s; ``x`` (N+1, n) nominal states; ``radius`` (N+1,) tube radius ``r_P(t_k)``, bounding
        ``||X - x||_P`` (per-agent tubes: (k, N+1)); ``u`` (N, p) held feed-forward; ``x_ref`` (N, n) held
        reference; ``metric`` (n, n) P; ``K`` (p, n) when the law is linear.
    """
    out = {"t": r.plan.t, "x": r.plan.x, "radius": r.radius, "u": r.plan.u, "x_ref": r.plan.x_ref,
           "metric": r.contraction.metric}
    K = gain(r)
    if K is not None:
        out["K"] = K
    return out


def plan_facts(r: Result) -> dict:
    """The words stored next to the arrays: names, units, law, time base, status and what the tube means."""
    loop = r.loop
    units = file_format.Context(loop.model, loop.state_names, loop.input_names)
    radius = ("tube radius r_P(t_k): ||X_t - x_t||_P <= r_P(t) for all t with probability >= 1 - delta "
              f"(delta = {r.delta:g}, P = metric), guarantee: {r.guarantee}")
    if r.tube is not None:
        radius += f", bound: {r.tube.bound} ({r.tube.statement()})"
    if r.agents is not None:
        radius = f"one row per agent, each in its own metric at level delta/k; guarantee: {r.guarantee}"
    return {"format": "erosion-plan", "version": 1, "name": r.name, "status": r.status, "guarantee": r.guarantee,
            "time_base": TIME_BASE, "tracking_law": tracking_law(r), "feedback": loop.feedback,
            "state_names": list(loop.state_names), "input_names": list(loop.input_names),
            "state_units": units.x, "input_units": units.w, "radius_meaning": radius,
            "x_ref_note": "x_ref is the reference the feedback tracks, chosen by the optimiser; it differs from "
                          "the nominal x, which is where the deterministic closed loop goes under u and x_ref"}


def _csv_columns(r: Result) -> tuple[list[str], np.ndarray]:
    """Column names and the (N+1, columns) table of the CSV: t, x, radius, u, x_ref (nan on the last row)."""
    loop, plan = r.loop, r.plan
    held = np.full((plan.t.size, loop.p + loop.n), np.nan)
    held[:-1] = np.hstack([plan.u, plan.x_ref])
    radius = np.atleast_2d(r.radius)
    names = (["t"] + [f"x_{s}" for s in loop.state_names]
             + (["r_P"] if radius.shape[0] == 1 else [f"r_agent{a + 1}" for a in range(radius.shape[0])])
             + [f"u_{i}" for i in loop.input_names] + [f"x_ref_{s}" for s in loop.state_names])
    return names, np.column_stack([plan.t, plan.x, radius.T, held])


def _write_csv(r: Result, tmp: Path) -> None:
    names, table = _csv_columns(r)
    facts = plan_facts(r)
    header = [f"erosion plan {r.name}: status {r.status}; guarantee: {r.guarantee}",
              facts["time_base"], f"tracking law: {facts['tracking_law']}",
              f"states: {facts['state_units']}; inputs: {facts['input_units']}", facts["x_ref_note"],
              f"r_P: {facts['radius_meaning']}"]
    K = gain(r)
    if K is not None:
        header.append(f"K (rows {', '.join(r.loop.input_names)}; columns {', '.join(r.loop.state_names)}): "
                      f"{json.dumps(K.tolist())}")
    header.append(f"P (metric of r_P): {json.dumps(np.asarray(r.contraction.metric).tolist())}")
    header.append(",".join(names))
    np.savetxt(tmp, table, delimiter=",", fmt="%.17g", header="\n".join(header), comments="# ")


def _write_npz(r: Result, tmp: Path) -> None:
    facts = {key: np.asarray(value) for key, value in plan_facts(r).items()}  # strings, no pickled objects
    with open(tmp, "wb") as f:  # np.savez would add ".npz" to a name without it
        np.savez(f, **plan_arrays(r), **facts)


def _write_json(r: Result, tmp: Path) -> None:
    arrays = {k: np.asarray(v).tolist() for k, v in plan_arrays(r).items()}
    tmp.write_text(json.dumps(plain({**plan_facts(r), **arrays}), indent=1, allow_nan=False) + "\n",
                   encoding="utf-8")


def export_plan(source: str | Path, output: str | Path, fmt: str, overwrite: bool = False,
                force: bool = False) -> Path:
    """Write the plan of a result file as ``fmt`` to ``output``, atomically.

    Parameters
    ----------
    source : str or Path
        Result file written by ``erosion solve``.
    output : str or Path
        File to write.
    fmt : {'csv', 'npz', 'json'}
    overwrite : bool
        Replace an existing ``output``.
    force : bool
        Export a plan whose status is not ``'solved'`` (it carries no guarantee; the file says so).

    Raises
    ------
    InputError
        For an unknown format, an unreadable result file, or a plan that is not ``'solved'`` without ``force``.
    OutputExists
        If ``output`` exists and ``overwrite`` is False; nothing is written then.
    """
    if fmt not in FORMATS:
        raise InputError("--format", f"expected one of {', '.join(FORMATS)}, found {fmt!r}")
    r = load_result(source)
    if r.status != "solved" and not force:
        raise InputError(str(source), f"has status {r.status!r} ({r.status_reason or 'not a verified plan'}), so "
                                      "the plan carries no guarantee; pass --force to export it anyway")
    writer = {"csv": _write_csv, "npz": _write_npz, "json": _write_json}[fmt]
    with atomic_path(Path(output), overwrite) as tmp:
        writer(r, tmp)
    return Path(output)
