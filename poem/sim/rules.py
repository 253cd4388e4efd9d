"""The rules of sumo as pure functions of simulator arrays with a leading match axis N.

Both env APIs (:class:`poem.sim.env.SumoEnv`, one ``MjData``; :class:`poem.sim.batch.MatchBatch`,
``mujoco.batch``) call these functions, so they share observations, outcomes and rewards.

Observation (paper §1, Appendix 6.1), egocentric: every vector is expressed in the observing
body's torso frame (R_torsoᵀ·v, positions relative to the own torso). See
:func:`observation_layout` for the named slices; for a body with J hinges and E end effectors
the size is 22 + 6J + 3E (own) + 9 + 6J + 3E (opponent) + 1 (time left) — 152 for the ant
(J = 8, E = 4). (Before poem 0.2 the opponent's joint accelerations were not observed: 144.)
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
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
    """Simulator arrays of N matches after a control step.

    Timing convention (both env APIs step with plain ``mj_step`` substeps and compute no
    forward stage afterwards, which would cost a collision detection per control step): as
    after any ``mj_step``, ``qpos`` and ``qvel`` are the current state, while MuJoCo's derived
    fields describe the state at the start of the last physics substep, one physics timestep
    (``PhysicsConfig.timestep``) old, and ``qacc`` is that substep's acceleration. The rules
    need the torsos exactly, so :meth:`with_exact_torsos` recomputes the torso rows of ``xpos``
    and ``xmat`` (body ids ``layout.torso``) from the free joints' ``qpos`` (a torso's body
    frame is its free joint's frame): torso positions, orientations (the observer's frame, the
    up axes, out/tipped) and all velocities are current; end effectors (``site_xpos``), joint
    positions (``xanchor``), every other body's ``xpos``/``xmat`` and ``qacc`` are one physics
    timestep old. After a reset (a full ``mj_forward``) every field is current.

    ``point_torso_pos``/``point_torso_rot`` keep the torso rows as MuJoCo computed them, at the
    time of ``site_xpos`` and ``xanchor``: the observation expresses those body points in the
    observer's torso frame *of the same time*, so that points fixed to a torso (the hips) have
    fixed egocentric positions (relative to the current pose they wobbled by up to 1.5 cm).
    None: the same as the torso rows of ``xpos``/``xmat``.
    """

    qpos: np.ndarray  # (N, nq)
    qvel: np.ndarray  # (N, nv)
    qacc: np.ndarray  # (N, nv)
    xpos: np.ndarray  # (N, nbody, 3)
    xmat: np.ndarray  # (N, nbody, 9)
    xanchor: np.ndarray  # (N, njnt, 3)
    site_xpos: np.ndarray  # (N, nsite, 3)
    point_torso_pos: np.ndarray | None = None  # (N, 2, 3) torsos at the body points' time
    point_torso_rot: np.ndarray | None = None  # (N, 2, 9)

    def map(self, fn: Callable[[np.ndarray], np.ndarray]) -> Frame:
        """This frame with ``fn`` applied to every array (None fields stay None)."""
        return Frame(*(None if x is None else fn(x) for x in self))

    @staticmethod
    def torso_pose(qpos: np.ndarray, layout: MatchLayout) -> tuple[np.ndarray, np.ndarray]:
        """(positions (N, 2, 3), rotation matrices (N, 2, 9), row-major like ``xmat``) of both
        torsos, straight from the free joints' ``qpos`` (N, nq).

        The closed form of the rotation of a quaternion (w, x, y, z), not necessarily of unit
        norm: every entry is a signed sum of four products q_i·q_j divided by |q|² (agrees with
        MuJoCo's ``xmat`` to rounding), computed elementwise (no BLAS, no reductions), so that
        the result does not depend on N.
        """
        n = qpos.shape[0]
        pos_ids, quat_ids = _torso_qpos_ids(layout)
        q = qpos[:, quat_ids].reshape(-1, 4).T  # (4, 2N), component-major
        qq = (q[:, None, :] * q[None, :, :]).reshape(16, -1)
        t = qq[_QUAT_MAT_PRODUCTS]  # (9, 4, 2N)
        t *= _QUAT_MAT_SIGNS[:, :, None]
        rot = t[:, 0] + t[:, 1]
        rot += t[:, 2]
        rot += t[:, 3]
        rot /= _norm2(qq[0], qq[5], qq[10], qq[15])
        return qpos[:, pos_ids], rot.T.reshape(n, 2, 9)

    @staticmethod
    def torso_up_z(qpos: np.ndarray, layout: MatchLayout) -> np.ndarray:
        """(N, 2) world-z component of both torsos' up axes: ``torso_pose(...)[1][..., 8]``,
        bit for bit, without the other eight entries."""
        n = qpos.shape[0]
        q = qpos[:, _torso_qpos_ids(layout)[1]].reshape(-1, 4).T
        qq = q * q
        up = qq[0] - qq[1]
        up -= qq[2]
        up += qq[3]
        up /= _norm2(qq[0], qq[1], qq[2], qq[3])
        return up.reshape(n, 2)

    def with_exact_torsos(self, layout: MatchLayout) -> Frame:
        """This frame with the torso rows of ``xpos``/``xmat`` from :meth:`torso_pose` (those
        two arrays copied, the others shared); the rows they replace become
        ``point_torso_pos``/``point_torso_rot``."""
        pos, rot = Frame.torso_pose(self.qpos, layout)
        xpos, xmat = self.xpos.copy(), self.xmat.copy()
        torso = list(layout.torso)
        old_pos, old_rot = xpos[:, torso], xmat[:, torso]  # fancy indexing: copies
        xpos[:, torso] = pos
        xmat[:, torso] = rot
        return self._replace(xpos=xpos, xmat=xmat, point_torso_pos=old_pos,
                             point_torso_rot=old_rot)


def _norm2(ww: np.ndarray, xx: np.ndarray, yy: np.ndarray, zz: np.ndarray) -> np.ndarray:
    """|q|² from the squares; a zero quaternion (a zeroed, blown-up frame) gives 1e-300, so
    that its matrix is zero, as a zeroed xmat would be."""
    out = ww + xx
    out += yy
    out += zz
    return np.maximum(out, 1e-300, out=out)


_TORSO_QPOS_IDS: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}


def _torso_qpos_ids(layout: MatchLayout) -> tuple[np.ndarray, np.ndarray]:
    """qpos addresses (2, 3) of the torso positions and (2, 4) of their quaternions."""
    ids = _TORSO_QPOS_IDS.get(layout.free_qpos)
    if ids is None:
        fq = np.asarray(layout.free_qpos)[:, None]
        ids = _TORSO_QPOS_IDS[layout.free_qpos] = (fq + np.arange(3), fq + 3 + np.arange(4))
    return ids


# quaternion (w, x, y, z) → row-major rotation matrix · |q|²: entry k is the sum over i of
# SIGNS[k, i] · q_a·q_b with PRODUCTS[k, i] = 4a + b (the flattened outer product q qᵀ)
_W, _X, _Y, _Z = 0, 1, 2, 3
_QUAT_MAT_TERMS = (
    ((_W, _W, 1), (_X, _X, 1), (_Y, _Y, -1), (_Z, _Z, -1)),  # R00 = w² + x² − y² − z²
    ((_X, _Y, 1), (_Y, _X, 1), (_W, _Z, -1), (_Z, _W, -1)),  # R01 = 2(xy − wz)
    ((_X, _Z, 1), (_Z, _X, 1), (_W, _Y, 1), (_Y, _W, 1)),  # R02 = 2(xz + wy)
    ((_X, _Y, 1), (_Y, _X, 1), (_W, _Z, 1), (_Z, _W, 1)),  # R10 = 2(xy + wz)
    ((_W, _W, 1), (_X, _X, -1), (_Y, _Y, 1), (_Z, _Z, -1)),  # R11 = w² − x² + y² − z²
    ((_Y, _Z, 1), (_Z, _Y, 1), (_W, _X, -1), (_X, _W, -1)),  # R12 = 2(yz − wx)
    ((_X, _Z, 1), (_Z, _X, 1), (_W, _Y, -1), (_Y, _W, -1)),  # R20 = 2(xz − wy)
    ((_Y, _Z, 1), (_Z, _Y, 1), (_W, _X, 1), (_X, _W, 1)),  # R21 = 2(yz + wx)
    ((_W, _W, 1), (_X, _X, -1), (_Y, _Y, -1), (_Z, _Z, 1)),  # R22 = w² − x² − y² + z²
)
_QUAT_MAT_PRODUCTS = np.array([[4 * a + b for a, b, _ in row] for row in _QUAT_MAT_TERMS])
_QUAT_MAT_SIGNS = np.array([[float(s) for _, _, s in row] for row in _QUAT_MAT_TERMS])


class Start(NamedTuple):
    """Start pose of both bodies of one match."""

    xy: np.ndarray  # (2, 2) torso x, y
    yaw: np.ndarray  # (2,) heading, rad
    joints: np.ndarray  # (2, J) hinge angles


def sample_start(rng: np.random.Generator, arena: ArenaConfig, n_joints: int,
                 distance: float | None = None, half_size: float | None = None) -> Start:
    """Opposite each other at a uniformly random angle, facing each other, with small noise.

    ``distance`` overrides ``arena.start_distance`` and ``half_size`` the platform's half size
    (curricula); the distance must leave both torsos on that platform."""
    angle = rng.uniform(0.0, 2 * math.pi)
    limit = arena.limit if half_size is None else half_size - arena.out_margin
    if distance is None:
        distance = arena.start_distance
    if not 0 < distance < 2 * limit:
        raise ValueError(f"sample_start: start distance {distance!r} does not fit a platform "
                         f"of half size {limit + arena.out_margin} (must be in (0, {2 * limit}) "
                         "to start both bodies on it)")
    half = distance / 2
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
        ("opponent/joint_accelerations", n_joints),
        ("opponent/end_effectors", 3 * n_tips), ("opponent/joint_positions", 3 * n_joints),
        ("time_left", 1),
    ]
    out, i = [], 0
    for name, size in parts:
        out.append((name, slice(i, i + size)))
        i += size
    return out


@functools.cache
def observation_size(n_joints: int, n_tips: int) -> int:
    return observation_layout(n_joints, n_tips)[-1][1].stop


@functools.lru_cache(maxsize=16)
def _corners(arena: ArenaConfig) -> np.ndarray:
    c = arena.corners()
    c.setflags(write=False)
    return c


def observe(frame: Frame, layout: MatchLayout, arena: ArenaConfig, steps: np.ndarray,
            max_steps: int, half_size: np.ndarray | None = None) -> np.ndarray:
    """Observations (N, 2, D) of both sides; ``steps`` (N,) control steps taken so far.

    ``half_size`` (N,) is each match's platform half size if a curriculum shrinks it
    (:func:`platform_scale`); the observed corners are then those of that platform.

    Every point (own and opponent end effectors and joints, the platform corners, the opponent's
    torso) and vector (own velocity, velocity relative to the opponent, the opponent's up axis)
    is expressed in the observer's torso frame by batched matmuls (row vectors: v·R = Rᵀv): the
    body points (end effectors, joints; one physics timestep old, see :class:`Frame`) in the
    observer's torso frame of their time, the rest in its current frame.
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
    corners = _corners(arena)
    if half_size is not None:
        corners = corners * platform_scale(arena, half_size)[:, None, None, :]
    corners = np.broadcast_to(corners, (n, 2, 4, 3))
    p0 = p if frame.point_torso_pos is None else frame.point_torso_pos
    r0 = rot if frame.point_torso_rot is None else frame.point_torso_rot.reshape(n, 2, 3, 3)
    body = (np.concatenate([tips, anchors, tips[:, sw], anchors[:, sw]], axis=2)
            - p0[:, :, None, :]) @ r0  # own e tips, j joints, then the opponent's
    rest = np.concatenate([corners - p[:, :, None, :], (p[:, sw] - p)[:, :, None, :],
                           np.stack([lin, lin[:, sw] - lin, rot[:, sw][..., 2]], axis=2)],
                          axis=2) @ rot  # 4 corners, opponent torso, 3 vectors
    pieces = (
        p[:, :, 2] - arena.height, rot[:, :, 2, :], rest[:, :, 5], frame.qvel[:, ix.angular],
        hq, hv, qacc, body[:, :, :e], body[:, :, e : e + j], rest[:, :, :4],
        rest[:, :, 4], rest[:, :, 6], rest[:, :, 7], hq[:, sw], hv[:, sw], qacc[:, sw],
        body[:, :, e + j : 2 * e + j], body[:, :, 2 * e + j :],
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
    up: np.ndarray  # (N, 2) z component of the torso's up axis (1 upright, < 0 upside down)


def platform_scale(arena: ArenaConfig, half_size: np.ndarray) -> np.ndarray:
    """(N, 3) factors taking the arena's corners to those of platforms of ``half_size`` (N,)."""
    r = np.asarray(half_size, dtype=np.float64) / arena.half_size
    return np.stack([r, r, np.ones_like(r)], axis=-1)


def status(frame: Frame, layout: MatchLayout, config: SumoConfig,
           half_size: np.ndarray | None = None) -> Status:
    """Status of both sides; the torso poses come from ``qpos`` (:meth:`Frame.torso_pose`), so
    they are current whatever stage MuJoCo's derived fields are at.

    ``half_size`` (N,): each match's platform half size (a platform-size curriculum); a torso is
    then out when its centre is farther than ``half_size − out_margin`` from the centre. None:
    the arena's."""
    pos = frame.qpos[:, _torso_qpos_ids(layout)[0]]  # (N, 2, 3)
    up_z = Frame.torso_up_z(frame.qpos, layout)
    ar = config.arena
    centre = centre_distance(pos[..., :2], ar)
    limit = ar.limit if half_size is None else (np.asarray(half_size) - ar.out_margin)[:, None]
    out = (centre > limit) | (pos[..., 2] < ar.height)
    vel = np.stack([frame.qvel[:, a : a + 2] for a in layout.free_qvel], axis=1)
    return Status(out, up_z < config.tip_cos, pos[..., :2], vel, up_z)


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
    the config's per match and side, for annealing schedules), per step and receiving side:
      game            +win / −win at the final step of a decided match, 0 for a draw
      approach        Δ(−distance between torsos), metres closed this step (both sides alike)
      velocity_toward max(0, v_own·û_to_opponent)·dt, metres moved towards the opponent (≥ 0)
      push_out        Δ(opponent's distance from the centre), metres (> 0 when it moves out)
      contact         1 while the torsos are within ``contact_distance``, else 0
      upright         the own torso's up-axis z component, in [−1, 1]
      control_cost    −mean(action²), in [−1, 0]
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
    contact = np.repeat((d_now < config.contact_distance)[:, None], 2, axis=1).astype(np.float64)
    ctrl = -np.mean(np.square(actions), axis=-1)
    raw = {"approach": approach, "velocity_toward": toward, "push_out": push,
           "contact": contact, "upright": st.up, "control_cost": ctrl}
    w = weights
    if w is None:
        w = np.broadcast_to(config.base_weights(), (n, 2, len(SHAPING_TERMS)))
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
          weights: np.ndarray | None = None, half_size: np.ndarray | None = None
          ) -> tuple[Status, StepResult]:
    """Apply the rules after a control step: status, outcome, rewards and observations
    (``half_size`` (N,): per-match platform half sizes, see :func:`status`)."""
    st = status(frame, layout, config, half_size)
    res, why = outcome(st, steps, config.max_steps, unstable)
    total, terms = rewards(prev, st, actions, res, config.rewards, config.physics.control_dt,
                           config.arena, weights)
    # a blown-up simulation's arrays are meaningless: zero its rewards and observations
    if unstable.any():
        total[unstable] = 0.0
        for t in terms.values():
            t[unstable] = 0.0
    obs = observe(frame, layout, config.arena, steps, config.max_steps, half_size)
    obs[unstable] = 0.0
    truncated = why == TIMEOUT
    terminated = (res != ONGOING) & ~truncated
    return st, StepResult(obs, total, terminated, truncated, res, why, unstable.copy(), terms)


def frame_unstable(frame: Frame, velocity_limit: float) -> np.ndarray:
    """(N,) True where the state is non-finite or a velocity exceeds ``velocity_limit``."""
    # NaN compares False, so "not (|v| <= limit)" also catches non-finite velocities
    return ~np.isfinite(frame.qpos).all(axis=1) | ~(np.abs(frame.qvel) <= velocity_limit).all(
        axis=1)
