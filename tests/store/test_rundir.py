"""Run directory: create / open / refuse to overwrite, config round trip."""

from dataclasses import dataclass

import numpy as np
import pytest

from poem.pbt.evolution import EvolutionConfig
from poem.store import RunDir

CONFIG = {
    "seed": 3,
    "preset": "smoke",
    "population": {"n_fixed": 2, "n_improving": 2},
    "evolution": EvolutionConfig(eligibility_frames=1000).to_dict(),
    "shaping": [0.5, 2.0],
    "note": None,
}


def test_create_writes_layout_and_config(tmp_path):
    run = RunDir.create(tmp_path / "run", CONFIG)
    assert run.config_path.is_file() and run.config_path.name == "config.yaml"
    assert run.checkpoints_dir.is_dir() and run.report_dir.is_dir()
    assert run.league_path == tmp_path / "run" / "league.sqlite"
    opened = RunDir.open(tmp_path / "run")
    assert opened.config == CONFIG == run.config
    assert opened.path == run.path


def test_create_accepts_empty_existing_dir_and_plainifies(tmp_path):
    (tmp_path / "empty").mkdir()

    @dataclass(frozen=True)
    class Cfg:
        lr: float = 1e-3
        sizes: tuple[int, ...] = (256, 256)

    run = RunDir.create(tmp_path / "empty", {"cfg": Cfg(), "x": np.float32(0.5), "n": np.int64(4)})
    assert RunDir.open(run.path).config == {
        "cfg": {"lr": 1e-3, "sizes": [256, 256]},
        "x": 0.5,
        "n": 4,
    }


def test_refuses_to_overwrite_a_non_empty_dir(tmp_path):
    RunDir.create(tmp_path / "run", CONFIG)
    before = (tmp_path / "run" / "config.yaml").read_text()
    with pytest.raises(ValueError, match="already exists and is not empty"):
        RunDir.create(tmp_path / "run", {"other": 1})
    assert (tmp_path / "run" / "config.yaml").read_text() == before
    (tmp_path / "file").write_text("x")
    with pytest.raises(ValueError, match="not a directory"):
        RunDir.create(tmp_path / "file", CONFIG)


def test_unstorable_config_is_rejected_before_writing(tmp_path):
    with pytest.raises(ValueError, match=r"config\.obj"):
        RunDir.create(tmp_path / "run", {"obj": object()})
    assert not (tmp_path / "run").exists()


def test_open_errors_name_the_path(tmp_path):
    missing = tmp_path / "nope"
    with pytest.raises(ValueError, match="nope"):
        RunDir.open(missing)
    (tmp_path / "noconf").mkdir()
    with pytest.raises(ValueError, match="config.yaml.*missing"):
        RunDir.open(tmp_path / "noconf")
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "config.yaml").write_text("a: [1, 2\n")
    with pytest.raises(ValueError, match="not valid YAML"):
        RunDir.open(bad)
    (bad / "config.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(ValueError, match="must hold a mapping"):
        RunDir.open(bad)
