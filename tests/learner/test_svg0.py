"""Population learner: vmap equivalence, masking, targets, PBT helpers, acting, determinism."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from poem import learner
from poem.learner import svg0
from poem.learner.networks import gaussian_log_prob, make_networks
from poem.learner.normalization import normalize

from .toy import random_batch, toy_config, toy_hparams, train

CONFIG = toy_config()


def leaves_equal(a, b):
    return all(
        np.array_equal(x, y) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True)
    )


def agent_slice(tree, i):
    return jax.tree.map(lambda x: x[i], tree)


def distinct_hparams():
    return learner.HParams(
        actor_lr=jnp.array([3e-3, 1e-3]),
        critic_lr=jnp.array([1e-3, 5e-3]),
        entropy_cost=jnp.array([1e-3, 0.3]),
        discount=jnp.array([0.95, 0.8]),
        retrace_lambda=jnp.array([0.9, 0.5]),
        target_update_period=jnp.array([2, 1], jnp.int32),
    )


@pytest.fixture(scope="module")
def state0():
    state = learner.init(jax.random.key(0), CONFIG, 2, toy_hparams(2))
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(64, CONFIG.obs_dim)).astype(np.float32) * 3 + 1
    return learner.update_normalizer(state, rng.integers(0, 2, 64), obs)


@pytest.mark.slow
def test_vmapped_update_equals_updating_each_agent_alone():
    # P = 3 in chunks of 2: a vmap over two agents, the lax.map loop and the remainder chunk.
    config = toy_config(agents_per_chunk=2)
    hparams = learner.HParams(
        actor_lr=jnp.array([3e-3, 1e-3, 2e-2]),
        critic_lr=jnp.array([1e-3, 5e-3, 3e-4]),
        entropy_cost=jnp.array([1e-3, 0.3, 0.0]),
        discount=jnp.array([0.95, 0.8, 0.99]),
        retrace_lambda=jnp.array([0.9, 0.5, 1.0]),
        target_update_period=jnp.array([2, 1, 3], jnp.int32),
    )
    rng = np.random.default_rng(1)
    state = learner.init(jax.random.key(1), config, 3, hparams)
    obs = rng.normal(size=(64, config.obs_dim)).astype(np.float32) * 3 + 1
    state = learner.update_normalizer(state, rng.integers(0, 3, 64), obs)
    batches = [random_batch(rng, config, 3) for _ in range(3)]
    together = state
    for batch in batches:
        together, metrics = learner.update(together, batch, hparams)
    for i in range(3):
        alone = learner.select_agents(state, [i])
        hp_i = learner.HParams(*(x[i : i + 1] for x in hparams))
        for batch in batches:
            sub_batch = jax.tree.map(lambda x, i=i: x[i : i + 1], batch)
            alone, metrics_i = learner.update(alone, sub_batch, hp_i)
        for got, want in zip(
            jax.tree.leaves(agent_slice(together, i)),
            jax.tree.leaves(agent_slice(alone, 0)),
            strict=True,
        ):
            np.testing.assert_allclose(got, want, rtol=2e-5, atol=2e-6)
        np.testing.assert_allclose(
            np.array([m[i] for m in metrics]),
            np.array([m[0] for m in metrics_i]),
            rtol=2e-5,
            atol=2e-6,
        )
    # The agents really are different (different data, hyperparameters and initialisation).
    heads = np.asarray(together.critic_params["head"]["w"])
    assert not np.allclose(heads[0], heads[1]) and not np.allclose(heads[1], heads[2])
    np.testing.assert_array_equal(together.steps, [3, 3, 3])


def test_agents_not_ready_are_left_untouched(state0):
    batch = random_batch(np.random.default_rng(2), CONFIG, 2)._replace(
        ready=np.array([True, False])
    )
    new, metrics = learner.update(state0, batch)
    assert leaves_equal(agent_slice(new, 1), agent_slice(state0, 1))
    assert not leaves_equal(agent_slice(new, 0).actor_params, agent_slice(state0, 0).actor_params)
    assert all(np.isnan(m[1]) and np.isfinite(m[0]) for m in metrics)
    np.testing.assert_array_equal(new.steps, [1, 0])


def test_target_networks_follow_the_per_agent_period(state0):
    hparams = toy_hparams(2)._replace(target_update_period=jnp.array([2, 3], jnp.int32))
    rng = np.random.default_rng(3)
    state = state0
    history = []
    for _ in range(3):
        state, _ = learner.update(state, random_batch(rng, CONFIG, 2), hparams)
        history.append(state)
    first, second, third = history
    for i in range(2):  # after one update no target moved
        assert leaves_equal(
            agent_slice(first.target_critic_params, i), agent_slice(state0.critic_params, i)
        )
    # Agent 0 synchronises at update 2, agent 1 at update 3.
    assert leaves_equal(
        agent_slice(second.target_actor_params, 0), agent_slice(second.actor_params, 0)
    )
    assert leaves_equal(
        agent_slice(second.target_critic_params, 1), agent_slice(state0.critic_params, 1)
    )
    assert leaves_equal(
        agent_slice(third.target_critic_params, 1), agent_slice(third.critic_params, 1)
    )
    assert leaves_equal(
        agent_slice(third.target_critic_params, 0), agent_slice(second.critic_params, 0)
    )


def test_hyperparameters_are_data_no_recompilation(state0):
    batch = random_batch(np.random.default_rng(4), CONFIG, 2)
    learner.update(state0, batch, toy_hparams(2))
    cache_size = svg0._update._cache_size()
    new_hp = toy_hparams(2)._replace(
        actor_lr=jnp.array([1e-5, 0.5]), target_update_period=jnp.array([7, 1], jnp.int32)
    )
    a, _ = learner.update(state0, batch, new_hp)
    assert svg0._update._cache_size() == cache_size
    np.testing.assert_array_equal(a.hparams.actor_lr, new_hp.actor_lr)
    b, _ = learner.update(state0, batch, toy_hparams(2))
    assert not np.allclose(a.actor_params["head"]["w"][1], b.actor_params["head"]["w"][1])
    with pytest.raises(ValueError, match="actor_lr"):
        learner.update(state0, batch, toy_hparams(3))
    with pytest.raises(ValueError, match="discount"):
        learner.update(state0, batch, toy_hparams(2)._replace(discount=jnp.array([0.9, 1.5])))


def test_batch_shape_errors(state0):
    batch = random_batch(np.random.default_rng(5), CONFIG, 3)
    with pytest.raises(ValueError, match="batch.obs"):
        learner.update(state0, batch)
    batch = random_batch(np.random.default_rng(5), CONFIG, 2)
    with pytest.raises(ValueError, match="batch.ready"):
        learner.update(state0, batch._replace(ready=np.ones(3, bool)))


def test_act_gathers_each_rows_agent(state0):
    nets = make_networks(CONFIG)
    state = learner.update(state0, random_batch(np.random.default_rng(6), CONFIG, 2))[0]
    ids = np.array([1, 0, 1, 1, 0, 0, 1, 0, 1, 1, 0, 0, 1, 0, 1, 0])
    obs = np.random.default_rng(7).normal(size=(16, CONFIG.obs_dim)).astype(np.float32)

    @jax.jit
    def reference(actor, stats, obs):
        return nets.actor(actor, normalize(stats, obs))

    mean = np.zeros((16, CONFIG.act_dim), np.float32)
    scale = np.zeros_like(mean)
    for i in range(2):
        m, s = reference(
            agent_slice(state.actor_params, i), agent_slice(state.normalizer, i), obs[ids == i]
        )
        mean[ids == i], scale[ids == i] = m, s
    action, log_prob = learner.act(state, ids, obs, jax.random.key(0), deterministic=True)
    np.testing.assert_allclose(action, mean, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(log_prob, gaussian_log_prob(mean, scale, mean), rtol=1e-5)
    policy = learner.policy_params(state)
    a1, lp1 = learner.act(policy, ids, obs, jax.random.key(1))
    a2, _ = learner.act(policy, ids, obs, jax.random.key(1))
    a3, _ = learner.act(policy, ids, obs, jax.random.key(2))
    np.testing.assert_array_equal(a1, a2)
    assert not np.allclose(a1, a3)
    np.testing.assert_allclose(lp1, gaussian_log_prob(mean, scale, np.asarray(a1)), rtol=1e-4)
    with pytest.raises(ValueError, match="agent_ids"):
        learner.act(policy, np.full(16, 2), obs, jax.random.key(0))


def test_update_normalizer_matches_numpy_statistics():
    state = learner.init(jax.random.key(0), CONFIG, 2, toy_hparams(2))
    rng = np.random.default_rng(8)
    ids = [rng.integers(0, 2, 64) for _ in range(3)]
    obs = [rng.normal(size=(64, 2)).astype(np.float32) * [1.0, 5.0] + [2.0, -1.0] for _ in range(3)]
    for i, o in zip(ids, obs, strict=True):
        state = learner.update_normalizer(state, i, o)
    all_ids, all_obs = np.concatenate(ids), np.concatenate(obs)
    for agent in range(2):
        rows = all_obs[all_ids == agent]
        np.testing.assert_allclose(state.normalizer.count[agent], len(rows))
        np.testing.assert_allclose(state.normalizer.mean[agent], rows.mean(0), rtol=1e-5)
        np.testing.assert_allclose(state.normalizer.var[agent], rows.var(0), rtol=1e-4)


def test_copy_agent_copies_everything_but_the_key(state0):
    rng = np.random.default_rng(9)
    state = state0
    for _ in range(2):
        state = learner.update(state, random_batch(rng, CONFIG, 2), distinct_hparams())[0]
    copied = learner.copy_agent(state, 0, 1)
    src, dst = agent_slice(copied, 0), agent_slice(copied, 1)
    assert leaves_equal(dataclasses.replace(src, rng=dst.rng), dst)
    assert leaves_equal(src, agent_slice(state, 0))
    np.testing.assert_array_equal(dst.rng, agent_slice(state, 1).rng)
    # Simultaneous swap: every destination reads the sources before any write.
    swapped = learner.copy_agent(state, [0, 1], [1, 0])
    assert leaves_equal(agent_slice(swapped, 0).actor_params, agent_slice(state, 1).actor_params)
    assert leaves_equal(
        agent_slice(swapped, 1).critic_opt_state, agent_slice(state, 0).critic_opt_state
    )
    with pytest.raises(ValueError, match="duplicates"):
        learner.copy_agent(state, [0, 1], [1, 1])


def test_two_seeded_runs_are_identical():
    a, replay_a, n_a = train(seed=3, env_steps=150)
    b, replay_b, n_b = train(seed=3, env_steps=150)
    assert n_a == n_b and n_a > 10
    assert leaves_equal(a, b)
    np.testing.assert_array_equal(replay_a.sizes, replay_b.sizes)
    c, _, _ = train(seed=4, env_steps=150)
    assert not leaves_equal(a.actor_params, c.actor_params)


def test_update_normalizer_pads_rows_without_biasing_statistics():
    state = learner.init(jax.random.key(0), CONFIG, 2, toy_hparams(2))
    rng = np.random.default_rng(10)
    obs = rng.normal(size=(5, 2)).astype(np.float32) + 3.0  # 5 rows, padded to 8
    state = learner.update_normalizer(state, np.array([1, 1, 1, 1, 1]), obs)
    np.testing.assert_allclose(state.normalizer.count, [0, 5])
    np.testing.assert_allclose(state.normalizer.mean[1], obs.mean(0), rtol=1e-5)
    np.testing.assert_allclose(state.normalizer.var[1], obs.var(0), rtol=1e-4)
    np.testing.assert_array_equal(state.normalizer.mean[0], 0.0)
    np.testing.assert_array_equal(state.normalizer.var[0], 1.0)


def test_nonfinite_batch_skips_the_step(state0):
    batch = random_batch(np.random.default_rng(11), CONFIG, 2)
    reward = batch.reward.copy()
    reward[1, 0, 0] = np.inf
    new, metrics = learner.update(state0, batch._replace(reward=reward))
    np.testing.assert_array_equal(metrics.nonfinite, [0.0, 1.0])
    assert leaves_equal(agent_slice(new, 1), agent_slice(state0, 1))
    np.testing.assert_array_equal(new.steps, [1, 0])
