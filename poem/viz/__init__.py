"""Figures, body pictures and match videos of POEM runs (paper Figs. 2, 4, 5, 6, 7).

* :mod:`poem.viz.plots`  — matplotlib figures from plain arrays (Elo, body parameters, Shapley,
  ablation curves, win rates); no run-directory I/O.
* :mod:`poem.viz.bodies` — still pictures of genotypes from one fixed camera (sizes compare).
* :mod:`poem.viz.video`  — record a match to MP4/GIF with a tracking camera; interactive viewer.
* :mod:`poem.viz.extras` — which ImportError means "install the optional video extra" (MP4).

Headless OpenGL (EGL) for MuJoCo's offscreen renderer is :mod:`poem.sim.gl` (``SumoEnv.render``
uses it too). Names are imported lazily, so importing the package pulls in neither matplotlib
nor the video writer.
"""

from __future__ import annotations

from poem.lazy import lazy_exports

_EXPORTS = {
    "RenderingUnavailable": "poem.sim.gl",
    "DisplayUnavailable": "poem.sim.gl",
    "make_renderer": "poem.sim.gl",
    "plot_elo": "plots",
    "plot_elo_histogram": "plots",
    "plot_body_parameters": "plots",
    "plot_body_change": "plots",
    "plot_shapley": "plots",
    "plot_ablation": "plots",
    "plot_win_rates": "plots",
    "save_figure": "plots",
    "render_body": "bodies",
    "body_grid": "bodies",
    "compare_bodies": "bodies",
    "save_body_png": "bodies",
    "save_png": "bodies",
    "BodyCamera": "bodies",
    "record_match": "video",
    "watch_match": "video",
    "MatchRecording": "video",
    "TrackingCamera": "video",
}

__all__ = sorted(_EXPORTS)


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
