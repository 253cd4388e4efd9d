"""A Frame's timing: torsos exact (from qpos), the other derived fields one substep old."""

import mujoco
import numpy as np

from poem.genotype import ant_genotype, sample_uniform
from poem.sim.arena import SumoConfig, default_match
from poem.sim.batch import MatchBatch
from poem.sim.rules import Frame


def test_torso_pose_is_mujocos_kinematics_and_independent_of_n():
    model, layout = default_match()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    qpos = np.tile(model.qpos0, (40, 1))
    for a in layout.free_qpos:
        qpos[:, a : a + 3] = rng.normal(size=(40, 3))
        qpos[:, a + 3 : a + 7] = rng.normal(size=(40, 4))  # not unit: MuJoCo normalises
    pos, rot = Frame.torso_pose(qpos, layout)
    torso = list(layout.torso)
    for i in range(40):
        data.qpos[:] = qpos[i]
        mujoco.mj_kinematics(model, data)
        assert np.array_equal(pos[i], data.xpos[torso])  # the torso's frame is its free joint's
        np.testing.assert_allclose(rot[i], data.xmat[torso], rtol=0, atol=1e-12)
        one_pos, one_rot = Frame.torso_pose(qpos[i : i + 1], layout)
        assert np.array_equal(one_rot[0], rot[i]) and np.array_equal(one_pos[0], pos[i])
    zero_pos, zero_rot = Frame.torso_pose(np.zeros((1, model.nq)), layout)
    assert np.all(zero_rot == 0)  # a zeroed (blown-up) frame: no NaN, no warning


def test_batch_frame_torsos_are_current_after_a_step():
    """After a control step (no forward stage), the torso poses the rules take from qpos equal
    a full forward of the new state; MuJoCo's derived fields (torso rows and end effectors) are
    not recomputed (one physics timestep old)."""
    g = ant_genotype()
    rng = np.random.default_rng(1)
    bodies = [(sample_uniform(g, rng), sample_uniform(g, rng)) for _ in range(2)]
    mb = MatchBatch(2, SumoConfig())
    mb.reset(np.arange(2), [b[0] for b in bodies], [b[1] for b in bodies], [5, 6])
    for _ in range(3):
        mb.step(rng.uniform(-1, 1, (2, 2, 8)))
    frame = mb.frame()
    pos, rot = Frame.torso_pose(frame.qpos, mb.layout)
    torso = list(mb.layout.torso)
    moved = stale = 0.0
    for k in range(2):
        data = mujoco.MjData(mb.models[k])
        data.qpos[:], data.qvel[:] = frame.qpos[k], frame.qvel[k]
        mujoco.mj_forward(mb.models[k], data)
        np.testing.assert_array_equal(pos[k], data.xpos[torso])
        np.testing.assert_allclose(rot[k], data.xmat[torso], rtol=0, atol=1e-12)
        moved += float(np.abs(frame.site_xpos[k] - data.site_xpos).max())
        stale += float(np.abs(frame.xpos[k, torso] - data.xpos[torso]).max())
    assert moved > 0.0 and stale > 0.0  # derived fields: from the start of the last substep


def test_body_points_are_observed_in_the_torso_frame_of_their_time():
    """The hips are rigid on the torso: their egocentric positions stay what they were at the
    reset over a whole match of random actions (against the current torso pose instead of the
    pose at the body points' time they wobbled by up to 1.5 cm)."""
    from poem.sim.env import SumoEnv
    from poem.sim.rules import observation_layout

    env = SumoEnv()
    obs, _ = env.reset(seed=0)
    sl = dict(env.observation_layout)["own/joint_positions"]
    hips = [i for i, name in enumerate(env.layout.bodies[0].joints) if "knee" not in name]
    assert len(hips) == 4
    ref = {a: obs[a][sl].reshape(-1, 3)[hips] for a in obs}
    rng = np.random.default_rng(0)
    steps = 0
    while env.agents and steps < 120:
        obs, *_ = env.step({a: rng.uniform(-1, 1, 8) for a in env.agents})
        steps += 1
        for a in env.agents:
            np.testing.assert_allclose(obs[a][sl].reshape(-1, 3)[hips], ref[a], atol=1e-6)
    assert steps >= 20
    # the opponent's joint accelerations are its own, seen from the other side
    lay = dict(observation_layout(8, 4))
    mb = MatchBatch(1, SumoConfig())
    g = ant_genotype()
    mb.reset([0], [g], [g], [1])
    o = mb.step(rng.uniform(-1, 1, (1, 2, 8))).obs[0]
    assert np.any(o[0, lay["own/joint_accelerations"]] != 0)
    for me, other in ((0, 1), (1, 0)):
        np.testing.assert_array_equal(
            o[me, lay["opponent/joint_accelerations"]], o[other, lay["own/joint_accelerations"]]
        )
