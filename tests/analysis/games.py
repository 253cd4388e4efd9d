"""Cooperative games with known Shapley values, for the Shapley tests.

Every constructor returns a vectorised ``value_fn``: coalitions (k, n) bool → values (k,) float.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping, Sequence

import numpy as np

ValueFn = Callable[[np.ndarray], np.ndarray]


def table_game(table: np.ndarray) -> ValueFn:
    """v(S) = table[Σ_{j ∈ S} 2**j]; table shape (2**n,) (the order of ``all_coalitions``)."""
    table = np.asarray(table, dtype=np.float64)
    n = int(round(math.log2(table.shape[0])))
    bits = 1 << np.arange(n)

    def value_fn(coalitions: np.ndarray) -> np.ndarray:
        return table[coalitions.astype(np.int64) @ bits]

    return value_fn


def random_table(n: int, rng: np.random.Generator) -> np.ndarray:
    """A random game table, shape (2**n,), standard normal values."""
    return rng.normal(size=1 << n)


def harsanyi_game(
    n: int, dividends: Mapping[tuple[int, ...], float], base: float = 0.0
) -> tuple[ValueFn, np.ndarray]:
    """v(S) = base + Σ_{T ⊆ S} d_T from Harsanyi dividends d_T, and its Shapley values.

    φ_i = Σ_{T ∋ i} d_T / |T| (each unanimity game u_T splits d_T equally over T).
    """
    sets = list(dividends)
    members = np.zeros((len(sets), n))
    for row, t in enumerate(sets):
        members[row, list(t)] = 1.0
    sizes = members.sum(axis=1)
    d = np.array([dividends[t] for t in sets], dtype=np.float64)
    phi = (members * (d / sizes)[:, None]).sum(axis=0)

    def value_fn(coalitions: np.ndarray) -> np.ndarray:
        contained = (coalitions.astype(np.float64) @ members.T) == sizes  # (k, n_sets)
        return base + contained @ d

    return value_fn, phi


def interaction_game_25(seed: int = 7) -> tuple[ValueFn, np.ndarray]:
    """A 25-player win-rate-like game: v(∅) = 0.5, additive + pairwise + triple + 5-way terms.

    Every player is in a pair, and most in a higher-order term, so no estimator is exact.
    """
    n = 25
    rng = np.random.default_rng(seed)
    dividends: dict[tuple[int, ...], float] = {}
    for i in range(n):
        dividends[(i,)] = float(rng.uniform(-0.005, 0.02))
    perm = rng.permutation(n)
    for k in range(0, n - 1, 2):  # a perfect-ish matching of pairs, plus extra random pairs
        dividends[tuple(sorted((int(perm[k]), int(perm[k + 1]))))] = float(rng.uniform(-0.02, 0.02))
    dividends[(int(perm[-1]), int(perm[0]))] = 0.01
    for _ in range(10):
        t = tuple(sorted(int(x) for x in rng.choice(n, size=3, replace=False)))
        dividends[t] = float(rng.uniform(-0.03, 0.03))
    dividends[(0, 5, 10, 15, 20)] = 0.05
    return harsanyi_game(n, dividends, base=0.5)


def brute_force_shapley(value_fn: ValueFn, n: int) -> np.ndarray:
    """φ by averaging marginal vectors over all n! permutations (the definition, paper §2)."""
    phi = np.zeros(n)
    perms = list(itertools.permutations(range(n)))
    for perm in perms:
        rows = np.zeros((n + 1, n), dtype=bool)
        for k, player in enumerate(perm):
            rows[k + 1 :, player] = True
        v = value_fn(rows)
        phi[list(perm)] += np.diff(v)
    return phi / len(perms)


def weighted_voting_game(quota: float, weights: Sequence[float]) -> ValueFn:
    """v(S) = 1 if Σ_{i ∈ S} w_i ≥ quota else 0 (Shapley & Shubik, 1954)."""
    w = np.asarray(weights, dtype=np.float64)

    def value_fn(coalitions: np.ndarray) -> np.ndarray:
        return (coalitions.astype(np.float64) @ w >= quota).astype(np.float64)

    return value_fn


class CountingValueFn:
    """Wraps a value_fn and records the batches it is called with (for budget tests)."""

    def __init__(self, value_fn: ValueFn) -> None:
        self.value_fn = value_fn
        self.batches: list[np.ndarray] = []

    def __call__(self, coalitions: np.ndarray) -> np.ndarray:
        self.batches.append(np.array(coalitions, copy=True))
        return self.value_fn(coalitions)

    @property
    def rows(self) -> np.ndarray:
        """All rows passed so far, shape (total, n)."""
        return np.concatenate(self.batches)
