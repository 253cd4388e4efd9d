"""Reliability soak: SIGKILL a small training run at random moments, resume it each time.

One ``poem train --preset smoke`` run (a longer budget, frequent checkpoints) is killed with
SIGKILL ``--kills`` times, each at a random moment of its training loop (uniform in
``[--min-delay, --max-delay]`` seconds after the process wrote its first match row: startup
takes seconds to a minute under load), and every time continued with ``poem train --resume``;
after the last kill it runs to its end. Then:

* **lost** match rows: rows that a checkpoint referred to (ids up to its ``last_match_id``,
  read just after each kill) missing or changed at the end, plus gaps in the final ids;
* **duplicated** match rows: ids of the final table that are not unique, plus rows of an
  abandoned timeline that survived a resume (a row whose frame clock is behind its
  predecessor's);
* **population equals checkpoint**: the final checkpoint's population (ids, ratings, bodies,
  generations, hyperparameters) against the league's population snapshot at the same frame.

Goal: 0 lost, 0 duplicated, the population equal. The last line is one JSON object.

    python benchmarks/kill_resume.py                 # 20 kills
    python benchmarks/kill_resume.py --quick         # 2 kills, within 60 s
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import signal
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from poem.pbt.population import population_from_dict
from poem.store.checkpoint import latest_checkpoint, read_entry, read_manifest
from poem.store.league import LeagueLog


def _rows(run: Path) -> list[tuple]:
    if not (run / "league.sqlite").exists():
        return []
    con = sqlite3.connect(run / "league.sqlite")
    try:
        return con.execute("SELECT * FROM matches ORDER BY id").fetchall()
    except sqlite3.OperationalError:  # killed before the schema was written
        return []
    finally:
        con.close()


def _checkpoint_state(run: Path) -> tuple[int, int] | None:
    """(total_frames, last_match_id) of the run's latest complete checkpoint, or None."""
    ck = latest_checkpoint(run / "checkpoints", entries=("counters",))
    if ck is None:
        return None
    meta = read_manifest(ck)["meta"]
    return int(meta["total_frames"]), int(meta["last_match_id"])


def _population_equals_checkpoint(run: Path) -> tuple[bool, int]:
    ck = latest_checkpoint(run / "checkpoints", entries=("population",))
    assert ck is not None
    frames = int(read_manifest(ck)["meta"]["total_frames"])
    saved = population_from_dict(read_entry(ck, "population"))
    league = LeagueLog(run / "league.sqlite")
    try:
        logged = league.agents_at(frames)
    finally:
        league.close()
    same = (
        np.array_equal(saved.ids(), logged.ids())
        and np.allclose(saved.ratings(), logged.ratings(), rtol=0, atol=1e-9)
        and all(
            a.genotype == b.genotype
            and a.generation == b.generation
            and a.subpop == b.subpop
            and dict(a.hparams) == dict(b.hparams)
            for a, b in zip(saved, logged, strict=True)
        )
    )
    return bool(same), frames


def soak(
    kills: int,
    min_delay: float,
    max_delay: float,
    frames: int,
    checkpoint_every: int,
    seed: int,
    where: Path,
) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    run = where / "run"
    env = {**os.environ, "JAX_PLATFORMS": "cpu"}
    base = [sys.executable, "-m", "poem.cli", "train"]
    first = [
        *base,
        "--preset",
        "smoke",
        "--out",
        str(run),
        "--quiet",
        "--seed",
        str(seed),
        "--set",
        f"league.total_frames={frames}",
        "--set",
        f"run.checkpoint_every_frames={checkpoint_every}",
    ]
    resume = [*base, "--resume", str(run), "--quiet"]
    promised: dict[int, tuple] = {}  # match id -> its row, as a checkpoint referred to it
    log: list[dict[str, Any]] = []
    t0 = time.time()
    for k in range(kills + 1):
        cmd = first if k == 0 and not run.exists() else resume
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
        if k == kills:  # the last one runs to its end
            _, err = proc.communicate()
            if proc.returncode != 0:
                raise SystemExit(f"the final resume failed ({proc.returncode}):\n{err.decode()}")
            break
        # into the training loop first (startup takes from seconds to a minute under load):
        # the kill lands at a random moment after this process wrote its first match row
        rows_at_start = len(_rows(run))
        deadline = time.time() + 600
        while proc.poll() is None and len(_rows(run)) <= rows_at_start and time.time() < deadline:
            time.sleep(0.2)
        delay = float(rng.uniform(min_delay, max_delay))
        try:
            proc.wait(timeout=delay)
            finished = True
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGKILL)
            proc.wait()
            finished = False
        if finished:  # it ended before the kill
            err = proc.stderr.read().decode() if proc.stderr else ""
            if proc.returncode != 0 and "nothing to do" not in err:
                raise SystemExit(f"run {k} failed ({proc.returncode}):\n{err}")
        state = _checkpoint_state(run) if run.exists() else None
        rows = _rows(run)
        if state is not None:
            for r in rows:
                if r[0] <= state[1]:
                    promised.setdefault(r[0], r)
        log.append(
            {
                "kill": k + 1,
                "after_seconds": round(delay, 2),
                "finished_first": finished,
                "checkpoint_frames": state[0] if state else None,
                "rows_on_disk": len(rows),
            }
        )
        print(
            f"[kill_resume] kill {k + 1}/{kills} after {delay:.1f} s: checkpoint at "
            f"{state[0] if state else '-'} frames, {len(rows)} match rows on disk",
            file=sys.stderr,
            flush=True,
        )
    rows = _rows(run)
    ids = [r[0] for r in rows]
    by_id = {r[0]: r for r in rows}
    gaps = (max(ids) + 1 - len(set(ids))) if ids else 0
    changed = sum(1 for i, r in promised.items() if by_id.get(i) != r)
    frames_col = [r[2] for r in rows]
    behind = sum(1 for a, b in zip(frames_col, frames_col[1:], strict=False) if b < a)
    equal, at = _population_equals_checkpoint(run)
    return {
        "kills": kills,
        "lost": int(changed + gaps),
        "duplicated": int(len(ids) - len(set(ids)) + behind),
        "population_equals_checkpoint": equal,
        "compared_at_frames": at,
        "match_rows": len(rows),
        "promised_rows_checked": len(promised),
        "kills_before_first_checkpoint": sum(1 for e in log if e["checkpoint_frames"] is None),
        "wall_seconds": round(time.time() - t0, 1),
        "events": log,
    }


def main() -> dict[str, Any]:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--quick", action="store_true", help="2 kills, within 60 s")
    ap.add_argument("--kills", type=int, default=20)
    ap.add_argument(
        "--min-delay",
        type=float,
        default=0.0,
        help="seconds after the first match row of the process",
    )
    ap.add_argument("--max-delay", type=float, default=10.0)
    ap.add_argument("--frames", type=int, default=200_000, help="the run's budget")
    ap.add_argument("--checkpoint-every", type=int, default=2_000, help="frames")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--keep", metavar="DIR", help="keep the run here (default: a temp dir)")
    args = ap.parse_args()
    if args.quick:
        args.kills, args.max_delay, args.frames = 2, 3.0, 8_000
    with tempfile.TemporaryDirectory() as tmp:
        where = Path(args.keep) if args.keep else Path(tmp)
        where.mkdir(parents=True, exist_ok=True)
        result = soak(
            args.kills,
            args.min_delay,
            args.max_delay,
            args.frames,
            args.checkpoint_every,
            args.seed,
            where,
        )
    out = {
        "benchmark": "kill_resume",
        "date": datetime.date.today().isoformat(),
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs",
        **{k: v for k, v in result.items() if k != "events"},
    }
    for e in result["events"]:
        print(json.dumps(e), file=sys.stderr)
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
