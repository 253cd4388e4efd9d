"""Compiled loops of the match rules (numba), one call per batch step for every match.

:mod:`poem.sim.rules` is the interface and the documentation of what is computed; this module
holds the loops behind it. They exist for speed: the rules of N matches are small (a few hundred
floating-point operations per side), so written as numpy expressions over the match axis they
cost one interpreter round trip per expression (≈150 per batch step) and dominated MatchBatch's
time outside the physics (≈550 µs per 64-match step; these kernels take ≈55 µs). Each kernel
here is one call. They replace the numpy expressions of poem 0.3.0 and earlier and, for
finite inputs (the env APIs never pass others: a non-finite state is an UNSTABLE draw and
zeroed first), compute the same numbers: status, observations and every reward term bit for
bit.

Conventions: every kernel loops over matches ``i`` and sides ``s`` (the opponent ``o = 1 − s``)
with the operations in a fixed order and no fast-math, so that a match's numbers do not depend
on N or on its row (SumoEnv's one match and MatchBatch's row agree bit for bit). Rotation
matrices are row-major (MuJoCo's ``xmat``); a vector v is taken into a torso's frame as the row
vector v·R (= Rᵀv). Kernels write into output arrays that the caller allocates.
"""

from __future__ import annotations

import math

import numba
import numpy as np

SHAPING_ORDER = (
    "approach",
    "velocity_toward",
    "push_out",
    "draw",
)
"""The shaping terms in the order :func:`rewards` computes them (``SHAPING_TERMS`` must agree)."""


def _jit(fn):
    """``numba.njit``, cached on disk where numba finds a writable place (``NUMBA_CACHE_DIR``,
    the package's ``__pycache__`` or the user's cache directory), else compiled per process."""
    try:
        return numba.njit(cache=True, nogil=True, error_model="numpy")(fn)
    except RuntimeError:  # "cannot cache function ...: no locator available"
        return numba.njit(nogil=True, error_model="numpy")(fn)


@_jit
def quat_rot(q: np.ndarray, out: np.ndarray) -> None:
    """Row-major rotation matrix of the quaternion q = (w, x, y, z), not necessarily of unit
    norm, into ``out`` (9,): each entry a signed sum of four products divided by |q|² (a zero
    quaternion, a zeroed blown-up state, gives 1e-300 for |q|² and so a zero matrix)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    ww, xx, yy, zz = w * w, x * x, y * y, z * z
    xy, xz, yz, wx, wy, wz = x * y, x * z, y * z, w * x, w * y, w * z
    n2 = max(ww + xx + yy + zz, 1e-300)
    out[0] = (ww + xx - yy - zz) / n2
    out[1] = (xy + xy - wz - wz) / n2
    out[2] = (xz + xz + wy + wy) / n2
    out[3] = (xy + xy + wz + wz) / n2
    out[4] = (ww - xx + yy - zz) / n2
    out[5] = (yz + yz - wx - wx) / n2
    out[6] = (xz + xz - wy - wy) / n2
    out[7] = (yz + yz + wx + wx) / n2
    out[8] = (ww - xx - yy + zz) / n2


@_jit
def torso_pose(qpos: np.ndarray, free_qpos: np.ndarray, pos: np.ndarray, rot: np.ndarray) -> None:
    """Torso positions (N, 2, 3) and rotations (N, 2, 9) from the free joints' qpos."""
    for i in range(qpos.shape[0]):
        for s in range(2):
            a = free_qpos[s]
            for k in range(3):
                pos[i, s, k] = qpos[i, a + k]
            quat_rot(qpos[i, a + 3 : a + 7], rot[i, s])


@_jit
def _to_frame(v0: float, v1: float, v2: float, r: np.ndarray, out: np.ndarray, at: int) -> None:
    """out[at : at + 3] = (v0, v1, v2)·R for the row-major rotation R = r (9,)."""
    out[at] = v0 * r[0] + v1 * r[3] + v2 * r[6]
    out[at + 1] = v0 * r[1] + v1 * r[4] + v2 * r[7]
    out[at + 2] = v0 * r[2] + v1 * r[5] + v2 * r[8]


@_jit
def _centre_distance(x: float, y: float) -> float:
    """Distance from the centre as the square platform's edge counts it (Chebyshev)."""
    return max(abs(x), abs(y))


@_jit
def status(
    qpos: np.ndarray,
    qvel: np.ndarray,
    free_qpos: np.ndarray,
    free_qvel: np.ndarray,
    height: float,
    limit: np.ndarray,
    tip_cos: float,
    out: np.ndarray,
    tipped: np.ndarray,
    xy: np.ndarray,
    vel: np.ndarray,
    up: np.ndarray,
) -> None:
    """The rules' :class:`~poem.sim.rules.Status` of N matches (``limit`` (N,): the distance
    from the centre beyond which a torso is out)."""
    rot = np.empty(9)
    for i in range(qpos.shape[0]):
        for s in range(2):
            a, v = free_qpos[s], free_qvel[s]
            quat_rot(qpos[i, a + 3 : a + 7], rot)
            x, y = qpos[i, a], qpos[i, a + 1]
            xy[i, s, 0], xy[i, s, 1] = x, y
            vel[i, s, 0], vel[i, s, 1] = qvel[i, v], qvel[i, v + 1]
            up[i, s] = rot[8]
            out[i, s] = _centre_distance(x, y) > limit[i] or qpos[i, a + 2] < height
            tipped[i, s] = rot[8] < tip_cos


@_jit
def unstable(qpos: np.ndarray, qvel: np.ndarray, velocity_limit: float, out: np.ndarray) -> None:
    """out[i] |= the state of match i is non-finite or a velocity exceeds the limit."""
    for i in range(qpos.shape[0]):
        bad = False
        for k in range(qpos.shape[1]):
            if not math.isfinite(qpos[i, k]):
                bad = True
        for k in range(qvel.shape[1]):
            if not abs(qvel[i, k]) <= velocity_limit:  # NaN compares False
                bad = True
        if bad:
            out[i] = True


@_jit
def rewards(
    prev_xy: np.ndarray,
    xy: np.ndarray,
    vel: np.ndarray,
    result: np.ndarray,
    penalised_draw: np.ndarray,
    weights: np.ndarray,
    win: float,
    control_dt: float,
    reach: float,
    a_wins: int,
    b_wins: int,
    terms: np.ndarray,
    total: np.ndarray,
) -> None:
    """Reward terms (1 + T, N, 2) — the game, then the shaping terms in the order of
    ``SHAPING_TERMS`` times ``weights`` (N, 2, T) — and their sum (N, 2); see
    :func:`poem.sim.rules.rewards` for each term's definition; ``reach`` is the torso–torso
    distance below which approach and velocity_toward pay nothing (0: none)."""
    for i in range(xy.shape[0]):
        dx, dy = xy[i, 0, 0] - xy[i, 1, 0], xy[i, 0, 1] - xy[i, 1, 1]
        d_now = math.sqrt(dx * dx + dy * dy)
        px, py = prev_xy[i, 0, 0] - prev_xy[i, 1, 0], prev_xy[i, 0, 1] - prev_xy[i, 1, 1]
        d_prev = math.sqrt(px * px + py * py)
        approach = max(d_prev, reach) - max(d_now, reach)
        closing = reach <= 0.0 or d_now > reach
        for s in range(2):
            o = 1 - s
            ux, uy = xy[i, o, 0] - xy[i, s, 0], xy[i, o, 1] - xy[i, s, 1]
            norm = max(math.sqrt(ux * ux + uy * uy), 1e-6)
            toward = 0.0
            if closing:
                toward = max(0.0, vel[i, s, 0] * (ux / norm) + vel[i, s, 1] * (uy / norm))
            push = _centre_distance(xy[i, o, 0], xy[i, o, 1]) - _centre_distance(
                prev_xy[i, o, 0], prev_xy[i, o, 1]
            )
            raw = (
                approach,
                toward * control_dt,
                push,
                -float(penalised_draw[i]),
            )
            game = 0.0
            if result[i] == a_wins:
                game = win if s == 0 else -win
            elif result[i] == b_wins:
                game = -win if s == 0 else win
            terms[0, i, s] = game
            t = game
            for k in range(len(raw)):
                terms[k + 1, i, s] = weights[i, s, k] * raw[k]
                t += terms[k + 1, i, s]
            total[i, s] = t


@_jit
def observe(
    qpos: np.ndarray,
    qvel: np.ndarray,
    qacc: np.ndarray,
    xpos: np.ndarray,
    xmat: np.ndarray,
    xanchor: np.ndarray,
    site_xpos: np.ndarray,
    torso: np.ndarray,
    free_qpos: np.ndarray,
    free_qvel: np.ndarray,
    hinge_qpos: np.ndarray,
    hinge_qvel: np.ndarray,
    hinge_ids: np.ndarray,
    tips: np.ndarray,
    height: float,
    corners: np.ndarray,
    scale: np.ndarray,
    time_left: np.ndarray,
    qacc_scale: float,
    obs: np.ndarray,
) -> None:
    """Observations (N, 2, D) in the order of :func:`poem.sim.rules.observation_layout`.

    ``corners`` (4, 3) are the arena's, scaled in x and y by ``scale`` (N,) (a shrunken
    platform); ``time_left`` (N,). The observer's current torso pose comes from qpos; the body
    points (tips, joint anchors) are expressed in the torso frame MuJoCo computed with them
    (``xpos``/``xmat`` rows ``torso``, the same time; see :class:`poem.sim.rules.Frame`).
    """
    n_j, n_e = hinge_qpos.shape[1], tips.shape[1]
    pos = np.empty((2, 3))
    rot = np.empty((2, 9))
    for i in range(qpos.shape[0]):
        for s in range(2):
            a = free_qpos[s]
            for k in range(3):
                pos[s, k] = qpos[i, a + k]
            quat_rot(qpos[i, a + 3 : a + 7], rot[s])
        for s in range(2):
            o = 1 - s
            r, p = rot[s], pos[s]
            r0, p0 = xmat[i, torso[s]], xpos[i, torso[s]]
            v, vo = free_qvel[s], free_qvel[o]
            out = obs[i, s]
            out[0] = p[2] - height
            out[1], out[2], out[3] = r[6], r[7], r[8]  # the world's up axis, own frame
            _to_frame(qvel[i, v], qvel[i, v + 1], qvel[i, v + 2], r, out, 4)
            out[7], out[8], out[9] = qvel[i, v + 3], qvel[i, v + 4], qvel[i, v + 5]
            at = 10
            for side in (s, o):
                if side == o:  # the opponent's torso, velocity relative to own, its up axis
                    _to_frame(pos[o, 0] - p[0], pos[o, 1] - p[1], pos[o, 2] - p[2], r, out, at)
                    _to_frame(
                        qvel[i, vo] - qvel[i, v],
                        qvel[i, vo + 1] - qvel[i, v + 1],
                        qvel[i, vo + 2] - qvel[i, v + 2],
                        r,
                        out,
                        at + 3,
                    )
                    ro = rot[o]
                    _to_frame(ro[2], ro[5], ro[8], r, out, at + 6)
                    at += 9
                for k in range(n_j):
                    out[at + k] = qpos[i, hinge_qpos[side, k]]
                    out[at + n_j + k] = qvel[i, hinge_qvel[side, k]]
                    acc = qacc[i, hinge_qvel[side, k]] * qacc_scale
                    out[at + 2 * n_j + k] = min(max(acc, -10.0), 10.0)
                at += 3 * n_j
                for k in range(n_e):
                    t = site_xpos[i, tips[side, k]]
                    _to_frame(t[0] - p0[0], t[1] - p0[1], t[2] - p0[2], r0, out, at)
                    at += 3
                for k in range(n_j):
                    t = xanchor[i, hinge_ids[side, k]]
                    _to_frame(t[0] - p0[0], t[1] - p0[1], t[2] - p0[2], r0, out, at)
                    at += 3
                if side == s:  # the platform's corners
                    for c in range(4):
                        _to_frame(
                            corners[c, 0] * scale[i] - p[0],
                            corners[c, 1] * scale[i] - p[1],
                            corners[c, 2] - p[2],
                            r,
                            out,
                            at,
                        )
                        at += 3
            out[at] = time_left[i]
