"""Head-to-head evaluation of a run's agents (paper §3.1), on the match engine of
:mod:`poem.analysis.matches`.

Protocol of a head-to-head (:func:`head_to_head`, :func:`head_to_heads`) between X and Y:

* M matches with fixed episode seeds (:func:`episode_seeds`; the same M seeds for every
  match-up of one evaluation, so match-ups are compared on the same start poses);
* sides alternate: X plays side a in matches 0, 2, 4, … and side b in the others, which
  removes any side bias (⌈M/2⌉ matches on side a);
* deterministic mean actions by default; ``deterministic=False`` samples from the Gaussian
  policies with per-match noise (:meth:`poem.analysis.runs.RunAgents.act`);
* X's win rate counts draws (time limit, double loss, physics blow-up) as ½, with a 95%
  Wilson interval (:func:`poem.analysis.stats.win_rate_summary`), plus the count of every
  reason a match ended, overall and by X's result.

Evaluation of a run (:func:`evaluate_run`, ``poem evaluate``; §3.1):

(a) the top-Elo body-improving agent vs the top-Elo body-fixed agent, each in its own body;
(b) the transplant test as the paper runs it (§3.1: "the win-rate of the body-fixed population
    against that of the body-improving controllers fit into the unevolved body"):
    ``transplant_vs_population``, every body-improving controller placed in the unevolved
    (body-fixed) body against every body-fixed agent, ``population_matches`` matches per pair;
    the run's controllers "outperform" when their pooled win rate exceeds ½ (the paper: in 64%
    of its runs);
(b′) top against top: the top body-improving controller in the unevolved body vs the top
    body-fixed agent (``transplant_vs_fixed``), and optionally vs every body-fixed agent;
(c) the final Elo rating of every agent (from the checkpoint evaluated);
plus the change of the evolved body (width, height, mass, centre-of-mass height; per-parameter
relative change). The result, :class:`RunEvaluation`, is the content of ``evaluation.json``
(:meth:`~RunEvaluation.to_json`; :meth:`~RunEvaluation.from_json` reads it back into the typed
rows :class:`HeadToHead`, :class:`PopulationTest` and :class:`AgentRow`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from poem.analysis.jsondoc import JsonDoc
from poem.analysis.jsondoc import read_json as read_json  # (re-exported: the CLI's readers)
from poem.analysis.jsondoc import write_json as write_json
from poem.analysis.matches import (
    DEFAULT_BATCH,
    MatchOutcomes,
    MatchSpec,
    episode_seeds,
    play_matches,
)
from poem.analysis.morphology import body_change
from poem.analysis.runs import RunAgents
from poem.analysis.stats import win_rate_summary
from poem.errors import UserError
from poem.genotype import Genotype, body_id
from poem.pbt.population import Agent, SubPopulation
from poem.progress import ProgressFn, progress_bar
from poem.sim import rules

DRAW_VALUE = 0.5
"""Credit of a draw in every win rate of the analysis (half a win)."""


DEFAULT_POPULATION_MATCHES = 20
"""Matches per (body-improving controller, body-fixed agent) pair of the population transplant
test: 64 × 64 pairs of the paper's population are 81,920 matches."""

EVALUATION_NAME = "evaluation.json"


# --------------------------------------------------------------------------------------------
# head-to-head


@dataclass(frozen=True)
class Contestant:
    """A controller (the policy of agent ``agent_id``) placed in ``body``."""

    agent_id: int
    body: Genotype
    label: str

    @property
    def body_id(self) -> str:
        return body_id(self.body)


def contestant(
    run: RunAgents, agent_id: int, body: Genotype | None = None, label: str | None = None
) -> Contestant:
    """Agent ``agent_id``'s controller in ``body`` (default: its own body)."""
    a = run.agent(agent_id)
    g = a.genotype if body is None else body
    if label is None:
        label = f"{a.subpop.value} #{a.id}" + ("" if body is None else " (other body)")
    return Contestant(a.id, g, label)


@dataclass(frozen=True)
class ContestantRow:
    """A contestant as a result records it: its label, controller (agent id) and body id."""

    label: str
    agent_id: int
    body_id: str

    @classmethod
    def of(cls, c: Contestant) -> ContestantRow:
        return cls(c.label, c.agent_id, c.body_id)

    def to_json(self) -> dict[str, Any]:
        return {"label": self.label, "agent": self.agent_id, "body": self.body_id}

    @classmethod
    def from_json(cls, data: Any, source: str = EVALUATION_NAME) -> ContestantRow:
        d = JsonDoc.of(data, source)
        return cls(d.text("label"), d.integer("agent"), d.text("body"))


def _no_matches() -> np.ndarray:
    return np.zeros(0, bool)


def _no_scores() -> np.ndarray:
    return np.zeros(0, np.float64)


@dataclass(frozen=True)
class HeadToHead:
    """X against Y over ``n_matches`` matches; counts and rates from X's point of view.

    ``win_rate`` counts draws as ½; [``ci_low``, ``ci_high``] is its 95% Wilson interval.
    ``reasons`` counts why each match ended; ``reasons_by_result`` splits them by X's result
    ("win", "draw", "loss"). ``x_side_a`` (bool[M]) and ``score`` (f64[M], 1/½/0 for X) are
    per match, in seed order, as played; ``evaluation.json`` keeps only ``x_side_a_matches``,
    so a head-to-head read back (:meth:`from_json`) has them empty.
    """

    x: ContestantRow
    y: ContestantRow
    wins: int
    draws: int
    losses: int
    n_matches: int
    win_rate: float
    ci_low: float
    ci_high: float
    reasons: dict[str, int]
    reasons_by_result: dict[str, dict[str, int]]
    mean_length: float
    deterministic: bool
    x_side_a_matches: int
    x_side_a: np.ndarray = field(default_factory=_no_matches, repr=False, compare=False)
    score: np.ndarray = field(default_factory=_no_scores, repr=False, compare=False)

    def to_json(self) -> dict[str, Any]:
        return {
            "x": self.x.to_json(),
            "y": self.y.to_json(),
            "n_matches": self.n_matches,
            "wins": self.wins,
            "draws": self.draws,
            "losses": self.losses,
            "win_rate": self.win_rate,
            "ci_low": self.ci_low,
            "ci_high": self.ci_high,
            "reasons": self.reasons,
            "reasons_by_result": self.reasons_by_result,
            "mean_length": self.mean_length,
            "x_side_a_matches": self.x_side_a_matches,
            "deterministic": self.deterministic,
        }

    @classmethod
    def from_json(cls, data: Any, source: str = EVALUATION_NAME) -> HeadToHead:
        d = JsonDoc.of(data, source)
        by = d.doc("reasons_by_result")
        h = cls(
            x=ContestantRow.from_json(d.doc("x")),
            y=ContestantRow.from_json(d.doc("y")),
            wins=d.integer("wins"),
            draws=d.integer("draws"),
            losses=d.integer("losses"),
            n_matches=d.integer("n_matches"),
            win_rate=d.number("win_rate"),
            ci_low=d.number("ci_low"),
            ci_high=d.number("ci_high"),
            reasons=d.counts("reasons"),
            reasons_by_result={str(k): by.counts(k) for k in by.data},
            mean_length=d.number("mean_length"),
            deterministic=d.flag("deterministic"),
            x_side_a_matches=d.integer("x_side_a_matches"),
        )
        if h.wins + h.draws + h.losses != h.n_matches:
            raise UserError(
                f"{source}: {d.where('n_matches')} is {h.n_matches}, but wins + draws + losses "
                f"is {h.wins + h.draws + h.losses}"
            )
        return h


def head_to_head_specs(x: Contestant, y: Contestant, seeds: np.ndarray) -> list[MatchSpec]:
    """The M matches of X vs Y: X on side a in even matches, on side b in odd ones."""
    out = []
    for j, s in enumerate(np.asarray(seeds).tolist()):
        if j % 2 == 0:
            out.append(MatchSpec(x.agent_id, y.agent_id, x.body, y.body, int(s)))
        else:
            out.append(MatchSpec(y.agent_id, x.agent_id, y.body, x.body, int(s)))
    return out


def x_scores(
    outcome: np.ndarray, x_side_a: np.ndarray, draw_value: float = DRAW_VALUE
) -> np.ndarray:
    """X's score per match (1 win, ``draw_value`` draw, 0 loss) from rules outcome codes."""
    outcome = np.asarray(outcome)
    x_won = np.where(x_side_a, outcome == rules.A_WINS, outcome == rules.B_WINS)
    x_lost = np.where(x_side_a, outcome == rules.B_WINS, outcome == rules.A_WINS)
    return np.where(x_won, 1.0, np.where(x_lost, 0.0, draw_value))


def summarize(
    x: Contestant, y: Contestant, outcomes: MatchOutcomes, x_side_a: np.ndarray, deterministic: bool
) -> HeadToHead:
    """A :class:`HeadToHead` from the outcomes of the matches of :func:`head_to_head_specs`."""
    score = x_scores(outcomes.outcome, x_side_a, draw_value=0.5)
    result = np.where(score == 1.0, "win", np.where(score == 0.0, "loss", "draw"))
    wins, draws, losses = (int(np.sum(result == r)) for r in ("win", "draw", "loss"))
    s = win_rate_summary(wins, draws, losses, draw_value=DRAW_VALUE)
    names = [rules.REASON_NAMES[int(r)] for r in outcomes.reason]
    reasons = {k: names.count(k) for k in sorted(set(names))}
    by_result = {
        r: {
            k: sum(1 for nm, rr in zip(names, result, strict=True) if nm == k and rr == r)
            for k in sorted(set(names))
        }
        for r in ("win", "draw", "loss")
    }
    by_result = {r: {k: c for k, c in d.items() if c} for r, d in by_result.items()}
    side_a = np.asarray(x_side_a, bool)
    return HeadToHead(
        x=ContestantRow.of(x),
        y=ContestantRow.of(y),
        wins=wins,
        draws=draws,
        losses=losses,
        n_matches=s.n_matches,
        win_rate=s.win_rate,
        ci_low=s.ci_low,
        ci_high=s.ci_high,
        reasons=reasons,
        reasons_by_result=by_result,
        mean_length=float(np.mean(outcomes.length)),
        deterministic=deterministic,
        x_side_a_matches=int(side_a.sum()),
        x_side_a=side_a,
        score=score,
    )


def head_to_heads(
    run: RunAgents,
    matchups: Sequence[tuple[Contestant, Contestant]],
    n_matches: int,
    *,
    seed: int = 0,
    deterministic: bool = True,
    batch_size: int = DEFAULT_BATCH,
    progress: ProgressFn | None = None,
) -> list[HeadToHead]:
    """Several head-to-heads played together in one MatchBatch, all on the same M seeds."""
    if (
        isinstance(n_matches, bool)
        or not isinstance(n_matches, int | np.integer)
        or (n_matches < 1)
    ):
        raise UserError(f"number of matches must be an integer >= 1, got {n_matches!r}")
    seeds = episode_seeds(seed, int(n_matches))
    specs: list[MatchSpec] = []
    for x, y in matchups:
        specs += head_to_head_specs(x, y, seeds)
    out = play_matches(
        run, specs, deterministic=deterministic, batch_size=batch_size, progress=progress
    )
    x_side_a = np.arange(n_matches) % 2 == 0
    results = []
    for k, (x, y) in enumerate(matchups):
        part = slice(k * n_matches, (k + 1) * n_matches)
        results.append(
            summarize(x, y, MatchOutcomes(*(a[part] for a in out)), x_side_a, deterministic)
        )
    return results


def head_to_head(
    run: RunAgents,
    x: Contestant,
    y: Contestant,
    n_matches: int,
    *,
    seed: int = 0,
    deterministic: bool = True,
    batch_size: int = DEFAULT_BATCH,
    progress: ProgressFn | None = None,
) -> HeadToHead:
    """X vs Y over ``n_matches`` matches (see the module docstring for the protocol)."""
    return head_to_heads(
        run,
        [(x, y)],
        n_matches,
        seed=seed,
        deterministic=deterministic,
        batch_size=batch_size,
        progress=progress,
    )[0]


# --------------------------------------------------------------------------------------------
# the evaluation of a run


@dataclass(frozen=True)
class PairResult:
    """One (controller X, opponent Y) pair of a :class:`PopulationTest`, from X's side."""

    x: int
    y: int
    wins: int
    draws: int
    losses: int
    win_rate: float

    @classmethod
    def of(cls, h: HeadToHead) -> PairResult:
        return cls(h.x.agent_id, h.y.agent_id, h.wins, h.draws, h.losses, h.win_rate)

    def to_json(self) -> dict[str, Any]:
        return {
            "x": self.x,
            "y": self.y,
            "wins": self.wins,
            "draws": self.draws,
            "losses": self.losses,
            "win_rate": self.win_rate,
        }

    @classmethod
    def from_json(cls, data: Any, source: str = EVALUATION_NAME) -> PairResult:
        d = JsonDoc.of(data, source)
        return cls(
            d.integer("x"),
            d.integer("y"),
            d.integer("wins"),
            d.integer("draws"),
            d.integer("losses"),
            d.number("win_rate"),
        )


@dataclass(frozen=True)
class PopulationTest:
    """Controllers X₁…X_a against opponents Y₁…Y_b, every pair over the same M seeds; the
    pooled counts from the X side. ``win_rate`` counts draws as ½; [``ci_low``, ``ci_high``] is
    the Wilson interval of the pooled matches, which ignores that matches of one pair share
    their agents (a lower bound on the uncertainty). ``pairs`` holds every pair's counts;
    ``reasons`` why the pooled matches ended, as played (``evaluation.json`` does not keep
    them: a test read back with :meth:`from_json` has none)."""

    pairs: tuple[PairResult, ...]
    controllers: tuple[int, ...]
    opponents: tuple[int, ...]
    matches_per_pair: int
    wins: int
    draws: int
    losses: int
    win_rate: float
    ci_low: float
    ci_high: float
    reasons: dict[str, int] = field(default_factory=dict, compare=False)

    @property
    def n_matches(self) -> int:
        return self.wins + self.draws + self.losses

    def _by(self, ids: tuple[int, ...], side: str) -> list[dict[str, Any]]:
        out = []
        for i in ids:
            ps = [p for p in self.pairs if (p.x if side == "x" else p.y) == i]
            w, d, lo = (sum(getattr(p, k) for p in ps) for k in ("wins", "draws", "losses"))
            out.append(
                {
                    "agent": i,
                    "wins": w,
                    "draws": d,
                    "losses": lo,
                    "win_rate": (w + DRAW_VALUE * d) / max(w + d + lo, 1),
                }
            )
        return out

    def to_json(self) -> dict[str, Any]:
        return {
            "controllers": list(self.controllers),
            "opponents": list(self.opponents),
            "matches_per_pair": self.matches_per_pair,
            "n_matches": self.n_matches,
            "wins": self.wins,
            "draws": self.draws,
            "losses": self.losses,
            "win_rate": self.win_rate,
            "ci_low": self.ci_low,
            "ci_high": self.ci_high,
            "by_controller": self._by(self.controllers, "x"),
            "by_opponent": self._by(self.opponents, "y"),
            "pairs": [p.to_json() for p in self.pairs],
        }

    @classmethod
    def from_json(cls, data: Any, source: str = EVALUATION_NAME) -> PopulationTest:
        """The test of ``to_json``'s layout; ``n_matches``, ``by_controller`` and
        ``by_opponent`` are derived from the pairs and not read."""
        d = JsonDoc.of(data, source)
        return cls(
            pairs=tuple(PairResult.from_json(p) for p in d.docs("pairs")),
            controllers=d.integers("controllers"),
            opponents=d.integers("opponents"),
            matches_per_pair=d.integer("matches_per_pair"),
            wins=d.integer("wins"),
            draws=d.integer("draws"),
            losses=d.integer("losses"),
            win_rate=d.number("win_rate"),
            ci_low=d.number("ci_low"),
            ci_high=d.number("ci_high"),
        )


def population_test(pairs: Sequence[HeadToHead]) -> PopulationTest:
    """Pool the head-to-heads of every (controller, opponent) pair (see :class:`PopulationTest`)."""
    if not pairs:
        raise ValueError("population_test: no pairs")
    w, d, lo = (sum(getattr(h, k) for h in pairs) for k in ("wins", "draws", "losses"))
    s = win_rate_summary(w, d, lo, draw_value=DRAW_VALUE)
    xs = tuple(dict.fromkeys(h.x.agent_id for h in pairs))
    ys = tuple(dict.fromkeys(h.y.agent_id for h in pairs))
    reasons: dict[str, int] = {}
    for h in pairs:
        for k, v in h.reasons.items():
            reasons[k] = reasons.get(k, 0) + v
    return PopulationTest(
        pairs=tuple(PairResult.of(h) for h in pairs),
        controllers=xs,
        opponents=ys,
        matches_per_pair=pairs[0].n_matches,
        wins=w,
        draws=d,
        losses=lo,
        win_rate=s.win_rate,
        ci_low=s.ci_low,
        ci_high=s.ci_high,
        reasons=dict(sorted(reasons.items())),
    )


_SUBPOPS = tuple(s.value for s in SubPopulation)


@dataclass(frozen=True)
class AgentRow:
    """An agent as ``evaluation.json`` records it: id, sub-population (its value, e.g.
    ``"body_fixed"``), final Elo, generation, frames learned from and body id."""

    id: int
    subpop: str
    elo: float
    generation: int
    frames: int
    body: str

    @classmethod
    def of(cls, a: Agent) -> AgentRow:
        return cls(a.id, a.subpop.value, a.rating, a.generation, a.frames, a.body_id)

    def to_json(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "subpop": self.subpop,
            "elo": self.elo,
            "generation": self.generation,
            "frames": self.frames,
            "body": self.body,
        }

    @classmethod
    def from_json(cls, data: Any, source: str = EVALUATION_NAME) -> AgentRow:
        d = JsonDoc.of(data, source)
        subpop = d.text("subpop")
        if subpop not in _SUBPOPS:
            raise d.error("subpop", f"one of {', '.join(_SUBPOPS)}", subpop)
        return cls(
            d.integer("id"),
            subpop,
            d.number("elo"),
            d.integer("generation"),
            d.integer("frames"),
            d.text("body"),
        )


BODY_CHANGE_KEYS: tuple[str, ...] = ("original", "evolved", "relative", "parameters")
"""The keys of :func:`body_change` (``evaluation.json``'s ``body``), each an object of numbers."""


@dataclass(frozen=True)
class RunEvaluation:
    """The §3.1 evaluation of one run (:func:`evaluate_run`); :meth:`to_json` is the content of
    ``evaluation.json`` and :meth:`from_json` reads it back. ``agents`` are in the order of
    its ``elo`` list: by descending Elo; ``body`` is :func:`body_change`'s."""

    run: str
    checkpoint: str
    total_frames: int
    settings: dict[str, Any]
    top_body_improving: AgentRow
    top_body_fixed: AgentRow
    evolved_vs_fixed: HeadToHead
    transplant_vs_fixed: HeadToHead
    transplant_vs_all_fixed: tuple[HeadToHead, ...]
    transplant_vs_population: PopulationTest
    agents: tuple[AgentRow, ...]
    body: dict[str, Any]

    def to_json(self) -> dict[str, Any]:
        return {
            "run": self.run,
            "checkpoint": self.checkpoint,
            "total_frames": self.total_frames,
            "settings": self.settings,
            "top_body_improving": self.top_body_improving.to_json(),
            "top_body_fixed": self.top_body_fixed.to_json(),
            "evolved_vs_fixed": self.evolved_vs_fixed.to_json(),
            "transplant_vs_fixed": self.transplant_vs_fixed.to_json(),
            "transplant_vs_all_fixed": [h.to_json() for h in self.transplant_vs_all_fixed],
            "transplant_vs_population": self.transplant_vs_population.to_json(),
            "elo": [a.to_json() for a in self.agents],
            "body": self.body,
        }

    @classmethod
    def from_json(cls, data: Any, source: str = EVALUATION_NAME) -> RunEvaluation:
        """The evaluation of an ``evaluation.json`` document; a missing key or a value of the
        wrong type raises :class:`UserError` naming ``source`` and the key."""
        d = JsonDoc.of(data, source)
        body = d.doc("body")
        agents = tuple(AgentRow.from_json(a) for a in d.docs("elo"))
        if not agents:
            raise UserError(f"{source}: elo is empty; it lists every agent of the run")
        return cls(
            run=d.text("run"),
            checkpoint=d.text("checkpoint"),
            total_frames=d.integer("total_frames"),
            settings=d.mapping("settings"),
            top_body_improving=AgentRow.from_json(d.doc("top_body_improving")),
            top_body_fixed=AgentRow.from_json(d.doc("top_body_fixed")),
            evolved_vs_fixed=HeadToHead.from_json(d.doc("evolved_vs_fixed")),
            transplant_vs_fixed=HeadToHead.from_json(d.doc("transplant_vs_fixed")),
            transplant_vs_all_fixed=tuple(
                HeadToHead.from_json(h) for h in d.docs("transplant_vs_all_fixed")
            ),
            transplant_vs_population=PopulationTest.from_json(d.doc("transplant_vs_population")),
            agents=agents,
            body={k: body.numbers(k) for k in BODY_CHANGE_KEYS},
        )


EVALUATION_KEYS: tuple[str, ...] = (
    "run",
    "checkpoint",
    "total_frames",
    "settings",
    "top_body_improving",
    "top_body_fixed",
    "evolved_vs_fixed",
    "transplant_vs_fixed",
    "transplant_vs_all_fixed",
    "transplant_vs_population",
    "elo",
    "body",
)
"""The top-level keys of ``evaluation.json``."""


def evaluate_run(
    run: RunAgents,
    n_matches: int = 200,
    *,
    seed: int = 0,
    deterministic: bool = True,
    all_fixed: bool = False,
    population_matches: int = DEFAULT_POPULATION_MATCHES,
    batch_size: int = DEFAULT_BATCH,
    quiet: bool = True,
) -> RunEvaluation:
    """The §3.1 evaluation of one run: (a), (b), (b′) and (c) of the module docstring.

    The top-agent match-ups are played together, each over the same ``n_matches`` episode
    seeds; ``all_fixed`` adds the top transplanted controller against every body-fixed agent.
    The population transplant test plays every (body-improving controller in the original
    body, body-fixed agent) pair over the first ``population_matches`` of those seeds.
    """
    if (
        isinstance(population_matches, bool)
        or not isinstance(population_matches, int | np.integer)
        or population_matches < 1
    ):
        raise UserError(f"population_matches must be an integer >= 1, got {population_matches!r}")
    best_i = run.top(SubPopulation.BODY_IMPROVING)
    best_f = run.top(SubPopulation.BODY_FIXED)
    original = run.original_body()
    evolved = contestant(run, best_i.id, label=f"improving #{best_i.id}")
    fixed = contestant(run, best_f.id, label=f"fixed #{best_f.id}")
    transplant = contestant(
        run, best_i.id, original, label=f"improving #{best_i.id} in the original body"
    )
    matchups = [(evolved, fixed), (transplant, fixed)]
    others = []
    if all_fixed:  # the top body-fixed agent's match-up is (b) itself, not played twice
        others = [
            contestant(run, a.id, label=f"fixed #{a.id}")
            for a in run.agents(SubPopulation.BODY_FIXED)
            if a.id != best_f.id
        ]
        matchups += [(transplant, o) for o in others]
    population = [
        (
            contestant(run, i.id, original, label=f"improving #{i.id} in the original body"),
            contestant(run, f.id, label=f"fixed #{f.id}"),
        )
        for i in run.agents(SubPopulation.BODY_IMPROVING)
        for f in run.agents(SubPopulation.BODY_FIXED)
    ]
    total = len(matchups) * n_matches + len(population) * int(population_matches)
    with progress_bar(total, "poem evaluate", quiet) as advance:
        results = head_to_heads(
            run,
            matchups,
            n_matches,
            seed=seed,
            deterministic=deterministic,
            batch_size=batch_size,
            progress=advance,
        )
        pop_results = head_to_heads(
            run,
            population,
            int(population_matches),
            seed=seed,
            deterministic=deterministic,
            batch_size=batch_size,
            progress=advance,
        )
    vs_all = sorted([results[1], *results[2:]] if all_fixed else [], key=lambda h: h.y.agent_id)
    settings = {
        "matches": int(n_matches),
        "seed": int(seed),
        "deterministic": bool(deterministic),
        "all_fixed": bool(all_fixed),
        "population_matches": int(population_matches),
        "draw_value": DRAW_VALUE,
    }
    return RunEvaluation(
        run=str(run.path),
        checkpoint=run.checkpoint.name,
        total_frames=run.total_frames,
        settings=settings,
        top_body_improving=AgentRow.of(best_i),
        top_body_fixed=AgentRow.of(best_f),
        evolved_vs_fixed=results[0],
        transplant_vs_fixed=results[1],
        transplant_vs_all_fixed=tuple(vs_all),
        transplant_vs_population=population_test(pop_results),
        agents=tuple(AgentRow.of(a) for a in sorted(run.population, key=lambda a: -a.rating)),
        body=body_change(original, best_i.genotype, run.config.sumo.physics),
    )
