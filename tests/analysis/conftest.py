"""Shared fixtures of the analysis tests (the smoke run itself comes from tests/conftest.py).

``smoke_run`` is the pristine run directory (do not write into it); ``run_copy`` is a fresh
copy per test for the commands that write ``evaluation.json``, ``shapley.json`` or the
coalition cache.
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

import pytest

from poem import cli
from poem.analysis.runs import RunAgents, load_run
from poem.cli import analysis as cli_analysis


@pytest.fixture(scope="session")
def smoke_agents(smoke_run) -> RunAgents:
    return load_run(smoke_run)


@pytest.fixture
def run_copy(smoke_run, tmp_path) -> Path:
    dst = tmp_path / "run"
    shutil.copytree(smoke_run, dst)
    return dst


@pytest.fixture
def poem_main(monkeypatch):
    """``poem.cli.main`` with the analysis commands registered (whether or not cli.py already
    calls ``cli_analysis.add_subcommands``)."""
    build = cli.build_parser

    def build_with_analysis() -> argparse.ArgumentParser:
        parser = build()
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        if "evaluate" not in sub.choices:
            cli_analysis.add_subcommands(sub)
        return parser

    monkeypatch.setattr(cli, "build_parser", build_with_analysis)
    return cli.main
