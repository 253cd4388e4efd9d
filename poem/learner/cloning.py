"""Behaviour cloning: warm-start agents' actors from demonstrations (issue "learning to sumo").

:func:`clone_actors` fits the selected agents' policy means to demonstrated actions by
regression (mean squared error on the tanh-bounded mean, optax Adam on random minibatches) and,
in the same loss, their log-scale to a chosen exploration scale, so that a warm-started agent
explores around the demonstrated behaviour with a known noise level. It also sets those agents'
observation statistics to the demonstrations' (the actor was fitted on observations normalised
by them), copies the fitted actor into the target actor (and, with these statistics, into
the anchor, if the learner has one: ``LearnerConfig.anchor_weight``) and clears the actor's
Adam moments.
The critics are untouched: ``LearnerConfig.actor_delay`` lets them learn the cloned policy's
values before the actor follows their gradient.

All agents are fitted in one jitted ``lax.scan`` over the updates, vmapped over the selected
agents (each on its own demonstrations); a deterministic function of ``key`` and the data.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import optax

from poem.learner.config import LearnerConfig
from poem.learner.networks import make_networks, squash_action
from poem.learner.normalization import NormalizerState, normalize
from poem.learner.svg0 import LearnerState, _adam, _raw_key

ACTION_LIMIT = 0.999
"""Demonstrated actions are clipped to ±this before regression (the mean is a tanh)."""


@functools.partial(jax.jit, static_argnames=("config", "updates", "batch_size"))
def _fit(
    actor_params,
    normalizer: NormalizerState,
    obs,
    actions,
    keys,
    *,
    config: LearnerConfig,
    updates: int,
    batch_size: int,
    learning_rate: float,
    log_scale: float,
):
    nets = make_networks(config)
    opt = optax.adam(learning_rate)

    def one(params, norm, obs, actions, key):
        x_all = normalize(norm, obs)  # as act() will see them

        def loss_fn(p, x, a):
            mean, scale = nets.actor(p, x)
            return jnp.mean(jnp.square(squash_action(config.squash, mean) - a)) + jnp.mean(
                jnp.square(jnp.log(scale) - log_scale)
            )

        def step(carry, k):
            p, s = carry
            idx = jax.random.randint(k, (batch_size,), 0, obs.shape[0])
            loss, grads = jax.value_and_grad(loss_fn)(p, x_all[idx], actions[idx])
            upd, s = opt.update(grads, s, p)
            return (optax.apply_updates(p, upd), s), loss

        (params, _), losses = jax.lax.scan(
            step, (params, opt.init(params)), jax.random.split(key, updates)
        )
        mean, _ = nets.actor(params, x_all)
        return params, losses, jnp.mean(jnp.square(squash_action(config.squash, mean) - actions))

    return jax.vmap(one)(actor_params, normalizer, obs, actions, keys)


def clone_actors(
    state: LearnerState,
    agents: np.ndarray,
    obs: np.ndarray,
    actions: np.ndarray,
    key: jax.Array,
    *,
    updates: int,
    batch_size: int = 256,
    learning_rate: float = 1e-3,
    scale: float = 0.1,
) -> tuple[LearnerState, np.ndarray]:
    """Behaviour-clone ``agents`` (K distinct ids) on demonstrations; see the module docstring.

    Args:
      state: the population's learning state.
      agents: int[K] the agents to warm-start.
      obs: f32[K, N, D] raw observations, ``obs[i]`` seen by the demonstrator in agent
        ``agents[i]``'s body.
      actions: f32[K, N, A] the demonstrated actions (clipped to ±``ACTION_LIMIT``).
      key: PRNG key of the minibatches.
      updates: Adam steps per agent; batch_size: minibatch size; learning_rate: Adam's.
      scale: the exploration scale the fitted policy's standard deviation is pulled towards,
        inside ``[config.min_scale, config.max_scale]``.

    Returns:
      the new state and f32[K] each agent's final mean squared error of the mean on all its
      demonstrations.
    """
    config = state.config
    agents = np.asarray(agents, dtype=np.int64).reshape(-1)
    obs = np.asarray(obs, dtype=np.float32)
    actions = np.asarray(actions, dtype=np.float32)
    k = len(agents)
    if len(set(agents.tolist())) != k or (
        k and (agents.min() < 0 or agents.max() >= state.num_agents)
    ):
        raise ValueError(
            f"clone_actors: agents must be distinct ids in [0, {state.num_agents}), "
            f"got {agents.tolist()}"
        )
    if obs.ndim != 3 or obs.shape[0] != k or obs.shape[2] != config.obs_dim:
        raise ValueError(
            f"clone_actors: obs has shape {obs.shape}, expected ({k}, N, {config.obs_dim})"
        )
    if actions.shape != obs.shape[:2] + (config.act_dim,):
        raise ValueError(
            f"clone_actors: actions have shape {actions.shape}, expected "
            f"{obs.shape[:2] + (config.act_dim,)}"
        )
    if obs.shape[1] < 1 or not (np.isfinite(obs).all() and np.isfinite(actions).all()):
        raise ValueError("clone_actors: the demonstrations are empty or not finite")
    if updates < 1 or batch_size < 1 or not learning_rate > 0:
        raise ValueError(
            f"clone_actors: updates ({updates}) and batch_size ({batch_size}) must "
            f"be >= 1 and learning_rate ({learning_rate}) > 0"
        )
    hi = np.inf if config.max_scale is None else config.max_scale
    if not config.min_scale < scale < hi:
        raise ValueError(
            f"clone_actors: scale={scale!r} must lie strictly between the "
            f"learner's min_scale ({config.min_scale}) and max_scale ({hi})"
        )
    if k == 0:
        return state, np.zeros(0, np.float32)
    actions = np.clip(actions, -ACTION_LIMIT, ACTION_LIMIT)
    n = obs.shape[1]
    normalizer = NormalizerState(
        count=jnp.full((k,), float(n), jnp.float32),
        mean=jnp.asarray(obs.mean(axis=1)),
        var=jnp.asarray(obs.var(axis=1)),
    )
    idx = jnp.asarray(agents)
    sub = jax.tree.map(lambda x: x[idx], state.actor_params)
    keys = jax.random.split(_raw_key(key), k)
    fitted, _, mse = _fit(
        sub,
        normalizer,
        jnp.asarray(obs),
        jnp.asarray(actions),
        keys,
        config=config,
        updates=int(updates),
        batch_size=int(batch_size),
        learning_rate=float(learning_rate),
        log_scale=float(np.log(scale)),
    )

    def put(whole, part):
        return whole.at[idx].set(part)

    actor = jax.tree.map(put, state.actor_params, fitted)
    fresh_opt = jax.vmap(_adam().init)(fitted)
    new = dataclasses.replace(
        state,
        actor_params=actor,
        target_actor_params=jax.tree.map(put, state.target_actor_params, fitted),
        actor_opt_state=jax.tree.map(put, state.actor_opt_state, fresh_opt),
        normalizer=jax.tree.map(put, state.normalizer, normalizer),
        anchor_params=(
            None if state.anchor_params is None else jax.tree.map(put, state.anchor_params, fitted)
        ),
        anchor_normalizer=(
            None
            if state.anchor_normalizer is None
            else jax.tree.map(put, state.anchor_normalizer, normalizer)
        ),
    )
    return new, np.asarray(mse)
