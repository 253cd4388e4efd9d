"""Population SVG(0) learner with Retrace critics (paper §2.1.1), vectorised over agents.

All ``P`` agents' learning state lives in one pytree, :class:`LearnerState`, with every leaf
stacked on a leading agent axis. :func:`update` is ONE jitted call that performs one gradient
step for every agent whose ``Batch.ready`` flag is set: ``vmap`` over chunks of
``config.agents_per_chunk`` agents and a ``lax.map`` loop over the chunks, inside the same
compiled program. Agents with ``ready = False`` are left bit-for-bit unchanged (they still cost
compute: ``P`` agents always cost ``P`` updates). Hyperparameters are data
(:class:`~poem.learner.config.HParams`, arrays of shape ``(P,)``), so PBT edits them without
recompiling.

One update of one agent, on ``B`` sequences of ``K = k`` transitions:

1. normalise observations with the agent's frozen running statistics;
2. Retrace targets from the target networks (:func:`poem.learner.losses.retrace_targets`);
3. critic gradient of ``½ (G_t − Q_θ(o_t, a_t))²`` and SVG(0) actor gradient of
   ``−Q_θ(o, a(ε)) − α H[π(·|o)]`` at the sequences' valid states, both on the *pre-update*
   parameters;
4. per-network global-norm clipping, Adam (``optax.scale_by_adam``) scaled by the agent's own
   learning rate;
5. ``steps += 1``; every ``target_update_period`` updates the online networks are copied into the
   target networks (hard update). A step whose loss or gradient is not finite is skipped (the
   agent's state is kept; ``Metrics.nonfinite`` = 1).

Randomness: each agent carries its own PRNG key (``LearnerState.rng``, raw ``uint32[P, 2]``),
split on every update, so a run is a deterministic function of the ``init`` key and the batches.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax
from jax.typing import ArrayLike

from poem.learner import losses
from poem.learner.config import (
    ADAM_B1,
    ADAM_B2,
    ADAM_EPS,
    MAX_GRAD_NORM,
    HParams,
    LearnerConfig,
    check_hparams,
    default_hparams,
)
from poem.learner.networks import (
    Params,
    gaussian_log_prob,
    init_actor,
    init_critic,
    make_networks,
)
from poem.learner.normalization import (
    NormalizerState,
    init_normalizer,
    normalize,
    update_population,
)
from poem.learner.types import Batch, Sequences


@functools.partial(
    jax.tree_util.register_dataclass,
    data_fields=[
        "actor_params",
        "critic_params",
        "target_actor_params",
        "target_critic_params",
        "actor_opt_state",
        "critic_opt_state",
        "normalizer",
        "steps",
        "rng",
        "hparams",
        "anchor_params",
        "anchor_normalizer",
        "log_alpha",
        "alpha_opt_state",
    ],
    meta_fields=["config"],
)
@dataclasses.dataclass(frozen=True)
class LearnerState:
    """Learning state of ``P`` agents; every array leaf has a leading axis of size ``P``.

    Attributes:
      actor_params, critic_params: online networks (see :mod:`poem.learner.networks`).
      target_actor_params, target_critic_params: target networks used by the Retrace targets.
      actor_opt_state, critic_opt_state: ``optax.ScaleByAdamState`` (count i32[P], mu, nu).
      normalizer: :class:`NormalizerState` (count f32[P], mean f32[P, D], var f32[P, D]).
      steps: i32[P] number of updates applied to each agent.
      rng: u32[P, 2] each agent's PRNG key.
      hparams: :class:`HParams` last used (saved with checkpoints; ``update`` can override).
      config: the static :class:`LearnerConfig` (pytree metadata, not a leaf).
      anchor_params, anchor_normalizer: the frozen anchor actors and the observation statistics
        they normalise with, if ``config.anchor_weight > 0`` (see
        ``LearnerConfig.anchor_weight``; initially the actors themselves), else None (no
        leaves: configs without an anchor keep the checkpoint layout they always had). The
        anchor keeps its own statistics so that its behaviour, a function of the raw
        observation, does not drift as the agent's statistics follow new experience.
      log_alpha, alpha_opt_state: the learned entropy cost and its Adam state, if
        ``config.target_entropy`` is set, else None.
    """

    actor_params: Params
    critic_params: Params
    target_actor_params: Params
    target_critic_params: Params
    actor_opt_state: Any
    critic_opt_state: Any
    normalizer: NormalizerState
    steps: jnp.ndarray
    rng: jnp.ndarray
    hparams: HParams
    config: LearnerConfig
    anchor_params: Params | None = None
    anchor_normalizer: NormalizerState | None = None
    log_alpha: jnp.ndarray | None = None
    alpha_opt_state: Any = None

    @property
    def num_agents(self) -> int:
        """Population size ``P``."""
        return int(self.steps.shape[0])


@functools.partial(
    jax.tree_util.register_dataclass,
    data_fields=["actor_params", "normalizer"],
    meta_fields=["config"],
)
@dataclasses.dataclass(frozen=True)
class PolicyParams:
    """What acting needs: the ``P`` stacked actors and their frozen observation statistics."""

    actor_params: Params
    normalizer: NormalizerState
    config: LearnerConfig

    @property
    def num_agents(self) -> int:
        """Population size ``P``."""
        return int(self.normalizer.count.shape[0])


class Metrics(NamedTuple):
    """Per-agent diagnostics of one :func:`update`; each f32[P], NaN where ``ready`` is False."""

    critic_loss: jnp.ndarray  # ½ mean squared Retrace error per critic head (scaled units²)
    actor_loss: jnp.ndarray  # −mean (Q + α H)
    q_mean: jnp.ndarray  # mean Q_θ(o_t, a_t) over valid transitions
    target_abs_mean: jnp.ndarray  # mean |G_t| (watch for a diverging critic)
    entropy: jnp.ndarray  # mean policy entropy (nats)
    policy_scale: jnp.ndarray  # mean policy standard deviation
    trace_mean: jnp.ndarray  # mean Retrace trace c_t over valid steps
    critic_grad_norm: jnp.ndarray  # global norm before clipping (the largest head's)
    actor_grad_norm: jnp.ndarray  # global norm before clipping
    nonfinite: jnp.ndarray  # 1.0 if a non-finite loss/gradient made this agent skip the step
    anchor_distance: jnp.ndarray  # mean ‖μ − μ_anchor‖²/A (0 without an anchor)
    behaviour_share: jnp.ndarray  # share of the states in the CRR term (0 without it)
    entropy_cost: jnp.ndarray  # α of this update (hparams.entropy_cost, or the learned one)


# --------------------------------------------------------------------------------------------
# init


def _raw_key(key: jax.Array) -> jax.Array:
    if jax.dtypes.issubdtype(key.dtype, jax.dtypes.prng_key):
        return jax.random.key_data(key)
    key = jnp.asarray(key)
    if key.shape != (2,) or key.dtype != jnp.uint32:
        raise ValueError(
            f"key: expected a jax.random.key(...) or a raw uint32[2] PRNGKey, got "
            f"dtype {key.dtype} shape {key.shape}"
        )
    return key


def _adam() -> optax.GradientTransformation:
    return optax.scale_by_adam(b1=ADAM_B1, b2=ADAM_B2, eps=ADAM_EPS)


@functools.partial(jax.jit, static_argnums=(1, 2))
def _init_agents(key: jax.Array, config: LearnerConfig, num_agents: int, hparams: HParams):
    adam = _adam()

    auto_alpha = config.target_entropy is not None

    def one(agent_key, entropy_cost):
        k_actor, k_critic, k_rng = jax.random.split(agent_key, 3)
        log_alpha = jnp.log(jnp.maximum(jnp.asarray(entropy_cost, jnp.float32), 1e-12))
        actor = init_actor(k_actor, config)
        critic = init_critic(k_critic, config)
        return dict(
            actor_params=actor,
            critic_params=critic,
            target_actor_params=actor,
            target_critic_params=critic,
            actor_opt_state=adam.init(actor),
            critic_opt_state=adam.init(critic),
            normalizer=init_normalizer(config.obs_dim),
            steps=jnp.zeros((), jnp.int32),
            rng=k_rng,
            anchor_params=actor if config.anchor_weight > 0 else None,
            anchor_normalizer=init_normalizer(config.obs_dim) if config.anchor_weight > 0 else None,
            log_alpha=log_alpha if auto_alpha else None,
            alpha_opt_state=adam.init(log_alpha) if auto_alpha else None,
        )

    fields = jax.vmap(one)(jax.random.split(key, num_agents), hparams.entropy_cost)
    return LearnerState(**fields, hparams=hparams, config=config)


def init(
    key: jax.Array,
    config: LearnerConfig,
    num_agents: int,
    hparams: HParams | None = None,
) -> LearnerState:
    """Fresh state for ``num_agents`` independent agents (different initial weights each).

    Args:
      key: a ``jax.random.key`` or raw ``PRNGKey``; agent ``i``'s parameters and update keys
        derive from ``split(key, num_agents)[i]``.
      config: static learner configuration.
      num_agents: population size ``P``.
      hparams: initial per-agent hyperparameters (``default_hparams(P)`` if None).
    """
    if num_agents < 1:
        raise ValueError(f"init: num_agents={num_agents!r}, expected >= 1")
    hparams = default_hparams(num_agents) if hparams is None else hparams
    hparams = check_hparams(hparams, num_agents)
    return _init_agents(_raw_key(key), config, int(num_agents), hparams)


def state_shapes(config: LearnerConfig, num_agents: int) -> LearnerState:
    """The structure of ``init(key, config, num_agents)`` with ``jax.ShapeDtypeStruct`` leaves
    (no computation); used to validate checkpoints."""
    hparams = default_hparams(num_agents)
    return jax.eval_shape(
        lambda key, hp: _init_agents(key, config, int(num_agents), hp),
        jax.random.PRNGKey(0),
        hparams,
    )


# --------------------------------------------------------------------------------------------
# update


def _clip_by_global_norm(grads: Params, max_norm: float) -> tuple[Params, jnp.ndarray]:
    norm = jnp.sqrt(sum(jnp.sum(jnp.square(g)) for g in jax.tree.leaves(grads)))
    factor = jnp.where(norm > max_norm, max_norm / jnp.maximum(norm, 1e-12), 1.0)
    return jax.tree.map(lambda g: g * factor, grads), norm


def anchor_weight_at(config: LearnerConfig, steps: jnp.ndarray) -> jnp.ndarray:
    """β after ``steps`` updates: ``anchor_weight``, decayed linearly to 0 over the
    ``anchor_decay_updates`` updates that follow the ``actor_delay`` ones if that is > 0 (see
    :class:`LearnerConfig`)."""
    weight = jnp.float32(config.anchor_weight)
    if config.anchor_decay_updates:
        moving = jnp.maximum(steps - config.actor_delay, 0)
        weight = weight * jnp.clip(1.0 - moving / config.anchor_decay_updates, 0.0, 1.0)
    return weight


def _agent_update(
    state: LearnerState, seq: Sequences, ready: jnp.ndarray
) -> tuple[LearnerState, Metrics]:
    """One gradient step for ONE agent (unbatched leaves); vmapped by :func:`update`."""
    config = state.config
    hp = state.hparams
    nets = make_networks(config)
    adam = _adam()
    rng, key_value, key_actor = jax.random.split(state.rng, 3)

    raw_obs = seq.obs.astype(jnp.float32)
    obs = normalize(state.normalizer, raw_obs)
    seq = Sequences(
        obs=obs,
        action=seq.action.astype(jnp.float32),
        log_prob=seq.log_prob.astype(jnp.float32),
        reward=seq.reward.astype(jnp.float32),
        discount=seq.discount.astype(jnp.float32),
        first=seq.first.astype(bool),
        mask=seq.mask.astype(bool),
    )
    num_steps = obs.shape[-2] - 1
    step_mask = seq.mask[:, :num_steps]

    targets = losses.retrace_targets(
        nets,
        state.target_actor_params,
        state.target_critic_params,
        seq,
        key_value,
        discount=hp.discount,
        lambda_=hp.retrace_lambda,
        reward_scale=config.reward_scale,
        num_value_samples=config.num_value_samples,
    )

    def critic_objective(critic_params):
        return losses.critic_loss(nets, critic_params, seq, targets.target_tm1)

    (critic_loss, q_tm1), critic_grads = jax.value_and_grad(critic_objective, has_aux=True)(
        state.critic_params
    )

    anchor_weight = anchor_weight_at(config, state.steps)
    anchor_obs = None
    if state.anchor_normalizer is not None:
        anchor_obs = normalize(state.anchor_normalizer, raw_obs[:, :num_steps])

    entropy_cost = hp.entropy_cost if state.log_alpha is None else jnp.exp(state.log_alpha)
    behaviour_actions = behaviour_filter = None
    if config.behaviour_weight > 0:  # CRR's binary filter: 1[Q_target(o_t, a_t) > V(o_t)]
        advantaged = (targets.q_t > targets.v_t[:, : num_steps - 1]).astype(jnp.float32)
        behaviour_filter = jnp.concatenate([jnp.zeros_like(advantaged[:, :1]), advantaged], 1)
        behaviour_actions = seq.action[:, :num_steps]

    def actor_objective(actor_params):
        return losses.actor_loss(
            nets,
            actor_params,
            state.critic_params,
            obs[:, :num_steps],
            step_mask,
            key_actor,
            entropy_cost=entropy_cost,
            anchor_params=state.anchor_params,
            anchor_weight=anchor_weight,
            anchor_obs=anchor_obs,
            behaviour_actions=behaviour_actions,
            behaviour_filter=behaviour_filter,
            behaviour_weight=config.behaviour_weight,
        )

    (actor_loss, actor_aux), actor_grads = jax.value_and_grad(actor_objective, has_aux=True)(
        state.actor_params
    )

    if config.num_critics == 1:
        critic_grads, critic_grad_norm = _clip_by_global_norm(critic_grads, MAX_GRAD_NORM)
    else:  # each head is its own network: clipped on its own (leading axis = head)
        critic_grads, head_norms = jax.vmap(_clip_by_global_norm, in_axes=(0, None))(
            critic_grads, MAX_GRAD_NORM
        )
        critic_grad_norm = jnp.max(head_norms)
    actor_grads, actor_grad_norm = _clip_by_global_norm(actor_grads, MAX_GRAD_NORM)
    critic_dir, critic_opt_state = adam.update(critic_grads, state.critic_opt_state)
    actor_dir, actor_opt_state = adam.update(actor_grads, state.actor_opt_state)
    critic_params = jax.tree.map(lambda p, u: p - hp.critic_lr * u, state.critic_params, critic_dir)
    actor_params = jax.tree.map(lambda p, u: p - hp.actor_lr * u, state.actor_params, actor_dir)
    log_alpha, alpha_opt_state = state.log_alpha, state.alpha_opt_state
    if log_alpha is not None:  # SAC's temperature loss log α · (H − target), H held fixed
        alpha_grad = jax.lax.stop_gradient(actor_aux.entropy) - config.target_entropy
        alpha_dir, alpha_opt_state = adam.update(alpha_grad, alpha_opt_state)
        log_alpha = log_alpha - hp.actor_lr * alpha_dir
    if config.actor_delay:  # the critic learns alone for the first actor_delay updates
        actor_on = state.steps >= config.actor_delay
        actor_params, actor_opt_state, log_alpha, alpha_opt_state = jax.tree.map(
            lambda new, old: jnp.where(actor_on, new, old),
            (actor_params, actor_opt_state, log_alpha, alpha_opt_state),
            (state.actor_params, state.actor_opt_state, state.log_alpha, state.alpha_opt_state),
        )

    steps = state.steps + 1
    sync = (steps % jnp.maximum(hp.target_update_period, 1)) == 0
    target_actor_params = jax.tree.map(
        lambda new, old: jnp.where(sync, new, old), actor_params, state.target_actor_params
    )
    target_critic_params = jax.tree.map(
        lambda new, old: jnp.where(sync, new, old), critic_params, state.target_critic_params
    )

    updated = dataclasses.replace(
        state,
        actor_params=actor_params,
        critic_params=critic_params,
        target_actor_params=target_actor_params,
        target_critic_params=target_critic_params,
        actor_opt_state=actor_opt_state,
        critic_opt_state=critic_opt_state,
        steps=steps,
        rng=rng,
        log_alpha=log_alpha,
        alpha_opt_state=alpha_opt_state,
    )
    # A non-finite loss or gradient (e.g. a diverged critic) skips the step instead of
    # poisoning the parameters and Adam moments for good; Metrics.nonfinite reports it.
    finite = (
        jnp.isfinite(critic_loss)
        & jnp.isfinite(actor_loss)
        & jnp.isfinite(critic_grad_norm)
        & jnp.isfinite(actor_grad_norm)
    )
    apply = ready & finite
    new_state = jax.tree.map(lambda new, old: jnp.where(apply, new, old), updated, state)

    nan = jnp.float32(jnp.nan)
    trace_mask = seq.mask[:, 1:num_steps]
    metrics = Metrics(
        critic_loss=critic_loss / config.num_critics,  # per head, comparable across N
        actor_loss=actor_loss,
        q_mean=losses.masked_mean(q_tm1, step_mask),
        target_abs_mean=losses.masked_mean(jnp.abs(targets.target_tm1), step_mask),
        entropy=actor_aux.entropy,
        policy_scale=actor_aux.scale,
        trace_mean=losses.masked_mean(targets.c_t, trace_mask),
        critic_grad_norm=critic_grad_norm,
        actor_grad_norm=actor_grad_norm,
        nonfinite=(~finite).astype(jnp.float32),
        anchor_distance=actor_aux.anchor,
        behaviour_share=(
            jnp.float32(0.0)
            if behaviour_filter is None
            else losses.masked_mean(behaviour_filter[:, 1:], seq.mask[:, 1:num_steps])
        ),
        entropy_cost=jnp.asarray(entropy_cost, jnp.float32),
    )
    metrics = jax.tree.map(lambda m: jnp.where(ready, m.astype(jnp.float32), nan), metrics)
    return new_state, metrics


@jax.jit
def _update(state: LearnerState, batch: Batch) -> tuple[LearnerState, Metrics]:
    num_agents = state.num_agents
    chunk = min(state.config.agents_per_chunk or num_agents, num_agents)
    step = jax.vmap(_agent_update)
    args = (state, batch.sequences(), batch.ready)
    num_chunks, rest = divmod(num_agents, chunk)
    if num_chunks == 1 and rest == 0:
        return step(*args)
    # vmap within a chunk, lax.map (a sequential loop) over chunks: same per-agent results,
    # a working set of `chunk` agents (see LearnerConfig.agents_per_chunk).
    cut = num_chunks * chunk
    head = jax.tree.map(lambda x: x[:cut].reshape((num_chunks, chunk) + x.shape[1:]), args)
    out = jax.lax.map(lambda xs: step(*xs), head)
    out = jax.tree.map(lambda x: x.reshape((cut,) + x.shape[2:]), out)
    if rest:
        tail = step(*jax.tree.map(lambda x: x[cut:], args))
        out = jax.tree.map(lambda a, b: jnp.concatenate([a, b]), out, tail)
    return out


def _check_batch(state: LearnerState, batch: Batch) -> None:
    config = state.config
    num_agents = state.num_agents
    shape = tuple(np.shape(batch.obs))
    if len(shape) != 4 or shape[0] != num_agents or shape[3] != config.obs_dim or shape[2] < 2:
        raise ValueError(
            f"update: batch.obs has shape {shape}, expected ({num_agents}, B, T>=2, "
            f"{config.obs_dim})"
        )
    lead = shape[:3]
    expected = {
        "action": lead + (config.act_dim,),
        "log_prob": lead,
        "reward": lead,
        "discount": lead,
        "first": lead,
        "mask": lead,
        "ready": (num_agents,),
    }
    for name, want in expected.items():
        got = tuple(np.shape(getattr(batch, name)))
        if got != want:
            raise ValueError(f"update: batch.{name} has shape {got}, expected {want}")


def update(
    state: LearnerState, batch: Batch, hparams: HParams | None = None
) -> tuple[LearnerState, Metrics]:
    """One SVG(0)/Retrace step for every agent with ``batch.ready``; see the module docstring.

    Args:
      state: population state (``P`` agents).
      batch: :class:`~poem.learner.types.Batch` with leading ``[P, B, T]`` (from
        :meth:`PopulationReplay.sample`); numpy or jax arrays.
      hparams: per-agent hyperparameters (shape ``(P,)`` each); ``state.hparams`` if None. The
        values used are stored in the returned state.

    Returns:
      ``(new_state, metrics)``; :class:`Metrics` fields are f32[P] (NaN for agents not ready).
    """
    _check_batch(state, batch)
    if hparams is not None:
        hparams = check_hparams(hparams, state.num_agents)
        state = dataclasses.replace(state, hparams=hparams)
    return _update(state, batch)


# --------------------------------------------------------------------------------------------
# acting


def policy_params(state: LearnerState) -> PolicyParams:
    """The acting view of ``state`` (actors + observation statistics); a frozen snapshot."""
    return PolicyParams(state.actor_params, state.normalizer, state.config)


def actor_head(config: LearnerConfig):
    """``f(actor_params, normalizer_stats, obs[..., D]) -> (mean, scale)`` of ONE agent.

    Normalises the raw observation with the agent's frozen statistics and applies
    its actor; every acting path (row-gathered here, agent-grouped in
    :mod:`poem.runtime.acting`, the evaluations of :mod:`poem.analysis`) uses this one head.
    """
    nets = make_networks(config)

    def head(actor_params, stats, obs):
        return nets.actor(actor_params, normalize(stats, obs.astype(jnp.float32)))

    return head


@jax.jit
def policy_mean_scale(policy: PolicyParams, agent_ids, obs):
    """(mean, scale), each f32[B, A], of the Gaussian policy of agent ``agent_ids[n]`` at
    ``obs[n]``: each row gathers its agent's actor and statistics (one jitted call)."""
    take = functools.partial(jax.tree.map, lambda x: x[agent_ids])
    return jax.vmap(actor_head(policy.config))(
        take(policy.actor_params), take(policy.normalizer), obs
    )


@functools.partial(jax.jit, static_argnames=("deterministic",))
def _act(policy: PolicyParams, agent_ids, obs, key, deterministic: bool):
    mean, scale = policy_mean_scale(policy, agent_ids, obs)
    if deterministic:
        action = mean
    else:
        action = mean + scale * jax.random.normal(key, mean.shape, mean.dtype)
    return action, gaussian_log_prob(mean, scale, action)


def act(
    policy: LearnerState | PolicyParams,
    agent_ids: ArrayLike,
    obs: jnp.ndarray,
    key: jax.Array,
    deterministic: bool = False,
) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Actions for ``B`` rows, row ``n`` acted by agent ``agent_ids[n]``, in one jitted call.

    Each row gathers its agent's actor parameters and observation statistics (no Python loop
    over agents). Each distinct ``B`` compiles once. (For many rows per agent with large
    networks, ``poem.runtime.acting.act_grouped`` runs each agent once on its padded block of
    rows instead; same distribution.)

    Args:
      policy: a :class:`LearnerState` or a :func:`policy_params` snapshot.
      agent_ids: int[B] agent index per row, in ``[0, P)``.
      obs: f32[B, D] raw observations.
      key: PRNG key for the exploration noise (unused if ``deterministic``).
      deterministic: return the policy mean instead of a sample.

    Returns:
      ``action`` f32[B, A], the Gaussian sample ``u`` (store it in the replay; the environment
      gets ``networks.squash_action(config.squash, u)``, in ``[-1, 1]``), and ``log_prob``
      f32[B], its
      Gaussian log-density ``log π(action | obs)`` (at the mean if ``deterministic``).
    """
    if isinstance(policy, LearnerState):
        policy = policy_params(policy)
    config = policy.config
    agent_ids = np.asarray(agent_ids)
    obs_shape = tuple(np.shape(obs))
    if agent_ids.ndim != 1 or not np.issubdtype(agent_ids.dtype, np.integer):
        raise ValueError(
            f"act: agent_ids must be int[B], got dtype {agent_ids.dtype} shape {agent_ids.shape}"
        )
    if obs_shape != (agent_ids.shape[0], config.obs_dim):
        raise ValueError(
            f"act: obs has shape {obs_shape}, expected ({agent_ids.shape[0]}, {config.obs_dim})"
        )
    if agent_ids.size and (agent_ids.min() < 0 or agent_ids.max() >= policy.num_agents):
        raise ValueError(
            f"act: agent_ids must lie in [0, {policy.num_agents}), got "
            f"[{agent_ids.min()}, {agent_ids.max()}]"
        )
    return _act(
        policy,
        jnp.asarray(agent_ids, jnp.int32),
        jnp.asarray(obs),
        key,
        deterministic=bool(deterministic),
    )


# --------------------------------------------------------------------------------------------
# normaliser, PBT helpers


def _bucket(n: int) -> int:
    """Padded size for ``n`` rows (next power of two, at least 8) so few shapes compile."""
    return max(8, 1 << max(0, int(n) - 1).bit_length())


@jax.jit
def _update_stats(stats, agent_ids, obs, weights):
    return update_population(stats, agent_ids, obs.astype(jnp.float32), weights)


def _update_normalizer(state: LearnerState, agent_ids, obs, weights) -> LearnerState:
    # Only the statistics go through jit: jitting the whole state would copy every parameter
    # and optimiser buffer on each call (~80 MB per control step at the laptop preset).
    return dataclasses.replace(
        state, normalizer=_update_stats(state.normalizer, agent_ids, obs, weights)
    )


def update_normalizer(
    state: LearnerState, agent_ids: np.ndarray | jnp.ndarray, obs: np.ndarray | jnp.ndarray
) -> LearnerState:
    """Adds observations to the agents' running statistics (call with what the replay gets).

    Args:
      agent_ids: int[N] which agent each row belongs to; obs: f32[N, D] raw observations.
    Rows are padded (zero weight) to a power of two, so a varying ``N`` compiles only a few shapes.
    """
    agent_ids = np.asarray(agent_ids)
    obs = np.asarray(obs, np.float32)
    if agent_ids.ndim != 1 or obs.shape != (agent_ids.shape[0], state.config.obs_dim):
        raise ValueError(
            f"update_normalizer: agent_ids shape {agent_ids.shape} and obs shape "
            f"{obs.shape}; expected int[N] and [N, {state.config.obs_dim}]"
        )
    if agent_ids.size and (agent_ids.min() < 0 or agent_ids.max() >= state.num_agents):
        raise ValueError(
            f"update_normalizer: agent_ids must lie in [0, {state.num_agents}), got "
            f"[{agent_ids.min()}, {agent_ids.max()}]"
        )
    num = agent_ids.shape[0]
    size = _bucket(num)
    ids_pad = np.zeros(size, np.int32)
    ids_pad[:num] = agent_ids
    obs_pad = np.zeros((size, obs.shape[1]), np.float32)
    obs_pad[:num] = obs
    weights = np.zeros(size, np.float32)
    weights[:num] = 1.0
    return _update_normalizer(state, ids_pad, obs_pad, weights)


@jax.jit
def _copy_agent(state: LearnerState, src, dst) -> LearnerState:
    rng = state.rng
    copied = jax.tree.map(lambda x: x.at[dst].set(x[src]), state)
    return dataclasses.replace(copied, rng=rng)


def copy_agent(state: LearnerState, src: int | np.ndarray, dst: int | np.ndarray) -> LearnerState:
    """Agent ``dst`` becomes a copy of agent ``src`` (PBT inheritance, paper Algorithm 2).

    Copies online and target networks, both optimiser states, the observation statistics, the
    anchor (if any), the update counter and the hyperparameters (overwrite those afterwards for
    the coin-flip crossover, e.g. ``dataclasses.replace(state, hparams=...)`` or pass them to
    ``update``).
    ``dst`` keeps its own PRNG key so the two agents do not share noise. ``src``/``dst`` may be
    ints or equal-length int arrays (distinct destinations) to copy several agents at once.
    """
    src_a = np.atleast_1d(np.asarray(src))
    dst_a = np.atleast_1d(np.asarray(dst))
    num_agents = state.num_agents
    if src_a.shape != dst_a.shape or src_a.ndim != 1:
        raise ValueError(f"copy_agent: src {src_a.shape} and dst {dst_a.shape} must match")
    for name, arr in (("src", src_a), ("dst", dst_a)):
        if not np.issubdtype(arr.dtype, np.integer) or arr.min() < 0 or arr.max() >= num_agents:
            raise ValueError(f"copy_agent: {name}={arr.tolist()} must be ints in [0, {num_agents})")
    if len(np.unique(dst_a)) != len(dst_a):
        raise ValueError(f"copy_agent: dst={dst_a.tolist()} has duplicates")
    return _copy_agent(state, jnp.asarray(src_a, jnp.int32), jnp.asarray(dst_a, jnp.int32))


def select_agents(state: LearnerState, agent_ids: np.ndarray) -> LearnerState:
    """A smaller population holding agents ``agent_ids`` (in that order); everything is copied."""
    idx = jnp.asarray(np.atleast_1d(np.asarray(agent_ids)), jnp.int32)
    return jax.tree.map(lambda x: x[idx], state)
