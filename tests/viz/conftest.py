"""Shared fixtures of the viz tests: skip rendering tests only where no GL backend loads.

With ``POEM_REQUIRE_RENDERING=1`` (CI sets it where ``libegl1`` is installed) an unavailable
renderer fails the tests instead of skipping them.
"""

from __future__ import annotations

import os

import mujoco
import pytest

from poem.sim.gl import RenderingUnavailable, make_renderer


@pytest.fixture(scope="session")
def rendering() -> None:
    """Skip (with the reason) where offscreen rendering is unavailable on this machine."""
    spec = mujoco.MjSpec()
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.1, 0, 0])
    try:
        renderer = make_renderer(spec.compile(), 16, 16)
    except RenderingUnavailable as exc:
        if os.environ.get("POEM_REQUIRE_RENDERING") == "1":
            pytest.fail(f"POEM_REQUIRE_RENDERING=1 but offscreen rendering is unavailable: {exc}")
        pytest.skip(f"offscreen rendering unavailable: {exc}")
    renderer.close()
