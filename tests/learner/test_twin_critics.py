"""Twin critics (``LearnerConfig.num_critics = 2``): clipped double-Q that reduces to the single
critic when both heads are the same network."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from poem import learner
from poem.learner import losses
from poem.learner.networks import init_critic, make_networks
from poem.learner.types import Sequences

from .toy import random_batch, toy_config


def _twin_of(params):
    return jax.tree.map(lambda x: jnp.stack([x, x]), params)


def _sequences(config, seed=0):
    batch = random_batch(np.random.default_rng(seed), config, 1)
    return Sequences(*(x[0] for x in batch.sequences()))


@pytest.mark.slow
def test_twin_heads_with_equal_weights_reduce_to_the_single_critic():
    single_cfg = toy_config()
    twin_cfg = dataclasses.replace(single_cfg, num_critics=2)
    single, twin = make_networks(single_cfg), make_networks(twin_cfg)
    k_actor, k_critic, k_value = jax.random.split(jax.random.key(0), 3)
    actor = learner.networks.init_actor(k_actor, single_cfg)
    critic = init_critic(k_critic, single_cfg)
    critic2 = _twin_of(critic)
    seq = _sequences(single_cfg)

    obs, act = seq.obs[:, :-1], seq.action[:, :-1]
    # equal to rounding: the stacked heads' matmuls may sum in another order (AVX-512 CPUs)
    np.testing.assert_allclose(
        twin.critic(critic2, obs, act), single.critic(critic, obs, act), rtol=1e-6, atol=1e-7
    )
    assert twin.critic_heads(critic2, obs, act).shape == (2,) + obs.shape[:-1]

    kw = dict(discount=0.97, lambda_=0.9, reward_scale=1.0, num_value_samples=4)
    t1 = losses.retrace_targets(single, actor, critic, seq, k_value, **kw)
    t2 = losses.retrace_targets(twin, actor, critic2, seq, k_value, **kw)
    np.testing.assert_allclose(t2.target_tm1, t1.target_tm1, rtol=1e-6, atol=1e-6)

    # each head is regressed onto the same targets: twice the loss, each head the single gradient
    (l1, q1), g1 = jax.value_and_grad(losses.critic_loss, argnums=1, has_aux=True)(
        single, critic, seq, t1.target_tm1
    )
    (l2, q2), g2 = jax.value_and_grad(losses.critic_loss, argnums=1, has_aux=True)(
        twin, critic2, seq, t1.target_tm1
    )
    np.testing.assert_allclose(l2, 2 * l1, rtol=1e-6)
    np.testing.assert_allclose(q2, q1, rtol=1e-6, atol=1e-6)
    for head in range(2):
        jax.tree.map(
            lambda a, b, h=head: np.testing.assert_allclose(b[h], a, rtol=1e-5, atol=1e-7), g1, g2
        )


def test_clipped_double_q_takes_the_smaller_head():
    cfg = toy_config(num_critics=2)
    nets = make_networks(cfg)
    params = _twin_of(init_critic(jax.random.key(1), toy_config()))
    params["head"]["b"] = params["head"]["b"].at[1].add(-1.0)  # head 1 = head 0 − 1 everywhere
    obs = jax.random.normal(jax.random.key(2), (5, cfg.obs_dim))
    act = jax.random.uniform(jax.random.key(3), (5, cfg.act_dim), minval=-1, maxval=1)
    heads = nets.critic_heads(params, obs, act)
    np.testing.assert_allclose(heads[1], heads[0] - 1.0, rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(nets.critic(params, obs, act), heads[1])


@pytest.mark.slow
def test_heads_start_different_and_population_update_runs():
    cfg = toy_config(num_critics=2)
    state = learner.init(jax.random.key(0), cfg, 2)
    w = state.critic_params["head"]["w"]  # [P, N, H, 1]
    assert w.shape[:2] == (2, 2) and not np.allclose(w[:, 0], w[:, 1])
    batch = random_batch(np.random.default_rng(0), cfg, 2)
    new, metrics = learner.update(state, batch)
    assert np.isfinite(np.asarray(metrics.critic_loss)).all()
    assert int(new.steps[0]) == 1
    shapes = learner.state_shapes(cfg, 2)
    assert jax.tree.map(lambda s: s.shape, shapes.critic_params) == jax.tree.map(
        lambda x: x.shape, new.critic_params
    )


def test_num_critics_is_checked():
    with pytest.raises(ValueError, match="num_critics"):
        toy_config(num_critics=0)
