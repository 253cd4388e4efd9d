"""The figures of a run's report: :class:`FigureBuilder` makes each PNG of
:data:`FIGURE_FILES` from a :class:`~poem.viz.report.data.RunData` and its typed
:class:`~poem.viz.report.data.Analysis`, or records why it was not made."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import EngFormatter

from poem.analysis.over_runs import even_indices
from poem.sim.gl import RenderingUnavailable
from poem.viz import plots
from poem.viz.extras import missing_video_extra
from poem.viz.report.data import Analysis, RunData
from poem.viz.report.tables import (
    ABLATION_LABELS,
    ShapleyBars,
    matchup_rows,
    shapley_facts,
)

if TYPE_CHECKING:
    from poem.genotype import Genotype
    from poem.sim.body import PhysicsConfig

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
    "scripted": "scripted.png",
}
"""Figure key → PNG file name in ``RUN/report/``."""

RENDERED = ("body_fixed", "initial_bodies", "compare_bodies")
"""Figures that need offscreen OpenGL (MuJoCo's renderer)."""

ANALYSIS_FIGURES = {
    "evaluation": "evaluation.json",
    "shapley": "shapley.json",
    "ablation": "ablation.json",
}
"""Figure key → the analysis file it draws."""

Log = Callable[[str], None]


class FigureBuilder:
    """Makes the report's figures into ``out``: each ``fig_*`` method saves one figure
    (:meth:`save`) or records why not (:attr:`missing`); :meth:`attempt` runs one."""

    def __init__(
        self,
        data: RunData,
        analysis: Analysis,
        out: Path,
        log: Log,
        *,
        render: bool,
        max_snapshots: int,
        max_grid: int,
        dpi: int,
    ):
        self.d = data
        self.analysis = analysis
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
        self.stale = analysis.stale(data.latest_checkpoint())
        """Analysis file → note, for those computed at another checkpoint than the latest."""

    def make_all(self) -> None:
        """Every figure of :data:`FIGURE_FILES`, in page order."""
        for key, make in (
            ("elo", self.fig_elo),
            ("body_parameters", self.fig_body_parameters),
            ("body_change", self.fig_body_change),
            ("compare_bodies", self.fig_compare),
            ("body_fixed", self.fig_body_fixed),
            ("initial_bodies", self.fig_initial_bodies),
            ("evaluation", self.fig_evaluation),
            ("shapley", self.fig_shapley),
            ("ablation", self.fig_ablation),
            ("hparams", self.fig_hparams),
            ("throughput", self.fig_throughput),
            ("scripted", self.fig_scripted),
            ("metrics", self.fig_metrics),
        ):
            self.attempt(key, make)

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
        """Run one figure's maker; rendering failures, a missing optional extra and analysis
        results that cannot be drawn become 'missing'."""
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
        except ValueError as exc:  # numbers a hand-edited analysis file holds
            if key not in ANALYSIS_FIGURES:
                raise
            self.skip(key, f"{ANALYSIS_FIGURES[key]} could not be drawn: {exc}")

    def absent(self, key: str) -> bool:
        """Skip analysis figure ``key`` when its file is missing or unreadable; True if so."""
        name = ANALYSIS_FIGURES[key]
        if name in self.analysis.unreadable:
            self.skip(key, f"{name} could not be read (see the notes)")
            return True
        if getattr(self.analysis, key) is None:
            command = name.split(".")[0]
            self.skip(key, f"no {name} in the run directory (run `poem {command} RUN`)")
            return True
        return False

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
        idx = even_indices(snaps.size, self.max_snapshots)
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
        s = body_summary(original, self.d.physics)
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
    def fig_evaluation(self) -> None:
        ev = self.analysis.evaluation
        if self.absent("evaluation") or ev is None:
            return
        from poem.analysis.stats import wilson_interval

        results = {
            r.label: (r.wins, r.draws, r.losses)
            for r in matchup_rows(ev)
            if r.wins + r.draws + r.losses > 0
        }
        if not results:
            self.skip("evaluation", "evaluation.json's head-to-heads have no matches")
            return
        # the bar's error bar sits at the end of the win segment, so it is the interval of the
        # share of wins (the table's win rate counts draws as ½ and has its own interval)
        intervals: dict[str, tuple[float, float]] = {}
        for label, (w, d, lo_) in results.items():
            low, high = wilson_interval(w, w + d + lo_)
            intervals[label] = (float(low), float(high))
        self.save(
            "evaluation",
            plots.plot_win_rates(results, intervals),
            "Evaluation match-ups (§3.1): share of wins, draws and losses of the first "
            "contestant (X); error bars: 95% Wilson interval of X's share of wins. The "
            "table's win rate counts draws as ½.",
        )

    def fig_shapley(self) -> None:
        sh = self.analysis.shapley
        if self.absent("shapley") or sh is None:
            return
        s = ShapleyBars.of(sh)
        facts = dict(shapley_facts(sh))
        title = (
            "Shapley values of the evolved body changes "
            f"(agent #{facts['agent']} vs #{facts['baseline']})"
        )
        fig = plots.plot_shapley(
            s.values,
            s.stderr,
            s.names,
            ci_low=s.ci_low,
            ci_high=s.ci_high,
            unchanged=s.unchanged,
            title=title,
        )
        extra = [
            f"win rate of the original body {facts['value_empty']:.3f}, of the evolved body "
            f"{facts['value_full']:.3f}",
            f"estimator {facts['method']}",
            f"{facts['n_evaluations']:,} coalition evaluations",
        ]
        if s.unknown_stderr:
            extra.append(
                f"{s.unknown_stderr} parameter(s) without a standard error"
                + (f" ({s.no_bar} without an error bar)" if s.no_bar else "")
            )
        if s.unchanged.any():
            extra.append(f"grey: {int(s.unchanged.sum())} unchanged parameter(s) (value 0)")
        self.save(
            "shapley",
            fig,
            "Shapley value of each evolved body change: its contribution to the win "
            "probability of the evolved body (paper Fig. 6a); error bars: 95% intervals of "
            f"shapley.json; {', '.join(extra)}.",
        )

    def fig_ablation(self) -> None:
        ab = self.analysis.ablation
        if self.absent("ablation") or ab is None:
            return
        if not ab.curves:
            self.skip("ablation", "ablation.json holds no curves")
            return
        curves = {
            ABLATION_LABELS.get(k, k): (
                c.n_changes.astype(np.float64),
                c.win_rate,
                c.ci_low,
                c.ci_high,
            )
            for k, c in ab.curves.items()
        }
        st = ab.settings
        draw_value = ab.draw_value
        draws = (
            ""
            if draw_value is None
            else f"; a draw counts {plots.fraction_text(draw_value)} of a win"
        )
        self.save(
            "ablation",
            plots.plot_ablation(curves, draw_value=draw_value),
            "Win rate against the baseline agent as the evolved parameter values are "
            f"applied one by one in each order (agent #{st['agent']}'s controller vs baseline "
            f"#{st['baseline']}, {st['matches']} matches per body), with 95% confidence "
            f"bands{draws} (paper Fig. 6b).",
        )

    # -- evolution
    def fig_hparams(self) -> None:
        snaps = self.d.snapshot_frames
        if snaps.size == 0 or self.d.population is None:
            self.skip("hparams", "no population snapshots logged yet")
            return
        idx = even_indices(snaps.size, self.max_snapshots)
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
            "cumulative seconds per part of the loop at the latest log (time/*). The learner's "
            "updates run asynchronously beside the next control step (JAX dispatch): "
            "'learning' is the time to dispatch them, and the time the next actions wait for "
            "them is counted in 'acting'.",
        )

    def fig_scripted(self) -> None:
        from poem.analysis.competence import COMPETENCE
        from poem.runtime.executor import OPPONENT_KINDS

        names = {
            "win": "eval/{}/win",
            "best_win": "eval/{}/best_win",
            "draw": "eval/{}/draw",
            "training": "scripted/{}/win",
        }
        curves = {}
        for kind in OPPONENT_KINDS:
            got = {}
            for key, pattern in names.items():
                m = self.d.metrics.get(pattern.format(kind))
                if m is not None and m.value.size:
                    got[key] = (self.per_agent(m.total_frames), m.value)
            if got:
                curves[kind] = got
        if not curves:
            self.skip(
                "scripted",
                "no scripted evaluation or warm-up match was logged "
                "(run.scripted_eval_every_frames, league.warmup)",
            )
            return
        self.save(
            "scripted",
            plots.plot_scripted(curves, threshold=COMPETENCE, xlabel=self.steps_label),
            "Against the scripted opponents: the run's own evaluations of every agent "
            "(run.scripted_eval_every_frames; policy means, fixed seeds), mean and best agent, "
            "and the win share of its warm-up matches in training (league.warmup; sampled "
            f"actions, the training platform). The line at {COMPETENCE:.0%} is the time to "
            "competence's threshold.",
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


def body_summary(genotype: Genotype, physics: PhysicsConfig) -> dict[str, float]:
    """Mass, width, height and centre-of-mass height of a body's rest pose
    (:func:`poem.analysis.morphology.body_summary`)."""
    from poem.analysis.morphology import body_summary as summary

    return summary(genotype, physics)
