"""Environment throughput (issue 2): MatchBatch and SumoEnv against the physics limit.

One run measures, on the same 64 compiled match models (64 pairs of bodies drawn with
``sample_uniform(ant_genotype(), rng)``) and the same thread count:

  matchbatch/cached_bodies  MatchBatch training loop: random actions in [-1, 1], finished
                            matches reset at once with another of the 64 pairs (compiled
                            models come from the ModelCache), control steps of running matches
  matchbatch/new_bodies     the same, but every reset draws two freshly sampled bodies (a
                            compile per reset: the cost of a body change)
  sumo_env                  a plain Python loop over one SumoEnv (one core), reset at episode end
  sumo_env/physics_only     the same MjData calls SumoEnv makes per control step, without rules
  rollout                   ``mujoco.rollout.rollout`` open loop from the matches' start states,
                            persistent pool, random controls held for frame_skip substeps —
                            the physics limit
  batch_rollout             ``mujoco.batch.Batch.rollout`` open loop (second reference)
  batch_step/*              ``mujoco.batch.Batch.step(nstep=frame_skip)`` closed loop alone (no
                            rules), with the stage MatchBatch asks for (NONE: no forward stage
                            after the substeps) and alternatives (VEL, MatchBatch's before; POS;
                            persistent=True with VEL), to split MatchBatch's gap to the limit
                            into "C call" and "Python/numpy" parts

Rates are control steps per second (physics steps / frame_skip). Every measurement runs in R
interleaved rounds of S seconds (the order reversed every other round); the table gives the
best round (least disturbed by other processes — the machine may be shared), the median, the
median of "quiet" rounds (other processes used < 0.1 core meanwhile, from /proc/stat), and
"cores busy", the process CPU time over wall time (all threads). By default each measurement
first waits (up to 10 s, 300 s in all) for other processes to go quiet. Ratios are given of
best rounds, of quiet medians, and as the median of per-round ratios.

For the MatchBatch loops the time is split by wrapping ``mb.step``, ``mb.batch.step`` (the C
physics call), ``mb.reset`` and ``mb.cache.get`` (body hashing + compiling on a miss, part of
reset) with ``time.perf_counter`` and ``time.thread_time``: "step numpy" is ``MatchBatch.step``
minus its physics call (observations, rewards, outcomes), "steps/s without resets" excludes the
time spent in ``reset``. The serial parts' CPU time is the main thread's; the physics call's is
the rest of the process's CPU time over the run. CPU time per control step depends less on what
else the machine runs, so an "idle-machine CPU model" ratio is also given: the reference's CPU
time spread over nthread cores, against MatchBatch's physics CPU time spread over nthread cores
plus everything else of MatchBatch on one core (the batch's idle threads do not spin, so that
part is serial).
Nothing in ``poem`` is modified; the wrappers are instance attributes of this script's objects.

    python benchmarks/env_throughput.py            # full, 2–7 minutes (waits for quiet)
    python benchmarks/env_throughput.py --quick    # within 60 s

The last line of output is one JSON object with every figure and the machine.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable
from typing import Any

import mujoco
import mujoco.batch
import mujoco.rollout
import numpy as np

from poem.genotype import ant_genotype, sample_uniform
from poem.sim import MatchBatch, SumoConfig, SumoEnv

perf = time.perf_counter
FRAME_SKIP = SumoConfig().physics.frame_skip


# ---------------------------------------------------------------------------- machine
def machine_info() -> dict[str, Any]:
    fields: dict[str, str] = {}
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                key, _, value = line.partition(":")
                key = key.strip()
                if key in ("model name", "cpu family", "model") and key not in fields:
                    fields[key] = value.strip()
                if not line.strip() and fields:
                    break  # the first processor's block is enough
    except OSError:
        pass
    cpu = fields.get("model name", "unknown")
    if "cpu family" in fields:
        cpu += f" (family {fields['cpu family']}, model {fields.get('model', '?')})"
    return {
        "cpu_model": cpu,
        "nproc": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "mujoco": mujoco.__version__,
        "platform": platform.platform(),
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
    }


def loadavg() -> list[float]:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return []


_TICK = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100


def system_busy_s() -> float | None:
    """CPU seconds all processes of the machine have used (from /proc/stat), or None."""
    try:
        with open("/proc/stat") as f:
            v = [int(x) for x in f.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    # user nice system idle iowait irq softirq steal ...
    return (v[0] + v[1] + v[2] + v[5] + v[6]) / _TICK


def measure(loop: Any, seconds: float) -> dict[str, float]:
    """loop.run(seconds), plus how many cores other processes kept busy meanwhile."""
    b0, c0, t0 = system_busy_s(), time.process_time(), perf()
    r = loop.run(seconds)
    b1, c1, t1 = system_busy_s(), time.process_time(), perf()
    r["others_cores"] = (
        max(0.0, (b1 - b0) - (c1 - c0)) / (t1 - t0)
        if b0 is not None and b1 is not None
        else float("nan")
    )
    return r


def wait_quiet(max_s: float, threshold: float = 0.15) -> float:
    """Wait (≤ max_s) until other processes use < threshold cores over 0.5 s; seconds waited."""
    t0 = perf()
    while perf() - t0 < max_s:
        b0, w0 = system_busy_s(), perf()
        if b0 is None:
            break
        time.sleep(0.5)
        b1 = system_busy_s()
        if b1 is not None and (b1 - b0) / (perf() - w0) < threshold:
            break
    return perf() - t0


# ---------------------------------------------------------------------------- timing helpers
class Clock:
    """Accumulated wall seconds, calling-thread CPU seconds and calls of a callable.

    The calling thread's CPU time (``time.thread_time``) is exact; the process CPU time of a
    multi-threaded call is not attributed reliably to short intervals (the kernel may account
    the batch's worker threads late), so processes' CPU is only taken over whole runs.
    """

    def __init__(self) -> None:
        self.t = 0.0
        self.cpu = 0.0
        self.calls = 0

    def wrap(self, fn: Callable[..., Any]) -> Callable[..., Any]:
        def timed(*args: Any, **kwargs: Any) -> Any:
            t0, c0 = perf(), time.thread_time()
            try:
                return fn(*args, **kwargs)
            finally:
                self.t += perf() - t0
                self.cpu += time.thread_time() - c0
                self.calls += 1

        return timed

    def snapshot(self) -> tuple[float, float]:
        return self.t, self.cpu


# ---------------------------------------------------------------------------- MatchBatch loop
class MatchBatchLoop:
    """A training-loop-like driver of one MatchBatch; resets finished matches immediately."""

    def __init__(self, n: int, config: SumoConfig, nthread: int, pairs: list, mode: str, seed: int):
        self.n, self.config, self.pairs, self.mode = n, config, pairs, mode
        self.rng = np.random.default_rng(seed)
        self.body_rng = np.random.default_rng(seed + 1)
        self.mb = MatchBatch(n, config, nthread=nthread)
        self.clocks = {k: Clock() for k in ("physics", "step", "reset", "cache_get")}
        # instance attributes shadow the methods: every call MatchBatch makes is timed
        self.mb.batch.step = self.clocks["physics"].wrap(self.mb.batch.step)
        self.mb.cache.get = self.clocks["cache_get"].wrap(self.mb.cache.get)
        self.mb.reset = self.clocks["reset"].wrap(self.mb.reset)
        self.mb.step = self.clocks["step"].wrap(self.mb.step)
        ga, gb = zip(*pairs, strict=True)
        self.mb.reset(np.arange(n), list(ga), list(gb), self.rng.integers(2**31, size=n))
        self.mb.n_unstable = 0
        self.ep_len = np.zeros(n, dtype=np.int64)
        self.ended_lengths: list[int] = []
        self.ref = ant_genotype()

    def _bodies(self, k: int) -> tuple[list, list]:
        if self.mode == "cached_bodies":
            idx = self.rng.integers(len(self.pairs), size=k)
            return [self.pairs[i][0] for i in idx], [self.pairs[i][1] for i in idx]
        return (
            [sample_uniform(self.ref, self.body_rng) for _ in range(k)],
            [sample_uniform(self.ref, self.body_rng) for _ in range(k)],
        )

    def run(self, seconds: float) -> dict[str, float]:
        mb, n, j = self.mb, self.n, self.mb.n_joints
        before = {k: c.snapshot() for k, c in self.clocks.items()}
        steps = 0
        resets = 0
        t_start, c_start, m_start = perf(), time.process_time(), time.thread_time()
        while perf() - t_start < seconds:
            actions = self.rng.uniform(-1.0, 1.0, size=(n, 2, j))
            steps += int(mb.active.sum())
            self.ep_len += mb.active
            res = mb.step(actions)
            done = np.flatnonzero(res.terminated | res.truncated)
            if len(done):
                self.ended_lengths.extend(self.ep_len[done].tolist())
                self.ep_len[done] = 0
                ga, gb = self._bodies(len(done))
                mb.reset(done, ga, gb, self.rng.integers(2**31, size=len(done)))
                resets += len(done)
        wall = perf() - t_start
        cpu = time.process_time() - c_start
        main = time.thread_time() - m_start
        d = {k: (c.t - before[k][0], c.cpu - before[k][1]) for k, c in self.clocks.items()}
        out = {
            "control_steps": steps,
            "wall_s": wall,
            "rate": steps / wall,
            "cpu_s": cpu,
            "rate_without_resets": steps / d["step"][0],
            "resets": resets,
        }
        # serial parts: the main thread's CPU; the physics call: all the rest of the process's
        serial = {
            "step_numpy": (d["step"][0] - d["physics"][0], d["step"][1] - d["physics"][1]),
            "reset": d["reset"],
            "reset_cache_get": d["cache_get"],
            "loop_other": (
                wall - d["step"][0] - d["reset"][0],
                main - d["step"][1] - d["reset"][1],
            ),
        }
        serial_cpu = serial["step_numpy"][1] + serial["reset"][1] + serial["loop_other"][1]
        parts = {"physics": (d["physics"][0], cpu - serial_cpu), **serial}
        for k, (w, c) in parts.items():
            out[k + "_s"], out[k + "_cpu_s"] = w, c
        return out


# ---------------------------------------------------------------------------- SumoEnv loop
class EnvLoop:
    def __init__(self, pair: tuple, config: SumoConfig, seed: int):
        self.env = SumoEnv(genotypes=pair, config=config)
        self.rng = np.random.default_rng(seed)
        self.env.reset(seed=seed)
        self.j = self.env.layout.n_joints

    def run(self, seconds: float) -> dict[str, float]:
        env, steps = self.env, 0
        agents = env.possible_agents
        t_start, c_start = perf(), time.process_time()
        while perf() - t_start < seconds:
            act = self.rng.uniform(-1.0, 1.0, size=(2, self.j)).astype(np.float32)
            _, _, term, trunc, _ = env.step({a: act[i] for i, a in enumerate(agents)})
            steps += 1
            if term[agents[0]] or trunc[agents[0]]:
                env.reset()
        wall = perf() - t_start
        return {
            "control_steps": steps,
            "wall_s": wall,
            "rate": steps / wall,
            "cpu_s": time.process_time() - c_start,
        }


class EnvPhysicsLoop:
    """The MjData calls SumoEnv makes per control step, nothing else (restart every 100)."""

    def __init__(self, env: SumoEnv, seed: int):
        self.m, self.d = env.model, mujoco.MjData(env.model)
        self.q0 = env.data.qpos.copy()
        self.rng = np.random.default_rng(seed)
        self.fs = env.config.physics.frame_skip

    def run(self, seconds: float) -> dict[str, float]:
        m, d, steps = self.m, self.d, 0
        t_start, c_start = perf(), time.process_time()
        while perf() - t_start < seconds:
            mujoco.mj_resetData(m, d)
            d.qpos[:] = self.q0
            mujoco.mj_forward(m, d)
            ctrl = self.rng.uniform(-1.0, 1.0, size=(100, m.nu))
            for k in range(100):
                d.ctrl[:] = ctrl[k]
                for _ in range(self.fs):  # SumoEnv computes no forward stage after these
                    mujoco.mj_step(m, d)
            steps += 100
        wall = perf() - t_start
        return {
            "control_steps": steps,
            "wall_s": wall,
            "rate": steps / wall,
            "cpu_s": time.process_time() - c_start,
        }


# ---------------------------------------------------------------------------- physics limits
HORIZON = 100
"""Control steps of an open-loop trajectory before it restarts from the start states
(random-action matches last ≈ 50–110 control steps)."""
CHUNK = 20
"""Control steps per call of the open-loop references (a call takes ≈ 0.1 s)."""


def _random_controls(rng: np.random.Generator, n: int, nu: int, fs: int) -> np.ndarray:
    """(n, HORIZON·fs, nu) random controls in [−1, 1], each held for fs substeps."""
    return np.repeat(rng.uniform(-1.0, 1.0, size=(n, HORIZON, nu)), fs, axis=1)


class RolloutLoop:
    """mujoco.rollout.rollout, open loop, from the matches' start states, in chunks of CHUNK
    control steps chained through the last recorded state; restarts every HORIZON."""

    def __init__(self, models: list, state0: np.ndarray, nthread: int, fs: int, seed: int):
        self.models, self.state0, self.fs = models, state0, fs
        self.datas = [mujoco.MjData(models[0]) for _ in range(nthread)]
        self.ctrl = _random_controls(np.random.default_rng(seed), len(models), models[0].nu, fs)
        self.out = np.empty((len(models), CHUNK * fs, state0.shape[1]))
        self.k = 0
        self.state = state0

    def _chunk(self) -> int:
        a = self.k * CHUNK * self.fs
        mujoco.rollout.rollout(
            self.models,
            self.datas,
            self.state,
            self.ctrl[:, a : a + CHUNK * self.fs],
            persistent_pool=True,
            state=self.out,
        )
        self.k += 1
        if self.k * CHUNK >= HORIZON:
            self.k, self.state = 0, self.state0
        else:
            self.state = self.out[:, -1].copy()
        return len(self.models) * CHUNK * self.fs

    def run(self, seconds: float) -> dict[str, float]:
        phys = 0
        t_start, c_start = perf(), time.process_time()
        while perf() - t_start < seconds:
            phys += self._chunk()
        wall = perf() - t_start
        return {
            "physics_steps": phys,
            "wall_s": wall,
            "rate": phys / self.fs / wall,
            "cpu_s": time.process_time() - c_start,
        }


def _batch_on(models: list, nthread: int, persistent: bool = False) -> mujoco.batch.Batch:
    b = mujoco.batch.Batch(models[0], nsim=len(models), nthread=nthread, persistent=persistent)
    b.set_models(models)
    return b


class BatchRolloutLoop:
    """mujoco.batch.Batch.rollout, open loop, recording qpos only, chunks as RolloutLoop."""

    def __init__(self, models: list, qpos0: np.ndarray, nthread: int, fs: int, seed: int):
        self.b, self.qpos0, self.fs = _batch_on(models, nthread), qpos0, fs
        self.qpos, self.qvel = self.b.bind("qpos"), self.b.bind("qvel")
        self.ctrl = _random_controls(np.random.default_rng(seed), len(models), models[0].nu, fs)
        self.out = {"qpos": np.empty((len(models), CHUNK * fs, models[0].nq))}
        self.k = 0

    def run(self, seconds: float) -> dict[str, float]:
        b, phys, n = self.b, 0, len(self.qpos0)
        t_start, c_start = perf(), time.process_time()
        while perf() - t_start < seconds:
            if self.k == 0:
                _restart(b, self.qpos, self.qvel, self.qpos0)
            a = self.k * CHUNK * self.fs
            b.rollout(CHUNK * self.fs, self.ctrl[:, a : a + CHUNK * self.fs], out=self.out)
            self.k = (self.k + 1) % (HORIZON // CHUNK)
            phys += n * CHUNK * self.fs
        wall = perf() - t_start
        return {
            "physics_steps": phys,
            "wall_s": wall,
            "rate": phys / self.fs / wall,
            "cpu_s": time.process_time() - c_start,
        }


def _restart(b, qpos: np.ndarray, qvel: np.ndarray, qpos0: np.ndarray) -> None:
    """Every simulation of Batch ``b`` back to its start state (``qpos0``, at rest)."""
    b.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
    qpos[:] = qpos0
    qvel[:] = 0.0


class BatchStepLoop:
    """Batch.step(nstep=frame_skip, stage) closed loop with MatchBatch's bound fields, no rules;
    restarts from the start states every HORIZON control steps."""

    def __init__(
        self,
        models: list,
        qpos0: np.ndarray,
        nthread: int,
        fs: int,
        seed: int,
        stage: int,
        persistent: bool = False,
    ):
        self.b, self.qpos0, self.fs = _batch_on(models, nthread, persistent), qpos0, fs
        self.stage = stage
        for f in ("qacc", "xpos", "xmat", "xanchor", "site_xpos"):
            self.b.bind(f)  # MatchBatch's outputs: copied out after every call
        self.qpos, self.qvel, self.c = self.b.bind("qpos"), self.b.bind("qvel"), self.b.bind("ctrl")
        self.ctrl = np.random.default_rng(seed).uniform(
            -1.0, 1.0, size=(HORIZON, len(models), models[0].nu)
        )
        self.ids = np.arange(len(models), dtype=np.int32)
        self.k = 0

    def run(self, seconds: float) -> dict[str, float]:
        b, n, steps = self.b, len(self.ids), 0
        t_start, c_start = perf(), time.process_time()
        while perf() - t_start < seconds:
            if self.k == 0:
                _restart(b, self.qpos, self.qvel, self.qpos0)
                b.forward()
            self.c[:] = self.ctrl[self.k]
            b.step(ids=self.ids, nstep=self.fs, stage=self.stage)
            self.k = (self.k + 1) % HORIZON
            steps += n
        wall = perf() - t_start
        return {
            "control_steps": steps,
            "wall_s": wall,
            "rate": steps / wall,
            "cpu_s": time.process_time() - c_start,
        }


# ---------------------------------------------------------------------------- main
PARTS = ("physics", "step_numpy", "reset", "reset_cache_get", "loop_other")
QUIET = 0.1
"""A round is quiet when other processes used fewer than this many cores meanwhile."""


def summarise(rounds: list[dict[str, float]]) -> dict[str, Any]:
    """Rates of all rounds; CPU times and time shares of the quiet rounds (all if none)."""
    rates = [r["rate"] for r in rounds]
    quiet_rounds = [r for r in rounds if r["others_cores"] < QUIET]
    quiet = [r["rate"] for r in quiet_rounds]
    basis = quiet_rounds or rounds
    tot = {k: sum(r[k] for r in basis) for k in basis[0]}
    steps = tot.get("control_steps", tot.get("physics_steps", 0) / FRAME_SKIP)
    out: dict[str, Any] = {
        "best": max(rates),
        "median": statistics.median(rates),
        "quiet_median": statistics.median(quiet) if quiet else None,
        "quiet_rounds": len(quiet),
        "rounds": [round(x, 1) for x in rates],
        "others_cores": [round(r["others_cores"], 2) for r in rounds],
        "cpu_basis": "quiet rounds" if quiet_rounds else "all rounds",
        "cores_busy": tot["cpu_s"] / tot["wall_s"],
        "cpu_us_per_control_step": 1e6 * tot["cpu_s"] / steps,
    }
    if "physics_s" in basis[0]:
        wall = tot["wall_s"]
        out["share"] = {k: tot[k + "_s"] / wall for k in PARTS}
        out["wall_us_per_control_step"] = {k: 1e6 * tot[k + "_s"] / steps for k in PARTS}
        out["cpu_us_per_control_step_by_part"] = {k: 1e6 * tot[k + "_cpu_s"] / steps for k in PARTS}
        out["rate_without_resets_best"] = max(r["rate_without_resets"] for r in rounds)
        out["rate_without_resets_quiet_median"] = (
            statistics.median(r["rate_without_resets"] for r in quiet_rounds)
            if quiet_rounds
            else None
        )
        out["physics_call_rate"] = steps / tot["physics_s"]
        out["resets_per_s"] = tot["resets"] / wall
    return out


def cpu_model_ratio(mb: dict[str, Any], ref: dict[str, Any], nthread: int) -> float:
    """MatchBatch / reference on an idle machine, from CPU time per control step: the physics
    call spreads over nthread cores, everything else of MatchBatch runs on one."""
    part = mb["cpu_us_per_control_step_by_part"]
    # reset_cache_get is a part of reset
    serial = sum(part[k] for k in PARTS if k not in ("physics", "reset_cache_get"))
    return (ref["cpu_us_per_control_step"] / nthread) / (part["physics"] / nthread + serial)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="short rounds; whole run within 60 s")
    ap.add_argument("--n", type=int, default=64, help="concurrent matches (default 64)")
    ap.add_argument("--nthread", type=int, default=0, help="threads, 0 = all cores (default)")
    ap.add_argument(
        "--rounds", type=int, default=None, help="interleaved rounds (default 12, quick 2)"
    )
    ap.add_argument(
        "--seconds",
        type=float,
        default=None,
        help="seconds per measurement per round (default 1.0, quick 0.4)",
    )
    ap.add_argument(
        "--wait-quiet",
        type=float,
        default=None,
        help="before each measurement wait up to this many seconds for other "
        "processes to go quiet (default 10, quick 0)",
    )
    ap.add_argument(
        "--wait-quiet-total",
        type=float,
        default=300.0,
        help="at most this many seconds of such waiting in all (default 300)",
    )
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    if args.wait_quiet is None:
        args.wait_quiet = 0.0 if args.quick else 10.0
    if args.wait_quiet <= 0:
        args.wait_quiet_total = 0.0
    rounds = args.rounds or (2 if args.quick else 12)
    seconds = args.seconds or (0.4 if args.quick else 1.0)
    t_begin = perf()
    load_start = loadavg()

    config = SumoConfig()
    fs = config.physics.frame_skip
    rng = np.random.default_rng(args.seed)
    ref = ant_genotype()
    pairs = [(sample_uniform(ref, rng), sample_uniform(ref, rng)) for _ in range(args.n)]

    loops: dict[str, Any] = {}
    t0 = perf()
    loops["matchbatch/cached_bodies"] = MatchBatchLoop(
        args.n, config, args.nthread, pairs, "cached_bodies", args.seed + 10
    )
    setup_compile_s = perf() - t0
    mb0 = loops["matchbatch/cached_bodies"].mb
    nthread = mb0.batch.nthread
    loops["matchbatch/new_bodies"] = MatchBatchLoop(
        args.n, config, args.nthread, pairs, "new_bodies", args.seed + 20
    )
    # the same 64 models and their start states, for the physics references
    mbr = MatchBatch(args.n, config, nthread=args.nthread)
    ga, gb = zip(*pairs, strict=True)
    mbr.reset(np.arange(args.n), list(ga), list(gb), np.arange(args.n) + args.seed)
    models = list(mbr.models)
    qpos0 = mbr.batch.bind("qpos").copy()
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty((args.n, mujoco.mj_stateSize(models[0], spec)))
    for i, m in enumerate(models):
        d = mujoco.MjData(m)
        d.qpos[:] = qpos0[i]
        mujoco.mj_forward(m, d)
        mujoco.mj_getState(m, d, state0[i], spec)
    S = mujoco.mjtStage
    loops["rollout"] = RolloutLoop(models, state0, nthread, fs, args.seed + 30)
    loops["batch_rollout"] = BatchRolloutLoop(models, qpos0, nthread, fs, args.seed + 31)
    loops["batch_step/vel"] = BatchStepLoop(
        models, qpos0, nthread, fs, args.seed + 32, S.mjSTAGE_VEL
    )
    loops["batch_step/pos"] = BatchStepLoop(
        models, qpos0, nthread, fs, args.seed + 33, S.mjSTAGE_POS
    )
    loops["batch_step/none"] = BatchStepLoop(
        models, qpos0, nthread, fs, args.seed + 34, S.mjSTAGE_NONE
    )
    loops["batch_step/persistent_vel"] = BatchStepLoop(
        models, qpos0, nthread, fs, args.seed + 35, S.mjSTAGE_VEL, True
    )
    env_loop = EnvLoop(pairs[0], config, args.seed + 40)
    loops["sumo_env"] = env_loop
    loops["sumo_env/physics_only"] = EnvPhysicsLoop(env_loop.env, args.seed + 41)

    # warm-up (allocations, thread pools, caches)
    for lp in loops.values():
        lp.run(min(0.2, seconds / 4))
    results: dict[str, list[dict[str, float]]] = {k: [] for k in loops}
    waited = 0.0
    for r in range(rounds):
        order = list(loops) if r % 2 == 0 else list(loops)[::-1]  # cancel drifts in load
        for name in order:
            if waited < args.wait_quiet_total:
                waited += wait_quiet(min(args.wait_quiet, args.wait_quiet_total - waited))
            results[name].append(measure(loops[name], seconds))
        print(f"round {r + 1}/{rounds} done ({perf() - t_begin:.0f} s)", file=sys.stderr)

    summary = {k: summarise(v) for k, v in results.items()}

    def ratio(a: str, b: str) -> dict[str, float]:
        per_round = [x["rate"] / y["rate"] for x, y in zip(results[a], results[b], strict=True)]
        qa, qb = summary[a]["quiet_median"], summary[b]["quiet_median"]
        return {
            "best": summary[a]["best"] / summary[b]["best"],
            "median_of_rounds": statistics.median(per_round),
            "quiet": qa / qb if qa and qb else None,
        }

    ratios = {
        "matchbatch_cached_over_rollout": ratio("matchbatch/cached_bodies", "rollout"),
        "matchbatch_new_over_rollout": ratio("matchbatch/new_bodies", "rollout"),
        "matchbatch_cached_over_sumo_env": ratio("matchbatch/cached_bodies", "sumo_env"),
        "matchbatch_new_over_sumo_env": ratio("matchbatch/new_bodies", "sumo_env"),
        "batch_step_none_over_rollout": ratio("batch_step/none", "rollout"),
        "batch_step_vel_over_rollout": ratio("batch_step/vel", "rollout"),
        "batch_rollout_over_rollout": ratio("batch_rollout", "rollout"),
    }
    for mode in ("cached", "new"):
        ratios[f"matchbatch_{mode}_over_rollout"]["cpu_model"] = cpu_model_ratio(
            summary[f"matchbatch/{mode}_bodies"], summary["rollout"], nthread
        )
    lengths = (
        loops["matchbatch/cached_bodies"].ended_lengths
        + loops["matchbatch/new_bodies"].ended_lengths
    )
    out = {
        "benchmark": "env_throughput",
        "command": " ".join([os.path.basename(sys.executable), *sys.argv]),
        "machine": machine_info(),
        "loadavg_start": load_start,
        "loadavg_end": loadavg(),
        "waited_for_quiet_s": waited,
        "settings": {
            "n_matches": args.n,
            "nthread": nthread,
            "frame_skip": fs,
            "timestep": config.physics.timestep,
            "integrator": config.physics.integrator,
            "rounds": rounds,
            "seconds_per_round": seconds,
            "rollout_horizon_control_steps": HORIZON,
            "quick": args.quick,
            "seed": args.seed,
        },
        "unit": "control steps per second (physics steps / frame_skip)",
        "results": summary,
        "ratios": ratios,
        "episodes": {
            "ended": len(lengths),
            "mean_length": float(np.mean(lengths)) if lengths else None,
            "unstable": sum(
                loops[k].mb.n_unstable
                for k in ("matchbatch/cached_bodies", "matchbatch/new_bodies")
            ),
        },
        "setup_first_matchbatch_s": setup_compile_s,
        "total_s": perf() - t_begin,
    }
    print_table(out)
    print(json.dumps(out, sort_keys=False))
    return out


def print_table(out: dict[str, Any]) -> None:
    m, s = out["machine"], out["settings"]
    print(
        f"\n{m['cpu_model']}, {m['nproc']} cores, mujoco {m['mujoco']}, {m['date']}; "
        f"N={s['n_matches']}, nthread={s['nthread']}, {s['rounds']}×{s['seconds_per_round']} s;"
        f" load {out['loadavg_start']} → {out['loadavg_end']}"
    )
    print(f"{'control steps/s':30s} {'best':>9s} {'median':>9s} {'quiet med':>9s} (rounds)")
    for k, v in out["results"].items():
        q = f"{v['quiet_median']:9.0f}" if v["quiet_median"] else f"{'-':>9s}"
        print(
            f"{k:30s} {v['best']:9.0f} {v['median']:9.0f} {q} ({v['quiet_rounds']}/"
            f"{len(v['rounds'])})  cores busy {v['cores_busy']:.2f}, CPU µs/control step "
            f"{v['cpu_us_per_control_step']:.0f}"
        )
        if "share" in v:
            sh, cu = v["share"], v["cpu_us_per_control_step_by_part"]
            wq = v["rate_without_resets_quiet_median"]
            wq = f"{wq:.0f}" if wq else "-"
            print(
                f"{'':32s}without resets: best {v['rate_without_resets_best']:.0f}, quiet "
                f"{wq}; wall share ({v['cpu_basis']}): "
                f"physics {sh['physics']:.0%}, step numpy {sh['step_numpy']:.0%}, "
                f"reset {sh['reset']:.0%} (cache.get {sh['reset_cache_get']:.0%}), "
                f"other {sh['loop_other']:.0%}"
            )
            print(
                f"{'':32s}CPU µs/control step: physics {cu['physics']:.0f}, step numpy "
                f"{cu['step_numpy']:.0f}, reset {cu['reset']:.0f} (cache.get "
                f"{cu['reset_cache_get']:.0f}), other {cu['loop_other']:.0f}"
            )
    for k, v in out["ratios"].items():
        extra = f", idle-machine CPU model {v['cpu_model']:.2f}" if "cpu_model" in v else ""
        quiet = f"{v['quiet']:.2f}" if v["quiet"] else "-"
        print(
            f"{k:36s} best {v['best']:5.2f}, quiet {quiet}, median of rounds "
            f"{v['median_of_rounds']:.2f}{extra}"
        )
    print()


if __name__ == "__main__":
    main()
