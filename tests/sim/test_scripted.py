import pickle

import numpy as np
import pytest

from poem.genotype import ant_genotype
from poem.sim.arena import SumoConfig
from poem.sim.batch import MatchBatch
from poem.sim.rules import ONGOING, Frame, observation_layout, observation_size
from poem.sim.scripted import SCRIPTED, ScriptedOpponent, make_opponent

D = observation_size(8, 4)
UP_Z = dict(observation_layout(8, 4))["own/up"].start + 2  # world-z component of the torso's up


def _play(opponents, seeds, n_steps):
    """Play opponents[0] (side a) against opponents[1] (side b); per-step torso xy and up_z."""
    n = len(seeds)
    g = ant_genotype()
    mb = MatchBatch(n, SumoConfig())
    obs = mb.reset(np.arange(n), [g] * n, [g] * n, seeds)
    rng = np.random.default_rng(0)
    xy, up, outcome = [], [], np.full(n, ONGOING)
    for _ in range(n_steps):
        act = np.stack(
            [o.act(obs[:, s], mb.steps.copy(), rng) for s, o in enumerate(opponents)], axis=1
        )
        res = mb.step(act)
        obs = res.obs
        running = outcome == ONGOING
        outcome[running] = res.outcome[running]
        xy.append(Frame.torso_pose(mb.frame().qpos, mb.layout)[0][..., :2])
        up.append(obs[:, :, UP_Z].copy())
    return np.array(xy), np.array(up), outcome  # (T, N, 2, 2), (T, N, 2), (N,)


def test_standing_stays_put():
    standing = make_opponent("standing")
    xy, up, outcome = _play([standing, standing], [0, 1], 200)
    moved = np.linalg.norm(xy - xy[0], axis=-1)
    assert moved.max() < 0.05
    assert (up > 0.9).all()
    assert (outcome == ONGOING).all()


@pytest.mark.parametrize("side", [0, 1])
def test_charger_closes_distance_without_tipping(side):
    charger, standing = make_opponent("charger"), make_opponent("standing")
    opponents = [charger, standing] if side == 0 else [standing, charger]
    xy, up, outcome = _play(opponents, [11, 12, 13], 240)
    dist = np.linalg.norm(xy[:, :, 0] - xy[:, :, 1], axis=-1)  # (T, N)
    assert (np.abs(dist[0] - 2.0) < 0.25).all()
    # measured on 128 seeds: within 1.2 m after at most 191 steps, min distance <= 0.98 m
    assert (dist.min(axis=0) < 1.2).all(), dist.min(axis=0)
    assert (dist[79] < dist[0] - 0.3).all(), dist[79]  # closing after 2 s (measured >= 0.45)
    assert (up[:, :, side] > 0.5).all()  # the charger never tips
    loser = 2 if side == 0 else 1  # outcome code of the charger's loss
    assert (outcome != loser).all()


def test_charger_strength_zero_and_bounds():
    obs = np.random.default_rng(1).normal(size=(16, D)).astype(np.float32) * 3
    steps = np.arange(16)
    rng = np.random.default_rng(0)
    a = make_opponent("charger").act(obs, steps, rng)
    assert a.shape == (16, 8) and np.abs(a).max() <= 1.0 and np.abs(a).max() > 0.1
    assert not make_opponent("charger", 0.0).act(obs, steps, rng).any()
    with pytest.raises(ValueError, match="152"):
        make_opponent("charger").act(np.zeros((2, 10), np.float32), np.zeros(2), rng)


def test_charger_steers_by_the_observed_opponent():
    """Mirroring the opponent's position (x → −x) flips each hip's stride (with zero joints)."""
    layout = dict(observation_layout(8, 4))
    obs = np.zeros((2, D), np.float32)
    obs[0, layout["opponent/torso_position"]] = [2.0, 0.0, 0.0]
    obs[1, layout["opponent/torso_position"]] = [-2.0, 0.0, 0.0]
    a = make_opponent("charger").act(obs, np.zeros(2), np.random.default_rng(0))
    hips = [0, 2, 4, 6]
    assert np.abs(a[0, hips]).min() > 0.1
    np.testing.assert_allclose(a[0, hips], -a[1, hips])


def test_random_bounds_determinism_and_strength():
    obs = np.zeros((32, D), np.float32)
    steps = np.zeros(32, np.int64)
    opp = make_opponent("random")
    a = opp.act(obs, steps, np.random.default_rng(5))
    assert a.shape == (32, 8)
    assert np.abs(a).max() <= 1.0 and a.min() < -0.5 and a.max() > 0.5
    np.testing.assert_array_equal(a, opp.act(obs, steps, np.random.default_rng(5)))
    half = make_opponent("random", 0.5).act(obs, steps, np.random.default_rng(5))
    np.testing.assert_allclose(half, 0.5 * a)
    assert not make_opponent("random", 0.0).act(obs, steps, np.random.default_rng(5)).any()


def test_standing_is_zero():
    a = make_opponent("standing").act(
        np.ones((3, D), np.float32), np.arange(3), np.random.default_rng(0)
    )
    assert a.shape == (3, 8) and not a.any()


@pytest.mark.parametrize("kind", SCRIPTED)
def test_picklable(kind):
    opp = make_opponent(kind, 0.7)
    assert pickle.loads(pickle.dumps(opp)) == opp


def test_bad_kind_and_strength():
    with pytest.raises(ValueError, match="'walker'"):
        make_opponent("walker")
    for bad in (-0.1, 1.5, float("nan"), True):
        with pytest.raises(ValueError, match="strength"):
            make_opponent("charger", bad)
    assert make_opponent("random", np.float32(0.5)).strength == 0.5
    with pytest.raises(ValueError, match="frequency"):
        ScriptedOpponent("charger", frequency=0.0)


def test_charger_gait_clock_follows_the_games_control_step():
    """The charger's gait is in seconds: with a longer control step (frame_skip 10) the
    executor's and the warm start's chargers advance their clock by that step."""
    import dataclasses

    from poem.runtime.executor import SerialExecutor, StartOptions
    from poem.sim.body import PhysicsConfig

    cfg = SumoConfig(physics=dataclasses.replace(PhysicsConfig(), frame_skip=10))
    assert cfg.physics.control_dt == pytest.approx(0.05)
    ex = SerialExecutor(1, cfg)
    g = ant_genotype()
    ex.start(
        np.array([0]),
        np.array([[0, -1]]),
        [(g, g)],
        np.array([3]),
        StartOptions(scripted=np.array([SCRIPTED.index("charger")])),
    )
    assert ex.opponents[0].control_dt == pytest.approx(0.05)
    assert make_opponent("charger").control_dt == pytest.approx(0.025)
    # one step at 0.05 s is two at 0.025 s: the same gait phase, the same actions
    obs = np.zeros((1, observation_size(8, 4)))
    obs[0, observation_layout(8, 4)[10][1]] = [1.0, 0.0, 0.0]  # opponent ahead
    slow = make_opponent("charger", control_dt=0.05).act(obs, np.array([3]), None)
    fast = make_opponent("charger").act(obs, np.array([6]), None)
    np.testing.assert_allclose(slow, fast)
