"""Evolution (Algorithm 1, 2, 4; Appendix 7) on hand-made populations."""

import math

import numpy as np
import pytest
from scipy import stats

from poem.genotype import ant_genotype, mutate, sample_uniform
from poem.pbt.evolution import (
    EvolutionConfig,
    eligible_donors,
    eligible_recipients,
    evolve,
    in_warmup,
    inherit_hparams,
    mutate_hparams,
    network_copies,
    pair_recipients_donors,
    select,
)
from poem.pbt.population import Agent, FrozenMap, Population, SubPopulation, init_population

HP = {
    "actor_lr": 3e-4,
    "critic_lr": 1e-3,
    "entropy_cost": 0.01,
    "discount": 0.99,
    "retrace_lambda": 0.95,
    "target_update_period": 100.0,
}
CFG = EvolutionConfig(warmup_frames=1000, eligibility_frames=100, recipient_cooldown_frames=10)
LEVELS = {"actor_lr": 0.1, "entropy_cost": 0.0}  # per-name mutation levels (0: frozen)
FIXED, IMPROVING = SubPopulation.BODY_FIXED, SubPopulation.BODY_IMPROVING


def agent(k, subpop, rating=1000.0, since_inherit=1000, since_evolution=1000, seed=None, hp=HP):
    ref = ant_genotype()
    g = (
        ref
        if subpop == FIXED
        else sample_uniform(ref, np.random.default_rng(k if seed is None else seed))
    )
    return Agent(
        k,
        subpop,
        g,
        hp,
        rating,
        frames=max(since_inherit, since_evolution),
        frames_since_inherit=since_inherit,
        frames_since_evolution=since_evolution,
    )


def four_by_four(ratings=(900, 1000, 1100, 1200, 900, 1000, 1100, 1200)):
    return Population(
        tuple(
            agent(k, FIXED if k < 4 else IMPROVING, rating=float(r)) for k, r in enumerate(ratings)
        )
    )


# ---------------------------------------------------------------------- eligibility
def test_warmup_blocks_evolution():
    pop = four_by_four()
    assert in_warmup(CFG, 999) and not in_warmup(CFG, 1000)
    assert eligible_donors(pop, CFG, 999).size == 0
    assert eligible_recipients(pop, CFG, 999).size == 0
    new, events = evolve(pop, CFG, np.random.default_rng(0), 999)
    assert new == pop and events == []
    assert len(evolve(pop, CFG, np.random.default_rng(0), 1000)[1]) == 8


def test_eligibility_rules_and_cooldown():
    pop = Population(
        (
            agent(0, FIXED, since_inherit=100, since_evolution=10),  # both
            agent(1, FIXED, since_inherit=99, since_evolution=500),  # neither: too few frames
            agent(2, FIXED, since_inherit=500, since_evolution=9),  # donor only: cooling down
            agent(3, IMPROVING, since_inherit=100, since_evolution=100),
        )
    )
    np.testing.assert_array_equal(eligible_donors(pop, CFG, 2000), [0, 2, 3])
    np.testing.assert_array_equal(eligible_recipients(pop, CFG, 2000), [0, 3])
    np.testing.assert_array_equal(eligible_donors(pop, CFG, 2000, FIXED), [0, 2])
    np.testing.assert_array_equal(eligible_recipients(pop, CFG, 2000, IMPROVING), [3])
    pairs = pair_recipients_donors(pop, CFG, np.random.default_rng(0), 2000)
    # agent 0's only possible donor is 2; agent 3 has no other donor in its sub-population
    assert [(p.recipient, p.donor, p.subpop) for p in pairs] == [(0, 2, FIXED)]


def test_cooldown_prevents_reexamination():
    pop = four_by_four()
    pop, events = evolve(pop, CFG, np.random.default_rng(0), 2000)
    assert len(events) == 8 and all(a.frames_since_evolution == 0 for a in pop)
    _, events = evolve(pop, CFG, np.random.default_rng(1), 2000)
    assert events == []  # everyone is cooling down (and the inheritors are not eligible donors)
    pop = pop.add_frames(np.arange(8), 10)
    _, events = evolve(pop, CFG, np.random.default_rng(1), 2000)
    unselected = {a.id for a in pop if a.frames_since_inherit >= 100}
    assert {e.recipient for e in events} == unselected


def test_pairing_uniform_within_subpop_never_self():
    pop = four_by_four()
    counts = np.zeros((8, 8), dtype=np.int64)
    rng = np.random.default_rng(0)
    for _ in range(3000):
        for p in pair_recipients_donors(pop, CFG, rng, 2000):
            assert p.recipient != p.donor
            assert pop[p.recipient].subpop == pop[p.donor].subpop == p.subpop
            counts[p.recipient, p.donor] += 1
    for r in range(8):
        block = range(0, 4) if r < 4 else range(4, 8)
        observed = [counts[r, d] for d in block if d != r]
        assert sum(observed) == 3000
        assert stats.chisquare(observed).pvalue > 1e-3


# ---------------------------------------------------------------------- selection
def rating_gap(p):
    """r_j − r_i that gives i a win probability p."""
    return 400.0 * math.log10(1.0 / p - 1.0)


def test_select_threshold_boundary():
    inherits, p = select(1000.0, 1000.0 + rating_gap(0.45), 0.45)
    assert p == pytest.approx(0.45, abs=1e-12)
    assert select(1000.0, 1000.0 + rating_gap(0.45), p)[0]  # p ≤ threshold inherits
    inherits, p = select(1000.0, 1000.0 + rating_gap(0.4501), 0.45)
    assert p == pytest.approx(0.4501, abs=1e-12) and not inherits
    inherits, p = select(1000.0, 1000.0 + rating_gap(0.4499), 0.45)
    assert inherits
    assert select(1000.0, 1000.0, 0.45) == (False, 0.5)
    with pytest.raises(ValueError, match="threshold"):
        select(1000.0, 1000.0, 1.0)


def test_selection_in_evolve_follows_win_probability():
    pop = four_by_four()
    _, events = evolve(pop, CFG, np.random.default_rng(3), 2000)
    for e in events:
        assert e.win_prob == pytest.approx(
            1 / (1 + 10 ** ((pop[e.donor].rating - pop[e.recipient].rating) / 400))
        )
        assert e.selected == (e.win_prob <= 0.45)
        assert e.copy_network_from == (e.donor if e.selected else None)


# ---------------------------------------------------------------------- inheritance, mutation
def test_hparam_coin_is_fair_binomial():
    h_i = {f"h{k}": 1.0 for k in range(20)}
    h_j = {f"h{k}": 2.0 for k in range(20)}
    rng = np.random.default_rng(0)
    kept = sum(
        sum(v == 1.0 for v in inherit_hparams(h_i, h_j, rng, 0.5).values()) for _ in range(1000)
    )
    assert stats.binomtest(kept, 20_000, 0.5).pvalue > 1e-3
    kept = sum(
        sum(v == 1.0 for v in inherit_hparams(h_i, h_j, rng, 0.8).values()) for _ in range(500)
    )
    assert stats.binomtest(kept, 10_000, 0.8).pvalue > 1e-3
    assert inherit_hparams(h_i, h_j, rng, 1.0) == h_i
    assert inherit_hparams(h_i, h_j, rng, 0.0) == h_j
    with pytest.raises(ValueError, match="differ in names"):
        inherit_hparams({"a": 1.0}, {"b": 1.0}, rng)


def test_hparams_move_by_at_most_their_factor_in_log_space_and_respect_bounds():
    cfg = EvolutionConfig()
    rng = np.random.default_rng(0)
    hp = FrozenMap({**HP, "discount": 0.999, "target_update_period": 1.0})
    ratios = {k: [] for k in hp}
    for _ in range(2000):
        out = mutate_hparams(hp, cfg, rng, perturb=LEVELS)
        assert 0.0 <= out["discount"] < 1.0
        assert 0.0 <= out["retrace_lambda"] < 1.0
        assert out["target_update_period"] >= 1.0
        assert float(out["target_update_period"]).is_integer()
        for k in hp:
            # γ and λ move through 1 − v, the others through v
            ratios[k].append(
                (1 - out[k]) / (1 - hp[k])
                if k in ("discount", "retrace_lambda")
                else out[k] / hp[k]
            )
    # a factor e^u, u ~ U(−ln(1+f), ln(1+f)): in [1/(1+f), 1+f], symmetric in log space
    r = np.log(ratios["actor_lr"])
    assert r.min() >= -math.log(1.1) - 1e-12 and r.max() <= math.log(1.1) + 1e-12
    assert r.max() > 0.95 * math.log(1.1) and r.min() < -0.95 * math.log(1.1)
    assert set(ratios["entropy_cost"]) == {1.0}
    for k in ("critic_lr", "discount", "retrace_lambda"):
        r = np.log(ratios[k])
        assert r.min() >= -math.log(1.2) - 1e-9 and r.max() <= math.log(1.2) + 1e-9, k
        assert abs(np.median(r)) < 0.02, k  # no drift in log space
    tup = mutate_hparams({"target_update_period": 100.0}, cfg, rng)["target_update_period"]
    assert 83.0 <= tup <= 120.0 and tup.is_integer()


def test_linear_hparam_mutation_is_the_old_rule():
    """``hparam_mutation="linear"`` (poem <= 0.3, runs saved before): U(1−f, 1+f), clipped."""
    cfg = EvolutionConfig(hparam_mutation="linear")
    rng = np.random.default_rng(0)
    hp = FrozenMap({**HP, "discount": 0.999})
    ratios = {k: [] for k in hp}
    for _ in range(2000):
        out = mutate_hparams(hp, cfg, rng, perturb=LEVELS)
        assert out["discount"] <= 1.0
        for k in hp:
            ratios[k].append(out[k] / hp[k])
    assert min(ratios["actor_lr"]) >= 0.9 and max(ratios["actor_lr"]) <= 1.1
    assert min(ratios["actor_lr"]) < 0.91
    assert min(ratios["critic_lr"]) < 0.81
    assert max(ratios["discount"]) == pytest.approx(1.0 / 0.999)  # clipped at 1
    # the draws are those of the log rule: one per name, in the mapping's order
    a = mutate_hparams(hp, cfg, np.random.default_rng(5), perturb=LEVELS)
    b = mutate_hparams(hp, EvolutionConfig(), np.random.default_rng(5), perturb=LEVELS)
    assert np.sign(a["actor_lr"] - hp["actor_lr"]) == np.sign(b["actor_lr"] - hp["actor_lr"])


def _chains(cfg, n_chains, n_steps, seed):
    """The values of every hyperparameter of HP after n_steps chained mutations (no selection),
    for n_chains independent chains; checks the bounds after every step."""
    rng = np.random.default_rng(seed)
    end = {k: np.zeros(n_chains) for k in HP}
    for c in range(n_chains):
        h = FrozenMap(HP)
        for _ in range(n_steps):
            h = mutate_hparams(h, cfg, rng)
            if cfg.hparam_mutation == "log":
                assert 0.0 <= h["discount"] < 1.0 and 0.0 <= h["retrace_lambda"] < 1.0, h
                assert h["actor_lr"] > 0 and h["critic_lr"] > 0 and h["entropy_cost"] > 0, h
            assert h["target_update_period"] >= 1 and h["target_update_period"].is_integer()
        for k in HP:
            end[k][c] = h[k]
    return end


@pytest.mark.slow
def test_neutral_hparam_mutation_does_not_drift():
    """1,000 chained mutations without selection: every hyperparameter's median stays at its
    start and nothing leaves its bounds (issue 17; poem <= 0.3's U(0.8, 1.2) rule with a clip
    at 1 took γ from 0.99 to ≈0.55 in 31 generations of neutral selection).

    With f = 0.2 one chain of 1,000 mutations spreads over a factor e^(±3.3) (1 sd), so 200
    chains estimate the median of a rate to ≈ ±0.3 in log space (1 se); γ and λ, perturbed
    through 1 − v, keep their medians within a few percent in value."""
    n_chains, n_steps = 200, 1000
    end = _chains(EvolutionConfig(), n_chains, n_steps, seed=3)
    se = 1.2533 * math.log(1.2) * math.sqrt(n_steps / 3) / math.sqrt(n_chains)
    for k, v0 in HP.items():
        v = end[k]
        above = float(np.mean(v > v0))
        assert 0.38 <= above <= 0.62, (k, above)  # the start is the median: half end above it
        if k in ("discount", "retrace_lambda"):
            assert abs(np.median(v) / v0 - 1) <= (0.02 if k == "discount" else 0.05), k
        elif k != "target_update_period":
            assert abs(math.log(np.median(v) / v0)) <= 4 * se, (k, np.median(v))
    # the old rule fails the same test by far (1,000 steps of E ln U(0.8, 1.2) ≈ −6.8)
    old = _chains(EvolutionConfig(hparam_mutation="linear"), 20, n_steps, seed=3)
    assert np.median(old["discount"]) < 0.5 and np.median(old["retrace_lambda"]) < 0.5
    assert math.log(np.median(old["actor_lr"]) / HP["actor_lr"]) < -10 * se
    assert np.mean(old["actor_lr"] > HP["actor_lr"]) < 0.2


def test_log_mutation_reflects_at_bounds():
    bounds = {
        "perturb": {"actor_lr": 0.5, "discount": 0.5},
        "lower": {"actor_lr": 1e-4, "discount": 0.9},
        "upper": {"actor_lr": 2e-4, "discount": 0.95},
    }
    rng = np.random.default_rng(0)
    h = FrozenMap({"actor_lr": 1.9e-4, "discount": 0.91})
    seen_lr, seen_g = [], []
    for _ in range(3000):
        h = mutate_hparams(h, EvolutionConfig(), rng, **bounds)
        assert 1e-4 <= h["actor_lr"] <= 2e-4 and 0.9 <= h["discount"] <= 0.95
        seen_lr.append(h["actor_lr"])
        seen_g.append(h["discount"])
    # reflection, not a clip: values do not pile up at the bounds
    assert np.mean(np.isclose(seen_lr, 2e-4)) < 0.01 and np.mean(np.isclose(seen_lr, 1e-4)) < 0.01
    assert np.mean(np.isclose(seen_g, 0.95)) < 0.01
    # a reflected walk on a bounded interval fills it (uniform in log space)
    q = np.log(np.asarray(seen_lr) / 1e-4) / math.log(2.0)
    assert 0.35 < float(np.median(q)) < 0.65
    # 0 and γ = 1 are fixed points; a value outside its log domain is an error
    zero = mutate_hparams({"entropy_cost": 0.0, "discount": 1.0}, EvolutionConfig(), rng)
    assert zero == {"entropy_cost": 0.0, "discount": 1.0}
    with pytest.raises(ValueError, match="'actor_lr'.*>= 0"):
        mutate_hparams({"actor_lr": -1e-3}, EvolutionConfig(), rng)


def test_whole_number_hparams_stay_whole_inside_fractional_bounds():
    name = "target_update_period"
    bounds = {"perturb": {name: 0.5}, "lower": {name: 1.5}, "upper": {name: 3.5}}
    rng = np.random.default_rng(0)
    seen = set()
    for start in (1.0, 2.0, 3.0, 4.0):
        for _ in range(200):
            v = mutate_hparams({name: start}, EvolutionConfig(), rng, **bounds)[name]
            assert v.is_integer() and 1.5 <= v <= 3.5, v
            seen.add(v)
    assert seen == {2.0, 3.0}


def test_inherit_copies_donor_body_then_mutates_improving_only():
    pop = four_by_four()
    cfg = EvolutionConfig(eligibility_frames=100, recipient_cooldown_frames=10, body_mutation=0.01)
    new, events = evolve(pop, cfg, np.random.default_rng(11), 2000)
    ref = ant_genotype()
    assert any(e.selected and e.subpop == FIXED for e in events)
    assert any(e.selected and e.subpop == IMPROVING for e in events)
    selected = {e.recipient for e in events if e.selected}
    # a chain j -> i while j itself inherits: i must still get j's pre-event state
    assert any(e.selected and e.donor in selected for e in events)
    for e in events:
        before = pop[e.recipient]
        after = new[e.recipient]
        donor_v = pop[e.donor].genotype.to_vector()  # pre-event donor (snapshot semantics)
        assert np.array_equal(after.genotype.to_vector(), np.array(e.genotype_after))
        if e.subpop == FIXED or not e.selected:
            assert after.genotype == before.genotype
            if e.subpop == FIXED:
                assert after.genotype == ref
        else:
            v = after.genotype.to_vector()
            assert np.all(np.abs(v - donor_v) <= 0.01 * np.abs(donor_v) + 1e-12)
            assert not np.array_equal(v, donor_v)  # mutated
        if e.selected:
            for k, val in after.hparams.items():
                source = pop[e.donor] if k in e.hparams_from_donor else before
                # integer hparams may move by a rounding half-step more than the factor
                tol = 0.5 / source.hparams[k] if k == "target_update_period" else 1e-12
                assert abs(val / source.hparams[k] - 1) <= 0.2 + tol


def test_counters_rating_and_lineage_after_event():
    pop = Population(
        (
            agent(0, IMPROVING, rating=900.0),
            agent(1, IMPROVING, rating=1200.0),
        )
    )
    pop = pop.replace_agent(pop[1].replace(generation=3))
    cfg = EvolutionConfig(eligibility_frames=100, recipient_cooldown_frames=10)
    new, events = evolve(pop, cfg, np.random.default_rng(0), 5000)
    by_r = {e.recipient: e for e in events}
    assert by_r[0].selected and not by_r[1].selected
    a0, a1 = new[0], new[1]
    assert a0.frames_since_inherit == 0 and a0.frames_since_evolution == 0
    assert a0.frames == pop[0].frames  # never reset
    assert a0.rating == 1200.0 == by_r[0].rating_after  # the donor's
    assert a0.generation == 4 == by_r[0].generation_after and a0.parents == (0, 1)
    assert by_r[0].recipient_generation == 0 and by_r[0].donor_generation == 3
    # examined but not selected: only the cool-down counter restarts
    assert a1.frames_since_evolution == 0
    assert a1.frames_since_inherit == pop[1].frames_since_inherit
    assert a1.rating == 1200.0 and a1.generation == 3 and a1.parents == ()
    assert by_r[0].hparams_before == pop[0].hparams and by_r[0].hparams_after == a0.hparams
    assert by_r[0].body_before == pop[0].body_id and by_r[0].body_after == a0.body_id
    recipients, donors = network_copies(events)
    np.testing.assert_array_equal(recipients, [0])
    np.testing.assert_array_equal(donors, [1])


def test_body_fixed_never_changes_and_caps_hold_over_many_events():
    rng = np.random.default_rng(0)
    pop = init_population(4, 4, HP, rng)
    cfg = EvolutionConfig(eligibility_frames=10, recipient_cooldown_frames=5, body_mutation=0.05)
    ref = ant_genotype()
    lo, hi = ref.bounds
    n_selected = 0
    for step in range(150):
        pop = pop.add_frames(np.arange(8), 10)
        # random game results so that ratings move around
        r = pop.ratings() + rng.normal(0, 40, 8)
        pop = pop.with_ratings(r)
        pop, events = evolve(pop, cfg, rng, 10 * (step + 1))
        n_selected += sum(e.selected for e in events)
    assert n_selected > 100
    for a in pop.by_subpop(FIXED):
        assert a.genotype == ref
    for a in pop.by_subpop(IMPROVING):
        v = a.genotype.to_vector()
        assert np.all(v >= lo - 1e-12) and np.all(v <= hi + 1e-12)
    # many mutations pile up at the caps rather than crossing them
    g = ref
    for _ in range(2000):
        g = mutate(g, rng, 0.05)
    v = g.to_vector()
    assert np.all(v >= lo) and np.all(v <= hi)


def test_evolve_is_deterministic():
    pop = four_by_four()
    a = evolve(pop, CFG, np.random.default_rng(42), 2000)
    b = evolve(pop, CFG, np.random.default_rng(42), 2000)
    assert a == b
    c = evolve(pop, CFG, np.random.default_rng(43), 2000)
    assert c != a


# ---------------------------------------------------------------------- config
@pytest.mark.parametrize(
    ("kwargs", "msg"),
    [
        ({"threshold": 0.0}, "threshold"),
        ({"threshold": 1.0}, "threshold"),
        ({"threshold": 1.5}, "threshold"),
        ({"coin_bias": -0.1}, "coin_bias"),
        ({"body_mutation": 1.0}, "body_mutation"),
        ({"default_hparam_perturb": 1.0}, "default_hparam_perturb"),
        ({"hparam_mutation": "multiply"}, "hparam_mutation"),
        ({"eligibility_frames": -1}, "eligibility_frames"),
        ({"warmup_frames": 1.5}, "warmup_frames"),
    ],
)
def test_config_validation(kwargs, msg):
    with pytest.raises(ValueError, match=msg):
        EvolutionConfig(**kwargs)


def test_config_defaults_are_the_papers_and_round_trip():
    cfg = EvolutionConfig(eligibility_frames=1e8, default_hparam_perturb=0.1)
    assert cfg.eligibility_frames == 100_000_000 and isinstance(cfg.eligibility_frames, int)
    assert cfg.recipient_cooldown_frames == 4_000_000
    assert cfg.threshold == 0.45 and cfg.body_mutation == 0.01 and cfg.coin_bias == 0.5
    assert EvolutionConfig.from_dict(cfg.to_dict()) == cfg
    assert hash(cfg) == hash(EvolutionConfig.from_dict(cfg.to_dict()))
    with pytest.raises(ValueError, match="unknown keys"):
        EvolutionConfig.from_dict({"treshold": 0.4})


def test_configs_saved_before_the_log_mutation_resume_with_the_old_rule():
    """A run saved by poem <= 0.3 (a complete evolution section without hparam_mutation)
    loads with the rule it trained with; a partial section (a user's YAML) gets the new one."""
    from poem import configtools, experiment

    data = configtools.to_dict(experiment.preset("smoke"))
    assert data["league"]["evolution"]["hparam_mutation"] == "log"
    del data["league"]["evolution"]["hparam_mutation"]
    assert experiment.from_dict(data).league.evolution.hparam_mutation == "linear"
    data["league"]["evolution"] = {"threshold": 0.4}
    assert experiment.from_dict(data).league.evolution.hparam_mutation == "log"


@pytest.mark.parametrize("mode", ["log", "linear"])
def test_neutral_selection_keeps_the_horizon(mode):
    """The issue's smoke run without the training: 2 + 2 agents, every eligible recipient
    inherits (threshold 0.999), 31 generations, 20 seeds. The log rule keeps the median γ
    ≥ 0.97 and λ ≥ 0.85 (measured on that run: 0.988 and 0.954); poem ≤ 0.3's rule lost them
    (γ 0.53–0.56 there)."""
    cfg = EvolutionConfig(
        eligibility_frames=10, recipient_cooldown_frames=5, threshold=0.999, hparam_mutation=mode
    )
    gammas, lambdas = [], []
    for seed in range(20):
        rng = np.random.default_rng(seed)
        pop = init_population(2, 2, HP, rng)
        for step in range(31):
            pop = pop.add_frames(np.arange(4), 10)
            pop = pop.with_ratings(1000 + rng.normal(0, 30, 4))
            pop, events = evolve(pop, cfg, rng, 10 * (step + 1))
            assert all(e.selected for e in events)
        gammas += [a.hparams["discount"] for a in pop]
        lambdas += [a.hparams["retrace_lambda"] for a in pop]
    if mode == "log":
        assert np.median(gammas) >= 0.97 and np.median(lambdas) >= 0.85
        assert max(gammas) < 1.0 and max(lambdas) < 1.0
    else:
        assert np.median(gammas) < 0.97 and np.median(lambdas) < 0.85


def test_one_hyperparameter_spec_feeds_every_site():
    from poem.experiment import HParamsConfig
    from poem.learner.config import HPARAM_SPEC, HParams, default_hparams
    from poem.pbt import evolution
    from poem.viz.plots import LOG_HPARAMS

    assert list(HPARAM_SPEC) == list(HParams._fields)
    assert [f for f in HParamsConfig.__dataclass_fields__] == list(HPARAM_SPEC)
    assert dict(evolution.DEFAULT_HPARAM_LOWER) == {
        "discount": 0.0,
        "retrace_lambda": 0.0,
        "target_update_period": 1.0,
    }
    assert dict(evolution.DEFAULT_HPARAM_UPPER) == {"discount": 1.0, "retrace_lambda": 1.0}
    assert evolution.DEFAULT_INTEGER_HPARAMS == ("target_update_period",)
    assert evolution.DEFAULT_COMPLEMENT_HPARAMS == ("discount", "retrace_lambda")
    assert set(LOG_HPARAMS) == {"actor_lr", "critic_lr", "entropy_cost", "target_update_period"}
    hp = default_hparams(3, discount=0.9)
    assert str(hp.target_update_period.dtype) == "int32" and float(hp.discount[0]) == pytest.approx(
        0.9
    )
    assert float(hp.entropy_cost[1]) == pytest.approx(HPARAM_SPEC["entropy_cost"].default)
    with pytest.raises(ValueError, match="unknown hyperparameters"):
        default_hparams(2, discout=0.9)
