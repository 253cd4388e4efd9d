"""Loss sanity: critic regression, SVG(0) actor gradient, entropy gradient, Retrace targets."""

import jax
import jax.numpy as jnp
import numpy as np

from poem.learner import LearnerConfig, Sequences, losses
from poem.learner.networks import Networks, init_actor, init_critic, make_networks

CONFIG = LearnerConfig(obs_dim=3, act_dim=2, actor_hidden=(16, 16), critic_hidden=(16, 16))


def test_critic_loss_zero_when_targets_equal_predictions():
    q = jnp.array([[1.0, -2.0, 3.0], [0.5, 0.0, 7.0]])
    mask = jnp.array([[True, True, False], [True, True, True]])
    assert float(losses.critic_regression_loss(q, q, mask)) == 0.0
    grad = jax.grad(lambda x: losses.critic_regression_loss(x, q, mask))(q)
    np.testing.assert_array_equal(grad, 0.0)
    # Masked-out entries do not count; valid errors of 2 give ½·4 = 2.
    target = q + jnp.array([[2.0, 2.0, 100.0], [2.0, 2.0, 2.0]])
    np.testing.assert_allclose(losses.critic_regression_loss(q, target, mask), 2.0)
    # The target is a constant (stop-gradient): only q gets a gradient.
    g_target = jax.grad(lambda t: losses.critic_regression_loss(q, t, mask))(target)
    np.testing.assert_array_equal(g_target, 0.0)


def test_full_critic_loss_zero_when_targets_are_its_own_predictions():
    nets = make_networks(CONFIG)
    critic = init_critic(jax.random.PRNGKey(0), CONFIG)
    seq = _random_sequences(jax.random.PRNGKey(1), batch=4, num_steps=5)
    critic_loss = jax.jit(lambda p, s, t: losses.critic_loss(nets, p, s, t))
    _, q = critic_loss(critic, seq, jnp.zeros((4, 5)))
    loss, _ = critic_loss(critic, seq, q)
    assert float(loss) == 0.0


# Q(o, a) = w·a: linear in the action, independent of the observation, no clipping.
LINEAR_CRITIC_NETS = Networks(
    actor=make_networks(CONFIG).actor,
    critic=lambda w, obs, action: jnp.sum(w * action, axis=-1),
    critic_heads=lambda w, obs, action: jnp.sum(w * action, axis=-1)[None],
)
OBS = jax.random.normal(jax.random.PRNGKey(1), (64, 3))
MASK = jnp.ones((64,), bool)


@jax.jit
def actor_value_and_grad(actor_params, critic_w, entropy_cost):
    def loss_fn(params):
        return losses.actor_loss(
            LINEAR_CRITIC_NETS,
            params,
            critic_w,
            OBS,
            MASK,
            jax.random.PRNGKey(2),
            entropy_cost=entropy_cost,
        )

    return jax.value_and_grad(loss_fn, has_aux=True)(actor_params)


@jax.jit
def policy_on_obs(actor_params):
    return LINEAR_CRITIC_NETS.actor(actor_params, OBS)


def tree_norm(tree):
    return jnp.sqrt(sum(jnp.sum(jnp.square(x)) for x in jax.tree.leaves(tree)))


def test_actor_gradient_increases_q_of_a_linear_critic():
    w = jnp.array([1.5, -0.7])
    params = init_actor(jax.random.PRNGKey(0), CONFIG)
    q_before = jnp.sum(w * policy_on_obs(params)[0], axis=-1)
    for _ in range(20):
        _, grads = actor_value_and_grad(params, w, 0.0)
        params = jax.tree.map(lambda p, g: p - 0.05 * g, params, grads)
    mean, _ = policy_on_obs(params)
    q_after = jnp.sum(w * mean, axis=-1)
    assert bool(jnp.all(q_after > q_before + 0.1)), (q_before, q_after)
    # The mean moved along sign(w).
    assert bool(jnp.all(mean[:, 0] > 0.1)) and bool(jnp.all(mean[:, 1] < -0.05))


def test_entropy_gradient_widens_the_policy():
    zero_critic = jnp.zeros(2)  # Q ≡ 0: only the entropy term acts
    actor = init_actor(jax.random.PRNGKey(0), CONFIG)
    (_, aux_before), grads = actor_value_and_grad(actor, zero_critic, 1.0)
    assert float(tree_norm(grads)) > 1e-3  # a real gradient, not a zero-mean estimator
    params = jax.tree.map(lambda p, g: p - 0.1 * g, actor, grads)
    _, scale_before = policy_on_obs(actor)
    _, scale_after = policy_on_obs(params)
    assert bool(jnp.all(scale_after > scale_before))
    (_, aux_after), _ = actor_value_and_grad(params, zero_critic, 1.0)
    assert float(aux_after.entropy) > float(aux_before.entropy)
    # Without the entropy cost the Q-free loss has no gradient at all.
    _, no_grads = actor_value_and_grad(actor, zero_critic, 0.0)
    assert float(tree_norm(no_grads)) == 0.0


def _random_sequences(key, batch, num_steps, obs_dim=3, act_dim=2):
    keys = jax.random.split(key, 4)
    steps = num_steps + 1
    return Sequences(
        obs=jax.random.normal(keys[0], (batch, steps, obs_dim)),
        action=jax.random.normal(keys[1], (batch, steps, act_dim)),
        log_prob=jax.random.normal(keys[2], (batch, steps)) - 2.0,
        reward=jax.random.normal(keys[3], (batch, steps)),
        discount=jnp.ones((batch, steps)),
        first=jnp.zeros((batch, steps), bool),
        mask=jnp.ones((batch, steps), bool),
    )


TARGET_ACTOR = init_actor(jax.random.PRNGKey(0), CONFIG)
TARGET_CRITIC = init_critic(jax.random.PRNGKey(1), CONFIG)


@jax.jit
def _targets_jit(actor, critic, seq):
    return losses.retrace_targets(
        make_networks(CONFIG),
        actor,
        critic,
        seq,
        jax.random.PRNGKey(3),
        discount=0.9,
        lambda_=0.95,
        reward_scale=0.5,
        num_value_samples=3,
    )


def _targets(seq):
    return _targets_jit(TARGET_ACTOR, TARGET_CRITIC, seq)


def test_retrace_targets_ignore_padding_and_respect_terminal_discount():
    # One episode ending at time 3 of a window of K = 5 transitions: o_3 is the final
    # observation (mask False), times 4, 5 are padding.
    seq = _random_sequences(jax.random.PRNGKey(7), batch=2, num_steps=5)
    mask = jnp.array([True, True, True, False, False, False])
    seq = seq._replace(mask=jnp.broadcast_to(mask, (2, 6)))
    truncated = seq._replace(discount=jnp.ones((2, 6)))
    terminated = seq._replace(discount=jnp.ones((2, 6)).at[:, 2].set(0.0))

    junk = jax.random.normal(jax.random.PRNGKey(9), (2, 2, 3)) * 100

    def perturb_padding(s):
        return s._replace(
            obs=s.obs.at[:, 4:].set(junk),
            action=s.action.at[:, 3:].set(5.0),
            reward=s.reward.at[:, 3:].set(1e3),
            log_prob=s.log_prob.at[:, 3:].set(-50.0),
        )

    def perturb_final_obs(s):
        return s._replace(obs=s.obs.at[:, 3].set(junk[:, 0]))

    for s in (truncated, terminated):
        a = _targets(s).target_tm1
        b = _targets(perturb_padding(s)).target_tm1
        np.testing.assert_allclose(a[:, :3], b[:, :3], rtol=1e-6)
    # Truncation bootstraps from V(o_3): changing o_3 changes G_2; termination does not.
    a, b = _targets(truncated), _targets(perturb_final_obs(truncated))
    assert not np.allclose(a.target_tm1[:, 2], b.target_tm1[:, 2])
    a, b = _targets(terminated), _targets(perturb_final_obs(terminated))
    np.testing.assert_allclose(a.target_tm1[:, 2], b.target_tm1[:, 2], rtol=1e-6)
    # G_2 = reward_scale · r_2 on termination.
    np.testing.assert_allclose(a.target_tm1[:, 2], 0.5 * terminated.reward[:, 2], rtol=1e-6)
    # The trace is cut at the final observation.
    np.testing.assert_array_equal(np.asarray(a.c_t)[:, 2:], 0.0)


def test_retrace_targets_of_one_step_sequences_are_the_one_step_td_target():
    # K = 1 (learner.sequence_length 1): no trace is left, G_0 = reward_scale · r_0 + γ · V(o_1)
    # with V(o_1) the mean of the target critic over the target actor's sampled actions (SAC's
    # target, without its entropy term).
    seq = _random_sequences(jax.random.PRNGKey(5), batch=4, num_steps=1)
    seq = seq._replace(discount=seq.discount.at[1, 0].set(0.0))  # row 1 terminates
    out = _targets(seq)
    assert out.target_tm1.shape == (4, 1) and out.c_t.shape == (4, 0)
    nets = make_networks(CONFIG)
    mean, scale = nets.actor(TARGET_ACTOR, seq.obs[:, 1:])
    eps = jax.random.normal(jax.random.PRNGKey(3), (3, *mean.shape))
    v = jnp.mean(nets.critic(TARGET_CRITIC, seq.obs[:, 1:], mean + scale * eps), axis=0)
    expected = 0.5 * seq.reward[:, :1] + 0.9 * seq.discount[:, :1] * v
    np.testing.assert_allclose(out.target_tm1, expected, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(out.target_tm1[1, 0], 0.5 * seq.reward[1, 0], rtol=1e-6)
