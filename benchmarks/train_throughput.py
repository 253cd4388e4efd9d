"""Training-loop throughput (issue 4): the POEM loop against the physics limit of its matches.

One run measures, at the ``laptop`` preset (or ``--preset``):

  loop              frames/s of ``Trainer.run`` (both sides of every match count: one control step
                    of one match is 2 frames) after a warm-up that compiles every jitted function
  physics_limit     frames/s of ``mujoco.rollout.rollout`` open loop on the *same* compiled match
                    models the loop's MatchBatch holds, the same thread count, random controls
                    held for frame_skip substeps
  learner_bound     frames/s the learner alone allows at the preset's replay ratio: the
                    update of the same population on a synthetic batch, timed alone
                    (``learner_throughput.bench_update``), × transitions per update / samples
                    per insert; with its GFLOP per agent-update from XLA's cost analysis
  breakdown         where the loop's wall time goes: physics (the C call), acting (policy
                    inference, including waiting for the previous update round), learning
                    (update dispatch), replay, league (Elo, SQLite), checkpoint

    python benchmarks/train_throughput.py            # ≈3 minutes
    python benchmarks/train_throughput.py --quick    # within 60 s

The last line of output is one JSON object with every figure and the machine.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import shutil
import tempfile
import time

import mujoco
import mujoco.rollout
import numpy as np
from learner_throughput import bench_update, update_gflop


def physics_limit(models: list, nthread: int, frame_skip: int, seconds: float) -> float:
    """Frames/s (2 per match control step) of open-loop rollouts of ``models``."""
    n = len(models)
    datas = [mujoco.MjData(m) for _ in range(max(1, nthread)) for m in models[:1]]
    state_size = mujoco.mj_stateSize(models[0], mujoco.mjtState.mjSTATE_FULLPHYSICS)
    init = np.zeros((n, state_size))
    for i, m in enumerate(models):
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        mujoco.mj_getState(m, d, init[i], mujoco.mjtState.mjSTATE_FULLPHYSICS)
    steps = 50
    rng = np.random.default_rng(0)
    ctrl = np.repeat(rng.uniform(-1, 1, (n, steps, models[0].nu)), frame_skip, axis=1)
    done_steps, t0 = 0, time.perf_counter()
    with mujoco.rollout.Rollout(nthread=nthread) as r:
        while time.perf_counter() - t0 < seconds:
            r.rollout(models, datas, init, ctrl, nstep=steps * frame_skip)
            done_steps += n * steps
    return 2 * done_steps / (time.perf_counter() - t0)


def main() -> dict:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="spot check within 60 s")
    ap.add_argument("--preset", default="laptop")
    ap.add_argument("--frames", type=int, default=None, help="frames measured after warm-up")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="config override (as poem train --set), e.g. league.n_matches=64",
    )
    args = ap.parse_args()

    from poem import experiment
    from poem.train.loop import Trainer

    warm = 20_000 if args.quick else 60_000
    frames = args.frames or (10_000 if args.quick else 150_000)
    # the replay travels with the checkpoint, so the measured part learns from its first step
    over = ["run.save_replay=true", *args.set]
    if args.quick:  # a shorter warm start (unmeasured; the measured loop is the same)
        over += ["league.warm_start.steps=2000", "league.warm_start.updates=200"]
    cfg = experiment.resolve(args.preset, None, over)
    tmp = tempfile.mkdtemp(prefix="poem-bench-")
    try:
        t = Trainer.create(cfg, os.path.join(tmp, "run"), quiet=True, max_frames=warm)
        t.run()
        t = Trainer.resume(os.path.join(tmp, "run"), quiet=True, max_frames=warm + frames)
        before = dict(t.timings)
        f0 = t.counters.total_frames
        u0 = t.counters.updates
        t0 = time.perf_counter()
        t.run()
        wall = time.perf_counter() - t0
        loop_fps = (t.counters.total_frames - f0) / wall
        updates_ps = (t.counters.updates - u0) / wall
        breakdown = {k: (t.timings[k] - before.get(k, 0.0)) / wall for k in t.timings}
        models = list(t.executor.batch.models)
        nthread = os.cpu_count() if cfg.run.physics_threads == 0 else cfg.run.physics_threads
        limit = physics_limit(
            models, nthread, cfg.sumo.physics.frame_skip, 5.0 if args.quick else 15.0
        )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    # the learner alone: the same population and learner config, timed without the loop
    lrn = cfg.learner
    alone = bench_update(lrn, cfg.league.n_agents, reps=5 if args.quick else 40)
    learner_bound = alone["transitions_per_s"] / lrn.samples_per_insert
    gflop = update_gflop(lrn)
    out = {
        "benchmark": "train_throughput",
        "preset": args.preset,
        "overrides": args.set,
        "date": datetime.date.today().isoformat(),
        "machine": {
            "cpu": platform.processor() or platform.machine(),
            "nproc": os.cpu_count(),
            "mujoco": mujoco.__version__,
            "loadavg": os.getloadavg(),
        },
        "population": cfg.league.n_agents,
        "n_matches": cfg.league.n_matches,
        "batch_size": cfg.learner.batch_size,
        "samples_per_insert": cfg.learner.samples_per_insert,
        "loop_frames_per_s": loop_fps,
        "agent_updates_per_s": updates_ps,
        "physics_limit_frames_per_s": limit,
        "ratio_loop_to_limit": loop_fps / limit,
        "learner_alone_agent_updates_per_s": alone["agent_updates_per_s"],
        "learner_bound_frames_per_s": learner_bound,
        "ratio_loop_to_learner_bound": loop_fps / learner_bound,
        "gflop_per_agent_update": gflop,
        "learner_alone_gflop_per_s": gflop * alone["agent_updates_per_s"],
        "share_of_wall_time": breakdown,
        "frames_measured": frames,
    }
    print(
        f"loop {loop_fps:,.0f} frames/s, physics limit {limit:,.0f} frames/s "
        f"(ratio {loop_fps / limit:.2f}); agent-updates/s {updates_ps:.1f}"
    )
    print(
        f"learner alone {alone['agent_updates_per_s']:.1f} agent-updates/s "
        f"({gflop:.2f} GFLOP each): bound {learner_bound:,.0f} frames/s at replay ratio "
        f"{lrn.samples_per_insert:g} (loop/bound {loop_fps / learner_bound:.2f})"
    )
    for k, v in breakdown.items():
        print(f"  {k:10s} {100 * v:5.1f}% of wall time")
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
