"""Warm-up opponents and curricula of the training loop (issue "learning to sumo").

The paper's loop plays only population opponents at a fixed difficulty; both options here are
off by default and change nothing unless configured.

* :class:`WarmupConfig` — with probability ``probability`` a new match's side b is a scripted
  opponent (:mod:`poem.sim.scripted`) instead of an agent. Scripted matches train side a only;
  they are not rated (Elo) and not written to the league's match table; their outcomes are
  logged as metrics (``scripted/<kind>/win|draw|loss``).
* :class:`CurriculumConfig` — every agent has a *progress* p = frames / frames_to_final,
  clipped to [0, 1]; a match's start distance and platform size are ``easy + p·(final − easy)``,
  with p of side a (the mean of both sides' p in a match between agents).

The curriculum's state (the progress per agent) is a plain dict saved in every checkpoint.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from poem.sim.scripted import SCRIPTED

CURRICULUM_MODES = ("off", "frames")


@dataclass(frozen=True)
class WarmupConfig:
    """Scripted warm-up opponents; see the module docstring (default off)."""

    probability: float = 0.0
    """Chance that a new match's opponent is scripted (0: the paper's loop, population only)."""
    kinds: tuple[str, ...] = ("standing", "random", "charger")
    """Scripted opponents to draw from, uniformly (see ``poem.sim.scripted.SCRIPTED``); a kind
    named twice is drawn twice as often."""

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

    def active(self, frames: np.ndarray) -> np.ndarray:
        """bool per agent frame count: may this agent get a scripted opponent now?"""
        return np.full(np.shape(frames), self.probability > 0)


@dataclass(frozen=True)
class CurriculumConfig:
    """Start distance and platform size widened over training (default off)."""

    mode: str = "off"
    """"off" or "frames" (progress follows the agent's frames)."""
    start_distance: tuple[float, float] = (2.0, 2.0)
    """(easy, final) torso–torso start distance, metres; the final one is the game's."""
    platform_half_size: tuple[float, float] | None = None
    """(easy, final) platform half size, metres, or None for the arena's throughout; the final
    one must be the game's (``sumo.arena.half_size``) and neither may exceed it. A smaller
    platform is a rule (see :meth:`poem.sim.batch.MatchBatch.reset`): a torso is out once its
    centre passes ``half_size − out_margin`` and the observed corners move in; the compiled
    platform, and what videos show, keep the arena's size."""
    frames_to_final: int = 1_000_000
    """The agent's frames at which progress reaches 1."""

    def __post_init__(self) -> None:
        if self.mode not in CURRICULUM_MODES:
            raise ValueError(
                f"league.curriculum.mode must be one of {CURRICULUM_MODES}, got {self.mode!r}"
            )
        names = ["start_distance"]
        if self.platform_half_size is not None and self.mode == "off":
            raise ValueError(
                "league.curriculum.platform_half_size needs the curriculum mode 'frames'; "
                "with mode 'off' it would be ignored"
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
        if self.frames_to_final < 1:
            raise ValueError("league.curriculum.frames_to_final must be >= 1")


@dataclass
class Curriculum:
    """Per-agent curriculum progress (the mutable state; see the module docstring)."""

    config: CurriculumConfig
    n_agents: int
    progress: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        start = 0.0 if self.config.mode != "off" else 1.0
        self.progress = np.full(self.n_agents, start)

    def update_frames(self, frames: np.ndarray) -> None:
        """Progress from every agent's frame count."""
        if self.config.mode == "frames":
            self.progress = np.clip(
                np.asarray(frames, np.float64) / self.config.frames_to_final, 0.0, 1.0
            )

    def _lerp(self, pair: tuple[float, float], p: np.ndarray) -> np.ndarray:
        return pair[0] + np.asarray(p) * (pair[1] - pair[0])

    def match_progress(self, agents: np.ndarray) -> np.ndarray:
        """(K,) progress of matches ``agents`` int[K, 2] (side b −1 when scripted)."""
        agents = np.asarray(agents).reshape(-1, 2)
        pa = self.progress[agents[:, 0]]
        pb = np.where(agents[:, 1] >= 0, self.progress[np.maximum(agents[:, 1], 0)], pa)
        return (pa + pb) / 2

    def start_distance(self, agents: np.ndarray) -> np.ndarray:
        """Per-match start distances."""
        return self._lerp(self.config.start_distance, self.match_progress(agents))

    def platform_half_size(self, agents: np.ndarray) -> np.ndarray | None:
        """Per-match platform half sizes, or None if the curriculum leaves the platform be."""
        if self.config.platform_half_size is None:
            return None
        return self._lerp(self.config.platform_half_size, self.match_progress(agents))

    def state_dict(self) -> dict[str, Any]:
        """The progress per agent."""
        return {"progress": self.progress.tolist()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` (the win counters of poem ≤ 0.4's "win_rate" mode, in
        older checkpoints, are ignored)."""
        arr = np.asarray(state["progress"], dtype=self.progress.dtype)
        if arr.shape != (self.n_agents,):
            raise ValueError(
                f"curriculum state: progress has shape {arr.shape}, expected ({self.n_agents},)"
            )
        self.progress = arr
