"""The teacher option's warm start: the scripted teacher cloned into every agent's actor."""

from __future__ import annotations

import time

import jax
import numpy as np

from poem.experiment import ExperimentConfig
from poem.learner import cloning, svg0
from poem.pbt import warmstart
from poem.pbt.population import Population

WARM_START_CHUNK = 16
"""Agents warm-started together (demonstrations and one vmapped cloning call per chunk)."""


def clone_teacher(
    config: ExperimentConfig,
    learner: svg0.LearnerState,
    population: Population,
    seed: np.random.SeedSequence,
) -> tuple[svg0.LearnerState, dict[str, float]]:
    """``learner`` with every agent's actor cloned from ``league.warm_start``'s teacher in the
    agent's own body (:mod:`poem.pbt.warmstart`), and the ``warm_start/…`` metrics."""
    ws = config.league.warm_start
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    genos = population.genotypes()
    outcomes, mse = np.zeros(3, np.int64), []
    # WARM_START_CHUNK bodies at a time bound the demonstrations' memory (paper: 128 agents)
    for lo in range(0, len(genos), WARM_START_CHUNK):
        agents = np.arange(lo, min(lo + WARM_START_CHUNK, len(genos)))
        demo = warmstart.demonstrations(config.sumo, genos[lo : agents[-1] + 1], ws, rng)
        key = jax.random.key(int(rng.integers(0, 2**31 - 1)))
        learner, part = cloning.clone_actors(
            learner,
            agents,
            demo.obs,
            demo.actions,
            key,
            updates=ws.updates,
            batch_size=ws.batch_size,
            learning_rate=warmstart.CLONE_LEARNING_RATE,
            scale=warmstart.CLONE_SCALE,
        )
        outcomes += demo.outcomes.sum(axis=0)
        mse.extend(np.asarray(part).tolist())
        del demo
    wins, draws, losses = (int(x) for x in outcomes)
    n = max(int(outcomes.sum()), 1)
    return learner, {
        "warm_start/demonstration_steps": float(ws.steps * len(genos)),
        "warm_start/teacher_win": wins / n,
        "warm_start/teacher_draw": draws / n,
        "warm_start/teacher_loss": losses / n,
        "warm_start/teacher_matches": float(n),
        "warm_start/clone_mse": float(np.mean(mse)),
        "warm_start/seconds": time.perf_counter() - t0,
    }
