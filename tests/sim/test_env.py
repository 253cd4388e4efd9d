import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

from poem.genotype import ant_genotype, sample_uniform
from poem.sim import rules
from poem.sim.arena import SumoConfig
from poem.sim.batch import MatchBatch
from poem.sim.env import SumoEnv


def test_pettingzoo_parallel_api():
    parallel_api_test(SumoEnv(config=SumoConfig(max_steps=60)), num_cycles=100)


def test_pettingzoo_seed_test():
    parallel_seed_test(lambda: SumoEnv(config=SumoConfig(max_steps=60)), num_cycles=30)


def test_info_reports_every_reward_term_and_outcome():
    env = SumoEnv(config=SumoConfig(max_steps=3))
    env.reset(seed=0)
    for _ in range(3):
        _, rew, term, trunc, info = env.step({a: np.zeros(8) for a in env.agents})
    i = info["player_0"]
    assert set(i["reward_terms"]) == {
        "game",
        "approach",
        "velocity_toward",
        "push_out",
        "draw",
    }
    assert rew["player_0"] == pytest.approx(sum(i["reward_terms"].values()))
    assert i["outcome"] == "draw" and i["reason"] == "timeout"
    assert trunc["player_0"] and not term["player_0"] and env.agents == []


def test_env_and_match_batch_give_identical_trajectories():
    g = ant_genotype()
    rng = np.random.default_rng(3)
    bodies = [(sample_uniform(g, rng), sample_uniform(g, rng)) for _ in range(3)]
    seeds = [11, 12, 13]
    cfg = SumoConfig(max_steps=120)
    mb = MatchBatch(3, cfg)
    obs_b = mb.reset(np.arange(3), [b[0] for b in bodies], [b[1] for b in bodies], seeds)
    envs = [SumoEnv(b, cfg) for b in bodies]
    obs_e = [e.reset(seed=s)[0] for e, s in zip(envs, seeds, strict=False)]
    for k in range(3):
        assert np.array_equal(obs_b[k, 0], obs_e[k]["player_0"])
    running = [True] * 3
    compared = 0
    for _ in range(cfg.max_steps):
        acts = rng.uniform(-1, 1, (3, 2, 8))
        res = mb.step(acts)
        for k, env in enumerate(envs):
            if not running[k]:
                continue
            o, r, te, tr, info = env.step({"player_0": acts[k, 0], "player_1": acts[k, 1]})
            assert np.array_equal(res.obs[k, 0], o["player_0"])
            assert np.array_equal(res.obs[k, 1], o["player_1"])
            assert res.reward[k, 0] == r["player_0"] and res.reward[k, 1] == r["player_1"]
            assert bool(res.terminated[k]) == te["player_0"]
            assert bool(res.truncated[k]) == tr["player_0"]
            compared += 1
            if te["player_0"] or tr["player_0"]:
                assert rules.OUTCOME_NAMES[int(res.outcome[k])] == info["player_0"]["outcome"]
                running[k] = False
        if not any(running):
            break
    assert compared > 30


def test_env_takes_per_episode_shaping_weights_like_match_batch():
    from poem.sim.arena import SHAPING_TERMS

    g = ant_genotype()
    cfg = SumoConfig(max_steps=60)
    w = np.zeros((2, len(SHAPING_TERMS)))
    w[0, SHAPING_TERMS.index("approach")] = 3.0  # side a: 3× approach; side b: no shaping
    env = SumoEnv((g, g), cfg)
    env.reset(seed=4, options={"weights": w})
    mb = MatchBatch(1, cfg)
    mb.reset([0], [g], [g], [4], weights=w[None])
    rng = np.random.default_rng(0)
    paid = 0.0
    for _ in range(20):
        a = rng.uniform(-1, 1, (1, 2, 8))
        res = mb.step(a)
        _, r, te, tr, info = env.step({"player_0": a[0, 0], "player_1": a[0, 1]})
        assert (r["player_0"], r["player_1"]) == (res.reward[0, 0], res.reward[0, 1])
        assert info["player_1"]["reward_terms"]["approach"] == 0.0
        paid += abs(info["player_0"]["reward_terms"]["approach"])
        if te["player_0"] or tr["player_0"]:
            break
    assert paid > 0
    # the next episode without options: the config's weights again (as a MatchBatch's)
    env.reset(seed=4)
    plain = MatchBatch(1, cfg)
    plain.reset([0], [g], [g], [4])
    a = rng.uniform(-1, 1, (1, 2, 8))
    res = plain.step(a)
    _, r, *_ = env.step({"player_0": a[0, 0], "player_1": a[0, 1]})
    assert (r["player_0"], r["player_1"]) == (res.reward[0, 0], res.reward[0, 1])
    assert res.terms["approach"][0, 1] != 0.0  # side b is shaped again
    with pytest.raises(ValueError, match="weights"):
        env.reset(seed=4, options={"weights": np.zeros(3)})


def test_batch_resets_only_the_given_slots():
    g = ant_genotype()
    mb = MatchBatch(3)
    mb.reset(np.arange(3), [g] * 3, [g] * 3, [0, 1, 2])
    for _ in range(5):
        mb.step(np.zeros((3, 2, 8)))
    before = mb._qpos.copy()
    other = sample_uniform(g, np.random.default_rng(0))
    mb.reset([1], [other], [g], [9])
    assert np.array_equal(mb._qpos[[0, 2]], before[[0, 2]])
    assert mb.steps.tolist() == [5, 0, 5]
    assert mb.models[1] is not mb.models[0]


def test_batch_rejects_bad_input():
    mb = MatchBatch(2)
    g = ant_genotype()
    with pytest.raises(ValueError, match="actions have shape"):
        mb.reset([0, 1], [g, g], [g, g], [0, 1])
        mb.step(np.zeros((2, 8)))
    with pytest.raises(ValueError, match="distinct"):
        mb.reset([0, 0], [g, g], [g, g], [0, 1])


def test_physics_blow_up_is_an_unstable_draw_and_never_crashes():
    g = ant_genotype()
    mb = MatchBatch(2, SumoConfig(max_steps=50))
    mb.reset([0, 1], [g, g], [g, g], [0, 1])
    mb._qvel[0, :] = 1e9  # a diverged state in match 0
    res = mb.step(np.zeros((2, 2, 8)))
    assert res.unstable[0] and res.reason[0] == rules.UNSTABLE and res.outcome[0] == rules.DRAW
    assert res.terminated[0] and np.all(res.reward[0] == 0) and np.all(np.isfinite(res.obs))
    assert not res.unstable[1] and mb.active[1]
    assert mb.n_unstable == 1
    # the finished slot is not stepped again: its rows are zeros (observations too)
    after = mb.step(np.zeros((2, 2, 8)))
    assert np.all(after.obs[0] == 0) and np.isfinite(after.obs).all() and after.obs[1].any()
    assert after.outcome[0] == rules.ONGOING and not after.unstable[0] and mb.n_unstable == 1
    env = SumoEnv(config=SumoConfig(max_steps=50))
    env.reset(seed=0)
    env.data.qvel[:] = np.nan
    _, _, term, _, info = env.step({a: np.zeros(8) for a in env.agents})
    assert info["player_0"]["unstable"] and term["player_0"]


def test_extreme_bodies_and_random_actions_stay_stable():
    """Bodies at the corners of the bounds, random actions: no blow-up, no exception."""
    g = ant_genotype()
    lo, hi = g.bounds
    rng = np.random.default_rng(0)
    n = 8
    corner = lambda: g.from_vector(np.where(rng.random(25) < 0.5, lo, hi))  # noqa: E731
    mb = MatchBatch(n, SumoConfig(max_steps=200))
    mb.reset(np.arange(n), [corner() for _ in range(n)], [corner() for _ in range(n)], np.arange(n))
    unstable = 0
    for t in range(400):
        res = mb.step(rng.uniform(-1, 1, (n, 2, 8)))
        unstable += int(res.unstable.sum())
        done = np.flatnonzero(res.terminated | res.truncated)
        if len(done):
            mb.reset(done, [corner() for _ in done], [corner() for _ in done], done + 100 * t)
    assert unstable == 0


def test_blow_up_with_infinite_quaternion_raises_no_numpy_warning():
    import warnings

    g = ant_genotype()
    mb = MatchBatch(2, SumoConfig())
    mb.reset([0, 1], [g, g], [g, g], [0, 1])
    mb._qpos[0, mb.layout.free_qpos[0] + 3] = np.inf
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = mb.step(np.zeros((2, 2, 8)))
    assert res.unstable.tolist() == [True, False]
    assert np.isfinite(res.obs).all()
