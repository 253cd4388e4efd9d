"""What a resumed run may change: its config against the one its checkpoint was trained with."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from poem import configtools, experiment
from poem.errors import UserError
from poem.experiment import ExperimentConfig
from poem.store.checkpoint import latest_checkpoint, list_checkpoints
from poem.store.rundir import RunDir

RESUME_MAY_CHANGE = (
    "league.total_frames",
    "run.physics_threads",
    "run.progress_seconds",
    "run.keep_checkpoints",
    "run.checkpoint_every_frames",
    "run.log_every_frames",
    "run.scripted_eval_every_frames",
    "run.scripted_eval_matches",
    "run.ray_workers",
    "run.ray_steps_per_call",
    "run.ray_ready_timeout_s",
    "run.tensorboard",
)
"""Config keys a resumed run may change (by editing its ``config.yaml``): the budget,
bookkeeping and evaluation settings, which do not change what is learned, and the Ray
backend's worker layout (how experience is gathered; a Ray run is reproducible only for a fixed
layout, and not bit-identical to a serial one). Everything else must match the checkpoint."""


def config_changes(saved: dict[str, Any], config: ExperimentConfig) -> list[str]:
    """Dotted keys in which ``config`` differs from ``saved`` (a checkpoint's config dict),
    except :data:`RESUME_MAY_CHANGE`. Keys the saved config lacks (added by a later version)
    take this version's defaults; when it holds keys this version no longer knows, only the
    keys both have are compared."""
    now = configtools.to_dict(config)
    try:
        then = configtools.to_dict(experiment.from_dict(saved))
    except (ValueError, TypeError):
        then, now = _common(saved, now), _common(now, saved)
    return [k for k in _changed_keys(then, now) if not k.startswith(RESUME_MAY_CHANGE)]


def check_resumable(
    saved: dict[str, Any], config: ExperimentConfig, config_path: str, checkpoint: str
) -> None:
    """Raise UserError naming the keys if ``config`` (``config_path``) may not resume the
    state of ``checkpoint``, which was trained with ``saved``."""
    changed = config_changes(saved, config)
    if changed:
        raise UserError(
            f"resume: {config_path!r} differs from the config that {checkpoint} was trained "
            f"with in {changed}; a resumed run keeps its config (only "
            f"{', '.join(RESUME_MAY_CHANGE)} may change): restore those values or start a new run"
        )


def checkpoint_to_resume(run_dir: RunDir) -> Path | None:
    """The run's last complete, intact checkpoint; None if it has none at all. Raises
    UserError when it has checkpoints but none is whole: a run never starts over (truncating
    its database) because every checkpoint is damaged."""
    ckpt = latest_checkpoint(run_dir.checkpoints_dir)
    if ckpt is None and list_checkpoints(run_dir.checkpoints_dir):
        names = ", ".join(p.name for p in list_checkpoints(run_dir.checkpoints_dir))
        raise UserError(
            f"resume: no checkpoint of {str(run_dir.path)!r} is complete and intact "
            f"({names}; the warnings above say why); nothing was changed. Restore one "
            f"from a backup, or move {str(run_dir.checkpoints_dir)!r} away to start the "
            "run again from the beginning"
        )
    return ckpt


def _common(a: Any, b: Any) -> Any:
    """``a`` restricted to the keys it shares with ``b`` (nested dicts)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return {k: _common(v, b[k]) for k, v in a.items() if k in b}
    return a


def _changed_keys(a: Any, b: Any, prefix: str = "") -> list[str]:
    """Dotted keys where the nested dicts ``a`` and ``b`` differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        out: list[str] = []
        for k in sorted(set(a) | set(b), key=str):
            out += _changed_keys(a.get(k), b.get(k), f"{prefix}{k}.")
        return out
    return [] if a == b else [prefix[:-1]]
