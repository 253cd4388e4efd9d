"""The experiment config: one frozen dataclass composed of every part's config, plus presets.

``poem train --preset laptop --set league.n_matches=32 --set sumo.max_steps=400`` resolves
preset → ``--config FILE`` → ``--set`` overrides into one :class:`ExperimentConfig`, validated
before any work starts, and saved resolved as ``config.yaml`` in the run directory.

Presets (DESIGN.md "Scale presets"; scaled presets keep the paper's ratios: eligibility ≈ 5% of
an agent's frame budget, recipient cooldown ≈ 0.2%):

======== ============== ========================================================================
preset   population     purpose
======== ============== ========================================================================
smoke    2 + 2          tests and CI, well under a minute
laptop   8 + 8          the default of ``poem train``: the main job on a 2-core machine (≈40 min)
paper    64 + 64        the paper's frame counts (eligibility 1e8, cooldown 4e6): clusters/GPUs
======== ============== ========================================================================
"""

from __future__ import annotations

import copy
import dataclasses
import math
import typing
from dataclasses import dataclass, field
from typing import Any, NamedTuple

from poem import configtools
from poem.errors import UserError
from poem.learner.config import HPARAM_SPEC, LearnerConfig, version_before
from poem.learner.config import REMOVED_FIELDS as LEARNER_REMOVED_FIELDS
from poem.pbt.curriculum import CurriculumConfig, WarmupConfig
from poem.pbt.evolution import (
    DEFAULT_COMPLEMENT_HPARAMS,
    DEFAULT_HPARAM_LOWER,
    DEFAULT_HPARAM_UPPER,
    DEFAULT_INTEGER_HPARAMS,
    EvolutionConfig,
)
from poem.pbt.population import INITIAL_RATING
from poem.pbt.warmstart import CLONE_LEARNING_RATE, CLONE_SCALE, DEMO_OPPONENT, WarmStartConfig
from poem.sim.arena import (
    SCHEDULED_TERMS,
    ArenaConfig,
    RewardConfig,
    ShapingSchedules,
    SumoConfig,
)
from poem.sim.body import PhysicsConfig, body_sizes
from poem.sim.rules import observation_size
from poem.sim.schedule import Schedule
from poem.sim.scripted import kinds_for

LEGACY_OBS_DIM = 144
"""The ant's observation size before poem 0.2 (no opponent joint accelerations)."""


@dataclass(frozen=True)
class HParamsConfig:
    """Initial learner hyperparameters, the same for every agent (paper §3); PBT evolves them."""

    actor_lr: float = HPARAM_SPEC["actor_lr"].default
    """Adam learning rate of the policy."""
    critic_lr: float = HPARAM_SPEC["critic_lr"].default
    """Adam learning rate of the critic."""
    entropy_cost: float = HPARAM_SPEC["entropy_cost"].default
    """Weight α of the entropy bonus of the SVG(0) actor loss."""
    discount: float = HPARAM_SPEC["discount"].default
    """Discount γ per control step."""
    retrace_lambda: float = HPARAM_SPEC["retrace_lambda"].default
    """Retrace λ."""
    target_update_period: float = HPARAM_SPEC["target_update_period"].default
    """Updates between copies of the online networks into the target networks (a whole number
    ≥ 1; PBT perturbs it multiplicatively and rounds it)."""

    def __post_init__(self) -> None:
        if [f.name for f in dataclasses.fields(self)] != list(HPARAM_SPEC):
            raise RuntimeError("HParamsConfig and poem.learner.config.HPARAM_SPEC differ")
        for name, spec in HPARAM_SPEC.items():  # the one spec's bounds
            v = getattr(self, name)
            if spec.integer:
                if not (math.isfinite(v) and v >= spec.low and float(v).is_integer()):
                    raise UserError(
                        f"hparams.{name} must be a whole number >= {spec.low:g}, got {v!r}"
                    )
            elif not (math.isfinite(v) and spec.low <= v <= spec.high):
                raise UserError(
                    f"hparams.{name} must be finite and in [{spec.low}, {spec.high}], got {v!r}"
                )


INHERIT_REPLAY = ("copy", "clear", "keep")


@dataclass(frozen=True)
class LeagueConfig:
    """The population and its games (paper §2.1.2, Appendix 7)."""

    n_body_fixed: int = 8
    """Agents of the body-fixed sub-population (paper: 64)."""
    n_body_improving: int = 8
    """Agents of the body-improving sub-population (paper: 64)."""
    n_matches: int = 16
    """Matches played concurrently (one MatchBatch); each finished one is replaced at once."""
    total_frames: int = 8_000_000
    """Training budget: environment steps of all agents together (both sides of every match
    count, so one control step of one match is 2 frames)."""
    elo_k: float = 16.0
    """Elo step size K (Algorithm 3)."""
    evolution_interval_frames: int = 50_000
    """An evolution event (Algorithm 1) is run every time this many total frames have passed;
    eligibility (``evolution``) decides who takes part."""
    evolution: EvolutionConfig = field(default_factory=EvolutionConfig)
    """Warm-up, eligibility, selection threshold, mutation (Appendix 7)."""
    warmup: WarmupConfig = field(default_factory=WarmupConfig)
    """Scripted warm-up opponents (default off: the paper plays population opponents only)."""
    curriculum: CurriculumConfig = field(default_factory=CurriculumConfig)
    """Start distance / scripted-opponent strength widened over training (default off)."""
    warm_start: WarmStartConfig = field(default_factory=WarmStartConfig)
    """Behaviour cloning of a scripted teacher before the first match (default off)."""
    inherit_replay: str = "copy"
    """What a recipient's replay becomes when it inherits a donor's networks (the paper does not
    say): "copy" (the donor's experience: for either sub-population, data of the inherited
    policy in the inherited, at most slightly mutated body), "clear" (empty: it learns from its
    new own experience only) or "keep" (its own old experience: in the body-improving
    sub-population, data of another body)."""

    def __post_init__(self) -> None:
        if self.inherit_replay not in INHERIT_REPLAY:
            raise UserError(
                f"league.inherit_replay must be one of {INHERIT_REPLAY}, got "
                f"{self.inherit_replay!r}"
            )
        if self.n_body_fixed < 0 or self.n_body_improving < 0:
            raise UserError("league.n_body_fixed and league.n_body_improving must be >= 0")
        if self.n_body_fixed + self.n_body_improving < 2:
            raise UserError(
                "league: the population needs at least 2 agents "
                f"(n_body_fixed={self.n_body_fixed}, n_body_improving={self.n_body_improving})"
            )
        if self.n_matches < 1:
            raise UserError(f"league.n_matches must be >= 1, got {self.n_matches}")
        if self.total_frames < 1:
            raise UserError(f"league.total_frames must be >= 1, got {self.total_frames}")
        if self.evolution_interval_frames < 1:
            raise UserError("league.evolution_interval_frames must be >= 1")
        if not self.elo_k > 0:
            raise UserError(f"league.elo_k must be > 0, got {self.elo_k}")

    @property
    def n_agents(self) -> int:
        return self.n_body_fixed + self.n_body_improving


@dataclass(frozen=True)
class RunConfig:
    """Bookkeeping of a run: seed, threads, checkpoints, logging."""

    seed: int = 0
    """Root seed; every random stream (bodies, match-making, episodes, replay, evolution,
    network initialisation, acting) is split from it explicitly."""
    physics_threads: int = 0
    """Threads of the MatchBatch (0: all CPUs)."""
    checkpoint_every_frames: int = 500_000
    """Write an atomic checkpoint every this many total frames (and at the end)."""
    keep_checkpoints: int = 3
    """How many complete checkpoints to keep."""
    save_replay: bool = False
    """Include the replay buffers in checkpoints (large; without them a resumed run refills its
    buffers from fresh experience)."""
    log_every_frames: int = 20_000
    """Log ratings, metrics and a population snapshot every this many total frames."""
    progress_seconds: float = 10.0
    """Seconds between progress lines on the terminal."""
    scripted_eval_every_frames: int = 0
    """Every this many total frames, play each agent against the scripted opponents (standing,
    random, charger; policy means, fixed seeds) and log the win/draw/loss shares as metrics
    ``eval/<kind>/win|draw|loss`` (mean over agents) and ``eval/<kind>/best_win``; 0: never."""
    scripted_eval_matches: int = 8
    """Matches per agent and scripted opponent in those evaluations."""
    ray_workers: int = 0
    """Ray backend: rollout workers (0: the cluster's CPUs / threads per worker, at most
    ``league.n_matches``)."""
    ray_steps_per_call: int = 1
    """Ray backend: control steps a worker runs per remote call (1: synchronous; K > 1 amortises
    the call overhead at up to K − 1 steps of extra policy staleness)."""
    backend: str = "serial"
    """Executor: "serial" (in-process, deterministic; the default) or "ray" (optional extra)."""
    ray_ready_timeout_s: float = 300.0
    """Seconds to wait for the Ray rollout workers to start (an autoscaling cluster may need
    minutes to add nodes) before the run fails with what the cluster has."""
    tensorboard: bool = False
    """Also write every metric as TensorBoard event files under ``RUN/tensorboard`` (optional
    extra ``poem[tensorboard]``; ``tensorboard --logdir RUN/tensorboard`` shows them live)."""

    def __post_init__(self) -> None:
        if self.seed < 0:
            raise UserError(f"run.seed must be an integer >= 0, got {self.seed}")
        if self.physics_threads < 0:
            raise UserError(
                f"run.physics_threads must be >= 0 (0: all CPUs), got {self.physics_threads}"
            )
        if not (math.isfinite(self.progress_seconds) and self.progress_seconds >= 0):
            raise UserError(
                f"run.progress_seconds must be >= 0 (0: every step), got {self.progress_seconds!r}"
            )
        if not self.ray_ready_timeout_s > 0:
            raise UserError(
                f"run.ray_ready_timeout_s must be > 0, got {self.ray_ready_timeout_s!r}"
            )
        if self.backend not in ("serial", "ray"):
            raise UserError(f"run.backend must be 'serial' or 'ray', got {self.backend!r}")
        if self.ray_workers < 0 or self.ray_steps_per_call < 1:
            raise UserError("run.ray_workers must be >= 0 and run.ray_steps_per_call >= 1")
        if self.scripted_eval_every_frames < 0 or self.scripted_eval_matches < 1:
            raise UserError(
                "run.scripted_eval_every_frames must be >= 0 and run.scripted_eval_matches >= 1"
            )
        for name in ("checkpoint_every_frames", "log_every_frames", "keep_checkpoints"):
            if getattr(self, name) < 1:
                raise UserError(f"run.{name} must be >= 1, got {getattr(self, name)}")


def _default_learner() -> LearnerConfig:
    return LearnerConfig(obs_dim=observation_size(8, 4), act_dim=8, reward_scale=0.01)


@dataclass(frozen=True)
class ExperimentConfig:
    """One POEM experiment: the game, the learner, the league and the run."""

    sumo: SumoConfig = field(default_factory=SumoConfig)
    learner: LearnerConfig = field(default_factory=_default_learner)
    hparams: HParamsConfig = field(default_factory=HParamsConfig)
    league: LeagueConfig = field(default_factory=LeagueConfig)
    run: RunConfig = field(default_factory=RunConfig)

    def __post_init__(self) -> None:
        cur, arena = self.league.curriculum, self.sumo.arena
        if cur.mode != "off":
            lo, hi = 0.5, 2 * arena.limit
            if not all(lo <= d < hi for d in cur.start_distance):
                raise UserError(
                    f"league.curriculum.start_distance {list(cur.start_distance)} must lie in "
                    f"[{lo}, {hi}) for sumo.arena (torsos touch at 0.5 m; both must start on the "
                    "platform)"
                )
            if cur.start_distance[1] != arena.start_distance:
                raise UserError(
                    f"league.curriculum.start_distance ends at {cur.start_distance[1]}, but the "
                    f"game starts at sumo.arena.start_distance = {arena.start_distance}: the "
                    "final value must be the game's"
                )
            if cur.platform_half_size is not None:
                sizes = cur.platform_half_size
                if sizes[1] != arena.half_size or sizes[0] > arena.half_size:
                    raise UserError(
                        f"league.curriculum.platform_half_size {list(sizes)} must end at the "
                        f"game's sumo.arena.half_size = {arena.half_size} and not exceed it"
                    )
                for d, h in zip(cur.start_distance, sizes, strict=True):
                    if not d < 2 * (h - arena.out_margin):
                        raise UserError(
                            f"league.curriculum: start distance {d} does not fit a platform of "
                            f"half size {h} (must be < {2 * (h - arena.out_margin)}, "
                            f"out_margin {arena.out_margin})"
                        )
        ws, lrn = self.league.warm_start, self.learner
        if lrn.anchor_weight > 0 and not ws.enabled:
            raise UserError(
                f"learner.anchor_weight {lrn.anchor_weight} needs league.warm_start (the anchor "
                "is the cloned actor; without a warm start it would pull towards the random "
                "initial one)"
            )
        hi = math.inf if lrn.max_scale is None else lrn.max_scale
        if ws.enabled and not lrn.min_scale < CLONE_SCALE < hi:
            raise UserError(
                f"league.warm_start: the cloned actors' scale {CLONE_SCALE} must lie strictly "
                f"between learner.min_scale ({lrn.min_scale}) and learner.max_scale ({hi})"
            )
        obs_dim, act_dim = learner_sizes(self.sumo)
        if self.learner.obs_dim != obs_dim or self.learner.act_dim != act_dim:
            legacy = (
                " (a run made by poem < 0.2, whose observation had no opponent joint "
                "accelerations: its networks cannot read this version's observations)"
                if self.learner.obs_dim == LEGACY_OBS_DIM and self.sumo.body == "ant"
                else ""
            )
            raise UserError(
                f"learner.obs_dim/act_dim must match the observation and action sizes of "
                f"sumo.body {self.sumo.body!r} ({obs_dim}, {act_dim}), got "
                f"({self.learner.obs_dim}, {self.learner.act_dim}){legacy}"
            )
        fit = kinds_for(act_dim)
        uses = [("league.warmup.kinds", k) for k in self.league.warmup.kinds]
        uses += [("league.warm_start.teacher", ws.teacher)] if ws.enabled else []
        unfit = [f"{key} {kind!r}" for key, kind in uses if kind not in fit]
        if unfit and (self.league.warmup.probability > 0 or ws.enabled):
            raise UserError(
                f"{', '.join(unfit)}: the scripted charger's gait drives the ant only, and "
                f"sumo.body {self.sumo.body!r} has {act_dim} hinges; scripted opponents for "
                f"it: {list(fit)}"
            )


def learner_sizes(sumo: SumoConfig) -> tuple[int, int]:
    """(observation size, action size) of the game's body (``sumo.body``): the ant's (152, 8)."""
    n_joints, n_tips = body_sizes(sumo.genotype(), sumo.physics.mirror)
    return observation_size(n_joints, n_tips), n_joints


def _paper_ratio_evolution(frames_per_agent: float, **kw: Any) -> EvolutionConfig:
    """Eligibility ≈ 5% and recipient cooldown ≈ 0.2% of an agent's frame budget (paper)."""
    return EvolutionConfig(
        warmup_frames=kw.pop("warmup_frames", 0),
        eligibility_frames=int(0.05 * frames_per_agent),
        recipient_cooldown_frames=int(0.002 * frames_per_agent),
        **kw,
    )


RECIPE_SHAPING = {"approach": 20.0, "velocity_toward": 400.0, "push_out": 200.0}
"""Shaping weights of the training recipe (``benchmarks/learn_to_push.py`` arm
``arena_tanh_auto_floor_reach_g995``; README "Training recipe"): approach (per metre closed) and
push-out (per metre the opponent moves from the centre) are potential-based, so they sum to net
displacements; the velocity towards the opponent walks an agent from random weights to the
opponent. Approach and velocity pay only down to leg contact (:data:`RECIPE_REACH`)."""
RECIPE_SHAPING_FLOOR = 0.25
"""Share of each shaping weight left once it has annealed (by half of the agent's budget): with
the shaping annealed to 0, pushing stopped when it ended (arm ``arena_tanh``)."""
RECIPE_REACH = 0.9
"""``sumo.rewards.reach`` of the recipe, metres torso to torso: leg contact, where the scripted
charger pushes from (arm ``arena_tanh_auto_floor_reach``)."""
RECIPE_ENTROPY_COST = 1e-3
"""Initial entropy cost of the recipe: SAC's temperature α, which each agent then learns towards
:data:`RECIPE_POLICY`'s target entropy (and PBT evolves)."""
RECIPE_DISCOUNT = 0.995
"""Discount of the recipe: the time-out's cost (:data:`RECIPE_DRAW_PENALTY` at step 500) is worth
≈18 at step 160, where agents at 0.99 (≈3) stalled (arm ``arena_tanh_auto_floor_reach_g995``)."""
RECIPE_POLICY: dict[str, Any] = {"squash": "tanh", "target_entropy": -8.0}
"""The recipe's policy: SAC's squashed Gaussian (the clipped one's mean actions were bang-bang)
and a learned entropy cost holding the entropy at −8 nats (SAC's −|A|)."""
RECIPE_WARMUP = WarmupConfig(probability=0.5, kinds=("standing", "random", "charger"))
"""Scripted opponents of the recipe in the league: half of the matches, against the standing, the
random and the charging ant (arm ``arena_tanh_auto_floor_reach_g995_charger``: the charger presses
back, where against the other two agents stalled at leg contact); for a body the charger cannot
drive (``sumo.body``), the other two."""
PAPER_ENTROPY_COST = 1e-4
"""Initial entropy cost of the ``paper`` preset (the paper gives none; round 1's recipe)."""


TEACHER_WARM_START = WarmStartConfig(teacher="charger")
"""The teacher option's warm start: every agent's actor cloned from the charger in its own body
(:mod:`poem.pbt.warmstart`)."""
TEACHER_LEARNER: dict[str, Any] = {"actor_delay": 500, "anchor_weight": 10.0}
"""The teacher option's learner: the critic learns alone for 500 updates, then the actor is held
near its cloned self by the anchor (β = 10), which decays to 0 over the first half of the agent's
updates (:func:`with_teacher`; benchmarks/RESULTS.md, "Learning to push")."""


def updates_per_agent(config: ExperimentConfig) -> float:
    """Learner updates each agent gets in a whole run (frames per agent × replay ratio / the
    transitions of one update)."""
    lrn, league = config.learner, config.league
    frames = league.total_frames / league.n_agents
    return frames * lrn.samples_per_insert / (lrn.batch_size * lrn.sequence_length)


def with_teacher(config: ExperimentConfig) -> ExperimentConfig:
    """``config`` with the teacher option (``poem train --teacher``): the actors cloned from the
    scripted charger (:data:`TEACHER_WARM_START`), the critic alone for the first 500 updates,
    then an anchor to the clone whose weight decays linearly from 10 to 0 by half of the
    agent's updates (:data:`TEACHER_LEARNER`). Off by default: the paper starts from random
    weights."""
    delay = TEACHER_LEARNER["actor_delay"]
    decay = max(1, int(updates_per_agent(config) / 2) - delay)
    learner = dataclasses.replace(config.learner, **TEACHER_LEARNER, anchor_decay_updates=decay)
    league = dataclasses.replace(config.league, warm_start=TEACHER_WARM_START)
    return dataclasses.replace(config, learner=learner, league=league)


RECIPE_DRAW_PENALTY = 100.0
"""The recipe's draw penalty (``sumo.rewards.draw``, constant): a time-out costs as much as a
loss, so that standing still until the time limit is not a safe optimum."""
RECIPE_LEARNER: dict[str, Any] = {
    "num_critics": 2,
    "actor_hidden": (128, 128),
    "critic_hidden": (128, 128),
    "batch_size": 8,
    "num_value_samples": 2,
    "samples_per_insert": 32.0,
}
"""The recipe's learner (from random weights): twin critics (clipped double-Q), 128×128
networks, batch 8 sequences × k = 10, 2 value samples, replay ratio 32, so 0.4 updates per
environment step (benchmarks/RESULTS.md, "Learner settings per CPU-second"; batch 8 rather than
poem ≤ 0.9's 32: the ``learn_to_push`` arm ``…_charger_b8``, twenty-first session)."""

RECIPE_LEARNER_0_9: dict[str, Any] = {**RECIPE_LEARNER, "batch_size": 32}
"""The recipe's learner of poem 0.7–0.9 (batch 32 sequences): the learner on which the
``learn_to_push`` arms and ``learner_gym``'s recipe settings were measured, kept so that they
stay what was measured."""


def recipe_rewards(frames_per_agent: float) -> RewardConfig:
    """The recipe's rewards: :data:`RECIPE_SHAPING` paid down to :data:`RECIPE_REACH`, every term
    annealed linearly to :data:`RECIPE_SHAPING_FLOOR` of its weight by half of the agent's frame
    budget, and the constant :data:`RECIPE_DRAW_PENALTY`."""
    end = max(1, int(frames_per_agent / 2))
    anneal = Schedule("linear", end=RECIPE_SHAPING_FLOOR, end_frames=end)
    return RewardConfig(
        **RECIPE_SHAPING,
        reach=RECIPE_REACH,
        draw=RECIPE_DRAW_PENALTY,
        schedules=ShapingSchedules(approach=anneal, velocity_toward=anneal, push_out=anneal),
    )


def recipe_curriculum(frames_per_agent: float) -> CurriculumConfig:
    """The recipe's curriculum: the platform grows from 1.2 m to the game's 2.3 m half size, and
    the start distance from 1.0 m to the game's 2.0 m, by half of the agent's frame budget (arm
    ``arena``: on the full platform from the start, agents from random weights fell before they
    met)."""
    return CurriculumConfig(
        mode="frames",
        start_distance=(1.0, 2.0),
        platform_half_size=(1.2, 2.3),
        frames_to_final=max(1, int(frames_per_agent / 2)),
    )


def preset(name: str, frames: int | None = None) -> ExperimentConfig:
    """The named preset (``smoke``, ``laptop``, ``paper``); with ``frames``, that preset at
    another budget (``league.total_frames``) with every value it sizes by its budget scaled
    alike: the recipe's shaping schedules and curriculum, the evolution's eligibility, cooldown
    and warm-up, and ``laptop``'s five scripted evaluations a run (``smoke``, sized for tests,
    scales only its budget)."""
    if frames is not None and (isinstance(frames, bool) or not isinstance(frames, int)):
        raise UserError(f"--frames must be an int, got {frames!r}")
    if frames is not None and frames < 1:
        raise UserError(f"--frames must be >= 1, got {frames}")
    if name == "smoke":
        return ExperimentConfig(
            sumo=SumoConfig(max_steps=100),
            learner=dataclasses.replace(
                _default_learner(),
                actor_hidden=(32, 32),
                critic_hidden=(32, 32),
                batch_size=16,
                replay_capacity=500,
                min_replay_size=8,
                samples_per_insert=4.0,
            ),
            league=LeagueConfig(
                n_body_fixed=2,
                n_body_improving=2,
                n_matches=4,
                total_frames=frames or 6_000,
                evolution_interval_frames=1_000,
                evolution=EvolutionConfig(
                    warmup_frames=1_000, eligibility_frames=600, recipient_cooldown_frames=200
                ),
            ),
            run=RunConfig(
                checkpoint_every_frames=2_000, log_every_frames=1_000, progress_seconds=5.0
            ),
        )
    if name == "laptop":
        # 2M frames at the recipe's replay ratio 32 and batch 8: 38 min at 888 frames/s on a
        # 2-core AMD EPYC of family 26 (benchmarks/RESULTS.md, "round 2, twenty-second
        # session"; at poem 0.9's batch 32, 33 min at 1,023 frames/s on family 25). At batch
        # 32, a quarter of the updates per frame (ratio 8, ≈2x the frames/s) learned less per
        # CPU-second, not more (arm arena_tanh_auto_floor_reach_g995_rr8: 0.04 against the
        # standing opponent at 1M steps per agent in 23 min, against 0.15 at ratio 32 in that
        # time)
        total = frames or 2_000_000
        per_agent = total / 16
        return ExperimentConfig(
            sumo=SumoConfig(rewards=recipe_rewards(per_agent)),
            learner=dataclasses.replace(_default_learner(), **{**RECIPE_LEARNER, **RECIPE_POLICY}),
            hparams=HParamsConfig(entropy_cost=RECIPE_ENTROPY_COST, discount=RECIPE_DISCOUNT),
            league=LeagueConfig(
                n_body_fixed=8,
                n_body_improving=8,
                n_matches=16,
                total_frames=total,
                evolution_interval_frames=16_000,
                evolution=_paper_ratio_evolution(per_agent, warmup_frames=total // 20),
                warmup=RECIPE_WARMUP,
                curriculum=recipe_curriculum(per_agent),
            ),
            # every agent against the scripted opponents 5 times a run (8 matches each): the
            # run's own curve of learning the game (``eval/<kind>/win`` in metrics and report)
            run=RunConfig(scripted_eval_every_frames=max(1, total // 5)),
        )
    if name == "paper":
        # The paper's setting (§3, §3.1, Appendix 6, 7): random initial weights, no teacher, no
        # anchor, no scripted opponents or curriculum; the paper's game (+100 win, -100 loss,
        # a shaping reward for approaching: sumo.rewards' defaults) and body (Tables 1-2).
        # §3.1: "10 training hours (equivalently, 2e9 training steps)", read as per agent (the
        # paper does not say whether per agent or for the population)
        total = frames or int(2e9 * 128)
        per_agent = total / 128
        return ExperimentConfig(
            # Not in the paper (it names SVG(0) with replay and Retrace, §2.1.1, without sizes):
            # 256x256 networks, batch 256 sequences of k = 10, 10,000 sequences of replay per
            # agent, replay ratio 16, reward scale 0.01, policy scale in [0.05, 1.0] are this
            # project's learner defaults (poem.learner.config.LearnerConfig, DESIGN.md
            # "Practical notes for the learner").
            learner=_default_learner(),
            # Initial hyperparameters: not in the paper ("the same hyper-parameters" for every
            # agent, §3); Adam 3e-4, gamma 0.99, lambda 0.95, target period 100 are the
            # learner's defaults, entropy cost 1e-4 round 1's recipe (PAPER_ENTROPY_COST).
            hparams=HParamsConfig(entropy_cost=PAPER_ENTROPY_COST),
            league=LeagueConfig(
                n_body_fixed=64,
                n_body_improving=64,  # §3: "each of these consists of n = 64"
                # Not in the paper: 256 concurrent matches (2 per agent), an evolution event
                # every 1e6 population frames (eligibility decides who takes part).
                n_matches=256,
                total_frames=total,
                evolution_interval_frames=1_000_000,
                # Appendix Algorithm 3: the iterative Elo update r_i += K(s - s_elo); it names
                # the step size K without a value, so K = 16 is LeagueConfig's default.
                elo_k=16.0,
                evolution=_paper_ratio_evolution(
                    per_agent,
                    # Appendix 7: eligible after 1e8 frames since the start or the last
                    # inheritance (5% of 2e9), recipients also 4e6 frames since their last
                    # event (0.2%); inherit iff the Elo win probability is "45% or less";
                    # Algorithm 4's m = 0.01; Algorithm 2's coin m ~ B(0.5).
                    threshold=0.45,
                    body_mutation=0.01,
                    coin_bias=0.5,
                    # Not in the paper: its warm-up period has no length (the eligibility rule
                    # already delays the first event by 1e8 frames per agent); hyperparameter
                    # mutation level 0.2 in log space (PBT's customary factor, Jaderberg et
                    # al. 2017); an inheriting recipient takes the donor's rating
                    # (poem.pbt.evolution). README "Evolution" has each reason.
                    warmup_frames=0,
                    default_hparam_perturb=0.2,
                    hparam_mutation="log",
                ),
                warm_start=WarmStartConfig(teacher="off"),
            ),
            run=RunConfig(checkpoint_every_frames=50_000_000, log_every_frames=5_000_000),
        )
    raise configtools.ConfigError(f"unknown preset {name!r}; presets: smoke, laptop, paper")


PRESETS = ("smoke", "laptop", "paper")


def resolve(
    preset_name: str = "laptop",
    config_file: str | None = None,
    overrides: tuple[str, ...] | list[str] = (),
    seed: int | None = None,
    teacher: bool = False,
    frames: int | None = None,
) -> ExperimentConfig:
    """preset (at ``frames``, :func:`preset`) → YAML file → ``key=value`` overrides → validated
    config; with ``teacher``,
    :func:`with_teacher` of that config (its anchor decay sized for the final budget), and the
    file and overrides once more on top, so that what the user set explicitly wins."""

    def layered(data: dict) -> dict:
        if config_file is not None:
            data = configtools.merge(data, configtools.load_yaml(config_file))
        data = configtools.apply_overrides(data, list(overrides))
        if seed is not None:
            data["run"]["seed"] = int(seed)
        # the networks' input and output sizes follow the game's body, and so do the preset's
        # scripted opponents (the charger drives the ant only; kinds set by the user are checked)
        sumo = configtools.from_dict(SumoConfig, migrate(data).get("sumo", {}), "sumo")
        data["learner"]["obs_dim"], data["learner"]["act_dim"] = learner_sizes(sumo)
        warmup = data["league"]["warmup"]
        if list(warmup["kinds"]) == list(base.league.warmup.kinds):
            fit = kinds_for(data["learner"]["act_dim"])
            warmup["kinds"] = [k for k in warmup["kinds"] if k in fit]
        return data

    base = preset(preset_name, frames)
    config = from_dict(layered(configtools.to_dict(with_teacher(base) if teacher else base)))
    if teacher:  # again on the final budget, the user's settings on top
        config = from_dict(layered(configtools.to_dict(with_teacher(config))))
    return config


class Migration(NamedTuple):
    """A config key added after runs were saved without it, and the value that reproduces how
    those runs trained."""

    key: str
    """Dotted key of the added field."""
    old_value: Any
    """The value an old run gets."""
    version: str
    """The last poem version without the key."""
    complete: bool = True
    """Apply only to a section that holds every other field (a complete saved section, not a
    partial user file that relies on the defaults)."""


MIGRATIONS = (
    # the policy scale was unbounded (softplus) before max_scale
    Migration("learner.max_scale", None, "0.2", complete=False),
    # reflected edges were expressed edge by edge (poem.sim.body)
    Migration("sumo.physics.mirror", "edge", "0.2"),
    # hyperparameters were multiplied by U(1-f, 1+f) and clipped
    Migration("league.evolution.hparam_mutation", "linear", "0.3"),
    # a recipient kept its own replay when it inherited
    Migration("league.inherit_replay", "keep", "0.3"),
)
"""How configs saved by older versions load: each key they lack gets its old value, so that old
runs resume and replay as they trained (but for the learner's time-outs, now terminal)."""


class Removed(NamedTuple):
    """A config key removed from poem, and when a saved value of it is harmless."""

    inert: Any
    """The value under which a saved config behaves as without the key, or a predicate
    ``inert(value, section)`` of the value and the saved section that holds it."""
    version: str
    """The poem version that removed it."""


def _one_always(schedule: Any, section: dict) -> bool:
    """A saved schedule (poem <= 0.5) that is 1 at every frame."""
    if not isinstance(schedule, dict):
        return False
    start, end = schedule.get("start", 1.0), schedule.get("end", 0.0)
    return start == 1.0 and (schedule.get("kind", "constant") == "constant" or end == 1.0)


def _past_off(past: Any, league: dict) -> bool:
    """A saved ``league.past`` (poem 0.9-0.10) that never drew a snapshot: probability 0."""
    return isinstance(past, dict) and past.get("probability", 0.0) == 0.0


def _begin_inert(begin_frames: Any, schedule: dict) -> bool:
    """A saved schedule's ``begin_frames`` (poem <= 0.5): 0, or unused by a constant one."""
    return begin_frames == 0 or schedule.get("kind", "constant") == "constant"


def _perturb_inert(levels: Any, evolution: dict) -> bool:
    """Saved per-name mutation levels (poem <= 0.5): none other than the default level."""
    default = evolution.get("default_hparam_perturb", EvolutionConfig.default_hparam_perturb)
    return isinstance(levels, dict) and all(f == default for f in levels.values())


REMOVED: dict[str, Removed] = {
    # poem 0.5: levers no recorded recipe used
    "league.warmup.until_frames": Removed(0, "0.5"),
    "league.curriculum.opponent_strength": Removed([1.0, 1.0], "0.5"),
    "league.curriculum.win_rate": Removed(0.6, "0.5"),
    "league.curriculum.window": Removed(20, "0.5"),
    "league.curriculum.step": Removed(0.1, "0.5"),
    # poem 0.6: the rest of them (issue "Fewer levers")
    "sumo.rewards.control_cost": Removed(0.0, "0.6"),
    # with the weight at 0 (else refused above) no schedule of it took effect
    "sumo.rewards.schedules.control_cost": Removed(lambda value, section: True, "0.6"),
    "sumo.rewards.schedules.draw": Removed(_one_always, "0.6"),
    # the contact and upright terms, measured without a benefit (benchmarks/RESULTS.md); with
    # their weights at 0 (else refused) their schedules took no effect
    "sumo.rewards.contact": Removed(0.0, "0.6"),
    "sumo.rewards.contact_distance": Removed(0.8, "0.6"),
    "sumo.rewards.schedules.contact": Removed(lambda value, section: True, "0.6"),
    "sumo.rewards.upright": Removed(0.0, "0.6"),
    "sumo.rewards.schedules.upright": Removed(lambda value, section: True, "0.6"),
    "sumo.arena.shape": Removed("square", "0.6"),
    **{f"sumo.rewards.schedules.{t}.start": Removed(1.0, "0.6") for t in SCHEDULED_TERMS},
    **{
        f"sumo.rewards.schedules.{t}.begin_frames": Removed(_begin_inert, "0.6")
        for t in SCHEDULED_TERMS
    },
    **{f"learner.{name}": Removed(v, ver) for name, (v, ver) in LEARNER_REMOVED_FIELDS.items()},
    "league.initial_rating": Removed(INITIAL_RATING, "0.6"),
    "league.evolution.hparam_perturb": Removed(_perturb_inert, "0.6"),
    "league.evolution.complement_hparams": Removed(list(DEFAULT_COMPLEMENT_HPARAMS), "0.6"),
    "league.evolution.hparam_lower": Removed(dict(DEFAULT_HPARAM_LOWER), "0.6"),
    "league.evolution.hparam_upper": Removed(dict(DEFAULT_HPARAM_UPPER), "0.6"),
    "league.evolution.integer_hparams": Removed(list(DEFAULT_INTEGER_HPARAMS), "0.6"),
    "league.evolution.rating_on_inherit": Removed("donor", "0.6"),
    "league.warm_start.opponent": Removed(DEMO_OPPONENT, "0.6"),
    "league.warm_start.learning_rate": Removed(CLONE_LEARNING_RATE, "0.6"),
    "league.warm_start.scale": Removed(CLONE_SCALE, "0.6"),
    # poem 0.9: levers measured without a benefit (the learner's are in LEARNER_REMOVED_FIELDS)
    "sumo.rewards.time": Removed(0.0, "0.9"),
    # poem 0.11: frozen past snapshots as opponents, measured without a benefit
    "league.past": Removed(_past_off, "0.11"),
}
"""Keys removed (levers no recorded recipe used, or measured without a benefit) and when a saved
config behaves as without them: a config holding one at its inert value loads without it; at
another value it is refused by name (so is ``league.curriculum.mode: win_rate``)."""


def _drop_removed(out: dict) -> None:
    for key, removed in REMOVED.items():
        *parents, leaf = key.split(".")
        node: Any = out
        for p in parents:
            node = node.get(p) if isinstance(node, dict) else None
        if not isinstance(node, dict) or leaf not in node:
            continue
        value, inert = node.pop(leaf), removed.inert
        if callable(inert):
            same = inert(value, node)
        elif isinstance(value, (list, tuple)):
            same = list(value) == inert
        else:
            same = value == inert
        if not same:
            raise UserError(
                f"{key}: {value!r} is a setting poem {removed.version} removed (no recorded "
                f"recipe needed it); train or resume this run with poem <= "
                f"{version_before(removed.version)}"
            )
    mode = (out.get("league") or {}).get("curriculum", {}).get("mode")
    if mode == "win_rate":
        raise UserError(
            "league.curriculum.mode: 'win_rate' was removed in poem 0.5 (no recorded recipe "
            "used it); use 'frames', or poem <= 0.4 for this run"
        )


def migrate(data: dict) -> dict:
    """``data`` (a saved config as a nested dict) with :data:`REMOVED` keys dropped and
    :data:`MIGRATIONS` applied; a new dict."""
    if not isinstance(data, dict):
        return data
    out = copy.deepcopy(data)
    _drop_removed(out)
    for m in MIGRATIONS:
        *parents, leaf = m.key.split(".")
        node: Any = out
        cls: Any = ExperimentConfig
        for p in parents:
            node = node.get(p) if isinstance(node, dict) else None
            cls = typing.get_type_hints(cls)[p]
        if not isinstance(node, dict) or leaf in node:
            continue
        others = {f.name for f in dataclasses.fields(cls)} - {leaf}
        if m.complete and not others <= set(node):
            continue
        node[leaf] = m.old_value
    return out


def from_dict(data: dict) -> ExperimentConfig:
    """The config of a nested dict (a preset's, or a run's saved ``config.yaml``, migrated from
    its version by :func:`migrate`)."""
    return configtools.from_dict(ExperimentConfig, migrate(data))


__all__ = [
    "ArenaConfig",
    "ExperimentConfig",
    "HParamsConfig",
    "LeagueConfig",
    "PhysicsConfig",
    "PRESETS",
    "RewardConfig",
    "RunConfig",
    "from_dict",
    "migrate",
    "preset",
    "resolve",
]
