"""Figures of the analyses: Shapley values (Fig. 6a), ablation curves (Fig. 6b) and the
evaluation's win rates (§3.1)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator, PercentFormatter

from poem.viz.plots.common import (
    _NEGATIVE,
    _POSITIVE,
    _UNCHANGED,
    _axes,
    _names,
    _vector,
)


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
