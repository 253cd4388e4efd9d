"""Schedules: a multiplier as a function of an agent's frames (shaping annealing).

A :class:`Schedule` is pure config; its only state is the agent's frame counter ("frames
processed for learning", see :class:`poem.pbt.population.Agent`), which the population holds
and every checkpoint saves — so an annealed run resumes exactly where it was.

    Schedule()                                         # constant 1
    Schedule("linear", end=0.0, end_frames=500_000)    # 1 → 0 over 500k frames

``linear`` moves linearly from 1 at frame 0 to ``end`` at ``end_frames`` and holds ``end``
afterwards (multiagent-competition anneals its dense reward this way).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

SCHEDULE_KINDS = ("constant", "linear")


@dataclass(frozen=True)
class Schedule:
    """A multiplier as a function of frames; see the module docstring."""

    kind: str = "constant"
    """"constant" (always 1) or "linear" (1 → ``end``)."""
    end: float = 0.0
    """Value from ``end_frames`` on (linear only)."""
    end_frames: int = 1_000_000
    """Frames at which the linear change is complete."""

    def __post_init__(self) -> None:
        if self.kind not in SCHEDULE_KINDS:
            raise ValueError(f"Schedule.kind must be one of {SCHEDULE_KINDS}, got {self.kind!r}")
        if not math.isfinite(self.end):
            raise ValueError(f"Schedule.end must be finite, got {self.end!r}")
        if self.kind == "linear" and not self.end_frames > 0:
            raise ValueError(
                f"Schedule: a linear schedule needs end_frames > 0, got {self.end_frames!r}"
            )

    def value(self, frames: int | float | np.ndarray) -> np.ndarray:
        """The schedule at ``frames`` (a scalar or an array of frame counts)."""
        f = np.asarray(frames, dtype=np.float64)
        if self.kind == "constant":
            return np.ones(f.shape)
        t = np.clip(f / self.end_frames, 0.0, 1.0)
        return 1.0 + t * (self.end - 1.0)
