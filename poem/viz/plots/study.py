"""Figures of a study over runs (``poem study``): every run's final Elo per sub-population, the
top evolved bodies' parameters across runs, and the spread of the evolving bodies over training.
The Shapley bars and ablation curves over runs reuse :func:`~poem.viz.plots.plot_shapley` and
:func:`~poem.viz.plots.plot_ablation`."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import PercentFormatter

from poem.viz.plots.common import SUBPOP_COLOURS, SUBPOP_LABELS, SUBPOPULATIONS, _axes, _names


def plot_study_elo(
    elo: Sequence[Mapping[str, Sequence[float]]],
    labels: Sequence[str],
    ax: Axes | None = None,
    *,
    title: str = "Final Elo of every agent, per run",
) -> Figure:
    """One column per run (``labels``): the final Elo of each agent (``elo[r][subpop]``), red
    for body-fixed and blue for body-improving, side by side; the best of each is outlined."""
    where = "plot_study_elo"
    if not elo:
        raise ValueError(f"{where}: no runs")
    names = _names(labels, len(elo), where)
    fig, ax = _axes(ax, (max(6.0, 0.55 * len(elo) + 2.5), 4.5))
    for k, sp in enumerate(SUBPOPULATIONS):
        shift = -0.15 if k == 0 else 0.15
        for r, run in enumerate(elo):
            y = np.asarray(run.get(sp, ()), np.float64)
            if not y.size:
                continue
            jitter = np.linspace(-0.06, 0.06, y.size) if y.size > 1 else np.zeros(1)
            ax.scatter(
                r + shift + jitter,
                y,
                s=14,
                color=SUBPOP_COLOURS[sp],
                alpha=0.7,
                label=SUBPOP_LABELS[sp] if r == 0 else None,
            )
            ax.scatter(
                [r + shift], [y.max()], s=60, facecolors="none", edgecolors=SUBPOP_COLOURS[sp]
            )
    ax.set_xticks(np.arange(len(elo)), names, rotation=45 if len(elo) > 6 else 0, ha="right")
    ax.set_ylabel("final Elo")
    ax.set_title(title)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(loc="best", frameon=False)
    return fig


def plot_top_bodies(
    rel_change: np.ndarray,
    names: Sequence[str],
    ax: Axes | None = None,
    *,
    cap: float | None = 0.1,
    title: str = "Top evolved body of each run: change per parameter",
) -> Figure:
    """``rel_change`` (runs, P): each run's top body-improving agent's relative change per
    parameter, one dot per run and the mean across runs as a bar; dashed: the ±``cap``
    mutation bounds."""
    where = "plot_top_bodies"
    x = np.asarray(rel_change, np.float64)
    if x.ndim != 2 or x.shape[0] == 0:
        raise ValueError(f"{where}: rel_change has shape {x.shape}, expected (runs ≥ 1, P)")
    labels = _names(names, x.shape[1], where)
    fig, ax = _axes(ax, (8, 0.27 * x.shape[1] + 1.6))
    y = np.arange(x.shape[1])
    mean = 100 * x.mean(axis=0)
    ax.barh(y, mean, height=0.6, color=SUBPOP_COLOURS["body_improving"], alpha=0.35)
    jitter = np.linspace(-0.2, 0.2, x.shape[0]) if x.shape[0] > 1 else np.zeros(1)
    for r in range(x.shape[0]):
        ax.scatter(100 * x[r], y + jitter[r], s=10, color=SUBPOP_COLOURS["body_improving"])
    if cap:
        for s in (-1, 1):
            ax.axvline(100 * s * cap, color="grey", ls="--", lw=0.8)
    ax.axvline(0.0, color="black", lw=0.8)
    ax.set_yticks(y, labels, fontsize=9)
    ax.invert_yaxis()
    ax.xaxis.set_major_formatter(PercentFormatter())
    ax.set_xlabel(f"change relative to the body-fixed value ({x.shape[0]} runs; bar: mean)")
    ax.set_title(title)
    ax.grid(axis="x", alpha=0.3)
    return fig


def plot_body_spread(
    fraction: Sequence[float],
    mean: Sequence[float],
    low: Sequence[float],
    high: Sequence[float],
    ax: Axes | None = None,
    *,
    n_runs: int | None = None,
    title: str = "Spread of the body-improving bodies over training",
) -> Figure:
    """The mean over parameters of the standard deviation across body-improving agents of each
    parameter's relative change, against the fraction of the run's budget: the mean over runs
    and the runs' range (the paper's Fig. 5c: the variance falls as the population converges)."""
    f, m, lo, hi = (np.asarray(a, np.float64) for a in (fraction, mean, low, high))
    if not (f.shape == m.shape == lo.shape == hi.shape) or f.ndim != 1 or f.size == 0:
        raise ValueError("plot_body_spread: fraction, mean, low and high must be equal 1-D")
    fig, ax = _axes(ax, (8, 4.2))
    colour = SUBPOP_COLOURS["body_improving"]
    ax.plot(100 * f, 100 * m, marker="o", ms=3, color=colour, label="mean over runs")
    ax.fill_between(100 * f, 100 * lo, 100 * hi, color=colour, alpha=0.2, lw=0, label="range")
    ax.xaxis.set_major_formatter(PercentFormatter())
    ax.yaxis.set_major_formatter(PercentFormatter())
    ax.set_xlabel("training, share of the run's budget")
    ax.set_ylabel("spread across agents\n(mean std of the relative changes)")
    ax.set_title(title + (f", {n_runs} runs" if n_runs else ""))
    ax.legend(loc="best", frameon=False)
    ax.set_ylim(bottom=0.0)
    ax.grid(alpha=0.3)
    return fig
