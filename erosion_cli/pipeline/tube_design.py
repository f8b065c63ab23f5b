"""The tube of ``erosion solve``: the contraction rate from the scenario's method (LMI, sampled,
certified, declared, or designed with the gain), the auto-sized error box, and the tube radius with its
erosion scales per set (joint or one per agent)."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from ..tube.agents import AgentSplitError, design_agent_tubes
from ..tube.auto_region import size_error_box, with_box_details
from ..ocp.clearance import region_bounds
from ..tube.certify import certified_rate, drift_discontinuity
from ..tube.contraction import Contraction, lmi_contraction, sampled_contraction
from ..tube.details import DeclaredDetails
from ..geometry.sets import Obstacle, Workspace, every_set
from ..model.models import ClosedLoop, noise_matrix
from ..scenario.build import (open_loop, synthesis_problem)
from ..tube.region import Region
from ..scenario.schema import Scenario, error_at
from ..scenario.specs import IntervalRate, LmiRate, SampledRate
from ..tube.synthesis import SynthesisError, SynthesisProblem, assess_gain, synthesize, synthesized_contraction
from ..tube.radius import (ErosionObjective, Tube, TubeRadius, erosion_scale, resolve_bound,
                   sigma_in_metric, with_bound)


def coordinate_sets(obstacles: list[Obstacle], workspace: Workspace | None) -> dict[str, tuple[int, ...]]:
    """State indices of every obstacle (by name) and of the workspace."""
    return {o.name: o.axes for o in every_set(obstacles, workspace)}


def erosion_objective(s: Scenario, n: int, noise: np.ndarray, obstacles: list[Obstacle],
                      workspace: Workspace | None) -> tuple[dict[str, np.ndarray], ErosionObjective]:
    """Coordinate map ``C`` (d, n) per obstacle name and ``'workspace'``, and the erosion objective they give."""
    selectors = {o.name: o.selector(n) for o in every_set(obstacles, workspace)}
    distinct = list({(C.shape, C.tobytes()): C for C in selectors.values()}.values())  # equal maps once
    problem = ErosionObjective(
        noise=noise,
        n=n,
        T=float(s.horizon.T),
        delta=s.tube.delta,
        epsilon=s.tube.epsilon,
        window=s.tube.window,
        selectors=distinct or [np.eye(n)],
    )
    return selectors, problem


def rate_from_spec(s: Scenario, loop: ClosedLoop, region: Region | None, objective: ErosionObjective) -> Contraction:
    """The contraction rate as ``tube.rate`` says: an LMI, a sampled or certified bound over ``region``, declared."""
    spec = s.tube.rate
    if isinstance(spec, LmiRate):
        # build_closed_loop checked linearity; the metric is scored by the radius tube.bound will use (§13.4)
        return lmi_contraction(loop.A_cl, spec.objective, replace(objective, bound=s.tube.bound, A=loop.A_cl))
    if isinstance(spec, SampledRate):
        return sampled_contraction(loop, region, spec.samples, spec.seed)
    if isinstance(spec, IntervalRate):
        jumps = drift_discontinuity(loop, region)
        if jumps:
            raise error_at(s, ("tube", "rate", "method"), (
                f"interval: the closed-loop drift may jump in the state over tube.rate.region (through "
                f"{', '.join(jumps)}; atan2(y, x) jumps across x <= 0, y = 0), and a rate from the Jacobian bounds "
                f"only a drift that is Lipschitz in the state: expected a region that keeps every such operation "
                f"away from its jump, or a model without one"))
        found = certified_rate(loop, region, objective.max_erosion, objective.selectors, objective.T,
                               samples=spec.samples, seed=spec.seed, tolerance=spec.tolerance, metric=spec.metric,
                               max_boxes=spec.max_boxes)
        return Contraction(rate=found.rate, method="interval", metric=found.metric, certified=True,
                           details=replace(found.details, along_plan=spec.along_plan))
    P = np.asarray(spec.metric, float) if spec.metric is not None else np.eye(loop.n)
    return Contraction(rate=float(spec.value), method="declared", metric=P, certified=False,
                       details=DeclaredDetails(note="rate declared by the user, not checked"))


def auto_error_region(s: Scenario, loop: ClosedLoop, obstacles: list[Obstacle], workspace: Workspace | None,
                      region: Region) -> tuple[Region, Contraction, float]:
    """``reference_error: auto``: the error box that holds its own tube, its rate, and the seconds it took.

    Raises
    ------
    InputError
        At ``tube.rate.region.reference_error`` when no box closes, with the best ratio and the levers.
    """
    _, objective = erosion_objective(s, loop.n, loop.noise, obstacles, workspace)
    sized = size_error_box(
        region, float(s.horizon.T) / s.horizon.intervals, lambda r: rate_from_spec(s, loop, r, objective),
        lambda c: sigma_in_metric(loop.noise, c.metric) * objective.radius_per_sigma(c.rate),
        lambda r: region_bounds(loop, r))
    if not sized.closed:
        steps = ", ".join(f"{max(b, default=0):.3g} -> c = {c:+.4g}" for b, c in zip(sized.half_widths, sized.rates))
        raise error_at(s, ("tube", "rate", "region", "reference_error"), (
            f"auto: no tracking-error box holds its own tube: the rate grows with the box faster than the box "
            f"(half-width -> certified rate: {steps}); at best the tube needed {sized.best_ratio:.3g} times the "
            f"box (the tube alone {min(sized.tube_ratios, default=float('inf')):.3g} times, with no room "
            f"for the plan's own error). Expected a closed loop that contracts over larger tracking errors: raise "
            f"the gains, lower the noise or shorten the horizon (T = {s.horizon.T:g} s)"))
    return sized.region, with_box_details(sized.contraction, sized), sized.seconds


def design_tube(s: Scenario, loop: ClosedLoop, obstacles: list[Obstacle], workspace: Workspace | None,
                region: Region | None, given: Contraction | None = None, given_s: float = 0.0) -> Tube:
    """Contraction rate and metric, σ_P, the radius of ``tube.bound`` and the per-obstacle erosion scales.

    ``given`` is a contraction already designed with the gain (``feedback: synthesize``,
    computed in ``given_s`` seconds); otherwise it is obtained as ``tube.rate`` says,
    over ``region`` for a sampled or certified rate.
    """
    selectors, problem = erosion_objective(s, loop.n, loop.noise, obstacles, workspace)
    if s.tube.split == "agents":
        return _agent_tube(s, loop, selectors)
    start = time.perf_counter()
    c = given if given is not None else rate_from_spec(s, loop, region, problem)
    contraction_s = given_s if given is not None else time.perf_counter() - start
    start = time.perf_counter()
    epsilon, window = resolve_bound(s.tube.epsilon, s.tube.window, c.rate, loop.n, float(s.horizon.T), s.tube.delta)
    theorem1 = TubeRadius(
        c=c.rate,
        sigma=sigma_in_metric(loop.noise, c.metric),
        n=loop.n,
        T=float(s.horizon.T),
        delta=s.tube.delta,
        epsilon=epsilon,
        window=window,
    )
    settings = with_bound(theorem1, s.tube.bound, loop.A_cl, loop.noise, c.metric, not_linear_reason(loop))
    scales = {name: erosion_scale(c.metric, C) for name, C in selectors.items()}
    return Tube(c, settings, scales, {"contraction_s": contraction_s, "tube_s": time.perf_counter() - start})


def not_linear_reason(loop: ClosedLoop) -> str:
    """Why the exact Gaussian tube does not apply to ``loop`` (empty for a linear loop; the noise is always additive)."""
    if loop.is_linear:
        return ""
    return (f"the closed loop (model {loop.model}, feedback {loop.feedback}) is not linear, so its deviation is not "
            f"a Gaussian process")


def _agent_tube(s: Scenario, loop: ClosedLoop, selectors: dict[str, np.ndarray]) -> Tube:
    """``tube.split: agents``: one tube per agent of ``separation.agents``, each at δ/k (docs/theory.md §12).

    Raises
    ------
    InputError
        At ``tube.split`` when the closed loop does not split into one block per agent.
    """
    positions = [tuple(loop.state_names.index(a) for a in agent) for agent in s.separation.agents]
    start = time.perf_counter()
    try:
        joint, agents, contraction_s = design_agent_tubes(
            loop.A_cl, loop.noise, positions, selectors, s.tube.rate.objective, float(s.horizon.T), s.tube.delta,
            s.tube.epsilon, s.tube.window, loop.state_names, s.tube.bound)
    except AgentSplitError as exc:
        raise error_at(s, ("tube", "split"), f"agents: {exc}") from None
    return Tube(joint, None, {}, {"contraction_s": contraction_s,
                                 "tube_s": time.perf_counter() - start - contraction_s}, agents)


def scenario_synthesis(s: Scenario, obstacles: list[Obstacle], workspace: Workspace | None) -> SynthesisProblem:
    """The synthesis problem of a ``feedback: synthesize`` scenario (open loop, erosion objective, input share)."""
    A, B = open_loop(s)
    noise = noise_matrix(s.noise.g, A.shape[0])
    _, objective = erosion_objective(s, A.shape[0], noise, obstacles, workspace)
    return synthesis_problem(s, A, B, objective)


def synthesized_design(s: Scenario, obstacles: list[Obstacle],
                       workspace: Workspace | None) -> tuple[np.ndarray, Contraction]:
    """``feedback: synthesize``: the gain K (p, n) and its certified contraction (docs/theory.md §6.2).

    Raises
    ------
    InputError
        When no gain meets the input share (naming ``feedback.input_share``), or a block of states has no noise.
    """
    problem = scenario_synthesis(s, obstacles, workspace)
    try:
        result = synthesize(problem)
    except SynthesisError as exc:
        raise error_at(s, exc.field, str(exc)) from None
    fb = s.feedback
    compare = assess_gain(problem, np.asarray(fb.compare_with.K, float)) if fb.compare_with is not None else None
    return result.design.K, synthesized_contraction(problem, result, compare)


def unstable_note(loop: ClosedLoop) -> str | None:
    """A warning for a linear closed loop with a positive spectral abscissa (None otherwise).

    Positive rates are legitimate (the paper's Fig. 1), but they are usually a
    mis-signed gain: the law is ``w = u + K (x − x_ref)``, so stabilising gains
    are negative.
    """
    if not loop.is_linear:
        return None
    abscissa = float(np.linalg.eigvals(loop.A_cl).real.max())
    if abscissa <= 0:
        return None
    return (f"the closed loop is unstable: the spectral abscissa of A + B K is {abscissa:+.4g} 1/s, so the tube grows "
            f"like e^(ct); with the law w = u + K (x - x_ref) stabilising gains are negative "
            f"(e.g. feedback: {{type: pd, kp: -10, kd: -5}})")
