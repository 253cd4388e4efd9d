"""The executor sends the squashed action to the physics and keeps the Gaussian sample."""

import dataclasses

import jax
import numpy as np
import pytest

from poem import learner
from poem.genotype import ant_genotype
from poem.runtime.executor import SerialExecutor
from poem.sim.arena import SumoConfig


@pytest.mark.parametrize("squash", ["clip", "tanh"])
def test_the_physics_gets_the_squashed_action_and_the_replay_the_sample(squash, monkeypatch):
    ex = SerialExecutor(2, SumoConfig(max_steps=5))
    g = ant_genotype()
    ex.start(np.array([0, 1]), np.array([[0, 1], [1, 0]]), [(g, g)] * 2, np.array([3, 4]))
    cfg = learner.LearnerConfig(
        obs_dim=ex.batch.obs_size,
        act_dim=8,
        actor_hidden=(8,),
        critic_hidden=(8,),
        squash=squash,
    )
    state = learner.init(jax.random.key(0), cfg, 2)
    head = state.actor_params["head"]  # a wide policy: the scale's pre-activations raised
    head = {**head, "b": head["b"].at[:, 8:].set(3.0)}
    state = dataclasses.replace(state, actor_params={**state.actor_params, "head": head})
    policy = learner.policy_params(state)
    sent = []
    step = ex.batch.step
    monkeypatch.setattr(ex.batch, "step", lambda a: (sent.append(a.copy()), step(a))[1])
    exp = ex.step(policy, jax.random.key(1))
    u = exp.action.reshape(2, 2, 8)  # rows (slot, side)
    assert np.abs(u).max() > 1.0  # a wide policy samples outside the box
    want = np.tanh(u) if squash == "tanh" else np.clip(u, -1, 1)
    np.testing.assert_allclose(sent[0], want, rtol=1e-6)
