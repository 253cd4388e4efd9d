"""The HTML page of a study (``poem report DIR/study.json``): a ``poem study`` over k runs in
one page, built from ``study.json`` alone.

Sections: the paper's headline statistics with their binomial tests; one row per run (top-Elo
sub-population, Elo gap, top vs top, transplant, body change); and the figures, one PNG each
beside ``index.html`` in the report folder (default ``report/`` next to ``study.json``, or
``study_report/`` when that folder is a run directory, whose ``report/`` is the run's):

=========================  ================================================================
``study_elo.png``          every run's final Elo per agent, by sub-population (§3.1)
``study_bodies.png``       each run's top evolved body, change per parameter (§3.1)
``study_shapley.png``      mean Shapley value per parameter over runs, 95% intervals across
                           runs (Fig. 6a; needs the runs' ``shapley.json``)
``study_ablation.png``     mean ablation curves over runs with their intervals (Fig. 6b;
                           needs the runs' ``ablation.json``)
``study_spread.png``       spread of the body-improving bodies over training (Fig. 5c)
=========================  ================================================================

A figure whose data the study lacks is listed with the reason, as in a run's report.
"""

from __future__ import annotations

import datetime as _dt
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from poem.analysis.ablation import ORDERS
from poem.analysis.jsondoc import read_json
from poem.analysis.stats import interval_text, win_rate_text
from poem.analysis.study import HEADLINE, STUDY_NAME, Study
from poem.atomic import write_text_atomic
from poem.store.rundir import LEAGUE_NAME
from poem.viz import plots
from poem.viz.report.page import _CSS, _e, _kv_table, _pct, _subpop_cell, _table

TRANSPLANT_TOP = (
    "top vs top in the original body: the top body-improving controller in the unevolved body "
    "beats the top body-fixed agent"
)

STUDY_FIGURES = {
    "study_elo": "study_elo.png",
    "study_bodies": "study_bodies.png",
    "study_shapley": "study_shapley.png",
    "study_ablation": "study_ablation.png",
    "study_spread": "study_spread.png",
}
"""Figure key → file name in the study's report folder."""


@dataclass(frozen=True)
class StudyReport:
    """What :func:`build_study_report` wrote: the page, the figures, and the figures left out
    (key → why)."""

    index: Path
    figures: dict[str, Path]
    missing: dict[str, str]


def build_study_report(
    study_json: str | Path,
    out: str | Path | None = None,
    *,
    dpi: int = 100,
    log: Callable[[str], None] | None = None,
) -> StudyReport:
    """Write the page of the study in ``study_json`` (a ``study.json``, or the folder that holds
    one) to ``out`` (default ``report/`` beside it); a missing or malformed file raises
    :class:`UserError` naming it."""
    log = log or (lambda _msg: None)
    path = Path(study_json)
    if path.is_dir():
        path = path / STUDY_NAME
    # the statistics are recomputed from the checked rows, so a study.json written by an
    # earlier poem (without the body analyses over runs) still makes a page
    data = Study.from_json(read_json(path, "study file"), source=str(path)).to_json()
    if out is None:  # beside the study; not over a run's own report when it sits in a run
        beside_run = (path.parent / LEAGUE_NAME).exists()
        out = path.parent / ("study_report" if beside_run else "report")
    target = Path(out)
    target.mkdir(parents=True, exist_ok=True)
    figures: dict[str, Path] = {}
    missing: dict[str, str] = {}
    captions: dict[str, str] = {}

    def save(key: str, fig: Any, caption: str) -> None:
        figures[key] = plots.save_figure(fig, target / STUDY_FIGURES[key], dpi=dpi)
        captions[key] = caption
        log(f"poem report: wrote {figures[key]}")

    runs = data["runs"]
    labels = [Path(r["run"]).name or r["run"] for r in runs]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        if all("elo" in r for r in runs):
            save(
                "study_elo",
                plots.plot_study_elo([r["elo"] for r in runs], labels),
                "Final Elo of every agent in each run: red body-fixed, blue body-improving; "
                "circled: the best of each sub-population.",
            )
        else:
            missing["study_elo"] = "the study's rows have no per-agent Elo (an earlier poem)"
        names = list(runs[0]["parameters"])
        rel = np.array([[r["parameters"][n] for n in names] for r in runs])
        save(
            "study_bodies",
            plots.plot_top_bodies(rel, names),
            f"The top evolved body of each of the {len(runs)} runs: change of each parameter "
            "relative to the body-fixed ant (dots: runs; bars: the mean; dashed: ±10%).",
        )
        sh = data["shapley_over_runs"]
        if sh["n_runs"]:
            p = sh["parameters"]
            one = sh["n_runs"] == 1

            def bound(n: str, key: str) -> float:
                v = p[n][key]
                return np.nan if v is None else v

            save(
                "study_shapley",
                plots.plot_shapley(
                    np.array([p[n]["mean"] for n in names]),
                    None,
                    names,
                    ci_low=np.array([bound(n, "ci_low") for n in names]),
                    ci_high=np.array([bound(n, "ci_high") for n in names]),
                    unchanged=np.array([p[n]["changed_runs"] == 0 for n in names]),
                    title=f"Shapley values of the top evolved bodies, mean over {sh['n_runs']} "
                    "runs",
                ),
                f"Mean Shapley value of each parameter over {sh['n_runs']} runs"
                + ("" if one else ", with the Student-t 95% interval across runs")
                + " (paper Fig. 6a).",
            )
        else:
            missing["study_shapley"] = "no run has a shapley.json of its top body (poem shapley)"
        ab = data["ablation_over_runs"]
        if ab["n_runs"]:
            curves = {}
            for k in ORDERS:
                o = ab["orders"][k]
                m = np.asarray(o["mean"], np.float64)
                lo = np.array([m[i] if v is None else v for i, v in enumerate(o["ci_low"])])
                hi = np.array([m[i] if v is None else v for i, v in enumerate(o["ci_high"])])
                curves[k.replace("_", " ")] = (np.arange(m.size), m, lo, hi)
            save(
                "study_ablation",
                plots.plot_ablation(
                    curves,
                    draw_value=ab.get("draw_value"),
                    title=f"Applying evolved body changes in order, {ab['n_runs']} runs",
                ),
                f"Mean win rate over {ab['n_runs']} runs as the evolved parameter values are "
                "applied in each order, with the 95% interval across runs (paper Fig. 6b).",
            )
        else:
            missing["study_ablation"] = "no run has an ablation.json of its top body"
        sp = data["body_spread"]
        if sp["n_runs"]:
            save(
                "study_spread",
                plots.plot_body_spread(
                    sp["fraction"], sp["mean"], sp["min"], sp["max"], n_runs=sp["n_runs"]
                ),
                "Spread of the body-improving bodies over training: the mean over parameters of "
                "the standard deviation across agents of each one's relative change (paper "
                "Fig. 5c: the variance falls as the population converges).",
            )
        else:
            missing["study_spread"] = "no run logged population snapshots of its bodies"
    for key, name in STUDY_FIGURES.items():  # no stale figure of an earlier report
        if key not in figures and (target / name).is_file():
            (target / name).unlink()
    page = _page(data, path, figures, missing, captions)
    index = target / "index.html"
    write_text_atomic(index, page)
    log(f"poem report: wrote {index}")
    return StudyReport(index=index, figures=figures, missing=missing)


def _page(
    data: dict[str, Any],
    path: Path,
    figures: dict[str, Path],
    missing: dict[str, str],
    captions: dict[str, str],
) -> str:
    def fig(key: str) -> str:
        if key in figures:
            return (
                f'<figure id="fig-{key}"><img src="{_e(figures[key].name)}" '
                f'alt="{_e(captions[key])}"><figcaption>{_e(captions[key])}</figcaption></figure>'
            )
        name = STUDY_FIGURES[key]
        return f'<p class="note">Figure <code>{name}</code> not made: {_e(missing[key])}</p>'

    n = data["n_runs"]
    head = [
        (
            {**HEADLINE, "transplant_beats_fixed": TRANSPLANT_TOP}[k],
            f"{data[k]['runs']}/{data[k]['of']} ({100 * data[k]['fraction']:.0f}%), "
            f"p = {data[k]['p_value']:.3g}",
        )
        for k in (*HEADLINE, "transplant_beats_fixed")
    ]
    body = data["body_change"]
    head += [
        (f"mean change of the evolved bodies: {k.replace('_', ' ')}", _pct(v["mean"]))
        for k, v in body.items()
    ]
    spread = data["top_body_spread"]
    head.append(
        (
            "spread of the runs' top bodies (mean over parameters of the std across runs)",
            "– (one run)" if spread is None else f"{100 * spread:.1f}%",
        )
    )
    rows = [
        (
            r["run"],
            _subpop_cell("body_improving" if r["top_elo_is_body_improving"] else "body_fixed"),
            f"{r['elo_gap']:+.0f}",
            win_rate_text(r["evolved_vs_fixed"]),
            win_rate_text(r["transplant_vs_population"]),
            *(_pct(r["body_relative"].get(k)) for k in body),
            "; ".join(r.get("notes", ())) or "",
        )
        for r in data["runs"]
    ]
    table = _table(
        [
            "run",
            "top-Elo agent",
            "Elo gap",
            "top vs top",
            "transplant vs population",
            *(k.replace("_", " ") for k in body),
            "notes",
        ],
        rows,
        [False, False, True, True, True, *([True] * len(body)), False],
    )
    sh = data["shapley_over_runs"]
    shapley = ""
    if sh["n_runs"]:
        k = sh["top_k"]
        shapley = _table(
            ["parameter", "mean φ [95% CI over runs]", f"runs in top {k}", "φ > 0"],
            [
                (
                    name,
                    interval_text(sh["parameters"][name], "+.4f"),
                    f"{sh['parameters'][name][f'top{k}_runs']}/{sh['n_runs']}",
                    f"{sh['parameters'][name]['positive_runs']}/{sh['n_runs']}",
                )
                for name in sh["ranking"]
            ],
            [False, True, True, True],
        )
    ab = data["ablation_over_runs"]
    ablation = ""
    if ab["n_runs"]:
        ablation = _kv_table(
            [
                *(
                    (
                        f"{o.replace('_', ' ')}: mean win rate over the curve",
                        interval_text(v["area"], ".3f"),
                    )
                    for o, v in ab["orders"].items()
                ),
                *(
                    (f"descending minus {o.replace('_', ' ')}", interval_text(v, "+.3f"))
                    for o, v in ab["descending_minus"].items()
                ),
                (
                    "runs where descending Shapley is first",
                    f"{ab['descending_best_runs']}/{ab['n_runs']}",
                ),
            ]
        )
    now = _dt.datetime.now().strftime("%Y-%m-%d %H:%M")
    sections = (
        f'<section id="headline"><h2>The paper\'s statistics over {n} runs</h2>'
        + _kv_table(head)
        + "</section>"
        + f'<section id="runs"><h2>Runs</h2>{table}{fig("study_elo")}</section>'
        + f'<section id="bodies"><h2>Bodies</h2>{fig("study_bodies")}'
        + f"{fig('study_spread')}</section>"
        + f'<section id="shapley"><h2>Shapley values and ablation over runs</h2>{shapley}'
        + fig("study_shapley")
        + ablation
        + fig("study_ablation")
        + "</section>"
    )
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>POEM study: {n} runs</title><style>{_CSS}</style></head><body>"
        f"<header><h1>POEM study: {n} runs</h1><p>{_e(path)} · generated {_e(now)} by "
        f"<code>poem report</code></p></header><main>{sections}</main></body></html>\n"
    )
