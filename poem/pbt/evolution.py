"""POEM's evolution step (paper §2.1.2, Algorithms 1, 2 and 4, Appendix 7). Pure: explicit rng.

One *evolution event* (:func:`evolve`) does, for each sub-population separately:

1. **Eligibility** (Appendix 7). Nothing is eligible while ``total_frames < warmup_frames``.
   Afterwards an agent is an eligible *donor* when ``frames_since_inherit ≥ eligibility_frames``
   (frames since the start of training or since it last received parameters, whichever is more
   recent), and an eligible *recipient* when in addition ``frames_since_evolution ≥
   recipient_cooldown_frames`` (frames since it was last examined as a recipient).
2. **Pairing**. Every eligible recipient, in id order, is paired with a donor drawn uniformly
   from the eligible donors of its own sub-population other than itself (none: not examined).
3. **Selection**. With Elo win probability ``p = 1/(1+10^((r_j−r_i)/400))`` of recipient i
   against donor j, i inherits iff ``p ≤ threshold`` (paper: 0.45, "45% or less").
4. **Inheritance** (Algorithm 2). i takes j's network (the event says ``copy_network_from=j``;
   the caller copies learner state), each hyperparameter from i or j by a coin flip
   (``coin_bias`` = probability of keeping i's own value, the Bernoulli ``m`` of Algorithm 2),
   and — in the body-improving sub-population only — j's body. Body-fixed agents never change
   body.
5. **Mutation**. Each hyperparameter is perturbed symmetrically in log space
   (:func:`mutate_hparams`: ``v·e^u``, or ``1 − (1 − v)·e^u`` for γ and λ, with
   ``u ~ U(−ln(1+f), ln(1+f))``, ``f`` = ``default_hparam_perturb``, 0.2), reflected at the
   bounds of :data:`~poem.learner.config.HPARAM_SPEC` and rounded for the target period; the
   inherited body is mutated by Algorithm 4 (:func:`poem.genotype.mutate`, ``U(1−m, 1+m)``
   with the paper's m = 0.01, clipped to the ±10% caps).

Documented readings where the paper is silent:

* **Snapshot semantics.** All pairs are drawn, and every selection and inheritance reads, the
  population as it was when the event began. An agent may be a recipient and, in the same
  event, another recipient's donor: that recipient receives the donor's *pre-event* network,
  body, hyperparameters and rating. The caller must therefore copy learner state
  simultaneously (gather from the pre-event states, then scatter), e.g. with
  ``recipients, donors = network_copies(events); params[recipients] = params[donors]``.
* **Counters.** A recipient that inherits gets ``frames_since_inherit = 0`` and
  ``frames_since_evolution = 0``; a recipient that was examined but not selected gets only
  ``frames_since_evolution = 0`` — the paper's "involved in an evolutionary event" is read as
  "examined as a recipient", so the cool-down paces how often an agent is *examined* and a
  strong agent is not re-examined at every event. Being a donor resets nothing (it received
  nothing). ``frames`` is never reset.
* **Rating after inheritance.** The recipient takes the donor's rating. After the copy it
  plays with the donor's network and (up to a 1% mutation) body, so the donor's rating is the
  best available estimate of its strength; keeping its own low rating would make every
  opponent it now beats gain too little and lose too much until the ratings catch up, and
  would make it look weak to selection. The cost is that the sum of ratings is no longer
  conserved across events (Elo is relative, so only differences matter).
* **Hyperparameter mutation** (``hparam_mutation``; the paper gives Algorithm 4's
  ``U(1−m, 1+m)`` for the body only). Multiplying a hyperparameter by ``U(1−f, 1+f)``, as poem
  ≤ 0.3 did, is a random walk with a negative drift in log space (``E ln U(0.8, 1.2) ≈
  −0.0068`` per mutation: a learning rate's median falls by half in ≈100 neutral inheritances),
  and clipping γ, λ at 1 adds more (measured: γ 0.99 → 0.55 in 31 generations of neutral
  selection). Default ``"log"``: the factor is ``e^u``, ``u ~ U(−ln(1+f), ln(1+f))`` (a factor
  in ``[1/(1+f), 1+f]``), applied to the value itself for rates and costs and to ``1 − v`` for
  γ and λ (``HParamSpec.complement``: ``1 − γ`` is the inverse horizon), so that the
  median of a neutral walk stays where it started and γ, λ never reach 1. A step that crosses a
  bound is reflected back inside (in the same log space), which keeps the walk symmetric
  instead of piling values up at the bound; a value at 0 (log) or at 1 (complement) stays
  there. ``"linear"``: poem ≤ 0.3's rule, for runs saved before (they load with it and resume as
  they trained).
* **Lineage.** The new version's ``generation = max(recipient's, donor's) + 1`` and
  ``parents = (recipient id, donor id)``; each :class:`EvolutionEvent` records both
  generations, so the genealogy over versions ``(id, generation)`` is the event log.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal, NamedTuple

import numpy as np

from poem.genotype import body_id, inherit, mutate
from poem.learner.config import HPARAM_SPEC
from poem.pbt.elo import expected_score
from poem.pbt.population import SUBPOPULATIONS, Agent, FrozenMap, Population, SubPopulation

# mutation's bounds, whole numbers and complements (γ, λ: through 1 − v), from the one
# hyperparameter spec: rates and costs are mutated in log space and need no bound
DEFAULT_HPARAM_LOWER: Mapping[str, float] = FrozenMap(
    {n: s.low for n, s in HPARAM_SPEC.items() if s.complement or s.integer}
)
DEFAULT_HPARAM_UPPER: Mapping[str, float] = FrozenMap(
    {n: s.high for n, s in HPARAM_SPEC.items() if math.isfinite(s.high)}
)
DEFAULT_INTEGER_HPARAMS: tuple[str, ...] = tuple(n for n, s in HPARAM_SPEC.items() if s.integer)
DEFAULT_COMPLEMENT_HPARAMS: tuple[str, ...] = tuple(
    n for n, s in HPARAM_SPEC.items() if s.complement
)

HParamMutation = Literal["log", "linear"]
HPARAM_MUTATIONS: tuple[str, ...] = ("log", "linear")


def whole_frames(name: str, value: object) -> int:
    """A non-negative whole number of frames; accepts ``1e8`` written as a float (YAML)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a whole number of frames >= 0, got {value!r}")
    v = float(value)
    if not (math.isfinite(v) and v >= 0 and v == int(v)):
        raise ValueError(f"{name} must be a whole number of frames >= 0, got {value!r}")
    return int(v)


@dataclass(frozen=True)
class EvolutionConfig:
    """Parameters of the evolution step (paper Appendix 7; defaults are the paper's values).

    Frame counts are "frames processed for learning" as defined by the loop (see the learner
    config); scaled presets keep the paper's ratios.
    """

    warmup_frames: int = 0
    """No evolution while the run's ``total_frames`` is below this (paper: a warm-up period of
    unspecified length; the eligibility rule below already delays the first event)."""
    eligibility_frames: int = 100_000_000
    """Frames an agent must have processed since the start or since it last received
    parameters before it can be a donor or a recipient (paper: 1e8)."""
    recipient_cooldown_frames: int = 4_000_000
    """Frames a recipient must also have processed since it was last examined as a recipient
    (paper: 4e6)."""
    threshold: float = 0.45
    """A recipient inherits iff its Elo win probability against the donor is ``≤ threshold``;
    in (0, 1) (paper: 0.45)."""
    body_mutation: float = 0.01
    """Body mutation level m of Algorithm 4 (paper: 0.01), in [0, 1)."""
    default_hparam_perturb: float = 0.2
    """Mutation level f of every hyperparameter (the hyperparameters' m): with
    ``hparam_mutation`` "log" the value (or 1 − value for γ and λ) is multiplied by ``e^u``,
    ``u ~ U(−ln(1+f), ln(1+f))``; with "linear" by ``U(1−f, 1+f)``; in [0, 1). 0.2 is PBT's
    customary factor of 0.8 or 1.2 (Jaderberg et al. 2017), taken symmetrically in log space
    (a factor in [1/1.2, 1.2]). The paper gives m = 0.01 for the body (``body_mutation``) and
    no value for the hyperparameters."""
    hparam_mutation: HParamMutation = "log"
    """How hyperparameters are perturbed (module docstring): "log" (default), symmetric in log
    space, reflected at the bounds, no drift under neutral selection; "linear", poem ≤ 0.3's
    ``U(1−f, 1+f)`` factor clipped to the bounds (drifts down), kept for runs saved before."""
    coin_bias: float = 0.5
    """Probability that a hyperparameter keeps the recipient's own value rather than the donor's
    (Algorithm 2's ``m ~ B(p)``, the "possibly biased" coin), in [0, 1]."""

    def __post_init__(self) -> None:
        for name in ("warmup_frames", "eligibility_frames", "recipient_cooldown_frames"):
            object.__setattr__(self, name, whole_frames(name, getattr(self, name)))
        if not (isinstance(self.threshold, (int, float)) and 0.0 < self.threshold < 1.0):
            raise ValueError(f"threshold must be a probability in (0, 1), got {self.threshold!r}")
        if not (isinstance(self.body_mutation, (int, float)) and 0.0 <= self.body_mutation < 1.0):
            raise ValueError(f"body_mutation must be in [0, 1), got {self.body_mutation!r}")
        if not (isinstance(self.coin_bias, (int, float)) and 0.0 <= self.coin_bias <= 1.0):
            raise ValueError(f"coin_bias must be a probability in [0, 1], got {self.coin_bias!r}")
        if not (
            isinstance(self.default_hparam_perturb, (int, float))
            and 0.0 <= self.default_hparam_perturb < 1.0
        ):
            raise ValueError(
                f"default_hparam_perturb must be in [0, 1), got {self.default_hparam_perturb!r}"
            )
        if self.hparam_mutation not in HPARAM_MUTATIONS:
            raise ValueError(
                f"hparam_mutation must be one of {HPARAM_MUTATIONS}, got {self.hparam_mutation!r}"
            )
        object.__setattr__(self, "threshold", float(self.threshold))
        object.__setattr__(self, "body_mutation", float(self.body_mutation))
        object.__setattr__(self, "coin_bias", float(self.coin_bias))
        object.__setattr__(self, "default_hparam_perturb", float(self.default_hparam_perturb))

    def to_dict(self) -> dict[str, Any]:
        """Plain YAML/JSON-able values."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> EvolutionConfig:
        """Inverse of :meth:`to_dict`; unknown keys raise ``ValueError`` naming them."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"EvolutionConfig: unknown keys {unknown}; known: {sorted(known)}")
        return cls(**d)


# ---------------------------------------------------------------------- eligibility
def in_warmup(cfg: EvolutionConfig, total_frames: int) -> bool:
    """True while no evolution may happen (``total_frames < warmup_frames``)."""
    return whole_frames("total_frames", total_frames) < cfg.warmup_frames


def _is_donor(a: Agent, cfg: EvolutionConfig) -> bool:
    return a.frames_since_inherit >= cfg.eligibility_frames


def _is_recipient(a: Agent, cfg: EvolutionConfig) -> bool:
    return _is_donor(a, cfg) and a.frames_since_evolution >= cfg.recipient_cooldown_frames


def eligible_donors(
    pop: Population,
    cfg: EvolutionConfig,
    total_frames: int,
    subpop: SubPopulation | str | None = None,
) -> np.ndarray:
    """(n,) int64 ids of eligible donors (``frames_since_inherit ≥ eligibility_frames``), in id
    order, optionally of one sub-population; empty during warm-up."""
    if in_warmup(cfg, total_frames):
        return np.zeros(0, dtype=np.int64)
    agents = pop.agents if subpop is None else pop.by_subpop(subpop)
    return np.asarray([a.id for a in agents if _is_donor(a, cfg)], dtype=np.int64)


def eligible_recipients(
    pop: Population,
    cfg: EvolutionConfig,
    total_frames: int,
    subpop: SubPopulation | str | None = None,
) -> np.ndarray:
    """(n,) int64 ids of eligible recipients (donor rule and ``frames_since_evolution ≥
    recipient_cooldown_frames``), in id order; empty during warm-up."""
    if in_warmup(cfg, total_frames):
        return np.zeros(0, dtype=np.int64)
    agents = pop.agents if subpop is None else pop.by_subpop(subpop)
    return np.asarray([a.id for a in agents if _is_recipient(a, cfg)], dtype=np.int64)


class Pair(NamedTuple):
    """A recipient and the donor it is compared with, from the same sub-population."""

    recipient: int
    donor: int
    subpop: SubPopulation


def pair_recipients_donors(
    pop: Population, cfg: EvolutionConfig, rng: np.random.Generator, total_frames: int
) -> list[Pair]:
    """Pair every eligible recipient with a donor uniform over the eligible donors of its
    sub-population other than itself (Appendix 7). Sub-populations in :data:`SUBPOPULATIONS`
    order, recipients in id order, one ``rng.integers`` draw per pair; a recipient with no
    possible donor is left out (not examined)."""
    pairs: list[Pair] = []
    for sp in SUBPOPULATIONS:
        recipients = eligible_recipients(pop, cfg, total_frames, sp)
        donors = eligible_donors(pop, cfg, total_frames, sp)
        for r in recipients:
            candidates = donors[donors != r]
            if candidates.size == 0:
                continue
            d = candidates[int(rng.integers(candidates.size))]
            pairs.append(Pair(int(r), int(d), sp))
    return pairs


# ---------------------------------------------------------------------- selection, inheritance
def select(r_i: float, r_j: float, threshold: float) -> tuple[bool, float]:
    """``(inherits, p)``: ``p`` is i's Elo win probability against j; inherits iff
    ``p ≤ threshold`` (Appendix 7: "45% or less")."""
    if not (0.0 < threshold < 1.0):
        raise ValueError(f"threshold must be a probability in (0, 1), got {threshold!r}")
    p = float(expected_score(r_i, r_j))
    return p <= threshold, p


def _coin(
    h_i: Mapping[str, float], h_j: Mapping[str, float], rng: np.random.Generator, bias: float
) -> tuple[FrozenMap, tuple[str, ...]]:
    if set(h_i) != set(h_j):
        raise ValueError(
            f"recipient and donor hyperparameters differ in names: {sorted(set(h_i) ^ set(h_j))}"
        )
    if not (0.0 <= bias <= 1.0):
        raise ValueError(f"coin bias must be a probability in [0, 1], got {bias!r}")
    names = list(h_i)
    keep = rng.random(len(names)) < bias
    out = {n: (h_i[n] if k else h_j[n]) for n, k in zip(names, keep, strict=True)}
    taken = tuple(n for n, k in zip(names, keep, strict=True) if not k)
    return FrozenMap(out), taken


def inherit_hparams(
    h_i: Mapping[str, float], h_j: Mapping[str, float], rng: np.random.Generator, bias: float = 0.5
) -> FrozenMap:
    """Algorithm 2's hyperparameter cross-over: each name keeps the recipient's value ``h_i``
    with probability ``bias`` and takes the donor's ``h_j`` otherwise (one ``rng.random`` draw
    per name, in ``h_i``'s order). Both must have the same names."""
    return _coin(h_i, h_j, rng, bias)[0]


def _reflect(x: float, lo: float, hi: float) -> float:
    """``x`` folded into ``[lo, hi]`` by reflection at the bounds (either may be infinite)."""
    if lo == hi:
        return lo
    if math.isfinite(lo) and math.isfinite(hi):
        width = hi - lo
        y = (x - lo) % (2.0 * width)
        return lo + (2.0 * width - y if y > width else y)
    if x < lo:
        return 2.0 * lo - x
    if x > hi:
        return 2.0 * hi - x
    return x


def _log_step(v: float, u: float, lo: float, hi: float, complement: bool, name: str) -> float:
    """``v`` moved by ``u`` in log space (of v, or of 1 − v), reflected into ``[lo, hi]``."""
    if complement:  # 1 − v in [1 − hi, 1 − lo]
        if v > 1.0:
            raise ValueError(
                f"hyperparameter {name!r} = {v!r} is perturbed through 1 − value and must be <= 1"
            )
        y, y_lo, y_hi = 1.0 - v, 1.0 - hi, 1.0 - lo
    else:
        if v < 0.0:
            raise ValueError(
                f"hyperparameter {name!r} = {v!r} is perturbed in log space and "
                "must be >= 0 (or use hparam_mutation 'linear')"
            )
        y, y_lo, y_hi = v, lo, hi
    if y == 0.0 or u == 0.0:  # 0 (or γ = 1) is a fixed point; f = 0 leaves v exactly as it is
        return v
    t_lo = math.log(y_lo) if y_lo > 0.0 else -math.inf
    t_hi = math.log(y_hi) if y_hi > 0.0 else -math.inf
    y = math.exp(_reflect(math.log(y) + u, t_lo, t_hi))
    return 1.0 - y if complement else y


def mutate_hparams(
    h: Mapping[str, float],
    cfg: EvolutionConfig,
    rng: np.random.Generator,
    *,
    perturb: Mapping[str, float] | None = None,
    lower: Mapping[str, float] = DEFAULT_HPARAM_LOWER,
    upper: Mapping[str, float] = DEFAULT_HPARAM_UPPER,
) -> FrozenMap:
    """Perturb each hyperparameter (one ``rng.uniform`` draw per name, in ``h``'s order).

    ``cfg.hparam_mutation == "log"`` (default): ``v ← v·e^u`` (``1 − v ← (1 − v)·e^u`` for
    γ and λ), ``u ~ U(−a, a)``, ``a = ln(1 + f)``, ``f = cfg.default_hparam_perturb`` (or
    ``perturb[name]``), reflected into the bounds ``lower``/``upper`` (unnamed: none) in the
    same log space — symmetric, so a neutral walk keeps its median. ``"linear"`` (poem ≤ 0.3):
    ``v ← v·U(1−f, 1+f)`` clipped to the bounds. The target period is then rounded to the
    nearest whole number inside its bounds. A value outside its bounds before the step is
    first clipped into them.
    """
    names = list(h)
    levels = {} if perturb is None else perturb
    f = np.asarray([levels.get(n, cfg.default_hparam_perturb) for n in names], dtype=np.float64)
    linear = cfg.hparam_mutation == "linear"
    # one draw per name; "linear" exactly as poem <= 0.3 drew it, so old runs replay bit for bit
    draws = rng.uniform(1.0 - f, 1.0 + f) if linear else rng.uniform(-np.log1p(f), np.log1p(f))
    out: dict[str, float] = {}
    for n, d in zip(names, draws.tolist(), strict=True):
        lo, hi = lower.get(n, -math.inf), upper.get(n, math.inf)
        if linear:
            v = min(max(h[n] * d, lo), hi)
        else:
            v0 = min(max(float(h[n]), lo), hi)
            v = min(max(_log_step(v0, d, lo, hi, n in DEFAULT_COMPLEMENT_HPARAMS, n), lo), hi)
        if n in DEFAULT_INTEGER_HPARAMS:
            r = float(math.floor(v + 0.5))
            # a fractional bound: the nearest whole number on its inner side
            v = r if lo <= r <= hi else float(math.ceil(lo)) if r < lo else float(math.floor(hi))
        out[n] = v
    return FrozenMap(out)


# ---------------------------------------------------------------------- the event
@dataclass(frozen=True)
class EvolutionEvent:
    """One recipient examined in an evolution event (selected or not).

    Attributes:
      total_frames: the run's frame clock when the event happened.
      recipient, donor: agent ids; ``subpop`` their (common) sub-population.
      win_prob: Elo win probability of the recipient against the donor (pre-event ratings).
      selected: whether the recipient inherited (``win_prob ≤ threshold``).
      recipient_rating, donor_rating: pre-event ratings; ``rating_after``: recipient's after.
      recipient_generation, donor_generation: pre-event generations; ``generation_after``: the
        recipient's after (unchanged when not selected).
      hparams_before, hparams_after: the recipient's hyperparameters.
      hparams_from_donor: names whose value the coin took from the donor (before mutation).
      genotype_before, genotype_after: the recipient's mutable body parameters (vector order of
        :class:`poem.genotype.Genotype`); ``body_before``/``body_after`` their body ids.
    """

    total_frames: int
    recipient: int
    donor: int
    subpop: SubPopulation
    win_prob: float
    selected: bool
    recipient_rating: float
    donor_rating: float
    rating_after: float
    recipient_generation: int
    donor_generation: int
    generation_after: int
    hparams_before: Mapping[str, float]
    hparams_after: Mapping[str, float]
    hparams_from_donor: tuple[str, ...]
    genotype_before: tuple[float, ...]
    genotype_after: tuple[float, ...]
    body_before: str
    body_after: str

    @property
    def copy_network_from(self) -> int | None:
        """The agent whose (pre-event) learner state the recipient must copy, or None."""
        return self.donor if self.selected else None


def network_copies(events: Sequence[EvolutionEvent]) -> tuple[np.ndarray, np.ndarray]:
    """``(recipients, donors)``, (n,) int64 each, of the selected events: apply as one
    simultaneous gather/scatter of learner state, ``state[recipients] = state[donors]``."""
    sel = [e for e in events if e.selected]
    return (
        np.asarray([e.recipient for e in sel], dtype=np.int64),
        np.asarray([e.donor for e in sel], dtype=np.int64),
    )


def evolve(
    pop: Population, cfg: EvolutionConfig, rng: np.random.Generator, total_frames: int
) -> tuple[Population, list[EvolutionEvent]]:
    """One evolution event (Algorithm 1 with Appendix 7; see the module docstring).

    Returns the new population and one :class:`EvolutionEvent` per examined recipient, in the
    order examined. Deterministic given ``rng``'s state: pairs are drawn first (in
    :func:`pair_recipients_donors` order), then, per selected pair, the hyperparameter coins,
    the hyperparameter factors and (body-improving only) the body factors.
    """
    total_frames = whole_frames("total_frames", total_frames)
    pairs = pair_recipients_donors(pop, cfg, rng, total_frames)
    agents = list(pop.agents)
    events: list[EvolutionEvent] = []
    for pair in pairs:
        rec, don = pop[pair.recipient], pop[pair.donor]  # snapshot: pre-event state
        selected, p = select(rec.rating, don.rating, cfg.threshold)
        if selected:
            hp_mixed, from_donor = _coin(rec.hparams, don.hparams, rng, cfg.coin_bias)
            hp = mutate_hparams(hp_mixed, cfg, rng)
            if pair.subpop == SubPopulation.BODY_IMPROVING:
                genotype = mutate(inherit(rec.genotype, don.genotype), rng, cfg.body_mutation)
            else:
                genotype = rec.genotype
            new = rec.replace(
                genotype=genotype,
                hparams=hp,
                rating=don.rating,
                frames_since_inherit=0,
                frames_since_evolution=0,
                generation=max(rec.generation, don.generation) + 1,
                parents=(rec.id, don.id),
            )
        else:
            from_donor = ()
            new = rec.replace(frames_since_evolution=0)
        agents[new.id] = new
        events.append(
            EvolutionEvent(
                total_frames=total_frames,
                recipient=rec.id,
                donor=don.id,
                subpop=pair.subpop,
                win_prob=p,
                selected=selected,
                recipient_rating=rec.rating,
                donor_rating=don.rating,
                rating_after=new.rating,
                recipient_generation=rec.generation,
                donor_generation=don.generation,
                generation_after=new.generation,
                hparams_before=rec.hparams,
                hparams_after=new.hparams,
                hparams_from_donor=from_donor,
                genotype_before=tuple(rec.genotype.to_vector().tolist()),
                genotype_after=tuple(new.genotype.to_vector().tolist()),
                body_before=body_id(rec.genotype),
                body_after=body_id(new.genotype),
            )
        )
    return (Population(tuple(agents)) if events else pop), events
