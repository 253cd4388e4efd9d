"""Behaviour cloning of actors (poem.learner.cloning) and the learner's actor delay."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from poem import learner
from poem.learner.cloning import clone_actors
from poem.learner.networks import make_networks
from poem.learner.normalization import normalize

from .toy import random_batch, toy_config, toy_hparams

CONFIG = toy_config(obs_dim=4, act_dim=2)


def leaves_equal(a, b):
    return all(
        np.array_equal(x, y) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True)
    )


def agent_slice(tree, i):
    return jax.tree.map(lambda x: x[i], tree)


def _teacher(obs, sign):
    """A smooth nonlinear teacher in [-1, 1], different per agent."""
    return np.stack(
        [
            np.tanh(sign * (obs[..., 0] - 2 * obs[..., 1])),
            0.8 * np.sin(obs[..., 2] + sign * obs[..., 3]),
        ],
        axis=-1,
    )


def _demos(n=4096, seed=0):
    rng = np.random.default_rng(seed)
    # raw observations far from zero mean / unit variance: the normaliser matters
    obs = rng.normal(size=(2, n, CONFIG.obs_dim)) * [[[2.0, 0.5, 1.0, 3.0]]] + 5.0
    centred = (obs - obs.mean(axis=1, keepdims=True)) / obs.std(axis=1, keepdims=True)
    actions = np.stack([_teacher(centred[0], 1.0), _teacher(centred[1], -1.0)])
    return obs.astype(np.float32), actions.astype(np.float32)


def _mse(state, agent, obs, actions):
    nets = make_networks(CONFIG)
    params = agent_slice(state.actor_params, agent)
    norm = agent_slice(state.normalizer, agent)
    x = normalize(norm, jnp.asarray(obs))
    mean, scale = nets.actor(params, x)
    return float(jnp.mean(jnp.square(mean - actions))), np.asarray(scale)


@pytest.mark.slow
def test_cloning_fits_each_agent_to_its_own_teacher_and_leaves_others_alone():
    state = learner.init(jax.random.key(0), CONFIG, 3, toy_hparams(3))
    obs, actions = _demos()
    before = [_mse(state, i, obs[j], actions[j])[0] for j, i in enumerate((2, 0))]
    new, mse = clone_actors(
        state,
        np.array([2, 0]),
        obs,
        actions,
        jax.random.key(1),
        updates=1500,
        batch_size=128,
        learning_rate=3e-3,
        scale=0.1,
    )
    assert mse.shape == (2,) and np.all(mse < 0.01)
    after = [_mse(new, i, obs[j], actions[j]) for j, i in enumerate((2, 0))]
    for b, (a, scale) in zip(before, after, strict=True):
        assert a < 0.05 * b  # the untrained mean is ≈ 0: MSE ≈ the teacher's power
        assert np.allclose(scale, 0.1, rtol=0.2)  # pulled to the exploration scale
    # each agent learned its own teacher (the two teachers differ): agent 2 ≠ agent 0's data
    assert _mse(new, 2, obs[1], actions[1])[0] > 10 * after[0][0]
    # normaliser = the demonstrations' statistics; target actor = actor; Adam moments cleared
    for j, i in enumerate((2, 0)):
        assert np.allclose(new.normalizer.mean[i], obs[j].mean(axis=0), rtol=1e-5)
        assert np.allclose(new.normalizer.var[i], obs[j].var(axis=0), rtol=1e-4)
        assert float(new.normalizer.count[i]) == obs.shape[1]
        assert leaves_equal(
            agent_slice(new.target_actor_params, i), agent_slice(new.actor_params, i)
        )
        assert all(np.all(np.asarray(x)[i] == 0) for x in jax.tree.leaves(new.actor_opt_state))
    # agent 1 and every critic untouched
    for field in ("actor_params", "target_actor_params", "actor_opt_state", "normalizer"):
        assert leaves_equal(
            agent_slice(getattr(new, field), 1), agent_slice(getattr(state, field), 1)
        )
    assert leaves_equal(new.critic_params, state.critic_params)


@pytest.mark.slow
def test_cloning_is_deterministic_given_the_key():
    state = learner.init(jax.random.key(0), CONFIG, 2, toy_hparams(2))
    obs, actions = _demos(512)
    kw = dict(updates=50, batch_size=32)
    a, _ = clone_actors(state, np.arange(2), obs, actions, jax.random.key(5), **kw)
    b, _ = clone_actors(state, np.arange(2), obs, actions, jax.random.key(5), **kw)
    c, _ = clone_actors(state, np.arange(2), obs, actions, jax.random.key(6), **kw)
    assert leaves_equal(a.actor_params, b.actor_params)
    assert not leaves_equal(a.actor_params, c.actor_params)


@pytest.mark.parametrize(
    "bad, match",
    [
        (dict(agents=np.array([0, 0])), "distinct"),
        (dict(agents=np.array([0, 5])), "distinct ids"),
        (dict(obs=np.zeros((2, 8, 3), np.float32)), "obs has shape"),
        (dict(actions=np.zeros((2, 8, 3), np.float32)), "actions have shape"),
        (dict(obs=np.full((2, 8, 4), np.nan, np.float32)), "not finite"),
        (dict(scale=0.01), "min_scale"),
        (dict(scale=2.0), "max_scale"),
        (dict(updates=0), "updates"),
    ],
)
def test_cloning_rejects_bad_input(bad, match):
    state = learner.init(jax.random.key(0), CONFIG, 2, toy_hparams(2))
    args = dict(
        agents=np.arange(2),
        obs=np.zeros((2, 8, 4), np.float32),
        actions=np.zeros((2, 8, 2), np.float32),
        scale=0.1,
        updates=5,
    )
    args.update(bad)
    with pytest.raises(ValueError, match=match):
        clone_actors(
            state,
            args.pop("agents"),
            args.pop("obs"),
            args.pop("actions"),
            jax.random.key(0),
            **args,
        )


@pytest.mark.slow
def test_actor_delay_holds_the_actor_while_the_critic_learns():
    config = toy_config(actor_delay=3)
    state = learner.init(jax.random.key(0), config, 2, toy_hparams(2))
    rng = np.random.default_rng(0)
    history = [state]
    for _ in range(4):
        state, _ = learner.update(state, random_batch(rng, config, 2), toy_hparams(2))
        history.append(state)
    for s in history[1:4]:  # updates 1–3: actor and its optimiser frozen, critic moving
        assert leaves_equal(s.actor_params, history[0].actor_params)
        assert leaves_equal(s.actor_opt_state, history[0].actor_opt_state)
    assert not leaves_equal(history[1].critic_params, history[0].critic_params)
    assert not leaves_equal(history[4].actor_params, history[3].actor_params)  # update 4
    # without a delay the first update already moves the actor
    plain = toy_config()
    s0 = learner.init(jax.random.key(0), plain, 2, toy_hparams(2))
    s1, _ = learner.update(s0, random_batch(np.random.default_rng(0), plain, 2), toy_hparams(2))
    assert not leaves_equal(s1.actor_params, s0.actor_params)
    with pytest.raises(ValueError, match="actor_delay"):
        toy_config(actor_delay=-1)


@pytest.mark.slow
def test_the_anchor_is_the_cloned_actor_and_holds_the_policy_near_it(tmp_path):
    assert learner.init(jax.random.key(0), CONFIG, 2, toy_hparams(2)).anchor_params is None
    obs, actions = _demos(512)
    nets = make_networks(CONFIG)
    drift = {}
    for weight in (0.0, 100.0):
        config = toy_config(obs_dim=4, act_dim=2, anchor_weight=weight)
        state = learner.init(jax.random.key(0), config, 2, toy_hparams(2))
        if weight:
            assert leaves_equal(state.anchor_params, state.actor_params)
        state, _ = clone_actors(
            state, np.arange(2), obs, actions, jax.random.key(1), updates=200, batch_size=64
        )
        cloned = state.actor_params
        if weight:
            assert leaves_equal(state.anchor_params, cloned)
            assert leaves_equal(state.anchor_normalizer, state.normalizer)
            anchor_stats = state.anchor_normalizer
        rng = np.random.default_rng(0)
        # new experience moves the agent's statistics, not the anchor's
        state = learner.update_normalizer(
            state, np.zeros(64, np.int64), rng.normal(size=(64, 4)).astype(np.float32) - 3.0
        )
        for _ in range(30):
            state, metrics = learner.update(state, random_batch(rng, config, 2), toy_hparams(2))
        if weight:
            assert leaves_equal(state.anchor_params, cloned)  # frozen
            assert leaves_equal(state.anchor_normalizer, anchor_stats)
            assert not np.allclose(state.normalizer.mean[0], anchor_stats.mean[0])
            assert np.all(np.asarray(metrics.anchor_distance) >= 0)
            path = learner.save(state, tmp_path / "anchor.npz")
            assert leaves_equal(learner.load(path).anchor_params, cloned)
        else:
            assert np.all(np.asarray(metrics.anchor_distance) == 0)
        x = jnp.asarray(rng.normal(size=(256, 4)), jnp.float32)
        drift[weight] = float(
            jnp.mean(
                jnp.square(
                    nets.actor(agent_slice(state.actor_params, 0), x)[0]
                    - nets.actor(agent_slice(cloned, 0), x)[0]
                )
            )
        )
    assert drift[100.0] < 0.5 * drift[0.0]


def test_the_anchor_weight_decays_linearly():
    from poem.learner.svg0 import anchor_weight_at

    steps = jnp.array([0, 50, 100, 150])
    assert np.allclose(
        anchor_weight_at(toy_config(anchor_weight=2.0, anchor_decay_updates=100), steps),
        [2.0, 1.0, 0.0, 0.0],
    )
    assert np.allclose(anchor_weight_at(toy_config(anchor_weight=2.0), steps), 2.0)
    # the decay starts when the actor starts to move, after actor_delay updates
    delayed = toy_config(anchor_weight=2.0, anchor_decay_updates=100, actor_delay=50)
    assert np.allclose(anchor_weight_at(delayed, steps), [2.0, 2.0, 1.0, 0.0])
    with pytest.raises(ValueError, match="anchor_weight"):
        toy_config(anchor_weight=-1.0)
    with pytest.raises(ValueError, match="no anchor to decay"):
        toy_config(anchor_decay_updates=10)


@pytest.mark.slow
def test_the_clone_acts_as_fitted_through_act():
    config = toy_config(obs_dim=4, act_dim=2)
    state = learner.init(jax.random.key(0), config, 2, toy_hparams(2))
    obs, actions = _demos(2048)
    state, mse = clone_actors(
        state,
        np.arange(2),
        obs,
        actions,
        jax.random.key(1),
        updates=1500,
        batch_size=128,
        learning_rate=3e-3,
    )
    acted, _ = learner.act(
        state, np.zeros(256, np.int64), obs[0, :256], jax.random.key(2), deterministic=True
    )
    assert float(np.mean((np.asarray(acted) - actions[0, :256]) ** 2)) < 2 * float(mse[0]) + 1e-3
