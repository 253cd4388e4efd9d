"""Warm start from the scripted charger: demonstrations and cloning in the loop (issue 8)."""

import sqlite3

import jax
import numpy as np
import pytest

from poem import experiment
from poem.genotype import ant_genotype, sample_uniform
from poem.learner import svg0
from poem.pbt.warmstart import WarmStartConfig, demonstrations
from poem.sim.arena import SumoConfig
from poem.sim.rules import observation_layout
from poem.sim.scripted import make_opponent
from poem.train.loop import Trainer

SLICES = dict(observation_layout(8, 4))
CHARGER = WarmStartConfig(teacher="charger", steps=2400, matches=4, noise=0.0)


def _steps_from_obs(obs, max_steps):
    return np.rint((1.0 - obs[..., SLICES["time_left"]][..., 0]) * max_steps)


def test_demonstrations_are_the_chargers_clean_actions_in_each_body():
    sumo = SumoConfig()
    other = sample_uniform(ant_genotype(), np.random.default_rng(3))
    cfg = WarmStartConfig(teacher="charger", steps=600, matches=4, noise=0.3)
    d = demonstrations(sumo, [ant_genotype(), other], cfg, np.random.default_rng(0))
    assert d.obs.shape == (2, 600, 152) and d.actions.shape == (2, 600, 8)
    # labels are the charger's action for the observation, not the noisy executed one
    charger = make_opponent("charger")
    for k in range(2):
        expect = charger.act(
            d.obs[k].astype(np.float64), _steps_from_obs(d.obs[k], sumo.max_steps), None
        )
        assert np.allclose(d.actions[k], expect, atol=1e-5)
    # the two bodies differ (foot positions at the first step)
    feet = SLICES["own/end_effectors"]
    assert not np.allclose(d.obs[0, 0, feet], d.obs[1, 0, feet], atol=1e-3)
    # deterministic given the generator; the noise changes the trajectories, not step 0
    again = demonstrations(sumo, [ant_genotype(), other], cfg, np.random.default_rng(0))
    assert np.array_equal(d.obs, again.obs) and np.array_equal(d.actions, again.actions)
    quiet = demonstrations(
        sumo,
        [ant_genotype(), other],
        WarmStartConfig(teacher="charger", steps=600, matches=4, noise=0.0),
        np.random.default_rng(0),
    )
    assert np.array_equal(quiet.obs[:, :4], d.obs[:, :4])  # the first step of each match
    assert not np.allclose(quiet.obs[:, 40:], d.obs[:, 40:])


def test_the_noiseless_teacher_wins_its_demonstrations():
    d = demonstrations(SumoConfig(), [ant_genotype()], CHARGER, np.random.default_rng(1))
    wins, draws, losses = d.outcomes[0]
    assert wins + draws + losses >= 4 and wins >= 0.75 * (wins + draws + losses)


@pytest.mark.parametrize(
    "field, value, match",
    [
        ("teacher", "dancer", "teacher"),
        ("steps", 0, "steps"),
        ("matches", 1.5, "matches"),
        ("noise", -0.1, "noise"),
    ],
)
def test_bad_warm_start_configs_are_named(field, value, match):
    with pytest.raises(ValueError, match=match):
        WarmStartConfig(**{"teacher": "charger", field: value})


def test_the_clones_scale_must_fit_the_learners_range():
    with pytest.raises(ValueError, match="cloned actors' scale 0.1 must lie strictly between"):
        experiment.resolve(
            "smoke", None, ["league.warm_start.teacher=charger", "learner.min_scale=0.2"]
        )
    with pytest.raises(ValueError, match="needs league.warm_start"):
        experiment.resolve("smoke", None, ["learner.anchor_weight=10"])
    with pytest.raises(ValueError, match="demonstrations"):
        demonstrations(SumoConfig(), [ant_genotype()], WarmStartConfig(), np.random.default_rng(0))


WARM = [
    "league.warm_start.teacher=charger",
    "league.warm_start.steps=400",
    "league.warm_start.matches=4",
    "league.warm_start.updates=60",
]


def _actors(trainer):
    return [np.asarray(x) for x in jax.tree.leaves(trainer.learner.actor_params)]


@pytest.mark.slow
def test_trainer_warm_starts_every_agent_once_and_deterministically(tmp_path):
    cfg = experiment.resolve("smoke", None, WARM)
    plain = Trainer.create(experiment.resolve("smoke", None, []), tmp_path / "plain", quiet=True)
    a = Trainer.create(cfg, tmp_path / "a", quiet=True)
    b = Trainer.create(cfg, tmp_path / "b", quiet=True)
    a.warm_start()
    b.warm_start()
    assert all(np.array_equal(x, y) for x, y in zip(_actors(a), _actors(b), strict=True))
    # same seed, same initial weights: only the cloning changed them, for every agent
    for x, y in zip(_actors(a), _actors(plain), strict=True):
        assert all(not np.array_equal(x[i], y[i]) for i in range(cfg.league.n_agents))
    assert np.all(np.asarray(a.learner.normalizer.count) == 400)
    with pytest.raises(RuntimeError, match="already"):
        a.warm_start()
    with pytest.raises(ValueError, match="off"):
        plain.warm_start()
    # run() does not clone again; the metrics say what the warm start did
    before = _actors(a)
    a.max_frames = 0
    a.run()
    assert all(np.array_equal(x, y) for x, y in zip(before, _actors(a), strict=True))
    con = sqlite3.connect(tmp_path / "a" / "league.sqlite")
    got = dict(con.execute("select name, value from metrics where name like 'warm_start/%'"))
    assert got["warm_start/demonstration_steps"] == 400 * cfg.league.n_agents
    assert 0.0 <= got["warm_start/teacher_win"] <= 1.0 and got["warm_start/clone_mse"] > 0


@pytest.mark.slow
def test_run_warm_starts_a_new_run_and_trains_on(tmp_path):
    cfg = experiment.resolve("smoke", None, WARM)
    t = Trainer.create(cfg, tmp_path / "run", quiet=True)
    summary = t.run()
    assert summary.total_frames >= cfg.league.total_frames
    assert t.timings["warm_start"] > 0
    assert np.all(np.asarray(t.learner.normalizer.count) > 400)  # demonstrations + its own
    policy = svg0.policy_params(t.learner)
    assert np.all(np.isfinite(np.asarray(jax.tree.leaves(policy.actor_params)[0])))


@pytest.mark.slow
def test_a_resumed_run_keeps_its_cloned_actors_and_does_not_clone_again(tmp_path):
    cfg = experiment.resolve("smoke", None, WARM)
    first = Trainer.create(cfg, tmp_path / "run", quiet=True, max_frames=2_500)
    first.run()  # checkpoints at 2,000 frames and at the end
    saved = _actors(first)
    resumed = Trainer.resume(tmp_path / "run", quiet=True, max_frames=2_500)
    assert all(np.array_equal(x, y) for x, y in zip(saved, _actors(resumed), strict=True))
    resumed.max_frames = None
    resumed.run()
    assert "warm_start" not in resumed.timings
    con = sqlite3.connect(tmp_path / "run" / "league.sqlite")
    (n,) = con.execute("select count(*) from metrics where name = 'warm_start/seconds'").fetchone()
    assert n == 1


@pytest.mark.slow
def test_warm_start_in_chunks_clones_every_agent(tmp_path, monkeypatch):
    import poem.train.warm as warm

    monkeypatch.setattr(warm, "WARM_START_CHUNK", 3)  # 4 agents: chunks of 3 and 1
    cfg = experiment.resolve("smoke", None, WARM)
    plain = Trainer.create(experiment.resolve("smoke", None, []), tmp_path / "plain", quiet=True)
    t = Trainer.create(cfg, tmp_path / "t", quiet=True)
    t.warm_start()
    for x, y in zip(_actors(t), _actors(plain), strict=True):
        assert all(not np.array_equal(x[i], y[i]) for i in range(cfg.league.n_agents))
    assert np.all(np.asarray(t.learner.normalizer.count) == 400)


def test_a_checkpoint_at_zero_frames_after_the_warm_start_does_not_clone_again(tmp_path):
    cfg = experiment.resolve("smoke", None, WARM)
    t = Trainer.create(cfg, tmp_path / "run", quiet=True, max_frames=0)
    t.run()  # warm start, no training, a checkpoint at 0 frames
    cloned = _actors(t)
    resumed = Trainer.resume(tmp_path / "run", quiet=True, max_frames=0)
    assert resumed._warm_started
    resumed.run()
    assert "warm_start" not in resumed.timings
    assert all(np.array_equal(x, y) for x, y in zip(cloned, _actors(resumed), strict=True))
