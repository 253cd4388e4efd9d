"""Atomic, verified checkpoints of arbitrary run state.

A checkpoint is a directory ``<checkpoints>/ckpt-<step:012d>/`` holding one file per payload
entry and a ``MANIFEST.json`` (format version, step, user ``meta``, and per entry its file, kind,
size and SHA-256). It is written as ``ckpt-<step>.tmp/``: every file is written and fsync-ed, the
manifest is written *last*, then the directory is renamed atomically to ``ckpt-<step>`` and the
parent fsync-ed. A crash therefore leaves either a complete checkpoint or a ``.tmp`` directory
(or, with a failing disk, a checkpoint whose checksums do not match); :func:`latest_checkpoint`
skips those with a :class:`CheckpointWarning` naming them, and :func:`load_checkpoint` raises
``ValueError`` naming the corrupt file.

How payload values are stored (``kind`` in the manifest), chosen in this order:

=========  ==========================================================  =======================
kind       value                                                       file, loads back as
=========  ==========================================================  =======================
bytes      ``bytes`` / ``bytearray`` / ``memoryview``                  ``.bin``, ``bytes``
rng        ``numpy.random.Generator`` (its ``bit_generator.state``)   ``.json``, a Generator
                                                                       in the same state
npy        ``numpy.ndarray`` (non-object dtype) or an array-like with  ``.npy``,
           ``shape``/``dtype``/``__array__`` such as ``jax.Array``     ``numpy.ndarray``
npz        a non-empty mapping ``str → array`` (e.g. flattened network ``.npz``,
           parameters)                                                 ``dict[str, ndarray]``
json       JSON-native data only: dicts with string keys, lists, str,  ``.json``, equal value
           int, float (NaN/Inf allowed), bool, None
=========  ==========================================================  =======================

Every kind is data: reading a checkpoint never runs code from it. Any other value (a tuple, a
dataclass, a pytree) is refused by :func:`save_checkpoint` with its entry's name; flatten it
first (learner state into ``dict[str, ndarray]``, the population with
:func:`poem.pbt.population.population_to_dict`). A manifest naming another kind (poem ≤ 0.4
could write ``pickle`` entries; its training loop never did) is refused with the entry's name.
Arrays are saved and loaded with ``allow_pickle=False``.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import time
import warnings
from collections.abc import Collection, Mapping
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from poem.atomic import fsync_dir
from poem.errors import UserError

FORMAT_VERSION = 1
MANIFEST_NAME = "MANIFEST.json"
_PREFIX = "ckpt-"
_TMP_SUFFIX = ".tmp"
_DIR_RE = re.compile(r"^ckpt-(\d{12,})$")
_TMP_RE = re.compile(r"^ckpt-(\d{12,})\.tmp$")
_KEY_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]*$")
_EXT = {
    "bytes": ".bin",
    "rng": ".json",
    "npy": ".npy",
    "npz": ".npz",
    "json": ".json",
}


class CheckpointWarning(UserWarning):
    """A checkpoint directory was skipped (half-written or corrupt)."""


class Checkpoint(NamedTuple):
    """A loaded checkpoint: where it is, its step, the payload and the user ``meta``."""

    path: Path
    step: int
    payload: dict[str, Any]
    meta: dict[str, Any]


# ---------------------------------------------------------------------- rng state
def rng_state(rng: np.random.Generator) -> dict[str, Any]:
    """The JSON-able state of a Generator (``bit_generator.state``; arrays tagged)."""

    def enc(o: Any) -> Any:
        if isinstance(o, dict):
            return {k: enc(v) for k, v in o.items()}
        if isinstance(o, np.ndarray):
            return {"__ndarray__": o.tolist(), "dtype": str(o.dtype)}
        if isinstance(o, np.generic):
            return o.item()
        return o

    state: dict[str, Any] = enc(rng.bit_generator.state)
    return state


def rng_from_state(state: Mapping[str, Any] | np.random.Generator) -> np.random.Generator:
    """A Generator in the state produced by :func:`rng_state` (same bit generator class).

    A Generator passed in is returned unchanged: a payload entry that was a Generator already
    loads back as one (kind ``rng``), so restoring code may call this on either form.
    """
    if isinstance(state, np.random.Generator):
        return state

    def dec(o: Any) -> Any:
        if isinstance(o, dict):
            if "__ndarray__" in o:
                return np.asarray(o["__ndarray__"], dtype=o["dtype"])
            return {k: dec(v) for k, v in o.items()}
        return o

    name = state.get("bit_generator") if isinstance(state, Mapping) else None
    bit_gen_cls = getattr(np.random, str(name), None)
    if not (isinstance(bit_gen_cls, type) and issubclass(bit_gen_cls, np.random.BitGenerator)):
        raise UserError(f"rng state names an unknown bit generator {name!r}")
    bit_gen = bit_gen_cls()
    bit_gen.state = dec(dict(state))
    return np.random.Generator(bit_gen)


# ---------------------------------------------------------------------- encoding
def _is_json_native(o: Any) -> bool:
    if o is None or isinstance(o, (bool, str)):
        return True
    if type(o) is int:
        return True
    if type(o) is float:
        return True
    if type(o) is list:
        return all(_is_json_native(v) for v in o)
    if type(o) is dict:
        return all(isinstance(k, str) and _is_json_native(v) for k, v in o.items())
    return False


def _is_array_like(o: Any) -> bool:
    if isinstance(o, np.ndarray):
        return bool(o.dtype != object)
    return (
        hasattr(o, "__array__")
        and hasattr(o, "shape")
        and hasattr(o, "dtype")
        and not isinstance(o, (np.generic, bytes, str))
    )


def _kind(value: Any, key: str = "?") -> str:
    if isinstance(value, (bytes, bytearray, memoryview)):
        return "bytes"
    if isinstance(value, np.random.Generator):
        return "rng"
    if _is_array_like(value) and np.asarray(value).dtype != object:
        return "npy"
    if (
        isinstance(value, Mapping)
        and value
        and all(isinstance(k, str) for k in value)
        and all(_is_array_like(v) and np.asarray(v).dtype != object for v in value.values())
    ):
        return "npz"
    if _is_json_native(value):
        return "json"
    raise UserError(
        f"payload entry {key!r} is a {type(value).__name__}, which a checkpoint does not store: "
        "give bytes, a numpy Generator, an array, a mapping str -> array, or JSON-native data "
        "(dicts with string keys, lists, str, int, float, bool, None)"
    )


def _write(path: Path, kind: str, value: Any) -> None:
    with open(path, "wb") as fh:
        if kind == "bytes":
            fh.write(bytes(value))
        elif kind == "rng":
            fh.write(json.dumps(rng_state(value)).encode())
        elif kind == "npy":
            np.save(fh, np.asarray(value), allow_pickle=False)
        elif kind == "npz":
            arrays: dict[str, Any] = {k: np.asarray(v) for k, v in value.items()}
            np.savez(fh, **arrays)
        else:
            fh.write(json.dumps(value).encode())
        fh.flush()
        os.fsync(fh.fileno())


def _read(path: Path, kind: str) -> Any:
    if kind == "bytes":
        return path.read_bytes()
    if kind == "rng":
        return rng_from_state(json.loads(path.read_text()))
    if kind == "npy":
        return np.load(path, allow_pickle=False)
    if kind == "npz":
        with np.load(path, allow_pickle=False) as f:
            return {k: f[k] for k in f.files}
    if kind == "json":
        return json.loads(path.read_text())
    raise UserError(f"{str(path)!r}: unknown entry kind {kind!r}")


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


# ---------------------------------------------------------------------- API
def checkpoint_path(directory: str | os.PathLike[str], step: int) -> Path:
    """``<directory>/ckpt-<step:012d>``."""
    return Path(directory) / f"{_PREFIX}{_check_step(step):012d}"


def _check_step(step: object) -> int:
    if isinstance(step, bool) or not isinstance(step, (int, np.integer)) or step < 0:
        raise UserError(f"step must be an integer >= 0, got {step!r}")
    return int(step)


def save_checkpoint(
    directory: str | os.PathLike[str],
    step: int,
    payload: Mapping[str, Any],
    *,
    meta: Mapping[str, Any] | None = None,
    overwrite: bool = False,
) -> Path:
    """Write ``payload`` atomically as checkpoint ``step`` under ``directory``; returns its path.

    Args:
      directory: the checkpoints folder (e.g. ``RunDir.checkpoints_dir``); created if missing.
      step: the loop step (>= 0); names the checkpoint, so it must be unique unless ``overwrite``.
      payload: entry name → value; names match ``[A-Za-z0-9][A-Za-z0-9_.-]*``. See the module
        docstring for how each value is stored.
      meta: small JSON-native data kept in the manifest (e.g. ``{"total_frames": ...,
        "last_match_id": ...}``), returned by :func:`load_checkpoint` and :func:`read_manifest`.
      overwrite: replace an existing checkpoint of the same step (otherwise ``ValueError``).
    """
    step = _check_step(step)
    meta_d = dict(meta or {})
    if not _is_json_native(meta_d):
        raise UserError(
            f"meta must be JSON-native data (dicts, lists, numbers, strings), got {meta!r}"
        )
    if not isinstance(payload, Mapping):
        raise UserError(f"payload must be a mapping name -> value, got {type(payload).__name__}")
    for key in payload:
        if not isinstance(key, str) or not _KEY_RE.match(key) or key == MANIFEST_NAME:
            raise UserError(
                f"payload key {key!r} is not a valid entry name (letters, digits, '_', '.', '-'; "
                f"not starting with a symbol; not {MANIFEST_NAME!r})"
            )
    kinds = {key: _kind(value, key) for key, value in payload.items()}  # refuse before writing
    root = Path(directory)
    root.mkdir(parents=True, exist_ok=True)
    final = checkpoint_path(root, step)
    if final.exists() and not overwrite:
        raise UserError(
            f"checkpoint {str(final)!r} already exists (pass overwrite=True to replace it)"
        )
    tmp = final.with_name(final.name + _TMP_SUFFIX)
    if tmp.exists():  # left over from a save that crashed
        shutil.rmtree(tmp)
    tmp.mkdir()
    entries: dict[str, dict[str, Any]] = {}
    for key, value in payload.items():
        kind = kinds[key]
        fname = key + _EXT[kind]
        fpath = tmp / fname
        _write(fpath, kind, value)
        entries[key] = {
            "file": fname,
            "kind": kind,
            "bytes": fpath.stat().st_size,
            "sha256": _sha256(fpath),
        }
    manifest = {
        "format_version": FORMAT_VERSION,
        "step": step,
        "created_unix": time.time(),
        "meta": meta_d,
        "entries": entries,
    }
    with open(tmp / MANIFEST_NAME, "w", encoding="utf-8") as fh:
        json.dump(manifest, fh, indent=1)
        fh.flush()
        os.fsync(fh.fileno())
    fsync_dir(tmp)
    if final.exists():  # overwrite: move the old one aside, swap, then delete it
        old = final.with_name(f"{final.name}.old-{os.getpid()}")
        os.rename(final, old)
        os.rename(tmp, final)
        shutil.rmtree(old)
    else:
        os.rename(tmp, final)
    fsync_dir(root)
    return final


def read_manifest(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The parsed manifest of checkpoint ``path`` (no checksum verification).

    Raises ``ValueError`` naming the file when it is missing, not JSON, or malformed.
    """
    p = Path(path)
    mpath = p / MANIFEST_NAME
    if not p.is_dir():
        raise UserError(f"checkpoint {str(p)!r} does not exist")
    if not mpath.is_file():
        raise UserError(f"{str(mpath)!r} is missing: checkpoint {str(p)!r} is incomplete")
    try:
        manifest = json.loads(mpath.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise UserError(f"{str(mpath)!r} is not valid JSON ({exc})") from None
    if not isinstance(manifest, dict) or not isinstance(manifest.get("entries"), dict):
        raise UserError(f"{str(mpath)!r} is malformed: expected an object with 'entries'")
    if manifest.get("format_version") != FORMAT_VERSION:
        raise UserError(
            f"{str(mpath)!r}: format_version {manifest.get('format_version')!r} is not supported "
            f"(expected {FORMAT_VERSION})"
        )
    for key, e in manifest["entries"].items():
        if not (
            isinstance(e, dict)
            and {"file", "kind", "sha256"} <= set(e)
            and "/" not in str(e["file"])
        ):
            raise UserError(f"{str(mpath)!r}: entry {key!r} is malformed")
        if e["kind"] not in _EXT:
            raise UserError(
                f"{str(mpath)!r}: entry {key!r} is of kind {e['kind']!r}, which poem does not "
                f"read (known kinds: {', '.join(_EXT)}); a checkpoint holds data only, and "
                "loading it never runs code from it"
            )
    return manifest


def verify_checkpoint(
    path: str | os.PathLike[str], entries: Collection[str] | None = None
) -> dict[str, Any]:
    """Check the manifest and the SHA-256 of every file (or of ``entries`` only, those the
    checkpoint has: readers that need a few entries need not hash the replay buffer); returns
    the manifest.

    Raises ``ValueError`` naming the missing or corrupt file.
    """
    p = Path(path)
    manifest = read_manifest(p)
    for key in manifest["entries"]:
        if entries is None or key in entries:
            _verified_entry(p, manifest, key)
    return manifest


def _verified_entry(p: Path, manifest: dict[str, Any], key: str) -> Path:
    """The file of entry ``key`` of checkpoint ``p``, after checking it against the manifest."""
    e = manifest["entries"][key]
    fpath = p / e["file"]
    if not fpath.is_file():
        raise UserError(f"{str(fpath)!r} (entry {key!r}) is missing from checkpoint {str(p)!r}")
    digest = _sha256(fpath)
    if digest != e["sha256"]:
        raise UserError(
            f"{str(fpath)!r} (entry {key!r}) is corrupt: sha256 {digest} does not match the "
            f"manifest's {e['sha256']}"
        )
    return fpath


def read_entry(path: str | os.PathLike[str], key: str) -> Any:
    """One entry of checkpoint ``path`` (its file's SHA-256 verified), without loading the
    others; a missing entry raises ``KeyError``, a corrupt one ``ValueError``."""
    p = Path(path)
    manifest = read_manifest(p)
    fpath = _verified_entry(p, manifest, key)  # (KeyError for an entry it does not have)
    return _read(fpath, manifest["entries"][key]["kind"])


def load_checkpoint(path: str | os.PathLike[str]) -> Checkpoint:
    """Verify and load checkpoint ``path``; corruption raises ``ValueError`` naming the file."""
    p = Path(path)
    manifest = verify_checkpoint(p)
    payload: dict[str, Any] = {}
    for key, e in manifest["entries"].items():
        fpath = p / e["file"]
        try:
            payload[key] = _read(fpath, e["kind"])
        except ValueError as exc:
            raise UserError(f"{str(fpath)!r} (entry {key!r}) cannot be read ({exc})") from None
    step = manifest.get("step")
    return Checkpoint(
        p, int(step) if isinstance(step, int) else -1, payload, dict(manifest.get("meta") or {})
    )


def _scan(root: Path) -> tuple[list[tuple[int, Path]], list[tuple[int, Path]]]:
    """(complete-named, tmp) checkpoint directories under ``root``, each sorted by step."""
    done: list[tuple[int, Path]] = []
    tmp: list[tuple[int, Path]] = []
    if not root.is_dir():
        return done, tmp
    for child in root.iterdir():
        if not child.is_dir():
            continue
        if m := _DIR_RE.match(child.name):
            done.append((int(m.group(1)), child))
        elif m := _TMP_RE.match(child.name):
            tmp.append((int(m.group(1)), child))
    return sorted(done), sorted(tmp)


def list_checkpoints(directory: str | os.PathLike[str]) -> list[Path]:
    """Checkpoint directories named ``ckpt-<step>`` (not verified), oldest first."""
    return [p for _, p in _scan(Path(directory))[0]]


def latest_checkpoint(
    directory: str | os.PathLike[str], entries: Collection[str] | None = None
) -> Path | None:
    """The newest complete, verified checkpoint under ``directory``, or None (``entries``:
    verify only these entries' files, see :func:`verify_checkpoint`).

    Half-written ``.tmp`` directories, checkpoints without a manifest and checkpoints whose
    files do not match their checksums are skipped, each with a :class:`CheckpointWarning`
    naming it and the reason.
    """
    done, tmp = _scan(Path(directory))
    for _, p in tmp:
        warnings.warn(
            f"skipping half-written checkpoint {str(p)!r} (a save was interrupted)",
            CheckpointWarning,
            stacklevel=2,
        )
    for _, p in reversed(done):
        try:
            verify_checkpoint(p, entries)
        except ValueError as exc:
            warnings.warn(f"skipping checkpoint {str(p)!r}: {exc}", CheckpointWarning, stacklevel=2)
            continue
        return p
    return None


def keep_last(directory: str | os.PathLike[str], n: int) -> list[Path]:
    """Prune checkpoints, keeping the newest ``n`` verified ones; returns the removed paths.

    Everything older than the oldest kept checkpoint is removed (including corrupt ones and
    stale ``.tmp`` directories); corrupt or ``.tmp`` directories newer than it are left alone
    (they may be under inspection or, for ``.tmp``, being written). Verification hashes the
    files of the checkpoints it inspects, newest first, until ``n`` verified ones are found.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise UserError(f"n must be an integer >= 1 (checkpoints to keep), got {n!r}")
    done, tmp = _scan(Path(directory))
    kept: list[int] = []
    for step, p in reversed(done):
        try:
            verify_checkpoint(p)
        except ValueError:
            continue
        kept.append(step)
        if len(kept) == n:
            break
    if not kept:
        return []
    cutoff = min(kept)
    removed = []
    for step, p in done + tmp:
        if step < cutoff:
            shutil.rmtree(p)
            removed.append(p)
    return sorted(removed)
