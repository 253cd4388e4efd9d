"""The run directory: one folder holds everything a run produced.

Layout::

    <run>/
      config.yaml       the resolved experiment config (written once, at creation)
      league.sqlite     the league log (:class:`poem.store.league.LeagueLog`), WAL mode
      checkpoints/      atomic checkpoints (:mod:`poem.store.checkpoint`)
      report/           plots, videos, the HTML report
      train.lock        held by the process that trains the run (:class:`RunLock`)

``RunDir.create`` refuses to reuse a non-empty directory (a run is never silently overwritten);
``RunDir.open`` re-opens an existing run (for resume, evaluation, reports).
"""

from __future__ import annotations

import dataclasses
import enum
import os
import shutil
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from poem.atomic import write_text_atomic
from poem.configtools import dump_yaml, parse_yaml
from poem.errors import UserError

CONFIG_NAME = "config.yaml"
LOCK_NAME = "train.lock"
LEAGUE_NAME = "league.sqlite"
CHECKPOINTS_NAME = "checkpoints"
REPORT_NAME = "report"


def plain(obj: Any, *, where: str = "config") -> Any:
    """``obj`` as plain YAML/JSON data: mappings → dicts (string keys), tuples/lists → lists,
    numpy scalars/arrays → Python numbers/lists, enums → values, paths → strings, dataclasses →
    dicts of their fields. Anything else raises ``ValueError`` naming where it was found."""
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    if isinstance(obj, enum.Enum):
        return plain(obj.value, where=where)
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {
            f.name: plain(getattr(obj, f.name), where=f"{where}.{f.name}")
            for f in dataclasses.fields(obj)
        }
    if isinstance(obj, Mapping):
        out: dict[str, Any] = {}
        for k, v in obj.items():
            if not isinstance(k, str):
                raise UserError(f"{where}: keys must be strings, got {k!r}")
            out[k] = plain(v, where=f"{where}.{k}")
        return out
    if isinstance(obj, (list, tuple)):
        return [plain(v, where=f"{where}[{i}]") for i, v in enumerate(obj)]
    raise UserError(
        f"{where}: cannot store a {type(obj).__name__} in a config; expected numbers, strings, "
        f"booleans, None, lists or mappings"
    )


@dataclass(frozen=True)
class RunDir:
    """An existing run directory and its resolved config (a plain dict, as in ``config.yaml``)."""

    path: Path
    config: Mapping[str, Any]
    created_dir: bool = False
    """:meth:`create` made the directory itself (it did not exist before)."""

    @classmethod
    def create(cls, path: str | os.PathLike[str], config: Mapping[str, Any] | Any) -> RunDir:
        """Create a new run at ``path`` and write ``config`` (a mapping or a dataclass) as YAML.

        ``path`` may exist only as an empty directory; a non-empty one raises ``ValueError``
        (use :meth:`open` to resume it, or choose another path).
        """
        p = Path(path)
        if p.exists() and not p.is_dir():
            raise UserError(f"run directory {str(p)!r} exists and is not a directory")
        if p.is_dir() and any(p.iterdir()):
            raise UserError(
                f"run directory {str(p)!r} already exists and is not empty; refusing to overwrite "
                f"a run (open it to resume, or choose a new path)"
            )
        data = plain(config)
        if not isinstance(data, dict):
            raise UserError(f"config must be a mapping or a dataclass, got {type(config).__name__}")
        text = dump_yaml(data, default_flow_style=False)
        created = not p.exists()
        p.mkdir(parents=True, exist_ok=True)
        (p / CHECKPOINTS_NAME).mkdir()
        (p / REPORT_NAME).mkdir()
        write_text_atomic(p / CONFIG_NAME, text)
        return cls(p, data, created_dir=created)

    def discard_unstarted(self) -> bool:
        """Remove this run directory if it holds no checkpoint and no report yet (a run whose
        setup failed right after :meth:`create`, so that the same ``--out`` can be used again);
        returns whether it was removed."""
        if any(self.checkpoints_dir.iterdir()) or any((self.path / REPORT_NAME).iterdir()):
            return False
        if self.created_dir:
            shutil.rmtree(self.path, ignore_errors=True)
        else:  # the user's empty directory (create allows one): empty it again, keep it
            for child in self.path.iterdir():
                if child.is_dir():
                    shutil.rmtree(child, ignore_errors=True)
                else:
                    child.unlink(missing_ok=True)
        return True

    @classmethod
    def open(cls, path: str | os.PathLike[str]) -> RunDir:
        """Open an existing run; a missing directory or a missing/corrupt ``config.yaml`` raises
        ``ValueError`` naming the path. Missing ``checkpoints/`` or ``report/`` are recreated."""
        p = Path(path)
        if not p.is_dir():
            raise UserError(f"run directory {str(p)!r} does not exist")
        cfg_path = p / CONFIG_NAME
        if not cfg_path.is_file():
            raise UserError(f"{str(cfg_path)!r} is missing: {str(p)!r} is not a poem run directory")
        try:
            data = parse_yaml(cfg_path.read_text(encoding="utf-8"))  # as --config reads it
        except (yaml.YAMLError, UnicodeDecodeError) as exc:
            raise UserError(f"{str(cfg_path)!r} is not valid YAML ({exc})") from None
        if not isinstance(data, dict):
            raise UserError(f"{str(cfg_path)!r} must hold a mapping, got {type(data).__name__}")
        (p / CHECKPOINTS_NAME).mkdir(exist_ok=True)
        (p / REPORT_NAME).mkdir(exist_ok=True)
        return cls(p, data)

    @property
    def config_path(self) -> Path:
        return self.path / CONFIG_NAME

    @property
    def league_path(self) -> Path:
        return self.path / LEAGUE_NAME

    @property
    def checkpoints_dir(self) -> Path:
        return self.path / CHECKPOINTS_NAME

    @property
    def report_dir(self) -> Path:
        return self.path / REPORT_NAME


class RunLock:
    """An exclusive lock on a run directory for the process that trains it (``train.lock``,
    ``flock``; released by :meth:`release` or when the process ends, even by ``SIGKILL``), so
    that two ``poem train --resume`` of one run cannot interleave their writes. Readers
    (evaluations, reports) do not take it."""

    def __init__(self, run_path: str | os.PathLike[str]):
        import fcntl

        self._fd: int | None = None
        self.path = Path(run_path) / LOCK_NAME
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
            os.close(fd)
            raise UserError(
                f"run directory {str(Path(run_path))!r} is being trained by another "
                f"process (pid {holder}); wait for it to finish or stop it "
                "first"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        self._fd = fd

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing the descriptor drops the flock
            self._fd = None

    def __del__(self) -> None:
        self.release()
