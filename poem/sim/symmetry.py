"""Symmetries of a sumo match: signed permutations of one side's observation and action.

A symmetry of the observer's body (a rotation of its torso frame by a multiple of 90° about
its vertical axis, or a reflection across a vertical plane, composed with the relabelling of
legs that it implies) maps a state of the match onto another valid state whose egocentric
observation is a signed permutation of the first, and whose dynamics under the equally
permuted action are the same motion. Replayed sequences transformed by one are therefore
sequences the match could have produced (under the transformed behaviour policy, whose
density at the transformed action equals the stored one, so Retrace's ratios stay exact):
data augmentation that costs no simulation (``LearnerConfig.symmetry``).

Conventions. An element is a 3×3 signed permutation ``B`` acting on torso-frame coordinates,
``c' = B·c``: ``Rz(k·90°)`` or ``Rz(k·90°)·diag(1, −1, 1)``. Under it

* the observer's polar vectors (up axis, velocities, every observed point) become ``B·c`` and
  its angular velocity (a pseudovector) ``det(B)·B·c``;
* its hinge ``k`` becomes hinge ``σ(k)``, the one whose rest anchor is ``B`` times ``k``'s, with
  sign ``+1`` if its axis is ``det(B)·B`` times ``k``'s axis and ``−1`` if it is the opposite;
  tips are relabelled the same way (found from the rest geometry of the compiled body, so a
  body that lacks the symmetry, e.g. an evolved ant whose front and rear legs differ under a
  rotation, is refused rather than approximated);
* a rotation leaves the world and the opponent as they are; a reflection also reflects the
  world across the platform's x–z plane (which swaps the platform's corners) and relabels the
  opponent by its own mirror image (exact for every genotype body: its reflected edges are
  mirror images by construction, :mod:`poem.sim.body`).

The torso height and the time left are invariant, and so are the rewards and the outcome.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import mujoco
import numpy as np

from poem.genotype import Genotype
from poem.learner.config import SYMMETRY_GROUPS
from poem.sim.arena import MatchLayout, SumoConfig, build_match
from poem.sim.rules import observation_layout

GROUPS = SYMMETRY_GROUPS
"""The symmetry groups a run can augment its replay with (``LearnerConfig.symmetry``)."""

_TOL = 1e-6
_MIRROR = np.diag([1.0, -1.0, 1.0])


def _rz(quarter_turns: int) -> np.ndarray:
    c, s = (
        round(math.cos(quarter_turns * math.pi / 2)),
        round(math.sin(quarter_turns * math.pi / 2)),
    )
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def group_elements(group: str) -> list[tuple[str, np.ndarray]]:
    """``(name, B)`` of every element of ``group``, the identity first."""
    if group not in GROUPS:
        raise ValueError(f"unknown symmetry group {group!r}; expected one of {GROUPS}")
    if group == "none":
        return [("identity", np.eye(3))]
    if group == "mirror":
        return [("identity", np.eye(3)), ("mirror", _MIRROR)]
    out = [(f"rot{90 * k}", _rz(k)) for k in range(4)]
    out += [(f"rot{90 * k}_mirror", _rz(k) @ _MIRROR) for k in range(4)]
    out[0], out[4] = ("identity", out[0][1]), ("mirror", out[4][1])
    return out


@dataclass(frozen=True)
class Symmetry:
    """One element as index and sign arrays: ``obs' = obs[..., obs_index] * obs_sign`` and
    ``action' = action[..., act_index] * act_sign``."""

    name: str
    matrix: np.ndarray  # (3, 3) B, torso-frame coordinates
    obs_index: np.ndarray  # (D,) int
    obs_sign: np.ndarray  # (D,) float32, ±1
    act_index: np.ndarray  # (A,) int
    act_sign: np.ndarray  # (A,) float32, ±1

    def observation(self, obs: np.ndarray) -> np.ndarray:
        """The transformed observations (any leading shape, last axis D)."""
        return np.asarray(obs)[..., self.obs_index] * self.obs_sign

    def action(self, action: np.ndarray) -> np.ndarray:
        """The transformed actions (any leading shape, last axis A; odd squashes commute)."""
        return np.asarray(action)[..., self.act_index] * self.act_sign


_Map = tuple[np.ndarray, np.ndarray, np.ndarray]
"""(joint source index, joint sign, tip source index): new label ``j`` holds old ``source[j]``."""


class _Rest:
    """One side's rest geometry in its torso frame: hinge anchors, axes, ranges, gears, moved
    masses, and tip positions."""

    def __init__(self, model: mujoco.MjModel, layout: MatchLayout, side: int):
        data = mujoco.MjData(model)
        data.qpos[:] = model.qpos0
        mujoco.mj_forward(model, data)
        torso = layout.torso[side]
        r = data.xmat[torso].reshape(3, 3)
        p = data.xpos[torso]
        joints = layout.hinge_ids[side]
        self.anchor = (data.xanchor[joints] - p) @ r
        self.axis = data.xaxis[joints] @ r
        self.range = model.jnt_range[joints]
        self.gear = model.actuator_gear[layout.actuators[side], 0]
        self.mass = model.body_mass[model.jnt_bodyid[joints]]
        self.tip = (data.site_xpos[layout.tips[side]] - p) @ r

    def relabel(self, b: np.ndarray) -> _Map | None:
        """(joint source index, joint sign, tip source index) for element ``b``, or None if
        this body does not have the symmetry: new label ``j`` holds old label ``source[j]``."""
        det = round(float(np.linalg.det(b)))
        n_j, n_t = len(self.anchor), len(self.tip)
        source, sign, tip_source = np.full(n_j, -1), np.zeros(n_j), np.full(n_t, -1)
        for k in range(n_j):
            moved = b @ self.anchor[k]
            hit = np.flatnonzero(np.linalg.norm(self.anchor - moved, axis=1) < _TOL)
            if len(hit) != 1 or source[hit[0]] >= 0:
                return None
            j = int(hit[0])
            axis = det * (b @ self.axis[k])
            if np.allclose(self.axis[j], axis, atol=_TOL):
                s = 1.0
            elif np.allclose(self.axis[j], -axis, atol=_TOL):
                s = -1.0
            else:
                return None
            lo, hi = self.range[k] if s > 0 else -self.range[k][::-1]
            if not (
                np.allclose(self.range[j], [lo, hi], atol=_TOL)
                and math.isclose(self.gear[j], self.gear[k], abs_tol=_TOL)
                and math.isclose(self.mass[j], self.mass[k], rel_tol=1e-9, abs_tol=_TOL)
            ):
                return None
            source[j], sign[j] = k, s
        for k in range(n_t):
            hit = np.flatnonzero(np.linalg.norm(self.tip - b @ self.tip[k], axis=1) < _TOL)
            if len(hit) != 1 or tip_source[hit[0]] >= 0:
                return None
            tip_source[hit[0]] = k
        return source, sign, tip_source


def _relabellings(model: mujoco.MjModel, layout: MatchLayout, b: np.ndarray):
    """(observer's map, opponent's map, world matrix) of element ``b`` in a match model, each
    map as :meth:`_Rest.relabel` gives it; the observer's is None if its body (side 0) lacks
    the symmetry. A rotation leaves the world and the opponent as they are; a reflection
    reflects the world and mirrors the opponent (side 1)."""
    own = _Rest(model, layout, 0).relabel(b)
    if round(float(np.linalg.det(b))) > 0:
        ident_j, ident_t = np.arange(layout.n_joints), np.arange(layout.n_tips)
        return own, (ident_j, np.ones(layout.n_joints), ident_t), np.eye(3)
    theirs = _Rest(model, layout, 1).relabel(_MIRROR)
    if theirs is None:  # the genotype's reflected edges make every body its mirror image
        raise AssertionError("the opponent's body is not its own mirror image")
    return own, theirs, _MIRROR


def _vector(index: np.ndarray, sign: np.ndarray, new: int, old: int, b: np.ndarray, k=1.0):
    """Writes ``obs'[new:new+3] = k·B·obs[old:old+3]`` into the index/sign arrays."""
    for i in range(3):
        m = int(np.flatnonzero(b[i])[0])
        index[new + i] = old + m
        sign[new + i] = k * b[i, m]


def _scalars(index, sign, new: int, old: int, source: np.ndarray, s: np.ndarray) -> None:
    for j, (k, v) in enumerate(zip(source, s, strict=True)):
        index[new + j], sign[new + j] = old + k, v


def _points(index, sign, new: int, old: int, source: np.ndarray, b: np.ndarray) -> None:
    for j, k in enumerate(source):
        _vector(index, sign, new + 3 * j, old + 3 * k, b)


@functools.lru_cache(maxsize=64)
def _symmetries(genotype: Genotype, group: str, physics) -> tuple[Symmetry, ...]:
    model, layout = build_match(genotype, genotype, SumoConfig(physics=physics))
    slots = dict(observation_layout(layout.n_joints, layout.n_tips))
    size = max(s.stop for s in slots.values())
    out = []
    for name, b in group_elements(group):
        det = round(float(np.linalg.det(b)))
        mine, theirs, _ = _relabellings(model, layout, b)
        if mine is None:
            continue
        index, sign = np.arange(size), np.ones(size)
        for part in ("own/up", "own/linear_velocity"):
            _vector(index, sign, slots[part].start, slots[part].start, b)
        a = slots["own/angular_velocity"].start
        _vector(index, sign, a, a, b, float(det))
        for part in ("torso_position", "linear_velocity", "up"):
            a = slots[f"opponent/{part}"].start
            _vector(index, sign, a, a, b)
        # a reflection reflects the world across its x-z plane: corner c takes the image of
        # corner 3 - c ((h, h) <-> (h, -h), (-h, h) <-> (-h, -h); ArenaConfig.corners)
        corners = np.array([3, 2, 1, 0]) if det < 0 else np.arange(4)
        _points(index, sign, slots["own/corners"].start, slots["own/corners"].start, corners, b)
        for who, (source, s, tips) in (("own", mine), ("opponent", theirs)):
            for part in ("joint_angles", "joint_velocities", "joint_accelerations"):
                a = slots[f"{who}/{part}"].start
                _scalars(index, sign, a, a, source, s)
            a = slots[f"{who}/end_effectors"].start
            _points(index, sign, a, a, tips, b)
            a = slots[f"{who}/joint_positions"].start
            _points(index, sign, a, a, source, b)
        out.append(
            Symmetry(
                name,
                b,
                index,
                sign.astype(np.float32),
                mine[0].copy(),
                mine[1].astype(np.float32),
            )
        )
    return tuple(out)


def symmetries(
    genotype: Genotype, group: str, config: SumoConfig = SumoConfig()
) -> tuple[Symmetry, ...]:
    """The elements of ``group`` that are exact for an observer with body ``genotype``, the
    identity first (any opponent: the mirror relabels it by its structural mirror image).

    "dihedral" gives all 8 elements for the body-fixed ant and only the identity and the
    mirror for a body whose front and rear legs differ (an evolved ant, the ``bug``)."""
    if group not in GROUPS:
        raise ValueError(f"LearnerConfig.symmetry={group!r}: expected one of {GROUPS}")
    return _symmetries(genotype, group, config.physics)


@functools.lru_cache(maxsize=64)
def _stacked(genotype: Genotype, group: str, physics) -> tuple[np.ndarray, ...]:
    """The (obs_index, obs_sign, act_index, act_sign) of ``_symmetries``, each stacked (G, ·)."""
    table = _symmetries(genotype, group, physics)
    return tuple(
        np.stack([getattr(s, f) for s in table])
        for f in ("obs_index", "obs_sign", "act_index", "act_sign")
    )


class Augmenter:
    """Replay augmentation by ``group`` (``LearnerConfig.symmetry``): every replayed sequence
    of agent ``p`` is transformed by an element drawn uniformly from those exact for its body,
    and the observation statistics see every observation's whole orbit, so that transformed
    observations are normalised as the ones the agents meet."""

    def __init__(self, group: str, config: SumoConfig = SumoConfig()):
        if group not in GROUPS:
            raise ValueError(f"LearnerConfig.symmetry={group!r}: expected one of {GROUPS}")
        self.group, self.config = group, config

    def table(self, genotype: Genotype) -> tuple[Symmetry, ...]:
        """The elements exact for ``genotype``, the identity first."""
        return symmetries(genotype, self.group, self.config)

    def _stacked(self, genotype: Genotype) -> tuple[np.ndarray, ...]:
        return _stacked(genotype, self.group, self.config.physics)

    def orbits(
        self, agent_ids: np.ndarray, obs: np.ndarray, genotypes: tuple[Genotype, ...]
    ) -> tuple[np.ndarray, np.ndarray]:
        """(agent ids, observations) with every row replaced by its images under the elements
        of its agent's body (the identity first)."""
        ids_out, obs_out = [], []
        ids_dtype = np.asarray(agent_ids).dtype
        for p in np.unique(agent_ids):
            rows = np.asarray(obs)[agent_ids == p]
            index, sign = self._stacked(genotypes[int(p)])[:2]  # (G, D) each
            images = rows[:, index] * sign  # (n, G, D)
            ids_out.append(np.full(images.shape[0] * images.shape[1], p, dtype=ids_dtype))
            obs_out.append(images.transpose(1, 0, 2).reshape(-1, rows.shape[1]))
        if not ids_out:
            return np.asarray(agent_ids), np.asarray(obs)
        return np.concatenate(ids_out), np.concatenate(obs_out).astype(np.float32)

    def batch(self, batch, genotypes: tuple[Genotype, ...], rng: np.random.Generator):
        """``batch`` (a :class:`poem.learner.types.Batch`, [P, B, T, ·]) with each sequence of
        every ready agent transformed by a uniformly drawn element of its body's group."""
        obs, action = np.array(batch.obs), np.array(batch.action)
        for p in np.flatnonzero(np.asarray(batch.ready)):
            stacked = self._stacked(genotypes[int(p)])
            choice = rng.integers(0, len(stacked[0]), size=obs.shape[1])
            oi, os_, ai, as_ = (x[choice][:, None, :] for x in stacked)
            obs[p] = np.take_along_axis(obs[p], np.broadcast_to(oi, obs[p].shape), -1) * os_
            action[p] = (
                np.take_along_axis(action[p], np.broadcast_to(ai, action[p].shape), -1) * as_
            )
        return batch._replace(obs=obs, action=action)


def transform_state(
    genotype: Genotype,
    symmetry: Symmetry,
    qpos: np.ndarray,
    qvel: np.ndarray,
    config: SumoConfig = SumoConfig(),
) -> tuple[np.ndarray, np.ndarray]:
    """The physical state that ``symmetry`` maps (``qpos``, ``qvel``) of a match model whose
    side 0 has body ``genotype`` to: side 0's observation of it is ``symmetry.observation`` of
    its observation of the given state (module docstring)."""
    model, layout = build_match(genotype, genotype, SumoConfig(physics=config.physics))
    b = symmetry.matrix
    det = round(float(np.linalg.det(b)))
    mine, theirs, world = _relabellings(model, layout, b)
    if mine is None:
        raise ValueError(f"transform_state: the body lacks the symmetry {symmetry.name}")
    q, v = np.array(qpos, np.float64), np.array(qvel, np.float64)
    for s, ((source, sign, _), frame) in enumerate(((mine, b), (theirs, world))):
        a, d = layout.free_qpos[s], layout.free_qvel[s]
        q[a : a + 3] = world @ qpos[a : a + 3]
        r = np.empty(9)
        mujoco.mju_quat2Mat(r, np.asarray(qpos[a + 3 : a + 7], np.float64))
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, (world @ r.reshape(3, 3) @ frame.T).reshape(-1))
        q[a + 3 : a + 7] = quat
        v[d : d + 3] = world @ qvel[d : d + 3]
        v[d + 3 : d + 6] = det * (frame @ qvel[d + 3 : d + 6])  # local angular velocity
        hq, hv = layout.hinge_qpos[s], layout.hinge_qvel[s]
        q[hq] = sign * qpos[hq[source]]
        v[hv] = sign * qvel[hv[source]]
    return q, v
