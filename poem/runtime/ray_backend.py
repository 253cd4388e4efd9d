"""The Ray backend of the executor protocol (optional extra ``poem[ray]``; issue 7).

This is the only module of ``poem`` that imports ``ray``, and it does so lazily (inside functions),
so ``import poem.runtime.ray_backend`` works without Ray installed; only building a
:class:`RayExecutor` needs it (:func:`make_executor` names the extra if it is missing).

Architecture
    The league (population, Elo, match-making, evolution, SQLite log, checkpoints) and the
    population learner stay in the driver, :class:`poem.train.loop.Trainer`, exactly as with the
    serial backend. :class:`RayExecutor` replaces only the match slots: ``n_workers`` rollout
    workers (Ray actors, ``num_cpus=threads_per_worker`` each), worker ``w`` owning a contiguous
    share of the ``n_matches`` slots in its own :class:`poem.sim.batch.MatchBatch` (through an
    in-actor :class:`~poem.runtime.executor.SerialExecutor`). One remote call per worker with a
    running match carries the matches to start (:meth:`RayExecutor.start` queues them, no round
    trip of its own), the policy if it changed, and the step key; the worker starts the queued
    matches, acts for its own slots (:func:`poem.runtime.acting.act_grouped`, one jitted call)
    and advances them ``steps_per_call`` control steps (default 1). The results come back as one
    batch per worker and call and are concatenated in slot order into the same
    :class:`~poem.runtime.executor.Experience` layout as the serial executor (stream id =
    2·slot + side). The learner is *not* distributed in this implementation: it runs in the
    driver process (one vmapped, jitted update of the whole population), so more workers buy
    environment frames/s, not agent-updates/s.

Policy transport and staleness
    The policy (stacked actors + frozen observation statistics) goes through Ray's object store
    once per distinct policy: when the object passed to :meth:`~RayExecutor.step` is not the one
    of the previous call (identity check), it is converted to numpy and ``ray.put`` once and its
    version number increases; the ObjectRef is passed only to workers whose last version is
    older (other calls carry just the version number), and a worker ``device_put``-s the
    parameters once per version. With ``steps_per_call=1`` the call blocks until every worker
    has returned, so the policy a worker acts with in call ``t`` is the one the driver passed in
    call ``t``: the Ray backend adds **no** staleness; the only staleness is the Trainer's own,
    the same as with the serial backend (acting uses the snapshot of the previous update round:
    exactly one round, fixed by the step count). With ``steps_per_call=K`` a worker runs K steps
    with the policy of the call that started the block, so up to K − 1 further steps act with an
    older policy than the Trainer's newest; the learner is off-policy (the behaviour
    log-probabilities are recorded and Retrace corrects for the difference). Logged in
    :meth:`RayExecutor.stats`: ``policy_versions`` (distinct policies sent), ``policy_bytes``,
    ``stale_steps`` (steps acted with an older policy than the one passed) and
    ``max_stale_steps`` (≤ K − 1; 0 with K = 1); each new version is also logged at DEBUG level
    on the ``poem.runtime.ray_backend`` logger.

Keys and determinism
    Step ``j`` of a call acts, in worker ``w``, with ``fold_in(fold_in(key, w), j)`` of the call's
    step key. For a fixed ``n_workers`` and ``steps_per_call``, and as long as no worker dies, a
    run is deterministic (every random choice is keyed; physics is per slot; tested), but it is
    *not* bit-identical to the serial backend (different acting noise), nor across different
    ``n_workers``.

Faults
    A rollout worker that dies (``ray.kill``, a crashed process, a lost node: ``RayActorError``)
    is recreated with a fresh MatchBatch (at most ``max_restarts`` times per worker), and every
    match it was running or about to start is reported in ``Experience.aborted_slots`` of that
    call and dropped: it is never recorded or rated, so Elo and the match log stay consistent,
    and the driver refills the slot. The caller must also drop those streams' pending partial
    sequences in its replay (stream ids ``2·slot`` and ``2·slot + 1``), or the slot's next match
    would continue the lost episode. The experience of that worker's last call is lost with it;
    nothing recorded as finished is lost. A learner (driver) failure is a normal crash:
    ``poem train --resume RUN_DIR`` continues from the last checkpoint.

Warm-up
    Each worker compiles acting for all its padded shapes on its first policy (≈1 s per shape
    and worker, in parallel); :meth:`RayExecutor.prime` does it up front.

    ex = RayExecutor(16, SumoConfig(), n_workers=2)
    trainer = Trainer(config, run_dir, executor=ex)
    ...
    ex.close()
"""

from __future__ import annotations

import collections
import functools
import logging
import os
import time
from collections.abc import Sequence
from typing import Any

import jax
import numpy as np

from poem.errors import UserError
from poem.runtime.executor import Executor, Experience, SerialExecutor, StartOptions
from poem.sim.arena import SumoConfig

log = logging.getLogger(__name__)

_INSTALL_HINT = "the Ray backend needs the optional extra: pip install 'poem[ray]' (ray>=2.20)"


def _ray() -> Any:
    try:
        import ray
    except ImportError as exc:  # pragma: no cover - exercised only without ray
        raise UserError(_INSTALL_HINT) from exc
    return ray


def ray_available() -> bool:
    """Whether ``ray`` can be imported (the optional extra is installed)."""
    try:
        import ray  # noqa: F401
    except ImportError:
        return False
    return True


def init_ray(address: str | None = None, num_cpus: int | None = None) -> bool:
    """Connect to Ray: ``address`` (or ``$RAY_ADDRESS``) joins a cluster, else a local Ray with
    ``num_cpus`` (default: this machine's CPUs) starts. Returns True if this call started or
    joined Ray, False if it was already initialised (then nothing is changed)."""
    ray = _ray()
    if ray.is_initialized():
        return False
    address = address or os.environ.get("RAY_ADDRESS") or None
    if address:
        ray.init(address=address)
    else:
        ray.init(num_cpus=num_cpus or os.cpu_count(), include_dashboard=False)
    return True


def split_slots(n_matches: int, n_workers: int) -> list[np.ndarray]:
    """Contiguous shares of ``range(n_matches)``, sizes differing by at most one."""
    if not 1 <= n_workers <= n_matches:
        raise UserError(
            f"RayExecutor: n_workers must lie in [1, n_matches={n_matches}], got {n_workers}"
        )
    return [s.astype(np.int64) for s in np.array_split(np.arange(n_matches), n_workers)]


@functools.partial(jax.jit, static_argnames=("impl",))
def _worker_key(key_data: jax.Array, index: int, j: int, impl: str | None) -> jax.Array:
    """``fold_in(fold_in(key, index), j)`` of the step key sent as raw data (jitted: un-jitted
    key handling costs ~0.4 ms a step)."""
    key = key_data if impl is None else jax.random.wrap_key_data(key_data, impl=impl)
    return jax.random.fold_in(jax.random.fold_in(key, index), j)


class RolloutWorker:
    """Body of a rollout actor: a :class:`SerialExecutor` over ``n_slots`` local slots.

    Plain class (wrapped by ``ray.remote`` in :class:`RayExecutor`) so that it can also be
    exercised in-process. The driver maps local slot ``i`` to global slot ``offset + i``.
    """

    def __init__(self, index: int, n_slots: int, config: SumoConfig, nthread: int = 1):
        self.index = int(index)
        self.executor = SerialExecutor(n_slots, config, nthread=nthread)
        self.version = -1
        self.policy: Any = None

    def ready(self) -> int:
        return os.getpid()

    def prime(self) -> None:
        """Compile acting for every padded shape this worker can meet (R = 1, 2, 4, … up to its
        slot count; see :mod:`poem.runtime.acting`), on the first policy and in every worker at
        once, instead of one stall per new shape and worker during the run."""
        from poem.runtime.acting import _act_padded

        p, d = self.policy.num_agents, self.policy.config.obs_dim
        key = jax.random.key(0)
        r = 1
        while True:
            jax.block_until_ready(
                _act_padded(self.policy, np.zeros((p, r, d), np.float32), key, deterministic=False)
            )
            if r >= self.executor.n_matches:
                break
            r *= 2

    def set_policy(self, version: int, policy: Any) -> int:
        """Hold ``policy`` (host arrays) on the device as ``version``; compile on the first."""
        first = self.policy is None
        self.policy = jax.device_put(policy)
        self.version = int(version)
        if first:
            self.prime()
        return self.version

    def run(
        self,
        version: int,
        policy: Any,
        key_data: np.ndarray,
        key_impl: str | None,
        n_steps: int = 1,
        starts: Sequence[tuple] = (),
    ) -> tuple[list[Experience], int, dict[str, float]]:
        """Start the queued matches (``starts``: ``(slots, agents, genotypes, seeds)`` tuples of
        :meth:`start`), then up to ``n_steps`` control steps of the running matches with policy
        ``version`` (``policy`` is sent only when the version changes, else None); stops early
        when none is running. Step ``j`` acts with ``fold_in(fold_in(key, index), j)``."""
        t0 = time.perf_counter()
        for args in starts:
            self.executor.start(*args)
        t_reset = time.perf_counter() - t0
        if policy is not None:
            self.set_policy(version, policy)
        if version != self.version:
            raise RuntimeError(
                f"rollout worker {self.index} holds policy version "
                f"{self.version}, the driver expects {version}"
            )
        before = dict(self.executor.timings)
        out = []
        for j in range(int(n_steps)):
            if not self.executor.batch.active.any():
                break
            out.append(
                self.executor.step(self.policy, _worker_key(key_data, self.index, j, key_impl))
            )
        timings = {k: v - before.get(k, 0.0) for k, v in self.executor.timings.items()}
        timings["reset"] = t_reset
        return out, self.version, timings


def _offset(exp: Experience, offset: int) -> Experience:
    """Local slot ids of a worker's experience → global ones."""
    if offset == 0:
        return exp
    return exp._replace(
        stream_ids=exp.stream_ids + 2 * offset, finished_slots=exp.finished_slots + offset
    )


def _empty(obs_dim: int, act_dim: int, aborted: np.ndarray) -> Experience:
    f32 = np.float32
    return Experience(
        stream_ids=np.zeros(0, np.int64),
        agent_ids=np.zeros(0, np.int64),
        obs=np.zeros((0, obs_dim), f32),
        action=np.zeros((0, act_dim), f32),
        log_prob=np.zeros(0, f32),
        reward=np.zeros(0, f32),
        discount=np.zeros(0, f32),
        next_obs=np.zeros((0, obs_dim), f32),
        last=np.zeros(0, bool),
        finished_slots=np.zeros(0, np.int64),
        outcome=np.zeros(0, np.int8),
        reason=np.zeros(0, np.int8),
        length=np.zeros(0, np.int64),
        returns=np.zeros((0, 2), f32),
        terms={},
        aborted_slots=aborted,
    )


def _concat(parts: list[Experience]) -> Experience:
    """One Experience from the workers' (already offset, slot-ordered) parts."""
    if len(parts) == 1:
        return parts[0]
    fields: dict[str, Any] = {
        name: np.concatenate([getattr(p, name) for p in parts], axis=0)
        for name in Experience._fields
        if name not in ("terms", "aborted_slots")
    }
    fields["terms"] = {k: np.concatenate([p.terms[k] for p in parts]) for k in parts[0].terms}
    return Experience(**fields)


_FAULTS: tuple[type[BaseException], ...] | None = None


def _fault_types() -> tuple[type[BaseException], ...]:
    global _FAULTS
    if _FAULTS is None:
        ex = _ray().exceptions
        _FAULTS = tuple(
            getattr(ex, n)
            for n in ("RayActorError", "WorkerCrashedError", "ObjectLostError", "NodeDiedError")
            if hasattr(ex, n)
        )
    return _FAULTS


class RayExecutor:
    """Match slots on ``n_workers`` Ray rollout actors; see the module docstring.

    Args:
      n_matches: concurrent match slots (``league.n_matches``).
      sumo_config: the game (``ExperimentConfig.sumo``).
      n_workers: rollout actors; worker ``w`` owns the contiguous slots
        ``split_slots(n_matches, n_workers)[w]``.
      address: Ray address to join (``"auto"``, ``"ray://host:10001"``, ``"host:6379"``); None:
        ``$RAY_ADDRESS`` if set, else a local Ray with this machine's CPUs. Ignored if Ray is
        already initialised in this process.
      threads_per_worker: MuJoCo threads of each worker's MatchBatch, and the CPUs it reserves.
      steps_per_call: control steps a worker runs per remote call (default 1: synchronous, no
        staleness beyond the Trainer's). ``K > 1`` amortises the per-call overhead (≈1–2 ms on
        this machine) over K steps; the cost is bounded and logged: a worker acts up to K − 1
        steps with the policy of the call that started the block (``stale_steps``,
        ``max_stale_steps`` in :meth:`stats`), and a slot that finishes inside a block idles
        until the block ends (at most K − 1 steps) before its new match starts.
      max_restarts: how often one worker may be recreated before the run fails.
      worker_env: extra environment variables of the worker processes (set by default: JAX on
        CPU, ``OMP_NUM_THREADS``, and with one thread per worker a single-threaded XLA, so that
        workers do not oversubscribe their CPUs).
      ready_timeout_s: how long to wait for the workers to start (a cluster whose CPUs other
        jobs hold would otherwise keep the run waiting without a word).
    """

    def __init__(
        self,
        n_matches: int,
        sumo_config: SumoConfig,
        n_workers: int,
        address: str | None = None,
        threads_per_worker: int = 1,
        *,
        steps_per_call: int = 1,
        max_restarts: int = 10,
        worker_env: dict[str, str] | None = None,
        ready_timeout_s: float = 300.0,
    ):
        ray = _ray()
        if threads_per_worker < 1:
            raise UserError(
                f"RayExecutor: threads_per_worker must be >= 1, got {threads_per_worker}"
            )
        if steps_per_call < 1:
            raise UserError(f"RayExecutor: steps_per_call must be >= 1, got {steps_per_call}")
        self.n_matches = int(n_matches)
        self.n_workers = int(n_workers)
        self.config = sumo_config
        self.threads_per_worker = int(threads_per_worker)
        self.steps_per_call = int(steps_per_call)
        self.max_restarts = int(max_restarts)
        self.shares = split_slots(self.n_matches, self.n_workers)
        self.offsets = [int(sh[0]) for sh in self.shares]
        self._owner = np.concatenate([np.full(len(sh), w) for w, sh in enumerate(self.shares)])
        self._owns_ray = init_ray(address)
        env = {
            "JAX_PLATFORMS": os.environ.get("JAX_PLATFORMS", "cpu"),
            "OMP_NUM_THREADS": str(self.threads_per_worker),
        }
        if self.threads_per_worker == 1:  # one CPU: XLA's thread pool would only contend
            env["XLA_FLAGS"] = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
        env.update(worker_env or {})
        self._actor_cls = ray.remote(RolloutWorker).options(
            num_cpus=self.threads_per_worker, max_restarts=0, runtime_env={"env_vars": env}
        )
        self._active = np.zeros(self.n_matches, dtype=bool)
        self._pending_starts: list[list[tuple]] = [[] for _ in range(self.n_workers)]
        self._worker_version = np.full(self.n_workers, -1, dtype=np.int64)
        self.restarts = np.zeros(self.n_workers, dtype=np.int64)
        self.workers = [self._spawn(w) for w in range(self.n_workers)]
        # wait for the actors once, so that the first step is not charged with their start-up
        try:
            self.worker_pids = ray.get(
                [a.ready.remote() for a in self.workers], timeout=ready_timeout_s
            )
        except ray.exceptions.GetTimeoutError:
            for a in self.workers:
                ray.kill(a, no_restart=True)
            resources = (ray.cluster_resources(), ray.available_resources())
            if self._owns_ray:
                ray.shutdown()
            raise RuntimeError(
                f"Ray did not start {self.n_workers} rollout workers of "
                f"{self.threads_per_worker} CPU(s) each within {ready_timeout_s:g} s (cluster "
                f"resources {resources[0]}, available {resources[1]}): other jobs may hold the "
                "CPUs, or the cluster has fewer than the workers need"
            ) from None
        self._policy_obj: Any = None
        self._policy_ref: Any = None
        self._version = -1
        self._queue: collections.deque[Experience] = collections.deque()
        self._block_policy: Any = None
        self._block_pos = 0
        self.timings = {
            "physics": 0.0,
            "acting": 0.0,
            "reset": 0.0,
            "transport": 0.0,
            "policy_put": 0.0,
        }
        self.counters = {
            "steps": 0,
            "calls": 0,
            "policy_versions": 0,
            "policy_bytes": 0,
            "matches_started": 0,
            "matches_finished": 0,
            "matches_aborted": 0,
            "restarts": 0,
            "stale_steps": 0,
            "max_stale_steps": 0,
        }

    # ------------------------------------------------------------------ actors
    def _spawn(self, w: int) -> Any:
        return self._actor_cls.remote(w, len(self.shares[w]), self.config, self.threads_per_worker)

    def _restart(self, w: int, exc: BaseException) -> np.ndarray:
        """Recreate worker ``w``; returns the global slots of its lost matches."""
        ray = _ray()
        share = self.shares[w]
        lost = share[self._active[share]]
        self._active[share] = False
        self._pending_starts[w] = []
        self._worker_version[w] = -1
        self.restarts[w] += 1
        self.counters["restarts"] += 1
        self.counters["matches_aborted"] += len(lost)
        first_line = str(exc).splitlines()[0] if str(exc) else ""
        if self.restarts[w] > self.max_restarts:
            raise RuntimeError(
                f"RayExecutor: rollout worker {w} died {self.restarts[w]} times "
                f"(max_restarts={self.max_restarts}); last error: "
                f"{type(exc).__name__}: {first_line}"
            ) from exc
        log.warning(
            "rollout worker %d died (%s: %s); restarting it; %d unfinished matches "
            "aborted (slots %s)",
            w,
            type(exc).__name__,
            first_line,
            len(lost),
            lost.tolist(),
        )
        try:
            ray.kill(self.workers[w], no_restart=True)
        except Exception:  # noqa: BLE001 - it is dead already
            pass
        self.workers[w] = self._spawn(w)
        return lost

    # ------------------------------------------------------------------ protocol
    def start(
        self, slots, agents, genotypes: Sequence, seeds, options: StartOptions | None = None
    ) -> None:
        """Queue new matches for the slots' workers; they travel with the worker's next step
        call (no extra round trip; errors such as an invalid body surface there)."""
        slots = np.asarray(slots, dtype=np.int64)
        if len(slots) == 0:
            return
        if slots.min() < 0 or slots.max() >= self.n_matches:
            raise ValueError(f"start: slots must lie in [0, {self.n_matches}), got {slots}")
        agents = np.asarray(agents, dtype=np.int64).reshape(len(slots), 2)
        seeds = np.asarray(seeds)
        owner = self._owner[slots]
        for w in np.unique(owner):
            sel = np.flatnonzero(owner == w)
            self._pending_starts[w].append(
                (
                    slots[sel] - self.offsets[w],
                    agents[sel],
                    [genotypes[int(i)] for i in sel],
                    seeds[sel],
                    None if options is None else options.select(sel),
                )
            )
        self._active[slots] = True
        self.counters["matches_started"] += len(slots)

    def running(self) -> np.ndarray:
        return self._active.copy()

    def prime(self, policy: Any) -> None:
        """Send ``policy`` to every worker now and wait until each has compiled acting for all
        its shapes (otherwise done inside the first step; call this to keep that one-off
        compile, ≈1 s per shape and worker, out of a timed run)."""
        ray = _ray()
        self._publish(policy)
        ray.get(
            [
                self.workers[w].set_policy.remote(self._version, self._policy_ref)
                for w in range(self.n_workers)
            ]
        )
        self._worker_version[:] = self._version

    @property
    def buffered(self) -> int:
        """Steps of the current block not handed out yet (0 with ``steps_per_call=1``)."""
        return len(self._queue)

    def _publish(self, policy: Any) -> None:
        """``ray.put`` the policy once per distinct policy object (identity check)."""
        if policy is self._policy_obj:
            return
        ray = _ray()
        t0 = time.perf_counter()
        host = jax.device_get(policy)
        self._policy_ref = ray.put(host)
        self._policy_obj = policy
        self._version += 1
        nbytes = sum(int(np.asarray(x).nbytes) for x in jax.tree.leaves(host))
        self.counters["policy_versions"] += 1
        self.counters["policy_bytes"] += nbytes
        self.timings["policy_put"] += time.perf_counter() - t0
        log.debug(
            "policy version %d sent (%d bytes) at executor step %d",
            self._version,
            nbytes,
            self.counters["steps"],
        )

    def step(self, policy: Any, key: jax.Array) -> Experience:
        if not self._queue:
            self._run_block(policy, key)
        elif policy is not self._block_policy:
            # a newer policy than the block's was passed: acted on from the next block
            self.counters["stale_steps"] += 1
            self.counters["max_stale_steps"] = max(
                self.counters["max_stale_steps"], self._block_pos
            )
        exp = self._queue.popleft()
        self._block_pos += 1
        self._active[exp.finished_slots] = False
        self.counters["matches_finished"] += len(exp.finished_slots)
        self.counters["steps"] += 1
        return exp

    def _run_block(self, policy: Any, key: jax.Array) -> None:
        """One remote call per worker with running matches: ``steps_per_call`` steps each."""
        ray = _ray()
        t0 = time.perf_counter()
        self._publish(policy)
        self._block_policy, self._block_pos = policy, 0
        if jax.numpy.issubdtype(key.dtype, jax.dtypes.prng_key):
            key_data = np.asarray(jax.random.key_data(key))
            key_impl: str | None = str(jax.random.key_impl(key))
        else:
            key_data, key_impl = np.asarray(key), None
        calls = []
        for w, share in enumerate(self.shares):
            if not self._active[share].any():
                continue
            send = self._policy_ref if self._worker_version[w] != self._version else None
            calls.append(
                (
                    w,
                    self.workers[w].run.remote(
                        self._version,
                        send,
                        key_data,
                        key_impl,
                        self.steps_per_call,
                        self._pending_starts[w],
                    ),
                )
            )
            self._worker_version[w] = self._version
            self._pending_starts[w] = []
        blocks: list[list[Experience]] = []
        aborted: list[np.ndarray] = []
        slowest = {"physics": 0.0, "acting": 0.0, "reset": 0.0, "total": 0.0}
        faults = _fault_types()
        for w, ref in calls:
            try:
                steps, _, timings = ray.get(ref)
            except faults as exc:
                aborted.append(self._restart(w, exc))
                continue
            for k in ("physics", "acting", "reset"):
                slowest[k] = max(slowest[k], timings.get(k, 0.0))
            slowest["total"] = max(
                slowest["total"], sum(timings.get(k, 0.0) for k in ("physics", "acting", "reset"))
            )
            blocks.append([_offset(e, self.offsets[w]) for e in steps])
        lost = (
            np.sort(np.concatenate(aborted)).astype(np.int64) if aborted else np.zeros(0, np.int64)
        )
        n_steps = max((len(b) for b in blocks), default=0)
        cfg = policy.config
        for j in range(max(n_steps, 1)):
            parts = [b[j] for b in blocks if len(b) > j]
            exp = _concat(parts) if parts else _empty(cfg.obs_dim, cfg.act_dim, lost)
            self._queue.append(
                exp._replace(aborted_slots=lost if j == 0 else np.zeros(0, np.int64))
            )
        self.counters["calls"] += 1
        for k in ("physics", "acting", "reset"):
            self.timings[k] += slowest[k]
        self.timings["transport"] += max(0.0, time.perf_counter() - t0 - slowest["total"])

    def stats(self) -> dict[str, float]:
        """Counters for logging: steps and remote calls, policy versions sent and their bytes,
        ``stale_steps`` / ``max_stale_steps`` (steps acted with an older policy than the
        Trainer's current one; 0 with ``steps_per_call=1``), restarts, started / finished /
        aborted matches, and the time split (``time_*``, seconds: slowest worker's physics,
        acting and match resets, Ray transport, policy puts)."""
        out: dict[str, float] = {k: float(v) for k, v in self.counters.items()}
        out.update({f"time_{k}": float(v) for k, v in self.timings.items()})
        return out

    def close(self) -> None:
        """Kill the workers; shut Ray down if this executor started it."""
        ray = _ray()
        for a in self.workers:
            try:
                ray.kill(a, no_restart=True)
            except Exception:  # noqa: BLE001
                pass
        self.workers = []
        self._policy_ref = self._policy_obj = self._block_policy = None
        self._queue.clear()
        if self._owns_ray and ray.is_initialized():
            ray.shutdown()


def make_executor(
    config: Any,
    address: str | None = None,
    *,
    n_workers: int | None = None,
    steps_per_call: int | None = None,
) -> Executor:
    """The executor of ``config.run.backend`` for an :class:`~poem.experiment.ExperimentConfig`.

    ``"serial"``: :class:`SerialExecutor` with ``run.physics_threads`` MuJoCo threads (Ray is not
    touched). ``"ray"``: :class:`RayExecutor` joining ``address`` (or ``$RAY_ADDRESS``; ``"auto"``
    finds a cluster started on this node with ``ray start``), else a local Ray with this
    machine's CPUs; ``threads_per_worker = run.physics_threads or 1``; ``n_workers`` (argument,
    else ``run.ray_workers`` if the config has it and it is > 0, else the Ray's CPUs /
    threads_per_worker — minus one CPU, left to the driver's learner, when this call started a
    local Ray: on the 2-core machine one worker beat two, see benchmarks/ray_scaling.py) is
    capped at ``league.n_matches``; ``steps_per_call`` (argument, else
    ``run.ray_steps_per_call`` if present, else 1).
    """
    lc, rc = config.league, config.run
    if rc.backend == "serial":
        return SerialExecutor(lc.n_matches, config.sumo, nthread=rc.physics_threads)
    if rc.backend != "ray":
        raise UserError(f"run.backend must be 'serial' or 'ray', got {rc.backend!r}")
    ray = _ray()
    owns = init_ray(address)
    threads = max(1, int(rc.physics_threads))
    biggest = max(
        (float(n.get("Resources", {}).get("CPU", 0.0)) for n in ray.nodes() if n.get("Alive")),
        default=0.0,
    )
    if threads > biggest:
        local = owns and not (address or os.environ.get("RAY_ADDRESS"))
        if local:  # a Ray started here cannot grow: it would wait for ever
            ray.shutdown()
            raise UserError(
                f"run.physics_threads={rc.physics_threads}: every Ray rollout worker takes that "
                f"many CPUs on one node, and this machine's Ray has {biggest:g}; choose at most "
                "that"
            )
        log.warning(
            "run.physics_threads=%d: no node of the Ray cluster has that many CPUs yet "
            "(largest %g); waiting up to run.ray_ready_timeout_s=%g s for an autoscaler",
            threads,
            biggest,
            getattr(rc, "ray_ready_timeout_s", 300.0),
        )
    if n_workers is None:
        n_workers = int(getattr(rc, "ray_workers", 0) or 0)
    if n_workers <= 0:
        cpus = int(ray.cluster_resources().get("CPU", 1))
        if owns and not (address or os.environ.get("RAY_ADDRESS")):
            cpus -= 1  # a local Ray started here: the driver's learner keeps one core
        n_workers = cpus // threads
    n_workers = max(1, min(lc.n_matches, n_workers))
    if steps_per_call is None:
        steps_per_call = int(getattr(rc, "ray_steps_per_call", 1) or 1)
    ex = RayExecutor(
        lc.n_matches,
        config.sumo,
        n_workers=n_workers,
        address=address,
        threads_per_worker=threads,
        steps_per_call=steps_per_call,
        ready_timeout_s=float(getattr(rc, "ray_ready_timeout_s", 300.0)),
    )
    ex._owns_ray = ex._owns_ray or owns  # close() shuts down the Ray this call started
    log.info(
        "Ray backend: %d rollout workers × %d thread(s), %d match slots, steps_per_call=%d",
        n_workers,
        threads,
        lc.n_matches,
        steps_per_call,
    )
    return ex
