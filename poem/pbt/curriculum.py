"""Warm-up opponents and curricula of the training loop (issue "learning to sumo").

The paper's loop plays only population opponents at a fixed difficulty; both options here are
off by default and change nothing unless configured.

* :class:`WarmupConfig` — with probability ``probability`` a new match's side b is a scripted
  opponent (:mod:`poem.sim.scripted`) instead of an agent, while side a's agent has fewer than
  ``until_frames`` frames. Scripted matches train side a only; they are not rated (Elo) and not
  written to the league's match table; their outcomes are logged as metrics
  (``scripted/<kind>/win|draw|loss``).
* :class:`CurriculumConfig` — every agent has a *progress* p ∈ [0, 1]; a match's start distance
  and its scripted opponent's strength are ``easy + p·(final − easy)``, with p of side a (the
  mean of both sides' p in a match between agents). p follows the agent's frames (``mode
  "frames"``: p = frames / frames_to_final) or its recent results (``mode "win_rate"``: p grows
  by ``step`` whenever the agent has won at least ``win_rate`` of its last ``window`` matches,
  and the window starts afresh).

The curriculum's state (progress and recent results per agent) is a plain dict saved in every
checkpoint.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from poem.sim.scripted import SCRIPTED

CURRICULUM_MODES = ("off", "frames", "win_rate")


@dataclass(frozen=True)
class WarmupConfig:
    """Scripted warm-up opponents; see the module docstring (default off)."""

    probability: float = 0.0
    """Chance that a new match's opponent is scripted (0: the paper's loop, population only)."""
    kinds: tuple[str, ...] = ("standing", "random", "charger")
    """Scripted opponents to draw from, uniformly (see ``poem.sim.scripted.SCRIPTED``)."""
    until_frames: int = 0
    """Only while side a's agent has processed fewer frames than this; 0 for the whole run."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.probability <= 1.0:
            raise ValueError(
                f"league.warmup.probability must be in [0, 1], got {self.probability!r}"
            )
        bad = [k for k in self.kinds if k not in SCRIPTED]
        if bad or not self.kinds:
            raise ValueError(
                f"league.warmup.kinds must be a non-empty subset of {SCRIPTED}, "
                f"got {list(self.kinds)!r}"
            )
        if self.until_frames < 0:
            raise ValueError("league.warmup.until_frames must be >= 0")

    def active(self, frames: np.ndarray) -> np.ndarray:
        """bool per agent frame count: may this agent get a scripted opponent now?"""
        frames = np.asarray(frames)
        on = np.full(frames.shape, self.probability > 0)
        return on & (frames < self.until_frames) if self.until_frames else on


@dataclass(frozen=True)
class CurriculumConfig:
    """Start distance and scripted-opponent strength widened over training (default off)."""

    mode: str = "off"
    """"off", "frames" (progress follows the agent's frames) or "win_rate" (its results)."""
    start_distance: tuple[float, float] = (2.0, 2.0)
    """(easy, final) torso–torso start distance, metres; the final one is the game's."""
    opponent_strength: tuple[float, float] = (1.0, 1.0)
    """(easy, final) strength in [0, 1] of scripted opponents."""
    platform_half_size: tuple[float, float] | None = None
    """(easy, final) platform half size, metres, or None for the arena's throughout; the final
    one must be the game's (``sumo.arena.half_size``) and neither may exceed it. A smaller
    platform is a rule (see :meth:`poem.sim.batch.MatchBatch.reset`): a torso is out once its
    centre passes ``half_size − out_margin`` and the observed corners move in; the compiled
    platform, and what videos show, keep the arena's size."""
    frames_to_final: int = 1_000_000
    """Mode "frames": the agent's frames at which progress reaches 1."""
    win_rate: float = 0.6
    """Mode "win_rate": the share of wins in the window that advances the progress."""
    window: int = 20
    """Mode "win_rate": matches per window."""
    step: float = 0.1
    """Mode "win_rate": progress added each time the window's win rate is reached."""

    def __post_init__(self) -> None:
        if self.mode not in CURRICULUM_MODES:
            raise ValueError(
                f"league.curriculum.mode must be one of {CURRICULUM_MODES}, got {self.mode!r}"
            )
        names = ["start_distance", "opponent_strength"]
        if self.platform_half_size is not None and self.mode == "off":
            raise ValueError(
                "league.curriculum.platform_half_size needs a curriculum mode "
                "('frames' or 'win_rate'); with mode 'off' it would be ignored"
            )
        if self.platform_half_size is not None:
            object.__setattr__(self, "platform_half_size", tuple(self.platform_half_size))
            names.append("platform_half_size")
            if min(self.platform_half_size) <= 0:
                raise ValueError(
                    "league.curriculum.platform_half_size must be > 0, "
                    f"got {self.platform_half_size!r}"
                )
        for name in names:
            v = getattr(self, name)
            if len(v) != 2 or not all(math.isfinite(x) for x in v):
                raise ValueError(
                    f"league.curriculum.{name} must be two finite numbers (easy, final), got {v!r}"
                )
        if min(self.start_distance) <= 0:
            raise ValueError(
                f"league.curriculum.start_distance must be > 0, got {self.start_distance!r}"
            )
        if not all(0.0 <= x <= 1.0 for x in self.opponent_strength):
            raise ValueError(
                "league.curriculum.opponent_strength must lie in [0, 1], "
                f"got {self.opponent_strength!r}"
            )
        if self.frames_to_final < 1 or self.window < 1:
            raise ValueError("league.curriculum.frames_to_final and window must be >= 1")
        if not (0.0 < self.win_rate <= 1.0 and 0.0 < self.step <= 1.0):
            raise ValueError("league.curriculum.win_rate and step must be in (0, 1]")


@dataclass
class Curriculum:
    """Per-agent curriculum progress (the mutable state; see the module docstring)."""

    config: CurriculumConfig
    n_agents: int
    progress: np.ndarray = field(init=False)
    wins: np.ndarray = field(init=False)
    played: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        start = 0.0 if self.config.mode != "off" else 1.0
        self.progress = np.full(self.n_agents, start)
        self.wins = np.zeros(self.n_agents, np.int64)
        self.played = np.zeros(self.n_agents, np.int64)

    def update_frames(self, frames: np.ndarray) -> None:
        """Mode "frames": progress from every agent's frame count."""
        if self.config.mode == "frames":
            self.progress = np.clip(
                np.asarray(frames, np.float64) / self.config.frames_to_final, 0.0, 1.0
            )

    def record(self, agent: int, won: bool) -> None:
        """Mode "win_rate": one finished match of ``agent``."""
        c = self.config
        if c.mode != "win_rate":
            return
        self.played[agent] += 1
        self.wins[agent] += int(won)
        if self.played[agent] >= c.window:
            if self.wins[agent] >= c.win_rate * self.played[agent]:
                self.progress[agent] = min(1.0, self.progress[agent] + c.step)
            self.played[agent] = self.wins[agent] = 0

    def _lerp(self, pair: tuple[float, float], p: np.ndarray) -> np.ndarray:
        return pair[0] + np.asarray(p) * (pair[1] - pair[0])

    def match_progress(self, agents: np.ndarray) -> np.ndarray:
        """(K,) progress of matches ``agents`` int[K, 2] (side b −1 when scripted)."""
        agents = np.asarray(agents).reshape(-1, 2)
        pa = self.progress[agents[:, 0]]
        pb = np.where(agents[:, 1] >= 0, self.progress[np.maximum(agents[:, 1], 0)], pa)
        return (pa + pb) / 2

    def start_distance(self, agents: np.ndarray) -> np.ndarray:
        return self._lerp(self.config.start_distance, self.match_progress(agents))

    def opponent_strength(self, agents: np.ndarray) -> np.ndarray:
        return self._lerp(self.config.opponent_strength, self.match_progress(agents))

    def platform_half_size(self, agents: np.ndarray) -> np.ndarray | None:
        """Per-match platform half sizes, or None if the curriculum leaves the platform be."""
        if self.config.platform_half_size is None:
            return None
        return self._lerp(self.config.platform_half_size, self.match_progress(agents))

    def state_dict(self) -> dict[str, Any]:
        return {
            "progress": self.progress.tolist(),
            "wins": self.wins.tolist(),
            "played": self.played.tolist(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        for name in ("progress", "wins", "played"):
            arr = np.asarray(state[name], dtype=getattr(self, name).dtype)
            if arr.shape != (self.n_agents,):
                raise ValueError(
                    f"curriculum state: {name} has shape {arr.shape}, expected ({self.n_agents},)"
                )
            setattr(self, name, arr)
