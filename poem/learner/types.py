"""Typed containers passed between the replay, the losses and the learner.

Time layout of one replayed sequence (``T = k + 1`` time steps, index ``t = 0 … k``)::

    obs[t]       o_t, the observation at time t (raw, un-normalised)
    action[t]    a_t, the behaviour action taken at o_t (unclipped Gaussian sample)
    log_prob[t]  log μ(a_t | o_t) under the behaviour policy (nats)
    reward[t]    r_t, the reward received after a_t (on the transition t → t+1)
    discount[t]  d_t ∈ {0, 1}: 0 iff the episode *terminated* on the transition t → t+1
                 (a truncation keeps d_t = 1: the target bootstraps from o_{t+1})
    first[t]     o_t is the first observation of an episode
    mask[t]      a_t is a real action: False at an episode's final observation (terminal or
                 truncated, which has no action) and on padding after it

Transition ``t`` (``0 ≤ t < k``) is valid iff ``mask[t]``; ``action``, ``log_prob``,
``reward`` and ``discount`` at positions with ``mask[t] = False`` are zeros. Fields at ``t = k``
other than ``obs``/``mask`` are only used as the bootstrap step.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp


class Sequences(NamedTuple):
    """One agent's batch of sequences: leading shape ``[B, T]`` (or ``[T]`` for one sequence)."""

    obs: jnp.ndarray  # f32[B, T, D]
    action: jnp.ndarray  # f32[B, T, A]
    log_prob: jnp.ndarray  # f32[B, T]
    reward: jnp.ndarray  # f32[B, T]
    discount: jnp.ndarray  # f32[B, T]
    first: jnp.ndarray  # bool[B, T]
    mask: jnp.ndarray  # bool[B, T]


class Batch(NamedTuple):
    """A population batch as sampled by :class:`poem.learner.replay.PopulationReplay`.

    Leading shape ``[P, B, T]`` for the sequence fields (see the module docstring for their
    time layout) plus ``ready: bool[P]``: which agents are trained by this batch (the others'
    rows are zeros and their state is left untouched by ``update``).
    """

    obs: jnp.ndarray  # f32[P, B, T, D]
    action: jnp.ndarray  # f32[P, B, T, A]
    log_prob: jnp.ndarray  # f32[P, B, T]
    reward: jnp.ndarray  # f32[P, B, T]
    discount: jnp.ndarray  # f32[P, B, T]
    first: jnp.ndarray  # bool[P, B, T]
    mask: jnp.ndarray  # bool[P, B, T]
    ready: jnp.ndarray  # bool[P]

    def sequences(self) -> Sequences:
        """The sequence fields (without ``ready``)."""
        return Sequences(
            self.obs,
            self.action,
            self.log_prob,
            self.reward,
            self.discount,
            self.first,
            self.mask,
        )
