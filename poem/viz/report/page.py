"""The HTML page of a run's report: :class:`Page` lays out the sections (overview, agents,
Elo, bodies, evaluation, Shapley, training, evolution, config) around the figures a
:class:`~poem.viz.report.figures.FigureBuilder` made. Self-contained: inline CSS, no scripts,
images by relative path."""

from __future__ import annotations

import datetime as _dt
import html
import math
from collections.abc import Iterable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

from poem.analysis.competence import (
    COMPETENCE,
    competence_text,
    recent_matches,
    time_to_competence,
)
from poem.store.rows import MetricSeries
from poem.viz import plots
from poem.viz.report.figures import FIGURE_FILES, FigureBuilder, body_summary
from poem.viz.report.tables import (
    MatchupRow,
    ShapleyBars,
    ablation_orders,
    matchup_rows,
    shapley_facts,
)

if TYPE_CHECKING:
    from poem.analysis.evaluate import RunEvaluation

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


def _competence(series: MetricSeries | None) -> str:
    """The overview's time to competence (:func:`poem.analysis.competence.time_to_competence`)."""
    text = competence_text(time_to_competence(series))
    return f"{text} (mean win share against the standing opponent ≥ {COMPETENCE:.0%})"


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


def _num(x: Any) -> float | None:
    """A finite number, or None (for a value that is absent or not a number)."""
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _pct(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:+.1f}%"


class Page:
    """The report's page from the figures (and data) of a :class:`FigureBuilder` that ran."""

    def __init__(self, b: FigureBuilder):
        self.b = b
        self.d = b.d
        self.analysis = b.analysis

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
        seed: Any = "–" if d.config is None else d.config.run.seed
        budget = None if d.config is None else d.config.league.total_frames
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
            ("time to competence", _competence(d.metrics.get("eval/standing/win"))),
            ("draws", recent_matches(d.league, frames).text()),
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
        for (a, b), c in self.d.match_pairs.items():
            sa, sb = sub.get(int(a)), sub.get(int(b))
            if sa is None or sb is None:
                continue
            wins, draws, losses = c.a_wins, c.draws, c.b_wins
            if (sa, sb) == ("body_fixed", "body_improving"):  # view from the improving side
                sa, sb, wins, losses = sb, sa, losses, wins
            k = counts.setdefault((sa, sb), [0, 0, 0])
            k[0] += wins
            k[1] += draws
            k[2] += losses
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
        if original is None:  # (a snapshot without agents)
            return '<section id="agents"><h2>Agents</h2></section>'
        ref = body_summary(original, d.physics)
        rows = []
        limit = 5
        shown_all = True
        for g in plots.SUBPOPULATIONS:
            members = sorted(d.agents(g), key=lambda a: (-a.rating, a.id))
            if len(members) > limit:
                shown_all = False
            for rank, a in enumerate(members[:limit], start=1):
                s = body_summary(a.genotype, d.physics)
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
        ev = self.analysis.evaluation
        head = '<section id="evaluation"><h2>Evaluation (§3.1)</h2>' + self.stale("evaluation.json")
        body = "" if ev is None else self._evaluation(ev)
        return head + (body or self.fig("evaluation")) + "</section>"

    def _evaluation(self, ev: RunEvaluation) -> str:
        parts: list[str] = []
        meta: list[tuple[str, Any]] = [
            ("checkpoint", ev.checkpoint),
            ("total_frames", f"{ev.total_frames:,}"),
        ]
        meta += [(k, v) for k, v in ev.settings.items() if not isinstance(v, (Mapping, list))]
        parts.append("<h3>Settings</h3>" + _kv_table(meta))

        def rate(r: MatchupRow) -> str:
            ci = f" [{100 * r.ci_low:.1f}, {100 * r.ci_high:.1f}]"
            return f"{100 * r.win_rate:.1f}%{ci}"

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
                        r.label,
                        r.n_matches,
                        r.wins,
                        r.draws,
                        r.losses,
                        rate(r),
                        "–" if r.mean_length is None else f"{r.mean_length:.0f}",
                        r.reasons,
                    )
                    for r in matchup_rows(ev)
                ],
                (False, True, True, True, True, True, True, False),
            )
        )
        parts.append(self.fig("evaluation"))
        original, evolved, rel = ev.body["original"], ev.body["evolved"], ev.body["relative"]
        brows = []
        for k, unit in (
            ("width", "m"),
            ("height", "m"),
            ("mass", "kg"),
            ("centre_of_mass_height", "m"),
        ):
            o, e = _num(original.get(k)), _num(evolved.get(k))
            if o is None and e is None:
                continue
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
        sh = self.analysis.shapley
        if sh is not None and "shapley" in self.b.figures:
            s = ShapleyBars.of(sh)
            rows = []
            for i in s.order():
                v = float(s.values[i])
                se = float(sh.stderr[i])
                lo, hi = float(s.ci_low[i]), float(s.ci_high[i])
                if math.isfinite(lo) and math.isfinite(hi):
                    ci = f"[{lo:+.4f}, {hi:+.4f}]"
                elif math.isfinite(se):
                    ci = f"[{v - 1.96 * se:+.4f}, {v + 1.96 * se:+.4f}]"
                else:
                    ci = "–"
                name = s.names[i] + (" (unchanged)" if s.unchanged[i] else "")
                rows.append((name, f"{v:+.4f}", f"{se:.4f}" if math.isfinite(se) else "–", ci))
            parts.append(_kv_table(shapley_facts(sh)))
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
        ab = self.analysis.ablation
        if ab is not None and "ablation" in self.b.figures:
            orders = ablation_orders(ab)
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
            + self.fig("scripted")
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
