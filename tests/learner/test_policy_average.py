"""The averaged actor (``LearnerConfig.policy_average``): its Polyak recursion on the online
actor, that it is the policy that acts, that it leaves learning as it was, and that it survives
checkpoints, PBT copies and cloning."""

import dataclasses

import jax
import numpy as np
import pytest

from poem import learner
from poem.learner.cloning import clone_actors

from .toy import random_batch, toy_config, toy_hparams, update_with_and_without

TAU = 0.25


def leaves(tree):
    return [np.asarray(x) for x in jax.tree.leaves(tree)]


def pairs(*trees):
    """The leaves of ``trees`` side by side (numpy)."""
    return zip(*(leaves(t) for t in trees), strict=True)


def test_average_follows_the_polyak_recursion_over_updates():
    config = toy_config(policy_average=TAU)
    state = learner.init(jax.random.key(0), config, 2, toy_hparams(2))
    rng = np.random.default_rng(1)
    expected = leaves(state.actor_params)  # the averaged actor starts as the online one
    assert all(
        np.array_equal(a, b)
        for a, b in zip(expected, leaves(state.average_actor_params), strict=True)
    )
    for _ in range(4):
        state, _ = learner.update(state, random_batch(rng, config, 2))
        online = leaves(state.actor_params)
        expected = [(1 - TAU) * e + TAU * o for e, o in zip(expected, online, strict=True)]
        for got, want in zip(leaves(state.average_actor_params), expected, strict=True):
            np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-7)
    # after a few updates the two actors differ: the average lags
    assert any(
        not np.allclose(a, o) for a, o in pairs(state.average_actor_params, state.actor_params)
    )


def test_learning_is_unchanged_and_only_the_acting_actor_differs():
    on, metrics_on, off, metrics_off = update_with_and_without(2, policy_average=TAU)
    for a, b in pairs(on.actor_params, off.actor_params):
        np.testing.assert_array_equal(a, b)
    for a, b in pairs(on.critic_params, off.critic_params):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(metrics_on.critic_loss, metrics_off.critic_loss)
    assert off.average_actor_params is None  # off: the state holds no averaged actor
    assert learner.policy_params(off).actor_params is off.actor_params
    assert learner.policy_params(on).actor_params is on.average_actor_params
    obs = np.random.default_rng(2).normal(size=(6, 2)).astype(np.float32)
    ids = np.array([0, 1, 0, 1, 0, 1])
    act_on, _ = learner.act(on, ids, obs, jax.random.key(3), deterministic=True)
    act_off, _ = learner.act(off, ids, obs, jax.random.key(3), deterministic=True)
    assert not np.allclose(act_on, act_off)  # the averaged actor is the one acting


def test_checkpoint_copy_and_select_keep_the_average(tmp_path):
    config = toy_config(policy_average=TAU)
    state = learner.init(jax.random.key(0), config, 2, toy_hparams(2))
    rng = np.random.default_rng(6)
    for _ in range(3):
        state, _ = learner.update(state, random_batch(rng, config, 2))
    learner.save(state, tmp_path / "learner.npz")
    restored = learner.load(tmp_path / "learner.npz", config)
    for a, b in pairs(restored.average_actor_params, state.average_actor_params):
        np.testing.assert_array_equal(a, b)
    copied = learner.copy_agent(state, 0, 1)
    for a in jax.tree.leaves(copied.average_actor_params):
        np.testing.assert_array_equal(np.asarray(a)[1], np.asarray(a)[0])
    picked = learner.select_agents(state, np.array([1]))
    for a, b in pairs(picked.average_actor_params, state.average_actor_params):
        np.testing.assert_array_equal(a[0], b[1])


def test_a_checkpoint_without_the_average_is_refused_by_a_config_with_it(tmp_path):
    state = learner.init(jax.random.key(0), toy_config(), 2, toy_hparams(2))
    learner.save(state, tmp_path / "learner.npz")
    with pytest.raises(ValueError):
        learner.load(tmp_path / "learner.npz", toy_config(policy_average=TAU))


@pytest.mark.parametrize("bad", [-0.1, 1.5])
def test_policy_average_outside_0_1_is_refused_by_name(bad):
    with pytest.raises(ValueError, match="policy_average"):
        dataclasses.replace(toy_config(), policy_average=bad)


def test_a_cloned_actor_is_its_own_average():
    config = toy_config(policy_average=TAU)
    state = learner.init(jax.random.key(0), config, 2, toy_hparams(2))
    rng = np.random.default_rng(7)
    obs = rng.normal(size=(1, 64, 2)).astype(np.float32)
    actions = np.tanh(obs[..., :1]).astype(np.float32)
    new, _ = clone_actors(
        state, np.array([1]), obs, actions, jax.random.key(8), updates=3, batch_size=16
    )
    for avg, act, old in pairs(new.average_actor_params, new.actor_params, state.actor_params):
        np.testing.assert_array_equal(avg[1], act[1])  # the clone acts as cloned
        np.testing.assert_array_equal(avg[0], old[0])  # the other agent is untouched
