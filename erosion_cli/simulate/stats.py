"""Statistics of a Monte-Carlo validation (docs/theory.md §8).

Failures (collisions, tube exits) among N independent paths are binomial;
their probability is bounded with Clopper–Pearson (exact binomial) bounds. The
validation uses *one-sided* 95 % bounds: the upper bound certifies
``p < δ`` (for zero failures it is ``1 − 0.05^{1/N}``, docs/theory.md §8) and the
lower bound shows ``p > δ``. Each one-sided bound holds with 95 % confidence;
together they form a two-sided 90 % interval. The two-sided interval is
available from :func:`clopper_pearson` for display.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import betaincinv, stdtrit  # the quantiles of scipy.stats.beta and .t, without importing it

#: Confidence level of every bound and interval in a validation.
CONFIDENCE = 0.95

#: The verdicts of a Monte-Carlo count against its budget δ: statements at 95 % confidence, never proofs,
#: so "confirmed", not "certified" (the word of a proof: an LMI or interval certificate).
CONFIRMED = "confirmed"
INCONCLUSIVE = "inconclusive"
VIOLATED = "violated"
#: A verdict as every output words it (the level is part of the word: a Monte-Carlo statement).
_VERDICT_WORDS = {CONFIRMED: "confirmed at 95 %", VIOLATED: "violated at 95 %", INCONCLUSIVE: "inconclusive"}


def verdict_words(verdict: str) -> str:
    """``'confirmed at 95 %'``, ``'violated at 95 %'`` or ``'inconclusive'`` for a verdict of :func:`verdict`."""
    return _VERDICT_WORDS.get(verdict, verdict)


def _check_counts(k: int, n: int) -> None:
    if n < 1 or not 0 <= k <= n:
        raise ValueError(f"need 0 <= k <= n and n >= 1, got k = {k}, n = {n}")


def cp_upper(k: int, n: int, confidence: float = CONFIDENCE) -> float:
    """One-sided Clopper–Pearson upper confidence bound of a binomial probability.

    Parameters
    ----------
    k : int
        Failures observed.
    n : int
        Independent trials.
    confidence : float
        Confidence level in (0, 1).

    Returns
    -------
    float
        The ``confidence``-quantile of ``Beta(k + 1, n − k)``; 1 when ``k = n``
        and ``1 − (1 − confidence)^{1/n}`` when ``k = 0``.
    """
    _check_counts(k, n)
    alpha = 1.0 - confidence
    if k == n:
        return 1.0
    if k == 0:
        return float(-np.expm1(np.log(alpha) / n))
    return float(betaincinv(k + 1, n - k, confidence))


def cp_lower(k: int, n: int, confidence: float = CONFIDENCE) -> float:
    """One-sided Clopper–Pearson lower confidence bound of a binomial probability.

    Returns
    -------
    float
        The ``(1 − confidence)``-quantile of ``Beta(k, n − k + 1)``; 0 when
        ``k = 0`` and ``(1 − confidence)^{1/n}`` when ``k = n``.
    """
    _check_counts(k, n)
    alpha = 1.0 - confidence
    if k == 0:
        return 0.0
    if k == n:
        return float(np.exp(np.log(alpha) / n))
    return float(betaincinv(k, n - k + 1, alpha))


def clopper_pearson(k: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Two-sided Clopper–Pearson interval: one-sided bounds at ``(1 + confidence)/2`` each."""
    level = 0.5 * (1.0 + confidence)
    return cp_lower(k, n, level), cp_upper(k, n, level)


def verdict(k: int, n: int, delta: float, confidence: float = CONFIDENCE) -> str:
    """Compare a failure probability with its budget ``δ``.

    Returns
    -------
    {'confirmed', 'inconclusive', 'violated'}
        ``confirmed`` (at the confidence level) when the one-sided upper bound is below ``δ``,
        ``violated`` when the one-sided lower bound is above ``δ``,
        ``inconclusive`` otherwise (the data are consistent with ``p ≤ δ`` but
        too few paths were simulated to confirm it, or the rate is close to δ).
    """
    if cp_upper(k, n, confidence) < delta:
        return CONFIRMED
    if cp_lower(k, n, confidence) > delta:
        return VIOLATED
    return INCONCLUSIVE


def paths_to_confirm(delta: float, confidence: float = CONFIDENCE) -> int:
    """Smallest N for which zero failures in N paths confirm ``p < δ`` at the confidence level.

    That is the smallest N with ``1 − (1 − confidence)^{1/N} < δ``, i.e.
    ``N > log(1 − confidence) / log(1 − δ)`` (about ``3/δ`` at 95 %).
    """
    if not 0 < delta < 1:
        raise ValueError(f"delta must be in (0, 1), got {delta}")
    return int(math.floor(math.log(1.0 - confidence) / math.log1p(-delta))) + 1


def round_up(n: int, digits: int = 2) -> int:
    """Round a positive integer up to ``digits`` significant digits (29957 → 30000)."""
    if n < 1:
        raise ValueError(f"need n >= 1, got {n}")
    unit = 10 ** max(len(str(n)) - digits, 0)
    return -(-n // unit) * unit


@dataclass(frozen=True)
class MeanEstimate:
    """Sample mean with a two-sided Student-t confidence interval.

    Attributes
    ----------
    mean, low, high : float
        Estimate and interval ends, in the units of the samples.
    std : float
        Sample standard deviation (ddof = 1; 0 for a single sample).
    count : int
    """

    mean: float
    low: float
    high: float
    std: float
    count: int


def mean_interval(total: float, total_sq: float, count: int, confidence: float = CONFIDENCE,
                  offset: float = 0.0) -> MeanEstimate:
    """Mean and confidence interval from streaming sums.

    Parameters
    ----------
    total, total_sq : float
        ``Σ (x_i − offset)`` and ``Σ (x_i − offset)²``; summing deviations from
        a nearby ``offset`` keeps the variance accurate.
    count : int
        Number of samples, ≥ 1.
    offset : float
        Added back to the mean and the interval.
    """
    if count < 1:
        raise ValueError("need at least one sample")
    m = total / count
    if count == 1:
        return MeanEstimate(m + offset, -math.inf, math.inf, 0.0, 1)
    var = max(total_sq - count * m * m, 0.0) / (count - 1)
    std = math.sqrt(var)
    half = float(stdtrit(count - 1, 0.5 * (1.0 + confidence))) * std / math.sqrt(count)
    return MeanEstimate(m + offset, m + offset - half, m + offset + half, std, count)


def percent(level: float) -> str:
    """A confidence level as a whole percentage, ``0.95`` -> ``'95 %'``."""
    return f"{100.0 * level:.0f} %"


@dataclass(frozen=True)
class BinomialSummary:
    """Failures among the paths, with one-sided 95 % Clopper–Pearson bounds and the verdict.

    Each bound holds with 95 % confidence on its own; ``[cp_low, cp_upper]``
    together is a 90 % two-sided interval.

    Attributes
    ----------
    count, paths : int
    rate : float
        ``count / paths``.
    cp_low, cp_upper : float
        One-sided 95 % lower and upper confidence bounds.
    verdict : {'confirmed', 'inconclusive', 'violated'}
        Against ``δ``.
    """

    count: int
    paths: int
    rate: float
    cp_low: float
    cp_upper: float
    verdict: str

    @classmethod
    def of(cls, count: int, paths: int, delta: float) -> "BinomialSummary":
        """Summarise ``count`` failures in ``paths`` paths against ``delta``."""
        return cls(count, paths, count / paths, cp_lower(count, paths), cp_upper(count, paths),
                   verdict(count, paths, delta))
