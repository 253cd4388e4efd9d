"""The analysis commands of ``poem``: evaluate, study, shapley, ablation (paper §3.1, §3.2).

:func:`poem.cli.build_parser` registers them with ``add_subcommands(sub)``. Each
command validates its input before any match is played — a missing run directory, a run
without a complete checkpoint, an unknown agent id or a missing ``shapley.json`` is reported
as ``poem <command>: error: …`` naming it, with exit status 2 (by ``poem.cli.main``).

=============================  ==========================================================
command                        writes
=============================  ==========================================================
``poem evaluate RUN``          ``RUN/evaluation.json`` (head-to-heads, transplant tests, Elo)
``poem study RUN1 RUN2 …``     ``study.json`` in the current directory or ``--out DIR``
``poem shapley RUN``           ``RUN/shapley.json`` (Shapley values of the body changes)
``poem ablation RUN``          ``RUN/ablation.json`` (Fig. 6b curves; needs shapley.json)
=============================  ==========================================================
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from poem.errors import UserError

METHODS: tuple[str, ...] = ("permutation", "antithetic", "kernel")
"""``poem.analysis.shapley.METHODS``, spelled out so that building the parser imports no
scipy/JAX (tested equal)."""
SCRIPTED: tuple[str, ...] = ("standing", "random", "charger")
"""``poem.sim.scripted.SCRIPTED``, spelled out for the same reason (tested equal)."""
POPULATION_MATCHES = 20
"""``poem.analysis.evaluate.DEFAULT_POPULATION_MATCHES``, spelled out likewise (tested equal)."""


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {value}")
    return value


def _unit_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {text!r}") from None
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {value}")
    return value


def _agent_id(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected an agent id (an integer), got {text!r}"
        ) from None
    return value


def _console():
    from rich.console import Console

    # Piped output gets wide lines rather than tables wrapped at rich's default 80 columns.
    return Console(stderr=False, highlight=False, width=None if sys.stdout.isatty() else 160)


def _pct(x: float) -> str:
    return f"{100 * x:.1f}%"


def _signed_pct(x: float) -> str:
    return f"{100 * x:+.1f}%"


def _reasons(d: dict[str, int]) -> str:
    return ", ".join(f"{k} {v}" for k, v in sorted(d.items(), key=lambda kv: -kv[1]))


# --------------------------------------------------------------------------------- evaluate
def _evaluate(args: argparse.Namespace) -> int:
    from rich.table import Table

    from poem.analysis.evaluate import EVALUATION_NAME, evaluate_run, write_json
    from poem.analysis.runs import load_run

    run = load_run(args.run)
    ev = evaluate_run(
        run,
        args.matches,
        seed=args.seed,
        deterministic=not args.sample,
        all_fixed=args.all_fixed,
        population_matches=args.population_matches,
        batch_size=args.batch,
        quiet=args.quiet,
    )
    data = ev.to_json()
    path = write_json(run.path / EVALUATION_NAME, data)
    c = _console()
    mode = "sampled" if args.sample else "mean"
    t = Table(
        title=f"poem evaluate {run.path} ({run.checkpoint.name}, {run.total_frames:,} "
        f"frames): {args.matches} matches per match-up, {mode} actions, "
        f"seed {args.seed}"
    )
    t.add_column("X")
    t.add_column("vs Y")
    for col in ("W", "D", "L", "win rate", "95% CI"):
        t.add_column(col, justify="right")
    t.add_column("ended by")
    rows = [
        ev.evolved_vs_fixed,
        ev.transplant_vs_fixed,
        *(h for h in ev.transplant_vs_all_fixed if h.y.agent_id != ev.top_body_fixed.id),
    ]
    for h in rows:
        t.add_row(
            h.x.label,
            h.y.label,
            str(h.wins),
            str(h.draws),
            str(h.losses),
            _pct(h.win_rate),
            f"[{_pct(h.ci_low)}, {_pct(h.ci_high)}]",
            _reasons(h.reasons),
        )
    p = ev.transplant_vs_population
    t.add_row(
        f"{len(p.controllers)} improving in the original body",
        f"{len(p.opponents)} fixed",
        str(p.wins),
        str(p.draws),
        str(p.losses),
        _pct(p.win_rate),
        f"[{_pct(p.ci_low)}, {_pct(p.ci_high)}]",
        _reasons(p.reasons),
    )
    c.print(t)
    c.print(
        f"transplant test (paper §3.1): the {len(p.controllers)} body-improving controllers "
        f"in the original body against the {len(p.opponents)} body-fixed agents, "
        f"{p.matches_per_pair} matches per pair: win rate {_pct(p.win_rate)} (draws ½; the "
        f"interval pools the matches); transplant top vs top (the top body-improving "
        f"controller in the original body against the top body-fixed agent): "
        f"{_pct(ev.transplant_vs_fixed.win_rate)}"
    )
    e = Table(title="final Elo ratings")
    for col in ("agent", "sub-population", "Elo", "generation", "frames", "body"):
        e.add_column(col, justify="left" if col in ("sub-population", "body") else "right")
    for a in data["elo"]:
        e.add_row(
            str(a["id"]),
            a["subpop"],
            f"{a['elo']:.0f}",
            str(a["generation"]),
            f"{a['frames']:,}",
            a["body"],
        )
    c.print(e)
    rel = data["body"]["relative"]
    com = data["body"]["evolved"]["centre_of_mass_height"]
    c.print(
        f"evolved body of #{ev.top_body_improving.id}: width {_signed_pct(rel['width'])}, "
        f"height {_signed_pct(rel['height'])}, mass {_signed_pct(rel['mass'])}, centre of "
        f"mass {com:.3f} m above the platform "
        f"({_signed_pct(rel['centre_of_mass_height'])}) vs the original body"
    )
    c.print(f"wrote {path}")
    return 0


# ------------------------------------------------------------------------------------ study
def _study(args: argparse.Namespace) -> int:
    from rich.table import Table

    from poem.analysis.evaluate import write_json
    from poem.analysis.stats import win_rate_text
    from poem.analysis.study import HEADLINE, STUDY_NAME, study

    out_dir = Path(args.out) if args.out else Path.cwd()
    if out_dir.exists() and not out_dir.is_dir():
        raise UserError(f"--out {str(out_dir)!r} exists and is not a directory")
    st = study(
        args.runs,
        args.matches,
        seed=args.seed,
        deterministic=not args.sample,
        population_matches=args.population_matches,
        batch_size=args.batch,
        quiet=args.quiet,
    )
    data = st.to_json()
    path = write_json(out_dir / STUDY_NAME, data)
    c = _console()
    t = Table(title=f"poem study: {data['n_runs']} runs, {args.matches} matches per match-up")
    body_cols = {
        "width": "width",
        "height": "height",
        "mass": "mass",
        "centre_of_mass_height": "CoM height",
    }
    for col in (
        "run",
        "top-Elo agent",
        "top improving",
        "top fixed",
        "Elo gap",
        "top vs top",
        "transplant vs population",
        "transplant top vs top",
        *body_cols.values(),
    ):
        t.add_column(col, justify="left" if col == "run" else "right")

    for r in data["runs"]:
        t.add_row(
            r["run"],
            "improving" if r["top_elo_is_body_improving"] else "fixed",
            f"#{r['top_body_improving']}",
            f"#{r['top_body_fixed']}",
            f"{r['elo_gap']:+.0f}",
            win_rate_text(r["evolved_vs_fixed"]),
            win_rate_text(r["transplant_vs_population"]),
            win_rate_text(r["transplant_vs_fixed"]),
            *(
                _signed_pct(r["body_relative"][k]) if k in r["body_relative"] else "–"
                for k in body_cols
            ),
        )
    c.print(t)
    c.print(f"the paper's headline statistics (§3.1) over {data['n_runs']} runs:")
    for n, key in enumerate(HEADLINE, 1):
        s = data[key]
        null = s.get("null_probability", 0.5)
        c.print(
            f"  {n}. {HEADLINE[key]}: {s['runs']}/{s['of']} runs ({_pct(s['fraction'])}), "
            f"one-sided binomial test against {_pct(null)}: p = {s['p_value']:.3g}"
        )
    s = data["transplant_beats_fixed"]
    c.print(
        f"  also: the top body-improving controller in the original body beats the top "
        f"body-fixed agent: {s['runs']}/{s['of']} runs ({_pct(s['fraction'])}), "
        f"p = {s['p_value']:.3g}"
    )
    b = data["body_change"]
    c.print(
        "mean evolved body vs the original: "
        + ", ".join(
            f"{body_cols[k]} {_signed_pct(b[k]['mean'])} (sd {100 * b[k]['std']:.1f}%)"
            for k in body_cols
            if k in b
        )
    )
    if data["top_body_spread"] is not None:
        c.print(
            f"spread of the runs' top bodies: {100 * data['top_body_spread']:.1f}% (mean over "
            "parameters of the standard deviation across runs of each one's change)"
        )
    _print_over_runs(c, data)
    for r in data["runs"]:
        for note in r.get("notes", ()):
            c.print(f"note: {r['run']}: {note}")
    c.print(f"wrote {path}")
    return 0


def _print_over_runs(c, data: dict[str, Any], top: int = 10) -> None:
    """The study's Shapley, ablation and body-spread summaries over runs."""
    from rich.table import Table

    from poem.analysis.stats import interval_text

    sh = data["shapley_over_runs"]
    if sh["n_runs"]:
        k = sh["top_k"]
        t = Table(
            title=f"Shapley values of the top evolved bodies over {sh['n_runs']} runs "
            f"(top {top} by mean; {'/'.join(map(str, sh['evaluations']))} coalitions × "
            f"{'/'.join(map(str, sh['episodes']))} matches per run)"
        )
        for col in (
            "parameter",
            "mean φ [95% CI over runs]",
            f"runs in top {k}",
            "φ > 0",
            "run CI ±",
        ):
            t.add_column(col, justify="left" if col == "parameter" else "right")
        for name in sh["ranking"][:top]:
            p = sh["parameters"][name]
            half = p["run_ci_halfwidth"]
            t.add_row(
                name,
                interval_text(p, "+.4f"),
                f"{p[f'top{k}_runs']}/{sh['n_runs']}",
                f"{p['positive_runs']}/{sh['n_runs']}",
                "–" if half is None else f"{half:.4f}",
            )
        c.print(t)
    else:
        c.print(
            "Shapley over runs: no run has a shapley.json of its latest top body (poem shapley RUN)"
        )
    ab = data["ablation_over_runs"]
    if ab["n_runs"]:
        c.print(f"ablation over {ab['n_runs']} runs, mean win rate over the 0…n changes:")
        for k, o in ab["orders"].items():
            c.print(f"  {k.replace('_', ' ')}: {interval_text(o['area'], '.3f')}")
        c.print(
            f"  descending Shapley first in {ab['descending_best_runs']}/{ab['n_runs']} runs; "
            + ", ".join(
                f"minus {k.replace('_', ' ')} {interval_text(d)}"
                for k, d in ab["descending_minus"].items()
            )
        )
    for what, d in (("Shapley", sh), ("ablation", ab)):
        if d.get("left_out"):
            c.print(
                f"note: {d['left_out']} run(s) left out of the {what} summary: their games "
                f"credit a draw otherwise than the first run's ({d['draw_value']})"
            )
    sp = data["body_spread"]
    if sp["n_runs"]:
        pts = sorted({0, len(sp["fraction"]) // 2, len(sp["fraction"]) - 1})
        c.print(
            f"spread of the body-improving bodies over training ({sp['n_runs']} runs; mean over "
            "parameters of the standard deviation across agents): "
            + ", ".join(
                f"{100 * sp['mean'][i]:.2f}% at {sp['fraction'][i]:.0%} of the budget "
                f"(runs {100 * sp['min'][i]:.2f}–{100 * sp['max'][i]:.2f}%)"
                for i in pts
            )
        )


# ---------------------------------------------------------------------------------- shapley
def _shapley(args: argparse.Namespace) -> int:
    from rich.table import Table

    from poem.analysis.body_game import SHAPLEY_NAME, BodyGame, shapley_analysis
    from poem.analysis.evaluate import write_json
    from poem.analysis.runs import load_run

    run = load_run(args.run)
    for flag, value in (("--agent", args.agent), ("--baseline", args.baseline)):
        if value is not None:
            try:
                run.agent(value)
            except ValueError as exc:
                raise UserError(f"{flag} {value}: {exc}") from None
    endpoint = args.endpoint_episodes
    if endpoint is not None and endpoint < args.episodes:
        raise UserError(f"--endpoint-episodes ({endpoint}) must be >= --episodes ({args.episodes})")
    c = _console()
    with BodyGame(
        run,
        args.agent,
        args.baseline,
        episodes=args.episodes,
        endpoint_episodes=endpoint,
        seed=args.seed,
        deterministic=not args.sample,
        batch_size=args.batch,
        cache=not args.no_cache,
        quiet=args.quiet,
        description="poem shapley: coalitions",
        draw_value=args.draw_value,
    ) as game:
        if not args.quiet:
            print(
                f"poem shapley: agent #{game.agent.id} vs baseline #{game.baseline.id}, "
                f"{game.n_changed} changed parameters of {game.n_players}, budget "
                f"{args.budget} coalitions × {args.episodes} matches "
                f"(≤ {2 * game.endpoint_episodes + (args.budget - 2) * args.episodes:,} "
                f"matches; cached coalitions are reused)",
                file=sys.stderr,
            )
        an = shapley_analysis(game, budget=args.budget, method=args.method, seed=args.seed)
        data = an.to_json()
    path = write_json(run.path / SHAPLEY_NAME, data)
    t = Table(
        title=f"poem shapley {run.path}: agent #{data['settings']['agent']} vs baseline "
        f"#{data['settings']['baseline']}, {args.method}, {data['evaluations']} "
        f"coalitions × {args.episodes} matches"
    )
    for col in ("rank", "parameter", "Shapley value", "± stderr", "95% CI", "rel. change"):
        t.add_column(col, justify="left" if col == "parameter" else "right")
    order = sorted(range(len(an.names)), key=lambda i: -an.values[i])
    changed = set(an.players)
    for rank, i in enumerate(order, 1):
        se = an.stderr[i]
        if an.names[i] not in changed:
            t.add_row(str(rank), an.names[i], f"{an.values[i]:+.4f}", "—", "—", "unchanged")
            continue
        t.add_row(
            str(rank),
            an.names[i],
            f"{an.values[i]:+.4f}",
            "inf" if not math.isfinite(se) else f"{se:.4f}",
            f"[{an.ci_low[i]:+.3f}, {an.ci_high[i]:+.3f}]",
            _signed_pct(float(an.relative_change[i])),
        )
    c.print(t)
    c.print(f"v(S) = {data['game_value']}")
    c.print(
        f"v(∅) = {data['v_empty']:.3f}, v(N) = {data['v_full']:.3f} "
        f"({data['endpoint_episodes']} matches each); Σφ = "
        f"{sum(an.values):+.3f}; {data['matches_simulated']:,} matches simulated, "
        f"{data['matches_cached']:,} reused (cached or repeated coalitions); unchanged "
        f"parameters get 0"
    )
    if an.result.n_samples < 10:
        c.print(
            f"note: only {an.result.n_samples} samples ({args.method}): standard errors "
            f"from so few samples are unreliable (may be 0); raise --budget"
        )
    c.print(f"wrote {path}")
    return 0


# --------------------------------------------------------------------------------- ablation
def _ablation(args: argparse.Namespace) -> int:
    import numpy as np
    from rich.table import Table

    from poem.analysis.ablation import ABLATION_NAME, ORDERS, AblationResult, ablation_curves
    from poem.analysis.body_game import ABLATION_STREAM, SHAPLEY_NAME, BodyGame, ShapleyAnalysis
    from poem.analysis.evaluate import read_json, write_json
    from poem.analysis.runs import load_run

    run = load_run(args.run)
    sh_path = run.path / SHAPLEY_NAME
    if not sh_path.is_file():
        raise UserError(
            f"{str(sh_path)!r} does not exist: the ablation orders parameters by "
            f"their Shapley values; run `poem shapley {args.run}` first"
        )
    sh = ShapleyAnalysis.from_json(read_json(sh_path, "Shapley file"), source=str(sh_path))
    names = list(sh.names)
    agent, baseline = int(sh.settings["agent"]), int(sh.settings["baseline"])
    deterministic = bool(sh.settings.get("deterministic", True))
    draw_value = sh.draw_value  # (files written before it was recorded counted draws as ½)
    if sh.checkpoint != run.checkpoint.name:
        raise UserError(
            f"{str(sh_path)!r} was computed at checkpoint {sh.checkpoint!r} "
            f"but the run's latest is {run.checkpoint.name!r}: rerun poem shapley"
        )
    # other matches than the Shapley game's (ABLATION_STREAM): the curves test its ranking
    with BodyGame(
        run,
        agent,
        baseline,
        episodes=args.matches,
        endpoint_episodes=args.matches,
        seed=args.seed,
        stream=ABLATION_STREAM,
        deterministic=deterministic,
        batch_size=args.batch,
        draw_value=draw_value,
        quiet=args.quiet,
        description="poem ablation: body variants",
    ) as game:
        if names != list(game.names):
            raise UserError(f"{str(sh_path)!r} names other parameters than agent {agent}'s body")
        curves = ablation_curves(game, np.nan_to_num(sh.values, nan=0.0))
    result = AblationResult(
        run=str(run.path),
        checkpoint=run.checkpoint.name,
        settings={
            "matches": args.matches,
            "seed": args.seed,
            "seed_stream": ABLATION_STREAM,
            "agent": agent,
            "baseline": baseline,
            "deterministic": deterministic,
            "draw_value": draw_value,
        },
        names=tuple(names),
        curves=curves,
    )
    path = write_json(run.path / ABLATION_NAME, result.to_json())
    what = "share of wins" if draw_value == 0 else f"win rate, a draw {draw_value:g}"
    t = Table(
        title=f"poem ablation {run.path}: agent #{agent} vs baseline #{baseline}, "
        f"{args.matches} matches per body variant ({what}, 95% CI)"
    )
    t.add_column("changes", justify="right")
    for k in ORDERS:
        t.add_column(k.replace("_", " "), justify="right")
    for n in range(len(names) + 1):
        t.add_row(
            str(n),
            *(
                f"{_pct(curves[k].win_rate[n])} [{_pct(curves[k].ci_low[n])}, "
                f"{_pct(curves[k].ci_high[n])}]"
                for k in ORDERS
            ),
        )
    _console().print(t)
    _console().print(f"wrote {path}")
    return 0


# --------------------------------------------------------------------------------- parser
# --------------------------------------------------------------------------------- scripted
def _scripted(args: argparse.Namespace) -> int:
    from rich.table import Table

    from poem.analysis.evaluate import progress_bar, write_json
    from poem.analysis.runs import load_run
    from poem.analysis.vs_scripted import scripted_kinds, vs_clone, vs_scripted

    run = load_run(args.run)
    args.kinds = list(scripted_kinds(run.config.sumo, args.kinds))
    ids = args.agents if args.agents else [a.id for a in run.population]
    for i in ids:
        run.agent(i)
    if args.clones:
        run.with_clones()  # a run without frozen clones fails here, before any match
    policies = [("agents", run.policy)] + ([("clones", run.anchor)] if args.clones else [])
    total = len(policies) * len(ids) * len(args.kinds) * args.matches
    total += len(ids) * args.matches if args.clones else 0
    rates: dict[str, dict[int, dict[str, Any]]] = {}
    with progress_bar(total, "poem scripted", quiet=args.quiet) as advance:
        for name, policy in policies:
            assert policy is not None
            rates[name] = vs_scripted(
                policy,
                ids,
                run.config.sumo,
                kinds=args.kinds,
                n_matches=args.matches,
                seed=args.seed,
                bodies={i: run.agent(i).genotype for i in ids},
                deterministic=not args.sample,
                batch_size=args.batch,
                nthread=run.config.run.physics_threads,
                progress=advance,
            )
        if args.clones:
            head = vs_clone(
                run,
                ids,
                n_matches=args.matches,
                seed=args.seed,
                deterministic=not args.sample,
                batch_size=args.batch,
                progress=advance,
            )
    data: dict[str, Any] = {
        "checkpoint": run.checkpoint.name,
        "total_frames": run.total_frames,
        "matches": args.matches,
        "seed": args.seed,
        "sampled": bool(args.sample),
        **{name: {str(a): r for a, r in per.items()} for name, per in rates.items()},
    }
    if args.clones:
        data["vs_clone"] = {str(a): r for a, r in head.items()}
    path = write_json(run.path / "scripted.json", data)
    t = Table(
        title=f"poem scripted {run.path} ({run.checkpoint.name}): {args.matches} matches "
        f"per opponent, each agent on side a in its own body"
    )
    t.add_column("agent")
    t.add_column("sub-population")
    for k in args.kinds:
        t.add_column(f"vs {k} W/D/L", justify="right")
    if args.clones:
        for k in args.kinds:
            t.add_column(f"clone vs {k} W/D/L", justify="right")
        t.add_column("vs own clone W/D/L", justify="right")

    def wdl(r: dict[str, Any]) -> str:
        return f"{_pct(r['win'])} / {_pct(r['draw'])} / {_pct(r['loss'])}"

    for a in ids:
        cells = [wdl(rates["agents"][a][k]) for k in args.kinds]
        if args.clones:
            cells += [wdl(rates["clones"][a][k]) for k in args.kinds] + [wdl(head[a])]
        t.add_row(str(a), run.agent(a).subpop.value, *cells)
    c = _console()
    c.print(t)
    c.print(f"wrote {path}")
    return 0


def add_subcommands(sub: argparse._SubParsersAction) -> None:
    """Register ``evaluate``, ``study``, ``shapley`` and ``ablation`` on ``sub``."""

    def common(p: argparse.ArgumentParser, matches_default: int | None) -> None:
        if matches_default is not None:
            p.add_argument(
                "--matches",
                type=_positive_int,
                default=matches_default,
                help=f"matches per match-up (default {matches_default})",
            )
        p.add_argument("--seed", type=int, default=0, help="root of the episode seeds (default 0)")
        p.add_argument(
            "--sample",
            action="store_true",
            help="sample actions from the policies (default: deterministic means)",
        )
        p.add_argument(
            "--batch",
            type=_positive_int,
            default=64,
            help="concurrent matches per MatchBatch (default 64)",
        )
        p.add_argument("--quiet", action="store_true", help="no progress bar")

    def population(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "--population-matches",
            type=_positive_int,
            default=POPULATION_MATCHES,
            help="matches per (body-improving controller in the original body, "
            "body-fixed agent) pair of the population transplant test "
            f"(default {POPULATION_MATCHES})",
        )

    e = sub.add_parser("evaluate", help="head-to-head and transplant evaluation of a run (§3.1)")
    e.add_argument("run", metavar="RUN", help="run directory")
    common(e, 200)
    e.add_argument(
        "--all-fixed",
        action="store_true",
        help="also play the top transplanted controller against every body-fixed agent",
    )
    population(e)
    e.set_defaults(func=_evaluate)

    sc = sub.add_parser(
        "scripted", help="a run's agents against the scripted opponents (standing, random, charger)"
    )
    sc.add_argument("run", metavar="RUN", help="run directory")
    common(sc, 20)
    sc.add_argument(
        "--agents", type=_agent_id, nargs="+", default=None, help="agent ids (default: every agent)"
    )
    sc.add_argument(
        "--kinds",
        nargs="+",
        default=None,
        choices=list(SCRIPTED),
        help="scripted opponents (default: all that can drive the run's body; the charger "
        "drives the ant only)",
    )
    sc.add_argument(
        "--clones",
        action="store_true",
        help="a teacher run: also its frozen clones against the scripted opponents, and every "
        "agent against its own clone head to head (--matches matches, half on each side)",
    )
    sc.set_defaults(func=_scripted)

    s = sub.add_parser("study", help="statistics over k runs: fractions, binomial tests (§3.1)")
    s.add_argument("runs", metavar="RUN", nargs="+", help="run directories")
    common(s, 200)
    s.add_argument("--out", metavar="DIR", help="directory of study.json (default: current)")
    population(s)
    s.set_defaults(func=_study)

    h = sub.add_parser("shapley", help="Shapley values of the evolved body changes (§3.2)")
    h.add_argument("run", metavar="RUN", help="run directory")
    h.add_argument(
        "--agent",
        type=_agent_id,
        default=None,
        help="evolved agent (default: top-Elo body-improving)",
    )
    h.add_argument(
        "--baseline",
        type=_agent_id,
        default=None,
        help="baseline agent, in its own body (default: top-Elo body-fixed)",
    )
    h.add_argument(
        "--episodes",
        type=_positive_int,
        default=64,
        help="matches per coalition, m (default 64; the paper: 1000)",
    )
    h.add_argument(
        "--endpoint-episodes",
        type=_positive_int,
        default=None,
        help="matches for v(∅) and v(N) (default 4·episodes)",
    )
    h.add_argument(
        "--budget",
        type=_positive_int,
        default=1000,
        help="most coalition evaluations, v(∅) and v(N) included (default 1000)",
    )
    h.add_argument(
        "--method",
        choices=METHODS,
        default="antithetic",
        help="Shapley estimator (default antithetic; the paper: permutation)",
    )
    h.add_argument(
        "--no-cache", action="store_true", help="neither read nor write the run's coalition cache"
    )
    h.add_argument(
        "--draw-value",
        type=_unit_float,
        default=0.0,
        help="credit of a draw in v(S) (default 0: the paper's share of matches "
        "won; 0.5: half a win)",
    )
    common(h, None)
    h.set_defaults(func=_shapley)

    a = sub.add_parser(
        "ablation",
        help="win rate as evolved changes are applied in order (Fig. 6b; needs shapley.json)",
    )
    a.add_argument("run", metavar="RUN", help="run directory")
    common(a, 200)
    a.set_defaults(func=_ablation)
