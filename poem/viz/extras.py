"""The optional ``video`` extra of ``poem.viz``: which ImportError means "install poem[video]".

MP4 videos need ``imageio-ffmpeg`` (``pip install 'poem[video]'``); everything else in
``poem.viz`` — figures, body pictures (PNG through Pillow), GIFs (Pillow) — needs only the core
dependencies. Callers turn the ImportError of a missing extra module into :data:`VIDEO_HINT`
with :func:`missing_video_extra` (``poem report`` lists the figure as not made, ``poem render``
exits 2 with the hint).
"""

from __future__ import annotations

VIDEO_MODULES = ("imageio", "imageio_ffmpeg")
"""Top-level modules provided by the ``video`` extra."""
VIDEO_HINT = "needs pip install 'poem[video]'"


def missing_video_extra(exc: BaseException) -> str | None:
    """:data:`VIDEO_HINT` naming the module when ``exc`` is the ImportError of a module of the
    ``video`` extra; None for any other exception (a genuine import bug is not hidden)."""
    if not isinstance(exc, ImportError):
        return None
    name = exc.name or ""
    if name.split(".")[0] not in VIDEO_MODULES:
        return None
    return f"{VIDEO_HINT} (module {name!r} is not installed)"
