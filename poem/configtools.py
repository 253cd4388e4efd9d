"""Frozen-dataclass configs ↔ plain dicts/YAML, with ``key=value`` overrides and strict checks.

Every config in poem is a frozen dataclass with a docstring per field. :func:`from_dict` builds
one from a nested dict and fails, before any work starts, with a message naming the dotted key
of an unknown field or a value of the wrong type.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import re
import textwrap
import types
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

import yaml

from poem.errors import UserError

T = TypeVar("T")


class ConfigError(UserError):
    """A malformed config: names the dotted key and what was expected."""


class _Loader(yaml.SafeLoader):
    """YAML as a config author means it: YAML 1.2's booleans and floats — only true/false are
    booleans (``off``, ``on``, ``yes``, ``no`` stay strings, e.g.
    ``league.warm_start.teacher: off``) and numbers in exponent form without a dot (``1e-4``,
    ``8e6``) are numbers; integers as PyYAML reads them (``1_000``)."""


_BOOL, _FLOAT = "tag:yaml.org,2002:bool", "tag:yaml.org,2002:float"
_Loader.yaml_implicit_resolvers = {
    ch: [(tag, rx) for tag, rx in resolvers if tag not in (_BOOL, _FLOAT)]
    for ch, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_Loader.add_implicit_resolver(
    _BOOL, re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"), list("tTfF")
)
_Loader.add_implicit_resolver(
    _FLOAT,
    re.compile(
        r"""^(?:[-+]?[0-9][0-9_]*\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                  |[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+
                  |[-+]?\.[0-9][0-9_]*(?:[eE][-+]?[0-9]+)?
                  |[-+]?\.(?:inf|Inf|INF)
                  |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


class _Dumper(yaml.SafeDumper):
    """Quotes every string that :class:`_Loader` or PyYAML's safe loader would read as
    something else (``'1e-4'``, ``'off'``)."""


_Dumper.add_implicit_resolver(
    _FLOAT, _Loader.yaml_implicit_resolvers["1"][-1][1], list("-+0123456789.")
)


def parse_yaml(text: str) -> Any:
    """``yaml.safe_load`` with the config scalars of :class:`_Loader`."""
    return yaml.load(text, Loader=_Loader)  # noqa: S506 (a SafeLoader subclass)


def to_dict(cfg: Any) -> Any:
    """A nested plain dict (YAML-safe) of a dataclass config."""
    if dataclasses.is_dataclass(cfg) and not isinstance(cfg, type):
        return {f.name: to_dict(getattr(cfg, f.name)) for f in dataclasses.fields(cfg)}
    if isinstance(cfg, Mapping):
        return {str(k): to_dict(v) for k, v in cfg.items()}
    if isinstance(cfg, tuple | list):
        return [to_dict(v) for v in cfg]
    return cfg


def _coerce(tp: Any, value: Any, key: str) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                return _coerce(a, value, key)
            except ConfigError as exc:
                errors.append(str(exc))
        raise ConfigError(f"{key}: {value!r} matches none of {tp}")
    if origin is typing.Literal:
        if value not in args:
            raise ConfigError(f"{key}: {value!r} is not one of {list(args)}")
        return value
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        return from_dict(tp, value, prefix=key)
    if origin in (tuple, Sequence) or tp is tuple:
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{key}: expected a list, got {value!r}")
        if args and args[-1] is not Ellipsis and len(args) != len(value):
            raise ConfigError(f"{key}: expected {len(args)} values, got {len(value)}")
        inner = args[0] if args else Any
        return tuple(
            _coerce(args[i] if args and args[-1] is not Ellipsis else inner, v, f"{key}[{i}]")
            for i, v in enumerate(value)
        )
    if origin in (dict, Mapping) or tp is dict:
        if not isinstance(value, Mapping):
            raise ConfigError(f"{key}: expected a mapping, got {value!r}")
        vt = args[1] if args else Any
        return {str(k): _coerce(vt, v, f"{key}.{k}") for k, v in value.items()}
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{key}: expected true/false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not (
            isinstance(value, int) or (isinstance(value, float) and value.is_integer())
        ):
            raise ConfigError(f"{key}: expected an integer, got {value!r}")
        return int(value)
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{key}: expected a number, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{key}: expected a string, got {value!r}")
        return value
    return value


def from_dict(cls: type[T], data: Any, prefix: str = "") -> T:
    """Build the dataclass ``cls`` from a nested dict; unknown keys and bad types raise."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"{prefix or 'config'}: expected a mapping, got {data!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - set(fields))
    if unknown:
        where = f"{prefix}." if prefix else ""
        raise ConfigError(
            f"unknown config key {where}{unknown[0]!r}; valid keys"
            f"{' of ' + prefix if prefix else ''}: {', '.join(sorted(fields))}"
        )
    kwargs = {}
    for name, value in data.items():
        key = f"{prefix}.{name}" if prefix else name
        kwargs[name] = _coerce(hints[name], value, key)
    try:
        return cls(**kwargs)
    except ConfigError:
        raise
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{prefix or 'config'}: {exc}") from None


def merge(base: dict, update: Mapping) -> dict:
    """Deep-merge ``update`` into a copy of ``base``."""
    out = dict(base)
    for k, v in update.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), dict):
            out[k] = merge(out[k], v)
        else:
            out[k] = v
    return out


def apply_overrides(data: dict, overrides: Sequence[str]) -> dict:
    """Apply ``a.b.c=value`` strings (values parsed as YAML: numbers, bools, lists)."""
    out = merge(data, {})
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"override {item!r} must look like key.path=value")
        key, raw = item.split("=", 1)
        parts = key.strip().split(".")
        node = out
        for i, p in enumerate(parts[:-1]):
            if not isinstance(node.get(p), dict):
                raise ConfigError(f"unknown config key {'.'.join(parts[: i + 1])!r} in {item!r}")
            node[p] = dict(node[p])
            node = node[p]
        if parts[-1] not in node:
            raise ConfigError(f"unknown config key {key.strip()!r} in override {item!r}")
        try:
            node[parts[-1]] = parse_yaml(raw)
        except yaml.YAMLError as exc:
            raise ConfigError(f"override {item!r}: the value is not valid YAML: {exc}") from None
    return out


def load_yaml(path: str | Path) -> dict:
    p = Path(path)
    if not p.exists():
        raise ConfigError(f"config file {str(p)!r} does not exist")
    try:
        data = parse_yaml(p.read_text())
    except yaml.YAMLError as exc:
        raise ConfigError(f"config file {str(p)!r} is not valid YAML: {exc}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"config file {str(p)!r} must hold a mapping, got {type(data).__name__}")
    return data


def dump_yaml(cfg: Any, **kw: Any) -> str:
    """YAML of a config (or plain data) that :func:`parse_yaml` reads back as it was."""
    return yaml.dump(to_dict(cfg), Dumper=_Dumper, sort_keys=False, **kw)


def field_docs(cls: Any) -> dict[str, str]:
    """Field name → docstring of the dataclass ``cls``: the string literal under each field in
    its source (the attribute docstrings this project writes), "" for a field without one."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):  # fields of base classes first, overridden below
        if not dataclasses.is_dataclass(klass):
            continue
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(typing.cast(type, klass))))
        except (OSError, TypeError):
            continue
        body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
        for stmt, after in zip(body, [*body[1:], None], strict=True):
            if isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name):
                doc = ""
                if (
                    isinstance(after, ast.Expr)
                    and isinstance(after.value, ast.Constant)
                    and isinstance(after.value.value, str)
                ):
                    doc = inspect.cleandoc(after.value.value)
                docs[stmt.target.id] = doc
    return {f.name: docs.get(f.name, "") for f in dataclasses.fields(cls)}


def describe(cfg: Any, key: str | None = None) -> str:
    """The config ``cfg`` (a dataclass) as YAML-like text with every field's docstring as a
    comment above it; ``key`` (dotted) narrows it to one section or field (ConfigError if the
    config has no such key)."""
    node: Any = cfg
    path: list[str] = []
    doc_owner: Any = None
    for part in key.split(".") if key else []:
        if not (
            dataclasses.is_dataclass(node) and part in {f.name for f in dataclasses.fields(node)}
        ):
            raise ConfigError(f"unknown config key {key!r} (no {'.'.join([*path, part])!r})")
        doc_owner, node = node, getattr(node, part)
        path.append(part)
    lines: list[str] = []
    if path and not dataclasses.is_dataclass(node):  # one field: its value and whole docstring
        doc = field_docs(type(doc_owner)).get(path[-1], "")
        lines += [f"# {line}".rstrip() for line in doc.splitlines()]
        lines.append(f"{key}: {_flow(node)}")
        return "\n".join(lines) + "\n"

    def walk(obj: Any, indent: str) -> None:
        docs = field_docs(type(obj))
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            doc = docs.get(f.name, "")
            if doc:
                first = doc.split("\n\n")[0].replace("\n", " ")
                lines.extend(
                    textwrap.wrap(
                        first, 100, initial_indent=f"{indent}# ", subsequent_indent=f"{indent}# "
                    )
                )
            if dataclasses.is_dataclass(value):
                lines.append(f"{indent}{f.name}:")
                walk(value, indent + "  ")
            else:
                lines.append(f"{indent}{f.name}: {_flow(value)}")

    if path:
        lines.append(f"{key}:")
    walk(node, "  " if path else "")
    return "\n".join(lines) + "\n"


def _flow(value: Any) -> str:
    """One value as one line of YAML that :func:`parse_yaml` reads back."""
    text = yaml.dump(to_dict(value), Dumper=_Dumper, default_flow_style=True)
    return text.strip().removesuffix("...").strip()
