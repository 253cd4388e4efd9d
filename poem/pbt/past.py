"""Frozen past snapshots as opponents (Bansal et al. 2018, "Emergent Complexity via Multi-Agent
Competition": opponents sampled from older versions of the policies; default off).

Every ``every_frames`` of its own frames an agent's acting policy (its actor and its observation
statistics) is frozen into the :class:`PastBank` with the agent's body; the bank keeps the
population's newest ``size`` snapshots. With ``probability``, a new match whose side b would be a
population agent meets a snapshot drawn uniformly from the bank instead. That side acts with the
frozen policy, sampling its actions from its Gaussian with white noise from the match's seed, and is
not a learner. The match is not rated, since Elo is over the population's current agents, and its
outcome is logged as the ``past`` opponent kind of the ``scripted/…`` metrics.

The bank (snapshots, bodies, each agent's next snapshot) is saved in every checkpoint.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import jax
import numpy as np

from poem.genotype import Genotype
from poem.genotype import io as genotype_io
from poem.learner import svg0
from poem.pbt.evolution import whole_frames


@dataclass(frozen=True)
class PastConfig:
    """Frozen past snapshots as opponents; see the module docstring (default off)."""

    probability: float = 0.0
    """Chance that a new match's population opponent is replaced by a past snapshot (matches
    given to scripted opponents by ``league.warmup`` are drawn first and keep theirs)."""
    every_frames: int = 100_000
    """An agent's own frames between two of its snapshots (the first at this many)."""
    size: int = 16
    """Snapshots the bank keeps, the population's newest (the oldest is dropped first)."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.probability <= 1.0:
            raise ValueError(f"league.past.probability must be in [0, 1], got {self.probability!r}")
        every = whole_frames("league.past.every_frames", self.every_frames)
        if every < 1:
            raise ValueError(f"league.past.every_frames must be >= 1, got {self.every_frames!r}")
        object.__setattr__(self, "every_frames", every)
        if not (isinstance(self.size, int) and self.size >= 1):
            raise ValueError(f"league.past.size must be an integer >= 1, got {self.size!r}")

    @property
    def enabled(self) -> bool:
        return self.probability > 0


def _row(tree: Any, i: int) -> Any:
    """Agent ``i``'s slice of a stacked pytree, as numpy."""
    return jax.tree.map(lambda x: np.asarray(x[i]), tree)


class PastBank:
    """The population's newest frozen policies, each with its agent, frames and body."""

    def __init__(self, config: PastConfig, n_agents: int):
        self.config = config
        self.snapshots: list[tuple[Any, Any]] = []  # (actor params, normaliser) of one agent
        self.agents: list[int] = []
        self.frames: list[int] = []
        self.bodies: list[Genotype] = []
        self.next_at = np.full(n_agents, config.every_frames, dtype=np.int64)
        """int64[P]: each agent's own frame count at which its next snapshot is due."""

    def __len__(self) -> int:
        return len(self.snapshots)

    def due(self, frames: np.ndarray) -> np.ndarray:
        """The agents (ids) whose next snapshot is due at their ``frames`` (int[P])."""
        return np.flatnonzero(np.asarray(frames) >= self.next_at)

    def add(
        self,
        agents: np.ndarray,
        policy: svg0.PolicyParams,
        bodies: Sequence[Genotype],
        frames: np.ndarray,
    ) -> None:
        """Freeze ``agents``' policies of ``policy`` (the population's acting view) with their
        ``bodies`` and ``frames`` (both indexed by agent id); drop the oldest past ``size``."""
        every = self.config.every_frames
        for a in np.asarray(agents, dtype=np.int64):
            a = int(a)
            self.snapshots.append((_row(policy.actor_params, a), _row(policy.normalizer, a)))
            self.agents.append(a)
            self.frames.append(int(frames[a]))
            self.bodies.append(bodies[a])
            self.next_at[a] = (int(frames[a]) // every + 1) * every
        drop = max(0, len(self.snapshots) - self.config.size)
        for name in ("snapshots", "agents", "frames", "bodies"):
            setattr(self, name, getattr(self, name)[drop:])

    def draw(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` snapshot indices, uniformly over the bank (which must not be empty)."""
        if not self.snapshots:
            raise ValueError("PastBank.draw: the bank is empty")
        return rng.integers(0, len(self.snapshots), size=n)

    def policies(self, index: np.ndarray, config: svg0.LearnerConfig) -> svg0.PolicyParams:
        """The snapshots ``index`` (int[K]) stacked as a K-agent acting view (numpy)."""
        picked = [self.snapshots[int(i)] for i in index]
        actors, stats = zip(*picked, strict=True)
        return svg0.PolicyParams(
            jax.tree.map(lambda *xs: np.stack(xs), *actors),
            jax.tree.map(lambda *xs: np.stack(xs), *stats),
            config,
        )

    # ------------------------------------------------------------------ checkpoint
    def state_dict(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """The bank as (arrays, JSON): the checkpoint's ``past`` and ``past_meta`` entries."""
        arrays: dict[str, np.ndarray] = {"next_at": self.next_at.copy()}
        if self.snapshots:
            leaves = [jax.tree.leaves(s) for s in self.snapshots]
            for j, column in enumerate(zip(*leaves, strict=True)):
                arrays[f"leaf_{j:03d}"] = np.stack(column)
        meta = {
            "agents": list(self.agents),
            "frames": list(self.frames),
            "bodies": [genotype_io.to_dict(g) for g in self.bodies],
        }
        return arrays, meta

    def load_state_dict(
        self,
        arrays: Mapping[str, np.ndarray],
        meta: Mapping[str, Any],
        template: svg0.PolicyParams,
        source: str = "checkpoint",
    ) -> None:
        """Restore :meth:`state_dict`'s output; ``template``: the population's acting view,
        whose per-agent leaf shapes every snapshot must have. Raises ValueError naming
        ``source`` on a mismatch."""
        one = (_row(template.actor_params, 0), _row(template.normalizer, 0))
        shapes = [x.shape for x in jax.tree.leaves(one)]
        treedef = jax.tree.structure(one)
        n = len(meta["agents"])
        if not len(meta["frames"]) == len(meta["bodies"]) == n or n > self.config.size:
            raise ValueError(
                f"{source}/past_meta: {n} agents, {len(meta['frames'])} frames and "
                f"{len(meta['bodies'])} bodies, for a bank of at most {self.config.size}"
            )
        next_at = np.asarray(arrays["next_at"], dtype=np.int64)
        if next_at.shape != self.next_at.shape:
            raise ValueError(
                f"{source}/past: next_at holds {next_at.shape[0]} agents, the run "
                f"{self.next_at.shape[0]}"
            )
        columns: list[np.ndarray] = []
        for j in range(len(shapes) if n else 0):
            col = arrays.get(f"leaf_{j:03d}")
            if col is None or col.shape != (n, *shapes[j]):
                got = None if col is None else col.shape
                raise ValueError(
                    f"{source}/past: leaf {j} has shape {got}, expected {(n, *shapes[j])}"
                )
            columns.append(np.asarray(col))
        self.snapshots = [
            jax.tree.unflatten(treedef, [np.asarray(col[i]) for col in columns]) for i in range(n)
        ]
        self.agents = [int(a) for a in meta["agents"]]
        self.frames = [int(f) for f in meta["frames"]]
        self.bodies = [
            genotype_io.from_dict(d, source=f"{source}/past_meta/bodies[{i}]")
            for i, d in enumerate(meta["bodies"])
        ]
        self.next_at = next_at
