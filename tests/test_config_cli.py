"""``poem config``: the resolved config with every field's docstring, readable back as YAML."""

from poem import cli, configtools, experiment
from poem.learner.config import LearnerConfig


def test_every_field_has_its_docstring_and_the_text_reads_back_as_the_config(capsys):
    assert cli.main(["config", "--set", "hparams.discount=0.998"]) == 0
    text = capsys.readouterr().out
    cfg = experiment.resolve("laptop", None, ["hparams.discount=0.998"])
    assert experiment.from_dict(configtools.parse_yaml(text)) == cfg
    assert "# Discount γ per control step." in text
    docs = configtools.field_docs(LearnerConfig)
    assert docs["num_critics"].startswith("Number ``N`` of independent critic heads")
    assert set(docs) == {f for f in LearnerConfig.__dataclass_fields__}


def test_one_field_shows_its_whole_docstring_and_a_section_its_fields(capsys):
    assert cli.main(["config", "sumo.rewards.draw"]) == 0
    out = capsys.readouterr().out
    assert out.rstrip().endswith("sumo.rewards.draw: 100.0")
    assert "multiagent-competition's time-out cost" in out  # beyond the first line
    assert cli.main(["config", "hparams", "--preset", "smoke"]) == 0
    section = configtools.parse_yaml(capsys.readouterr().out)
    assert section == {"hparams": configtools.to_dict(experiment.preset("smoke").hparams)}


def test_unknown_keys_and_conflicting_flags_are_named(tmp_path, capsys):
    assert cli.main(["config", "sumo.rewards.nope"]) == 2
    assert "'sumo.rewards.nope'" in capsys.readouterr().err
    assert cli.main(["config", "--run", str(tmp_path / "missing")]) == 2
    assert "missing" in capsys.readouterr().err
    assert cli.main(["config", "--run", str(tmp_path), "--preset", "smoke"]) == 2
    assert "--run" in capsys.readouterr().err
