"""What a receding-horizon simulation found (``erosion mpc``, docs/theory.md §15): runs, plans, counts.

Schema-free; written by :func:`erosion_cli.io.results.save_receding`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import stats

#: How the report and the file state what the closed loop is guaranteed (docs/theory.md §15).
RECEDING_GUARANTEE = (
    "each plan j is certified by its own tube at delta_j (the tube starts at the sampled state, Theorem 1 "
    "conditionally on it); the executed path follows plan j only while plan j's tube holds it out of every "
    "set, so P(collision of the executed path) <= sum_j delta_j <= delta (union bound over the plans, whose "
    "number and levels are fixed before any noise is drawn); a replan that fails keeps the previous plan, "
    "still certified by its tube, and spends nothing")

#: What is stored instead when the rate is not certified (declared or sampled): the tubes prove nothing.
RECEDING_NO_GUARANTEE = ("none: the contraction rate is not certified (declared or sampled), so no plan's tube is "
                         "proved and the executed path has no guarantee; the counts below are the only evidence")

#: What the closed-loop counts are.
RECEDING_ESTIMATE_NOTE = (
    "collision counts over the simulated closed-loop runs are Monte-Carlo ESTIMATES, checked at the fine grid "
    "times only (no crossing estimate between them); the Clopper-Pearson bounds are 95 % confidence statements")


@dataclass(frozen=True)
class RecedingRuns:
    """The closed-loop runs of a receding-horizon simulation.

    Shapes: R runs, J plans per run, N intervals, n states, p inputs; a plan that starts at node
    ``s`` holds NaN before it. Times in seconds.

    Attributes
    ----------
    t : ndarray, shape (N+1,)
        Node times.
    replan_every : int
        K, intervals between replans.
    plan_start : ndarray of int, shape (J,)
        The node at which each plan starts (0, K, 2K, …).
    delta, delta_plan : float
        The scenario's δ and the level δ_j = δ / J of every plan.
    executed_x : ndarray, shape (R, N+1, n)
        The executed (stochastic) state at the nodes.
    plan_x : ndarray, shape (R, J, N+1, n)
        Each plan's nominal states (NaN before its start, and for a replan that failed).
    plan_u, plan_x_ref : ndarray, shapes (R, J, N, p), (R, J, N, n)
        Each plan's held input and reference.
    accepted : ndarray of bool, shape (R, J)
        The plan was solved and its witness is clear (plan 0: the first solve); False: the
        previous plan was kept.
    solve_s : ndarray, shape (R, J)
        IPOPT wall time of each plan's solve.
    iterations : ndarray of int, shape (R, J)
    collided : ndarray of bool, shape (R,)
        The executed path entered a set at a fine grid time.
    tube_exit : ndarray of bool, shape (R,)
        The executed path left the tube of the plan it was following at a fine grid time.
    cold_s : ndarray, shape (c,)
        IPOPT times of the same replans of the first run solved cold (from the straight line,
        default options), for the warm-start gain.
    substeps : int
        Fine steps per interval of the simulation and of the collision check.
    seed : int
    certified : bool
        The contraction rate is certified (every plan's tube is then proved).
    solve_cpu_s : ndarray, shape (R, J)
        CPU time of this process in each plan's solve (the wall time grows with the machine's load,
        the CPU time hardly); column 0 is NaN when the first plan took more than one solver call.
    cold_cpu_s : ndarray, shape (c,)
        CPU times of the cold solves of ``cold_s``.
    window : int
        W, intervals each replan re-solved (it follows the plan it replaced after them); 0: the whole
        remaining horizon.
    """

    t: np.ndarray
    replan_every: int
    plan_start: np.ndarray
    delta: float
    delta_plan: float
    executed_x: np.ndarray
    plan_x: np.ndarray
    plan_u: np.ndarray
    plan_x_ref: np.ndarray
    accepted: np.ndarray
    solve_s: np.ndarray
    iterations: np.ndarray
    collided: np.ndarray
    tube_exit: np.ndarray
    cold_s: np.ndarray
    substeps: int
    seed: int
    certified: bool
    solve_cpu_s: np.ndarray
    cold_cpu_s: np.ndarray
    window: int = 0

    @property
    def guarantee(self) -> str:
        """What the executed path is guaranteed (docs/theory.md §15.2)."""
        return RECEDING_GUARANTEE if self.certified else RECEDING_NO_GUARANTEE

    @property
    def runs(self) -> int:
        """R."""
        return int(self.collided.size)

    @property
    def collisions(self) -> stats.BinomialSummary:
        """Collisions over the runs with their Clopper–Pearson bounds."""
        return stats.BinomialSummary.of(int(self.collided.sum()), self.runs, self.delta)

    @property
    def warm_s(self) -> np.ndarray:
        """Wall times of the replans' solves (plans after the first), (R (J − 1),)."""
        return self.solve_s[:, 1:].ravel()

    @property
    def warm_cpu_s(self) -> np.ndarray:
        """CPU times of the replans' solves (plans after the first), (R (J − 1),)."""
        return self.solve_cpu_s[:, 1:].ravel()

    def warm_start_gain(self, cpu: bool = False) -> float:
        """Median cold time over the median warm time of the same replans (the first runs', solved both ways).

        NaN when no replan was also solved cold.
        """
        cold = self.cold_cpu_s if cpu else self.cold_s
        if not cold.size or self.plan_start.size < 2:
            return float("nan")
        runs = -(-cold.size // (self.plan_start.size - 1))
        warm = (self.solve_cpu_s if cpu else self.solve_s)[:runs, 1:].ravel()
        return float(np.median(cold) / np.median(warm))
