"""Frozen past snapshots as opponents (``league.past``): the bank, the draw, the executor's
past sides and the loop that fills, plays and checkpoints them."""

import functools
import sqlite3

import jax
import numpy as np
import pytest

from poem import experiment
from poem.errors import UserError
from poem.genotype import ant_genotype, body_id, mutate
from poem.learner import svg0
from poem.learner.networks import squash_action
from poem.pbt.past import PastBank, PastConfig
from poem.runtime.acting import mean_scale_blocks
from poem.runtime.executor import PAST, SerialExecutor, StartOptions
from poem.sim.arena import SumoConfig
from poem.store.checkpoint import latest_checkpoint, load_checkpoint
from poem.train.loop import Trainer
from poem.train.matches import draw_past

PAST_ON = {
    "league.past.probability": 1.0,
    "league.past.every_frames": 300,
    "league.past.size": 3,
}


def _cfg(**over):
    return experiment.resolve("smoke", None, [f"{k}={v}" for k, v in {**PAST_ON, **over}.items()])


@functools.lru_cache
def _policy(n_agents=2, seed=0):
    cfg = experiment.preset("smoke")
    hp = svg0.HParams(
        *(np.full(n_agents, v, np.float32) for v in (3e-4, 3e-4, 1e-2, 0.99, 0.95)),
        target_update_period=np.full(n_agents, 100, np.int32),
    )
    return svg0.policy_params(svg0.init(jax.random.key(seed), cfg.learner, n_agents, hp))


@pytest.mark.parametrize(
    "kw, word",
    [
        ({"probability": 1.5}, "probability"),
        ({"every_frames": 0}, "every_frames"),
        ({"size": 0}, "size"),
        ({"size": 2.5}, "size"),
        ({"every_frames": 2.5}, "every_frames"),
    ],
)
def test_bad_past_configs_are_named(kw, word):
    with pytest.raises(ValueError, match=f"league.past.{word}"):
        PastConfig(**kw)


def test_past_frames_read_as_yaml_writes_them():
    assert PastConfig(every_frames=1e5).every_frames == 100_000


def test_past_opponents_need_matches_left_by_the_warmup():
    with pytest.raises(UserError, match="league.warmup.probability = 1"):
        _cfg(**{"league.warmup.probability": 1.0})
    assert _cfg(**{"league.warmup.probability": 0.5}).league.past.enabled


def test_bank_freezes_due_agents_keeps_the_newest_and_round_trips():
    policy = _policy(3)
    g = ant_genotype()
    bank = PastBank(PastConfig(probability=0.5, every_frames=100, size=2), 3)
    g = mutate(g, np.random.default_rng(1), 0.2)  # a body other than the default's
    assert bank.due(np.array([99, 100, 250])).tolist() == [1, 2]
    bank.add(np.array([1, 2]), policy, [g, g, g], np.array([99, 100, 250]))
    assert bank.agents == [1, 2] and bank.frames == [100, 250]
    assert bank.next_at.tolist() == [100, 200, 300]  # the next multiple past each one's frames
    assert bank.due(np.array([99, 199, 299])).size == 0
    # the frozen copy is the agent's acting policy at that time, row for row
    stacked = bank.policies(np.array([1, 0]), policy.config)
    assert stacked.num_agents == 2
    w = lambda p: jax.tree.leaves(p.actor_params)[0]  # noqa: E731
    assert np.array_equal(w(stacked)[0], np.asarray(w(policy))[2])
    assert np.array_equal(w(stacked)[1], np.asarray(w(policy))[1])
    bank.add(np.array([0]), policy, [g, g, g], np.array([120, 0, 0]))
    assert bank.agents == [2, 0] and len(bank) == 2  # the oldest (agent 1's) dropped
    arrays, meta = bank.state_dict()
    back = PastBank(bank.config, 3)
    back.load_state_dict(arrays, meta, template=policy)
    assert back.agents == bank.agents and back.frames == bank.frames
    assert [body_id(b) for b in back.bodies] == [body_id(b) for b in bank.bodies]
    assert back.next_at.tolist() == bank.next_at.tolist()
    for x, y in zip(jax.tree.leaves(back.snapshots), jax.tree.leaves(bank.snapshots), strict=True):
        assert np.array_equal(x, y)
    with pytest.raises(ValueError, match="past: next_at"):
        PastBank(bank.config, 4).load_state_dict(arrays, meta, template=policy)
    arrays["leaf_000"] = arrays["leaf_000"][:1]
    with pytest.raises(ValueError, match="leaf 0 has shape"):
        PastBank(bank.config, 3).load_state_dict(arrays, meta, template=policy)


def test_draw_past_only_for_population_opponents_and_not_before_a_snapshot():
    bank = PastBank(PastConfig(probability=1.0, every_frames=10, size=4), 2)
    rng = np.random.default_rng(0)
    scripted = np.array([-1, 2, -1, 0])
    state = rng.bit_generator.state
    assert draw_past(1.0, scripted, bank, rng).tolist() == [-1] * 4
    assert rng.bit_generator.state == state  # an empty bank draws nothing
    g = ant_genotype()
    bank.add(np.array([0, 1]), _policy(), [g, g], np.array([10, 10]))
    got = draw_past(1.0, scripted, bank, rng)
    assert (got[[1, 3]] == -1).all() and set(got[[0, 2]].tolist()) <= {0, 1}
    assert draw_past(0.0, scripted, bank, rng).tolist() == [-1] * 4


def _past_executor(deterministic: bool) -> tuple[SerialExecutor, np.ndarray]:
    """Slots 1, 4 and 6 of 7: side b of 1 and 6 played by agents 1's and 0's snapshots; the
    observations the first step acts on."""
    g = ant_genotype()
    frozen = _policy(seed=1)
    bank = PastBank(PastConfig(probability=1.0, every_frames=1, size=4), 2)
    bank.add(np.array([0, 1]), frozen, [g, g], np.array([1, 1]))
    ex = SerialExecutor(7, SumoConfig(max_steps=20))
    ex.deterministic = deterministic
    ex.start(
        np.array([1, 4, 6]),
        np.array([[0, -1], [1, 0], [1, -1]]),
        [(g, g)] * 3,
        np.array([10, 11, 12]),
        StartOptions(
            scripted=np.array([PAST, -1, PAST]), past=bank.policies([1, 0, 0], frozen.config)
        ),
    )
    return ex, ex.obs.copy()


def _side_b(ex: SerialExecutor, slot: int) -> np.ndarray:
    return ex.batch._ctrl[slot, ex.batch.layout.actuators[1]].copy()


@pytest.mark.slow  # ≈10 s of compiles
def test_past_sides_act_with_the_frozen_policy_and_are_not_learner_streams():
    live, frozen = _policy(seed=0), _policy(seed=1)
    ex, obs0 = _past_executor(deterministic=True)
    exp = ex.step(live, jax.random.key(0))
    assert exp.stream_ids.tolist() == [2, 8, 9, 12]  # side b of slots 1 and 6 is no learner
    # slot 1's side b acts with agent 1's frozen mean, slot 6's with agent 0's
    mean, _ = mean_scale_blocks(frozen, np.array([1, 0]), obs0[[1, 6], 1])
    for slot, m in zip((1, 6), mean, strict=True):
        np.testing.assert_allclose(
            _side_b(ex, slot), squash_action(frozen.config.squash, m), atol=1e-5
        )
    # sampled: the frozen mean plus noise from the match's own seed, the same in a twin
    a, _ = _past_executor(deterministic=False)
    b, _ = _past_executor(deterministic=False)
    a.step(live, jax.random.key(0))
    b.step(live, jax.random.key(5))  # (the learners' key does not drive the snapshots)
    for slot in (1, 6):
        assert np.array_equal(_side_b(a, slot), _side_b(b, slot))
        assert not np.allclose(_side_b(a, slot), _side_b(ex, slot), atol=1e-3)
    while ex.running().any():
        exp = ex.step(live, jax.random.key(1))
        if len(exp.finished_slots):
            want = {1: PAST, 4: -1, 6: PAST}
            assert [int(x) for x in exp.scripted] == [want[int(s)] for s in exp.finished_slots]
    g = ant_genotype()
    with pytest.raises(ValueError, match="StartOptions.past"):
        ex.start([0], np.array([[0, -1]]), [(g, g)], [0], StartOptions(scripted=np.array([PAST])))


def test_start_options_select_takes_the_past_rows_too():
    bank = PastBank(PastConfig(probability=1.0, every_frames=1, size=4), 2)
    g = ant_genotype()
    bank.add(np.array([0, 1]), _policy(), [g, g], np.array([1, 1]))
    opt = StartOptions(scripted=np.array([PAST, -1, PAST]), past=bank.policies([1, 0, 0], None))
    sub = opt.select(np.array([2, 0]))
    assert sub.scripted.tolist() == [PAST, PAST] and sub.weights is None
    full, part = jax.tree.leaves(opt.past), jax.tree.leaves(sub.past)
    assert all(np.array_equal(x[[2, 0]], y) for x, y in zip(full, part, strict=True))


@pytest.mark.slow  # 10-30 s
def test_rollout_worker_plays_past_sides_like_the_serial_executor():
    from poem.runtime.ray_backend import RolloutWorker, _worker_key

    cfg = SumoConfig(max_steps=15)
    g = ant_genotype()
    bank = PastBank(PastConfig(probability=1.0, every_frames=1, size=4), 2)
    frozen = _policy(seed=2)
    bank.add(np.array([0, 1]), frozen, [g, g], np.array([1, 1]))
    start = (
        np.arange(2),
        np.array([[0, -1], [1, 0]]),
        [(g, g)] * 2,
        np.arange(2),
        StartOptions(scripted=np.array([PAST, -1]), past=bank.policies([1, 0], frozen.config)),
    )
    worker = RolloutWorker(0, 2, cfg)
    policy, key = _policy(), jax.random.key(3)
    kd, impl = np.asarray(jax.random.key_data(key)), str(jax.random.key_impl(key))
    steps, _, _ = worker.run(0, policy, kd, impl, n_steps=20, starts=[start])
    serial = SerialExecutor(2, cfg)
    serial.start(*start)
    for j, exp in enumerate(steps):
        ref = serial.step(policy, _worker_key(kd, 0, j, impl))
        assert np.array_equal(exp.obs, ref.obs) and np.array_equal(exp.scripted, ref.scripted)


@pytest.mark.slow  # ≈40 s
def test_loop_plays_past_snapshots_unrated_deterministically_and_resumes_the_bank(tmp_path):
    over = {"league.total_frames": 2400, "run.checkpoint_every_frames": 1200}
    a = Trainer.create(_cfg(**over), tmp_path / "a", quiet=True)
    s = a.run()
    assert a.past is not None and len(a.past) == 3  # full: the newest 3 of the snapshots
    assert min(a.past.frames) >= 300 and a.counters.n_scripted > 0
    con = sqlite3.connect(tmp_path / "a" / "league.sqlite")
    assert con.execute("select min(agent_b) from matches").fetchone()[0] >= 0
    past_wins = con.execute(
        "select count(*) from metrics where name = 'scripted/past/win'"
    ).fetchone()[0]
    con.close()
    assert past_wins > 0  # the matches against snapshots are logged as the "past" kind
    assert sum(x.frames for x in s.population) == s.total_frames  # only learners' frames
    ck = load_checkpoint(latest_checkpoint(tmp_path / "a" / "checkpoints"))
    assert ck.payload["past_meta"]["agents"] == a.past.agents
    b = Trainer.create(_cfg(**over), tmp_path / "b", quiet=True)
    b.run()
    assert a.counters.n_scripted == b.counters.n_scripted
    assert np.array_equal(a.population.ratings(), b.population.ratings())
    assert a.past.frames == b.past.frames
    r = Trainer.resume(tmp_path / "a", quiet=True)
    assert r.past is not None and r.past.agents == a.past.agents
    assert r.past.next_at.tolist() == a.past.next_at.tolist()
    for x, y in zip(
        jax.tree.leaves(r.past.snapshots), jax.tree.leaves(a.past.snapshots), strict=True
    ):
        assert np.array_equal(x, y)
    r.close()
