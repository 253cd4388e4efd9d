"""Reading the analysis result files back: :class:`JsonDoc`, a JSON object read key by key.

Each typed result (:class:`poem.analysis.evaluate.RunEvaluation`,
:class:`poem.analysis.body_game.ShapleyAnalysis`, :class:`poem.analysis.ablation.AblationResult`,
:class:`poem.analysis.study.Study`) has ``to_json()`` and a classmethod ``from_json(data,
source)``; ``from_json`` reads through a :class:`JsonDoc`, so a missing key or a value of the
wrong type raises :class:`poem.errors.UserError` naming the file and the key's path (e.g.
``evaluation.json: evolved_vs_fixed.x.agent must be an integer, got 'a'``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from poem.atomic import write_text_atomic
from poem.errors import UserError


def _shown(value: Any) -> str:
    """A short repr of a JSON value for an error message."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _kind(value: Any) -> str:
    if isinstance(value, Mapping):
        return "a JSON object"
    if isinstance(value, list):
        return "a list"
    return _shown(value)


def _is_number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


class JsonDoc:
    """A JSON object of the result file ``source`` at ``path`` (dotted keys from the top; ``""``
    for the document itself), with typed getters that raise :class:`UserError` naming the key."""

    def __init__(self, data: Any, source: str, path: str = "") -> None:
        if not isinstance(data, Mapping):
            what = path or "the document"
            raise UserError(f"{source}: {what} must be a JSON object, got {_kind(data)}")
        self.data = data
        self.source = source
        self.path = path

    @classmethod
    def of(cls, data: Any, source: str) -> JsonDoc:
        """``data`` itself when it is a :class:`JsonDoc` (a nested object), else the document
        ``data`` of the file ``source``."""
        return data if isinstance(data, JsonDoc) else cls(data, source)

    def where(self, key: str | int) -> str:
        """The dotted path of ``key`` (``[i]`` for a list index)."""
        if isinstance(key, int):
            return f"{self.path}[{key}]"
        return f"{self.path}.{key}" if self.path else key

    def error(self, key: str | int, what: str, value: Any) -> UserError:
        """``source: path.key must be <what>, got <value>``."""
        return UserError(f"{self.source}: {self.where(key)} must be {what}, got {_kind(value)}")

    def wrong_length(self, key: str | int, expected: int, got: int) -> UserError:
        """``source: path.key must have <expected> entries, got <got>``."""
        return UserError(
            f"{self.source}: {self.where(key)} must have {expected} entries, got {got}"
        )

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str) -> Any:
        """The value under ``key``, of any type; a missing key raises."""
        if key not in self.data:
            raise UserError(f"{self.source}: key {self.where(key)!r} is missing")
        return self.data[key]

    # ---------------------------------------------------------------- scalars
    def integer(self, key: str) -> int:
        v = self.raw(key)
        if not isinstance(v, int) or isinstance(v, bool):
            raise self.error(key, "an integer", v)
        return int(v)

    def number(self, key: str) -> float:
        v = self.raw(key)
        if not _is_number(v):
            raise self.error(key, "a number", v)
        return float(v)

    def number_or(self, key: str, default: float) -> float:
        """A number; ``null`` (a non-finite value as :func:`write_json` writes it) → ``default``."""
        v = self.raw(key)
        if v is None:
            return default
        if not _is_number(v):
            raise self.error(key, "a number or null", v)
        return float(v)

    def text(self, key: str) -> str:
        v = self.raw(key)
        if not isinstance(v, str):
            raise self.error(key, "a string", v)
        return v

    def flag(self, key: str) -> bool:
        v = self.raw(key)
        if not isinstance(v, bool):
            raise self.error(key, "true or false", v)
        return v

    # ---------------------------------------------------------------- containers
    def doc(self, key: str) -> JsonDoc:
        """The JSON object under ``key``."""
        return JsonDoc(self.raw(key), self.source, self.where(key))

    def items(self, key: str) -> list[Any]:
        v = self.raw(key)
        if not isinstance(v, list):
            raise self.error(key, "a list", v)
        return v

    def docs(self, key: str) -> list[JsonDoc]:
        """The list of JSON objects under ``key``."""
        sub = self.where(key)
        return [JsonDoc(x, self.source, f"{sub}[{i}]") for i, x in enumerate(self.items(key))]

    def integers(self, key: str) -> tuple[int, ...]:
        out = self.items(key)
        if not all(isinstance(x, int) and not isinstance(x, bool) for x in out):
            raise self.error(key, "a list of integers", out)
        return tuple(int(x) for x in out)

    def texts(self, key: str) -> tuple[str, ...]:
        out = self.items(key)
        if not all(isinstance(x, str) for x in out):
            raise self.error(key, "a list of strings", out)
        return tuple(out)

    def floats(self, key: str, null: float = math.nan, size: int | None = None) -> np.ndarray:
        """A list of numbers as float64; ``null`` entries become ``null``; ``size``: its length."""
        out = self.items(key)
        if not all(x is None or _is_number(x) for x in out):
            raise self.error(key, "a list of numbers", out)
        if size is not None and len(out) != size:
            raise self.wrong_length(key, size, len(out))
        return np.asarray([null if x is None else float(x) for x in out], dtype=np.float64)

    def mapping(self, key: str) -> dict[str, Any]:
        """The JSON object under ``key`` as a plain dict (its values of any type)."""
        return dict(self.doc(key).data)

    def numbers(self, key: str) -> dict[str, float]:
        """A JSON object of numbers as ``{name: float}``."""
        d = self.mapping(key)
        if not all(_is_number(v) for v in d.values()):
            raise self.error(key, "an object of numbers", d)
        return {str(k): float(v) for k, v in d.items()}

    def numbers_or_null(self, key: str) -> dict[str, float | None]:
        """A JSON object of numbers or ``null`` (a non-finite value as :func:`write_json`
        writes it) as ``{name: float | None}``."""
        d = self.mapping(key)
        if not all(v is None or _is_number(v) for v in d.values()):
            raise self.error(key, "an object of numbers or nulls", d)
        return {str(k): None if v is None else float(v) for k, v in d.items()}

    def counts(self, key: str) -> dict[str, int]:
        """A JSON object of integers as ``{name: int}``."""
        d = self.mapping(key)
        if not all(isinstance(v, int) and not isinstance(v, bool) for v in d.values()):
            raise self.error(key, "an object of integers", d)
        return {str(k): int(v) for k, v in d.items()}


def floats_json(x: Any) -> list[float | None]:
    """A JSON-safe list of numbers: non-finite entries (an infinite stderr) → ``None``."""
    return [float(v) if math.isfinite(v) else None for v in np.asarray(x, np.float64).tolist()]


def write_json(path: str | Path, data: dict[str, Any]) -> Path:
    """Write ``data`` as indented JSON, atomically."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(p, json.dumps(data, indent=2, sort_keys=False) + "\n")
    return p


def read_json(path: str | Path, what: str) -> dict[str, Any]:
    """Read a JSON object; a missing or malformed file raises :class:`UserError` naming it."""
    p = Path(path)
    if not p.is_file():
        raise UserError(f"{what} {str(p)!r} does not exist")
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise UserError(f"{what} {str(p)!r} is not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise UserError(f"{what} {str(p)!r} must hold a JSON object")
    return data
