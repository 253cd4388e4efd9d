"""Exact Shapley values: textbook games, the paper's Table 3, the axioms, batching, errors."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from poem.analysis.shapley import MAX_EXACT_PLAYERS, all_coalitions, exact_shapley

from .games import (
    CountingValueFn,
    brute_force_shapley,
    harsanyi_game,
    random_table,
    table_game,
    weighted_voting_game,
)


def test_all_coalitions_order():
    rows = all_coalitions(3)
    assert rows.shape == (8, 3) and rows.dtype == bool
    np.testing.assert_array_equal(rows[0], [False, False, False])
    np.testing.assert_array_equal(rows[5], [True, False, True])  # 5 = 0b101
    np.testing.assert_array_equal(rows[7], [True, True, True])


def test_additive_game():
    a = np.array([0.1, -0.2, 0.3, 0.05])
    phi = exact_shapley(lambda s: s.astype(float) @ a, 4)
    np.testing.assert_allclose(phi, a, atol=1e-15)


def test_unanimity_game():
    # u_T, T = {1, 3}: v(S) = 1 iff T ⊆ S; φ = 1/|T| on T, 0 elsewhere.
    phi = exact_shapley(lambda s: (s[:, 1] & s[:, 3]).astype(float), 4)
    np.testing.assert_allclose(phi, [0.0, 0.5, 0.0, 0.5], atol=1e-15)


def test_glove_game():
    # Players 0, 1 hold left gloves, player 2 a right glove; v(S) = matched pairs.
    def v(s):
        return np.minimum(s[:, :2].sum(axis=1), s[:, 2]).astype(float)

    np.testing.assert_allclose(exact_shapley(v, 3), [1 / 6, 1 / 6, 2 / 3], atol=1e-15)


def test_airport_game():
    # Littlechild & Owen (1973): v(S) = max_{i∈S} c_i with c = (1, 3, 6) gives
    # φ_i = Σ_{k≤i} (c_k − c_{k−1}) / (n − k + 1) = (1/3, 1/3 + 1, 1/3 + 1 + 3).
    c = np.array([1.0, 3.0, 6.0])

    def v(s):
        return np.where(s, c, 0.0).max(axis=1)

    np.testing.assert_allclose(exact_shapley(v, 3), [1 / 3, 4 / 3, 13 / 3], atol=1e-14)


@pytest.mark.parametrize(
    ("quota", "weights", "expected"),
    [
        # [51; 50, 49, 1]: player 0 pivotal in 4 of 6 orders, the others in 1 each.
        (51, [50, 49, 1], [2 / 3, 1 / 6, 1 / 6]),
        # [3; 2, 1, 1, 1]: player 0 pivotal iff in position 2 or 3 (1/2); the rest share 1/2.
        (3, [2, 1, 1, 1], [1 / 2, 1 / 6, 1 / 6, 1 / 6]),
        # Simple majority of three equal voters.
        (2, [1, 1, 1], [1 / 3, 1 / 3, 1 / 3]),
    ],
)
def test_weighted_voting_game(quota, weights, expected):
    phi = exact_shapley(weighted_voting_game(quota, weights), len(weights))
    np.testing.assert_allclose(phi, expected, atol=1e-15)


# Paper Appendix 8, Table 3: changes a (leg length), b (leg angle), c (torso size).
# v(∅) = .50, v(a) = v(b) = .56, v(c) = .54, v(ab) = .56, v(ac) = v(bc) = .61, v(abc) = .61.
_TABLE3 = {(): 0.50, (0,): 0.56, (1,): 0.56, (2,): 0.54, (0, 1): 0.56, (0, 2): 0.61,
           (1, 2): 0.61, (0, 1, 2): 0.61}  # fmt: skip


def _table3_game():
    table = np.zeros(8)
    for members, value in _TABLE3.items():
        table[sum(1 << i for i in members)] = value
    return table_game(table)


def test_paper_table3_shapley_values():
    phi = exact_shapley(_table3_game(), 3)
    # Exact: φ_a = φ_b = 0.19/6, φ_c = 0.28/6; Σφ = v(abc) − v(∅) = 0.11.
    np.testing.assert_allclose(phi, [0.19 / 6, 0.19 / 6, 0.28 / 6], atol=1e-15)
    # The paper reports "3% for a and b, and 4.67% for c".
    assert round(phi[0], 2) == 0.03 and round(phi[1], 2) == 0.03
    assert round(phi[2], 4) == 0.0467


def test_paper_table3_marginal_contributions():
    """Table 3's rows, recomputed from the game its text describes.

    Four rows match the printed table. In rows "cab" and "cba" the paper prints 0.06 for the
    second change, but the text's v(ac) − v(c) = v(bc) − v(c) = 0.61 − 0.54 = 0.07 (the printed
    rows sum to 0.10 ≠ v(N) − v(∅) = 0.11). Hence the exact φ_a = φ_b = 3.17%, which the paper
    rounds to 3%, and the printed 3% + 3% + 4.67% falls short of the 11% efficiency requires.
    """
    v = _TABLE3
    printed = {
        "abc": (0.06, 0.0, 0.05),
        "acb": (0.06, 0.0, 0.05),
        "bac": (0.0, 0.06, 0.05),
        "bca": (0.0, 0.06, 0.05),
        "cab": (0.06, 0.0, 0.04),
        "cba": (0.0, 0.06, 0.04),
    }
    for name, row in printed.items():
        order = ["abc".index(ch) for ch in name]
        mc = np.zeros(3)
        for k, player in enumerate(order):
            mc[player] = v[tuple(sorted(order[: k + 1]))] - v[tuple(sorted(order[:k]))]
        corrected = {"cab": (0.07, 0.0, 0.04), "cba": (0.0, 0.07, 0.04)}
        expected = corrected.get(name, row)
        np.testing.assert_allclose(mc, expected, atol=1e-12, err_msg=name)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_matches_brute_force_over_permutations(n):
    v = table_game(random_table(n, np.random.default_rng(n)))
    np.testing.assert_allclose(exact_shapley(v, n), brute_force_shapley(v, n), atol=1e-12)


def test_harsanyi_closed_form():
    v, phi = harsanyi_game(6, {(0,): 1.0, (1, 2): 0.6, (0, 3, 4): -0.9, (5,): 0.0}, base=2.0)
    np.testing.assert_allclose(exact_shapley(v, 6), phi, atol=1e-14)
    np.testing.assert_allclose(phi, [0.7, 0.3, 0.3, -0.3, -0.3, 0.0], atol=1e-15)


@pytest.mark.parametrize("seed", range(5))
def test_axioms_on_random_games(seed):
    rng = np.random.default_rng(100 + seed)
    n = 7
    rows = all_coalitions(n)
    u = random_table(n, rng)
    # Symmetrise players 1 and 2: v(S) = (u(S) + u(swap_12 S)) / 2.
    swapped = rows.copy()
    swapped[:, [1, 2]] = rows[:, [2, 1]]
    u = 0.5 * (u + u[swapped.astype(np.int64) @ (1 << np.arange(n))])
    # Make player 6 a dummy worth 0.25: v(S ∪ {6}) − v(S) = 0.25 for every S.
    without_6 = rows.copy()
    without_6[:, 6] = False
    table = u[without_6.astype(np.int64) @ (1 << np.arange(n))] + 0.25 * rows[:, 6]
    phi = exact_shapley(table_game(table), n)
    assert phi.sum() == pytest.approx(table[-1] - table[0], abs=1e-12)  # efficiency
    assert phi[1] == pytest.approx(phi[2], abs=1e-12)  # symmetry
    assert phi[6] == pytest.approx(0.25, abs=1e-12)  # dummy
    # Null player: with the dummy's own worth removed, player 6 gets exactly 0.
    phi_null = exact_shapley(table_game(table - 0.25 * rows[:, 6]), n)
    assert phi_null[6] == pytest.approx(0.0, abs=1e-12)
    # Linearity: φ(v + 2w) = φ(v) + 2φ(w).
    w = random_table(n, rng)
    phi_sum = exact_shapley(table_game(table + 2.0 * w), n)
    np.testing.assert_allclose(phi_sum, phi + 2.0 * exact_shapley(table_game(w), n), atol=1e-12)


def test_single_batched_call_and_chunking():
    v = CountingValueFn(table_game(random_table(6, np.random.default_rng(0))))
    phi = exact_shapley(v, 6)
    assert len(v.batches) == 1 and v.batches[0].shape == (64, 6)
    chunked = CountingValueFn(v.value_fn)
    phi_chunked = exact_shapley(chunked, 6, max_batch_rows=20)
    assert [b.shape[0] for b in chunked.batches] == [20, 20, 20, 4]
    np.testing.assert_array_equal(phi, phi_chunked)


def test_refuses_more_than_20_players():
    def never_called(s):
        raise AssertionError("value_fn must not be called")

    with pytest.raises(ValueError, match=f"limit of {MAX_EXACT_PLAYERS} players"):
        exact_shapley(never_called, 21)


def test_twenty_players_is_allowed_and_fast():
    a = np.arange(20, dtype=float)
    np.testing.assert_allclose(exact_shapley(lambda s: s @ a, 20), a, atol=1e-9)


@pytest.mark.parametrize(
    ("value_fn", "match"),
    [
        (lambda s: np.zeros((s.shape[0], 1)), r"shape \(8, 1\).*expected shape \(8,\)"),
        (lambda s: np.zeros(s.shape[0] - 1), r"expected shape \(8,\)"),
        (lambda s: np.where(s[:, 0], np.nan, 0.0), "non-finite"),
        (lambda s: np.full(s.shape[0], np.inf), "non-finite"),
        (lambda s: ["x"] * s.shape[0], "real numbers"),
    ],
)
def test_bad_value_fn_output(value_fn, match):
    with pytest.raises(ValueError, match=match):
        exact_shapley(value_fn, 3)


@pytest.mark.parametrize("n", [0, -1, 2.0, True])
def test_bad_n_players(n):
    with pytest.raises(ValueError, match="n_players"):
        exact_shapley(lambda s: np.zeros(len(s)), n)


def test_permutation_identity_used_by_brute_force():
    # Sanity of the test helper itself on the glove game.
    def v(s):
        return np.minimum(s[:, :2].sum(axis=1), s[:, 2]).astype(float)

    assert len(list(itertools.permutations(range(3)))) == 6
    np.testing.assert_allclose(brute_force_shapley(v, 3), [1 / 6, 1 / 6, 2 / 3], atol=1e-15)
