"""The checks a plan must pass to be accepted, whatever found it (docs/theory.md §5, §16).

A plan (nodes, held inputs and references) is accepted only when its dense
replay keeps it outside every inflated set, every premise of the guarantee
holds on it (:func:`erosion_cli.ocp.premises.check_premises`) and, with screened
pairwise separations, every pair meets its node rule at every node
(:mod:`erosion_cli.ocp.screening`, the premise ``screened_pairs``). None of these
reads the NLP that produced the plan: :func:`erosion_cli.ocp.solver.solve` applies
them to the joint solver's plans, :mod:`erosion_cli.ocp.decomposition` to a plan
assembled agent by agent, with the same code.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from . import screening
from .clearance import DenseCheck, MotionGroup, dense_check, state_groups, witness_clearance, witness_path
from ..geometry.sets import separation_indices
from ..model.models import ClosedLoop
from .problem import Erosion, OcpProblem, TubeBounds
from .premises import PremiseCheck, Premises, check_premises


@dataclass(frozen=True)
class PlanChecks:
    """The acceptance checks of one problem.

    Attributes
    ----------
    problem : OcpProblem
    loop : ClosedLoop
    groups : list of MotionGroup
        Motion groups of the sets' coordinates, in the order of
        :func:`erosion_cli.ocp.clearance.state_groups` of the problem's sets.
    group_of_set : list of list of (int, float)
        Each set's margin groups (indices into ``groups``) and weights.
    eta : float
        The margins' smoothing η (units of the sets' coordinates).
    screened : tuple of int
        The sets checked by their node rule (the pairwise separations), indices into ``problem.sets``.
    dense_substeps, rk4_steps : int
        The witness's fine steps per interval and the RK4 steps of a nonlinear replay.

    A plan is any object with ``t`` (N+1,), ``x`` (N+1, n), ``u`` (N, p) and ``x_ref`` (N, n).
    """

    problem: OcpProblem
    loop: ClosedLoop
    groups: list[MotionGroup]
    group_of_set: list[list[tuple[int, float]]]
    eta: float
    screened: tuple[int, ...]
    dense_substeps: int
    rk4_steps: int

    def screen(self, erosion: Erosion, plan) -> tuple[np.ndarray, np.ndarray]:
        """Node slack of every screened set (len screened, N+1) on a plan, and the (set, node) items near activity.

        The margins are the plan's own motion bounds (:func:`erosion_cli.ocp.screening.node_margins`).
        """
        margins = screening.node_margins(self.loop, self.groups, self.problem.h, self.eta, plan.x, plan.u,
                                         plan.x_ref)
        sets = list(self.problem.sets)
        slack = screening.node_slack(sets, self.screened, self.group_of_set, plan.x, erosion.sets, margins)
        required = screening.required_clearance(sets, self.screened, self.group_of_set, erosion.sets, margins)
        return slack, screening.near_items(self.screened, slack, required)

    def pair_check(self, erosion: Erosion, plan, rows: int) -> screening.PairCheck:
        """Every screened pair's node rule at every node of a plan; ``rows``: items that had rows in the NLP."""
        if not self.screened:
            return screening.pair_check([], (), np.zeros((0, 0)), 0)
        slack, _ = self.screen(erosion, plan)
        return screening.pair_check(list(self.problem.sets), self.screened, slack, rows)

    def with_pair_premise(self, premises: Premises, erosion: Erosion, plan, rows: int) -> Premises:
        """``premises`` and, with screened pairs, the premise ``screened_pairs`` of :meth:`pair_check`.

        Its margin is the least node slack (the pair's coordinates) at the worst pair and node's time.
        """
        if not self.screened:
            return premises
        pairs = self.pair_check(erosion, plan, rows)
        pair = PremiseCheck("screened_pairs", pairs.min_slack, pairs.worst, float(self.problem.t[pairs.worst_node]))
        return replace(premises, checks=premises.checks + (pair,))

    def witness(self, plan, bounds: TubeBounds) -> DenseCheck:
        """The dense replay of a plan against every inflated set."""
        return dense_check(self.loop, plan.t, plan.x[0], plan.u, plan.x_ref, list(self.problem.sets), bounds.depth,
                           self.dense_substeps, self.rk4_steps)

    def check(self, plan, erosion: Erosion, bounds: TubeBounds, rows: int) -> tuple[DenseCheck, Premises]:
        """The dense replay and every premise (with ``screened_pairs``) of a plan.

        Parameters
        ----------
        plan : Plan
        erosion : Erosion
            The node erosion the pairs' node rules take.
        bounds : TubeBounds
            The tube's depth, extent and applied deviation at any times.
        rows : int
            Screened items that had rows in the NLP (recorded, not checked).
        """
        times, x = witness_path(self.loop, plan.t, plan.x[0], plan.u, plan.x_ref, self.dense_substeps,
                                self.rk4_steps)
        dense = witness_clearance(times, x, list(self.problem.sets), bounds.depth, self.dense_substeps)
        premises = check_premises(self.problem, self.loop, plan.t, plan.x, plan.u, plan.x_ref, bounds, times, x)
        return dense, self.with_pair_premise(premises, erosion, plan, rows)


def plan_checks(problem: OcpProblem, loop: ClosedLoop, groups: list[MotionGroup], eta: float,
                dense_substeps: int, rk4_steps: int, screen: bool = True) -> PlanChecks:
    """The :class:`PlanChecks` of a problem: each set's margin groups found among ``groups``.

    ``screen``: the pairwise separations are checked by their node rule (False: none is screened).
    """
    axes_groups = state_groups(list(problem.sets))
    group_of_set = [[(axes_groups.index(axes), w) for axes, w in st.margin_groups()] for st in problem.sets]
    screened = separation_indices(list(problem.sets)) if screen else ()
    return PlanChecks(problem, loop, groups, group_of_set, eta, screened, dense_substeps, rk4_steps)
