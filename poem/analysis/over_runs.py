"""The body analyses of a study gathered over its runs (paper §3.2, Fig. 5c and Fig. 6b).

Per run (:func:`run_body_analyses`, read from the run directory, never written):

* ``shapley``: the Shapley values of the run's top evolved body, from its ``shapley.json``
  (``poem shapley RUN``), with each value's 95% interval from that run's own budget;
* ``ablation``: its three ablation curves, from ``ablation.json`` (``poem ablation RUN``);
* ``body_spread``: how far the body-improving agents' bodies are apart over training, from the
  league log's population snapshots: at each snapshot, the standard deviation across agents of
  each parameter's change relative to the body-fixed value (Fig. 5c's band), and its mean over
  the parameters. The paper: "initially the variance is high, but by 1.5e9 steps it is
  negligible".

A file made at another checkpoint than the run's latest, or for other agents than the run's top
body-improving one against its top body-fixed one (``poem shapley``'s defaults), is left out and
the run's ``notes`` say why: the study's statistics are of the latest agents' top evolved
bodies. Runs whose games credit a draw differently (``--draw-value``) are on different scales:
each summary keeps the runs of the first run's draw value and counts the others in
``left_out``. Nothing is written into the runs (reading a league log may leave SQLite's
``-wal`` / ``-shm`` files beside it, as any reader does).

Over runs (:func:`shapley_over_runs`, :func:`ablation_over_runs`, :func:`spread_over_runs`):

* each parameter's mean Shapley value with a Student-t 95% interval across runs, the number of
  runs where it ranks in the top 3 of the changed parameters, and where its value is positive;
* each order's mean ablation curve with its interval across runs, and whether the descending
  Shapley order beats both others (the area under each curve, i.e. its mean win rate over the
  0…n changes; paired differences across runs; the paper's Fig. 6b ordering);
* the body spread on a common grid of fractions of each run's budget, mean and range across runs.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from poem.analysis.ablation import ABLATION_NAME, ORDERS, AblationResult
from poem.analysis.body_game import SHAPLEY_NAME, ShapleyAnalysis
from poem.analysis.jsondoc import floats_json, read_json
from poem.analysis.stats import mean_interval
from poem.errors import UserError

if TYPE_CHECKING:
    from poem.store.rundir import RunDir

TOP_K = 3
"""A parameter "ranks high" in a run when it is among the run's ``TOP_K`` Shapley values."""

SPREAD_SNAPSHOTS = 41
"""At most this many population snapshots per run enter its body spread (evenly spaced)."""

SPREAD_GRID = np.linspace(0.0, 1.0, 21)
"""Fractions of a run's budget at which the body spreads of the runs are compared."""


def even_indices(n: int, k: int) -> np.ndarray:
    """At most ``k`` (≥ 2) indices of range(n), evenly spaced, first and last included."""
    if n <= max(k, 2):
        return np.arange(n)
    return np.unique(np.round(np.linspace(0, n - 1, max(k, 2))).astype(np.int64))


def _read(path: Path, what: str, reader: Any) -> tuple[Any, str | None]:
    """``reader`` of the JSON file ``path``, or (None, why) when it is absent or unreadable."""
    if not path.is_file():
        return None, None
    try:
        return reader(read_json(path, what), source=str(path)), None
    except UserError as exc:
        return None, f"{path.name} left out: {exc}"


def run_body_analyses(
    run: RunDir,
    checkpoint: str,
    agents: tuple[int, int],
    names: Sequence[str],
    total_frames: int,
) -> dict[str, Any]:
    """The per-run entries ``shapley``, ``ablation`` (each None when absent or left out),
    ``body_spread`` and ``notes`` of run directory ``run`` (module docstring); ``agents`` are
    the run's top body-improving and top body-fixed agents, ``names`` the body parameters,
    ``total_frames`` the run's budget (the spread's time axis)."""
    notes: list[str] = []
    names = list(names)
    top, baseline = agents

    def usable(doc: Any, file: str) -> bool:
        if doc is None:
            return False
        why = None
        if doc.checkpoint != checkpoint:
            why = f"computed at checkpoint {doc.checkpoint}, the run's latest is {checkpoint}"
        elif (int(doc.settings["agent"]), int(doc.settings["baseline"])) != (top, baseline):
            why = (
                f"of agent #{doc.settings['agent']} against #{doc.settings['baseline']}, not "
                f"the run's top body-improving agent #{top} against its top body-fixed #{baseline}"
            )
        elif list(doc.names) != names:
            why = "names other body parameters than the run's"
        if why:
            notes.append(f"{file} left out: {why}")
        return why is None

    sh, why = _read(run.path / SHAPLEY_NAME, "Shapley file", ShapleyAnalysis.from_json)
    notes += [why] if why else []
    shapley = None
    if usable(sh, SHAPLEY_NAME):
        shapley = {
            "agent": int(sh.settings["agent"]),
            "baseline": int(sh.settings["baseline"]),
            "evaluations": int(sh.result.n_evaluations),
            "episodes": int(sh.settings["episodes"]),
            "draw_value": sh.draw_value,
            "values": {n: float(v) for n, v in zip(names, sh.values, strict=True)},
            "ci_low": dict(zip(names, floats_json(sh.ci_low), strict=True)),
            "ci_high": dict(zip(names, floats_json(sh.ci_high), strict=True)),
            "players": list(sh.players),
        }
    ab, why = _read(run.path / ABLATION_NAME, "ablation file", AblationResult.from_json)
    notes += [why] if why else []
    ablation = None
    if usable(ab, ABLATION_NAME):
        ablation = {
            "matches": int(ab.settings["matches"]),
            "draw_value": ab.draw_value,
            "curves": {k: [float(x) for x in ab.curves[k].win_rate] for k in ORDERS},
        }
    return {
        "shapley": shapley,
        "ablation": ablation,
        "body_spread": body_spread(run.league_path, total_frames),
        "notes": notes,
    }


def body_spread(league: Path, total_frames: int) -> dict[str, list[float]]:
    """``frames``, ``fraction`` (of ``total_frames``) and ``spread``: the mean over parameters of
    the standard deviation across the body-improving agents of each parameter's relative change,
    at up to :data:`SPREAD_SNAPSHOTS` of the population snapshots of the league log ``league``
    (empty lists when it logged none, or fewer than 2 body-improving agents)."""
    from poem.genotype import relative_change
    from poem.store.league import LeagueLog

    out: dict[str, list[float]] = {"frames": [], "fraction": [], "spread": []}
    with LeagueLog(league, readonly=True) as log:
        snaps = log.snapshot_frames()
        for f in snaps[even_indices(snaps.size, SPREAD_SNAPSHOTS)].tolist():
            agents = log.agents_at(int(f)).by_subpop("body_improving")
            if len(agents) < 2:
                continue
            rel = np.stack([relative_change(a.genotype) for a in agents])
            out["frames"].append(int(f))
            out["fraction"].append(float(f) / max(int(total_frames), 1))
            out["spread"].append(float(rel.std(axis=0, ddof=1).mean()))
    return out


def _same_draw_value(entries: list[dict[str, Any]]) -> tuple[list[dict[str, Any]], int]:
    """The entries whose ``draw_value`` is the first one's, and how many others there are."""
    keep = [e for e in entries if e.get("draw_value") == entries[0].get("draw_value")]
    return keep, len(entries) - len(keep)


def _mean_if_all(x: list[float | None]) -> float | None:
    """The mean of ``x``, or None when it is empty or holds a None."""
    known = [v for v in x if v is not None]
    return float(np.mean(known)) if known and len(known) == len(x) else None


def shapley_over_runs(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Each parameter's Shapley value over the runs that have one (module docstring), and the
    mean half-width of the runs' own 95% intervals (what each run's budget gives; ``None``
    where some run's interval is unbounded, as from a single sample)."""
    have = [r["shapley"] for r in rows if r.get("shapley")]
    if not have:
        return {"n_runs": 0}
    have, left_out = _same_draw_value(have)
    names = list(have[0]["values"])
    values = np.array([[s["values"][n] for n in names] for s in have])  # (runs, P)
    changed = np.array([[n in s["players"] for n in names] for s in have])
    top = np.zeros(values.shape, bool)
    for i, row in enumerate(values):  # the top k of the run's changed parameters
        ranked = np.argsort(-np.where(changed[i], row, -np.inf), kind="stable")
        top[i, ranked[: min(TOP_K, int(changed[i].sum()))]] = True
    params = {}
    for j, n in enumerate(names):
        half = [
            (s["ci_high"][n] - s["ci_low"][n]) / 2
            if s["ci_high"][n] is not None and s["ci_low"][n] is not None
            else None
            for s in have
            if n in s["players"]
        ]
        params[n] = {
            **mean_interval(values[:, j]),
            f"top{TOP_K}_runs": int(top[:, j].sum()),
            "positive_runs": int((values[:, j] > 0).sum()),
            "changed_runs": int(changed[:, j].sum()),
            "run_ci_halfwidth": _mean_if_all(half),
        }
    order = sorted(names, key=lambda n: -params[n]["mean"])
    return {
        "n_runs": len(have),
        "left_out": left_out,
        "draw_value": have[0].get("draw_value"),
        "top_k": TOP_K,
        "evaluations": sorted({s["evaluations"] for s in have}),
        "episodes": sorted({s["episodes"] for s in have}),
        "ranking": order,
        "parameters": params,
    }


def ablation_over_runs(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Each order's mean curve over the runs that have one, with its interval per number of
    changes (clipped to [0, 1]), and the descending order's area under the curve against each
    other order's (paired across runs)."""
    have = [r["ablation"] for r in rows if r.get("ablation")]
    if not have:
        return {"n_runs": 0}
    have, left_out = _same_draw_value(have)
    lengths = {len(a["curves"][k]) for a in have for k in ORDERS}
    if len(lengths) != 1:
        raise UserError(f"study: the runs' ablation curves have different lengths {lengths}")
    curves = {k: np.array([a["curves"][k] for a in have]) for k in ORDERS}  # (runs, n + 1)
    area = {k: c.mean(axis=1) for k, c in curves.items()}
    out: dict[str, Any] = {
        "n_runs": len(have),
        "left_out": left_out,
        "draw_value": have[0].get("draw_value"),
        "orders": {},
    }
    for k, c in curves.items():
        per_point = [mean_interval(c[:, i]) for i in range(c.shape[1])]
        out["orders"][k] = {
            "mean": [p["mean"] for p in per_point],
            "ci_low": [None if p["ci_low"] is None else max(p["ci_low"], 0.0) for p in per_point],
            "ci_high": [
                None if p["ci_high"] is None else min(p["ci_high"], 1.0) for p in per_point
            ],
            "area": mean_interval(area[k]),
        }
    desc = area["shapley_descending"]
    others = [k for k in ORDERS if k != "shapley_descending"]
    out["descending_minus"] = {k: mean_interval(desc - area[k]) for k in others}
    out["descending_best_runs"] = int(np.sum(np.all([desc > area[k] for k in others], axis=0)))
    return out


def spread_over_runs(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The runs' body spreads on :data:`SPREAD_GRID` (each run's series interpolated at those
    fractions of its budget, within the snapshots it logged): mean, min and max across runs."""
    series = [r["body_spread"] for r in rows if r.get("body_spread", {}).get("spread")]
    grid = SPREAD_GRID
    at = np.full((len(series), grid.size), np.nan)
    for i, s in enumerate(series):
        x, y = np.asarray(s["fraction"]), np.asarray(s["spread"])
        inside = (grid >= x[0]) & (grid <= x[-1])
        at[i, inside] = np.interp(grid[inside], x, y)
    at = at[np.isfinite(at).any(axis=1)]  # the runs with a point on the grid
    if not at.size:
        return {"n_runs": 0}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a grid point no run reaches: NaN
        mean, lo, hi = np.nanmean(at, 0), np.nanmin(at, 0), np.nanmax(at, 0)
    keep = np.isfinite(mean)
    return {
        "n_runs": int(at.shape[0]),
        "fraction": grid[keep].tolist(),
        "mean": mean[keep].tolist(),
        "min": lo[keep].tolist(),
        "max": hi[keep].tolist(),
        "runs_at": np.isfinite(at).sum(axis=0)[keep].tolist(),
    }
