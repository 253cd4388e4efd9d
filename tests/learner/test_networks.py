"""Actor/critic networks: shapes, bounds, initial scale, Gaussian log-density and entropy."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

from poem.learner import LearnerConfig
from poem.learner.config import INIT_SCALE
from poem.learner.networks import (
    gaussian_entropy,
    gaussian_log_prob,
    init_actor,
    init_critic,
    make_networks,
    squash_action,
    tanh_log_det,
)

CONFIG = LearnerConfig(
    obs_dim=3,
    act_dim=2,
    actor_hidden=(16, 16),
    critic_hidden=(16, 16),
    min_scale=0.1,
)


def test_shapes_and_bounds():
    base = make_networks(CONFIG)
    nets = base._replace(
        **{k: jax.jit(getattr(base, k)) for k in ("actor", "critic", "critic_heads")}
    )
    actor = init_actor(jax.random.PRNGKey(0), CONFIG)
    critic = init_critic(jax.random.PRNGKey(1), CONFIG)
    obs = 10.0 * jax.random.normal(jax.random.PRNGKey(2), (7, 5, 3))
    mean, scale = nets.actor(actor, obs)
    assert mean.shape == scale.shape == (7, 5, 2)
    # Initial policy ≈ N(0, INIT_SCALE²): tiny output weights.
    np.testing.assert_allclose(scale, INIT_SCALE, atol=1e-2)
    np.testing.assert_allclose(mean, 0.0, atol=5e-2)
    # Large pre-activations: mean stays in [-1, 1], scale ≥ min_scale.
    big = jax.tree.map(lambda x: 1e3 * x, actor)
    mean, scale = nets.actor(big, obs)
    assert float(jnp.max(jnp.abs(mean))) <= 1.0
    assert float(jnp.min(scale)) >= 0.1 - 1e-6
    assert float(jnp.max(scale)) <= CONFIG.max_scale + 1e-6  # the default ceiling, 1.0
    assert float(jnp.max(scale)) > 0.9  # and the range up to it is reachable
    q = nets.critic(critic, obs, jnp.zeros((7, 5, 2)))
    assert q.shape == (7, 5)
    # Broadcasting: several action samples for the same observations.
    q_samples = nets.critic(critic, obs, jnp.zeros((4, 7, 5, 2)))
    assert q_samples.shape == (4, 7, 5)
    np.testing.assert_allclose(q_samples[2], q, rtol=1e-5, atol=1e-6)


def test_critic_sees_the_clipped_action():
    nets = make_networks(CONFIG)
    critic = init_critic(jax.random.PRNGKey(1), CONFIG)
    obs = jnp.ones((3,))
    q_edge = nets.critic(critic, obs, jnp.array([1.0, -1.0]))
    q_out = nets.critic(critic, obs, jnp.array([3.0, -7.0]))
    np.testing.assert_allclose(q_edge, q_out)


def test_log_prob_and_entropy_match_scipy():
    rng = np.random.default_rng(0)
    mean = rng.normal(size=(6, 3))
    scale = rng.uniform(0.1, 2.0, size=(6, 3))
    action = rng.normal(size=(6, 3)) * 2
    want = stats.norm.logpdf(action, mean, scale).sum(-1)
    got = gaussian_log_prob(jnp.asarray(mean), jnp.asarray(scale), jnp.asarray(action))
    np.testing.assert_allclose(got, want, rtol=1e-5)
    np.testing.assert_allclose(
        gaussian_entropy(jnp.asarray(scale)), stats.norm.entropy(0.0, scale).sum(-1), rtol=1e-5
    )


def test_config_validation_names_the_field():
    with pytest.raises(ValueError, match="min_scale"):
        LearnerConfig(obs_dim=3, act_dim=2, min_scale=INIT_SCALE)
    with pytest.raises(ValueError, match="max_scale"):
        LearnerConfig(obs_dim=3, act_dim=2, max_scale=INIT_SCALE)
    with pytest.raises(ValueError, match="min_replay_size"):
        LearnerConfig(obs_dim=3, act_dim=2, replay_capacity=10, min_replay_size=11)
    cfg = LearnerConfig.from_dict(CONFIG.to_dict())
    assert cfg == CONFIG and hash(cfg) == hash(CONFIG)


def test_unbounded_scale_without_ceiling_and_entropy_gradient_vanishes_at_it():
    from poem.learner.networks import gaussian_entropy

    capped = make_networks(CONFIG)
    obs = jnp.ones((4, 3))

    def entropy(params):
        return jnp.mean(gaussian_entropy(capped.actor(params, obs)[1]))

    def push_head(params, c):  # move the scale pre-activations by c
        head = dict(params["head"])
        head["b"] = head["b"].at[CONFIG.act_dim :].add(c)
        return {**params, "head": head}

    free = dataclasses.replace(CONFIG, max_scale=None)
    _, scale = make_networks(free).actor(
        push_head(init_actor(jax.random.PRNGKey(0), free), 50.0), obs
    )
    assert float(jnp.min(scale)) > 10.0  # softplus: no ceiling
    _, scale = capped.actor(push_head(init_actor(jax.random.PRNGKey(0), CONFIG), 50.0), obs)
    assert float(jnp.max(scale)) == pytest.approx(CONFIG.max_scale, rel=1e-5)

    at_init = init_actor(jax.random.PRNGKey(0), CONFIG)
    g_init = jax.grad(lambda c: entropy(push_head(at_init, c)))(0.0)
    g_high = jax.grad(lambda c: entropy(push_head(at_init, c)))(20.0)
    assert float(g_init) > 0.1 and abs(float(g_high)) < 1e-6


TANH = dataclasses.replace(CONFIG, squash="tanh")


def test_tanh_log_det_is_the_log_jacobian_and_stable():
    u = jnp.array([[-30.0, -2.0, 0.0, 0.5, 3.0, 30.0]])
    want = np.sum(np.log1p(-(np.tanh(np.array(u[:, 1:5], np.float64)) ** 2)))
    got = tanh_log_det(u[:, 1:5])
    np.testing.assert_allclose(got, want, rtol=1e-5)
    assert np.isfinite(np.asarray(tanh_log_det(u))).all()  # no log(0) at ±30
    # the entropy of tanh(u), estimated from a histogram of samples (no formula involved),
    # against H[u] + E[tanh_log_det(u)]
    mean, scale = 0.6, 0.8
    u1 = mean + scale * np.random.default_rng(0).standard_normal(2_000_000)
    a = np.tanh(u1)
    counts, edges = np.histogram(a, bins=4000, range=(-1, 1))
    p, width = counts / counts.sum(), edges[1] - edges[0]
    p = p[p > 0]
    h_histogram = -np.sum(p * np.log(p / width))
    h_formula = float(gaussian_entropy(jnp.array([scale]))) + float(
        jnp.mean(tanh_log_det(jnp.asarray(u1[:200_000, None], jnp.float32)))
    )
    assert h_histogram == pytest.approx(h_formula, abs=0.01)
    assert np.abs(a).max() < 1.0


def test_squash_modes_execute_in_the_box_and_the_critic_sees_the_executed_action():
    u = np.array([-3.0, -0.5, 0.0, 0.7, 2.0])
    np.testing.assert_allclose(squash_action("clip", u), np.clip(u, -1, 1))
    np.testing.assert_allclose(squash_action("tanh", u), np.tanh(u))
    assert isinstance(squash_action("tanh", u), np.ndarray)
    assert isinstance(squash_action("tanh", jnp.asarray(u)), jax.Array)
    nets = make_networks(TANH)
    critic = init_critic(jax.random.PRNGKey(1), TANH)
    obs = jnp.ones((3,))
    u2 = jnp.array([0.4, -2.5])
    # Q(o, u) = Q of the executed tanh(u): feeding u or atanh(tanh(u)) gives the same value
    np.testing.assert_allclose(
        nets.critic(critic, obs, u2), nets.critic(critic, obs, jnp.arctanh(jnp.tanh(u2))), rtol=1e-5
    )
    # the tanh policy's mean is not bounded (the squash bounds the action)
    actor = init_actor(jax.random.PRNGKey(0), TANH)
    actor["head"]["b"] = actor["head"]["b"].at[0].set(5.0)
    mean, _ = nets.actor(actor, obs)
    assert float(mean[0]) > 4.9
    clip_mean, _ = make_networks(CONFIG).actor(actor, obs)
    assert float(clip_mean[0]) < 1.0


def test_the_tanh_actor_loss_penalises_saturation_and_clip_keeps_its_old_loss():
    from poem.learner.losses import actor_loss

    obs = jnp.zeros((64, 3))
    mask = jnp.ones((64,), bool)
    critic = init_critic(jax.random.PRNGKey(1), CONFIG)
    actor = init_actor(jax.random.PRNGKey(0), CONFIG)
    key = jax.random.PRNGKey(3)
    # clip: the loss is -(Q + alpha * Gaussian entropy), as before the option existed
    loss, aux = actor_loss(make_networks(CONFIG), actor, critic, obs, mask, key, entropy_cost=0.1)
    mean, scale = make_networks(CONFIG).actor(actor, obs)
    np.testing.assert_allclose(aux.entropy, jnp.mean(gaussian_entropy(scale)), rtol=1e-6)
    # tanh: a saturating mean lowers the executed action's entropy, so the loss rises
    nets = make_networks(TANH)
    centred = init_actor(jax.random.PRNGKey(0), TANH)
    saturated = jax.tree.map(lambda x: x, centred)
    saturated["head"]["b"] = saturated["head"]["b"].at[:2].set(4.0)
    l0, a0 = actor_loss(nets, centred, critic, obs, mask, key, entropy_cost=1.0)
    l1, a1 = actor_loss(nets, saturated, critic, obs, mask, key, entropy_cost=1.0)
    assert float(a1.entropy) < float(a0.entropy) - 5.0
    # and its gradient pulls the mean back towards the middle of the box
    g = jax.grad(lambda p: actor_loss(nets, p, critic, obs, mask, key, entropy_cost=1.0)[0])(
        saturated
    )
    assert (np.asarray(g["head"]["b"][:2]) > 0).all()
