"""The HTML report of a run (``poem report RUN``): every figure of a run in one page.

:func:`build_report` reads only the run directory — ``config.yaml``, ``league.sqlite`` (through
:class:`poem.store.LeagueLog`, read-only, so it works while a run is training), checkpoint
manifests, and the analysis results ``shapley.json``, ``ablation.json`` and ``evaluation.json``
where they exist — and writes ``RUN/report/index.html`` with one PNG per figure beside it. The
page is self-contained: inline CSS, no scripts, images by relative path; copy the ``report/``
folder anywhere and it still displays. Nothing is loaded from the network.

Modules: :mod:`~poem.viz.report.data` (the run directory and its typed analysis results),
:mod:`~poem.viz.report.figures` (:class:`FigureBuilder`, one PNG per figure),
:mod:`~poem.viz.report.tables` (the analysis results as rows),
:mod:`~poem.viz.report.page` (the HTML page).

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

Analysis files are read as the typed results of the commands that write them (their
``from_json``); a file that is not valid JSON or does not fit its type is listed in the page's
notes as unreadable (with the key that is missing or wrong), and its figures are left out:

``evaluation.json`` (``poem evaluate``, :class:`poem.analysis.evaluate.RunEvaluation`)
    the head-to-heads ``evolved_vs_fixed``, ``transplant_vs_fixed`` and
    ``transplant_vs_all_fixed`` (labels, counts, win rate with its 95% interval, mean length,
    why matches ended), the pooled ``transplant_vs_population`` test, ``settings``,
    ``total_frames``, ``checkpoint``, and ``body``: the original and evolved body's width,
    height, mass and centre-of-mass height and their relative changes.
``shapley.json`` (``poem shapley``, :class:`poem.analysis.body_game.ShapleyAnalysis`)
    the Shapley value, standard error (``null``: infinite, no bar) and 95% interval (drawn as
    the error bars and printed in the table; where ``null``: ±1.96·stderr) of each parameter
    of ``names``; the parameters not in ``players`` are drawn greyed out as "unchanged"; the
    agent, baseline, estimator, evaluations, samples, episodes, v(∅), v(N) and noise in the
    caption and table.
``ablation.json`` (``poem ablation``, :class:`poem.analysis.ablation.AblationResult`)
    one curve per order (win rate and its 95% interval after each number of changes, and the
    order of the parameters applied); the orders of :mod:`poem.analysis.ablation` get
    readable labels (:data:`ABLATION_LABELS`). The agent, baseline and matches per body are in
    the caption, the credit of a draw (``settings.draw_value``, else inferred from a curve's
    counts) in the y label.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from poem.atomic import write_text_atomic
from poem.viz.report.data import ANALYSIS_FILES, Analysis, RunData, load_analysis, load_run_data
from poem.viz.report.figures import FIGURE_FILES, RENDERED, FigureBuilder
from poem.viz.report.page import Page
from poem.viz.report.tables import ABLATION_LABELS

__all__ = [
    "ABLATION_LABELS",
    "ANALYSIS_FILES",
    "FIGURE_FILES",
    "RENDERED",
    "REPORT_INDEX",
    "Analysis",
    "FigureBuilder",
    "Page",
    "Report",
    "RunData",
    "build_report",
    "load_analysis",
    "load_run_data",
]

REPORT_INDEX = "index.html"
"""The page's file name in the report folder."""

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
    data = load_run_data(Path(run))
    try:
        target = Path(out) if out is not None else data.path / "report"
        target.mkdir(parents=True, exist_ok=True)
        analysis = load_analysis(data.path)
        notes = list(data.notes)
        notes += [
            f"{name} could not be read: {why}; its figures and tables are left out"
            for name, why in analysis.unreadable.items()
        ]
        b = FigureBuilder(
            data,
            analysis,
            target,
            log,
            render=render,
            max_snapshots=max_snapshots,
            max_grid=max_grid,
            dpi=dpi,
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # tight layouts of tiny smoke runs
            b.make_all()
        for key, name in FIGURE_FILES.items():  # no stale figure of an earlier report
            if key not in b.figures and (target / name).is_file():
                (target / name).unlink()
        page = Page(b).render(notes)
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
