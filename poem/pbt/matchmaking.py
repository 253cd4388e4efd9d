"""Random match-making over the whole population (paper §2.1.2). Pure functions of an rng.

"Each agent faces another agent chosen uniformly at random from the *whole population*": a match
is a player drawn uniformly from all N agents and an opponent drawn uniformly from the other
N − 1, so body-fixed and body-improving agents meet each other constantly and nobody plays
itself. Every ordered pair (a, b), a ≠ b, has probability 1 / (N (N − 1)).

Rows are ``(player, opponent)``; the match itself is symmetric, the order only says who was drawn
first (the loop may use it, e.g., for the starting side).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def _check_n_agents(n_agents: int) -> int:
    if isinstance(n_agents, bool) or not isinstance(n_agents, (int, np.integer)) or n_agents < 2:
        raise ValueError(
            f"n_agents must be an integer >= 2 (a match needs two agents), got {n_agents!r}"
        )
    return int(n_agents)


def sample_opponents(players: ArrayLike, n_agents: int, rng: np.random.Generator) -> np.ndarray:
    """(M,) int64 opponents: for each player, an agent uniform over the other ``n_agents − 1``."""
    n = _check_n_agents(n_agents)
    p = np.asarray(players)
    if p.ndim != 1:
        raise ValueError(f"players must be a 1-D array of agent ids, got shape {p.shape}")
    if p.size and (not np.issubdtype(p.dtype, np.integer) or p.min() < 0 or p.max() >= n):
        raise ValueError(f"players must be integer ids in [0, {n}), got {p.tolist()}")
    draws = rng.integers(0, n - 1, size=p.shape[0], dtype=np.int64)
    # Shift draws at or above the player by one: uniform over {0..n-1} \ {player}.
    opponents: np.ndarray = draws + (draws >= p)
    return opponents


def sample_matches(n_agents: int, n_matches: int, rng: np.random.Generator) -> np.ndarray:
    """(n_matches, 2) int64 ``(player, opponent)``: player uniform over all agents, opponent
    uniform over the rest (paper §2.1.2). Draws players first, then opponents."""
    n = _check_n_agents(n_agents)
    if isinstance(n_matches, bool) or not isinstance(n_matches, (int, np.integer)) or n_matches < 0:
        raise ValueError(f"n_matches must be an integer >= 0, got {n_matches!r}")
    players = rng.integers(0, n, size=int(n_matches), dtype=np.int64)
    opponents = sample_opponents(players, n, rng)
    return np.stack([players, opponents], axis=1)


def sample_match(n_agents: int, rng: np.random.Generator) -> tuple[int, int]:
    """One ``(player, opponent)`` pair, for refilling a single finished match slot.

    Same distribution as one row of :func:`sample_matches` (it is that, with ``n_matches=1``).
    """
    row = sample_matches(n_agents, 1, rng)[0]
    return int(row[0]), int(row[1])


def refill(
    slots: ArrayLike, finished: ArrayLike, n_agents: int, rng: np.random.Generator
) -> np.ndarray:
    """Replace the finished rows of a (S, 2) slot table with fresh matches; others unchanged.

    Args:
      slots: (S, 2) current ``(player, opponent)`` per concurrently running match slot.
      finished: (S,) bool, True where that slot's match has ended.
    Returns:
      A new (S, 2) int64 table; finished rows are redrawn in slot order.
    """
    table = np.array(slots, dtype=np.int64, copy=True)
    done = np.asarray(finished, dtype=bool)
    if table.ndim != 2 or table.shape[1] != 2:
        raise ValueError(f"slots must have shape (S, 2), got {table.shape}")
    if done.shape != (table.shape[0],):
        raise ValueError(f"finished must have shape ({table.shape[0]},), got {done.shape}")
    rows = np.flatnonzero(done)
    table[rows] = sample_matches(n_agents, rows.size, rng)
    return table
