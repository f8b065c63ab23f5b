"""The baseline of the solve benchmark: a straightforward stage-wise CasADi Opti/IPOPT script.

What a practitioner would write by hand (issue #15) for a scenario of the
double integrator (``linear`` or ``pd`` feedback) or the unicycle (its tracking
law): Opti variables per stage (x_k, u_k and the reference r_k), one RK4 step
per interval of the closed loop ``ẋ = f(x, u, r)`` with the running cost
integrated by Simpson's rule on the RK4 stages, the scenario's cost weights,
its terminal mode per component (``equality``, ``free``, or ``cost`` with the
terminal weight), its input bounds, its spheres inflated at each node by the depths given in a
file (``bench/run.py`` writes there the erosion of the tube ``erosion solve``
designed for the same scenario), IPOPT
from the straight line between start and goal with the scenario's ``solver.tol``
(1e-8) and ``solver.max_iter`` (3000), MUMPS with IPOPT's default ordering.

It leaves out, as issue #15 defines the baseline ("the three spheres, no box,
same N, same RK4, same cost"): boxes, polytopes, the workspace, applied-input
bounds, pairwise separations, the contraction region, the clearance between
nodes, the tube, the LMI, the dense check and the result file. It is an easier problem than
``erosion solve`` solves, timed by ``bench/run.py`` as a whole process
(interpreter start-up and imports included), as ``erosion solve`` is.

Run: ``python bench/baseline_ipopt.py SCENARIO DEPTHS``, DEPTHS a text file of N + 1 numbers
(nodes t_0 … t_N): the inflation of every sphere's radius, m.
Prints one JSON line: ``status``, ``success``, ``iterations``, ``objective``, ``ipopt_s``.
Exit code 2 for a model or feedback law the script does not express.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np
import yaml


def fail(message: str) -> None:
    """Print ``message`` on stderr and exit with code 2 (input the script does not take)."""
    print(message, file=sys.stderr)
    sys.exit(2)


def closed_loop(s: dict, where: str) -> tuple[list[str], int, object]:
    """State names, input count and ``f(x, u, r)`` (CasADi expressions) of the scenario's closed loop."""
    model, law = s["model"], s["feedback"]
    if model["type"] == "double_integrator" and law["type"] in ("linear", "pd"):
        a, mass = int(model.get("axes", 3)), float(model.get("mass", 1.0))
        letters = "xyz" if a <= 3 else None
        names = [f"{v}{letters[i] if letters else i + 1}" for v in "pv" for i in range(a)]
        K = (np.array(law["K"], float) if law["type"] == "linear"
             else np.hstack([law["kp"] * np.eye(a), law["kd"] * np.eye(a)]))
        A = np.block([[np.zeros((a, a)), np.eye(a)], [np.zeros((a, 2 * a))]])
        B = np.vstack([np.zeros((a, a)), np.eye(a) / mass])
        return names, a, lambda x, u, r: ca.mtimes(A, x) + ca.mtimes(B, u + ca.mtimes(K, x - r))
    if model["type"] == "unicycle" and law["type"] == "unicycle_tracking":
        kx, ky, kt = law["kx"], law["ky"], law["ktheta"]

        def f(x, u, r):
            c, sn = ca.cos(x[2]), ca.sin(x[2])
            ex, ey = r[0] - x[0], r[1] - x[1]
            v = u[0] + kx * (c * ex + sn * ey)
            return ca.vertcat(v * c, v * sn, u[1] + ky * (-sn * ex + c * ey) + kt * (r[2] - x[2]))
        return ["px", "py", "theta"], 2, f
    fail(f"{where}: the baseline expresses the double integrator (linear or pd feedback) and the unicycle "
             f"(unicycle_tracking), not model {model['type']!r} with feedback {law['type']!r}")


def per_component(value, size: int) -> np.ndarray:
    """A scalar weight or mode broadcast to ``size`` components, or the list as given."""
    return np.array(value if isinstance(value, list) else [value] * size)


def step_function(s: dict, f, names: list[str], p: int) -> tuple[ca.Function, dict]:
    """One RK4 step of the closed loop over ``h = T/N`` with its Simpson running cost, and the problem's data.

    Returns ``F(x, u, r, t) -> (x_next, q)`` and a dict of ``n``, ``N``, ``h``, the start and goal
    states, the terminal weights and modes and the input bounds.
    """
    n = len(names)
    T, N = float(s["horizon"]["T"]), int(s["horizon"]["intervals"])
    h = T / N
    x0, xg = np.array(s["start"], float), np.array(s["goal"]["state"], float)
    w = {"guess": 1.0, "input": 0.5, "reference": 1.0, "terminal": 10.0, **s.get("cost", {})}
    wg, wu, wr, wT = (per_component(w[k], m) for k, m in (("guess", n), ("input", p), ("reference", n),
                                                          ("terminal", n)))
    modes = per_component(s["goal"].get("terminal", "equality"), n)
    bounds = s.get("inputs", {})
    lower, upper = (per_component(bounds.get(k) or [None] * p, p) for k in ("lower", "upper"))

    x, u, r, t = ca.SX.sym("x", n), ca.SX.sym("u", p), ca.SX.sym("r", n), ca.SX.sym("t")
    ell = lambda x, t: (ca.dot(wg, (x - (x0 + t / T * (xg - x0))) ** 2) + ca.dot(wu, u ** 2)  # noqa: E731
                        + ca.dot(wr, (x - r) ** 2))
    k1 = f(x, u, r)
    k2 = f(x + h / 2 * k1, u, r)
    k3 = f(x + h / 2 * k2, u, r)
    k4 = f(x + h * k3, u, r)
    q = h / 6 * (ell(x, t) + 4 * ell(x + h / 2 * k1, t + h / 2) + ell(x + h * k3, t + h))
    F = ca.Function("F", [x, u, r, t], [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), q])
    data = {"n": n, "N": N, "h": h, "x0": x0, "xg": xg, "wT": wT, "modes": modes, "lower": lower, "upper": upper}
    return F, data


def build(s: dict, F: ca.Function, d: dict, p: int, names: list[str], depth: np.ndarray) -> tuple[ca.Opti, object]:
    """The stage-wise Opti problem: shooting, input bounds, inflated spheres, terminal mode; and its cost J."""
    n, N, h, x0, xg = d["n"], d["N"], d["h"], d["x0"], d["xg"]
    index = {name: i for i, name in enumerate(names)}
    spheres = [([index[a] for a in o["axes"]], np.array(o["center"], float), o["radius"])
               for o in s.get("obstacles", []) if o["shape"] == "sphere"]

    opti = ca.Opti()
    X = [opti.variable(n) for _ in range(N + 1)]
    U = [opti.variable(p) for _ in range(N)]
    R = [opti.variable(n) for _ in range(N)]
    J = 0
    opti.subject_to(X[0] == x0)
    for k in range(N):
        xn, qk = F(X[k], U[k], R[k], k * h)
        opti.subject_to(X[k + 1] == xn)
        J += qk
        for i in range(p):
            if d["lower"][i] is not None:
                opti.subject_to(U[k][i] >= d["lower"][i])
            if d["upper"][i] is not None:
                opti.subject_to(U[k][i] <= d["upper"][i])
        for axes, centre, radius in spheres:
            opti.subject_to(ca.sumsqr(X[k + 1][axes] - centre) >= (radius + depth[k + 1]) ** 2)
        opti.set_initial(X[k + 1], x0 + (k + 1) / N * (xg - x0))
        opti.set_initial(R[k], x0 + k / N * (xg - x0))
    for i, mode in enumerate(d["modes"]):
        if mode == "equality":
            opti.subject_to(X[N][i] == xg[i])
        elif mode == "cost":
            J += d["wT"][i] * (X[N][i] - xg[i]) ** 2
    opti.minimize(J)
    return opti, J


def main() -> None:
    """Read the scenario and the node depths, build the problem, time IPOPT and print one JSON line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", type=Path)
    parser.add_argument("depths", type=Path, help="N + 1 numbers: the sphere inflation at the nodes (m)")
    args = parser.parse_args()
    s = yaml.safe_load(args.scenario.read_text())
    names, p, f = closed_loop(s, str(args.scenario))
    N = int(s["horizon"]["intervals"])
    depth = np.loadtxt(args.depths, ndmin=1)
    if depth.shape != (N + 1,):
        fail(f"{args.depths}: expected {N + 1} depths (one per node), found the shape {depth.shape}")
    F, data = step_function(s, f, names, p)
    opti, J = build(s, F, data, p, names, depth)
    settings = s.get("solver", {})
    options = {"print_level": 0, "sb": "yes", "tol": settings.get("tol", 1e-8), "max_iter": settings.get("max_iter", 3000)}
    opti.solver("ipopt", {"print_time": False}, options)
    start = time.perf_counter()
    try:
        opti.solve()
    except RuntimeError:  # not converged: the stats and the last iterate are still there
        pass
    stats = opti.stats()
    print(json.dumps({"status": stats["return_status"], "success": bool(stats["success"]),
                      "iterations": int(stats["iter_count"]), "objective": float(opti.debug.value(J)),
                      "ipopt_s": time.perf_counter() - start}))

if __name__ == "__main__":
    main()
