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
``plot_shapley``         Shapley values with 95% error bars, sorted                  Fig. 6a
``plot_ablation``        win rate as evolved parameters are applied in an order      Fig. 6b
``plot_win_rates``       win/draw/loss shares of evaluation match-ups with CIs       §3.1
=======================  ==========================================================  =========

Units: training time is in training steps per agent (the paper's x axis: the environment
frames of the whole population divided by its number of agents; ``poem report`` does the
division, :func:`steps_label` names it), Elo in rating points, relative changes are fractions
on input and shown in percent, win rates are probabilities in [0, 1]. A curve of a single
logged point (a run with one snapshot) is drawn as a marker on an axis around that point.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import EngFormatter, MaxNLocator, PercentFormatter

from poem.learner.config import HPARAM_SPEC

SUBPOPULATIONS = ("body_fixed", "body_improving")
"""Sub-population names, in drawing order."""
SUBPOP_COLOURS = {"body_fixed": "#d62728", "body_improving": "#1f77b4"}
"""Red for body-fixed, blue for body-improving agents, as in the paper's Fig. 5."""
SUBPOP_LABELS = {"body_fixed": "body-fixed", "body_improving": "body-improving"}

_POSITIVE, _NEGATIVE = "#2a9d8f", "#e76f51"
_UNCHANGED = "#9e9e9e"

STEPS_LABEL = "training steps per agent"
"""Default x label of the training-time axes (the caller passes per-agent steps)."""


def steps_label(n_agents: int | None) -> str:
    """The x label of training time in per-agent steps, saying how they were obtained."""
    if n_agents is None or n_agents <= 1:
        return STEPS_LABEL + " (environment frames)"
    return f"{STEPS_LABEL} (environment frames of all {n_agents} agents ÷ {n_agents})"


# ---------------------------------------------------------------------------------- helpers
def _axes(ax: Axes | None, figsize: tuple[float, float]) -> tuple[Figure, Axes]:
    if ax is not None:
        return ax.figure, ax  # type: ignore[return-value]
    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.add_subplot()


def _steps_axis(ax: Axes, label: str | None = STEPS_LABEL) -> None:
    ax.xaxis.set_major_formatter(EngFormatter(sep=""))
    if label:
        ax.set_xlabel(label)


def _point_range(x0: float) -> tuple[float, float]:
    """An x range around a single time point (matplotlib's default, ±5% or ±0.05 at 0, reads
    "−40m..20m" with the engineering formatter)."""
    pad = max(0.1 * abs(x0), 1.0)
    return x0 - pad, x0 + pad


def _point_box(x0: float, fraction: float) -> np.ndarray:
    """[x0 − h, x0 + h] with h = ``fraction`` of :func:`_point_range`'s width around ``x0``."""
    lo, hi = _point_range(x0)
    h = (hi - lo) * fraction
    return np.array([x0 - h, x0 + h])


def _fit_single_point(ax: Axes, xs: Sequence[np.ndarray]) -> bool:
    """Give ``ax`` a sensible x range when all of ``xs`` is one time point; True if it did."""
    finite = [np.asarray(x, np.float64)[np.isfinite(x)] for x in xs]
    finite = [x for x in finite if x.size]
    if not finite:
        return False
    allx = np.concatenate(finite)
    if float(allx.max() - allx.min()) > 0.0:
        return False
    ax.set_xlim(*_point_range(float(allx[0])))
    ax.xaxis.set_major_locator(MaxNLocator(nbins=5, integer=True))
    return True


def _check_subpop(ids: Sequence[str], subpop: Mapping[str, str], where: str) -> None:
    for agent in ids:
        if agent not in subpop:
            raise ValueError(f"{where}: agent {agent!r} has no entry in subpop")
        if subpop[agent] not in SUBPOPULATIONS:
            raise ValueError(
                f"{where}: subpop[{agent!r}] = {subpop[agent]!r}; expected one of {SUBPOPULATIONS}"
            )


def _names(names: Sequence[str], n: int, where: str) -> list[str]:
    names = [str(x) for x in names]
    if len(names) != n:
        raise ValueError(f"{where}: got {len(names)} names for {n} parameters; expected one each")
    return names


def _vector(x, where: str, name: str, n: int | None = None) -> np.ndarray:
    v = np.asarray(x, dtype=np.float64)
    if v.ndim != 1 or (n is not None and v.shape[0] != n):
        want = f"({n},)" if n is not None else "a 1-D array"
        raise ValueError(f"{where}: {name} has shape {v.shape}, expected {want}")
    return v


def save_figure(fig: Figure, path: str | Path, dpi: int = 100) -> Path:
    """Write ``fig`` (format from the suffix, PNG by default); returns the path."""
    p = Path(path)
    if not p.suffix:
        p = p.with_suffix(".png")
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=dpi)
    return p


def _mean_curve(curves: list[tuple[np.ndarray, np.ndarray]], n_grid: int = 400):
    """Mean over agents on a common grid.

    An agent counts from its first rating on; after its last update its rating is held (a
    rating stays valid until it changes), so the mean does not jump where curves end.
    """
    lo = min(float(t[0]) for t, _ in curves)
    hi = max(float(t[-1]) for t, _ in curves)
    all_t = np.unique(np.concatenate([t for t, _ in curves]))
    grid = all_t if all_t.size <= n_grid else np.linspace(lo, hi, n_grid)
    stacked = np.stack([np.interp(grid, t, y, left=np.nan, right=y[-1]) for t, y in curves])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns stay NaN
        return grid, np.nanmean(stacked, axis=0)


# ---------------------------------------------------------------------------------- Fig. 5a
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
def plot_shapley(
    values: np.ndarray,
    stderr: np.ndarray | None,
    names: Sequence[str],
    ax: Axes | None = None,
    *,
    z: float = 1.96,
    ci_low: np.ndarray | None = None,
    ci_high: np.ndarray | None = None,
    unchanged: np.ndarray | None = None,
    title: str = "Shapley values of the evolved body changes",
) -> Figure:
    """Shapley value of each body change, sorted descending, with 95% error bars (Fig. 6a).

    ``values`` (P,) are contributions to the win probability (they sum to v(all) − v(∅)).
    Error bars: the intervals ``ci_low``/``ci_high`` (P,) where given and finite (e.g. the
    Student-t 95% intervals of ``shapley.json``, the numbers ``poem shapley`` prints), else
    ±z·``stderr`` (P,) (the default z = 1.96: normal 95% intervals); None for neither: no bars.
    ``unchanged`` (P,) bool marks parameters whose evolved value equals the original one
    (their Shapley value is exactly 0): they are listed below the changed ones, greyed out and
    labelled "(unchanged)", without a bar or error bar. The largest value is on top; one bar
    patch per parameter.
    """
    where = "plot_shapley"
    v = _vector(values, where, "values")
    n = v.shape[0]
    labels = _names(names, n, where)
    se = None if stderr is None else _vector(stderr, where, "stderr", n)
    if se is not None and np.any(se < 0):
        raise ValueError(f"{where}: stderr must be >= 0")
    if (ci_low is None) != (ci_high is None):
        raise ValueError(f"{where}: give both ci_low and ci_high, or neither")
    lo = None if ci_low is None else _vector(ci_low, where, "ci_low", n)
    hi = None if ci_high is None else _vector(ci_high, where, "ci_high", n)
    same = np.zeros(n, bool) if unchanged is None else np.asarray(unchanged, dtype=bool).reshape(-1)
    if same.shape != (n,):
        raise ValueError(f"{where}: unchanged has shape {same.shape}, expected ({n},)")
    # per parameter: [below, above] the value; NaN: no bar
    err = np.full((2, n), np.nan)
    if se is not None:
        err[:] = z * se
    from_ci = np.zeros(n, bool)
    if lo is not None and hi is not None:
        from_ci = np.isfinite(lo) & np.isfinite(hi)
        err[0, from_ci] = np.maximum(v - lo, 0.0)[from_ci]
        err[1, from_ci] = np.maximum(hi - v, 0.0)[from_ci]
    err[:, same] = np.nan
    # changed parameters by descending value, then the unchanged ones (in genotype order)
    order = np.concatenate(
        [np.flatnonzero(~same)[np.argsort(-v[~same], kind="stable")], np.flatnonzero(same)]
    )
    fig, ax = _axes(ax, (8, 0.27 * n + 1.6))
    y = np.arange(n)
    vals = np.where(same, 0.0, v)[order]
    colours = [_UNCHANGED if same[i] else (_POSITIVE if v[i] >= 0 else _NEGATIVE) for i in order]
    has_err = np.isfinite(err[:, order]).all(axis=0)
    ax.barh(y, vals, color=colours, height=0.7)
    if has_err.any():
        ax.errorbar(
            vals[has_err],
            y[has_err],
            xerr=err[:, order][:, has_err],
            fmt="none",
            ecolor="black",
            elinewidth=1.0,
            capsize=2.5,
        )
    ax.set_yticks(y, [labels[i] + (" (unchanged)" if same[i] else "") for i in order], fontsize=9)
    for tick, i in zip(ax.get_yticklabels(), order, strict=True):
        if same[i]:
            tick.set_color(_UNCHANGED)
    ax.invert_yaxis()
    ax.axvline(0.0, color="black", lw=0.8)
    xlabel = "Shapley value (contribution to win probability)"
    shown = has_err & ~same[order]
    if shown.any():
        if from_ci[order][shown].all():
            xlabel += "\nerror bars: 95% intervals"
        elif not from_ci[order][shown].any():
            xlabel += f"\nerror bars: ±{z:g} standard errors"
        else:
            xlabel += f"\nerror bars: 95% intervals (±{z:g} standard errors where none)"
    if same.any():
        xlabel += f"\ngrey: {int(same.sum())} unchanged parameter(s), value 0 by definition"
    ax.set_xlabel(xlabel)
    ax.set_title(title)
    ax.grid(axis="x", alpha=0.3)
    return fig


# ---------------------------------------------------------------------------------- Fig. 6b
def plot_ablation(
    curves: Mapping[str, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]],
    ax: Axes | None = None,
    *,
    reference: float | None = None,
    reference_label: str = "reference",
    draw_value: float | None = None,
    title: str = "Applying evolved body changes in order",
) -> Figure:
    """Win rate as evolved parameter values are applied one by one in an order (Fig. 6b).

    Args:
      curves: label (e.g. "Shapley, descending") → (n_changes (K,), win_rate (K,), lo (K,),
        hi (K,)): after applying the first n_changes parameters of the ordering, the win rate
        against the fixed baseline agent and its confidence interval.
      reference: an optional horizontal line (e.g. the body-fixed agent's win rate).
      draw_value: how much of a win a draw counts in the win rates (``poem ablation``: ½),
        said in the y label; None: not said.

    Draws one line (with a shaded interval) per curve, plus the reference line if given.
    """
    where = "plot_ablation"
    if not curves:
        raise ValueError(f"{where}: curves is empty; expected at least one curve")
    fig, ax = _axes(ax, (8, 5))
    for label, curve in curves.items():
        if len(curve) != 4:
            raise ValueError(
                f"{where}: curves[{label!r}] has {len(curve)} arrays; expected "
                "(n_changes, win_rate, lo, hi)"
            )
        n = _vector(curve[0], where, f"curves[{label!r}] n_changes")
        w, lo, hi = (
            _vector(c, where, f"curves[{label!r}] {k}", n.shape[0])
            for c, k in zip(curve[1:], ("win_rate", "lo", "hi"), strict=True)
        )
        (line,) = ax.plot(n, w, marker="o", ms=3.5, lw=1.8, label=label)
        ax.fill_between(n, lo, hi, color=line.get_color(), alpha=0.2, lw=0)
    if reference is not None:
        ax.axhline(reference, color="grey", ls="--", lw=1.0, label=reference_label)
    ax.set_xlabel("number of evolved parameter values applied")
    ylabel = "win rate against the baseline agent"
    if draw_value is not None:
        ylabel += f"\n(draws count {fraction_text(draw_value)})"
    ax.set_ylabel(ylabel)
    ax.set_ylim(0.0, 1.0)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="best", frameon=False)
    return fig


def fraction_text(x: float) -> str:
    """½, ¼, ... for the simple fractions of a draw's credit, else the number."""
    return {0.0: "0", 0.5: "½", 1.0: "1", 0.25: "¼", 0.75: "¾"}.get(float(x), f"{x:g}")


# ---------------------------------------------------------------------------------- §3.1
def plot_win_rates(
    results: Mapping[str, tuple[float, float, float]],
    intervals: Mapping[str, tuple[float, float]] | None = None,
    ax: Axes | None = None,
    *,
    title: str = "Evaluation matches",
) -> Figure:
    """Stacked bars of win / draw / loss shares per match-up, with the win rate's interval.

    Args:
      results: match-up label (e.g. "best improving vs best fixed") → (wins, draws, losses),
        counts or shares; each row is normalised to sum to 1.
      intervals: label → (lo, hi) confidence interval of the win rate (e.g. Wilson 95% from
        ``poem.analysis.stats``), drawn as an error bar at the end of the win segment.

    Draws three bar patches per match-up.
    """
    where = "plot_win_rates"
    if not results:
        raise ValueError(f"{where}: results is empty")
    labels = list(results)
    rows = np.array([[float(x) for x in results[k]] for k in labels])
    if rows.shape[1] != 3 or np.any(rows < 0) or np.any(rows.sum(axis=1) <= 0):
        raise ValueError(
            f"{where}: each result must be (wins, draws, losses) >= 0 with a positive sum"
        )
    shares = rows / rows.sum(axis=1, keepdims=True)
    fig, ax = _axes(ax, (8, 0.55 * len(labels) + 1.8))
    y = np.arange(len(labels))
    left = np.zeros(len(labels))
    for j, (name, colour) in enumerate(
        (("win", "#2a9d8f"), ("draw", "#bdbdbd"), ("loss", "#e76f51"))
    ):
        ax.barh(y, shares[:, j], left=left, color=colour, height=0.6, label=name)
        left = left + shares[:, j]
    for i, k in enumerate(labels):
        ax.text(
            0.01,
            y[i],
            f"{100 * shares[i, 0]:.0f}%",
            va="center",
            ha="left",
            fontsize=9,
            color="white",
            fontweight="bold",
        )
        if intervals is not None and k in intervals:
            lo, hi = intervals[k]
            ax.errorbar(
                shares[i, 0],
                y[i],
                xerr=[[shares[i, 0] - lo], [hi - shares[i, 0]]],
                fmt="none",
                ecolor="black",
                elinewidth=1.2,
                capsize=3,
            )
    ax.set_yticks(y, labels, fontsize=10)
    ax.invert_yaxis()
    ax.set_xlim(0.0, 1.0)
    ax.xaxis.set_major_formatter(PercentFormatter(xmax=1.0, decimals=0))
    ax.set_xlabel("share of matches")
    ax.set_title(title)
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), frameon=False, fontsize=9)
    return fig
