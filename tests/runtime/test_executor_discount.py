"""The executor's discounts: every end of a match, the time limit included, is terminal."""

import jax
import numpy as np

from poem import learner
from poem.genotype import ant_genotype
from poem.runtime.executor import SerialExecutor
from poem.sim import rules
from poem.sim.arena import SumoConfig


def test_time_out_is_terminal_because_the_time_left_is_observed():
    ex = SerialExecutor(1, SumoConfig(max_steps=3))
    g = ant_genotype()
    ex.start(np.array([0]), np.array([[0, 1]]), [(g, g)], np.array([7]))
    cfg = learner.LearnerConfig(
        obs_dim=ex.batch.obs_size, act_dim=8, actor_hidden=(8,), critic_hidden=(8,)
    )
    policy = learner.policy_params(learner.init(jax.random.key(0), cfg, 2))
    discounts, lasts = [], []
    for t in range(3):
        exp = ex.step(policy, jax.random.key(t))
        discounts.append(exp.discount.tolist())
        lasts.append(exp.last.tolist())
    assert exp.reason.tolist() == [rules.TIMEOUT]
    assert lasts == [[False, False], [False, False], [True, True]]
    assert discounts == [[1.0, 1.0], [1.0, 1.0], [0.0, 0.0]]
