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
from enum import IntEnum
from typing import Any, NamedTuple

import numpy as np

from poem.sim import _kernels
from poem.sim.arena import SHAPING_TERMS, ArenaConfig, MatchLayout, RewardConfig, SumoConfig

if SHAPING_TERMS != _kernels.SHAPING_ORDER:  # the kernel computes the terms in its own order
    raise RuntimeError(
        f"poem.sim: SHAPING_TERMS {SHAPING_TERMS} and the rewards kernel's "
        f"order {_kernels.SHAPING_ORDER} differ; update poem/sim/_kernels.py"
    )


class Outcome(IntEnum):
    """A match's result, per step (ONGOING until it ends); the one outcome vocabulary."""

    ONGOING = 0
    A_WINS = 1
    B_WINS = 2
    DRAW = 3

    @property
    def score(self) -> int:
        """Side a's result as logged and rated: +1 a won, −1 b won, 0 otherwise (a draw)."""
        return {Outcome.A_WINS: 1, Outcome.B_WINS: -1}.get(self, 0)


class Reason(IntEnum):
    """Why a match ended: the loser's torso left the platform / it was tipped over; the time
    limit; both lost at once; the simulation became numerically unstable (a draw)."""

    NONE = 0
    PUSHED_OFF = 1
    TIPPED_OVER = 2
    TIMEOUT = 3
    DOUBLE = 4
    UNSTABLE = 5


# the codes as plain ints, for array code
ONGOING, A_WINS, B_WINS, DRAW = (int(o) for o in Outcome)
NONE, PUSHED_OFF, TIPPED_OVER, TIMEOUT, DOUBLE, UNSTABLE = (int(r) for r in Reason)
OUTCOME_NAMES = {int(o): o.name.lower() for o in Outcome}
REASON_NAMES = {int(r): r.name.lower() for r in Reason}
ENDED_REASONS = tuple(REASON_NAMES[r] for r in Reason if r != Reason.NONE)
"""The reasons a finished match can have, by name."""


def outcome_score(code: int) -> int:
    """:attr:`Outcome.score` of an outcome code."""
    return Outcome(int(code)).score


QACC_SCALE = 0.01
"""Joint accelerations are observed ×0.01 and clipped to ±10 (they are heavy-tailed at contacts)."""


class Frame(NamedTuple):
    """Simulator arrays of N matches after a control step, as MuJoCo left them.

    Timing convention (both env APIs step with plain ``mj_step`` substeps and compute no
    forward stage afterwards, which would cost a collision detection per control step): as
    after any ``mj_step``, ``qpos`` and ``qvel`` are the current state, while MuJoCo's derived
    fields (``xpos``, ``xmat``, ``xanchor``, ``site_xpos``) describe the state at the start of
    the last physics substep, one physics timestep (``PhysicsConfig.timestep``) old, and
    ``qacc`` is that substep's acceleration. After a reset (a full ``mj_forward``) every field
    is current.

    The rules need the torsos exactly, so they take the torsos' positions and orientations
    from the free joints' ``qpos`` (:meth:`torso_pose`; a torso's body frame is its free
    joint's frame): torso poses (the observer's frame, the up axes, out/tipped) and all
    velocities are current; end effectors, joint positions and ``qacc`` are one physics
    timestep old. The observation expresses those body points in the observer's torso frame
    *of the same time* (the torso rows of ``xpos``/``xmat``), so that points fixed to a torso
    (the hips) have fixed egocentric positions (relative to the current pose they wobbled by up
    to 1.5 cm).
    """

    qpos: np.ndarray  # (N, nq)
    qvel: np.ndarray  # (N, nv)
    qacc: np.ndarray  # (N, nv)
    xpos: np.ndarray  # (N, nbody, 3)
    xmat: np.ndarray  # (N, nbody, 9)
    xanchor: np.ndarray  # (N, njnt, 3)
    site_xpos: np.ndarray  # (N, nsite, 3)

    def map(self, fn: Callable[[np.ndarray], np.ndarray]) -> Frame:
        """This frame with ``fn`` applied to every array."""
        return Frame(*(fn(x) for x in self))

    @staticmethod
    def torso_pose(qpos: np.ndarray, layout: MatchLayout) -> tuple[np.ndarray, np.ndarray]:
        """(positions (N, 2, 3), rotation matrices (N, 2, 9), row-major like ``xmat``) of both
        torsos, straight from the free joints' ``qpos`` (N, nq).

        The closed form of the rotation of a quaternion (w, x, y, z), not necessarily of unit
        norm: every entry is a signed sum of four products q_i·q_j divided by |q|² (agrees with
        MuJoCo's ``xmat`` to rounding; a zero quaternion gives a zero matrix), the same
        operations for every match, so that the result does not depend on N.
        """
        n = qpos.shape[0]
        pos, rot = np.empty((n, 2, 3)), np.empty((n, 2, 9))
        _kernels.torso_pose(_f64(qpos), layout.kernel_arrays[1], pos, rot)
        return pos, rot


def _f64(x: np.ndarray) -> np.ndarray:
    """``x`` as a C-contiguous float64 array (the kernels' input type; no copy if it is one)."""
    return np.ascontiguousarray(x, dtype=np.float64)


def _shaped(x: Any, shape: tuple[int, ...], what: str) -> np.ndarray:
    """``x`` broadcast to ``shape`` as a C-contiguous float64 array, or a ValueError naming it."""
    if isinstance(x, np.ndarray) and x.shape == shape:
        return _f64(x)
    try:
        return _f64(np.broadcast_to(np.asarray(x, dtype=np.float64), shape))
    except ValueError:
        raise ValueError(
            f"{what} has shape {np.shape(x)}, expected one that broadcasts to {shape}"
        ) from None


def _check_frame(frame: Frame, layout: MatchLayout, fields: int = 7) -> int:
    """N, after checking that the first ``fields`` arrays of ``frame`` have N rows and hold
    every address of ``layout`` (the kernels do not check bounds)."""
    n = frame.qpos.shape[0]
    lows = layout.frame_minimum
    wants = (
        (lows[0],),
        (lows[1],),
        (lows[1],),
        (lows[2], 3),
        (lows[2], 9),
        (lows[3], 3),
        (lows[4], 3),
    )
    for name, x, want in zip(Frame._fields[:fields], frame, wants, strict=False):
        if (
            x.ndim != 1 + len(want)
            or x.shape[0] != n
            or x.shape[1] < want[0]
            or x.shape[2:] != want[1:]
        ):
            raise ValueError(
                f"frame.{name} has shape {x.shape}: expected ({n}, ≥{want[0]}"
                f"{''.join(f', {k}' for k in want[1:])}) for this match layout"
            )
    return n


class Start(NamedTuple):
    """Start pose of both bodies of one match."""

    xy: np.ndarray  # (2, 2) torso x, y
    yaw: np.ndarray  # (2,) heading, rad
    joints: np.ndarray  # (2, J) hinge angles


def sample_start(
    rng: np.random.Generator,
    arena: ArenaConfig,
    n_joints: int,
    distance: float | None = None,
    half_size: float | None = None,
) -> Start:
    """Opposite each other at a uniformly random angle, facing each other, with small noise.

    ``distance`` overrides ``arena.start_distance`` and ``half_size`` the platform's half size
    (curricula); the distance must leave both torsos on that platform."""
    angle = rng.uniform(0.0, 2 * math.pi)
    limit = arena.limit if half_size is None else half_size - arena.out_margin
    if distance is None:
        distance = arena.start_distance
    if not 0 < distance < 2 * limit:
        raise ValueError(
            f"sample_start: start distance {distance!r} does not fit a platform "
            f"of half size {limit + arena.out_margin} (must be in (0, {2 * limit}) "
            "to start both bodies on it)"
        )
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
        ("own/torso_height", 1),
        ("own/up", 3),
        ("own/linear_velocity", 3),
        ("own/angular_velocity", 3),
        ("own/joint_angles", n_joints),
        ("own/joint_velocities", n_joints),
        ("own/joint_accelerations", n_joints),
        ("own/end_effectors", 3 * n_tips),
        ("own/joint_positions", 3 * n_joints),
        ("own/corners", 12),
        ("opponent/torso_position", 3),
        ("opponent/linear_velocity", 3),
        ("opponent/up", 3),
        ("opponent/joint_angles", n_joints),
        ("opponent/joint_velocities", n_joints),
        ("opponent/joint_accelerations", n_joints),
        ("opponent/end_effectors", 3 * n_tips),
        ("opponent/joint_positions", 3 * n_joints),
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


def observe(
    frame: Frame,
    layout: MatchLayout,
    arena: ArenaConfig,
    steps: np.ndarray,
    max_steps: int,
    half_size: np.ndarray | None = None,
) -> np.ndarray:
    """Observations (N, 2, D) of both sides; ``steps`` (N,) control steps taken so far.

    ``half_size`` (N,) is each match's platform half size if a curriculum shrinks it; the
    observed corners are then those of that platform (the arena's scaled in x and y).

    Every point (own and opponent end effectors and joints, the platform corners, the opponent's
    torso) and vector (own velocity, velocity relative to the opponent, the opponent's up axis)
    is expressed in the observer's torso frame (row vectors: v·R = Rᵀv): the body points (end
    effectors, joints; one physics timestep old, see :class:`Frame`) in the observer's torso
    frame of their time, the rest in its current frame (from ``qpos``).
    """
    n = _check_frame(frame, layout)
    torso, fq, fv, hq, hv, hids, tips = layout.kernel_arrays
    scale = (
        np.ones(n) if half_size is None else _shaped(half_size, (n,), "half_size") / arena.half_size
    )
    time_left = 1.0 - _shaped(steps, (n,), "steps") / max_steps
    out = np.empty((n, 2, observation_size(layout.n_joints, layout.n_tips)), np.float32)
    _kernels.observe(
        _f64(frame.qpos),
        _f64(frame.qvel),
        _f64(frame.qacc),
        _f64(frame.xpos),
        _f64(frame.xmat),
        _f64(frame.xanchor),
        _f64(frame.site_xpos),
        torso,
        fq,
        fv,
        hq,
        hv,
        hids,
        tips,
        float(arena.height),
        _corners(arena),
        scale,
        time_left,
        QACC_SCALE,
        out,
    )
    return out


class Status(NamedTuple):
    """Per-side physical status used by the rules, shape (N, 2) each."""

    out: np.ndarray  # torso left the platform
    tipped: np.ndarray  # torso tilted beyond tip_cos
    xy: np.ndarray  # (N, 2, 2) torso positions
    velocity: np.ndarray  # (N, 2, 2) horizontal torso velocities
    up: np.ndarray  # (N, 2) z component of the torso's up axis (1 upright, < 0 upside down)


def status(
    frame: Frame, layout: MatchLayout, config: SumoConfig, half_size: np.ndarray | None = None
) -> Status:
    """Status of both sides; the torso poses come from ``qpos`` (:meth:`Frame.torso_pose`), so
    they are current whatever stage MuJoCo's derived fields are at.

    ``half_size`` (N,): each match's platform half size (a platform-size curriculum); a torso is
    then out when its centre is farther than ``half_size − out_margin`` from the centre. None:
    the arena's."""
    n = _check_frame(frame, layout, 2)
    ar = config.arena
    limit = (
        np.full(n, float(ar.limit))
        if half_size is None
        else _shaped(half_size, (n,), "half_size") - ar.out_margin
    )
    out, tipped = np.empty((n, 2), bool), np.empty((n, 2), bool)
    xy, vel, up = np.empty((n, 2, 2)), np.empty((n, 2, 2)), np.empty((n, 2))
    fq, fv = layout.kernel_arrays[1:3]
    _kernels.status(
        _f64(frame.qpos),
        _f64(frame.qvel),
        fq,
        fv,
        float(ar.height),
        limit,
        float(config.tip_cos),
        out,
        tipped,
        xy,
        vel,
        up,
    )
    return Status(out, tipped, xy, vel, up)


def outcome(
    st: Status, steps: np.ndarray, max_steps: int, unstable: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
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
    one = a_lost ^ b_lost
    loser_out = np.where(a_lost, st.out[:, 0], st.out[:, 1])
    why[one] = np.where(loser_out[one], PUSHED_OFF, TIPPED_OVER)
    both = a_lost & b_lost
    res[both], why[both] = DRAW, DOUBLE
    timeout = (res == ONGOING) & (steps >= max_steps)
    res[timeout], why[timeout] = DRAW, TIMEOUT
    res[unstable], why[unstable] = DRAW, UNSTABLE
    return res, why


def rewards(
    prev: Status,
    st: Status,
    res: np.ndarray,
    config: RewardConfig,
    control_dt: float,
    weights: np.ndarray | None = None,
    why: np.ndarray | None = None,
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """(total (N, 2), terms name → (N, 2)) for one control step from ``prev`` to ``st``.

    Terms (each already multiplied by its weight; ``weights`` (N, 2, T), or any shape that
    broadcasts to it, optionally overrides the config's per match and side, for annealing
    schedules), per step and receiving side:
      game            +win / −win at the final step of a decided match, 0 for a draw
      approach        Δ(−max(distance between torsos, reach)), metres closed this step down
                      to ``config.reach`` (both sides alike)
      velocity_toward max(0, v_own·û_to_opponent)·dt, metres moved towards the opponent (≥ 0),
                      0 where the torsos are within ``config.reach``
      push_out        Δ(opponent's distance from the centre), metres (> 0 when it moves out)
      draw            −1 at the final step of a draw by time-out or double loss (``why``, the
                      reasons, tells them from an UNSTABLE draw; None: every draw), else 0
    """
    n = st.xy.shape[0]
    w = _shaped(
        config.base_weights() if weights is None else weights, (n, 2, len(SHAPING_TERMS)), "weights"
    )
    outcomes = np.ascontiguousarray(np.broadcast_to(res, (n,)), dtype=np.int8)
    penalised = outcomes == DRAW
    if why is not None:
        penalised &= np.broadcast_to(why, (n,)) != UNSTABLE
    penalised = penalised.astype(np.int8)
    terms = np.zeros((1 + len(SHAPING_TERMS), n, 2))
    total = np.zeros((n, 2))
    _kernels.rewards(
        _shaped(prev.xy, (n, 2, 2), "prev.xy"),
        _shaped(st.xy, (n, 2, 2), "xy"),
        _shaped(st.velocity, (n, 2, 2), "velocity"),
        outcomes,
        penalised,
        w,
        float(config.win),
        float(control_dt),
        float(config.reach),
        A_WINS,
        B_WINS,
        terms,
        total,
    )
    return total, dict(zip(("game", *SHAPING_TERMS), terms, strict=True))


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


def judge(
    prev: Status,
    frame: Frame,
    layout: MatchLayout,
    config: SumoConfig,
    steps: np.ndarray,
    unstable: np.ndarray,
    weights: np.ndarray | None = None,
    half_size: np.ndarray | None = None,
) -> tuple[Status, StepResult]:
    """Apply the rules after a control step: status, outcome, rewards and observations
    (``half_size`` (N,): per-match platform half sizes, see :func:`status`)."""
    frame = frame.map(_f64)  # once for status and observations (MatchBatch's qpos/qvel are views)
    st = status(frame, layout, config, half_size)
    res, why = outcome(st, steps, config.max_steps, unstable)
    total, terms = rewards(
        prev,
        st,
        res,
        config.rewards,
        config.physics.control_dt,
        weights,
        why,
    )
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
    out = np.zeros(frame.qpos.shape[0], dtype=bool)
    _kernels.unstable(_f64(frame.qpos), _f64(frame.qvel), float(velocity_limit), out)
    return out
