"""Headless OpenGL for MuJoCo's offscreen renderer, and a check for an interactive display.

Without a display, EGL is chosen (``MUJOCO_GL=egl``, unless the user set MUJOCO_GL). MuJoCo reads
MUJOCO_GL once, when ``mujoco`` is first imported — usually long before anything here runs
(``poem.sim`` imports it) — and then falls back to GLFW, which needs an X display. So
:func:`make_renderer` also installs MuJoCo's EGL context class after the fact when EGL is the
chosen backend but MuJoCo picked another one.

When no GL backend loads, :func:`make_renderer` raises :class:`RenderingUnavailable` naming the
Debian package that provides EGL (``libegl1``). :func:`require_display` raises
:class:`DisplayUnavailable` where an interactive viewer cannot open a window.
"""

from __future__ import annotations

import os
import sys

EGL_PACKAGE = "libegl1"
"""The Debian/Ubuntu package that provides ``libEGL.so.1``."""


class RenderingUnavailable(RuntimeError):
    """No OpenGL backend could be loaded for offscreen rendering."""


class DisplayUnavailable(RuntimeError):
    """No display to open an interactive viewer window on (offscreen rendering may still work)."""


def has_display() -> bool:
    """True where a window can be opened: macOS/Windows, or an X11/Wayland display on Linux."""
    if sys.platform != "linux":
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def configure_headless() -> str:
    """Choose EGL when there is no display and the user has not chosen; return the backend."""
    if "MUJOCO_GL" not in os.environ and not has_display():
        os.environ["MUJOCO_GL"] = "egl"
    backend = os.environ.get("MUJOCO_GL", "").lower().strip()
    if backend == "egl":
        os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    return backend


def _unavailable(backend: str, exc: BaseException) -> RenderingUnavailable:
    return RenderingUnavailable(
        f"offscreen rendering needs an OpenGL backend (MUJOCO_GL={backend or '<unset>'}) but "
        f"none could be loaded: {str(exc).rstrip('.')}. For headless rendering install EGL with "
        f"`apt-get install {EGL_PACKAGE}` (Debian/Ubuntu) and set MUJOCO_GL=egl."
    )


def _install_egl_context(backend: str) -> None:
    """Make MuJoCo's Renderer use EGL even if ``mujoco`` was imported before MUJOCO_GL was set."""
    try:  # mujoco >= 3.4 moved the classic renderer; older versions keep mujoco.gl_context
        from mujoco.rendering.classic import gl_context
    except ImportError:  # pragma: no cover - depends on the installed mujoco
        from mujoco import gl_context
    current = getattr(gl_context, "GLContext", None)
    if current is not None and getattr(current, "__module__", "").startswith("mujoco.egl"):
        return
    try:
        from mujoco.egl import GLContext
    except Exception as exc:  # ImportError, OSError, AttributeError from a missing libEGL
        raise _unavailable(backend, exc) from exc
    gl_context.GLContext = GLContext


def make_renderer(
    model,
    width: int = 480,
    height: int = 360,
    *,
    shadow_size: int | None = None,
    samples: int | None = None,
):
    """A ``mujoco.Renderer`` of ``width``×``height`` pixels for ``model`` (offscreen).

    Grows the model's offscreen framebuffer if needed. ``shadow_size`` (pixels of the shadow
    map; MuJoCo's default 4096) and ``samples`` (multisampling anti-aliasing; default 4), when
    given, are written into ``model.vis.quality`` first: with software EGL (no GPU) a 1024
    shadow map renders about twice as fast as the default at video sizes and looks the same.
    Raises :class:`RenderingUnavailable` naming ``libegl1`` when no OpenGL backend loads.
    Close the renderer when done.
    """
    if int(width) < 1 or int(height) < 1:
        raise ValueError(f"renderer size must be positive, got width={width!r}, height={height!r}")
    backend = configure_headless()
    import mujoco

    if backend == "egl":
        _install_egl_context(backend)
    if shadow_size is not None:
        model.vis.quality.shadowsize = int(shadow_size)
    if samples is not None:
        model.vis.quality.offsamples = int(samples)
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, int(width))
    model.vis.global_.offheight = max(model.vis.global_.offheight, int(height))
    try:
        return mujoco.Renderer(model, height=int(height), width=int(width))
    except Exception as exc:  # mujoco raises several types for a missing GL
        raise _unavailable(backend, exc) from exc


_RECORD_INSTEAD = (
    "Record the match to a video file instead: `poem render` (or poem.viz.video.record_match)."
)


def _glfw_error() -> str | None:
    """None when GLFW (the viewer's window library) initialises, else why it does not.

    MuJoCo's viewer prints "could not initialize GLFW" and exits the process where DISPLAY is
    set but unusable (no X server, no permission); trying first turns that into an exception.
    """
    import warnings

    try:
        import glfw
    except Exception as exc:  # ImportError, or OSError from a missing libglfw
        return f"the GLFW library could not be loaded ({exc})"
    errors: list[str] = []
    previous = glfw.set_error_callback(
        lambda code, text: errors.append(
            text.decode(errors="replace") if isinstance(text, bytes) else str(text)
        )
    )
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ok = bool(glfw.init())
    except Exception as exc:  # glfw.ERROR_REPORTING = "raise"
        ok = False
        errors.append(str(exc))
    finally:
        glfw.set_error_callback(previous)  # type: ignore[arg-type]  # None: none (glfw's API)
    if not ok:
        return "GLFW could not be initialised" + (f" ({'; '.join(errors)})" if errors else "")
    glfw.terminate()  # the viewer initialises its own
    return None


def require_display(what: str = "the interactive viewer") -> None:
    """Raise :class:`DisplayUnavailable` (suggesting ``poem render``) where no window can open:
    no display set, or (Linux) one set that GLFW cannot open."""
    if not has_display():
        raise DisplayUnavailable(
            f"{what} needs a display, but neither DISPLAY nor WAYLAND_DISPLAY is set. "
            + _RECORD_INSTEAD
        )
    if sys.platform != "linux":
        return  # macOS/Windows: GLFW must start on the main thread of the viewer (mjpython)
    why = _glfw_error()
    if why is not None:
        shown = ", ".join(
            f"{k}={os.environ[k]}" for k in ("DISPLAY", "WAYLAND_DISPLAY") if os.environ.get(k)
        )
        raise DisplayUnavailable(
            f"{what} needs a display, but the one set ({shown}) cannot be opened: {why}. "
            + _RECORD_INSTEAD
        )
