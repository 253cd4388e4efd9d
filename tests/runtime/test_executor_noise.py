"""Temporally correlated exploration noise (``LearnerConfig.noise_correlation``) in the executor."""

import jax
import numpy as np
import pytest

from poem import learner
from poem.genotype import ant_genotype
from poem.learner import svg0
from poem.learner.networks import gaussian_log_prob
from poem.runtime.executor import SerialExecutor
from poem.sim.arena import SumoConfig


def _noise_by_stream(rho: float, steps: int = 24):
    """Each learner row's standard-normal noise (u − mean) / scale per step, by stream id; the
    steps' (experience, mean, scale); the executor and the policy."""
    ex = SerialExecutor(4, SumoConfig())
    g = ant_genotype()
    ex.start(np.arange(4), np.array([[0, 1], [1, 0], [0, 1], [1, 0]]), [(g, g)] * 4, np.arange(4))
    cfg = learner.LearnerConfig(
        obs_dim=ex.batch.obs_size,
        act_dim=8,
        actor_hidden=(8,),
        critic_hidden=(8,),
        squash="tanh",
        noise_correlation=rho,
    )
    policy = learner.policy_params(learner.init(jax.random.key(0), cfg, 2))
    key = jax.random.key(1)
    mean_scale = jax.jit(svg0.policy_mean_scale)
    out: dict[int, list[np.ndarray]] = {}
    experiences = []
    for _ in range(steps):
        key, sub = jax.random.split(key)
        exp = ex.step(policy, sub)
        mean, scale = mean_scale(policy, exp.agent_ids, exp.obs)
        eps = (exp.action - np.asarray(mean)) / np.asarray(scale)
        for sid, e in zip(exp.stream_ids, eps, strict=True):
            out.setdefault(int(sid), []).append(e)
        experiences.append((exp, mean, scale))
    return out, experiences, ex, policy


def _lag1(noise: dict[int, list[np.ndarray]]) -> tuple[float, float]:
    """(variance, lag-1 autocorrelation) of the noise, pooled over streams and dimensions."""
    series = [np.stack(v) for v in noise.values() if len(v) > 2]  # (steps, A) each
    flat = np.concatenate([s.ravel() for s in series])
    now = np.concatenate([s[1:].ravel() for s in series])
    before = np.concatenate([s[:-1].ravel() for s in series])
    return float(flat.var()), float(np.corrcoef(now, before)[0, 1])


@pytest.mark.slow  # ≈12 s of CPU each: two executors stepped with a jitted policy
def test_correlated_noise_is_standard_normal_and_correlates_by_rho():
    noise, experiences, ex, policy = _noise_by_stream(0.9)
    assert len(noise) == 8  # 4 matches x 2 learner sides
    var, r = _lag1(noise)
    assert var == pytest.approx(1.0, abs=0.2)
    assert r == pytest.approx(0.9, abs=0.05)
    # the replay's log-density is the Gaussian policy's at the executed sample (the marginal)
    exp, mean, scale = experiences[-1]
    np.testing.assert_allclose(
        exp.log_prob, np.asarray(gaussian_log_prob(mean, scale, exp.action)), rtol=1e-5
    )
    # a match started in a slot begins with fresh noise; the other slots keep theirs
    assert ex.noise is not None and np.isfinite(ex.noise).all()
    g = ant_genotype()
    ex.start(np.array([1]), np.array([[0, 1]]), [(g, g)], np.array([9]))
    assert np.isnan(ex.noise[1]).all() and np.isfinite(ex.noise[[0, 2, 3]]).all()
    exp = ex.step(policy, jax.random.key(7))
    assert np.isfinite(ex.noise).all()


@pytest.mark.slow
def test_white_noise_by_default():
    noise, *_ = _noise_by_stream(0.0)
    var, r = _lag1(noise)
    assert var == pytest.approx(1.0, abs=0.2)
    assert abs(r) < 0.1


@pytest.mark.parametrize("rho", [1.0, -0.1, float("nan")])
def test_noise_correlation_outside_0_1_is_refused_by_name(rho):
    with pytest.raises(ValueError, match="noise_correlation"):
        learner.LearnerConfig(obs_dim=4, act_dim=2, noise_correlation=rho)
