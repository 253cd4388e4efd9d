"""Warm start from a scripted teacher: demonstrations and behaviour cloning (issue 8).

Off by default (the paper's agents start from random weights). With ``league.warm_start``'s
``teacher: charger``, every agent of a new run first watches the scripted charger
(:mod:`poem.sim.scripted`) drive *its own body* against a scripted opponent, and its actor is
fitted to the charger's actions (:func:`poem.learner.cloning.clone_actors`) before the first
match. RL then starts from a policy that walks at the opponent and pushes, and
``learner.actor_delay`` keeps the actor fixed while the critic learns its values.

Demonstrations use DART-style noise injection (Laskey et al. 2017): the executed action is the
teacher's plus Gaussian noise of std ``noise``, the label is the teacher's clean action, so the
clone also sees (and learns to correct) the perturbed states its own errors lead to. Measured
(body-fixed ant, 32k demonstration steps, 2,000 updates of batch 256): without noise the clone
won 270/281 matches against the standing opponent but only 61/193 with exploration noise 0.1
on its actions; with noise 0.3 in the demonstrations it won 282/284, and 238/252 with
exploration noise 0.1 (the charger itself wins 97–100 %).

The demonstration frames are not the agent's own experience: they are not counted in its
frames (budgets, schedules) nor put in its replay; the loop logs them
(``warm_start/demonstration_steps``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from poem.genotype import Genotype
from poem.sim import rules
from poem.sim.arena import SumoConfig
from poem.sim.batch import MatchBatch
from poem.sim.scripted import make_opponent

TEACHERS = ("off", "charger")
DEMO_OPPONENT = "standing"  # the scripted opponent the teacher plays in the demonstrations
CLONE_LEARNING_RATE = 1e-3  # Adam learning rate of the cloning regression
CLONE_SCALE = 0.1  # exploration scale (policy std) of a cloned actor


@dataclass(frozen=True)
class WarmStartConfig:
    """Behaviour cloning of a scripted teacher before training; see the module docstring."""

    teacher: str = "off"
    """"off" (the paper: random initial weights) or "charger"."""
    steps: int = 32_000
    """Demonstration control steps per agent (teacher's side only)."""
    matches: int = 16
    """Matches per agent run side by side while collecting."""
    noise: float = 0.3
    """Std of the Gaussian noise added to the teacher's executed actions (DART); labels are
    clean."""
    updates: int = 2_000
    """Adam steps of the cloning regression per agent."""
    batch_size: int = 256
    """Demonstration steps per cloning update."""

    def __post_init__(self) -> None:
        if self.teacher not in TEACHERS:
            raise ValueError(
                f"league.warm_start.teacher must be one of {TEACHERS}, got {self.teacher!r}"
            )
        for name in ("steps", "matches", "updates", "batch_size"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"league.warm_start.{name} must be an int >= 1, got {v!r}")
        if not (np.isfinite(self.noise) and self.noise >= 0):
            raise ValueError(f"league.warm_start.noise must be >= 0, got {self.noise!r}")

    @property
    def enabled(self) -> bool:
        return self.teacher != "off"


@dataclass(frozen=True)
class Demonstrations:
    """What :func:`demonstrations` returns for K bodies."""

    obs: np.ndarray
    """f32[K, N, D] the teacher side's observations."""
    actions: np.ndarray
    """f32[K, N, A] the teacher's clean actions (labels)."""
    outcomes: np.ndarray
    """int[K, 3] the teacher's finished matches per body: wins, draws, losses."""


def demonstrations(
    sumo: SumoConfig,
    genotypes: Sequence[Genotype],
    config: WarmStartConfig,
    rng: np.random.Generator,
    opponent_genotype: Genotype | None = None,
) -> Demonstrations:
    """``config.steps`` demonstration steps of the teacher in each of ``genotypes``' bodies.

    Side a is the teacher in the body, side b the scripted :data:`DEMO_OPPONENT` in
    ``opponent_genotype`` (the body-fixed ant by default); ``config.matches`` matches per body
    run at once in one :class:`MatchBatch` and restart as they end, from episode seeds drawn
    from ``rng`` (deterministic given its state).
    """
    if not config.enabled:
        raise ValueError("demonstrations: league.warm_start.teacher is 'off'")
    k, m = len(genotypes), config.matches
    if k == 0:
        raise ValueError("demonstrations: no bodies given")
    teacher = make_opponent(config.teacher, control_dt=sumo.physics.control_dt)
    opponent = make_opponent(DEMO_OPPONENT, control_dt=sumo.physics.control_dt)
    opp_body = opponent_genotype or sumo.genotype()
    batch = MatchBatch(k * m, sumo)
    owner = np.repeat(np.arange(k), m)
    bodies_a = [genotypes[int(i)] for i in owner]

    def start(slots: np.ndarray) -> np.ndarray:
        seeds = rng.integers(0, 2**63 - 1, size=len(slots))
        return batch.reset(slots, [bodies_a[s] for s in slots], [opp_body] * len(slots), seeds)

    obs = start(np.arange(k * m))
    t_steps = -(-config.steps // m)
    obs_log = np.empty((t_steps, k * m, batch.obs_size), np.float32)
    act_log = np.empty((t_steps, k * m, batch.n_joints), np.float32)
    outcomes = np.zeros((k, 3), np.int64)
    for t in range(t_steps):
        label = teacher.act(obs[:, 0], batch.steps, rng)
        executed = (
            label + config.noise * rng.standard_normal(label.shape) if config.noise else label
        )
        obs_log[t], act_log[t] = obs[:, 0], label
        res = batch.step(np.stack([executed, opponent.act(obs[:, 1], batch.steps, rng)], 1))
        obs = res.obs
        done = np.flatnonzero(res.terminated | res.truncated)
        if len(done):
            code = res.outcome[done]
            np.add.at(
                outcomes,
                (owner[done], np.select([code == rules.A_WINS, code == rules.B_WINS], [0, 2], 1)),
                1,
            )
            obs = obs.copy()
            obs[done] = start(done)

    def per_body(x: np.ndarray) -> np.ndarray:  # (T, K·m, ·) → (K, T·m, ·)[:, :steps]
        x = x.reshape(t_steps, k, m, -1).transpose(1, 0, 2, 3).reshape(k, t_steps * m, -1)
        return np.ascontiguousarray(x[:, : config.steps])

    return Demonstrations(per_body(obs_log), per_body(act_log), outcomes)
