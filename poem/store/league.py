"""The league log: an SQLite database of everything that happened in a run.

One file (``league.sqlite`` of the run directory), WAL mode (a report can read while the loop
writes), every write batch in one transaction. Inspect it with the ``sqlite3`` shell; the schema
(:data:`SCHEMA`) is the reference for the columns.

Tables
    ``matches``           one row per finished match; ``id`` is a monotonically increasing match
                          index assigned by the caller (so resume can detect duplicates)
    ``ratings``           Elo rating of every agent at a frame clock
    ``evolution_events``  one row per recipient examined in an evolution event
    ``agents``            population snapshots (genotype vector, hparams, rating, lineage, counters)
    ``genotypes``         full genotype JSON per body id (``poem.genotype.to_dict``), deduplicated
    ``metrics``           named scalar time series (throughput, losses, Q statistics, ...)
    ``coalitions``        a cache of coalition values for the Shapley analysis

Resume contract: after restoring the checkpoint taken at ``(last match id M, clock F)`` call
``truncate_after(M, F)``: it drops matches with ``id > M`` and every clock-indexed row with
``total_frames > F``. The loop must therefore checkpoint only after it has logged everything
belonging to clock ``F``. Clock-indexed writes (ratings, events, agents, metrics) are upserts on
their natural keys, so re-logging the same clock after a resume replaces rather than duplicates;
a duplicate match id is an error.
"""

from __future__ import annotations

import json
import math
import os
import sqlite3
import time
import warnings
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from poem.errors import UserError
from poem.genotype import Genotype, body_id, from_dict, to_dict
from poem.pbt.evolution import EvolutionEvent
from poem.pbt.population import Agent, FrozenMap, Population, SubPopulation
from poem.store.rows import (
    _MATCH_DTYPES,
    MATCH_COLUMNS,
    CoalitionValue,
    MatchRow,
    MetricSeries,
    OutcomeCounts,
    RatingsHistory,
    _match_values,
)

SCHEMA_VERSION = 1


SCHEMA = """
CREATE TABLE IF NOT EXISTS matches (
    id INTEGER PRIMARY KEY,
    step INTEGER NOT NULL,
    total_frames INTEGER NOT NULL,
    wall_time REAL NOT NULL,
    agent_a INTEGER NOT NULL,
    agent_b INTEGER NOT NULL,
    body_a TEXT NOT NULL,
    body_b TEXT NOT NULL,
    outcome INTEGER NOT NULL CHECK (outcome IN (-1, 0, 1)),
    winner INTEGER,
    reason TEXT NOT NULL,
    length INTEGER NOT NULL,
    return_a REAL NOT NULL,
    return_b REAL NOT NULL,
    rating_a_before REAL NOT NULL,
    rating_a_after REAL NOT NULL,
    rating_b_before REAL NOT NULL,
    rating_b_after REAL NOT NULL
);
CREATE INDEX IF NOT EXISTS idx_matches_frames ON matches (total_frames);
CREATE INDEX IF NOT EXISTS idx_matches_agent_a ON matches (agent_a);
CREATE INDEX IF NOT EXISTS idx_matches_agent_b ON matches (agent_b);

CREATE TABLE IF NOT EXISTS ratings (
    total_frames INTEGER NOT NULL,
    agent_id INTEGER NOT NULL,
    rating REAL NOT NULL,
    PRIMARY KEY (total_frames, agent_id)
);
CREATE INDEX IF NOT EXISTS idx_ratings_agent ON ratings (agent_id, total_frames);

CREATE TABLE IF NOT EXISTS evolution_events (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    total_frames INTEGER NOT NULL,
    recipient INTEGER NOT NULL,
    donor INTEGER NOT NULL,
    subpop TEXT NOT NULL,
    win_prob REAL NOT NULL,
    selected INTEGER NOT NULL,
    recipient_rating REAL NOT NULL,
    donor_rating REAL NOT NULL,
    rating_after REAL NOT NULL,
    recipient_generation INTEGER NOT NULL,
    donor_generation INTEGER NOT NULL,
    generation_after INTEGER NOT NULL,
    hparams_before TEXT NOT NULL,
    hparams_after TEXT NOT NULL,
    hparams_from_donor TEXT NOT NULL,
    genotype_before TEXT NOT NULL,
    genotype_after TEXT NOT NULL,
    body_before TEXT NOT NULL,
    body_after TEXT NOT NULL,
    UNIQUE (total_frames, recipient)
);
CREATE INDEX IF NOT EXISTS idx_events_frames ON evolution_events (total_frames);
CREATE INDEX IF NOT EXISTS idx_events_recipient ON evolution_events (recipient);
CREATE INDEX IF NOT EXISTS idx_events_donor ON evolution_events (donor);

CREATE TABLE IF NOT EXISTS agents (
    total_frames INTEGER NOT NULL,
    agent_id INTEGER NOT NULL,
    subpop TEXT NOT NULL,
    body_id TEXT NOT NULL,
    genotype TEXT NOT NULL,
    hparams TEXT NOT NULL,
    rating REAL NOT NULL,
    generation INTEGER NOT NULL,
    parents TEXT NOT NULL,
    frames INTEGER NOT NULL,
    frames_since_inherit INTEGER NOT NULL,
    frames_since_evolution INTEGER NOT NULL,
    PRIMARY KEY (total_frames, agent_id)
);
CREATE INDEX IF NOT EXISTS idx_agents_agent ON agents (agent_id, total_frames);
CREATE INDEX IF NOT EXISTS idx_agents_body ON agents (body_id);

CREATE TABLE IF NOT EXISTS genotypes (
    body_id TEXT PRIMARY KEY,
    json TEXT NOT NULL
);

CREATE TABLE IF NOT EXISTS metrics (
    total_frames INTEGER NOT NULL,
    wall_time REAL NOT NULL,
    name TEXT NOT NULL,
    value REAL,
    PRIMARY KEY (name, total_frames)
);
CREATE INDEX IF NOT EXISTS idx_metrics_frames ON metrics (total_frames);

CREATE TABLE IF NOT EXISTS coalitions (
    key TEXT PRIMARY KEY,
    value REAL NOT NULL,
    n INTEGER NOT NULL,
    meta TEXT NOT NULL
);
"""

TABLES: tuple[str, ...] = (
    "matches",
    "ratings",
    "evolution_events",
    "agents",
    "genotypes",
    "metrics",
    "coalitions",
)


def _json(obj: Any) -> str:
    return json.dumps(obj, separators=(",", ":"))


def _frames(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise UserError(f"{name} must be an integer >= 0, got {value!r}")
    return int(value)


# ---------------------------------------------------------------------- the log
class LeagueLog:
    """Writer and reader of a run's league database.

    ``LeagueLog(path)`` creates the file and schema if needed (WAL mode); ``readonly=True`` opens
    an existing file for reading only (e.g. for a report while a run is training). Use as a
    context manager or call :meth:`close`.
    """

    def __init__(self, path: str | os.PathLike[str], *, readonly: bool = False) -> None:
        self.path = Path(path)
        self.readonly = readonly
        if readonly:
            if not self.path.is_file():
                raise UserError(f"league database {str(self.path)!r} does not exist")
            self._conn = sqlite3.connect(f"file:{self.path}?mode=ro", uri=True)
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._conn = sqlite3.connect(self.path)
        try:
            self._init_schema()
        except sqlite3.DatabaseError as exc:
            self._conn.close()
            raise UserError(f"{str(self.path)!r} is not a usable league database ({exc})") from None

    def _init_schema(self) -> None:
        conn = self._conn
        version = conn.execute("PRAGMA user_version").fetchone()[0]
        if self.readonly:
            if version != SCHEMA_VERSION:
                raise sqlite3.DatabaseError(f"schema version {version}, expected {SCHEMA_VERSION}")
            return
        conn.execute("PRAGMA journal_mode=WAL")
        # NORMAL is durable at every checkpoint of the WAL and safe against corruption.
        conn.execute("PRAGMA synchronous=NORMAL")
        if version not in (0, SCHEMA_VERSION):
            raise sqlite3.DatabaseError(f"schema version {version}, expected {SCHEMA_VERSION}")
        with conn:
            conn.executescript(SCHEMA)
            conn.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")

    # ---------------------------------------------------------------- lifecycle
    def sync(self) -> None:
        """Make every committed row durable on disk (``PRAGMA wal_checkpoint(FULL)``: the WAL
        is copied into the database file and synced). With ``synchronous=NORMAL`` a commit
        survives a killed process but not a power loss until SQLite's next WAL checkpoint; the
        training loop calls this before each run checkpoint, which must not refer to rows that
        could be lost."""
        busy = self._conn.execute("PRAGMA wal_checkpoint(FULL)").fetchone()[0]
        if busy:  # a reader kept it from completing within the busy timeout
            warnings.warn(
                f"{self.path}: the WAL could not be fully synced (a reader held "
                "it); rows committed since the last sync survive a killed process "
                "but maybe not a power loss",
                RuntimeWarning,
                stacklevel=2,
            )

    def close(self) -> None:
        self._conn.close()

    def __enter__(self) -> LeagueLog:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    @property
    def connection(self) -> sqlite3.Connection:
        """The underlying connection, for ad-hoc SQL in analyses."""
        return self._conn

    # ---------------------------------------------------------------- writers
    def log_matches(self, rows: Iterable[MatchRow]) -> None:
        """Insert finished matches in one transaction; a duplicate ``id`` raises ``ValueError``
        and writes none of them."""
        rows = list(rows)
        for r in rows:
            if not isinstance(r, MatchRow):
                raise UserError(f"log_matches expects MatchRow items, got {type(r).__name__}")
        values = [_match_values(r) for r in rows]
        placeholders = ",".join("?" * len(MATCH_COLUMNS))
        try:
            with self._conn:
                self._conn.executemany(
                    f"INSERT INTO matches ({','.join(MATCH_COLUMNS)}) VALUES ({placeholders})",
                    values,
                )
        except sqlite3.IntegrityError as exc:
            ids = [r.id for r in rows]
            existing = (
                [
                    i
                    for (i,) in self._conn.execute(
                        f"SELECT id FROM matches WHERE id IN ({','.join('?' * len(ids))})", ids
                    )
                ]
                if ids
                else []
            )
            raise UserError(
                f"log_matches: match ids already logged {existing[:10]} ({exc}); after a resume "
                f"call truncate_after() with the checkpoint's last match id"
            ) from None

    def log_ratings(self, total_frames: int, agent_ids: ArrayLike, ratings: ArrayLike) -> None:
        """Record the ratings of agents ``agent_ids`` (N,) at a frame clock; ``ratings`` (N,).

        Upsert on ``(total_frames, agent_id)``: logging a clock twice keeps the later values.
        """
        tf = _frames("total_frames", total_frames)
        ids = np.asarray(agent_ids)
        r = np.asarray(ratings, dtype=np.float64)
        if r.ndim != 1 or ids.shape != r.shape:
            raise UserError(
                f"agent_ids and ratings must be 1-D of equal length, got {ids.shape}, {r.shape}"
            )
        if ids.size and not np.issubdtype(ids.dtype, np.integer):
            raise UserError(f"agent_ids must be integer ids, got dtype {ids.dtype}")
        with self._conn:
            self._conn.executemany(
                "INSERT OR REPLACE INTO ratings (total_frames, agent_id, rating) VALUES (?,?,?)",
                [(tf, int(a), float(x)) for a, x in zip(ids, r, strict=True)],
            )

    def log_events(self, events: Iterable[EvolutionEvent]) -> None:
        """Record evolution events (one row each; upsert on ``(total_frames, recipient)``)."""
        values = []
        for e in events:
            if not isinstance(e, EvolutionEvent):
                raise UserError(f"log_events expects EvolutionEvent items, got {type(e).__name__}")
            values.append(
                (
                    int(e.total_frames),
                    int(e.recipient),
                    int(e.donor),
                    str(e.subpop.value),
                    float(e.win_prob),
                    int(bool(e.selected)),
                    float(e.recipient_rating),
                    float(e.donor_rating),
                    float(e.rating_after),
                    int(e.recipient_generation),
                    int(e.donor_generation),
                    int(e.generation_after),
                    _json(dict(e.hparams_before)),
                    _json(dict(e.hparams_after)),
                    _json(list(e.hparams_from_donor)),
                    _json(list(e.genotype_before)),
                    _json(list(e.genotype_after)),
                    e.body_before,
                    e.body_after,
                )
            )
        with self._conn:
            self._conn.executemany(
                "INSERT OR REPLACE INTO evolution_events (total_frames, recipient, donor, subpop, "
                "win_prob, selected, recipient_rating, donor_rating, rating_after, "
                "recipient_generation, donor_generation, generation_after, hparams_before, "
                "hparams_after, hparams_from_donor, genotype_before, genotype_after, body_before, "
                "body_after) VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)",
                values,
            )

    def log_genotypes(self, genotypes: Iterable[Genotype]) -> list[str]:
        """Store full genotypes by body id (existing ids are kept); returns their ids."""
        rows = [(body_id(g), _json(to_dict(g))) for g in genotypes]
        with self._conn:
            self._conn.executemany(
                "INSERT OR IGNORE INTO genotypes (body_id, json) VALUES (?,?)", rows
            )
        return [b for b, _ in rows]

    def log_agents(self, population: Population, total_frames: int) -> None:
        """Snapshot the whole population at a frame clock (and store its genotypes)."""
        tf = _frames("total_frames", total_frames)
        genotype_rows: dict[str, str] = {}
        rows = []
        for a in population:
            bid = a.body_id
            genotype_rows.setdefault(bid, _json(to_dict(a.genotype)))
            rows.append(
                (
                    tf,
                    a.id,
                    a.subpop.value,
                    bid,
                    _json(a.genotype.to_vector().tolist()),
                    _json(dict(a.hparams)),
                    a.rating,
                    a.generation,
                    _json(list(a.parents)),
                    a.frames,
                    a.frames_since_inherit,
                    a.frames_since_evolution,
                )
            )
        with self._conn:
            self._conn.executemany(
                "INSERT OR IGNORE INTO genotypes (body_id, json) VALUES (?,?)",
                list(genotype_rows.items()),
            )
            self._conn.executemany(
                "INSERT OR REPLACE INTO agents (total_frames, agent_id, subpop, body_id, genotype, "
                "hparams, rating, generation, parents, frames, frames_since_inherit, "
                "frames_since_evolution) VALUES (?,?,?,?,?,?,?,?,?,?,?,?)",
                rows,
            )

    def log_metrics(
        self, total_frames: int, metrics: Mapping[str, float], wall_time: float | None = None
    ) -> None:
        """Record named scalars at a frame clock (upsert on ``(name, total_frames)``); NaN/Inf
        are stored as NULL and read back as NaN."""
        tf = _frames("total_frames", total_frames)
        wt = time.time() if wall_time is None else float(wall_time)
        rows = []
        for name, value in metrics.items():
            if not isinstance(name, str) or not name:
                raise UserError(f"metric names must be non-empty strings, got {name!r}")
            v = float(value)
            rows.append((tf, wt, name, v if math.isfinite(v) else None))
        with self._conn:
            self._conn.executemany(
                "INSERT OR REPLACE INTO metrics (total_frames, wall_time, name, value) "
                "VALUES (?,?,?,?)",
                rows,
            )

    def put_coalition(
        self, key: str, value: float, n: int, meta: Mapping[str, Any] | None = None
    ) -> None:
        """Cache (replace) the value of a coalition under ``key``."""
        if not isinstance(key, str) or not key:
            raise UserError(f"coalition key must be a non-empty string, got {key!r}")
        with self._conn:
            self._conn.execute(
                "INSERT OR REPLACE INTO coalitions (key, value, n, meta) VALUES (?,?,?,?)",
                (key, float(value), int(n), _json(dict(meta or {}))),
            )

    def truncate_after(self, match_id: int | None, total_frames: int) -> dict[str, int]:
        """Drop rows written after a checkpoint: matches with ``id > match_id`` (all of them when
        ``match_id`` is None) and ratings/events/agents/metrics with ``total_frames >
        total_frames``, in one transaction. Genotypes and coalitions are kept (content-addressed
        caches). Returns the number of rows deleted per table."""
        tf = _frames("total_frames", total_frames)
        mid = -1 if match_id is None else int(match_id)
        deleted: dict[str, int] = {}
        with self._conn:
            deleted["matches"] = self._conn.execute(
                "DELETE FROM matches WHERE id > ?", (mid,)
            ).rowcount
            for table in ("ratings", "evolution_events", "agents", "metrics"):
                deleted[table] = self._conn.execute(
                    f"DELETE FROM {table} WHERE total_frames > ?", (tf,)
                ).rowcount
        return deleted

    # ---------------------------------------------------------------- readers
    def last_match_id(self) -> int | None:
        """The largest logged match id, or None when no match is logged."""
        row = self._conn.execute("SELECT MAX(id) FROM matches").fetchone()
        return None if row[0] is None else int(row[0])

    def matches(self, after_id: int | None = None) -> dict[str, np.ndarray]:
        """All matches (or those with ``id > after_id``) as columns of :data:`MATCH_COLUMNS`,
        sorted by id; ``winner`` is −1 for draws; strings are object arrays."""
        sql = f"SELECT {','.join(MATCH_COLUMNS)} FROM matches"
        args: tuple[Any, ...] = ()
        if after_id is not None:
            sql += " WHERE id > ?"
            args = (int(after_id),)
        rows = self._conn.execute(sql + " ORDER BY id", args).fetchall()
        cols = list(zip(*rows, strict=True)) if rows else [()] * len(MATCH_COLUMNS)
        out: dict[str, np.ndarray] = {}
        for name, col in zip(MATCH_COLUMNS, cols, strict=True):
            if name == "winner":
                col = tuple(-1 if w is None else w for w in col)
            out[name] = np.asarray(col, dtype=_MATCH_DTYPES[name])
        return out

    def match_rows(self, after_id: int | None = None) -> list[MatchRow]:
        """The same matches as typed :class:`MatchRow` records."""
        cols = [c for c in MATCH_COLUMNS if c != "winner"]
        sql = f"SELECT {','.join(cols)} FROM matches"
        args: tuple[Any, ...] = ()
        if after_id is not None:
            sql += " WHERE id > ?"
            args = (int(after_id),)
        return [MatchRow(*row) for row in self._conn.execute(sql + " ORDER BY id", args)]

    def match_count(self) -> int:
        """The number of logged matches."""
        return int(self._conn.execute("SELECT COUNT(*) FROM matches").fetchone()[0])

    def reason_counts(self) -> dict[str, int]:
        """Logged matches per reason they ended (:data:`REASONS` that occur), counted in SQL."""
        rows = self._conn.execute(
            "SELECT reason, COUNT(*) FROM matches GROUP BY reason ORDER BY reason"
        ).fetchall()
        return {str(r): int(n) for r, n in rows}

    def recent_outcomes(self, frames: int) -> tuple[int, int, dict[str, int]]:
        """(matches, draws, matches per reason) of the matches logged in the last ``frames``
        environment frames of the run (after its latest match's clock minus ``frames``; all of
        them in a shorter run), counted in SQL."""
        last = self._conn.execute("SELECT MAX(total_frames) FROM matches").fetchone()[0]
        if last is None:
            return 0, 0, {}
        rows = self._conn.execute(
            "SELECT reason, COUNT(*), SUM(outcome = 0) FROM matches WHERE total_frames > ? "
            "GROUP BY reason ORDER BY reason",
            (int(last) - int(frames),),
        ).fetchall()
        return (
            sum(int(n) for _, n, _ in rows),
            sum(int(d) for _, _, d in rows),
            {str(r): int(n) for r, n, _ in rows},
        )

    def pair_outcome_counts(self) -> dict[tuple[int, int], OutcomeCounts]:
        """Logged matches per ordered pair ``(agent_a, agent_b)`` by result, counted in SQL (a
        long run logs millions of matches: they are never loaded)."""
        rows = self._conn.execute(
            "SELECT agent_a, agent_b, SUM(outcome = 1), SUM(outcome = 0), SUM(outcome = -1) "
            "FROM matches GROUP BY agent_a, agent_b ORDER BY agent_a, agent_b"
        ).fetchall()
        return {(int(a), int(b)): OutcomeCounts(int(w), int(d), int(lo)) for a, b, w, d, lo in rows}

    def ratings_history(self) -> RatingsHistory:
        """Every logged rating as a (T, N) table over the distinct clocks and agent ids."""
        rows = self._conn.execute(
            "SELECT total_frames, agent_id, rating FROM ratings ORDER BY total_frames, agent_id"
        ).fetchall()
        if not rows:
            return RatingsHistory(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 0)))
        arr = np.asarray(rows, dtype=np.float64)
        frames, t_idx = np.unique(arr[:, 0].astype(np.int64), return_inverse=True)
        ids, a_idx = np.unique(arr[:, 1].astype(np.int64), return_inverse=True)
        table = np.full((frames.size, ids.size), np.nan)
        table[t_idx, a_idx] = arr[:, 2]
        return RatingsHistory(frames, ids, table)

    def events(self) -> list[EvolutionEvent]:
        """All evolution events, in logging order, as :class:`EvolutionEvent` objects."""
        out = []
        for row in self._conn.execute(
            "SELECT total_frames, recipient, donor, subpop, win_prob, selected, recipient_rating, "
            "donor_rating, rating_after, recipient_generation, donor_generation, "
            "generation_after, hparams_before, hparams_after, hparams_from_donor, "
            "genotype_before, genotype_after, body_before, body_after FROM evolution_events "
            "ORDER BY id"
        ):
            out.append(
                EvolutionEvent(
                    total_frames=row[0],
                    recipient=row[1],
                    donor=row[2],
                    subpop=SubPopulation(row[3]),
                    win_prob=row[4],
                    selected=bool(row[5]),
                    recipient_rating=row[6],
                    donor_rating=row[7],
                    rating_after=row[8],
                    recipient_generation=row[9],
                    donor_generation=row[10],
                    generation_after=row[11],
                    hparams_before=FrozenMap(json.loads(row[12])),
                    hparams_after=FrozenMap(json.loads(row[13])),
                    hparams_from_donor=tuple(json.loads(row[14])),
                    genotype_before=tuple(json.loads(row[15])),
                    genotype_after=tuple(json.loads(row[16])),
                    body_before=row[17],
                    body_after=row[18],
                )
            )
        return out

    def genotype(self, body: str) -> Genotype:
        """The full genotype stored under body id ``body``; an unknown id raises ``ValueError``."""
        row = self._conn.execute("SELECT json FROM genotypes WHERE body_id = ?", (body,)).fetchone()
        if row is None:
            raise UserError(f"no genotype with body id {body!r} in {str(self.path)!r}")
        return from_dict(json.loads(row[0]), source=f"genotypes[{body}]")

    def snapshot_frames(self) -> np.ndarray:
        """(S,) sorted frame clocks at which population snapshots were logged."""
        rows = self._conn.execute(
            "SELECT DISTINCT total_frames FROM agents ORDER BY total_frames"
        ).fetchall()
        return np.asarray([r[0] for r in rows], dtype=np.int64)

    def agents_at(self, frames: int | None = None) -> Population:
        """The population snapshot at the latest clock ``≤ frames`` (default: the latest one).

        Raises ``ValueError`` when there is no such snapshot.
        """
        if frames is None:
            row = self._conn.execute("SELECT MAX(total_frames) FROM agents").fetchone()
        else:
            row = self._conn.execute(
                "SELECT MAX(total_frames) FROM agents WHERE total_frames <= ?", (int(frames),)
            ).fetchone()
        if row[0] is None:
            raise UserError(
                f"no population snapshot at or before frames={frames!r} in {str(self.path)!r}"
            )
        tf = int(row[0])
        cache: dict[str, Genotype] = {}
        agents: list[Agent] = []
        for r in self._conn.execute(
            "SELECT agent_id, subpop, body_id, hparams, rating, generation, parents, frames, "
            "frames_since_inherit, frames_since_evolution FROM agents WHERE total_frames = ? "
            "ORDER BY agent_id",
            (tf,),
        ):
            if r[2] not in cache:
                cache[r[2]] = self.genotype(r[2])
            agents.append(
                Agent(
                    id=r[0],
                    subpop=SubPopulation(r[1]),
                    genotype=cache[r[2]],
                    hparams=FrozenMap(json.loads(r[3])),
                    rating=r[4],
                    generation=r[5],
                    parents=tuple(json.loads(r[6])),
                    frames=r[7],
                    frames_since_inherit=r[8],
                    frames_since_evolution=r[9],
                )
            )
        return Population(tuple(agents))

    def metric_names(self) -> list[str]:
        return [r[0] for r in self._conn.execute("SELECT DISTINCT name FROM metrics ORDER BY name")]

    def metrics(self, name: str) -> MetricSeries:
        """One metric's series (empty arrays when it was never logged); NULL values are NaN."""
        rows = self._conn.execute(
            "SELECT total_frames, wall_time, value FROM metrics WHERE name = ? "
            "ORDER BY total_frames",
            (name,),
        ).fetchall()
        return MetricSeries(
            np.asarray([r[0] for r in rows], dtype=np.int64),
            np.asarray([r[1] for r in rows], dtype=np.float64),
            np.asarray([np.nan if r[2] is None else r[2] for r in rows], dtype=np.float64),
        )

    def get_coalition(self, key: str) -> CoalitionValue | None:
        row = self._conn.execute(
            "SELECT key, value, n, meta FROM coalitions WHERE key = ?", (key,)
        ).fetchone()
        return None if row is None else CoalitionValue(row[0], row[1], row[2], json.loads(row[3]))

    def coalitions(self) -> dict[str, CoalitionValue]:
        return {
            r[0]: CoalitionValue(r[0], r[1], r[2], json.loads(r[3]))
            for r in self._conn.execute("SELECT key, value, n, meta FROM coalitions ORDER BY key")
        }

    def counts(self, tables: Sequence[str] = TABLES) -> dict[str, int]:
        """Row count per table."""
        out = {}
        for t in tables:
            if t not in TABLES:
                raise UserError(f"unknown table {t!r}; tables: {TABLES}")
            out[t] = int(self._conn.execute(f"SELECT COUNT(*) FROM {t}").fetchone()[0])
        return out
