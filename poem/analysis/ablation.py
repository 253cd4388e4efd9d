"""Ablation curves of the evolved body changes (paper §3.2, Fig. 6b; ``poem ablation``).

Starting from the original (body-fixed) body, the evolved parameter values are applied one at a
time in an order, giving 26 body variants for the ant (0, 1, …, 25 changes); each variant,
driven by the evolved agent's controller, plays M matches against the baseline agent. Three
orders (:data:`ORDERS`):

``shapley_descending``  by Shapley value, highest first (needs ``shapley.json``)
``shapley_ascending``   by Shapley value, lowest first
``magnitude``           by |relative change| from the original value, largest first — the
                        paper's heuristic baseline

A variant is a coalition of the body-change game (:class:`poem.analysis.body_game.BodyGame`,
here with m = ``endpoint_episodes`` = M), so the curves share its common random numbers (the
same M episode seeds for every variant), its deduplication (variants with the same body — the
first of every curve, and prefixes that differ only by unchanged parameters — are played once:
under common random numbers they would give identical results) and its SQLite cache. Agent,
baseline and action mode are taken from ``shapley.json`` so the curves belong to the analysed
game; so is the credit of a draw (``settings.draw_value``: the paper's 0, a share of matches
won, unless the Shapley game counted draws as ½; files written before it was recorded used ½).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from poem.analysis.body_game import BodyGame
from poem.analysis.jsondoc import JsonDoc
from poem.analysis.stats import win_rate_summary
from poem.errors import UserError
from poem.genotype import relative_change

ABLATION_NAME = "ablation.json"
ORDERS: tuple[str, ...] = ("shapley_descending", "shapley_ascending", "magnitude")
ABLATION_KEYS: tuple[str, ...] = ("run", "checkpoint", "settings", "names", "curves")
"""The top-level keys of ``ablation.json``; each curve holds ``order`` (parameter names),
``n_changes``, ``win_rate``, ``ci_low``, ``ci_high``, ``wins``, ``draws``, ``losses``."""


def ablation_orders(shapley_values: np.ndarray, rel_change: np.ndarray) -> dict[str, np.ndarray]:
    """The three parameter orders (index arrays of length n) of :data:`ORDERS`; ties keep
    ascending parameter order (stable sorts)."""
    v = np.asarray(shapley_values, np.float64)
    r = np.asarray(rel_change, np.float64)
    if v.shape != r.shape or v.ndim != 1:
        raise ValueError(f"shapley_values {v.shape} and rel_change {r.shape} must be equal 1-D")
    return {
        "shapley_descending": np.argsort(-v, kind="stable"),
        "shapley_ascending": np.argsort(v, kind="stable"),
        "magnitude": np.argsort(-np.abs(r), kind="stable"),
    }


def prefix_coalitions(order: np.ndarray) -> np.ndarray:
    """bool[n + 1, n]: row k holds the first k parameters of ``order``."""
    n = len(order)
    rows = np.zeros((n + 1, n), bool)
    for k in range(1, n + 1):
        rows[k] = rows[k - 1]
        rows[k, order[k - 1]] = True
    return rows


@dataclass(frozen=True)
class AblationCurve:
    """One order's curve: after the first ``n_changes[k]`` parameters of ``order`` are applied,
    the win rate against the baseline, its 95% interval and the match counts behind it; every
    array (n + 1,)."""

    order: tuple[str, ...]
    n_changes: np.ndarray  # (n + 1,)
    win_rate: np.ndarray
    ci_low: np.ndarray
    ci_high: np.ndarray
    wins: np.ndarray
    draws: np.ndarray
    losses: np.ndarray

    def to_json(self) -> dict[str, Any]:
        return {
            "order": list(self.order),
            "n_changes": self.n_changes.tolist(),
            "win_rate": self.win_rate.tolist(),
            "ci_low": self.ci_low.tolist(),
            "ci_high": self.ci_high.tolist(),
            "wins": self.wins.tolist(),
            "draws": self.draws.tolist(),
            "losses": self.losses.tolist(),
        }

    @classmethod
    def from_json(cls, data: Any, source: str = ABLATION_NAME) -> AblationCurve:
        d = JsonDoc.of(data, source)
        order = d.texts("order")
        k = len(order) + 1  # 0, 1, ..., n changes

        def ints(key: str) -> np.ndarray:
            v = np.asarray(d.integers(key), np.int64)
            if v.size != k:
                raise d.wrong_length(key, k, v.size)
            return v

        return cls(
            order=order,
            n_changes=ints("n_changes"),
            win_rate=d.floats("win_rate", size=k),
            ci_low=d.floats("ci_low", size=k),
            ci_high=d.floats("ci_high", size=k),
            wins=ints("wins"),
            draws=ints("draws"),
            losses=ints("losses"),
        )


@dataclass(frozen=True)
class AblationResult:
    """The ablation curves of one run at ``checkpoint`` (``poem ablation``), by order name
    (:data:`ORDERS`); ``names`` are the body parameters, ``settings`` the command's (matches,
    seed, seed_stream, agent, baseline, deterministic, draw_value). :meth:`to_json` is the
    content of ``ablation.json``; :meth:`from_json` reads it back."""

    run: str
    checkpoint: str
    settings: dict[str, Any]
    names: tuple[str, ...]
    curves: dict[str, AblationCurve]

    def to_json(self) -> dict[str, Any]:
        return {
            "run": self.run,
            "checkpoint": self.checkpoint,
            "settings": self.settings,
            "names": list(self.names),
            "curves": {k: c.to_json() for k, c in self.curves.items()},
        }

    @classmethod
    def from_json(cls, data: Any, source: str = ABLATION_NAME) -> AblationResult:
        """The result of an ``ablation.json`` document (:data:`ABLATION_KEYS`); a missing key,
        a value of the wrong type or a curve of the wrong length raise :class:`UserError`
        naming ``source`` and the key."""
        d = JsonDoc.of(data, source)
        names = d.texts("names")
        st = d.doc("settings")
        for key in ("agent", "baseline", "matches"):
            st.integer(key)
        if st.has("draw_value"):
            st.number("draw_value")
        raw = d.doc("curves")
        curves = {str(k): AblationCurve.from_json(raw.doc(k)) for k in raw.data}
        for k, c in curves.items():
            if len(c.order) != len(names) or set(c.order) != set(names):
                raise UserError(f"{source}: curves.{k}.order is not an order of names")
        return cls(
            run=d.text("run"),
            checkpoint=d.text("checkpoint"),
            settings=dict(st.data),
            names=names,
            curves=curves,
        )

    @property
    def draw_value(self) -> float | None:
        """The credit of a draw in the win rates: ``settings.draw_value``, else inferred from a
        curve's counts ((win_rate · n − wins) / draws, where there are draws); None when
        unknown."""
        v = self.settings.get("draw_value")
        if isinstance(v, int | float) and not isinstance(v, bool):
            return float(v)
        for c in self.curves.values():
            has = np.flatnonzero(c.draws > 0)
            if has.size:
                k = int(has[0])
                n = c.wins[k] + c.draws[k] + c.losses[k]
                return round(float((c.win_rate[k] * n - c.wins[k]) / c.draws[k]), 6)
        return None


def ablation_curves(game: BodyGame, shapley_values: np.ndarray) -> dict[str, AblationCurve]:
    """The three curves of :data:`ORDERS`, all variants of all curves evaluated in one batch.

    ``game`` should have ``episodes == endpoint_episodes`` (= M), so every variant gets M
    matches; ``shapley_values`` (n_players,) orders the Shapley curves.
    """
    if game.episodes != game.endpoint_episodes:
        raise UserError(
            "ablation_curves: the game must use the same number of episodes for "
            "every variant (episodes == endpoint_episodes)"
        )
    values = np.asarray(shapley_values, np.float64)
    if values.shape != (game.n_players,):
        raise UserError(f"shapley_values has shape {values.shape}, expected ({game.n_players},)")
    orders = ablation_orders(values, relative_change(game.evolved, game.original))
    rows = {name: prefix_coalitions(order) for name, order in orders.items()}
    results = game.results(np.concatenate(list(rows.values())))
    out: dict[str, AblationCurve] = {}
    for k, (name, order) in enumerate(orders.items()):
        part = results[k * (game.n_players + 1) : (k + 1) * (game.n_players + 1)]
        sums = [
            win_rate_summary(r.wins, r.draws, r.losses, draw_value=game.draw_value) for r in part
        ]
        out[name] = AblationCurve(
            order=tuple(game.names[i] for i in order),
            n_changes=np.arange(game.n_players + 1),
            win_rate=np.array([s.win_rate for s in sums]),
            ci_low=np.array([s.ci_low for s in sums]),
            ci_high=np.array([s.ci_high for s in sums]),
            wins=np.array([r.wins for r in part]),
            draws=np.array([r.draws for r in part]),
            losses=np.array([r.losses for r in part]),
        )
    return out
