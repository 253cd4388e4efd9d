"""Sampling estimators: accuracy at a fixed budget, axioms, stderr coverage, budget accounting,
determinism, caching and input errors."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from poem.analysis.shapley import (
    METHODS,
    CachedValueFn,
    ShapleyResult,
    all_coalitions,
    coalition_keys,
    estimate_shapley,
    exact_shapley,
    shapley_kernel_size_probs,
)

from .games import CountingValueFn, interaction_game_25, random_table, table_game

N25 = 25
# Rows used at budget 5000 by each method: 2 + samples · cost.
EXPECTED_AT_5000 = {
    "permutation": (208, 2 + 208 * 24),  # 4994
    "antithetic": (104, 2 + 104 * 48),  # 4994
    "kernel": (2499, 2 + 2499 * 2),  # 5000
}


@pytest.fixture(scope="module")
def game25():
    return interaction_game_25()


def _z_scores(res: ShapleyResult, phi: np.ndarray) -> np.ndarray:
    # Round-off (≈1e-16) is not sampling error: an entry the estimator gets exactly right can
    # have stderr ≈ 1e-18 (e.g. antithetic pairs cancel pairwise interactions).
    err = np.maximum(np.abs(res.values - phi) - 1e-12, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(err == 0.0, 0.0, err / res.stderr)


@pytest.mark.parametrize("method", METHODS)
def test_accuracy_on_25_player_game_at_fixed_budget(game25, method):
    value_fn, phi = game25
    res = estimate_shapley(value_fn, N25, budget=5000, method=method, seed=0)
    assert (res.n_samples, res.n_evaluations) == EXPECTED_AT_5000[method]
    assert res.values.shape == res.stderr.shape == (N25,)
    # Within the stated error: every player within 4 standard errors …
    assert _z_scores(res, phi).max() < 4.0
    # … and the stderr is the right size: RMSE within a factor 2 of the RMS stderr.
    rmse = np.sqrt(np.mean((res.values - phi) ** 2))
    rms_se = np.sqrt(np.mean(res.stderr**2))
    assert 0.5 * rms_se < rmse < 2.0 * rms_se
    # Absolute accuracy at this budget (the Shapley values span about [-0.01, 0.04]).
    assert rmse < 0.002


@pytest.mark.parametrize("method", METHODS)
def test_efficiency_exact_for_every_estimator(game25, method):
    value_fn, _ = game25
    res = estimate_shapley(value_fn, N25, budget=800, method=method, seed=3)
    total = value_fn(np.ones((1, N25), dtype=bool))[0] - value_fn(np.zeros((1, N25), bool))[0]
    assert res.values.sum() == pytest.approx(total, abs=1e-12)
    assert res.value_full - res.value_empty == pytest.approx(total, abs=1e-15)


def _symmetric_dummy_game(seed: int) -> tuple[np.ndarray, int, int, int]:
    """A random 8-player table where players 1, 2 are symmetric and 7 is a null player."""
    n = 8
    rng = np.random.default_rng(seed)
    rows = all_coalitions(n)
    bits = 1 << np.arange(n)
    u = random_table(n, rng)
    swapped = rows.copy()
    swapped[:, [1, 2]] = rows[:, [2, 1]]
    u = 0.5 * (u + u[swapped.astype(np.int64) @ bits])
    without_null = rows.copy()
    without_null[:, 7] = False
    return u[without_null.astype(np.int64) @ bits], 1, 2, 7


@pytest.mark.parametrize("method", METHODS)
def test_axioms_approximately_for_estimators(method):
    table, i, j, null = _symmetric_dummy_game(11)
    value_fn = table_game(table)
    res = estimate_shapley(value_fn, 8, budget=4000, method=method, seed=1)
    assert res.values.sum() == pytest.approx(table[-1] - table[0], abs=1e-12)  # efficiency
    # Symmetry: φ̂_1 ≈ φ̂_2 within their joint sampling error.
    assert abs(res.values[i] - res.values[j]) < 4.0 * np.hypot(res.stderr[i], res.stderr[j])
    if method == "kernel":  # regression: the null player is ≈ 0, within its stderr
        assert abs(res.values[null]) < 4.0 * res.stderr[null]
    else:  # every marginal contribution of a null player is exactly 0
        assert res.values[null] == 0.0 and res.stderr[null] == 0.0
    phi = exact_shapley(value_fn, 8)
    assert _z_scores(res, phi).max() < 4.0


@pytest.mark.parametrize("method", METHODS)
def test_stderr_coverage_over_200_seeds(method):
    """About 95% of the true values lie within ±1.96·stderr (cheap 6-player random game)."""
    n = 6
    value_fn = table_game(random_table(n, np.random.default_rng(0)))
    phi = exact_shapley(value_fn, n)
    covered = []
    for seed in range(200):
        # 202 rows: 40 permutations, 20 antithetic pairs, or 100 kernel pairs.
        res = estimate_shapley(value_fn, n, budget=202, method=method, seed=seed)
        covered.append(np.abs(res.values - phi) <= 1.96 * res.stderr)
    coverage = float(np.mean(covered))
    assert 0.88 <= coverage <= 0.99, coverage


@pytest.mark.parametrize("method", METHODS)
def test_stderr_coverage_noisy_25_player_game(game25, method):
    """With noisy values (win rates from m = 1000 matches) and noise_std given, coverage ≈ 95%.

    ``noise_std`` only widens the error bars (the shared noise of v(∅), v(N)); the estimate is
    unchanged.
    """
    value_fn, phi = game25
    sigma = 0.5 / np.sqrt(1000)
    covered, widened = [], []

    def noisy_game(noise_seed):
        noise = np.random.default_rng(noise_seed)
        return lambda s: value_fn(s) + noise.normal(0.0, sigma, s.shape[0])

    for seed in range(60):
        res = estimate_shapley(
            noisy_game(10_000 + seed), N25, 2000, method, seed=seed, noise_std=sigma
        )
        covered.append(np.abs(res.values - phi) <= 1.96 * res.stderr)
        plain = estimate_shapley(noisy_game(10_000 + seed), N25, 2000, method, seed=seed)
        np.testing.assert_array_equal(plain.values, res.values)
        widened.append(np.all(res.stderr >= plain.stderr))
    assert all(widened)
    coverage = float(np.mean(covered))
    assert 0.88 <= coverage <= 0.995, coverage


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("budget", [80, 99, 100, 1234])
def test_budget_respected_and_endpoints_evaluated_once(game25, method, budget):
    value_fn, _ = game25
    counting = CountingValueFn(value_fn)
    res = estimate_shapley(counting, N25, budget=budget, method=method, seed=0)
    rows = counting.rows
    assert rows.shape[0] == res.n_evaluations <= budget
    assert len(counting.batches) == 1  # everything in one batch
    sizes = rows.sum(axis=1)
    assert int((sizes == 0).sum()) == 1 and int((sizes == N25).sum()) == 1
    assert not rows[0].any() and rows[1].all()  # v(∅), v(N) first
    # No budget is wasted: another sample would not have fitted.
    cost = {"permutation": N25 - 1, "antithetic": 2 * (N25 - 1), "kernel": 2}[method]
    assert budget - res.n_evaluations < cost
    assert res.n_evaluations == 2 + res.n_samples * cost


@pytest.mark.parametrize("method", METHODS)
def test_max_batch_rows_chunks_without_changing_result(game25, method):
    value_fn, _ = game25
    whole = estimate_shapley(value_fn, N25, budget=1000, method=method, seed=5)
    counting = CountingValueFn(value_fn)
    chunked = estimate_shapley(counting, N25, 1000, method, 5, max_batch_rows=128)
    sizes = [b.shape[0] for b in counting.batches]
    assert max(sizes) <= 128 and sum(sizes) == whole.n_evaluations and len(sizes) > 1
    np.testing.assert_array_equal(whole.values, chunked.values)
    np.testing.assert_array_equal(whole.stderr, chunked.stderr)


@pytest.mark.parametrize("method", METHODS)
def test_determinism(game25, method):
    value_fn, _ = game25
    a = estimate_shapley(value_fn, N25, budget=600, method=method, seed=42)
    b = estimate_shapley(value_fn, N25, budget=600, method=method, seed=42)
    c = estimate_shapley(value_fn, N25, budget=600, method=method, seed=43)
    np.testing.assert_array_equal(a.values, b.values)
    np.testing.assert_array_equal(a.stderr, b.stderr)
    assert not np.array_equal(a.values, c.values)
    g = estimate_shapley(value_fn, N25, 600, method, np.random.default_rng(42))
    np.testing.assert_array_equal(a.values, g.values)


def test_antithetic_beats_permutation_and_is_exact_on_pairwise_games():
    # Reversal cancels pairwise interactions exactly: for v with Harsanyi terms of order ≤ 2
    # each permutation/reverse pair gives the exact Shapley vector.
    rng = np.random.default_rng(0)
    a = rng.normal(size=10)
    w = np.triu(rng.normal(size=(10, 10)), 1)

    def v(s):
        x = s.astype(float)
        return x @ a + np.einsum("ki,ij,kj->k", x, w, x)

    phi = a + 0.5 * (w.sum(axis=0) + w.sum(axis=1))
    res = estimate_shapley(v, 10, budget=2 + 18, method="antithetic", seed=0)
    np.testing.assert_allclose(res.values, phi, atol=1e-12)
    perm = estimate_shapley(v, 10, budget=2 + 18 * 30, method="permutation", seed=0)
    assert np.abs(perm.values - phi).max() > 1e-3


@pytest.mark.parametrize("method", METHODS)
def test_small_games_exact_cases(method):
    # n = 1: φ = v(N) − v(∅) with no sampling.
    res1 = estimate_shapley(lambda s: 3.0 + 2.0 * s[:, 0], 1, budget=2, method=method)
    assert res1.values.tolist() == [2.0] and res1.stderr.tolist() == [0.0]
    assert res1.n_evaluations == 2
    # n = 2: the paired methods see every coalition and are exact.
    table = np.array([0.0, 1.0, 3.0, 10.0])
    v = table_game(table)
    res2 = estimate_shapley(v, 2, budget=10, method=method, seed=0)
    phi = exact_shapley(v, 2)
    np.testing.assert_allclose(phi, [4.0, 6.0])
    if method != "permutation":
        np.testing.assert_allclose(res2.values, phi, atol=1e-12)
        np.testing.assert_allclose(res2.stderr, 0.0, atol=1e-12)


def test_one_sample_has_infinite_stderr():
    value_fn, _ = interaction_game_25()
    res = estimate_shapley(value_fn, N25, budget=2 + 24, method="permutation", seed=0)
    assert res.n_samples == 1 and np.all(np.isinf(res.stderr))
    low, high = res.interval()
    assert np.all(np.isinf(low)) and np.all(np.isinf(high))


def test_result_helpers():
    res = ShapleyResult(
        values=np.array([0.1, 0.3, 0.1, -0.2]),
        stderr=np.array([0.01, 0.02, 0.0, 0.01]),
        n_evaluations=10,
        method="permutation",
        n_samples=5,
        value_empty=0.0,
        value_full=0.3,
    )
    np.testing.assert_array_equal(res.ranking(), [1, 0, 2, 3])  # ties in player order
    assert res.n_players == 4 and res.dof == 4
    low, high = res.interval(0.95)
    q = 2.7764451051977987  # Student t, 4 dof, 97.5%
    np.testing.assert_allclose(high - res.values, q * res.stderr, rtol=1e-12)
    np.testing.assert_allclose(res.values - low, q * res.stderr, rtol=1e-12)
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.values = np.zeros(4)  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        res.values[0] = 1.0
    with pytest.raises(ValueError, match="confidence"):
        res.interval(1.5)
    kernel = dataclasses.replace(res, method="kernel", n_samples=500)
    assert kernel.dof == 99  # jackknife over 100 groups


def test_kernel_size_distribution():
    # P(s) ∝ 1 / (s (n − s)); n = 4: weights 1/3, 1/4, 1/3 → (4/11, 3/11, 4/11).
    np.testing.assert_allclose(shapley_kernel_size_probs(4), [4 / 11, 3 / 11, 4 / 11])


# ---- errors --------------------------------------------------------------------------------


def _zeros(s):
    return np.zeros(s.shape[0])


@pytest.mark.parametrize(
    ("method", "budget", "need"),
    [("permutation", 25, 26), ("antithetic", 49, 50), ("kernel", 3, 4)],
)
def test_budget_too_small(method, budget, need):
    with pytest.raises(ValueError, match=f"budget={budget} is too small.*at least {need} rows"):
        estimate_shapley(_zeros, N25, budget=budget, method=method)
    # Exactly the minimum is accepted (for kernel with 2 players: 25 would be singular).
    n = 2 if method == "kernel" else N25
    assert estimate_shapley(_zeros, n, budget=need, method=method).n_samples == 1


def test_kernel_singular_regression_is_an_error():
    with pytest.raises(ValueError, match=r"singular regression\); increase budget"):
        estimate_shapley(_zeros, N25, budget=6, method="kernel")


def test_unknown_method_and_bad_arguments():
    with pytest.raises(ValueError, match="unknown method 'owen'"):
        estimate_shapley(_zeros, 3, method="owen")
    with pytest.raises(ValueError, match="budget must be an int"):
        estimate_shapley(_zeros, 3, budget=100.0)
    with pytest.raises(ValueError, match="n_players"):
        estimate_shapley(_zeros, 0)
    with pytest.raises(ValueError, match="max_batch_rows"):
        estimate_shapley(_zeros, 3, max_batch_rows=0)
    with pytest.raises(ValueError, match="noise_std"):
        estimate_shapley(_zeros, 3, noise_std=-1.0)


@pytest.mark.parametrize("method", METHODS)
def test_bad_value_fn_output_names_the_problem(method):
    with pytest.raises(
        ValueError, match=r"value_fn returned shape \(\d+, 1\).*expected shape \(\d+,\)"
    ):
        estimate_shapley(lambda s: np.zeros((s.shape[0], 1)), 3, 100, method)
    with pytest.raises(ValueError, match="non-finite"):
        estimate_shapley(lambda s: np.where(s.sum(1) == 2, np.nan, 0.0), 3, 100, method)


# ---- caching -------------------------------------------------------------------------------


def test_coalition_keys():
    rows = np.array([[True, False, True], [False, False, False]])
    assert coalition_keys(rows) == ["101", "000"]


def test_cached_value_fn_memoises_and_uses_a_dict_store():
    inner = CountingValueFn(table_game(random_table(3, np.random.default_rng(0))))
    store: dict[str, float] = {}
    cached = CachedValueFn(inner, 3, cache=store)
    batch = np.array([[1, 0, 0], [1, 0, 0], [0, 1, 1]], dtype=bool)
    first = cached(batch)
    assert inner.batches[0].shape == (2, 3)  # duplicate row evaluated once
    second = cached(batch[::-1])
    assert len(inner.batches) == 1  # all hits: the wrapped value_fn is not called
    np.testing.assert_array_equal(first, second[::-1])
    assert (cached.n_calls, cached.n_rows_requested, cached.n_rows_evaluated) == (2, 6, 2)
    assert set(store) == {"100", "011"}
    # A new wrapper over the same (persistent) store re-evaluates nothing.
    again = CachedValueFn(inner, 3, cache=store)
    np.testing.assert_array_equal(again(batch), first)
    assert len(inner.batches) == 1 and again.n_rows_evaluated == 0


def test_cached_value_fn_with_estimator_on_a_small_game():
    value_fn = table_game(random_table(4, np.random.default_rng(1)))
    plain = estimate_shapley(value_fn, 4, budget=302, method="antithetic", seed=0)
    cached = CachedValueFn(value_fn, 4)
    res = estimate_shapley(cached, 4, budget=302, method="antithetic", seed=0)
    np.testing.assert_array_equal(plain.values, res.values)
    assert cached.n_rows_requested == 302 and cached.n_rows_evaluated <= 16


def test_cached_value_fn_validates_input():
    cached = CachedValueFn(_zeros, 3)
    with pytest.raises(ValueError, match=r"shape \(k, 3\)"):
        cached(np.zeros((2, 4), dtype=bool))
    with pytest.raises(ValueError, match="boolean"):
        cached(np.full((2, 3), 0.5))
    np.testing.assert_array_equal(cached(np.array([[0, 1, 1]])), [0.0])
