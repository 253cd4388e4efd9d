"""Loading the agents of a finished (or running) run for evaluation (the impure shell).

A run's agents at evaluation time are those of its latest complete checkpoint: the population
(bodies, ratings, lineage) and the learner state of all ``P`` agents (actors and their frozen
observation statistics). :func:`load_run` returns them as one :class:`RunAgents`, whose
:meth:`RunAgents.act` acts for any rows of agent ids in one jitted call — the controllers of a
run can therefore drive any body of the ant topology (the paper's transplant test, §3.1, and
the hybrid bodies of the Shapley analysis, §3.2).

>>> run = load_run("runs/laptop-seed0")                       # doctest: +SKIP
>>> best = run.top("body_improving")                          # highest Elo
>>> actions = run.act(np.array([best.id, 0]), obs)            # (2, 8), mean actions

Errors name what is wrong: a missing run directory, a run without a complete checkpoint, an
agent id that is not in the run.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from poem import experiment
from poem.errors import UserError
from poem.experiment import ExperimentConfig
from poem.genotype import Genotype
from poem.learner import svg0
from poem.learner.networks import squash_action
from poem.pbt.population import Agent, Population, SubPopulation
from poem.runtime.acting import mean_scale_blocks
from poem.store.checkpoint import (
    latest_checkpoint,
    list_checkpoints,
    read_entry,
    read_manifest,
)
from poem.store.rundir import RunDir
from poem.train.state import AGENT_ENTRIES, decode_agents

ANALYSIS_ENTRIES = AGENT_ENTRIES
"""The checkpoint entries an analysis reads (and verifies): never the replay buffer."""


@dataclass(frozen=True)
class RunAgents:
    """The agents of one run as of one checkpoint.

    Attributes:
      run_dir: the run directory.
      config: the run's resolved experiment config (its ``sumo`` config is the game evaluated).
      population: the population of the checkpoint (bodies, final Elo ratings).
      policy: the acting view of the learner state of all ``P`` agents.
      checkpoint: the checkpoint directory loaded.
      total_frames: the run's frame clock at that checkpoint.
      anchor: the acting view of the frozen anchor actors of a teacher run (``poem train
        --teacher``: every agent's actor as cloned from the scripted teacher, with the
        statistics it normalises with), None for a run without an anchor.
    """

    run_dir: RunDir
    config: ExperimentConfig
    population: Population
    policy: svg0.PolicyParams
    checkpoint: Path
    total_frames: int
    anchor: svg0.PolicyParams | None = None

    @property
    def path(self) -> Path:
        return self.run_dir.path

    # ------------------------------------------------------------------ agents
    def agent(self, agent_id: int) -> Agent:
        """The agent with id ``agent_id``; an id not in the run raises ``ValueError`` naming it."""
        n = len(self.population)
        if (
            isinstance(agent_id, bool)
            or not isinstance(agent_id, int | np.integer)
            or not (0 <= int(agent_id) < n)
        ):
            raise UserError(
                f"agent id {agent_id!r} is not in run {str(self.path)!r}: it has agents "
                f"0..{n - 1} ({self._describe()})"
            )
        return self.population[int(agent_id)]

    def agents(self, subpop: SubPopulation | str | None = None) -> tuple[Agent, ...]:
        """All agents, or those of one sub-population, in id order."""
        if subpop is None:
            return tuple(self.population)
        return self.population.by_subpop(subpop)

    def top(self, subpop: SubPopulation | str) -> Agent:
        """The highest-Elo agent of a sub-population (ties: the lowest id).

        Raises ``ValueError`` when the run has no agent of that sub-population.
        """
        sp = SubPopulation(subpop)
        members = self.population.by_subpop(sp)
        if not members:
            raise UserError(f"run {str(self.path)!r} has no {sp.value} agent ({self._describe()})")
        return max(members, key=lambda a: (a.rating, -a.id))

    def _describe(self) -> str:
        parts = []
        for sp in (SubPopulation.BODY_FIXED, SubPopulation.BODY_IMPROVING):
            ids = [a.id for a in self.population.by_subpop(sp)]
            parts.append(f"{sp.value}: {ids}")
        return ", ".join(parts)

    # ------------------------------------------------------------------ acting
    def act(
        self,
        agent_ids: np.ndarray,
        obs: np.ndarray,
        *,
        deterministic: bool = True,
        episode_seeds: np.ndarray | None = None,
        steps: np.ndarray | None = None,
    ) -> np.ndarray:
        """Actions f32[B, A] for B rows, row ``n`` acted by agent ``agent_ids[n]`` (one call).

        ``deterministic=True`` (the default of every evaluation) returns the policy means.
        Otherwise the actions are sampled with per-row noise from the key
        ``fold_in(fold_in(key(0), episode_seeds[n]), steps[n])``: the noise of a row depends
        only on its match's episode seed and the control step, never on which other matches
        share the batch, so sampled evaluations are reproducible and common random numbers
        hold across body variants. Actions are the executed ones, in [−1, 1] (the Gaussian
        sample squashed as the learner's ``squash`` says).
        """
        agent_ids = np.asarray(agent_ids)
        if agent_ids.size and (agent_ids.min() < 0 or agent_ids.max() >= self.policy.num_agents):
            bad = agent_ids[(agent_ids < 0) | (agent_ids >= self.policy.num_agents)][0]
            self.agent(int(bad))  # raises, naming the id
        if not deterministic and (episode_seeds is None or steps is None):
            raise UserError("act: sampling (deterministic=False) needs episode_seeds and steps")
        mean, scale = mean_scale_blocks(self.policy, agent_ids, np.asarray(obs, np.float32))
        squash = self.policy.config.squash
        if deterministic:
            return squash_action(squash, np.asarray(mean))
        noise = _row_noise(
            jnp.asarray(np.asarray(episode_seeds, np.uint32)),
            jnp.asarray(np.asarray(steps, np.uint32)),
            mean.shape[-1],
        )
        return squash_action(squash, np.asarray(mean + scale * noise))

    def controller(
        self, agent_id: int, *, deterministic: bool = True, seed: int = 0
    ) -> Callable[[np.ndarray], np.ndarray]:
        """A one-body policy ``obs (D,) -> action (A,)`` of agent ``agent_id`` (for videos).

        With ``deterministic=False`` it samples, counting its calls as control steps of an
        episode with seed ``seed``.
        """
        self.agent(agent_id)
        step = [0]

        def policy(obs: np.ndarray) -> np.ndarray:
            a = self.act(
                np.array([agent_id]),
                np.asarray(obs, np.float32)[None],
                deterministic=deterministic,
                episode_seeds=np.array([seed]),
                steps=np.array([step[0]]),
            )
            step[0] += 1
            return a[0]

        return policy

    def with_clones(self) -> RunAgents:
        """These agents and their frozen clones as one run of ``2P`` agents: ids ``0..P-1`` are
        the agents, id ``P + i`` is agent ``i``'s frozen anchor actor (:attr:`anchor`) in the
        same body and sub-population (after an inheritance, the clone that came with the
        donor's networks). Raises ``UserError`` for a run without an anchor."""
        if self.anchor is None:
            raise UserError(
                f"run {str(self.path)!r} has no frozen clones: it was not trained with the "
                "teacher option (poem train --teacher), or its anchor weight was 0"
            )
        n = len(self.population)
        clones = tuple(dataclasses.replace(a, id=n + a.id) for a in self.population)
        actor_params, normalizer = jax.tree.map(
            lambda x, y: jnp.concatenate([jnp.asarray(x), jnp.asarray(y)]),
            (self.policy.actor_params, self.policy.normalizer),
            (self.anchor.actor_params, self.anchor.normalizer),
        )
        policy = svg0.PolicyParams(actor_params, normalizer, self.policy.config)
        return dataclasses.replace(
            self, population=Population(self.population.agents + clones), policy=policy, anchor=None
        )

    def original_body(self) -> Genotype:
        """The unevolved (body-fixed) body: the reference genotype of the run's bodies."""
        g = self.population[0].genotype
        return g.from_vector(g.reference)


@functools.partial(jax.jit, static_argnums=(2,))
def _row_noise(seeds, steps, act_dim: int):
    def one(seed, step):
        key = jax.random.fold_in(jax.random.fold_in(jax.random.key(0), seed), step)
        return jax.random.normal(key, (act_dim,), jnp.float32)

    return jax.vmap(one)(seeds, steps)


class RunConfigWarning(UserWarning):
    """A run's ``config.yaml`` was edited after its checkpoint was written."""


def trained_config(
    run_dir: RunDir,
    ckpt: Path,
    config: ExperimentConfig | None = None,
    saved: dict[str, Any] | None = None,
) -> ExperimentConfig:
    """The config the agents of checkpoint ``ckpt`` were trained with: its own copy, with the
    keys a run may change on resume (``RESUME_MAY_CHANGE``: budget, bookkeeping) taken from
    ``config.yaml``; warns (:class:`RunConfigWarning`) naming the keys ``config.yaml`` changed
    otherwise. ``config``/``saved``: the resolved ``config.yaml`` and the checkpoint's copy, if
    already at hand. Checkpoints of versions that kept no copy: ``config.yaml``'s."""
    from poem import configtools
    from poem.train.resume import RESUME_MAY_CHANGE, config_changes

    if config is None:
        config = experiment.from_dict(dict(run_dir.config))
    if saved is None:
        try:
            saved = read_entry(ckpt, "config")
        except KeyError:
            return config
    changed = config_changes(saved, config)
    if not changed:
        return config
    warnings.warn(
        f"{str(run_dir.config_path)!r} differs from the config its checkpoint "
        f"{ckpt.name} was trained with in {', '.join(changed)}; using the "
        "checkpoint's",
        RunConfigWarning,
        stacklevel=3,
    )
    merged = configtools.to_dict(experiment.from_dict(saved))
    edited = configtools.to_dict(config)
    for key in RESUME_MAY_CHANGE:
        *parents, leaf = key.split(".")
        src, dst = edited, merged
        for k in parents:
            src, dst = src[k], dst[k]
        dst[leaf] = src[leaf]
    return experiment.from_dict(merged)


def check_run(path: str | os.PathLike[str]) -> tuple[RunDir, ExperimentConfig, Path]:
    """Cheap validation of a run: (run directory, config, latest complete checkpoint).

    Raises ``ValueError`` naming the path when it is not a run directory, its config is
    malformed, or it has no complete checkpoint.
    """
    run_dir = RunDir.open(path)
    config = experiment.from_dict(dict(run_dir.config))
    ckpt = latest_checkpoint(run_dir.checkpoints_dir, entries=ANALYSIS_ENTRIES)
    if ckpt is None and list_checkpoints(run_dir.checkpoints_dir):
        names = ", ".join(p.name for p in list_checkpoints(run_dir.checkpoints_dir))
        raise UserError(
            f"run {str(run_dir.path)!r}: no checkpoint is complete and intact ({names}; the "
            "warnings above say why); restore one from a backup"
        )
    if ckpt is None:
        raise UserError(
            f"run {str(run_dir.path)!r} has no complete checkpoint in "
            f"{str(run_dir.checkpoints_dir)!r}: train it first (poem train) or let it reach "
            f"its first checkpoint"
        )
    return run_dir, config, ckpt


def load_run(path: str | os.PathLike[str]) -> RunAgents:
    """The agents of run ``path`` at its latest complete checkpoint.

    Raises:
      ValueError: ``path`` is not a run directory, has no complete checkpoint, or its
        checkpoint is corrupt or lacks the learner/population (each message names the path).
    """
    run_dir, config, ckpt = check_run(path)
    manifest = read_manifest(ckpt)
    entries = {}
    for entry in ANALYSIS_ENTRIES:
        if entry in manifest["entries"]:
            entries[entry] = read_entry(ckpt, entry)
        elif entry != "config":  # runs of poem <= 0.2 kept no copy of their config
            raise UserError(f"checkpoint {str(ckpt)!r} has no {entry!r} entry")
    if "config" in entries:
        config = trained_config(run_dir, ckpt, config, entries["config"])
    learner, population = decode_agents(entries, config, str(ckpt))
    frames = int(manifest.get("meta", {}).get("total_frames", manifest.get("step", -1)))
    anchor = None
    if learner.anchor_params is not None and learner.anchor_normalizer is not None:
        anchor = svg0.PolicyParams(learner.anchor_params, learner.anchor_normalizer, config.learner)
    return RunAgents(run_dir, config, population, svg0.policy_params(learner), ckpt, frames, anchor)
