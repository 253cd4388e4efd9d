"""The executor protocol: where matches are played (DESIGN.md ``runtime/``).

The league (population, Elo, match-making, evolution, logging) lives in the driver,
:class:`poem.pbt.loop.Trainer`. An executor owns the concurrent matches: the driver tells it
which agents and bodies to put in which match slot, sends the current policy, and gets back
one control step of experience of every running match. :class:`SerialExecutor` (the default)
plays them in-process in one :class:`poem.sim.batch.MatchBatch`; the Ray backend
(``poem.runtime.ray_backend``, optional extra) implements the same protocol with remote workers.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple, Protocol

import jax
import numpy as np

from poem.genotype import Genotype
from poem.learner import svg0
from poem.runtime.acting import act_grouped
from poem.sim.arena import SumoConfig
from poem.sim.batch import MatchBatch


class Experience(NamedTuple):
    """One control step of M = 2·(running matches) streams (both sides of every match).

    Stream id = 2·slot + side, so a stream keeps its id for as long as its slot's match runs.
    """

    stream_ids: np.ndarray  # int[M]
    agent_ids: np.ndarray  # int[M]
    obs: np.ndarray  # f32[M, D] observation the action was taken on
    action: np.ndarray  # f32[M, A] unclipped action (the env clips)
    log_prob: np.ndarray  # f32[M]
    reward: np.ndarray  # f32[M]
    discount: np.ndarray  # f32[M]: 0 on termination, else 1
    next_obs: np.ndarray  # f32[M, D]
    last: np.ndarray  # bool[M]: the episode ended on this step
    # finished matches of this step
    finished_slots: np.ndarray  # int[F]
    outcome: np.ndarray  # int8[F] rules outcome codes
    reason: np.ndarray  # int8[F]
    length: np.ndarray  # int[F]
    returns: np.ndarray  # f32[F, 2]
    terms: dict[str, np.ndarray]  # reward terms of this step, each (M,)
    aborted_slots: np.ndarray = np.zeros(0, dtype=np.int64)
    """Slots whose match was lost (e.g. a remote worker died): never recorded, to be refilled;
    their streams' partial episodes must be dropped by the caller."""


class Executor(Protocol):
    n_matches: int

    def start(self, slots: np.ndarray, agents: np.ndarray, genotypes: Sequence[
              tuple[Genotype, Genotype]], seeds: np.ndarray) -> None:
        """Start new matches: ``agents`` int[K, 2] of the K ``slots``."""
        ...

    def step(self, policy: svg0.PolicyParams, key: jax.Array) -> Experience:
        """Act with ``policy`` in every running match and advance one control step."""
        ...

    def running(self) -> np.ndarray:
        """bool[n_matches]: which slots hold a running match."""
        ...

    def close(self) -> None: ...


class SerialExecutor:
    """All matches in one in-process MatchBatch; deterministic for a given key sequence."""

    def __init__(self, n_matches: int, config: SumoConfig, nthread: int = 0):
        self.n_matches = n_matches
        self.batch = MatchBatch(n_matches, config, nthread=nthread)
        self.agents = np.full((n_matches, 2), -1, dtype=np.int64)
        self.obs = np.zeros((n_matches, 2, self.batch.obs_size), np.float32)
        self.returns = np.zeros((n_matches, 2), np.float64)
        self.timings = {"physics": 0.0, "acting": 0.0}

    def start(self, slots, agents, genotypes, seeds) -> None:
        slots = np.asarray(slots, dtype=np.int64)
        if len(slots) == 0:
            return
        obs = self.batch.reset(slots, [g[0] for g in genotypes], [g[1] for g in genotypes], seeds)
        self.obs[slots] = obs
        self.agents[slots] = np.asarray(agents, dtype=np.int64)
        self.returns[slots] = 0.0

    def running(self) -> np.ndarray:
        return self.batch.active.copy()

    def step(self, policy: svg0.PolicyParams, key: jax.Array) -> Experience:
        import time

        t0 = time.perf_counter()
        slots = np.flatnonzero(self.batch.active)
        if len(slots) == 0:
            raise RuntimeError("SerialExecutor.step: no match is running; start() some first")
        rows_obs = self.obs[slots].reshape(-1, self.obs.shape[-1])
        rows_agents = self.agents[slots].reshape(-1)
        action, log_prob = act_grouped(policy, rows_agents, rows_obs, key)
        full = np.zeros((self.n_matches, 2, action.shape[-1]))
        full[slots] = action.reshape(len(slots), 2, -1)
        t1 = time.perf_counter()
        res = self.batch.step(full)
        t2 = time.perf_counter()
        self.timings["acting"] += t1 - t0
        self.timings["physics"] += t2 - t1
        done = (res.terminated | res.truncated)[slots]
        self.returns[slots] += res.reward[slots]
        next_obs = res.obs[slots]
        exp = Experience(
            stream_ids=(2 * slots[:, None] + np.arange(2)).reshape(-1),
            agent_ids=rows_agents,
            obs=rows_obs,
            action=action.astype(np.float32),
            log_prob=log_prob.astype(np.float32),
            reward=res.reward[slots].reshape(-1).astype(np.float32),
            discount=np.repeat(np.where(res.terminated[slots], 0.0, 1.0), 2).astype(np.float32),
            next_obs=next_obs.reshape(-1, next_obs.shape[-1]),
            last=np.repeat(done, 2),
            finished_slots=slots[done],
            outcome=res.outcome[slots][done],
            reason=res.reason[slots][done],
            length=self.batch.steps[slots][done].copy(),
            returns=self.returns[slots][done].astype(np.float32),
            terms={k: v[slots].reshape(-1) for k, v in res.terms.items()},
        )
        self.obs[slots] = next_obs
        return exp

    def close(self) -> None:
        pass
