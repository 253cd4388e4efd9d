"""The conservative critic term (``LearnerConfig.conservative_weight``, CQL): its size on
hand-set values, its gradient, and that it leaves the plain critic loss as it was when off."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from poem.learner import LearnerConfig, Sequences, losses
from poem.learner.networks import Networks, init_critic, make_networks

from .toy import toy_config, update_with_and_without

CONFIG = LearnerConfig(obs_dim=3, act_dim=2, actor_hidden=(16, 16), critic_hidden=(16, 16))
B, K = 4, 5


def _sequences(key) -> Sequences:
    k_obs, k_act = jax.random.split(key)
    return Sequences(
        obs=jax.random.normal(k_obs, (B, K + 1, 3)),
        action=jax.random.normal(k_act, (B, K + 1, 2)),
        log_prob=jnp.zeros((B, K + 1)),
        reward=jnp.zeros((B, K + 1)),
        discount=jnp.ones((B, K + 1)),
        first=jnp.zeros((B, K + 1), bool),
        mask=jnp.ones((B, K + 1), bool).at[0, -2:].set(False),
    )


SEQ = _sequences(jax.random.PRNGKey(0))

# Two heads, Q_h(o, a) = w_h·a: linear in the action, independent of the observation.
TWO_LINEAR_HEADS = Networks(
    actor=make_networks(CONFIG).actor,
    critic=lambda w, obs, a: jnp.min(jnp.sum(w[:, None, None] * a, -1), 0),
    critic_heads=lambda w, obs, a: jnp.sum(w[:, None, None] * a, -1),
)
W = jnp.array([[1.0, 0.0], [0.0, 2.0]])  # head 0 values a[0], head 1 values 2·a[1]


def test_conservative_term_on_hand_set_values():
    data_q = jnp.sum(W[:, None, None] * SEQ.action[:, :K], -1)  # [2, B, K]
    target = data_q[0] + 0.3  # head 0 off by 0.3 everywhere; head 1 by 2a[1] − a[0] − 0.3
    plain, aux0 = losses.critic_loss(TWO_LINEAR_HEADS, W, SEQ, target)
    np.testing.assert_allclose(aux0.gap, 0.0)
    # policy actions one unit above the replayed ones in both dimensions: gaps 1 and 2
    policy = SEQ.action[:, :K] + 1.0
    loss, aux = losses.critic_loss(
        TWO_LINEAR_HEADS, W, SEQ, target, policy_action=policy, conservative_weight=0.5
    )
    np.testing.assert_allclose(aux.gap, 1.5, rtol=1e-6)  # the mean over the heads
    sigma = np.sqrt(2.0 * float(plain) / 2)  # rms Retrace error of the heads
    np.testing.assert_allclose(loss, plain + 0.5 * sigma * (1.0 + 2.0), rtol=1e-5)
    np.testing.assert_allclose(aux.q, aux0.q)  # the diagnostics of the replayed actions
    # weight 0, or the policy taking the replayed actions, leaves the plain loss
    for acts, c in ((policy, 0.0), (SEQ.action[:, :K], 0.5)):
        same, _ = losses.critic_loss(
            TWO_LINEAR_HEADS, W, SEQ, target, policy_action=acts, conservative_weight=c
        )
        np.testing.assert_allclose(same, plain, rtol=1e-6)


def test_conservative_gradient_lowers_the_policy_actions_values():
    nets = make_networks(CONFIG)
    critic = init_critic(jax.random.PRNGKey(1), CONFIG)
    policy = SEQ.action[:, :K] + 1.0
    target = jnp.zeros((B, K))

    def loss(p):
        return losses.critic_loss(
            nets, p, SEQ, target, policy_action=policy, conservative_weight=10.0
        )

    grad = jax.jit(jax.grad(lambda p: loss(p)[0]))
    gap_before = float(loss(critic)[1].gap)
    params = critic
    for _ in range(30):
        params = jax.tree.map(lambda p, g: p - 1e-2 * g, params, grad(params))
    gap_after = float(loss(params)[1].gap)
    assert gap_after < gap_before - 0.05, (gap_before, gap_after)


@pytest.mark.slow
def test_update_with_the_conservative_term_changes_the_critic_only():
    new_on, metrics, new_off, metrics_off = update_with_and_without(conservative_weight=1.0)
    assert np.all(np.asarray(metrics.conservative_gap) != 0.0), metrics.conservative_gap
    np.testing.assert_array_equal(metrics_off.conservative_gap, 0.0)
    # The actor's step is taken against the critic before the update: the same either way.
    jax.tree.map(np.testing.assert_array_equal, new_on.actor_params, new_off.actor_params)
    assert not np.array_equal(
        jax.tree.leaves(new_on.critic_params)[0], jax.tree.leaves(new_off.critic_params)[0]
    )


def test_conservative_weight_is_validated():
    for bad in (-0.1, float("nan")):
        with pytest.raises(ValueError, match="conservative_weight"):
            dataclasses.replace(toy_config(), conservative_weight=bad)
