import math

import mujoco
import numpy as np
import pytest

from poem.genotype import ant_genotype, bug_genotype, sample_uniform
from poem.sim.arena import SumoConfig, build_match
from poem.sim.body import PhysicsConfig, body_model, body_summary, expand


def _forward(model):
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return data


def test_ant_expresses_four_legs_eight_hinges():
    m = body_model(ant_genotype())
    assert m.njnt == 1 + 8 and m.nu == 8 and m.nsite == 4
    assert all(m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE for j in range(1, m.njnt))


def test_legs_on_the_diagonals_and_knees_bend_down():
    m = body_model(ant_genotype())
    d = _forward(m)
    torso = d.xpos[m.body("torso").id]
    angles = []
    for hip in ("front_hip", "front_hip_m", "rear_hip", "rear_hip_m"):
        b = m.body(hip).id
        axis = d.xmat[b].reshape(3, 3)[:, 2]  # long axis of the upper leg
        assert abs(axis[2]) < 1e-9  # horizontal
        angles.append(math.atan2(axis[1], axis[0]))
        # yaw hip: the hinge axis is vertical
        assert np.allclose(np.abs(d.xaxis[m.joint(hip).id]), [0, 0, 1], atol=1e-9)
        knee = m.body(hip + ".knee").id
        lower = d.xmat[knee].reshape(3, 3)[:, 2]
        # 45° downwards, in the vertical plane of the upper leg
        assert lower[2] == pytest.approx(-math.sqrt(0.5), abs=1e-9)
        assert np.allclose(lower[:2] / np.linalg.norm(lower[:2]), axis[:2], atol=1e-9)
        # knee hinge: horizontal and perpendicular to the leg
        kaxis = d.xaxis[m.joint(hip + ".knee").id]
        assert abs(kaxis[2]) < 1e-9 and abs(kaxis @ axis) < 1e-9
        # the upper leg starts on the torso's surface, at the equator
        assert np.linalg.norm(d.xpos[b] - torso) == pytest.approx(0.2)
        assert d.xpos[b][2] == pytest.approx(torso[2])
    expected = sorted([3 * math.pi / 4, -3 * math.pi / 4, math.pi / 4, -math.pi / 4])
    assert sorted(angles) == pytest.approx(expected)


def test_left_right_symmetry():
    m = body_model(ant_genotype())
    d = _forward(m)
    mirror = np.array([1, -1, 1])
    for name in ("front_hip", "rear_hip", "front_hip.knee", "rear_hip.knee"):
        mname = name.replace("_hip", "_hip_m")
        assert np.allclose(d.xpos[m.body(name).id] * mirror, d.xpos[m.body(mname).id])
    tips = {m.site(i).name: d.site_xpos[i] for i in range(m.nsite)}
    assert np.allclose(tips["front_hip.knee.tip"] * mirror, tips["front_hip_m.knee.tip"])


def test_total_mass_and_joint_ranges_follow_genotype():
    g = ant_genotype()
    phys = PhysicsConfig()
    m = body_model(g, phys)
    r, ul, ll = 0.2, (0.08, 0.28), (0.08, 0.56)
    vol = 4 / 3 * math.pi * r**3
    for rad, length in (ul, ll):
        vol += 4 * (math.pi * rad**2 * length + 4 / 3 * math.pi * rad**3)
    assert m.body_subtreemass[1] == pytest.approx(phys.density * vol, rel=1e-6)
    for j in range(1, m.njnt):
        limit = 0.35 if m.joint(j).name.endswith("knee") else 0.52
        assert m.jnt_range[j] == pytest.approx([-limit, limit])
    s = body_summary(g)
    assert 1.4 < s["mass"] < 1.7 and s["width"] > s["height"] > 0


def _model_signature(m):
    return np.concatenate([m.body_pos.ravel(), m.body_quat.ravel(), m.geom_size.ravel(),
                           m.jnt_range.ravel(), m.body_mass.ravel(), m.site_pos.ravel()])


def test_every_live_parameter_changes_the_compiled_model():
    g = ant_genotype()
    base = _model_signature(body_model(g))
    v = g.to_vector()
    for i, name in enumerate(g.parameter_names):
        if v[i] == 0.0:
            continue  # bounds [0, 0]: fixed by design (paper's multiplicative mutation)
        w = v.copy()
        w[i] *= 1.03
        sig = _model_signature(body_model(g.from_vector(w)))
        assert not np.allclose(sig, base), f"{name} does not change the body"


def _settle(model, steps, ctrl=None, rng=None):
    d = mujoco.MjData(model)
    mujoco.mj_forward(model, d)
    for _ in range(steps):
        if rng is not None:
            d.ctrl[:] = rng.uniform(-1, 1, model.nu)
        mujoco.mj_step(model, d)
    return d


def test_ant_stands_on_the_platform_under_zero_action_for_5s():
    cfg = SumoConfig()
    m, layout = build_match(ant_genotype(), ant_genotype(), cfg)
    d = mujoco.MjData(m)
    mujoco.mj_resetData(m, d)
    # move b away so a stands alone in the middle
    d.qpos[layout.free_qpos[1]] = 10.0
    mujoco.mj_forward(m, d)
    for _ in range(int(5.0 / cfg.physics.timestep)):
        mujoco.mj_step(m, d)
    torso = layout.torso[0]
    up = d.xmat[torso].reshape(3, 3)[2, 2]
    assert up > 0.99
    assert d.xpos[torso][2] > cfg.arena.height + 0.3
    assert np.linalg.norm(d.xpos[torso][:2]) < 0.05


def test_ant_moves_under_random_actions():
    m = body_model(ant_genotype())
    d = _settle(m, 600, rng=np.random.default_rng(0))
    assert np.linalg.norm(d.qpos[:2]) > 0.1 or abs(d.qvel[:3]).max() > 0.05
    assert np.all(np.isfinite(d.qpos))


def test_six_legged_bug_from_another_graph_simulates():
    g = bug_genotype()
    parts = expand(g)
    assert len(parts) == 1 + 6 * 2
    m = body_model(g)
    assert m.nu == 12 and m.nsite == 6
    d = _settle(m, 400)
    assert d.xmat[1].reshape(3, 3)[2, 2] > 0.95  # stands
    d = _settle(m, 400, rng=np.random.default_rng(1))
    assert np.all(np.isfinite(d.qpos))
    # a bug-vs-bug sumo match runs too
    mm, layout = build_match(g, g)
    assert layout.n_joints == 12 and layout.n_tips == 6


def test_sampled_bodies_compile_with_the_same_layout():
    g = ant_genotype()
    rng = np.random.default_rng(0)
    m0, _ = build_match(g, g)
    for _ in range(3):
        m, _ = build_match(sample_uniform(g, rng), sample_uniform(g, rng))
        assert (m.nq, m.nv, m.nbody, m.ngeom, m.nu) == (m0.nq, m0.nv, m0.nbody, m0.ngeom, m0.nu)
