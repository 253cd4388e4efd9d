"""TrainingState: a run's state as data, through the checkpoint format and back."""

import dataclasses

import jax
import numpy as np
import pytest

from poem import experiment
from poem.errors import UserError
from poem.store.checkpoint import load_checkpoint, save_checkpoint
from poem.train.loop import Trainer
from poem.train.state import STREAMS, TrainingState, decode_agents, seed_streams


def _leaves(learner):
    return [np.asarray(x) for x in jax.tree_util.tree_leaves(learner)]


def _equal(a: TrainingState, b: TrainingState) -> None:
    assert a.counters == b.counters
    assert a.population == b.population
    assert {n: a.rngs[n] for n in STREAMS} == {n: b.rngs[n] for n in STREAMS}
    assert np.array_equal(a.key_act, b.key_act)
    assert a.warm_started == b.warm_started and a.wall_time == b.wall_time
    assert all(
        np.array_equal(x, y) for x, y in zip(_leaves(a.learner), _leaves(b.learner), strict=True)
    )


def test_a_new_state_survives_the_checkpoint_format(tmp_path):
    cfg = experiment.resolve("smoke", None, [])
    state = TrainingState.initial(cfg)
    state = dataclasses.replace(
        state,
        counters=dataclasses.replace(state.counters, step=7, total_frames=28, owed=3.5),
        warm_started=True,
        wall_time=12.5,
    )
    path = save_checkpoint(tmp_path / "ck", 1, state.to_payload(), meta=state.meta)
    ck = load_checkpoint(path)
    assert ck.meta["total_frames"] == 28
    _equal(state, TrainingState.from_payload(ck.payload, cfg, ck.meta, str(path)))


@pytest.mark.slow
def test_a_trained_state_survives_the_checkpoint_format(tmp_path):
    cfg = experiment.resolve("smoke", None, ["league.total_frames=600", "run.save_replay=true"])
    trainer = Trainer.create(cfg, tmp_path / "run", quiet=True)
    trainer.run()
    state = trainer.state
    assert state.counters.total_frames >= 600 and state.replay is not None
    path = save_checkpoint(tmp_path / "ck", 1, state.to_payload(), meta=state.meta)
    ck = load_checkpoint(path)
    back = TrainingState.from_payload(ck.payload, cfg, ck.meta, str(path))
    _equal(state, back)
    assert back.curriculum == state.curriculum
    assert all(np.array_equal(back.replay[k], v) for k, v in state.replay.items())
    # the copy is a snapshot: the trainer's counters going on do not change it
    trainer.counters.step += 1
    assert state.counters.step == back.counters.step != trainer.counters.step


@pytest.mark.slow  # 10-30 s; the default tier must stay under 5 min on 2 cores
def test_the_initial_state_is_a_function_of_the_seed():
    cfg = experiment.resolve("smoke", None, [])
    a, b = TrainingState.initial(cfg), TrainingState.initial(cfg)
    _equal(a, b)
    other = dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, seed=1))
    c = TrainingState.initial(other)
    assert not np.array_equal(a.key_act, c.key_act)
    assert a.rngs["bodies"] != c.rngs["bodies"]
    # every stream is its own: no two share a state
    states = [str(a.rngs[n]) for n in STREAMS]
    assert len(set(states)) == len(STREAMS)
    assert seed_streams(0).warm_start.entropy == seed_streams(0).warm_start.entropy


def test_a_payload_without_an_entry_is_refused_by_name():
    cfg = experiment.resolve("smoke", None, [])
    payload = TrainingState.initial(cfg).to_payload()
    del payload["rng_replay"]
    with pytest.raises(UserError, match="ck: no 'rng_replay' entry"):
        TrainingState.from_payload(payload, cfg, source="ck")


def test_agents_of_another_size_are_refused():
    cfg = experiment.resolve("smoke", None, [])
    payload = TrainingState.initial(cfg).to_payload()
    bigger = experiment.resolve("smoke", None, ["league.n_body_fixed=3"])
    payload["population"] = TrainingState.initial(bigger).to_payload()["population"]
    with pytest.raises(UserError, match="learner holds 4 agents but the population 5"):
        decode_agents(payload, cfg, "ck")
    payload["learner"] = payload["learner"][:100]
    with pytest.raises(UserError, match="corrupt or unreadable learner checkpoint 'ck/learner'"):
        decode_agents(payload, cfg, "ck")
