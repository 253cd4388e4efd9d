"""The CRR behaviour term (``LearnerConfig.behaviour_weight``): its size, its gradient, its
filter, and that it leaves plain SVG(0) as it was when off."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from poem.learner import LearnerConfig, losses
from poem.learner.networks import init_actor, init_critic, make_networks

from .toy import toy_config, update_with_and_without

CONFIG = LearnerConfig(obs_dim=3, act_dim=2, actor_hidden=(16, 16), critic_hidden=(16, 16))
NETS = make_networks(CONFIG)
ACTOR = init_actor(jax.random.PRNGKey(0), CONFIG)
CRITIC = init_critic(jax.random.PRNGKey(1), CONFIG)
OBS = jax.random.normal(jax.random.PRNGKey(2), (32, 3))
MASK = jnp.ones((32,), bool).at[-4:].set(False)
KEY = jax.random.PRNGKey(3)


def _loss(actor, actions=None, filt=None, weight=0.0):
    return losses.actor_loss(
        NETS,
        actor,
        CRITIC,
        OBS,
        MASK,
        KEY,
        entropy_cost=0.1,
        behaviour_actions=actions,
        behaviour_filter=filt,
        behaviour_weight=weight,
    )


def test_behaviour_term_is_the_filtered_mean_squared_distance():
    mean, _ = NETS.actor(ACTOR, OBS)
    actions = mean + 0.5  # every dimension 0.5 away: ‖·‖²/A = 0.25
    filt = (jnp.arange(32) % 2).astype(jnp.float32)  # every other state advantaged
    base, _ = _loss(ACTOR)
    loss, aux = _loss(ACTOR, actions, filt, weight=3.0)
    # 14 of the 28 valid states pass the filter: 0.25·14/28
    np.testing.assert_allclose(aux.behaviour, 0.125, rtol=1e-5)
    np.testing.assert_allclose(loss, base + 3.0 * 0.125, rtol=1e-5)
    # actions at the mean, or a filter of zeros, add nothing
    for acts, f in ((mean, jnp.ones(32)), (actions, jnp.zeros(32))):
        loss0, aux0 = _loss(ACTOR, acts, f, weight=3.0)
        np.testing.assert_allclose(loss0, base, rtol=1e-6)
        assert float(aux0.behaviour) == pytest.approx(0.0, abs=1e-9)


def test_behaviour_gradient_moves_the_mean_to_the_advantaged_actions():
    target = jnp.tile(jnp.array([0.6, -0.4]), (32, 1))
    filt = jnp.ones(32)
    grad = jax.jit(jax.grad(lambda p: _loss(p, target, filt, weight=100.0)[0]))
    params = ACTOR
    before = float(jnp.mean(jnp.square(NETS.actor(params, OBS)[0] - target)))
    for _ in range(30):
        params = jax.tree.map(lambda p, g: p - 1e-3 * g, params, grad(params))
    after = float(jnp.mean(jnp.square(NETS.actor(params, OBS)[0] - target)))
    assert after < 0.5 * before, (before, after)


@pytest.mark.slow
def test_update_with_the_behaviour_term_changes_the_actor_only():
    new_on, metrics, new_off, metrics_off = update_with_and_without(behaviour_weight=1.0)
    share = np.asarray(metrics.behaviour_share)
    assert np.all((share > 0.0) & (share < 1.0)), share  # random critics: some of each
    np.testing.assert_array_equal(metrics_off.behaviour_share, 0.0)
    # The same critic update either way: the term only touches the actor.
    jax.tree.map(np.testing.assert_array_equal, new_on.critic_params, new_off.critic_params)
    assert not np.array_equal(
        jax.tree.leaves(new_on.actor_params)[0], jax.tree.leaves(new_off.actor_params)[0]
    )


def test_behaviour_weight_is_validated():
    with pytest.raises(ValueError, match="behaviour_weight"):
        dataclasses.replace(toy_config(), behaviour_weight=-1.0)
    with pytest.raises(ValueError, match="sequence_length >= 2"):
        dataclasses.replace(toy_config(), behaviour_weight=1.0, sequence_length=1)
