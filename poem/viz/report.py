"""The HTML report of a run (``poem report RUN``): every figure of a run in one page.

:func:`build_report` reads only the run directory — ``config.yaml``, ``league.sqlite`` (through
:class:`poem.store.LeagueLog`, read-only, so it works while a run is training), checkpoint
manifests, and the analysis results ``shapley.json``, ``ablation.json`` and ``evaluation.json``
where they exist — and writes ``RUN/report/index.html`` with one PNG per figure beside it. The
page is self-contained: inline CSS, no scripts, images by relative path; copy the ``report/``
folder anywhere and it still displays. Nothing is loaded from the network.

Figures (file names in ``RUN/report/``):

=========================  ================================================================
``elo.png``                Elo of every agent over training, by sub-population (paper Fig. 5a)
``elo_histogram.png``      final Elo per sub-population (Fig. 5b)
``body_parameters.png``    body parameters of the body-improving population over training,
                           relative to the body-fixed values (Fig. 5c)
``body_change.png``        the top evolved body's change per parameter (Fig. 2d)
``body_fixed.png``         picture of the body-fixed ant (Fig. 2a)
``initial_bodies.png``     the initial body-improving bodies, first snapshot (Fig. 4 / 7)
``compare_bodies.png``     the top evolved body beside the original (Fig. 2a vs 2d)
``evaluation.png``         win/draw/loss of the evaluation match-ups (§3.1; evaluation.json)
``shapley.png``            Shapley values with 95% error bars (Fig. 6a; shapley.json)
``ablation.png``           ablation curves with confidence bands (Fig. 6b; ablation.json)
``hparams.png``            the realised learner hyperparameters over training per
                           sub-population (median and 10–90% band of the snapshots)
``throughput.png``         frames/s over training and where the time went (``time/*``)
``metrics.png``            learner and reward metrics over training
=========================  ================================================================

Where a figure cannot be made the page says which and why (no body-improving agents, no
``shapley.json`` yet, no OpenGL backend for the body pictures: :class:`RenderingUnavailable`
leaves every non-rendered figure in place; a module of the optional ``video`` extra missing:
"needs pip install 'poem[video]'"). Figures of a previous report that were not made this time
are deleted, so the folder never shows stale results. An analysis file computed on another
checkpoint than the run's latest is shown with a note naming both checkpoints
(:attr:`Report.warnings`).

Training time on the x axes is in training steps per agent, as in the paper: the environment
frames of the whole population divided by its number of agents (``league.n_body_fixed +
league.n_body_improving`` of the run's config); the axis label says so.

"Top" agents are those with the highest final Elo of their sub-population in the latest
population snapshot of the league log (ties: the lowest id), the same choice as
:meth:`poem.analysis.runs.RunAgents.top`. The body-parameter figure uses at most
``max_snapshots`` population snapshots, evenly spaced and always including the first and last
(a long run logs thousands); the grid of initial bodies shows at most ``max_grid`` bodies.

Analysis files — the keys read (anything else is ignored; a file whose keys do not fit is
reported as unreadable, not fatal):

``evaluation.json`` (``poem evaluate``, :data:`poem.analysis.evaluate.EVALUATION_KEYS`)
    ``evolved_vs_fixed``, ``transplant_vs_fixed``: head-to-heads, each with ``x.label``,
    ``y.label``, ``wins``, ``draws``, ``losses``, ``n_matches``, ``win_rate``, ``ci_low``,
    ``ci_high``, ``mean_length``, ``reasons``; ``transplant_vs_all_fixed``: a list of them;
    ``transplant_vs_population``: ``controllers``, ``opponents`` (id lists),
    ``matches_per_pair`` and the pooled ``wins``, ``draws``, ``losses``, ``win_rate``,
    ``ci_low``, ``ci_high``;
    ``settings`` (a flat mapping), ``total_frames``, ``checkpoint``; ``body``: ``original`` and
    ``evolved`` (``width``, ``height``, ``mass``, optional ``centre_of_mass_height``) and
    ``relative`` (their fractional changes).
``shapley.json`` (``poem shapley``, :data:`poem.analysis.body_game.SHAPLEY_KEYS`)
    ``names``: P parameter names; ``values``: P Shapley values; ``stderr``: P standard errors
    (``null`` entries — an infinite stderr — give no bar); ``ci_low``/``ci_high``: P-long 95%
    intervals, drawn as the error bars and printed in the table (where missing or ``null``:
    ±1.96·stderr); ``players``: the changed parameters (the others are drawn greyed out as
    "unchanged"; without it, parameters whose ``relative_change`` is 0); ``checkpoint``; optional
    scalars ``evaluations`` (or ``n_evaluations``), ``n_samples``, ``v_empty``/``v_full`` (or
    ``value_empty``/``value_full``), ``noise_std``, and ``settings.method``, ``settings.agent``,
    ``settings.baseline``, ``settings.episodes``. Also accepted: these keys nested under
    ``"shapley"`` or ``"result"``; ``values`` as a ``{name: value}`` mapping (then ``stderr``
    too); or ``parameters`` as a list of ``{"name", "value", "stderr"}`` objects.
``ablation.json`` (``poem ablation``, :data:`poem.analysis.ablation.ABLATION_KEYS`)
    ``curves``: ``{order name: curve}`` (or a list of curves with a ``label``); each curve has
    ``win_rate`` (K values), ``ci_low``/``ci_high`` (or ``lo``/``hi``; default: the win rate
    itself), optionally ``n_changes`` (or ``n``/``x``; default 0..K−1) and ``order``
    (parameter names in the order applied). The orders of :mod:`poem.analysis.ablation` get
    readable labels (:data:`ABLATION_LABELS`). Optional ``settings.agent``,
    ``settings.baseline``, ``settings.matches`` (in the caption), ``settings.draw_value`` (the
    credit of a draw, in the y label; else inferred from a curve's ``wins``/``draws``/``losses``),
    ``checkpoint``, ``reference`` (a win rate drawn as a dashed line) and ``reference_label``.
"""

from __future__ import annotations

import datetime as _dt
import html
import json
import math
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import EngFormatter

from poem.atomic import write_text_atomic
from poem.errors import UserError
from poem.sim.gl import RenderingUnavailable
from poem.viz import plots
from poem.viz.extras import missing_video_extra

REPORT_INDEX = "index.html"

FIGURE_FILES: dict[str, str] = {
    "elo": "elo.png",
    "elo_histogram": "elo_histogram.png",
    "body_parameters": "body_parameters.png",
    "body_change": "body_change.png",
    "body_fixed": "body_fixed.png",
    "initial_bodies": "initial_bodies.png",
    "compare_bodies": "compare_bodies.png",
    "evaluation": "evaluation.png",
    "shapley": "shapley.png",
    "ablation": "ablation.png",
    "hparams": "hparams.png",
    "throughput": "throughput.png",
    "metrics": "metrics.png",
}
"""Figure key → PNG file name in ``RUN/report/``."""

RENDERED = ("body_fixed", "initial_bodies", "compare_bodies")
"""Figures that need offscreen OpenGL (MuJoCo's renderer)."""

ANALYSIS_FILES = ("evaluation.json", "shapley.json", "ablation.json")

ABLATION_LABELS = {
    "shapley_descending": "Shapley value, highest first",
    "shapley_ascending": "Shapley value, lowest first",
    "magnitude": "largest change first",
}
"""Legend labels of the orders of :mod:`poem.analysis.ablation`."""

Log = Callable[[str], None]


@dataclass(frozen=True)
class Report:
    """What :func:`build_report` wrote."""

    index: Path
    """The HTML page (``RUN/report/index.html``)."""
    figures: dict[str, Path]
    """Figure key (:data:`FIGURE_FILES`) → PNG written."""
    missing: dict[str, str]
    """Figure key → why it was not made."""
    notes: tuple[str, ...] = ()
    """Other problems met (unreadable files, ...), also shown on the page."""
    warnings: tuple[str, ...] = ()
    """Results shown with a caveat (an analysis file of an older checkpoint), also on the
    page, beside them."""


# ------------------------------------------------------------------------------ run data
@dataclass
class _RunData:
    path: Path
    config: Mapping[str, Any]
    config_text: str
    physics: Any
    population: Any  # Population | None: the latest snapshot
    initial: Any  # Population | None: the first snapshot
    snapshot_frames: np.ndarray
    ratings: Any  # RatingsHistory
    events: list
    match_reasons: dict[str, int]
    match_pairs: list[tuple[int, int, int, int]]  # (agent_a, agent_b, outcome, count)
    metric_names: list[str]
    metrics: dict[str, Any]
    league: Any
    checkpoints: list[Path]
    checkpoint_meta: dict[str, Any]
    notes: list[str] = field(default_factory=list)

    def subpop(self) -> dict[int, str]:
        if self.population is None:
            return {}
        return {int(a.id): str(a.subpop.value) for a in self.population}

    def agents(self, subpop: str) -> list:
        if self.population is None:
            return []
        return list(self.population.by_subpop(subpop))

    def top(self, subpop: str):
        members = self.agents(subpop)
        if not members:
            return None
        return max(members, key=lambda a: (a.rating, -a.id))

    def n_agents(self) -> int | None:
        """Agents in the population: the config's sub-population sizes (else the snapshot's)."""
        league = self.config.get("league") if isinstance(self.config, Mapping) else None
        if isinstance(league, Mapping):
            try:
                n = int(league["n_body_fixed"]) + int(league["n_body_improving"])
            except (KeyError, TypeError, ValueError):
                n = 0
            if n > 0:
                return n
        if self.population is not None and len(self.population) > 0:
            return len(self.population)
        return None

    def latest_checkpoint(self) -> str | None:
        return self.checkpoints[-1].name if self.checkpoints else None

    def original(self):
        """The body-fixed (reference) genotype of the run's bodies."""
        if self.population is None or len(self.population) == 0:
            return None
        g = self.population[0].genotype
        return g.from_vector(g.reference)


def _load(path: Path) -> _RunData:
    from poem.store.checkpoint import list_checkpoints, read_manifest
    from poem.store.league import LeagueLog
    from poem.store.rundir import RunDir

    rd = RunDir.open(path)
    if not rd.league_path.is_file():
        raise UserError(
            f"{str(rd.league_path)!r} is missing: run {str(rd.path)!r} has no league log yet"
        )
    notes: list[str] = []
    physics = _physics(rd, notes)
    league = LeagueLog(rd.league_path, readonly=True)
    snaps = league.snapshot_frames()
    population = league.agents_at() if snaps.size else None
    initial = league.agents_at(int(snaps[0])) if snaps.size else None
    names = league.metric_names()
    checkpoints = list_checkpoints(rd.checkpoints_dir)
    meta: dict[str, Any] = {}
    if checkpoints:
        try:
            meta = dict(read_manifest(checkpoints[-1]).get("meta") or {})
        except ValueError as exc:
            notes.append(f"latest checkpoint manifest unreadable: {exc}")
    return _RunData(
        path=rd.path,
        config=rd.config,
        config_text=rd.config_path.read_text(encoding="utf-8"),
        physics=physics,
        population=population,
        initial=initial,
        snapshot_frames=snaps,
        ratings=league.ratings_history(),
        events=league.events(),
        match_reasons=dict(_sql(league, "SELECT reason, COUNT(*) FROM matches GROUP BY reason")),
        match_pairs=_sql(
            league,
            "SELECT agent_a, agent_b, outcome, COUNT(*) FROM matches "
            "GROUP BY agent_a, agent_b, outcome",
        ),
        metric_names=names,
        metrics={n: league.metrics(n) for n in names},
        league=league,
        checkpoints=checkpoints,
        checkpoint_meta=meta,
        notes=notes,
    )


def _sql(league, query: str) -> list:
    """Aggregates straight from SQLite (a long run logs millions of matches: never load them)."""
    return [tuple(r) for r in league.connection.execute(query).fetchall()]


def _physics(rd, notes: list[str]):
    """The physical constants the run's bodies were trained with (body pictures and masses use
    them): the latest checkpoint's config, as the analysis commands resolve it."""
    from poem.sim.body import MIRROR_MODES, PhysicsConfig

    try:
        import warnings

        from poem import experiment
        from poem.analysis.runs import RunConfigWarning, trained_config
        from poem.store.checkpoint import latest_checkpoint

        ckpt = latest_checkpoint(rd.checkpoints_dir)
        if ckpt is None:
            return experiment.from_dict(dict(rd.config)).sumo.physics
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", RunConfigWarning)
            physics = trained_config(rd, ckpt).sumo.physics
        notes.extend(str(w.message) for w in caught if issubclass(w.category, RunConfigWarning))
        return physics
    except Exception as exc:  # an older or hand-edited config: pictures still work
        raw = (rd.config.get("sumo") or {}).get("physics") or {}
        mirror = raw.get("mirror", "edge") if isinstance(raw, dict) else "edge"
        mirror = mirror if mirror in MIRROR_MODES else "subtree"
        notes.append(
            f"config.yaml could not be resolved ({exc}); body pictures and masses use "
            f"the default physical constants (mirror: {mirror})"
        )
        return PhysicsConfig(mirror=mirror)


# ------------------------------------------------------------------------------ the builder
class _Builder:
    def __init__(
        self,
        data: _RunData,
        out: Path,
        log: Log,
        *,
        render: bool,
        max_snapshots: int,
        max_grid: int,
        dpi: int,
    ):
        self.d = data
        self.out = out
        self.log = log
        self.render = render
        self.max_snapshots = max_snapshots
        self.max_grid = max_grid
        self.dpi = dpi
        self.figures: dict[str, Path] = {}
        self.missing: dict[str, str] = {}
        self.captions: dict[str, str] = {}
        self.render_error: str | None = None if render else "body pictures were switched off"
        self.n_agents = data.n_agents()
        self.steps_label = plots.steps_label(self.n_agents)
        self.stale: dict[str, str] = {}  # analysis file → note (another checkpoint)

    # -- helpers
    def per_agent(self, total_frames: np.ndarray) -> np.ndarray:
        """The population's environment frames → training steps per agent (the x axes)."""
        t = np.asarray(total_frames, dtype=np.float64)
        return t / self.n_agents if self.n_agents else t

    def save(self, key: str, fig: Figure, caption: str) -> None:
        path = plots.save_figure(fig, self.out / FIGURE_FILES[key], dpi=self.dpi)
        self.figures[key] = path
        self.captions[key] = caption
        self.log(f"poem report: wrote {path}")

    def no_improving(self) -> str:
        return (
            "no population snapshot logged yet"
            if self.d.population is None
            else "the run has no body-improving agents"
        )

    def skip(self, key: str, why: str) -> None:
        self.missing[key] = why

    def attempt(self, key: str, make: Callable[[], None]) -> None:
        """Run one figure's maker; rendering failures, a missing optional extra and unreadable
        inputs become 'missing'."""
        if key in RENDERED and self.render_error is not None:
            self.skip(key, self.render_error)
            return
        try:
            make()
        except ImportError as exc:
            hint = missing_video_extra(exc)
            if hint is None:
                raise
            self.skip(key, hint)
        except RenderingUnavailable as exc:
            self.render_error = f"rendering unavailable: {exc}"
            self.skip(key, self.render_error)
        except (ValueError, KeyError, TypeError, IndexError) as exc:
            if key in ("evaluation", "shapley", "ablation"):
                self.skip(key, f"{key}.json could not be read: {type(exc).__name__}: {exc}")
            else:
                raise

    # -- Fig. 5a / 5b
    def elo_curves(self) -> tuple[dict[str, tuple[np.ndarray, np.ndarray]], dict[str, str]]:
        h = self.d.ratings
        sub = self.d.subpop()
        frames: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        subpop: dict[str, str] = {}
        for k, agent in enumerate(h.agent_ids.tolist()):
            if int(agent) not in sub:
                continue
            y = h.ratings[:, k]
            ok = np.isfinite(y)
            if not ok.any():
                continue
            name = f"#{int(agent)}"
            frames[name] = (self.per_agent(h.total_frames[ok]), y[ok])
            subpop[name] = sub[int(agent)]
        return frames, subpop

    def fig_elo(self) -> None:
        frames, subpop = self.elo_curves()
        if not frames:
            self.skip("elo", "no Elo ratings logged yet")
            self.skip("elo_histogram", "no Elo ratings logged yet")
            return
        n = {g: sum(1 for v in subpop.values() if v == g) for g in plots.SUBPOPULATIONS}
        self.save(
            "elo",
            plots.plot_elo(frames, subpop, xlabel=self.steps_label),
            f"Elo of every agent after each logged rating ({n['body_fixed']} body-fixed, "
            f"{n['body_improving']} body-improving agents); bold: sub-population means "
            "(paper Fig. 5a).",
        )
        final = {a: float(y[-1]) for a, (_, y) in frames.items()}
        bins = int(np.clip(len(final) // 2, 5, 20))
        self.save(
            "elo_histogram",
            plots.plot_elo_histogram(final, subpop, bins=bins),
            "Final Elo ratings per sub-population; dashed: the best agent of each (paper Fig. 5b).",
        )

    # -- Fig. 5c / 2d
    def fig_body_parameters(self) -> None:
        from poem.genotype import relative_change

        snaps = self.d.snapshot_frames
        improving = self.d.agents("body_improving")
        if not improving or snaps.size == 0:
            why = (
                "the run has no body-improving agents"
                if snaps.size
                else "no population snapshots logged yet"
            )
            self.skip("body_parameters", why)
            return
        idx = _even_indices(snaps.size, self.max_snapshots)
        chosen = snaps[idx]
        ids = sorted(a.id for a in improving)
        names = improving[0].genotype.parameter_names
        rel = np.full((chosen.size, len(ids), len(names)), np.nan)
        col = {a: j for j, a in enumerate(ids)}
        for t, f in enumerate(chosen.tolist()):
            for a in self.d.league.agents_at(int(f)).by_subpop("body_improving"):
                if a.id in col:
                    rel[t, col[a.id]] = relative_change(a.genotype)
        cap = float(improving[0].genotype.cap)
        sub = "" if chosen.size == snaps.size else f" ({chosen.size} of {snaps.size} snapshots)"
        self.save(
            "body_parameters",
            plots.plot_body_parameters(
                self.per_agent(chosen), rel, names, cap=cap, xlabel=self.steps_label
            ),
            f"Body parameters of the {len(ids)} body-improving agents over training, "
            f"relative to the body-fixed values: mean and 10–90% band{sub}; dashed: the "
            f"±{100 * cap:.0f}% bounds (paper Fig. 5c).",
        )

    def fig_body_change(self) -> None:
        from poem.genotype import relative_change

        top = self.d.top("body_improving")
        if top is None:
            self.skip("body_change", self.no_improving())
            return
        g = top.genotype
        self.save(
            "body_change",
            plots.plot_body_change(
                relative_change(g),
                g.parameter_names,
                cap=float(g.cap),
                title=f"Top evolved body (agent #{top.id}): change per parameter",
            ),
            f"Change of each body parameter of the top body-improving agent #{top.id} "
            f"(Elo {top.rating:.0f}, generation {top.generation}) relative to the "
            "body-fixed ant (paper Fig. 2d).",
        )

    # -- pictures
    def fig_body_fixed(self) -> None:
        from poem.viz.bodies import render_body, save_png

        original = self.d.original()
        if original is None:
            self.skip("body_fixed", "no population snapshot logged yet")
            return
        path = save_png(
            render_body(original, 640, 480, physics=self.d.physics),
            self.out / FIGURE_FILES["body_fixed"],
        )
        self.figures["body_fixed"] = path
        s = _summary(original, self.d.physics)
        self.captions["body_fixed"] = (
            f"The body-fixed ant (paper Fig. 2a): mass {s['mass']:.2f} kg, width "
            f"{s['width']:.2f} m, height {s['height']:.2f} m, centre of mass "
            f"{s['centre_of_mass_height']:.3f} m above the platform; floor squares are 0.25 m."
        )
        self.log(f"poem report: wrote {path}")

    def fig_initial_bodies(self) -> None:
        from poem.viz.bodies import body_grid

        init = self.d.initial
        agents = [] if init is None else list(init.by_subpop("body_improving"))
        if not agents:
            self.skip(
                "initial_bodies",
                "the run has no body-improving agents"
                if init is not None
                else "no population snapshot logged yet",
            )
            return
        shown = agents[: self.max_grid]
        more = "" if len(shown) == len(agents) else f" (first {len(shown)} of {len(agents)})"
        fig = body_grid(
            [a.genotype for a in shown],
            [f"agent #{a.id}" for a in shown],
            ncols=min(4, len(shown)),
            physics=self.d.physics,
            suptitle="Initial body-improving bodies",
        )
        frame0 = int(self.d.snapshot_frames[0])
        self.save(
            "initial_bodies",
            fig,
            f"The body-improving agents' bodies at the first snapshot (population frame "
            f"{frame0:,}, {float(self.per_agent(np.asarray(frame0))):,.0f} steps per agent)"
            f"{more}, sampled within the ±10% bounds (paper Fig. 4 / 7); same camera for "
            "all, so sizes compare.",
        )

    def fig_compare(self) -> None:
        from poem.viz.bodies import compare_bodies

        top = self.d.top("body_improving")
        original = self.d.original()
        if top is None or original is None:
            self.skip("compare_bodies", self.no_improving())
            return
        fig = compare_bodies(
            original,
            top.genotype,
            ("original (body-fixed)", f"top evolved: agent #{top.id}"),
            physics=self.d.physics,
        )
        self.save(
            "compare_bodies",
            fig,
            f"The top body-improving agent #{top.id}'s body beside the original, same "
            "camera; captions give mass, width, height and the centre of mass's height "
            "above the platform in the rest pose, and their change (paper Fig. 2; the "
            'paper\'s evolved ant has "a lower center of gravity").',
        )

    # -- analysis files
    def fig_evaluation(self, ev: Mapping[str, Any] | None) -> None:
        if ev is None:
            self.skip(
                "evaluation", "no evaluation.json in the run directory (run `poem evaluate RUN`)"
            )
            return
        rows = _head_to_heads(ev)
        if not rows:
            self.skip("evaluation", "evaluation.json holds no head-to-head results")
            return
        from poem.analysis.stats import wilson_interval

        results = {
            r["label"]: (r["wins"], r["draws"], r["losses"])
            for r in rows
            if r["wins"] + r["draws"] + r["losses"] > 0
        }
        if not results:
            self.skip("evaluation", "evaluation.json's head-to-heads have no matches")
            return
        # the bar's error bar sits at the end of the win segment, so it is the interval of the
        # share of wins (the table's win rate counts draws as ½ and has its own interval)
        intervals = {
            label: tuple(wilson_interval(w, w + d + lo_)) for label, (w, d, lo_) in results.items()
        }
        self.save(
            "evaluation",
            plots.plot_win_rates(results, intervals),
            "Evaluation match-ups (§3.1): share of wins, draws and losses of the first "
            "contestant (X); error bars: 95% Wilson interval of X's share of wins. The "
            "table's win rate counts draws as ½.",
        )

    def fig_shapley(self, sh: Mapping[str, Any] | None) -> None:
        if sh is None:
            self.skip("shapley", "no shapley.json in the run directory (run `poem shapley RUN`)")
            return
        s = _shapley(sh)
        title = "Shapley values of the evolved body changes"
        if s.get("agent") is not None:
            title += f" (agent #{s['agent']}"
            title += f" vs #{s['baseline']})" if s.get("baseline") is not None else ")"
        fig = plots.plot_shapley(
            s["values"],
            s["stderr"],
            s["names"],
            ci_low=s["ci_low"],
            ci_high=s["ci_high"],
            unchanged=s["unchanged"],
            title=title,
        )
        extra = []
        if s.get("value_empty") is not None and s.get("value_full") is not None:
            extra.append(
                f"win rate of the original body {float(s['value_empty']):.3f}, of "
                f"the evolved body {float(s['value_full']):.3f}"
            )
        if s.get("method"):
            extra.append(f"estimator {s['method']}")
        if s.get("n_evaluations") is not None:
            extra.append(f"{int(s['n_evaluations']):,} coalition evaluations")
        if s["unknown_stderr"]:
            extra.append(
                f"{s['unknown_stderr']} parameter(s) without a standard error"
                + (f" ({s['no_bar']} without an error bar)" if s["no_bar"] else "")
            )
        if s["unchanged"] is not None and s["unchanged"].any():
            extra.append(f"grey: {int(s['unchanged'].sum())} unchanged parameter(s) (value 0)")
        bars = (
            "95% intervals of shapley.json" if s["ci_low"] is not None else "±1.96 standard errors"
        )
        self.save(
            "shapley",
            fig,
            "Shapley value of each evolved body change: its contribution to the win "
            f"probability of the evolved body (paper Fig. 6a); error bars: {bars}"
            + (f"; {', '.join(extra)}" if extra else "")
            + ".",
        )

    def fig_ablation(self, ab: Mapping[str, Any] | None) -> None:
        if ab is None:
            self.skip("ablation", "no ablation.json in the run directory (run `poem ablation RUN`)")
            return
        curves, reference, ref_label = _ablation(ab)
        if not curves:
            self.skip("ablation", "ablation.json holds no curves")
            return
        kw: dict[str, Any] = (
            {} if reference is None else {"reference": reference, "reference_label": ref_label}
        )
        st = ab.get("settings") if isinstance(ab.get("settings"), Mapping) else {}
        draw_value = _draw_value(ab)
        if draw_value is not None:
            kw["draw_value"] = draw_value
        who = ""
        if st.get("agent") is not None and st.get("baseline") is not None:
            who = f" (agent #{st['agent']}'s controller vs baseline #{st['baseline']}"
            who += f", {int(st['matches'])} matches per body)" if _num(st.get("matches")) else ")"
        draws = (
            ""
            if draw_value is None
            else f"; a draw counts {plots.fraction_text(draw_value)} of a win"
        )
        self.save(
            "ablation",
            plots.plot_ablation(curves, **kw),
            "Win rate against the baseline agent as the evolved parameter values are "
            f"applied one by one in each order{who}, with 95% confidence bands{draws} "
            "(paper Fig. 6b).",
        )

    # -- evolution
    def fig_hparams(self) -> None:
        snaps = self.d.snapshot_frames
        if snaps.size == 0 or self.d.population is None:
            self.skip("hparams", "no population snapshots logged yet")
            return
        idx = _even_indices(snaps.size, self.max_snapshots)
        chosen = snaps[idx]
        ids = [a.id for a in self.d.population]
        names = list(self.d.population[0].hparams) if len(self.d.population) else []
        if not names:
            self.skip("hparams", "the population snapshots hold no hyperparameters")
            return
        col = {a: j for j, a in enumerate(ids)}
        values = {n: np.full((chosen.size, len(ids)), np.nan) for n in names}
        for t, f in enumerate(chosen.tolist()):
            for a in self.d.league.agents_at(int(f)):
                if a.id in col:
                    for n in names:
                        if n in a.hparams:
                            values[n][t, col[a.id]] = a.hparams[n]
        sub = "" if chosen.size == snaps.size else f" ({chosen.size} of {snaps.size} snapshots)"
        subpops = [str(a.subpop.value) for a in self.d.population]
        self.save(
            "hparams",
            plots.plot_hparams(self.per_agent(chosen), values, subpops, xlabel=self.steps_label),
            "The learner hyperparameters the agents had at each population snapshot, "
            f"per sub-population: median and 10–90% band{sub}. They change only by "
            "inheritance (the donor's value, by a coin flip) and mutation "
            "(league.evolution.hparam_mutation).",
        )

    # -- training
    def fig_throughput(self) -> None:
        fps = self.d.metrics.get("throughput/frames_per_second")
        times = {
            n.split("/", 1)[1]: self.d.metrics[n]
            for n in self.d.metric_names
            if n.startswith("time/") and self.d.metrics[n].value.size
        }
        if (fps is None or fps.value.size == 0) and not times:
            self.skip("throughput", "no throughput or time/* metrics logged")
            return
        fig = Figure(figsize=(11, 4.2), layout="constrained")
        ax1, ax2 = fig.subplots(1, 2, width_ratios=(1.6, 1))
        if fps is not None and fps.value.size:
            ax1.plot(
                self.per_agent(fps.total_frames), fps.value, color="#264653", lw=1.8, marker="."
            )
            ax1.set_ylim(bottom=0)
        ax1.xaxis.set_major_formatter(EngFormatter(sep=""))
        ax1.set_xlabel(self.steps_label)
        ax1.set_ylabel("frames per second (since start or resume)")
        ax1.set_title("Training throughput")
        ax1.grid(alpha=0.3)
        if times:
            names = sorted(times, key=lambda n: -float(times[n].value[-1]))
            vals = np.array([float(times[n].value[-1]) for n in names])
            total = max(float(vals.sum()), 1e-12)
            y = np.arange(len(names))
            ax2.barh(y, vals, color="#2a9d8f")
            ax2.set_yticks(y, names)
            ax2.invert_yaxis()
            for yi, v in zip(y, vals, strict=True):
                ax2.text(v, yi, f" {100 * v / total:.0f}%", va="center", fontsize=9)
            ax2.set_xlim(0, vals.max() * 1.2 if vals.max() > 0 else 1)
            ax2.set_xlabel("seconds (cumulative, latest log)")
            ax2.set_title("Where the time went")
            ax2.grid(axis="x", alpha=0.3)
        else:
            ax2.set_axis_off()
        self.save(
            "throughput",
            fig,
            "Left: frames per second over training (throughput/frames_per_second). Right: "
            "cumulative seconds per part of the loop at the latest log (time/*).",
        )

    def fig_metrics(self) -> None:
        logged = [
            n
            for n in self.d.metric_names
            if n.split("/", 1)[0] in ("learner", "reward") and self.d.metrics[n].value.size
        ]
        # a reward term whose weight is 0 is logged as constant 0: list it, do not plot it
        zero = [n for n in logged if np.all(np.nan_to_num(self.d.metrics[n].value) == 0.0)]
        names = [n for n in logged if n not in zero]
        if not names:
            self.skip("metrics", "no learner/* or reward/* metrics logged")
            return
        ncols = min(4, len(names))
        nrows = -(-len(names) // ncols)
        fig = Figure(figsize=(3.3 * ncols, 2.4 * nrows + 0.6), layout="constrained")
        axes = fig.subplots(nrows, ncols, squeeze=False)
        for ax, name in zip(axes.flat, names, strict=False):
            m = self.d.metrics[name]
            ax.plot(
                self.per_agent(m.total_frames),
                m.value,
                lw=1.4,
                color="#1f77b4" if name.startswith("learner") else "#e76f51",
            )
            ax.set_title(name, fontsize=10)
            ax.tick_params(labelsize=8)
            ax.xaxis.set_major_formatter(EngFormatter(sep=""))
            ax.grid(alpha=0.3)
        for ax in list(axes.flat)[len(names) :]:
            ax.set_axis_off()
        fig.supxlabel(self.steps_label, fontsize=10)
        fig.suptitle("Learner and reward metrics (means over each logging interval)")
        self.save(
            "metrics",
            fig,
            "Learner losses, entropy and Q statistics (a diverging critic shows here) and "
            "the mean reward terms per logging interval"
            + (f"; always 0, not drawn: {', '.join(zero)}" if zero else "")
            + ".",
        )


def _even_indices(n: int, k: int) -> np.ndarray:
    """At most ``k`` (≥ 2) indices of range(n), evenly spaced, first and last included."""
    if n <= max(k, 2):
        return np.arange(n)
    return np.unique(np.round(np.linspace(0, n - 1, max(k, 2))).astype(np.int64))


def _summary(genotype, physics) -> dict[str, float]:
    from poem.analysis.morphology import body_summary

    return body_summary(genotype, physics)


# ------------------------------------------------------------------------------ JSON readers
def _read_json(path: Path, notes: list[str]) -> dict[str, Any] | None:
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        notes.append(f"{path.name} is not valid JSON ({exc}); its figures and tables are left out")
        return None
    if not isinstance(data, dict):
        notes.append(
            f"{path.name} does not hold a JSON object; its figures and tables are left out"
        )
        return None
    return data


def _first(d: Mapping[str, Any], *keys: str, default: Any = None) -> Any:
    for k in keys:
        if k in d and d[k] is not None:
            return d[k]
    return default


def _num(x: Any) -> float | None:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _head_to_heads(ev: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Rows of the evaluation's head-to-heads (see the module docstring for the keys)."""
    found: list[tuple[str, Mapping[str, Any]]] = []
    for key in ("evolved_vs_fixed", "transplant_vs_fixed"):
        if isinstance(ev.get(key), Mapping):
            found.append((key, ev[key]))
    others = ev.get("transplant_vs_all_fixed")
    if isinstance(others, list):
        found += [("transplant_vs_all_fixed", h) for h in others if isinstance(h, Mapping)]
    pop = ev.get("transplant_vs_population")
    if isinstance(pop, Mapping):  # the paper's transplant test, pooled over every pair
        n_x = len(pop.get("controllers") or [])
        n_y = len(pop.get("opponents") or [])
        found.append(
            (
                "transplant_vs_population",
                {
                    **pop,
                    "x": {"label": f"{n_x} body-improving controllers in the original body"},
                    "y": {
                        "label": f"{n_y} body-fixed agents (pooled, "
                        f"{pop.get('matches_per_pair', '?')} matches per pair)"
                    },
                },
            )
        )
    rows = []
    seen: set[str] = set()
    for key, h in found:
        x, y = h.get("x"), h.get("y")
        xl = x.get("label") if isinstance(x, Mapping) else None
        yl = y.get("label") if isinstance(y, Mapping) else None
        label = f"{xl} vs {yl}" if xl and yl else key.replace("_", " ")
        if key == "transplant_vs_all_fixed" and label in seen:
            continue  # the same match-up as transplant_vs_fixed (the top body-fixed agent)
        while label in seen:  # plot_win_rates keys by label
            label += " "
        seen.add(label)
        wins, draws, losses = (int(h.get(k, 0) or 0) for k in ("wins", "draws", "losses"))
        n = int(h.get("n_matches", wins + draws + losses) or 0)
        reasons = h.get("reasons") if isinstance(h.get("reasons"), Mapping) else {}
        rows.append(
            {
                "key": key,
                "label": label,
                "wins": wins,
                "draws": draws,
                "losses": losses,
                "n_matches": n,
                "win_rate": _num(h.get("win_rate")),
                "ci_low": _num(h.get("ci_low")),
                "ci_high": _num(h.get("ci_high")),
                "mean_length": _num(h.get("mean_length")),
                "reasons": ", ".join(f"{k} {v}" for k, v in reasons.items()),
            }
        )
    return rows


def _floats_or_nan(xs: Iterable[Any]) -> np.ndarray:
    """Numbers of a JSON list; null (a non-finite value written as None) becomes NaN."""
    return np.asarray([np.nan if x is None else float(x) for x in xs], dtype=np.float64)


def _shapley(sh: Mapping[str, Any]) -> dict[str, Any]:
    """names, values, stderr (or None) and the optional scalars of a shapley.json."""
    d: Mapping[str, Any] = sh
    for nest in ("shapley", "result"):
        if isinstance(sh.get(nest), Mapping):
            d = sh[nest]
            break
    params = d.get("parameters")
    if isinstance(params, list) and params and all(isinstance(p, Mapping) for p in params):
        names = [str(p["name"]) for p in params]
        values = _floats_or_nan(p["value"] for p in params)
        stderr = _floats_or_nan(p.get("stderr") for p in params)
    else:
        raw = d.get("values")
        if isinstance(raw, Mapping):
            names = [str(k) for k in raw]
            values = _floats_or_nan(raw.values())
            se_map = d.get("stderr")
            stderr = (
                _floats_or_nan(se_map.get(k) for k in raw) if isinstance(se_map, Mapping) else None
            )
        else:
            if raw is None:
                raise KeyError("values")
            values = _floats_or_nan(raw)
            names_raw = _first(d, "names", "parameters", "parameter_names")
            names = (
                [str(n) for n in names_raw]
                if names_raw is not None
                else [f"parameter {i}" for i in range(len(values))]
            )
            se_raw = d.get("stderr")
            stderr = None if se_raw is None else _floats_or_nan(se_raw)
    if len(names) != len(values) or (stderr is not None and len(stderr) != len(values)):
        raise ValueError(
            f"{len(names)} names, {len(values)} values and "
            f"{'no' if stderr is None else len(stderr)} standard errors; "
            "expected one of each per parameter"
        )
    unknown_se = 0
    bad = np.ones(len(values), bool)
    if stderr is not None:
        # an infinite stderr (one sample only; written as null) cannot be drawn as a bar
        bad = ~np.isfinite(stderr)
        unknown_se = int(bad.sum())
        stderr = None if bad.all() else np.where(bad, 0.0, stderr)
    out: dict[str, Any] = {
        "names": names,
        "values": np.nan_to_num(values, nan=0.0),
        "stderr": stderr,
        "unknown_stderr": unknown_se,
        "ci_low": None,
        "ci_high": None,
        "unchanged": None,
    }
    lo, hi = d.get("ci_low"), d.get("ci_high")
    ci_ok = np.zeros(len(values), bool)
    if isinstance(lo, list) and isinstance(hi, list) and len(lo) == len(hi) == len(values):
        out["ci_low"], out["ci_high"] = _floats_or_nan(lo), _floats_or_nan(hi)
        ci_ok = np.isfinite(out["ci_low"]) & np.isfinite(out["ci_high"])
    # the changed parameters ("players" of the body game); the others are unchanged
    players, rel = d.get("players"), d.get("relative_change")
    if isinstance(players, list) and all(isinstance(p, str) for p in players):
        out["unchanged"] = np.array([n not in set(players) for n in names], bool)
    elif isinstance(rel, list) and len(rel) == len(values):
        r = _floats_or_nan(rel)
        out["unchanged"] = np.isfinite(r) & (r == 0.0)
    no_bar = bad & ~ci_ok
    if out["unchanged"] is not None:
        no_bar &= ~out["unchanged"]
    out["no_bar"] = int(no_bar.sum())
    settings = d.get("settings") if isinstance(d.get("settings"), Mapping) else {}
    aliases = {
        "method": ("method",),
        "n_evaluations": ("n_evaluations", "evaluations"),
        "n_samples": ("n_samples",),
        "value_empty": ("value_empty", "v_empty"),
        "value_full": ("value_full", "v_full"),
        "noise_std": ("noise_std",),
        "agent": ("agent",),
        "baseline": ("baseline",),
        "episodes": ("episodes",),
    }
    for k, keys in aliases.items():
        v = _first(d, *keys, default=_first(settings, *keys))
        if v is not None and not isinstance(v, (Mapping, list)):
            out[k] = v
    return out


def _ablation(ab: Mapping[str, Any]):
    raw = ab.get("curves")
    items: list[tuple[str, Mapping[str, Any]]] = []
    if isinstance(raw, Mapping):
        items = [(str(k), v) for k, v in raw.items() if isinstance(v, Mapping)]
    elif isinstance(raw, list):
        items = [
            (str(c.get("label", f"order {i + 1}")), c)
            for i, c in enumerate(raw)
            if isinstance(c, Mapping)
        ]
    elif raw is None:
        raise KeyError("curves")
    curves = {}
    for key, c in items:
        label = ABLATION_LABELS.get(key, key)
        w = np.asarray(_first(c, "win_rate", "win_rates"), dtype=np.float64)
        if w.ndim != 1:
            raise ValueError(f"curve {key!r}: win_rate must be a list of numbers")
        n = _first(c, "n_changes", "n", "x")
        n = np.arange(w.size, dtype=np.float64) if n is None else np.asarray(n, np.float64)
        lo = np.asarray(_first(c, "ci_low", "lo", default=w), dtype=np.float64)
        hi = np.asarray(_first(c, "ci_high", "hi", default=w), dtype=np.float64)
        curves[label] = (n, w, lo, hi)
    ref = _num(ab.get("reference"))
    return curves, ref, str(ab.get("reference_label") or "reference")


def _draw_value(ab: Mapping[str, Any]) -> float | None:
    """The credit of a draw in ablation.json's win rates: ``settings.draw_value``, else inferred
    from a curve's counts ((win_rate · n − wins) / draws); None when unknown."""
    st = ab.get("settings")
    v = _num(st.get("draw_value")) if isinstance(st, Mapping) else None
    if v is not None:
        return v
    curves = ab.get("curves")
    items = (
        curves.values()
        if isinstance(curves, Mapping)
        else (curves if isinstance(curves, list) else [])
    )
    for c in items:
        if not isinstance(c, Mapping):
            continue
        try:
            w, d, lo, rate = (
                np.asarray(c[k], np.float64) for k in ("wins", "draws", "losses", "win_rate")
            )
        except (KeyError, TypeError, ValueError):
            continue
        if not w.shape == d.shape == lo.shape == rate.shape:
            continue
        has = d > 0
        if has.any():
            k = int(np.flatnonzero(has)[0])
            return round(float((rate[k] * (w[k] + d[k] + lo[k]) - w[k]) / d[k]), 6)
    return None


def _stale(analysis: Mapping[str, Mapping[str, Any] | None], latest: str | None) -> dict[str, str]:
    """Analysis file → note, for files computed at another checkpoint than the run's latest."""
    if latest is None:
        return {}
    out = {}
    for name, doc in analysis.items():
        ck = doc.get("checkpoint") if isinstance(doc, Mapping) else None
        if isinstance(ck, str) and ck and ck != latest:
            command = {"evaluation.json": "evaluate"}.get(name, name.split(".")[0])
            out[name] = (
                f"{name} was computed at checkpoint {ck}, but the run's latest "
                f"checkpoint is {latest}: its results describe the agents of "
                f"{ck} (rerun `poem {command} RUN` for the latest)"
            )
    return out


def _ablation_orders(ab: Mapping[str, Any]) -> list[tuple[str, list[str]]]:
    raw = ab.get("curves")
    items = (
        list(raw.items())
        if isinstance(raw, Mapping)
        else [
            (c.get("label", f"order {i + 1}"), c)
            for i, c in enumerate(raw or [])
            if isinstance(c, Mapping)
        ]
    )
    out = []
    for label, c in items:
        order = c.get("order") if isinstance(c, Mapping) else None
        if isinstance(order, list):
            out.append((ABLATION_LABELS.get(str(label), str(label)), [str(x) for x in order]))
    return out


# ------------------------------------------------------------------------------ HTML
_CSS = """
body{font-family:-apple-system,"Segoe UI",Roboto,Helvetica,Arial,sans-serif;margin:0;
color:#1d2733;background:#f6f7f9;line-height:1.45}
header{background:#1d3557;color:#fff;padding:18px 28px}
header h1{margin:0 0 4px;font-size:1.5em}
header p{margin:0;opacity:.85;font-size:.92em}
nav{background:#e9edf2;padding:8px 28px;font-size:.92em;border-bottom:1px solid #d5dbe3}
nav a{margin-right:14px;color:#1d3557;text-decoration:none}
main{max-width:1180px;margin:0 auto;padding:8px 28px 40px}
section{background:#fff;border:1px solid #dde2e8;border-radius:6px;padding:6px 20px 14px;
margin:18px 0}
h2{font-size:1.25em;border-bottom:1px solid #e3e7ec;padding-bottom:6px}
h3{font-size:1.05em;margin:18px 0 6px}
figure{margin:14px 0 20px}
figure img{max-width:100%;height:auto;border:1px solid #e3e7ec;background:#fff}
figcaption{font-size:.9em;color:#4a5868;margin-top:4px}
table{border-collapse:collapse;font-size:.9em;margin:8px 0 12px}
th,td{border:1px solid #dde2e8;padding:4px 9px;text-align:left;vertical-align:top}
th{background:#f0f3f6}
table.kv th{font-weight:600;white-space:nowrap}
td.num{text-align:right;font-variant-numeric:tabular-nums}
.fixed{color:#d62728;font-weight:600}.improving{color:#1f77b4;font-weight:600}
.fixed,.improving{white-space:nowrap}
.missing{background:#fff7e6;border:1px solid #f3d19c;border-radius:6px;padding:8px 14px;
margin:12px 0;font-size:.92em}
.missing li{margin:2px 0}
.stale{background:#fdecea;border:1px solid #f1a9a0;border-radius:6px;padding:6px 12px;
font-size:.92em}
pre{background:#f3f5f7;border:1px solid #e0e4e9;padding:10px;overflow:auto;font-size:.82em;
max-height:520px}
.note{color:#6b7785;font-size:.88em}
.grid2{display:grid;grid-template-columns:1fr 1fr;gap:14px}
@media (max-width:900px){.grid2{grid-template-columns:1fr}}
"""


def _e(x: Any) -> str:
    return html.escape(str(x), quote=True)


def _table(
    header: Sequence[str], rows: Iterable[Sequence[Any]], numeric: Sequence[bool] | None = None
) -> str:
    numeric = list(numeric) if numeric is not None else [False] * len(header)
    out = ["<table><thead><tr>", *(f"<th>{_e(h)}</th>" for h in header), "</tr></thead><tbody>"]
    for row in rows:
        out.append("<tr>")
        for cell, is_num in zip(row, numeric, strict=False):
            cls = ' class="num"' if is_num else ""
            # cells may carry trusted markup as ("html", text)
            if isinstance(cell, tuple) and len(cell) == 2 and cell[0] == "html":
                out.append(f"<td{cls}>{cell[1]}</td>")
            else:
                out.append(f"<td{cls}>{_e(cell)}</td>")
        out.append("</tr>")
    out.append("</tbody></table>")
    return "".join(out)


def _kv_table(rows: Iterable[tuple[Any, Any]]) -> str:
    """A two-column table of labels (bold) and values, without a header row."""
    body = "".join(f"<tr><th>{_e(k)}</th><td>{_e(v)}</td></tr>" for k, v in rows)
    return f'<table class="kv"><tbody>{body}</tbody></table>'


def _subpop_cell(subpop: str) -> tuple[str, str]:
    cls = "fixed" if subpop == "body_fixed" else "improving"
    return ("html", f'<span class="{cls}">{_e(plots.SUBPOP_LABELS.get(subpop, subpop))}</span>')


def _fmt_seconds(s: float | None) -> str:
    if s is None or not math.isfinite(s):
        return "–"
    s = float(s)
    if s < 120:
        return f"{s:.1f} s"
    h, rem = divmod(int(round(s)), 3600)
    m, sec = divmod(rem, 60)
    return f"{h:d}:{m:02d}:{sec:02d} ({s:,.0f} s)"


def _pct(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:+.1f}%"


class _Page:
    def __init__(self, b: _Builder, analysis: dict[str, dict[str, Any] | None]):
        self.b = b
        self.d = b.d
        self.analysis = analysis
        self.parts: list[str] = []

    def fig(self, key: str) -> str:
        if key in self.b.figures:
            src = self.b.figures[key].name
            title = _e(self.b.captions.get(key, key))
            return (
                f'<figure id="fig-{key}"><img src="{_e(src)}" alt="{title}">'
                f"<figcaption>{title}</figcaption></figure>"
            )
        why = self.b.missing.get(key)
        if why is None:
            return ""
        return (
            f'<p class="note">Figure <code>{_e(FIGURE_FILES[key])}</code> not made: {_e(why)}</p>'
        )

    def stale(self, *names: str) -> str:
        """The notes of analysis files computed at another checkpoint than the latest."""
        return "".join(
            f'<p class="stale"><strong>Older checkpoint:</strong> {_e(self.b.stale[n])}.</p>'
            for n in names
            if n in self.b.stale
        )

    # -- sections
    def overview(self) -> str:
        d = self.d
        frames = self._total_frames()
        wall = self._wall_time()
        fps = d.metrics.get("throughput/frames_per_second")
        fps_last = float(fps.value[-1]) if fps is not None and fps.value.size else None
        n_match = sum(d.match_reasons.values())
        pop = d.population
        sizes = "–"
        if pop is not None:
            sizes = (
                f"{len(pop.by_subpop('body_fixed'))} body-fixed + "
                f"{len(pop.by_subpop('body_improving'))} body-improving"
            )
        examined = len(d.events)
        selected = sum(1 for e in d.events if e.selected)
        by_sub = {
            g: sum(1 for e in d.events if e.selected and e.subpop.value == g)
            for g in plots.SUBPOPULATIONS
        }
        reasons = d.match_reasons
        seed = (
            (d.config.get("run") or {}).get("seed", "–")
            if isinstance(d.config.get("run"), Mapping)
            else "–"
        )
        budget = (
            (d.config.get("league") or {}).get("total_frames")
            if isinstance(d.config.get("league"), Mapping)
            else None
        )
        ckpt = d.checkpoints[-1].name if d.checkpoints else "none"
        rows = [
            ("run directory", str(d.path)),
            ("agents", sizes),
            ("seed", seed),
            (
                "environment frames",
                f"{frames:,}" + (f" of {int(budget):,} planned" if budget else ""),
            ),
            ("wall time", _fmt_seconds(wall)),
            ("throughput", "–" if fps_last is None else f"{fps_last:,.0f} frames/s"),
            (
                "matches",
                f"{n_match:,}"
                + (
                    " ("
                    + ", ".join(
                        f"{k} {v:,}" for k, v in sorted(reasons.items(), key=lambda kv: -kv[1])
                    )
                    + ")"
                    if reasons
                    else ""
                ),
            ),
            (
                "evolution events",
                f"{examined:,} recipients examined, {selected:,} selected "
                f"(inherited from a donor: {by_sub['body_fixed']} body-fixed, "
                f"{by_sub['body_improving']} body-improving)",
            ),
            ("population snapshots", f"{d.snapshot_frames.size:,}"),
            ("latest checkpoint", ckpt),
        ]
        return (
            '<section id="overview"><h2>Overview</h2>'
            + _kv_table(rows)
            + self._crossplay()
            + "</section>"
        )

    def _crossplay(self) -> str:
        """Win/draw/loss of training matches by sub-population match-up."""
        sub = self.d.subpop()
        if not self.d.match_pairs or not sub:
            return ""
        counts: dict[tuple[str, str], list[int]] = {}
        for a, b, o, k in self.d.match_pairs:
            sa, sb = sub.get(int(a)), sub.get(int(b))
            if sa is None or sb is None:
                continue
            if (sa, sb) == ("body_fixed", "body_improving"):  # view from the improving side
                sa, sb, o = sb, sa, -o
            c = counts.setdefault((sa, sb), [0, 0, 0])
            c[0 if o > 0 else 1 if o == 0 else 2] += int(k)
        rows = []
        for (sa, sb), (w, dr, lo) in sorted(counts.items()):
            n = w + dr + lo
            rows.append(
                (
                    _subpop_cell(sa),
                    _subpop_cell(sb),
                    n,
                    w,
                    dr,
                    lo,
                    f"{100 * (w + 0.5 * dr) / n:.1f}%",
                )
            )
        return "<h3>Training matches by sub-population</h3>" + _table(
            ("side a", "side b", "matches", "a wins", "draws", "b wins", "a's score (draw ½)"),
            rows,
            (False, False, True, True, True, True, True),
        )

    def _total_frames(self) -> int:
        d = self.d
        cands = [int(d.snapshot_frames[-1])] if d.snapshot_frames.size else []
        if d.ratings.total_frames.size:
            cands.append(int(d.ratings.total_frames[-1]))
        for m in d.metrics.values():
            if m.total_frames.size:
                cands.append(int(m.total_frames[-1]))
        if "total_frames" in d.checkpoint_meta:
            cands.append(int(d.checkpoint_meta["total_frames"]))
        return max(cands) if cands else 0

    def _wall_time(self) -> float | None:
        d = self.d
        vals = [float(m.wall_time.max()) for m in d.metrics.values() if m.wall_time.size]
        if _num(d.checkpoint_meta.get("wall_time")) is not None:
            vals.append(float(d.checkpoint_meta["wall_time"]))
        return max(vals) if vals else None

    def agents_table(self) -> str:
        d = self.d
        if d.population is None:
            return (
                '<section id="agents"><h2>Agents</h2><p class="note">No population '
                "snapshot logged yet.</p></section>"
            )
        original = d.original()
        ref = _summary(original, d.physics)
        rows = []
        limit = 5
        shown_all = True
        for g in plots.SUBPOPULATIONS:
            members = sorted(d.agents(g), key=lambda a: (-a.rating, a.id))
            if len(members) > limit:
                shown_all = False
            for rank, a in enumerate(members[:limit], start=1):
                s = _summary(a.genotype, d.physics)
                rel = {k: (s[k] / ref[k] - 1) if ref[k] > 0 else None for k in s}
                size = (
                    f"{s['mass']:.2f} kg ({_pct(rel['mass'])}) · {s['width']:.2f} m "
                    f"({_pct(rel['width'])}) · {s['height']:.2f} m ({_pct(rel['height'])})"
                )
                parents = (
                    f"#{a.parents[0]} ← #{a.parents[1]}"
                    if len(a.parents) == 2
                    else ", ".join(f"#{p}" for p in a.parents) or "–"
                )
                rows.append(
                    (
                        _subpop_cell(g),
                        rank,
                        f"#{a.id}",
                        f"{a.rating:.0f}",
                        a.generation,
                        f"{a.frames:,}",
                        parents,
                        a.body_id,
                        size,
                    )
                )
        note = (
            ""
            if shown_all
            else f'<p class="note">The top {limit} agents of each sub-population.</p>'
        )
        frame = int(d.snapshot_frames[-1])
        return (
            '<section id="agents"><h2>Best agents per sub-population</h2>'
            f'<p class="note">Latest population snapshot (population frame {frame:,}); '
            "body size as "
            "mass · width · height of the rest pose (change relative to the body-fixed "
            "ant).</p>"
            + _table(
                (
                    "sub-population",
                    "rank",
                    "agent",
                    "Elo",
                    "generation",
                    "frames",
                    "inherited (recipient ← donor)",
                    "body id",
                    "body: mass · width · height",
                ),
                rows,
                (False, True, True, True, True, True, False, False, False),
            )
            + note
            + "</section>"
        )

    def elo(self) -> str:
        return (
            '<section id="elo"><h2>Elo ratings</h2>'
            + self.fig("elo")
            + self.fig("elo_histogram")
            + "</section>"
        )

    def bodies(self) -> str:
        top = self.d.top("body_improving")
        table = ""
        if top is not None:
            from poem.genotype import relative_change

            g = top.genotype
            rel = relative_change(g)
            ref = g.reference
            rows = [
                (n, f"{ref[i]:.4g}", f"{g.to_vector()[i]:.4g}", _pct(float(rel[i])))
                for i, n in enumerate(g.parameter_names)
            ]
            table = (
                f"<details><summary>Parameters of the top evolved body (agent "
                f"#{top.id})</summary>"
                + _table(
                    ("parameter", "body-fixed", "evolved", "change"),
                    rows,
                    (False, True, True, True),
                )
                + "</details>"
            )
        return (
            '<section id="bodies"><h2>Bodies</h2>'
            + self.fig("body_parameters")
            + self.fig("body_change")
            + table
            + self.fig("compare_bodies")
            + '<div class="grid2">'
            + self.fig("body_fixed")
            + self.fig("initial_bodies")
            + "</div></section>"
        )

    def evaluation(self) -> str:
        ev = self.analysis.get("evaluation.json")
        head = '<section id="evaluation"><h2>Evaluation (§3.1)</h2>' + self.stale("evaluation.json")
        if ev is not None:
            try:
                return head + self._evaluation(ev) + "</section>"
            except (ValueError, KeyError, TypeError, IndexError) as exc:
                self.b.missing.setdefault(
                    "evaluation", f"evaluation.json could not be read: {type(exc).__name__}: {exc}"
                )
        return head + self.fig("evaluation") + "</section>"

    def _evaluation(self, ev: Mapping[str, Any]) -> str:
        parts: list[str] = []
        settings = ev.get("settings")
        meta = []
        for k in ("checkpoint", "total_frames"):
            if k in ev:
                meta.append((k, f"{ev[k]:,}" if isinstance(ev[k], int) else ev[k]))
        if isinstance(settings, Mapping):
            meta += [(k, v) for k, v in settings.items() if not isinstance(v, (Mapping, list))]
        if meta:
            parts.append("<h3>Settings</h3>" + _kv_table(meta))
        rows = _head_to_heads(ev)
        if rows:

            def rate(r):
                if r["win_rate"] is None:
                    return "–"
                ci = (
                    f" [{100 * r['ci_low']:.1f}, {100 * r['ci_high']:.1f}]"
                    if r["ci_low"] is not None and r["ci_high"] is not None
                    else ""
                )
                return f"{100 * r['win_rate']:.1f}%{ci}"

            parts.append(
                "<h3>Head-to-head</h3>"
                + _table(
                    (
                        "match-up (X vs Y)",
                        "matches",
                        "X wins",
                        "draws",
                        "X losses",
                        "X win rate [95% CI]",
                        "mean length",
                        "why matches ended",
                    ),
                    [
                        (
                            r["label"],
                            r["n_matches"],
                            r["wins"],
                            r["draws"],
                            r["losses"],
                            rate(r),
                            "–" if r["mean_length"] is None else f"{r['mean_length']:.0f}",
                            r["reasons"],
                        )
                        for r in rows
                    ],
                    (False, True, True, True, True, True, True, False),
                )
            )
        parts.append(self.fig("evaluation"))
        body = ev.get("body")
        if (
            isinstance(body, Mapping)
            and isinstance(body.get("original"), Mapping)
            and isinstance(body.get("evolved"), Mapping)
        ):
            rel = body.get("relative") if isinstance(body.get("relative"), Mapping) else {}
            brows = []
            for k, unit in (
                ("width", "m"),
                ("height", "m"),
                ("mass", "kg"),
                ("centre_of_mass_height", "m"),
            ):
                o, e = _num(body["original"].get(k)), _num(body["evolved"].get(k))
                if o is None and e is None:
                    continue  # (an evaluation.json of poem <= 0.3 has no centre of mass)
                brows.append(
                    (
                        k.replace("_", " "),
                        "–" if o is None else f"{o:.3f} {unit}",
                        "–" if e is None else f"{e:.3f} {unit}",
                        _pct(_num(rel.get(k))),
                    )
                )
            parts.append(
                "<h3>Evolved body</h3>"
                + _table(("", "original", "evolved", "change"), brows, (False, True, True, True))
            )
        return "".join(parts)

    def shapley(self) -> str:
        parts = [
            '<section id="shapley"><h2>Shapley analysis (§3.2)</h2>',
            self.stale("shapley.json", "ablation.json"),
            self.fig("shapley"),
        ]
        sh = self.analysis.get("shapley.json")
        if sh is not None and "shapley" in self.b.figures:
            s = _shapley(sh)
            same = (
                s["unchanged"] if s["unchanged"] is not None else np.zeros(len(s["values"]), bool)
            )
            # as in the figure: changed parameters by descending value, then the unchanged
            order = np.concatenate(
                [
                    np.flatnonzero(~same)[np.argsort(-s["values"][~same], kind="stable")],
                    np.flatnonzero(same),
                ]
            )
            se = s["stderr"]
            rows = []
            for i in order:
                v = float(s["values"][i])
                if (
                    s["ci_low"] is not None
                    and np.isfinite(s["ci_low"][i])
                    and np.isfinite(s["ci_high"][i])
                ):
                    ci = f"[{float(s['ci_low'][i]):+.4f}, {float(s['ci_high'][i]):+.4f}]"
                elif se is not None:
                    ci = f"[{v - 1.96 * se[i]:+.4f}, {v + 1.96 * se[i]:+.4f}]"
                else:
                    ci = "–"
                name = s["names"][i]
                if s["unchanged"] is not None and s["unchanged"][i]:
                    name += " (unchanged)"
                rows.append((name, f"{v:+.4f}", "–" if se is None else f"{float(se[i]):.4f}", ci))
            scal = [
                (k, s[k])
                for k in (
                    "agent",
                    "baseline",
                    "method",
                    "n_evaluations",
                    "n_samples",
                    "episodes",
                    "value_empty",
                    "value_full",
                    "noise_std",
                )
                if k in s
            ]
            if scal:
                parts.append(_kv_table(scal))
            parts.append(
                "<details><summary>Shapley values per parameter</summary>"
                + _table(
                    ("parameter", "Shapley value", "stderr", "95% interval"),
                    rows,
                    (False, True, True, True),
                )
                + "</details>"
            )
        parts.append(self.fig("ablation"))
        ab = self.analysis.get("ablation.json")
        if ab is not None and "ablation" in self.b.figures:
            orders = _ablation_orders(ab)
            if orders:
                parts.append(
                    "<details><summary>Orders applied</summary>"
                    + _table(
                        ("curve", "parameters, in the order applied"),
                        [(label, ", ".join(o)) for label, o in orders],
                    )
                    + "</details>"
                )
        return "".join(parts) + "</section>"

    def training(self) -> str:
        d = self.d
        rows = []
        for n in d.metric_names:
            if n.startswith(("throughput/", "time/", "physics/")) and d.metrics[n].value.size:
                v = float(d.metrics[n].value[-1])
                unit = " s" if n.startswith("time/") else ""
                rows.append((n, f"{v:,.3f}{unit}" if n.startswith("time/") else f"{v:,.1f}"))
        table = (
            "<h3>Latest values</h3>" + _table(("metric", "value"), rows, (False, True))
            if rows
            else ""
        )
        return (
            '<section id="training"><h2>Training</h2>'
            + self.fig("throughput")
            + table
            + self.fig("metrics")
            + "</section>"
        )

    def events(self) -> str:
        sel = [e for e in self.d.events if e.selected]
        if not sel:
            body = '<p class="note">No recipient was selected for inheritance.</p>'
        else:
            last = sel[-20:]
            body = (
                ""
                if len(last) == len(sel)
                else f'<p class="note">The last {len(last)} of {len(sel)} selections.</p>'
            ) + _table(
                (
                    "frame",
                    "sub-population",
                    "recipient ← donor",
                    "P(recipient beats donor)",
                    "Elo before → after",
                    "generation after",
                    "body changed",
                ),
                [
                    (
                        f"{e.total_frames:,}",
                        _subpop_cell(e.subpop.value),
                        f"#{e.recipient} ← #{e.donor}",
                        f"{e.win_prob:.2f}",
                        f"{e.recipient_rating:.0f} → {e.rating_after:.0f}",
                        e.generation_after,
                        "yes" if e.body_before != e.body_after else "no",
                    )
                    for e in reversed(last)
                ],
                (True, False, False, True, True, True, False),
            )
        return (
            '<section id="events"><h2>Evolution events</h2>'
            + self.fig("hparams")
            + body
            + "</section>"
        )

    def config(self) -> str:
        return (
            '<section id="config"><h2>Config</h2><details><summary>config.yaml (the '
            "resolved experiment config)</summary><pre>"
            + _e(self.d.config_text)
            + "</pre></details></section>"
        )

    def missing(self, notes: Sequence[str]) -> str:
        items = [
            f"<li><code>{_e(FIGURE_FILES[k])}</code>: {_e(why)}</li>"
            for k, why in self.b.missing.items()
        ]
        items += [f"<li>{_e(n)}</li>" for n in notes]
        if not items:
            return ""
        return (
            '<div class="missing"><strong>Not in this report</strong><ul>'
            + "".join(items)
            + "</ul></div>"
        )

    def render(self, notes: Sequence[str]) -> str:
        name = self.d.path.name or str(self.d.path)
        now = _dt.datetime.now().strftime("%Y-%m-%d %H:%M")
        nav = "".join(
            f'<a href="#{a}">{t}</a>'
            for a, t in (
                ("overview", "Overview"),
                ("agents", "Agents"),
                ("elo", "Elo"),
                ("bodies", "Bodies"),
                ("evaluation", "Evaluation"),
                ("shapley", "Shapley"),
                ("training", "Training"),
                ("events", "Evolution"),
                ("config", "Config"),
            )
        )
        sections = "".join(
            (
                self.overview(),
                self.agents_table(),
                self.elo(),
                self.bodies(),
                self.evaluation(),
                self.shapley(),
                self.training(),
                self.events(),
                self.config(),
            )
        )
        body = self.missing(notes) + sections  # after the sections: they may add to it
        return (
            '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            '<meta name="viewport" content="width=device-width, initial-scale=1">'
            f"<title>POEM report: {_e(name)}</title><style>{_CSS}</style></head><body>"
            f"<header><h1>POEM run report: {_e(name)}</h1><p>{_e(self.d.path)} · generated "
            f"{_e(now)} by <code>poem report</code></p></header><nav>{nav}</nav>"
            f"<main>{body}</main></body></html>\n"
        )


# ------------------------------------------------------------------------------ entry point
def build_report(
    run: str | Path,
    out: str | Path | None = None,
    *,
    render: bool = True,
    max_snapshots: int = 200,
    max_grid: int = 16,
    dpi: int = 100,
    log: Log | None = None,
) -> Report:
    """Write the HTML report of run directory ``run``; see the module docstring.

    Args:
      run: the run directory (``poem train --out``).
      out: the report folder (default ``RUN/report``); ``index.html`` and the PNGs go there.
      render: draw the body pictures (needs OpenGL; without it they are listed as missing).
      max_snapshots: most population snapshots in the body-parameter figure.
      max_grid: most bodies in the grid of initial bodies.
      dpi: resolution of the matplotlib figures.
      log: called with one line per file written (the CLI prints them unless --quiet).

    Raises ``ValueError`` naming the path when ``run`` is not a run directory or has no
    league log.
    """
    log = log or (lambda _msg: None)
    data = _load(Path(run))
    try:
        target = Path(out) if out is not None else data.path / "report"
        target.mkdir(parents=True, exist_ok=True)
        notes = list(data.notes)
        analysis = {name: _read_json(data.path / name, notes) for name in ANALYSIS_FILES}
        b = _Builder(
            data,
            target,
            log,
            render=render,
            max_snapshots=max_snapshots,
            max_grid=max_grid,
            dpi=dpi,
        )
        b.stale = _stale(analysis, data.latest_checkpoint())
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # tight layouts of tiny smoke runs
            b.attempt("elo", b.fig_elo)
            b.attempt("body_parameters", b.fig_body_parameters)
            b.attempt("body_change", b.fig_body_change)
            b.attempt("compare_bodies", b.fig_compare)
            b.attempt("body_fixed", b.fig_body_fixed)
            b.attempt("initial_bodies", b.fig_initial_bodies)
            b.attempt("evaluation", lambda: b.fig_evaluation(analysis["evaluation.json"]))
            b.attempt("shapley", lambda: b.fig_shapley(analysis["shapley.json"]))
            b.attempt("ablation", lambda: b.fig_ablation(analysis["ablation.json"]))
            b.attempt("hparams", b.fig_hparams)
            b.attempt("throughput", b.fig_throughput)
            b.attempt("metrics", b.fig_metrics)
        for key, name in FIGURE_FILES.items():  # no stale figure of an earlier report
            if key not in b.figures and (target / name).is_file():
                (target / name).unlink()
        page = _Page(b, analysis).render(notes)
        index = target / REPORT_INDEX
        write_text_atomic(index, page)
        log(f"poem report: wrote {index}")
        return Report(
            index=index,
            figures=dict(b.figures),
            missing=dict(b.missing),
            notes=tuple(notes),
            warnings=tuple(b.stale.values()),
        )
    finally:
        data.league.close()
