"""The POEM training loop (paper §2, Algorithms 1–4, Appendix 7).

One iteration of :meth:`Trainer.run`:

1. the executor acts with the current policy snapshot in every running match and advances one
   control step (both sides' experience: 2 frames per match);
2. each side's transition goes to its own agent's replay (decentralised learning) and its
   observation to the agent's normaliser statistics; frame counters advance;
3. finished matches update Elo (Algorithm 3; a physics blow-up is logged and not rated), are
   logged, and their slots are refilled by random match-making (§2.1.2);
4. the population learner runs every update the replay ratio (``learner.samples_per_insert``)
   owes, as one vmapped call per round, and publishes a new policy snapshot;
5. every ``league.evolution_interval_frames`` an evolution event (Algorithm 1) runs: eligible
   recipient–donor pairs within each sub-population, selection at the Elo threshold, inheritance
   of network (+ optimiser and normaliser) state, hyperparameters by coin, body parameters in
   the body-improving sub-population only, then mutation;
6. periodically ratings, metrics and population snapshots are logged, and checkpoints written.

Determinism: one root seed (``run.seed``) is split by ``numpy.random.SeedSequence`` into the
streams for bodies, match-making, episode seeds, replay sampling and evolution, and into the JAX
key of network initialisation and acting. With the serial executor two runs of the same config
and seed are identical.

Resume: a checkpoint holds the learner state (optimiser state and normalisers included), the
population, the ratings, every RNG state and counter, and (optionally) the replay. Matches that
were running when it was written were never recorded; on resume they are abandoned, rows logged
after the checkpoint are dropped, and fresh matches start — no match row is duplicated or lost.

At inheritance the recipient's replay becomes a copy of the donor's by default
(``league.inherit_replay``; the paper does not say): the data of the policy and, in the
body-improving sub-population, of the body it inherits, so that both sub-populations are treated
alike ("keep" would leave a body-improving recipient with another body's experience).
"""

from __future__ import annotations

import math
import os
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from poem import configtools, experiment
from poem.errors import UserError
from poem.experiment import ExperimentConfig
from poem.genotype import ant_genotype, body_id
from poem.learner import checkpoint as learner_ckpt
from poem.learner import cloning, svg0
from poem.learner.config import HParams, hparam_dtype
from poem.learner.replay import PopulationReplay
from poem.pbt import elo, warmstart
from poem.pbt.curriculum import Curriculum
from poem.pbt.evolution import evolve, network_copies
from poem.pbt.matchmaking import sample_matches
from poem.pbt.population import (
    Population,
    SubPopulation,
    init_population,
    population_from_dict,
    population_to_dict,
)
from poem.runtime.executor import Executor, Experience, StartOptions
from poem.runtime.ray_backend import make_executor  # ray itself is imported lazily
from poem.sim import rules
from poem.sim.arena import shaping_weights
from poem.sim.scripted import SCRIPTED
from poem.store.checkpoint import (
    keep_last,
    latest_checkpoint,
    list_checkpoints,
    load_checkpoint,
    rng_from_state,
    save_checkpoint,
)
from poem.store.league import LeagueLog, MatchRow
from poem.store.metrics import MetricsLogger, MetricsSink, SQLiteSink, TensorBoardSink
from poem.store.rundir import RunDir, RunLock

HPARAM_NAMES = HParams._fields
_fold_in = jax.jit(jax.random.fold_in)  # un-jitted fold_in costs ~1 ms of dispatch per step
_SCRIPTED_BODY = ant_genotype()  # scripted opponents play in the body-fixed ant
WARM_START_CHUNK = 16
"""Agents warm-started together (demonstrations and one vmapped cloning call per chunk)."""
STREAMS = ("bodies", "matchmaking", "episodes", "replay", "evolution")


def hparams_arrays(pop: Population) -> HParams:
    """The learner's per-agent hyperparameter arrays from the population's mappings."""

    cols = {n: [a.hparams[n] for a in pop] for n in HPARAM_NAMES}
    return HParams(**{n: jnp.asarray(v, hparam_dtype(n)) for n, v in cols.items()})


@dataclass
class Counters:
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
    n_scripted: int = 0  # finished warm-up matches against scripted opponents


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


class Trainer:
    """Runs (or resumes) one POEM experiment in a run directory; see the module docstring."""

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
        lc = config.league
        self._lock = RunLock(run_dir.path)  # one training process per run directory
        self.executor = executor or make_executor(config, address=address)
        # children 0..len(STREAMS)-1: the numpy streams; then the JAX key; then the warm start
        seeds = np.random.SeedSequence(config.run.seed).spawn(len(STREAMS) + 2)
        self.rngs = {
            name: np.random.default_rng(s) for name, s in zip(STREAMS, seeds, strict=False)
        }
        self._warm_seed = seeds[len(STREAMS) + 1]
        jax_seed = int(seeds[len(STREAMS)].generate_state(1)[0])
        key_init, self.key_act = jax.random.split(jax.random.key(jax_seed))
        hp = {n: float(getattr(config.hparams, n)) for n in HPARAM_NAMES}
        self.population = init_population(
            lc.n_body_fixed,
            lc.n_body_improving,
            hp,
            self.rngs["bodies"],
            initial_rating=lc.initial_rating,
        )
        self.learner = svg0.init(
            key_init, config.learner, lc.n_agents, hparams_arrays(self.population)
        )
        self.replay = PopulationReplay(lc.n_agents, config.learner)
        self.counters = Counters(
            next_evolution_at=lc.evolution_interval_frames,
            next_log_at=0,
            next_checkpoint_at=config.run.checkpoint_every_frames,
        )
        self.league = LeagueLog(run_dir.league_path)
        sinks: list[MetricsSink] = [SQLiteSink(self.league)]
        if config.run.tensorboard:
            sinks.append(TensorBoardSink(run_dir.path / "tensorboard"))
        self.metrics = MetricsLogger(sinks)
        self.timings = {
            "physics": 0.0,
            "acting": 0.0,
            "replay": 0.0,
            "learning": 0.0,
            "league": 0.0,
            "checkpoint": 0.0,
        }
        self._metrics_acc: dict[str, list[float]] = {}
        self._wall_offset = 0.0
        self._hparams = hparams_arrays(self.population)
        self._pending_policy: svg0.PolicyParams | None = None
        self._checkpointed_at = -1  # total_frames of this process's last checkpoint
        self._interrupted = False
        self._learner_metrics: list[tuple[Any, Any]] = []
        self.curriculum = Curriculum(lc.curriculum, lc.n_agents)
        self._slot_agents = np.full((self.executor.n_matches, 2), -1, dtype=np.int64)
        self._slot_scripted = np.full(self.executor.n_matches, -1, dtype=np.int64)
        self._slot_bodies: list[tuple[str, str]] = [("", "")] * self.executor.n_matches
        self._warm_started = False

    # ------------------------------------------------------------------ setup / resume
    @classmethod
    def create(cls, config: ExperimentConfig, out: str | os.PathLike, **kw: Any) -> Trainer:
        run_dir = RunDir.create(out, configtools.to_dict(config))
        try:
            return cls(config, run_dir, **kw)
        except BaseException:
            run_dir.discard_unstarted()  # (nothing trained yet: the same --out works again)
            raise

    @classmethod
    def resume(cls, path: str | os.PathLike, **kw: Any) -> Trainer:
        """Continue a run from its last complete checkpoint (or from the start if it has none)."""
        run_dir = RunDir.open(path)
        config = experiment.from_dict(configtools.load_yaml(run_dir.config_path))
        trainer = cls(config, run_dir, **kw)
        ckpt = latest_checkpoint(run_dir.checkpoints_dir)
        if ckpt is None and list_checkpoints(run_dir.checkpoints_dir):
            # never start over (truncating the database) because every checkpoint is damaged
            trainer.close()
            names = ", ".join(p.name for p in list_checkpoints(run_dir.checkpoints_dir))
            raise UserError(
                f"resume: no checkpoint of {str(run_dir.path)!r} is complete and intact "
                f"({names}; the warnings above say why); nothing was changed. Restore one "
                f"from a backup, or move {str(run_dir.checkpoints_dir)!r} away to start the "
                "run again from the beginning"
            )
        if ckpt is None:
            trainer.league.truncate_after(None, 0)
            trainer._say(
                f"resume: no complete checkpoint in {run_dir.checkpoints_dir}; "
                "starting from the beginning"
            )
        else:
            try:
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
        p = ck.payload
        if "config" in p:  # (checkpoints of earlier versions have no copy of the config)
            changed = config_changes(p["config"], self.config)
            if changed:
                raise UserError(
                    f"resume: {str(self.run_dir.config_path)!r} differs from the config that "
                    f"{path.name} was trained with in {changed}; a resumed run keeps its config "
                    f"(only {', '.join(RESUME_MAY_CHANGE)} may change): restore those values "
                    "or start a new run"
                )
        with tempfile.TemporaryDirectory() as tmp:
            f = Path(tmp) / "learner.npz"
            f.write_bytes(p["learner"])
            self.learner = learner_ckpt.load(f, self.config.learner)
        self.population = population_from_dict(p["population"])
        for name in STREAMS:
            saved = p[f"rng_{name}"]
            self.rngs[name] = (
                saved if isinstance(saved, np.random.Generator) else (rng_from_state(saved))
            )
        self.key_act = jax.random.wrap_key_data(jnp.asarray(p["key_act"], dtype=jnp.uint32))
        c = p["counters"]
        self.counters = Counters(**c)
        if "curriculum" in p:
            self.curriculum.load_state_dict(p["curriculum"])
        # a checkpoint written at 0 frames after the warm start must not clone again
        self._warm_started = bool(p.get("warm_started", False))
        if "replay" in p:
            self.replay.load_state_dict(p["replay"])
            # the matches running at the checkpoint are abandoned: drop their partial sequences
            self.replay.drop_streams(np.arange(2 * self.executor.n_matches))
        self._wall_offset = float(ck.meta.get("wall_time", 0.0))
        self._checkpointed_at = self.counters.total_frames  # this state is on disk already
        self._hparams = hparams_arrays(self.population)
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
        c = self.counters
        with tempfile.TemporaryDirectory() as tmp:
            f = Path(tmp) / "learner.npz"
            learner_ckpt.save(self.learner, f)
            learner_bytes = f.read_bytes()
        payload: dict[str, Any] = {
            "learner": learner_bytes,
            "population": population_to_dict(self.population),
            "counters": dict(vars(c)),
            "key_act": np.asarray(jax.random.key_data(self.key_act)),
            "curriculum": self.curriculum.state_dict(),
            "warm_started": self._warm_started,
            "config": configtools.to_dict(self.config),  # what the state was trained with
        }
        for name in STREAMS:
            payload[f"rng_{name}"] = self.rngs[name]
        if self.config.run.save_replay:
            payload["replay"] = self.replay.state_dict()
        self.league.sync()  # the rows the checkpoint refers to are on disk before it is
        path = save_checkpoint(
            self.run_dir.checkpoints_dir,
            c.total_frames,
            payload,
            meta={
                "total_frames": c.total_frames,
                "last_match_id": c.next_match_id - 1,
                "wall_time": self._wall(),
            },
            overwrite=True,
        )
        keep_last(self.run_dir.checkpoints_dir, self.config.run.keep_checkpoints)
        self._checkpointed_at = c.total_frames
        self.timings["checkpoint"] += time.perf_counter() - t0
        return path

    # ------------------------------------------------------------------ the loop
    def _wall(self) -> float:
        return self._wall_offset + (time.time() - self._t_start)

    def _say(self, msg: str) -> None:
        if not self.quiet:
            print(msg, file=sys.stderr, flush=True)

    def _fill(self, slots: np.ndarray) -> None:
        """Random match-making (paper §2.1.2) for the free ``slots``, with the optional
        scripted warm-up opponents, curriculum and shaping schedules of the config."""
        if len(slots) == 0:
            return
        lc = self.config.league
        pop = self.population
        pairs = sample_matches(len(pop), len(slots), self.rngs["matchmaking"])
        seeds = self.rngs["episodes"].integers(0, 2**31 - 1, size=len(slots))
        frames = pop.frames()
        scripted = np.full(len(slots), -1, dtype=np.int64)
        warm = lc.warmup.active(frames[pairs[:, 0]])
        if warm.any():
            rng = self.rngs["matchmaking"]
            use = warm & (rng.random(len(slots)) < lc.warmup.probability)
            kinds = np.array([SCRIPTED.index(k) for k in lc.warmup.kinds])
            scripted[use] = kinds[rng.integers(0, len(kinds), size=int(use.sum()))]
            pairs = pairs.copy()
            pairs[use, 1] = -1
        genos = [
            (pop[int(a)].genotype, _SCRIPTED_BODY if b < 0 else pop[int(b)].genotype)
            for a, b in pairs
        ]
        self.curriculum.update_frames(frames)
        on = lc.curriculum.mode != "off"
        weights = shaping_weights(self.config.sumo.rewards, frames[np.maximum(pairs, 0)])
        weights[pairs < 0] = 0.0  # scripted sides are not learners
        options = StartOptions(
            start_distance=self.curriculum.start_distance(pairs) if on else None,
            platform_half_size=self.curriculum.platform_half_size(pairs) if on else None,
            weights=weights,
            scripted=scripted,
            strength=self.curriculum.opponent_strength(pairs) if on else None,
        )
        self.executor.start(slots, pairs, genos, seeds, options)
        self._slot_agents[slots] = pairs
        self._slot_scripted[slots] = scripted
        for s, (ga, gb) in zip(slots, genos, strict=True):
            self._slot_bodies[int(s)] = (body_id(ga), body_id(gb))

    def warm_start(self) -> None:
        """Clone the scripted teacher into every agent's actor (``league.warm_start``; see
        :mod:`poem.pbt.warmstart`). :meth:`run` calls it before the first match of a new run;
        call it earlier to evaluate the cloned agents first. Runs at most once."""
        ws = self.config.league.warm_start
        if not ws.enabled:
            raise UserError("warm_start: league.warm_start.teacher is 'off'")
        if self._warm_started or self.counters.total_frames:
            raise RuntimeError("warm_start: this run has already warm-started or trained")
        t0 = time.perf_counter()
        rng = np.random.default_rng(self._warm_seed)
        genos = self.population.genotypes()
        self._say(
            f"[poem] warm start: {ws.steps:,} {ws.teacher} demonstration steps in each of "
            f"{len(genos)} bodies, then {ws.updates:,} cloning updates per actor ..."
        )
        outcomes, mse = np.zeros(3, np.int64), []
        # WARM_START_CHUNK bodies at a time bound the demonstrations' memory (paper: 128 agents)
        for lo in range(0, len(genos), WARM_START_CHUNK):
            agents = np.arange(lo, min(lo + WARM_START_CHUNK, len(genos)))
            demo = warmstart.demonstrations(self.config.sumo, genos[lo : agents[-1] + 1], ws, rng)
            key = jax.random.key(int(rng.integers(0, 2**31 - 1)))
            self.learner, part = cloning.clone_actors(
                self.learner,
                agents,
                demo.obs,
                demo.actions,
                key,
                updates=ws.updates,
                batch_size=ws.batch_size,
                learning_rate=ws.learning_rate,
                scale=ws.scale,
            )
            outcomes += demo.outcomes.sum(axis=0)
            mse.extend(np.asarray(part).tolist())
            del demo
        wins, draws, losses = (int(x) for x in outcomes)
        n = max(int(outcomes.sum()), 1)
        seconds = time.perf_counter() - t0
        self.timings["warm_start"] = seconds
        self._warm_started = True
        self._wall_offset += seconds  # the run's wall clock includes the warm start
        self.metrics.write(
            0,
            {
                "warm_start/demonstration_steps": float(ws.steps * len(genos)),
                "warm_start/teacher_win": wins / n,
                "warm_start/teacher_draw": draws / n,
                "warm_start/teacher_loss": losses / n,
                "warm_start/clone_mse": float(np.mean(mse)),
                "warm_start/seconds": seconds,
            },
            self._wall_offset,
        )
        self._say(
            f"[poem] warm start: {ws.teacher} demonstrations, {ws.steps:,} "
            f"steps per agent against {ws.opponent} (teacher won {wins}/{n}); cloned "
            f"{len(genos)} actors, MSE {float(np.mean(mse)):.4f}, in {seconds:.0f} s"
        )

    def run(
        self, callback: Callable[[Trainer], None] | None = None, callback_every: int | None = None
    ) -> Summary:
        """Train until the budget; ``callback(self)`` runs every ``callback_every`` total frames
        (and at the end), e.g. for evaluations during training. The database and the run lock
        are released when it returns or raises."""
        try:
            return self._run(callback, callback_every)
        finally:
            self.metrics.close()
            self.league.close()
            self._lock.release()

    def _run(
        self, callback: Callable[[Trainer], None] | None, callback_every: int | None
    ) -> Summary:
        cfg = self.config
        next_callback = (
            math.inf
            if callback is None or not callback_every
            else (self.counters.total_frames // callback_every + 1) * callback_every
        )
        called_at = -1
        eval_every = cfg.run.scripted_eval_every_frames
        next_eval = (
            (self.counters.total_frames // eval_every + 1) * eval_every if eval_every else math.inf
        )
        c = self.counters
        budget = (
            cfg.league.total_frames
            if self.max_frames is None
            else min(cfg.league.total_frames, self.max_frames)
        )
        t_run = time.time()
        if c.total_frames == 0 and cfg.league.warm_start.enabled and not self._warm_started:
            self.warm_start()
        self._t_start = time.time()  # frames/s and ETA count from here
        t_last_progress = time.perf_counter()
        frames_at_start = c.total_frames
        if c.total_frames == 0:
            self.league.log_agents(self.population, 0)
            self.league.log_ratings(0, self.population.ids(), self.population.ratings())
        self._fill(np.arange(self.executor.n_matches))
        policy = svg0.policy_params(self.learner)
        at_boundary = True  # between two steps: the state is whole and can be checkpointed
        stop = _StopOnInterrupt()
        try:
            while c.total_frames < budget and not stop.requested:
                at_boundary = False
                key = _fold_in(self.key_act, c.step)
                t0 = time.perf_counter()
                exp = self.executor.step(policy, key)
                t1 = time.perf_counter()
                self._learn_from(exp)
                t2 = time.perf_counter()
                self._finish_matches(exp)
                t3 = time.perf_counter()
                policy = self._train() or policy
                t4 = time.perf_counter()
                self.timings["replay"] += t2 - t1
                self.timings["league"] += t3 - t2
                self.timings["learning"] += t4 - t3
                self.timings["physics"] = getattr(self.executor, "timings", {}).get(
                    "physics", t1 - t0
                )
                self.timings["acting"] = getattr(self.executor, "timings", {}).get("acting", 0.0)
                c.step += 1
                if c.total_frames >= c.next_evolution_at:
                    if self._evolve():
                        # recipients act with their inherited networks from the next step on
                        # (not with the snapshot taken before the copy, in their new bodies)
                        policy = self._pending_policy = svg0.policy_params(self.learner)
                    c.next_evolution_at += cfg.league.evolution_interval_frames
                # the step's training state is whole from here on (logging, evaluations and
                # callbacks only read it): an exception below still gets a final checkpoint
                at_boundary = True
                if c.total_frames >= c.next_log_at:
                    self._log(frames_at_start)
                    c.next_log_at += cfg.run.log_every_frames
                if c.total_frames >= next_eval:
                    self._scripted_eval()
                    next_eval = (c.total_frames // eval_every + 1) * eval_every
                if c.total_frames >= next_callback:
                    assert callback is not None and callback_every
                    callback(self)
                    called_at = c.total_frames
                    next_callback = (c.total_frames // callback_every + 1) * callback_every
                if c.total_frames >= c.next_checkpoint_at:
                    # the schedule is advanced first: the checkpoint holds the next one due
                    c.next_checkpoint_at += cfg.run.checkpoint_every_frames
                    self._checkpoint()
                now = time.perf_counter()
                if now - t_last_progress >= cfg.run.progress_seconds:
                    t_last_progress = now
                    self._progress(frames_at_start, budget)
        finally:
            stop.restore()
            self._interrupted = stop.requested
            if at_boundary:
                self._log(frames_at_start)
                if self._checkpointed_at != c.total_frames:  # (not again at the same frame)
                    self._checkpoint()
            else:  # an exception inside a step: its state is torn (e.g. rated, not logged)
                self._say(
                    "[poem] stopped inside a step: no final checkpoint; a resume "
                    "continues from the last periodic one"
                )
        if stop.requested:
            self._say(
                f"[poem] Ctrl-C: stopped at {c.total_frames:,} frames and checkpointed; "
                f"continue with: poem train --resume {self.run_dir.path}"
            )
        if callback is not None and called_at != c.total_frames:
            callback(self)
        summary = self._summary(time.time() - t_run, frames_at_start, time.time() - self._t_start)
        return summary

    # ------------------------------------------------------------------ pieces
    def _learn_from(self, exp: Experience) -> None:
        self.replay.add(
            exp.stream_ids,
            exp.agent_ids,
            exp.obs,
            exp.action,
            exp.log_prob,
            exp.reward,
            exp.discount,
            exp.next_obs,
            exp.last,
        )
        self.learner = svg0.update_normalizer(self.learner, exp.agent_ids, exp.obs)
        ids, counts = np.unique(exp.agent_ids, return_counts=True)
        self.population = self.population.add_frames(ids, counts)
        self.counters.total_frames += int(len(exp.agent_ids))
        self.counters.owed += len(exp.agent_ids) * self.config.learner.samples_per_insert
        for name, v in exp.terms.items():
            self._metrics_acc.setdefault(f"reward/{name}", []).append(float(np.mean(v)))

    def _finish_matches(self, exp: Experience) -> None:
        if len(exp.aborted_slots):
            # a lost match is never recorded or rated: drop its streams' partial sequences and
            # refill its slot with a new match
            aborted = np.asarray(exp.aborted_slots, dtype=np.int64)
            self.replay.drop_streams((2 * aborted[:, None] + np.arange(2)).reshape(-1))
            self._fill(aborted)
        if len(exp.finished_slots) == 0:
            return
        c = self.counters
        played = []  # (slot, a, b, code, why, length, returns) of the matches between agents
        for slot, res, why, length, ret in zip(
            exp.finished_slots, exp.outcome, exp.reason, exp.length, exp.returns, strict=True
        ):
            a, b = (int(x) for x in self._slot_agents[slot])
            code = {rules.A_WINS: 1, rules.B_WINS: -1}.get(int(res), 0)
            unstable = why == rules.UNSTABLE
            c.n_unstable += int(unstable)
            if not unstable:  # a physics fault says nothing about skill
                self.curriculum.record(a, code > 0)
            if b < 0:
                # a warm-up match against a scripted opponent: metrics only, never rated
                kind = SCRIPTED[int(self._slot_scripted[slot])]
                c.n_scripted += 1
                if not unstable:
                    for name, hit in (("win", code > 0), ("draw", code == 0), ("loss", code < 0)):
                        self._metrics_acc.setdefault(f"scripted/{kind}/{name}", []).append(
                            float(hit)
                        )
                continue
            if not unstable:
                self.curriculum.record(b, code < 0)
            played.append((int(slot), a, b, code, int(why), int(length), ret))
        a_ids = np.array([p[1] for p in played], dtype=np.int64)
        b_ids = np.array([p[2] for p in played], dtype=np.int64)
        codes = np.array([p[3] for p in played], dtype=np.int64)
        rated = elo.rate_matches(
            self.population.ratings(),
            a_ids,
            b_ids,
            (codes > 0).astype(float),
            (codes < 0).astype(float),
            self.config.league.elo_k,
            rated=np.array([p[4] != rules.UNSTABLE for p in played], dtype=bool),
        )
        ratings = rated.ratings
        rows = []
        for m, (slot, a, b, code, why, length, ret) in enumerate(played):
            body_a, body_b = self._slot_bodies[slot]
            rows.append(
                MatchRow(
                    id=c.next_match_id,
                    step=c.step,
                    total_frames=c.total_frames,
                    wall_time=time.time(),
                    agent_a=a,
                    agent_b=b,
                    body_a=body_a,
                    body_b=body_b,
                    outcome=code,
                    reason=rules.REASON_NAMES[why],
                    length=length,
                    return_a=float(ret[0]),
                    return_b=float(ret[1]),
                    rating_a_before=float(rated.before_i[m]),
                    rating_a_after=float(rated.after_i[m]),
                    rating_b_before=float(rated.before_j[m]),
                    rating_b_after=float(rated.after_j[m]),
                )
            )
            c.next_match_id += 1
        self.population = self.population.with_ratings(ratings)
        self.league.log_matches(rows)
        self._fill(exp.finished_slots)

    def _train(self) -> svg0.PolicyParams | None:
        """Dispatch the population updates the replay ratio owes; return the policy to act with.

        The replay ratio is honoured at the population level: every inserted frame owes
        ``samples_per_insert`` replayed transitions, and one population update replays
        ``B·k`` transitions for each of the P agents, so one update is due per
        ``P·B·k / samples_per_insert`` inserted frames. All agents are updated together (one
        vmapped call computes every agent anyway; updating only the few whose own ratio is due
        would waste the rest of the call). Random match-making gives every agent the same
        expected share of frames, so each agent's own ratio matches in expectation; the
        per-agent replayed and inserted counts are in the replay (``steps_inserted``).

        JAX dispatches asynchronously, so the updates run on XLA's threads while the executor
        keeps stepping physics (C threads, GIL released): learning and physics overlap. To
        keep that overlap *and* determinism, acting uses the snapshot of the previous update
        round (staleness of exactly one round, fixed by the step count, never by timing); the
        snapshot of this round is promoted when the next round starts. Metrics stay on the
        device until the next log.
        """
        lc = self.config.learner
        per_update = len(self.population) * lc.batch_size * lc.sequence_length
        if self.counters.owed < per_update:
            return None
        ready = self.replay.ready
        if not ready.any():
            # nothing can be trained yet: no debt accrues before min_replay_size
            self.counters.owed = 0.0
            return None
        promoted = self._pending_policy
        while self.counters.owed >= per_update:
            batch = self.replay.sample(self.rngs["replay"], agents=ready)
            self.learner, metrics = svg0.update(self.learner, batch, self._hparams)
            self._learner_metrics.append((metrics, batch.ready))
            self.counters.updates += int(ready.sum())
            self.counters.owed -= per_update
        self._pending_policy = svg0.policy_params(self.learner)
        return promoted

    def _collect_learner_metrics(self) -> None:
        for metrics, ready in self._learner_metrics:
            m = jax.device_get(metrics)
            ready = np.asarray(ready)
            for name in (
                "critic_loss",
                "actor_loss",
                "entropy",
                "q_mean",
                "policy_scale",
                "anchor_distance",
            ):
                if hasattr(m, name):
                    vals = np.asarray(getattr(m, name))[ready]
                    if vals.size:
                        self._metrics_acc.setdefault(f"learner/{name}", []).append(
                            float(np.mean(vals))
                        )
        self._learner_metrics = []

    def _evolve(self) -> bool:
        """One evolution event; True when some recipient inherited a donor's networks."""
        c = self.counters
        new_pop, events = evolve(
            self.population, self.config.league.evolution, self.rngs["evolution"], c.total_frames
        )
        if not events:
            return False
        recipients, donors = network_copies(events)
        if len(recipients):
            self.learner = svg0.copy_agent(self.learner, donors, recipients)
            mode = self.config.league.inherit_replay
            if mode == "copy":
                self.replay.copy(donors, recipients)
            elif mode == "clear":
                for r in recipients:
                    self.replay.clear(int(r))
        self.population = new_pop
        self._hparams = hparams_arrays(self.population)
        self.league.log_events(events)
        c.n_events += len(events)
        c.n_inherited += len(recipients)
        return bool(len(recipients))

    def _scripted_eval(self) -> None:
        """Every agent against the scripted opponents; shares logged as ``eval/…`` metrics."""
        from poem.analysis.vs_scripted import vs_scripted

        t0 = time.perf_counter()
        rates = vs_scripted(
            svg0.policy_params(self.learner),
            range(len(self.population)),
            self.config.sumo,
            n_matches=self.config.run.scripted_eval_matches,
            seed=self.config.run.seed,
            bodies={a.id: a.genotype for a in self.population},
            nthread=self.config.run.physics_threads,
        )
        metrics = {}
        for kind in SCRIPTED:
            for name in ("win", "draw", "loss"):
                metrics[f"eval/{kind}/{name}"] = float(
                    np.mean([r[kind][name] for r in rates.values()])
                )
            metrics[f"eval/{kind}/best_win"] = max(r[kind]["win"] for r in rates.values())
        self.metrics.write(self.counters.total_frames, metrics, self._wall())
        self.timings["evaluation"] = self.timings.get("evaluation", 0.0) + (
            time.perf_counter() - t0
        )

    def _log(self, frames_at_start: int) -> None:
        self._collect_learner_metrics()
        c = self.counters
        pop = self.population
        self.league.log_ratings(c.total_frames, pop.ids(), pop.ratings())
        self.league.log_agents(pop, c.total_frames)
        elapsed = max(self._wall() - self._wall_offset, 1e-9)
        metrics = {k: float(np.mean(v)) for k, v in self._metrics_acc.items() if v}
        metrics["throughput/frames_per_second"] = (c.total_frames - frames_at_start) / elapsed
        metrics["throughput/updates"] = float(c.updates)
        metrics["physics/unstable_matches"] = float(c.n_unstable)
        for k, v in self.timings.items():
            metrics[f"time/{k}"] = float(v)
        stats = getattr(self.executor, "stats", None)
        if stats is not None:
            metrics.update({f"executor/{k}": float(v) for k, v in stats().items()})
        self.metrics.write(c.total_frames, metrics, self._wall())
        self._metrics_acc = {}

    def _best(self, subpop: SubPopulation) -> tuple[int, float] | None:
        agents = self.population.by_subpop(subpop)
        if not agents:
            return None
        best = max(agents, key=lambda a: a.rating)
        return best.id, best.rating

    def _progress(self, frames_at_start: int, budget: int) -> None:
        c = self.counters
        elapsed = max(time.time() - self._t_start, 1e-9)
        fps = (c.total_frames - frames_at_start) / elapsed
        eta = (budget - c.total_frames) / fps if fps > 0 else math.inf
        bf = self._best(SubPopulation.BODY_FIXED)
        bi = self._best(SubPopulation.BODY_IMPROVING)
        fixed = f"fixed {bf[1]:.0f}" if bf else ""
        improving = f" improving {bi[1]:.0f}" if bi else ""
        self._say(
            f"[poem] frames {c.total_frames:,}/{budget:,} ({100 * c.total_frames / budget:.1f}%)"
            f" | {fps:,.0f} frames/s | ETA {_hms(eta)} | matches {c.next_match_id:,}"
            f" | updates {c.updates:,} | best Elo {fixed}{improving}"
            f" | evolution events {c.n_events} (inherited {c.n_inherited})"
            + (f" | scripted matches {c.n_scripted:,}" if c.n_scripted else "")
        )

    def _summary(self, wall: float, frames_at_start: int, training: float) -> Summary:
        """``wall``: the whole call (warm start included); ``training``: the training loop."""
        c = self.counters
        bf = self._best(SubPopulation.BODY_FIXED)
        return Summary(
            run_dir=self.run_dir.path,
            total_frames=c.total_frames,
            wall_time=wall,
            frames_per_second=(c.total_frames - frames_at_start) / max(training, 1e-9),
            matches=c.next_match_id,
            evolution_events=c.n_events,
            inherited=c.n_inherited,
            best_fixed=bf if bf else (-1, float("nan")),
            best_improving=self._best(SubPopulation.BODY_IMPROVING),
            population=self.population,
            interrupted=self._interrupted,
            frames_at_start=frames_at_start,
            budget=self.config.league.total_frames,
        )


RESUME_MAY_CHANGE = (
    "league.total_frames",
    "run.physics_threads",
    "run.progress_seconds",
    "run.keep_checkpoints",
    "run.checkpoint_every_frames",
    "run.log_every_frames",
    "run.scripted_eval_every_frames",
    "run.scripted_eval_matches",
    "run.ray_workers",
    "run.ray_steps_per_call",
    "run.ray_ready_timeout_s",
    "run.tensorboard",
)
"""Config keys a resumed run may change (by editing its ``config.yaml``): the budget,
bookkeeping and evaluation settings, which do not change what is learned, and the Ray
backend's worker layout (how experience is gathered; a Ray run is reproducible only for a fixed
layout, and not bit-identical to a serial one). Everything else must match the checkpoint."""


def config_changes(saved: dict[str, Any], config: ExperimentConfig) -> list[str]:
    """Dotted keys in which ``config`` differs from ``saved`` (a checkpoint's config dict),
    except :data:`RESUME_MAY_CHANGE`. Keys the saved config lacks (added by a later version)
    take this version's defaults; when it holds keys this version no longer knows, only the
    keys both have are compared."""
    now = configtools.to_dict(config)
    try:
        then = configtools.to_dict(experiment.from_dict(saved))
    except (ValueError, TypeError):
        then, now = _common(saved, now), _common(now, saved)
    return [k for k in _changed_keys(then, now) if not k.startswith(RESUME_MAY_CHANGE)]


def _common(a: Any, b: Any) -> Any:
    """``a`` restricted to the keys it shares with ``b`` (nested dicts)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return {k: _common(v, b[k]) for k, v in a.items() if k in b}
    return a


def _changed_keys(a: Any, b: Any, prefix: str = "") -> list[str]:
    """Dotted keys where the nested dicts ``a`` and ``b`` differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        out: list[str] = []
        for k in sorted(set(a) | set(b), key=str):
            out += _changed_keys(a.get(k), b.get(k), f"{prefix}{k}.")
        return out
    return [] if a == b else [prefix[:-1]]


class _StopOnInterrupt:
    """While a run trains, the first Ctrl-C (SIGINT) asks the loop to stop after the current
    step (so that the final checkpoint is of a whole step); a second one interrupts at once.
    Installed only in the main thread (elsewhere Ctrl-C keeps its default behaviour)."""

    def __init__(self) -> None:
        self.requested = False
        self._previous: Any = None
        self._installed = False
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handle)
            self._installed = True

    def _handle(self, signum: int, frame: Any) -> None:
        # (nothing is printed here: a write to stderr from a signal handler can interrupt
        # another one and raise; the loop reports the stop)
        if self.requested:
            self.restore()
            raise KeyboardInterrupt
        self.requested = True

    def restore(self) -> None:
        if self._installed:
            # (a handler installed from C reads back as None: put Python's default back)
            previous = signal.default_int_handler if self._previous is None else self._previous
            signal.signal(signal.SIGINT, previous)
            self._installed = False


def _hms(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "--:--:--"
    s = int(seconds)
    return f"{s // 3600:d}:{s % 3600 // 60:02d}:{s % 60:02d}"
