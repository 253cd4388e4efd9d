"""Policy and critic networks as plain JAX pytrees (paper §2.1.1).

Parameters are nested dicts/lists of arrays; the apply functions are pure. Every function works on
one agent's parameters; the population learner stacks them on a leading axis and ``jax.vmap``-s.

Policy (actor)
    ``o → [Linear → LayerNorm → ELU]×L → Linear(2A) → (mean, scale)`` with
    ``mean = tanh(·)`` in ``[-1, 1]`` and ``log scale = log min_scale + log(max_scale /
    min_scale)·sigmoid(· + offset)`` (SAC's bounded log-std; or ``scale = min_scale + softplus(·
    + offset)`` with ``max_scale=None``), where the offset makes a zero pre-activation give
    :data:`~poem.learner.config.INIT_SCALE`. The policy is a *diagonal Gaussian*
    ``N(mean, diag(scale²))`` over ``R^A`` — it is **not** tanh-squashed: only its mean is bounded.
    A sampled action may leave ``[-1, 1]``; the environment clips it. Log-probabilities are the
    exact Gaussian log-densities of the *unclipped* sample (which is what the replay stores, so
    behaviour and target log-densities in the Retrace ratio ``π/μ`` refer to the same variable),
    and the entropy is the analytic Gaussian entropy ``Σ_i (½ log(2πe) + log scale_i)``.

Critic
    ``Q(o, a) = [Linear → LayerNorm → ELU]×L → Linear(1)`` on ``concat(o, clip(a, -1, 1))``. The
    critic sees the *clipped* action, i.e. the action the environment executes, so ``Q`` is flat
    outside the box, as the true action value is; the pathwise gradient through the clip is the
    exact (almost-everywhere) derivative of ``E_ε Q(o, clip(a(ε)))``.
    With ``num_critics = N ≥ 2`` the critic parameters are ``N`` such MLPs stacked on a leading
    axis; ``critic_heads`` gives every head's value and ``critic`` their minimum (clipped
    double-Q). With ``N = 1`` the parameters are one MLP and ``critic`` is its value.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from poem.learner.config import INIT_SCALE, LearnerConfig

Params = Any  # nested dict/list of arrays
LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)
_LN_EPS = 1e-5


def squash_action(squash: str, u: Any) -> Any:
    """The executed action in ``[-1, 1]`` of Gaussian sample(s) ``u`` (``LearnerConfig.squash``:
    ``"clip"`` or ``"tanh"``); numpy arrays stay numpy, jax arrays jax."""
    xp = jnp if isinstance(u, jax.Array) else np
    return xp.tanh(u) if squash == "tanh" else xp.clip(u, -1.0, 1.0)


def tanh_log_det(u: jnp.ndarray) -> jnp.ndarray:
    """``Σ_i log(1 − tanh² u_i)`` over the last axis, computed stably as
    ``2·(log 2 − u − softplus(−2u))``: the log-Jacobian of the squash, so that the entropy of
    ``tanh(u)`` is ``H[u] + E[tanh_log_det(u)]``."""
    return jnp.sum(2.0 * (math.log(2.0) - u - jax.nn.softplus(-2.0 * u)), axis=-1)


class Networks(NamedTuple):
    """Pure apply functions of one agent's networks.

    ``actor(params, obs[..., D]) -> (mean[..., A], scale[..., A])``;
    ``critic(params, obs[..., D], action[..., A]) -> q[...]`` (the minimum over the heads);
    ``critic_heads(params, obs, action) -> q[N, ...]`` (every head).
    Inputs are already normalised observations. Leading dimensions broadcast.
    """

    actor: Callable[[Params, jnp.ndarray], tuple[jnp.ndarray, jnp.ndarray]]
    critic: Callable[[Params, jnp.ndarray, jnp.ndarray], jnp.ndarray]
    critic_heads: Callable[[Params, jnp.ndarray, jnp.ndarray], jnp.ndarray]
    squash: str = "clip"
    """``LearnerConfig.squash``: how a Gaussian sample becomes the executed action."""


def _dense_init(key: jax.Array, fan_in: int, fan_out: int, scale: float = 1.0) -> dict:
    # Variance scaling (fan-in, truncated normal), the Haiku/Sonnet default.
    std = math.sqrt(scale / fan_in) / 0.87962566103423978
    w = std * jax.random.truncated_normal(key, -2.0, 2.0, (fan_in, fan_out), jnp.float32)
    return {"w": w, "b": jnp.zeros((fan_out,), jnp.float32)}


def _init_torso(key: jax.Array, in_dim: int, hidden: Sequence[int]) -> list:
    layers = []
    for width in hidden:
        key, sub = jax.random.split(key)
        layer = _dense_init(sub, in_dim, width)
        layer["ln_scale"] = jnp.ones((width,), jnp.float32)
        layer["ln_bias"] = jnp.zeros((width,), jnp.float32)
        layers.append(layer)
        in_dim = width
    return layers


def _apply_torso(layers: list, x: jnp.ndarray) -> jnp.ndarray:
    for layer in layers:
        x = x @ layer["w"] + layer["b"]
        mean = jnp.mean(x, axis=-1, keepdims=True)
        var = jnp.var(x, axis=-1, keepdims=True)
        x = (x - mean) * jax.lax.rsqrt(var + _LN_EPS) * layer["ln_scale"] + layer["ln_bias"]
        x = jax.nn.elu(x)
    return x


def init_actor(key: jax.Array, config: LearnerConfig) -> Params:
    """Actor parameters: ``{'torso': [layer...], 'head': {'w': [H, 2A], 'b': [2A]}}``."""
    k_torso, k_head = jax.random.split(key)
    torso = _init_torso(k_torso, config.obs_dim, config.actor_hidden)
    # Small output weights: the initial policy is ≈ N(0, INIT_SCALE²) everywhere.
    head = _dense_init(k_head, config.actor_hidden[-1], 2 * config.act_dim, scale=1e-4)
    return {"torso": torso, "head": head}


def init_critic(key: jax.Array, config: LearnerConfig) -> Params:
    """Critic parameters: ``{'torso': [layer...], 'head': {'w': [H, 1], 'b': [1]}}``, every leaf
    with a leading axis of ``num_critics`` if that is ≥ 2 (independently initialised heads)."""

    def one(k: jax.Array) -> Params:
        k_torso, k_head = jax.random.split(k)
        torso = _init_torso(k_torso, config.obs_dim + config.act_dim, config.critic_hidden)
        head = _dense_init(k_head, config.critic_hidden[-1], 1, scale=1e-2)
        return {"torso": torso, "head": head}

    if config.num_critics == 1:
        return one(key)
    return jax.vmap(one)(jax.random.split(key, config.num_critics))


def make_networks(config: LearnerConfig) -> Networks:
    """Apply functions for ``config`` (see the module docstring for the architecture)."""
    act_dim = config.act_dim
    squash = config.squash
    min_scale, max_scale = config.min_scale, config.max_scale
    if max_scale is None:
        # softplus(offset) + min_scale == INIT_SCALE
        offset = math.log(math.expm1(INIT_SCALE - min_scale))
    else:
        # log min_scale + log(max_scale / min_scale)·sigmoid(offset) == log INIT_SCALE
        log_min, log_range = math.log(min_scale), math.log(max_scale / min_scale)
        u = (math.log(INIT_SCALE) - log_min) / log_range
        offset = math.log(u / (1.0 - u))

    def actor(params: Params, obs: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
        h = _apply_torso(params["torso"], obs)
        out = h @ params["head"]["w"] + params["head"]["b"]
        # "clip": a tanh-bounded mean; "tanh": the mean of u, bounded by the squash after it
        mean = out[..., :act_dim] if squash == "tanh" else jnp.tanh(out[..., :act_dim])
        pre = out[..., act_dim:] + offset
        if max_scale is None:
            scale = min_scale + jax.nn.softplus(pre)
        else:
            scale = jnp.exp(log_min + log_range * jax.nn.sigmoid(pre))
        return mean, scale

    def one_critic(params: Params, obs: jnp.ndarray, action: jnp.ndarray) -> jnp.ndarray:
        action = squash_action(squash, action)
        x = jnp.concatenate(_broadcast_leading(obs, action), axis=-1)
        h = _apply_torso(params["torso"], x)
        return (h @ params["head"]["w"] + params["head"]["b"])[..., 0]

    if config.num_critics == 1:

        def critic_heads(params: Params, obs: jnp.ndarray, action: jnp.ndarray) -> jnp.ndarray:
            return one_critic(params, obs, action)[None]

        critic = one_critic
    else:

        def critic_heads(params: Params, obs: jnp.ndarray, action: jnp.ndarray) -> jnp.ndarray:
            return jax.vmap(one_critic, in_axes=(0, None, None))(params, obs, action)

        def critic(params: Params, obs: jnp.ndarray, action: jnp.ndarray) -> jnp.ndarray:
            return jnp.min(critic_heads(params, obs, action), axis=0)

    return Networks(actor=actor, critic=critic, critic_heads=critic_heads, squash=squash)


def _broadcast_leading(obs: jnp.ndarray, action: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    lead = jnp.broadcast_shapes(obs.shape[:-1], action.shape[:-1])
    return (
        jnp.broadcast_to(obs, lead + obs.shape[-1:]),
        jnp.broadcast_to(action, lead + action.shape[-1:]),
    )


def gaussian_log_prob(mean: jnp.ndarray, scale: jnp.ndarray, action: jnp.ndarray) -> jnp.ndarray:
    """``log N(action; mean, diag(scale²))`` summed over the last axis (nats); shape ``[...]``."""
    z = (action - mean) / scale
    return jnp.sum(-0.5 * jnp.square(z) - jnp.log(scale) - LOG_SQRT_2PI, axis=-1)


def gaussian_entropy(scale: jnp.ndarray) -> jnp.ndarray:
    """Analytic entropy ``Σ_i (½ + ½ log 2π + log scale_i)`` of a diagonal Gaussian (nats)."""
    return jnp.sum(0.5 + LOG_SQRT_2PI + jnp.log(scale), axis=-1)
