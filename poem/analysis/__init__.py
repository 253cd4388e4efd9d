"""Evaluation protocols, multi-run statistics, Shapley values and ablation curves (paper §3).

Modules:

* :mod:`~poem.analysis.runs` — :func:`load_run`: a run's agents at its latest checkpoint
  (:class:`RunAgents`, whose ``act`` drives any body with any of its controllers).
* :mod:`~poem.analysis.evaluate` — the batched match engine (:func:`play_matches`),
  head-to-heads with side alternation and Wilson intervals, :func:`evaluate_run` (§3.1).
* :mod:`~poem.analysis.study` — :func:`study`: fractions of runs and binomial tests over k runs.
* :mod:`~poem.analysis.body_game` — :class:`BodyGame`, the body-change game with real physics,
  common random numbers and a SQLite cache; :func:`shapley_analysis` (§3.2, Appendix 8).
* :mod:`~poem.analysis.ablation` — :func:`ablation_curves` (Fig. 6b).
* :mod:`~poem.analysis.shapley`, :mod:`~poem.analysis.stats` — the pure estimators and
  binomial statistics.

Names are imported lazily (``from poem.analysis import load_run`` works) so that importing
the package costs nothing until a name is used.
"""

from __future__ import annotations

from poem.lazy import lazy_exports

_EXPORTS = {
    "RunAgents": "runs",
    "load_run": "runs",
    "check_run": "runs",
    "Contestant": "evaluate",
    "HeadToHead": "evaluate",
    "MatchSpec": "matches",
    "MatchOutcomes": "matches",
    "RunEvaluation": "evaluate",
    "contestant": "evaluate",
    "episode_seeds": "matches",
    "evaluate_run": "evaluate",
    "head_to_head": "evaluate",
    "head_to_heads": "evaluate",
    "play_matches": "matches",
    "body_change": "morphology",
    "Study": "study",
    "study": "study",
    "BodyGame": "body_game",
    "CoalitionResult": "body_game",
    "ShapleyAnalysis": "body_game",
    "shapley_analysis": "body_game",
    "AblationCurve": "ablation",
    "ablation_curves": "ablation",
    "ablation_orders": "ablation",
    "ShapleyResult": "shapley",
    "estimate_shapley": "shapley",
    "exact_shapley": "shapley",
    "win_rate_summary": "stats",
    "binomial_test_p": "stats",
    "wilson_interval": "stats",
}

__all__ = sorted(_EXPORTS)


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
