"""Pure SVG(0) + Retrace losses for one agent (paper §2.1.1).

* Critic: regression of ``Q_θ(o_t, a_t)`` onto stop-gradient Retrace targets (Munos et al. 2016)
  computed with the *target* networks: ``V(o) = E_{a~π_target} Q_target(o, a)`` estimated with a
  few sampled actions, correction terms ``Q_target(o_t, a_t)`` at the behaviour actions, and
  traces ``c_t = λ min(1, π_target(a_t|o_t) / μ(a_t|o_t))``. ``V`` is the plain (not
  entropy-augmented) expectation: the entropy only regularises the policy.
* Actor: SVG(0) (Heess et al. 2015, "Learning Continuous Control Policies by Stochastic Value
  Gradients"), the pathwise gradient through the reparameterised action
  ``a(ε) = mean(o) + scale(o)·ε``, ``ε ~ N(0, I)``::

      L_π = −E_o [ E_ε Q_θ(o, a(ε)) + α H[π(·|o)] ]

  with the *analytic* Gaussian entropy ``H``, which has a real gradient with respect to the
  scale (``∂H/∂log scale_i = 1``). (Acme's SVG0 writes the entropy term as a stop-gradient
  log-probability, whose expected gradient is zero; that is deliberately not done here.)

All functions take one agent's parameters and a batch of sequences with leading shape
``[B, T]`` (``T = K + 1``) whose observations are already normalised; the population learner
``vmap``-s them over agents.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp

from poem.learner.networks import (
    Networks,
    Params,
    gaussian_entropy,
    gaussian_log_prob,
    tanh_log_det,
)
from poem.learner.retrace import retrace_continuous
from poem.learner.types import Sequences


def masked_mean(x: jnp.ndarray, mask: jnp.ndarray) -> jnp.ndarray:
    """``Σ x·mask / max(Σ mask, 1)`` over all axes."""
    mask = mask.astype(x.dtype)
    return jnp.sum(x * mask) / jnp.maximum(jnp.sum(mask), 1.0)


class RetraceTargets(NamedTuple):
    """Output of :func:`retrace_targets`; shapes ``[B, K]`` (times 0 … K-1) unless stated."""

    target_tm1: jnp.ndarray  # f32[B, K] stop-gradient Retrace targets G_0 … G_{K-1}
    v_t: jnp.ndarray  # f32[B, K] V(o_t) for times 1 … K
    q_t: jnp.ndarray  # f32[B, K-1] Q_target(o_t, a_t) at the behaviour actions, times 1 … K-1
    c_t: jnp.ndarray  # f32[B, K-1] traces for times 1 … K-1 (0 where cut)


def retrace_targets(
    networks: Networks,
    target_actor_params: Params,
    target_critic_params: Params,
    seq: Sequences,
    key: jax.Array,
    *,
    discount: jnp.ndarray | float,
    lambda_: jnp.ndarray | float,
    reward_scale: float,
    num_value_samples: int,
) -> RetraceTargets:
    """Retrace targets for a batch ``[B, T]`` of sequences, all computed with target networks.

    Args:
      networks: apply functions.
      target_actor_params, target_critic_params: one agent's target parameters.
      seq: sequences with normalised ``obs`` f32[B, T, D] (layout in :mod:`poem.learner.types`).
      key: PRNG key for the ``num_value_samples`` actions per state that estimate V.
      discount: γ (scalar); multiplied by ``seq.discount`` (0 on termination).
      lambda_: Retrace λ (scalar); the trace is additionally cut where ``seq.mask`` is False.
      reward_scale: multiplies ``seq.reward``.
      num_value_samples: actions sampled per state for ``V(o) = E_π Q(o, ·)``.
    """
    obs, action = seq.obs, seq.action
    num_steps = obs.shape[-2] - 1  # K transitions
    if num_steps < 1:
        raise ValueError(f"retrace_targets: need T >= 2 time steps, got obs shape {obs.shape}")
    obs_t = obs[..., 1:, :]  # times 1 … K
    mean_t, scale_t = networks.actor(target_actor_params, obs_t)
    eps = jax.random.normal(key, (num_value_samples, *mean_t.shape), mean_t.dtype)
    v_t = jnp.mean(networks.critic(target_critic_params, obs_t, mean_t + scale_t * eps), axis=0)

    # Behaviour actions at times 1 … K-1 (correction terms and importance ratios).
    a_t = action[..., 1:num_steps, :]
    q_t = networks.critic(target_critic_params, obs[..., 1:num_steps, :], a_t)
    log_pi_t = gaussian_log_prob(
        mean_t[..., : num_steps - 1, :], scale_t[..., : num_steps - 1, :], a_t
    )
    log_rhos = log_pi_t - seq.log_prob[..., 1:num_steps]
    # Cut the trace where no action of the episode follows (final observation / padding); the
    # discount stays, so truncations still bootstrap from V (see poem.learner.retrace).
    lambda_t = lambda_ * seq.mask[..., 1:num_steps].astype(jnp.float32)

    r_t = reward_scale * seq.reward[..., :num_steps]
    discount_t = discount * seq.discount[..., :num_steps]
    num_rows = math.prod(v_t.shape[:-1])

    def flat(x: jnp.ndarray) -> jnp.ndarray:  # any leading dims -> [N, time]
        return x.reshape((num_rows, x.shape[-1]))

    # retrace_continuous returns target − q_tm1; with q_tm1 = 0 it is the target itself.
    target = jax.vmap(retrace_continuous)(
        jnp.zeros((num_rows, num_steps), v_t.dtype),
        flat(q_t),
        flat(v_t),
        flat(r_t),
        flat(discount_t),
        flat(log_rhos),
        flat(lambda_t),
    ).reshape(v_t.shape)
    c_t = lambda_t * jnp.exp(jnp.minimum(log_rhos, 0.0))  # the traces used, for diagnostics
    return RetraceTargets(jax.lax.stop_gradient(target), v_t, q_t, c_t)


def critic_regression_loss(
    q_tm1: jnp.ndarray, target_tm1: jnp.ndarray, mask: jnp.ndarray
) -> jnp.ndarray:
    """``½ · masked mean of (stop_gradient(target) − q)²`` over valid transitions."""
    td = jax.lax.stop_gradient(target_tm1) - q_tm1
    return 0.5 * masked_mean(jnp.square(td), mask)


def critic_loss(
    networks: Networks, critic_params: Params, seq: Sequences, target_tm1: jnp.ndarray
) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Critic loss on the ``K`` transitions of each sequence, summed over the critic heads (each
    regressed onto the same targets); returns ``(loss, q_tm1[B, K])``, ``q_tm1`` the mean over
    the heads."""
    num_steps = seq.obs.shape[-2] - 1
    q_heads = networks.critic_heads(
        critic_params, seq.obs[..., :num_steps, :], seq.action[..., :num_steps, :]
    )
    mask = seq.mask[..., :num_steps]
    loss = jnp.sum(jnp.stack([critic_regression_loss(q, target_tm1, mask) for q in q_heads]))
    return loss, jnp.mean(q_heads, axis=0)


class ActorAux(NamedTuple):
    """Diagnostics of :func:`actor_loss` (masked means over states)."""

    q: jnp.ndarray  # mean Q(o, a(ε))
    entropy: jnp.ndarray  # mean analytic entropy (nats)
    scale: jnp.ndarray  # mean policy standard deviation
    anchor: jnp.ndarray  # mean squared distance of the mean from the anchor's (0 without one)
    behaviour: jnp.ndarray  # the behaviour term before its weight (0 without one)


def actor_loss(
    networks: Networks,
    actor_params: Params,
    critic_params: Params,
    obs: jnp.ndarray,
    mask: jnp.ndarray,
    key: jax.Array,
    *,
    entropy_cost: jnp.ndarray | float,
    anchor_params: Params | None = None,
    anchor_weight: jnp.ndarray | float = 0.0,
    anchor_obs: jnp.ndarray | None = None,
    behaviour_actions: jnp.ndarray | None = None,
    behaviour_filter: jnp.ndarray | None = None,
    behaviour_weight: jnp.ndarray | float = 0.0,
) -> tuple[jnp.ndarray, ActorAux]:
    """SVG(0) loss ``−mean_o [Q(o, mean + scale·ε) + α·H[π(·|o)]]`` over states with ``mask``,
    plus ``β·mean_o ‖mean(o) − mean_anchor(o)‖²/A`` if ``anchor_params`` are given, plus
    ``w·mean_o f(o)·‖mean(o) − a(o)‖²/A`` if ``behaviour_actions`` and their filter are given
    (the CRR term of ``LearnerConfig.behaviour_weight``).

    Args:
      obs: f32[..., D] normalised observations; mask: bool[...] which states count.
      key: PRNG key for ε (one sample per state).
      entropy_cost: α ≥ 0.
      anchor_params: a frozen actor whose means the policy's are pulled towards, or None.
      anchor_weight: β ≥ 0.
      anchor_obs: the same states as the anchor sees them (normalised with its own
        statistics); None: ``obs``.
      behaviour_actions: f32[..., A] actions (Gaussian samples) to regress the means onto, or
        None; behaviour_filter: f[...] ≥ 0, each state's weight ``f`` in that term (e.g. 1 where
        the action's advantage is positive, else 0); behaviour_weight: w ≥ 0.
    Gradients flow into ``actor_params`` only (critic and anchor parameters are held fixed).
    """
    mean, scale = networks.actor(actor_params, obs)
    eps = jax.random.normal(key, mean.shape, mean.dtype)
    action = mean + scale * eps
    q = networks.critic(jax.lax.stop_gradient(critic_params), obs, action)
    entropy = gaussian_entropy(scale)
    if networks.squash == "tanh":  # the executed action's entropy (one-sample Jacobian term)
        entropy = entropy + tanh_log_det(action)
    loss = -masked_mean(q + entropy_cost * entropy, mask)
    if anchor_params is None:
        anchor = jnp.zeros((), mean.dtype)
    else:
        anchor_mean, _ = networks.actor(
            jax.lax.stop_gradient(anchor_params), obs if anchor_obs is None else anchor_obs
        )
        anchor = masked_mean(jnp.mean(jnp.square(mean - anchor_mean), axis=-1), mask)
        loss = loss + anchor_weight * anchor
    if behaviour_actions is None or behaviour_filter is None:
        behaviour = jnp.zeros((), mean.dtype)
    else:
        sq = jnp.mean(jnp.square(mean - jax.lax.stop_gradient(behaviour_actions)), axis=-1)
        behaviour = masked_mean(jax.lax.stop_gradient(behaviour_filter) * sq, mask)
        loss = loss + behaviour_weight * behaviour
    aux = ActorAux(
        q=masked_mean(q, mask),
        entropy=masked_mean(entropy, mask),
        scale=masked_mean(jnp.mean(scale, axis=-1), mask),
        anchor=anchor,
        behaviour=behaviour,
    )
    return loss, aux
