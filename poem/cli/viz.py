"""The visualisation commands of ``poem``: ``report``, ``render`` and ``watch``.

    poem report RUN [--out DIR] [--no-render] [--quiet]
        RUN/report/index.html plus one PNG per figure (:mod:`poem.viz.report`), built from the
        run directory's files only; works on a running or a smoke run.
    poem report DIR/study.json [--out DIR]
        the page of a ``poem study`` over k runs (:mod:`poem.viz.report.study`), from the
        study file alone; default folder ``report/`` beside it.
    poem render RUN [--agents A B] [--out match.mp4] [--seed N] [--sample] [--gif]
                    [--width W --height H] [--every K]
        one match between agents A and B of the run (their bodies, their learned controllers,
        deterministic mean actions, or with --sample actions drawn from the policies as
        ``poem evaluate --sample`` does) recorded to MP4 or GIF
        (:func:`poem.viz.video.record_match`); prints the outcome. Default agents: the top-Elo
        body-improving agent (side a) vs the top-Elo body-fixed agent (side b); the bodies are
        painted in the figures' sub-population colours (body-improving blue, body-fixed red;
        side b a lighter shade when both are of one sub-population) and a legend on every
        frame names them. Default file RUN/report/match-A-vs-B-seedN.mp4. MP4 needs the
        ``video`` extra (``pip install 'poem[video]'``); a GIF does not.
    poem render --genotype FILE [--image body.png] [--width W --height H] [--top]
        a still picture of any genotype JSON file (:func:`poem.genotype.load`).
    poem watch RUN [--agents A B] [--seed N] [--sample] [--matches K] [--realtime X]
        the same match in MuJoCo's interactive viewer, where a display exists.

With ``--sample`` side a acts with the noise that ``poem evaluate --sample`` gives side a of a
match of episode seed N (``RunAgents.act``'s per-row noise at steps 2t and 2t + 1), side b with
side b's; ``watch``'s later matches continue the noise stream of the first.

The agents' controllers come from the run's latest complete checkpoint
(:func:`poem.analysis.runs.load_run`), so a run must have written one (``poem train`` does
at the end and every ``run.checkpoint_every_frames``).

Exit codes: 0 done; 2 bad input, each message naming it (a missing run directory, an unknown
agent id, a corrupt genotype file, odd MP4 sizes), and also where the machine cannot do it: no
OpenGL backend for offscreen rendering (the message names ``libegl1`` and ``MUJOCO_GL=egl``) or
no display for ``watch`` (unset, or set but unusable; the message suggests ``poem
render``), or an MP4 without the ``video`` extra (the message says ``pip install
'poem[video]'``). Progress of ``render`` is a
rich progress bar on stderr, shown only when stderr is a terminal and ``--quiet`` is not given.

:func:`poem.cli.build_parser` registers them with ``add_subcommands(sub)``; ``python -m
poem.cli.viz`` runs these commands alone (same error handling as ``poem``).
"""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

from poem.errors import UserError
from poem.progress import progress_bar


def add_subcommands(subparsers: argparse._SubParsersAction) -> None:
    """Register ``report``, ``render`` and ``watch`` on ``poem``'s sub-command parser."""
    from poem.sim.body import MIRROR_MODES

    r = subparsers.add_parser(
        "report",
        help="HTML report of a run or a study (figures of Elo, bodies, Shapley, ...)",
        description="Write RUN/report/index.html and one PNG per figure, from the run "
        "directory's files only (config.yaml, league.sqlite, shapley.json, "
        "ablation.json, evaluation.json).",
    )
    r.add_argument(
        "run", metavar="RUN", help="run directory, or a study.json of poem study (or its folder)"
    )
    r.add_argument("--out", metavar="DIR", help="report folder (default RUN/report)")
    r.add_argument(
        "--no-render", action="store_true", help="leave out the body pictures (no OpenGL needed)"
    )
    r.add_argument(
        "--max-snapshots",
        type=int,
        default=200,
        metavar="N",
        help="most population snapshots in the body-parameter figure (default 200)",
    )
    r.add_argument("--quiet", action="store_true", help="no progress lines")
    r.set_defaults(func=cmd_report)

    v = subparsers.add_parser(
        "render",
        help="record a match of two agents of a run to MP4, or picture a genotype",
        description="poem render RUN --agents A B: an MP4 (or GIF) of one match of the "
        "learned controllers (mean actions; --sample draws them from the "
        "policies). poem render --genotype FILE --image body.png: a still picture "
        "of a genotype JSON file.",
    )
    v.add_argument("run", metavar="RUN", nargs="?", help="run directory (for a match video)")
    v.add_argument(
        "--agents",
        type=int,
        nargs=2,
        metavar=("A", "B"),
        help="agent ids of side a and side b (painted in their sub-population's "
        "colour: body-improving blue, body-fixed red); default: the top "
        "body-improving vs the top body-fixed agent",
    )
    v.add_argument(
        "--out",
        metavar="FILE",
        help="video file, .mp4 or .gif (default RUN/report/match-A-vs-B-seedN.mp4)",
    )
    v.add_argument(
        "--seed",
        type=int,
        default=0,
        help="episode seed of the match (start pose; with --sample also the "
        "action noise) (default 0)",
    )
    v.add_argument(
        "--sample",
        action="store_true",
        help="sample actions from the policies (as poem evaluate --sample) instead "
        "of the mean actions",
    )
    v.add_argument("--gif", action="store_true", help="also write a GIF next to the MP4")
    v.add_argument(
        "--width",
        type=int,
        default=None,
        help="pixels (default 480 for a video, 640 with --genotype; even for MP4)",
    )
    v.add_argument(
        "--height",
        type=int,
        default=None,
        help="pixels (default 360 for a video, 480 with --genotype; even for MP4)",
    )
    v.add_argument(
        "--every",
        type=int,
        default=1,
        metavar="K",
        help="render every K-th control step; the frame rate is scaled so that the "
        "video still plays in real time (default 1: every step)",
    )
    v.add_argument("--genotype", metavar="FILE", help="picture this genotype JSON instead")
    v.add_argument(
        "--image", metavar="PNG", help="with --genotype: the PNG to write (default FILE with .png)"
    )
    v.add_argument("--top", action="store_true", help="with --genotype: view from above")
    v.add_argument(
        "--mirror",
        choices=MIRROR_MODES,
        default="subtree",
        help="with --genotype: how reflected edges are expressed (default subtree; "
        "edge: as poem <= 0.2 built them, for genotypes of its runs)",
    )
    v.add_argument("--quiet", action="store_true", help="no progress bar")
    v.set_defaults(func=cmd_render)

    w = subparsers.add_parser(
        "watch", help="watch a match of two agents of a run in MuJoCo's viewer (needs a display)"
    )
    w.add_argument("run", metavar="RUN", help="run directory")
    w.add_argument(
        "--agents",
        type=int,
        nargs=2,
        metavar=("A", "B"),
        help="agent ids (default: top body-improving vs top body-fixed)",
    )
    w.add_argument("--seed", type=int, default=0, help="episode seed of the first match")
    w.add_argument(
        "--sample",
        action="store_true",
        help="sample actions from the policies (as poem evaluate --sample) instead "
        "of the mean actions",
    )
    w.add_argument(
        "--matches", type=int, default=1, help="matches to play (seeds seed, seed+1, ...)"
    )
    w.add_argument("--realtime", type=float, default=1.0, help="playback speed (1.0: real time)")
    w.set_defaults(func=cmd_watch)


# ------------------------------------------------------------------------------ helpers
def _pick_agents(run, agents: Sequence[int] | None) -> tuple[int, int]:
    """The two agent ids (validated against the run); default top improving vs top fixed."""
    if agents is not None:
        a, b = (int(x) for x in agents)
        run.agent(a)
        run.agent(b)
        return a, b
    fixed = run.agents("body_fixed")
    improving = run.agents("body_improving")
    if fixed and improving:
        return run.top("body_improving").id, run.top("body_fixed").id
    ranked = sorted(run.population, key=lambda x: (-x.rating, x.id))
    if len(ranked) < 2:
        raise ValueError(f"run {str(run.path)!r} has fewer than two agents; give --agents A B")
    return ranked[0].id, ranked[1].id


def _label(run, agent_id: int, colour: str) -> str:
    a = run.agent(agent_id)
    kind = "body-improving" if a.subpop.value == "body_improving" else "body-fixed"
    return f"#{a.id} {kind} ({colour})"


def _policies(run, a: int, b: int, *, sample: bool, seed: int) -> tuple[Callable, Callable]:
    """The controllers of sides a and b: mean actions, or sampled as ``poem evaluate --sample``
    samples a match of episode seed ``seed`` (side s acts at control step t with the noise of
    step 2t + s: each side's controller is called twice per step, one action kept)."""
    if not sample:
        return run.controller(a), run.controller(b)

    def side(agent: int, s: int) -> Callable:
        inner = run.controller(agent, deterministic=False, seed=seed)

        def policy(obs):
            actions = (inner(obs), inner(obs))  # noise steps 2t, 2t + 1
            return actions[s]

        return policy

    return side(a, 0), side(b, 1)


def _counting(policy: Callable, tick: Callable[[], None]) -> Callable:
    def wrapped(obs):
        tick()
        return policy(obs)

    return wrapped


# ------------------------------------------------------------------------------ report
def _is_study(path: Path) -> bool:
    """Whether ``poem report PATH`` is given a study: a ``.json`` file, or a folder with a
    ``study.json`` and no league log (a run directory is reported as a run)."""
    from poem.analysis.study import STUDY_NAME
    from poem.store.rundir import LEAGUE_NAME

    if path.suffix == ".json":
        return True
    return (path / STUDY_NAME).is_file() and not (path / LEAGUE_NAME).exists()


def cmd_report(args: argparse.Namespace) -> int:
    from poem.viz.report import build_report

    def log(msg: str) -> None:
        if not args.quiet:
            print(msg, file=sys.stderr, flush=True)

    if args.max_snapshots < 2:
        raise UserError(f"--max-snapshots must be >= 2, got {args.max_snapshots}")
    if _is_study(Path(args.run)):
        from poem.viz.report.study import build_study_report

        st = build_study_report(args.run, args.out, log=log)
        if not args.quiet:
            for key, why in st.missing.items():
                print(f"poem report: not included: {key}: {why}", file=sys.stderr)
        print(st.index)
        return 0
    rep = build_report(
        args.run, args.out, render=not args.no_render, max_snapshots=args.max_snapshots, log=log
    )
    if not args.quiet:
        for key, why in rep.missing.items():
            print(f"poem report: not included: {key}: {why}", file=sys.stderr)
        for note in rep.notes:
            print(f"poem report: note: {note}", file=sys.stderr)
        for warning in rep.warnings:
            print(f"poem report: warning: {warning}", file=sys.stderr)
    print(rep.index)
    return 0


# ------------------------------------------------------------------------------ render
def cmd_render(args: argparse.Namespace) -> int:
    if args.genotype is not None:
        return _render_genotype(args)
    if args.image is not None or args.top:
        raise UserError(
            "--image and --top go with --genotype FILE (a still picture); "
            "a match video is written with --out"
        )
    if args.run is None:
        raise UserError(
            "give a run directory (poem render RUN --agents A B) or a "
            "genotype file (poem render --genotype FILE --image body.png)"
        )
    width = 480 if args.width is None else args.width
    height = 360 if args.height is None else args.height
    if width < 2 or height < 2:
        raise UserError(f"--width/--height must be >= 2, got {width}x{height}")
    if args.every < 1:
        raise UserError(f"--every must be >= 1, got {args.every}")
    out = None if args.out is None else Path(args.out)
    if out is not None and out.suffix.lower() not in (".mp4", ".gif"):
        raise UserError(f"--out {str(out)!r} must end in .mp4 or .gif")
    mp4 = out is None or out.suffix.lower() == ".mp4"
    if mp4 and (width % 2 or height % 2):
        raise UserError(f"MP4 (H.264) needs an even width and height, got {width}x{height}")
    if mp4:  # before the slow loading of the run: the MP4 writer is an optional extra
        from poem.viz.extras import missing_video_extra

        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError as exc:
            hint = missing_video_extra(exc)
            if hint is None:
                raise
            raise UserError(
                f"an MP4 video {hint}; a GIF needs no extra: --out "
                f"{(out or Path('match.mp4')).with_suffix('.gif')}"
            ) from None

    from poem.analysis.runs import load_run
    from poem.store.rundir import RunDir

    RunDir.open(args.run)  # names a missing run directory before the slow imports
    run = load_run(args.run)
    a, b = _pick_agents(run, args.agents)
    if out is None:
        out = run.path / "report" / f"match-{a}-vs-{b}-seed{args.seed}.mp4"
    from poem.sim.gl import RenderingUnavailable
    from poem.viz.extras import missing_video_extra
    from poem.viz.video import record_match, subpop_colours

    (rgba_a, name_a), (rgba_b, name_b) = subpop_colours(
        run.agent(a).subpop.value, run.agent(b).subpop.value
    )
    labels = (_label(run, a, name_a), _label(run, b, name_b))
    policy_a, policy_b = _policies(run, a, b, sample=args.sample, seed=args.seed)
    max_steps = int(run.config.sumo.max_steps)
    with (
        progress_bar(
            max_steps, f"poem render #{a} vs #{b}", args.quiet, unit="control steps", transient=True
        ) as advance,
        warnings.catch_warnings(),
    ):
        # the video writer starts ffmpeg (fork + exec at once): JAX's fork warning does not apply
        warnings.filterwarnings(
            "ignore", message=r"os\.fork\(\) was called", category=RuntimeWarning
        )
        try:
            rec = record_match(
                run.agent(a).genotype,
                run.agent(b).genotype,
                _counting(policy_a, lambda: advance(1)),
                policy_b,
                config=run.config.sumo,
                seed=args.seed,
                path=out,
                width=width,
                height=height,
                gif=args.gif,
                every=args.every,
                labels=labels,
                colours=(rgba_a, rgba_b),
            )
        except RenderingUnavailable as exc:
            raise UserError(str(exc)) from None
        except ImportError as exc:
            hint = missing_video_extra(exc)
            if hint is None:
                raise
            raise UserError(f"writing {out.name} {hint}") from None
    seconds = rec.n_steps * run.config.sumo.physics.control_dt
    print(
        f"{rec.text} after {rec.n_steps} steps ({seconds:.2f} s); outcome {rec.outcome} "
        f"({rec.reason}), returns a {rec.returns[0]:+.1f} / b {rec.returns[1]:+.1f}"
        + ("; sampled actions" if args.sample else "")
    )
    gif = ""
    if rec.gif_path is not None:
        gif = f" and {rec.gif_path} ({rec.gif_frames} frames at {rec.gif_fps:.3g} fps)"
    print(f"wrote {rec.path} ({rec.n_frames} frames at {rec.fps:.3g} fps){gif}")
    return 0


def _render_genotype(args: argparse.Namespace) -> int:
    if args.run is not None or args.agents is not None:
        raise UserError(
            "--genotype FILE pictures one genotype; do not combine it with "
            "a run directory or --agents"
        )
    from poem.genotype import load

    g = load(args.genotype)  # ValueError naming the file when missing or corrupt
    width = 640 if args.width is None else args.width
    height = 480 if args.height is None else args.height
    if width < 1 or height < 1:
        raise UserError(f"--width/--height must be >= 1, got {width}x{height}")
    image = Path(args.image) if args.image else Path(args.genotype).with_suffix(".png")
    if image.suffix.lower() != ".png":
        raise UserError(f"--image {str(image)!r} must end in .png")
    from poem.sim.body import PhysicsConfig, body_summary
    from poem.sim.gl import RenderingUnavailable
    from poem.viz.bodies import TOP_VIEW, BodyCamera, save_body_png

    physics = PhysicsConfig(mirror=args.mirror)
    try:
        save_body_png(
            g, image, width, height, camera=TOP_VIEW if args.top else BodyCamera(), physics=physics
        )
    except RenderingUnavailable as exc:
        raise UserError(str(exc)) from None
    s = body_summary(g, physics)
    print(
        f"wrote {image} ({width}x{height}): mass {s['mass']:.2f} kg, width {s['width']:.2f} m, "
        f"height {s['height']:.2f} m"
    )
    return 0


# ------------------------------------------------------------------------------ watch
def cmd_watch(args: argparse.Namespace) -> int:
    from poem.sim.gl import DisplayUnavailable, RenderingUnavailable, require_display
    from poem.store.rundir import RunDir

    RunDir.open(args.run)
    if args.matches < 1:
        raise UserError(f"--matches must be >= 1, got {args.matches}")
    if not args.realtime > 0:
        raise UserError(f"--realtime must be > 0, got {args.realtime}")
    try:
        require_display("poem watch (MuJoCo's interactive viewer)")
    except DisplayUnavailable as exc:
        raise UserError(
            f"{exc} For example: poem render {args.run}"
            + (f" --agents {args.agents[0]} {args.agents[1]}" if args.agents else "")
            + f" --seed {args.seed}"
            + (" --sample" if args.sample else "")
        ) from None
    from poem.analysis.runs import load_run
    from poem.viz.video import subpop_colours, watch_match

    run = load_run(args.run)
    a, b = _pick_agents(run, args.agents)
    policy_a, policy_b = _policies(run, a, b, sample=args.sample, seed=args.seed)
    (rgba_a, name_a), (rgba_b, name_b) = subpop_colours(
        run.agent(a).subpop.value, run.agent(b).subpop.value
    )
    print(
        f"side a: {_label(run, a, name_a)}; side b: {_label(run, b, name_b)}"
        + ("; sampled actions" if args.sample else "")
    )
    try:
        results = watch_match(
            run.agent(a).genotype,
            run.agent(b).genotype,
            policy_a,
            policy_b,
            config=run.config.sumo,
            seed=args.seed,
            realtime=args.realtime,
            n_matches=args.matches,
            colours=(rgba_a, rgba_b),
        )
    except (DisplayUnavailable, RenderingUnavailable) as exc:
        raise UserError(str(exc)) from None
    for k, (outcome, reason) in enumerate(results):
        print(f"match {k + 1} (seed {args.seed + k}): {outcome} ({reason})")
    return 0


# ------------------------------------------------------------------------------ standalone
def build_parser() -> argparse.ArgumentParser:
    """A parser of just these commands (``python -m poem.cli.viz``; tests)."""
    p = argparse.ArgumentParser(prog="poem", description="poem report / render / watch")
    add_subcommands(p.add_subparsers(dest="command", required=True))
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run one of these commands; errors exit 2 as in :func:`poem.cli.main`."""
    from poem.cli import run_command

    return run_command(build_parser().parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
