"""The body-change game with real physics (smoke run): endpoints, CRN, cache, null players,
and the `poem shapley` / `poem ablation` CLIs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from poem.analysis.ablation import (
    ABLATION_KEYS,
    ORDERS,
    AblationResult,
    ablation_orders,
    prefix_coalitions,
)
from poem.analysis.body_game import (
    ABLATION_STREAM,
    SHAPLEY_KEYS,
    BodyGame,
    ShapleyAnalysis,
    binomial_std,
    shapley_analysis,
)
from poem.analysis.runs import load_run
from poem.analysis.stats import win_rate_summary
from poem.store.league import LeagueLog


def _game(run, **kw):
    kw.setdefault("episodes", 4)
    kw.setdefault("deterministic", False)  # the smoke policies' means rarely decide a match
    return BodyGame(run, **kw)


def test_null_players_are_the_unchanged_parameters(smoke_agents):
    game = _game(smoke_agents, cache=False)
    v_evolved, v_original = game.evolved.to_vector(), game.original.to_vector()
    np.testing.assert_array_equal(game.changed, v_evolved != v_original)
    assert 0 < game.n_changed < game.n_players == 25
    null = int(np.flatnonzero(~game.changed)[0])
    a = np.zeros(25, bool)
    b = a.copy()
    b[null] = True  # differs only by a null player: same body, same cache key
    assert game.key(a) == game.key(b)
    assert game.body(a) == game.body(b) == game.original
    assert game.body(np.ones(25, bool)) == game.evolved
    assert game.episodes_of(b) == game.endpoint_episodes == 16


def test_values_are_consistent_binomial_estimates(smoke_agents):
    game = _game(smoke_agents, cache=False, episodes=6, endpoint_episodes=12)
    rows = np.zeros((3, 25), bool)
    rows[1, game.players[:5]] = True  # two coalitions that differ, plus ∅
    rows[2] = game.changed
    res = game.results(rows)
    assert [r.n for r in res] == [12, 6, 12]  # endpoints get more episodes
    assert game.matches_simulated == 30 and game.coalitions_simulated == 3
    for r in res:
        s = win_rate_summary(r.wins, r.draws, r.losses, draw_value=0.0)
        assert s.ci_low <= r.value <= s.ci_high
        assert r.value == r.wins / r.n  # the paper's v(S): the share of matches won
        assert sum(r.reasons.values()) == r.n
        # the per-match scores (seed order) behind the counts, for the seed jackknife
        assert len(r.scores) == r.n and set(r.scores) <= {0.0, 1.0}
        assert sum(r.scores) == r.wins
    # the same coalitions on other episode seeds: estimates of the same probabilities
    other = _game(smoke_agents, cache=False, episodes=6, endpoint_episodes=12, seed=1).results(rows)
    for r, q in zip(res, other, strict=True):
        a = win_rate_summary(r.wins, r.draws, r.losses, confidence=0.999)
        b = win_rate_summary(q.wins, q.draws, q.losses, confidence=0.999)
        assert a.ci_low <= b.ci_high and b.ci_low <= a.ci_high
    # common random numbers and layout independence: same seeds → identical results
    again = _game(
        smoke_agents, cache=False, episodes=6, endpoint_episodes=12, batch_size=7
    ).results(rows[::-1])
    assert again[::-1] == res


@pytest.mark.slow  # ≈10 s; the default tier must stay under 5 min on 2 cores
def test_the_game_value_is_the_share_of_wins_and_half_draws_is_an_option(smoke_agents):
    """v(S) is the share of matches won (paper, Appendix 8); draw_value=0.5 counts a draw as
    half a win on the same matches, and shapley.json says which game it measured."""
    rows = np.zeros((2, 25), bool)
    paper = _game(smoke_agents, cache=False, episodes=6, endpoint_episodes=12)
    rows[1] = paper.changed
    half = _game(smoke_agents, cache=False, episodes=6, endpoint_episodes=12, draw_value=0.5)
    assert paper.draw_value == 0.0
    res_p, res_h = paper.results(rows), half.results(rows)
    assert sum(r.draws for r in res_p) > 0  # the smoke agents draw: the choice matters
    for p, h in zip(res_p, res_h, strict=True):
        assert (p.wins, p.draws, p.losses) == (h.wins, h.draws, h.losses)  # same matches
        assert p.value == p.wins / p.n and h.value == (h.wins + 0.5 * h.draws) / h.n
        assert sum(h.scores) == h.wins + 0.5 * h.draws
    assert paper.key(rows[1]) == half.key(rows[1])  # the cache holds matches, not values
    an = shapley_analysis(paper, budget=2 + (paper.n_changed - 1), method="permutation")
    d = an.to_json()
    assert d["settings"]["draw_value"] == 0.0 and "paper" in d["game_value"]
    assert d["v_full"] == pytest.approx(res_p[1].value)
    an = shapley_analysis(half, budget=2 + (half.n_changed - 1), method="permutation")
    d = an.to_json()
    assert d["settings"]["draw_value"] == 0.5 and "0.5 of a win" in d["game_value"]
    with pytest.raises(ValueError, match="draw_value"):
        _game(smoke_agents, cache=False, draw_value=2.0)


def test_cache_resumes_without_redoing_coalitions(run_copy):
    run = load_run(run_copy)
    rows = np.zeros((4, 25), bool)
    with _game(run) as game:
        rows[1, game.players[:3]] = True
        rows[2, game.players[3:6]] = True
        rows[3, game.players[:6]] = True
        first = game.value_fn(rows[:2])  # "interrupted" after two coalitions
        assert game.matches_simulated == 16 + 4
    with _game(run) as game:  # a new process: only the two new coalitions are played
        values = game.value_fn(rows)
        assert game.matches_simulated == 8 and game.coalitions_cached == 2
        np.testing.assert_array_equal(values[:2], first)
    with _game(run) as game:
        np.testing.assert_array_equal(game.value_fn(rows), values)
        assert game.matches_simulated == 0
        from_cache = game.results(rows)
    with _game(run, cache=False) as fresh:  # the cache keeps the per-match scores exactly
        assert fresh.results(rows) == from_cache
    with LeagueLog(run.run_dir.league_path) as log:
        cached = log.coalitions()
        assert len(cached) == 4
        assert sorted(c.n for c in cached.values()) == [4, 4, 4, 16]
        # an entry of an older version (counts, no per-match scores) is played again
        k, old = next(iter(cached.items()))
        log.put_coalition(
            k, old.value, old.n, {x: v for x, v in old.meta.items() if x != "scores2"}
        )
    with _game(run) as game:
        assert game.results(rows) == from_cache
        assert game.coalitions_cached == 3 and game.coalitions_simulated == 1


def test_shapley_endpoints_once_and_null_players_zero(smoke_agents):
    game = _game(smoke_agents, cache=False, endpoint_episodes=8)
    an = shapley_analysis(game, budget=2 + (game.n_changed - 1), method="permutation", seed=0)
    r = an.result
    assert r.n_evaluations == 2 + (game.n_changed - 1) and r.n_samples == 1
    # v(∅), v(N) simulated once (with their extra episodes), each other coalition once
    assert game.coalitions_simulated == r.n_evaluations  # one permutation: distinct rows
    assert game.matches_simulated == 2 * 8 + (r.n_evaluations - 2) * 4
    null = ~game.changed
    assert np.all(an.values[null] == 0.0) and np.all(an.stderr[null] == 0.0)
    assert np.all(np.isinf(an.stderr[game.changed]))  # one sample: no variance estimate
    assert an.settings["seed_blocks"] == 4  # m = 4 episodes: 4 blocks of one seed
    assert np.all(np.isfinite(an.seed_stderr)) and np.all(an.seed_stderr[null] == 0.0)
    assert an.values.sum() == pytest.approx(r.value_full - r.value_empty)
    assert an.noise_std == pytest.approx(
        max(binomial_std(r.value_empty, 8), binomial_std(r.value_full, 8))
    )
    d = an.to_json()
    assert d["stderr"][int(game.players[0])] is None  # JSON-safe
    assert d["run"] == str(smoke_agents.path) and d["checkpoint"] == smoke_agents.checkpoint.name
    back = ShapleyAnalysis.from_json(json.loads(json.dumps(d)))  # read back: the same
    assert back.to_json() == d and back.result.dof == r.dof
    np.testing.assert_array_equal(back.stderr, an.stderr)
    with pytest.raises(ValueError, match="unknown method"):
        shapley_analysis(game, method="exact")


def test_ablation_plays_other_matches_than_the_shapley_game(smoke_agents):
    """The curves that test the Shapley ranking must not reuse the matches that produced it."""
    shap = _game(smoke_agents, cache=False, episodes=16, endpoint_episodes=16)
    abl = _game(
        smoke_agents, cache=False, episodes=16, endpoint_episodes=16, stream=ABLATION_STREAM
    )
    assert not set(shap.seeds.tolist()) & set(abl.seeds.tolist())
    full = shap.changed.copy()
    assert shap.key(full) != abl.key(full)  # no cache entry is shared either
    # the Shapley game's keys are those of earlier versions (caches stay valid)
    assert "stream" not in shap.key(full) and "|stream=2|" in abl.key(full)


def test_ablation_orders_and_prefixes():
    v = np.array([0.1, -0.2, 0.0, 0.3])
    rel = np.array([0.01, -0.09, 0.0, 0.05])
    o = ablation_orders(v, rel)
    assert o["shapley_descending"].tolist() == [3, 0, 2, 1]
    assert o["shapley_ascending"].tolist() == [1, 2, 0, 3]
    assert o["magnitude"].tolist() == [1, 3, 0, 2]
    p = prefix_coalitions(o["magnitude"])
    assert p.shape == (5, 4) and p.sum(axis=1).tolist() == [0, 1, 2, 3, 4]
    assert p[2].tolist() == [False, True, False, True]


# ---------------------------------------------------------------------------------- CLI
@pytest.mark.slow
def test_cli_shapley_then_ablation(poem_main, run_copy, capsys):
    args = [
        "shapley",
        str(run_copy),
        "--budget",
        "60",
        "--episodes",
        "4",
        "--method",
        "permutation",
        "--sample",
        "--quiet",
    ]
    assert poem_main(args) == 0
    out = capsys.readouterr().out
    assert "Shapley value" in out and "unchanged" in out
    data = json.loads((run_copy / "shapley.json").read_text())
    assert set(data) == set(SHAPLEY_KEYS)
    assert ShapleyAnalysis.from_json(data).to_json() == data
    assert len(data["values"]) == len(data["names"]) == 25
    assert data["episodes"] == 4 and data["endpoint_episodes"] == 16
    assert data["settings"]["method"] == "permutation" and data["evaluations"] <= 60
    assert data["settings"]["draw_value"] == 0.0 and "paper" in data["game_value"]
    assert "v(S) = share of matches won" in out
    assert sum(data["values"]) == pytest.approx(data["v_full"] - data["v_empty"])
    first = data["matches_simulated"]
    assert first > 0
    # a second run reuses the coalition cache: nothing is simulated
    assert poem_main(args) == 0
    capsys.readouterr()
    again = json.loads((run_copy / "shapley.json").read_text())
    assert again["matches_simulated"] == 0 and again["values"] == data["values"]

    assert poem_main(["ablation", str(run_copy), "--matches", "2", "--quiet"]) == 0
    assert "shapley descending" in capsys.readouterr().out
    ab = json.loads((run_copy / "ablation.json").read_text())
    assert set(ab) == set(ABLATION_KEYS) and set(ab["curves"]) == set(ORDERS)
    assert AblationResult.from_json(ab).to_json() == ab
    assert ab["settings"]["seed_stream"] == ABLATION_STREAM
    assert ab["settings"]["draw_value"] == 0.0  # the Shapley game's
    for curve in ab["curves"].values():
        assert curve["n_changes"] == list(range(26)) and len(curve["win_rate"]) == 26
        assert all(
            lo <= w <= hi
            for lo, w, hi in zip(curve["ci_low"], curve["win_rate"], curve["ci_high"], strict=True)
        )
        assert all(
            w + d + x == 2
            for w, d, x in zip(curve["wins"], curve["draws"], curve["losses"], strict=True)
        )
    starts = {c["win_rate"][0] for c in ab["curves"].values()}
    ends = {c["win_rate"][-1] for c in ab["curves"].values()}
    assert len(starts) == 1 and len(ends) == 1  # same body, same seeds: same result
    order = ab["curves"]["shapley_descending"]["order"]
    assert order[0] == max(zip(data["values"], data["names"], strict=True))[1]
    for curve in ab["curves"].values():  # shares of wins
        assert curve["win_rate"] == [w / 2 for w in curve["wins"]]
    # draws as ½: recorded in shapley.json, and the ablation follows the Shapley file
    assert poem_main([*args, "--draw-value", "0.5"]) == 0
    capsys.readouterr()
    half = json.loads((run_copy / "shapley.json").read_text())
    assert half["settings"]["draw_value"] == 0.5 and half["matches_simulated"] == 0
    assert poem_main(["ablation", str(run_copy), "--matches", "2", "--quiet"]) == 0
    capsys.readouterr()
    ab = json.loads((run_copy / "ablation.json").read_text())
    assert ab["settings"]["draw_value"] == 0.5
    for curve in ab["curves"].values():
        assert curve["win_rate"] == [
            (w + 0.5 * d) / 2 for w, d in zip(curve["wins"], curve["draws"], strict=True)
        ]


def test_cli_shapley_and_ablation_bad_inputs(poem_main, run_copy, tmp_path, capsys):
    assert poem_main(["shapley", str(run_copy), "--agent", "99", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "--agent 99" in err and "not in run" in err
    assert poem_main(["shapley", str(run_copy), "--baseline", "7", "--quiet"]) == 2
    assert "--baseline 7" in capsys.readouterr().err
    assert poem_main(["shapley", str(run_copy), "--agent", "0", "--quiet"]) == 2
    assert "original body" in capsys.readouterr().err  # a body-fixed agent has no changes
    with pytest.raises(SystemExit):
        poem_main(["shapley", str(run_copy), "--draw-value", "2", "--quiet"])
    assert "--draw-value" in capsys.readouterr().err
    assert poem_main(["shapley", str(tmp_path / "nope")]) == 2
    assert "nope" in capsys.readouterr().err
    assert poem_main(["ablation", str(run_copy), "--quiet"]) == 2
    assert "shapley.json" in capsys.readouterr().err
    (run_copy / "shapley.json").write_text(json.dumps({"names": ["a"]}))  # not poem shapley's
    assert poem_main(["ablation", str(run_copy), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "poem ablation: error:" in err and "shapley.json: key 'players' is missing" in err
