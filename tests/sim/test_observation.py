"""Every named slice of the observation against a direct numpy/MuJoCo reference."""

import mujoco
import numpy as np

from poem.genotype import ant_genotype, sample_uniform
from poem.sim.arena import SumoConfig
from poem.sim.batch import MatchBatch
from poem.sim.rules import QACC_SCALE, observation_layout, observe


def _reference(frame, k, layout, model, arena, half_size, steps, max_steps):
    """The observations (2, D) of match k, slice by slice, from the definitions."""
    data = mujoco.MjData(model)
    data.qpos[:] = frame.qpos[k]
    mujoco.mj_kinematics(model, data)  # the current torso poses, independently of the rules
    torso = list(layout.torso)
    r_now = data.xmat[torso].reshape(2, 3, 3)
    p_now = data.xpos[torso]
    r_then = frame.xmat[k, torso].reshape(2, 3, 3)  # the body points' time
    p_then = frame.xpos[k, torso]
    corners = arena.corners()
    corners[:, :2] *= half_size / arena.half_size
    out = []
    for s in range(2):
        o = 1 - s
        lin = [frame.qvel[k, layout.free_qvel[x] : layout.free_qvel[x] + 3] for x in (s, o)]

        def here(v, s=s):  # a world vector in the observer's current torso frame
            return r_now[s].T @ v

        def body_points(points, s=s):
            return ((points - p_then[s]) @ r_then[s]).ravel()

        def joints(x):
            q = frame.qacc[k, layout.hinge_qvel[x]] * QACC_SCALE
            return [
                frame.qpos[k, layout.hinge_qpos[x]],
                frame.qvel[k, layout.hinge_qvel[x]],
                np.clip(q, -10, 10),
            ]

        tips = [frame.site_xpos[k, layout.tips[x]] for x in (s, o)]
        anchors = [frame.xanchor[k, layout.hinge_ids[x]] for x in (s, o)]
        av = layout.free_qvel[s] + 3
        parts = {
            "own/torso_height": [p_now[s, 2] - arena.height],
            "own/up": here(np.array([0.0, 0.0, 1.0])),
            "own/linear_velocity": here(lin[0]),
            "own/angular_velocity": frame.qvel[k, av : av + 3],
            "own/joint_angles": joints(s)[0],
            "own/joint_velocities": joints(s)[1],
            "own/joint_accelerations": joints(s)[2],
            "own/end_effectors": body_points(tips[0]),
            "own/joint_positions": body_points(anchors[0]),
            "own/corners": np.concatenate([here(c - p_now[s]) for c in corners]),
            "opponent/torso_position": here(p_now[o] - p_now[s]),
            "opponent/linear_velocity": here(lin[1] - lin[0]),
            "opponent/up": here(r_now[o][:, 2]),
            "opponent/joint_angles": joints(o)[0],
            "opponent/joint_velocities": joints(o)[1],
            "opponent/joint_accelerations": joints(o)[2],
            "opponent/end_effectors": body_points(tips[1]),
            "opponent/joint_positions": body_points(anchors[1]),
            "time_left": [1.0 - steps / max_steps],
        }
        out.append(parts)
    return out


def test_every_observation_slice_matches_its_definition():
    cfg = SumoConfig()
    g = ant_genotype()
    rng = np.random.default_rng(3)
    n = 3
    mb = MatchBatch(n, cfg)
    mb.reset(
        np.arange(n),
        [sample_uniform(g, rng) for _ in range(n)],
        [sample_uniform(g, rng) for _ in range(n)],
        [1, 2, 3],
    )
    for _ in range(20):
        mb.step(rng.uniform(-1, 1, (n, 2, 8)))
    frame = mb.frame()
    frame = frame._replace(qacc=frame.qacc * 50.0)  # some beyond the observation's clip
    assert (np.abs(frame.qacc[:, mb.layout.hinge_qvel]) * QACC_SCALE > 10).any()
    half = np.array([cfg.arena.half_size, 0.8 * cfg.arena.half_size, 0.6 * cfg.arena.half_size])
    obs = observe(frame, mb.layout, cfg.arena, mb.steps, cfg.max_steps, half)
    names = observation_layout(mb.layout.n_joints, mb.layout.n_tips)
    assert obs.dtype == np.float32 and obs.shape == (n, 2, names[-1][1].stop)
    for k in range(n):
        ref = _reference(
            frame, k, mb.layout, mb.models[k], cfg.arena, half[k], mb.steps[k], cfg.max_steps
        )
        for s in range(2):
            for name, sl in names:
                want = np.concatenate([np.ravel(x) for x in ref[s][name]])
                np.testing.assert_allclose(
                    obs[k, s, sl],
                    want.astype(np.float32),
                    rtol=1e-6,
                    atol=1e-6,
                    err_msg=f"match {k} side {s}: {name}",
                )


def test_observations_do_not_depend_on_the_batch_size_or_row():
    """A match's observation row is the same, bit for bit, observed alone or among others."""
    g = ant_genotype()
    rng = np.random.default_rng(4)
    n = 5
    mb = MatchBatch(n, SumoConfig())
    mb.reset(
        np.arange(n),
        [sample_uniform(g, rng) for _ in range(n)],
        [sample_uniform(g, rng) for _ in range(n)],
        np.arange(n),
    )
    for _ in range(10):
        mb.step(rng.uniform(-1, 1, (n, 2, 8)))
    frame = mb.frame()
    whole = observe(frame, mb.layout, mb.config.arena, mb.steps, mb.config.max_steps)
    for k in range(n):
        one = observe(
            frame.map(lambda x, k=k: x[[k]]),
            mb.layout,
            mb.config.arena,
            mb.steps[[k]],
            mb.config.max_steps,
        )
        assert np.array_equal(one[0], whole[k])
