import mujoco
import numpy as np
import pytest

from poem.genotype import ant_genotype, sample_uniform
from poem.sim import rules
from poem.sim.arena import ArenaConfig, RewardConfig, SumoConfig, build_match
from poem.sim.batch import MatchBatch
from poem.sim.env import SumoEnv


def _status(xy, out=(False, False), tipped=(False, False), vel=None, up=(1.0, 1.0)):
    xy = np.asarray(xy, float).reshape(1, 2, 2)
    vel = np.zeros((1, 2, 2)) if vel is None else np.asarray(vel, float).reshape(1, 2, 2)
    return rules.Status(np.array([out]), np.array([tipped]), xy, vel, np.array([up], float))


@pytest.mark.parametrize(
    "out, tipped, steps, expect",
    [
        ((False, False), (False, False), 10, (rules.ONGOING, rules.NONE)),
        ((False, True), (False, False), 10, (rules.A_WINS, rules.PUSHED_OFF)),
        ((False, False), (True, False), 10, (rules.B_WINS, rules.TIPPED_OVER)),
        ((True, True), (False, False), 10, (rules.DRAW, rules.DOUBLE)),
        ((True, False), (False, True), 10, (rules.DRAW, rules.DOUBLE)),
        ((False, False), (False, False), 500, (rules.DRAW, rules.TIMEOUT)),
        ((False, True), (False, False), 500, (rules.A_WINS, rules.PUSHED_OFF)),
    ],
)
def test_outcomes(out, tipped, steps, expect):
    st = _status([[0, 0], [1, 0]], out, tipped)
    res, why = rules.outcome(st, np.array([steps]), 500, np.array([False]))
    assert (res[0], why[0]) == expect


def test_unstable_is_a_draw_whatever_else():
    st = _status([[0, 0], [1, 0]], (False, True))
    res, why = rules.outcome(st, np.array([3]), 500, np.array([True]))
    assert (res[0], why[0]) == (rules.DRAW, rules.UNSTABLE)


def test_reward_terms_signs_and_magnitudes():
    cfg = RewardConfig(win=100, approach=2.0, velocity_toward=1.0, push_out=3.0)
    prev = _status([[0, 0], [2, 0]])
    # a moved 0.5 towards b at 1 m/s; b was pushed 0.5 towards the edge (x 2.0 → 2.0?)
    now = _status([[0.5, 0], [2.1, 0]], vel=[[1.0, 0], [0, 0]])
    total, terms = rules.rewards(prev, now, np.array([rules.ONGOING]), cfg, 0.025)
    assert terms["approach"][0] == pytest.approx([2.0 * 0.4, 2.0 * 0.4])
    assert terms["velocity_toward"][0] == pytest.approx([1.0 * 0.025, 0.0])
    # a pushed b 0.1 farther from the centre; b's opponent a moved 0.5 from the centre
    assert terms["push_out"][0] == pytest.approx([3.0 * 0.1, 3.0 * 0.5])
    assert terms["game"][0].tolist() == [0.0, 0.0]
    assert total[0] == pytest.approx(sum(t[0] for t in terms.values()))
    _, terms = rules.rewards(prev, now, np.array([rules.B_WINS]), cfg, 0.025)
    assert terms["game"][0].tolist() == [-100.0, 100.0]
    _, terms = rules.rewards(prev, now, np.array([rules.DRAW]), cfg, 0.025)
    assert terms["game"][0].tolist() == [0.0, 0.0]


def test_draw_penalty_costs_both_sides_at_a_timeout_or_double_loss_only():
    cfg = RewardConfig(draw=50.0)
    prev, now = _status([[0, 0], [2, 0]]), _status([[0, 0], [2, 0]])
    cases = [
        (rules.DRAW, rules.TIMEOUT, -50.0),
        (rules.DRAW, rules.DOUBLE, -50.0),
        (rules.DRAW, rules.UNSTABLE, 0.0),
        (rules.ONGOING, rules.NONE, 0.0),
        (rules.A_WINS, rules.PUSHED_OFF, 0.0),
        (rules.B_WINS, rules.TIPPED_OVER, 0.0),
    ]
    for res, why, expected in cases:
        total, terms = rules.rewards(prev, now, np.array([res]), cfg, 0.025, why=np.array([why]))
        assert terms["draw"][0].tolist() == [expected, expected], (res, why)
        assert total[0] == pytest.approx(sum(t[0] for t in terms.values()))
        if res == rules.DRAW:
            assert terms["game"][0].tolist() == [0.0, 0.0]  # a draw stays a draw
        _, terms = rules.rewards(
            prev, now, np.array([res]), RewardConfig(), 0.025, why=np.array([why])
        )
        assert not terms["draw"].any()  # weight 0 by default


def test_start_poses_opposite_and_facing():
    rng = np.random.default_rng(0)
    arena = ArenaConfig(start_position_noise=0.0, start_yaw_noise=0.0)
    for _ in range(20):
        s = rules.sample_start(rng, arena, 8)
        assert np.linalg.norm(s.xy[0] - s.xy[1]) == pytest.approx(arena.start_distance)
        assert np.allclose(s.xy[0], -s.xy[1])
        for i in range(2):
            facing = np.array([np.cos(s.yaw[i]), np.sin(s.yaw[i])])
            to_opp = (s.xy[1 - i] - s.xy[i]) / arena.start_distance
            assert facing @ to_opp == pytest.approx(1.0)


def test_observation_layout_fixed_size_for_any_ant():
    layout = rules.observation_layout(8, 4)
    assert layout[-1][1].stop == 152 == rules.observation_size(8, 4)
    names = [n for n, _ in layout]
    assert "own/corners" in names and "opponent/torso_position" in names
    g = ant_genotype()
    rng = np.random.default_rng(0)
    env = SumoEnv((sample_uniform(g, rng), sample_uniform(g, rng)))
    obs, _ = env.reset(seed=0)
    assert obs["player_0"].shape == (152,)


def test_observations_are_egocentric():
    env = SumoEnv(
        config=SumoConfig(
            arena=ArenaConfig(start_position_noise=0, start_yaw_noise=0, start_joint_noise=0)
        )
    )
    obs, _ = env.reset(seed=3)
    sl = dict(env.observation_layout)
    for me in ("player_0", "player_1"):
        o = obs[me]
        opp = o[sl["opponent/torso_position"]]
        # the opponent is straight ahead (+x) at the start distance, both upright
        assert opp[0] == pytest.approx(2.0, abs=1e-4) and abs(opp[1]) < 1e-4
        assert o[sl["own/up"]] == pytest.approx([0, 0, 1], abs=1e-6)
    # the same scene seen from both sides is the same (symmetric start)
    a, b = obs["player_0"], obs["player_1"]
    assert np.allclose(a[sl["own/joint_positions"]], b[sl["own/joint_positions"]], atol=1e-5)


def test_the_platform_is_a_square_and_out_counts_the_chebyshev_distance():
    cfg = SumoConfig(arena=ArenaConfig(half_size=2.0))
    m, layout = build_match(ant_genotype(), ant_genotype(), cfg)
    assert m.geom("platform").type == mujoco.mjtGeom.mjGEOM_BOX
    # the limit is 1.8: (1.3, 1.3) is 1.84 m from the centre but inside; (1.85, 0) is out
    for xy, out in (((1.3, 1.3), False), ((1.85, 0.0), True)):
        qpos = m.qpos0.copy()
        qpos[layout.free_qpos[0] : layout.free_qpos[0] + 2] = xy
        zeros = np.zeros((1, 1, 3))
        frame = rules.Frame(
            qpos[None],
            np.zeros((1, m.nv)),
            np.zeros((1, m.nv)),
            zeros,
            np.zeros((1, 1, 9)),
            zeros,
            zeros,
        )
        assert rules.status(frame, layout, cfg).out[0].tolist() == [out, False]
    # push_out measures the opponent's distance from the centre in the same metric
    _, terms = rules.rewards(
        _status([[0, 0], [1.0, 0]]),
        _status([[0, 0], [0.9, 0.9]]),
        np.array([rules.ONGOING]),
        RewardConfig(approach=0.0, push_out=1.0),
        0.025,
    )
    assert terms["push_out"][0, 0] == pytest.approx(-0.1)


def test_bad_arena_config():
    with pytest.raises(ValueError, match="start_distance"):
        ArenaConfig(start_distance=10.0)


def test_pushing_off_ends_the_match_with_a_winner():
    """Teleport body b beyond the edge: the next step is a win for a by PUSHED_OFF."""
    mb = MatchBatch(1)
    g = ant_genotype()
    mb.reset([0], [g], [g], [0])
    q = mb._qpos
    adr = mb.layout.free_qpos[1]
    q[0, adr : adr + 2] = [2.25, 0.0]
    res = mb.step(np.zeros((1, 2, 8)))
    assert res.outcome[0] == rules.A_WINS and res.reason[0] == rules.PUSHED_OFF
    assert res.terminated[0] and not res.truncated[0]
    assert res.reward[0, 0] > 99 and res.reward[0, 1] < -99


def test_time_limit_truncates_as_draw():
    mb = MatchBatch(2, SumoConfig(max_steps=5))
    g = ant_genotype()
    mb.reset([0, 1], [g, g], [g, g], [0, 1])
    for _t in range(5):
        res = mb.step(np.zeros((2, 2, 8)))
    assert np.all(res.truncated) and not np.any(res.terminated)
    assert np.all(res.outcome == rules.DRAW) and np.all(res.reason == rules.TIMEOUT)
    assert not mb.active.any()
