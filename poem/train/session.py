"""A run directory's training session: setup, resume, checkpoints, the warm start and what the
loop reports (the loop itself is :mod:`poem.train.loop`)."""

from __future__ import annotations

import dataclasses
import os
import sys
import time
from pathlib import Path
from typing import Any, Self

import jax
import jax.numpy as jnp
import numpy as np

from poem import configtools, experiment
from poem.analysis.competence import recent_matches, time_to_competence
from poem.errors import UserError
from poem.experiment import ExperimentConfig
from poem.learner import svg0
from poem.learner.replay import PopulationReplay
from poem.pbt import warmstart
from poem.pbt.curriculum import Curriculum
from poem.pbt.population import SubPopulation
from poem.runtime.executor import Executor
from poem.runtime.ray_backend import make_executor  # ray itself is imported lazily
from poem.store.checkpoint import (
    keep_last,
    load_checkpoint,
    rng_from_state,
    rng_state,
    save_checkpoint,
)
from poem.store.league import LeagueLog
from poem.store.metrics import MetricsLogger, MetricsSink, SQLiteSink, TensorBoardSink
from poem.store.rundir import RunDir, RunLock
from poem.train import matches, reporting
from poem.train.reporting import Summary
from poem.train.resume import check_resumable, checkpoint_to_resume
from poem.train.state import STREAMS, TrainingState, hparams_arrays, seed_streams
from poem.train.warm import clone_teacher


class RunSession:
    """The state and bookkeeping of one run that :class:`poem.train.loop.Trainer` trains: its
    config, run directory, executor, learner, population, replay, league log and metrics."""

    _t_start: float | None = None
    """When this process's training loop started (frames/s and ETA count from it)."""

    def __init__(
        self,
        config: ExperimentConfig,
        run_dir: RunDir,
        *,
        executor: Executor | None = None,
        quiet: bool = False,
        max_frames: int | None = None,
        address: str | None = None,
    ):
        self.config = config
        self.run_dir = run_dir
        self.quiet = quiet
        self.max_frames = max_frames
        self._lock = RunLock(run_dir.path)  # one training process per run directory
        self.executor = executor or make_executor(config, address=address)
        seeds = seed_streams(config.run.seed)
        self._warm_seed = seeds.warm_start
        self.replay = PopulationReplay(config.league.n_agents, config.learner)
        self.curriculum = Curriculum(config.league.curriculum, config.league.n_agents)
        self.slots = matches.Slots(self.executor.n_matches)
        self.league = LeagueLog(run_dir.league_path)
        sinks: list[MetricsSink] = [SQLiteSink(self.league)]
        if config.run.tensorboard:
            sinks.append(TensorBoardSink(run_dir.path / "tensorboard"))
        self.metrics = MetricsLogger(sinks)
        self.timings = dict.fromkeys(
            ("physics", "acting", "replay", "learning", "league", "checkpoint"), 0.0
        )
        self._metrics_acc: dict[str, list[float]] = {}
        self._learner_metrics: list[tuple[Any, Any]] = []
        self._pending_policy: svg0.PolicyParams | None = None
        self._checkpointed_at = -1  # total_frames of this process's last checkpoint
        self._interrupted = False
        self._adopt(TrainingState.initial(config, seeds))

    # ------------------------------------------------------------------ state
    def _adopt(self, state: TrainingState) -> None:
        """Continue from ``state`` (a new run's, or a checkpoint's)."""
        self.learner = state.learner
        self.population = state.population
        self.rngs = {n: rng_from_state(state.rngs[n]) for n in STREAMS}
        self.key_act = jax.random.wrap_key_data(jnp.asarray(state.key_act, dtype=jnp.uint32))
        self.counters = dataclasses.replace(state.counters)
        if state.curriculum is not None:
            self.curriculum.load_state_dict(dict(state.curriculum))
        self._warm_started = state.warm_started
        if state.replay is not None:
            self.replay.load_state_dict(dict(state.replay))
            # the matches running at the checkpoint are abandoned: drop their partial sequences
            self.replay.drop_streams(np.arange(2 * self.executor.n_matches))
        self._wall_offset = state.wall_time
        self._hparams = hparams_arrays(self.population)

    @property
    def state(self) -> TrainingState:
        """The training state now (meaningful between two steps), as data."""
        return TrainingState(
            config=self.config,
            learner=self.learner,
            population=self.population,
            rngs={n: rng_state(self.rngs[n]) for n in STREAMS},
            key_act=np.asarray(jax.random.key_data(self.key_act)),
            counters=dataclasses.replace(self.counters),
            curriculum=self.curriculum.state_dict(),
            warm_started=self._warm_started,
            replay=self.replay.state_dict() if self.config.run.save_replay else None,
            wall_time=self._wall(),
        )

    # ------------------------------------------------------------------ setup / resume
    @classmethod
    def create(cls, config: ExperimentConfig, out: str | os.PathLike, **kw: Any) -> Self:
        run_dir = RunDir.create(out, configtools.to_dict(config))
        try:
            return cls(config, run_dir, **kw)
        except BaseException:
            run_dir.discard_unstarted()  # (nothing trained yet: the same --out works again)
            raise

    @classmethod
    def resume(cls, path: str | os.PathLike, **kw: Any) -> Self:
        """Continue a run from its last complete checkpoint (or from the start if it has none)."""
        run_dir = RunDir.open(path)
        config = experiment.from_dict(configtools.load_yaml(run_dir.config_path))
        trainer = cls(config, run_dir, **kw)
        try:
            ckpt = checkpoint_to_resume(run_dir)
            if ckpt is None:
                trainer.league.truncate_after(None, 0)
                trainer._say(f"resume: no checkpoint in {run_dir.checkpoints_dir}; from the start")
            else:
                trainer._restore(ckpt)
        except BaseException:
            trainer.close()
            raise
        return trainer

    def close(self) -> None:
        """Release what a trainer that will not run holds (executor, database, run lock)."""
        self.executor.close()
        self.metrics.close()
        self.league.close()
        self._lock.release()

    def _restore(self, path: Path) -> None:
        ck = load_checkpoint(path)
        if "config" in ck.payload:  # (checkpoints of earlier versions have no copy of it)
            check_resumable(
                ck.payload["config"], self.config, str(self.run_dir.config_path), path.name
            )
        self._adopt(TrainingState.from_payload(ck.payload, self.config, ck.meta, str(path)))
        self._checkpointed_at = self.counters.total_frames  # this state is on disk already
        last = self.counters.next_match_id - 1
        dropped = self.league.truncate_after(
            last if last >= 0 else None, self.counters.total_frames
        )
        self._say(
            f"resume: from {path.name} at {self.counters.total_frames:,} frames "
            f"(match {last}); dropped rows written after it: {dropped}"
        )

    def _checkpoint(self) -> Path:
        t0 = time.perf_counter()
        state = self.state
        self.league.sync()  # the rows the checkpoint refers to are on disk before it is
        path = save_checkpoint(
            self.run_dir.checkpoints_dir,
            state.counters.total_frames,
            state.to_payload(),
            meta=state.meta,
            overwrite=True,
        )
        keep_last(self.run_dir.checkpoints_dir, self.config.run.keep_checkpoints)
        self._checkpointed_at = state.counters.total_frames
        self.timings["checkpoint"] += time.perf_counter() - t0
        return path

    def warm_start(self) -> None:
        """Clone the scripted teacher into every agent's actor (``league.warm_start``; see
        :mod:`poem.train.warm`). :meth:`run` calls it before the first match of a new run;
        call it earlier to evaluate the cloned agents first. Runs at most once."""
        ws = self.config.league.warm_start
        if not ws.enabled:
            raise UserError("warm_start: league.warm_start.teacher is 'off'")
        if self._warm_started or self.counters.total_frames:
            raise RuntimeError("warm_start: this run has already warm-started or trained")
        n = len(self.population)
        self._say(
            f"[poem] warm start: {ws.steps:,} {ws.teacher} demonstration steps in each of "
            f"{n} bodies, then {ws.updates:,} cloning updates per actor ..."
        )
        self.learner, m = clone_teacher(self.config, self.learner, self.population, self._warm_seed)
        self.timings["warm_start"] = m["warm_start/seconds"]
        self._warm_started = True
        self._wall_offset += m["warm_start/seconds"]  # the run's wall clock includes it
        self.metrics.write(0, m, self._wall_offset)
        won = round(m["warm_start/teacher_win"] * m["warm_start/teacher_matches"])
        self._say(
            f"[poem] warm start: {ws.teacher} demonstrations, {ws.steps:,} steps per agent "
            f"against {warmstart.DEMO_OPPONENT} "
            f"(teacher won {won}/{m['warm_start/teacher_matches']:.0f}); "
            f"cloned {n} actors, MSE {m['warm_start/clone_mse']:.4f}, in "
            f"{m['warm_start/seconds']:.0f} s"
        )

    # ------------------------------------------------------------------ the loop
    def _wall(self) -> float:
        """Seconds of training of the run so far (earlier sessions included)."""
        if self._t_start is None:  # not training yet
            return self._wall_offset
        return self._wall_offset + (time.time() - self._t_start)

    def _say(self, msg: str) -> None:
        if not self.quiet:
            print(msg, file=sys.stderr, flush=True)

    def _scripted_eval(self) -> None:
        """Every agent against the scripted opponents; shares logged as ``eval/…`` metrics."""
        t0 = time.perf_counter()
        metrics = reporting.scripted_eval_metrics(self.config, self.learner, self.population)
        self.metrics.write(self.counters.total_frames, metrics, self._wall())
        self.timings["evaluation"] = self.timings.get("evaluation", 0.0) + (
            time.perf_counter() - t0
        )

    def _log(self, frames_at_start: int) -> None:
        reporting.learner_metric_means(self._learner_metrics, self._metrics_acc)
        self._learner_metrics = []
        c, pop = self.counters, self.population
        self.league.log_ratings(c.total_frames, pop.ids(), pop.ratings())
        self.league.log_agents(pop, c.total_frames)
        elapsed = max(self._wall() - self._wall_offset, 1e-9)
        stats = getattr(self.executor, "stats", None)
        metrics = reporting.run_metrics(
            self._metrics_acc,
            c,
            (c.total_frames - frames_at_start) / elapsed,
            self.timings,
            stats() if stats is not None else {},
        )
        self.metrics.write(c.total_frames, metrics, self._wall())
        self._metrics_acc = {}

    def _summary(self, wall: float, frames_at_start: int, training: float) -> Summary:
        """``wall``: the whole call (warm start included); ``training``: the training loop."""
        c = self.counters
        return Summary(
            run_dir=self.run_dir.path,
            total_frames=c.total_frames,
            wall_time=wall,
            frames_per_second=(c.total_frames - frames_at_start) / max(training, 1e-9),
            matches=c.next_match_id,
            evolution_events=c.n_events,
            inherited=c.n_inherited,
            best_fixed=reporting.best(self.population, SubPopulation.BODY_FIXED)
            or (-1, float("nan")),
            best_improving=reporting.best(self.population, SubPopulation.BODY_IMPROVING),
            population=self.population,
            interrupted=self._interrupted,
            frames_at_start=frames_at_start,
            budget=self.config.league.total_frames,
            competence=time_to_competence(self.league.metrics("eval/standing/win")),
            recent=recent_matches(self.league, c.total_frames),
        )
