"""Throughput of the population SVG(0)/Retrace update and memory of the sequence replay.

Measures, for populations of P agents (default P = 1, 8, 16, 64) with the default learner
configuration (actor and critic 256×256, batch 256 sequences × k = 10 transitions, 4 value
samples) and the sumo ant's observation/action sizes (D = 144, A = 8):

* agent-updates/s: P × (update calls) / (wall time), each call one jitted, vmapped update of
  the whole population (compile time reported separately);
* replay: bytes per agent at the default capacity (formula and allocated arrays), the resident
  memory actually added by filling one agent's buffer, ``add`` throughput in environment steps/s
  and the time to sample one population batch.

Usage::

    python benchmarks/learner_throughput.py           # full (a few minutes on 2 CPU cores)
    python benchmarks/learner_throughput.py --quick   # < 60 s: P = 1 and 16, few repetitions

The last line of output is one JSON object with all numbers.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import jax
import numpy as np

from poem import learner


def synthetic_batch(rng: np.random.Generator, config: learner.LearnerConfig, num_agents: int):
    lead = (num_agents, config.batch_size, config.time_steps)
    mask = np.ones(lead, bool)
    mask[:, ::7, -3:] = False  # some sequences end early
    return learner.Batch(
        obs=rng.normal(size=lead + (config.obs_dim,)).astype(np.float32),
        action=rng.normal(size=lead + (config.act_dim,)).astype(np.float32),
        log_prob=rng.normal(size=lead).astype(np.float32) - 5.0,
        reward=rng.normal(size=lead).astype(np.float32),
        discount=np.ones(lead, np.float32),
        first=np.zeros(lead, bool),
        mask=mask,
        ready=np.ones(num_agents, bool),
    )


def bench_update(config: learner.LearnerConfig, num_agents: int, reps: int) -> dict:
    rng = np.random.default_rng(0)
    state = learner.init(jax.random.key(0), config, num_agents)
    batch = jax.device_put(synthetic_batch(rng, config, num_agents))
    t0 = time.perf_counter()
    state, metrics = learner.update(state, batch)
    jax.block_until_ready((state, metrics))
    compile_s = time.perf_counter() - t0
    t0, cpu0 = time.perf_counter(), time.process_time()
    for _ in range(reps):
        state, metrics = learner.update(state, batch)
    jax.block_until_ready((state, metrics))
    wall = time.perf_counter() - t0
    cpu = time.process_time() - cpu0
    if not np.all(np.isfinite(np.asarray(metrics.critic_loss))):
        raise RuntimeError(f"non-finite critic loss at P={num_agents}")
    return {
        "num_agents": num_agents,
        "reps": reps,
        "seconds_per_call": wall / reps,
        "agent_updates_per_s": num_agents * reps / wall,
        # CPU time of this process (all threads): less sensitive to other load than wall time.
        "cpu_ms_per_agent_update": 1e3 * cpu / (num_agents * reps),
        "transitions_per_s": num_agents * reps * config.batch_size * config.sequence_length / wall,
        "first_call_s_incl_compile": compile_s,
    }


def update_gflop(config: learner.LearnerConfig) -> float:
    """GFLOP of one agent-update, from XLA's cost analysis of the compiled update of
    ``agents_per_chunk`` agents (one vmapped chunk: a ``lax.map`` over several chunks would be
    counted once)."""
    from poem.learner import svg0

    p = max(1, config.agents_per_chunk)
    state = learner.init(jax.random.key(0), config, p)
    batch = jax.device_put(synthetic_batch(np.random.default_rng(0), config, p))
    cost = svg0._update.lower(state, batch).compile().cost_analysis()
    cost = cost[0] if isinstance(cost, list) else cost
    return float(cost["flops"]) / p / 1e9


# (actor and critic widths, batch sequences, critics, value samples): the settings compared in
# benchmarks/RESULTS.md "Learner settings per CPU-second" (--grid)
GRID = [
    ((256, 256), 64, 1, 4),
    ((256, 256), 64, 2, 4),
    ((128, 128), 64, 2, 2),
    ((128, 128), 32, 2, 2),
    ((64, 64), 32, 2, 2),
    ((64, 64), 32, 2, 1),
]


def bench_grid(args, num_agents: int, reps: int) -> list[dict]:
    """agent-updates/s, GFLOP per update and GFLOP/s of every :data:`GRID` setting, at
    ``num_agents`` agents, interleaved over two rounds (ratios within a round are comparable)."""
    rows = []
    for hidden, batch, critics, samples in GRID:
        config = learner.LearnerConfig(
            obs_dim=args.obs_dim,
            act_dim=args.act_dim,
            batch_size=batch,
            sequence_length=args.sequence_length,
            agents_per_chunk=args.agents_per_chunk,
            actor_hidden=hidden,
            critic_hidden=hidden,
            num_critics=critics,
            num_value_samples=samples,
        )
        gflop = update_gflop(config)
        r = bench_update(config, num_agents, reps)
        row = {
            "hidden": list(hidden),
            "batch_size": batch,
            "num_critics": critics,
            "num_value_samples": samples,
            "gflop_per_update": round(gflop, 4),
            "agent_updates_per_s": round(r["agent_updates_per_s"], 2),
            "gflop_per_s": round(gflop * r["agent_updates_per_s"], 1),
            "transitions_per_s": round(r["transitions_per_s"]),
        }
        print(
            f"{hidden} batch {batch}×{args.sequence_length} critics {critics} samples "
            f"{samples}: {row['agent_updates_per_s']:.1f} agent-updates/s, "
            f"{gflop:.3f} GFLOP each, {row['gflop_per_s']:.1f} GFLOP/s",
            flush=True,
        )
        rows.append(row)
    base = rows[0]["agent_updates_per_s"]
    for row in rows:
        row["updates_vs_first"] = round(row["agent_updates_per_s"] / base, 2)
    return rows


def _rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def bench_replay(config: learner.LearnerConfig, num_streams: int = 64) -> dict:
    rng = np.random.default_rng(0)
    rss0 = _rss_bytes()
    replay = learner.PopulationReplay(1, config)
    # Fill the buffer to capacity (plus 10%) with one long episode per stream.
    steps_needed = int(1.1 * config.replay_capacity * config.sequence_length / num_streams) + 1
    obs = rng.normal(size=(num_streams, config.obs_dim)).astype(np.float32)
    action = rng.normal(size=(num_streams, config.act_dim)).astype(np.float32)
    scalars = rng.normal(size=num_streams).astype(np.float32)
    streams = np.arange(num_streams)
    agents = np.zeros(num_streams, np.int64)
    ones = np.ones(num_streams, np.float32)
    last = np.zeros(num_streams, bool)
    t0 = time.perf_counter()
    for _ in range(steps_needed):
        replay.add(streams, agents, obs, action, scalars, scalars, ones, obs, last)
    add_wall = time.perf_counter() - t0
    rss_delta = _rss_bytes() - rss0
    assert replay.size(0) == config.replay_capacity
    t0 = time.perf_counter()
    reps = 5
    for _ in range(reps):
        replay.sample(rng)
    sample_wall = (time.perf_counter() - t0) / reps
    return {
        "capacity_sequences": config.replay_capacity,
        "bytes_per_agent_formula": learner.PopulationReplay.bytes_per_agent(config),
        "nbytes_per_agent_allocated": replay.nbytes_per_agent,
        "rss_delta_bytes_one_full_agent": rss_delta,
        "add_env_steps_per_s": steps_needed * num_streams / add_wall,
        "add_streams_per_call": num_streams,
        "sample_ms_one_agent_batch": 1e3 * sample_wall,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer reps, P in {1, 16}")
    parser.add_argument(
        "--populations",
        type=str,
        default=None,
        help="comma-separated P values (default 1,8,16,64; quick 1,16)",
    )
    parser.add_argument("--reps", type=int, default=None, help="timed calls per P")
    parser.add_argument("--obs-dim", type=int, default=144, help="observation size (ant: 144)")
    parser.add_argument("--act-dim", type=int, default=8, help="action size (ant: 8)")
    parser.add_argument("--batch-size", type=int, default=256, help="sequences per agent")
    parser.add_argument("--sequence-length", type=int, default=10, help="k")
    parser.add_argument(
        "--agents-per-chunk", type=int, default=2, help="LearnerConfig.agents_per_chunk (0: all)"
    )
    parser.add_argument(
        "--grid",
        action="store_true",
        help="compare the learner settings of GRID (widths, batch, critics, "
        "value samples) at P = 16: agent-updates/s and GFLOP/s",
    )
    args = parser.parse_args()
    if args.grid:
        p = 16
        rows = bench_grid(args, p, args.reps or (2 if args.quick else 8))
        print(
            json.dumps(
                {
                    "benchmark": "learner_throughput",
                    "grid": rows,
                    "num_agents": p,
                    "quick": args.quick,
                    "cpu_count": os.cpu_count(),
                    "jax": jax.__version__,
                }
            )
        )
        return

    populations = [
        int(p) for p in (args.populations or ("1,16" if args.quick else "1,8,16,64")).split(",")
    ]
    config = learner.LearnerConfig(
        obs_dim=args.obs_dim,
        act_dim=args.act_dim,
        batch_size=args.batch_size,
        sequence_length=args.sequence_length,
        agents_per_chunk=args.agents_per_chunk,
    )
    replay = bench_replay(config)  # first, so freed update buffers do not mask its memory
    results = []
    for num_agents in populations:
        reps = args.reps or max(2, (4 if args.quick else 48) // max(1, num_agents // 2))
        r = bench_update(config, num_agents, reps)
        print(
            f"P={num_agents:3d}: {r['agent_updates_per_s']:8.2f} agent-updates/s "
            f"({r['seconds_per_call']:.3f} s/call, {r['cpu_ms_per_agent_update']:.0f} CPU-ms per "
            f"agent-update, first call {r['first_call_s_incl_compile']:.1f} s)",
            flush=True,
        )
        results.append(r)
    print(
        f"replay: {replay['bytes_per_agent_formula'] / 2**20:.1f} MiB/agent at capacity "
        f"{config.replay_capacity} (resident when full: "
        f"{replay['rss_delta_bytes_one_full_agent'] / 2**20:.1f} MiB); add "
        f"{replay['add_env_steps_per_s']:.0f} env-steps/s; sample "
        f"{replay['sample_ms_one_agent_batch']:.1f} ms",
        flush=True,
    )
    print(
        json.dumps(
            {
                "benchmark": "learner_throughput",
                "quick": args.quick,
                "device": str(jax.devices()[0]),
                "cpu_count": os.cpu_count(),
                "machine": platform.machine(),
                "jax": jax.__version__,
                "config": {
                    k: config.to_dict()[k]
                    for k in (
                        "obs_dim",
                        "act_dim",
                        "actor_hidden",
                        "critic_hidden",
                        "batch_size",
                        "sequence_length",
                        "num_value_samples",
                        "replay_capacity",
                        "agents_per_chunk",
                    )
                },
                "update": results,
                "replay": replay,
            }
        )
    )


if __name__ == "__main__":
    main()
