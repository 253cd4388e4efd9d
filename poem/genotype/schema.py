"""The graph genotype of a body (paper §3, Appendix 5, Tables 1–2).

A genotype is a directed acyclic graph. **Nodes** are rigid parts; **edges** place a child part on
its parent. Each node and edge carries a fixed set of values; some are *immutable* (a node's
shape, an edge's reflection and its endpoints: they fix the topology) and the others are the
*mutable parameters* that evolution changes and the Shapley analysis attributes.

Node values (Table 1)
    ``shape``        "sphere" or "capsule" (immutable)
    ``radius``       metres (mutable)
    ``length``       metres, capsules only (mutable; spheres have none)
    ``joint_limit``  radians, half-range of the hinge attaching the part to its parent
                     (mutable; the root has none)

Edge values (Table 2), all mutable but ``reflection``
    ``x_rotation``, ``y_rotation``, ``z_rotation``   radians, orientation of the child in the
                                                     attachment frame (intrinsic x-y-z order)
    ``scale``            multiplies the child's radius and length
    ``parent_position``  where on the parent the child attaches (fraction; see ``poem.sim.body``)
    ``parent_rotation``  radians, rotation of the attachment frame around the parent
    ``reflection``       bool (immutable): also express a mirrored copy of the child

The geometric meaning of every edge value is fixed in :mod:`poem.sim.body`, which is the only
place that turns values into a MuJoCo model. This module is pure: no physics.

Parameter names are dotted ``"<node or edge name>.<field>"``, e.g. ``"knee.parent_rotation"``.
The **vector order** is fixed: nodes in graph order, each node's fields in the order
``radius, length, joint_limit`` (those it has), then edges in graph order, each edge's fields in
the order ``x_rotation, y_rotation, z_rotation, scale, parent_position, parent_rotation``. For
the ant this gives the 25 names of :data:`poem.genotype.ant.ANT_PARAMETER_NAMES`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Literal

import numpy as np

Shape = Literal["sphere", "capsule"]
SHAPES: tuple[str, ...] = ("sphere", "capsule")

NODE_FIELDS: tuple[str, ...] = ("radius", "length", "joint_limit")
EDGE_FIELDS: tuple[str, ...] = (
    "x_rotation",
    "y_rotation",
    "z_rotation",
    "scale",
    "parent_position",
    "parent_rotation",
)


@dataclass(frozen=True)
class Node:
    """A rigid part: its shape, size and the limit of the hinge that attaches it to its parent.

    Attributes:
      name: unique name in the graph, used in parameter names and MuJoCo body names.
      shape: "sphere" or "capsule" (immutable under evolution).
      radius: metres, > 0.
      length: metres, > 0 for capsules (the distance between the two hemisphere centres);
        ``None`` for spheres.
      joint_limit: radians, > 0, half the range of the hinge joint to the parent; ``None`` for the
        root, which has no parent (it is attached to the world by a free joint).
    """

    name: str
    shape: Shape
    radius: float
    length: float | None = None
    joint_limit: float | None = None

    def mutable_fields(self) -> tuple[str, ...]:
        return tuple(f for f in NODE_FIELDS if getattr(self, f) is not None)


@dataclass(frozen=True)
class Edge:
    """Places ``child`` on ``parent``; see :mod:`poem.sim.body` for the geometry of each value."""

    name: str
    parent: str
    child: str
    x_rotation: float
    y_rotation: float
    z_rotation: float
    scale: float
    parent_position: float
    parent_rotation: float
    reflection: bool = False

    def mutable_fields(self) -> tuple[str, ...]:
        return EDGE_FIELDS


@dataclass(frozen=True, eq=False)
class Genotype:
    """A body genotype: the graph plus the bounds of its mutable parameters.

    ``reference`` is the body-fixed value of every mutable parameter (in vector order); the bounds
    are ``reference ± cap·|reference|`` (paper Appendix 7: ±10%), so a negative value gets
    correctly ordered bounds and a zero value has bounds [0, 0]. Operators that create new
    genotypes (``from_vector``, sampling, mutation, hybrids) keep the reference and the cap, so
    the bounds never drift with evolution.

    Construct with :meth:`Genotype.create` (validates); the dataclass constructor trusts its
    inputs.
    """

    nodes: tuple[Node, ...]
    edges: tuple[Edge, ...]
    reference: np.ndarray
    cap: float = 0.1

    # ------------------------------------------------------------------ construction
    @classmethod
    def create(
        cls,
        nodes: tuple[Node, ...] | list[Node],
        edges: tuple[Edge, ...] | list[Edge],
        reference: np.ndarray | None = None,
        cap: float = 0.1,
    ) -> Genotype:
        """Validate a graph and build a genotype (``reference=None``: this body is its own)."""
        nodes, edges = tuple(nodes), tuple(edges)
        _validate_graph(nodes, edges)
        if not (np.isfinite(cap) and 0.0 <= cap < 1.0):
            raise ValueError(f"cap must be in [0, 1), got {cap!r}")
        probe = cls(nodes, edges, np.zeros(0), cap)
        values = probe._raw_vector()
        ref = values.copy() if reference is None else np.asarray(reference, dtype=np.float64)
        if ref.shape != values.shape:
            raise ValueError(
                f"reference has shape {ref.shape}, expected {values.shape} "
                f"({len(values)} mutable parameters)"
            )
        if not np.all(np.isfinite(ref)):
            raise ValueError("reference contains NaN or Inf")
        g = cls(nodes, edges, ref, float(cap))
        g.check_bounds(values)
        return g

    # ------------------------------------------------------------------ names and vectors
    @property
    def parameter_names(self) -> tuple[str, ...]:
        names = [f"{n.name}.{f}" for n in self.nodes for f in n.mutable_fields()]
        names += [f"{e.name}.{f}" for e in self.edges for f in e.mutable_fields()]
        return tuple(names)

    @property
    def n_parameters(self) -> int:
        return len(self.parameter_names)

    def _raw_vector(self) -> np.ndarray:
        vals = [float(getattr(n, f)) for n in self.nodes for f in n.mutable_fields()]
        vals += [float(getattr(e, f)) for e in self.edges for f in e.mutable_fields()]
        return np.asarray(vals, dtype=np.float64)

    def to_vector(self) -> np.ndarray:
        """The mutable parameters as a float64 array in the documented fixed order."""
        return self._raw_vector()

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper), each (n_parameters,): reference ∓ cap·|reference|."""
        delta = self.cap * np.abs(self.reference)
        return self.reference - delta, self.reference + delta

    def check_bounds(self, values: np.ndarray) -> None:
        """Raise ``ValueError`` naming the first parameter that is NaN or outside its bounds."""
        values = np.asarray(values, dtype=np.float64)
        lo, hi = self.bounds
        names = self.parameter_names
        # A relative tolerance absorbs float round-off of values written to and read from JSON.
        tol = 1e-9 * np.maximum(1.0, np.abs(self.reference))
        for i, name in enumerate(names):
            v = float(values[i])
            if not np.isfinite(v):
                raise ValueError(f"parameter {name!r} is {v!r}; expected a finite number")
            if v < lo[i] - tol[i] or v > hi[i] + tol[i]:
                raise ValueError(
                    f"parameter {name!r} = {v!r} is outside its bounds "
                    f"[{float(lo[i])!r}, {float(hi[i])!r}]"
                )

    def from_vector(self, values: np.ndarray | list[float], *, clip: bool = False) -> Genotype:
        """A genotype of the same graph with the mutable parameters set from ``values``.

        Raises ``ValueError`` for a wrong length, NaN/Inf, or a value outside its bounds (unless
        ``clip=True``, which clips into the bounds; NaN is never accepted).
        """
        v = np.asarray(values, dtype=np.float64)
        if v.ndim != 1 or v.shape[0] != self.n_parameters:
            raise ValueError(
                f"vector has shape {v.shape}, expected ({self.n_parameters},): "
                f"one value per mutable parameter"
            )
        if clip:
            if not np.all(np.isfinite(v)):
                bad = self.parameter_names[int(np.flatnonzero(~np.isfinite(v))[0])]
                raise ValueError(f"parameter {bad!r} is not finite")
            lo, hi = self.bounds
            v = np.clip(v, lo, hi)
        self.check_bounds(v)
        it = iter(v.tolist())
        nodes = tuple(
            dataclasses.replace(n, **{f: next(it) for f in n.mutable_fields()}) for n in self.nodes
        )
        edges = tuple(
            dataclasses.replace(e, **{f: next(it) for f in e.mutable_fields()}) for e in self.edges
        )
        return Genotype(nodes, edges, self.reference, self.cap)

    def get(self, name: str) -> float:
        return float(self.to_vector()[self.index(name)])

    def index(self, name: str) -> int:
        names = self.parameter_names
        try:
            return names.index(name)
        except ValueError:
            raise ValueError(
                f"unknown parameter {name!r}; known parameters: {', '.join(names)}"
            ) from None

    def replace(self, **values: float) -> Genotype:
        """Set parameters by dotted name, e.g. ``g.replace(**{"knee.scale": 1.05})``."""
        v = self.to_vector()
        for name, value in values.items():
            v[self.index(name)] = value
        return self.from_vector(v)

    # ------------------------------------------------------------------ graph access
    def node(self, name: str) -> Node:
        for n in self.nodes:
            if n.name == name:
                return n
        raise ValueError(f"unknown node {name!r}; nodes: {[n.name for n in self.nodes]}")

    @property
    def root(self) -> Node:
        children = {e.child for e in self.edges}
        return next(n for n in self.nodes if n.name not in children)

    def out_edges(self, node: str) -> tuple[Edge, ...]:
        return tuple(e for e in self.edges if e.parent == node)

    def same_graph(self, other: Genotype) -> bool:
        """True when ``other`` has the same topology and immutable values (so vectors align)."""
        strip_n = [(n.name, n.shape, n.length is None, n.joint_limit is None) for n in self.nodes]
        strip_o = [(n.name, n.shape, n.length is None, n.joint_limit is None) for n in other.nodes]
        e_s = [(e.name, e.parent, e.child, e.reflection) for e in self.edges]
        e_o = [(e.name, e.parent, e.child, e.reflection) for e in other.edges]
        return strip_n == strip_o and e_s == e_o

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Genotype):
            return NotImplemented
        return (
            self.same_graph(other)
            and np.array_equal(self.to_vector(), other.to_vector())
            and np.array_equal(self.reference, other.reference)
            and self.cap == other.cap
        )

    def __getstate__(self) -> dict:
        # never ship the cached hash: string hashes differ between processes
        return {k: v for k, v in self.__dict__.items() if k != "_hash"}

    def __hash__(self) -> int:
        # immutable, so computed once (the model cache looks bodies up at every match reset)
        cached = self.__dict__.get("_hash")
        if cached is None:
            cached = hash((tuple(self.to_vector().tolist()), tuple(self.parameter_names)))
            self.__dict__["_hash"] = cached
        return cached

    def __repr__(self) -> str:
        n, e, k = len(self.nodes), len(self.edges), self.n_parameters
        return f"Genotype({n} nodes, {e} edges, {k} params)"


def _validate_graph(nodes: tuple[Node, ...], edges: tuple[Edge, ...]) -> None:
    names = [n.name for n in nodes]
    if not nodes:
        raise ValueError("a genotype needs at least one node")
    if len(set(names)) != len(names):
        raise ValueError(f"node names must be unique, got {names}")
    enames = [e.name for e in edges]
    if len(set(enames)) != len(enames) or set(enames) & set(names):
        raise ValueError(f"edge names must be unique and differ from node names, got {enames}")
    for n in nodes:
        if n.shape not in SHAPES:
            raise ValueError(f"node {n.name!r}: shape {n.shape!r} is not one of {SHAPES}")
        if not (np.isfinite(n.radius) and n.radius > 0):
            raise ValueError(f"node {n.name!r}: radius must be > 0, got {n.radius!r}")
        if n.shape == "capsule" and (n.length is None or not n.length > 0):
            raise ValueError(f"node {n.name!r}: a capsule needs length > 0, got {n.length!r}")
        if n.shape == "sphere" and n.length is not None:
            raise ValueError(f"node {n.name!r}: a sphere has no length, got {n.length!r}")
    for e in edges:
        for end in (e.parent, e.child):
            if end not in names:
                raise ValueError(f"edge {e.name!r} refers to unknown node {end!r}")
    children = [e.child for e in edges]
    roots = [n for n in names if n not in children]
    if len(roots) != 1:
        raise ValueError(f"the graph must have exactly one root node, found {roots}")
    byname = {n.name: n for n in nodes}
    for e in edges:
        if byname[e.child].joint_limit is None or not byname[e.child].joint_limit > 0:  # type: ignore[operator]
            raise ValueError(f"node {e.child!r} has a parent, so it needs joint_limit > 0")
        for f in EDGE_FIELDS:
            if not np.isfinite(getattr(e, f)):
                raise ValueError(f"edge {e.name!r}: {f} is not finite")
        if not e.scale > 0:
            raise ValueError(f"edge {e.name!r}: scale must be > 0, got {e.scale!r}")
    if byname[roots[0]].joint_limit is not None:
        raise ValueError(f"root node {roots[0]!r} has no parent hinge: joint_limit must be None")
    # acyclic: depth-first search from the root must not revisit a node on its path
    out: dict[str, list[str]] = {n: [] for n in names}
    for e in edges:
        out[e.parent].append(e.child)

    def visit(n: str, path: tuple[str, ...]) -> None:
        if n in path:
            raise ValueError(f"the genotype graph has a cycle through {n!r}")
        for c in out[n]:
            visit(c, path + (n,))

    visit(roots[0], ())
