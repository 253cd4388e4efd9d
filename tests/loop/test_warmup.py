"""Scripted warm-up opponents, curricula and shaping schedules inside the training loop."""

import sqlite3

import jax
import numpy as np
import pytest

from poem import configtools, experiment
from poem.analysis.vs_scripted import vs_scripted
from poem.genotype import ant_genotype
from poem.learner import svg0
from poem.pbt.curriculum import Curriculum, CurriculumConfig, WarmupConfig
from poem.runtime.executor import SerialExecutor, StartOptions
from poem.sim import rules
from poem.sim.arena import SHAPING_TERMS, SumoConfig
from poem.sim.scripted import SCRIPTED, make_opponent
from poem.store.checkpoint import latest_checkpoint, load_checkpoint
from poem.train.loop import Trainer
from poem.train.matches import draw_scripted

WARM = {
    "league.warmup.probability": 0.5,
    "league.curriculum.mode": "frames",
    "league.curriculum.start_distance": "[1.0, 2.0]",
    "league.curriculum.frames_to_final": 3000,
    "sumo.rewards.velocity_toward": 4.0,
    "sumo.rewards.schedules.velocity_toward.kind": "linear",
    "sumo.rewards.schedules.velocity_toward.end_frames": 2000,
}


def _cfg(**over):
    return experiment.resolve("smoke", None, [f"{k}={v}" for k, v in {**WARM, **over}.items()])


def _policy(n_agents=2, seed=0):
    cfg = experiment.preset("smoke")
    hp = svg0.HParams(
        *(np.full(n_agents, v, np.float32) for v in (3e-4, 3e-4, 1e-2, 0.99, 0.95)),
        target_update_period=np.full(n_agents, 100, np.int32),
    )
    return svg0.policy_params(svg0.init(jax.random.key(seed), cfg.learner, n_agents, hp))


@pytest.mark.slow
def test_scripted_sides_are_not_learner_streams():
    ex = SerialExecutor(4, SumoConfig(max_steps=30))
    g = ant_genotype()
    ex.start(
        np.arange(4),
        np.array([[0, 1], [1, -1], [0, -1], [1, 0]]),
        [(g, g)] * 4,
        np.arange(4),
        StartOptions(scripted=np.array([-1, 0, 2, -1])),
    )
    obs0 = ex.obs.copy()
    exp = ex.step(_policy(), jax.random.key(0))
    # 2 rows for each agent match, 1 for each scripted one; streams 2·slot + side
    assert exp.stream_ids.tolist() == [0, 1, 2, 4, 6, 7]
    assert exp.agent_ids.tolist() == [0, 1, 1, 0, 1, 0]
    assert exp.obs.shape == (6, 152) and all(v.shape == (6,) for v in exp.terms.values())
    # the standing opponent (slot 1) does not act; the charger (slot 2) acts as the charger does
    assert np.all(ex.batch._ctrl[1, ex.batch.layout.actuators[1]] == 0.0)
    assert np.array_equal(
        ex.batch._ctrl[2, ex.batch.layout.actuators[1]],
        make_opponent("charger").act(obs0[2, 1][None], np.zeros(1), np.random.default_rng(0))[0],
    )
    assert np.abs(ex.batch._ctrl[2, ex.batch.layout.actuators[1]]).max() > 0.05
    while ex.running().any():
        exp = ex.step(_policy(), jax.random.key(1))
        if len(exp.finished_slots):
            assert set(exp.scripted.tolist()) <= {-1, 0, 2}
    with pytest.raises(ValueError, match="scripted"):
        ex.start([0], np.array([[0, -1]]), [(g, g)], [0], StartOptions(scripted=np.array([-1])))


@pytest.mark.slow  # ≈10 s; the default tier must stay under 5 min on 2 cores
def test_start_distance_and_weights_options_reach_the_matches():
    cfg = SumoConfig(max_steps=30)
    ex = SerialExecutor(2, cfg)
    g = ant_genotype()
    w = np.zeros((2, 2, len(SHAPING_TERMS)))
    w[1, 0, SHAPING_TERMS.index("approach")] = 2.0

    def distance():
        xy = np.stack([ex.batch._qpos[:, a : a + 2] for a in ex.batch.layout.free_qpos], axis=1)
        return np.linalg.norm(xy[:, 0] - xy[:, 1], axis=-1)

    ex.start(
        np.arange(2),
        np.array([[0, 1], [0, 1]]),
        [(g, g)] * 2,
        np.array([5, 6]),
        StartOptions(start_distance=np.array([1.0, 1.6]), weights=w),
    )
    before = distance()
    assert before == pytest.approx([1.0, 1.6], abs=0.2)
    exp = ex.step(_policy(), jax.random.key(0))
    approach = exp.terms["approach"].reshape(2, 2)
    assert approach[0].tolist() == [0.0, 0.0] and approach[1, 1] == 0.0
    closed = before[1] - distance()[1]
    assert closed != 0.0 and approach[1, 0] == pytest.approx(2.0 * closed)
    assert exp.terms["push_out"].tolist() == [0.0] * 4


def test_warmup_matches_train_side_a_and_are_not_rated(tmp_path):
    tr = Trainer.create(_cfg(**{"league.total_frames": 3000}), tmp_path / "run", quiet=True)
    s = tr.run()
    assert tr.counters.n_scripted > 0
    con = sqlite3.connect(tmp_path / "run" / "league.sqlite")
    n_rows = con.execute("select count(*) from matches").fetchone()[0]
    assert (
        n_rows == s.matches and con.execute("select min(agent_b) from matches").fetchone()[0] >= 0
    )  # scripted ones not in the table
    names = {r[0] for r in con.execute("select distinct name from metrics")}
    con.close()
    assert any(n.startswith("scripted/") for n in names)
    # frames count only the learners' sides: the sum of the agents' frames is the total
    assert sum(a.frames for a in s.population) == s.total_frames
    # the frames curriculum moved every agent's progress with its frames
    frames = np.array([a.frames for a in s.population])
    assert np.all(tr.curriculum.progress <= np.minimum(1.0, frames / 3000) + 1e-9)
    assert tr.curriculum.progress.max() > 0.1
    # and its state is in the checkpoint
    ck = load_checkpoint(latest_checkpoint(tmp_path / "run" / "checkpoints"))
    assert "curriculum" in ck.payload


@pytest.mark.slow
def test_warmup_runs_are_deterministic_and_resume_the_curriculum(tmp_path):
    over = {"league.total_frames": 2500}
    a = Trainer.create(_cfg(**over), tmp_path / "a", quiet=True)
    a.run()
    b = Trainer.create(_cfg(**over), tmp_path / "b", quiet=True)
    b.run()
    assert a.counters.n_scripted == b.counters.n_scripted > 0
    assert np.array_equal(a.curriculum.progress, b.curriculum.progress)
    assert np.array_equal(a.population.ratings(), b.population.ratings())
    r = Trainer.resume(tmp_path / "a", quiet=True)
    assert np.array_equal(r.curriculum.progress, a.curriculum.progress)


def test_curriculum_progress_by_frames():
    c = Curriculum(
        CurriculumConfig(mode="frames", start_distance=(1.0, 2.0), frames_to_final=1000), 3
    )
    c.update_frames(np.array([0, 500, 5000]))
    assert c.progress.tolist() == [0.0, 0.5, 1.0]
    assert c.start_distance(np.array([[0, -1], [1, -1], [1, 2]])).tolist() == pytest.approx(
        [1.0, 1.5, 1.75]
    )
    off = Curriculum(CurriculumConfig(), 2)
    off.update_frames(np.array([0, 10]))
    assert off.progress.tolist() == [1.0, 1.0]  # no curriculum: the final values throughout
    # a checkpoint of poem <= 0.4 also held the win counters of the removed "win_rate" mode
    c.load_state_dict({"progress": [0.1, 0.2, 0.3], "wins": [0, 0, 0], "played": [1, 2, 3]})
    assert c.state_dict() == {"progress": [0.1, 0.2, 0.3]}


@pytest.mark.parametrize(
    "make, word",
    [
        (lambda: WarmupConfig(probability=1.5), "probability"),
        (lambda: WarmupConfig(kinds=("walker",)), "kinds"),
        (lambda: CurriculumConfig(mode="sometimes"), "mode"),
        (lambda: CurriculumConfig(mode="win_rate"), "mode"),
        (lambda: CurriculumConfig(start_distance=(0.0, 2.0)), "start_distance"),
    ],
)
def test_bad_warmup_and_curriculum_configs_are_named(make, word):
    with pytest.raises(ValueError, match=word):
        make()


def test_platform_curriculum_moves_the_out_line_and_the_observed_corners():
    import dataclasses

    from poem.sim.batch import MatchBatch

    cfg = SumoConfig()
    g = ant_genotype()
    mb = MatchBatch(2, cfg)
    obs = mb.reset([0, 1], [g, g], [g, g], [3, 3], platform_half_size=[1.3, 2.3])
    # observed corners: those of a 1.3 m platform in slot 0, of the game's in slot 1
    small = dataclasses.replace(cfg.arena, half_size=1.3, start_distance=1.0)
    corners = dict(rules.observation_layout(8, 4))["own/corners"]
    frame = mb.frame()
    want_small = rules.observe(frame, mb.layout, small, mb.steps, cfg.max_steps)[0]
    want_game = rules.observe(frame, mb.layout, cfg.arena, mb.steps, cfg.max_steps)[1]
    assert np.allclose(obs[0][:, corners], want_small[:, corners], atol=1e-6)
    assert np.allclose(obs[1][:, corners], want_game[:, corners], atol=1e-6)
    assert not np.allclose(obs[0][:, corners], obs[1][:, corners], atol=1e-3)
    # a torso 1.2 m from the centre is out of the 1.3 m platform (limit 1.1), in on the game's
    x = mb.layout.free_qpos[0]
    mb._qpos[:, x : x + 2] = [1.2, 0.0]
    res = mb.step(np.zeros((2, 2, 8)))
    assert res.outcome.tolist() == [rules.B_WINS, rules.ONGOING]
    assert res.reason[0] == rules.PUSHED_OFF
    # the next reset without a size gives the slot the game's platform back
    mb.reset([0], [g], [g], [4])
    assert mb.half_size.tolist() == [2.3, 2.3]
    with pytest.raises(ValueError, match="platform_half_size"):
        mb.reset([0], [g], [g], [4], platform_half_size=[3.0])
    with pytest.raises(ValueError, match="does not fit"):
        mb.reset([0], [g], [g], [4], platform_half_size=[1.0])  # 2.0 m start, limit 0.8


@pytest.mark.slow
def test_platform_curriculum_values_and_validation(tmp_path):
    cur = Curriculum(
        CurriculumConfig(mode="frames", platform_half_size=(1.5, 2.3), frames_to_final=1000), 2
    )
    cur.update_frames(np.array([0, 500]))
    assert cur.platform_half_size(np.array([[0, 0], [1, 1]])) == pytest.approx([1.5, 1.9])
    assert (
        Curriculum(CurriculumConfig(mode="frames"), 2).platform_half_size(np.array([[0, 1]]))
        is None
    )
    with pytest.raises(ValueError, match="needs the curriculum mode"):
        CurriculumConfig(platform_half_size=(1.5, 2.3))
    ok = [
        "league.curriculum.mode=frames",
        "league.curriculum.start_distance=[1.0, 2.0]",
        "league.curriculum.frames_to_final=3000",
    ]
    size = "league.curriculum.platform_half_size="
    with pytest.raises(ValueError, match="must end at"):
        experiment.resolve("smoke", None, ok + [size + "[1.5, 2.0]"])
    with pytest.raises(ValueError, match="does not fit"):
        experiment.resolve("smoke", None, ok + [size + "[0.6, 2.3]"])
    cfg = experiment.resolve("smoke", None, ok + [size + "[1.2, 2.3]"])
    t = Trainer.create(cfg, tmp_path / "run", quiet=True)
    t._fill(np.arange(t.executor.n_matches))  # every agent at progress 0: the easy platform
    assert np.allclose(t.executor.batch.half_size, 1.2)
    summary = t.run()
    assert summary.total_frames >= cfg.league.total_frames
    assert np.all((t.executor.batch.half_size > 1.2) & (t.executor.batch.half_size <= 2.3))


@pytest.mark.slow  # ≈10 s; the default tier must stay under 5 min on 2 cores
def test_vs_scripted_rates_are_shares_and_reproducible():
    policy = _policy()
    cfg = SumoConfig(max_steps=60)
    r1 = vs_scripted(policy, [0, 1], cfg, n_matches=3, seed=5)
    r2 = vs_scripted(policy, [0, 1], cfg, n_matches=3, seed=5)
    assert r1 == r2
    assert set(r1) == {0, 1} and set(r1[0]) == set(SCRIPTED)
    for per_kind in r1.values():
        for e in per_kind.values():
            assert e["n"] == 3 and e["win"] + e["draw"] + e["loss"] == pytest.approx(1.0)
            assert sum(e["reasons"].values()) == 3 and 0 < e["mean_length"] <= 60
    # a near-motionless fresh policy cannot beat a standing opponent in 60 steps: all timeouts
    assert r1[0]["standing"]["reasons"] == {rules.REASON_NAMES[rules.TIMEOUT]: 3}


def test_periodic_scripted_evaluation_is_logged(tmp_path):
    cfg = experiment.resolve(
        "smoke",
        None,
        [
            "league.total_frames=1200",
            "run.scripted_eval_every_frames=600",
            "run.scripted_eval_matches=1",
            "sumo.max_steps=40",
        ],
    )
    summary = Trainer.create(cfg, tmp_path / "run", quiet=True).run()
    # fresh policies do not push in 40 steps: two evaluations, competence not reached
    assert summary.competence is not None and summary.competence.evaluations == 2
    assert summary.competence.total_frames is None and summary.competence.best < 0.9
    con = sqlite3.connect(tmp_path / "run" / "league.sqlite")
    rows = con.execute(
        "select total_frames, value from metrics where name = "
        "'eval/standing/draw' order by total_frames"
    ).fetchall()
    names = {
        r[0] for r in con.execute("select distinct name from metrics where name like 'eval/%'")
    }
    con.close()
    assert len(rows) == 2 and rows[0][0] >= 600
    assert all(0.0 <= v <= 1.0 for _, v in rows)
    assert {f"eval/{k}/{n}" for k in SCRIPTED for n in ("win", "draw", "loss", "best_win")} == names


@pytest.mark.slow  # 10-30 s; the default tier must stay under 5 min on 2 cores
def test_rollout_worker_plays_scripted_sides_like_the_serial_executor():
    from poem.runtime.ray_backend import RolloutWorker

    cfg = SumoConfig(max_steps=20)
    g = ant_genotype()
    start = (
        np.arange(3),
        np.array([[0, -1], [1, 0], [1, -1]]),
        [(g, g)] * 3,
        np.arange(3),
        StartOptions(scripted=np.array([2, -1, 1]), start_distance=np.array([1.2, 2.0, 1.5])),
    )
    worker = RolloutWorker(0, 3, cfg)
    policy = _policy()
    key = jax.random.key(3)
    steps, _, _ = worker.run(
        0,
        policy,
        np.asarray(jax.random.key_data(key)),
        str(jax.random.key_impl(key)),
        n_steps=25,
        starts=[start],
    )
    serial = SerialExecutor(3, cfg)
    serial.start(*start)
    from poem.runtime.ray_backend import _worker_key

    for j, exp in enumerate(steps):
        ref = serial.step(
            policy,
            _worker_key(np.asarray(jax.random.key_data(key)), 0, j, str(jax.random.key_impl(key))),
        )
        assert np.array_equal(exp.stream_ids, ref.stream_ids)
        assert np.array_equal(exp.obs, ref.obs) and np.array_equal(exp.scripted, ref.scripted)
    assert steps[0].stream_ids.tolist() == [0, 2, 3, 4]


def test_callback_runs_at_every_interval_and_once_at_the_end(tmp_path):
    cfg = experiment.resolve("smoke", None, ["league.total_frames=1000"])
    seen = []
    Trainer.create(cfg, tmp_path / "run", quiet=True).run(
        callback=lambda t: seen.append(t.counters.total_frames), callback_every=500
    )
    assert len(seen) == len(set(seen)) == 2
    assert 500 <= seen[0] < 1000 <= seen[1]


def test_curriculum_distances_must_fit_the_arena():
    with pytest.raises(ValueError, match="start_distance"):
        _cfg(**{"league.curriculum.start_distance": "[1.0, 5.0]"})
    with pytest.raises(ValueError, match="final value must be the game"):
        _cfg(**{"league.curriculum.start_distance": "[1.0, 1.8]"})
    with pytest.raises(ValueError, match="start_distance"):
        _cfg(**{"league.curriculum.start_distance": "[0.2, 2.0]"})


def test_configs_saved_before_the_scale_ceiling_load_unbounded():
    from poem import configtools
    from poem.learner.config import LearnerConfig

    data = configtools.to_dict(experiment.preset("smoke"))
    assert data["learner"]["max_scale"] == 1.0
    del data["learner"]["max_scale"]
    assert experiment.from_dict(data).learner.max_scale is None
    lc = dict(data["learner"])
    assert LearnerConfig.from_dict(lc).max_scale is None


@pytest.mark.parametrize("name", ["laptop", "paper"])
def test_presets_learn_from_random_weights(name):
    cfg = experiment.preset(name)
    assert cfg.hparams.entropy_cost == (
        experiment.RECIPE_ENTROPY_COST if name == "laptop" else experiment.PAPER_ENTROPY_COST
    )
    assert cfg.learner.max_scale == 1.0
    assert not cfg.league.warm_start.enabled and cfg.league.warm_start.teacher == "off"
    assert cfg.learner.anchor_weight == 0.0 and cfg.learner.actor_delay == 0
    assert cfg.sumo.rewards.win == 100.0  # the game itself never changes


def test_laptop_carries_the_recipe():
    cfg = experiment.preset("laptop")
    for key, value in experiment.RECIPE_LEARNER.items():
        assert getattr(cfg.learner, key) == value
    # 0.4 updates per environment step: batches of 8 sequences of k = 10 at replay ratio 32
    assert (cfg.learner.batch_size, cfg.learner.samples_per_insert) == (8, 32.0)
    for key, value in experiment.RECIPE_POLICY.items():
        assert getattr(cfg.learner, key) == value
    assert cfg.learner.squash == "tanh" and cfg.learner.target_entropy == -8.0
    assert cfg.hparams.discount == experiment.RECIPE_DISCOUNT == 0.995
    per_agent = cfg.league.total_frames / 16
    assert cfg.sumo.rewards == experiment.recipe_rewards(per_agent)
    assert cfg.sumo.rewards.draw == experiment.RECIPE_DRAW_PENALTY
    assert cfg.sumo.rewards.reach == experiment.RECIPE_REACH == 0.9
    assert cfg.league.curriculum == experiment.recipe_curriculum(per_agent)
    assert cfg.league.curriculum.platform_half_size == (1.2, cfg.sumo.arena.half_size)
    assert cfg.league.curriculum.start_distance[1] == cfg.sumo.arena.start_distance
    assert cfg.league.warmup == experiment.RECIPE_WARMUP
    assert 0.0 < cfg.league.warmup.probability < 1.0  # the population plays itself too


def test_teacher_option_clones_and_anchors_for_the_first_half_only():
    cfg = experiment.with_teacher(experiment.preset("laptop"))
    assert cfg.league.warm_start == experiment.TEACHER_WARM_START
    assert cfg.learner.anchor_weight == 10.0 and cfg.learner.actor_delay == 500
    half = experiment.updates_per_agent(cfg) / 2
    done = cfg.learner.actor_delay + cfg.learner.anchor_decay_updates
    assert half - 1 <= done <= half
    from poem.learner.svg0 import anchor_weight_at

    assert float(anchor_weight_at(cfg.learner, np.int32(done))) == 0.0
    assert float(anchor_weight_at(cfg.learner, np.int32(cfg.learner.actor_delay))) == 10.0
    assert configtools.to_dict(experiment.from_dict(configtools.to_dict(cfg))) == (
        configtools.to_dict(cfg)
    )  # the resolved teacher settings round-trip (resume)
    # through resolve: sized for the final budget, and an explicit setting wins
    r = experiment.resolve(
        "laptop", None, ["league.total_frames=1000000", "learner.anchor_weight=3.0"], teacher=True
    )
    assert r.learner.anchor_weight == 3.0 and r.league.warm_start.enabled
    assert r.learner.actor_delay + r.learner.anchor_decay_updates <= (
        experiment.updates_per_agent(r) / 2
    )
    assert r.learner.anchor_decay_updates < cfg.learner.anchor_decay_updates


def test_recipe_rewards_anneal_over_the_agent_budget():
    from poem.sim.arena import shaping_weights

    per_agent = 500_000
    rewards = experiment.recipe_rewards(per_agent)
    w0, w_q, w_half, w_end = shaping_weights(
        rewards, np.array([0, per_agent / 4, per_agent / 2, per_agent])
    )
    for term, weight in experiment.RECIPE_SHAPING.items():
        i = SHAPING_TERMS.index(term)
        floor = experiment.RECIPE_SHAPING_FLOOR * weight
        assert (w0[i], w_q[i], w_half[i], w_end[i]) == pytest.approx(
            (weight, (weight + floor) / 2, floor, floor)
        )
    i = SHAPING_TERMS.index("draw")  # the draw penalty stays
    assert w0[i] == w_end[i] == experiment.RECIPE_DRAW_PENALTY


def test_ray_settings_are_config_keys():
    cfg = experiment.resolve("smoke", None, ["run.ray_steps_per_call=16", "run.ray_workers=3"])
    assert (cfg.run.ray_steps_per_call, cfg.run.ray_workers) == (16, 3)
    with pytest.raises(ValueError, match="ray_steps_per_call"):
        experiment.resolve("smoke", None, ["run.ray_steps_per_call=0"])


def test_configs_holding_removed_levers_load_only_at_their_inert_values():
    from poem import configtools
    from poem.errors import UserError

    saved = configtools.to_dict(experiment.resolve("smoke", None, []))
    old = {**saved, "league": {**saved["league"]}}
    old["league"]["warmup"] = {**saved["league"]["warmup"], "until_frames": 0}
    old["league"]["curriculum"] = {
        **saved["league"]["curriculum"],
        "opponent_strength": [1.0, 1.0],
        "win_rate": 0.6,
        "window": 20,
        "step": 0.1,
    }
    assert configtools.to_dict(experiment.from_dict(old)) == saved
    old["league"]["warmup"]["until_frames"] = 5000
    with pytest.raises(UserError, match="league.warmup.until_frames: 5000 .* poem <= 0.4"):
        experiment.from_dict(old)
    old["league"]["warmup"]["until_frames"] = 0
    old["league"]["curriculum"]["mode"] = "win_rate"
    with pytest.raises(UserError, match="'win_rate' was removed"):
        experiment.from_dict(old)


def test_scripted_draw_follows_probability_and_weights_repeated_kinds():
    frames = np.zeros(40_000)
    none = draw_scripted(WarmupConfig(probability=0.0), frames, np.random.default_rng(0))
    assert (none == -1).all()
    kinds = ("standing", "random", "charger", "charger")
    drawn = draw_scripted(WarmupConfig(0.5, kinds), frames, np.random.default_rng(0))
    assert (drawn >= 0).mean() == pytest.approx(0.5, abs=0.01)
    share = np.bincount(drawn[drawn >= 0], minlength=len(SCRIPTED)) / (drawn >= 0).sum()
    expect = {"standing": 0.25, "random": 0.25, "charger": 0.5}
    for k, p in expect.items():
        assert share[SCRIPTED.index(k)] == pytest.approx(p, abs=0.015)
