"""The executor factory and the lazy Ray import (no Ray needed)."""

import sys

import pytest

from poem import experiment
from poem.errors import UserError
from poem.runtime import ray_backend
from poem.runtime.executor import SerialExecutor


def test_serial_backend_gives_the_serial_executor():
    cfg = experiment.resolve("smoke", None, ["run.physics_threads=1"])
    ex = ray_backend.make_executor(cfg)
    assert isinstance(ex, SerialExecutor) and ex.n_matches == cfg.league.n_matches


def test_split_slots_is_contiguous_and_balanced():
    shares = ray_backend.split_slots(10, 3)
    assert [s.tolist() for s in shares] == [[0, 1, 2, 3], [4, 5, 6], [7, 8, 9]]
    with pytest.raises(ValueError, match="n_workers"):
        ray_backend.split_slots(2, 3)


def test_without_ray_the_module_imports_and_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError
    assert not ray_backend.ray_available()
    cfg = experiment.resolve("smoke", None, ["run.backend=ray"])
    with pytest.raises(UserError, match=r"poem\[ray\]"):
        ray_backend.make_executor(cfg)
