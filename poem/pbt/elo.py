"""Elo ratings of the population (paper Appendix 7, Algorithm 3). Pure functions, no I/O.

Algorithm 3, for one match between agents i and j with scores s_i, s_j (e.g. returns, or +1/0/−1
for win/draw/loss)::

    s      = (sign(s_i − s_j) + 1) / 2            # 1 win, ½ draw, 0 loss, from i's side
    s_elo  = 1 / (1 + 10^((r_j − r_i) / 400))     # i's expected score
    r_i   += K (s − s_elo)
    r_j   −= K (s − s_elo)

The update is zero-sum: ``r_i + r_j`` is unchanged by every match. ``s_elo`` is also the
"probability of i winning against j" that selection compares with its threshold
(:func:`poem.pbt.evolution.select`).

>>> update_ratings(1000.0, 1000.0, 1.0, 0.0, k=32.0)
(1016.0, 984.0)
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from poem.sim import rules

ELO_SCALE = 400.0
"""Rating difference at which the stronger player's odds are 10:1 (Algorithm 3)."""


def expected_score(r_i: ArrayLike, r_j: ArrayLike) -> np.ndarray | float:
    """i's expected score against j, ``1 / (1 + 10^((r_j − r_i)/400))`` (Algorithm 3, line 6).

    Works element-wise on arrays (broadcasting); returns a Python float for scalar inputs. This is
    the win probability ``s_{i,j}`` used by selection.
    """
    ri = np.asarray(r_i, dtype=np.float64)
    rj = np.asarray(r_j, dtype=np.float64)
    out = 1.0 / (1.0 + np.power(10.0, (rj - ri) / ELO_SCALE))
    if out.ndim == 0:
        return float(out)
    return out


def match_score(s_i: ArrayLike, s_j: ArrayLike) -> np.ndarray | float:
    """Algorithm 3, line 5: ``(sign(s_i − s_j) + 1)/2`` — 1 if i scored more, ½ on a tie, else 0."""
    d = np.asarray(s_i, dtype=np.float64) - np.asarray(s_j, dtype=np.float64)
    if np.any(np.isnan(d)):
        raise ValueError(f"match scores must not be NaN, got s_i={s_i!r}, s_j={s_j!r}")
    out = (np.sign(d) + 1.0) / 2.0
    if out.ndim == 0:
        return float(out)
    return out


def _check_k(k: float) -> float:
    if not (np.isfinite(k) and k > 0):
        raise ValueError(f"Elo step size k must be a finite number > 0, got {k!r}")
    return float(k)


def update_ratings(r_i: float, r_j: float, s_i: float, s_j: float, k: float) -> tuple[float, float]:
    """One match of Algorithm 3: the new ratings ``(r_i', r_j')`` of i and j.

    Args:
      r_i, r_j: ratings before the match.
      s_i, s_j: the two agents' scores in the match; only their order matters.
      k: step size K (> 0).
    """
    k = _check_k(k)
    delta = k * (float(match_score(s_i, s_j)) - float(expected_score(r_i, r_j)))
    return float(r_i) + delta, float(r_j) - delta


class RatedMatches(NamedTuple):
    """The result of :func:`rate_matches`.

    Attributes:
      ratings: (N,) ratings after all M matches.
      before_i, before_j: (M,) ratings of player i / j just before match m.
      after_i, after_j: (M,) their ratings just after match m.
    """

    ratings: np.ndarray
    before_i: np.ndarray
    before_j: np.ndarray
    after_i: np.ndarray
    after_j: np.ndarray


def rate_matches(
    ratings: ArrayLike,
    i: ArrayLike,
    j: ArrayLike,
    s_i: ArrayLike,
    s_j: ArrayLike,
    k: float,
    rated: ArrayLike | None = None,
) -> RatedMatches:
    """Apply M matches in order (Algorithm 3 iterated) and record each match's before/after ratings.

    Match m is between agents ``i[m]`` and ``j[m]`` (indices into ``ratings``, ``i[m] != j[m]``)
    with scores ``s_i[m]``, ``s_j[m]``. Matches are applied sequentially, so the result equals a
    Python loop over :func:`update_ratings` (an agent's later matches see its updated rating).
    ``rated`` (M,) bool, optional: a match where it is False is recorded with the ratings of its
    time but changes none (a physics fault says nothing about skill). The input array is not
    modified.
    """
    k = _check_k(k)
    r = np.array(ratings, dtype=np.float64, copy=True)
    if r.ndim != 1:
        raise ValueError(f"ratings must be a 1-D array (N,), got shape {r.shape}")
    if not np.all(np.isfinite(r)):
        raise ValueError("ratings must be finite")
    ii = np.asarray(i)
    jj = np.asarray(j)
    si = np.asarray(s_i, dtype=np.float64)
    sj = np.asarray(s_j, dtype=np.float64)
    m = ii.shape[0] if ii.ndim == 1 else -1
    for name, arr in (("i", ii), ("j", jj), ("s_i", si), ("s_j", sj)):
        if arr.ndim != 1 or arr.shape[0] != m:
            raise ValueError(
                f"{name} must be a 1-D array of length M={m} (one entry per match), "
                f"got shape {arr.shape}"
            )
    if m > 0:
        for name, arr in (("i", ii), ("j", jj)):
            if not np.issubdtype(arr.dtype, np.integer):
                raise ValueError(f"{name} must hold integer agent indices, got dtype {arr.dtype}")
            if arr.min() < 0 or arr.max() >= r.shape[0]:
                raise ValueError(
                    f"{name} holds agent indices outside [0, {r.shape[0]}): "
                    f"min {arr.min()}, max {arr.max()}"
                )
        same = np.flatnonzero(ii == jj)
        if same.size:
            raise ValueError(
                f"match {int(same[0])} pairs agent {int(ii[same[0]])} with itself; i[m] != j[m] "
                f"is required"
            )
    score = match_score(si, sj) if m > 0 else np.zeros(0)
    score = np.atleast_1d(np.asarray(score, dtype=np.float64))
    step = np.full(max(m, 0), k)
    if rated is not None:
        mask = np.asarray(rated, dtype=bool)
        if mask.shape != (max(m, 0),):
            raise ValueError(
                f"rated must be a 1-D bool array of length M={m}, got shape {mask.shape}"
            )
        step[~mask] = 0.0
    before_i = np.empty(max(m, 0))
    before_j = np.empty(max(m, 0))
    after_i = np.empty(max(m, 0))
    after_j = np.empty(max(m, 0))
    # Sequential by construction: each match depends on the ratings the previous ones produced.
    for t in range(max(m, 0)):
        a, b = int(ii[t]), int(jj[t])
        ra, rb = r[a], r[b]
        delta = step[t] * (score[t] - 1.0 / (1.0 + 10.0 ** ((rb - ra) / ELO_SCALE)))
        before_i[t], before_j[t] = ra, rb
        r[a] = ra + delta
        r[b] = rb - delta
        after_i[t], after_j[t] = r[a], r[b]
    return RatedMatches(r, before_i, before_j, after_i, after_j)


def apply_results(
    ratings: ArrayLike,
    i: ArrayLike,
    j: ArrayLike,
    s_i: ArrayLike,
    s_j: ArrayLike,
    k: float,
) -> np.ndarray:
    """The (N,) ratings after applying M matches in order; see :func:`rate_matches`."""
    return rate_matches(ratings, i, j, s_i, s_j, k).ratings


def rate_finished(
    ratings: ArrayLike,
    a: ArrayLike,
    b: ArrayLike,
    outcomes: ArrayLike,
    reasons: ArrayLike,
    k: float,
) -> RatedMatches:
    """:func:`rate_matches` for finished matches between agents ``a[m]`` and ``b[m]``, with
    their results as :mod:`poem.sim.rules` codes: ``outcomes`` (``A_WINS``, ``B_WINS``,
    ``DRAW``) and ``reasons``; a physics blow-up (``UNSTABLE``) is recorded and not rated."""
    res = np.asarray(outcomes)
    return rate_matches(
        ratings,
        a,
        b,
        (res == rules.A_WINS).astype(np.float64),
        (res == rules.B_WINS).astype(np.float64),
        k,
        rated=np.asarray(reasons) != rules.UNSTABLE,
    )
