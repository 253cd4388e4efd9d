"""The matches a run plays: random match-making for free executor slots (paper §2.1.2, with the
scripted warm-up opponents, curriculum and shaping schedules) and the rated, logged records of
finished ones (Algorithm 3)."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from poem.experiment import ExperimentConfig
from poem.genotype import body_id
from poem.pbt import elo
from poem.pbt.curriculum import Curriculum, WarmupConfig
from poem.pbt.matchmaking import sample_matches
from poem.pbt.population import Population
from poem.runtime.executor import OPPONENT_KINDS, Executor, Experience, StartOptions
from poem.sim import rules
from poem.sim.arena import shaping_weights
from poem.sim.scripted import SCRIPTED
from poem.store.rows import MatchRow


def draw_scripted(warmup: WarmupConfig, frames: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The scripted opponent of each new match, as an index in
    :data:`~poem.sim.scripted.SCRIPTED` (−1: its side B stays an agent), given the frames of
    each match's side A: with ``warmup.probability``, one of ``warmup.kinds`` drawn uniformly."""
    scripted = np.full(len(frames), -1, dtype=np.int64)
    warm = warmup.active(frames)
    if warm.any():
        use = warm & (rng.random(len(frames)) < warmup.probability)
        kinds = np.array([SCRIPTED.index(k) for k in warmup.kinds])
        scripted[use] = kinds[rng.integers(0, len(kinds), size=int(use.sum()))]
    return scripted


class Slots:
    """What runs in each executor slot: its two agents (−1: a non-learner side), the index in
    :data:`~poem.runtime.executor.OPPONENT_KINDS` of its scripted opponent (−1: none) and both
    body ids."""

    def __init__(self, n: int):
        self.agents = np.full((n, 2), -1, dtype=np.int64)
        self.scripted = np.full(n, -1, dtype=np.int64)
        self.bodies: list[tuple[str, str]] = [("", "")] * n

    def start(
        self,
        executor: Executor,
        free: np.ndarray,
        config: ExperimentConfig,
        population: Population,
        rngs: dict[str, np.random.Generator],
        curriculum: Curriculum,
    ) -> None:
        """Random match-making for the ``free`` slots, started on ``executor``."""
        if len(free) == 0:
            return
        lc = config.league
        pairs = sample_matches(len(population), len(free), rngs["matchmaking"])
        seeds = rngs["episodes"].integers(0, 2**31 - 1, size=len(free))
        frames = population.frames()
        scripted = draw_scripted(lc.warmup, frames[pairs[:, 0]], rngs["matchmaking"])
        if (scripted >= 0).any():
            pairs = pairs.copy()
            pairs[scripted >= 0, 1] = -1
        scripted_body = config.sumo.genotype()  # the body-fixed body
        genos = [
            (population[int(a)].genotype, population[int(b)].genotype if b >= 0 else scripted_body)
            for a, b in pairs
        ]
        curriculum.update_frames(frames)
        on = lc.curriculum.mode != "off"
        weights = shaping_weights(config.sumo.rewards, frames[np.maximum(pairs, 0)])
        weights[pairs < 0] = 0.0  # scripted sides are not learners
        options = StartOptions(
            start_distance=curriculum.start_distance(pairs) if on else None,
            platform_half_size=curriculum.platform_half_size(pairs) if on else None,
            weights=weights,
            scripted=scripted,
        )
        executor.start(free, pairs, genos, seeds, options)
        self.agents[free] = pairs
        self.scripted[free] = scripted
        for s, (ga, gb) in zip(free, genos, strict=True):
            self.bodies[int(s)] = (body_id(ga), body_id(gb))


@dataclass(frozen=True)
class Finished:
    """The matches that finished in one step.

    Attributes:
      population: the population with the ratings after them.
      rows: the matches between agents, rated, in order (ids from the caller's next id).
      scripted: (opponent kind, a's outcome +1/0/−1) of each stable match against a scripted
        opponent (not rated).
      unstable: matches that ended in a physics blow-up (logged, never rated).
    """

    population: Population
    rows: list[MatchRow]
    scripted: list[tuple[str, int]]
    unstable: int


def finish(
    exp: Experience,
    slots: Slots,
    population: Population,
    elo_k: float,
    step: int,
    total_frames: int,
    next_match_id: int,
) -> Finished:
    """Rate (:func:`poem.pbt.elo.rate_finished`) and record the matches of ``exp`` that
    finished."""
    idx, scripted, unstable = [], [], 0  # idx: the finished matches between two agents
    for i, (slot, res, why) in enumerate(
        zip(exp.finished_slots, exp.outcome, exp.reason, strict=True)
    ):
        a, b = (int(x) for x in slots.agents[slot])
        code = rules.outcome_score(res)
        stable = why != rules.UNSTABLE
        unstable += int(not stable)
        if b < 0:  # against a scripted opponent: metrics only, never rated
            if stable:
                scripted.append((OPPONENT_KINDS[int(slots.scripted[slot])], code))
            continue
        idx.append(i)
    pairs = slots.agents[np.asarray(exp.finished_slots, dtype=np.int64)[idx]].reshape(-1, 2)
    a_ids, b_ids = pairs[:, 0], pairs[:, 1]
    rated = elo.rate_finished(
        population.ratings(),
        a_ids,
        b_ids,
        np.asarray(exp.outcome)[idx],
        np.asarray(exp.reason)[idx],
        elo_k,
    )
    rows = []
    for m, i in enumerate(idx):
        slot = int(exp.finished_slots[i])
        ret = exp.returns[i]
        body_a, body_b = slots.bodies[slot]
        rows.append(
            MatchRow(
                id=next_match_id + m,
                step=step,
                total_frames=total_frames,
                wall_time=time.time(),
                agent_a=int(a_ids[m]),
                agent_b=int(b_ids[m]),
                body_a=body_a,
                body_b=body_b,
                outcome=rules.outcome_score(exp.outcome[i]),
                reason=rules.REASON_NAMES[int(exp.reason[i])],
                length=int(exp.length[i]),
                return_a=float(ret[0]),
                return_b=float(ret[1]),
                rating_a_before=float(rated.before_i[m]),
                rating_a_after=float(rated.after_i[m]),
                rating_b_before=float(rated.before_j[m]),
                rating_b_after=float(rated.after_j[m]),
            )
        )
    return Finished(population.with_ratings(rated.ratings), rows, scripted, unstable)
