"""A teacher run's agents against their frozen clones (``RunAgents.with_clones``,
``vs_clone``, ``poem scripted --clones``)."""

from __future__ import annotations

import dataclasses
import json

import jax
import numpy as np
import pytest

from poem import experiment
from poem.analysis.matches import MatchSpec, episode_seeds, play_matches
from poem.analysis.runs import load_run
from poem.analysis.vs_scripted import vs_clone
from poem.errors import UserError
from poem.learner import svg0
from poem.sim import rules


def _with_still_clones(run):
    """``run`` with a synthetic anchor: actors whose weights are all 0 (mean action 0)."""
    zero = jax.tree.map(np.zeros_like, run.policy.actor_params)
    anchor = svg0.PolicyParams(zero, run.policy.normalizer, run.policy.config)
    return dataclasses.replace(run, anchor=anchor)


def test_a_run_without_an_anchor_has_no_clones(smoke_agents):
    assert smoke_agents.anchor is None
    with pytest.raises(UserError, match="teacher"):
        smoke_agents.with_clones()


def test_with_clones_appends_every_agents_anchor_in_its_body(smoke_agents):
    run = _with_still_clones(smoke_agents)
    n = len(run.population)
    both = run.with_clones()
    assert len(both.population) == both.policy.num_agents == 2 * n
    for a in run.population:
        twin = both.agent(n + a.id)
        assert twin.genotype == a.genotype and twin.subpop == a.subpop
    obs = np.random.default_rng(0).normal(size=(2 * n, run.policy.config.obs_dim))
    ids = np.concatenate([np.arange(n), n + np.arange(n)])
    got = both.act(ids, obs.astype(np.float32))
    np.testing.assert_allclose(got[:n], run.act(np.arange(n), obs[:n].astype(np.float32)))
    np.testing.assert_allclose(got[n:], 0.0, atol=1e-6)  # the zero actors' mean action
    assert np.abs(got[:n]).max() > 1e-3
    with pytest.raises(UserError, match="no frozen clones"):
        both.with_clones()


def test_vs_clone_counts_from_the_agents_side_on_both_sides(smoke_agents):
    run = _with_still_clones(smoke_agents)
    n = len(run.population)
    got = vs_clone(run, [0, 2], n_matches=3, seed=4)
    seeds = episode_seeds(4, 3, stream=8)
    both = run.with_clones()
    for a in (0, 2):
        body = run.agent(a).genotype
        # the agent on side a of the first (n+1)//2 = 2 seeds, on side b of the last
        specs = [MatchSpec(a, n + a, body, body, int(s)) for s in seeds[:2]]
        specs.append(MatchSpec(n + a, a, body, body, int(seeds[2])))
        out = play_matches(both, specs).outcome
        mine = [rules.A_WINS, rules.A_WINS, rules.B_WINS]
        theirs = [rules.B_WINS, rules.B_WINS, rules.A_WINS]
        wins = sum(int(o == m) for o, m in zip(out, mine, strict=True))
        losses = sum(int(o == t) for o, t in zip(out, theirs, strict=True))
        assert got[a]["n"] == 3
        assert got[a]["win"] == pytest.approx(wins / 3)
        assert got[a]["loss"] == pytest.approx(losses / 3)
        assert got[a]["draw"] == pytest.approx(1 - (wins + losses) / 3)
    with pytest.raises(UserError, match="n_matches"):
        vs_clone(run, [0], n_matches=0)


def test_poem_scripted_clones_names_a_run_without_a_teacher(smoke_run, capsys):
    from poem.cli import main as poem_main

    assert poem_main(["scripted", str(smoke_run), "--clones", "--quiet"]) == 2
    assert "teacher" in capsys.readouterr().err


WARM = [
    "league.warm_start.teacher=charger",
    "league.warm_start.steps=400",
    "league.warm_start.matches=4",
    "league.warm_start.updates=60",
    "learner.anchor_weight=10",
]


@pytest.mark.slow
def test_a_teacher_runs_clones_stay_frozen_while_its_agents_learn(tmp_path, capsys):
    from poem.cli import main as poem_main
    from poem.train.loop import Trainer

    cfg = experiment.resolve("smoke", None, WARM)
    Trainer.create(cfg, tmp_path / "run", quiet=True, max_frames=0).run()
    cloned = load_run(tmp_path / "run")
    assert cloned.anchor is not None
    for x, y in zip(
        jax.tree.leaves(cloned.policy.actor_params),
        jax.tree.leaves(cloned.anchor.actor_params),
        strict=True,
    ):
        np.testing.assert_array_equal(x, y)  # at 0 frames every agent is its clone
    Trainer.resume(tmp_path / "run", quiet=True, max_frames=3000).run()
    run = load_run(tmp_path / "run")
    assert run.total_frames >= 3000
    for x, y in zip(
        jax.tree.leaves(cloned.anchor.actor_params),
        jax.tree.leaves(run.anchor.actor_params),
        strict=True,
    ):
        np.testing.assert_array_equal(x, y)  # the clones are frozen
    moved = [
        not np.array_equal(x, y)
        for x, y in zip(
            jax.tree.leaves(run.policy.actor_params),
            jax.tree.leaves(run.anchor.actor_params),
            strict=True,
        )
    ]
    assert any(moved)  # the agents learned away from them
    args = ["scripted", str(tmp_path / "run"), "--clones", "--matches", "2", "--quiet"]
    args += ["--kinds", "standing", "charger", "--agents", "0", "1"]
    assert poem_main(args) == 0
    out = capsys.readouterr().out
    assert "clone vs charger" in out and "vs own clone" in out
    data = json.loads((tmp_path / "run" / "scripted.json").read_text())
    assert set(data["agents"]) == set(data["clones"]) == set(data["vs_clone"]) == {"0", "1"}
    for e in data["vs_clone"].values():
        assert e["n"] == 2 and e["win"] + e["draw"] + e["loss"] == pytest.approx(1.0)
    assert set(data["clones"]["0"]) == {"standing", "charger"}
