"""Configuration of the population SVG(0) learner (paper §2.1.1).

Two containers, deliberately separate:

* :class:`LearnerConfig` — frozen, hashable, *static*: network sizes, batch and sequence shapes,
  replay sizes. Changing it changes array shapes, so it is fixed for a run (and baked into the
  jitted update as a static argument).
* :class:`HParams` — the learner hyperparameters that population-based training evolves (paper
  §2.1.2, Algorithm 2 and the mutation step). Every field is an array of shape ``(P,)``, one value
  per agent, passed to the jitted update as data, so PBT can change one agent's value without a
  recompilation.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple

import jax.numpy as jnp
import numpy as np

SQUASHES = ("clip", "tanh")
"""The ways a Gaussian sample becomes an executed action (``LearnerConfig.squash``)."""

# The learner's constants (LearnerConfig fields up to poem 0.5, which no recipe varied):
INIT_SCALE = 0.5  # standard deviation of a freshly initialised policy
OBS_CLIP = 5.0  # normalised observations are clipped to [-OBS_CLIP, OBS_CLIP]
OBS_STD_FLOOR = 1e-2  # floor of the running std in normalisation (for barely varied features)
MAX_GRAD_NORM = 40.0  # global-norm clip of the actor's and of the critic's gradient, each
ADAM_B1 = 0.9  # Adam's first-moment decay (optax's default)
ADAM_B2 = 0.999  # Adam's second-moment decay (optax's default)
ADAM_EPS = 1e-8  # Adam's epsilon (optax's default)

REMOVED_FIELDS: dict[str, tuple[Any, str]] = {
    # poem 0.6: the learner's constants, which no recipe varied
    "init_scale": (INIT_SCALE, "0.6"),
    "normalize_observations": (True, "0.6"),
    "obs_clip": (OBS_CLIP, "0.6"),
    "obs_std_floor": (OBS_STD_FLOOR, "0.6"),
    "max_grad_norm": (MAX_GRAD_NORM, "0.6"),
    "adam_b1": (ADAM_B1, "0.6"),
    "adam_b2": (ADAM_B2, "0.6"),
    "adam_eps": (ADAM_EPS, "0.6"),
    # poem 0.9: levers measured without a benefit (benchmarks/RESULTS.md, "Fewer levers, second
    # pass"): correlated exploration noise, the averaged actor, CQL's conservative term, the
    # symmetry-augmented replay
    "noise_correlation": (0.0, "0.9"),
    "policy_average": (0.0, "0.9"),
    "conservative_weight": (0.0, "0.9"),
    "symmetry": ("none", "0.9"),
}
"""Fields poem removed: name → (the value under which a saved learner behaves as without it,
the version that removed it). :meth:`LearnerConfig.from_dict` drops them at that value and
refuses any other."""


def version_before(version: str) -> str:
    """The last poem version before ``version`` ("0.9" → "0.8"): the one a removed setting needs."""
    major, minor = version.split(".")
    return f"{major}.{int(minor) - 1}"


@dataclasses.dataclass(frozen=True)
class LearnerConfig:
    """Static configuration of the learner, replay and networks (shared by the whole population)."""

    obs_dim: int
    """Size ``D`` of one agent's observation vector."""

    act_dim: int
    """Size ``A`` of one agent's action vector; actions live in ``[-1, 1]^A`` (the env clips)."""

    actor_hidden: tuple[int, ...] = (256, 256)
    """Hidden layer widths of the policy MLP (each layer: Linear → LayerNorm → ELU)."""

    critic_hidden: tuple[int, ...] = (256, 256)
    """Hidden layer widths of the Q(o, a) MLP (each layer: Linear → LayerNorm → ELU)."""

    num_critics: int = 1
    """Number ``N`` of independent critic heads (each its own MLP, trained on the same Retrace
    targets). With ``N ≥ 2`` the targets (``V`` and the correction terms) and the actor's
    objective use the minimum over the heads (clipped double-Q, TD3/SAC), which counters the
    overestimation a single bootstrapped critic accumulates; ``N = 1`` is the single critic."""

    min_scale: float = 0.05
    """Exploration floor: the policy's per-dimension standard deviation never falls below this
    value (units of the action, whose range is 2); see ``max_scale`` for the parametrisation.
    Must be below the initial policy's, :data:`INIT_SCALE`."""

    max_scale: float | None = 1.0
    """Ceiling of the policy's per-dimension standard deviation, or None for none. With a ceiling
    the log-scale is squashed into ``[log min_scale, log max_scale]`` by a sigmoid (SAC's bounded
    log-std) instead of the softplus. Without one, the entropy bonus can widen the Gaussian
    without bound once the environment clips the samples (benchmarks/RESULTS.md)."""

    squash: str = "clip"
    """How the Gaussian sample ``u`` becomes the executed action in ``[-1, 1]``: ``"clip"``
    (poem ≤ 0.4: ``clip(u)``, the mean itself a tanh, the entropy that of the Gaussian; a
    saturated mean has no gradient back) or ``"tanh"`` (SAC's squashed Gaussian: ``tanh(u)``,
    an unbounded mean, and the entropy of the executed action, ``H[u] + E Σ log(1 − tanh² u)``,
    which penalises saturation). The replay stores ``u`` either way, so Retrace's ratios are
    the Gaussian's."""

    target_entropy: float | None = None
    """SAC's automatic temperature: with a target (nats; SAC's is ``-act_dim``), each agent's
    entropy cost α is learned, by Adam at the actor's learning rate on ``log α · (H − target)``,
    so that the entropy ``H`` of its policy (of the executed action under ``squash: tanh``)
    tracks the target whatever the rewards' size; ``hparams.entropy_cost`` is then only the
    initial α. None: α is ``hparams.entropy_cost``, fixed."""

    actor_delay: int = 0
    """Updates of each agent during which only its critic learns: the actor, its Adam moments
    and its target stay as they are. For warm-started actors (:mod:`poem.learner.cloning`):
    their untrained critic's gradient would otherwise undo the cloned behaviour. 0: none."""

    anchor_weight: float = 0.0
    """Weight β of the behaviour anchor: the actor loss adds β·mean_o ‖μ(o) − μ_anchor(o)‖²/A,
    the mean squared distance of the policy mean from a frozen *anchor* actor's (the actor as
    :func:`poem.learner.cloning.clone_actors` left it) at the replayed states. Keeps a
    warm-started agent near the demonstrated behaviour while its critic is still poor
    (kickstarting, Schmitt et al. 2018, with the cloned actor as teacher). 0: no anchor (the
    state then holds none)."""

    anchor_decay_updates: int = 0
    """If > 0, β decays linearly to 0 over this many updates of the agent after its
    ``actor_delay`` (the decay starts when the actor starts to move); 0: constant."""

    behaviour_weight: float = 0.0
    """Weight ``w`` of a critic-regularised regression term (CRR with its binary filter, Wang et
    al. 2020): the actor loss adds ``w·mean_o 1[Q(o, a) > V(o)]·‖μ(o) − a‖²/A`` at the replayed
    states, pulling the policy mean towards the replayed (Gaussian-space) actions ``a`` whose
    advantage under the target networks is positive (``Q_target(o, a)`` against the Retrace
    ``V(o)``; the first state of each sequence has no such ``V`` and is left out, so it needs
    ``sequence_length >= 2``). It keeps the actor near those of its own actions that did better
    than its policy, which the critic's action gradient alone can leave. 0: plain SVG(0)."""

    batch_size: int = 256
    """Number ``B`` of sequences per update and agent (each holds ``sequence_length`` transitions,
    so one update of one agent learns from ``B·k`` transitions)."""

    sequence_length: int = 10
    """Number ``k`` of transitions per replayed sequence (the k-step Retrace horizon). A sequence
    stores ``k + 1`` time steps; consecutive sequences of an episode overlap by one step."""

    num_value_samples: int = 4
    """Number of actions sampled from the target policy to estimate ``V(s) = E_π Q_target(s, a)``
    in the Retrace target."""

    replay_capacity: int = 10_000
    """Sequences kept per agent (FIFO). In environment steps that is about
    ``replay_capacity · sequence_length``; the memory formula is in
    :class:`poem.learner.replay.PopulationReplay`."""

    min_replay_size: int = 100
    """Sequences an agent's buffer must hold before it is trained (``Batch.ready``)."""

    samples_per_insert: float = 16.0
    """Replay ratio: how often, on average, each inserted environment step is replayed. An update
    replays ``batch_size · sequence_length`` transitions, so an agent is due one update per
    ``batch_size · sequence_length / samples_per_insert`` of its environment steps (counted once
    its buffer holds ``min_replay_size`` sequences). "Frames processed for learning" in the PBT
    eligibility rules (paper Appendix 7) are the agent's environment steps inserted into its replay
    (:attr:`PopulationReplay.steps_inserted`)."""

    reward_scale: float = 1.0
    """Multiplier applied to rewards inside the critic loss (terminal ±100 vs. small shaping
    terms: a scale such as 0.01 keeps Q in a LayerNorm-friendly range). Q is in scaled units."""

    agents_per_chunk: int = 2
    """The population update vmaps over this many agents at a time and loops (``lax.map``,
    inside the same jitted call) over the chunks; 0 means all ``P`` agents in one vmap. On CPU a
    small working set is faster (benchmarks/RESULTS.md); on an accelerator use 0. Results per
    agent are the same up to float rounding."""

    def __post_init__(self) -> None:
        def need(cond: bool, field: str, expected: str) -> None:
            if not cond:
                raise ValueError(
                    f"LearnerConfig.{field}={getattr(self, field)!r}: expected {expected}"
                )

        need(self.obs_dim >= 1, "obs_dim", "an int >= 1")
        need(self.act_dim >= 1, "act_dim", "an int >= 1")
        for name in ("actor_hidden", "critic_hidden"):
            value = getattr(self, name)
            if isinstance(value, list):  # e.g. from YAML/JSON: normalise to a hashable tuple
                object.__setattr__(self, name, tuple(value))
            need(
                len(getattr(self, name)) >= 1 and all(int(h) >= 1 for h in getattr(self, name)),
                name,
                "a non-empty tuple of positive ints",
            )
        need(
            isinstance(self.num_critics, int)
            and not isinstance(self.num_critics, bool)
            and self.num_critics >= 1,
            "num_critics",
            "an int >= 1",
        )
        need(self.min_scale > 0.0, "min_scale", "> 0")
        need(self.squash in SQUASHES, "squash", f"one of {SQUASHES}")
        need(self.min_scale < INIT_SCALE, "min_scale", f"< the initial scale {INIT_SCALE}")
        need(
            self.max_scale is None or self.max_scale > INIT_SCALE,
            "max_scale",
            f"None or > the initial scale {INIT_SCALE}",
        )
        need(self.actor_delay >= 0, "actor_delay", "an int >= 0")
        need(self.anchor_weight >= 0.0, "anchor_weight", ">= 0")
        need(self.anchor_decay_updates >= 0, "anchor_decay_updates", "an int >= 0")
        need(
            self.anchor_decay_updates == 0 or self.anchor_weight > 0,
            "anchor_decay_updates",
            "0 unless anchor_weight > 0 (there is no anchor to decay)",
        )
        need(self.behaviour_weight >= 0.0, "behaviour_weight", ">= 0")
        need(
            self.behaviour_weight == 0.0 or self.sequence_length >= 2,
            "behaviour_weight",
            "0 unless sequence_length >= 2 (the advantage needs V of a sequence's next state)",
        )
        need(self.batch_size >= 1, "batch_size", "an int >= 1")
        need(self.sequence_length >= 1, "sequence_length", "an int >= 1")
        need(self.num_value_samples >= 1, "num_value_samples", "an int >= 1")
        need(self.replay_capacity >= 1, "replay_capacity", "an int >= 1")
        need(
            1 <= self.min_replay_size <= self.replay_capacity,
            "min_replay_size",
            f"an int in [1, replay_capacity={self.replay_capacity}]",
        )
        need(self.samples_per_insert > 0.0, "samples_per_insert", "> 0")
        need(self.reward_scale > 0.0, "reward_scale", "> 0")
        need(self.agents_per_chunk >= 0, "agents_per_chunk", "an int >= 0 (0: all agents)")
        need(
            self.target_entropy is None or math.isfinite(self.target_entropy),
            "target_entropy",
            "a finite number of nats or None",
        )

    @property
    def time_steps(self) -> int:
        """``T = k + 1``: time steps stored per sequence."""
        return self.sequence_length + 1

    def to_dict(self) -> dict:
        """Plain JSON/YAML-serialisable dict (tuples become lists)."""
        return {
            k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()
        }

    @classmethod
    def from_dict(cls, values: dict) -> LearnerConfig:
        """Inverse of :meth:`to_dict`; unknown keys raise ``ValueError``, and so do
        :data:`REMOVED_FIELDS` at another than their inert value (they are dropped at it)."""
        values = dict(values)
        for name, (inert, version) in REMOVED_FIELDS.items():
            if name in values and (value := values.pop(name)) != inert:
                raise ValueError(
                    f"LearnerConfig.{name}: {value!r} is a setting poem {version} removed (no "
                    f"recorded recipe needed it; it is fixed at {inert!r}); load this checkpoint "
                    f"with poem <= {version_before(version)}"
                )
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - names)
        if unknown:
            raise ValueError(f"LearnerConfig.from_dict: unknown fields {unknown}")
        if "max_scale" not in values:  # saved before the ceiling existed: unbounded
            values = {**values, "max_scale": None}
        return cls(**values)


class HParamSpec(NamedTuple):
    """One learner hyperparameter: its default, bounds, integer-ness and mutation space."""

    default: float
    low: float
    high: float
    integer: bool = False
    complement: bool = False
    """Mutated (and drawn) through 1 − value: γ and λ, whose interesting range is near 1."""


HPARAM_SPEC: dict[str, HParamSpec] = {
    "actor_lr": HParamSpec(3e-4, 0.0, math.inf),
    "critic_lr": HParamSpec(3e-4, 0.0, math.inf),
    "entropy_cost": HParamSpec(1e-2, 0.0, math.inf),
    "discount": HParamSpec(0.99, 0.0, 1.0, complement=True),
    "retrace_lambda": HParamSpec(0.95, 0.0, 1.0, complement=True),
    "target_update_period": HParamSpec(100, 1.0, math.inf, integer=True),
}
"""The one specification of the learner's hyperparameters (in :class:`HParams` order), from
which the config's validation, PBT's mutation bounds, the learner's dtypes and the report's
axes derive."""


def hparam_dtype(name: str) -> Any:
    """The learner's array dtype of hyperparameter ``name``."""
    return jnp.int32 if HPARAM_SPEC[name].integer else jnp.float32


class HParams(NamedTuple):
    """Per-agent learner hyperparameters evolved by PBT; each field has shape ``(P,)``.

    Pass a modified copy to :func:`poem.learner.update` (e.g. ``hp._replace(actor_lr=
    hp.actor_lr.at[i].set(1e-4))``); values are data, so no recompilation happens.
    """

    actor_lr: jnp.ndarray
    """f32[P] Adam learning rate of the policy."""
    critic_lr: jnp.ndarray
    """f32[P] Adam learning rate of the critic."""
    entropy_cost: jnp.ndarray
    """f32[P] weight α of the policy-entropy bonus in the SVG(0) actor loss (scaled-reward units
    per nat). The Gaussian is not squashed, so the entropy keeps rewarding a wider policy even
    once most samples are clipped by the environment (where the critic, fed clipped actions,
    gives no counter-gradient) — up to ``LearnerConfig.max_scale``: keep α small relative to the
    scaled rewards per step, or the policy sits at its ceiling."""
    discount: jnp.ndarray
    """f32[P] discount factor γ per environment step."""
    retrace_lambda: jnp.ndarray
    """f32[P] Retrace λ; traces are ``c_t = λ·min(1, π/μ)``."""
    target_update_period: jnp.ndarray
    """i32[P] number of updates between hard copies of the online networks into the targets."""


def default_hparams(num_agents: int, **values: float) -> HParams:
    """The same hyperparameters for ``num_agents`` agents, as arrays of shape ``(num_agents,)``:
    ``values`` by name, the others :data:`HPARAM_SPEC`'s defaults."""
    if num_agents < 1:
        raise ValueError(f"default_hparams: num_agents={num_agents!r}, expected >= 1")
    unknown = sorted(set(values) - set(HPARAM_SPEC))
    if unknown:
        raise ValueError(
            f"default_hparams: unknown hyperparameters {unknown}; expected some of "
            f"{list(HPARAM_SPEC)}"
        )
    hp = HParams(
        **{
            n: jnp.full((num_agents,), values.get(n, spec.default), hparam_dtype(n))
            for n, spec in HPARAM_SPEC.items()
        }
    )
    check_hparams(hp, num_agents)
    return hp


def check_hparams(hparams: HParams, num_agents: int) -> HParams:
    """Validates shapes ``(P,)`` and value ranges (host-side); returns ``hparams`` as jnp arrays."""
    out = {}
    for name, value in hparams._asdict().items():
        arr = np.asarray(value)
        if arr.shape != (num_agents,):
            raise ValueError(
                f"HParams.{name} has shape {arr.shape}, expected ({num_agents},) (one per agent)"
            )
        out[name] = arr
    for name, spec in HPARAM_SPEC.items():
        lo, hi = spec.low, spec.high
        if spec.integer and not np.issubdtype(out[name].dtype, np.integer):
            raise ValueError(f"HParams.{name}={out[name]!r}: expected integers >= {lo:g}")
        bad = ~((out[name] >= lo) & (out[name] <= hi))
        if bad.any():
            raise ValueError(
                f"HParams.{name}={out[name]!r}: expected values in [{lo}, {hi}] "
                f"(agents {np.flatnonzero(bad).tolist()})"
            )
    return HParams(**{n: jnp.asarray(v, hparam_dtype(n)) for n, v in out.items()})
