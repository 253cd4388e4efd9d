"""``poem train`` and ``poem config``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from poem.errors import UserError


def _train(args: argparse.Namespace) -> int:
    from poem import experiment
    from poem.train.loop import Trainer

    if args.resume:
        if (
            args.config
            or args.set
            or args.preset
            or args.backend
            or args.seed is not None
            or args.out
            or args.runs != 1
            or args.teacher
            or args.frames is not None
        ):
            raise UserError(
                "--resume takes the run's own config.yaml (seed, backend, budget and "
                "teacher included) and directory; do not combine it with "
                "--preset/--config/--set/--backend/--seed/--out/--runs/--teacher/--frames"
            )
        trainer = Trainer.resume(args.resume, quiet=args.quiet, address=args.address)
    else:
        if args.runs < 1:
            raise UserError(f"--runs must be >= 1, got {args.runs}")
        if args.backend == "serial" and args.address:
            raise UserError(
                "--address joins a Ray cluster; with --backend serial it would be "
                "ignored (drop one of them)"
            )
        overrides = list(args.set or [])
        if args.backend or args.address:
            overrides.append(f"run.backend={args.backend or 'ray'}")
        cfg = experiment.resolve(
            args.preset or "laptop",
            args.config,
            overrides,
            args.seed,
            teacher=args.teacher,
            frames=args.frames,
        )
        if cfg.run.backend == "ray":
            from poem.runtime.ray_backend import ray_available

            if not ray_available():
                raise UserError("the ray backend needs the optional extra: pip install 'poem[ray]'")
        out = Path(args.out) if args.out else _default_out(args.preset or "laptop", cfg.run.seed)
        if args.runs > 1:
            return _train_many(cfg, out, args.runs, args.quiet, args.address)
        trainer = Trainer.create(cfg, out, quiet=args.quiet, address=args.address)
        print(f"poem train: preset {args.preset or 'laptop'}, run directory {out}", file=sys.stderr)
    try:
        summary = trainer.run()
    finally:
        trainer.executor.close()
    _print_summary(summary)
    return INTERRUPTED if summary.interrupted else 0


def _config(args: argparse.Namespace) -> int:
    from poem import configtools, experiment

    if args.run:
        if args.preset or args.config or args.set or args.teacher or args.frames is not None:
            raise UserError(
                "--run shows that run's config.yaml; do not combine it with "
                "--preset/--config/--set/--teacher/--frames"
            )
        from poem.store.rundir import RunDir

        cfg = experiment.from_dict(dict(RunDir.open(args.run).config))
    else:
        cfg = experiment.resolve(
            args.preset or "laptop",
            args.config,
            list(args.set or []),
            teacher=args.teacher,
            frames=args.frames,
        )
    print(configtools.describe(cfg, args.key), end="")
    return 0


INTERRUPTED = 130
"""Exit status of a ``poem train`` stopped by Ctrl-C (after its checkpoint), as shells use."""


def _train_many(cfg, out: Path, runs: int, quiet: bool, address: str | None = None) -> int:
    """``runs`` seeded runs into ``out/run-000…``. Resumable: the same command again skips the
    runs that reached their budget, resumes the one that was interrupted and starts the rest,
    so no run is trained twice; a run directory made with another config is refused."""
    import dataclasses

    from poem import configtools, experiment
    from poem.train.loop import Trainer
    from poem.train.resume import config_changes

    for k in range(runs):
        run_cfg = dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, seed=cfg.run.seed + k))
        path = out / f"run-{k:03d}"
        if (path / "config.yaml").exists():
            saved = experiment.from_dict(configtools.load_yaml(path / "config.yaml"))
            changed = config_changes(configtools.to_dict(saved), run_cfg)
            if changed:
                raise UserError(
                    f"{path} was made with another config ({', '.join(changed)} "
                    "differ); give the command it was started with, or another "
                    "--out"
                )
            print(
                f"poem train: run {k + 1}/{runs} (seed {run_cfg.run.seed}): continuing {path}",
                file=sys.stderr,
            )
            trainer = Trainer.resume(path, quiet=quiet, address=address)
        else:
            print(
                f"poem train: run {k + 1}/{runs} (seed {run_cfg.run.seed}) → {path}",
                file=sys.stderr,
            )
            trainer = Trainer.create(run_cfg, path, quiet=quiet, address=address)
        try:
            summary = trainer.run()
        finally:
            trainer.executor.close()
        _print_summary(summary)
        if summary.interrupted:  # the remaining runs are not started
            return INTERRUPTED
    return 0


def _default_out(preset: str, seed: int) -> Path:
    import time

    return Path("runs") / f"{preset}-seed{seed}-{time.strftime('%Y%m%d-%H%M%S')}"


def _print_summary(s) -> None:
    from rich.console import Console
    from rich.table import Table

    t = Table(title=f"poem run {s.run_dir}")
    t.add_column("agent", justify="right")
    t.add_column("sub-population")
    t.add_column("Elo", justify="right")
    t.add_column("generation", justify="right")
    t.add_column("frames", justify="right")
    for a in sorted(s.population, key=lambda a: -a.rating):
        t.add_row(str(a.id), str(a.subpop), f"{a.rating:.0f}", str(a.generation), f"{a.frames:,}")
    c = Console(stderr=False)
    c.print(t)
    gap = ""
    if s.best_improving is not None and s.best_fixed[0] >= 0:
        d = s.best_improving[1] - s.best_fixed[1]
        gap = f", Elo gap best improving − best fixed = {d:+.0f}"
    done = s.total_frames - s.frames_at_start
    if s.frames_at_start and not done:
        c.print(
            f"the run was already at {s.total_frames:,} frames of its budget of "
            f"{s.budget:,}: nothing to do (raise league.total_frames in its config.yaml to "
            "train it further)"
        )
        return
    this = (
        f" ({done:,} of them in this session, resumed at {s.frames_at_start:,})"
        if s.frames_at_start
        else ""
    )
    c.print(
        f"{s.total_frames:,} frames{this} in {s.wall_time:.0f} s "
        f"({s.frames_per_second:,.0f} frames/s), {s.matches:,} matches, "
        f"{s.evolution_events} evolution events ({s.inherited} inherited){gap}"
    )
    if s.competence is not None:
        from poem.analysis.competence import competence_line

        c.print(competence_line(s.competence))
    if s.recent is not None:
        c.print(s.recent.text())


def add_subcommands(sub: Any) -> None:
    """Register ``train`` and ``config`` on the ``poem`` parser's subparsers ``sub``."""
    from poem.experiment import PRESETS

    t = sub.add_parser("train", help="train a POEM population (default preset: laptop)")
    t.add_argument("--preset", choices=PRESETS, default=None, help="scale preset (default laptop)")
    t.add_argument("--config", help="YAML file merged over the preset")
    t.add_argument(
        "--teacher",
        action="store_true",
        help="warm start: clone the scripted charger into every actor and anchor it "
        "to the clone for the first half of the run (off by default: the paper "
        "starts from random weights)",
    )
    t.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override one config value, e.g. --set league.n_matches=32",
    )
    t.add_argument(
        "--frames",
        type=int,
        default=None,
        metavar="N",
        help="the preset at a budget of N frames, with its schedules, curriculum, evolution "
        "clocks and evaluations scaled alike (--set league.total_frames=N changes the budget "
        "alone)",
    )
    t.add_argument("--out", help="run directory (default runs/<preset>-seed<N>-<time>)")
    t.add_argument("--seed", type=int, help="root seed (run.seed)")
    t.add_argument("--runs", type=int, default=1, help="train k seeded runs (seed, seed+1, …)")
    t.add_argument("--resume", metavar="RUN_DIR", help="continue a run from its last checkpoint")
    t.add_argument("--quiet", action="store_true", help="no progress lines")
    t.add_argument(
        "--backend",
        choices=("serial", "ray"),
        default=None,
        help="where matches are played: serial (in-process, default) or ray "
        "(rollout workers as Ray actors; needs pip install 'poem[ray]')",
    )
    t.add_argument(
        "--address",
        default=None,
        metavar="ADDR",
        help="Ray cluster to join (auto, HOST:6379, ray://HOST:10001); default "
        "$RAY_ADDRESS, else a local Ray with this machine's CPUs",
    )
    t.set_defaults(func=_train)
    c = sub.add_parser("config", help="print a resolved config with every field's docstring")
    c.add_argument(
        "key",
        nargs="?",
        help="a section or field, e.g. learner or sumo.rewards.draw (default: everything)",
    )
    c.add_argument("--preset", choices=PRESETS, default=None, help="scale preset (default laptop)")
    c.add_argument("--config", help="YAML file merged over the preset")
    c.add_argument("--set", action="append", metavar="KEY=VALUE", help="override one value")
    c.add_argument("--teacher", action="store_true", help="with the teacher option")
    c.add_argument("--frames", type=int, metavar="N", help="the preset at N frames (as train's)")
    c.add_argument("--run", metavar="RUN_DIR", help="a run's own config.yaml instead")
    c.set_defaults(func=_config)
