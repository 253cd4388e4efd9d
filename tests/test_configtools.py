"""Config parsing: YAML scalars as a config author means them, overrides, saved configs."""

import pytest

from poem.configtools import ConfigError, parse_yaml
from poem.experiment import resolve


def test_yaml_scalars_are_yaml_1_2s():
    data = parse_yaml(
        "a: off\nb: 1e-4\nc: 8e6\nd: true\ne: 3\nf: on\ng: -2.5E3\nh: no\n"
        "i: False\nj: 1.0e-3\nk: '1e-4'\n"
    )
    assert data == {
        "a": "off",
        "b": 1e-4,
        "c": 8e6,
        "d": True,
        "e": 3,
        "f": "on",
        "g": -2500.0,
        "h": "no",
        "i": False,
        "j": 1e-3,
        "k": "1e-4",
    }
    assert isinstance(data["e"], int) and isinstance(data["c"], float)


def test_off_and_exponents_on_the_command_line_and_in_files(tmp_path):
    cfg = resolve(
        "laptop",
        overrides=[
            "league.warm_start.teacher=off",
            "learner.anchor_weight=0",
            "hparams.actor_lr=1e-4",
            "league.total_frames=2e6",
        ],
    )
    assert cfg.league.warm_start.teacher == "off"
    assert cfg.hparams.actor_lr == 1e-4
    assert cfg.league.total_frames == 2_000_000 and isinstance(cfg.league.total_frames, int)
    f = tmp_path / "c.yaml"
    f.write_text("league:\n  curriculum:\n    mode: off\nhparams:\n  entropy_cost: 1e-3\n")
    cfg = resolve("smoke", config_file=f)
    assert cfg.league.curriculum.mode == "off" and cfg.hparams.entropy_cost == 1e-3


def test_overrides_name_an_unknown_key_or_a_bad_value():
    with pytest.raises(ConfigError, match="unknown config key 'league.evolution.bogus'"):
        resolve("smoke", overrides=["league.evolution.bogus=0.1"])
    with pytest.raises(ConfigError, match="not valid YAML"):
        resolve("smoke", overrides=["league.n_matches=["])


def test_dumped_configs_read_back_as_they_were():
    from poem.configtools import dump_yaml

    data = {"a": "1e-4", "b": "off", "c": 1e-4, "d": "._", "e": True, "f": [1, "yes"]}
    assert parse_yaml(dump_yaml(data)) == data
    assert parse_yaml("x: ._\ny: .5\n") == {"x": "._", "y": 0.5}


def test_a_saved_league_without_inherit_replay_loads_as_poem_0_3_kept_it():
    from poem import configtools, experiment

    data = configtools.to_dict(experiment.preset("smoke"))
    assert experiment.from_dict(data).league.inherit_replay == "copy"
    del data["league"]["inherit_replay"]
    assert experiment.from_dict(data).league.inherit_replay == "keep"


def test_migrations_give_old_configs_their_old_values_and_leave_the_input_alone():
    from poem import configtools, experiment

    saved = configtools.to_dict(experiment.preset("smoke"))
    del saved["learner"]["max_scale"], saved["sumo"]["physics"]["mirror"]
    del saved["league"]["evolution"]["hparam_mutation"], saved["league"]["inherit_replay"]
    before = configtools.merge(saved, {})
    cfg = experiment.from_dict(saved)
    assert cfg.learner.max_scale is None and cfg.sumo.physics.mirror == "edge"
    assert cfg.league.evolution.hparam_mutation == "linear"
    assert cfg.league.inherit_replay == "keep"
    assert saved == before and "mirror" not in saved["sumo"]["physics"]
    # a partial user file relies on today's defaults instead
    partial = experiment.from_dict({"league": {"n_matches": 8}, "sumo": {"physics": {}}})
    assert partial.sumo.physics.mirror == "subtree" and partial.league.inherit_replay == "copy"
    assert [m.key for m in experiment.MIGRATIONS] == [
        "learner.max_scale",
        "sumo.physics.mirror",
        "league.evolution.hparam_mutation",
        "league.inherit_replay",
    ]
