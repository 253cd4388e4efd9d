"""The learner recovers known action values on a chain that ends in a terminal reward, through
the whole path (streams → replay → Retrace → critic), with terminations and time-limit
truncations mixed in.

Chain of ``N`` states, observed one-hot; every step moves ``s → s + 1`` whatever the action; the
step out of the last state pays 1 and terminates, every other step pays 0. Episodes start in a
uniformly random state and are truncated after ``HORIZON`` steps (a time limit that is not part
of the state). So ``Q(s, ·) = γ^(N−1−s)`` for every state: a learner that treated truncations as
terminations would learn 0 for the states that are more than ``HORIZON`` steps from the end, and
one that bootstrapped through the termination would not learn 1 for the last state.
"""

import jax
import numpy as np
import pytest

from poem import learner
from poem.learner.networks import make_networks
from poem.learner.normalization import normalize

from .toy import toy_config

N, HORIZON, GAMMA = 6, 2, 0.9


def _train(num_critics: int, seed: int = 0, envs: int = 16, env_steps: int = 600):
    config = toy_config(
        obs_dim=N,
        act_dim=1,
        sequence_length=3,
        batch_size=32,
        min_replay_size=20,
        num_critics=num_critics,
    )
    hparams = learner.default_hparams(
        1,
        actor_lr=1e-3,
        critic_lr=3e-3,
        entropy_cost=1e-3,
        discount=GAMMA,
        retrace_lambda=0.95,
        target_update_period=20,
    )
    key = jax.random.key(seed)
    state = learner.init(key, config, 1, hparams)
    replay = learner.PopulationReplay(1, config)
    rng = np.random.default_rng(seed)
    s = rng.integers(0, N, envs)
    t = np.zeros(envs, np.int64)
    eye = np.eye(N, dtype=np.float32)
    ids = np.zeros(envs, np.int64)
    for step in range(env_steps):
        obs = eye[s]
        action, log_prob = learner.act(
            learner.policy_params(state), ids, obs, jax.random.fold_in(key, step)
        )
        terminated = s == N - 1
        reward = terminated.astype(np.float32)
        s_next = np.minimum(s + 1, N - 1)
        t += 1
        truncated = (t >= HORIZON) & ~terminated
        last = terminated | truncated
        next_obs = np.where(terminated[:, None], 0.0, eye[s_next]).astype(np.float32)
        replay.add(
            np.arange(envs),
            ids,
            obs,
            np.asarray(action),
            np.asarray(log_prob),
            reward,
            np.where(terminated, 0.0, 1.0),
            next_obs,
            last,
        )
        state = learner.update_normalizer(state, ids, obs)
        while (due := replay.updates_due()).any():
            state, _ = learner.update(state, replay.sample(rng, agents=due > 0))
        s = np.where(last, rng.integers(0, N, envs), s_next)
        t[last] = 0
    return state


def _q_values(state) -> np.ndarray:
    config = state.config
    agent = jax.tree.map(lambda x: x[0], state)
    obs = normalize(agent.normalizer, np.eye(N, dtype=np.float32))
    actions = np.linspace(-1, 1, 5, dtype=np.float32)[:, None, None] * np.ones((1, N, 1))
    q = make_networks(config).critic(agent.critic_params, obs[None], actions)
    return np.asarray(q)  # [actions, states]


@pytest.mark.slow
@pytest.mark.parametrize("num_critics", [1, 2])
def test_values_of_a_terminating_chain_with_time_limits(num_critics):
    q = _q_values(_train(num_critics))
    expected = GAMMA ** (N - 1 - np.arange(N))
    np.testing.assert_allclose(q, np.broadcast_to(expected, q.shape), atol=0.08)
