"""Shapley error bars of the body game when every coalition is played on the same seeds."""

from __future__ import annotations

import types

import numpy as np
import pytest
from scipy import stats

import poem.analysis.body_game as bg

N, M = 25, 64


class CRNGame:
    """The body game's interface with a known answer: match j of every coalition draws the
    same latent u_j (common random numbers) and is won when u_j < p(S), p linear plus
    pairwise in the coalition, so the Shapley values are known in closed form."""

    def __init__(self, rep: int, w: np.ndarray, pair: np.ndarray):
        self.u = np.random.default_rng(10_000 + rep).random(4 * M)
        self.w, self.pair = w, pair
        self.n_players = self.n_changed = N
        self.players = np.arange(N)
        self.names = tuple(f"p{i}" for i in range(N))
        self.episodes, self.endpoint_episodes = M, 4 * M
        self.matches_simulated, self.seed, self.deterministic = 0, 0, True
        self.draw_value = 0.0  # no draws: won or lost
        self.agent = self.baseline = types.SimpleNamespace(id=0)
        self.run = types.SimpleNamespace(path="crn", checkpoint=types.SimpleNamespace(name="c0"))
        self.evolved = self.original = None
        self._memo: dict[bytes, np.ndarray] = {}

    def reduced_scores_fn(self, coalitions):
        out = []
        for c in np.asarray(coalitions, bool):
            k = c.tobytes()
            if k not in self._memo:
                m = self.endpoint_episodes if (c.all() or not c.any()) else M
                x = c.astype(float)
                self._memo[k] = (self.u[:m] < 0.45 + x @ self.w + x @ self.pair @ x).astype(float)
            out.append(self._memo[k])
        return out

    def reduced_value_fn(self, coalitions):
        return np.array([s.mean() for s in self.reduced_scores_fn(coalitions)])


def _truth_and_game_factory():
    g = np.random.default_rng(3)
    w = g.normal(scale=0.01, size=N) + 0.004
    pair = np.triu(g.normal(scale=0.004, size=(N, N)), 1)
    return w + 0.5 * (pair.sum(1) + pair.sum(0)), lambda rep: CRNGame(rep, w, pair)


@pytest.fixture
def no_bodies(monkeypatch):
    monkeypatch.setattr(bg, "relative_change", lambda a, b: np.zeros(N))


@pytest.mark.slow
def test_intervals_cover_the_truth_under_common_random_numbers(no_bodies):
    """With the seed jackknife the 95% intervals cover the true values in ≈ 97% of 60 games
    (every player ≥ 93%); from the spread over permutations alone, which cannot see the match
    noise the common seeds share, in ≈ 80% (one player 33%)."""
    truth, game = _truth_and_game_factory()
    hits, sampling_only, seed_part = [], [], []
    for rep in range(60):
        an = bg.shapley_analysis(game(rep), budget=500, method="antithetic", seed=rep)
        hits.append((an.ci_low <= truth) & (truth <= an.ci_high))
        half = stats.t.ppf(0.975, an.result.dof) * an.sampling_stderr
        sampling_only.append(np.abs(an.values - truth) <= half)
        seed_part.append(an.seed_stderr.mean() / an.stderr.mean())
        np.testing.assert_allclose(an.stderr**2, an.sampling_stderr**2 + an.seed_stderr**2)
        assert an.settings["seed_blocks"] == bg.SEED_BLOCKS
    cover = np.mean(hits, axis=0)
    assert cover.mean() >= 0.92 and cover.min() >= 0.8, (cover.mean(), cover.min())
    assert np.mean(seed_part) > 0.5  # the shared noise is most of the error
    assert np.mean(sampling_only) < 0.88 and np.mean(sampling_only, axis=0).min() < 0.6


def test_seed_jackknife_is_zero_without_match_noise():
    """A noiseless game (every match scores v(S)) has no seed error."""

    def scores(rows):
        return [np.full(8, 0.5 + 0.01 * r.sum()) for r in np.asarray(rows, bool)]

    se = bg.seed_jackknife_stderr(scores, 5, 4, budget=50, method="permutation", seed=0)
    np.testing.assert_allclose(se, 0.0, atol=1e-12)
    with pytest.raises(ValueError, match="blocks"):
        bg.seed_jackknife_stderr(scores, 5, 1, budget=50, method="permutation", seed=0)


def test_one_changed_parameter_gets_a_finite_interval(no_bodies):
    """With one player there are no permutations to spread over: the interval comes from the
    seed jackknife alone (its degrees of freedom, not the estimator's zero)."""
    game = CRNGame(0, np.full(N, 0.0), np.zeros((N, N)))
    game.n_changed, game.players, game.names = 1, np.arange(1), ("p0",)
    game.n_players = 1
    w = 0.2

    def scores(coalitions):
        c = np.asarray(coalitions, bool)
        return [(game.u[: game.endpoint_episodes] < 0.4 + w * r.sum()).astype(float) for r in c]

    game.reduced_scores_fn = scores
    game.reduced_value_fn = lambda c: np.array([s.mean() for s in scores(c)])
    an = bg.shapley_analysis(game, budget=10, method="permutation", seed=0)
    assert np.isfinite(an.ci_low).all() and np.isfinite(an.ci_high).all()
    assert an.ci_low[0] < w < an.ci_high[0] and an.seed_stderr[0] > 0
