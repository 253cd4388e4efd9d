"""Binomial statistics for match outcomes: win-rate intervals and one-sample tests.

The evaluations of the paper report win rates of one agent against another from m matches
(§3.1, §3.2: "proportion of won matches", 25,000 matches per body variant; Appendix 8: v(S)
estimated from m = 1000 episodes). These pure helpers turn counts into rates, confidence
intervals and p-values.

* Wilson score interval: Wilson (1927), "Probable inference, the law of succession, and
  statistical inference", JASA 22(158). Good coverage even near 0 and 1 (Brown, Cai & DasGupta,
  2001, "Interval estimation for a binomial proportion", Stat. Sci. 16(2)).
* Clopper–Pearson ("exact") interval: Clopper & Pearson (1934), Biometrika 26(4); coverage ≥ the
  nominal level, hence conservative.
* Exact binomial test via ``scipy.stats.binomtest``.
* Across runs (:func:`mean_interval`): the Student-t interval of a mean of per-run values.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from numbers import Real
from typing import Any, NamedTuple

import numpy as np
from scipy import stats as scipy_stats

from poem.errors import UserError

ALTERNATIVES = ("greater", "less", "two-sided")
"""The alternatives accepted by ``binomial_test_p``."""


class Interval(NamedTuple):
    """A confidence interval [low, high] for a proportion, 0 ≤ low ≤ high ≤ 1."""

    low: float
    high: float


def _check_count(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ValueError(f"{name} must be a non-negative int, got {value!r}")
    if value < 0:
        raise ValueError(f"{name} must be a non-negative int, got {value}")
    return int(value)


def _check_successes_n(successes: object, n: object) -> tuple[int, int]:
    k = _check_count("successes", successes)
    n_ = _check_count("n", n)
    if n_ == 0:
        raise ValueError("n must be >= 1: a proportion of 0 trials has no estimate or interval")
    if k > n_:
        raise ValueError(f"successes must be <= n, got successes={k}, n={n_}")
    return k, n_


def _check_confidence(confidence: float) -> float:
    if not (isinstance(confidence, Real) and 0.0 < confidence < 1.0):
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    return float(confidence)


def wilson_bounds(p_hat: float, n: float, confidence: float = 0.95) -> Interval:
    """The Wilson score interval for an observed proportion ``p_hat`` out of ``n`` trials.

    (p̂ + z²/2n ± z √(p̂(1 − p̂)/n + z²/4n²)) / (1 + z²/n), z = Φ⁻¹(1/2 + confidence/2).

    ``p_hat`` may be any value in [0, 1] (not only k/n), which ``win_rate_summary`` uses for
    scores with draws. Args are a proportion and a positive trial count; returns an Interval.
    """
    confidence = _check_confidence(confidence)
    if not (np.isfinite(p_hat) and 0.0 <= p_hat <= 1.0):
        raise ValueError(f"p_hat must be in [0, 1], got {p_hat!r}")
    if not (np.isfinite(n) and n > 0):
        raise ValueError(f"n must be > 0, got {n!r}")
    z = float(scipy_stats.norm.ppf(0.5 + confidence / 2.0))
    z2n = z * z / n
    centre = (p_hat + z2n / 2.0) / (1.0 + z2n)
    half = z / (1.0 + z2n) * math.sqrt(p_hat * (1.0 - p_hat) / n + z2n / (4.0 * n))
    # At p̂ = 0 (1) the bound is exactly 0 (1); the formula gives it only up to round-off.
    low = 0.0 if p_hat == 0.0 else max(0.0, centre - half)
    high = 1.0 if p_hat == 1.0 else min(1.0, centre + half)
    return Interval(low, high)


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> Interval:
    """Wilson score interval for a binomial proportion successes/n (Wilson, 1927).

    Computed by ``scipy.stats.binomtest(successes, n).proportion_ci(method="wilson")``.

    Raises:
        ValueError: n == 0, successes outside [0, n], confidence outside (0, 1).
    """
    k, n_ = _check_successes_n(successes, n)
    confidence = _check_confidence(confidence)
    ci = scipy_stats.binomtest(k, n_).proportion_ci(confidence_level=confidence, method="wilson")
    return Interval(float(ci.low), float(ci.high))


def clopper_pearson_interval(successes: int, n: int, confidence: float = 0.95) -> Interval:
    """Clopper–Pearson ("exact") interval for successes/n (Clopper & Pearson, 1934).

    The bounds are Beta quantiles: low = B⁻¹(α/2; k, n − k + 1) (0 if k = 0) and
    high = B⁻¹(1 − α/2; k + 1, n − k) (1 if k = n), via
    ``scipy.stats.binomtest(...).proportion_ci(method="exact")``.

    Raises:
        ValueError: n == 0, successes outside [0, n], confidence outside (0, 1).
    """
    k, n_ = _check_successes_n(successes, n)
    confidence = _check_confidence(confidence)
    ci = scipy_stats.binomtest(k, n_).proportion_ci(confidence_level=confidence, method="exact")
    return Interval(float(ci.low), float(ci.high))


def binomial_test_p(k: int, n: int, p: float = 0.5, alternative: str = "greater") -> float:
    """Exact binomial-test p-value of k successes in n trials against success probability p.

    ``"greater"``: P(X ≥ k); ``"less"``: P(X ≤ k); ``"two-sided"``: scipy's minimum-likelihood
    two-sided p-value; X ~ Binomial(n, p). Via ``scipy.stats.binomtest``.

    Raises:
        ValueError: n == 0, k outside [0, n], p outside [0, 1], unknown alternative.
    """
    k_, n_ = _check_successes_n(k, n)
    if not (isinstance(p, Real) and 0.0 <= p <= 1.0):
        raise ValueError(f"p must be in [0, 1], got {p!r}")
    if alternative not in ALTERNATIVES:
        raise ValueError(
            f"unknown alternative {alternative!r}; expected one of {', '.join(ALTERNATIVES)}"
        )
    return float(scipy_stats.binomtest(k_, n_, p=float(p), alternative=alternative).pvalue)


def poisson_binomial_test_p(k: int, probabilities: Sequence[float]) -> float:
    """One-sided p-value P(X ≥ k) of k successes in trials with success probabilities
    ``probabilities`` (X Poisson-binomial; equal probabilities p: the binomial test's "greater"
    p-value). Via ``scipy.stats.poisson_binom``.

    Raises:
        ValueError: no trials, k outside [0, n], a probability outside [0, 1].
    """
    p = np.asarray(probabilities, np.float64)
    k_, n_ = _check_successes_n(k, int(p.size))
    if not np.all((p >= 0.0) & (p <= 1.0)):
        raise ValueError(f"probabilities must be in [0, 1], got {p.tolist()}")
    if np.all(p == p[0]):
        return binomial_test_p(k_, n_, float(p[0]), "greater")
    return float(min(1.0, scipy_stats.poisson_binom(p).sf(k_ - 1)))


@dataclass(frozen=True)
class WinRateSummary:
    """Win rate of an agent over n_matches matches, draws counted as ``draw_value`` of a win.

    Attributes:
        wins, draws, losses: the counts.
        n_matches: wins + draws + losses.
        win_rate: (wins + draw_value · draws) / n_matches, in [0, 1].
        ci_low, ci_high: the Wilson score interval at ``confidence`` for the win rate.
        confidence: the interval's nominal coverage.
        draw_value: the credit of a draw (0.5: half a win).
    """

    wins: int
    draws: int
    losses: int
    n_matches: int
    win_rate: float
    ci_low: float
    ci_high: float
    confidence: float
    draw_value: float

    @property
    def interval(self) -> Interval:
        """(ci_low, ci_high) as an ``Interval``."""
        return Interval(self.ci_low, self.ci_high)


def win_rate_summary(
    wins: int,
    draws: int,
    losses: int,
    draw_value: float = 0.5,
    confidence: float = 0.95,
) -> WinRateSummary:
    """Win rate with draws counted as ``draw_value`` of a win, and its Wilson interval.

    The per-match score X ∈ {0, draw_value, 1} has mean r = win_rate; the interval is the
    Wilson score interval at p̂ = r over n = n_matches. Without draws this is the exact Wilson
    interval for a binomial proportion; with draws it is conservative, because a score in
    [0, 1] with mean r has variance ≤ r(1 − r), the Bernoulli variance the Wilson interval
    assumes.

    Raises:
        ValueError: negative counts, no matches (wins + draws + losses == 0), draw_value outside
            [0, 1], confidence outside (0, 1).
    """
    w = _check_count("wins", wins)
    d = _check_count("draws", draws)
    lo = _check_count("losses", losses)
    n = w + d + lo
    if n == 0:
        raise ValueError("win_rate_summary: no matches (wins + draws + losses == 0)")
    if not (isinstance(draw_value, Real) and 0.0 <= draw_value <= 1.0):
        raise UserError(f"draw_value must be in [0, 1], got {draw_value!r}")
    confidence = _check_confidence(confidence)
    rate = (w + float(draw_value) * d) / n
    ci = wilson_bounds(rate, n, confidence)
    return WinRateSummary(
        wins=w,
        draws=d,
        losses=lo,
        n_matches=n,
        win_rate=rate,
        ci_low=ci.low,
        ci_high=ci.high,
        confidence=confidence,
        draw_value=float(draw_value),
    )


def mean_interval(values: Sequence[float] | np.ndarray, confidence: float = 0.95) -> dict[str, Any]:
    """``mean``, ``std`` (ddof 1), ``n`` and the Student-t interval ``ci_low`` / ``ci_high`` of
    the mean of ``values`` (independent per-run values); the interval is None for one value."""
    x = np.asarray(values, np.float64).ravel()
    if x.size == 0 or not np.all(np.isfinite(x)):
        raise ValueError(f"mean_interval: needs at least one finite value, got {x.tolist()}")
    confidence = _check_confidence(confidence)
    mean = float(x.mean())
    if x.size == 1:
        return {"mean": mean, "std": 0.0, "n": 1, "ci_low": None, "ci_high": None}
    sd = float(x.std(ddof=1))
    half = float(scipy_stats.t.ppf(0.5 + confidence / 2, x.size - 1)) * sd / math.sqrt(x.size)
    return {
        "mean": mean,
        "std": sd,
        "n": int(x.size),
        "ci_low": mean - half,
        "ci_high": mean + half,
    }


def interval_text(d: dict[str, Any], fmt: str = "+.3f") -> str:
    """``mean [low, high]`` of a :func:`mean_interval`, or ``mean (one run)`` without one."""
    if d.get("ci_low") is None:
        return f"{d['mean']:{fmt}} (one run)"
    return f"{d['mean']:{fmt}} [{d['ci_low']:{fmt}}, {d['ci_high']:{fmt}}]"


def win_rate_text(h: dict[str, Any]) -> str:
    """``win% [low%, high%]`` of a head-to-head's ``win_rate`` and its interval (``ci_low``,
    ``ci_high``), or ``win%`` where it has none."""
    if h.get("ci_low") is None:
        return f"{100 * h['win_rate']:.1f}%"
    return f"{100 * h['win_rate']:.1f}% [{100 * h['ci_low']:.1f}%, {100 * h['ci_high']:.1f}%]"
