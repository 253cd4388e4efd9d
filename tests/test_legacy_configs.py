"""Configs saved by older poem versions (every key, resolved) load in this one: keys removed
since (poem 0.6: 52 leaves; 0.9: five levers) are dropped at their inert values and refused by
name at any other."""

import dataclasses
from pathlib import Path

import pytest

from poem import configtools, experiment
from poem.errors import UserError

POEM_0_5_LAPTOP = Path(__file__).parent / "data" / "config_poem_0_5_laptop.yaml"
POEM_0_6_LAPTOP = Path(__file__).parent / "data" / "config_poem_0_6_laptop.yaml"


def _saved() -> dict:
    return configtools.parse_yaml(POEM_0_5_LAPTOP.read_text())


def _laptop_0_6() -> experiment.ExperimentConfig:
    """The laptop preset of poem 0.6 (the recipe before the arena recipe), as it saved it."""
    return experiment.from_dict(configtools.parse_yaml(POEM_0_6_LAPTOP.read_text()))


def _set(data: dict, key: str, value) -> dict:
    *parents, leaf = key.split(".")
    node = data
    for p in parents:
        node = node[p]
    node[leaf] = value
    return data


def test_a_config_yaml_of_poem_0_5_loads_as_the_same_config():
    assert "control_cost" in _saved()["sumo"]["rewards"]  # the fixture holds the removed keys
    assert experiment.from_dict(_saved()) == _laptop_0_6()
    assert experiment.resolve("smoke", config_file=POEM_0_5_LAPTOP) == _laptop_0_6()
    assert _laptop_0_6() != experiment.preset("laptop")  # 0.7's recipe is another


@pytest.mark.parametrize(
    "key, value",
    [
        ("sumo.rewards.control_cost", 0.5),
        ("sumo.rewards.contact", 0.05),
        ("sumo.rewards.contact_distance", 0.5),
        ("sumo.rewards.upright", 0.02),
        ("sumo.arena.shape", "circle"),
        ("sumo.rewards.schedules.approach.start", 0.5),
        ("sumo.rewards.schedules.push_out.begin_frames", 1000),
        ("sumo.rewards.schedules.draw", {"kind": "linear", "start": 1.0, "end": 0.0}),
        ("learner.obs_clip", 3.0),
        ("learner.normalize_observations", False),
        ("league.initial_rating", 1200.0),
        ("league.evolution.hparam_perturb", {"actor_lr": 0.1}),
        ("league.evolution.hparam_lower", {"discount": 0.5}),
        ("league.evolution.integer_hparams", []),
        ("league.evolution.rating_on_inherit", "keep"),
        ("league.warm_start.opponent", "random"),
        ("league.warm_start.scale", 0.2),
    ],
)
def test_a_removed_setting_at_another_value_is_refused_by_name(key, value):
    with pytest.raises(UserError, match=rf"^{key}: .* poem 0\.6 removed .* poem <= 0\.5$"):
        experiment.from_dict(_set(_saved(), key, value))


@pytest.mark.parametrize(
    "key, value",
    [
        # the contact and upright weights are 0 (else refused), so their schedules never took
        # effect (the learn_to_push arms annealed them)
        ("sumo.rewards.schedules.contact", {"kind": "linear", "end_frames": 500_000}),
        ("sumo.rewards.schedules.upright", {"kind": "linear", "start": 0.5, "begin_frames": 9}),
        # 1 at every frame, whatever its unused fields
        ("sumo.rewards.schedules.draw", {"kind": "constant", "start": 1.0, "end": 0.3}),
        ("sumo.rewards.schedules.draw", {"kind": "linear", "start": 1.0, "end": 1.0}),
        # the control cost's weight is 0 (else refused), so its schedule never took effect
        ("sumo.rewards.schedules.control_cost", {"kind": "linear", "start": 0.0}),
        # a per-name level equal to the default level
        ("league.evolution.hparam_perturb", {"actor_lr": 0.2}),
    ],
)
def test_a_removed_setting_that_had_no_effect_loads(key, value):
    assert experiment.from_dict(_set(_saved(), key, value)) == _laptop_0_6()


def test_a_constant_schedule_never_read_its_begin_frames():
    def saved(begin_frames: int) -> dict:
        data = _set(_saved(), "sumo.rewards.schedules.push_out.kind", "constant")
        return _set(data, "sumo.rewards.schedules.push_out.begin_frames", begin_frames)

    assert experiment.from_dict(saved(500)) == experiment.from_dict(saved(0))


def test_a_removed_shaping_term_in_use_is_refused_by_its_weight():
    data = _set(_saved(), "sumo.rewards.contact", 1.0)  # as learn_to_push's "scratch" arm
    _set(data, "sumo.rewards.schedules.contact", {"kind": "linear", "end_frames": 500_000})
    with pytest.raises(UserError, match=r"^sumo\.rewards\.contact: 1\.0 is a setting poem 0\.6"):
        experiment.from_dict(data)


POEM_0_8_LAPTOP = Path(__file__).parent / "data" / "config_poem_0_8_laptop.yaml"
"""The ``laptop`` preset as poem 0.8 saved it, holding the five levers 0.9 removed (off)."""


def _saved_0_8() -> dict:
    return configtools.parse_yaml(POEM_0_8_LAPTOP.read_text())


def test_a_config_yaml_of_poem_0_8_loads_as_the_laptop_preset_at_its_batch():
    saved = _saved_0_8()
    assert saved["learner"]["symmetry"] == "none" and saved["sumo"]["rewards"]["time"] == 0.0
    loaded, now = experiment.from_dict(saved), experiment.preset("laptop")
    # poem 0.10 changed the preset's batch only (32 -> 8 sequences)
    assert (loaded.learner.batch_size, now.learner.batch_size) == (32, 8)
    assert loaded == dataclasses.replace(
        now, learner=dataclasses.replace(now.learner, batch_size=32)
    )


@pytest.mark.parametrize(
    "key, value",
    [
        ("sumo.rewards.time", 0.15),
        ("learner.noise_correlation", 0.9),
        ("learner.policy_average", 5e-4),
        ("learner.conservative_weight", 1.0),
        ("learner.symmetry", "dihedral"),
    ],
)
def test_a_lever_poem_0_9_removed_is_refused_by_name_at_another_value(key, value):
    with pytest.raises(UserError, match=rf"^{key}: .* poem 0\.9 removed .* poem <= 0\.8$"):
        experiment.from_dict(_set(_saved_0_8(), key, value))


def test_a_learner_checkpoint_config_with_a_removed_lever_is_refused_by_name():
    from poem.learner.config import LearnerConfig

    saved = {**LearnerConfig(obs_dim=3, act_dim=2).to_dict(), "policy_average": 0.0}
    assert LearnerConfig.from_dict(saved) == LearnerConfig(obs_dim=3, act_dim=2)
    with pytest.raises(ValueError, match=r"LearnerConfig\.symmetry: 'mirror' .* poem <= 0\.8"):
        LearnerConfig.from_dict({**saved, "symmetry": "mirror"})


POEM_0_10_LAPTOP = Path(__file__).parent / "data" / "config_poem_0_10_laptop.yaml"
"""The ``laptop`` preset as poem 0.10 saved it, holding ``league.past`` (off), which 0.11
removed."""


def test_a_config_yaml_of_poem_0_10_loads_as_the_laptop_preset():
    saved = configtools.parse_yaml(POEM_0_10_LAPTOP.read_text())
    assert saved["league"]["past"]["probability"] == 0.0
    assert experiment.from_dict(saved) == experiment.preset("laptop")


def test_past_snapshots_in_use_are_refused_by_name():
    saved = configtools.parse_yaml(POEM_0_10_LAPTOP.read_text())
    _set(saved, "league.past.probability", 0.25)  # as learn_to_push's _charger_past
    with pytest.raises(UserError, match=r"^league\.past: .* poem 0\.11 removed .* poem <= 0\.10$"):
        experiment.from_dict(saved)
