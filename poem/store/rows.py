"""The rows of a run's league log as types: a finished match (:class:`MatchRow`, whose fields
are the ``matches`` table's columns), ratings and metric series, pair counts, coalition values."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from poem.errors import UserError
from poem.sim.rules import ENDED_REASONS

REASONS: tuple[str, ...] = ENDED_REASONS
"""Why a match ended (:class:`poem.sim.rules.Reason`, by name)."""


@dataclass(frozen=True, slots=True)
class MatchRow:
    """One finished match, as logged.

    Attributes:
      id: match index, unique and increasing over the run (assigned by the caller).
      step: the loop's step when the match finished; total_frames: the run's frame clock.
      wall_time: seconds since the epoch.
      agent_a, agent_b: agent ids; body_a, body_b: their body ids at the time.
      outcome: side a's score (:attr:`poem.sim.rules.Outcome.score`: +1 a won, 0 draw, −1 b
        won).
      reason: one of :data:`REASONS`.
      length: control steps played.
      return_a, return_b: undiscounted episode returns.
      rating_*_before/after: Elo ratings around this match's update.
    """

    id: int
    step: int
    total_frames: int
    wall_time: float
    agent_a: int
    agent_b: int
    body_a: str
    body_b: str
    outcome: int
    reason: str
    length: int
    return_a: float
    return_b: float
    rating_a_before: float
    rating_a_after: float
    rating_b_before: float
    rating_b_after: float

    def __post_init__(self) -> None:
        if self.outcome not in (-1, 0, 1):
            raise UserError(f"match {self.id}: outcome must be -1, 0 or 1, got {self.outcome!r}")
        if self.reason not in REASONS:
            raise UserError(
                f"match {self.id}: reason must be one of {REASONS}, got {self.reason!r}"
            )
        if self.agent_a == self.agent_b:
            raise UserError(f"match {self.id}: agent_a == agent_b == {self.agent_a}")

    @property
    def winner(self) -> int | None:
        """The winning agent's id, or None for a draw."""
        return {1: self.agent_a, -1: self.agent_b}.get(self.outcome)


class RatingsHistory(NamedTuple):
    """Ratings over time: ``ratings[t, k]`` is agent ``agent_ids[k]``'s rating at
    ``total_frames[t]`` (NaN where it was not logged)."""

    total_frames: np.ndarray
    agent_ids: np.ndarray
    ratings: np.ndarray


class MetricSeries(NamedTuple):
    """One metric's values, sorted by ``total_frames``; each (T,)."""

    total_frames: np.ndarray
    wall_time: np.ndarray
    value: np.ndarray


class OutcomeCounts(NamedTuple):
    """Matches of one ordered pair of agents (a on side a, b on side b) by result: side a's
    wins, the draws and side b's wins."""

    a_wins: int
    draws: int
    b_wins: int

    @property
    def n(self) -> int:
        return self.a_wins + self.draws + self.b_wins


class CoalitionValue(NamedTuple):
    """A cached coalition value: mean ``value`` over ``n`` evaluations, plus free-form ``meta``."""

    key: str
    value: float
    n: int
    meta: dict[str, Any]


_COLUMN_TYPES: dict[str, Any] = {"int": np.int64, "float": np.float64, "str": object}


def _match_columns() -> dict[str, Any]:
    """The ``matches`` table's columns and their numpy dtypes: :class:`MatchRow`'s fields, and
    after ``outcome`` the derived ``winner`` (:attr:`MatchRow.winner`; NULL for a draw)."""
    cols: dict[str, Any] = {}
    for f in dataclasses.fields(MatchRow):
        cols[f.name] = _COLUMN_TYPES[str(f.type)]
        if f.name == "outcome":
            cols["winner"] = np.int64
    return cols


_MATCH_DTYPES = _match_columns()
MATCH_COLUMNS: tuple[str, ...] = tuple(_MATCH_DTYPES)
"""The columns of the ``matches`` table, in order."""
_CASTS = {np.int64: int, np.float64: float, object: str}


def _match_values(row: MatchRow) -> tuple[Any, ...]:
    """``row`` as the values of :data:`MATCH_COLUMNS`, as SQLite takes them."""
    values = []
    for name, dtype in _MATCH_DTYPES.items():
        v = getattr(row, name)
        values.append(None if v is None else _CASTS[dtype](v))
    return tuple(values)
