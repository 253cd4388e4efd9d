"""The training driver: runs and resumes POEM experiments in run directories.

* :mod:`~poem.train.loop` — :class:`Trainer`, the loop (executor, learner, league, evolution).
* :mod:`~poem.train.session` — a run's setup, resume, checkpoints and logging around the loop.
* :mod:`~poem.train.state` — :class:`TrainingState`, the run's state as data (the checkpoint).
* :mod:`~poem.train.matches` — match-making for free slots; rated records of finished matches.
* :mod:`~poem.train.resume` — what a resumed run may change (:func:`config_changes`).
* :mod:`~poem.train.reporting` — progress, metrics, scripted evaluations, :class:`Summary`.
* :mod:`~poem.train.warm` — the teacher option's warm start.
* :mod:`~poem.train.interrupt` — Ctrl-C stops after the current step.

Names are imported lazily, so that ``poem.train.state`` can be read without the loop.
"""

from __future__ import annotations

from poem.lazy import lazy_exports

_EXPORTS = {
    "Trainer": "loop",
    "Summary": "reporting",
    "TrainingState": "state",
    "Counters": "state",
    "config_changes": "resume",
    "RESUME_MAY_CHANGE": "resume",
}

__all__ = sorted(_EXPORTS)


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
