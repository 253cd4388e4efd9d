"""Run storage (the impure shell): run directory, SQLite league log, atomic checkpoints.

>>> from poem.store import RunDir, LeagueLog, save_checkpoint, latest_checkpoint
"""

from poem.store.checkpoint import (
    Checkpoint,
    CheckpointWarning,
    checkpoint_path,
    keep_last,
    latest_checkpoint,
    list_checkpoints,
    load_checkpoint,
    read_manifest,
    rng_from_state,
    rng_state,
    save_checkpoint,
    verify_checkpoint,
)
from poem.store.league import LeagueLog
from poem.store.rows import (
    REASONS,
    CoalitionValue,
    MatchRow,
    MetricSeries,
    RatingsHistory,
)
from poem.store.rundir import RunDir, plain

__all__ = [
    "REASONS",
    "Checkpoint",
    "CheckpointWarning",
    "CoalitionValue",
    "LeagueLog",
    "MatchRow",
    "MetricSeries",
    "RatingsHistory",
    "RunDir",
    "checkpoint_path",
    "keep_last",
    "latest_checkpoint",
    "list_checkpoints",
    "load_checkpoint",
    "plain",
    "read_manifest",
    "rng_from_state",
    "rng_state",
    "save_checkpoint",
    "verify_checkpoint",
]
