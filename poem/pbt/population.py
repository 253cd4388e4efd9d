"""The PBT population: agents, their sub-populations, counters and lineage (paper §2.1.2, §3).

Everything here is immutable data; "updates" return new objects. Learner state (network weights,
optimiser state, replay, observation normalisers) is *not* part of an :class:`Agent`: it lives in
the learner, indexed by ``Agent.id``, and the caller copies it when an evolution event says so.

Frame counters (Appendix 7's "frames processed for learning"; the loop defines a frame, see the
learner config) are kept per agent:

``frames``                  since the start of training, for this agent slot (not reset by
                            inheritance: it measures the slot's compute, not the network's age)
``frames_since_inherit``    since the start or since the agent last *received parameters* in an
                            evolution event, whichever is more recent (eligibility, Appendix 7)
``frames_since_evolution``  since the agent was last examined as a *recipient* in an evolution
                            event, selected or not (recipient cool-down, Appendix 7)

Ids are slots: ``Population.agents[k].id == k`` always, body-fixed agents first.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from poem.genotype import Genotype, ant_genotype, from_dict, sample_uniform, to_dict
from poem.genotype import body_id as _body_id


class SubPopulation(StrEnum):
    """The two sub-populations of paper §2.1.2 (values are the strings stored in logs)."""

    BODY_FIXED = "body_fixed"
    BODY_IMPROVING = "body_improving"


SUBPOPULATIONS: tuple[SubPopulation, ...] = (SubPopulation.BODY_FIXED, SubPopulation.BODY_IMPROVING)
"""Both sub-populations in their canonical order (the order evolution visits them)."""

INITIAL_RATING = 1000.0
"""Elo rating every agent starts with (Elo reads only differences: any constant would do)."""


class FrozenMap(Mapping[str, float]):
    """An immutable, hashable, picklable ``str → float`` mapping (hyperparameters, factors).

    Iteration order is the insertion order of the mapping it was built from. Compare with ``==``
    against any mapping; convert with ``dict(m)`` or :meth:`to_dict` for YAML/JSON.
    """

    __slots__ = ("_data",)

    def __init__(self, data: Mapping[str, float] | Iterable[tuple[str, float]] = ()) -> None:
        items = dict(data)
        for key, value in items.items():
            if not isinstance(key, str):
                raise ValueError(f"keys must be strings, got {key!r}")
            if isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
                raise ValueError(f"value of {key!r} must be a number, got {value!r}")
        self._data: dict[str, float] = {k: float(v) for k, v in items.items()}

    def __getitem__(self, key: str) -> float:
        return self._data[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __hash__(self) -> int:
        return hash(tuple(sorted(self._data.items())))

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Mapping):
            return dict(self._data) == dict(other)
        return NotImplemented

    def __repr__(self) -> str:
        return f"FrozenMap({self._data!r})"

    def __reduce__(self) -> tuple[Any, ...]:
        return (FrozenMap, (self._data,))

    def to_dict(self) -> dict[str, float]:
        return dict(self._data)

    def replace(self, **values: float) -> FrozenMap:
        """A copy with some entries set (new keys allowed)."""
        return FrozenMap({**self._data, **values})


def _check_count(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f"{name} must be an integer >= 0, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class Agent:
    """One member of the population.

    Attributes:
      id: slot index, ``0 ≤ id < len(population)``; learner state is indexed by it.
      subpop: which sub-population the agent belongs to (never changes).
      genotype: its body; identical to the reference for body-fixed agents, always.
      hparams: learner hyperparameters (any names, float values; integer-valued ones such as
        ``target_update_period`` are stored as floats holding whole numbers).
      rating: Elo rating (Appendix 7, Algorithm 3).
      frames: frames processed for learning since the start of training (see module docstring).
      frames_since_inherit: frames since the start or the last time it received parameters.
      frames_since_evolution: frames since it was last examined as a recipient.
      generation: 0 for initial agents; after inheriting, ``max(own, donor's) + 1`` (the usual
        depth of a child with two parents: the donor gives network, body and some hparams, the
        recipient the others).
      parents: ``()`` for initial agents; after inheriting, ``(recipient id, donor id)`` — the
        immediate parents of the current version. The full genealogy is the sequence of
        :class:`poem.pbt.evolution.EvolutionEvent` records (which carry both generations).
    """

    id: int
    subpop: SubPopulation
    genotype: Genotype
    hparams: Mapping[str, float]
    rating: float
    frames: int = 0
    frames_since_inherit: int = 0
    frames_since_evolution: int = 0
    generation: int = 0
    parents: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        _check_count("id", self.id)
        try:
            object.__setattr__(self, "subpop", SubPopulation(self.subpop))
        except ValueError:
            raise ValueError(
                f"subpop must be one of {[s.value for s in SUBPOPULATIONS]}, got {self.subpop!r}"
            ) from None
        if not isinstance(self.genotype, Genotype):
            raise ValueError(f"genotype must be a Genotype, got {type(self.genotype).__name__}")
        hp = self.hparams if isinstance(self.hparams, FrozenMap) else FrozenMap(self.hparams)
        for key, value in hp.items():
            if not math.isfinite(value):
                raise ValueError(f"hyperparameter {key!r} must be finite, got {value!r}")
        object.__setattr__(self, "hparams", hp)
        if not math.isfinite(self.rating):
            raise ValueError(f"rating must be finite, got {self.rating!r}")
        object.__setattr__(self, "rating", float(self.rating))
        for name in ("frames", "frames_since_inherit", "frames_since_evolution", "generation"):
            object.__setattr__(self, name, _check_count(name, getattr(self, name)))
        object.__setattr__(self, "parents", tuple(int(p) for p in self.parents))

    @property
    def body_id(self) -> str:
        """Content hash of the genotype (:func:`poem.genotype.body_id`)."""
        return _body_id(self.genotype)

    def replace(self, **changes: Any) -> Agent:
        """A validated copy with some fields changed."""
        return dataclasses.replace(self, **changes)

    def _replace_unchecked(self, **changes: Any) -> Agent:
        # Hot path (every loop step): counters/ratings already validated by the caller.
        new = object.__new__(Agent)
        new.__dict__.update(self.__dict__)
        new.__dict__.update(changes)
        return new


@dataclass(frozen=True)
class Population:
    """The whole population: a tuple of agents whose ids are their positions."""

    agents: tuple[Agent, ...]

    def __post_init__(self) -> None:
        agents = tuple(self.agents)
        for k, a in enumerate(agents):
            if not isinstance(a, Agent):
                raise ValueError(f"agents[{k}] must be an Agent, got {type(a).__name__}")
            if a.id != k:
                raise ValueError(f"agents[{k}] has id {a.id}; ids must equal positions 0..N-1")
        object.__setattr__(self, "agents", agents)

    @classmethod
    def _trusted(cls, agents: tuple[Agent, ...]) -> Population:
        # Hot path: agents derived from a validated population with ids unchanged.
        pop = object.__new__(cls)
        object.__setattr__(pop, "agents", agents)
        return pop

    # ------------------------------------------------------------------ access
    def __len__(self) -> int:
        return len(self.agents)

    def __iter__(self) -> Iterator[Agent]:
        return iter(self.agents)

    def __getitem__(self, agent_id: int) -> Agent:
        return self.agents[self._check_id(agent_id)]

    def _check_id(self, agent_id: int) -> int:
        if (
            isinstance(agent_id, bool)
            or not isinstance(agent_id, (int, np.integer))
            or not (0 <= agent_id < len(self.agents))
        ):
            raise ValueError(
                f"agent id must be an integer in [0, {len(self.agents)}), got {agent_id!r}"
            )
        return int(agent_id)

    def by_subpop(self, subpop: SubPopulation | str) -> tuple[Agent, ...]:
        """The agents of one sub-population, in id order."""
        sp = SubPopulation(subpop)
        return tuple(a for a in self.agents if a.subpop == sp)

    def ids(self, subpop: SubPopulation | str | None = None) -> np.ndarray:
        """(n,) int64 ids of all agents, or of one sub-population."""
        agents = self.agents if subpop is None else self.by_subpop(subpop)
        return np.asarray([a.id for a in agents], dtype=np.int64)

    def ratings(self) -> np.ndarray:
        """(N,) float64 Elo ratings indexed by id."""
        return np.asarray([a.rating for a in self.agents], dtype=np.float64)

    def frames(self) -> np.ndarray:
        """(N,) int64 frames processed for learning since the start, indexed by id."""
        return np.asarray([a.frames for a in self.agents], dtype=np.int64)

    def subpops(self) -> tuple[SubPopulation, ...]:
        return tuple(a.subpop for a in self.agents)

    def genotypes(self) -> tuple[Genotype, ...]:
        return tuple(a.genotype for a in self.agents)

    def body_ids(self) -> tuple[str, ...]:
        return tuple(a.body_id for a in self.agents)

    # ------------------------------------------------------------------ updates (new objects)
    def replace_agent(self, agent: Agent) -> Population:
        """A population with ``agents[agent.id]`` replaced by ``agent``."""
        k = self._check_id(agent.id)
        return Population(self.agents[:k] + (agent,) + self.agents[k + 1 :])

    def with_ratings(self, ratings: ArrayLike) -> Population:
        """A population with every rating set from the (N,) array ``ratings``."""
        r = np.asarray(ratings, dtype=np.float64)
        if r.shape != (len(self.agents),):
            raise ValueError(f"ratings must have shape ({len(self.agents)},), got {r.shape}")
        if not np.all(np.isfinite(r)):
            raise ValueError("ratings must be finite")
        return Population._trusted(
            tuple(
                a._replace_unchecked(rating=x) for a, x in zip(self.agents, r.tolist(), strict=True)
            )
        )

    def add_frames(self, agent_ids: ArrayLike, counts: ArrayLike) -> Population:
        """Add learning frames to agents (all three counters); repeated ids accumulate.

        Args:
          agent_ids: (M,) ids.
          counts: (M,) non-negative integers, or a scalar applied to every id.
        """
        ids = np.atleast_1d(np.asarray(agent_ids))
        c = np.asarray(counts)
        if c.ndim == 0:
            c = np.broadcast_to(c, ids.shape)
        if ids.ndim != 1 or c.shape != ids.shape:
            raise ValueError(
                f"agent_ids and counts must be 1-D of equal length, got {ids.shape} and {c.shape}"
            )
        if ids.size == 0:
            return self
        if not np.issubdtype(ids.dtype, np.integer) or ids.min() < 0 or ids.max() >= len(self):
            raise ValueError(f"agent_ids must be integers in [0, {len(self)}), got {ids.tolist()}")
        if not np.issubdtype(c.dtype, np.integer) or c.min() < 0:
            raise ValueError(
                f"counts must be non-negative integers, got {np.asarray(counts).tolist()}"
            )
        total = np.zeros(len(self), dtype=np.int64)
        np.add.at(total, ids, c.astype(np.int64))
        agents = tuple(
            a
            if t == 0
            else a._replace_unchecked(
                frames=a.frames + t,
                frames_since_inherit=a.frames_since_inherit + t,
                frames_since_evolution=a.frames_since_evolution + t,
            )
            for a, t in zip(self.agents, total.tolist(), strict=True)
        )
        return Population._trusted(agents)


def init_population(
    n_fixed: int,
    n_improving: int,
    hparams: Mapping[str, float],
    rng: np.random.Generator,
    reference: Genotype | None = None,
) -> Population:
    """The initial population of paper §3: ids ``0..n_fixed-1`` body-fixed, then body-improving.

    Body-fixed agents all share ``reference`` (default: the paper's ant); each body-improving
    agent gets a body drawn by :func:`poem.genotype.sample_uniform` (Appendix 7.1), in id order
    from ``rng``. All agents get the same ``hparams``, the rating :data:`INITIAL_RATING`, zero
    counters, generation 0 and no parents.
    """
    n_fixed = _check_count("n_fixed", n_fixed)
    n_improving = _check_count("n_improving", n_improving)
    if n_fixed + n_improving == 0:
        raise ValueError("the population is empty: n_fixed + n_improving must be >= 1")
    ref = ant_genotype() if reference is None else reference
    hp = FrozenMap(hparams)
    agents: list[Agent] = []
    for k in range(n_fixed):
        agents.append(Agent(k, SubPopulation.BODY_FIXED, ref, hp, INITIAL_RATING))
    for k in range(n_fixed, n_fixed + n_improving):
        g = sample_uniform(ref, rng)
        agents.append(Agent(k, SubPopulation.BODY_IMPROVING, g, hp, INITIAL_RATING))
    return Population(tuple(agents))


# ---------------------------------------------------------------------- JSON-able form
def agent_to_dict(agent: Agent) -> dict[str, Any]:
    """A JSON-able dict of an agent (genotype via :func:`poem.genotype.to_dict`)."""
    return {
        "id": agent.id,
        "subpop": agent.subpop.value,
        "genotype": to_dict(agent.genotype),
        "hparams": dict(agent.hparams),
        "rating": agent.rating,
        "frames": agent.frames,
        "frames_since_inherit": agent.frames_since_inherit,
        "frames_since_evolution": agent.frames_since_evolution,
        "generation": agent.generation,
        "parents": list(agent.parents),
    }


def agent_from_dict(d: Mapping[str, Any], *, source: str = "agent") -> Agent:
    """Inverse of :func:`agent_to_dict`; a malformed field raises ``ValueError`` naming it."""
    try:
        return Agent(
            id=int(d["id"]),
            subpop=SubPopulation(d["subpop"]),
            genotype=from_dict(d["genotype"], source=f"{source}.genotype"),
            hparams=FrozenMap(d["hparams"]),
            rating=float(d["rating"]),
            frames=int(d["frames"]),
            frames_since_inherit=int(d["frames_since_inherit"]),
            frames_since_evolution=int(d["frames_since_evolution"]),
            generation=int(d["generation"]),
            parents=tuple(int(p) for p in d["parents"]),
        )
    except KeyError as exc:
        raise ValueError(f"{source}: missing field {exc.args[0]!r}") from None
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{source}: malformed value ({exc})") from None


def population_to_dict(pop: Population) -> dict[str, Any]:
    """A JSON-able dict of the whole population (for checkpoints)."""
    return {"agents": [agent_to_dict(a) for a in pop.agents]}


def population_from_dict(d: Mapping[str, Any], *, source: str = "population") -> Population:
    """Inverse of :func:`population_to_dict`."""
    if not isinstance(d, Mapping) or not isinstance(d.get("agents"), list):
        raise ValueError(f"{source}: expected an object with a list 'agents'")
    return Population(
        tuple(agent_from_dict(a, source=f"{source}.agents[{k}]") for k, a in enumerate(d["agents"]))
    )
