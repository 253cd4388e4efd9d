"""``benchmarks/learn_to_push.py`` tools: ``--swings`` (evaluation-to-evaluation changes
against the evaluations' own binomial noise), ``--table`` (RESULTS.md's per-arm summary) and
``--diagnose`` (what a policy does against a scripted opponent)."""

import dataclasses
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from poem import configtools, experiment
from poem.experiment import preset

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "learn_to_push.py"
POEM_0_6_LAPTOP = Path(__file__).parent / "data" / "config_poem_0_6_laptop.yaml"
spec = importlib.util.spec_from_file_location("learn_to_push", SCRIPT)
ltp = importlib.util.module_from_spec(spec)
spec.loader.exec_module(ltp)


@pytest.mark.parametrize("p", [0.0, 0.15, 0.5, 1.0])
def test_binomial_swing_matches_simulated_evaluations(p):
    rng = np.random.default_rng(0)
    x, y = rng.binomial(20, p, (2, 200_000))
    simulated = np.mean(np.abs(x - y)) / 20
    assert ltp.binomial_swing(p, 20) == pytest.approx(simulated, abs=2e-3)


def _arm(name, wins):
    agents = lambda w: {"0": {"standing": {"win": w, "n": 20}}}  # noqa: E731
    return {
        "arm": name,
        "curve": [{"steps": 1000 * i, "agents": agents(w)} for i, w in enumerate(wins)],
    }


def test_swings_counts_from_since_and_names_each_agent(tmp_path):
    path = tmp_path / "r.json"
    path.write_text(json.dumps({"arms": [_arm("a", [0.9, 0.0, 0.2, 0.4, 0.2])]}))
    out = subprocess.run(
        [sys.executable, str(SCRIPT), "--swings", str(path), "--since", "2000"],
        capture_output=True,
        text=True,
        check=True,
    )
    got = json.loads(out.stdout.strip().splitlines()[-1])["arms"]["a"]["0"]
    assert got["evaluations"] == 3
    assert got["mean_win"] == pytest.approx(0.267, abs=1e-3)
    assert got["mean_abs_change"] == pytest.approx(0.2)
    assert got["noise_only"] == pytest.approx(ltp.binomial_swing(0.8 / 3, 20), abs=1e-3)


def test_table_averages_each_window_over_agents_and_evaluations(tmp_path):
    def point(step, standing, random, charger=None):
        kinds = lambda i: {  # noqa: E731
            "standing": {"win": standing[i], "draw": 1.0 - standing[i]},
            "random": {"win": random[i]},
            **({"charger": {"win": charger[i]}} if charger else {}),
        }
        return {"steps": step, "agents": {"0": kinds(0), "1": kinds(1)}}

    curve = [
        point(0, (0.0, 0.0), (0.5, 0.5), (0.0, 0.0)),
        point(300_000, (0.0, 0.2), (0.6, 0.8), (0.0, 0.0)),
        point(500_000, (0.4, 0.2), (1.0, 0.8), (0.2, 0.0)),
        point(700_000, (1.0, 0.8), (1.0, 1.0), (0.4, 0.6)),
        # an evaluation lands a few steps past its mark when the agents also play each other
        point(1_000_004, (0.8, 0.6), (1.0, 1.0), (0.6, 0.8)),
    ]
    old = [point(0, (0.0, 0.0), (0.5, 0.7)), point(100_000, (0.0, 0.0), (0.5, 0.7))]
    path = tmp_path / "r.json"
    arms = [{"arm": "a", "curve": curve}, {"arm": "b", "curve": old}]
    path.write_text(json.dumps({"arms": arms}))
    out = subprocess.run(
        [sys.executable, str(SCRIPT), "--table", str(path), "--curves"],
        capture_output=True,
        text=True,
        check=True,
    )
    a, b = json.loads(out.stdout.strip().splitlines()[-1])["rows"]
    assert a["first_win"] == 300_000 and a["first_90"] == 700_000
    assert a["standing"] == pytest.approx([0.2, None, 0.8])  # 550k-650k has no evaluation
    assert a["random"] == pytest.approx(0.9) and a["charger"] == pytest.approx(0.6)
    assert a["last_standing"] == [0.8, 0.6]
    other = subprocess.run(
        [sys.executable, str(SCRIPT), "--table", str(path), "--windows", "0-0.3M,500k-1M"],
        capture_output=True,
        text=True,
        check=True,
    )
    a = json.loads(other.stdout.strip().splitlines()[-1])["rows"][0]
    assert a["standing"] == pytest.approx([0.05, 0.633333])  # agents and evaluations averaged
    assert a["random"] == pytest.approx(0.82) and a["charger"] == pytest.approx(0.433333)
    assert "| a | 2 | 300k | 0.050 | 0.633 | 0.820 | 0.433 | 700k |" in other.stderr
    bad = subprocess.run(
        [sys.executable, str(SCRIPT), "--table", str(path), "--windows", "1M-500k"],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and "'1M-500k' ends before it starts" in bad.stderr
    # an arm with no evaluation in a window, and none against the charger at all
    assert b["first_win"] is None and b["standing"] == [None, None, None] and b["charger"] is None
    assert "| a | 2 | 300k | 0.200 | – | 0.800 | 0.900 | 0.600 | 700k | 1M: 0.80 / 0.60 |" in (
        out.stderr
    )
    # --curves: one row per evaluation, each agent's value; no charger column for arm b
    curves = json.loads(out.stdout.strip().splitlines()[-1])["curves"]
    assert "| 700k | 1.00 / 0.80 | 0.00 / 0.20 | 1.00 / 1.00 | 0.40 / 0.60 |" in curves["a"]
    assert "charger" not in curves["b"] and curves["b"].count("\n") == 3


def test_diagnose_charger_walks_the_standing_opponent_off_from_leg_contact():
    out = ltp.diagnose("charger", 0, n=4, seed=100)
    assert sum(out["outcomes"].values()) == 4
    assert out["outcomes"].get("a_wins/pushed_off", 0) >= 3  # it wins 97-100% of these
    course = out["course"]
    assert course[0]["step"] == 1 and course[0]["opponent_dz"] == pytest.approx(0.0, abs=0.02)
    # it walks up to leg contact (≈0.9 m) and pushes from there, not torso on torso (0.5 m)
    pushing = [p for p in course if p["opponent_from_centre"] > 1.2 and p["running"] == 4]
    assert pushing and all(0.75 < p["distance"] < 1.1 for p in pushing)
    assert max(p["opponent_from_centre"] for p in course) > 1.6
    assert {"own_up", "own_dz", "running"} <= set(course[-1])
    # its gait keeps changing its (smooth, unsaturated) actions while it pushes
    assert course[0]["action_change"] == 0.0
    assert all(p["action_change"] > 0.002 and p["at_bounds"] < 0.2 for p in pushing)


def test_diagnose_against_the_random_opponent_moves_it_and_lists_the_losses():
    still = ltp.diagnose("charger", 0, n=4, seed=100)
    moving = ltp.diagnose("charger", 0, n=4, seed=100, opponent="random")
    assert moving["opponent"] == "random" and still["opponent"] == "standing"
    # the standing opponent keeps its starting height; the random one's flailing lifts its torso
    assert abs(still["course"][2]["opponent_dz"]) < 0.03 < moving["course"][2]["opponent_dz"]
    for out in (still, moving):
        losses = sum(v for k, v in out["outcomes"].items() if k.startswith("b_wins/"))
        assert len(out["losses"]) == losses
    with pytest.raises(ValueError, match="opponent must be one of"):
        ltp.diagnose("charger", 0, n=2, opponent="pusher")


def test_diagnose_lists_each_loss_of_the_standing_ant_to_the_charger():
    out = ltp.diagnose("standing", 0, n=4, seed=100, opponent="charger")
    lost = sum(v for k, v in out["outcomes"].items() if k.startswith("b_wins/"))
    assert lost >= 3 and len(out["losses"]) == lost  # the charger wins 97-100% of these
    steps = [loss["step"] for loss in out["losses"]]
    assert steps == sorted(steps) and all(0 < step <= 500 for step in steps)  # max_steps
    for loss in out["losses"]:
        assert loss["reason"] == "pushed_off"
        # the charger walks up to leg contact (≈0.9 m) and pushes from there
        assert 0.6 < loss["closest"] < 1.2


def test_every_arm_resolves_to_a_valid_config_and_the_stacked_arms_keep_their_levers():
    for arm in ltp.ARMS:
        ltp.arm_config(arm, seeds=2, steps=1_000, n_matches=2)  # raises on a bad key or value
    cfg = ltp.arm_config("arena_tanh_auto_floor_reach_g995", seeds=2, steps=1_000, n_matches=2)
    assert cfg.hparams.discount == 0.995
    assert cfg.sumo.rewards.reach == 0.9
    assert ltp.arm_config("arena_tanh_auto_floor_reach_g998", 2, 1_000, 2).hparams.discount == 0.998
    r100k = ltp.arm_config("arena_tanh_auto_floor_reach_g995_r100k", 2, 1_000, 2)
    assert (r100k.learner.replay_capacity, r100k.hparams.discount) == (100_000, 0.995)
    league = ltp.arm_config("arena_tanh_auto_floor_reach_g995_charger_league", 2, 1_000, 2)
    assert league.league.warmup.probability == 0.75
    assert set(league.league.warmup.kinds) == {"standing", "random", "charger"}
    b8 = ltp.arm_config("arena_tanh_auto_floor_reach_g995_charger_b8", 2, 1_000, 2).learner
    assert (b8.batch_size, b8.samples_per_insert, b8.num_critics) == (8, 32.0, 2)
    # the recorded arms keep the batch they were measured at (poem 0.7-0.9's recipe), while
    # the laptop preset (poem 0.10) carries _charger_b8's
    charger = ltp.arm_config("arena_tanh_auto_floor_reach_g995_charger", 2, 1_000, 2).learner
    assert charger.batch_size == 32
    assert dataclasses.replace(charger, batch_size=8) == b8
    assert preset("laptop").learner.batch_size == b8.batch_size
    b4 = ltp.arm_config("arena_tanh_auto_floor_reach_g995_charger_b4", 2, 1_000, 2).learner
    assert dataclasses.replace(charger, batch_size=4) == b4
    h16 = ltp.arm_config("arena_tanh_auto_floor_reach_g995_charger_b8_h16", 2, 1_000, 2).learner
    assert dataclasses.replace(h16, target_entropy=-8.0) == b8 and h16.target_entropy == -16.0
    st2 = ltp.arm_config("arena_tanh_auto_floor_reach_g995_charger_b8_standing2", 2, 1_000, 2)
    assert st2.learner == b8
    assert st2.league.warmup.kinds == ("standing", "standing", "random", "charger")
    k1 = ltp.arm_config("arena_tanh_auto_floor_reach_g995_charger_b8_k1", 2, 1_000, 2).learner
    assert k1.batch_size * k1.sequence_length == b8.batch_size * b8.sequence_length == 80
    assert k1.replay_capacity * k1.sequence_length == b8.replay_capacity * b8.sequence_length
    same = {"sequence_length": 10, "batch_size": 8, "replay_capacity": b8.replay_capacity}
    assert k1.sequence_length == 1 and dataclasses.replace(k1, **same) == b8


def test_the_arms_base_stays_poem_0_6s_whatever_the_laptop_preset_carries():
    """The arms were measured on poem 0.6's laptop base; the later presets (0.7's arena recipe,
    0.10's batch) must not leak into arms that do not set a lever themselves."""
    base = ltp.arm_config("baseline", seeds=2, steps=1_000, n_matches=2)
    assert base.learner.samples_per_insert == 8.0 and base.learner.squash == "clip"
    assert base.learner.batch_size == 32 != preset("laptop").learner.batch_size  # poem 0.10: 8
    saved = configtools.parse_yaml(POEM_0_6_LAPTOP.read_text())
    assert base.learner == experiment.from_dict(saved).learner  # field for field
    assert base.learner.target_entropy is None and base.hparams.discount == 0.99
    assert base.league.curriculum.mode == "off" and base.run.scripted_eval_every_frames == 0
    assert base.league.evolution_interval_frames == 40_000
