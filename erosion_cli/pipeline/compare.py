"""``erosion compare``: one scenario under several constraint-tightening rules.

Each rule (see :mod:`erosion_cli.pipeline.tightening`) inflates the obstacles its own
way; the OCP is solved for each and the plan validated by Monte Carlo against
the original obstacles, with the same seed and number of paths for every rule.
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

import numpy as np

from ..ocp.solver import solve as ocp_solve
from .progress import Progress
from .solving import build_solver, initial_guesses, make_result, set_up
from ..scenario.schema import Scenario, error_at
from .tightening import RULES, Guarantee, tightening
from .validation import ValidationOptions, run_validation
from ..simulate.validation_data import Validation


@dataclass(frozen=True)
class RuleResult:
    """One row of the comparison.

    Attributes
    ----------
    rule : str
    guarantee : Guarantee
        What the rule promises (:func:`erosion_cli.report.wording.guarantee_words` says it).
    max_tightening : float
        Largest inflation of any obstacle over the horizon, obstacle coordinates.
    solved : bool
    return_status : str
    objective : float
        J_d of the rule's plan.
    solve_time_s : float
    validation : Validation or None
        None when the solve failed.
    """

    rule: str
    guarantee: Guarantee
    max_tightening: float
    solved: bool
    return_status: str
    objective: float
    solve_time_s: float
    validation: Validation | None


def compare(s: Scenario, rules: tuple[str, ...] = RULES,
            options: ValidationOptions = ValidationOptions(),
            notify: Callable[[str], None] | None = None, progress: Progress = False) -> list[RuleResult]:
    """Solve and validate ``s`` under each rule.

    Rules that do not apply (``gaussian-pointwise`` on a nonlinear closed loop)
    are left out with their reason as the guarantee and no validation.
    ``notify`` is called with a short line as each rule's solve and validation start; ``progress``
    reports each validation's paths (:func:`erosion_cli.pipeline.progress.reporter`).
    """
    say = notify or (lambda _: None)
    if s.tube.split == "agents":
        raise error_at(s, ("tube", "split"), "erosion compare's rules inflate the sets by one radius; with agents "
                                             "every agent has its own tube: compare the scenario with split: none")
    setup = set_up(s)
    loop, obstacles, workspace, design = setup.loop, setup.obstacles, setup.workspace, setup.tube
    t = setup.problem.t
    solver = build_solver(setup)  # built once: the rules that keep the gain only change the erosion
    guesses, _ = initial_guesses(setup)
    out: list[RuleResult] = []
    with tempfile.TemporaryDirectory(prefix="erosion-compare-") as folder:
        for rule in rules:
            try:
                tg = tightening(rule, s, loop, design, obstacles, workspace)
            except ValueError as exc:
                out.append(RuleResult(rule, Guarantee("not applicable", reason=str(exc)), float("nan"), False, "not run",
                                      float("nan"), 0.0, None))
                continue
            depth = float(np.max(tg.radius(t))) * max(tg.scales.values(), default=0.0)
            # Rules that change the gain bring their own closed loop and tube (and solver); the others use the
            # scenario's.
            row_loop, row_tube = tg.loop or loop, tg.tube or design
            row = replace(setup, loop=row_loop, tube=row_tube)
            say(f"rule {rule} ({rules.index(rule) + 1} of {len(rules)}): solving ...")
            start = time.perf_counter()
            row_solver = solver if tg.loop is None else build_solver(row)
            sol = ocp_solve(row_solver, row.erosion(tg.radius, tg.scales), guesses, row.bounds(tg.radius, tg.scales))
            elapsed = time.perf_counter() - start
            validation = None
            if sol.status == "solved":
                # The plan is validated against the original obstacles; the stored tube is the sound one,
                # so tube exits are counted against the tool's own tube for every rule.
                path = Path(folder) / f"{rule}.h5"
                make_result(s, row, sol).save(path)
                say(f"rule {rule}: validating ...")
                validation = run_validation(path, options, progress)
            guarantee = tg.guarantee if sol.status == "solved" else Guarantee("unverified", reason=sol.status)
            out.append(RuleResult(rule, guarantee, depth, sol.status == "solved", sol.report.return_status,
                                  sol.report.objective, elapsed, validation))
    return out
