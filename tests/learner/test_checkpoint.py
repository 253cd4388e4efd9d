"""Checkpoint round trip (identical actions and next updates) and corrupt-file handling."""

import json
import os

import jax
import numpy as np
import pytest

from poem import learner

from .toy import random_batch, toy_config, toy_hparams

CONFIG = toy_config()


def leaves_equal(a, b):
    return all(
        np.array_equal(x, y) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True)
    )


@pytest.fixture(scope="module")
def trained():
    rng = np.random.default_rng(0)
    state = learner.init(jax.random.key(1), CONFIG, 2, toy_hparams(2))
    state = learner.update_normalizer(
        state, rng.integers(0, 2, 64), rng.normal(size=(64, 2)).astype(np.float32)
    )
    for _ in range(3):
        state, _ = learner.update(state, random_batch(rng, CONFIG, 2))
    return state


def test_round_trip_gives_identical_actions_and_updates(trained, tmp_path):
    path = tmp_path / "learner.npz"
    learner.save(trained, path)
    assert sorted(os.listdir(tmp_path)) == ["learner.npz"]  # no temporary file left behind
    restored = learner.load(path, CONFIG)
    assert restored.config == trained.config
    assert jax.tree.structure(restored) == jax.tree.structure(trained)
    assert leaves_equal(restored, trained)

    ids = np.array([0, 1, 1, 0] * 4)  # 16 rows: the act shape compiled by the other tests
    obs = np.random.default_rng(1).normal(size=(16, 2)).astype(np.float32)
    for deterministic in (True, False):
        a = learner.act(trained, ids, obs, jax.random.key(5), deterministic)
        b = learner.act(restored, ids, obs, jax.random.key(5), deterministic)
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[1], b[1])

    batch = random_batch(np.random.default_rng(2), CONFIG, 2)
    next_a, metrics_a = learner.update(trained, batch)
    next_b, metrics_b = learner.update(restored, batch)
    assert leaves_equal(next_a, next_b)
    assert leaves_equal(metrics_a, metrics_b)
    # The optimiser state is restored too (an update from a fresh Adam state would differ).
    assert int(restored.actor_opt_state.count[0]) == 3


def test_save_overwrites_atomically(trained, tmp_path):
    path = tmp_path / "learner.npz"
    learner.save(learner.init(jax.random.key(9), CONFIG, 2), path)
    learner.save(trained, path)
    assert leaves_equal(learner.load(path), trained)


def test_corrupt_files_raise_value_error_naming_the_path(trained, tmp_path):
    path = tmp_path / "learner.npz"
    learner.save(trained, path)
    data = path.read_bytes()

    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="truncated.npz"):
        learner.load(truncated)

    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a checkpoint at all" * 10)
    with pytest.raises(ValueError, match="garbage.npz"):
        learner.load(garbage)

    flipped = tmp_path / "flipped.npz"
    buf = bytearray(data)
    middle = len(buf) // 2
    buf[middle : middle + 16] = bytes(b ^ 0xFF for b in buf[middle : middle + 16])
    flipped.write_bytes(bytes(buf))
    with pytest.raises(ValueError, match="flipped.npz"):
        learner.load(flipped)

    with pytest.raises(FileNotFoundError):
        learner.load(tmp_path / "missing.npz")

    other = toy_config(actor_hidden=(16, 16))
    with pytest.raises(ValueError, match="learner.npz"):
        learner.load(path, other)


POEM_0_5_FIELDS = {
    "init_scale": 0.5,
    "normalize_observations": True,
    "obs_clip": 5.0,
    "obs_std_floor": 0.01,
    "max_grad_norm": 40.0,
    "adam_b1": 0.9,
    "adam_b2": 0.999,
    "adam_eps": 1e-08,
}
"""The fields poem 0.6 removed, as every learner checkpoint of poem <= 0.5 holds them."""


def _with_config_fields(src, dst, **fields):
    """A copy of the checkpoint ``src`` at ``dst`` whose saved config has ``fields`` added."""
    with np.load(src) as npz:
        arrays = {k: npz[k] for k in npz.files}
    meta = json.loads(bytes(arrays["__meta__"]).decode("utf-8"))
    meta["config"].update(fields)
    arrays["__meta__"] = np.frombuffer(json.dumps(meta).encode("utf-8"), np.uint8)
    np.savez(dst, **arrays)


def test_a_poem_0_5_checkpoint_loads_and_a_removed_setting_is_refused(trained, tmp_path):
    path = tmp_path / "learner.npz"
    learner.save(trained, path)
    old = tmp_path / "old.npz"
    _with_config_fields(path, old, **POEM_0_5_FIELDS)
    assert leaves_equal(learner.load(old, CONFIG), trained)
    changed = tmp_path / "changed.npz"
    _with_config_fields(path, changed, **{**POEM_0_5_FIELDS, "obs_clip": 3.0})
    with pytest.raises(ValueError, match="obs_clip: 3.0 is a setting poem 0.6 removed"):
        learner.load(changed)


def test_learner_config_from_dict_drops_the_removed_fields_only_at_their_old_values():
    saved = {**CONFIG.to_dict(), **POEM_0_5_FIELDS}
    assert learner.LearnerConfig.from_dict(saved) == CONFIG
    for name, value in [("normalize_observations", False), ("adam_eps", 1e-6)]:
        with pytest.raises(ValueError, match=f"LearnerConfig.{name}: .* poem 0.6 removed"):
            learner.LearnerConfig.from_dict({**saved, name: value})
    with pytest.raises(ValueError, match="unknown fields"):
        learner.LearnerConfig.from_dict({**saved, "no_such_field": 1})
