"""N concurrent sumo matches, a different pair of bodies each, stepped in C by ``mujoco.batch``.

``MatchBatch`` runs every match on its own compiled model (``Batch.set_models``; models of one
topology share MjData's layout), steps all running matches in one GIL-free, multi-threaded call
per control step and computes observations, outcomes and rewards for all matches at once
(:mod:`poem.sim.rules`, compiled loops over the match axis, shared with
:class:`poem.sim.env.SumoEnv`). Finished matches stay
finished (they are not stepped) until the caller resets their slots with new bodies; the others
are untouched.

    mb = MatchBatch(64, SumoConfig())
    obs = mb.reset(np.arange(64), bodies_a, bodies_b, seeds)      # (64, 2, D)
    res = mb.step(actions)                                         # actions (64, 2, 8) in [-1, 1]
    done = res.terminated | res.truncated                          # reset those slots next

A physics blow-up (an error MuJoCo raises, a NaN or huge state that MuJoCo's automatic reset
caught, seen in the simulation's warning counters, or a velocity over the config's limit) ends
that match as a draw with reason UNSTABLE and is counted in ``n_unstable``; it never raises.

Timing of the observed quantities: a control step is ``frame_skip`` plain ``mj_step`` substeps
with no forward stage recomputed afterwards (``Batch.step(stage=mjSTAGE_NONE)``; recomputing
positions and velocities would run a collision detection per control step for quantities the
next step recomputes anyway). So, as after any ``mj_step``, qpos and qvel are the new state and
MuJoCo's derived fields are from the start of the last substep. The rules take the torsos'
positions and orientations from the free joints' qpos (exact, see :class:`poem.sim.rules.Frame`);
end effectors (``site_xpos``), joint positions (``xanchor``) and joint accelerations (``qacc``,
the last substep's) are one physics timestep old. :class:`poem.sim.env.SumoEnv` does the same,
so the two stay bit-identical; right after ``reset`` (a full forward) everything is current.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import mujoco.batch
import numpy as np

from poem.genotype import Genotype
from poem.sim import rules
from poem.sim.arena import SHAPING_TERMS, MatchLayout, ModelCache, SumoConfig, default_match
from poem.sim.body import BLOW_UP_WARNINGS


def _same_layout(a: MatchLayout, b: MatchLayout) -> bool:
    return (
        a.torso == b.torso
        and a.free_qpos == b.free_qpos
        and a.free_qvel == b.free_qvel
        and np.array_equal(a.hinge_qpos, b.hinge_qpos)
        and np.array_equal(a.tips, b.tips)
        and np.array_equal(a.actuators, b.actuators)
    )


class MatchBatch:
    """N concurrent matches; see the module docstring."""

    def __init__(
        self,
        n: int,
        config: SumoConfig = SumoConfig(),
        nthread: int = 0,
        cache: ModelCache | None = None,
    ):
        if n < 1:
            raise ValueError(f"MatchBatch needs n >= 1 matches, got {n!r}")
        self.n = n
        self.config = config
        self.cache = cache or ModelCache(config)
        template, self.layout = default_match(config)
        self._template = template
        self.batch = mujoco.batch.Batch(template, nsim=n, nthread=nthread)
        self.models: list[mujoco.MjModel] = [template] * n
        self.batch.set_models(self.models)
        b = self.batch
        self._qpos, self._qvel, self._ctrl = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl")
        self._derived = {k: b.bind(k) for k in ("qacc", "xpos", "xmat", "xanchor", "site_xpos")}
        # the actuators of both sides in the order of actions.reshape(N, 2A)
        self._act_ids = np.asarray(self.layout.actuators).reshape(-1)
        self.steps = np.zeros(n, dtype=np.int64)
        self.active = np.zeros(n, dtype=bool)
        self.n_unstable = 0
        self.weights: np.ndarray | None = None
        """Optional (N, 2, T) shaping weights overriding the config's (annealing schedules)."""
        self.half_size: np.ndarray | None = None
        """Optional (N,) platform half sizes overriding the arena's (a platform curriculum)."""
        self._status: rules.Status | None = None
        self.n_joints = self.layout.n_joints
        self.obs_size = rules.observation_size(self.layout.n_joints, self.layout.n_tips)

    # ------------------------------------------------------------------ state
    def frame(self, *, copy: bool = True) -> rules.Frame:
        """The simulator arrays of all matches (see :class:`poem.sim.rules.Frame` for their
        timing; the rules take the torso poses from qpos).

        By default copies; ``copy=False`` gives views of the batch's arrays (changed by the
        next step).
        """
        d, n = self._derived, self.n
        f = rules.Frame(
            self._qpos,
            self._qvel,
            d["qacc"],
            d["xpos"].reshape(n, -1, 3),
            d["xmat"].reshape(n, -1, 9),
            d["xanchor"].reshape(n, -1, 3),
            d["site_xpos"].reshape(n, -1, 3),
        )
        return f.map(np.copy) if copy else f

    def _frame_rows(self, rows: np.ndarray) -> rules.Frame:
        """:meth:`frame` of the matches ``rows`` only (copies), the same values row by row."""
        return self.frame(copy=False).map(lambda x: x[rows])

    def observe(self) -> np.ndarray:
        return rules.observe(
            self.frame(),
            self.layout,
            self.config.arena,
            self.steps,
            self.config.max_steps,
            self.half_size,
        )

    # ------------------------------------------------------------------ reset
    def reset(
        self,
        slots: Sequence[int] | np.ndarray,
        genotypes_a: Sequence[Genotype],
        genotypes_b: Sequence[Genotype],
        seeds: Sequence[int] | np.ndarray,
        *,
        start_distance: Sequence[float] | np.ndarray | None = None,
        weights: np.ndarray | None = None,
        platform_half_size: Sequence[float] | np.ndarray | None = None,
    ) -> np.ndarray:
        """Start new matches in ``slots`` with the given bodies and episode seeds.

        ``start_distance`` (K,) overrides the arena's start distance per match, ``weights``
        (K, 2, T) the config's shaping weights per match and side and ``platform_half_size``
        (K,) the platform's half size, at most the arena's (curricula and annealing; they hold
        until the slot is reset again). A smaller platform is a rule, not geometry: the
        compiled platform keeps the arena's size, a torso is out once its centre passes the
        smaller platform's limit, and the observed corners are the smaller platform's.
        Returns the first observations of those slots, (len(slots), 2, D).
        """
        slots = np.asarray(slots, dtype=np.int64)
        if not (len(slots) == len(genotypes_a) == len(genotypes_b) == len(seeds)):
            raise ValueError(
                "reset: slots, genotypes_a, genotypes_b and seeds must have one "
                f"entry each per slot (got {len(slots)}, {len(genotypes_a)}, "
                f"{len(genotypes_b)}, {len(seeds)})"
            )
        if len(slots) == 0:
            return np.zeros((0, 2, self.obs_size), np.float32)
        if slots.min() < 0 or slots.max() >= self.n or len(set(slots.tolist())) != len(slots):
            raise ValueError(f"reset: slots must be distinct and in [0, {self.n}), got {slots}")
        arena = self.config.arena
        sizes = None
        if platform_half_size is not None:
            sizes = np.asarray(platform_half_size, dtype=np.float64).reshape(len(slots))
            if not np.all((sizes > arena.out_margin) & (sizes <= arena.half_size)):
                raise ValueError(
                    f"reset: platform_half_size {sizes.tolist()} must lie in "
                    f"({arena.out_margin}, {arena.half_size}] (the arena's "
                    "out_margin and half_size)"
                )
        starts = []
        dist = (
            [None] * len(slots)
            if start_distance is None
            else [
                float(d) for d in np.asarray(start_distance, dtype=np.float64).reshape(len(slots))
            ]
        )
        for i, (seed, d) in enumerate(zip(seeds, dist, strict=True)):
            starts.append(
                rules.sample_start(
                    np.random.default_rng(int(seed)),
                    arena,
                    self.n_joints,
                    d,
                    None if sizes is None else float(sizes[i]),
                )
            )
        if weights is not None:
            weights = np.asarray(weights, dtype=np.float64)
            if weights.shape != (len(slots), 2, len(SHAPING_TERMS)):
                raise ValueError(
                    f"reset: weights have shape {weights.shape}, expected "
                    f"({len(slots)}, 2, {len(SHAPING_TERMS)})"
                )
        # validate and compile everything before changing any state
        models = []
        for ga, gb in zip(genotypes_a, genotypes_b, strict=True):
            model, layout = self.cache.get(ga, gb)
            if not _same_layout(layout, self.layout):
                raise ValueError(
                    "reset: every body of a MatchBatch must have the ant topology "
                    "(same joints and end effectors)"
                )
            models.append(model)
        for slot, model in zip(slots, models, strict=True):
            self.models[slot] = model
        if weights is not None:
            if self.weights is None:
                self.weights = np.broadcast_to(
                    self.config.rewards.base_weights(), (self.n, 2, len(SHAPING_TERMS))
                ).copy()
            self.weights[slots] = weights
        elif self.weights is not None:
            self.weights[slots] = self.config.rewards.base_weights()
        if sizes is not None:
            if self.half_size is None:
                self.half_size = np.full(self.n, arena.half_size)
            self.half_size[slots] = sizes
        elif self.half_size is not None:
            self.half_size[slots] = arena.half_size
        self.batch.set_models(self.models)
        ids = slots.astype(np.int32)
        self.batch.reset(ids=ids, stage=mujoco.mjtStage.mjSTAGE_NONE)
        for slot, start in zip(slots, starts, strict=True):
            self._qpos[slot] = rules.start_qpos(self.models[slot].qpos0, self.layout, start)
            self._qvel[slot] = 0.0
        self.batch.forward(ids=ids)
        self.steps[slots] = 0
        self.active[slots] = True
        if self._status is None:
            self._status = rules.status(self.frame(), self.layout, self.config, self.half_size)
        # status and observations of the reset slots only (resets happen nearly every step)
        return self._refresh(slots, sizes)

    def _refresh(self, slots: np.ndarray, sizes: np.ndarray | None) -> np.ndarray:
        """The status and observations (K, 2, D) of ``slots`` after their state was set."""
        assert self._status is not None  # set by the first reset
        sub = self._frame_rows(slots)
        for whole, part in zip(
            self._status, rules.status(sub, self.layout, self.config, sizes), strict=True
        ):
            whole[slots] = part
        return rules.observe(
            sub, self.layout, self.config.arena, self.steps[slots], self.config.max_steps, sizes
        )

    # ------------------------------------------------------------------ step
    def step(self, actions: np.ndarray) -> rules.StepResult:
        """One control step of every running match; ``actions`` (N, 2, A), clipped to [−1, 1].

        Rows of slots that are not running (observations included) are zeros/False (outcome
        ONGOING).
        """
        actions = np.asarray(actions, dtype=np.float64)
        if actions.shape != (self.n, 2, self.n_joints):
            raise ValueError(
                f"step: actions have shape {actions.shape}, expected ({self.n}, 2, {self.n_joints})"
            )
        if self._status is None:
            raise RuntimeError("step: call reset() before step()")
        # = np.clip(np.nan_to_num(actions), -1, 1) (NaN → 0, ±inf → ±1), a third of the time
        actions = np.minimum(np.maximum(actions, -1.0), 1.0)
        nan = np.isnan(actions)
        if nan.any():
            actions[nan] = 0.0
        ids = np.flatnonzero(self.active).astype(np.int32)
        self._ctrl[:, self._act_ids] = actions.reshape(self.n, -1)
        fs = self.config.physics.frame_skip
        failed = np.zeros(self.n, dtype=bool)
        if len(ids):
            try:
                # no forward stage after the substeps: see the module docstring
                self.batch.step(ids=ids, nstep=fs, stage=mujoco.mjtStage.mjSTAGE_NONE)
            except mujoco.batch.SimulationError as exc:
                failed[np.asarray(exc.ids, dtype=np.int64)] = True
        self.steps[ids] += 1
        # views suffice: the rules copy what they keep (status, observations) before the next step
        with np.errstate(all="ignore"):  # a blown-up state is flagged just below, never raised
            frame = self.frame(copy=False)
        # a slot's counters are zeroed at its reset, and any blow-up since then ends it
        reset_by_mujoco = self.batch.warning[:, BLOW_UP_WARNINGS, 1].any(axis=1)
        unstable = self.active & (
            failed | reset_by_mujoco | rules.frame_unstable(frame, self.config.velocity_limit)
        )
        frame = _sanitize(frame, unstable)
        st, res = rules.judge(
            self._status,
            frame,
            self.layout,
            self.config,
            self.steps,
            unstable,
            self.weights,
            self.half_size,
        )
        self._status = st
        inactive = ~self.active
        if inactive.any():
            res.obs[inactive] = 0.0  # (a blown-up slot's frame would otherwise be seen again)
            res.reward[inactive] = 0.0
            res.terminated[inactive] = False
            res.truncated[inactive] = False
            res.outcome[inactive] = rules.ONGOING
            res.reason[inactive] = rules.NONE
            for t in res.terms.values():
                t[inactive] = 0.0
        done = res.terminated | res.truncated
        self.active &= ~done
        self.n_unstable += int(unstable.sum())
        return res


def _sanitize(frame: rules.Frame, unstable: np.ndarray) -> rules.Frame:
    if not unstable.any():
        return frame
    return frame.map(
        lambda x: np.where(unstable.reshape((-1,) + (1,) * (x.ndim - 1)), 0.0, np.nan_to_num(x))
    )
