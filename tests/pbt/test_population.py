"""Population data: initialisation (§3, Appendix 7.1), counters, immutability, serialisation."""

import dataclasses
import pickle

import numpy as np
import pytest

from poem.genotype import ant_genotype
from poem.pbt.population import (
    Agent,
    FrozenMap,
    Population,
    SubPopulation,
    init_population,
    population_from_dict,
    population_to_dict,
)

HP = {
    "actor_lr": 3e-4,
    "critic_lr": 3e-4,
    "entropy_cost": 0.01,
    "discount": 0.99,
    "retrace_lambda": 0.95,
    "target_update_period": 100.0,
}


def make(seed=0, n_fixed=3, n_improving=4):
    return init_population(n_fixed, n_improving, HP, np.random.default_rng(seed))


def test_init_layout():
    pop = make()
    ref = ant_genotype()
    assert len(pop) == 7
    assert [a.id for a in pop] == list(range(7))
    assert pop.subpops() == (SubPopulation.BODY_FIXED,) * 3 + (SubPopulation.BODY_IMPROVING,) * 4
    assert all(a.genotype == ref for a in pop.by_subpop("body_fixed"))
    improving = pop.by_subpop(SubPopulation.BODY_IMPROVING)
    lo, hi = ref.bounds
    for a in improving:
        v = a.genotype.to_vector()
        assert np.all(v >= lo - 1e-12) and np.all(v <= hi + 1e-12)
        assert a.genotype != ref
    assert len({a.body_id for a in improving}) == 4
    for a in pop:
        assert a.hparams == HP and a.rating == 1000.0
        assert (a.frames, a.frames_since_inherit, a.frames_since_evolution) == (0, 0, 0)
        assert a.generation == 0 and a.parents == ()
    np.testing.assert_array_equal(pop.ratings(), np.full(7, 1000.0))
    np.testing.assert_array_equal(pop.ids("body_improving"), [3, 4, 5, 6])


def test_init_is_deterministic():
    assert make(5) == make(5)
    assert make(5) != make(6)


def test_add_frames_accumulates_repeated_ids():
    pop = make().add_frames([0, 2, 0], [10, 5, 7])
    assert pop[0].frames == 17 and pop[0].frames_since_inherit == 17
    assert pop[0].frames_since_evolution == 17
    assert pop[2].frames == 5 and pop[1].frames == 0
    pop2 = pop.add_frames(np.arange(7), 3)
    assert pop2[1].frames == 3 and pop2[0].frames == 20


@pytest.mark.parametrize(("ids", "counts"), [([9], [1]), ([0], [-1]), ([0, 1], [1])])
def test_add_frames_validation(ids, counts):
    with pytest.raises(ValueError):
        make().add_frames(ids, counts)


def test_replace_agent_and_ratings():
    pop = make()
    new = pop.replace_agent(pop[2].replace(rating=1234.0))
    assert new[2].rating == 1234.0 and pop[2].rating == 1000.0
    r = np.arange(7, dtype=float)
    np.testing.assert_array_equal(pop.with_ratings(r).ratings(), r)
    with pytest.raises(ValueError, match="shape"):
        pop.with_ratings([1.0])


def test_population_ids_must_match_positions():
    a = make()[1]
    with pytest.raises(ValueError, match="ids must equal positions"):
        Population((a,))


def test_agent_validation_and_immutability():
    g = ant_genotype()
    with pytest.raises(ValueError, match="subpop"):
        Agent(0, "other", g, HP, 1000.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="rating"):
        Agent(0, SubPopulation.BODY_FIXED, g, HP, float("nan"))
    with pytest.raises(ValueError, match="frames"):
        Agent(0, SubPopulation.BODY_FIXED, g, HP, 1000.0, frames=-1)
    a = Agent(0, "body_fixed", g, HP, 1000.0)  # type: ignore[arg-type]
    assert a.subpop is SubPopulation.BODY_FIXED
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.rating = 3.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        a.hparams["actor_lr"] = 1.0  # type: ignore[index]
    hp = dict(HP)
    b = Agent(0, SubPopulation.BODY_FIXED, g, hp, 1000.0)
    hp["actor_lr"] = 9.0
    assert b.hparams["actor_lr"] == 3e-4  # copied, not aliased


def test_frozen_map():
    m = FrozenMap({"b": 1, "a": 2.5})
    assert list(m) == ["b", "a"] and m == {"a": 2.5, "b": 1.0}
    assert hash(m) == hash(FrozenMap({"a": 2.5, "b": 1.0}))
    assert pickle.loads(pickle.dumps(m)) == m
    assert m.replace(a=0.0)["a"] == 0.0 and m["a"] == 2.5
    with pytest.raises(ValueError):
        FrozenMap({"x": "1"})  # type: ignore[dict-item]


def test_serialisation_round_trips():
    pop = make().add_frames([1, 4], [11, 22])
    pop = pop.replace_agent(pop[4].replace(generation=2, parents=(4, 5), rating=1010.5))
    assert population_from_dict(population_to_dict(pop)) == pop
    assert pickle.loads(pickle.dumps(pop)) == pop
    with pytest.raises(ValueError, match="agents\\[0\\]"):
        population_from_dict({"agents": [{"id": 0}]})
