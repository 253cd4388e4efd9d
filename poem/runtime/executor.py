"""The executor protocol: where matches are played (DESIGN.md ``runtime/``).

The league (population, Elo, match-making, evolution, logging) lives in the driver,
:class:`poem.train.loop.Trainer`. An executor owns the concurrent matches: the driver tells it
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
from poem.learner.networks import squash_action
from poem.runtime.acting import act_grouped
from poem.sim.arena import SumoConfig
from poem.sim.batch import MatchBatch
from poem.sim.scripted import SCRIPTED, ScriptedOpponent, make_opponent

OPPONENT_KINDS = SCRIPTED
"""Name of each opponent index (``StartOptions.scripted``, ``Experience.scripted``): the scripted
kinds."""


class Experience(NamedTuple):
    """One control step of the M learner streams of the running matches (both sides of every
    match, less the scripted sides of warm-up matches, which are not learners).

    Stream id = 2·slot + side, so a stream keeps its id for as long as its slot's match runs.
    """

    stream_ids: np.ndarray  # int[M]
    agent_ids: np.ndarray  # int[M]
    obs: np.ndarray  # f32[M, D] observation the action was taken on
    action: np.ndarray  # f32[M, A] the Gaussian sample u (the env got squash_action(u))
    log_prob: np.ndarray  # f32[M]
    reward: np.ndarray  # f32[M]
    discount: np.ndarray  # f32[M]: 0 where the match ended (time-outs included), else 1
    next_obs: np.ndarray  # f32[M, D]
    last: np.ndarray  # bool[M]: the episode ended on this step
    # finished matches of this step
    finished_slots: np.ndarray  # int[F]
    outcome: np.ndarray  # int8[F] rules outcome codes
    reason: np.ndarray  # int8[F]
    length: np.ndarray  # int[F]
    returns: np.ndarray  # f32[F, 2]
    terms: dict[str, np.ndarray]  # reward terms of this step, each (M,)
    scripted: np.ndarray = np.zeros(0, dtype=np.int8)
    """int8[F]: of each finished match, the index in :data:`OPPONENT_KINDS` of its scripted
    side b, or −1 for a match between two agents."""
    aborted_slots: np.ndarray = np.zeros(0, dtype=np.int64)
    """Slots whose match was lost (e.g. a remote worker died): never recorded, to be refilled;
    their streams' partial episodes must be dropped by the caller."""


class StartOptions(NamedTuple):
    """Per-match options of :meth:`Executor.start` (each optional, one row per started slot)."""

    start_distance: np.ndarray | None = None
    """f64[K]: torso–torso start distance (curricula); None: the arena's."""
    weights: np.ndarray | None = None
    """f64[K, 2, T]: shaping weights per side (annealing schedules); None: the config's."""
    scripted: np.ndarray | None = None
    """int[K]: index in :data:`OPPONENT_KINDS` of the scripted opponent playing side b (its agent
    id is then −1), or −1 for none."""
    strength: np.ndarray | None = None
    """f64[K]: strength of the scripted opponents (curricula); None: 1."""
    platform_half_size: np.ndarray | None = None
    """f64[K]: platform half size, at most the arena's (curricula); None: the arena's."""

    def select(self, index: np.ndarray) -> StartOptions:
        return StartOptions(*(None if x is None else np.asarray(x)[index] for x in self))


class Executor(Protocol):
    n_matches: int

    def start(
        self,
        slots: np.ndarray,
        agents: np.ndarray,
        genotypes: Sequence[tuple[Genotype, Genotype]],
        seeds: np.ndarray,
        options: StartOptions | None = None,
    ) -> None:
        """Start new matches: ``agents`` int[K, 2] of the K ``slots`` (−1 on a scripted side)."""
        ...

    def step(self, policy: svg0.PolicyParams, key: jax.Array) -> Experience:
        """Act with ``policy`` in every running match and advance one control step."""
        ...

    def running(self) -> np.ndarray:
        """bool[n_matches]: which slots hold a running match."""
        ...

    def close(self) -> None: ...


class SerialExecutor:
    """All matches in one in-process MatchBatch; deterministic for a given key sequence.

    Scripted opponents (warm-up and evaluation) act from their observations with numpy; their
    random streams come from ``seed`` and the slots' episode seeds.
    """

    def __init__(self, n_matches: int, config: SumoConfig, nthread: int = 0):
        self.n_matches = n_matches
        self.batch = MatchBatch(n_matches, config, nthread=nthread)
        self.agents = np.full((n_matches, 2), -1, dtype=np.int64)
        self.obs = np.zeros((n_matches, 2, self.batch.obs_size), np.float32)
        self.returns = np.zeros((n_matches, 2), np.float64)
        self.scripted = np.full(n_matches, -1, dtype=np.int8)
        self.opponents: list[ScriptedOpponent | None] = [None] * n_matches
        self._script_rng = [np.random.default_rng(0)] * n_matches
        self.timings = {"physics": 0.0, "acting": 0.0}
        self.deterministic = False
        """Act with the policies' means instead of sampling (evaluation)."""

    def start(self, slots, agents, genotypes, seeds, options: StartOptions | None = None) -> None:
        slots = np.asarray(slots, dtype=np.int64)
        if len(slots) == 0:
            return
        opt = options or StartOptions()
        agents = np.asarray(agents, dtype=np.int64).reshape(len(slots), 2)
        scripted = (
            np.full(len(slots), -1)
            if opt.scripted is None
            else np.asarray(opt.scripted, dtype=np.int64).reshape(len(slots))
        )
        if (agents[:, 0] < 0).any() or ((agents[:, 1] < 0) != (scripted >= 0)).any():
            raise ValueError(
                "start: side a must be an agent; side b is an agent (id >= 0) "
                "exactly when it is not scripted"
            )
        obs = self.batch.reset(
            slots,
            [g[0] for g in genotypes],
            [g[1] for g in genotypes],
            seeds,
            start_distance=opt.start_distance,
            weights=opt.weights,
            platform_half_size=opt.platform_half_size,
        )
        self.obs[slots] = obs
        self.agents[slots] = agents
        self.returns[slots] = 0.0
        self.scripted[slots] = scripted
        strength = np.ones(len(slots)) if opt.strength is None else np.asarray(opt.strength)
        for i, slot in enumerate(slots):
            kind = int(scripted[i])
            self.opponents[slot] = (
                None
                if kind < 0
                else make_opponent(
                    SCRIPTED[kind],
                    float(strength[i]),
                    control_dt=self.batch.config.physics.control_dt,
                    n_joints=self.batch.n_joints,
                )
            )
            if kind >= 0:
                self._script_rng[slot] = np.random.default_rng([int(seeds[i]), 1])

    def running(self) -> np.ndarray:
        return self.batch.active.copy()

    def _scripted_actions(self, slots: np.ndarray) -> np.ndarray:
        """f64[len(slots), A] actions of the scripted sides b of ``slots``."""
        out = np.zeros((len(slots), self.batch.n_joints))
        for i, slot in enumerate(slots):
            opp = self.opponents[slot]
            assert opp is not None
            out[i] = opp.act(
                self.obs[slot, 1][None], self.batch.steps[slot][None], self._script_rng[slot]
            )[0]
        return out

    def step(self, policy: svg0.PolicyParams, key: jax.Array) -> Experience:
        import time

        t0 = time.perf_counter()
        slots = np.flatnonzero(self.batch.active)
        if len(slots) == 0:
            raise RuntimeError("SerialExecutor.step: no match is running; start() some first")
        learner = (self.agents[slots] >= 0).reshape(-1)  # rows (slot, side) acted by agents
        rows_obs = self.obs[slots].reshape(-1, self.obs.shape[-1])[learner]
        rows_agents = self.agents[slots].reshape(-1)[learner]
        action, log_prob = act_grouped(
            policy, rows_agents, rows_obs, key, deterministic=self.deterministic
        )
        full = np.zeros((self.n_matches, 2, action.shape[-1]))
        sub = np.zeros((len(slots) * 2, action.shape[-1]))
        sub[learner] = squash_action(policy.config.squash, action)  # the replay keeps u
        scripted = slots[self.scripted[slots] >= 0]
        if len(scripted):
            sub.reshape(len(slots), 2, -1)[self.scripted[slots] >= 0, 1] = self._scripted_actions(
                scripted
            )
        full[slots] = sub.reshape(len(slots), 2, -1)
        t1 = time.perf_counter()
        res = self.batch.step(full)
        t2 = time.perf_counter()
        self.timings["acting"] += t1 - t0
        self.timings["physics"] += t2 - t1
        done = (res.terminated | res.truncated)[slots]
        self.returns[slots] += res.reward[slots]
        next_obs = res.obs[slots]

        def rows(x: np.ndarray) -> np.ndarray:  # (S, 2, ...) → learner rows
            return x.reshape(len(slots) * 2, *x.shape[2:])[learner]

        last = rows(np.repeat(done[:, None], 2, axis=1))
        exp = Experience(
            stream_ids=rows(2 * slots[:, None] + np.arange(2)),
            agent_ids=rows_agents,
            obs=rows_obs,
            action=action.astype(np.float32),
            log_prob=log_prob.astype(np.float32),
            reward=rows(res.reward[slots]).astype(np.float32),
            # the time limit ends the game's MDP too: the time left is observed, so a time-out
            # is terminal (no bootstrap from a state whose value is never trained)
            discount=(~last).astype(np.float32),
            next_obs=rows(next_obs),
            last=last,
            finished_slots=slots[done],
            outcome=res.outcome[slots][done],
            reason=res.reason[slots][done],
            length=self.batch.steps[slots][done].copy(),
            returns=self.returns[slots][done].astype(np.float32),
            terms={k: rows(v[slots]) for k, v in res.terms.items()},
            scripted=self.scripted[slots][done].copy(),
        )
        self.obs[slots] = next_obs
        return exp

    def close(self) -> None:
        pass
