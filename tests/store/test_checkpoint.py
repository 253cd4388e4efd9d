"""Atomic checkpoints: round trips, half-written / corrupt detection, pruning, rng state."""

import json
import os

import numpy as np
import pytest

from poem.pbt.population import init_population, population_from_dict, population_to_dict
from poem.store import (
    CheckpointWarning,
    checkpoint_path,
    keep_last,
    latest_checkpoint,
    list_checkpoints,
    load_checkpoint,
    read_manifest,
    rng_from_state,
    rng_state,
    save_checkpoint,
)


def payload(seed=0):
    rng = np.random.default_rng(seed)
    rng.random(10)
    pop = init_population(1, 2, {"lr": 1e-3}, np.random.default_rng(seed))
    return {
        "blob": b"\x00\x01learner-bytes",
        "ratings": np.array([1000.0, 1016.5, 983.5]),
        "params": {"layer0/w": np.ones((3, 4), np.float32), "layer0/b": np.arange(4)},
        "state": {"step": 7, "match_id": 41, "frames": [1, 2], "nan": float("nan"), "x": None},
        "rng": rng,
        "population": population_to_dict(pop),
    }


def test_round_trip_of_every_kind(tmp_path):
    p = payload()
    path = save_checkpoint(tmp_path, 12, p, meta={"total_frames": 1234, "last_match_id": 41})
    assert path == tmp_path / "ckpt-000000000012" == checkpoint_path(tmp_path, 12)
    assert not (tmp_path / "ckpt-000000000012.tmp").exists()
    manifest = read_manifest(path)
    kinds = {k: e["kind"] for k, e in manifest["entries"].items()}
    assert kinds == {
        "blob": "bytes",
        "ratings": "npy",
        "params": "npz",
        "state": "json",
        "rng": "rng",
        "population": "json",
    }
    assert manifest["step"] == 12 and manifest["format_version"] == 1
    ck = load_checkpoint(path)
    assert ck.step == 12 and ck.meta == {"total_frames": 1234, "last_match_id": 41}
    out = ck.payload
    assert out["blob"] == p["blob"]
    np.testing.assert_array_equal(out["ratings"], p["ratings"])
    assert set(out["params"]) == {"layer0/w", "layer0/b"}
    assert out["params"]["layer0/w"].dtype == np.float32
    np.testing.assert_array_equal(out["params"]["layer0/b"], np.arange(4))
    assert out["state"]["match_id"] == 41 and np.isnan(out["state"]["nan"])
    assert population_from_dict(out["population"]) == population_from_dict(p["population"])
    # the restored generator continues exactly where the saved one stopped
    np.testing.assert_array_equal(out["rng"].random(5), p["rng"].random(5))


@pytest.mark.parametrize("bitgen", ["PCG64", "MT19937", "Philox", "SFC64"])
def test_rng_state_json_round_trip(bitgen):
    g = np.random.Generator(getattr(np.random, bitgen)(3))
    g.normal(size=7)
    state = json.loads(json.dumps(rng_state(g)))
    h = rng_from_state(state)
    np.testing.assert_array_equal(h.integers(0, 1 << 30, 20), g.integers(0, 1 << 30, 20))
    with pytest.raises(ValueError, match="unknown bit generator"):
        rng_from_state({"bit_generator": "Nope"})
    assert rng_from_state(g) is g  # a Generator (as loaded from a payload) passes through


def test_latest_skips_half_written_and_corrupt(tmp_path):
    for step in (1, 2, 3):
        save_checkpoint(tmp_path, step, {"x": np.full(3, step)})
    # a save of step 4 that crashed before its rename
    tmp = tmp_path / "ckpt-000000000004.tmp"
    tmp.mkdir()
    (tmp / "x.npy").write_bytes(b"partial")
    # step 3: one byte flipped on disk
    f3 = checkpoint_path(tmp_path, 3) / "x.npy"
    data = bytearray(f3.read_bytes())
    data[-1] ^= 0xFF
    f3.write_bytes(bytes(data))
    # step 2: manifest missing
    os.remove(checkpoint_path(tmp_path, 2) / "MANIFEST.json")
    with pytest.warns(CheckpointWarning) as record:
        latest = latest_checkpoint(tmp_path)
    assert latest == checkpoint_path(tmp_path, 1)
    messages = [str(w.message) for w in record]
    assert any("ckpt-000000000004.tmp" in m and "half-written" in m for m in messages)
    assert any("ckpt-000000000003" in m and "corrupt" in m for m in messages)
    assert any("ckpt-000000000002" in m and "MANIFEST.json" in m for m in messages)
    with pytest.raises(ValueError, match=r"x\.npy.*corrupt"):
        load_checkpoint(checkpoint_path(tmp_path, 3))
    with pytest.raises(ValueError, match="MANIFEST.json.*missing"):
        load_checkpoint(checkpoint_path(tmp_path, 2))
    np.testing.assert_array_equal(load_checkpoint(latest).payload["x"], [1, 1, 1])


def test_missing_file_and_bad_manifest_detected(tmp_path):
    path = save_checkpoint(tmp_path, 5, {"a": b"1", "b": b"2"})
    os.remove(path / "b.bin")
    with pytest.raises(ValueError, match=r"b\.bin.*missing"):
        load_checkpoint(path)
    (path / "MANIFEST.json").write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        load_checkpoint(path)
    with pytest.raises(ValueError, match="does not exist"):
        load_checkpoint(tmp_path / "ckpt-000000000099")


def test_only_data_is_stored_and_read(tmp_path):
    """No pickle: a value that is not data is refused by name before anything is written, and a
    manifest naming another kind (such as poem <= 0.4's ``pickle``) is refused by name."""
    with pytest.raises(ValueError, match=r"entry 'tuple_thing' is a tuple"):
        save_checkpoint(tmp_path, 1, {"ok": b"1", "tuple_thing": (1, "a")})
    assert not any(tmp_path.iterdir())  # nothing written
    path = save_checkpoint(tmp_path, 2, {"ok": b"1", "code": b"x"})
    manifest = json.loads((path / "MANIFEST.json").read_text())
    manifest["entries"]["code"]["kind"] = "pickle"
    (path / "MANIFEST.json").write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match=r"entry 'code' is of kind 'pickle'.*never runs code"):
        load_checkpoint(path)


def test_verify_named_entries_only(tmp_path):
    """Readers that need a few entries verify those: a damaged replay file does not hide the
    checkpoint from them, while a full verification still skips it."""
    path = save_checkpoint(tmp_path, 3, {"learner": b"weights", "replay": np.zeros(100)})
    f = path / "replay.npy"
    data = bytearray(f.read_bytes())
    data[-1] ^= 0xFF
    f.write_bytes(bytes(data))
    assert latest_checkpoint(tmp_path, entries=("learner", "population")) == path
    with pytest.warns(CheckpointWarning, match="replay.npy"):
        assert latest_checkpoint(tmp_path) is None


def test_latest_none_when_empty_or_missing(tmp_path):
    assert latest_checkpoint(tmp_path) is None
    assert latest_checkpoint(tmp_path / "missing") is None
    (tmp_path / "notes.txt").write_text("ignored")
    (tmp_path / "other-dir").mkdir()
    assert latest_checkpoint(tmp_path) is None


def test_step_collision_and_overwrite(tmp_path):
    save_checkpoint(tmp_path, 1, {"v": b"old"})
    with pytest.raises(ValueError, match="already exists"):
        save_checkpoint(tmp_path, 1, {"v": b"new"})
    save_checkpoint(tmp_path, 1, {"v": b"new"}, overwrite=True)
    assert load_checkpoint(checkpoint_path(tmp_path, 1)).payload["v"] == b"new"
    assert [p.name for p in tmp_path.iterdir()] == ["ckpt-000000000001"]


def test_stale_tmp_from_a_crash_is_replaced(tmp_path):
    stale = tmp_path / "ckpt-000000000007.tmp"
    stale.mkdir()
    (stale / "junk").write_text("x")
    path = save_checkpoint(tmp_path, 7, {"v": b"ok"})
    assert not stale.exists() and sorted(p.name for p in path.iterdir()) == [
        "MANIFEST.json",
        "v.bin",
    ]


@pytest.mark.parametrize("key", ["../evil", "", "MANIFEST.json", ".hidden", "a b"])
def test_bad_keys_rejected(tmp_path, key):
    with pytest.raises(ValueError, match="payload key"):
        save_checkpoint(tmp_path, 0, {key: b"x"})


def test_keep_last(tmp_path):
    for step in range(1, 6):
        save_checkpoint(tmp_path, step, {"v": np.array([step])})
    (tmp_path / "ckpt-000000000002.tmp").mkdir()
    os.remove(checkpoint_path(tmp_path, 5) / "v.npy")
    removed = keep_last(tmp_path, 2)
    # step 5 is corrupt (not counted, newer than the kept ones: left alone); 4 and 3 are kept
    assert [p.name for p in removed] == [
        "ckpt-000000000001",
        "ckpt-000000000002",
        "ckpt-000000000002.tmp",
    ]
    assert [p.name for p in list_checkpoints(tmp_path)] == [
        "ckpt-000000000003",
        "ckpt-000000000004",
        "ckpt-000000000005",
    ]
    with pytest.warns(CheckpointWarning):
        assert latest_checkpoint(tmp_path) == checkpoint_path(tmp_path, 4)
    with pytest.raises(ValueError, match="n must be"):
        keep_last(tmp_path, 0)
