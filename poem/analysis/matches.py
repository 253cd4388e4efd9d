"""The batched match engine of the analyses.

:func:`play_matches` plays a list of :class:`MatchSpec` (two controllers, two bodies, one
episode seed each) in one refilling :class:`poem.sim.batch.MatchBatch`: every control step acts
for all slots in one jitted call and steps all running matches in one C call; a finished slot
takes the next match at once. The outcome of a match depends only on its spec (bodies,
controllers, seed), not on which matches share the batch, so results are reproducible and common
random numbers hold across match-ups that share seeds. :func:`episode_seeds` gives the seeds.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np

from poem.analysis.runs import RunAgents
from poem.errors import UserError
from poem.genotype import Genotype
from poem.progress import ProgressFn
from poem.sim.batch import MatchBatch

DEFAULT_BATCH = 64
"""Concurrent matches of one evaluation MatchBatch."""

ResultFn = Callable[[int, int, int, int], None]
"""``on_result(spec_index, outcome, reason, length)``, called as each match finishes."""


class MatchSpec(NamedTuple):
    """One match to play: the controller (agent id) and body of each side, and its seed."""

    agent_a: int
    agent_b: int
    body_a: Genotype
    body_b: Genotype
    seed: int


class MatchOutcomes(NamedTuple):
    """Results of M played matches, in spec order (rules codes of :mod:`poem.sim.rules`)."""

    outcome: np.ndarray  # int8[M]: A_WINS, B_WINS or DRAW
    reason: np.ndarray  # int8[M]: PUSHED_OFF, TIPPED_OVER, TIMEOUT, DOUBLE, UNSTABLE
    length: np.ndarray  # int64[M]: control steps played


def episode_seeds(seed: int, n: int, stream: int = 0) -> np.ndarray:
    """n episode seeds (int64 in [0, 2³¹−1)) of root ``seed``; ``stream`` separates uses.

    A shorter draw is a prefix of a longer one (``episode_seeds(s, n) ==
    episode_seeds(s, N)[:n]``), so "the first n episodes of seed s" names the same matches
    whatever else is drawn — which the coalition cache keys rely on.
    """
    if n < 0:
        raise UserError(f"number of episode seeds must be >= 0, got {n}")
    ss = np.random.SeedSequence([int(seed) & 0xFFFFFFFF, 0x5E7A, int(stream)])
    return np.random.default_rng(ss).integers(0, 2**31 - 1, size=n, dtype=np.int64)


def play_matches(
    run: RunAgents,
    specs: Sequence[MatchSpec],
    *,
    deterministic: bool = True,
    batch_size: int = DEFAULT_BATCH,
    on_result: ResultFn | None = None,
    progress: ProgressFn | None = None,
) -> MatchOutcomes:
    """Play every match of ``specs`` with the run's controllers; returns their outcomes.

    Args:
      run: the agents (controllers) and the game config (``run.config.sumo``).
      specs: the matches; agent ids must be in the run, bodies of the ant topology.
      deterministic: act with the policy means (default) or sample (per-match noise).
      batch_size: the most concurrent matches (slots of the MatchBatch).
      on_result: called once per match as it finishes (for incremental caching).
      progress: called with the number of matches that finished at each control step.
    """
    n = len(specs)
    if batch_size < 1:
        raise UserError(f"batch_size must be >= 1, got {batch_size}")
    for s in specs:
        run.agent(s.agent_a)
        run.agent(s.agent_b)
    outcome = np.zeros(n, np.int8)
    reason = np.zeros(n, np.int8)
    length = np.zeros(n, np.int64)
    if n == 0:
        return MatchOutcomes(outcome, reason, length)
    slots_n = min(batch_size, n)
    mb = MatchBatch(slots_n, run.config.sumo, nthread=run.config.run.physics_threads)
    slot_spec = np.full(slots_n, -1, np.int64)
    agents = np.zeros((slots_n, 2), np.int64)
    seeds = np.zeros(slots_n, np.int64)
    obs = np.zeros((slots_n, 2, mb.obs_size), np.float32)
    next_spec = 0

    def fill(slots: np.ndarray) -> None:
        nonlocal next_spec
        take = min(len(slots), n - next_spec)
        if take <= 0:
            return
        slots = slots[:take]
        batch = specs[next_spec : next_spec + take]
        obs[slots] = mb.reset(
            slots,
            [s.body_a for s in batch],
            [s.body_b for s in batch],
            [int(s.seed) for s in batch],
        )
        slot_spec[slots] = np.arange(next_spec, next_spec + take)
        agents[slots] = [(s.agent_a, s.agent_b) for s in batch]
        seeds[slots] = [int(s.seed) for s in batch]
        next_spec += take

    fill(np.arange(slots_n))
    # All slots act (idle ones on stale observations), padded to 2·batch_size rows: one fixed
    # shape, so the policy is compiled once per batch size, not once per number of matches.
    rows = 2 * max(batch_size, slots_n)
    pad = rows - 2 * slots_n
    side = np.tile(np.arange(2), slots_n)
    row_agents = np.zeros(rows, np.int64)
    row_obs = np.zeros((rows, mb.obs_size), np.float32)
    row_seeds = np.zeros(rows, np.int64)
    row_steps = np.zeros(rows, np.int64)
    while mb.active.any():
        row_agents[: rows - pad] = agents.reshape(-1)
        row_obs[: rows - pad] = obs.reshape(-1, mb.obs_size)
        row_seeds[: rows - pad] = np.repeat(seeds, 2)
        row_steps[: rows - pad] = np.repeat(mb.steps, 2) * 2 + side
        actions = run.act(
            row_agents,
            row_obs,
            deterministic=deterministic,
            episode_seeds=row_seeds,
            steps=row_steps,
        )[: rows - pad]
        was_active = mb.active.copy()
        res = mb.step(actions.reshape(slots_n, 2, -1))
        obs[:] = res.obs
        done = np.flatnonzero(was_active & (res.terminated | res.truncated))
        if len(done) == 0:
            continue
        for slot in done:
            i = int(slot_spec[slot])
            outcome[i], reason[i], length[i] = res.outcome[slot], res.reason[slot], mb.steps[slot]
            if on_result is not None:
                on_result(i, int(res.outcome[slot]), int(res.reason[slot]), int(mb.steps[slot]))
            slot_spec[slot] = -1
        if progress is not None:
            progress(len(done))
        fill(done)
    return MatchOutcomes(outcome, reason, length)
