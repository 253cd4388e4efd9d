"""Population-vectorised SVG(0) learner with Retrace critics and sequence replay (paper §2.1.1).

Modules (pure core; only :mod:`~poem.learner.replay` and :mod:`~poem.learner.checkpoint` touch
host memory or files):

* :mod:`~poem.learner.config` — :class:`LearnerConfig` (static), :class:`HParams` (per-agent,
  evolved by PBT), :func:`default_hparams`.
* :mod:`~poem.learner.networks` — actor (diagonal Gaussian, tanh-bounded mean) and critic MLPs.
* :mod:`~poem.learner.retrace` — :func:`retrace_continuous` over one sequence (Munos et al. 2016).
* :mod:`~poem.learner.losses` — Retrace targets, critic regression, SVG(0) actor loss.
* :mod:`~poem.learner.replay` — :class:`PopulationReplay`, streams → per-agent sequences.
* :mod:`~poem.learner.svg0` — :class:`LearnerState`, :func:`init`, :func:`update`, :func:`act`,
  :func:`update_normalizer`, :func:`copy_agent`, :func:`policy_params`.
* :mod:`~poem.learner.checkpoint` — atomic :func:`save` / :func:`load`.

Training loop (one process; ``P`` agents, ``M`` streams)::

    state = learner.init(jax.random.key(seed), config, P, hparams)
    replay = learner.PopulationReplay(P, config)
    policy = learner.policy_params(state)               # frozen snapshot for acting
    while training:
        action, log_prob = learner.act(policy, agent_ids, obs, key)   # the Gaussian sample u
        executed = squash_action(config.squash, action)              # what the env gets
        ... step the matches with the actions ...
        replay.add(stream_ids, agent_ids, obs, action, log_prob, reward, discount, next_obs, last)
        state = learner.update_normalizer(state, agent_ids, obs)
        while (due := replay.updates_due()).any():
            batch = replay.sample(np_rng, agents=due > 0)
            state, metrics = learner.update(state, batch, hparams)
        policy = learner.policy_params(state)
"""

from poem.learner.checkpoint import load, save
from poem.learner.config import HParams, LearnerConfig, check_hparams, default_hparams
from poem.learner.networks import Networks, gaussian_entropy, gaussian_log_prob, make_networks
from poem.learner.normalization import NormalizerState
from poem.learner.replay import PopulationReplay
from poem.learner.retrace import general_off_policy_returns_from_q_and_v, retrace_continuous
from poem.learner.svg0 import (
    LearnerState,
    Metrics,
    PolicyParams,
    act,
    copy_agent,
    init,
    policy_params,
    select_agents,
    state_shapes,
    update,
    update_normalizer,
)
from poem.learner.types import Batch, Sequences

__all__ = [
    "Batch",
    "HParams",
    "LearnerConfig",
    "LearnerState",
    "Metrics",
    "Networks",
    "NormalizerState",
    "PolicyParams",
    "PopulationReplay",
    "Sequences",
    "act",
    "check_hparams",
    "copy_agent",
    "default_hparams",
    "gaussian_entropy",
    "gaussian_log_prob",
    "general_off_policy_returns_from_q_and_v",
    "init",
    "load",
    "make_networks",
    "policy_params",
    "retrace_continuous",
    "save",
    "select_agents",
    "state_shapes",
    "update",
    "update_normalizer",
]
