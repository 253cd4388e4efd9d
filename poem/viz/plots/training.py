"""Figures of training: Elo (Fig. 5a, 5b), body parameters (Fig. 5c), body change (Fig. 2d)
and the realised hyperparameters."""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import EngFormatter, MaxNLocator, PercentFormatter

from poem.learner.config import HPARAM_SPEC
from poem.viz.plots.common import (
    _NEGATIVE,
    _POSITIVE,
    STEPS_LABEL,
    SUBPOP_COLOURS,
    SUBPOP_LABELS,
    SUBPOPULATIONS,
    _axes,
    _check_subpop,
    _fit_single_point,
    _mean_curve,
    _names,
    _point_box,
    _steps_axis,
    _vector,
)


def plot_elo(
    frames: Mapping[str, tuple[np.ndarray, np.ndarray]],
    subpop: Mapping[str, str],
    ax: Axes | None = None,
    *,
    mean: bool = True,
    title: str = "Elo ratings during training",
    xlabel: str = STEPS_LABEL,
) -> Figure:
    """Elo of every agent over training, coloured by sub-population (paper Fig. 5a).

    Args:
      frames: agent id → (steps (T_i,), ratings (T_i,)): the agent's Elo after each of its
        rating updates, steps increasing (training steps per agent, as labelled by ``xlabel``).
        Agents may have different time grids (e.g. agents created by inheritance start later).
      subpop: agent id → "body_fixed" | "body_improving".
      mean: also draw each sub-population's mean rating (bold). The mean is taken on a common
        grid, each agent interpolated linearly from its first rating on and held constant
        after its last one.
      xlabel: the x axis label (say what the steps are).

    Draws one thin line per agent plus one bold line per sub-population present; a curve of a
    single point gets a marker (a line through one point is invisible).
    """
    if not frames:
        raise ValueError("plot_elo: frames is empty; expected at least one agent's curve")
    _check_subpop(list(frames), subpop, "plot_elo")
    fig, ax = _axes(ax, (9, 5.5))
    for group in SUBPOPULATIONS:
        ids = [a for a in frames if subpop[a] == group]
        if not ids:
            continue
        colour = SUBPOP_COLOURS[group]
        curves = []
        for k, agent in enumerate(ids):
            t = _vector(frames[agent][0], "plot_elo", f"frames[{agent!r}] steps")
            y = _vector(frames[agent][1], "plot_elo", f"frames[{agent!r}] ratings", t.shape[0])
            if t.size == 0:
                continue
            curves.append((t, y))
            ax.plot(
                t,
                y,
                color=colour,
                lw=0.8,
                alpha=0.35,
                marker="o" if t.size == 1 else None,
                ms=4,
                label=f"{SUBPOP_LABELS[group]} agents (n={len(ids)})" if k == 0 else None,
            )
        if mean and curves:
            grid, m = _mean_curve(curves)
            ax.plot(
                grid,
                m,
                color=colour,
                lw=2.8,
                marker="o" if grid.size == 1 else None,
                ms=8,
                label=f"{SUBPOP_LABELS[group]} mean",
            )
    _steps_axis(ax, xlabel)
    _fit_single_point(ax, [frames[a][0] for a in frames])
    ax.set_ylabel("Elo rating (points)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="best", frameon=False)
    return fig


# ---------------------------------------------------------------------------------- Fig. 5b
def plot_elo_histogram(
    final_ratings: Mapping[str, float],
    subpop: Mapping[str, str],
    ax: Axes | None = None,
    *,
    bins: int = 20,
    title: str = "Final Elo ratings",
) -> Figure:
    """Histogram of agents' final Elo ratings by sub-population, shared bins (paper Fig. 5b).

    A dashed line marks the best agent of each sub-population (the paper compares the top
    agents). Draws ``bins`` bar patches per sub-population present.
    """
    if not final_ratings:
        raise ValueError("plot_elo_histogram: final_ratings is empty")
    if bins < 1:
        raise ValueError(f"plot_elo_histogram: bins must be >= 1, got {bins!r}")
    _check_subpop(list(final_ratings), subpop, "plot_elo_histogram")
    fig, ax = _axes(ax, (8, 5))
    values = np.array([float(v) for v in final_ratings.values()])
    if not np.all(np.isfinite(values)):
        raise ValueError("plot_elo_histogram: final_ratings contains NaN or Inf")
    lo, hi = float(values.min()), float(values.max())
    if hi - lo < 1e-9:
        lo, hi = lo - 1.0, hi + 1.0
    edges = np.linspace(lo, hi, bins + 1)
    for group in SUBPOPULATIONS:
        r = np.array([float(v) for a, v in final_ratings.items() if subpop[a] == group])
        if r.size == 0:
            continue
        colour = SUBPOP_COLOURS[group]
        ax.hist(
            r,
            bins=list(edges),
            color=colour,
            alpha=0.55,
            edgecolor="white",
            linewidth=0.5,
            label=f"{SUBPOP_LABELS[group]} (n={r.size})",
        )
        best = float(r.max())
        ax.axvline(
            best, color=colour, ls="--", lw=1.5, label=f"best {SUBPOP_LABELS[group]}: {best:.0f}"
        )
    ax.set_xlabel("Elo rating (points)")
    ax.set_ylabel("number of agents")
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_title(title)
    ax.legend(loc="best", frameon=False)
    return fig


# ---------------------------------------------------------------------------------- Fig. 5c
def plot_body_parameters(
    frames: np.ndarray,
    rel_change: np.ndarray,
    names: Sequence[str],
    fig: Figure | None = None,
    *,
    band: tuple[float, float] = (0.1, 0.9),
    cap: float | None = 0.1,
    ncols: int = 5,
    kind: str = "panels",
    title: str = "Body parameters of the body-improving population",
    xlabel: str = STEPS_LABEL,
) -> Figure:
    """Body parameters over training relative to their body-fixed values (paper Fig. 5c).

    Args:
      frames: (T,) training steps of the snapshots (per agent, as labelled by ``xlabel``).
      rel_change: (T, n_agents, P) (value − body-fixed value) / |body-fixed value| of each
        agent's parameters at each snapshot (``poem.genotype.relative_change``); NaN where an
        agent has no body at that time.
      names: (P,) parameter names.
      band: quantiles across agents of the shaded band (default the 10–90% band).
      cap: the mutation bound (±10%) drawn as dashed lines; None for none.
      kind: "panels" — small multiples, one panel per parameter with the population mean and
        the band (the paper's view); "heatmap" — one image, the mean change per parameter
        (rows) over time (columns), on a diverging scale.
      xlabel: the x axis label.

    With a single snapshot (T = 1) the panels show the mean as a marker and the band as a
    short box around it.
    """
    where = "plot_body_parameters"
    t = _vector(frames, where, "frames")
    x = np.asarray(rel_change, dtype=np.float64)
    if x.ndim != 3 or x.shape[0] != t.shape[0]:
        raise ValueError(
            f"{where}: rel_change has shape {x.shape}, expected (T={t.shape[0]}, n_agents, P)"
        )
    labels = _names(names, x.shape[2], where)
    if not 0.0 <= band[0] < band[1] <= 1.0:
        raise ValueError(f"{where}: band must be quantiles 0 <= lo < hi <= 1, got {band!r}")
    if kind not in ("panels", "heatmap"):
        raise ValueError(f"{where}: kind must be 'panels' or 'heatmap', got {kind!r}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # snapshots without any body: NaN
        mean = 100 * np.nanmean(x, axis=1)  # (T, P), percent
        lo = 100 * np.nanquantile(x, band[0], axis=1)
        hi = 100 * np.nanquantile(x, band[1], axis=1)
    p = x.shape[2]
    if kind == "heatmap":
        if fig is None:
            fig = Figure(figsize=(10, 0.32 * p + 2.0), layout="constrained")
        ax = fig.add_subplot()
        limit = 100 * cap if cap else max(float(np.nanmax(np.abs(mean))), 1e-9)
        edges = _cell_edges(t)
        mesh = ax.pcolormesh(
            edges,
            np.arange(p + 1) - 0.5,
            mean.T,
            cmap="RdBu_r",
            vmin=-limit,
            vmax=limit,
            shading="flat",
        )
        ax.set_yticks(np.arange(p), labels, fontsize=9)
        ax.invert_yaxis()
        _steps_axis(ax, xlabel)
        _fit_single_point(ax, [t])
        cbar = fig.colorbar(mesh, ax=ax, pad=0.01)
        cbar.set_label("mean change relative to body-fixed value (%)")
        ax.set_title(title)
        return fig
    ncols = max(1, min(ncols, p))
    nrows = -(-p // ncols)
    if fig is None:
        fig = Figure(figsize=(2.5 * ncols + 0.6, 1.9 * nrows + 0.9), layout="constrained")
    axes = fig.subplots(nrows, ncols, sharex=True, sharey=True, squeeze=False)
    single = t.size == 1
    if single:  # one snapshot: the band as a short box around the point
        box = _point_box(float(t[0]), 1 / 8)
    for i, ax in enumerate(axes.flat):
        if i >= p:
            ax.set_axis_off()
            continue
        xs, y0, y1 = (
            (box, np.repeat(lo[:, i], 2), np.repeat(hi[:, i], 2))
            if single
            else (t, lo[:, i], hi[:, i])
        )
        ax.fill_between(
            xs,
            y0,
            y1,
            color=SUBPOP_COLOURS["body_improving"],
            alpha=0.25,
            lw=0,
            label=f"{100 * band[0]:.0f}–{100 * band[1]:.0f}% of agents",
        )
        ax.plot(
            t,
            mean[:, i],
            color=SUBPOP_COLOURS["body_improving"],
            lw=1.8,
            marker="o" if single else None,
            ms=5,
            label="mean",
        )
        ax.axhline(0.0, color="black", lw=0.6)
        if cap:
            for s in (-1, 1):
                ax.axhline(
                    100 * s * cap,
                    color="grey",
                    lw=0.8,
                    ls="--",
                    label=f"bound (±{100 * cap:.0f}%)" if s == 1 else None,
                )
        ax.set_title(labels[i], fontsize=9)
        ax.tick_params(labelsize=8)
        ax.xaxis.set_major_formatter(EngFormatter(sep=""))
        ax.yaxis.set_major_formatter(PercentFormatter(decimals=0))
        ax.grid(alpha=0.25)
    _fit_single_point(axes.flat[0], [t])  # shared x: one call sets every panel
    handles, hlabels = axes.flat[0].get_legend_handles_labels()
    # the bottom row's middle panel carries the x label (a figure-level supxlabel would collide
    # with the legend below the panels)
    axes[-1, (ncols - 1) // 2].set_xlabel(xlabel, fontsize=11)
    fig.legend(handles, hlabels, loc="outside lower center", ncols=3, frameon=False, fontsize=10)
    fig.suptitle(title, fontsize=13)
    fig.supylabel("change relative to body-fixed value", fontsize=11)
    return fig


LOG_HPARAMS = tuple(n for n, s in HPARAM_SPEC.items() if not s.complement)
"""Hyperparameters drawn on a log axis by :func:`plot_hparams` (those mutated in log space)."""


def plot_hparams(
    frames: np.ndarray,
    values: Mapping[str, np.ndarray],
    subpop: Sequence[str],
    fig: Figure | None = None,
    *,
    band: tuple[float, float] = (0.1, 0.9),
    ncols: int = 3,
    title: str = "Hyperparameters over training",
    xlabel: str = STEPS_LABEL,
) -> Figure:
    """The realised learner hyperparameters over training, per sub-population: the median over
    agents and a band of quantiles (default 10–90%), one panel per hyperparameter.

    Args:
      frames: (T,) training steps of the population snapshots (as labelled by ``xlabel``).
      values: hyperparameter name → (T, n_agents) values (NaN: no value at that snapshot).
      subpop: (n_agents,) "body_fixed" | "body_improving" of each column.
      band: quantiles across agents of the shaded band.

    Rates, costs and the target period (:data:`LOG_HPARAMS`) are on a log axis, γ and λ on a
    linear one. A single snapshot is drawn as a marker with a short box for the band.
    """
    where = "plot_hparams"
    t = _vector(frames, where, "frames")
    if not values:
        raise ValueError(f"{where}: values is empty; expected at least one hyperparameter")
    groups = np.asarray(list(subpop))
    for g in groups.tolist():
        if g not in SUBPOP_COLOURS:
            raise ValueError(
                f"{where}: unknown sub-population {g!r}; expected one of "
                f"{', '.join(SUBPOPULATIONS)}"
            )
    arrays = {}
    for name, v in values.items():
        x = np.asarray(v, dtype=np.float64)
        if x.shape != (t.shape[0], groups.shape[0]):
            raise ValueError(
                f"{where}: values[{name!r}] has shape {x.shape}, expected "
                f"(T={t.shape[0]}, n_agents={groups.shape[0]})"
            )
        arrays[name] = x
    if not 0.0 <= band[0] < band[1] <= 1.0:
        raise ValueError(f"{where}: band must be quantiles 0 <= lo < hi <= 1, got {band!r}")
    names = list(arrays)
    ncols = max(1, min(ncols, len(names)))
    nrows = -(-len(names) // ncols)
    if fig is None:
        fig = Figure(figsize=(3.6 * ncols + 0.6, 2.5 * nrows + 1.0), layout="constrained")
    axes = fig.subplots(nrows, ncols, sharex=True, squeeze=False)
    single = t.size == 1
    xs = _point_box(float(t[0]), 1 / 8) if single else t
    for i, ax in enumerate(axes.flat):
        if i >= len(names):
            ax.set_axis_off()
            continue
        name = names[i]
        for g in SUBPOPULATIONS:
            cols = groups == g
            if not cols.any():
                continue
            x = arrays[name][:, cols]
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # snapshots without a value
                med = np.nanmedian(x, axis=1)
                lo = np.nanquantile(x, band[0], axis=1)
                hi = np.nanquantile(x, band[1], axis=1)
            y0, y1 = (np.repeat(lo, 2), np.repeat(hi, 2)) if single else (lo, hi)
            ax.fill_between(
                xs,
                y0,
                y1,
                color=SUBPOP_COLOURS[g],
                alpha=0.2,
                lw=0,
                label=f"{SUBPOP_LABELS[g]} {100 * band[0]:.0f}–{100 * band[1]:.0f}%",
            )
            ax.plot(
                t,
                med,
                color=SUBPOP_COLOURS[g],
                lw=1.8,
                marker="o" if single else None,
                ms=5,
                label=f"{SUBPOP_LABELS[g]} median (n={int(cols.sum())})",
            )
        finite = arrays[name][np.isfinite(arrays[name])]
        if name in LOG_HPARAMS and finite.size and bool((finite > 0).all()):
            ax.set_yscale("log")
        ax.set_title(name, fontsize=10)
        ax.tick_params(labelsize=8)
        ax.xaxis.set_major_formatter(EngFormatter(sep=""))
        ax.grid(alpha=0.25)
    _fit_single_point(axes.flat[0], [t])
    handles, hlabels = axes.flat[0].get_legend_handles_labels()
    axes[-1, (ncols - 1) // 2].set_xlabel(xlabel, fontsize=11)
    fig.legend(handles, hlabels, loc="outside lower center", ncols=4, frameon=False, fontsize=9)
    fig.suptitle(title, fontsize=13)
    return fig


def _cell_edges(t: np.ndarray) -> np.ndarray:
    if t.size == 1:
        return _point_box(float(t[0]), 1 / 4)
    mid = (t[1:] + t[:-1]) / 2
    return np.concatenate([[t[0] - (mid[0] - t[0])], mid, [t[-1] + (t[-1] - mid[-1])]])


# ---------------------------------------------------------------------------------- Fig. 2d
def plot_body_change(
    rel_change: np.ndarray,
    names: Sequence[str],
    ax: Axes | None = None,
    *,
    cap: float | None = 0.1,
    sort: bool = False,
    title: str = "Evolved body: change per parameter",
) -> Figure:
    """Horizontal bars of one body's change per parameter relative to the body-fixed body.

    ``rel_change`` (P,) are fractions ((value − body-fixed) / |body-fixed|), shown in percent,
    in genotype order from the top (``sort=True``: by change, largest increase on top). One bar
    per parameter (parameters whose body-fixed value is 0 have a bar of length 0).
    """
    where = "plot_body_change"
    v = 100 * _vector(rel_change, where, "rel_change")
    labels = _names(names, v.shape[0], where)
    order = np.argsort(-v, kind="stable") if sort else np.arange(v.shape[0])
    fig, ax = _axes(ax, (8, 0.27 * v.shape[0] + 1.6))
    y = np.arange(v.shape[0])
    vals = v[order]
    ax.barh(y, vals, color=[_POSITIVE if x >= 0 else _NEGATIVE for x in vals], height=0.7)
    ax.set_yticks(y, [labels[i] for i in order], fontsize=9)
    ax.invert_yaxis()
    ax.axvline(0.0, color="black", lw=0.8)
    if cap:
        for s in (-1, 1):
            ax.axvline(
                100 * s * cap,
                color="grey",
                lw=0.8,
                ls="--",
                label=f"mutation bound (±{100 * cap:.0f}%)" if s == 1 else None,
            )
        ax.legend(loc="lower right", frameon=False, fontsize=9)
        ax.set_xlim(-100 * cap * 1.15, 100 * cap * 1.15)
    ax.xaxis.set_major_formatter(PercentFormatter(decimals=0))
    ax.set_xlabel("change relative to body-fixed value")
    ax.set_title(title)
    ax.grid(axis="x", alpha=0.3)
    return fig


# ---------------------------------------------------------------------------------- Fig. 6a


SCRIPTED_CURVES: dict[str, dict[str, object]] = {
    "win": dict(
        label="evaluation: win share, mean over agents", color="#1f77b4", lw=1.8, marker="o", ms=3
    ),
    "best_win": dict(
        label="evaluation: the best agent's win share", color="#1f77b4", lw=1.0, ls="--"
    ),
    "draw": dict(label="evaluation: draw share, mean over agents", color="0.45", lw=1.0, ls=":"),
    "training": dict(label="training matches: win share", color="#e76f51", lw=0.8, alpha=0.7),
}
"""The curves of :func:`plot_scripted` (key → line style): the run's scripted evaluations
(``eval/<kind>/win|best_win|draw``) and its warm-up matches (``scripted/<kind>/win``)."""


def plot_scripted(
    curves: Mapping[str, Mapping[str, tuple[np.ndarray, np.ndarray]]],
    fig: Figure | None = None,
    *,
    threshold: float | None = None,
    title: str = "Against the scripted opponents",
    xlabel: str = STEPS_LABEL,
) -> Figure:
    """Win and draw shares against the scripted opponents over training, one panel per
    opponent kind.

    Args:
      curves: opponent kind → curve key of :data:`SCRIPTED_CURVES` → (steps, shares in [0, 1]),
        both (T,).
      threshold: a reference share drawn on the ``standing`` panel (the competence threshold).
    """
    where = "plot_scripted"
    if not curves:
        raise ValueError(f"{where}: curves is empty; expected at least one opponent kind")
    for kind, by_key in curves.items():
        bad = [k for k in by_key if k not in SCRIPTED_CURVES]
        if bad or not by_key:
            raise ValueError(
                f"{where}: curves[{kind!r}] has keys {list(by_key)}; expected a non-empty "
                f"subset of {list(SCRIPTED_CURVES)}"
            )
    if fig is None:
        fig = Figure(figsize=(3.6 * len(curves) + 0.4, 3.2), layout="constrained")
    axes = fig.subplots(1, len(curves), squeeze=False)[0]
    for ax, (kind, by_key) in zip(axes, curves.items(), strict=True):
        xs = []
        for key, (steps, share) in by_key.items():
            x = _vector(steps, where, f"{kind}/{key} steps")
            y = _vector(share, where, f"{kind}/{key} shares", x.shape[0])
            ax.plot(x, y, **SCRIPTED_CURVES[key])
            xs.append(x)
        if threshold is not None and kind == "standing":
            ax.axhline(threshold, color="0.3", lw=0.8, ls="-.", label=f"{threshold:.0%}")
        ax.set_ylim(-0.03, 1.03)
        ax.yaxis.set_major_formatter(PercentFormatter(1.0))
        ax.set_title(f"vs {kind}", fontsize=10)
        ax.grid(alpha=0.3)
        _fit_single_point(ax, xs)
        _steps_axis(ax, None)
    axes[0].legend(fontsize=7, loc="best")
    fig.supxlabel(xlabel, fontsize=10)
    fig.suptitle(title)
    return fig
