"""Atomic save/load of a whole :class:`~poem.learner.svg0.LearnerState` (all ``P`` agents).

Format (version :data:`FORMAT_VERSION`): an uncompressed numpy ``.npz`` holding one member per
pytree leaf (``leaf_00000`` …) and a ``__meta__`` member, a UTF-8 JSON document with the format
name and version, the :class:`LearnerConfig`, ``num_agents`` and, per leaf, its pytree path,
shape and dtype. Loading rebuilds the expected structure from the stored config and checks
every path, shape and dtype, so a file written by an incompatible version fails loudly.

Writes go to a temporary file in the target directory, are flushed and fsync-ed, then moved into
place with ``os.replace``: a reader sees either the old or the new checkpoint, never half a file.
A corrupt or truncated file raises ``ValueError`` naming the path (the zip members' CRC-32s catch
bit flips).
"""

from __future__ import annotations

import io
import json
import os
import zipfile
from pathlib import Path

import jax
import numpy as np

from poem.atomic import atomic_writer
from poem.learner.config import LearnerConfig
from poem.learner.svg0 import LearnerState, state_shapes

FORMAT_NAME = "poem.learner.LearnerState"
FORMAT_VERSION = 1


def _leaves_with_paths(state: LearnerState) -> tuple[list[str], list, object]:
    flat, treedef = jax.tree_util.tree_flatten_with_path(state)
    paths = [jax.tree_util.keystr(path) for path, _ in flat]
    return paths, [leaf for _, leaf in flat], treedef


def to_bytes(state: LearnerState) -> bytes:
    """``state`` (parameters, targets, optimiser states, normalisers, counters, keys,
    hyperparameters) as the bytes of the ``.npz`` format above."""
    paths, leaves, _ = _leaves_with_paths(state)
    arrays = {f"leaf_{i:05d}": np.asarray(leaf) for i, leaf in enumerate(leaves)}
    meta = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "config": state.config.to_dict(),
        "num_agents": state.num_agents,
        "leaves": [
            {"path": p, "shape": list(a.shape), "dtype": str(a.dtype)}
            for p, a in zip(paths, arrays.values(), strict=True)
        ],
    }
    arrays["__meta__"] = np.frombuffer(json.dumps(meta).encode("utf-8"), np.uint8)
    buf = io.BytesIO()
    np.savez(buf, **arrays)  # type: ignore[arg-type]  # numpy's stub types allow_pickle
    return buf.getvalue()


def save(state: LearnerState, path: str | os.PathLike) -> Path:
    """Writes ``state`` (:func:`to_bytes`) atomically to ``path``; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_writer(path) as f:
        f.write(to_bytes(state))
    return path


def load(path: str | os.PathLike, config: LearnerConfig | None = None) -> LearnerState:
    """Reads a checkpoint written by :func:`save`.

    Args:
      path: the ``.npz`` file.
      config: if given, must equal the stored config (guards against loading the wrong run).

    Raises:
      FileNotFoundError: no file at ``path``.
      ValueError: the file is corrupt, truncated, not a learner checkpoint, of another format
        version, or does not match ``config``; the message names ``path``.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"learner checkpoint {str(path)!r} does not exist")
    return from_bytes(path.read_bytes(), config, source=str(path))


def from_bytes(
    data: bytes, config: LearnerConfig | None = None, source: str = "<bytes>"
) -> LearnerState:
    """The state in ``data`` (:func:`to_bytes`); errors as :func:`load`'s, naming ``source``."""
    path = source
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
            meta = json.loads(bytes(npz["__meta__"]).decode("utf-8"))
            if meta.get("format") != FORMAT_NAME:
                raise ValueError(f"not a learner checkpoint (format {meta.get('format')!r})")
            if meta.get("version") != FORMAT_VERSION:
                raise ValueError(
                    f"format version {meta.get('version')!r}, this code reads {FORMAT_VERSION}"
                )
            arrays = [npz[f"leaf_{i:05d}"] for i in range(len(meta["leaves"]))]
        stored_config = LearnerConfig.from_dict(meta["config"])
        num_agents = int(meta["num_agents"])
    except (
        zipfile.BadZipFile,
        OSError,
        EOFError,
        KeyError,
        ValueError,
        TypeError,
        json.JSONDecodeError,
        UnicodeDecodeError,
    ) as err:
        raise ValueError(f"corrupt or unreadable learner checkpoint {path!r}: {err}") from err
    if config is not None and config != stored_config:
        raise ValueError(
            f"learner checkpoint {path!r} was written with {stored_config}, expected {config}"
        )
    template = state_shapes(stored_config, num_agents)
    paths, leaves, treedef = _leaves_with_paths(template)
    stored_paths = [leaf["path"] for leaf in meta["leaves"]]
    if stored_paths != paths:
        raise ValueError(
            f"learner checkpoint {path!r}: pytree structure differs from this code's "
            f"LearnerState ({len(stored_paths)} stored leaves, {len(paths)} expected)"
        )
    for p, want, got in zip(paths, leaves, arrays, strict=True):
        if tuple(got.shape) != tuple(want.shape) or got.dtype != want.dtype:
            raise ValueError(
                f"learner checkpoint {path!r}: leaf {p} has {got.dtype}{list(got.shape)}, "
                f"expected {want.dtype}{list(want.shape)}"
            )
    return jax.tree_util.tree_unflatten(treedef, [jax.numpy.asarray(a) for a in arrays])
