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

Determinism: one root seed (``run.seed``) is split into every random stream
(:func:`poem.train.state.seed_streams`). With the serial executor two runs of the same config
and seed are identical.

Resume: a checkpoint is a :class:`~poem.train.state.TrainingState` (learner, population,
ratings, every RNG state and counter, optionally the replay). Matches that
were running when it was written were never recorded; on resume they are abandoned, rows logged
after the checkpoint are dropped, and fresh matches start — no match row is duplicated or lost.

Replay ratio: every inserted frame owes ``learner.samples_per_insert`` replayed transitions, and
one population update replays ``B·k`` transitions for each of the P agents, so one update is due
per ``P·B·k / samples_per_insert`` inserted frames. All agents are updated together (one vmapped
call computes every agent anyway). Random match-making gives every agent the same expected share
of frames, so each agent's own ratio matches in expectation (the replay counts each agent's
inserted frames). JAX dispatches asynchronously, so the updates run on XLA's threads while the
executor steps physics (C threads, GIL released). To keep that overlap *and* determinism, acting
uses the snapshot of the previous update round (staleness of exactly one round, fixed by the
step count, never by timing).

At inheritance the recipient's replay becomes a copy of the donor's by default
(``league.inherit_replay``; the paper does not say): the data of the policy and, in the
body-improving sub-population, of the body it inherits, so that both sub-populations are treated
alike ("keep" would leave a body-improving recipient with another body's experience).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import jax
import numpy as np

from poem.learner import svg0
from poem.pbt.evolution import evolve, network_copies
from poem.runtime.executor import Experience
from poem.train import matches, reporting
from poem.train.interrupt import StopOnInterrupt
from poem.train.reporting import Summary
from poem.train.session import RunSession
from poem.train.state import hparams_arrays

_fold_in = jax.jit(jax.random.fold_in)  # un-jitted fold_in costs ~1 ms of dispatch per step


class Trainer(RunSession):
    """Runs (or resumes) one POEM experiment in a run directory; see the module docstring.
    ``Trainer.create(config, out)`` starts a run, ``Trainer.resume(out)`` continues one
    (:class:`~poem.train.session.RunSession`)."""

    def _fill(self, free: np.ndarray) -> None:
        self.slots.start(
            self.executor, free, self.config, self.population, self.rngs, self.curriculum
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
        cfg, c = self.config, self.counters
        eval_every = cfg.run.scripted_eval_every_frames
        # the next total-frame count due of each periodic action of the loop
        due = {
            "callback": _next_multiple(c.total_frames, callback_every if callback else 0),
            "eval": _next_multiple(c.total_frames, eval_every),
        }
        called_at = -1
        budget = cfg.league.total_frames
        if self.max_frames is not None:
            budget = min(budget, self.max_frames)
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
        stop = StopOnInterrupt()
        try:
            while c.total_frames < budget and not stop.requested:
                at_boundary = False
                policy = self._step(policy)
                # the step's training state is whole from here on (logging, evaluations and
                # callbacks only read it): an exception below still gets a final checkpoint
                at_boundary = True
                if c.total_frames >= c.next_log_at:
                    self._log(frames_at_start)
                    c.next_log_at += cfg.run.log_every_frames
                if c.total_frames >= due["eval"]:
                    self._scripted_eval()
                    due["eval"] = _next_multiple(c.total_frames, eval_every)
                if c.total_frames >= due["callback"]:
                    assert callback is not None and callback_every
                    callback(self)
                    called_at = c.total_frames
                    due["callback"] = _next_multiple(c.total_frames, callback_every)
                if c.total_frames >= c.next_checkpoint_at:
                    # the schedule is advanced first: the checkpoint holds the next one due
                    c.next_checkpoint_at += cfg.run.checkpoint_every_frames
                    self._checkpoint()
                if time.perf_counter() - t_last_progress >= cfg.run.progress_seconds:
                    t_last_progress = time.perf_counter()
                    fps = (c.total_frames - frames_at_start) / max(
                        time.time() - self._t_start, 1e-9
                    )
                    self._say(reporting.progress_line(c, budget, fps, self.population))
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
        return self._summary(time.time() - t_run, frames_at_start, time.time() - self._t_start)

    def _step(self, policy: svg0.PolicyParams) -> svg0.PolicyParams:
        """One control step of every match, its learning and its league; the policy to act with
        next."""
        c = self.counters
        t0 = time.perf_counter()
        exp = self.executor.step(policy, _fold_in(self.key_act, c.step))
        t1 = time.perf_counter()
        self._learn_from(exp)
        t2 = time.perf_counter()
        self._finish_matches(exp)
        t3 = time.perf_counter()
        policy = self._train() or policy
        t4 = time.perf_counter()
        # updates are dispatched asynchronously: "learning" is their dispatch, and the time the
        # next actions wait for them falls in the executor's "acting"
        self.timings["replay"] += t2 - t1
        self.timings["league"] += t3 - t2
        self.timings["learning"] += t4 - t3
        executor_timings = getattr(self.executor, "timings", {})
        self.timings["physics"] = executor_timings.get("physics", t1 - t0)
        self.timings["acting"] = executor_timings.get("acting", 0.0)
        c.step += 1
        if c.total_frames >= c.next_evolution_at:
            if self._evolve():
                # recipients act with their inherited networks from the next step on
                # (not with the snapshot taken before the copy, in their new bodies)
                policy = self._pending_policy = svg0.policy_params(self.learner)
            c.next_evolution_at += self.config.league.evolution_interval_frames
        return policy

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
        done = matches.finish(
            exp,
            self.slots,
            self.population,
            self.config.league.elo_k,
            c.step,
            c.total_frames,
            c.next_match_id,
        )
        c.n_unstable += done.unstable
        c.n_scripted += len(done.scripted)
        c.next_match_id += len(done.rows)
        for kind, code in done.scripted:
            for name, hit in (("win", code > 0), ("draw", code == 0), ("loss", code < 0)):
                self._metrics_acc.setdefault(f"scripted/{kind}/{name}", []).append(float(hit))
        self.population = done.population
        self.league.log_matches(done.rows)
        self._fill(exp.finished_slots)

    def _train(self) -> svg0.PolicyParams | None:
        """Dispatch the population updates the replay ratio owes (module docstring, "Replay
        ratio"); return the policy to act with."""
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


def _next_multiple(frames: int, every: int | None) -> float:
    """The first multiple of ``every`` after ``frames`` (infinity for none)."""
    return (frames // every + 1) * every if every else math.inf
