"""The body-change game of paper §3.2 and Appendix 8, played with real physics, and its Shapley
analysis (``poem shapley``).

Players are the mutable body parameters (25 for the ant). For a coalition S, the hybrid body
b(S) takes the parameters in S from the evolved body b′ and the others from the original
(body-fixed) ant b (:func:`poem.genotype.hybrid`). The value

    v(S) = P(the evolved agent's controller in body b(S) beats the baseline agent)

is estimated from m matches against a fixed baseline agent d — a fixed body and a fixed policy;
by default the top-Elo body-fixed agent in the original body — as the share of matches won, the
paper's v(S) ("the proportion of these where b(S) wins", Appendix 8): a draw counts 0
(:data:`GAME_DRAW_VALUE`). ``draw_value=0.5`` counts a draw as half a win instead (poem ≤ 0.3's
only game; with many draws it credits a change that turns losses into draws); ``shapley.json``
says which was used (``settings.draw_value`` and ``game_value``).

Estimation choices (each documented where it is made):

* **Common random numbers.** Every coalition is played on the SAME episode seeds (start poses;
  with sampled actions also the same policy noise), with the same side alternation, so the
  difference v(S ∪ {i}) − v(S) is not swamped by start-pose noise.
* **Fresh matches for the ablation.** ``stream`` separates the episode seeds of the Shapley
  game (:data:`SHAPLEY_STREAM`) from those of the ablation curves (:data:`ABLATION_STREAM`),
  so the curves that test the Shapley ranking (paper §3.2) are played on other matches than
  the ones that produced it (on the same seeds, the ranking's own noise would favour the
  descending curve).
* **Endpoints.** v(∅) and v(N) enter every Shapley estimate (and their noise is shared by all
  samples); they get ``endpoint_episodes`` (default 4m) matches instead of m.
* **Zero-contribution players.** A parameter whose evolved value equals its original value
  (e.g. the ant's y-rotations, which are 0 and stay 0 under multiplicative mutation) is a null
  player: b(S) does not depend on it, so φ_i = 0 exactly. The game is reduced to the changed
  players, estimated there, and mapped back with φ_i = 0, stderr 0 for the others.
* **Batching.** All matches of all coalitions of one call of the value function are played in
  one refilling MatchBatch (chunks of ``batch_size`` concurrent matches).
* **Caching and resume.** Each coalition's result is written to the run's SQLite ``coalitions``
  table as soon as its m matches are done, under a key made of the coalition bits, the agent
  and baseline ids, the checkpoint, the number of episodes, the seed and the action mode. An
  interrupted ``poem shapley`` run again with the same arguments draws the same permutations
  and simulates only the coalitions that were not finished.
* **Error bars under common random numbers.** Because every coalition is played on the same
  seeds, part of the match noise is shared by all sampled rows: no number of permutations
  averages it out, and the estimator's sampling stderr (the spread over permutations) misses
  it. :func:`shapley_analysis` therefore adds a delete-a-block jackknife over the episode
  seeds: the seeds are split into G = min(:data:`SEED_BLOCKS`, m) blocks (seed j in block
  j mod G, for every coalition alike), the same permutations are re-scored with each block
  left out (no new matches: each coalition keeps its per-match scores), and
  stderr² = (sampling stderr)² + (seed jackknife stderr)² — conservative, since the sampling
  part also holds some match noise. The endpoints' noise is part of the jackknife.
  ``noise_std`` (reported) is the binomial standard deviation of the endpoint estimates,
  √(p̃(1 − p̃)/m_e) with the Laplace estimate p̃ = (m_e·v + 1)/(m_e + 2), the larger of v(∅)'s
  and v(N)'s; it enters the stderr only when m = 1 (no jackknife possible).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats as scipy_stats

from poem.analysis.evaluate import (
    DEFAULT_BATCH,
    MatchSpec,
    episode_seeds,
    play_matches,
    progress_bar,
)
from poem.analysis.jsondoc import JsonDoc, floats_json
from poem.analysis.runs import RunAgents
from poem.analysis.shapley import METHODS, ShapleyResult, estimate_shapley
from poem.errors import UserError
from poem.genotype import Genotype, hybrid, relative_change
from poem.pbt.population import SubPopulation
from poem.sim import rules
from poem.store.league import LeagueLog

SHAPLEY_NAME = "shapley.json"
KEY_VERSION = "bodygame-v1"
SHAPLEY_STREAM = 1
"""Episode-seed stream of the Shapley game (:func:`poem.analysis.matches.episode_seeds`)."""
ABLATION_STREAM = 2
"""Episode-seed stream of the ablation curves: matches independent of the Shapley game's."""
SEED_BLOCKS = 16
"""The most blocks of episode seeds in the Shapley stderr's jackknife (see the docstring)."""
GAME_DRAW_VALUE = 0.0
"""Credit of a draw in v(S) by default: 0, so v(S) is the share of matches won (the paper's,
Appendix 8); 0.5 (half a win) is the option ``BodyGame(draw_value=0.5)``,
``poem shapley --draw-value 0.5``."""


def game_value_text(draw_value: float) -> str:
    """What v(S) is for a draw credit (the ``game_value`` of ``shapley.json``)."""
    if draw_value == 0.0:
        return "share of matches won (the paper's v(S); a draw counts 0)"
    return f"share of matches won, a draw counting {draw_value:g} of a win"


SHAPLEY_KEYS: tuple[str, ...] = (
    "values",
    "stderr",
    "ci_low",
    "ci_high",
    "names",
    "players",
    "ranking",
    "evaluations",
    "n_samples",
    "episodes",
    "endpoint_episodes",
    "settings",
    "v_empty",
    "v_full",
    "noise_std",
    "matches_simulated",
    "matches_cached",
    "relative_change",
    "run",
    "checkpoint",
    "sampling_stderr",
    "seed_stderr",
    "game_value",
)
"""The top-level keys of ``shapley.json``."""


@dataclass(frozen=True)
class CoalitionResult:
    """The matches of one coalition's hybrid body against the baseline, from its side;
    ``scores`` are the per-match scores (1 win, ``draw_value`` draw, 0 loss) in episode-seed
    order."""

    wins: int
    draws: int
    losses: int
    reasons: dict[str, int]
    scores: tuple[float, ...] = ()
    draw_value: float = GAME_DRAW_VALUE

    @property
    def n(self) -> int:
        return self.wins + self.draws + self.losses

    @property
    def value(self) -> float:
        """The estimate of v(S): (wins + draw_value · draws) / n (default: share of wins)."""
        return (self.wins + self.draw_value * self.draws) / self.n


class BodyGame:
    """The body-change game of one run: see the module docstring.

    Args:
      run: the run's agents.
      agent_id: the evolved agent (controller and evolved body); default the top-Elo
        body-improving agent.
      baseline_id: the baseline agent, playing in its own body; default the top-Elo body-fixed
        agent.
      episodes: m, matches per coalition.
      endpoint_episodes: matches for v(∅) and v(N) (default 4m; at least m).
      seed: root of the episode seeds (the same for every coalition).
      stream: the seed stream (:data:`SHAPLEY_STREAM` or :data:`ABLATION_STREAM`): games on
        different streams play different matches.
      deterministic: mean actions (default) or sampled actions.
      batch_size: concurrent matches per MatchBatch.
      cache: the run's league log for the ``coalitions`` cache (default: open the run's
        ``league.sqlite``); ``False`` for no cache.
      quiet: no progress bar.
      draw_value: credit of a draw in v(S), in [0, 1]: 0 (default, the paper's share of
        matches won) or e.g. 0.5 (half a win). The matches, and so the cache, do not depend
        on it.

    Counters (for tests and reports): ``matches_simulated``, ``coalitions_simulated``,
    ``coalitions_cached`` (answered from the cache) over the game's lifetime.
    """

    def __init__(
        self,
        run: RunAgents,
        agent_id: int | None = None,
        baseline_id: int | None = None,
        *,
        episodes: int = 64,
        endpoint_episodes: int | None = None,
        seed: int = 0,
        stream: int = SHAPLEY_STREAM,
        deterministic: bool = True,
        batch_size: int = DEFAULT_BATCH,
        cache: LeagueLog | bool = True,
        quiet: bool = True,
        description: str = "coalitions",
        draw_value: float = GAME_DRAW_VALUE,
    ) -> None:
        if (
            isinstance(draw_value, bool)
            or not isinstance(draw_value, int | float)
            or not (0.0 <= draw_value <= 1.0)
        ):
            raise UserError(f"draw_value must be a number in [0, 1], got {draw_value!r}")
        self.draw_value = float(draw_value)
        if (
            isinstance(episodes, bool)
            or not isinstance(episodes, int | np.integer)
            or (episodes < 1)
        ):
            raise UserError(f"episodes must be an integer >= 1, got {episodes!r}")
        if endpoint_episodes is None:
            endpoint_episodes = 4 * int(episodes)
        if endpoint_episodes < episodes:
            raise UserError(
                f"endpoint_episodes ({endpoint_episodes}) must be >= episodes ({episodes})"
            )
        self.run = run
        agent = run.top(SubPopulation.BODY_IMPROVING) if agent_id is None else run.agent(agent_id)
        baseline = (
            run.top(SubPopulation.BODY_FIXED) if baseline_id is None else run.agent(baseline_id)
        )
        self.agent, self.baseline = agent, baseline
        self.original: Genotype = run.original_body()
        self.evolved: Genotype = agent.genotype
        if not self.original.same_graph(self.evolved):
            raise UserError(f"agent {agent.id}'s body does not have the original body's graph")
        self.names: tuple[str, ...] = self.evolved.parameter_names
        self.changed = self.evolved.to_vector() != self.original.to_vector()  # bool[n]
        self.players = np.flatnonzero(self.changed)
        self.episodes = int(episodes)
        self.endpoint_episodes = int(endpoint_episodes)
        self.seed = int(seed)
        self.deterministic = bool(deterministic)
        self.batch_size = int(batch_size)
        self.stream = int(stream)
        self.seeds = episode_seeds(self.seed, self.endpoint_episodes, stream=self.stream)
        self.quiet = quiet
        self.description = description
        self._own_cache = False
        if cache is True:
            self.cache: LeagueLog | None = LeagueLog(run.run_dir.league_path)
            self._own_cache = True
        elif cache is False:
            self.cache = None
        else:
            self.cache = cache
        self._memory: dict[str, CoalitionResult] = {}
        self.matches_simulated = 0
        self.coalitions_simulated = 0
        self.coalitions_cached = 0

    def close(self) -> None:
        if self._own_cache and self.cache is not None:
            self.cache.close()
            self.cache = None

    def __enter__(self) -> BodyGame:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ the game
    @property
    def n_players(self) -> int:
        """All mutable parameters (25 for the ant)."""
        return len(self.names)

    @property
    def n_changed(self) -> int:
        """Players whose evolved value differs from the original one."""
        return int(self.players.size)

    def body(self, coalition: np.ndarray) -> Genotype:
        """The hybrid body b(S) of a coalition bool[n_players]."""
        return hybrid(self.original, self.evolved, np.asarray(coalition, bool) & self.changed)

    def expand(self, reduced: np.ndarray) -> np.ndarray:
        """Coalitions of the reduced game, bool[k, n_changed], as bool[k, n_players]."""
        reduced = np.asarray(reduced, bool)
        if reduced.ndim != 2 or reduced.shape[1] != self.n_changed:
            raise UserError(
                f"reduced coalitions must have shape (k, {self.n_changed}), got {reduced.shape}"
            )
        full = np.zeros((reduced.shape[0], self.n_players), bool)
        full[:, self.players] = reduced
        return full

    def episodes_of(self, coalition: np.ndarray) -> int:
        """m, or ``endpoint_episodes`` for ∅ and N (of the changed players)."""
        c = np.asarray(coalition, bool) & self.changed
        return (
            self.endpoint_episodes
            if (not c.any() or c.sum() == self.n_changed)
            else (self.episodes)
        )

    def key(self, coalition: np.ndarray) -> str:
        """The cache key of a coalition (bits of the changed players it holds, 1 per player)."""
        c = np.asarray(coalition, bool) & self.changed
        bits = "".join("1" if b else "0" for b in c)
        return (
            f"{KEY_VERSION}|ckpt={self.run.checkpoint.name}|agent={self.agent.id}"
            f"|baseline={self.baseline.id}|episodes={self.episodes_of(c)}|seed={self.seed}"
            f"{'' if self.stream == SHAPLEY_STREAM else f'|stream={self.stream}'}"
            f"|deterministic={int(self.deterministic)}|bits={bits}"
        )

    def results(self, coalitions: np.ndarray) -> list[CoalitionResult]:
        """The match results of coalitions bool[k, n_players], simulating only those that are
        in neither the cache nor this game's memory (each distinct hybrid body once)."""
        rows = np.asarray(coalitions)
        if rows.ndim != 2 or rows.shape[1] != self.n_players:
            raise ValueError(f"coalitions must have shape (k, {self.n_players}), got {rows.shape}")
        rows = rows.astype(bool)
        keys = [self.key(r) for r in rows]
        missing: dict[str, np.ndarray] = {}
        for k, r in zip(keys, rows, strict=True):
            if k in self._memory or k in missing:
                continue
            hit = self.cache.get_coalition(k) if self.cache is not None else None
            # entries without per-match scores (written before they were kept) are replayed
            if hit is not None and "wins" in hit.meta and "scores2" in hit.meta:
                m = hit.meta
                self._memory[k] = CoalitionResult(
                    int(m["wins"]),
                    int(m["draws"]),
                    int(m["losses"]),
                    dict(m.get("reasons", {})),
                    self._scores(m["scores2"]),
                    self.draw_value,
                )
                self.coalitions_cached += 1
            else:
                missing[k] = r
        if missing:
            self._simulate(missing)
        return [self._memory[k] for k in keys]

    def _simulate(self, missing: dict[str, np.ndarray]) -> None:
        specs: list[MatchSpec] = []
        owner: list[tuple[str, bool, int]] = []  # (key, hybrid on side a, seed index)
        for k, r in missing.items():
            body = self.body(r)
            for j in range(self.episodes_of(r)):
                s = int(self.seeds[j])
                if j % 2 == 0:
                    specs.append(
                        MatchSpec(self.agent.id, self.baseline.id, body, self.baseline.genotype, s)
                    )
                else:
                    specs.append(
                        MatchSpec(self.baseline.id, self.agent.id, self.baseline.genotype, body, s)
                    )
                owner.append((k, j % 2 == 0, j))
        todo = {k: self.episodes_of(r) for k, r in missing.items()}
        reasons: dict[str, dict[str, int]] = {k: {} for k in missing}
        scores2 = {k: np.zeros(todo[k], np.int64) for k in missing}  # 2 · score per match

        def on_result(i: int, outcome: int, reason: int, length: int) -> None:
            k, side_a, j = owner[i]
            won = outcome == (rules.A_WINS if side_a else rules.B_WINS)
            lost = outcome == (rules.B_WINS if side_a else rules.A_WINS)
            scores2[k][j] = 2 if won else 0 if lost else 1
            name = rules.REASON_NAMES[reason]
            reasons[k][name] = reasons[k].get(name, 0) + 1
            self.matches_simulated += 1
            todo[k] -= 1
            if todo[k] == 0:
                s2 = scores2[k]  # the counts are those of the per-match scores
                res = CoalitionResult(
                    int((s2 == 2).sum()),
                    int((s2 == 1).sum()),
                    int((s2 == 0).sum()),
                    dict(sorted(reasons[k].items())),
                    self._scores(s2),
                    self.draw_value,
                )
                self._memory[k] = res
                self.coalitions_simulated += 1
                if self.cache is not None:
                    self.cache.put_coalition(
                        k,
                        res.value,
                        res.n,
                        {
                            "wins": res.wins,
                            "draws": res.draws,
                            "losses": res.losses,
                            "reasons": res.reasons,
                            "scores2": scores2[k].tolist(),
                            "agent": self.agent.id,
                            "baseline": self.baseline.id,
                            "coalition": [
                                self.names[i] for i in np.flatnonzero(missing[k]) if self.changed[i]
                            ],
                        },
                    )

        with progress_bar(
            len(specs), f"{self.description} ({len(missing)})", self.quiet
        ) as advance:
            play_matches(
                self.run,
                specs,
                deterministic=self.deterministic,
                batch_size=self.batch_size,
                on_result=on_result,
                progress=advance,
            )

    def _scores(self, scores2: Any) -> tuple[float, ...]:
        """Per-match scores from the cached codes (2 win, 1 draw, 0 loss)."""
        return tuple(
            1.0 if x == 2 else self.draw_value if x == 1 else 0.0
            for x in np.asarray(scores2).tolist()
        )

    def value_fn(self, coalitions: np.ndarray) -> np.ndarray:
        """v(S) for coalitions bool[k, n_players] → float[k] (shares of matches won; a draw
        counts ``draw_value``)."""
        return np.array([r.value for r in self.results(coalitions)], dtype=np.float64)

    def reduced_value_fn(self, coalitions: np.ndarray) -> np.ndarray:
        """v for coalitions of the reduced game bool[k, n_changed] → float[k]."""
        return self.value_fn(self.expand(coalitions))

    def reduced_scores_fn(self, coalitions: np.ndarray) -> list[np.ndarray]:
        """Per-match scores (episode-seed order) of coalitions of the reduced game."""
        return [np.asarray(r.scores, np.float64) for r in self.results(self.expand(coalitions))]


# --------------------------------------------------------------------------------------------
# the Shapley analysis


def binomial_std(value: float, n: int) -> float:
    """√(p̃(1 − p̃)/n) with the Laplace estimate p̃ = (n·value + 1)/(n + 2) (> 0 always)."""
    p = (n * value + 1.0) / (n + 2.0)
    return math.sqrt(p * (1.0 - p) / n)


@dataclass(frozen=True)
class ShapleyAnalysis:
    """Shapley values of all ``n_players`` parameters (0 for unchanged ones) of one game of
    run ``run`` at ``checkpoint``; :meth:`to_json` is the content of ``shapley.json`` and
    :meth:`from_json` reads it back. Non-finite entries (an infinite stderr of a single sample,
    the infinite interval around it) are written as ``null`` and read back as ±inf."""

    result: ShapleyResult  # of the reduced game (changed players)
    values: np.ndarray  # (n_players,)
    stderr: np.ndarray  # (n_players,) √(sampling_stderr² + seed_stderr²)
    sampling_stderr: np.ndarray  # (n_players,) the estimator's, over permutations/pairs
    seed_stderr: np.ndarray  # (n_players,) the seed-block jackknife's (shared match noise)
    ci_low: np.ndarray  # (n_players,) 95%
    ci_high: np.ndarray
    names: tuple[str, ...]
    players: tuple[str, ...]  # the changed parameters
    noise_std: float
    settings: dict[str, Any]
    matches_simulated: int  # by this analysis
    matches_cached: int  # matches of coalition rows answered without simulating (cache/repeat)
    relative_change: np.ndarray
    run: str
    checkpoint: str

    def ranking(self) -> list[str]:
        """Parameter names by descending Shapley value (stable)."""
        return [self.names[i] for i in np.argsort(-self.values, kind="stable")]

    @property
    def draw_value(self) -> float:
        """The credit of a draw in v(S) (``settings.draw_value``; files written before it was
        recorded counted a draw as ½)."""
        return float(self.settings.get("draw_value", 0.5))

    @property
    def unchanged(self) -> np.ndarray:
        """bool (n_players,): the parameters that are not players (their value is 0)."""
        players = set(self.players)
        return np.array([n not in players for n in self.names], bool)

    def to_json(self) -> dict[str, Any]:
        r = self.result
        return {
            "values": floats_json(self.values),
            "stderr": floats_json(self.stderr),
            "sampling_stderr": floats_json(self.sampling_stderr),
            "seed_stderr": floats_json(self.seed_stderr),
            "ci_low": floats_json(self.ci_low),
            "ci_high": floats_json(self.ci_high),
            "names": list(self.names),
            "players": list(self.players),
            "ranking": self.ranking(),
            "evaluations": r.n_evaluations,
            "n_samples": r.n_samples,
            "episodes": self.settings["episodes"],
            "endpoint_episodes": self.settings["endpoint_episodes"],
            "settings": self.settings,
            "v_empty": r.value_empty,
            "v_full": r.value_full,
            "noise_std": self.noise_std,
            "matches_simulated": self.matches_simulated,
            "matches_cached": self.matches_cached,
            "relative_change": self.relative_change.tolist(),
            "run": self.run,
            "checkpoint": self.checkpoint,
            "game_value": game_value_text(self.draw_value),
        }

    @classmethod
    def from_json(cls, data: Any, source: str = SHAPLEY_NAME) -> ShapleyAnalysis:
        """The analysis of a ``shapley.json`` document (:data:`SHAPLEY_KEYS`; ``ranking``,
        ``episodes``, ``endpoint_episodes`` and ``game_value`` are derived, not read); a
        missing key, a value of the wrong type or lists of different lengths raise
        :class:`UserError` naming ``source`` and the key."""
        d = JsonDoc.of(data, source)
        names = d.texts("names")
        if not names:
            raise UserError(f"{source}: names is empty; it lists every body parameter")
        n = len(names)
        players = d.texts("players")
        unknown = sorted(set(players) - set(names))
        if unknown:
            raise UserError(f"{source}: players holds parameters that are not in names: {unknown}")
        st = d.doc("settings")
        for key in ("agent", "baseline", "episodes", "endpoint_episodes"):
            st.integer(key)
        method = st.text("method")
        if st.has("draw_value"):
            st.number("draw_value")
        values = d.floats("values", size=n)
        sampling = d.floats("sampling_stderr", math.inf, size=n)
        changed = np.array([nm in set(players) for nm in names], bool)
        result = ShapleyResult(
            values=values[changed],
            stderr=sampling[changed],
            n_evaluations=d.integer("evaluations"),
            method=method,
            n_samples=d.integer("n_samples"),
            value_empty=d.number("v_empty"),
            value_full=d.number("v_full"),
        )
        return cls(
            result=result,
            values=values,
            stderr=d.floats("stderr", math.inf, size=n),
            sampling_stderr=sampling,
            seed_stderr=d.floats("seed_stderr", math.inf, size=n),
            ci_low=d.floats("ci_low", -math.inf, size=n),
            ci_high=d.floats("ci_high", math.inf, size=n),
            names=names,
            players=players,
            noise_std=d.number("noise_std"),
            settings=dict(st.data),
            matches_simulated=d.integer("matches_simulated"),
            matches_cached=d.integer("matches_cached"),
            relative_change=d.floats("relative_change", size=n),
            run=d.text("run"),
            checkpoint=d.text("checkpoint"),
        )


def seed_jackknife_stderr(
    scores_fn: Callable[[np.ndarray], list[np.ndarray]],
    n: int,
    blocks: int,
    *,
    budget: int,
    method: str,
    seed: int,
) -> np.ndarray:
    """The delete-a-block jackknife stderr (n,) of the Shapley estimate over episode seeds.

    ``scores_fn`` maps coalitions bool[k, n] to each one's per-match scores in seed order
    (played on common seeds). Seed j is in block j mod ``blocks``; for each block the estimator
    is re-run with the same ``budget``, ``method`` and ``seed`` (so on the same coalitions) on
    values that leave that block's matches out: Var = (G − 1)/G · Σ_g (φ̂₋g − φ̄)².
    """
    if blocks < 2:
        raise ValueError(f"the seed jackknife needs >= 2 blocks, got {blocks}")
    phis = []
    for g in range(blocks):

        def left_out(rows: np.ndarray, g: int = g) -> np.ndarray:
            out = []
            for sc in scores_fn(rows):
                if sc.size < blocks:
                    raise ValueError(
                        f"a coalition has {sc.size} per-match scores, fewer "
                        f"than the {blocks} seed blocks"
                    )
                out.append(sc[np.arange(sc.size) % blocks != g].mean())
            return np.asarray(out, np.float64)

        phis.append(estimate_shapley(left_out, n, budget=budget, method=method, seed=seed).values)
    p = np.asarray(phis)
    return np.sqrt((blocks - 1) / blocks * ((p - p.mean(axis=0)) ** 2).sum(axis=0))


def shapley_analysis(
    game: BodyGame, *, budget: int = 1000, method: str = "antithetic", seed: int = 0
) -> ShapleyAnalysis:
    """Estimate the Shapley values of ``game`` with at most ``budget`` coalition evaluations.

    v(∅) and v(N) are evaluated first (their binomial noise gives ``noise_std``); then
    :func:`poem.analysis.shapley.estimate_shapley` runs on the reduced game (changed players
    only), its first rows being answered from the game's memory, and
    :func:`seed_jackknife_stderr` adds the match noise that the common seeds share (module
    docstring); the 95% intervals use Student-t quantiles.

    Raises ``ValueError`` when no parameter changed (nothing to attribute) or for a bad
    method/budget (named).
    """
    if method not in METHODS:
        raise UserError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
    n = game.n_changed
    if n == 0:
        raise UserError(
            f"agent {game.agent.id} has the original body (no parameter changed): there are no "
            f"body changes to attribute; pick a body-improving agent with --agent"
        )
    before_sim = game.matches_simulated
    ends = np.zeros((2, n), bool)
    ends[1] = True
    v_ends = game.reduced_value_fn(ends)
    noise = max(binomial_std(float(v), game.endpoint_episodes) for v in v_ends)
    blocks = min(SEED_BLOCKS, game.episodes)
    res = estimate_shapley(
        game.reduced_value_fn,
        n,
        budget=int(budget),
        method=method,
        seed=int(seed),
        noise_std=None if blocks >= 2 else noise,
    )
    seed_se = (
        seed_jackknife_stderr(
            game.reduced_scores_fn, n, blocks, budget=int(budget), method=method, seed=int(seed)
        )
        if blocks >= 2
        else np.zeros(n)
    )
    se = np.sqrt(res.stderr**2 + seed_se**2)
    # Student-t on the smaller of the two variance estimates' degrees of freedom
    dof = res.dof if blocks < 2 else blocks - 1 if res.n_samples == 0 else min(res.dof, blocks - 1)
    q = float(scipy_stats.t.ppf(0.975, dof)) if dof >= 1 else math.inf
    with np.errstate(invalid="ignore"):  # inf · 0 for an exactly known entry
        half = np.where(se == 0.0, 0.0, q * se)
    values, stderr = np.zeros(game.n_players), np.zeros(game.n_players)
    sampling, seed_part = np.zeros(game.n_players), np.zeros(game.n_players)
    values[game.players], stderr[game.players] = res.values, se
    sampling[game.players], seed_part[game.players] = res.stderr, seed_se
    lo, hi = values.copy(), values.copy()
    lo[game.players], hi[game.players] = res.values - half, res.values + half
    settings = {
        "agent": game.agent.id,
        "baseline": game.baseline.id,
        "method": method,
        "budget": int(budget),
        "seed": int(seed),
        "episode_seed": game.seed,
        "episodes": game.episodes,
        "endpoint_episodes": game.endpoint_episodes,
        "deterministic": game.deterministic,
        "draw_value": game.draw_value,
        "seed_blocks": blocks if blocks >= 2 else 0,
    }
    # every coalition row the estimator used, with its number of matches
    rows_matches = 2 * game.endpoint_episodes + (res.n_evaluations - 2) * game.episodes
    simulated = game.matches_simulated - before_sim
    return ShapleyAnalysis(
        result=res,
        values=values,
        stderr=stderr,
        sampling_stderr=sampling,
        seed_stderr=seed_part,
        ci_low=lo,
        ci_high=hi,
        names=game.names,
        players=tuple(game.names[i] for i in game.players),
        noise_std=noise,
        settings=settings,
        matches_simulated=simulated,
        matches_cached=max(rows_matches - simulated, 0),
        relative_change=relative_change(game.evolved, game.original),
        run=str(game.run.path),
        checkpoint=game.run.checkpoint.name,
    )
