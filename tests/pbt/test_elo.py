"""Algorithm 3 (Elo) with hand-computed golden values."""

import numpy as np
import pytest

from poem.pbt.elo import apply_results, expected_score, match_score, rate_matches, update_ratings

# 1200 vs 1000: expected = 1 / (1 + 10^(-200/400)) = 1 / (1 + 0.31622776601683794)
E_1200_1000 = 0.7597469266479578


def test_equal_ratings_win_k32():
    assert expected_score(1000.0, 1000.0) == 0.5
    assert update_ratings(1000.0, 1000.0, 1.0, 0.0, k=32.0) == (1016.0, 984.0)
    assert update_ratings(1000.0, 1000.0, 0.0, 1.0, k=32.0) == (984.0, 1016.0)


def test_equal_ratings_draw_changes_nothing():
    assert update_ratings(1000.0, 1000.0, 0.3, 0.3, k=32.0) == (1000.0, 1000.0)


def test_1200_vs_1000_golden():
    assert expected_score(1200.0, 1000.0) == pytest.approx(E_1200_1000, abs=1e-15)
    assert expected_score(1000.0, 1200.0) == pytest.approx(1 - E_1200_1000, abs=1e-15)
    # win: 32 * (1 - 0.75974692664) = 7.68809834726
    ri, rj = update_ratings(1200.0, 1000.0, 1.0, 0.0, k=32.0)
    assert ri == pytest.approx(1207.6880983466, abs=1e-9)
    assert rj == pytest.approx(992.3119016534, abs=1e-9)
    # loss: 32 * (0 - 0.75974692664) = -24.31190165273
    ri, rj = update_ratings(1200.0, 1000.0, -1.0, 1.0, k=32.0)
    assert ri == pytest.approx(1175.6880983466, abs=1e-9)
    assert rj == pytest.approx(1024.3119016534, abs=1e-9)
    # draw: 32 * (0.5 - 0.75974692664) = -8.31190165273
    ri, rj = update_ratings(1200.0, 1000.0, 5.0, 5.0, k=32.0)
    assert ri == pytest.approx(1191.6880983466, abs=1e-9)
    assert rj == pytest.approx(1008.3119016534, abs=1e-9)


def test_400_points_is_ten_to_one():
    assert expected_score(1400.0, 1000.0) == pytest.approx(10 / 11, abs=1e-15)


def test_score_uses_only_the_sign_of_the_difference():
    assert match_score(3.2, -1.0) == 1.0
    assert match_score(-100.0, 100.0) == 0.0
    assert match_score(7.0, 7.0) == 0.5
    np.testing.assert_array_equal(match_score([1, 0, 2], [0, 0, 3]), [1.0, 0.5, 0.0])


def test_expected_scores_sum_to_one_vectorised():
    a = np.array([800.0, 1000.0, 1500.0])
    b = np.array([1000.0, 1000.0, 900.0])
    np.testing.assert_allclose(expected_score(a, b) + expected_score(b, a), 1.0)


def test_apply_results_equals_a_loop_and_is_zero_sum():
    rng = np.random.default_rng(0)
    n, m = 6, 200
    ratings = rng.uniform(900, 1100, n)
    i = rng.integers(0, n, m)
    j = (i + rng.integers(1, n, m)) % n
    s_i = rng.integers(-1, 2, m).astype(float)
    s_j = np.zeros(m)
    out = apply_results(ratings, i, j, s_i, s_j, k=24.0)
    ref = ratings.copy()
    for t in range(m):
        ref[i[t]], ref[j[t]] = update_ratings(ref[i[t]], ref[j[t]], s_i[t], s_j[t], 24.0)
    np.testing.assert_allclose(out, ref, rtol=0, atol=1e-9)
    assert out.sum() == pytest.approx(ratings.sum(), abs=1e-8)
    assert not np.array_equal(out, ratings)


def test_rate_matches_records_before_and_after():
    res = rate_matches([1000.0, 1000.0, 1000.0], [0, 0], [1, 2], [1, 1], [0, 0], k=32.0)
    np.testing.assert_allclose(res.before_i, [1000.0, 1016.0])
    np.testing.assert_allclose(res.after_i[0], 1016.0)
    np.testing.assert_allclose(res.before_j, [1000.0, 1000.0])
    np.testing.assert_allclose(res.after_j, [984.0, res.ratings[2]])
    assert res.ratings.sum() == pytest.approx(3000.0)


def test_unrated_matches_are_recorded_and_change_nothing():
    r = [1000.0, 1000.0, 1000.0]
    res = rate_matches(
        r, [0, 1, 0], [1, 2, 2], [1, 1, 0], [0, 0, 1], k=32.0, rated=[True, False, True]
    )
    plain = rate_matches(r, [0, 0], [1, 2], [1, 0], [0, 1], k=32.0)
    np.testing.assert_allclose(res.ratings, plain.ratings)
    # the unrated match sees the ratings of its time and leaves them
    assert res.before_i[1] == res.after_i[1] == 984.0
    assert res.before_j[1] == res.after_j[1] == 1000.0
    np.testing.assert_allclose(res.after_i[[0, 2]], plain.after_i)
    with pytest.raises(ValueError, match="rated"):
        rate_matches(r, [0], [1], [1], [0], k=32.0, rated=[True, False])


def test_input_not_modified_and_empty_ok():
    r = np.array([1000.0, 1000.0])
    apply_results(r, [0], [1], [1], [0], 32.0)
    np.testing.assert_array_equal(r, [1000.0, 1000.0])
    np.testing.assert_array_equal(apply_results(r, [], [], [], [], 32.0), r)


@pytest.mark.parametrize(
    ("i", "j", "msg"),
    [([0], [0], "itself"), ([0], [5], "outside"), ([0, 1], [1], "length")],
)
def test_apply_results_rejects_bad_indices(i, j, msg):
    with pytest.raises(ValueError, match=msg):
        apply_results([1000.0, 1000.0], i, j, [1.0] * len(i), [0.0] * len(i), 32.0)


@pytest.mark.parametrize("k", [0.0, -1.0, float("nan")])
def test_rejects_bad_k(k):
    with pytest.raises(ValueError, match="k must be"):
        update_ratings(1000.0, 1000.0, 1.0, 0.0, k)


def test_rate_finished_scores_the_rules_outcomes_and_skips_blow_ups():
    from poem.pbt import elo
    from poem.sim import rules

    ratings = np.array([1000.0, 1100.0, 900.0])
    a, b = np.array([0, 1, 2, 0]), np.array([1, 2, 0, 2])
    outcomes = np.array([rules.A_WINS, rules.B_WINS, rules.DRAW, rules.DRAW])
    reasons = np.array([rules.PUSHED_OFF, rules.TIPPED_OVER, rules.TIMEOUT, rules.UNSTABLE])
    got = elo.rate_finished(ratings, a, b, outcomes, reasons, 32.0)
    want = elo.rate_matches(
        ratings,
        a,
        b,
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0],
        32.0,
        rated=[True, True, True, False],
    )
    assert np.array_equal(got.ratings, want.ratings)
    assert np.array_equal(got.after_i, want.after_i)
    assert got.after_i[3] == got.before_i[3]  # the blow-up changes nothing
    # a draw between unequal players moves them (so the draw was rated as a draw, not skipped)
    assert got.after_i[2] != got.before_i[2]
