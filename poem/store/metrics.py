"""One metrics stream, many sinks (as Acme's loggers): the run's SQLite table, and optionally
TensorBoard event files that researchers can watch live.

    logger = MetricsLogger([SQLiteSink(league), TensorBoardSink(run_dir / "tensorboard")])
    logger.write(total_frames, {"learner/critic_loss": 0.01}, wall_time)

Every sink receives the same scalars at the same frame clock (the x axis of every figure).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

from poem.errors import UserError

TENSORBOARD_HINT = "TensorBoard logging needs the optional extra: pip install 'poem[tensorboard]'"


class MetricsSink(Protocol):
    """Where scalar metrics go."""

    def write(self, frames: int, metrics: Mapping[str, float], wall_time: float) -> None:
        """Record ``metrics`` (name → value) at frame clock ``frames`` and wall time (s)."""

    def close(self) -> None:
        """Flush and release what the sink holds."""


class SQLiteSink:
    """The run's ``metrics`` table (:meth:`poem.store.league.LeagueLog.log_metrics`), which
    ``poem report`` draws; the league log stays open (its owner closes it)."""

    def __init__(self, league: Any):
        self.league = league

    def write(self, frames: int, metrics: Mapping[str, float], wall_time: float) -> None:
        self.league.log_metrics(frames, metrics, wall_time=wall_time)

    def close(self) -> None:
        pass


class TensorBoardSink:
    """TensorBoard event files under ``logdir`` (``tensorboardX``; ``tensorboard --logdir``
    shows them while the run goes on). Non-finite values are skipped, as the SQLite sink stores
    them as NULL. A resumed run appends a new event file; TensorBoard shows the steps after the
    checkpoint twice (the abandoned and the resumed ones), as it does for any restarted job."""

    def __init__(self, logdir: str | os.PathLike[str], flush_secs: float = 10.0):
        try:
            from tensorboardX import SummaryWriter
        except ImportError as exc:
            raise UserError(TENSORBOARD_HINT) from exc
        self.logdir = Path(logdir)
        self._writer: Any = SummaryWriter(logdir=str(self.logdir), flush_secs=flush_secs)

    def write(self, frames: int, metrics: Mapping[str, float], wall_time: float) -> None:
        if self._writer is None:
            raise RuntimeError(f"TensorBoardSink({str(self.logdir)!r}) is closed")
        for name, value in metrics.items():
            v = float(value)
            if math.isfinite(v):
                self._writer.add_scalar(name, v, global_step=int(frames), walltime=wall_time)

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None


class MetricsLogger:
    """Fans every write out to its sinks."""

    def __init__(self, sinks: Sequence[MetricsSink]):
        self.sinks = list(sinks)

    def write(self, frames: int, metrics: Mapping[str, float], wall_time: float) -> None:
        for sink in self.sinks:
            sink.write(frames, metrics, wall_time)

    def close(self) -> None:
        for sink in self.sinks:
            sink.close()
