"""What a report is built from: a run directory read once (:func:`load_run_data`) and its
analysis results, typed (:func:`load_analysis`).

The league log is opened read-only (:class:`poem.store.LeagueLog`), so a report can be made
while the run trains; its aggregates (match counts per reason and per pair) are computed in
SQL by :meth:`~poem.store.LeagueLog.reason_counts` and
:meth:`~poem.store.LeagueLog.pair_outcome_counts`, never by loading the matches.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from poem.errors import UserError

if TYPE_CHECKING:
    from poem.analysis.ablation import AblationResult
    from poem.analysis.body_game import ShapleyAnalysis
    from poem.analysis.evaluate import RunEvaluation
    from poem.experiment import ExperimentConfig
    from poem.genotype import Genotype
    from poem.pbt.evolution import EvolutionEvent
    from poem.pbt.population import Agent, Population
    from poem.sim.body import PhysicsConfig
    from poem.store.league import LeagueLog
    from poem.store.rows import MetricSeries, OutcomeCounts, RatingsHistory
    from poem.store.rundir import RunDir

ANALYSIS_FILES = ("evaluation.json", "shapley.json", "ablation.json")
"""The analysis results a report reads from the run directory, where they exist."""

COMMANDS = {"evaluation.json": "evaluate", "shapley.json": "shapley", "ablation.json": "ablation"}
"""Analysis file → the ``poem`` command that writes it."""


@dataclass
class RunData:
    """A run directory as the report reads it: config, the league log's snapshots, ratings,
    events, match aggregates and metrics, and the checkpoints. ``league`` stays open (for the
    figures that walk the snapshots) until the report closes it."""

    path: Path
    config: ExperimentConfig | None
    """The config the run's agents were trained with (the latest checkpoint's, as the analysis
    commands resolve it; else ``config.yaml``'s); None when neither resolves (a note says why)."""
    config_text: str
    physics: PhysicsConfig
    population: Population | None  # the latest snapshot
    initial: Population | None  # the first snapshot
    snapshot_frames: np.ndarray
    ratings: RatingsHistory
    events: list[EvolutionEvent]
    match_reasons: dict[str, int]
    match_pairs: dict[tuple[int, int], OutcomeCounts]
    metric_names: list[str]
    metrics: dict[str, MetricSeries]
    league: LeagueLog
    checkpoints: list[Path]
    checkpoint_meta: dict[str, Any]
    notes: list[str] = field(default_factory=list)

    def subpop(self) -> dict[int, str]:
        """Agent id → sub-population (its value) in the latest snapshot."""
        if self.population is None:
            return {}
        return {int(a.id): str(a.subpop.value) for a in self.population}

    def agents(self, subpop: str) -> list[Agent]:
        if self.population is None:
            return []
        return list(self.population.by_subpop(subpop))

    def top(self, subpop: str) -> Agent | None:
        """The sub-population's highest-rated agent of the latest snapshot (ties: lowest id)."""
        members = self.agents(subpop)
        if not members:
            return None
        return max(members, key=lambda a: (a.rating, -a.id))

    def n_agents(self) -> int | None:
        """Agents in the population: the config's sub-population sizes (else the snapshot's)."""
        if self.config is not None:
            return self.config.league.n_agents
        if self.population is not None and len(self.population) > 0:
            return len(self.population)
        return None

    def latest_checkpoint(self) -> str | None:
        return self.checkpoints[-1].name if self.checkpoints else None

    def original(self) -> Genotype | None:
        """The body-fixed (reference) genotype of the run's bodies."""
        if self.population is None or len(self.population) == 0:
            return None
        g = self.population[0].genotype
        return g.from_vector(g.reference)


def load_run_data(path: Path) -> RunData:
    """Read run directory ``path``; a missing directory or league log raises :class:`UserError`
    naming it."""
    from poem.store.checkpoint import list_checkpoints, read_manifest
    from poem.store.league import LeagueLog
    from poem.store.rundir import RunDir

    rd = RunDir.open(path)
    if not rd.league_path.is_file():
        raise UserError(
            f"{str(rd.league_path)!r} is missing: run {str(rd.path)!r} has no league log yet"
        )
    notes: list[str] = []
    config, physics = _trained_config(rd, notes)
    league = LeagueLog(rd.league_path, readonly=True)
    try:
        snaps = league.snapshot_frames()
        names = league.metric_names()
        checkpoints = list_checkpoints(rd.checkpoints_dir)
        meta: dict[str, Any] = {}
        if checkpoints:
            try:
                meta = dict(read_manifest(checkpoints[-1]).get("meta") or {})
            except ValueError as exc:
                notes.append(f"latest checkpoint manifest unreadable: {exc}")
        return RunData(
            path=rd.path,
            config=config,
            config_text=rd.config_path.read_text(encoding="utf-8"),
            physics=physics,
            population=league.agents_at() if snaps.size else None,
            initial=league.agents_at(int(snaps[0])) if snaps.size else None,
            snapshot_frames=snaps,
            ratings=league.ratings_history(),
            events=league.events(),
            match_reasons=league.reason_counts(),
            match_pairs=league.pair_outcome_counts(),
            metric_names=names,
            metrics={n: league.metrics(n) for n in names},
            league=league,
            checkpoints=checkpoints,
            checkpoint_meta=meta,
            notes=notes,
        )
    except BaseException:
        league.close()
        raise


def _trained_config(rd: RunDir, notes: list[str]) -> tuple[ExperimentConfig | None, PhysicsConfig]:
    """The config the run's agents were trained with (see :attr:`RunData.config`) and its
    physical constants (body pictures and masses use them; the defaults, with the saved mirror
    mode, when the config does not resolve)."""
    from poem.sim.body import MIRROR_MODES, PhysicsConfig

    try:
        from poem import experiment
        from poem.analysis.runs import RunConfigWarning, trained_config
        from poem.store.checkpoint import latest_checkpoint

        ckpt = latest_checkpoint(rd.checkpoints_dir)
        if ckpt is None:
            config = experiment.from_dict(dict(rd.config))
            return config, config.sumo.physics
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", RunConfigWarning)
            config = trained_config(rd, ckpt)
        notes.extend(str(w.message) for w in caught if issubclass(w.category, RunConfigWarning))
        return config, config.sumo.physics
    except Exception as exc:  # an older or hand-edited config: pictures still work
        raw = (rd.config.get("sumo") or {}).get("physics") or {}
        mirror = raw.get("mirror", "edge") if isinstance(raw, dict) else "edge"
        mirror = mirror if mirror in MIRROR_MODES else "subtree"
        notes.append(
            f"config.yaml could not be resolved ({exc}); body pictures and masses use "
            f"the default physical constants (mirror: {mirror})"
        )
        return None, PhysicsConfig(mirror=mirror)


@dataclass(frozen=True)
class Analysis:
    """The analysis results of a run directory, typed; each None where its file is absent or
    could not be read (``unreadable``: file name → why, for the page's notes)."""

    evaluation: RunEvaluation | None = None
    shapley: ShapleyAnalysis | None = None
    ablation: AblationResult | None = None
    unreadable: dict[str, str] = field(default_factory=dict)

    def checkpoints(self) -> dict[str, str]:
        """File name → the checkpoint its results were computed at (for the files read)."""
        found = {
            "evaluation.json": self.evaluation,
            "shapley.json": self.shapley,
            "ablation.json": self.ablation,
        }
        return {name: r.checkpoint for name, r in found.items() if r is not None}

    def stale(self, latest: str | None) -> dict[str, str]:
        """File name → note, for the files computed at another checkpoint than ``latest``."""
        if latest is None:
            return {}
        return {
            name: (
                f"{name} was computed at checkpoint {ck}, but the run's latest checkpoint is "
                f"{latest}: its results describe the agents of {ck} (rerun "
                f"`poem {COMMANDS[name]} RUN` for the latest)"
            )
            for name, ck in self.checkpoints().items()
            if ck and ck != latest
        }


def load_analysis(run: Path) -> Analysis:
    """The typed results of ``run``'s :data:`ANALYSIS_FILES` (their ``from_json``); a file that
    is not valid JSON or does not fit its type is listed in ``unreadable``, not raised."""
    from poem.analysis.ablation import AblationResult
    from poem.analysis.body_game import ShapleyAnalysis
    from poem.analysis.evaluate import RunEvaluation
    from poem.analysis.jsondoc import read_json

    readers: dict[str, Any] = {
        "evaluation.json": RunEvaluation.from_json,
        "shapley.json": ShapleyAnalysis.from_json,
        "ablation.json": AblationResult.from_json,
    }
    found: dict[str, Any] = {}
    unreadable: dict[str, str] = {}
    for name in ANALYSIS_FILES:
        path = run / name
        if not path.is_file():
            continue
        try:
            found[name] = readers[name](read_json(path, name), source=name)
        except UserError as exc:
            unreadable[name] = str(exc)
    return Analysis(
        evaluation=found.get("evaluation.json"),
        shapley=found.get("shapley.json"),
        ablation=found.get("ablation.json"),
        unreadable=unreadable,
    )
