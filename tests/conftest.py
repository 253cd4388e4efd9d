"""Fixtures shared by every test package."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def smoke_run(tmp_path_factory) -> Path:
    """One `smoke`-preset training run per test session (≈20 s), shared read-only.

    Tests that write into a run directory (reports, evaluations, the coalition cache) work on a
    copy of it.
    """
    from poem import experiment
    from poem.train.loop import Trainer

    out = tmp_path_factory.mktemp("shared") / "smoke"
    Trainer.create(experiment.resolve("smoke", None, []), out, quiet=True).run()
    return out
