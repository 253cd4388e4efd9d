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


def _mean_scale_padded(policy: PolicyParams, obs_pad):
    """Each agent's actor on its own padded rows: obs_pad f32[P, R, D] → (mean, scale)."""
    return jax.vmap(actor_head(policy.config))(policy.actor_params, policy.normalizer, obs_pad)


@functools.partial(jax.jit, static_argnames=("deterministic",))
def _act_padded(policy: PolicyParams, obs_pad, key, deterministic: bool):
    mean, scale = _mean_scale_padded(policy, obs_pad)
    if deterministic:
        action = mean
    else:
        action = mean + scale * jax.random.normal(key, mean.shape, mean.dtype)
    return action, gaussian_log_prob(mean, scale, action)


@jax.jit
def _act_padded_noise(policy: PolicyParams, obs_pad, noise_pad):
    mean, scale = _mean_scale_padded(policy, obs_pad)
    action = mean + scale * noise_pad
    return action, gaussian_log_prob(mean, scale, action)


def _ranks(groups: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Each row's position among the rows of its group (groups int[B], counts int[G])."""
    order = np.argsort(groups, kind="stable")
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    rank = np.empty_like(groups)
    rank[order] = np.arange(len(groups)) - starts[groups[order]]
    return rank


def _check_ids(agent_ids: np.ndarray, p: int, what: str) -> np.ndarray:
    """``agent_ids`` as int64, after checking that every id is one of the ``p`` agents."""
    agent_ids = np.asarray(agent_ids, dtype=np.int64)
    if agent_ids.size and (agent_ids.min() < 0 or agent_ids.max() >= p):
        raise ValueError(f"{what}: agent_ids must lie in [0, {p}), got {agent_ids}")
    return agent_ids


def _pow2(n: int) -> int:
    """The least power of two ≥ n (≥ 1): padded sizes, so that few shapes compile."""
    return 1 << int(np.ceil(np.log2(max(1, n))))


def act_grouped(
    policy: PolicyParams,
    agent_ids: np.ndarray,
    obs: np.ndarray,
    key: jax.Array | None,
    deterministic: bool = False,
    noise: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """``(action f32[B, A], log_prob f32[B])`` for rows acted by ``agent_ids`` (int[B]).

    ``noise`` f32[B, A]: each row's standard-normal noise, given (the action is then
    ``mean + scale · noise`` and ``key`` is unused); None: drawn from ``key``."""
    if noise is None and key is None:
        raise ValueError("act_grouped: give a key or the noise")
    p = policy.num_agents
    agent_ids = _check_ids(agent_ids, p, "act_grouped")
    counts = np.bincount(agent_ids, minlength=p)
    r = _pow2(counts.max(initial=1))
    rank = _ranks(agent_ids, counts)
    obs_pad = np.zeros((p, r, obs.shape[-1]), np.float32)
    obs_pad[agent_ids, rank] = obs
    if noise is None:
        action, log_prob = _act_padded(policy, obs_pad, key, deterministic=bool(deterministic))
    else:
        noise_pad = np.zeros((p, r, policy.config.act_dim), np.float32)
        noise_pad[agent_ids, rank] = noise
        action, log_prob = _act_padded_noise(policy, obs_pad, noise_pad)
    action, log_prob = np.asarray(action), np.asarray(log_prob)
    return action[agent_ids, rank], log_prob[agent_ids, rank]


ROWS_PER_BLOCK = 16
"""Rows per block of :func:`mean_scale_blocks`."""


@jax.jit
def _mean_scale_blocks(policy: PolicyParams, block_agent, obs_blocks):
    head = actor_head(policy.config)

    def one(args):
        agent, obs = args
        take = functools.partial(jax.tree.map, lambda x: x[agent])
        return head(take(policy.actor_params), take(policy.normalizer), obs)

    # one block at a time, every block the same matmul shape: a row's result cannot depend on
    # how many blocks there are, where its block is, or on the other rows of the call
    return jax.lax.map(one, (block_agent, obs_blocks))


def mean_scale_blocks(
    policy: PolicyParams, agent_ids: np.ndarray, obs: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``(mean, scale)``, each f32[B, A]: the Gaussian policy of agent ``agent_ids[n]`` at
    ``obs[n]`` (``svg0.policy_mean_scale``'s values, to float rounding), for evaluations.

    Each agent's rows are cut into blocks of :data:`ROWS_PER_BLOCK` (the last one padded), and
    the blocks run one after another, each its agent's actor as one matmul of a fixed shape.
    So a row's result depends only on its agent and its observation, bit for bit, whatever
    the batch (tested): evaluations keep their common random numbers across batch layouts.
    The per-row gather of ``svg0.policy_mean_scale`` has that property too but copies each
    row's weights: ≈15 ms per 128 rows of 256×256 actors, against ≈0.3 ms here.
    """
    agent_ids = _check_ids(agent_ids, policy.num_agents, "mean_scale_blocks")
    present, groups = np.unique(agent_ids, return_inverse=True)
    counts = np.bincount(groups, minlength=len(present))
    per_agent = -(-counts // ROWS_PER_BLOCK)
    block_agent = np.repeat(present, per_agent)
    first = np.concatenate([[0], np.cumsum(per_agent)[:-1]]).astype(np.int64)
    rank = _ranks(groups, counts)
    block, slot = first[groups] + rank // ROWS_PER_BLOCK, rank % ROWS_PER_BLOCK
    n_blocks = _pow2(len(block_agent))
    block_agent = np.concatenate([block_agent, np.zeros(n_blocks - len(block_agent), np.int64)])
    obs_blocks = np.zeros((n_blocks, ROWS_PER_BLOCK, np.shape(obs)[-1]), np.float32)
    obs_blocks[block, slot] = obs
    mean, scale = _mean_scale_blocks(policy, block_agent, obs_blocks)
    return np.asarray(mean)[block, slot], np.asarray(scale)[block, slot]
