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


def test_frames_scales_the_preset_and_its_budget_sized_values(capsys):
    assert experiment.preset("laptop", 2_000_000) == experiment.preset("laptop")
    assert experiment.preset("paper", 256_000_000_000) == experiment.preset("paper")
    big = experiment.preset("laptop", 16_000_000)  # 1M frames per agent instead of 125k
    assert big.league.total_frames == 16_000_000
    assert big.learner == experiment.preset("laptop").learner
    assert big.sumo.rewards == experiment.recipe_rewards(1_000_000)
    assert big.sumo.rewards.schedules.push_out.end_frames == 500_000  # half of each agent's
    assert big.league.curriculum.frames_to_final == 500_000
    evo = big.league.evolution
    assert (evo.eligibility_frames, evo.recipient_cooldown_frames) == (50_000, 2_000)
    assert evo.warmup_frames == 800_000 and big.run.scripted_eval_every_frames == 3_200_000
    paper = experiment.preset("paper", 128_000_000).league.evolution  # 1M frames per agent
    assert (paper.eligibility_frames, paper.recipient_cooldown_frames) == (50_000, 2_000)
    # the same through the command line; --set league.total_frames changes the budget alone
    assert cli.main(["config", "--frames", "16000000"]) == 0
    assert experiment.from_dict(configtools.parse_yaml(capsys.readouterr().out)) == big
    alone = experiment.resolve("laptop", None, ["league.total_frames=16000000"])
    assert alone.league.total_frames == 16_000_000
    assert alone.league.curriculum.frames_to_final == 62_500


def test_bad_frames_and_frames_with_resume_are_named(tmp_path, capsys):
    assert cli.main(["config", "--frames", "0"]) == 2
    assert "--frames must be >= 1, got 0" in capsys.readouterr().err
    assert cli.main(["train", "--resume", str(tmp_path), "--frames", "100"]) == 2
    assert "--frames" in capsys.readouterr().err
    assert cli.main(["config", "--run", str(tmp_path), "--frames", "100"]) == 2
    assert "--frames" in capsys.readouterr().err
