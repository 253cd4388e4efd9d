"""Scripted, learner-free sumo opponents for evaluation and warm-up (issue 8).

Three kinds, all vectorised over M matches and driven only by the scripted side's own
egocentric observation (:func:`poem.sim.rules.observe`) and the control-step counter:

``standing``
    The zero action: motors off, the ant stands on its passive legs (joint damping/armature).
``random``
    Uniformly random actions in [−1, 1] scaled by ``strength``, drawn i.i.d. every control step
    from the caller's ``rng`` (RoboSumo's random baseline). It is **memoryless**: the object keeps
    no per-match state (it is shared by many matches and pickled to workers), so actions are not
    held across steps; deterministic given the state of ``rng``.
``charger``
    Walks straight at the opponent with a diagonal-pair trot: open loop in phase (a clock from
    ``steps``), closed loop in direction (the opponent's torso position in the own torso frame,
    ``opponent/torso_position`` of :func:`poem.sim.rules.observation_layout`). See
    :class:`ScriptedOpponent` for the gait and how its parameters were found.

``strength`` in [0, 1] scales the opponent for curricula: the amplitude of the random actions,
the charger's gait amplitudes and actions (see :class:`ScriptedOpponent`); 0 is ``standing`` for
every kind.

    opp = make_opponent("charger")
    act_b = opp.act(obs[:, 1], batch.steps, rng)          # (M, 8) in [-1, 1]

Ant-specific: ``charger`` needs the ant's topology (8 hinges in the actuator order of
:mod:`poem.sim.body`: front_hip, front_hip.knee, front_hip_m, front_hip_m.knee, rear_hip,
rear_hip.knee, rear_hip_m, rear_hip_m.knee; every hip turns the leg counter-clockwise about the
torso's +z for a positive action, every knee pushes its foot down for a positive action). Evolved
ants keep that topology (only sizes and angles change within ±10 %), so it drives them too.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

from poem.sim.rules import observation_layout, observation_size

SCRIPTED = ("standing", "random", "charger")

N_JOINTS, N_TIPS = 8, 4
"""The ant's hinges and end effectors (the topology the charger's gait is written for)."""

_SLICES = dict(observation_layout(N_JOINTS, N_TIPS))
_OPPONENT = _SLICES["opponent/torso_position"]
_ANGLES = _SLICES["own/joint_angles"]
_VELOCITIES = _SLICES["own/joint_velocities"]
_OBS_SIZE = observation_size(N_JOINTS, N_TIPS)

_HIPS = np.array([0, 2, 4, 6])
_KNEES = _HIPS + 1
_LEG_AZIMUTH = np.array([3, -3, 1, -1]) * math.pi / 4
"""Azimuth of each leg in the torso frame (front_hip, front_hip_m, rear_hip, rear_hip_m)."""
_TANGENT = np.stack([-np.sin(_LEG_AZIMUTH), np.cos(_LEG_AZIMUTH)], axis=1)
"""(4, 2) the direction a foot moves (torso frame) when its hip turns positively (CCW)."""
_PAIR_PHASE = np.array([0.0, math.pi, math.pi, 0.0])
"""Diagonal pairs of the trot: front_hip with rear_hip_m, front_hip_m with rear_hip."""


@dataclass(frozen=True)
class ScriptedOpponent:
    """A scripted opponent; picklable, stateless, vectorised over matches (see module docstring).

    The charger's gait. With the leg clock φ_l = 2π·frequency·t + pair phase (the two diagonal
    pairs half a cycle apart) and the desired travel direction û (unit vector to the opponent's
    torso, torso frame), each leg l with tangential direction t̂_l tracks the joint targets

        hip_l  = hip_amplitude · (û·t̂_l) · cos φ_l         (the foot sweeps back along −û in stance)
        knee_l =  knee_amplitude · sin φ_l + knee_offset    (foot pressed down in stance, lifted in
                                                            swing)

    with a PD law on the observed own joint angles q and velocities q̇ (rad, rad/s):
    action = clip(kp·(target − q) − kd·q̇, −1, 1). Tracking joint targets, rather than sending
    open-loop oscillating torques, keeps the ant upright: its gear is 150 N·m per unit action on
    a ~1.5 kg body, and an earlier measurement found open-loop trots of amplitude ≥ 0.4 throw it
    over within 1–2 s while 0.2 barely moves it. ``strength``
    s multiplies both the joint targets' amplitudes (``hip_amplitude``, ``knee_amplitude``,
    ``knee_offset``) and the action: scaling the action alone hardly weakens a saturating PD
    loop (measured: 100 % wins at s = 0.25), scaling both gives a graded curriculum.

    How the defaults were found: a random search (192 gaits, frequency 0.5–4 Hz, hip amplitude
    0.05–0.6, knee amplitude 0–0.35, knee offset −0.2–0.3, kp 0.5–5, kd 0–0.3; 4 seeds each,
    full 500-step matches) in :class:`poem.sim.batch.MatchBatch`, body-fixed ant
    (``ant_genotype()``) on both sides, the charger against a standing opponent from the default
    start (2.0 m apart, random headings), scored by win rate + distance closed in 4 s − 2·tip
    rate; a local search (±20 % log-normal around the two best, 16 seeds) and rounding; the
    rounded gait confirmed on 64 fresh seeds. Measured (64 matches against ``standing``, square
    arena): wins 97–100 % (by pushing off, median ≈ 290 control steps ≈ 7 s), never tipped;
    torso distance 2.0 → 1.67 (1 s) → 1.32 (2 s) → 0.91 m (4 s, in contact); within 1.0 m after
    a median ≈ 120 and at most ≈ 240 control steps. By strength: s = 0.75 wins ≈ 97 %, 0.5 ≈ 75 %,
    0.25 none. With uniformly sampled evolved bodies (±10 %) as the charger: ≈ 56 % wins.
    """

    kind: str
    strength: float = 1.0
    frequency: float = 1.0
    """Gait frequency, Hz."""
    hip_amplitude: float = 0.5
    """Peak hip-yaw target for a leg whose tangent is aligned with the travel direction, rad
    (the hips' range is ±0.52)."""
    knee_amplitude: float = 0.05
    """Knee oscillation amplitude, rad (the search preferred a small lift: a shuffling trot)."""
    knee_offset: float = 0.15
    """Mean knee target, rad (positive presses the feet down, raising the torso)."""
    kp: float = 3.0
    """Proportional gain, action units per rad of joint-angle error."""
    kd: float = 0.2
    """Derivative gain, action units per rad/s of joint velocity."""
    control_dt: float = 0.025
    """Seconds per control step (``PhysicsConfig.control_dt``) for the gait's clock."""
    n_joints: int = N_JOINTS
    """Hinges of the body it drives (the ant's 8; ``standing`` and ``random`` drive any body,
    the charger's gait only the ant's topology)."""

    def __post_init__(self) -> None:
        if self.kind not in SCRIPTED:
            raise ValueError(
                f"unknown scripted opponent kind {self.kind!r}; expected one of {SCRIPTED}"
            )
        ok = isinstance(self.strength, numbers.Real) and not isinstance(self.strength, bool)
        if not (ok and 0.0 <= self.strength <= 1.0):
            raise ValueError(
                f"scripted opponent strength must be a number in [0, 1], got {self.strength!r}"
            )
        object.__setattr__(self, "strength", float(self.strength))
        if not self.n_joints >= 1:
            raise ValueError(f"ScriptedOpponent.n_joints must be >= 1, got {self.n_joints!r}")
        if self.kind not in kinds_for(self.n_joints):
            raise ValueError(
                f"the scripted {self.kind} drives the ant's {N_JOINTS} hinges only, not a body "
                f"with {self.n_joints}"
            )
        for name in ("frequency", "control_dt"):
            if not getattr(self, name) > 0:
                raise ValueError(
                    f"ScriptedOpponent.{name} must be > 0, got {getattr(self, name)!r}"
                )

    def act(self, obs: np.ndarray, steps: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Actions (M, 8) in [−1, 1] for observations ``obs`` (M, D) of the scripted side.

        ``steps`` (M,) are the control steps since each match's start; ``rng`` is used only by
        ``random``.
        """
        obs = np.asarray(obs)
        if obs.ndim != 2:
            raise ValueError(f"act: obs must be (M, D), got shape {obs.shape}")
        m = obs.shape[0]
        if self.kind == "standing" or self.strength == 0.0:
            return np.zeros((m, self.n_joints))
        if self.kind == "random":
            return self.strength * rng.uniform(-1.0, 1.0, size=(m, self.n_joints))
        if obs.shape[1] != _OBS_SIZE:
            raise ValueError(
                f"act: the charger needs the ant's {_OBS_SIZE}-dim observation, got {obs.shape[1]}"
            )
        s = self.strength
        a = charger_actions(
            obs,
            np.asarray(steps),
            self.control_dt,
            self.frequency,
            s * self.hip_amplitude,
            s * self.knee_amplitude,
            s * self.knee_offset,
            self.kp,
            self.kd,
        )
        return s * a


def charger_actions(
    obs: np.ndarray,
    steps: np.ndarray,
    control_dt: float,
    frequency: float | np.ndarray,
    hip_amplitude: float | np.ndarray,
    knee_amplitude: float | np.ndarray,
    knee_offset: float | np.ndarray,
    kp: float | np.ndarray,
    kd: float | np.ndarray,
) -> np.ndarray:
    """The charger's actions (M, 8) before ``strength``; gait parameters scalars or (M,) arrays.

    (Arrays let one batch of matches evaluate many gaits at once, as in the parameter search.)
    """
    m = obs.shape[0]

    def col(x: float | np.ndarray) -> np.ndarray:
        return np.broadcast_to(np.asarray(x, dtype=np.float64), (m,))[:, None]

    opp = obs[:, _OPPONENT][:, :2].astype(np.float64)
    u = opp / np.maximum(np.linalg.norm(opp, axis=1, keepdims=True), 1e-6)
    along = u @ _TANGENT.T  # (M, 4): û·t̂_l
    t = np.asarray(steps, dtype=np.float64)[:, None] * control_dt
    phase = 2 * math.pi * col(frequency) * t + _PAIR_PHASE
    target = np.empty((m, N_JOINTS))
    target[:, _HIPS] = col(hip_amplitude) * along * np.cos(phase)
    target[:, _KNEES] = col(knee_amplitude) * np.sin(phase) + col(knee_offset)
    q = obs[:, _ANGLES].astype(np.float64)
    qd = obs[:, _VELOCITIES].astype(np.float64)
    return np.clip(col(kp) * (target - q) - col(kd) * qd, -1.0, 1.0)


def kinds_for(n_joints: int) -> tuple[str, ...]:
    """The scripted kinds that can drive a body of ``n_joints`` hinges: all of :data:`SCRIPTED`
    for the ant's topology, ``standing`` and ``random`` for any other."""
    return SCRIPTED if n_joints == N_JOINTS else ("standing", "random")


def make_opponent(
    kind: str,
    strength: float = 1.0,
    *,
    control_dt: float | None = None,
    n_joints: int = N_JOINTS,
) -> ScriptedOpponent:
    """The scripted opponent ``kind`` (one of :data:`SCRIPTED`) at ``strength`` in [0, 1] for a
    body of ``n_joints`` hinges; ``control_dt`` (s per control step, the game's
    ``PhysicsConfig.control_dt``) sets the charger's gait clock (default: the default physics'
    0.025 s)."""
    clock = {} if control_dt is None else {"control_dt": float(control_dt)}
    return ScriptedOpponent(kind, strength, n_joints=int(n_joints), **clock)
