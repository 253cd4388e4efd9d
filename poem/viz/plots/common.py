"""What the plots share: sub-population colours and labels, the steps axis, argument checks
and :func:`save_figure`."""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import EngFormatter, MaxNLocator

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
