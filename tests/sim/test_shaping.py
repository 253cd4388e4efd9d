"""Shaping terms in hand-set physics states, and schedules at given frames."""

import math

import mujoco
import numpy as np
import pytest

from poem.genotype import ant_genotype
from poem.sim import rules
from poem.sim.arena import (
    SHAPING_TERMS,
    RewardConfig,
    ShapingSchedules,
    SumoConfig,
    build_match,
    shaping_weights,
)
from poem.sim.schedule import Schedule


def _state(config: SumoConfig, xy, yaw=(0.0, math.pi), tilt=(0.0, 0.0), vel=None):
    """Status of a match model placed by hand: torso positions, headings, roll tilts."""
    model, layout = build_match(ant_genotype(), ant_genotype(), config)
    data = mujoco.MjData(model)
    for s in range(2):
        a = layout.free_qpos[s]
        data.qpos[a : a + 2] = xy[s]
        q = np.zeros(4)
        mujoco.mju_euler2Quat(q, np.array([tilt[s], 0.0, yaw[s]]), "XYZ")
        data.qpos[a + 3 : a + 7] = q
        if vel is not None:
            data.qvel[layout.free_qvel[s] : layout.free_qvel[s] + 2] = vel[s]
    mujoco.mj_forward(model, data)
    frame = rules.Frame(
        data.qpos[None].copy(),
        data.qvel[None].copy(),
        data.qacc[None].copy(),
        data.xpos[None].copy(),
        data.xmat[None].copy(),
        data.xanchor[None].copy(),
        data.site_xpos[None].copy(),
    )
    return rules.status(frame, layout, config)


def _terms(config, prev, now):
    _, terms = rules.rewards(
        prev,
        now,
        np.array([rules.ONGOING]),
        config.rewards,
        config.physics.control_dt,
    )
    return {k: v[0] for k, v in terms.items()}


def test_status_up_is_the_torso_up_axis_z_component():
    cfg = SumoConfig()
    st = _state(cfg, [[-1, 0], [1, 0]], tilt=(0.0, math.radians(60)))
    assert st.up[0] == pytest.approx([1.0, 0.5], abs=1e-9)
    # upside down: negative, and the rules call it tipped over
    st = _state(cfg, [[-1, 0], [1, 0]], tilt=(math.pi, 0.0))
    assert st.up[0, 0] == pytest.approx(-1.0)
    assert st.tipped[0].tolist() == [True, False]


def test_velocity_and_push_terms_in_physics_states():
    cfg = SumoConfig(rewards=RewardConfig(approach=1.0, velocity_toward=4.0, push_out=10.0))
    prev = _state(cfg, [[-1.0, 0], [1.0, 0]])
    # a ran at 2 m/s towards b (+x) and b was shoved 0.2 m towards the +x edge; a moved 0.1
    now = _state(cfg, [[-0.9, 0], [1.2, 0]], vel=[[2.0, 0.0], [1.0, 0.0]])
    t = _terms(cfg, prev, now)
    assert t["approach"] == pytest.approx([-0.1, -0.1])  # they ended 0.1 m farther apart
    assert t["velocity_toward"] == pytest.approx([4.0 * 2.0 * cfg.physics.control_dt, 0.0])
    assert t["push_out"] == pytest.approx([10.0 * 0.2, 10.0 * -0.1])


def test_reach_stops_approach_and_velocity_within_it():
    cfg = SumoConfig(rewards=RewardConfig(approach=1.0, velocity_toward=4.0, reach=0.9))
    dt = cfg.physics.control_dt
    # from 1.2 m to 0.6 m apart: only the 0.3 m down to the reach pays
    prev = _state(cfg, [[-0.6, 0], [0.6, 0]])
    now = _state(cfg, [[-0.3, 0], [0.3, 0]], vel=[[2.0, 0.0], [-2.0, 0.0]])
    t = _terms(cfg, prev, now)
    assert t["approach"] == pytest.approx([0.3, 0.3])
    assert t["velocity_toward"] == pytest.approx([0.0, 0.0])  # within the reach: nothing
    # within the reach, closing further or backing off to it earns and costs nothing
    inside = _state(cfg, [[-0.2, 0], [0.2, 0]])
    assert _terms(cfg, now, inside)["approach"] == pytest.approx([0.0, 0.0])
    back = _state(cfg, [[-0.45, 0], [0.45, 0]])
    assert _terms(cfg, inside, back)["approach"] == pytest.approx([0.0, 0.0])
    # outside it, both terms are those without a reach
    far = _state(cfg, [[-1.0, 0], [1.0, 0]])
    near = _state(cfg, [[-0.5, 0], [1.0, 0]], vel=[[2.0, 0.0], [0.0, 0.0]])
    t = _terms(cfg, far, near)
    assert t["approach"] == pytest.approx([0.5, 0.5])
    assert t["velocity_toward"] == pytest.approx([4.0 * 2.0 * dt, 0.0])
    # reach 0 (the default) pays down to contact: the same steps within 0.9 m
    base = SumoConfig(rewards=RewardConfig(approach=1.0, velocity_toward=4.0))
    t = _terms(base, prev, now)
    assert t["approach"] == pytest.approx([0.6, 0.6])
    assert t["velocity_toward"] == pytest.approx([4.0 * 2.0 * dt, 4.0 * 2.0 * dt])
    assert _terms(base, now, inside)["approach"] == pytest.approx([0.2, 0.2])
    with pytest.raises(ValueError, match="reach"):
        RewardConfig(reach=-0.1)


def test_weights_override_scales_each_term():
    cfg = SumoConfig(rewards=RewardConfig(approach=1.0, push_out=1.0))
    prev = _state(cfg, [[-1.0, 0], [1.0, 0]])
    now = _state(cfg, [[-0.9, 0], [1.2, 0]])  # 0.1 m farther apart; a 0.9 m from the centre
    w = np.zeros((1, 2, len(SHAPING_TERMS)))
    w[0, 0, SHAPING_TERMS.index("approach")] = 3.0
    w[0, 1, SHAPING_TERMS.index("push_out")] = 0.25
    _, terms = rules.rewards(prev, now, np.array([rules.ONGOING]), cfg.rewards, 0.025, w)
    assert terms["approach"][0] == pytest.approx([-0.3, 0.0])
    assert terms["push_out"][0] == pytest.approx([0.0, -0.025])


def test_schedules_give_their_values_at_given_frames():
    assert Schedule().value(123_456) == pytest.approx(1.0)
    lin = Schedule("linear", end=0.0, end_frames=200)
    assert lin.value(np.array([0, 100, 150, 200, 10_000])).tolist() == pytest.approx(
        [1.0, 0.5, 0.25, 0.0, 0.0]
    )
    floor = Schedule("linear", end=0.25, end_frames=1000)
    assert floor.value(500) == pytest.approx(0.625)
    assert floor.value(5000) == pytest.approx(0.25)


def test_shaping_weights_multiply_weight_and_schedule_per_agent():
    cfg = RewardConfig(
        approach=2.0,
        velocity_toward=4.0,
        schedules=ShapingSchedules(velocity_toward=Schedule("linear", end=0.0, end_frames=1000)),
    )
    w = shaping_weights(cfg, np.array([0, 500, 2000]))
    assert w.shape == (3, len(SHAPING_TERMS))
    i, j = SHAPING_TERMS.index("approach"), SHAPING_TERMS.index("velocity_toward")
    assert w[:, i].tolist() == [2.0, 2.0, 2.0]
    assert w[:, j].tolist() == pytest.approx([4.0, 2.0, 0.0])


@pytest.mark.parametrize(
    "kwargs, word",
    [
        ({"kind": "cosine"}, "kind"),
        ({"kind": "linear", "end_frames": 0}, "end_frames"),
        ({"end": float("nan")}, "end"),
    ],
)
def test_bad_schedules_are_named(kwargs, word):
    with pytest.raises(ValueError, match=word):
        Schedule(**kwargs)


def test_bad_reward_config_is_named():
    with pytest.raises(ValueError, match="push_out"):
        RewardConfig(push_out=float("inf"))
    with pytest.raises(ValueError, match="win"):
        RewardConfig(win=float("nan"))
