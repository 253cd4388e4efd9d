"""Shared fixtures of the viz tests: skip rendering tests only where no GL backend loads."""

from __future__ import annotations

import mujoco
import pytest

from poem.viz.gl import RenderingUnavailable, make_renderer


@pytest.fixture(scope="session")
def rendering() -> None:
    """Skip (with the reason) where offscreen rendering is unavailable on this machine."""
    spec = mujoco.MjSpec()
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.1, 0, 0])
    try:
        renderer = make_renderer(spec.compile(), 16, 16)
    except RenderingUnavailable as exc:
        pytest.skip(f"offscreen rendering unavailable: {exc}")
    renderer.close()
