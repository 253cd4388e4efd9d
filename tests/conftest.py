"""Fixtures shared by every test package."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def smoke_trained(tmp_path_factory):
    """The one `smoke`-preset training run of a test session (≈20 s): (run directory, the
    :class:`~poem.train.reporting.Summary` its training returned), shared read-only.

    Tests that write into a run directory (reports, evaluations, the coalition cache) work on a
    copy of it.
    """
    from poem import experiment
    from poem.train.loop import Trainer

    out = tmp_path_factory.mktemp("shared") / "smoke"
    summary = Trainer.create(experiment.resolve("smoke", None, []), out, quiet=True).run()
    return out, summary


@pytest.fixture(scope="session")
def smoke_run(smoke_trained) -> Path:
    """The directory of :func:`smoke_trained`'s run."""
    return smoke_trained[0]
