"""Fixtures shared by every test package."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def smoke_trained(tmp_path_factory, worker_id):
    """The one `smoke`-preset training run of a test session (≈20 s): (run directory, its
    summary: ``total_frames``, ``matches``, ``evolution_events`` and the final ``population``),
    shared read-only. Under pytest-xdist the first worker to need it trains it and the others
    wait for it (a file lock), so the session trains it once.

    Tests that write into a run directory (reports, evaluations, the coalition cache) work on a
    copy of it.
    """
    import fcntl
    import json
    import types

    from poem import experiment
    from poem.pbt.population import population_from_dict
    from poem.store.checkpoint import latest_checkpoint, read_entry
    from poem.train.loop import Trainer

    base = tmp_path_factory.getbasetemp()
    shared = (base if worker_id == "master" else base.parent) / "shared-smoke"
    shared.mkdir(exist_ok=True)
    out, facts = shared / "smoke", shared / "summary.json"
    with open(shared / "lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not facts.exists():
            s = Trainer.create(experiment.resolve("smoke", None, []), out, quiet=True).run()
            keys = ("total_frames", "matches", "evolution_events")
            facts.write_text(json.dumps({k: getattr(s, k) for k in keys}))
    ckpt = latest_checkpoint(out / "checkpoints")
    population = population_from_dict(read_entry(ckpt, "population"))
    return out, types.SimpleNamespace(**json.loads(facts.read_text()), population=population)


@pytest.fixture(scope="session")
def smoke_run(smoke_trained) -> Path:
    """The directory of :func:`smoke_trained`'s run."""
    return smoke_trained[0]
