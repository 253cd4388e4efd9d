"""Headless OpenGL for MuJoCo's offscreen renderer.

Without a display, ``MUJOCO_GL=egl`` is chosen (unless the user set MUJOCO_GL). When no GL
backend loads, :func:`make_renderer` raises :class:`RenderingUnavailable` naming the Debian
package that provides EGL (``libegl1``).
"""

from __future__ import annotations

import os


class RenderingUnavailable(RuntimeError):
    """No OpenGL backend could be loaded for offscreen rendering."""


def configure_headless() -> None:
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
        os.environ["MUJOCO_GL"] = "egl"
        os.environ.setdefault("PYOPENGL_PLATFORM", "egl")


def make_renderer(model, width: int = 480, height: int = 360):
    configure_headless()
    import mujoco

    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # mujoco raises several types for a missing GL
        raise RenderingUnavailable(
            f"offscreen rendering needs an OpenGL backend (MUJOCO_GL={os.environ.get('MUJOCO_GL')}"
            f"): {exc}. On Debian/Ubuntu install it with `apt-get install libegl1`."
        ) from exc
