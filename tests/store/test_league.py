"""The SQLite league log: schema, WAL, round trips, resume truncation."""

import dataclasses
import math
import sqlite3

import numpy as np
import pytest

from poem.pbt.evolution import EvolutionConfig, evolve
from poem.pbt.population import init_population
from poem.sim.rules import Outcome
from poem.store import LeagueLog, MatchRow

HP = {"actor_lr": 3e-4, "discount": 0.99, "target_update_period": 100.0}


def match(i, frames, outcome=1, reason="pushed_off"):
    return MatchRow(
        id=i,
        step=i // 2,
        total_frames=frames,
        wall_time=1e9 + i,
        agent_a=i % 3,
        agent_b=(i + 1) % 3,
        body_a="aaaa",
        body_b="bbbb",
        outcome=outcome,
        reason=reason,
        length=100 + i,
        return_a=50.0,
        return_b=-50.0,
        rating_a_before=1000.0,
        rating_a_after=1016.0,
        rating_b_before=1000.0,
        rating_b_after=984.0,
    )


@pytest.fixture
def pop_and_events():
    rng = np.random.default_rng(0)
    pop = init_population(2, 3, HP, rng).add_frames(np.arange(5), 500)
    pop = pop.with_ratings([900.0, 1100.0, 900.0, 1000.0, 1150.0])
    cfg = EvolutionConfig(eligibility_frames=100, recipient_cooldown_frames=10)
    new, events = evolve(pop, cfg, rng, 500)
    assert any(e.selected for e in events)
    return pop, new, events


def test_wal_tables_and_indexes(tmp_path):
    with LeagueLog(tmp_path / "league.sqlite") as log:
        conn = log.connection
        assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        assert {
            "matches",
            "ratings",
            "evolution_events",
            "agents",
            "genotypes",
            "metrics",
            "coalitions",
        } <= tables
        indexes = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type='index'")}
        assert {
            "idx_matches_frames",
            "idx_matches_agent_a",
            "idx_matches_agent_b",
            "idx_ratings_agent",
            "idx_events_frames",
            "idx_agents_agent",
            "idx_metrics_frames",
        } <= indexes
    # re-opening an existing database keeps its data and schema
    with LeagueLog(tmp_path / "league.sqlite") as log:
        assert log.counts()["matches"] == 0


def test_matches_round_trip_and_duplicates(tmp_path):
    with LeagueLog(tmp_path / "l.sqlite") as log:
        rows = [match(0, 10), match(1, 10, 0, "timeout"), match(2, 20, -1, "tipped_over")]
        log.log_matches(rows)
        assert log.match_rows() == rows
        cols = log.matches()
        np.testing.assert_array_equal(cols["id"], [0, 1, 2])
        np.testing.assert_array_equal(cols["winner"], [0, -1, 0])  # a, draw, b (=(2+1)%3)
        np.testing.assert_array_equal(cols["outcome"], [1, 0, -1])
        assert cols["reason"].tolist() == ["pushed_off", "timeout", "tipped_over"]
        assert cols["rating_a_after"].dtype == np.float64
        assert log.matches(after_id=1)["id"].tolist() == [2]
        assert rows[2].winner == 0 and rows[1].winner is None and rows[0].winner == 0
        assert log.last_match_id() == 2
        with pytest.raises(ValueError, match=r"already logged \[2\]"):
            log.log_matches([match(3, 30), match(2, 30)])
        assert log.last_match_id() == 2  # the batch was rolled back as a whole
        assert log.matches(after_id=5)["id"].shape == (0,)


@pytest.mark.parametrize(
    ("kwargs", "msg"),
    [
        ({"outcome": 2}, "outcome"),
        ({"reason": "ko"}, "reason"),
        ({"agent_b": 0}, "agent_a == agent_b"),
    ],
)
def test_match_row_validation(kwargs, msg):
    with pytest.raises(ValueError, match=msg):
        dataclasses.replace(match(0, 0), **kwargs)


def test_outcome_codes():
    assert (Outcome.A_WINS.score, Outcome.DRAW.score, Outcome.B_WINS.score) == (1, 0, -1)
    assert Outcome.ONGOING.score == 0


def test_the_match_columns_are_the_row_type_and_the_table(tmp_path):
    import sqlite3

    from poem.store.rows import MATCH_COLUMNS

    fields = [f.name for f in dataclasses.fields(MatchRow)]
    assert [c for c in MATCH_COLUMNS if c != "winner"] == fields
    with LeagueLog(tmp_path / "l.sqlite") as log:
        log.log_matches([match(0, 1)])
    con = sqlite3.connect(tmp_path / "l.sqlite")
    table = [r[1] for r in con.execute("PRAGMA table_info(matches)")]
    assert sorted(table) == sorted(MATCH_COLUMNS)
    assert con.execute("select winner from matches").fetchone()[0] == match(0, 1).winner


def test_ratings_history(tmp_path):
    with LeagueLog(tmp_path / "l.sqlite") as log:
        log.log_ratings(0, [0, 1, 2], [1000.0, 1000.0, 1000.0])
        log.log_ratings(10, [0, 1], [1016.0, 984.0])
        log.log_ratings(10, [0, 1], [1017.0, 983.0])  # same clock: replaced
        h = log.ratings_history()
        np.testing.assert_array_equal(h.total_frames, [0, 10])
        np.testing.assert_array_equal(h.agent_ids, [0, 1, 2])
        np.testing.assert_array_equal(h.ratings[0], [1000.0, 1000.0, 1000.0])
        assert h.ratings[1, 0] == 1017.0 and math.isnan(h.ratings[1, 2])
        with pytest.raises(ValueError, match="integer ids"):
            log.log_ratings(20, [1000.0, 990.0], [0, 1])  # arguments swapped


def test_events_and_agents_round_trip(tmp_path, pop_and_events):
    pop, new, events = pop_and_events
    with LeagueLog(tmp_path / "l.sqlite") as log:
        log.log_agents(pop, 0)
        log.log_events(events)
        log.log_agents(new, 500)
        assert log.events() == events
        assert log.agents_at() == new
        assert log.agents_at(499) == pop
        assert log.agents_at(10**9) == new
        np.testing.assert_array_equal(log.snapshot_frames(), [0, 500])
        with pytest.raises(ValueError, match="no population snapshot"):
            log.agents_at(-1)
        for a in new:
            assert log.genotype(a.body_id) == a.genotype
        n_genotypes = log.counts()["genotypes"]
        assert n_genotypes == len({a.body_id for a in pop} | {a.body_id for a in new})
        log.log_events(events)  # re-logging one clock is an upsert, not a duplicate
        assert log.counts()["evolution_events"] == len(events)


def test_metrics_and_coalitions(tmp_path):
    with LeagueLog(tmp_path / "l.sqlite") as log:
        log.log_metrics(10, {"fps": 1000.0, "q_mean": float("nan")}, wall_time=5.0)
        log.log_metrics(20, {"fps": 1200.0})
        s = log.metrics("fps")
        np.testing.assert_array_equal(s.total_frames, [10, 20])
        np.testing.assert_array_equal(s.value, [1000.0, 1200.0])
        assert s.wall_time[0] == 5.0
        assert math.isnan(log.metrics("q_mean").value[0])
        assert log.metric_names() == ["fps", "q_mean"]
        assert log.metrics("missing").value.shape == (0,)
        log.put_coalition("0101", 0.25, 8, {"agent": 3})
        log.put_coalition("0101", 0.5, 16)
        c = log.get_coalition("0101")
        assert c is not None and (c.value, c.n, c.meta) == (0.5, 16, {})
        assert log.get_coalition("1111") is None
        assert list(log.coalitions()) == ["0101"]


def test_truncate_after_drops_exactly_the_later_rows(tmp_path, pop_and_events):
    pop, new, events = pop_and_events
    with LeagueLog(tmp_path / "l.sqlite") as log:
        log.log_matches([match(i, 10 * (i // 3)) for i in range(12)])  # frames 0,0,0,10,...,30
        for f in (0, 10, 20, 30):
            log.log_ratings(f, np.arange(5), [1000.0 + f] * 5)
            log.log_metrics(f, {"fps": float(f)})
            log.log_agents(pop, f)
        log.log_events(events)  # at 500
        log.put_coalition("k", 1.0, 1)
        deleted = log.truncate_after(match_id=5, total_frames=10)
        assert deleted == {
            "matches": 6,
            "ratings": 10,
            "evolution_events": len(events),
            "agents": 10,
            "metrics": 2,
        }
        assert log.matches()["id"].tolist() == list(range(6))
        np.testing.assert_array_equal(log.ratings_history().total_frames, [0, 10])
        np.testing.assert_array_equal(log.snapshot_frames(), [0, 10])
        assert log.metrics("fps").total_frames.tolist() == [0, 10]
        assert log.events() == [] and log.get_coalition("k") is not None
        # after truncation the resumed run can log the same match ids again
        log.log_matches([match(6, 20)])
        assert log.truncate_after(None, 0)["matches"] == 7


def test_readonly_reader_sees_committed_writes(tmp_path):
    path = tmp_path / "l.sqlite"
    writer = LeagueLog(path)
    writer.log_matches([match(0, 0)])
    reader = LeagueLog(path, readonly=True)
    assert reader.last_match_id() == 0
    writer.log_matches([match(1, 0)])
    assert reader.last_match_id() == 1
    with pytest.raises(sqlite3.OperationalError, match="readonly"):
        reader.connection.execute("DELETE FROM matches")
    reader.close()
    writer.close()
    with pytest.raises(ValueError, match="does not exist"):
        LeagueLog(tmp_path / "missing.sqlite", readonly=True)


def test_not_a_database_is_a_clear_error(tmp_path):
    bad = tmp_path / "bad.sqlite"
    bad.write_bytes(b"this is not sqlite" * 100)
    with pytest.raises(ValueError, match="not a usable league database"):
        LeagueLog(bad)


def test_match_aggregates_are_the_counts_of_the_rows(tmp_path):
    """reason_counts and pair_outcome_counts (computed in SQL) agree with counting the logged
    rows in Python."""
    from collections import Counter

    from poem.store.rows import OutcomeCounts

    rng = np.random.default_rng(0)
    reasons = ["pushed_off", "tipped_over", "timeout", "double"]
    rows = []
    for i in range(300):
        outcome = int(rng.choice([-1, 0, 1]))
        reason = "timeout" if outcome == 0 else str(rng.choice(reasons))
        row = match(i, 10 * (i // 20), outcome, reason)
        a, b = (int(x) for x in rng.choice(4, 2, replace=False))
        rows.append(dataclasses.replace(row, agent_a=a, agent_b=b))
    with LeagueLog(tmp_path / "l.sqlite") as log:
        assert log.reason_counts() == {} and log.pair_outcome_counts() == {}
        assert log.match_count() == 0
        log.log_matches(rows)
    with LeagueLog(tmp_path / "l.sqlite", readonly=True) as log:
        assert log.match_count() == len(rows)
        assert log.reason_counts() == dict(Counter(r.reason for r in rows))
        want: dict[tuple[int, int], list[int]] = {}
        for r in rows:
            c = want.setdefault((r.agent_a, r.agent_b), [0, 0, 0])
            c[{1: 0, 0: 1, -1: 2}[r.outcome]] += 1
        pairs = log.pair_outcome_counts()
        assert pairs == {k: OutcomeCounts(*v) for k, v in want.items()}
        assert list(pairs) == sorted(want)  # ordered by (agent_a, agent_b)
        assert sum(c.n for c in pairs.values()) == len(rows)
        assert all(type(x) is int for c in pairs.values() for x in c)
