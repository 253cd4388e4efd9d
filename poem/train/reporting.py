"""What a training run reports: its progress line, metric means, scripted evaluations and the
summary it returns."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax
import numpy as np

from poem.analysis.competence import Competence, RecentMatches
from poem.analysis.vs_scripted import scripted_kinds, vs_scripted
from poem.experiment import ExperimentConfig
from poem.learner import svg0
from poem.pbt.population import Population, SubPopulation

LEARNER_METRICS = (
    "critic_loss",
    "actor_loss",
    "entropy",
    "q_mean",
    "policy_scale",
    "anchor_distance",
    "behaviour_share",
    "entropy_cost",
)
"""The learner's metrics logged as ``learner/…`` (means over the agents that updated)."""


@dataclass(frozen=True)
class Summary:
    """The outcome of a training run."""

    run_dir: Path
    total_frames: int
    wall_time: float
    frames_per_second: float
    matches: int
    evolution_events: int
    inherited: int
    best_fixed: tuple[int, float]
    best_improving: tuple[int, float] | None
    population: Population
    interrupted: bool = False
    """Stopped early by Ctrl-C (checkpointed; ``poem train --resume`` continues)."""
    frames_at_start: int = 0
    """Frames the run had when this call started (> 0 after a resume); ``frames_per_second``
    counts the frames of this call only."""
    budget: int = 0
    """The run's frame budget (``league.total_frames``)."""
    competence: Competence | None = None
    """The run's time to competence so far (:func:`poem.analysis.competence.time_to_competence`)."""
    recent: RecentMatches | None = None
    """The rated matches of the run's last million frames, and how many were drawn."""


def best(population: Population, subpop: SubPopulation) -> tuple[int, float] | None:
    """(id, rating) of the sub-population's top-rated agent; None if it has no agents."""
    agents = population.by_subpop(subpop)
    if not agents:
        return None
    top = max(agents, key=lambda a: a.rating)
    return top.id, top.rating


def hms(seconds: float) -> str:
    """``seconds`` as H:MM:SS (``--:--:--`` when unknown)."""
    if not math.isfinite(seconds):
        return "--:--:--"
    s = int(seconds)
    return f"{s // 3600:d}:{s % 3600 // 60:02d}:{s % 60:02d}"


def progress_line(counters: Any, budget: int, fps: float, population: Population) -> str:
    """The ``[poem] frames …`` line printed while a run trains."""
    c = counters
    eta = (budget - c.total_frames) / fps if fps > 0 else math.inf
    bf = best(population, SubPopulation.BODY_FIXED)
    bi = best(population, SubPopulation.BODY_IMPROVING)
    fixed = f"fixed {bf[1]:.0f}" if bf else ""
    improving = f" improving {bi[1]:.0f}" if bi else ""
    return (
        f"[poem] frames {c.total_frames:,}/{budget:,} ({100 * c.total_frames / budget:.1f}%)"
        f" | {fps:,.0f} frames/s | ETA {hms(eta)} | matches {c.next_match_id:,}"
        f" | updates {c.updates:,} | best Elo {fixed}{improving}"
        f" | evolution events {c.n_events} (inherited {c.n_inherited})"
        + (f" | unrated matches {c.n_scripted:,}" if c.n_scripted else "")
    )


def learner_metric_means(updates: Sequence[tuple[Any, Any]], acc: dict[str, list[float]]) -> None:
    """Append to ``acc`` each update's mean of :data:`LEARNER_METRICS` over the agents that
    updated; ``updates``: (metrics, ready mask) pairs, still on the device."""
    for metrics, ready in updates:
        m = jax.device_get(metrics)
        mask = np.asarray(ready)
        for name in LEARNER_METRICS:
            if hasattr(m, name):
                vals = np.asarray(getattr(m, name))[mask]
                if vals.size:
                    acc.setdefault(f"learner/{name}", []).append(float(np.mean(vals)))


def run_metrics(
    acc: Mapping[str, list[float]],
    counters: Any,
    frames_per_second: float,
    timings: Mapping[str, float],
    executor_stats: Mapping[str, float],
) -> dict[str, float]:
    """One log point's metrics: the means of ``acc`` (reward terms, scripted warm-up results,
    learner metrics since the last log), throughput, physics faults, the time spent in each
    part of the loop and the executor's own statistics."""
    metrics = {k: float(np.mean(v)) for k, v in acc.items() if v}
    metrics["throughput/frames_per_second"] = frames_per_second
    metrics["throughput/updates"] = float(counters.updates)
    metrics["physics/unstable_matches"] = float(counters.n_unstable)
    metrics.update({f"time/{k}": float(v) for k, v in timings.items()})
    metrics.update({f"executor/{k}": float(v) for k, v in executor_stats.items()})
    return metrics


def scripted_eval_metrics(
    config: ExperimentConfig, learner: svg0.LearnerState, population: Population
) -> dict[str, float]:
    """Every agent against the scripted opponents (``run.scripted_eval_matches`` each, policy
    means): the population's mean win/draw/loss shares and best win share, as ``eval/…``."""
    rates: Mapping[int, Any] = vs_scripted(
        svg0.policy_params(learner),
        range(len(population)),
        config.sumo,
        n_matches=config.run.scripted_eval_matches,
        seed=config.run.seed,
        bodies={a.id: a.genotype for a in population},
        nthread=config.run.physics_threads,
    )
    metrics = {}
    for kind in scripted_kinds(config.sumo):
        for name in ("win", "draw", "loss"):
            metrics[f"eval/{kind}/{name}"] = float(np.mean([r[kind][name] for r in rates.values()]))
        metrics[f"eval/{kind}/best_win"] = max(r[kind]["win"] for r in rates.values())
    return metrics
