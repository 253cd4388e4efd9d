"""The `paper` preset is the paper's setting (issue 17, item 7): what the paper gives, as it
gives it; no teacher, anchor or training aid the paper does not use."""

from __future__ import annotations

from poem import configtools, experiment
from poem.sim.arena import RewardConfig


def test_paper_preset_is_the_papers_setting():
    cfg = experiment.preset("paper")
    lg, evo = cfg.league, cfg.league.evolution
    # §3: two sub-populations of n = 64 agents
    assert (lg.n_body_fixed, lg.n_body_improving) == (64, 64)
    # Appendix 7: eligibility 1e8 frames, recipient cooldown 4e6, threshold 45%
    assert evo.eligibility_frames == 100_000_000 and evo.recipient_cooldown_frames == 4_000_000
    assert evo.threshold == 0.45
    # Algorithm 4: m = 0.01 for the body; Algorithm 2: a fair coin for the hyperparameters
    assert evo.body_mutation == 0.01 and evo.coin_bias == 0.5
    assert evo.hparam_mutation == "log"  # without drift (README "Evolution")
    # §3: "initialized with random policy parameters": no teacher, no clone, no anchor
    assert not lg.warm_start.enabled and lg.warm_start.teacher == "off"
    assert cfg.learner.anchor_weight == 0.0 and cfg.learner.actor_delay == 0
    # population opponents only, the game as it is (Appendix 6: ±100 and approach shaping)
    assert lg.warmup.probability == 0.0 and lg.curriculum.mode == "off"
    assert cfg.sumo.rewards == RewardConfig()
    assert (cfg.sumo.rewards.win, cfg.sumo.rewards.approach, cfg.sumo.rewards.draw) == (
        100.0,
        1.0,
        0.0,
    )
    # §3.1: 2e9 training steps (per agent here)
    assert lg.total_frames == 2_000_000_000 * 128
    # it resolves, validates and round-trips like any preset
    data = configtools.to_dict(cfg)
    assert configtools.to_dict(experiment.from_dict(data)) == data
    assert experiment.resolve("paper") == cfg
