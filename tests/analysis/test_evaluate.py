"""Head-to-head evaluation on real physics (smoke run) and the `poem evaluate` CLI."""

from __future__ import annotations

import json

import jax
import numpy as np
import pytest

from poem.analysis.evaluate import (
    EVALUATION_KEYS,
    MatchSpec,
    RunEvaluation,
    contestant,
    episode_seeds,
    head_to_head,
    head_to_head_specs,
    play_matches,
    x_scores,
)
from poem.analysis.runs import load_run
from poem.learner import svg0
from poem.learner.svg0 import policy_mean_scale
from poem.pbt.population import SubPopulation
from poem.sim import rules


def _pair(run):
    x = contestant(run, run.top(SubPopulation.BODY_IMPROVING).id)
    y = contestant(run, run.top(SubPopulation.BODY_FIXED).id)
    return x, y


def test_policy_mean_matches_learner_act(smoke_agents):
    rng = np.random.default_rng(0)
    ids = np.array([0, 1, 2, 3, 3, 0])
    obs = rng.normal(size=(6, smoke_agents.policy.config.obs_dim)).astype(np.float32)
    mean, scale = policy_mean_scale(smoke_agents.policy, ids, obs)
    act, _ = svg0.act(smoke_agents.policy, ids, obs, jax.random.key(0), deterministic=True)
    np.testing.assert_allclose(np.asarray(mean), np.asarray(act), rtol=1e-6, atol=1e-6)
    assert np.all(np.asarray(scale) > 0)
    np.testing.assert_allclose(smoke_agents.act(ids, obs), np.asarray(act), atol=1e-6)
    # sampled actions: per-row noise depends on (seed, step) only, not on the other rows
    seeds, steps = np.arange(6) + 10, np.full(6, 3)
    a = smoke_agents.act(ids, obs, deterministic=False, episode_seeds=seeds, steps=steps)
    b = smoke_agents.act(
        ids[::-1], obs[::-1], deterministic=False, episode_seeds=seeds[::-1], steps=steps
    )
    np.testing.assert_allclose(a, b[::-1], atol=1e-6)


@pytest.mark.parametrize("deterministic", [True, False])
def test_head_to_head_counts_ci_sides_and_reproducibility(smoke_agents, deterministic):
    x, y = _pair(smoke_agents)
    m = 16
    h = head_to_head(smoke_agents, x, y, m, seed=3, deterministic=deterministic, batch_size=16)
    assert h.wins + h.draws + h.losses == h.n_matches == m
    assert sum(h.reasons.values()) == m
    assert sum(sum(d.values()) for d in h.reasons_by_result.values()) == m
    assert h.ci_low <= h.win_rate <= h.ci_high
    assert h.win_rate == pytest.approx((h.wins + 0.5 * h.draws) / m)
    # sides alternate: X plays side a in even matches
    assert h.x_side_a.tolist() == [j % 2 == 0 for j in range(m)]
    assert h.to_json()["x_side_a_matches"] == m // 2
    again = head_to_head(
        smoke_agents, x, y, m, seed=3, deterministic=deterministic, batch_size=7
    )  # another batch layout: same matches, same results
    assert again.to_json() == h.to_json()
    np.testing.assert_array_equal(again.score, h.score)


def test_episode_seeds_are_prefixes_and_streams_differ():
    long = episode_seeds(5, 300)
    for n in (0, 1, 7, 64):
        np.testing.assert_array_equal(episode_seeds(5, n), long[:n])
    assert not np.array_equal(episode_seeds(5, 10, stream=1), long[:10])
    assert not np.array_equal(episode_seeds(6, 10), long[:10])


def test_controller_acts_for_one_body(smoke_agents):
    obs = np.zeros(smoke_agents.policy.config.obs_dim, np.float32)
    policy = smoke_agents.controller(2)
    np.testing.assert_allclose(policy(obs), smoke_agents.act(np.array([2]), obs[None])[0])
    sampled = smoke_agents.controller(2, deterministic=False, seed=4)
    assert not np.allclose(sampled(obs), sampled(obs))  # a new step, new noise


def test_specs_alternate_sides_and_scores_follow_sides(smoke_agents):
    x, y = _pair(smoke_agents)
    seeds = episode_seeds(0, 5)
    specs = head_to_head_specs(x, y, seeds)
    assert [s.agent_a for s in specs] == [x.agent_id, y.agent_id] * 2 + [x.agent_id]
    assert [s.seed for s in specs] == seeds.tolist()
    outcome = np.array([rules.A_WINS, rules.A_WINS, rules.B_WINS, rules.DRAW, rules.B_WINS])
    side_a = np.arange(5) % 2 == 0
    np.testing.assert_array_equal(x_scores(outcome, side_a), [1.0, 0.0, 0.0, 0.5, 0.0])


def test_play_matches_reports_each_match_once(smoke_agents):
    g = smoke_agents.original_body()
    specs = [MatchSpec(0, 1, g, g, int(s)) for s in episode_seeds(1, 7)]
    seen = []
    advanced = []
    out = play_matches(
        smoke_agents,
        specs,
        deterministic=False,
        batch_size=3,
        on_result=lambda i, o, r, n: seen.append(i),
        progress=advanced.append,
    )
    assert sorted(seen) == list(range(7)) and sum(advanced) == 7
    assert set(out.outcome.tolist()) <= {rules.A_WINS, rules.B_WINS, rules.DRAW}
    assert np.all((out.length >= 1) & (out.length <= smoke_agents.config.sumo.max_steps))


def test_unknown_agent_is_named(smoke_agents):
    with pytest.raises(ValueError, match="agent id 9 is not in run"):
        contestant(smoke_agents, 9)


def test_missing_run_and_run_without_checkpoint(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        load_run(tmp_path / "nope")
    from poem import configtools, experiment
    from poem.store.rundir import RunDir

    RunDir.create(tmp_path / "empty", configtools.to_dict(experiment.preset("smoke")))
    with pytest.raises(ValueError, match="no complete checkpoint"):
        load_run(tmp_path / "empty")


def test_every_checkpoint_damaged_is_named_not_train_it_first(run_copy, poem_main, capsys):
    for ck in (run_copy / "checkpoints").iterdir():
        (ck / "MANIFEST.json").write_text("{ torn")
    with pytest.warns(Warning), pytest.raises(ValueError, match="no checkpoint is complete"):
        load_run(run_copy)
    assert poem_main(["evaluate", str(run_copy), "--matches", "2", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "no checkpoint is complete and intact" in err and "poem: warning:" in err
    assert "Traceback" not in err and "train it first" not in err


def test_an_edited_config_yaml_is_named_and_the_checkpoints_config_used(run_copy):
    import yaml

    from poem.analysis.runs import RunConfigWarning

    path = run_copy / "config.yaml"
    cfg = yaml.safe_load(path.read_text())
    trained = cfg["sumo"]["max_steps"]
    cfg["sumo"]["max_steps"] = trained // 2
    cfg["run"]["physics_threads"] = 1  # keys a resumed run may change are the edited file's
    path.write_text(
        yaml.safe_dump(cfg).replace(
            f"total_frames: {cfg['league']['total_frames']}", "total_frames: 9e3"
        )
    )
    with pytest.warns(RunConfigWarning, match="sumo.max_steps") as caught:
        run = load_run(run_copy)
    assert "physics_threads" not in str(caught[0].message)
    assert run.config.sumo.max_steps == trained
    assert run.config.run.physics_threads == 1 and run.config.league.total_frames == 9000


# ---------------------------------------------------------------------------------- CLI
def test_cli_evaluate_writes_json(poem_main, run_copy, capsys):
    rc = poem_main(
        [
            "evaluate",
            str(run_copy),
            "--matches",
            "6",
            "--sample",
            "--all-fixed",
            "--population-matches",
            "4",
            "--quiet",
        ]
    )
    out = capsys.readouterr().out
    assert rc == 0
    assert "final Elo ratings" in out and "original body" in out
    assert "transplant test (paper §3.1)" in out and "centre of mass" in out
    data = json.loads((run_copy / "evaluation.json").read_text())
    assert set(data) == set(EVALUATION_KEYS)
    assert RunEvaluation.from_json(data).to_json() == data  # the typed result reads it back
    for key in ("evolved_vs_fixed", "transplant_vs_fixed"):
        h = data[key]
        assert h["wins"] + h["draws"] + h["losses"] == 6
        assert h["ci_low"] <= h["win_rate"] <= h["ci_high"]
    assert data["transplant_vs_fixed"]["x"]["body"] == data["transplant_vs_fixed"]["y"]["body"]
    assert [h["y"]["agent"] for h in data["transplant_vs_all_fixed"]] == [0, 1]
    assert len(data["elo"]) == 4 and data["settings"]["matches"] == 6
    assert set(data["body"]["relative"]) == {"width", "height", "mass", "centre_of_mass_height"}
    for which in ("original", "evolved"):
        assert 0 < data["body"][which]["centre_of_mass_height"] < data["body"][which]["height"]
    # the paper's transplant test: every body-improving controller in the original body
    # against every body-fixed agent, pooled
    pop = data["transplant_vs_population"]
    run = load_run(run_copy)
    improving = [a.id for a in run.agents(SubPopulation.BODY_IMPROVING)]
    fixed = [a.id for a in run.agents(SubPopulation.BODY_FIXED)]
    assert pop["controllers"] == improving and pop["opponents"] == fixed
    assert sorted((p["x"], p["y"]) for p in pop["pairs"]) == sorted(
        (i, f) for i in improving for f in fixed
    )
    assert pop["matches_per_pair"] == 4 and data["settings"]["population_matches"] == 4
    for k in ("wins", "draws", "losses"):
        assert pop[k] == sum(p[k] for p in pop["pairs"])
        assert pop[k] == sum(c[k] for c in pop["by_controller"])
    assert pop["n_matches"] == 4 * len(pop["pairs"])
    assert pop["win_rate"] == pytest.approx((pop["wins"] + 0.5 * pop["draws"]) / pop["n_matches"])
    assert pop["ci_low"] <= pop["win_rate"] <= pop["ci_high"]
    # each pair is the head-to-head of that controller in the original body (same seeds)
    p0 = pop["pairs"][0]
    h = head_to_head(
        run,
        contestant(run, p0["x"], run.original_body()),
        contestant(run, p0["y"]),
        4,
        deterministic=False,
    )
    assert (h.wins, h.draws, h.losses) == (p0["wins"], p0["draws"], p0["losses"])


def test_cli_evaluate_bad_inputs(poem_main, tmp_path, capsys):
    from poem import configtools, experiment
    from poem.store.rundir import RunDir

    assert poem_main(["evaluate", str(tmp_path / "missing"), "--quiet"]) == 2
    assert "missing" in capsys.readouterr().err
    RunDir.create(tmp_path / "fresh", configtools.to_dict(experiment.preset("smoke")))
    assert poem_main(["evaluate", str(tmp_path / "fresh"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "poem evaluate: error:" in err and "no complete checkpoint" in err
    with pytest.raises(SystemExit) as exc:
        poem_main(["evaluate", str(tmp_path), "--matches", "0"])
    assert exc.value.code == 2
    assert "--matches" in capsys.readouterr().err
