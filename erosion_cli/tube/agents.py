"""Per-agent tubes for swarms (``tube.split: agents``, docs/theory.md §12).

When neither the closed loop nor the noise couples the agents, agent a's
deviation ``e_a = X_a − x_a`` on its own states is an SDE of its own, and
Theorem 1 gives it its own tube ``‖e_a‖_{P_a} ≤ r_a(t)`` at level ``δ/k``,
with its own rate, metric, σ_{P_a} and ``n_a`` (its number of states). By
Boole's inequality all k tubes hold together with probability ``≥ 1 − δ``.

On that intersection a set in coordinates ``z = C x`` (C split by agent into
``C_a``, the columns of agent a's states) moves by at most

    ‖C e‖ ≤ Σ_a ‖C_a e_a‖ ≤ Σ_a r_a(t) · sqrt(λmax(C_a P_a⁻¹ C_aᵀ))

(the triangle inequality, then §3.4 per agent): each set's depth is a sum of
per-agent terms, ``scales[set][a] · r_a(t)``. An obstacle of agent a has one
term; the separation of agents i and j, whose distance
``(‖p_i − p_j‖ − D)/√2`` lives in ``C = (S_i − S_j)/√2``, has
``(d_i(t) + d_j(t))/√2`` with ``d_a = r_a · sqrt(λmax(S_a P_a⁻¹ S_aᵀ))`` the
extent of agent a's tube in its positions, so the OCP's constraint
``‖p_i − p_j‖ ≥ D + √2 · depth`` reads ``‖p_i − p_j‖ ≥ D + d_i + d_j``.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from .contraction import Contraction, decoupled_blocks, euclidean_measure, lmi_bound, lmi_contraction, \
    spectral_abscissa
from .details import LmiDetails
from .radius import ErosionObjective, TubeRadius, erosion_scale, resolve_bound, sigma_in_metric, with_bound


class AgentSplitError(ValueError):
    """The closed loop does not split into one block per agent (the message says why)."""


@dataclass(frozen=True)
class AgentTubes:
    """One tube per agent, each at level δ/k.

    Attributes
    ----------
    states : tuple of tuple of int
        State indices of each agent's block (increasing), disjoint, covering every state.
    contractions : tuple of Contraction
        Each agent's rate and metric ``P_a`` (n_a, n_a), over its own states in that order.
    radii : tuple of TubeRadius
        Each agent's radius ``r_a(t)``: ``n = n_a``, ``delta = δ/k``.
    scales : dict
        Per set name (obstacles, separations, ``'workspace'``): ndarray (k,), the depth per unit
        radius of each agent's tube in the set's coordinates (0 for an agent the set does not read).
    delta : float
        δ, the level of all k tubes together.
    positions : tuple of tuple of int
        Each agent's position coordinates (``separation.agents``), state indices.
    """

    states: tuple[tuple[int, ...], ...]
    contractions: tuple[Contraction, ...]
    radii: tuple[TubeRadius, ...]
    scales: dict[str, np.ndarray]
    delta: float
    positions: tuple[tuple[int, ...], ...]

    @property
    def k(self) -> int:
        """Number of agents."""
        return len(self.states)

    @property
    def n(self) -> int:
        """Number of states of the whole closed loop."""
        return sum(len(s) for s in self.states)

    def radius(self, t: np.ndarray | float) -> np.ndarray:
        """``r_a(t)`` of every agent, shape (k,) + shape of t, in each agent's P_a-norm."""
        return np.stack([np.asarray(r(t), float) for r in self.radii])

    def extents(self, C: np.ndarray) -> np.ndarray:
        """``sqrt(λmax(C_a P_a⁻¹ C_aᵀ))`` per agent (k,) for coordinates C (d, n); 0 where C reads none of a's states."""
        return agent_extents(self.states, [c.metric for c in self.contractions], C)

    def position_extents(self) -> np.ndarray:
        """Extent of each agent's unit P_a-ball in its own positions, ``sqrt(λmax(S_a P_a⁻¹ S_aᵀ))``, (k,)."""
        return np.array([erosion_scale(c.metric, _selector_in(pos, states))
                         for pos, states, c in zip(self.positions, self.states, self.contractions)])

    def position_depth(self, t: np.ndarray | float) -> np.ndarray:
        """``d_a(t) = r_a(t) · sqrt(λmax(S_a P_a⁻¹ S_aᵀ))``: how far each agent's position may deviate, (k,) + shape of t."""
        extents = self.position_extents()
        return extents.reshape((-1,) + (1,) * np.ndim(t)) * self.radius(t)

    def depth(self, name: str, t: np.ndarray | float) -> np.ndarray:
        """Depth of set ``name`` at times t: ``Σ_a scales[name][a] · r_a(t)`` over the agents it reads."""
        scales = self.scales[name]
        terms = [scales[a] * np.asarray(self.radii[a](t), float) for a in np.flatnonzero(scales)]
        return np.sum(terms, axis=0) if terms else np.zeros(np.shape(t))

    def state_extent(self, t: np.ndarray) -> np.ndarray:
        """Extent of each agent's tube along each of its states, ``r_a(t) sqrt((P_a⁻¹)_jj)``, shape (n, len t)."""
        t = np.asarray(t, float)
        out = np.zeros((self.n, t.size))
        for states, c, r in zip(self.states, self.contractions, self.radii):
            out[list(states)] = np.outer(np.sqrt(np.diag(np.linalg.inv(c.metric))), r(t))
        return out

    def applied_deviation(self, K: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Largest deviation of each applied input ``K (X − x)`` on the intersection of the tubes, (p, len t).

        ``|k_iᵀ e| ≤ Σ_a |k_{i,a}ᵀ e_a| ≤ Σ_a r_a(t) sqrt(k_{i,a} P_a⁻¹ k_{i,a}ᵀ)``.
        """
        t = np.asarray(t, float)
        out = np.zeros((K.shape[0], t.size))
        for states, c, r in zip(self.states, self.contractions, self.radii):
            K_a = K[:, list(states)]
            M = K_a @ np.linalg.solve(c.metric, K_a.T)
            out += np.outer(np.sqrt(np.maximum(np.diag(M), 0.0)), r(t))
        return out

    def metric(self) -> np.ndarray:
        """The block-diagonal metric (n, n) with every agent's ``P_a`` on its states."""
        P = np.zeros((self.n, self.n))
        for states, c in zip(self.states, self.contractions):
            P[np.ix_(states, states)] = c.metric
        return P

    def agent_of_state(self) -> np.ndarray:
        """The agent of each state, shape (n,)."""
        out = np.zeros(self.n, dtype=np.int64)
        for a, states in enumerate(self.states):
            out[list(states)] = a
        return out


def _selector_in(axes: tuple[int, ...], states: tuple[int, ...]) -> np.ndarray:
    """Selector (d, n_a) of the state indices ``axes`` among an agent's ``states``."""
    C = np.zeros((len(axes), len(states)))
    C[np.arange(len(axes)), [states.index(i) for i in axes]] = 1.0
    return C


def agent_extents(states: tuple[tuple[int, ...], ...], metrics: list[np.ndarray], C: np.ndarray) -> np.ndarray:
    """``sqrt(λmax(C_a P_a⁻¹ C_aᵀ))`` per agent (k,), C_a the columns of C (d, n) on agent a's states.

    0 for an agent whose states C does not read.
    """
    out = np.zeros(len(states))
    for a, (members, P_a) in enumerate(zip(states, metrics)):
        C_a = C[:, list(members)]
        if np.any(C_a != 0):
            out[a] = erosion_scale(P_a, C_a)
    return out


def _coupling_path(coupled: np.ndarray, sources: tuple[int, ...], targets: set[int]) -> list[int]:
    """A shortest path of states from one of ``sources`` to one of ``targets`` in the coupling graph."""
    parent = {s: -1 for s in sources}
    queue = deque(sources)
    while queue:
        i = queue.popleft()
        if i in targets:
            path = [i]
            while parent[path[-1]] != -1:
                path.append(parent[path[-1]])
            return path[::-1]
        for j in np.flatnonzero(coupled[i]):
            if int(j) not in parent:
                parent[int(j)] = i
                queue.append(int(j))
    raise AssertionError("no coupling path between states of one block")  # pragma: no cover


def _edge(A: np.ndarray, gg: np.ndarray, i: int, j: int, names: tuple[str, ...]) -> str:
    """What couples states i and j, in words."""
    if A[i, j] != 0:
        return f"A_cl[{names[i]}, {names[j]}] = {A[i, j]:.4g}"
    if A[j, i] != 0:
        return f"A_cl[{names[j]}, {names[i]}] = {A[j, i]:.4g}"
    return f"noise (g g^T)[{names[i]}, {names[j]}] = {gg[i, j]:.4g}"


def agent_blocks(A: np.ndarray, noise: np.ndarray, positions: list[tuple[int, ...]],
                 names: tuple[str, ...]) -> list[tuple[int, ...]]:
    """Each agent's states: the decoupled blocks (``contraction.decoupled_blocks``) that hold its positions.

    Parameters
    ----------
    A : ndarray, shape (n, n)
        Closed-loop drift matrix.
    noise : ndarray, shape (n, m)
    positions : list of tuple of int
        Each agent's position coordinates (state indices).
    names : tuple of str
        State names, for the message.

    Returns
    -------
    list of tuple of int
        Agent a's states, increasing.

    Raises
    ------
    AgentSplitError
        When a block holds positions of two agents (naming a path of states that couples them and
        what couples each pair) or states of no agent.
    """
    gg = noise @ noise.T
    blocks = decoupled_blocks(A, noise)
    block_of = {i: b for b, members in enumerate(blocks) for i in members}
    owner: dict[int, int] = {}
    for a, pos in enumerate(positions):
        for i in pos:
            other = owner.setdefault(block_of[i], a)
            if other != a:
                coupled = (np.abs(A) + np.abs(A.T) + np.abs(gg)) > 0
                path = _coupling_path(coupled, positions[other], set(pos))
                edges = "; ".join(_edge(A, gg, i, j, names) for i, j in zip(path, path[1:]))
                raise AgentSplitError(
                    f"agents {other} and {a} are coupled through states {' - '.join(names[s] for s in path)} "
                    f"({edges}): a tube per agent needs a closed loop and a noise that couple no state of one "
                    f"agent to another's")
    orphans = [i for b, members in enumerate(blocks) if b not in owner for i in members]
    if orphans:
        raise AgentSplitError(f"states {[names[i] for i in orphans]} are coupled to no agent's positions: every "
                              f"state must belong to exactly one agent's tube (separation.agents)")
    return [tuple(sorted(i for b, members in enumerate(blocks) if owner.get(b) == a for i in members))
            for a in range(len(positions))]


def _agent_selectors(selectors: dict[str, np.ndarray], states: tuple[int, ...]) -> list[np.ndarray]:
    """The distinct non-zero parts ``C_a`` (d, n_a) of the sets' coordinates on one agent's states.

    Two parts with the same ``C_aᵀ C_a`` have the same extent for every metric (and the
    same SDP constraint), so they count once (a separation reads ``±S_a/√2``).
    """
    out, grams = [], []
    for C in selectors.values():
        C_a = C[:, list(states)]
        if not np.any(C_a != 0):
            continue
        gram = C_a.T @ C_a
        if not any(np.array_equal(gram, g) for g in grams):
            grams.append(gram)
            out.append(C_a)
    return out


def _design_agent(A_a: np.ndarray, objective: str, problem: ErosionObjective) -> tuple[Contraction, TubeRadius]:
    """One agent's certified contraction of its block ``A_a`` (n_a, n_a) and its tube with ``problem.bound``."""
    c = lmi_contraction(A_a, objective, problem)
    eps, w = resolve_bound(problem.epsilon, problem.window, c.rate, problem.n, problem.T, problem.delta)
    theorem1 = TubeRadius(c=c.rate, sigma=sigma_in_metric(problem.noise, c.metric), n=problem.n, T=problem.T,
                          delta=problem.delta, epsilon=eps, window=w)
    return c, with_bound(theorem1, problem.bound, A_a, problem.noise, c.metric)


def _block_design(A: np.ndarray, noise: np.ndarray, states: tuple[int, ...], selectors: dict[str, np.ndarray],
                  designed: dict[tuple, tuple[Contraction, TubeRadius]], settings: dict,
                  objective: str) -> tuple[Contraction, TubeRadius]:
    """One agent's contraction and tube (``settings``: T, delta = δ/k, epsilon, window, bound), kept in
    ``designed`` by what determines it, so identical agents are designed once."""
    ix = np.ix_(states, states)
    A_a, g_a = A[ix], noise[list(states), :]
    # Without the columns of the other agents' noise: the same g_a g_aᵀ (one zero column for a noiseless agent).
    g_a = g_a[:, np.any(g_a != 0, axis=0) | (np.arange(g_a.shape[1]) == 0)]
    parts = _agent_selectors(selectors, states)
    key = (A_a.shape, A_a.tobytes(), (g_a @ g_a.T).tobytes(), tuple(sorted((C.T @ C).tobytes() for C in parts)))
    if key not in designed:
        problem = ErosionObjective(noise=g_a, n=len(states), selectors=parts or [np.eye(len(states))], A=A_a,
                                   **settings)
        designed[key] = _design_agent(A_a, objective, problem)
    return designed[key]


def design_agent_tubes(A: np.ndarray, noise: np.ndarray, positions: list[tuple[int, ...]],
                       selectors: dict[str, np.ndarray], objective: str, T: float, delta: float,
                       epsilon: float | str, window: float | str,
                       names: tuple[str, ...], bound: str = "theorem1") -> tuple[Contraction, AgentTubes, float]:
    """Every agent's certified contraction (its LMI) and its tube at δ/k; identical agents are solved once.

    Parameters
    ----------
    A : ndarray, shape (n, n)
        Linear closed-loop drift matrix.
    noise : ndarray, shape (n, m)
    positions : list of tuple of int
        Each agent's position coordinates.
    selectors : dict
        Coordinates C (d, n) of every set, by name.
    objective : {'erosion', 'rate'}
        As in :func:`erosion_cli.tube.contraction.lmi_contraction`, per agent.
    T, delta : float
        Horizon (s) and the level of all tubes together.
    epsilon, window : float or 'auto'
        The bound's free parameters, resolved per agent.
    names : tuple of str
        State names.
    bound : {'theorem1', 'gaussian', 'auto'}
        ``tube.bound``, per agent (each agent's block is linear with additive noise).

    Returns
    -------
    (contraction, tubes, seconds)
        The joint contraction (the block-diagonal metric of the agents' metrics, its rate
        recomputed from it by :func:`~erosion_cli.tube.contraction.lmi_bound`, the largest agent rate), the agents'
        tubes, and the time of the agents' LMIs.

    Raises
    ------
    AgentSplitError
        See :func:`agent_blocks`.
    """
    start = time.perf_counter()
    blocks = agent_blocks(A, noise, positions, names)
    k = len(blocks)
    designed: dict[tuple, tuple[Contraction, TubeRadius]] = {}
    contractions, radii = [], []
    for states in blocks:
        c, r = _block_design(A, noise, states, selectors, designed,
                             dict(T=T, delta=delta / k, epsilon=epsilon, window=window, bound=bound), objective)
        contractions.append(c)
        radii.append(r)
    states = tuple(blocks)
    metrics = [c.metric for c in contractions]
    scales = {name: agent_extents(states, metrics, C) for name, C in selectors.items()}
    tubes = AgentTubes(states, tuple(contractions), tuple(radii), scales, delta, tuple(positions))
    return _joint_contraction(A, tubes, objective, len(designed), list(selectors), T), tubes, time.perf_counter() - start


def _joint_contraction(A: np.ndarray, tubes: AgentTubes, objective: str, distinct: int, names: list[str],
                       T: float) -> Contraction:
    """The block-diagonal metric of the agents' tubes with its rate recomputed by :func:`lmi_bound`, and details."""
    P = tubes.metric()
    sizes = "/".join(map(str, sorted({len(b) for b in tubes.states})))
    inner = sorted({c.details.structure for c in tubes.contractions})
    bound = lmi_bound(A, P)
    details = LmiDetails(
        fastest_rate=max(float(c.details.fastest_rate) for c in tubes.contractions),
        spectral_abscissa=spectral_abscissa(A), euclidean_measure=float(euclidean_measure(A)), objective=objective,
        structure=(f"split into {tubes.k} agent tubes of {sizes} states ({distinct} distinct LMI design(s)); "
                   f"within an agent: {' or '.join(inner)}"),
        max_erosion=max((float(np.max(tubes.depth(name, T))) for name in names), default=0.0), split="agents",
        measure_raw=bound.raw, rounding_allowance=bound.allowance)
    return Contraction(rate=bound.rate, method="lmi", metric=P, certified=True, details=details)
