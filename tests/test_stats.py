"""Clopper–Pearson bounds, verdicts, path counts and mean intervals (docs/theory.md §8)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as st

from erosion_cli.simulate import stats


@pytest.mark.parametrize("n", [1, 10, 2995, 10_000, 29_956, 100_000, 1_000_000])
def test_zero_failures_upper_bound_is_closed_form(n):
    expected = 1.0 - 0.05 ** (1.0 / n)
    assert stats.cp_upper(0, n) == pytest.approx(expected, rel=1e-12)
    assert stats.cp_upper(0, n) == pytest.approx(st.beta.ppf(0.95, 1, n), rel=1e-10)
    assert stats.cp_lower(0, n) == 0.0


def test_theory_reference_numbers():
    # docs/theory.md §8: 1e5 paths for delta = 1e-4 give 3.0e-5; 1e4 for delta = 1e-3 give 3.0e-4.
    assert stats.cp_upper(0, 100_000) == pytest.approx(2.9957e-5, rel=1e-4)
    assert stats.cp_upper(0, 10_000) == pytest.approx(2.9953e-4, rel=1e-4)


@pytest.mark.parametrize("k,n", [(1, 10), (5, 20), (3, 1000), (50, 1000), (999, 1000), (17, 123_456)])
def test_bounds_match_beta_quantiles(k, n):
    assert stats.cp_upper(k, n) == pytest.approx(st.beta.ppf(0.95, k + 1, n - k), rel=1e-12)
    assert stats.cp_lower(k, n) == pytest.approx(st.beta.ppf(0.05, k, n - k + 1), rel=1e-12)
    lo, hi = stats.clopper_pearson(k, n)
    assert lo == pytest.approx(st.beta.ppf(0.025, k, n - k + 1), rel=1e-12)
    assert hi == pytest.approx(st.beta.ppf(0.975, k + 1, n - k), rel=1e-12)
    assert lo < stats.cp_lower(k, n) < k / n < stats.cp_upper(k, n) < hi


def test_textbook_interval():
    # 5 successes in 20 trials: exact 95 % interval (0.0866, 0.4910).
    lo, hi = stats.clopper_pearson(5, 20)
    assert (round(lo, 4), round(hi, 4)) == (0.0866, 0.4910)


def test_all_failures():
    assert stats.cp_upper(7, 7) == 1.0
    assert stats.cp_lower(7, 7) == pytest.approx(0.05 ** (1 / 7), rel=1e-12)


def test_bad_counts_raise():
    with pytest.raises(ValueError):
        stats.cp_upper(3, 2)
    with pytest.raises(ValueError):
        stats.cp_lower(0, 0)


def test_verdicts():
    assert stats.verdict(0, 100_000, 1e-4) == stats.CONFIRMED
    assert stats.verdict(0, 10_000, 1e-4) == stats.INCONCLUSIVE
    assert stats.verdict(1, 100_000, 1e-4) == stats.CONFIRMED  # upper bound 4.7e-5
    assert stats.verdict(10, 100_000, 1e-4) == stats.INCONCLUSIVE
    assert stats.verdict(50, 1000, 1e-3) == stats.VIOLATED
    assert stats.verdict(1, 10, 1e-3) == stats.VIOLATED  # lower bound 5.1e-3


@pytest.mark.parametrize("delta", [1e-1, 1e-2, 1e-3, 1e-4, 1e-5])
def test_paths_to_confirm_is_the_smallest_that_confirms(delta):
    n = stats.paths_to_confirm(delta)
    assert stats.cp_upper(0, n) < delta <= stats.cp_upper(0, n - 1)
    assert 2.9 / delta < n < 3.1 / delta


def test_round_up():
    assert stats.round_up(29_956) == 30_000
    assert stats.round_up(2995) == 3000
    assert stats.round_up(30_000) == 30_000
    assert stats.round_up(7) == 7
    assert stats.round_up(101) == 110


def test_mean_interval_matches_t_interval():
    rng = np.random.default_rng(3)
    x = rng.normal(10.0, 2.0, size=500)
    offset = 9.5
    est = stats.mean_interval(float((x - offset).sum()), float(((x - offset) ** 2).sum()), x.size, offset=offset)
    lo, hi = st.t.interval(0.95, x.size - 1, loc=x.mean(), scale=st.sem(x))
    assert est.mean == pytest.approx(x.mean(), rel=1e-12)
    assert est.std == pytest.approx(x.std(ddof=1), rel=1e-10)
    assert (est.low, est.high) == (pytest.approx(lo, rel=1e-10), pytest.approx(hi, rel=1e-10))


def test_mean_interval_single_sample_is_unbounded():
    est = stats.mean_interval(2.0, 4.0, 1)
    assert est.mean == 2.0 and math.isinf(est.low) and math.isinf(est.high)


def test_verdict_words_keep_certified_for_proofs():
    from erosion_cli.report.wording import verdict_line

    k, n, delta = 0, 100_000, 1e-4
    s = stats.BinomialSummary(k, n, k / n, stats.cp_lower(k, n), stats.cp_upper(k, n), stats.verdict(k, n, delta))
    line = verdict_line("collision", s, delta, "")
    assert s.verdict == "confirmed" and line.startswith("CONFIRMED at 95 %: P(collision) < delta = 0.0001")
    assert "certif" not in line.lower() and "not a proof" in line
    assert stats.verdict_words(s.verdict) == "confirmed at 95 %"
    assert stats.verdict_words(stats.verdict(1000, n, delta)) == "violated at 95 %"
