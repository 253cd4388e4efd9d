"""Acting for a whole match batch in one jitted call, grouped by agent.

:func:`poem.learner.svg0.act` gathers each row's actor parameters (row-wise weights: B copies of
an MLP); with 256×256 networks that gather dominates (≈9 ms for 32 rows of 16 agents). Here the
rows are scattered into a padded ``[P, R, D]`` block (R = the most rows any agent has, rounded up
to a power of two so that few shapes compile) and every agent's actor runs once on its own rows
with a batched matmul; the results are gathered back. Same distribution as ``svg0.act``.
"""

from __future__ import annotations

import functools

import jax
import numpy as np

from poem.learner.networks import gaussian_log_prob
from poem.learner.svg0 import PolicyParams, actor_head


@functools.partial(jax.jit, static_argnames=("deterministic",))
def _act_padded(policy: PolicyParams, obs_pad, key, deterministic: bool):
    mean, scale = jax.vmap(actor_head(policy.config))(policy.actor_params, policy.normalizer,
                                                      obs_pad)
    if deterministic:
        action = mean
    else:
        action = mean + scale * jax.random.normal(key, mean.shape, mean.dtype)
    return action, gaussian_log_prob(mean, scale, action)


def act_grouped(policy: PolicyParams, agent_ids: np.ndarray, obs: np.ndarray, key: jax.Array,
                deterministic: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """``(action f32[B, A], log_prob f32[B])`` for rows acted by ``agent_ids`` (int[B])."""
    agent_ids = np.asarray(agent_ids, dtype=np.int64)
    p = policy.num_agents
    if agent_ids.size and (agent_ids.min() < 0 or agent_ids.max() >= p):
        raise ValueError(f"act_grouped: agent_ids must lie in [0, {p}), got {agent_ids}")
    counts = np.bincount(agent_ids, minlength=p)
    r = 1 << int(np.ceil(np.log2(max(1, counts.max(initial=1)))))
    order = np.argsort(agent_ids, kind="stable")
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    rank = np.empty_like(agent_ids)
    rank[order] = np.arange(len(agent_ids)) - starts[agent_ids[order]]
    obs_pad = np.zeros((p, r, obs.shape[-1]), np.float32)
    obs_pad[agent_ids, rank] = obs
    action, log_prob = _act_padded(policy, obs_pad, key, deterministic=bool(deterministic))
    action, log_prob = np.asarray(action), np.asarray(log_prob)
    return action[agent_ids, rank], log_prob[agent_ids, rank]
