"""Every report's words: what ``solve``, ``check``, ``tube``, ``validate`` and ``compare`` print.

The numbers come from the modules that compute them; this module only says
them, in one place, so that an estimate is called an estimate everywhere and
a certificate is only called one when it is.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from scipy.special import ndtr

from ..simulate import montecarlo as mc
from ..simulate import stats
from ..tube.agents import AgentTubes
from ..tube.contraction import Contraction
from ..tube.details import SynthesisDetails
from ..io.result import Result
from ..pipeline.validation import REPLAY_TOLERANCE
from ..simulate.validation_data import EULER_NOTE, Validation

if TYPE_CHECKING:  # only for annotations: importing them would load the solver for every report
    from ..pipeline.compare import RuleResult
    from ..ocp.solver import SolverReport
    from ..pipeline.tightening import Guarantee
    from ..tube.radius import TubeRadius
    from ..pipeline.tube_report import TubeReport

# ------------------------------------------------------------------- the level
def level() -> str:
    """The confidence level of every Monte-Carlo bound and interval, ``'95 %'`` (from ``stats.CONFIDENCE``)."""
    return stats.percent(stats.CONFIDENCE)


def verdict_words(verdict: str) -> str:
    """A verdict of :func:`stats.verdict` in words: ``'confirmed at 95 %'``, ``'violated at 95 %'`` or
    ``'inconclusive'`` (the level is part of the word: a Monte-Carlo statement, never a proof)."""
    if verdict in (stats.CONFIRMED, stats.VIOLATED):
        return f"{verdict} at {level()}"
    return verdict


def verdict_kind() -> str:
    """What a verdict is (``--json``'s ``verdict_kind``)."""
    return (f"Monte-Carlo statement at {level()} confidence (one-sided Clopper-Pearson bound against delta), "
            "not a proof")


def upper_bound_text(s: stats.BinomialSummary, digits: int, verdict: bool = False) -> str:
    """``'95 % upper bound 0.0012, Monte Carlo'`` (with the verdict in words when ``verdict``), for figures."""
    tail = f": {verdict_words(s.verdict)}" if verdict else ""
    return f"{level()} upper bound {s.cp_upper:.{digits}g}, Monte Carlo{tail}"


def mean_interval_text(low: float, high: float, digits: int) -> str:
    """``'95 % CI [low, high]'`` of a Monte-Carlo mean."""
    return f"{level()} CI [{low:.{digits}g}, {high:.{digits}g}]"


def normal_band_text(z: float) -> str:
    """The label of a band of ± ``z`` standard errors about a mean: its two-sided normal level and width."""
    return rf"{stats.percent(float(ndtr(z) - ndtr(-z)))} CI of the mean (± {z:g} std/$\sqrt{{N}}$)"


# ----------------------------------------------------------------- rate words
#: How a rate was obtained, by basis (a method of :class:`Contraction`, or ``'along the plan'`` for an interval
#: rate certified over the plan's tube): the words of a figure title, and the short ones of the paper style.
RATE_WORDS = {
    "lmi": ("certified (LMI)", "c certified"),
    "interval": ("certified over the region (interval branch and bound)", "c certified over the region"),
    "along the plan": ("certified along the plan's tube (interval branch and bound)", "c certified along the plan"),
    "sampled": ("ESTIMATE from sampling, not certified", "c: sampled ESTIMATE, not certified"),
    "declared": ("declared, not checked", "c declared, not checked"),
}


def rate_basis(method: str, along_plan: bool = False) -> str:
    """The key of :data:`RATE_WORDS` for a rate obtained by ``method`` (along the plan for an interval one)."""
    if method == "interval" and along_plan:
        return "along the plan"
    return method if method in RATE_WORDS else "declared"


def _basis(c: Contraction) -> str:
    """The rate's key of :data:`RATE_WORDS`; an LMI rate is called certified only when it is."""
    basis = rate_basis(c.method, c.plan is not None and c.plan.rate_basis == "along the plan")
    return "declared" if basis == "lmi" and not c.certified else basis


def rate_words(method: str, along_plan: bool = False) -> str:
    """How a rate was obtained, e.g. ``'certified over the region (interval branch and bound)'``."""
    return RATE_WORDS[rate_basis(method, along_plan)][0]


def rate_text(c: Contraction) -> str:
    """A figure title's line on the rate: its value and how it was obtained."""
    return f"contraction rate c = {c.rate:+.4g} 1/s, {RATE_WORDS[_basis(c)][0]}"


def rate_short(c: Contraction) -> str:
    """The paper style's few words on the rate: how it was obtained."""
    return RATE_WORDS[_basis(c)][1]


# ---------------------------------------------------------------------- figures
def collision_text(v: Validation, short: bool) -> str:
    """The collisions of a validation for a figure's legend (``short``: the paper style's)."""
    c = v.collisions
    if short:
        return f"{c.count} collisions in {v.paths} paths ({upper_bound_text(c, 2)})"
    return (f"{c.count} collisions in {v.paths} simulated paths ({level()} Clopper-Pearson upper bound "
            f"{c.cp_upper:.3g}), Monte-Carlo verdict: {verdict_words(c.verdict)}")


def applied_exits_text(v: Validation, outside: int, stored: int, short: bool) -> str:
    """The applied-input exits of a validation for the inputs figure; ``outside`` of the ``stored`` sample paths
    leave a limit (the only count of a validation written before validate counted them)."""
    a = v.applied
    if a is None:
        return f"{outside} of the {stored} stored sample paths leave a limit"
    if short:
        return f"{a.count} of {v.paths} paths leave a limit ({upper_bound_text(a, 2)})"
    return (f"{a.count} of {v.paths} simulated paths leave a limit at a grid time "
            f"({upper_bound_text(a, 3, verdict=True)}); {outside} of the {stored} stored sample paths")


def exits_text(v: Validation, delta: float) -> str:
    """The tube exits among the sampled paths against what δ allows."""
    return f"{v.tube_exits.count} of {v.paths} paths leave the tube (δ allows {delta * v.paths:.3g})"


# ------------------------------------------------------------------ contraction
def describe_method(c: Contraction) -> str:
    """How the rate was obtained, in words that cannot be mistaken for a certificate when it is not one."""
    if c.method == "lmi":
        return "certified by LMI"
    if c.method == "interval" and c.plan is not None and c.plan.rate_basis == "along the plan":
        return (f"certified along the plan (interval branch and bound over the plan's tube, "
                f"{c.plan.windows.plan_boxes if c.plan.windows else None} boxes; {c.plan.plan_iterations} check(s))")
    if c.method == "interval":
        return f"certified over the region (interval branch and bound, {c.details.boxes} boxes)"
    if c.method == "sampled":
        return (f"ESTIMATE: sampled bound over the declared region ({c.details.samples} samples, refined "
                "by local ascent and the corners), not a certificate")
    return "declared by the user, not checked"


def rate_detail_lines(c: Contraction) -> list[str]:
    """Indented report lines with the sampled and certified figures of a nonlinear rate (none otherwise)."""
    d, plan, law = c.details, c.plan, c.law
    if c.method == "sampled":
        return [f"                sampled max {d.sampled_raw:+.5f} over {d.samples} points, refined "
                f"{d.sampled_refined:+.5f} by local ascent and the corners (both ESTIMATES)", *_error_box_lines(c)]
    if c.method != "interval":
        return []
    share = f" = {100 * d.gap / abs(d.best):.1f} %" if abs(d.best) > 1e-12 else ""
    lines = [f"                sampled {d.sampled_raw:+.5f}, refined {d.sampled_refined:+.5f}, best point "
             f"{d.best:+.5f}; certified {d.certified_bound:+.5f} (gap {d.gap:.2g}{share}"
             f"{'' if d.converged else ', box budget reached'}) after {d.boxes} boxes in {d.seconds:.2f} s; "
             f"cond(P) = {d.cond:.3g}", *_error_box_lines(c)]
    if plan is not None and plan.plan_iterations is not None:
        lines.append(f"                along the plan: solved with {', '.join(f'{v:+.5f}' for v in plan.plan_rates_solved)}; "
                     f"certified over each plan's tube {', '.join(f'{v:+.5f}' for v in plan.plan_rates_certified)}; "
                     f"{plan.plan_note}; the region's rate is {plan.region_rate:+.5f}")
    elif d.along_plan:
        lines.append(f"                this is the region's rate; solve certifies the rate along the plan's tube and "
                     f"re-solves with it (at most {d.along_plan} times, tube.rate.along_plan)")
    if law is not None:
        lines.append(f"                applied inputs of the nonlinear law: gains in the metric "
                     f"{', '.join(f'{v:.4g}' for v in law.law_gains)} (best points "
                     f"{', '.join(f'{v:.4g}' for v in law.law_gains_found)}), accelerations "
                     f"{', '.join(f'{v:.4g}' for v in law.law_accelerations)} over the region")
    if d.search is not None:
        s = d.search
        lines.append(f"                metric search: searched metric certified {s.search_certified:+.5f}, "
                     f"erosion {s.search_erosion:.4f} (cond {s.search_cond:.3g}); identity certified "
                     f"{s.identity_certified:+.5f}, erosion {s.identity_erosion:.4f}; kept {s.metric_chosen}")
    return lines


def _error_box_lines(c: Contraction) -> list[str]:
    """The search of ``reference_error: auto`` (docs/theory.md §4.8), one line; none for a hand-set box."""
    box = c.box
    if box is None or box.error_box != "auto":
        return []
    lines = [f"                reference_error: auto settled on +-[{', '.join(f'{v:.4g}' for v in c.details.region.region_error_upper)}] "
             f"after {box.error_box_iterations} rates ({', '.join(f'{r:+.4f}' for r in box.error_box_rates)}; "
             f"tube/box ratios {', '.join(f'{r:.3g}' for r in box.error_box_ratios)}) in {box.error_box_seconds:.2f} s"]
    if box.error_box_room is False:  # files written before the fallback have no such key: they had the room
        j = box.error_box_index
        lines.append(f"                no box left room for the plan's own tracking error at the box's top speed: "
                     f"box {j + 1} is used, where the tube alone fits best (tube + bow at "
                     f"{box.error_box_tube_ratios[j]:.3g} of the box); the plan must keep x_ref - x "
                     f"within the rest")
    return lines


def synthesis_lines(c: Contraction, K: np.ndarray, input_names: tuple[str, ...]) -> list[str]:
    """Report lines of a synthesized design (and of the ``compare_with`` gain); empty for any other contraction."""
    d = c.details
    if not isinstance(d, SynthesisDetails):
        return []
    shares = ", ".join(f"{name} {x:.3f}" for name, x in zip(input_names, d.synthesis_input_share_achieved))
    lines = [f"feedback        synthesized with the metric (docs/theory.md §6.2): input share {shares} "
             f"(at most {d.synthesis_input_share:g} of each applied half-range), ||K|| = "
             f"{d.synthesis_gain_norm:.4g}, rate searched c = {d.synthesis_rate_searched:+.6f} 1/s "
             f"({d.synthesis_candidates} rates, {d.synthesis_blocks})"]
    lines += [f"                K[{name}] = " + " ".join(f"{v:+.4g}" for v in row) for name, row in zip(input_names, K)]
    if d.compare is not None:
        given = ", ".join(f"{name} {x:.3f}" for name, x in zip(input_names, d.compare.compare_with_input_share))
        lines.append(f"compare_with    the given K: erosion {d.compare.compare_with_erosion:.4f} (synthesized "
                     f"{d.max_erosion:.4f}), input share {given}, with its own erosion-optimal metric "
                     f"(c = {d.compare.compare_with_rate:+.4f} 1/s, cond(P) = "
                     f"{d.compare.compare_with_metric_condition:.3g})")
    return lines


# ------------------------------------------------------------------------ bound
def _why_bound(radius: "TubeRadius") -> str:
    """Why this bound is in use: asked for, the smaller at T (``auto``), or the Gaussian one does not apply."""
    if radius.note:
        return radius.note
    if radius.requested == "auto":
        return "tube.bound: auto, the smaller radius at T"
    return f"tube.bound: {radius.requested}"


def bound_lines(radius: "TubeRadius", scale: float) -> list[str]:
    """Which bound the tube uses, and both radii at T (and the erosions ``scale · r(T)``) where both apply."""
    T = radius.T
    theorem1 = float(radius.theorem1(T))
    lines = [f"tube bound      {radius.bound} in use ({_why_bound(radius)})"]
    if radius.gaussian is not None:
        g = radius.gaussian
        r = float(g(T))
        lines.append(f"                gaussian (exact covariance, docs/theory.md §13; M = {g.grid} intervals, split "
                     f"s = {g.split:g}): r_P(T) = {r:.4f}, erosion {r * scale:.4f}")
    lines.append(f"                theorem1 (paper Theorem 1, §2): r_P(T) = {theorem1:.4f}, erosion {theorem1 * scale:.4f}")
    return lines


def _agent_bound(radius: "TubeRadius") -> str:
    """The bound of one agent's tube, with the other one's radius at T where both apply."""
    T = radius.T
    if radius.gaussian is None:
        return f"bound theorem1 ({_why_bound(radius)})"
    other = float(radius.theorem1(T)) if radius.bound == "gaussian" else float(radius.gaussian(T))
    name = "theorem1" if radius.bound == "gaussian" else "gaussian"
    return f"bound {radius.bound} ({_why_bound(radius)}; {name} would give r_a(T) = {other:.4f})"


# ------------------------------------------------------------------------- tube
def _ranges(indices: list[int]) -> str:
    """``[0, 1, 2, 5]`` as ``"0-2, 5"``."""
    runs: list[list[int]] = []
    for i in indices:
        if runs and i == runs[-1][-1] + 1:
            runs[-1].append(i)
        else:
            runs.append([i])
    return ", ".join(f"{r[0]}-{r[-1]}" if len(r) > 1 else f"{r[0]}" for r in runs)


def agent_tube_lines(agents: AgentTubes, T: float) -> list[str]:
    """Report lines of per-agent tubes (``tube.split: agents``): δ/k, and each agent's n, rate, σ_P, radius and depth.

    Agents with the same tube (identical blocks, solved once) share a line.
    """
    k, level = agents.k, agents.radii[0].delta
    ends = np.array([0.0, T])
    r, d = agents.radius(ends), agents.position_depth(ends)
    lines = [f"tube            per agent (tube.split: agents): {k} tubes, each at delta/k = {level:.4g}; by Boole's "
             f"inequality all hold together with probability >= 1 - delta = 1 - {agents.delta:g}"]
    groups: dict[tuple, list[int]] = {}
    for a, radius in enumerate(agents.radii):
        groups.setdefault((radius, float(d[a, -1])), []).append(a)
    for (radius, _), members in groups.items():
        a = members[0]
        label = f"agent{'s' if len(members) > 1 else ''} {_ranges(members)}"
        lines.append(
            f"{label:<15} n = {radius.n}, c = {radius.c:+.6f} 1/s, "
            f"sigma_P = {radius.sigma:.6g}, epsilon = {radius.epsilon:.4g}, window = {radius.window:.3g} s; radius r_a "
            f"{r[a, 0]:.4f} at t = 0 to {r[a, -1]:.4f} at T; depth in its positions d_a {d[a, 0]:.4f} to {d[a, -1]:.4f}; "
            f"{_agent_bound(radius)}")
    lines.append("                an obstacle of agent a is eroded by d_a(t), a pair i, j is kept distance + d_i(t) + "
                 "d_j(t) apart")
    return lines


# ------------------------------------------------------------------------ solve
def solve_summary(result: Result) -> list[str]:
    """Human-readable summary of a solve (stdout of ``erosion solve``)."""
    c, settings = result.contraction, result.tube
    report, dense = result.report, result.dense
    how = describe_method(c)
    lines = [
        f"scenario        {result.name}",
        f"contraction     c = {c.rate:+.6f} 1/s ({how})",
    ]
    if c.method == "lmi":
        lines.append(f"                fastest rate {c.details.fastest_rate:+.4f}, Euclidean measure "
                     f"{c.details.euclidean_measure:+.4f}, cond(P) = {np.linalg.cond(c.metric):.3g}; "
                     f"{c.details.structure}")
    lines += rate_detail_lines(c)
    if "K" in result.loop.parameters:
        lines += synthesis_lines(c, result.loop.parameters["K"], result.loop.input_names)
    erosion = result.erosion
    if result.agents is not None:
        lines += agent_tube_lines(result.agents, float(result.plan.t[-1]))
    else:
        lines.append(f"tube            sigma_P = {settings.sigma:.6g}, n = {settings.n}, delta = {settings.delta:g}, "
                     f"epsilon = {settings.epsilon:g}, window = {settings.window:g} s")
        lines += bound_lines(settings, result.erosion_scale)
    lines += [
        f"erosion         {erosion[0]:.4f} at t = 0, max {erosion.max():.4f} (obstacle coordinates)",
        f"solver          {report.solver}: {report.return_status} after {report.iterations} iterations in "
        f"{report.solve_time_s:.2f} s ({report.solves} solve(s), {report.variables} variables)",
        *decomposition_lines(report),
        *applied_input_lines(result),
        f"objective       J_d = {report.objective:.6g}",
        f"dense check     min clearance {dense.min_clearance:+.3g} ({dense.worst} at t = {dense.worst_time:.3f} s, "
        f"{dense.substeps} substeps per interval; {between_nodes_text(result.status, dense.clear)})",
        *premise_lines(result),
        f"status          {result.status}" + (f": {result.status_reason}" if result.status_reason else ""),
    ]
    if report.solves > 1 and report.decomposition == "joint":
        lines += [f"attempt         {a}" for a in report.attempts]
    return lines


def decomposition_lines(report: SolverReport) -> list[str]:
    """How a plan found agent by agent was found: one line, then one per agent's solve (none for a joint solve)."""
    if report.decomposition == "joint":
        return []
    return [f"decomposition   {report.decomposition}: each agent's OCP solved against the agents planned before it "
            f"(their plans fixed); the joint plan passed the joint checks below (dense replay, every premise, "
            f"every pair at every node)", *(f"agent solve     {line}" for line in report.attempts)]


def between_nodes_text(status: str, clear: bool) -> str:
    """What the dense check says between the nodes: a witness of a verified plan, nothing more for any other.

    Only a ``solved`` plan met the between-node margins and passed the replay,
    so only there is clearance between nodes a property of the plan.
    """
    if status == "solved":
        return "clear between nodes by construction, this is the witness"
    where = "the nearest approach found" if clear else "it enters this inflated set"
    return f"the plan is not verified (status {status}): nothing holds between nodes, {where}"


def premise_lines(result: Result) -> list[str]:
    """The premises re-checked on the plan after the solve, with their worst margins (none before any solve)."""
    p = result.premises
    if p is None:
        return []
    lines = [f"premise         {c.key:<18} worst margin {c.margin:+.3g} ({c.where} at t = {c.time:.3f} s)"
             + (", an ESTIMATE" if c.estimate else "") + ("" if c.passed else ": FAILS") for c in p.checks]
    if not result.loop.is_linear:
        lines.append(f"integration     nodes within {p.node_error:.2g} and the replay within {p.replay_error:.2g} of "
                     f"the reference ({p.reference})")
    return lines


def applied_input_lines(result: Result) -> list[str]:
    """How much of each applied-input limit the feedback may take on the tube's edge (none without limits)."""
    parts = [f"{name} {deviation:.4g}" + (f" ({share:.0%} of the half-range)" if np.isfinite(share) else "")
             for name, deviation, share in result.applied_shares()]
    if not parts:
        return []
    return [f"applied input   the feedback deviates by at most {', '.join(parts)} on the tube's edge; the nominal "
            "applied input keeps that far inside the limits, so they hold on the tube's event (probability 1 - delta)"]


# ------------------------------------------------------------------------- tube
def tube_lines(e: "TubeReport") -> list[str]:
    """Human-readable report of a tube exploration."""
    d = e.design
    c = d.contraction
    lines = [f"contraction     c = {c.rate:+.6f} 1/s ({describe_method(c)})", *rate_detail_lines(c)]
    if c.structure is not None:
        lines.append(f"structure       {c.structure}")
    if d.agents is not None:
        lines += agent_tube_lines(d.agents, float(e.t[-1]))
        lines.append(f"bound           agent 0's best epsilon for its window {e.best_epsilon:.4f}")
    else:
        lines += [
            f"metric          cond(P) = {np.linalg.cond(c.metric):.4g}, sigma_P = {d.radius.sigma:.6g}, n = {d.radius.n}",
            f"theorem1        delta = {d.radius.delta:g}, epsilon = {d.radius.epsilon:g}, window = {d.radius.window:g} s "
            f"({'c<0' if c.rate < 0 else 'c>=0'} branch); best epsilon for this window {e.best_epsilon:.4f}",
            f"radius r_P      start {e.radius[0]:.4f}, min {e.radius.min():.4f}, max {e.radius.max():.4f}",
            *bound_lines(d.radius, d.scales_for(e.coordinates)),
        ]
    lines += [
        f"erosion         start {e.erosion[0]:.4f}, min {e.erosion.min():.4f}, max {e.erosion.max():.4f}, "
        f"final {e.erosion[-1]:.4f} (coordinates {', '.join(map(str, e.coordinates))})",
        "sweep           r_P(T) for epsilon (rows: window)" + (", agent 0's r_a(T)" if d.agents is not None else ""),
    ]
    epsilons = sorted({eps for eps, _, _ in e.sweep})
    lines.append("                window    " + "  ".join(f"{x:>7g}" for x in epsilons))
    for w in sorted({w for _, w, _ in e.sweep}):
        row = {eps: r for eps, ww, r in e.sweep if ww == w}
        lines.append(f"                {w:<9.3g} " + "  ".join(f"{row[x]:7.4f}" for x in epsilons))
    if e.tightness is not None:
        k = e.tightness
        word = "(1-delta)-quantile" if k.statistic_kind == "quantile" else "MAXIMUM over the paths (fewer than 10/delta)"
        lines += [
            f"simulation      {k.paths} paths of the deviation process, exact OU, {k.substeps} steps per interval",
            f"grid            the deviation and the exits are taken at these {k.t.size} grid times only; a coarser "
            "grid misses more of the sup between them, which makes the ratio below look better (validate uses "
            "10 substeps; 2 by default here keeps the 5000 paths of the figure small; --substeps 10 for "
            "validate's grid)",
            f"tightness       {word} of sup_t deviation = {k.statistic:.4f}; erosion max / that = {k.ratio:.3f}"
            + ("" if k.ratio >= 1 else "  <-- below 1: the tube is NOT sound here"),
            *[f"                {bound}: erosion at T {value:.4f}, ratio {value / k.statistic:.3f}"
              + (" (in use)" if bound == e.bound else "") for bound, value in e.bound_erosions.items()],
            f"tube exits      {k.exits} of {k.paths} paths (the bound allows a fraction delta)",
        ]
    return lines


# --------------------------------------------------------------------- validate
def bounds_text(s: stats.BinomialSummary) -> str:
    """The Clopper–Pearson bounds of a count, saying what each bound and the pair are."""
    level, pair = stats.percent(stats.CONFIDENCE), stats.percent(2.0 * stats.CONFIDENCE - 1.0)
    return (f"one-sided {level} Clopper-Pearson upper bound U = {s.cp_upper:.3g} (lower bound L = {s.cp_low:.3g}; "
            f"[L, U] is a {pair} two-sided interval)")


def verdict_line(label: str, s: stats.BinomialSummary, delta: float, rate_note: str) -> str:
    if s.verdict == stats.CONFIRMED:
        text = (f"CONFIRMED at {level()}: P({label}) < delta = {delta:g} with {level()} confidence "
                f"(upper bound {s.cp_upper:.3g}; Monte Carlo, not a proof)")
    elif s.verdict == stats.VIOLATED:
        text = (f"VIOLATED: P({label}) is ABOVE delta = {delta:g} with {level()} confidence "
                f"(lower bound {s.cp_low:.3g} > {delta:g}); the plan does NOT meet its chance constraint")
    else:
        needed = stats.paths_to_confirm(delta)
        text = (f"INCONCLUSIVE: consistent with P({label}) <= delta = {delta:g}, but not confirmed at {level()} "
                f"(upper bound {s.cp_upper:.3g} >= {delta:g}"
                + (f"; at least {needed} paths are needed" if s.paths < needed else "") + ")")
    return text + rate_note


def _limits(values: np.ndarray) -> str:
    return "(" + ", ".join(f"{v:g}" for v in values) + ")"


def between_grid_lines(o: Validation) -> list[str]:
    """What the grid checks miss: the statement and the Brownian-bridge estimates, with a warning when they matter."""
    what = "collisions, tube exits and applied inputs" if o.applied is not None else "collisions and tube exits"
    lines = [
        f"between grid    {what} are checked at the {o.sample_t.size} grid times only; Brownian-bridge ESTIMATE "
        f"of the paths with a crossing between grid times only: {o.collision_bridge:.3g} colliding "
        f"(rate {o.collision_bridge / o.paths:.3g}), {o.tube_exit_bridge:.3g} leaving the tube "
        f"(rate {o.tube_exit_bridge / o.paths:.3g})",
    ]
    for label, s, extra in (("collision", o.collisions, o.collision_bridge),
                            ("tube-exit", o.tube_exits, o.tube_exit_bridge)):
        if s.verdict == stats.CONFIRMED and s.cp_upper + extra / o.paths >= o.delta:
            lines.append(f"WARNING         the {label} upper bound {s.cp_upper:.3g} plus the estimated rate between "
                         f"grid times {extra / o.paths:.3g} reaches delta = {o.delta:g}: the confirmation rests on "
                         "the grid; validate with more --substeps")
    return lines


def validation_lines(o: Validation) -> list[str]:
    """Human-readable summary of a validation (stdout)."""
    if o.rate_certified:
        rate_note = ("; the tube's contraction rate is certified by interval branch and bound (over its region or "
                     "along the plan, see /contraction)") if o.rate_method == "interval" else ""
    else:
        how = "a sampled (not certified) contraction rate" if o.rate_method == "sampled" else \
            "a declared (unchecked) contraction rate"
        rate_note = f"; Monte-Carlo ESTIMATE, and the tube rests on {how}"
    sampler = ("exact Ornstein-Uhlenbeck deviation (linear closed loop)" if o.sampler == mc.EXACT_OU
               else f"Euler-Maruyama ({EULER_NOTE})")
    c, e = o.collisions, o.tube_exits
    lines = [
        f"validation      {o.path} ({o.name}): {o.paths} paths ({o.paths_note}), seed {o.seed}, "
        f"{o.workers} worker(s){'' if o.scheduler == 'none' else f' of the Dask cluster {o.scheduler}'}, "
        f"{o.wall_time_s:.1f} s",
        f"sampler         {sampler}, step h = {o.step:.6g} s ({o.substeps} substeps per control interval, "
        f"{o.sample_t.size} grid times); replay of the plan within {o.replay_error:.2g} of the stored states",
        f"collisions      {c.count} / {c.paths} paths (rate {c.rate:.3g}) hit an obstacle, broke a separation "
        f"or left the workspace; {bounds_text(c)}",
        f"verdict         {verdict_line('collision', c, o.delta, rate_note)}",
    ]
    if c.count:
        t = o.first_collision_times
        lines.append(f"first contact   earliest {t.min():.4g} s, median {np.median(t):.4g} s, latest {t.max():.4g} s")
    lines += [
        (f"tube exits      {e.count} / {e.paths} paths (rate {e.rate:.3g}) had an agent leave its own tube "
         f"||X_a - x_a||_(P_a) <= r_a(t) (one of {o.agents} per-agent tubes, each at delta/{o.agents}; {o.tube_bound} bound); {bounds_text(e)}"
         if o.agents else
         f"tube exits      {e.count} / {e.paths} paths (rate {e.rate:.3g}) left the tube ||X - x||_P <= r_P(t) "
         f"({o.tube_bound} bound); {bounds_text(e)}"),
        f"tube verdict    {verdict_line('tube exit', e, o.delta, rate_note)}",
    ]
    if o.applied is not None:
        a = o.applied
        lines += [
            f"applied input   {a.count} / {a.paths} paths had an applied input outside "
            f"[{_limits(o.applied_lower)}, {_limits(o.applied_upper)}] at a grid time; {bounds_text(a)}",
            f"input verdict   {verdict_line('applied input out of range', a, o.delta, rate_note)}",
        ]
    lines += between_grid_lines(o)
    lines += [
        f"cost            E[J_s] = {o.cost.mean:.6g}, {mean_interval_text(o.cost.low, o.cost.high, 6)} (Monte Carlo); "
        f"J_d = {o.cost_deterministic:.6g} (stored), {o.cost_deterministic_fine:.6g} (fine grid)",
    ]
    gap_low, gap_high = o.cost.low - o.cost_deterministic_fine, o.cost.high - o.cost_deterministic_fine
    if math.isnan(o.cost_gap_bound):
        lines.append("cost gap bound  not applicable (Theorem 3 needs Lipschitz costs; the quadratic cost is not)")
    else:
        status = "within" if gap_low <= o.cost_gap_bound else "ABOVE (check the model)"
        lines.append(f"cost gap        E[J_s] - J_d = {o.cost.mean - o.cost_deterministic_fine:.4g} "
                     f"[{gap_low:.4g}, {gap_high:.4g}], {status} the Corollary 1 bound {o.cost_gap_bound:.4g} "
                     f"(c = {o.gap_rate:+.4g} 1/s)")
    if o.replay_error > REPLAY_TOLERANCE * max(1.0, float(np.abs(o.nominal_fine_x).max())):
        lines.append(f"WARNING         the stored node states differ from the replayed plan by up to "
                     f"{o.replay_error:.3g}: the plan's discretisation is coarse or the solve did not converge")
    lines.append(f"note            {o.estimate_note}")
    return lines


# -------------------------------------------------------------------- compare
#: How the tube's rate was obtained, in a rule's guarantee (Theorem 1's bound on the scenario's gain).
GUARANTEE_RATE = {"lmi": "certified", "interval": "rate certified over the region",
                  "sampled": "conditional on the sampled contraction rate",
                  "declared": "conditional on the declared contraction rate"}


def guarantee_words(g: "Guarantee") -> str:
    """What a tightening rule promises (``erosion compare``'s guarantee column and ``--json``)."""
    fixed = {"none": "none",
             "as erosion": "as erosion's: the metric is the identity, so the Euclidean formula with this rate is "
                           "the sound tube itself",
             "unsound": "none: the metric's rate does not hold in the Euclidean norm (docs/theory.md §3.5)",
             "nodes": f"P(collision at a node) <= delta by Boole over the {g.nodes} nodes; nothing between nodes",
             "not applicable": f"not applicable: {g.reason}",
             "unverified": f"none: no verified plan ({g.reason})"}
    if g.kind in fixed:
        return fixed[g.kind]
    if g.gain:
        basis = f"certified, {g.bound} bound"
    elif g.bound == "gaussian":
        basis = f"certified, gaussian bound: exact covariance, M = {g.grid} intervals"
    else:
        basis = f"{GUARANTEE_RATE[g.rate]}, theorem1 bound"
    gain = {"": "", "synthesized": f"; gain synthesized at the given gain's input share {g.share:.3f}",
            "compare_with": "; the compare_with gain"}[g.gain]
    return f"P(collision over [0, T]) <= delta ({basis}){gain}"


def compare_table(results: list[RuleResult], delta: float) -> str:
    """The comparison as a markdown table."""
    lines = [
        f"| rule | max tightening | J_d | Monte-Carlo mean cost [{level()} CI] | collisions / paths | CP upper (δ = {delta:g}) "
        "| verdict | solve [s] | guarantee |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        if r.validation is None:  # not run, or not solved: no number stands for a plan that does not exist
            tightening = f"{r.max_tightening:.4g}" if np.isfinite(r.max_tightening) else "–"
            objective = f"{r.objective:.5g}" if np.isfinite(r.objective) else "–"
            solve_s = f"{r.solve_time_s:.2f}" if r.solve_time_s > 0 else "–"
            lines.append(f"| {r.rule} | {tightening} | {objective} | – | – | – | "
                         f"{r.return_status} | {solve_s} | {guarantee_words(r.guarantee)} |")
            continue
        v = r.validation
        lines.append(
            f"| {r.rule} | {r.max_tightening:.4g} | {r.objective:.5g} | {v.cost.mean:.5g} "
            f"[{v.cost.low:.5g}, {v.cost.high:.5g}] | {v.collisions.count} / {v.paths} | {v.collisions.cp_upper:.3g} "
            f"| {v.collisions.verdict} | {r.solve_time_s:.2f} | {guarantee_words(r.guarantee)} |"
        )
    return "\n".join(lines)
