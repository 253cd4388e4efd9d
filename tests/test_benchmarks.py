"""The benchmarks' ``--quick`` modes that CI runs (issue 16: ``learner_gym --quick`` in CI time)."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def _quick(script: str, *args: str) -> dict:
    """Run ``benchmarks/<script> --quick`` and return its last output line as JSON."""
    proc = subprocess.run(
        [sys.executable, str(BENCHMARKS / script), "--quick", *args],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=BENCHMARKS.parent,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_learner_gym_quick_names_both_tasks(tmp_path):
    pytest.importorskip("imageio")  # gymnasium's MuJoCo tasks import it
    out = tmp_path / "gym.json"
    summary = _quick("learner_gym.py", "--json", str(out))
    assert summary["benchmark"] == "learner_gym"
    tasks = {key.split("/")[0] for key in summary if key != "benchmark"}
    assert tasks == {"HalfCheetah-v5", "Ant-v5"}
    for key, row in summary.items():
        if key == "benchmark":
            continue
        assert row["steps"] == 1_200, key
        assert len(row["returns"]) == 2, key  # two seeds, as agents of one population
        assert all(math.isfinite(r) for r in row["returns"]), key
        assert row["updates_per_s"] > 0, key
    # the curve file holds the same last evaluation
    curves = json.loads(out.read_text())["curves"]
    assert len(curves) == 2 and all(c["steps"][-1] == 1_200 for c in curves)


@pytest.mark.slow
def test_learn_to_push_quick_evaluates_sampled_actions_beside_the_means():
    summary = _quick("learn_to_push.py", "--eval-sample")
    curve = json.loads(Path(summary["json"]).read_text())["arms"][0]["curve"]
    assert len(curve) >= 2
    for point in curve:
        assert set(point["sampled"]) == set(point["agents"]) == {"0", "1"}
        for rates in point["sampled"].values():
            assert set(rates) == {"standing", "random", "charger"}
            for r in rates.values():
                assert r["n"] == 2 and r["win"] + r["draw"] + r["loss"] == pytest.approx(1.0)


def test_learner_gym_laptop_setting_is_the_presets_learner_at_sacs_target_entropy():
    sys.path.insert(0, str(BENCHMARKS))
    try:
        import learner_gym
    finally:
        sys.path.remove(str(BENCHMARKS))
    from poem.experiment import preset

    laptop = preset("laptop").learner
    for act_dim in (6, 8):  # HalfCheetah, Ant
        config, hparams = learner_gym.learner_setup("laptop", 17, act_dim, num_agents=2)
        assert config.target_entropy == -act_dim  # SAC's -|A|; the sumo ant's -8 is the same rule
        keys = ("squash", "num_critics", "actor_hidden", "critic_hidden", "batch_size")
        keys += ("num_value_samples", "samples_per_insert", "sequence_length")
        assert {k: getattr(config, k) for k in keys} == {k: getattr(laptop, k) for k in keys}
        assert float(hparams.discount[0]) == pytest.approx(0.99)
        assert float(hparams.entropy_cost[0]) == pytest.approx(
            preset("laptop").hparams.entropy_cost
        )
    # the replay holds 100k transitions unless a setting names its own (SAC's 1M)
    small, _ = learner_gym.learner_setup("twin_small", 17, 6, num_agents=2)
    big, _ = learner_gym.learner_setup("twin_small_r100k", 17, 6, num_agents=2)
    assert (small.replay_capacity, big.replay_capacity) == (10_000, 100_000)
    assert dataclasses.replace(big, replay_capacity=10_000) == small
    # laptop_b32 is poem 0.7-0.9's laptop learner: the same but for its batches of 32
    b32, _ = learner_gym.learner_setup("laptop_b32", 17, 6, num_agents=2)
    now, _ = learner_gym.learner_setup("laptop", 17, 6, num_agents=2)
    assert (b32.batch_size, now.batch_size) == (32, 8)
    assert dataclasses.replace(b32, batch_size=8) == now
    # twin_small_k1 is twin_small with one-step targets: sequences of 1 transition, 256 per batch
    # (one update per step at its replay ratio) and the same 100k transitions of replay
    k1, _ = learner_gym.learner_setup("twin_small_k1", 17, 6, num_agents=2)
    assert (k1.sequence_length, k1.batch_size, k1.samples_per_insert) == (1, 256, 256.0)
    assert k1.replay_capacity * k1.sequence_length == small.replay_capacity * small.sequence_length
    same = {"sequence_length": 10, "batch_size": small.batch_size, "replay_capacity": 10_000}
    assert dataclasses.replace(k1, **same) == small
