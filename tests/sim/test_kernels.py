"""The rules' compiled loops: input checks, broadcasting, and the no-cache fallback."""

import numba
import numpy as np
import pytest

from poem.sim import _kernels, rules
from poem.sim.arena import SHAPING_TERMS, RewardConfig, SumoConfig, default_match
from poem.sim.batch import MatchBatch


def _status(n):
    rng = np.random.default_rng(0)
    return rules.Status(
        np.zeros((n, 2), bool),
        np.zeros((n, 2), bool),
        rng.normal(size=(n, 2, 2)),
        rng.normal(size=(n, 2, 2)),
        rng.uniform(0, 1, (n, 2)),
    )


def test_weights_broadcast_like_numpy_and_bad_shapes_are_named():
    n, t = 3, len(SHAPING_TERMS)
    prev, now = _status(n), _status(n)._replace(xy=_status(n).xy + 0.1)
    cfg = RewardConfig()
    res = np.full(n, rules.ONGOING)
    w = np.arange(1.0, 1.0 + t)
    full, terms_full = rules.rewards(prev, now, res, cfg, 0.025, np.tile(w, (n, 2, 1)))
    for shape in [(t,), (2, t), (1, 2, t)]:
        total, terms = rules.rewards(prev, now, res, cfg, 0.025, np.broadcast_to(w, shape))
        assert np.array_equal(total, full)
        assert all(np.array_equal(terms[k], terms_full[k]) for k in terms)
    for bad in [(n, 2, t - 1), (2, 2, t), (n, 3, t)]:
        with pytest.raises(ValueError, match="weights has shape"):
            rules.rewards(prev, now, res, cfg, 0.025, np.ones(bad))
    with pytest.raises(ValueError, match=r"prev\.xy has shape"):
        rules.rewards(prev._replace(xy=prev.xy[:2]), now, res, cfg, 0.025)


def test_a_frame_too_small_for_the_layout_is_refused_not_read_out_of_bounds():
    mb = MatchBatch(2, SumoConfig())
    _, layout = default_match()
    good = mb.frame()
    assert rules.observe(good, layout, mb.config.arena, mb.steps, 500).shape[0] == 2
    cut = good._replace(site_xpos=good.site_xpos[:, :2])  # fewer sites than the layout's tips
    with pytest.raises(ValueError, match=r"frame\.site_xpos has shape \(2, 2, 3\)"):
        rules.observe(cut, layout, mb.config.arena, mb.steps, 500)
    with pytest.raises(ValueError, match=r"frame\.qpos has shape"):
        rules.status(good._replace(qpos=good.qpos[:, :10]), layout, mb.config)
    with pytest.raises(ValueError, match=r"frame\.xmat has shape"):
        rules.observe(good._replace(xmat=good.xmat[:1]), layout, mb.config.arena, mb.steps, 500)
    with pytest.raises(ValueError, match="steps has shape"):
        rules.observe(good, layout, mb.config.arena, np.zeros(3), 500)


def test_kernels_compile_without_a_disk_cache(monkeypatch):
    """Where numba finds no writable cache location it raises at decoration; the kernels are
    then compiled per process instead of failing to import."""
    real = numba.njit
    calls = []

    def njit(**options):
        calls.append(options.get("cache", False))
        if options.get("cache"):
            raise RuntimeError("cannot cache function 'f': no locator available for file 'x'")
        return real(**options)

    monkeypatch.setattr(_kernels.numba, "njit", njit)

    def add(a, b):
        return a + b

    f = _kernels._jit(add)
    assert calls == [True, False]
    assert f(2.0, 3.5) == 5.5


def test_the_kernel_computes_the_shaping_terms_in_their_named_order():
    assert _kernels.SHAPING_ORDER == SHAPING_TERMS
    st0 = _status(1)._replace(xy=np.array([[[0.0, 0.0], [1.0, 0.0]]]))
    # a steps 0.1 m towards b at 1 m/s along +x; b is pushed 0.2 m further (0.1 m farther apart)
    st1 = st0._replace(xy=np.array([[[0.1, 0.0], [1.2, 0.0]]]), velocity=np.ones((1, 2, 2)))
    raw = {"approach": -0.1, "velocity_toward": 0.025, "push_out": 0.2, "draw": -1.0}
    assert set(raw) == set(SHAPING_TERMS)
    for name in SHAPING_TERMS:  # a weight on one term pays that term alone
        weights = np.zeros((1, 2, len(SHAPING_TERMS)))
        weights[0, 0, SHAPING_TERMS.index(name)] = 2.0
        _, terms = rules.rewards(st0, st1, np.array([rules.DRAW]), RewardConfig(), 0.025, weights)
        assert terms[name][0, 0] == pytest.approx(2.0 * raw[name]), name
        assert all(not terms[k].any() for k in terms if k != name), name
