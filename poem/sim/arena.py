"""The RoboSumo-like arena: a raised platform, two bodies, and the configs of the game.

One match model holds a floor, a raised square platform and two bodies added with the prefixes
``a/`` and ``b/``. The two bodies never collide with themselves, always with the world and with
each other (contype/conaffinity bits 1 = world, 2 = body a, 4 = body b).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections import OrderedDict
from dataclasses import dataclass, field

import mujoco
import numpy as np

from poem.errors import UserError
from poem.genotype import Genotype, body_id, named_body
from poem.sim.body import BodyLayout, PhysicsConfig, add_body, new_spec, standing_height
from poem.sim.schedule import Schedule

PREFIXES = ("a/", "b/")
_CONTYPE = (2, 4)
_CONAFFINITY = (1 | 4, 1 | 2)
_COLOURS = ((0.85, 0.35, 0.25, 1.0), (0.25, 0.45, 0.85, 1.0))


@dataclass(frozen=True)
class ArenaConfig:
    """Geometry of the platform and of the start poses (RoboSumo's defaults)."""

    half_size: float = 2.3
    """Half the side of the square platform, metres."""
    height: float = 0.5
    """Height of the platform's top surface above the floor, metres."""
    out_margin: float = 0.2
    """A torso is off the platform when its centre is farther than half_size − out_margin from
    the centre (Chebyshev distance) — RoboSumo's 2.1 for 2.3 — or below the platform's top
    surface."""
    start_distance: float = 2.0
    """Distance between the two torsos at the start, metres."""
    start_position_noise: float = 0.05
    """Std of the Gaussian noise on each torso's start x and y, metres."""
    start_yaw_noise: float = 0.1
    """Std of the Gaussian noise on each body's heading (which starts facing the opponent), rad."""
    start_joint_noise: float = 0.02
    """Half-width of the uniform noise on the hinge angles at the start, rad."""

    def __post_init__(self) -> None:
        if not (self.half_size > 0 and math.isfinite(self.half_size)):
            raise ValueError(f"ArenaConfig.half_size must be > 0, got {self.half_size!r}")
        if not 0 < self.start_distance < 2 * (self.half_size - self.out_margin):
            raise ValueError(
                f"ArenaConfig.start_distance {self.start_distance!r} must be in "
                f"(0, {2 * (self.half_size - self.out_margin)}) to start both bodies in bounds"
            )

    @property
    def limit(self) -> float:
        return self.half_size - self.out_margin

    def corners(self) -> np.ndarray:
        """(4, 3) the platform's corners on its top surface."""
        h = self.half_size
        return np.array(
            [[h, h, self.height], [-h, h, self.height], [-h, -h, self.height], [h, -h, self.height]]
        )


@dataclass(frozen=True)
class ShapingSchedules:
    """One :class:`~poem.sim.schedule.Schedule` per annealable shaping term
    (:data:`SCHEDULED_TERMS`), multiplying its weight as a function of the receiving agent's
    frames (constant 1 by default: no annealing). The draw penalty is
    constant."""

    approach: Schedule = field(default_factory=Schedule)
    velocity_toward: Schedule = field(default_factory=Schedule)
    push_out: Schedule = field(default_factory=Schedule)


@dataclass(frozen=True)
class RewardConfig:
    """Rewards (paper Appendix 6): ±100 for the game, plus shaping terms (each logged apart).

    Every shaping term is per control step and for the agent receiving it. The game never
    changes (+win / −win / 0); the shaping weights are multiplied by their ``schedules`` at the
    agent's frame count when a match starts (:func:`shaping_weights`), so dense rewards can be
    annealed away as in multiagent-competition.
    """

    win: float = 100.0
    """Reward to the winner at the final step (the loser gets −win; a draw 0)."""
    approach: float = 1.0
    """Weight of the decrease of the horizontal torso–torso distance (per metre closed)."""
    velocity_toward: float = 0.0
    """Weight of max(0, own horizontal torso velocity · unit direction to the opponent) · dt,
    RoboSumo's 0.1·max(0, v·direction) reward (m per step; RoboSumo's 0.1 per m/s is
    0.1/control_dt = 4 here)."""
    push_out: float = 0.0
    """Weight of the increase of the opponent's distance from the platform centre (per metre);
    a potential difference, so it sums to the opponent's net displacement towards the edge."""
    reach: float = 0.0
    """Torso–torso distance (m) below which ``approach`` and ``velocity_toward`` pay nothing:
    the approach potential is −max(distance, reach), and the velocity term is 0 within it. At
    the ant's leg contact (≈0.9 m, where the scripted charger pushes from) closing in further
    earns nothing and backing off to it costs nothing; 0 (the default) pays down to contact."""
    draw: float = 0.0
    """Weight of the penalty −1 to both sides at the final step of a drawn match (a time-out or
    both out at once; not a physics blow-up), as RoboSumo's draw reward (−1000 against +2000
    for a win) and multiagent-competition's time-out cost. The outcome and Elo still count a
    draw as a draw: this only makes standing still until the time limit cost something."""
    schedules: ShapingSchedules = field(default_factory=ShapingSchedules)
    """Annealing schedule of each shaping weight, over the receiving agent's frames."""

    def __post_init__(self) -> None:
        for name in ("win", *SHAPING_TERMS):
            v = getattr(self, name)
            if not math.isfinite(v):
                raise ValueError(f"RewardConfig.{name} must be finite, got {v!r}")
        if not (math.isfinite(self.reach) and self.reach >= 0.0):
            raise ValueError(f"RewardConfig.reach must be finite and >= 0, got {self.reach!r}")

    def base_weights(self) -> np.ndarray:
        """(T,) the configured weights of :data:`SHAPING_TERMS`, before schedules."""
        return np.array([getattr(self, t) for t in SHAPING_TERMS], dtype=np.float64)


SHAPING_TERMS = (
    "approach",
    "velocity_toward",
    "push_out",
    "draw",
)
"""The shaping terms, in the order of the last axis of shaping weight arrays."""
SCHEDULED_TERMS = tuple(f.name for f in dataclasses.fields(ShapingSchedules))
"""The shaping terms with a schedule (all but the draw penalty)."""


def shaping_weights(config: RewardConfig, frames: np.ndarray) -> np.ndarray:
    """(…, T) shaping weights for agents with ``frames`` (any shape): weight × schedule (1 for
    a term without one)."""
    frames = np.asarray(frames)
    one = np.ones(frames.shape)
    sched = config.schedules
    w = [
        getattr(config, t) * (getattr(sched, t).value(frames) if t in SCHEDULED_TERMS else one)
        for t in SHAPING_TERMS
    ]
    return np.stack(w, axis=-1)


@dataclass(frozen=True)
class SumoConfig:
    """Everything that defines one sumo game: physics, arena, rules and rewards."""

    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    arena: ArenaConfig = field(default_factory=ArenaConfig)
    rewards: RewardConfig = field(default_factory=RewardConfig)
    max_steps: int = 500
    """Time limit in control steps; reaching it is a draw (truncation)."""
    tip_cos: float = 0.0
    """A body is tipped over when its torso's up axis has a world-z component below this
    (0.0: tilted more than 90°)."""
    velocity_limit: float = 200.0
    """Any |qvel| above this (m/s or rad/s) is treated as a physics blow-up (unstable draw)."""
    body: str = "ant"
    """The game's body: a built-in genotype (``ant``, the paper's; ``bug``, six legs and 12
    hinges) or the path of a genotype JSON file (``poem.genotype.save``). The body-fixed agents
    play in it, the body-improving ones evolve from it within its bounds, and the scripted
    opponents stand in it; its hinges and end effectors set the observation and action sizes."""

    def __post_init__(self) -> None:
        if self.max_steps < 1:
            raise ValueError(f"SumoConfig.max_steps must be >= 1, got {self.max_steps!r}")
        if not -1.0 <= self.tip_cos < 1.0:
            raise ValueError(f"SumoConfig.tip_cos must be in [-1, 1), got {self.tip_cos!r}")
        try:
            self.genotype()  # names an unknown body or a bad genotype file now
        except UserError as exc:
            raise ValueError(f"SumoConfig.body: {exc}") from None

    def genotype(self) -> Genotype:
        """The genotype :attr:`body` names (read once per name or path)."""
        return _named_body(self.body)


@functools.lru_cache(maxsize=16)
def _named_body(spec: str) -> Genotype:
    return named_body(spec)


@dataclass(frozen=True)
class MatchLayout:
    """Addresses in a match model, identical for every model compiled from one topology."""

    torso: tuple[int, int]  # body ids
    free_qpos: tuple[int, int]  # qpos address of each free joint (7 values)
    free_qvel: tuple[int, int]  # dof address of each free joint (6 values)
    hinge_qpos: np.ndarray  # (2, J)
    hinge_qvel: np.ndarray  # (2, J)
    hinge_ids: np.ndarray  # (2, J) joint ids (for xanchor)
    tips: np.ndarray  # (2, E) site ids
    actuators: np.ndarray  # (2, J) actuator ids, in the order of the action vector
    bodies: tuple[BodyLayout, BodyLayout]

    @functools.cached_property
    def kernel_arrays(self) -> tuple[np.ndarray, ...]:
        """(torso, free_qpos, free_qvel, hinge_qpos, hinge_qvel, hinge_ids, tips) as
        C-contiguous int64 arrays, the addresses :mod:`poem.sim._kernels` takes."""
        return tuple(
            np.ascontiguousarray(a, dtype=np.int64)
            for a in (
                self.torso,
                self.free_qpos,
                self.free_qvel,
                self.hinge_qpos,
                self.hinge_qvel,
                self.hinge_ids,
                self.tips,
            )
        )

    @functools.cached_property
    def frame_minimum(self) -> tuple[int, int, int, int, int]:
        """The least (nq, nv, nbody, njnt, nsite) of a model with these addresses: the sizes a
        frame's arrays must have for the rules to read them."""
        return (
            max(max(self.free_qpos) + 7, int(np.max(self.hinge_qpos)) + 1),
            max(max(self.free_qvel) + 6, int(np.max(self.hinge_qvel)) + 1),
            max(self.torso) + 1,
            int(np.max(self.hinge_ids)) + 1,
            int(np.max(self.tips)) + 1,
        )

    @property
    def n_joints(self) -> int:
        return int(self.hinge_qpos.shape[1])

    @property
    def n_tips(self) -> int:
        return int(self.tips.shape[1])


def build_match_spec(
    genotype_a: Genotype, genotype_b: Genotype, config: SumoConfig = SumoConfig()
) -> tuple[mujoco.MjSpec, tuple[BodyLayout, BodyLayout]]:
    spec = new_spec(config.physics)
    ar = config.arena
    phys = config.physics
    fr = [phys.friction, 0.005, 0.0001]
    spec.worldbody.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[8, 8, 0.1],
        friction=fr,
        contype=1,
        conaffinity=6,
        rgba=[0.3, 0.3, 0.3, 1],
    )
    spec.worldbody.add_geom(
        name="platform",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[ar.half_size, ar.half_size, ar.height / 2],
        pos=[0, 0, ar.height / 2],
        friction=fr,
        contype=1,
        conaffinity=6,
        rgba=[0.75, 0.7, 0.6, 1],
    )
    spec.worldbody.add_light(pos=[0, 0, 6], dir=[0, 0, -1])
    spec.worldbody.add_camera(name="overview", pos=[0, -6.5, 5.0], xyaxes=[1, 0, 0, 0, 0.6, 0.8])
    layouts = []
    for i, g in enumerate((genotype_a, genotype_b)):
        layouts.append(
            add_body(
                spec,
                g,
                prefix=PREFIXES[i],
                physics=phys,
                pos=(0.0, 0.0, ar.height + standing_height(g, phys.mirror)),
                contype=_CONTYPE[i],
                conaffinity=_CONAFFINITY[i],
                rgba=_COLOURS[i],
            )
        )
    return spec, (layouts[0], layouts[1])


def match_layout(model: mujoco.MjModel, bodies: tuple[BodyLayout, BodyLayout]) -> MatchLayout:
    torso, fq, fv, hq, hv, hid, tips, acts = [], [], [], [], [], [], [], []
    for i, b in enumerate(bodies):
        p = PREFIXES[i]
        torso.append(model.body(p + b.root).id)
        fj = model.joint(p + b.root)
        fq.append(int(model.jnt_qposadr[fj.id]))
        fv.append(int(model.jnt_dofadr[fj.id]))
        jids = [model.joint(p + j).id for j in b.joints]
        hid.append(jids)
        hq.append([int(model.jnt_qposadr[j]) for j in jids])
        hv.append([int(model.jnt_dofadr[j]) for j in jids])
        tips.append([model.site(p + s).id for s in b.end_effectors])
        acts.append([model.actuator(p + j).id for j in b.joints])
    if len(hq[0]) != len(hq[1]) or len(tips[0]) != len(tips[1]):
        raise ValueError(
            "the two bodies of a match must have the same number of joints and end effectors "
            f"(got {len(hq[0])}/{len(hq[1])} joints, {len(tips[0])}/{len(tips[1])} tips)"
        )
    return MatchLayout(
        (torso[0], torso[1]),
        (fq[0], fq[1]),
        (fv[0], fv[1]),
        np.array(hq),
        np.array(hv),
        np.array(hid),
        np.array(tips),
        np.array(acts),
        bodies,
    )


def build_match(
    genotype_a: Genotype, genotype_b: Genotype, config: SumoConfig = SumoConfig()
) -> tuple[mujoco.MjModel, MatchLayout]:
    """Compile the match model of two bodies on the platform."""
    spec, bodies = build_match_spec(genotype_a, genotype_b, config)
    model = spec.compile()
    return model, match_layout(model, bodies)


@functools.lru_cache(maxsize=4096)
def _body_id(g: Genotype) -> str:
    """``body_id`` memoised (a JSON dump + SHA-256, ~55 µs) for the per-reset cache lookups."""
    return body_id(g)


class ModelCache:
    """Compiled match models keyed by the two body ids (LRU; compiling costs milliseconds)."""

    def __init__(self, config: SumoConfig, maxsize: int = 256):
        self.config = config
        self.maxsize = maxsize
        self._cache: OrderedDict[tuple[str, str], tuple[mujoco.MjModel, MatchLayout]] = (
            OrderedDict()
        )

    def get(self, a: Genotype, b: Genotype) -> tuple[mujoco.MjModel, MatchLayout]:
        key = (_body_id(a), _body_id(b))
        hit = self._cache.get(key)
        if hit is not None:
            self._cache.move_to_end(key)
            return hit
        built = build_match(a, b, self.config)
        self._cache[key] = built
        if len(self._cache) > self.maxsize:
            self._cache.popitem(last=False)
        return built


def default_match(config: SumoConfig = SumoConfig()) -> tuple[mujoco.MjModel, MatchLayout]:
    """The match of two of the game's own bodies (:meth:`SumoConfig.genotype`)."""
    g = config.genotype()
    return build_match(g, g, config)
