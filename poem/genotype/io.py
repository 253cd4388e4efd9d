"""JSON (de)serialisation of genotypes, with a schema version and a content hash (the body id)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from poem.atomic import write_text_atomic
from poem.errors import UserError
from poem.genotype.schema import EDGE_FIELDS, Edge, Genotype, Node

SCHEMA_VERSION = 1


def to_dict(g: Genotype) -> dict[str, Any]:
    return {
        "schema_version": SCHEMA_VERSION,
        "cap": g.cap,
        "nodes": [
            {
                "name": n.name,
                "shape": n.shape,
                "radius": n.radius,
                "length": n.length,
                "joint_limit": n.joint_limit,
            }
            for n in g.nodes
        ],
        "edges": [
            {
                "name": e.name,
                "parent": e.parent,
                "child": e.child,
                "reflection": e.reflection,
                **{f: getattr(e, f) for f in EDGE_FIELDS},
            }
            for e in g.edges
        ],
        "reference": [float(x) for x in g.reference],
    }


_TOP_FIELDS = {"schema_version", "cap", "nodes", "edges", "reference"}
_NODE_FIELDS = {"name", "shape", "radius", "length", "joint_limit"}
_EDGE_ALL = {"name", "parent", "child", "reflection", *EDGE_FIELDS}


def _fields(obj: Any, known: set[str], where: str) -> dict[str, Any]:
    if not isinstance(obj, dict):
        raise UserError(f"{where}: expected a JSON object, got {type(obj).__name__}")
    unknown = sorted(set(obj) - known)
    if unknown:
        raise UserError(
            f"{where}: unknown field {unknown[0]!r} (known: {', '.join(sorted(known))})"
        )
    missing = sorted(known - set(obj) - {"length", "joint_limit"})
    if missing:
        raise UserError(f"{where}: missing field {missing[0]!r}")
    return obj


def _number(x: Any, where: str, optional: bool = False) -> float | None:
    if x is None and optional:
        return None
    if isinstance(x, bool) or not isinstance(x, int | float):
        raise UserError(f"{where}: expected a number, got {x!r}")
    return float(x)


def _string(x: Any, where: str) -> str:
    if not isinstance(x, str):
        raise UserError(f"{where}: expected a string, got {x!r}")
    return x


def _list(x: Any, where: str) -> list:
    if not isinstance(x, list):
        raise UserError(f"{where}: expected a JSON list, got {type(x).__name__}")
    return x


def from_dict(d: Any, *, source: str = "genotype") -> Genotype:
    """Inverse of :func:`to_dict`; every malformed field (missing, unknown, of the wrong JSON
    type: a string for a number, anything but true/false for ``reflection``) raises
    ``ValueError`` naming it."""
    if not isinstance(d, dict):
        raise UserError(f"{source}: expected a JSON object, got {type(d).__name__}")
    version = d.get("schema_version")
    if version != SCHEMA_VERSION:
        raise UserError(
            f"{source}: schema_version {version!r} is not supported (expected {SCHEMA_VERSION})"
        )
    _fields(d, _TOP_FIELDS, source)
    nodes = []
    for i, n in enumerate(_list(d["nodes"], f"{source}.nodes")):
        w = f"{source}.nodes[{i}]"
        _fields(n, _NODE_FIELDS, w)
        nodes.append(
            Node(
                _string(n["name"], f"{w}.name"),
                _string(n["shape"], f"{w}.shape"),  # type: ignore[arg-type]
                _number(n["radius"], f"{w}.radius"),  # type: ignore[arg-type]
                _number(n.get("length"), f"{w}.length", optional=True),
                _number(n.get("joint_limit"), f"{w}.joint_limit", optional=True),
            )
        )
    edges = []
    for i, e in enumerate(_list(d["edges"], f"{source}.edges")):
        w = f"{source}.edges[{i}]"
        _fields(e, _EDGE_ALL, w)
        if not isinstance(e["reflection"], bool):
            raise UserError(f"{w}.reflection: expected true or false, got {e['reflection']!r}")
        edges.append(
            Edge(
                name=_string(e["name"], f"{w}.name"),
                parent=_string(e["parent"], f"{w}.parent"),
                child=_string(e["child"], f"{w}.child"),
                reflection=e["reflection"],
                **{
                    f: _number(e[f], f"{w}.{f}")  # type: ignore[arg-type]
                    for f in EDGE_FIELDS
                },
            )
        )
    reference = np.asarray(
        [
            _number(x, f"{source}.reference[{i}]")
            for i, x in enumerate(_list(d["reference"], f"{source}.reference"))
        ],
        dtype=np.float64,
    )
    cap = _number(d["cap"], f"{source}.cap")
    try:
        return Genotype.create(nodes, edges, reference=reference, cap=cap)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise UserError(f"{source}: {exc}") from None


def dumps(g: Genotype) -> str:
    return json.dumps(to_dict(g), indent=2, sort_keys=True)


def loads(text: str, *, source: str = "genotype") -> Genotype:
    try:
        d = json.loads(text)
    except json.JSONDecodeError as exc:
        raise UserError(f"{source}: not valid JSON ({exc})") from None
    return from_dict(d, source=source)


def save(g: Genotype, path: str | Path) -> None:
    write_text_atomic(path, dumps(g))


def load(path: str | Path) -> Genotype:
    p = Path(path)
    if not p.exists():
        raise UserError(f"genotype file {str(p)!r} does not exist")
    return loads(p.read_text(), source=str(p))


def named_body(spec: str) -> Genotype:
    """The genotype ``spec`` names: a built-in body (:data:`poem.genotype.ant.BODIES`: ``ant``,
    ``bug``) or the path of a genotype JSON file (:func:`save`'s format)."""
    from poem.genotype.ant import BODIES

    if spec in BODIES:
        return BODIES[spec]()
    if not spec.endswith(".json"):
        raise UserError(
            f"body {spec!r} is neither a built-in body ({', '.join(BODIES)}) nor a genotype "
            "JSON file (a path ending in .json)"
        )
    return load(spec)


def body_id(g: Genotype) -> str:
    """A content hash of the genotype (graph, values, bounds): equal bodies share an id.

    Values are rounded to 12 significant digits so that a JSON round trip keeps the id (two
    genotypes closer than that share it), and −0.0 counts as 0.0 (they compare equal).
    """
    d = to_dict(g)

    def canon(x: Any) -> Any:
        if isinstance(x, float):
            return float(f"{x:.12g}") + 0.0  # (−0.0 + 0.0 is 0.0)
        if isinstance(x, list):
            return [canon(y) for y in x]
        if isinstance(x, dict):
            return {k: canon(v) for k, v in x.items()}
        return x

    blob = json.dumps(canon(d), sort_keys=True, separators=(",", ":")).encode()
    return hashlib.sha256(blob).hexdigest()[:16]
