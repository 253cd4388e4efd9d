"""Plots of a POEM run (paper Fig. 5 and Fig. 6) as pure functions of arrays.

Every function takes plain numpy arrays / dicts (no run-directory I/O: ``poem report`` reads the
SQLite log and JSON files and calls these), draws on ``ax`` when given (else on a new figure)
and returns the :class:`matplotlib.figure.Figure`. Figures are created with
``matplotlib.figure.Figure`` rather than ``pyplot``: no global figure registry, no backend
switch, and ``fig.savefig`` renders with Agg. :func:`save_figure` writes a PNG.

=======================  ==========================================================  =========
function                 shows                                                       paper
=======================  ==========================================================  =========
``plot_elo``             Elo of every agent over training, by sub-population, means  Fig. 5a
``plot_elo_histogram``   final Elo ratings, by sub-population                        Fig. 5b
``plot_body_parameters`` body parameters relative to body-fixed, mean + band, time   Fig. 5c
``plot_body_change``     the evolved body's change per parameter                     Fig. 2d
``plot_hparams``         realised hyperparameters per sub-population over training   —
``plot_scripted``        win and draw shares against the scripted opponents          —
``plot_shapley``         Shapley values with 95% error bars, sorted                  Fig. 6a
``plot_ablation``        win rate as evolved parameters are applied in an order      Fig. 6b
``plot_win_rates``       win/draw/loss shares of evaluation match-ups with CIs       §3.1
``plot_study_elo``       a study's runs: every agent's final Elo, by sub-population  §3.1
``plot_top_bodies``      a study's runs: each top evolved body's change per parameter §3.1
``plot_body_spread``     a study's runs: spread of the evolving bodies over training  Fig. 5c
=======================  ==========================================================  =========

Units: training time is in training steps per agent (the paper's x axis: the environment
frames of the whole population divided by its number of agents; ``poem report`` does the
division, :func:`steps_label` names it), Elo in rating points, relative changes are fractions
on input and shown in percent, win rates are probabilities in [0, 1]. A curve of a single
logged point (a run with one snapshot) is drawn as a marker on an axis around that point.

Modules: :mod:`~poem.viz.plots.training`, :mod:`~poem.viz.plots.analysis`,
:mod:`~poem.viz.plots.study`, and
:mod:`~poem.viz.plots.common` (what they share).
"""

from poem.viz.plots.analysis import fraction_text, plot_ablation, plot_shapley, plot_win_rates
from poem.viz.plots.common import (
    STEPS_LABEL,
    SUBPOP_COLOURS,
    SUBPOP_LABELS,
    SUBPOPULATIONS,
    save_figure,
    steps_label,
)
from poem.viz.plots.study import plot_body_spread, plot_study_elo, plot_top_bodies
from poem.viz.plots.training import (
    LOG_HPARAMS,
    plot_body_change,
    plot_body_parameters,
    plot_elo,
    plot_elo_histogram,
    plot_hparams,
    plot_scripted,
)

__all__ = [
    "LOG_HPARAMS",
    "STEPS_LABEL",
    "SUBPOPULATIONS",
    "SUBPOP_COLOURS",
    "SUBPOP_LABELS",
    "fraction_text",
    "plot_ablation",
    "plot_body_change",
    "plot_body_parameters",
    "plot_body_spread",
    "plot_elo",
    "plot_elo_histogram",
    "plot_hparams",
    "plot_scripted",
    "plot_shapley",
    "plot_study_elo",
    "plot_top_bodies",
    "plot_win_rates",
    "save_figure",
    "steps_label",
]
