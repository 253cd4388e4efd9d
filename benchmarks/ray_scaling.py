"""Ray backend scaling (issue 7): environment frames/s with 1 and 2 rollout workers vs serial.

What is measured
    The executors alone (physics + acting, no learning): the ``laptop`` preset's 16 concurrent
    matches and 16 agents (256×256 actors), a fixed random policy (``svg0.init`` +
    ``policy_params``; acting is the same jitted :func:`poem.runtime.acting.act_grouped` as in
    training), random match-making, every finished match refilled at once as the Trainer does.
    Bodies: by default every agent has the ant body (one compiled model, so that the executors'
    own cost is measured; ``--bodies population`` uses the initial population's bodies, where
    each new pair compiles a model in the worker that plays it — a cost that depends on how warm
    each worker's cache is). Rates are **frames/s**: control steps of all running matches with
    both sides counted (the Trainer's frame clock; 2 frames per match and step).

    Configurations: the serial executor with 1 and 2 MuJoCo threads; ``RayExecutor`` with 1
    worker (1 thread; with 2 threads only the K variants) and with 2 workers (1 thread each),
    each with ``steps_per_call`` 1 (synchronous, the default) and each K of ``--k`` (default 4
    and 16). Acting shapes are compiled before timing (workers do it themselves on their first
    policy). Every Ray configuration runs in R interleaved rounds of S steps next to its serial
    reference (the order reversed every other round), so the machine's load — it may be shared
    — hits both alike. Before each round the benchmark waits (within a total budget) for other
    processes to use < 0.3 cores. The table gives the best and the median round and the median
    of per-round ratios to serial (1 thread); the JSON adds the median of "quiet" rounds and the
    other processes' load.

    ``--trainer`` (default without ``--quick``): the whole POEM loop (``Trainer``, laptop preset
    with ``learner.min_replay_size=10`` so that a short run learns from the start, 30k frames)
    with the serial executor and the Ray variants, after one warm-up run that compiles the
    learner's update, and with the workers primed (:meth:`RayExecutor.prime`) before timing.

    python benchmarks/ray_scaling.py --quick    # within 60 s: K=16 only, no 2-thread worker
    python benchmarks/ray_scaling.py            # ~6 min, with --trainer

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
import tempfile
import time
from typing import Any

import jax
import numpy as np

from poem import experiment
from poem.genotype import ant_genotype
from poem.learner import svg0
from poem.learner.config import HParams
from poem.pbt.matchmaking import sample_matches
from poem.pbt.population import init_population
from poem.runtime.acting import _act_padded
from poem.runtime.executor import SerialExecutor


def _busy_cores() -> tuple[float, float]:
    """(busy jiffies, total jiffies) of all CPUs from /proc/stat (0, 0 where unavailable)."""
    try:
        with open("/proc/stat") as f:
            vals = [float(x) for x in f.readline().split()[1:]]
    except OSError:
        return 0.0, 0.0
    idle = vals[3] + (vals[4] if len(vals) > 4 else 0.0)
    return sum(vals) - idle, sum(vals)


class Quiet:
    """Waits (within a total budget) until other processes use less than ``threshold`` cores,
    measured from /proc/stat while this benchmark's own processes are idle between rounds."""

    def __init__(self, budget_s: float, threshold: float = 0.3, max_each_s: float = 10.0):
        self.budget, self.threshold, self.max_each = budget_s, threshold, max_each_s
        self.waited = 0.0

    def others(self, dt: float = 0.3) -> float:
        b0, t0 = _busy_cores()
        time.sleep(dt)
        b1, t1 = _busy_cores()
        return (b1 - b0) / (t1 - t0) * (os.cpu_count() or 1) if t1 > t0 else float("nan")

    def wait(self) -> float:
        """Returns the other processes' load (cores) when the round may start (NaN once the
        budget is spent: then no more sampling)."""
        if self.waited >= self.budget:
            return float("nan")
        start = time.perf_counter()
        while True:
            load = self.others()
            elapsed = time.perf_counter() - start
            if (
                load < self.threshold
                or elapsed >= self.max_each
                or self.waited + elapsed >= self.budget
            ):
                self.waited += elapsed
                return load


class Loop:
    """Drives one executor like the Trainer does, without learning."""

    def __init__(
        self, ex: Any, cfg: experiment.ExperimentConfig, policy: Any, seed: int, bodies: str = "ant"
    ):
        self.ex, self.policy = ex, policy
        lc = cfg.league
        self.rng = np.random.default_rng(seed)
        if bodies == "ant":
            self.genotypes = [ant_genotype()] * lc.n_agents
        else:
            hp = {n: float(getattr(cfg.hparams, n)) for n in HParams._fields}
            pop = init_population(
                lc.n_body_fixed, lc.n_body_improving, hp, np.random.default_rng(seed)
            )
            self.genotypes = [a.genotype for a in pop]
        self.n_agents = lc.n_agents
        self.key = jax.random.key(seed)
        self.t = 0
        self.aborted = 0
        self.fill(np.arange(ex.n_matches))

    def fill(self, slots: np.ndarray) -> None:
        if len(slots) == 0:
            return
        pairs = sample_matches(self.n_agents, len(slots), self.rng)
        genos = [(self.genotypes[a], self.genotypes[b]) for a, b in pairs]
        self.ex.start(slots, pairs, genos, self.rng.integers(0, 2**31 - 1, size=len(slots)))

    def steps(self, n: int) -> int:
        frames = 0
        for _ in range(n):
            exp = self.ex.step(self.policy, jax.random.fold_in(self.key, self.t))
            self.t += 1
            frames += len(exp.agent_ids)
            self.aborted += len(exp.aborted_slots)
            self.fill(np.concatenate([exp.finished_slots, exp.aborted_slots]).astype(np.int64))
        while getattr(self.ex, "buffered", 0):  # finish a Ray block so that rounds are whole
            exp = self.ex.step(self.policy, jax.random.fold_in(self.key, self.t))
            self.t += 1
            frames += len(exp.agent_ids)
            self.fill(np.concatenate([exp.finished_slots, exp.aborted_slots]).astype(np.int64))
        return frames

    def round(self, n: int, quiet: Quiet | None = None) -> dict[str, float]:
        others = quiet.wait() if quiet is not None else float("nan")
        b0, t0 = _busy_cores()
        start = time.perf_counter()
        frames = self.steps(n)
        wall = time.perf_counter() - start
        b1, t1 = _busy_cores()
        ncpu = os.cpu_count() or 1
        busy = (b1 - b0) / (t1 - t0) * ncpu if t1 > t0 else float("nan")
        return {"fps": frames / wall, "busy_cores": busy, "others_before": others}


def _prime_serial(policy: Any, n_matches: int, obs_dim: int) -> None:
    r = 1
    while True:
        jax.block_until_ready(
            _act_padded(
                policy,
                np.zeros((policy.num_agents, r, obs_dim), np.float32),
                jax.random.key(0),
                deterministic=False,
            )
        )
        if r >= n_matches:
            break
        r *= 2


def measure(
    cfg,
    policy,
    rounds: int,
    steps: int,
    warmup: int,
    k: list[int],
    bodies: str,
    quiet: Quiet,
    log,
    two_threads: bool = True,
) -> dict[str, Any]:
    from poem.runtime.ray_backend import RayExecutor, init_ray

    lc = cfg.league
    init_ray()
    _prime_serial(policy, lc.n_matches, cfg.learner.obs_dim)
    serial = {
        th: Loop(SerialExecutor(lc.n_matches, cfg.sumo, nthread=th), cfg, policy, 1, bodies)
        for th in (1, 2)
    }
    for loop in serial.values():
        loop.steps(warmup)
    results: dict[str, list[dict[str, float]]] = {}
    ratios: dict[str, list[float]] = {}
    startup: dict[str, float] = {}

    def add(name: str, r: dict[str, float]) -> None:
        results.setdefault(name, []).append(r)

    phases = [("ray_1worker", 1, 1), ("ray_1worker_2threads", 1, 2), ("ray_2workers", 2, 1)]
    if not two_threads:
        phases = [ph for ph in phases if ph[2] == 1]
    for phase, n_workers, threads in phases:
        t0 = time.perf_counter()
        ex = RayExecutor(lc.n_matches, cfg.sumo, n_workers=n_workers, threads_per_worker=threads)
        loop = Loop(ex, cfg, policy, 1, bodies)
        loop.steps(warmup)  # the workers compile acting on their first policy
        startup[phase] = time.perf_counter() - t0
        variants = [(phase, 1)] + [(f"{phase}_k{kk}", kk) for kk in k]
        if phase == "ray_1worker_2threads":
            variants = variants[1:]  # the K variants only
        for i in range(rounds):
            order = [("serial_1thread", None, serial[1])] + [
                (name, kk, loop) for name, kk in variants
            ]
            if phase == "ray_1worker":
                order.append(("serial_2threads", None, serial[2]))
            if i % 2:
                order.reverse()
            this: dict[str, float] = {}
            for name, kk, lp in order:
                if kk is not None:
                    ex.steps_per_call = kk
                r = lp.round(steps, quiet)
                add(name, r)
                this[name] = r["fps"]
            for name, _ in variants:
                ratios.setdefault(name, []).append(this[name] / this["serial_1thread"])
            log(
                f"{phase} round {i + 1}/{rounds}: "
                + ", ".join(f"{n} {v:,.0f}" for n, v in this.items())
            )
        ex.close()
    table = {}
    for name, rs in results.items():
        fps = [r["fps"] for r in rs]
        calm = [r["fps"] for r in rs if r["others_before"] < quiet.threshold]
        seen = [r["others_before"] for r in rs if r["others_before"] == r["others_before"]]
        table[name] = {
            "best_fps": max(fps),
            "median_fps": statistics.median(fps),
            "rounds": len(fps),
            "quiet_rounds": len(calm),
            "quiet_median_fps": statistics.median(calm) if calm else None,
            "median_busy_cores": statistics.median(r["busy_cores"] for r in rs),
            "median_others_cores": statistics.median(seen) if seen else None,
        }
        if name in ratios:
            table[name]["median_ratio_to_serial_1thread"] = statistics.median(ratios[name])
    return {"executors": table, "startup_s": startup}


def trainer_run(cfg, backend: str, frames: int, k: int) -> dict[str, Any]:
    """One Trainer run of ``frames`` frames with ``backend`` (serial or a Ray variant)."""
    import dataclasses

    from poem.runtime.ray_backend import RayExecutor
    from poem.train.loop import Trainer

    lc = dataclasses.replace(cfg.league, total_frames=frames)
    run = dataclasses.replace(
        cfg.run,
        physics_threads=1,
        checkpoint_every_frames=10**9,
        log_every_frames=10**9,
        progress_seconds=10**9,
    )
    cfg = dataclasses.replace(cfg, league=lc, run=run)
    ex = None
    if backend != "serial":
        n_workers = 2 if backend.startswith("ray_2") else 1
        ex = RayExecutor(
            lc.n_matches,
            cfg.sumo,
            n_workers=n_workers,
            steps_per_call=k if backend.endswith(f"_k{k}") else 1,
        )
    with tempfile.TemporaryDirectory() as tmp:
        trainer = Trainer.create(cfg, os.path.join(tmp, "run"), quiet=True, executor=ex)
        if ex is not None:  # the workers' one-off acting compile, outside the timed run
            ex.prime(svg0.policy_params(trainer.learner))
        t0 = time.perf_counter()
        s = trainer.run()
        wall = time.perf_counter() - t0
    out = {
        "frames_per_s": s.total_frames / wall,
        "frames": s.total_frames,
        "wall_s": wall,
        "matches": s.matches,
        "updates": trainer.counters.updates,
        "time": {k: round(v, 3) for k, v in trainer.timings.items()},
    }
    if ex is not None:
        out["ray"] = ex.stats()
        ex.close()
    return out


def trainer_bench(frames: int, k: int, log) -> dict[str, Any]:
    """The POEM loop at the laptop preset, learning from the start (``min_replay_size`` 10
    sequences instead of 100, so that a short run is not all warm-up), after one warm-up run
    that compiles the learner's update in this process; Ray workers compile acting
    themselves before their first step."""
    cfg = experiment.resolve("laptop", None, ["learner.min_replay_size=10"])
    trainer_run(cfg, "serial", 10_000, k)  # compiles update + acting (process-wide jit cache)
    out = {}
    for backend in (
        "serial",
        "ray_1worker",
        f"ray_1worker_k{k}",
        "ray_2workers",
        f"ray_2workers_k{k}",
    ):
        out[backend] = trainer_run(cfg, backend, frames, k)
        log(
            f"trainer {backend}: {out[backend]['frames_per_s']:,.0f} frames/s "
            f"({out[backend]['updates']} agent-updates)"
        )
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true", help="fewer, shorter rounds (within 60 s)")
    p.add_argument("--rounds", type=int, default=None)
    p.add_argument("--steps", type=int, default=None, help="control steps per round")
    p.add_argument(
        "--k",
        type=int,
        nargs="+",
        default=None,
        help="steps_per_call of the K variants (default 4 16; 16 with --quick)",
    )
    p.add_argument(
        "--trainer",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="also time the Trainer (default: on, off with --quick)",
    )
    p.add_argument("--trainer-frames", type=int, default=30_000)
    p.add_argument(
        "--bodies",
        choices=("ant", "population"),
        default="ant",
        help="ant: every agent has the body-fixed ant (one compiled model, so the "
        "executors' own cost is measured); population: the initial population's "
        "bodies (each new pair of bodies compiles a model in the executor that "
        "plays it, a cost that depends on how warm each worker's cache is)",
    )
    p.add_argument(
        "--quiet-budget",
        type=float,
        default=None,
        help="seconds in all to wait for other processes to go quiet before rounds "
        "(default 4 with --quick, else 150)",
    )
    args = p.parse_args(argv)
    rounds = args.rounds or (2 if args.quick else 5)
    steps = args.steps or (100 if args.quick else 300)
    with_trainer = (not args.quick) if args.trainer is None else args.trainer
    args.k = args.k or ([16] if args.quick else [4, 16])
    os.environ.setdefault("JAX_PLATFORMS", "cpu")

    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    t_start = time.time()
    cfg = experiment.resolve("laptop", None, [])
    policy = svg0.policy_params(svg0.init(jax.random.key(0), cfg.learner, cfg.league.n_agents))
    load_before = os.getloadavg()
    quiet = Quiet(
        budget_s=args.quiet_budget
        if args.quiet_budget is not None
        else (4.0 if args.quick else 150.0)
    )
    res = measure(
        cfg,
        policy,
        rounds,
        steps,
        warmup=20 if args.quick else 50,
        k=args.k,
        bodies=args.bodies,
        quiet=quiet,
        log=log,
        two_threads=not args.quick,
    )
    ex = res["executors"]
    summary: dict[str, float] = {}
    for name, v in ex.items():
        if "median_ratio_to_serial_1thread" in v:
            summary[f"{name}_vs_serial_1thread"] = v["median_ratio_to_serial_1thread"]
    for kk in [1, *args.k]:
        suffix = "" if kk == 1 else f"_k{kk}"
        summary[f"ray_2workers{suffix}_vs_ray_1worker{suffix}"] = (
            ex[f"ray_2workers{suffix}"]["median_fps"] / ex[f"ray_1worker{suffix}"]["median_fps"]
        )
    summary["ray_best_vs_serial_best"] = max(
        v["median_fps"] for n, v in ex.items() if n.startswith("ray")
    ) / max(v["median_fps"] for n, v in ex.items() if n.startswith("serial"))
    trainer = trainer_bench(args.trainer_frames, max(args.k), log) if with_trainer else {}
    import ray

    out = {
        "benchmark": "ray_scaling",
        "date": datetime.datetime.now().isoformat(timespec="seconds"),
        "quick": args.quick,
        "machine": {
            "cpus": os.cpu_count(),
            "platform": platform.platform(),
            "python": platform.python_version(),
            "ray": ray.__version__,
            "loadavg_before": load_before,
            "loadavg_after": os.getloadavg(),
        },
        "setup": {
            "preset": "laptop",
            "n_matches": cfg.league.n_matches,
            "n_agents": cfg.league.n_agents,
            "actor_hidden": cfg.learner.actor_hidden,
            "rounds": rounds,
            "steps_per_round": steps,
            "k": args.k,
            "bodies": args.bodies,
            "unit": "frames/s (control steps of all matches, both sides counted)",
        },
        "executors": ex,
        "ratios": summary,
        "startup_s": res["startup_s"],
        "quiet_wait_s": quiet.waited,
        "trainer": trainer,
        "wall_s": time.time() - t_start,
    }
    log(
        "\n".join(
            f"{n:28s} best {v['best_fps']:8,.0f}  median {v['median_fps']:8,.0f}"
            + (
                f"  ratio {v['median_ratio_to_serial_1thread']:.2f}"
                if "median_ratio_to_serial_1thread" in v
                else ""
            )
            for n, v in ex.items()
        )
    )
    print(json.dumps(out, default=float))
    ray.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
