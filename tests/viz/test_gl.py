"""Headless GL: EGL is used even when mujoco was imported first; a clear error without GL."""

from __future__ import annotations

import mujoco
import pytest

from poem.sim import gl


def _model() -> mujoco.MjModel:
    spec = mujoco.MjSpec()
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.1, 0, 0])
    return spec.compile()


def test_make_renderer_after_mujoco_import(rendering):
    # mujoco (imported above, before any MUJOCO_GL was set) falls back to GLFW without a display;
    # make_renderer must still give a working offscreen renderer
    model = _model()
    renderer = gl.make_renderer(model, 64, 48, shadow_size=512, samples=0)
    try:
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        renderer.update_scene(data)
        assert renderer.render().shape == (48, 64, 3)
    finally:
        renderer.close()
    assert model.vis.quality.shadowsize == 512 and model.vis.quality.offsamples == 0


def test_missing_gl_names_the_debian_package(monkeypatch):
    def broken(*args, **kwargs):
        raise mujoco.FatalError("an OpenGL platform library has not been loaded")

    monkeypatch.setattr(mujoco, "Renderer", broken)
    with pytest.raises(gl.RenderingUnavailable, match="apt-get install libegl1"):
        gl.make_renderer(_model(), 32, 32)


def test_bad_size():
    with pytest.raises(ValueError, match="width=0"):
        gl.make_renderer(_model(), 0, 32)


def test_unloadable_egl_raises_rendering_unavailable():
    # a fresh process whose EGL backend cannot load (PyOpenGL forced to another platform), as
    # on a machine without libegl1
    import os
    import subprocess
    import sys

    code = (
        "from poem.sim.gl import make_renderer, RenderingUnavailable\n"
        "import mujoco\n"
        "m = mujoco.MjModel.from_xml_string('<mujoco/>')\n"
        "try:\n"
        "    make_renderer(m, 32, 32)\n"
        "except RenderingUnavailable as exc:\n"
        "    print('UNAVAILABLE', exc)\n"
    )
    env = {**os.environ, "MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "osmesa"}
    env.pop("DISPLAY", None)
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )
    assert "UNAVAILABLE" in out.stdout, out.stdout + out.stderr
    assert "libegl1" in out.stdout


def test_a_display_that_cannot_be_opened_raises_display_unavailable(monkeypatch):
    # DISPLAY set but unusable: MuJoCo's viewer would print "could not initialize GLFW" and
    # exit the process; require_display tries GLFW first and raises instead
    import glfw

    monkeypatch.setattr(gl.sys, "platform", "linux")
    monkeypatch.setenv("DISPLAY", ":987")
    monkeypatch.setattr(glfw, "init", lambda: False)
    with pytest.raises(
        gl.DisplayUnavailable,
        match=r"DISPLAY=:987\) cannot be opened.*poem "
        r"render",
    ):
        gl.require_display("poem watch")
    calls = []
    monkeypatch.setattr(glfw, "init", lambda: calls.append("init") or True)
    monkeypatch.setattr(glfw, "terminate", lambda: calls.append("terminate"))
    gl.require_display("poem watch")  # a usable display: no error, GLFW left terminated
    assert calls == ["init", "terminate"]
