"""PopulationReplay: sequence layout, streams, agents, FIFO, sampling, rate limiting, helpers."""

import numpy as np
import pytest
from scipy import stats

from poem.learner import LearnerConfig, PopulationReplay

K = 3  # transitions per sequence, T = 4 time steps


def make_config(**kw):
    values = dict(
        obs_dim=1,
        act_dim=1,
        sequence_length=K,
        replay_capacity=50,
        min_replay_size=1,
        batch_size=4,
        samples_per_insert=2.0,
    )
    values.update(kw)
    return LearnerConfig(**values)


class Feeder:
    """Drives streams with observations that encode (tag, time): obs = tag·1000 + t."""

    def __init__(self, replay):
        self.replay = replay
        self.t = {}

    def step(self, streams, agents, tags, last=None, terminal=None):
        streams = np.asarray(streams)
        num = len(streams)
        last = np.zeros(num, bool) if last is None else np.asarray(last)
        terminal = np.zeros(num, bool) if terminal is None else np.asarray(terminal)
        t = np.array([self.t.get(s, 0) for s in streams])
        x = (np.asarray(tags) * 1000 + t).astype(np.float32)
        obs = x[:, None]
        self.replay.add(
            streams,
            np.asarray(agents),
            obs,
            obs + 0.5,
            -x,
            x + 0.25,
            np.where(terminal, 0.0, 1.0),
            obs + 1,
            last,
        )
        for s, ti, end in zip(streams, t, last, strict=True):
            self.t[int(s)] = 0 if end else int(ti) + 1


def stored(replay, agent):
    """All stored sequences of ``agent`` as a dict of arrays [n, T, ...] (via state_dict)."""
    sd = replay.state_dict()
    n = replay.size(agent)
    return {
        name: sd[f"buf_{name}"][agent, :n]
        for name in ("obs", "action", "log_prob", "reward", "discount", "first", "mask")
    }


def test_sequences_overlap_by_one_and_flags_are_correct():
    replay = PopulationReplay(1, make_config())
    feed = Feeder(replay)
    episode_len = 7  # transitions; 8 observations o_0 … o_7 (o_7 final)
    for t in range(episode_len):
        feed.step([0], [0], [1], last=[t == episode_len - 1], terminal=[False])
    seqs = stored(replay, 0)
    # Positions: [0..3], [3..6], [6, 7(final), pad, pad]
    assert replay.size(0) == 3
    np.testing.assert_array_equal(
        seqs["obs"][:, :, 0],
        [[1000, 1001, 1002, 1003], [1003, 1004, 1005, 1006], [1006, 1007, 0, 0]],
    )
    np.testing.assert_array_equal(seqs["first"], [[1, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]])
    np.testing.assert_array_equal(seqs["mask"], [[1, 1, 1, 1], [1, 1, 1, 1], [1, 0, 0, 0]])
    # Final observation is next_obs of the last step (= o_6 + 1), truncation keeps discount 1.
    assert seqs["discount"][2, 0] == 1.0
    np.testing.assert_array_equal(seqs["action"][0, :, 0], [1000.5, 1001.5, 1002.5, 1003.5])
    np.testing.assert_array_equal(seqs["log_prob"][1], [-1003, -1004, -1005, -1006])
    np.testing.assert_array_equal(seqs["reward"][2], [1006.25, 0, 0, 0])
    assert replay.steps_inserted[0] == episode_len
    # Every transition lies in exactly one sequence.
    valid_starts = np.concatenate(
        [
            s["obs"][:K][s["mask"][:K]]
            for s in ({k: v[i] for k, v in seqs.items()} for i in range(3))
        ]
    )
    np.testing.assert_array_equal(np.sort(valid_starts[:, 0]), 1000 + np.arange(episode_len))


def test_termination_and_episode_ending_on_a_sequence_boundary():
    replay = PopulationReplay(1, make_config())
    feed = Feeder(replay)
    # Episode of exactly K transitions, terminated: one sequence o_0 … o_K whose last step is
    # the final observation (mask False); no further sequence is started from o_K.
    for t in range(K):
        feed.step([0], [0], [2], last=[t == K - 1], terminal=[t == K - 1])
    seqs = stored(replay, 0)
    assert replay.size(0) == 1
    np.testing.assert_array_equal(seqs["obs"][0, :, 0], [2000, 2001, 2002, 2003])
    np.testing.assert_array_equal(seqs["mask"][0], [1, 1, 1, 0])
    np.testing.assert_array_equal(seqs["discount"][0], [1, 1, 0, 0])
    # Episode of K + 1 transitions: a full sequence, then [o_3, o_4 final, pad, pad].
    for t in range(K + 1):
        feed.step([0], [0], [3], last=[t == K], terminal=[t == K])
    seqs = stored(replay, 0)
    assert replay.size(0) == 3
    np.testing.assert_array_equal(seqs["obs"][1, :, 0], [3000, 3001, 3002, 3003])
    np.testing.assert_array_equal(seqs["mask"][1], [1, 1, 1, 1])
    np.testing.assert_array_equal(seqs["obs"][2, :, 0], [3003, 3004, 0, 0])
    np.testing.assert_array_equal(seqs["mask"][2], [1, 0, 0, 0])
    np.testing.assert_array_equal(seqs["discount"][2], [0, 0, 0, 0])
    np.testing.assert_array_equal(seqs["first"][:, 0], [1, 1, 0])


def test_streams_of_one_agent_never_mix():
    replay = PopulationReplay(1, make_config())
    feed = Feeder(replay)
    for t in range(40):
        # streams 0 and 5, same agent, interleaved with different episode lengths
        feed.step([0, 5], [0, 0], [1, 2], last=[t % 9 == 8, t % 5 == 4])
    seqs = stored(replay, 0)
    for obs, mask in zip(seqs["obs"][:, :, 0], seqs["mask"], strict=True):
        real = obs[: 1 + mask.sum()] if not mask.all() else obs
        tags = real // 1000
        assert len(set(tags.tolist())) == 1
        np.testing.assert_array_equal(np.diff(real), 1.0)  # consecutive steps of one stream


def test_sequences_never_mix_agents_and_streams_can_change_agent_between_episodes():
    replay = PopulationReplay(3, make_config())
    feed = Feeder(replay)
    for episode in range(6):
        agent = episode % 3
        for t in range(5):
            feed.step([0], [agent], [agent + 1], last=[t == 4])
    for agent in range(3):
        seqs = stored(replay, agent)
        assert replay.size(agent) == 2 * 2  # two episodes × (full + padded) sequences
        real = seqs["obs"][:, :, 0][seqs["obs"][:, :, 0] > 0]
        assert set((real // 1000).astype(int).tolist()) == {agent + 1}
    np.testing.assert_array_equal(replay.steps_inserted, [10, 10, 10])


def test_agent_change_mid_episode_and_bad_inputs_raise():
    replay = PopulationReplay(2, make_config())
    feed = Feeder(replay)
    feed.step([0], [0], [1])
    with pytest.raises(ValueError, match="stream 0 changed agent"):
        feed.step([0], [1], [1])
    with pytest.raises(ValueError, match="distinct"):
        feed.step([1, 1], [0, 0], [1, 1])
    with pytest.raises(ValueError, match="requires last=True"):
        feed.step([2], [0], [1], last=[False], terminal=[True])
    with pytest.raises(ValueError, match="agent_ids"):
        feed.step([3], [2], [1])
    with pytest.raises(ValueError, match="obs_t"):
        replay.add(
            [0],
            [0],
            np.zeros((1, 2)),
            np.zeros((1, 1)),
            [0.0],
            [0.0],
            [1.0],
            np.zeros((1, 1)),
            [False],
        )
    with pytest.raises(ValueError, match="non-finite"):
        replay.add(
            [0],
            [0],
            np.full((1, 1), np.nan),
            np.zeros((1, 1)),
            [0.0],
            [0.0],
            [1.0],
            np.zeros((1, 1)),
            np.array([False]),
        )


def test_fifo_capacity_keeps_the_newest_sequences():
    replay = PopulationReplay(1, make_config(replay_capacity=3))
    feed = Feeder(replay)
    for _ in range(1 + 5 * K):  # 5 complete sequences of one long episode
        feed.step([0], [0], [1])
    assert replay.size(0) == 3
    assert replay.sequences_inserted[0] == 5
    firsts = sorted(stored(replay, 0)["obs"][:, 0, 0].tolist())
    assert firsts == [1000 + 2 * K, 1000 + 3 * K, 1000 + 4 * K]
    # Many sequences in one call (8 streams complete at once) beyond capacity: newest kept.
    replay = PopulationReplay(1, make_config(replay_capacity=3))
    feed = Feeder(replay)
    for _ in range(K + 1):
        feed.step(np.arange(8), np.zeros(8, int), np.arange(8) + 1)
    assert replay.size(0) == 3
    tags = sorted((stored(replay, 0)["obs"][:, 0, 0] // 1000).astype(int).tolist())
    assert tags == [6, 7, 8]


def test_sampling_is_uniform_and_respects_ready():
    replay = PopulationReplay(2, make_config(min_replay_size=5))
    feed = Feeder(replay)
    for _ in range(1 + 20 * K):
        feed.step([0], [0], [1])
    assert replay.size(0) == 20 and replay.size(1) == 0
    batch = replay.sample(np.random.default_rng(0), batch_size=20_000)
    assert batch.obs.shape == (2, 20_000, K + 1, 1)
    np.testing.assert_array_equal(batch.ready, [True, False])
    assert not batch.obs[1].any()
    starts = batch.obs[0, :, 0, 0].astype(int) - 1000
    counts = np.bincount(starts // K, minlength=20)
    assert counts.shape == (20,) and counts.min() > 0
    assert stats.chisquare(counts).pvalue > 1e-3
    # agents= restricts training; the same Generator state gives the same batch.
    b1 = replay.sample(np.random.default_rng(1), 8, agents=np.array([False, True]))
    assert not b1.ready.any()
    b2 = replay.sample(np.random.default_rng(5), 8)
    b3 = replay.sample(np.random.default_rng(5), 8)
    np.testing.assert_array_equal(b2.obs, b3.obs)


def test_updates_due_honours_samples_per_insert():
    cfg = make_config(min_replay_size=2, batch_size=2, samples_per_insert=1.5)
    replay = PopulationReplay(2, cfg)
    feed = Feeder(replay)
    per_update = cfg.batch_size * K  # 6 transitions replayed per update
    for _ in range(2 * K + 1):  # two sequences: agent 0 becomes ready
        feed.step([0], [0], [1])
    assert replay.size(0) == 2
    np.testing.assert_array_equal(replay.updates_due(), [0, 0])  # warm-up steps don't count
    for _ in range(8):
        feed.step([0], [0], [1])
    # 8 counted steps · 1.5 = 12 transitions owed = 2 updates of 6
    np.testing.assert_array_equal(replay.updates_due(), [12 // per_update, 0])
    replay.sample(np.random.default_rng(0), agents=replay.updates_due() > 0)
    np.testing.assert_array_equal(replay.updates_due(), [1, 0])
    replay.sample(np.random.default_rng(0))
    np.testing.assert_array_equal(replay.updates_due(), [0, 0])
    # Long run: updates ≈ steps · spi / (B·k).
    done = 0
    for _ in range(600):
        feed.step([0], [0], [1])
        while (due := replay.updates_due()).any():
            replay.sample(np.random.default_rng(0), agents=due > 0)
            done += 1
    assert done == int((8 + 600) * 1.5) // per_update - 2


def test_clear_copy_and_state_dict_round_trip():
    cfg = make_config()
    replay = PopulationReplay(3, cfg)
    feed = Feeder(replay)
    for t in range(11):
        feed.step([0, 1, 2], [0, 1, 1], [1, 2, 3], last=[False, t == 6, False])
    sd = replay.state_dict()
    clone = PopulationReplay(3, cfg)
    clone.load_state_dict(sd)
    for agent in range(3):
        for name, arr in stored(replay, agent).items():
            np.testing.assert_array_equal(stored(clone, agent)[name], arr)
    # Pending streams continue identically in both.
    feed_clone = Feeder(clone)
    feed_clone.t = dict(feed.t)
    for f in (feed, feed_clone):
        for _ in range(5):
            f.step([0, 1, 2], [0, 1, 1], [1, 2, 3])
    for agent in range(3):
        for name, arr in stored(replay, agent).items():
            np.testing.assert_array_equal(stored(clone, agent)[name], arr)
    np.testing.assert_array_equal(clone.updates_due(), replay.updates_due())

    replay.copy(1, 0)
    assert replay.size(0) == replay.size(1)
    np.testing.assert_array_equal(stored(replay, 0)["obs"], stored(replay, 1)["obs"])
    np.testing.assert_array_equal(replay.updates_due()[0], 0)
    replay.clear(1)
    assert replay.size(1) == 0 and replay.size(0) > 0
    assert replay.steps_inserted[1] > 0  # lifetime counter kept
    # Streams 1 and 2 were playing agent 1: their pending steps are dropped; they resume
    # mid-episode (no start flag) and sequences from them stay consistent.
    for _ in range(K + 1):
        feed.step([0, 1, 2], [0, 1, 1], [1, 2, 3])
    seqs = stored(replay, 1)
    assert replay.size(1) == 2
    assert not seqs["first"].any()
    for obs in seqs["obs"][:, :, 0]:
        np.testing.assert_array_equal(np.diff(obs), 1.0)
    with pytest.raises(ValueError, match="capacity"):
        PopulationReplay(3, make_config(replay_capacity=7)).load_state_dict(sd)


def test_memory_formula():
    cfg = LearnerConfig(obs_dim=144, act_dim=8, replay_capacity=100)
    replay = PopulationReplay(2, cfg)
    expected = 100 * 11 * (4 * (144 + 8 + 3) + 2)
    assert PopulationReplay.bytes_per_agent(cfg) == expected
    assert replay.nbytes_per_agent == expected


def test_copy_of_several_agents_is_simultaneous():
    """``copy([a, b], [b, c])``: c gets b's buffer from before the call, not a's."""
    cfg = LearnerConfig(
        obs_dim=2, act_dim=1, sequence_length=2, replay_capacity=20, min_replay_size=1, batch_size=2
    )
    replay = PopulationReplay(3, cfg)
    for t in range(12):  # agent i's observations are all i; agent 2 gets half the steps
        agents = np.array([0, 1, 2]) if t % 2 == 0 else np.array([0, 1, -1])
        streams = np.array([0, 1, 2])[agents >= 0]
        agents = agents[agents >= 0]
        obs = np.repeat(agents[:, None].astype(np.float32), 2, axis=1)
        one = np.ones(len(agents), np.float32)
        replay.add(
            streams, agents, obs, obs[:, :1], one, one, one, obs, np.zeros(len(agents), bool)
        )
    sizes = replay.sizes
    replay.copy(np.array([0, 1]), np.array([1, 2]))
    assert replay.size(1) == sizes[0] and replay.size(2) == sizes[1]
    for agent, value in ((0, 0.0), (1, 0.0), (2, 1.0)):
        n = replay.size(agent)
        assert n > 0 and np.all(replay._buf["obs"][agent, :n] == value), agent
    with pytest.raises(ValueError, match="repeated"):
        replay.copy(np.array([0, 1]), np.array([2, 2]))
