"""Test utilities: a 1-D point-reaching task with a known optimum, and a small training loop.

PointReach (vectorised over ``N`` environments, numpy):
    state: position ``x`` and goal ``g``, both drawn from U(-1, 1) at reset.
    observation: ``[x, g]``.
    action: ``a`` (clipped to [-1, 1]); ``x ← x + 0.1·a``.
    reward: ``−|x − g|`` after the move.
    termination: ``|x − g| < 0.05`` (the goal is reached; no further negative reward).
    truncation: after ``horizon`` steps (time limit; the learner must bootstrap).
The optimal policy moves at full speed and lands on the goal: ``a* = clip((g − x)/0.1, ±1)``
(:func:`optimal_action`), which gives a mean return of about −2.75 on the fixed evaluation
starts of :func:`evaluate`, against about −19.1 for a policy that stands still (as the untrained
policies, whose mean action is ≈ 0, do).
"""

from __future__ import annotations

import dataclasses

import jax
import numpy as np

from poem import learner

STEP = 0.1
GOAL_RADIUS = 0.05


@dataclasses.dataclass
class PointReach:
    num_envs: int
    horizon: int = 30

    def reset(self, rng: np.random.Generator) -> np.ndarray:
        self.x = rng.uniform(-1, 1, self.num_envs).astype(np.float32)
        self.g = rng.uniform(-1, 1, self.num_envs).astype(np.float32)
        self.t = np.zeros(self.num_envs, np.int64)
        return self.obs()

    def obs(self) -> np.ndarray:
        return np.stack([self.x, self.g], axis=-1).astype(np.float32)

    def reset_where(self, done: np.ndarray, rng: np.random.Generator) -> None:
        n = int(done.sum())
        self.x[done] = rng.uniform(-1, 1, n)
        self.g[done] = rng.uniform(-1, 1, n)
        self.t[done] = 0

    def step(self, action: np.ndarray):
        """Returns ``(next_obs, reward, terminated, truncated)`` for all envs (no auto-reset)."""
        a = np.clip(action[:, 0], -1.0, 1.0)
        self.x = (self.x + STEP * a).astype(np.float32)
        self.t += 1
        dist = np.abs(self.x - self.g)
        reward = -dist
        terminated = dist < GOAL_RADIUS
        truncated = (self.t >= self.horizon) & ~terminated
        return self.obs(), reward.astype(np.float32), terminated, truncated


def optimal_action(obs: np.ndarray) -> np.ndarray:
    return np.clip((obs[:, 1:2] - obs[:, 0:1]) / STEP, -1.0, 1.0)


def evaluate(policy_fn, num_episodes: int = 200, horizon: int = 30, seed: int = 123) -> float:
    """Mean undiscounted return of ``policy_fn(obs[N, 2]) -> action[N, 1]`` on fixed starts."""
    env = PointReach(num_episodes, horizon)
    obs = env.reset(np.random.default_rng(seed))
    alive = np.ones(num_episodes, bool)
    total = np.zeros(num_episodes)
    for _ in range(horizon):
        next_obs, reward, terminated, truncated = env.step(policy_fn(obs))
        total += np.where(alive, reward, 0.0)
        alive &= ~(terminated | truncated)
        obs = next_obs
        if not alive.any():
            break
    return float(total.mean())


def toy_config(**overrides) -> learner.LearnerConfig:
    values = dict(
        obs_dim=2,
        act_dim=1,
        actor_hidden=(32, 32),
        critic_hidden=(32, 32),
        batch_size=32,
        sequence_length=5,
        num_value_samples=4,
        replay_capacity=4000,
        min_replay_size=50,
        samples_per_insert=8.0,
    )
    values.update(overrides)
    return learner.LearnerConfig(**values)


def toy_hparams(num_agents: int) -> learner.HParams:
    return learner.default_hparams(
        num_agents,
        actor_lr=3e-3,
        critic_lr=3e-3,
        entropy_cost=1e-3,
        discount=0.95,
        retrace_lambda=0.95,
        target_update_period=20,
    )


def train(
    seed: int,
    num_agents: int = 2,
    envs_per_agent: int = 8,
    env_steps: int = 1500,
    config: learner.LearnerConfig | None = None,
    hparams: learner.HParams | None = None,
):
    """Trains ``num_agents`` agents on PointReach, agent ``i`` acting in its own envs.

    Follows the intended training-loop wiring: act (one jitted call for all streams) → env step
    → ``replay.add`` → ``update_normalizer`` → updates at the samples-per-insert ratio.
    Returns ``(state, replay, num_updates)``.
    """
    config = toy_config() if config is None else config
    hparams = toy_hparams(num_agents) if hparams is None else hparams
    key = jax.random.key(seed)
    key, init_key = jax.random.split(key)
    state = learner.init(init_key, config, num_agents, hparams)
    replay = learner.PopulationReplay(num_agents, config)
    np_rng = np.random.default_rng(seed)
    num_streams = num_agents * envs_per_agent
    env = PointReach(num_streams)
    obs = env.reset(np_rng)
    stream_ids = np.arange(num_streams)
    agent_ids = np.repeat(np.arange(num_agents), envs_per_agent)
    policy = learner.policy_params(state)
    num_updates = 0
    for _ in range(env_steps):
        key, act_key = jax.random.split(key)
        action, log_prob = learner.act(policy, agent_ids, obs, act_key)
        action, log_prob = np.asarray(action), np.asarray(log_prob)
        next_obs, reward, terminated, truncated = env.step(action)
        last = terminated | truncated
        replay.add(
            stream_ids,
            agent_ids,
            obs,
            action,
            log_prob,
            reward,
            np.where(terminated, 0.0, 1.0),
            next_obs,
            last,
        )
        state = learner.update_normalizer(state, agent_ids, obs)
        while (due := replay.updates_due()).any():
            batch = replay.sample(np_rng, agents=due > 0)
            state, _ = learner.update(state, batch)
            num_updates += 1
        policy = learner.policy_params(state)
        env.reset_where(last, np_rng)
        obs = env.obs()
    return state, replay, num_updates


def greedy_policy(state: learner.LearnerState, agent: int):
    """Deterministic policy of one agent as ``obs[N, D] -> action[N, A]`` (numpy)."""

    def policy_fn(obs: np.ndarray) -> np.ndarray:
        ids = np.full(obs.shape[0], agent)
        action, _ = learner.act(state, ids, obs, jax.random.key(0), deterministic=True)
        return np.asarray(action)

    return policy_fn


def random_batch(
    rng: np.random.Generator,
    config: learner.LearnerConfig,
    num_agents: int,
    batch_size: int | None = None,
) -> learner.Batch:
    """A batch with random contents and realistic flags: some sequences end early (final
    observation + padding, terminated or truncated)."""
    batch_size = config.batch_size if batch_size is None else batch_size
    steps = config.time_steps
    lead = (num_agents, batch_size, steps)
    end = rng.integers(1, 2 * steps, size=(num_agents, batch_size))  # ≥ steps: no end
    pos = np.arange(steps)
    mask = pos[None, None, :] < end[..., None]
    terminated = rng.random((num_agents, batch_size)) < 0.5
    discount = np.ones(lead, np.float32)
    discount[(pos[None, None, :] == end[..., None] - 1) & terminated[..., None]] = 0.0
    discount[~mask] = 0.0
    first = np.zeros(lead, bool)
    first[..., 0] = rng.random((num_agents, batch_size)) < 0.3
    obs = rng.normal(size=lead + (config.obs_dim,)).astype(np.float32)
    obs[pos[None, None, :] > end[..., None]] = 0.0
    action = rng.normal(size=lead + (config.act_dim,)).astype(np.float32) * mask[..., None]
    return learner.Batch(
        obs=obs,
        action=action,
        log_prob=(rng.normal(size=lead) - 1.0).astype(np.float32) * mask,
        reward=rng.normal(size=lead).astype(np.float32) * mask,
        discount=discount,
        first=first,
        mask=mask,
        ready=np.ones(num_agents, bool),
    )


def update_with_and_without(num_agents: int = 2, **overrides):
    """One update of ``num_agents`` toy agents from the same state and batch, with the learner
    fields ``overrides`` set and with the toy defaults: ``(state_on, metrics_on, state_off,
    metrics_off)``."""
    batch = random_batch(np.random.default_rng(5), toy_config(**overrides), num_agents)
    results = []
    for config in (toy_config(**overrides), toy_config()):
        state = learner.init(jax.random.key(0), config, num_agents, toy_hparams(num_agents))
        results.extend(learner.update(state, batch))
    return tuple(results)
