"""Stability soak (issue 20): random extreme bodies, random actions and injected blow-ups.

Episodes run through both :class:`poem.sim.env.SumoEnv` and :class:`poem.sim.batch.MatchBatch`,
in chunks, each chunk in its own subprocess, so that a crash (a segfault in MuJoCo, an
exception) is counted instead of ending the soak. Every body is a corner of the genotype's
bounds (each of the 25 mutable parameters at its lower or upper cap, drawn independently),
actions are uniform in [−1, 1], and a fraction ``--inject`` of the episodes get a diverged state
at a random step: qvel set to NaN, +inf or 1e9, or the torso's quaternion to NaN.

It counts crashes (goal 0), unstable draws (injected ones, which must all be caught:
``injected_missed`` is an injected episode that did not end UNSTABLE; and spontaneous ones), the
other outcomes, and episodes per second.

    python benchmarks/stability_soak.py           # 10,000 episodes (8,000 MatchBatch)
    python benchmarks/stability_soak.py --quick    # 400 episodes, within 60 s

The last line of output is one JSON object.
"""

from __future__ import annotations

import argparse
import datetime
import json
import subprocess
import sys
import time

import numpy as np

INJECTIONS = ("qvel_nan", "qvel_inf", "qvel_1e9", "quat_nan")


def _corner(rng: np.random.Generator):
    from poem.genotype import ant_genotype

    g = ant_genotype()
    lo, hi = g.bounds
    return g.from_vector(np.where(rng.random(lo.shape) < 0.5, lo, hi))


def _inject(kind: str, qpos: np.ndarray, qvel: np.ndarray, quat: slice) -> None:
    if kind == "qvel_nan":
        qvel[:] = np.nan
    elif kind == "qvel_inf":
        qvel[:] = np.inf
    elif kind == "qvel_1e9":
        qvel[:] = 1e9
    else:
        qpos[quat] = np.nan


def _plan(rng: np.random.Generator, inject: float, max_steps: int) -> tuple[int, str]:
    """(step at which to inject, kind), or (−1, '') for an episode left alone."""
    if rng.random() >= inject:
        return -1, ""
    return int(rng.integers(0, max_steps - 1)), str(rng.choice(INJECTIONS))


def _tally(counts: dict, outcome: str, reason: str, injected: bool) -> None:
    counts["episodes"] += 1
    if reason == "unstable":
        counts["unstable_injected" if injected else "unstable_spontaneous"] += 1
    else:
        if injected:
            counts["injected_missed"] += 1
        counts[f"reason_{reason}"] = counts.get(f"reason_{reason}", 0) + 1


def _new_counts() -> dict:
    return {
        "episodes": 0,
        "unstable_injected": 0,
        "unstable_spontaneous": 0,
        "injected_missed": 0,
        "injections": 0,
    }


def run_env_chunk(episodes: int, seed: int, inject: float, max_steps: int) -> dict:
    from poem.sim.arena import SumoConfig
    from poem.sim.env import SumoEnv

    rng = np.random.default_rng(seed)
    counts = _new_counts()
    env = SumoEnv(config=SumoConfig(max_steps=max_steps))
    quat = slice(env.layout.free_qpos[0] + 3, env.layout.free_qpos[0] + 7)
    for _ in range(episodes):
        env.reset(
            seed=int(rng.integers(2**31)), options={"genotypes": (_corner(rng), _corner(rng))}
        )
        at, kind = _plan(rng, inject, max_steps)
        t, injected = 0, False
        while env.agents:
            if t == at:
                _inject(kind, env.data.qpos, env.data.qvel, quat)
                injected = True
            _, _, _, _, info = env.step({a: rng.uniform(-1, 1, 8) for a in env.agents})
            t += 1
        counts["injections"] += injected
        _tally(counts, info["player_0"]["outcome"], info["player_0"]["reason"], injected)
    return counts


def run_batch_chunk(episodes: int, seed: int, inject: float, max_steps: int, n: int) -> dict:
    from poem.sim import rules
    from poem.sim.arena import SumoConfig
    from poem.sim.batch import MatchBatch

    rng = np.random.default_rng(seed)
    counts = _new_counts()
    n = min(n, episodes)
    mb = MatchBatch(n, SumoConfig(max_steps=max_steps))
    q0 = mb.layout.free_qpos[0]
    started = n
    plans = [_plan(rng, inject, max_steps) for _ in range(n)]
    injected = np.zeros(n, dtype=bool)
    mb.reset(
        np.arange(n),
        [_corner(rng) for _ in range(n)],
        [_corner(rng) for _ in range(n)],
        rng.integers(2**31, size=n),
    )
    while counts["episodes"] < episodes:
        for slot in np.flatnonzero(mb.active):
            at, kind = plans[slot]
            if at == mb.steps[slot]:
                _inject(kind, mb._qpos[slot], mb._qvel[slot], slice(q0 + 3, q0 + 7))
                injected[slot] = True
        res = mb.step(rng.uniform(-1, 1, (n, 2, 8)))
        done = np.flatnonzero(res.terminated | res.truncated)
        for slot in done:
            counts["injections"] += bool(injected[slot])
            _tally(
                counts,
                rules.OUTCOME_NAMES[int(res.outcome[slot])],
                rules.REASON_NAMES[int(res.reason[slot])],
                bool(injected[slot]),
            )
        fresh = done[: max(0, episodes - started)]
        if len(fresh):
            for slot in fresh:
                plans[slot] = _plan(rng, inject, max_steps)
            injected[fresh] = False
            mb.reset(
                fresh,
                [_corner(rng) for _ in fresh],
                [_corner(rng) for _ in fresh],
                rng.integers(2**31, size=len(fresh)),
            )
            started += len(fresh)
        if not mb.active.any():
            break
    return counts


def _worker(args: argparse.Namespace) -> None:
    if args.worker == "env":
        counts = run_env_chunk(args.episodes, args.seed, args.inject, args.max_steps)
    else:
        counts = run_batch_chunk(
            args.episodes, args.seed, args.inject, args.max_steps, args.matches
        )
    print(json.dumps(counts))


def _soak(path: str, episodes: int, chunk: int, seed: int, args: argparse.Namespace) -> dict:
    """All chunks of one path, one subprocess each; sums their counts and counts crashes."""
    total: dict = {"episodes": 0, "crashes": 0, "crashed_chunks": []}
    t0 = time.perf_counter()
    n_chunks = -(-episodes // chunk)
    for i in range(n_chunks):
        k = min(chunk, episodes - i * chunk)
        cmd = [
            sys.executable,
            __file__,
            "--worker",
            path,
            "--episodes",
            str(k),
            "--seed",
            str(seed * 100_003 + i),
            "--inject",
            str(args.inject),
            "--max-steps",
            str(args.max_steps),
            "--matches",
            str(args.matches),
        ]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            total["crashes"] += 1
            total["crashed_chunks"].append(
                {"chunk": i, "returncode": proc.returncode, "stderr": proc.stderr[-500:]}
            )
            print(f"  {path} chunk {i + 1}/{n_chunks}: CRASH (exit {proc.returncode})", flush=True)
            continue
        counts = json.loads(proc.stdout.strip().splitlines()[-1])
        for key, value in counts.items():
            total[key] = total.get(key, 0) + value
        print(
            f"  {path} chunk {i + 1}/{n_chunks}: {total['episodes']:,} episodes, "
            f"{total.get('unstable_injected', 0)} injected blow-ups caught, "
            f"{total['crashes']} crashes, {time.perf_counter() - t0:.0f} s",
            flush=True,
        )
    total["wall_s"] = round(time.perf_counter() - t0, 1)
    total["episodes_per_s"] = round(total["episodes"] / max(total["wall_s"], 1e-9), 2)
    return total


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="400 episodes, within 60 s")
    p.add_argument("--episodes", type=int, default=10_000, help="episodes in all")
    p.add_argument(
        "--env-share",
        type=float,
        default=0.2,
        help="the share of episodes run through SumoEnv (the rest: MatchBatch)",
    )
    p.add_argument(
        "--inject",
        type=float,
        default=0.05,
        help="the share of episodes that get an injected blow-up",
    )
    p.add_argument("--max-steps", type=int, default=100, help="control steps per episode")
    p.add_argument("--matches", type=int, default=64, help="MatchBatch's concurrent matches")
    p.add_argument("--chunk", type=int, default=500, help="episodes per subprocess")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--worker", choices=("env", "batch"), help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.worker:
        _worker(args)
        return
    from env_throughput import machine_info  # this folder's shared machine description

    if args.quick:
        args.episodes, args.chunk, args.max_steps = 400, 200, 60
    n_env = int(round(args.episodes * args.env_share))
    started = datetime.datetime.now(datetime.UTC)
    print(
        f"stability soak: {args.episodes:,} episodes ({n_env:,} SumoEnv), "
        f"{args.max_steps} steps each, {args.inject:.0%} with an injected blow-up",
        flush=True,
    )
    result = {
        "benchmark": "stability_soak",
        "date": started.isoformat(timespec="seconds"),
        "machine": machine_info(),
        "args": {k: v for k, v in vars(args).items() if k != "worker"},
        "sumo_env": _soak("env", n_env, args.chunk, args.seed, args),
        "match_batch": _soak("batch", args.episodes - n_env, args.chunk, args.seed + 1, args),
    }
    paths = (result["sumo_env"], result["match_batch"])
    result["crashes"] = sum(t["crashes"] for t in paths)
    result["episodes"] = sum(t["episodes"] for t in paths)
    result["injected_missed"] = sum(t.get("injected_missed", 0) for t in paths)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
