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
    order: tuple[str, ...]
    n_changes: np.ndarray  # (n + 1,)
    win_rate: np.ndarray
    ci_low: np.ndarray
    ci_high: np.ndarray
    wins: np.ndarray
    draws: np.ndarray
    losses: np.ndarray

    def to_dict(self) -> dict[str, Any]:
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
