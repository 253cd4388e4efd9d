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
    sigma = np.sqrt(2.0 * float(plain) / 2)  # rms Retrace error of the heads

    def with_policy(shift, c=0.5):
        return losses.critic_loss(
            TWO_LINEAR_HEADS,
            W,
            SEQ,
            target,
            policy_action=SEQ.action[:, :K] + jnp.asarray(shift),
            conservative_weight=c,
        )

    # policy actions one unit above the replayed ones in both dimensions: gaps 1 and 2
    loss, aux = with_policy([1.0, 1.0])
    np.testing.assert_allclose(aux.gap, 1.5, rtol=1e-6)  # the mean over the heads
    np.testing.assert_allclose(loss, plain + 0.5 * sigma * (1.0 + 2.0), rtol=1e-5)
    np.testing.assert_allclose(aux.q, aux0.q)  # the diagnostics are the replayed actions'
    np.testing.assert_allclose(aux.regression, plain)
    # one-sided: head 1 rates the policy's actions 2 below the replayed ones and adds nothing
    loss, aux = with_policy([1.0, -1.0])
    np.testing.assert_allclose(aux.gap, -0.5, rtol=1e-6)
    np.testing.assert_allclose(loss, plain + 0.5 * sigma * 1.0, rtol=1e-5)
    # weight 0, the replayed actions themselves, or actions rated lower leave the plain loss
    for shift, c in (([1.0, 1.0], 0.0), ([0.0, 0.0], 0.5), ([-1.0, -1.0], 0.5)):
        np.testing.assert_allclose(with_policy(shift, c)[0], plain, rtol=1e-6)


def test_conservative_gradient_closes_a_positive_gap_and_stops():
    nets = make_networks(CONFIG)
    critic = init_critic(jax.random.PRNGKey(1), CONFIG)
    target = jnp.zeros((B, K))

    def loss(p, policy):
        return losses.critic_loss(
            nets, p, SEQ, target, policy_action=policy, conservative_weight=10.0
        )

    # the direction in which this random critic rates the policy's actions higher
    up, down = SEQ.action[:, :K] + 1.0, SEQ.action[:, :K] - 1.0
    policy = up if float(loss(critic, up)[1].gap) > float(loss(critic, down)[1].gap) else down
    grad = jax.jit(jax.grad(lambda p: loss(p, policy)[0]))
    gaps = [float(loss(critic, policy)[1].gap)]
    params = critic
    for _ in range(6):
        for _ in range(10):
            params = jax.tree.map(lambda p, g: p - 1e-2 * g, params, grad(params))
        gaps.append(float(loss(params, policy)[1].gap))
    assert gaps[0] > 0.0
    # closed, and held near 0 rather than driven below it (the constraint is one-sided)
    assert all(abs(g) < 0.1 * gaps[0] for g in gaps[1:]), gaps


@pytest.mark.slow
def test_update_with_the_conservative_term_changes_the_critic_only():
    on, metrics, off, metrics_off = update_with_and_without(8, conservative_weight=1.0)
    gap = np.asarray(metrics.conservative_gap)
    np.testing.assert_array_equal(metrics_off.conservative_gap, 0.0)
    # The actor's step is taken against the critic before the update: the same either way.
    jax.tree.map(np.testing.assert_array_equal, on.actor_params, off.actor_params)
    # Where a head rates the policy's actions higher on average (so where the mean over the
    # heads is > 0) the term moves that agent's critic; random critics: some agents of each.
    assert np.any(gap > 0.0) and np.all(gap != 0.0), gap
    per_leaf = jax.tree.map(
        lambda a, b: np.any(np.asarray(a) != np.asarray(b), axis=tuple(range(1, np.ndim(a)))),
        on.critic_params,
        off.critic_params,
    )
    changed = np.any(np.stack(jax.tree.leaves(per_leaf)), axis=0)
    assert np.all(changed[gap > 0.0]), (gap, changed)


def test_conservative_weight_is_validated():
    for bad in (-0.1, float("nan")):
        with pytest.raises(ValueError, match="conservative_weight"):
            dataclasses.replace(toy_config(), conservative_weight=bad)
