"""The rules of sumo as pure functions of simulator arrays with a leading match axis N.

Both env APIs (:class:`poem.sim.env.SumoEnv`, one ``MjData``; :class:`poem.sim.batch.MatchBatch`,
``mujoco.batch``) call these functions, so they share observations, outcomes and rewards.

Observation (paper §1, Appendix 6.1), egocentric: every vector is expressed in the observing
body's torso frame (R_torsoᵀ·v, positions relative to the own torso). See
:func:`observation_layout` for the named slices; for a body with J hinges and E end effectors
the size is 22 + 6J + 3E (own) + 9 + 5J + 3E (opponent) + 1 (time left) — 144 for the ant
(J = 8, E = 4).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from poem.sim.arena import SHAPING_TERMS, ArenaConfig, MatchLayout, RewardConfig, SumoConfig

# Outcome codes of a match (per step; ONGOING until it ends).
ONGOING, A_WINS, B_WINS, DRAW = 0, 1, 2, 3
OUTCOME_NAMES = {ONGOING: "ongoing", A_WINS: "a_wins", B_WINS: "b_wins", DRAW: "draw"}
# Why it ended.
NONE, PUSHED_OFF, TIPPED_OVER, TIMEOUT, DOUBLE, UNSTABLE = 0, 1, 2, 3, 4, 5
REASON_NAMES = {NONE: "none", PUSHED_OFF: "pushed_off", TIPPED_OVER: "tipped_over",
                TIMEOUT: "timeout", DOUBLE: "double", UNSTABLE: "unstable"}

QACC_SCALE = 0.01
"""Joint accelerations are observed ×0.01 and clipped to ±10 (they are heavy-tailed at contacts)."""


class Frame(NamedTuple):
    """Simulator arrays of N matches after a control step (derived fields current)."""

    qpos: np.ndarray  # (N, nq)
    qvel: np.ndarray  # (N, nv)
    qacc: np.ndarray  # (N, nv)
    xpos: np.ndarray  # (N, nbody, 3)
    xmat: np.ndarray  # (N, nbody, 9)
    xanchor: np.ndarray  # (N, njnt, 3)
    site_xpos: np.ndarray  # (N, nsite, 3)


class Start(NamedTuple):
    """Start pose of both bodies of one match."""

    xy: np.ndarray  # (2, 2) torso x, y
    yaw: np.ndarray  # (2,) heading, rad
    joints: np.ndarray  # (2, J) hinge angles


def sample_start(rng: np.random.Generator, arena: ArenaConfig, n_joints: int) -> Start:
    """Opposite each other at a uniformly random angle, facing each other, with small noise."""
    angle = rng.uniform(0.0, 2 * math.pi)
    half = arena.start_distance / 2
    direction = np.array([math.cos(angle), math.sin(angle)])
    xy = np.stack([-half * direction, half * direction])
    xy = xy + rng.normal(0.0, arena.start_position_noise, size=(2, 2))
    yaw = np.array([angle, angle + math.pi]) + rng.normal(0.0, arena.start_yaw_noise, size=2)
    joints = rng.uniform(-arena.start_joint_noise, arena.start_joint_noise, size=(2, n_joints))
    return Start(xy, yaw, joints)


def start_qpos(qpos0: np.ndarray, layout: MatchLayout, start: Start) -> np.ndarray:
    """The qpos vector of a match model at ``start`` (heights from the model's defaults)."""
    q = qpos0.copy()
    for s in range(2):
        a = layout.free_qpos[s]
        q[a : a + 2] = start.xy[s]
        half = start.yaw[s] / 2
        q[a + 3 : a + 7] = [math.cos(half), 0.0, 0.0, math.sin(half)]
        q[layout.hinge_qpos[s]] = start.joints[s]
    return q


def observation_layout(n_joints: int, n_tips: int) -> list[tuple[str, slice]]:
    """Named slices of the observation vector (fixed order)."""
    parts = [
        ("own/torso_height", 1), ("own/up", 3), ("own/linear_velocity", 3),
        ("own/angular_velocity", 3), ("own/joint_angles", n_joints),
        ("own/joint_velocities", n_joints), ("own/joint_accelerations", n_joints),
        ("own/end_effectors", 3 * n_tips), ("own/joint_positions", 3 * n_joints),
        ("own/corners", 12),
        ("opponent/torso_position", 3), ("opponent/linear_velocity", 3), ("opponent/up", 3),
        ("opponent/joint_angles", n_joints), ("opponent/joint_velocities", n_joints),
        ("opponent/end_effectors", 3 * n_tips), ("opponent/joint_positions", 3 * n_joints),
        ("time_left", 1),
    ]
    out, i = [], 0
    for name, size in parts:
        out.append((name, slice(i, i + size)))
        i += size
    return out


def observation_size(n_joints: int, n_tips: int) -> int:
    return observation_layout(n_joints, n_tips)[-1][1].stop


def observe(frame: Frame, layout: MatchLayout, arena: ArenaConfig, steps: np.ndarray,
            max_steps: int) -> np.ndarray:
    """Observations (N, 2, D) of both sides; ``steps`` (N,) control steps taken so far.

    Every point (own and opponent end effectors and joints, the platform corners, the opponent's
    torso) and vector (own velocity, velocity relative to the opponent, the opponent's up axis)
    is expressed in the observer's torso frame by one batched matmul (row vectors: v·R = Rᵀv).
    """
    n = frame.qpos.shape[0]
    ix = layout.indices
    j, e = layout.n_joints, layout.n_tips
    sw = [1, 0]  # the opponent of each side
    rot = frame.xmat[:, ix.torso].reshape(n, 2, 3, 3)
    p = frame.xpos[:, ix.torso]
    lin = frame.qvel[:, ix.linear]
    tips = frame.site_xpos[:, layout.tips]
    anchors = frame.xanchor[:, layout.hinge_ids]
    hq = frame.qpos[:, layout.hinge_qpos]
    hv = frame.qvel[:, layout.hinge_qvel]
    qacc = np.clip(frame.qacc[:, layout.hinge_qvel] * QACC_SCALE, -10.0, 10.0)
    corners = np.broadcast_to(arena.corners(), (n, 2, 4, 3))
    pts = np.concatenate([tips, anchors, corners, p[:, sw, None], tips[:, sw], anchors[:, sw]],
                         axis=2) - p[:, :, None, :]
    vecs = np.stack([lin, lin[:, sw] - lin, rot[:, sw][..., 2]], axis=2)
    local = np.concatenate([pts, vecs], axis=2) @ rot
    k = pts.shape[2]
    loc, lv = local[:, :, :k], local[:, :, k:]
    pieces = (
        p[:, :, 2] - arena.height, rot[:, :, 2, :], lv[:, :, 0], frame.qvel[:, ix.angular],
        hq, hv, qacc, loc[:, :, :e], loc[:, :, e : e + j], loc[:, :, e + j : e + j + 4],
        loc[:, :, e + j + 4], lv[:, :, 1], lv[:, :, 2], hq[:, sw], hv[:, sw],
        loc[:, :, e + j + 5 : 2 * e + j + 5], loc[:, :, 2 * e + j + 5 :],
        np.broadcast_to((1.0 - steps / max_steps)[:, None], (n, 2)),
    )
    out = np.empty((n, 2, observation_size(j, e)), np.float32)
    i = 0
    for x in pieces:
        x = x.reshape(n, 2, -1)
        out[:, :, i : i + x.shape[2]] = x
        i += x.shape[2]
    return out


class Status(NamedTuple):
    """Per-side physical status used by the rules, shape (N, 2) each."""

    out: np.ndarray  # torso left the platform
    tipped: np.ndarray  # torso tilted beyond tip_cos
    xy: np.ndarray  # (N, 2, 2) torso positions
    velocity: np.ndarray  # (N, 2, 2) horizontal torso velocities


def status(frame: Frame, layout: MatchLayout, config: SumoConfig) -> Status:
    n = frame.qpos.shape[0]
    torso = np.array(layout.torso)
    pos = frame.xpos[:, torso]  # (N, 2, 3)
    up_z = frame.xmat[:, torso].reshape(n, 2, 3, 3)[:, :, 2, 2]
    ar = config.arena
    centre = centre_distance(pos[..., :2], ar)
    out = (centre > ar.limit) | (pos[..., 2] < ar.height)
    vel = np.stack([frame.qvel[:, a : a + 2] for a in layout.free_qvel], axis=1)
    return Status(out, up_z < config.tip_cos, pos[..., :2], vel)


def centre_distance(xy: np.ndarray, arena: ArenaConfig) -> np.ndarray:
    """Distance from the platform centre in the arena's metric (Chebyshev for the square)."""
    if arena.shape == "square":
        return np.max(np.abs(xy), axis=-1)
    return np.linalg.norm(xy, axis=-1)


def outcome(st: Status, steps: np.ndarray, max_steps: int,
            unstable: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(outcome (N,), reason (N,)) after a step; ``steps`` counts the step just taken.

    A side loses when its torso is off the platform (PUSHED_OFF) or tipped over (TIPPED_OVER;
    leaving the platform takes precedence when both happen to one side). Both sides losing in
    the same step is a DRAW (DOUBLE); the time limit is a DRAW (TIMEOUT); a physics blow-up is a
    DRAW (UNSTABLE) whatever else happened.
    """
    lost = st.out | st.tipped  # (N, 2)
    res = np.full(lost.shape[0], ONGOING, dtype=np.int8)
    why = np.full(lost.shape[0], NONE, dtype=np.int8)
    a_lost, b_lost = lost[:, 0], lost[:, 1]
    res[a_lost & ~b_lost] = B_WINS
    res[b_lost & ~a_lost] = A_WINS
    one = (a_lost ^ b_lost)
    loser_out = np.where(a_lost, st.out[:, 0], st.out[:, 1])
    why[one] = np.where(loser_out[one], PUSHED_OFF, TIPPED_OVER)
    both = a_lost & b_lost
    res[both], why[both] = DRAW, DOUBLE
    timeout = (res == ONGOING) & (steps >= max_steps)
    res[timeout], why[timeout] = DRAW, TIMEOUT
    res[unstable], why[unstable] = DRAW, UNSTABLE
    return res, why


def rewards(prev: Status, st: Status, actions: np.ndarray, res: np.ndarray,
            config: RewardConfig, control_dt: float, arena: ArenaConfig,
            weights: np.ndarray | None = None) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """(total (N, 2), terms name → (N, 2)) for one control step from ``prev`` to ``st``.

    Terms (each already multiplied by its weight; ``weights`` (N, 2, T) optionally overrides
    the config's per match and side, for annealing schedules):
      game            +win / −win at the final step of a decided match, 0 for a draw
      approach        Δ(−distance between torsos), metres closed this step
      velocity_toward max(0, v_own·û_to_opponent)·dt, metres moved towards the opponent
      push_out        Δ(opponent's distance from the centre), metres
      control_cost    −mean(action²)
    """
    n = st.xy.shape[0]
    d_prev = np.linalg.norm(prev.xy[:, 0] - prev.xy[:, 1], axis=-1)
    d_now = np.linalg.norm(st.xy[:, 0] - st.xy[:, 1], axis=-1)
    approach = np.repeat((d_prev - d_now)[:, None], 2, axis=1)
    to_opp = st.xy[:, ::-1] - st.xy  # (N, 2, 2) own → opponent
    unit = to_opp / np.maximum(np.linalg.norm(to_opp, axis=-1, keepdims=True), 1e-6)
    toward = np.maximum(0.0, np.sum(st.velocity * unit, axis=-1)) * control_dt
    c_prev = centre_distance(prev.xy, arena)
    c_now = centre_distance(st.xy, arena)
    push = (c_now - c_prev)[:, ::-1]  # the opponent's
    ctrl = -np.mean(np.square(actions), axis=-1)
    raw = {"approach": approach, "velocity_toward": toward, "push_out": push,
           "control_cost": ctrl}
    w = weights
    if w is None:
        w = np.broadcast_to(np.array([getattr(config, t) for t in SHAPING_TERMS]), (n, 2, 4))
    terms = {t: w[..., i] * raw[t] for i, t in enumerate(SHAPING_TERMS)}
    game = np.zeros((n, 2))
    game[res == A_WINS] = [config.win, -config.win]
    game[res == B_WINS] = [-config.win, config.win]
    terms = {"game": game, **terms}
    total = sum(terms.values())
    return np.asarray(total), terms


class StepResult(NamedTuple):
    """What one control step of N matches returns (arrays with a leading match axis)."""

    obs: np.ndarray  # (N, 2, D) float32, the observation after the step (terminal if done)
    reward: np.ndarray  # (N, 2)
    terminated: np.ndarray  # (N,) bool: decided or double loss or unstable
    truncated: np.ndarray  # (N,) bool: time limit
    outcome: np.ndarray  # (N,) int8 outcome codes
    reason: np.ndarray  # (N,) int8 reason codes
    unstable: np.ndarray  # (N,) bool physics blow-up
    terms: dict[str, np.ndarray]  # reward terms, each (N, 2)


def judge(prev: Status, frame: Frame, layout: MatchLayout, config: SumoConfig,
          steps: np.ndarray, actions: np.ndarray, unstable: np.ndarray,
          weights: np.ndarray | None = None) -> tuple[Status, StepResult]:
    """Apply the rules after a control step: status, outcome, rewards and observations."""
    st = status(frame, layout, config)
    res, why = outcome(st, steps, config.max_steps, unstable)
    total, terms = rewards(prev, st, actions, res, config.rewards, config.physics.control_dt,
                           config.arena, weights)
    # a blown-up simulation's arrays are meaningless: zero its rewards and observations
    if unstable.any():
        total[unstable] = 0.0
        for t in terms.values():
            t[unstable] = 0.0
    obs = observe(frame, layout, config.arena, steps, config.max_steps)
    obs[unstable] = 0.0
    truncated = why == TIMEOUT
    terminated = (res != ONGOING) & ~truncated
    return st, StepResult(obs, total, terminated, truncated, res, why, unstable.copy(), terms)


def frame_unstable(frame: Frame, velocity_limit: float) -> np.ndarray:
    """(N,) True where the state is non-finite or a velocity exceeds ``velocity_limit``."""
    # NaN compares False, so "not (|v| <= limit)" also catches non-finite velocities
    return ~np.isfinite(frame.qpos).all(axis=1) | ~(np.abs(frame.qvel) <= velocity_limit).all(
        axis=1)
