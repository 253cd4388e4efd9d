"""The time to competence of a run (issue 16): when its population first reached a mean win
share against the standing opponent of 90% in its scripted evaluations
(``run.scripted_eval_every_frames``, logged as ``eval/standing/win``), in frames and in seconds
of training; and the share of its rated matches drawn in its last million frames (the issue's
goal: under 10%)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from poem.store.rows import MetricSeries

if TYPE_CHECKING:
    from poem.store.league import LeagueLog

COMPETENCE = 0.9
"""The population's mean win share against the standing opponent (``eval/standing/win``) at
which a run counts as competent (issue 16: the time to competence)."""


RECENT_FRAMES = 1_000_000
"""The window of the draw share: a run's last million environment frames (issue 16)."""


@dataclass(frozen=True)
class RecentMatches:
    """The rated matches of a run's last :data:`RECENT_FRAMES` frames
    (:meth:`poem.store.LeagueLog.recent_outcomes`)."""

    matches: int
    draws: int
    reasons: dict[str, int]
    whole_run: bool
    """The run is not longer than the window: the counts are of all its matches."""

    def text(self) -> str:
        """One sentence: the draw share and why the matches ended."""
        where = "the whole run" if self.whole_run else f"the last {RECENT_FRAMES:,} frames"
        if not self.matches:
            return f"no rated matches in {where}"
        why = ", ".join(f"{k} {v:,}" for k, v in sorted(self.reasons.items(), key=lambda x: -x[1]))
        return (
            f"draws in {where}: {self.draws / self.matches:.0%} of {self.matches:,} rated "
            f"matches ({why})"
        )


def recent_matches(log: LeagueLog, total_frames: int) -> RecentMatches:
    """The :class:`RecentMatches` of the league log ``log`` of a run at ``total_frames``."""
    n, draws, reasons = log.recent_outcomes(RECENT_FRAMES)
    return RecentMatches(n, draws, reasons, whole_run=total_frames <= RECENT_FRAMES)


@dataclass(frozen=True)
class Competence:
    """When a run's population first reached a mean win share against the standing opponent of
    at least ``threshold`` in its scripted evaluations (``run.scripted_eval_every_frames``)."""

    threshold: float
    evaluations: int
    """Scripted evaluations logged (0: the run never evaluated, so nothing is known)."""
    total_frames: int | None = None
    """Frames at the first evaluation at or above the threshold; None if none was."""
    training_seconds: float | None = None
    """Seconds of training (resumes included) at that evaluation."""
    best: float = float("nan")
    """The highest mean win share of any evaluation."""


def time_to_competence(series: MetricSeries | None, threshold: float = COMPETENCE) -> Competence:
    """The first point of the ``eval/standing/win`` series at or above ``threshold``; None, a
    run that logged no such series."""
    if series is None:
        return Competence(threshold, 0)
    values = np.asarray(series.value, dtype=float)
    known = ~np.isnan(values)
    if not known.any():
        return Competence(threshold, 0)
    best = float(np.max(values[known]))
    hit = np.flatnonzero(known & (values >= threshold))
    if not hit.size:
        return Competence(threshold, int(known.sum()), best=best)
    i = int(hit[0])
    return Competence(
        threshold,
        int(known.sum()),
        int(series.total_frames[i]),
        float(series.wall_time[i]),
        best,
    )


def competence_text(c: Competence) -> str:
    """What a run's time to competence is, in words (without naming the measure)."""
    if not c.evaluations:
        return "not measured: no scripted evaluation was logged (run.scripted_eval_every_frames)"
    if c.total_frames is None:
        return f"not reached in {c.evaluations} evaluations (best {c.best:.2f})"
    return f"{c.total_frames:,} frames, {c.training_seconds:,.0f} s of training"


def competence_line(c: Competence) -> str:
    """One sentence on a run's time to competence."""
    what = f"mean win share against the standing opponent >= {c.threshold:.0%}"
    return f"time to competence ({what}): {competence_text(c)}"
