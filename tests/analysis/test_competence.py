"""The time to competence: the first scripted evaluation at or above the threshold."""

import numpy as np

from poem.analysis.competence import competence_line, time_to_competence
from poem.store.rows import MetricSeries


def _series(values, frames=None, wall=None):
    n = len(values)
    frames = np.arange(1, n + 1) * 1000 if frames is None else np.asarray(frames)
    wall = frames / 100.0 if wall is None else np.asarray(wall, float)
    return MetricSeries(frames, wall, np.asarray(values, float))


def test_first_evaluation_at_the_threshold_counts_not_the_best():
    c = time_to_competence(_series([0.2, 0.9, 0.5, 1.0]))
    assert (c.total_frames, c.training_seconds, c.evaluations, c.best) == (2000, 20.0, 4, 1.0)
    assert "2,000 frames, 20 s of training" in competence_line(c)


def test_not_reached_and_not_measured_are_told_apart():
    c = time_to_competence(_series([0.1, np.nan, 0.85]))
    assert c.total_frames is None and c.evaluations == 2 and c.best == 0.85
    assert "not reached in 2 evaluations (best 0.85)" in competence_line(c)
    for empty in (time_to_competence(_series([])), time_to_competence(None)):
        assert empty.evaluations == 0 and "not measured" in competence_line(empty)
    # a lower threshold is reached at the last point
    assert time_to_competence(_series([0.1, 0.85]), threshold=0.8).total_frames == 2000


def test_draws_of_the_last_million_frames(tmp_path):
    from poem.analysis.competence import RECENT_FRAMES, recent_matches
    from poem.store.league import LeagueLog
    from tests.store.test_league import match

    with LeagueLog(tmp_path / "league.sqlite") as log:
        assert recent_matches(log, 0).text() == "no rated matches in the whole run"
        last = 3 * RECENT_FRAMES
        log.log_matches(
            [
                match(0, RECENT_FRAMES, outcome=0, reason="timeout"),  # before the window
                match(1, last - RECENT_FRAMES, outcome=0, reason="timeout"),  # its edge: out
                match(2, last - RECENT_FRAMES + 1, outcome=0, reason="timeout"),
                match(3, last - 10, outcome=1, reason="pushed_off"),
                match(4, last - 5, outcome=-1, reason="tipped_over"),
                match(5, last, outcome=1, reason="pushed_off"),
            ]
        )
        r = recent_matches(log, last)
        assert (r.matches, r.draws, r.whole_run) == (4, 1, False)
        assert r.reasons == {"pushed_off": 2, "timeout": 1, "tipped_over": 1}
        assert r.text() == (
            "draws in the last 1,000,000 frames: 25% of 4 rated matches "
            "(pushed_off 2, timeout 1, tipped_over 1)"
        )
        assert "the whole run" in recent_matches(log, RECENT_FRAMES).text()
