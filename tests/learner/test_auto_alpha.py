"""SAC's automatic entropy temperature (``LearnerConfig.target_entropy``)."""

import jax
import numpy as np
import pytest

from poem.learner import checkpoint as learner_ckpt
from poem.learner import svg0

from .toy import random_batch, toy_config, toy_hparams

pytestmark = pytest.mark.xdist_group("auto_alpha")  # one worker compiles the module's update


def _run(target, updates=10, squash="tanh"):
    cfg = toy_config(target_entropy=target, squash=squash)
    state = svg0.init(jax.random.key(0), cfg, 2, toy_hparams(2))
    rng = np.random.default_rng(0)
    metrics = []
    for _ in range(updates):
        state, m = svg0.update(state, random_batch(rng, cfg, 2))
        metrics.append(m)
    return state, metrics


@pytest.fixture(scope="module")
def up():
    return _run(50.0)


def test_alpha_starts_at_the_entropy_cost_and_rises_below_the_target(up):
    cfg = toy_config(target_entropy=0.0)
    state = svg0.init(jax.random.key(0), cfg, 2, toy_hparams(2))
    assert np.allclose(np.exp(np.asarray(state.log_alpha)), 1e-3)
    # a target above any entropy the policy has raises α
    up, m_up = up
    assert np.all(np.asarray(up.log_alpha) > np.log(1e-3) + 0.002)
    # the metric is the α each update used: the first is the initial one
    assert np.allclose(np.asarray(m_up[0].entropy_cost), 1e-3)
    assert np.all(np.asarray(m_up[-1].entropy_cost) > 1e-3)


@pytest.mark.slow
def test_alpha_falls_above_the_target():
    down, _ = _run(-50.0)
    assert np.all(np.asarray(down.log_alpha) < np.log(1e-3) - 0.002)


def test_without_a_target_alpha_adds_no_leaves():
    state = svg0.init(jax.random.key(0), toy_config(), 2, toy_hparams(2))
    assert state.log_alpha is None and state.alpha_opt_state is None
    auto = svg0.state_shapes(toy_config(target_entropy=-1.0), 2)
    plain = svg0.state_shapes(toy_config(), 2)
    extra = len(jax.tree.leaves(auto)) - len(jax.tree.leaves(plain))
    assert extra == 4  # log α and its Adam state (count, μ, ν)


@pytest.mark.slow
def test_without_a_target_alpha_is_the_hyperparameter():
    _, metrics = _run(None, updates=1, squash="clip")
    assert np.allclose(np.asarray(metrics[-1].entropy_cost), 1e-3)


def test_the_learned_alpha_survives_a_checkpoint(up):
    state, _ = up
    back = learner_ckpt.from_bytes(learner_ckpt.to_bytes(state), state.config)
    assert np.array_equal(np.asarray(back.log_alpha), np.asarray(state.log_alpha))
    with pytest.raises(ValueError, match="pytree structure differs|was written with"):
        learner_ckpt.from_bytes(learner_ckpt.to_bytes(state), toy_config(squash="tanh"))


def test_a_non_finite_target_is_refused():
    with pytest.raises(ValueError, match="target_entropy"):
        toy_config(target_entropy=float("nan"))
