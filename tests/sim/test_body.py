import math

import mujoco
import numpy as np
import pytest

from poem.genotype import ant_genotype, bug_genotype, sample_uniform
from poem.genotype.schema import Edge, Genotype, Node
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
    return np.concatenate(
        [
            m.body_pos.ravel(),
            m.body_quat.ravel(),
            m.geom_size.ravel(),
            m.jnt_range.ravel(),
            m.body_mass.ravel(),
            m.site_pos.ravel(),
        ]
    )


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


def _nested_reflection_genotype(reflections=(True, False, True)):
    """Four levels, reflections where given (default the first and the third), no angle at a
    symmetric value."""
    nodes = (
        Node("torso", "sphere", radius=0.25),
        Node("thigh", "capsule", radius=0.06, length=0.2, joint_limit=0.5),
        Node("shin", "capsule", radius=0.05, length=0.3, joint_limit=0.4),
        Node("toe", "capsule", radius=0.04, length=0.1, joint_limit=0.3),
    )
    edges = (
        Edge("hip", "torso", "thigh", 1.4, 0.2, 1.7, 1.0, 0.45, 2.2, reflections[0]),
        Edge("knee", "thigh", "shin", 0.7, 0.3, -0.4, 0.9, 0.9, -1.3, reflections[1]),
        Edge("ankle", "shin", "toe", 0.5, -0.6, 0.8, 1.1, 0.8, 0.9, reflections[2]),
    )
    return Genotype.create(nodes, edges)


def _world_parts(m, d):
    """name → (body position, capsule axis or None) of every body but the world."""
    out = {}
    for b in range(1, m.nbody):
        g = m.body_geomadr[b]
        axis = d.geom_xmat[g].reshape(3, 3)[:, 2] if m.geom_type[g] == 3 else None
        out[m.body(b).name] = (d.xpos[b].copy(), None if axis is None else axis.copy())
    return out


@pytest.mark.parametrize("which", ["ant", "bug", "nested"])
def test_a_reflected_edge_mirrors_its_whole_subtree(which):
    """Every part below a reflected edge of the torso is the mirror image (y → −y) of its
    counterpart, for bodies away from the body-fixed values too (poem ≤ 0.2 twisted them)."""
    rng = np.random.default_rng(3)
    if which == "nested":
        genotypes = [_nested_reflection_genotype()]
    else:
        base = ant_genotype() if which == "ant" else bug_genotype()
        genotypes = [sample_uniform(base, rng) for _ in range(5)]
    mirror = np.array([1.0, -1.0, 1.0])
    for g in genotypes:
        m = body_model(g, floor=False)
        d = _forward(m)
        parts = _world_parts(m, d)
        torso = parts["torso"][0]
        pairs = 0
        for name, (pos, axis) in parts.items():
            top, _, rest = name.partition(".")
            if not top.endswith("_m"):
                continue
            orig = top[:-2] + ("." + rest if rest else "")
            opos, oaxis = parts[orig]
            assert np.allclose((opos - torso) * mirror, pos - torso, atol=1e-12), name
            if axis is not None:
                assert np.allclose(oaxis * mirror, axis, atol=1e-12), name
            pairs += 1
        assert pairs == (len(parts) - 1) // 2
        sites = {m.site(i).name: d.site_xpos[i] - torso for i in range(m.nsite)}
        for s, x in sites.items():
            top, _, rest = s.partition(".")
            if top.endswith("_m"):
                assert np.allclose(sites[top[:-2] + "." + rest] * mirror, x, atol=1e-12), s


def test_mirrored_joints_move_as_documented():
    """Below a reflected edge a hinge moves as the mirror image of its original under the same
    action (knees bend down together); the reflected edge's own hinge (a hip) turns the same way
    around the world z axis, so the mirror image of its motion takes the opposite action."""
    g = sample_uniform(ant_genotype(), np.random.default_rng(5))
    m = body_model(g, floor=False)
    mirror = np.array([1.0, -1.0, 1.0])

    def tips(q):
        d = mujoco.MjData(m)
        d.qpos[7:] = q
        mujoco.mj_kinematics(m, d)
        return {m.site(i).name: d.site_xpos[i] - d.xpos[1] for i in range(m.nsite)}

    names = [m.joint(j).name for j in range(1, m.njnt)]
    rest = tips(np.zeros(m.nq - 7))
    for leg in ("front_hip", "rear_hip"):
        for joint, sign in ((leg + ".knee", 1.0), (leg, -1.0)):
            q = np.zeros(m.nq - 7)
            q[names.index(joint)] = 0.3
            q[names.index(joint.replace("_hip", "_hip_m"))] = 0.3 * sign
            moved = tips(q)
            tip, mtip = leg + ".knee.tip", leg + "_m.knee.tip"
            assert np.linalg.norm(moved[tip] - rest[tip]) > 0.01
            assert np.allclose(
                (moved[tip] - rest[tip]) * mirror, moved[mtip] - rest[mtip], atol=1e-12
            ), joint


def _points(m, q):
    """body name → (origin, a point on its local z axis), and body name → (origin, frame)."""
    d = mujoco.MjData(m)
    d.qpos[7:] = q
    mujoco.mj_kinematics(m, d)
    pts, frames = {}, {}
    for b in range(1, m.nbody):
        rot = d.xmat[b].reshape(3, 3)
        pts[m.body(b).name] = (d.xpos[b].copy(), d.xpos[b] + 0.1 * rot[:, 2])
        frames[m.body(b).name] = (d.xpos[b].copy(), rot.copy())
    return pts, frames


@pytest.mark.parametrize("which", ["ant", "bug", "TFT", "FTT", "TTT"])
def test_every_mirrored_hinge_moves_as_the_mirror_image_of_its_counterpart(which):
    """For every reflected copy, at any depth: its own hinge moves as the mirror image (across
    the parent's x–z plane) of its counterpart's under the opposite action, every hinge below it
    under the same action — nested reflections included."""
    if which in ("ant", "bug"):
        base = ant_genotype() if which == "ant" else bug_genotype()
        g = sample_uniform(base, np.random.default_rng(11))
    else:
        g = _nested_reflection_genotype(tuple(c == "T" for c in which))
    m = body_model(g, floor=False)
    names = [m.joint(j).name for j in range(1, m.njnt)]
    n = m.nq - 7
    rest, frames = _points(m, np.zeros(n))
    checked = 0
    for joint in names:
        segs = joint.split(".")
        for i, seg in enumerate(segs):
            if not seg.endswith("_m"):
                continue
            counterpart = ".".join(segs[:i] + [seg[:-2]] + segs[i + 1 :])
            top, top_c = ".".join(segs[: i + 1]), ".".join(segs[:i] + [seg[:-2]])
            origin, frame = frames[".".join(segs[:i]) or "torso"]
            plane = frame @ np.diag([1.0, -1.0, 1.0]) @ frame.T

            def mirrored(pts, top=top, top_c=top_c, origin=origin, plane=plane):
                sub = [b for b in pts if b == top or b.startswith(top + ".")]
                return all(
                    np.allclose(origin + plane @ (a - origin), b, atol=1e-10)
                    for name in sub
                    for a, b in zip(pts[name.replace(top, top_c, 1)], pts[name], strict=True)
                )

            assert mirrored(rest), joint
            sign = -1.0 if i == len(segs) - 1 else 1.0  # own hinge / below the reflected edge
            q = np.zeros(n)
            q[names.index(counterpart)] = 0.3
            q[names.index(joint)] = 0.3 * sign
            assert mirrored(_points(m, q)[0]), (joint, counterpart)
            q[names.index(joint)] = -0.3 * sign
            assert not mirrored(_points(m, q)[0]), (joint, counterpart)
            checked += 1
    assert checked >= (8 if which == "TTT" else 2)


def test_poem_02_bodies_load_with_the_edge_mirror_and_agree_at_the_body_fixed_values():
    from poem import configtools
    from poem.experiment import from_dict, preset

    saved = configtools.to_dict(preset("smoke"))
    del saved["sumo"]["physics"]["mirror"]  # as poem 0.2 wrote it
    assert from_dict(saved).sumo.physics.mirror == "edge"
    assert from_dict({"sumo": {"physics": {"gear": 100.0}}}).sumo.physics.mirror == "subtree"
    assert preset("smoke").sumo.physics.mirror == "subtree"
    # the body-fixed ant (and bug) is the same body either way, in any pose: every body's
    # position and frame axes, hinge axes and end effectors agree; a perturbed knee does not
    rng = np.random.default_rng(2)
    for g in (ant_genotype(), bug_genotype()):
        ma, mb = body_model(g, PhysicsConfig(mirror="edge")), body_model(g)
        assert ma.nq == mb.nq and np.allclose(ma.body_mass, mb.body_mass)
        for _ in range(5):
            q = np.concatenate([ma.qpos0[:7], rng.uniform(-0.4, 0.4, ma.nq - 7)])
            da, db = mujoco.MjData(ma), mujoco.MjData(mb)
            da.qpos[:], db.qpos[:] = q, q
            mujoco.mj_kinematics(ma, da)
            mujoco.mj_kinematics(mb, db)
            mujoco.mj_comPos(ma, da)
            mujoco.mj_comPos(mb, db)
            assert np.allclose(da.xpos, db.xpos, atol=1e-12)
            assert np.allclose(da.site_xpos, db.site_xpos, atol=1e-12)
            assert np.allclose(da.xaxis, db.xaxis, atol=1e-12)
            # capsules are symmetric about their axis: compare the axis, not the whole frame
            za = da.xmat.reshape(-1, 3, 3)[:, :, 2]
            zb = db.xmat.reshape(-1, 3, 3)[:, :, 2]
            assert np.allclose(za, zb, atol=1e-12)
    g = ant_genotype()
    gk = g.replace(**{"knee.parent_rotation": g.get("knee.parent_rotation") * 1.1})
    a = _world_parts(*(lambda m: (m, _forward(m)))(body_model(gk, PhysicsConfig(mirror="edge"))))
    b = _world_parts(*(lambda m: (m, _forward(m)))(body_model(gk)))
    assert not np.allclose(a["front_hip_m.knee"][1], b["front_hip_m.knee"][1], atol=1e-3)
    with pytest.raises(ValueError, match="mirror"):
        PhysicsConfig(mirror="left")
