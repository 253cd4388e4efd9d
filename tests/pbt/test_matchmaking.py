"""Random match-making (§2.1.2): uniform over the whole population, never self-play."""

import numpy as np
import pytest
from scipy import stats

from poem.pbt.matchmaking import refill, sample_match, sample_matches, sample_opponents


def test_shape_dtype_and_no_self_play():
    m = sample_matches(5, 1000, np.random.default_rng(0))
    assert m.shape == (1000, 2) and m.dtype == np.int64
    assert np.all(m[:, 0] != m[:, 1])
    assert m.min() >= 0 and m.max() < 5


def test_ordered_pairs_are_uniform_chi_square():
    n, draws = 6, 60_000
    m = sample_matches(n, draws, np.random.default_rng(1))
    counts = np.zeros((n, n), dtype=np.int64)
    np.add.at(counts, (m[:, 0], m[:, 1]), 1)
    assert np.all(np.diag(counts) == 0)
    observed = counts[~np.eye(n, dtype=bool)]
    assert stats.chisquare(observed).pvalue > 1e-3
    # every agent takes part equally often (player or opponent)
    appear = np.bincount(m.ravel(), minlength=n)
    assert stats.chisquare(appear).pvalue > 1e-3


def test_opponents_uniform_over_the_rest():
    players = np.full(30_000, 2)
    opp = sample_opponents(players, 5, np.random.default_rng(2))
    assert not np.any(opp == 2)
    counts = np.bincount(opp, minlength=5)[[0, 1, 3, 4]]
    assert stats.chisquare(counts).pvalue > 1e-3


def test_two_agents_always_meet():
    m = sample_matches(2, 100, np.random.default_rng(3))
    assert set(map(tuple, m.tolist())) <= {(0, 1), (1, 0)}


def test_deterministic_given_rng():
    a = sample_matches(8, 50, np.random.default_rng(7))
    b = sample_matches(8, 50, np.random.default_rng(7))
    np.testing.assert_array_equal(a, b)


def test_sample_match_and_refill():
    p, o = sample_match(4, np.random.default_rng(0))
    assert p != o and 0 <= p < 4 and 0 <= o < 4
    slots = np.array([[0, 1], [2, 3], [1, 2]])
    new = refill(slots, [False, True, False], 4, np.random.default_rng(0))
    np.testing.assert_array_equal(new[[0, 2]], slots[[0, 2]])
    assert new[1, 0] != new[1, 1]
    np.testing.assert_array_equal(slots, [[0, 1], [2, 3], [1, 2]])  # input untouched


@pytest.mark.parametrize("n", [0, 1, -3, 2.5])
def test_rejects_too_few_agents(n):
    with pytest.raises(ValueError, match="n_agents"):
        sample_matches(n, 3, np.random.default_rng(0))
