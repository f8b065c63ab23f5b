"""Generated nonlinear scenarios: how many yield a plan with ``reference_error: auto`` against the old fixed box?

Each case starts from a template of ``erosion init`` (the unicycle, or the kinematic
bicycle written as expressions) with random gains, noise, horizon and, for the
bicycle, wheelbase; two cases rebuild the examples of issue 20 from the templates
(the unicycle with gains (0.8, 0.7, 1.1) on a 5 s horizon; the bicycle with
L = 0.4 and gains (0.4, 0.8, 1.8)). Each case is solved twice:

- ``fixed``: the tracking-error box the templates had before ``auto`` (±0.6 for the
  unicycle, ±0.5 for the bicycle). When the solve fails because the box is too small
  for the tube, the box is widened as a user would, to 1.25 times the largest
  half-width the message names, and solved again, up to ``--edits`` times. Other
  failures end the case: widening the box does not cure them.
- ``auto``: ``reference_error: auto``, solved once.

The figures count edits of the box only (a user may also change gains, noise or
horizon, which this does not model). ``along_plan`` is 0 in both runs, so the table
shows what the box alone does; ``max_boxes`` is lowered to 20 000 for speed (each
bound is still a proof, possibly looser, and both runs share it).

Run: ``python bench/auto_box_corpus.py [--cases N] [--seed S] [--edits E]``.
"""

from __future__ import annotations

import argparse
import copy
import re
import time
from pathlib import Path

import numpy as np
import yaml

from erosion_cli.errors import ErosionError
from erosion_cli.scenario.schema import parse_scenario
from erosion_cli.pipeline.solving import run_solve

TEMPLATES = Path(__file__).resolve().parents[1] / "erosion_cli" / "scenario" / "templates"
#: The tracking-error half-width the templates declared before ``reference_error: auto``.
FIXED = {"unicycle": 0.6, "bicycle": 0.5}
#: The widening a user applies to the extent the "too small" message names.
WIDEN = 1.25
#: The room a too-small box needs, per component: "needs 2 x (tube + bow between nodes) = W" (a full width).
TOO_SMALL = re.compile(r"needs 2 x \([^)]*\) = ([0-9.eE+-]+)")


def _base(kind: str) -> dict:
    name = "unicycle.yaml" if kind == "unicycle" else "expression.yaml"
    data = yaml.safe_load((TEMPLATES / name).read_text())
    data["tube"]["rate"].update(along_plan=0, max_boxes=20_000)
    return data


def _horizon(data: dict, T: float) -> None:
    data["horizon"] = {"T": round(T, 2), "intervals": int(round(20 * T))}


def issue_cases() -> list[tuple[str, str, dict]]:
    """The two examples of issue 20's Why, rebuilt from the templates."""
    uni = _base("unicycle")
    uni["feedback"].update(kx=0.8, ky=0.7, ktheta=1.1)
    _horizon(uni, 5.0)
    car = _base("bicycle")
    car["model"]["parameters"] = {"L": 0.4}
    car["feedback"]["parameters"] = {"kx": 0.4, "ky": 0.8, "ktheta": 1.8}
    return [("issue unicycle (0.8, 0.7, 1.1), T 5", "unicycle", uni),
            ("issue bicycle L 0.4 (0.4, 0.8, 1.8)", "bicycle", car)]


def random_case(rng: np.random.Generator, index: int) -> tuple[str, str, dict]:
    """A template with random gains, noise and horizon (and wheelbase for the bicycle)."""
    kind = "unicycle" if index % 2 == 0 else "bicycle"
    data = _base(kind)
    T = float(rng.uniform(2.0, 4.0) if kind == "unicycle" else rng.uniform(3.0, 5.0))
    g = float(rng.uniform(0.01, 0.04) if kind == "unicycle" else rng.uniform(0.01, 0.03))
    data["noise"] = {"g": round(g, 3)}
    _horizon(data, T)
    if kind == "unicycle":
        k = (round(float(rng.uniform(0.4, 1.2)), 2), round(float(rng.uniform(0.4, 1.2)), 2),
             round(float(rng.uniform(0.6, 1.6)), 2))
        data["feedback"].update(kx=k[0], ky=k[1], ktheta=k[2])
        label = f"unicycle k {k}, g {g:.3f}, T {T:.1f}"
    else:
        L = round(float(rng.uniform(0.3, 0.6)), 2)
        k = (round(float(rng.uniform(0.2, 0.6)), 2), round(float(rng.uniform(0.5, 1.5)), 2),
             round(float(rng.uniform(1.0, 2.5)), 2))
        data["model"]["parameters"] = {"L": L}
        data["feedback"]["parameters"] = {"kx": k[0], "ky": k[1], "ktheta": k[2]}
        label = f"bicycle L {L}, k {k}, g {g:.3f}, T {T:.1f}"
    return label, kind, data


def attempt(data: dict, name: str) -> dict:
    """Solve once: the outcome, the rate, the erosion, J_d, seconds, and the extent a too-small message names."""
    start = time.perf_counter()
    try:
        r = run_solve(parse_scenario(yaml.safe_dump(data, sort_keys=False), name))
    except ErosionError as exc:  # check_endpoints and the region's check refuse a too-small box before any solve
        return {"outcome": "input error", "cause": _short(str(exc)), "seconds": time.perf_counter() - start,
                "needed": _needed([str(exc)])}
    out = {"outcome": r.status, "rate": r.contraction.rate, "seconds": time.perf_counter() - start,
           "cause": _short(r.diagnosis[0]) if r.diagnosis else ""}
    if r.status == "solved":
        out.update(erosion=float(r.erosion.max()), J=float(r.objective),
                   box=r.contraction.details.get("error_box_half_width"))
    out["needed"] = _needed(r.diagnosis)
    return out


def _needed(messages) -> float | None:
    """The largest half-width a "region is too small" message asks of the tracking-error box, or None."""
    widths = [float(v) for text in messages for line in text.splitlines()
              if "region is too small" in line and "reference_error" in line for v in TOO_SMALL.findall(line)]
    return max(widths) / 2 if widths else None


def fixed_box(data: dict, kind: str, name: str, edits: int) -> tuple[dict, int]:
    """Solve with the old box, widening it after each too-small failure: the last outcome and the edits made."""
    half = FIXED[kind]
    for k in range(edits + 1):
        trial = copy.deepcopy(data)
        trial["tube"]["rate"]["region"]["reference_error"] = {"lower": [-half] * 3, "upper": [half] * 3}
        out = attempt(trial, name)
        out["half"] = half
        if out["outcome"] == "solved" or out["needed"] is None or k == edits:
            return out, k
        half = round(WIDEN * out["needed"], 3)
    raise AssertionError("unreachable")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--cases", type=int, default=8, help="random cases besides the issue's two")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--edits", type=int, default=4)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    cases = issue_cases() + [random_case(rng, i) for i in range(args.cases)]
    print("| case | fixed: first run | fixed: edits -> outcome (box) | auto: outcome | auto box | "
          "rate fixed / auto | erosion fixed / auto | J_d fixed / auto | s fixed / auto |")
    print("|---|---|---|---|---|---|---|---|---|")
    first_fixed = first_auto = plans_fixed = edits_used = edits_saved = 0
    for i, (label, kind, data) in enumerate(cases):
        name = f"case_{i}"
        first = attempt(_with_box(data, FIXED[kind]), name)
        if first["outcome"] == "solved" or first["needed"] is None:
            fixed, edits = first, 0
            fixed["half"] = FIXED[kind]
        else:
            fixed, edits = fixed_box(data, kind, name, args.edits)
            fixed["seconds"] += first["seconds"]
        auto = attempt(_with_box(data, "auto"), name)
        first_fixed += first["outcome"] == "solved"
        first_auto += auto["outcome"] == "solved"
        plans_fixed += fixed["outcome"] == "solved"
        edits_used += edits if fixed["outcome"] == "solved" else 0
        edits_saved += edits if fixed["outcome"] == "solved" and auto["outcome"] == "solved" else 0
        box = auto.get("box")
        print(f"| {label} | {first['outcome']}{': ' + first['cause'] if first['cause'] else ''} | "
              f"{edits} -> {fixed['outcome']} (±{fixed['half']:g}) | {auto['outcome']}"
              f"{': ' + auto['cause'] if auto['cause'] else ''} | "
              f"{'±' + '/'.join(f'{b:.3g}' for b in box) if box is not None else '–'} | "
              f"{_f(fixed, 'rate')} / {_f(auto, 'rate')} | {_f(fixed, 'erosion')} / {_f(auto, 'erosion')} | "
              f"{_f(fixed, 'J')} / {_f(auto, 'J')} | {fixed['seconds']:.0f} / {auto['seconds']:.0f} |", flush=True)
    n = len(cases)
    print(f"\nfirst run yields a plan: fixed box {first_fixed} of {n}, auto {first_auto} of {n}; "
          f"with up to {args.edits} box edits the fixed box yields {plans_fixed} of {n}, "
          f"after {edits_used} box edits in all; {edits_saved} of them are saved by auto (cases where auto "
          f"yields a plan on its first run)")


def _with_box(data: dict, box) -> dict:
    out = copy.deepcopy(data)
    out["tube"]["rate"]["region"]["reference_error"] = (
        box if box == "auto" else {"lower": [-box] * 3, "upper": [box] * 3})
    return out


def _short(message: str) -> str:
    """The first line of a message without its ``file:line:col:`` prefix, cut to fit a table cell."""
    line = re.sub(r"^\S+:\d+:\d+: ", "", message.splitlines()[0])
    return line if len(line) <= 110 else line[:107] + "..."


def _f(out: dict, key: str) -> str:
    v = out.get(key)
    return "–" if v is None else f"{v:.4g}"


if __name__ == "__main__":
    main()
