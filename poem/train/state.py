"""The state of a training run as data: what a checkpoint holds and a resume restores.

One root seed (``run.seed``) is split by ``numpy.random.SeedSequence`` into the numpy streams of
:data:`STREAMS`, the JAX key of network initialisation and acting, and the warm start's seed
(:func:`seed_streams`). A :class:`TrainingState` holds every one of them as plain data, with the
learner, the population, the counters and the curriculum; :meth:`TrainingState.to_payload` and
:meth:`TrainingState.from_payload` are the checkpoint format, and :func:`decode_agents` is the
part of it an analysis reads.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from poem import configtools
from poem.errors import UserError
from poem.experiment import ExperimentConfig
from poem.learner import checkpoint as learner_ckpt
from poem.learner import svg0
from poem.learner.config import HParams, hparam_dtype
from poem.pbt.population import (
    Population,
    init_population,
    population_from_dict,
    population_to_dict,
)
from poem.store.checkpoint import rng_from_state, rng_state

STREAMS = ("bodies", "matchmaking", "episodes", "replay", "evolution")
"""The numpy random streams of a run, in the order they are spawned from the root seed."""
AGENT_ENTRIES = ("learner", "population", "config")
"""The checkpoint entries that give a run's agents (what an analysis reads; never the replay)."""
HPARAM_NAMES = HParams._fields


@dataclass
class Counters:
    """The loop's running tallies and schedules (frames, matches, updates, events)."""

    step: int = 0
    total_frames: int = 0
    next_match_id: int = 0
    updates: int = 0
    n_unstable: int = 0
    n_events: int = 0
    n_inherited: int = 0
    next_evolution_at: int = 0
    next_log_at: int = 0
    next_checkpoint_at: int = 0
    owed: float = 0.0  # replayed transitions owed to the population (see Trainer._train)
    n_scripted: int = 0  # finished unrated matches (against scripted opponents)


@dataclass(frozen=True)
class Seeds:
    """The root seed split into the run's streams (:func:`seed_streams`)."""

    rngs: dict[str, np.random.Generator]
    key_init: jax.Array
    key_act: jax.Array
    warm_start: np.random.SeedSequence


def seed_streams(seed: int) -> Seeds:
    """Children 0..len(STREAMS)-1 of ``SeedSequence(seed)``: the numpy streams; then the JAX
    key (split into initialisation and acting); then the warm start's seed."""
    seeds = np.random.SeedSequence(seed).spawn(len(STREAMS) + 2)
    rngs = {name: np.random.default_rng(s) for name, s in zip(STREAMS, seeds, strict=False)}
    jax_seed = int(seeds[len(STREAMS)].generate_state(1)[0])
    key_init, key_act = jax.random.split(jax.random.key(jax_seed))
    return Seeds(rngs, key_init, key_act, seeds[len(STREAMS) + 1])


def hparams_arrays(pop: Population) -> HParams:
    """The learner's per-agent hyperparameter arrays from the population's mappings."""
    cols = {n: [a.hparams[n] for a in pop] for n in HPARAM_NAMES}
    return HParams(**{n: jnp.asarray(v, hparam_dtype(n)) for n, v in cols.items()})


@dataclass(frozen=True)
class TrainingState:
    """A run's whole training state between two steps, as data.

    Attributes:
      config: the config it is trained with.
      learner: every agent's networks, optimiser states and normalisers.
      population: agents, bodies, hyperparameters, ratings, frame counts.
      rngs: each stream's bit-generator state (:func:`poem.store.checkpoint.rng_state`).
      key_act: the acting key's data (uint32).
      counters: a copy of the loop's tallies.
      curriculum: the curriculum's state (``None``: as at the start).
      warm_started: the teacher has been cloned (a resume does not clone again).
      replay: the replay buffers' state, or ``None`` when the run does not keep them.
      wall_time: seconds of training so far (resumes included).
    """

    config: ExperimentConfig
    learner: svg0.LearnerState
    population: Population
    rngs: Mapping[str, Mapping[str, Any]]
    key_act: np.ndarray
    counters: Counters
    curriculum: Mapping[str, Any] | None = None
    warm_started: bool = False
    replay: Mapping[str, np.ndarray] | None = None
    wall_time: float = 0.0

    @classmethod
    def initial(cls, config: ExperimentConfig, seeds: Seeds | None = None) -> TrainingState:
        """A new run's state: bodies and hyperparameters from the config, random weights."""
        seeds = seeds or seed_streams(config.run.seed)
        lc = config.league
        hp = {n: float(getattr(config.hparams, n)) for n in HPARAM_NAMES}
        population = init_population(
            lc.n_body_fixed,
            lc.n_body_improving,
            hp,
            seeds.rngs["bodies"],
            reference=config.sumo.genotype(),
        )
        learner = svg0.init(seeds.key_init, config.learner, lc.n_agents, hparams_arrays(population))
        return cls(
            config=config,
            learner=learner,
            population=population,
            rngs={n: rng_state(g) for n, g in seeds.rngs.items()},
            key_act=np.asarray(jax.random.key_data(seeds.key_act)),
            counters=Counters(
                next_evolution_at=lc.evolution_interval_frames,
                next_checkpoint_at=config.run.checkpoint_every_frames,
            ),
        )

    @property
    def meta(self) -> dict[str, Any]:
        """The checkpoint manifest's summary of this state."""
        c = self.counters
        return {
            "total_frames": c.total_frames,
            "last_match_id": c.next_match_id - 1,
            "wall_time": self.wall_time,
        }

    def to_payload(self) -> dict[str, Any]:
        """The checkpoint entries of this state (data kinds only; see
        :mod:`poem.store.checkpoint`)."""
        payload: dict[str, Any] = {
            "learner": learner_ckpt.to_bytes(self.learner),
            "population": population_to_dict(self.population),
            "counters": dataclasses.asdict(self.counters),
            "key_act": np.asarray(self.key_act, dtype=np.uint32),
            "warm_started": self.warm_started,
            "config": configtools.to_dict(self.config),  # what the state was trained with
        }
        if self.curriculum is not None:
            payload["curriculum"] = dict(self.curriculum)
        for name in STREAMS:
            payload[f"rng_{name}"] = rng_from_state(self.rngs[name])
        if self.replay is not None:
            payload["replay"] = dict(self.replay)
        return payload

    @classmethod
    def from_payload(
        cls,
        payload: Mapping[str, Any],
        config: ExperimentConfig,
        meta: Mapping[str, Any] | None = None,
        source: str = "checkpoint",
    ) -> TrainingState:
        """The state of a checkpoint's ``payload`` (and manifest ``meta``), trained with
        ``config``. Raises UserError naming ``source`` and the entry that is missing."""
        missing = [e for e in ("learner", "population", "counters", "key_act") if e not in payload]
        missing += [f"rng_{n}" for n in STREAMS if f"rng_{n}" not in payload]
        if missing:
            raise UserError(f"{source}: no {', '.join(map(repr, missing))} entry")
        learner, population = decode_agents(payload, config, source)
        return cls(
            config=config,
            learner=learner,
            population=population,
            rngs={n: rng_state(rng_from_state(payload[f"rng_{n}"])) for n in STREAMS},
            key_act=np.asarray(payload["key_act"], dtype=np.uint32),
            counters=Counters(**payload["counters"]),
            curriculum=payload.get("curriculum"),
            # a checkpoint written at 0 frames after the warm start must not clone again
            warm_started=bool(payload.get("warm_started", False)),
            replay=payload.get("replay"),
            wall_time=float((meta or {}).get("wall_time", 0.0)),
        )


def decode_agents(
    entries: Mapping[str, Any], config: ExperimentConfig, source: str = "checkpoint"
) -> tuple[svg0.LearnerState, Population]:
    """The learner and population of checkpoint ``entries`` (:data:`AGENT_ENTRIES`), checked
    against each other; errors name ``source``."""
    try:
        learner = learner_ckpt.from_bytes(entries["learner"], config.learner, f"{source}/learner")
    except ValueError as err:
        raise UserError(str(err)) from err
    population = population_from_dict(entries["population"], source=f"{source}/population")
    if learner.num_agents != len(population):
        raise UserError(
            f"{source}: the learner holds {learner.num_agents} agents but the population "
            f"{len(population)}"
        )
    return learner, population
