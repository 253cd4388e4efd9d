"""Acting grouped by agent (the training loop's) gives the per-row gather's policy."""

import jax
import numpy as np
import pytest

from poem.learner import svg0
from poem.runtime.acting import act_grouped

from ..learner.toy import toy_config, toy_hparams


@pytest.fixture(scope="module")
def policy():
    cfg = toy_config(obs_dim=5, act_dim=3)
    state = svg0.init(jax.random.key(0), cfg, 6, toy_hparams(6))
    # distinct observation statistics per agent, so a row given another agent's would show
    rng = np.random.default_rng(0)
    for a in range(6):
        obs = rng.normal(a, 1.0 + a, size=(50, 5)).astype(np.float32)
        state = svg0.update_normalizer(state, np.full(50, a), obs)
    return svg0.policy_params(state)


@pytest.mark.parametrize("ids", [[4] * 7, [5, 0, 5, 5, 2], list(range(6)) * 3, [1]])
def test_grouped_actions_are_the_per_row_gathers(policy, ids):
    ids = np.asarray(ids, np.int64)
    obs = np.random.default_rng(len(ids)).normal(size=(len(ids), 5)).astype(np.float32)
    action, log_prob = act_grouped(policy, ids, obs, jax.random.key(0), deterministic=True)
    want, want_lp = svg0.act(policy, ids, obs, jax.random.key(0), deterministic=True)
    assert action.shape == (len(ids), 3)
    np.testing.assert_allclose(action, want, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(log_prob, want_lp, rtol=1e-5, atol=1e-5)
    sampled, _ = act_grouped(policy, ids, obs, jax.random.key(1))
    assert not np.allclose(sampled, action)  # sampling adds the policy's noise


def test_grouped_acting_refuses_agents_outside_the_population(policy):
    with pytest.raises(ValueError, match=r"agent_ids must lie in \[0, 6\)"):
        act_grouped(policy, np.array([0, 6]), np.zeros((2, 5), np.float32), jax.random.key(0))
