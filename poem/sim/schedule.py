"""Schedules: a value as a function of an agent's frames (shaping annealing, curricula).

A :class:`Schedule` is pure config; its only state is the agent's frame counter ("frames
processed for learning", see :class:`poem.pbt.population.Agent`), which the population holds
and every checkpoint saves — so an annealed run resumes exactly where it was.

    Schedule()                                              # constant 1.0
    Schedule("linear", start=1.0, end=0.0, end_frames=500_000)   # 1 → 0 over 500k frames
    Schedule("linear", start=0.0, end=1.0, begin_frames=100_000, end_frames=300_000)

``linear`` holds ``start`` until ``begin_frames``, moves linearly to ``end`` at ``end_frames``
and holds ``end`` afterwards (multiagent-competition anneals its dense reward this way).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

SCHEDULE_KINDS = ("constant", "linear")


@dataclass(frozen=True)
class Schedule:
    """A multiplier (or any value) as a function of frames; see the module docstring."""

    kind: str = "constant"
    """"constant" (always ``start``) or "linear" (``start`` → ``end``)."""
    start: float = 1.0
    """Value at frame 0 (and for ever if constant)."""
    end: float = 0.0
    """Value from ``end_frames`` on (linear only)."""
    begin_frames: int = 0
    """Frames at which the linear change begins."""
    end_frames: int = 1_000_000
    """Frames at which the linear change is complete."""

    def __post_init__(self) -> None:
        if self.kind not in SCHEDULE_KINDS:
            raise ValueError(f"Schedule.kind must be one of {SCHEDULE_KINDS}, got {self.kind!r}")
        for name in ("start", "end"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"Schedule.{name} must be finite, got {getattr(self, name)!r}")
        if self.kind == "linear" and not 0 <= self.begin_frames < self.end_frames:
            raise ValueError(
                "Schedule: a linear schedule needs 0 <= begin_frames < end_frames, "
                f"got {self.begin_frames!r}, {self.end_frames!r}"
            )

    def value(self, frames: int | float | np.ndarray) -> np.ndarray:
        """The schedule at ``frames`` (a scalar or an array of frame counts)."""
        f = np.asarray(frames, dtype=np.float64)
        if self.kind == "constant":
            return np.full(f.shape, self.start)
        t = np.clip((f - self.begin_frames) / (self.end_frames - self.begin_frames), 0.0, 1.0)
        return self.start + t * (self.end - self.start)
