"""Constraint-tightening rules compared by ``erosion compare``.

Each rule turns a scenario into the depth by which the obstacles are inflated,
as a radius function ``r(t)`` and per-obstacle scales (depth = scale · r(t)),
the form the OCP takes:

``none``
    No erosion: the nominal plan.
``erosion``
    This tool's sound probabilistic tube of paper Theorem 1 (docs/theory.md §2–3): the tube
    ``tube.bound: theorem1`` designs.
``gaussian``
    Linear closed loops only: the sound exact Gaussian tube (docs/theory.md §13) at the same δ,
    over the whole horizon, with the metric it certifies the smallest erosion with (``tube.bound:
    gaussian``).
``gaussian-pointwise``
    Linear closed loops only: the exact Gaussian covariance ``Σ_k`` of the
    deviation at each node and a per-node quantile with Boole's inequality over
    the N+1 nodes, ``d_k = sqrt(λmax(C Σ_k Cᵀ) · χ²_d⁻¹(1 − δ/(N+1)))``. It says
    nothing about the state between nodes.
``euclidean-shortcut``
    The metric's rate plugged into the Euclidean formula with σ unchanged
    (docs/theory.md §3.5): not sound, except with an identity metric and a rate
    that is not an LMI's fastest rate, where it is the sound tube itself.
``synthesized``
    Another gain: the one designed together with its metric (docs/theory.md §6.2)
    at the input share the scenario's own linear gain reaches, so that both
    rows use the actuators alike; with this gain in the loop and its sound tube.
    Needs a linear model, a linear gain and finite ``inputs.applied``.
``compare-with``
    On a ``feedback: synthesize`` scenario: the ``compare_with`` gain in the
    loop, with its own erosion-optimal metric and sound tube.

The last two change the closed loop, so they carry their own loop and tube.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.stats import chi2

from ..geometry.sets import Obstacle, Workspace
from ..model.models import ClosedLoop
from ..simulate.montecarlo import ou_transition
from ..model.models import make_closed_loop
from ..scenario.build import open_loop, synthesis_problem
from ..tube.radius import Tube
from .tube_design import coordinate_sets, design_tube, erosion_objective
from ..scenario.schema import Scenario
from ..scenario.specs import LmiRate, SynthesizeFeedback
from ..tube.synthesis import input_shares, synthesize, synthesized_contraction
from ..tube.radius import selector, tube_radius

RULES = ("none", "erosion", "gaussian", "gaussian-pointwise", "euclidean-shortcut", "synthesized", "compare-with")


@dataclass(frozen=True)
class Guarantee:
    """What a rule promises, as facts; :func:`erosion_cli.report.wording.guarantee_words` says it in words.

    Attributes
    ----------
    kind : {'none', 'horizon', 'nodes', 'as erosion', 'unsound', 'not applicable', 'unverified'}
        No erosion; ``P(collision over [0, T]) <= delta``; ``P(collision at a node) <= delta`` (Boole over the
        nodes); the Euclidean shortcut that is the sound tube itself (identity metric); the shortcut that is
        not sound; a rule that does not apply (``reason``); a plan that is not verified (``reason``: its status).
    bound : str
        ``'theorem1'`` or ``'gaussian'``: the bound of a ``horizon`` tube.
    rate : str
        How the tube's rate was obtained (a :class:`Contraction` method), for the ``theorem1`` bound.
    grid : int
        Intervals M of the Gaussian tube (``gaussian`` bound of the scenario's gain), 0 otherwise.
    nodes : int
        Nodes of the Boole bound (``nodes``), 0 otherwise.
    gain : {'', 'synthesized', 'compare_with'}
        The gain in the loop when the rule changes it ('' : the scenario's).
    share : float
        The input share a ``synthesized`` gain was designed at, in (0, 1).
    reason : str
        Why a rule does not apply, or the status of a plan that is not verified.
    """

    kind: str
    bound: str = ""
    rate: str = ""
    grid: int = 0
    nodes: int = 0
    gain: str = ""
    share: float = float("nan")
    reason: str = ""


@dataclass(frozen=True)
class Tightening:
    """A rule's inflation of the obstacles.

    Attributes
    ----------
    rule : str
    radius : callable
        ``r(t)`` for an array of times (s).
    scales : dict
        Depth per unit radius per obstacle name and ``'workspace'``.
    guarantee : Guarantee
        What the rule promises.
    loop, tube : ClosedLoop and Tube, or None
        The rule's own closed loop and tube when it changes the gain (None: the scenario's); a rule that keeps
        the gain but bounds the tube its own way (``erosion``, ``gaussian``) brings only its tube.
    """

    rule: str
    radius: Callable[[np.ndarray], np.ndarray]
    scales: dict[str, float]
    guarantee: Guarantee
    loop: ClosedLoop | None = None
    tube: Tube | None = None


def _zero(t: np.ndarray) -> np.ndarray:
    return np.zeros_like(np.asarray(t, float))


def node_covariances(loop: ClosedLoop, t: np.ndarray) -> np.ndarray:
    """Exact covariance of the deviation ``e = X − x`` at the node times, shape (N+1, n, n)."""
    out = np.zeros((t.size, loop.n, loop.n))
    Phi, Q = ou_transition(loop.A_cl, loop.noise, float(t[1] - t[0]))
    for k in range(1, t.size):
        out[k] = Phi @ out[k - 1] @ Phi.T + Q
    return out


def gaussian_pointwise(t: np.ndarray, delta: float, loop: ClosedLoop, obstacles: list[Obstacle],
                       workspace: Workspace | None) -> Tightening:
    """Per-node Gaussian quantiles with Boole's inequality over the nodes t (N+1,) (linear closed loops)."""
    if not loop.is_linear:
        raise ValueError("gaussian-pointwise needs a linear closed loop")
    sets = coordinate_sets(obstacles, workspace)
    axes_all = set(sets.values())
    if len(axes_all) > 1:
        raise ValueError("gaussian-pointwise needs every obstacle in the same coordinates")
    axes = next(iter(axes_all)) if axes_all else tuple(range(loop.n))
    N = t.size - 1
    Sigma = node_covariances(loop, t)
    C = selector(axes, loop.n)
    spread = np.array([np.linalg.eigvalsh(C @ S @ C.T).max() for S in Sigma])
    q = chi2.ppf(1.0 - delta / (N + 1), len(axes))
    depth = np.sqrt(np.maximum(spread, 0.0) * q)

    def radius(tt: np.ndarray) -> np.ndarray:
        return np.interp(np.asarray(tt, float), t, depth)

    return Tightening("gaussian-pointwise", radius, {name: 1.0 for name in sets},
                      Guarantee("nodes", nodes=N + 1))


def bound_tube(bound: str, s: Scenario, loop: ClosedLoop, design: Tube, obstacles: list[Obstacle],
               workspace: Workspace | None) -> Tube:
    """The scenario's tube as ``tube.bound: <bound>`` designs it: the same gain, and on a linear loop whose
    rate is an LMI its own metric, scored by that bound (docs/theory.md §13.4); otherwise the design's metric."""
    if s.tube.bound == bound:
        return design
    spec = s.model_copy(update={"tube": s.tube.model_copy(update={"bound": bound})})
    keep = isinstance(s.feedback, SynthesizeFeedback) or not isinstance(s.tube.rate, LmiRate)
    return design_tube(spec, loop, obstacles, workspace, None, design.contraction if keep else None)


def bound_rule(bound: str, s: Scenario, loop: ClosedLoop, design: Tube, obstacles: list[Obstacle],
               workspace: Workspace | None) -> Tightening:
    """Rules ``erosion`` (Theorem 1) and ``gaussian`` (the exact Gaussian tube of a linear loop): the tool's
    own tube with that bound, each with the metric it certifies the smallest erosion with."""
    tube = bound_tube(bound, s, loop, design, obstacles, workspace)
    radius = tube.radius
    if radius.bound != bound:  # the Gaussian tube does not apply: with_bound fell back to Theorem 1
        raise ValueError(radius.note)
    if bound == "gaussian":
        guarantee = Guarantee("horizon", bound="gaussian", grid=radius.gaussian.grid)
    else:
        guarantee = Guarantee("horizon", bound="theorem1", rate=tube.contraction.method)
    return Tightening(bound if bound == "gaussian" else "erosion", radius, dict(tube.scales), guarantee, tube=tube)


def euclidean_shortcut(loop: ClosedLoop, design: Tube) -> Tightening:
    """The fastest metric rate in the Euclidean formula with the Euclidean σ (unsound unless P = I, §3.5)."""
    fastest = design.contraction.fastest_rate
    c = float(fastest if fastest is not None else design.contraction.rate)
    sigma = float(np.sqrt(np.linalg.eigvalsh(loop.noise @ loop.noise.T).max()))
    b = design.radius

    def radius(tt: np.ndarray) -> np.ndarray:
        return tube_radius(tt, c, sigma, loop.n, b.T, b.delta, b.epsilon, b.window)

    P = design.contraction.metric
    if fastest is None and np.allclose(P, np.eye(P.shape[0]), rtol=0, atol=1e-12):
        guarantee = Guarantee("as erosion")
    else:
        guarantee = Guarantee("unsound")
    return Tightening("euclidean-shortcut", radius, {name: 1.0 for name in design.scales}, guarantee)


def _with_gain(loop: ClosedLoop, feedback: str, K: np.ndarray) -> ClosedLoop:
    """The same model and noise under the linear law ``w = u + K (x − x_ref)``."""
    return make_closed_loop(loop.model, feedback, loop.state_names, loop.input_names, loop.noise,
                            {**loop.parameters, "K": np.asarray(K, float)})


def synthesized(s: Scenario, loop: ClosedLoop, design: Tube, obstacles: list[Obstacle],
                workspace: Workspace | None) -> Tightening:
    """The gain synthesized at the input share of the scenario's own linear gain, with its tube."""
    if isinstance(s.feedback, SynthesizeFeedback):
        raise ValueError("the scenario's own gain is the synthesized one: see the erosion row")
    if not loop.is_linear or "K" not in loop.parameters:
        raise ValueError("synthesized needs a linear model with a linear gain")
    A, B = open_loop(s)
    _, objective = erosion_objective(s, loop.n, loop.noise, obstacles, workspace)
    given = synthesis_problem(s, A, B, objective, share=0.5)
    # The synthesis measures input shares on Theorem 1's tube (input_shares), so the given gain's share is taken
    # the same way, in the metric Theorem 1 designs for it (the erosion row), not in a metric scored by another bound.
    reference = bound_tube("theorem1", s, loop, design, obstacles, workspace).contraction
    share = float(input_shares(given, loop.parameters["K"], reference.metric, reference.rate).max())
    if not 0 < share < 1:
        raise ValueError(f"the scenario's gain uses a share {share:.3g} of the applied range; expected one in (0, 1)")
    problem = synthesis_problem(s, A, B, objective, share=share)
    result = synthesize(problem)
    new_loop = _with_gain(loop, "synthesized", result.design.K)
    tube = design_tube(s, new_loop, obstacles, workspace, None, synthesized_contraction(problem, result))
    return Tightening("synthesized", tube.radius, dict(tube.scales),
                      Guarantee("horizon", bound=tube.radius.bound, gain="synthesized", share=share), new_loop, tube)


def compare_with(s: Scenario, loop: ClosedLoop, obstacles: list[Obstacle], workspace: Workspace | None) -> Tightening:
    """The ``compare_with`` gain of a synthesize scenario, with its own erosion-optimal metric and tube."""
    if not isinstance(s.feedback, SynthesizeFeedback) or s.feedback.compare_with is None:
        raise ValueError("compare-with needs feedback: synthesize with a compare_with gain")
    new_loop = _with_gain(loop, "linear", s.feedback.compare_with.K)
    tube = design_tube(s, new_loop, obstacles, workspace, None)
    return Tightening("compare-with", tube.radius, dict(tube.scales),
                      Guarantee("horizon", bound=tube.radius.bound, gain="compare_with"), new_loop, tube)


def tightening(rule: str, s: Scenario, loop: ClosedLoop, design: Tube,
               obstacles: list[Obstacle], workspace: Workspace | None) -> Tightening:
    """The named rule for a scenario whose tube design is ``design``."""
    if rule == "none":
        return Tightening("none", _zero, dict(design.scales), Guarantee("none"))
    if rule == "erosion":
        return bound_rule("theorem1", s, loop, design, obstacles, workspace)
    if rule == "gaussian":
        return bound_rule("gaussian", s, loop, design, obstacles, workspace)
    if rule == "gaussian-pointwise":
        return gaussian_pointwise(np.linspace(0.0, float(s.horizon.T), s.horizon.intervals + 1), s.tube.delta,
                                  loop, obstacles, workspace)
    if rule == "euclidean-shortcut":
        return euclidean_shortcut(loop, design)
    if rule == "synthesized":
        return synthesized(s, loop, design, obstacles, workspace)
    if rule == "compare-with":
        return compare_with(s, loop, obstacles, workspace)
    raise ValueError(f"unknown rule {rule!r}; expected one of {', '.join(RULES)}")
