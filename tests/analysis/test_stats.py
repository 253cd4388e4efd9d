"""Binomial intervals, win-rate summaries and binomial tests against hand and scipy values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as scipy_stats

from poem.analysis.stats import (
    Interval,
    binomial_test_p,
    clopper_pearson_interval,
    poisson_binomial_test_p,
    wilson_bounds,
    wilson_interval,
    win_rate_summary,
)


def test_wilson_hand_value():
    # 7/10, z = 1.959964: centre = (0.7 + z²/20)/(1 + z²/10) = 0.644493,
    # half-width = z/(1 + z²/10) · √(0.021 + z²/400) = 0.247715.
    ci = wilson_interval(7, 10)
    assert isinstance(ci, Interval)
    assert ci.low == pytest.approx(0.396778147, abs=1e-9)
    assert ci.high == pytest.approx(0.892208733, abs=1e-9)


@pytest.mark.parametrize(("k", "n"), [(0, 10), (10, 10), (3, 7), (512, 1000), (1, 1)])
@pytest.mark.parametrize("confidence", [0.9, 0.95, 0.99])
def test_wilson_bounds_formula_matches_scipy(k, n, confidence):
    ours = wilson_bounds(k / n, n, confidence)
    scipy_ci = wilson_interval(k, n, confidence)
    assert ours.low == pytest.approx(scipy_ci.low, abs=1e-12)
    assert ours.high == pytest.approx(scipy_ci.high, abs=1e-12)
    assert 0.0 <= ours.low <= k / n <= ours.high <= 1.0


def test_wilson_extremes():
    # k = 0: low = 0, high = z²/n / (1 + z²/n) = 3.841459/13.841459 for n = 10.
    z2 = scipy_stats.norm.ppf(0.975) ** 2
    ci = wilson_interval(0, 10)
    assert ci.low == 0.0
    assert ci.high == pytest.approx((z2 / 10) / (1 + z2 / 10), abs=1e-12)
    assert wilson_interval(10, 10).high == 1.0


def test_clopper_pearson_hand_values():
    # k = 0, n = 10: high = 1 − (α/2)^(1/n) = 1 − 0.025^0.1.
    ci = clopper_pearson_interval(0, 10)
    assert ci.low == 0.0
    assert ci.high == pytest.approx(1.0 - 0.025**0.1, abs=1e-12)  # 0.308497
    assert ci.high == pytest.approx(0.3084971078, abs=1e-9)
    full = clopper_pearson_interval(10, 10)
    assert full.high == 1.0 and full.low == pytest.approx(0.025**0.1, abs=1e-12)


@pytest.mark.parametrize(("k", "n"), [(7, 10), (1, 20), (150, 300)])
def test_clopper_pearson_is_beta_quantiles(k, n):
    ci = clopper_pearson_interval(k, n, confidence=0.9)
    assert ci.low == pytest.approx(scipy_stats.beta.ppf(0.05, k, n - k + 1), abs=1e-10)
    assert ci.high == pytest.approx(scipy_stats.beta.ppf(0.95, k + 1, n - k), abs=1e-10)
    wilson = wilson_interval(k, n, confidence=0.9)
    assert ci.high - ci.low > wilson.high - wilson.low  # exact interval is conservative


def test_binomial_test_hand_values():
    # X ~ Bin(10, 1/2): P(X ≥ 7) = (120 + 45 + 10 + 1)/1024; P(X ≤ 7) = 1 − (45 + 10 + 1)/1024.
    assert binomial_test_p(7, 10) == pytest.approx(176 / 1024, abs=1e-15)
    assert binomial_test_p(7, 10, alternative="less") == pytest.approx(968 / 1024, abs=1e-15)
    assert binomial_test_p(7, 10, alternative="two-sided") == pytest.approx(352 / 1024)
    # p ≠ 1/2: P(X ≥ 2 | n = 3, p = 0.2) = 3·0.04·0.8 + 0.008 = 0.104.
    assert binomial_test_p(2, 3, p=0.2) == pytest.approx(0.104, abs=1e-15)
    assert binomial_test_p(0, 5) == 1.0


def test_win_rate_summary_counts_draws_as_half():
    s = win_rate_summary(6, 2, 2)
    assert (s.wins, s.draws, s.losses, s.n_matches) == (6, 2, 2, 10)
    assert s.win_rate == pytest.approx(0.7)
    ci = wilson_bounds(0.7, 10)
    assert (s.ci_low, s.ci_high) == pytest.approx((ci.low, ci.high), abs=1e-15)
    assert s.interval == Interval(s.ci_low, s.ci_high)
    # Without draws it is exactly the binomial Wilson interval.
    no_draws = win_rate_summary(7, 0, 3)
    ref = wilson_interval(7, 10)
    assert (no_draws.ci_low, no_draws.ci_high) == pytest.approx((ref.low, ref.high), abs=1e-12)
    assert win_rate_summary(6, 2, 2, draw_value=0.0).win_rate == pytest.approx(0.6)
    assert win_rate_summary(6, 2, 2, draw_value=1.0).win_rate == pytest.approx(0.8)


def test_win_rate_interval_covers_with_draws():
    """Draws lower the score variance, so the Wilson interval over-covers (≥ nominal)."""
    rng = np.random.default_rng(0)
    p_win, p_draw, n = 0.4, 0.3, 50
    true = p_win + 0.5 * p_draw
    outcomes = rng.multinomial(n, [p_win, p_draw, 1 - p_win - p_draw], size=2000)
    covered = [
        (s := win_rate_summary(int(w), int(d), int(lo))).ci_low <= true <= s.ci_high
        for w, d, lo in outcomes
    ]
    assert np.mean(covered) >= 0.95


@pytest.mark.parametrize(
    "call",
    [
        lambda: wilson_interval(0, 0),
        lambda: clopper_pearson_interval(0, 0),
        lambda: binomial_test_p(0, 0),
    ],
)
def test_zero_trials_is_an_error(call):
    with pytest.raises(ValueError, match="n must be >= 1"):
        call()


def test_no_matches_is_an_error():
    with pytest.raises(ValueError, match="no matches"):
        win_rate_summary(0, 0, 0)


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="successes must be <= n"):
        wilson_interval(11, 10)
    with pytest.raises(ValueError, match="successes must be a non-negative int"):
        clopper_pearson_interval(-1, 10)
    with pytest.raises(ValueError, match="confidence"):
        wilson_interval(1, 10, confidence=95)
    with pytest.raises(ValueError, match="p must be in"):
        binomial_test_p(1, 10, p=1.5)
    with pytest.raises(ValueError, match="unknown alternative 'bigger'"):
        binomial_test_p(1, 10, alternative="bigger")
    with pytest.raises(ValueError, match="draw_value"):
        win_rate_summary(1, 1, 1, draw_value=2.0)
    with pytest.raises(ValueError, match="wins must be"):
        win_rate_summary(1.5, 1, 1)
    with pytest.raises(ValueError, match="p_hat"):
        wilson_bounds(1.2, 10)


def test_poisson_binomial_tail_by_enumeration():
    import itertools

    p = [0.2, 0.5, 0.9, 0.65]
    for k in range(5):
        brute = sum(
            math.prod(q if x else 1 - q for q, x in zip(p, xs, strict=True))
            for xs in itertools.product([0, 1], repeat=4)
            if sum(xs) >= k
        )
        assert poisson_binomial_test_p(k, p) == pytest.approx(brute, abs=1e-12)
    assert poisson_binomial_test_p(3, [0.3] * 6) == pytest.approx(
        binomial_test_p(3, 6, 0.3, "greater")
    )
    with pytest.raises(ValueError, match="probabilities"):
        poisson_binomial_test_p(1, [0.5, 1.5])
    with pytest.raises(ValueError):
        poisson_binomial_test_p(3, [0.5, 0.5])
