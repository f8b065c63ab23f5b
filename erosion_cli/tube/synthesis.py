"""The feedback gain and the metric designed together, for linear models (docs/theory.md §6).

For ``ẋ = A x + B w`` with ``w = u + K (x − x_ref)`` the deviation from the
nominal trajectory obeys ``de = (A + BK) e dt + g dW``. With ``Q = P⁻¹`` and
``Y = K Q`` the contraction condition ``P(A+BK) + (A+BK)ᵀP ⪯ 2cP`` reads

    ``A Q + Q Aᵀ + B Y + Yᵀ Bᵀ ⪯ 2 c Q``,

linear in ``(Q, Y)`` for a fixed rate ``c``. The erosion does not change when
``P`` is scaled, so ``σ_P ≤ 1`` is imposed as ``[[I, gᵀ], [g, Q]] ⪰ 0``; then
``r_P(T) ≤ f(c)`` with ``f(c) = r_P(T)/σ_P`` from the tube formula. The extent of
the unit P-ball in obstacle coordinates ``z = C x`` is bounded by
``C Q Cᵀ ⪯ t I`` and the applied input's deviation per unit P-radius,
``sqrt(k_i P⁻¹ k_iᵀ) = sqrt(y_i Q⁻¹ y_iᵀ)``, by ``[[s_i², y_i], [y_iᵀ, Q]] ⪰ 0``. For
each ``c`` the SDP minimises ``t`` subject to ``f(c) s_i ≤ share · h_i`` (``h_i``
the applied input's half-range); the erosion ``f(c) sqrt(t)`` is then searched
over ``c`` (1-D) and ``K = Y Q⁻¹``.

Every candidate is scored from its ``(K, P)`` alone: the rate is recomputed as
``μ_P(A + BK)`` with its rounding allowance (:func:`erosion_cli.tube.contraction.lmi_bound`), the erosion and the input shares from the tube formula at that
rate. What is stored is therefore certified whatever the SDP solver's
tolerance; the LMI is solved with a small margin so that the recomputed rate
does not exceed the one searched.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import minimize_scalar

from .contraction import (
    MAX_CONDITION,
    Contraction,
    decoupled_blocks,
    fastest_block_metric,
    lmi_contraction,
    lmi_bound,
    lmi_details,
)
from .sdp import ConicProgram, bmat
from .radius import ErosionObjective, applied_input_scales, sigma_in_metric

#: Relative margin of the LMI's rate and of the input bounds in the SDP, so that the
#: recomputed rate and input shares stay within what was searched despite the solver's tolerance.
MARGIN = 1e-6


class SynthesisError(ValueError):
    """No design: ``field`` is the scenario field to change, e.g. ``('feedback', 'input_share')``."""

    def __init__(self, message: str, field: tuple[str, ...]):
        super().__init__(message)
        self.field = field


@dataclass(frozen=True)
class SynthesisProblem:
    """Everything the synthesis needs.

    Attributes
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, p)
        The open loop ``ẋ = A x + B w``.
    objective : ErosionObjective
        Noise, horizon, δ, ε, Δt and the obstacles' coordinate maps.
    half_ranges : ndarray, shape (p,)
        ``(upper − lower)/2`` of each applied input.
    share : float
        Largest fraction of each half-range the feedback may use on the tube's edge, in (0, 1).
    gain_bound : float or None
        Upper bound on ``‖K‖₂``.
    """

    A: np.ndarray
    B: np.ndarray
    objective: ErosionObjective
    half_ranges: np.ndarray
    share: float
    gain_bound: float | None = None


@dataclass(frozen=True)
class GainAssessment:
    """A gain with its metric and what they give on a scenario.

    Attributes
    ----------
    K : ndarray, shape (p, n)
    P : ndarray, shape (n, n)
    rate : float
        ``μ_P(A + BK)``, 1/s.
    erosion : float
        Largest erosion depth over the horizon in obstacle coordinates.
    input_shares : ndarray, shape (p,)
        ``r_P(T) · sqrt(k_i P⁻¹ k_iᵀ) / h_i``: the feedback's largest share of each half-range on the tube event.
    """

    K: np.ndarray
    P: np.ndarray
    rate: float
    erosion: float
    input_shares: np.ndarray


@dataclass(frozen=True)
class Synthesis:
    """The synthesized design.

    Attributes
    ----------
    design : GainAssessment
        The gain, its metric, the recomputed rate, the erosion and the input shares.
    rate_searched : float
        The rate ``c`` of the SDP that produced it (``design.rate ≤ rate_searched``).
    candidates : int
        Rates tried in the search.
    blocks : str
        The block structure used, in words.
    """

    design: GainAssessment
    rate_searched: float
    candidates: int
    blocks: str


def input_shares(problem: SynthesisProblem, K: np.ndarray, P: np.ndarray, c: float) -> np.ndarray:
    """Feedback's share of each applied half-range on the tube's edge at T, shape (p,)."""
    r_T = sigma_in_metric(problem.objective.noise, P) * problem.objective.radius_per_sigma(c)
    return r_T * applied_input_scales(K, P) / problem.half_ranges


def assess_gain(problem: SynthesisProblem, K: np.ndarray) -> GainAssessment:
    """A given gain with its own erosion-optimal metric (the ``lmi`` method on ``A + BK``)."""
    K = np.asarray(K, float)
    c = lmi_contraction(problem.A + problem.B @ K, "erosion", problem.objective)
    return GainAssessment(K, c.metric, c.rate, float(c.details["max_erosion"]),
                          input_shares(problem, K, c.metric, c.rate))


@dataclass(frozen=True)
class _Blocks:
    """States (and the inputs acting on them) that neither A, B, g nor an obstacle's coordinates couple."""

    states: list[tuple[int, ...]]
    inputs: list[tuple[int, ...]]
    representative: list[int]

    @classmethod
    def of(cls, problem: SynthesisProblem) -> "_Blocks":
        """Blocks of the graph joining states that A, a shared input, g gᵀ or an obstacle map's row couple."""
        A, B, g = problem.A, problem.B, problem.objective.noise
        coupling = np.abs(A) + np.abs(B) @ np.abs(B).T
        for C in problem.objective.selectors:
            coupling = coupling + np.abs(C).T @ np.abs(C)
        states = decoupled_blocks(coupling, g)
        inputs = [tuple(int(j) for j in np.flatnonzero(np.any(B[list(b), :] != 0, axis=0))) for b in states]
        gg = g @ g.T
        keys = [(A[np.ix_(b, b)], B[np.ix_(b, i)], gg[np.ix_(b, b)], problem.half_ranges[list(i)],
                 [(C.shape, C.tobytes()) for C in _block_selectors(problem, b)]) for b, i in zip(states, inputs)]
        representative = []
        for k, key in enumerate(keys):
            match = next((r for r in sorted(set(representative)) if _same(keys[r], key)), k)
            representative.append(match)
        return cls(states, inputs, representative)

    def describe(self) -> str:
        """In words, for the output and the result file."""
        if len(self.states) == 1:
            return "one coupled block"
        sizes = sorted({len(b) for b in self.states})
        return (f"{len(self.states)} decoupled blocks of size {'/'.join(map(str, sizes))}, "
                f"{len(set(self.representative))} distinct SDP(s) per rate")


def _same(a: tuple, b: tuple) -> bool:
    """Whether two blocks' (A_b, B_b, g gᵀ_b, half-ranges, obstacle maps) are identical."""
    return all(x.shape == y.shape and np.array_equal(x, y) for x, y in zip(a[:4], b[:4])) and a[4] == b[4]


def _block_selectors(problem: SynthesisProblem, block: tuple[int, ...]) -> list[np.ndarray]:
    """Each obstacle coordinate map restricted to a block (rows that touch it), (d_b, n_b) each."""
    out = []
    for C in problem.objective.selectors:
        rows = np.any(C[:, list(block)] != 0, axis=1)
        if rows.any():
            out.append(C[np.ix_(rows, list(block))])
    return out


def _block_sdp(problem: SynthesisProblem, block: tuple[int, ...], inputs: tuple[int, ...], c: float,
               bounds: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(Q_b, Y_b) minimising the block's erosion scale at rate c with the input bounds, or None if infeasible."""
    b, i = list(block), list(inputs)
    A_b, B_b = problem.A[np.ix_(b, b)], problem.B[np.ix_(b, i)]
    g_b = problem.objective.noise[b, :]
    g_b = g_b[:, np.any(g_b != 0, axis=0)]
    n_b, p_b = len(b), len(i)
    prog = ConicProgram()
    Q = prog.symmetric(n_b)
    Y = prog.variable(p_b, n_b)
    t = prog.variable()
    M = A_b @ Q + B_b @ Y
    rate = c - MARGIN * max(1.0, abs(c))
    prog.psd(2 * rate * Q - M - M.T)
    prog.psd(bmat([[np.eye(g_b.shape[1]), g_b.T], [g_b, Q]]))  # σ_P ≤ 1 on this block
    scale = float(np.linalg.eigvalsh(g_b @ g_b.T).max())
    prog.psd(MAX_CONDITION * scale * np.eye(n_b) - Q)  # bounded, so the SDP has a solution
    for C in _block_selectors(problem, block):
        prog.psd(t * np.eye(C.shape[0]) - C @ Q @ C.T)
    for k in range(p_b):
        prog.psd(bmat([[np.array([[bounds[k] ** 2]]), Y[k:k + 1, :]], [Y[k:k + 1, :].T, Q]]))
    if problem.gain_bound is not None and p_b:
        # Q ⪰ αI and K Q Kᵀ ⪯ κ² α I give K Kᵀ ⪯ κ² I: sufficient, linear in (Q, Y, α).
        alpha = prog.variable()
        kappa = problem.gain_bound * (1 - MARGIN)
        prog.psd(Q - alpha * np.eye(n_b))
        prog.psd(bmat([[(kappa ** 2 * alpha) * np.eye(p_b), Y], [Y.T, Q]]))
    sol = prog.minimize(t)
    if not sol.ok:
        return None
    return sol.value(Q), sol.value(Y)


def _candidate(problem: SynthesisProblem, blocks: _Blocks, c: float) -> GainAssessment | None:
    """The design at rate c, scored from its (K, P) alone; None when infeasible or outside the bounds."""
    n, p = problem.B.shape
    f = problem.objective.radius_per_sigma(c)
    if not np.isfinite(f) or f <= 0:
        return None
    solved: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for r in sorted(set(blocks.representative)):
        bounds = problem.share * problem.half_ranges[list(blocks.inputs[r])] / f * (1 - 10 * MARGIN)
        result = _block_sdp(problem, blocks.states[r], blocks.inputs[r], c, bounds)
        if result is None:
            return None
        solved[r] = result
    Q, Y = np.zeros((n, n)), np.zeros((p, n))
    for b, i, r in zip(blocks.states, blocks.inputs, blocks.representative):
        Q[np.ix_(b, b)] = solved[r][0]
        if i:
            Y[np.ix_(i, b)] = solved[r][1]
    Q = 0.5 * (Q + Q.T)
    if np.linalg.eigvalsh(Q).min() <= 0:
        return None
    P = np.linalg.inv(Q)
    K = Y @ P
    # Scale-free otherwise: scaled so that σ_P is the Euclidean noise bound, as the lmi method's metrics are.
    g = problem.objective.noise
    P = 0.5 * (P + P.T) * (np.linalg.eigvalsh(g @ g.T).max() / sigma_in_metric(g, P) ** 2)
    rate = lmi_bound(problem.A + problem.B @ K, P).rate
    shares = input_shares(problem, K, P, rate)
    if np.any(shares > problem.share) or (problem.gain_bound is not None
                                          and np.linalg.norm(K, 2) > problem.gain_bound):
        return None
    return GainAssessment(K, P, rate, problem.objective.max_erosion(rate, P), shares)


def synthesize(problem: SynthesisProblem) -> Synthesis:
    """The gain and metric with the smallest erosion under the input-share bound.

    Rates on a geometric grid from ``−10³/T`` to ``−10⁻³/T``, and ``0``, ``1/(4T)``,
    ``1/(2T)``, ``1/T``, are scored; a bounded scalar search refines between the
    best grid point's neighbours. Identical decoupled blocks are solved once.

    Raises
    ------
    SynthesisError
        When a decoupled block has no noise (the normalisation σ_P ≤ 1 then
        does not fix the metric's scale), or when no rate gives a design
        within the bounds.
    """
    blocks = _Blocks.of(problem)
    g = problem.objective.noise
    for b in blocks.states:
        if not np.any(g[list(b), :]):
            raise SynthesisError(f"the states {list(b)} form a block without noise: synthesize needs noise on "
                                 "every decoupled block of states", ("noise", "g"))
    T = problem.objective.T
    grid = np.concatenate([-np.geomspace(1e3, 1e-3, 25) / T, [0.0, 0.25 / T, 0.5 / T, 1.0 / T]])
    cache: dict[float, GainAssessment | None] = {}

    def score(c: float) -> float:
        c = float(c)
        if c not in cache:
            cache[c] = _candidate(problem, blocks, c)
        return cache[c].erosion if cache[c] is not None else np.inf

    values = [score(c) for c in grid]
    k = int(np.argmin(values))
    if not np.isfinite(values[k]):
        raise SynthesisError(f"no gain meets the input share {problem.share:g} at any rate tried (c from "
                             f"{grid[0]:.3g} to {grid[-1]:.3g} 1/s): an unstable mode that no input reaches, or a "
                             "share too small for the noise; raise feedback.input_share or widen inputs.applied",
                             ("feedback", "input_share"))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    # Infeasible rates get a finite penalty above every feasible score, so the scalar search stays well defined.
    penalty = 10.0 * max(v for v in values if np.isfinite(v))
    minimize_scalar(lambda c: min(score(c), penalty), bounds=(float(lo), float(hi)), method="bounded",
                    options={"xatol": 1e-4 * (hi - lo)})
    c_best = min((c for c in cache if cache[c] is not None), key=lambda c: cache[c].erosion)
    return Synthesis(cache[c_best], c_best, len(cache), blocks.describe())


def tradeoff(problem: SynthesisProblem, shares: np.ndarray) -> list[Synthesis]:
    """The synthesis at each input share of ``shares`` (k,), in (0, 1): erosion against actuator use."""
    return [synthesize(replace(problem, share=float(x))) for x in shares]


def synthesized_contraction(problem: SynthesisProblem, synthesis: Synthesis,
                            compare: GainAssessment | None = None) -> Contraction:
    """The synthesized (c, P) as a certified LMI contraction of ``A + BK``, with the synthesis facts as details."""
    d = synthesis.design
    A_cl = problem.A + problem.B @ d.K
    structure, c_fast, _ = fastest_block_metric(A_cl, problem.objective)
    details = lmi_details(A_cl, structure, c_fast, "erosion")
    details.update(lmi_bound(A_cl, d.P).details())
    details.update({
        "max_erosion": d.erosion,
        "synthesized": True,
        "synthesis_input_share": problem.share,
        "synthesis_input_share_achieved": [float(x) for x in d.input_shares],
        "synthesis_half_ranges": [float(x) for x in problem.half_ranges],
        "synthesis_rate_searched": synthesis.rate_searched,
        "synthesis_candidates": synthesis.candidates,
        "synthesis_blocks": synthesis.blocks,
        "synthesis_gain_norm": float(np.linalg.norm(d.K, 2)),
    })
    if problem.gain_bound is not None:
        details["synthesis_gain_bound"] = problem.gain_bound
    if compare is not None:
        details.update({
            "compare_with_erosion": compare.erosion,
            "compare_with_input_share": [float(x) for x in compare.input_shares],
            "compare_with_rate": compare.rate,
            "compare_with_metric_condition": float(np.linalg.cond(compare.P)),
        })
    return Contraction(rate=d.rate, method="lmi", metric=d.P, certified=True, details=details)
