"""JSON (de)serialisation of genotypes, with a schema version and a content hash (the body id)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from poem.genotype.schema import EDGE_FIELDS, Edge, Genotype, Node

SCHEMA_VERSION = 1


def to_dict(g: Genotype) -> dict[str, Any]:
    return {
        "schema_version": SCHEMA_VERSION,
        "cap": g.cap,
        "nodes": [
            {"name": n.name, "shape": n.shape, "radius": n.radius, "length": n.length,
             "joint_limit": n.joint_limit}
            for n in g.nodes
        ],
        "edges": [
            {"name": e.name, "parent": e.parent, "child": e.child, "reflection": e.reflection,
             **{f: getattr(e, f) for f in EDGE_FIELDS}}
            for e in g.edges
        ],
        "reference": [float(x) for x in g.reference],
    }


def from_dict(d: Any, *, source: str = "genotype") -> Genotype:
    """Inverse of :func:`to_dict`; every malformed field raises ``ValueError`` naming it."""
    if not isinstance(d, dict):
        raise ValueError(f"{source}: expected a JSON object, got {type(d).__name__}")
    version = d.get("schema_version")
    if version != SCHEMA_VERSION:
        raise ValueError(
            f"{source}: schema_version {version!r} is not supported (expected {SCHEMA_VERSION})"
        )
    try:
        nodes = [
            Node(str(n["name"]), n["shape"], float(n["radius"]),
                 None if n.get("length") is None else float(n["length"]),
                 None if n.get("joint_limit") is None else float(n["joint_limit"]))
            for n in d["nodes"]
        ]
        edges = [
            Edge(name=str(e["name"]), parent=str(e["parent"]), child=str(e["child"]),
                 reflection=bool(e["reflection"]), **{f: float(e[f]) for f in EDGE_FIELDS})
            for e in d["edges"]
        ]
        reference = np.asarray([float(x) for x in d["reference"]])
        cap = float(d.get("cap", 0.1))
    except KeyError as exc:
        raise ValueError(f"{source}: missing field {exc.args[0]!r}") from None
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{source}: malformed value ({exc})") from None
    return Genotype.create(nodes, edges, reference=reference, cap=cap)


def dumps(g: Genotype) -> str:
    return json.dumps(to_dict(g), indent=2, sort_keys=True)


def loads(text: str, *, source: str = "genotype") -> Genotype:
    try:
        d = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{source}: not valid JSON ({exc})") from None
    return from_dict(d, source=source)


def save(g: Genotype, path: str | Path) -> None:
    Path(path).write_text(dumps(g))


def load(path: str | Path) -> Genotype:
    p = Path(path)
    if not p.exists():
        raise ValueError(f"genotype file {str(p)!r} does not exist")
    return loads(p.read_text(), source=str(p))


def body_id(g: Genotype) -> str:
    """A content hash of the genotype (graph, values, bounds): equal bodies share an id.

    Values are rounded to 12 significant digits so that a JSON round trip keeps the id.
    """
    d = to_dict(g)

    def canon(x: Any) -> Any:
        if isinstance(x, float):
            return float(f"{x:.12g}")
        if isinstance(x, list):
            return [canon(y) for y in x]
        if isinstance(x, dict):
            return {k: canon(v) for k, v in x.items()}
        return x

    blob = json.dumps(canon(d), sort_keys=True, separators=(",", ":")).encode()
    return hashlib.sha256(blob).hexdigest()[:16]
