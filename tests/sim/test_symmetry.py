"""The body's symmetries as signed permutations of observations and actions (poem.sim.symmetry)."""

import numpy as np
import pytest

from poem.genotype import ant_genotype, bug_genotype, sample_uniform
from poem.learner.config import SYMMETRY_GROUPS, LearnerConfig
from poem.learner.types import Batch
from poem.sim import symmetry
from poem.sim.arena import SumoConfig
from poem.sim.batch import MatchBatch
from poem.sim.rules import observation_layout
from poem.sim.scripted import make_opponent

ANT = ant_genotype()
TORSO = dict(observation_layout(8, 4))["opponent/torso_position"]


def _evolved():
    """An evolved ant (uniform within the caps) whose front and rear legs differ."""
    return sample_uniform(ANT, np.random.default_rng(3))


def test_the_groups_each_body_has():
    names = [s.name for s in symmetry.symmetries(ANT, "dihedral")]
    assert names == ["identity", "rot90", "rot180", "rot270", "mirror"] + [
        f"rot{a}_mirror" for a in (90, 180, 270)
    ]
    # the bug's legs sit at ±45°, ±90°, ±135°: a half turn maps them, a quarter turn does not
    assert [s.name for s in symmetry.symmetries(bug_genotype(), "dihedral")] == [
        "identity",
        "rot180",
        "mirror",
        "rot180_mirror",
    ]
    # front and rear legs differ in an evolved ant: only the mirror (structural) is left
    assert [s.name for s in symmetry.symmetries(_evolved(), "dihedral")] == ["identity", "mirror"]
    assert [s.name for s in symmetry.symmetries(_evolved(), "mirror")] == ["identity", "mirror"]
    assert [s.name for s in symmetry.symmetries(ANT, "none")] == ["identity"]
    assert symmetry.GROUPS == SYMMETRY_GROUPS


def test_the_elements_are_signed_permutations_that_form_a_group():
    table = symmetry.symmetries(ANT, "dihedral")
    d = len(table[0].obs_index)
    x = np.random.default_rng(0).normal(size=(5, d))
    images = {s.name: s.observation(x) for s in table}
    for s in table:
        assert sorted(s.obs_index.tolist()) == list(range(d))
        assert set(np.unique(s.obs_sign).tolist()) <= {-1.0, 1.0}
        for t in table:  # closed under composition
            both = t.observation(s.observation(x))
            assert any(np.array_equal(both, y) for y in images.values()), (s.name, t.name)
    # a quarter turn four times, a mirror twice: the identity
    r = next(s for s in table if s.name == "rot90")
    m = next(s for s in table if s.name == "mirror")
    assert np.array_equal(r.observation(r.observation(r.observation(r.observation(x)))), x)
    assert np.array_equal(m.observation(m.observation(x)), x)
    assert not np.array_equal(r.observation(x), x)
    # the mirror turns every hip the other way and keeps the knees (poem.sim.body)
    assert m.act_sign.tolist() == [-1, 1] * 4


@pytest.mark.parametrize("genotype", [ANT, _evolved()], ids=["ant", "evolved"])
def test_the_transformed_state_is_observed_as_the_transformed_observation(genotype):
    """Physics check: side 0 of a match and of its image under every element, stepped 100
    control steps (side 0 charging, side 1 random; the image's actions transformed), see
    transformed copies of each other's observations and get the same rewards, through the
    legs' contact."""
    g = genotype
    mb = MatchBatch(2, SumoConfig())
    rng = np.random.default_rng(1)
    table = symmetry.symmetries(g, "dihedral")
    charger = make_opponent("charger")
    mirror = next(s for s in symmetry.symmetries(ANT, "mirror") if s.name == "mirror")
    closest = np.inf
    for s in table:
        mb.reset([0, 1], [g, g], [ANT, ANT], [7, 7], start_distance=[1.3, 1.3])
        f = mb.frame()
        qpos, qvel = f.qpos[0], f.qvel[0] + rng.normal(0.0, 0.3, f.qvel[0].shape)
        obs = mb.set_state([0], qpos[None], qvel[None])
        q, v = symmetry.transform_state(g, s, qpos, qvel)
        image = mb.set_state([1], q[None], v[None])
        np.testing.assert_allclose(image[0, 0], s.observation(obs[0, 0]), atol=1e-6)
        reflects = np.linalg.det(s.matrix) < 0
        for t in range(100):
            charge = charger.act(obs[:, 0], np.array([t]), rng)[0]
            a = np.stack([charge, rng.uniform(-0.3, 0.3, 8)])
            b = np.stack([s.action(a[0]), mirror.action(a[1]) if reflects else a[1]])
            res = mb.step(np.stack([a, b]))
            if not mb.active.all():
                break
            obs = res.obs[0][None]
            np.testing.assert_allclose(res.obs[1, 0], s.observation(res.obs[0, 0]), atol=1e-5)
            np.testing.assert_allclose(res.reward[1], res.reward[0], atol=1e-6)
            closest = min(closest, float(np.linalg.norm(res.obs[0, 0, TORSO][:2])))
    assert closest < 0.85  # the legs touched (the torsos are at 0.85 m at leg contact)


def test_a_body_without_the_symmetry_is_refused():
    rot90 = next(s for s in symmetry.symmetries(ANT, "dihedral") if s.name == "rot90")
    mb = MatchBatch(1, SumoConfig())
    mb.reset([0], [ANT], [ANT], [0])
    f = mb.frame()
    with pytest.raises(ValueError, match="lacks the symmetry rot90"):
        symmetry.transform_state(_evolved(), rot90, f.qpos[0], f.qvel[0])
    with pytest.raises(ValueError, match="LearnerConfig.symmetry='spin'"):
        symmetry.symmetries(ANT, "spin")
    with pytest.raises(ValueError, match="LearnerConfig.symmetry='spin'"):
        LearnerConfig(obs_dim=152, act_dim=8, symmetry="spin")


def _batch(rng, p=3, b=16, t=4, ready=(True, True, False)):
    return Batch(
        rng.normal(size=(p, b, t, 152)).astype(np.float32),
        rng.normal(size=(p, b, t, 8)).astype(np.float32),
        rng.normal(size=(p, b, t)).astype(np.float32),
        rng.normal(size=(p, b, t)).astype(np.float32),
        np.ones((p, b, t), np.float32),
        np.zeros((p, b, t), bool),
        np.ones((p, b, t), bool),
        np.array(ready),
    )


def test_augmented_batches_transform_whole_sequences_by_elements_of_each_body():
    rng = np.random.default_rng(0)
    batch = _batch(rng)
    bodies = (ANT, _evolved(), ANT)
    aug = symmetry.Augmenter("dihedral")
    out = aug.batch(batch, bodies, np.random.default_rng(1))
    used = []
    for p, body in enumerate(bodies[:2]):
        table = aug.table(body)
        for i in range(batch.obs.shape[1]):
            hits = [
                s.name
                for s in table
                if np.array_equal(s.observation(batch.obs[p, i]), out.obs[p, i])
                and np.array_equal(s.action(batch.action[p, i]), out.action[p, i])
            ]
            assert len(hits) == 1  # one element for the sequence's every step, obs and action
            used.append((p, hits[0]))
    assert {n for p, n in used if p == 0} > {"identity", "mirror"}  # the ant: rotations too
    assert {n for p, n in used if p == 1} == {"identity", "mirror"}  # the evolved body: not
    assert np.array_equal(out.obs[2], batch.obs[2])  # an agent not trained: untouched
    for f in ("log_prob", "reward", "discount", "first", "mask", "ready"):
        assert np.array_equal(getattr(out, f), getattr(batch, f))
    again = aug.batch(batch, bodies, np.random.default_rng(1))
    assert np.array_equal(again.obs, out.obs)  # the draws come from the given generator


def test_the_statistics_see_every_observation_s_orbit():
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(6, 152)).astype(np.float32)
    obs[:, 4] += 3.0  # the own forward velocity
    ids = np.array([0, 0, 1, 1, 1, 0])
    aug = symmetry.Augmenter("dihedral")
    out_ids, out_obs = aug.orbits(ids, obs, (ANT, _evolved()))
    assert out_ids.tolist().count(0) == 3 * 8 and out_ids.tolist().count(1) == 3 * 2
    ant = out_obs[out_ids == 0]
    # over the orbit the forward and lateral velocities have the same spread, the mean 0
    np.testing.assert_allclose(ant[:, 4].mean(), 0.0, atol=1e-6)
    np.testing.assert_allclose(np.abs(ant[:, 4]).mean(), np.abs(ant[:, 5]).mean(), rtol=1e-6)


def test_set_state_puts_a_match_into_a_state_and_refuses_bad_input():
    mb = MatchBatch(2, SumoConfig())
    mb.reset([0, 1], [ANT, ANT], [ANT, ANT], [0, 1])
    f = mb.frame()
    obs = mb.set_state([1], f.qpos[:1], f.qvel[:1])  # slot 1 in slot 0's state
    np.testing.assert_allclose(obs[0], mb.observe()[0], atol=1e-6)
    np.testing.assert_allclose(mb.observe()[1], mb.observe()[0], atol=1e-6)
    with pytest.raises(ValueError, match=r"set_state: qpos \(1, 3\)"):
        mb.set_state([1], np.zeros((1, 3)), f.qvel[:1])
    mb2 = MatchBatch(1, SumoConfig())
    with pytest.raises(ValueError, match="must hold running matches"):
        mb2.set_state([0], f.qpos[:1], f.qvel[:1])
