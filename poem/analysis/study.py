"""Statistics over k runs (paper §3.1; ``poem study RUN1 RUN2 …``).

The paper's headline statistics (:data:`HEADLINE`), each as the number and fraction of runs
where it holds and a one-sided exact binomial test:

1. ``top_elo_is_body_improving`` — the top-Elo agent of the whole population is
   body-improving (the paper's: "we examine the proportion of runs where the highest Elo agent
   is a body-improving agent … in over 70% of the runs … a binomial test shows this to be
   significant at the p < 0.001 level"). H₀: the top agent is body-improving with probability
   n_body_improving / n in each run (½ for the paper's 64 + 64; a Poisson-binomial test when
   runs differ).
2. ``evolved_beats_fixed`` — top vs top: the top body-improving agent wins more than half of
   its matches against the top body-fixed agent, each in its own body (not in the paper, which
   compares Elo ratings; this plays them).
3. ``transplant_vs_population`` — the transplant test as the paper runs it: the body-improving
   controllers in the unevolved body win more than half of their matches against the
   body-fixed population (pooled over every pair; the paper: "in 64% of the runs").
   ``transplant_beats_fixed`` is the top-vs-top version (the top body-improving controller in
   the unevolved body against the top body-fixed agent).

For the head-to-head tests a run counts when its win rate (draws ½) exceeds ½ (exactly ½ does
not count); H₀: p = ½. The study also gives the mean change of the evolved bodies (width,
height, mass, the centre of mass's height above the platform; each parameter's relative
change) — the paper's "15% wider, 6% higher, 25% heavier … a lower center of gravity".

With each run's ``shapley.json`` and ``ablation.json`` (``poem shapley RUN``, ``poem ablation
RUN``), the study also gathers the Shapley values of the top evolved bodies and the ablation
curves over runs, and from every run's league log the spread of the evolving bodies over
training (:mod:`poem.analysis.over_runs`): ``shapley_over_runs``, ``ablation_over_runs``,
``body_spread`` and ``top_body_spread`` (how far apart the runs' top bodies are).

A run whose ``evaluation.json`` was made with the same settings (matches, population matches,
seed, action mode) at its current latest checkpoint is not re-evaluated; the study writes
no results into run directories (it reads their files and league logs).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from poem.analysis.evaluate import (
    DEFAULT_POPULATION_MATCHES,
    EVALUATION_NAME,
    HeadToHead,
    PopulationTest,
    RunEvaluation,
    evaluate_run,
)
from poem.analysis.jsondoc import JsonDoc, read_json
from poem.analysis.morphology import SUMMARY_KEYS
from poem.analysis.over_runs import (
    ablation_over_runs,
    run_body_analyses,
    shapley_over_runs,
    spread_over_runs,
)
from poem.analysis.runs import check_run, load_run
from poem.analysis.stats import binomial_test_p, poisson_binomial_test_p
from poem.errors import UserError

STUDY_NAME = "study.json"
STUDY_KEYS: tuple[str, ...] = (
    "n_runs",
    "settings",
    "headline",
    "top_elo_is_body_improving",
    "evolved_beats_fixed",
    "transplant_vs_population",
    "transplant_beats_fixed",
    "body_change",
    "parameter_change",
    "top_body_spread",
    "shapley_over_runs",
    "ablation_over_runs",
    "body_spread",
    "runs",
)
"""The top-level keys of ``study.json``."""

HEADLINE: dict[str, str] = {
    "top_elo_is_body_improving": "the top-Elo agent is body-improving (the paper's: \"over 70% "
    'of the runs", p < 0.001 over 50 runs)',
    "evolved_beats_fixed": "top vs top: the top body-improving agent beats the top body-fixed "
    "agent head to head (not in the paper, which compares Elo)",
    "transplant_vs_population": "transplant test: the body-improving controllers in the "
    "unevolved body beat the body-fixed population (the paper's: "
    '"64% of the runs")',
}
"""The paper's three headline statistics (study keys → what they say), in print order."""


def _test(flags: Sequence[bool], null: Sequence[float] | None = None) -> dict[str, Any]:
    """Runs where ``flags`` holds, and the one-sided p-value against H₀: run r's flag holds
    with probability ``null[r]`` (default ½ for every run)."""
    k, n = int(sum(flags)), len(flags)
    out: dict[str, Any] = {"runs": k, "of": n, "fraction": k / n}
    if null is None:
        out["p_value"] = binomial_test_p(k, n, 0.5, "greater")
    else:
        out["p_value"] = poisson_binomial_test_p(k, null)
        out["null_probability"] = float(np.mean(null))
    return out


def _mean_std(x: Sequence[float]) -> dict[str, float]:
    a = np.asarray(x, np.float64)
    return {"mean": float(a.mean()), "std": float(a.std(ddof=1)) if a.size > 1 else 0.0}


_COUNTS = ("win_rate", "ci_low", "ci_high", "wins", "draws", "losses")


def _counts(h: HeadToHead | PopulationTest) -> dict[str, Any]:
    return {k: getattr(h, k) for k in _COUNTS}


def run_row(ev: RunEvaluation) -> dict[str, Any]:
    """The per-run row of a study (an entry of ``study.json``'s ``runs``) from an evaluation."""
    top_elo = max(ev.agents, key=lambda a: a.elo)
    pop = ev.transplant_vs_population
    return {
        "run": ev.run,
        "checkpoint": ev.checkpoint,
        "total_frames": ev.total_frames,
        "top_body_improving": ev.top_body_improving.id,
        "top_body_fixed": ev.top_body_fixed.id,
        "elo_gap": ev.top_body_improving.elo - ev.top_body_fixed.elo,
        "top_elo_is_body_improving": top_elo.subpop == "body_improving",
        # H₀ of that test: with exchangeable agents the top one is body-improving with
        # probability n_body_improving / n (½ only for equal sub-populations)
        "body_improving_share": sum(a.subpop == "body_improving" for a in ev.agents)
        / len(ev.agents),
        "evolved_vs_fixed": _counts(ev.evolved_vs_fixed),
        "transplant_vs_fixed": _counts(ev.transplant_vs_fixed),
        "transplant_vs_population": {
            **_counts(pop),
            "n_matches": pop.n_matches,
            "matches_per_pair": pop.matches_per_pair,
            "controllers": len(pop.controllers),
            "opponents": len(pop.opponents),
        },
        "body_original": ev.body["original"],
        "body_evolved": ev.body["evolved"],
        "body_relative": ev.body["relative"],
        "parameters": ev.body["parameters"],
        "elo": {
            sp: [a.elo for a in ev.agents if a.subpop == sp]
            for sp in ("body_fixed", "body_improving")
        },
    }


def _check_row(r: JsonDoc) -> None:
    """The keys of a study row that :meth:`Study.to_json` reads, of the right types."""
    r.flag("top_elo_is_body_improving")
    r.number("body_improving_share")
    for key in ("evolved_vs_fixed", "transplant_vs_fixed", "transplant_vs_population"):
        r.doc(key).number("win_rate")
    r.numbers("body_relative")
    r.numbers("parameters")
    r.number("elo_gap")
    r.text("run")
    # the body analyses over runs, where the row has them (poem 0.10 on)
    if r.has("elo"):
        for sp in ("body_fixed", "body_improving"):
            r.doc("elo").floats(sp)
    if r.has("shapley") and r.raw("shapley") is not None:
        sh = r.doc("shapley")
        sh.numbers("values")
        sh.texts("players")
        for key in ("ci_low", "ci_high"):
            sh.numbers_or_null(key)
        sh.integer("evaluations")
        sh.integer("episodes")
    if r.has("ablation") and r.raw("ablation") is not None:
        curves = r.doc("ablation").doc("curves")
        for k in curves.data:
            curves.floats(k)
    if r.has("body_spread"):
        sp_doc = r.doc("body_spread")
        n = len(sp_doc.floats("spread"))
        sp_doc.floats("fraction", size=n)


@dataclass(frozen=True)
class Study:
    """The result of :func:`study`: one row per run (:func:`run_row`) and the settings of the
    evaluations; :meth:`to_json` is the content of ``study.json`` (the statistics are computed
    from the rows) and :meth:`from_json` reads it back."""

    rows: tuple[dict[str, Any], ...]
    settings: dict[str, Any]

    def to_json(self) -> dict[str, Any]:
        rows = self.rows
        names = list(rows[0]["parameters"])
        body_keys = [k for k in SUMMARY_KEYS if all(k in r["body_relative"] for r in rows)]
        change = {nm: _mean_std([r["parameters"][nm] for r in rows]) for nm in names}
        return {
            "n_runs": len(rows),
            "settings": self.settings,
            "headline": dict(HEADLINE),
            "top_elo_is_body_improving": _test(
                [r["top_elo_is_body_improving"] for r in rows],
                [r["body_improving_share"] for r in rows],
            ),
            "evolved_beats_fixed": _test([r["evolved_vs_fixed"]["win_rate"] > 0.5 for r in rows]),
            "transplant_vs_population": _test(
                [r["transplant_vs_population"]["win_rate"] > 0.5 for r in rows]
            ),
            "transplant_beats_fixed": _test(
                [r["transplant_vs_fixed"]["win_rate"] > 0.5 for r in rows]
            ),
            "body_change": {k: _mean_std([r["body_relative"][k] for r in rows]) for k in body_keys},
            "parameter_change": change,
            # how far apart the runs' top bodies are: the mean over parameters of the
            # standard deviation across runs of each one's relative change (None: one run)
            "top_body_spread": float(np.mean([c["std"] for c in change.values()]))
            if len(rows) > 1
            else None,
            "shapley_over_runs": shapley_over_runs(rows),
            "ablation_over_runs": ablation_over_runs(rows),
            "body_spread": spread_over_runs(rows),
            "runs": list(rows),
        }

    @classmethod
    def from_json(cls, data: Any, source: str = STUDY_NAME) -> Study:
        """The study of a ``study.json`` document: its ``settings`` and ``runs`` (the other
        keys are computed from them and not read); a missing key or a value of the wrong type
        raises :class:`UserError` naming ``source`` and the key."""
        d = JsonDoc.of(data, source)
        runs = d.docs("runs")
        if not runs:
            raise UserError(f"{source}: runs is empty; a study has at least one run")
        for r in runs:
            _check_row(r)
        names = set(runs[0].data["parameters"])
        for r in runs[1:]:
            if set(r.data["parameters"]) != names:
                raise UserError(f"{source}: {r.where('parameters')} names other parameters")
        return cls(tuple(dict(r.data) for r in runs), d.mapping("settings"))


def _reusable(path: Path, settings: dict[str, Any], checkpoint: str) -> RunEvaluation | None:
    """The run's ``evaluation.json`` when it was made with ``settings`` at ``checkpoint``."""
    f = path / EVALUATION_NAME
    if not f.is_file():
        return None
    try:
        ev = RunEvaluation.from_json(read_json(f, "evaluation file"), source=str(f))
    except UserError:
        return None
    same = all(ev.settings.get(k) == v for k, v in settings.items())
    return ev if same and ev.checkpoint == checkpoint else None


def study(
    paths: Sequence[str | Path],
    n_matches: int = 200,
    *,
    seed: int = 0,
    deterministic: bool = True,
    population_matches: int = DEFAULT_POPULATION_MATCHES,
    batch_size: int = 64,
    quiet: bool = True,
) -> Study:
    """Evaluate (or reuse the evaluation of) every run of ``paths`` and gather the statistics.

    Raises ``ValueError`` for no runs, a repeated run, or a run that cannot be evaluated
    (named).
    """
    if not paths:
        raise UserError("study: no run directories given")
    resolved = [Path(p).resolve() for p in paths]
    seen: set[Path] = set()
    for res, orig in zip(resolved, paths, strict=True):
        if res in seen:
            raise UserError(f"study: run {str(orig)!r} is given twice")
        seen.add(res)
    for path in paths:  # validate every run before any work; load them one at a time
        check_run(path)
    settings = {
        "matches": int(n_matches),
        "seed": int(seed),
        "deterministic": bool(deterministic),
        "population_matches": int(population_matches),
    }
    rows = []
    for path in paths:
        run_dir, cfg, ckpt = check_run(path)
        ev = _reusable(run_dir.path, settings, ckpt.name)
        if ev is None:
            ev = evaluate_run(
                load_run(path),
                n_matches,
                seed=seed,
                deterministic=deterministic,
                population_matches=population_matches,
                batch_size=batch_size,
                quiet=quiet,
            )
        row = run_row(ev)
        row["run"] = str(run_dir.path)  # where it is now (an evaluation.json may be copied)
        row.update(
            run_body_analyses(
                run_dir,
                ckpt.name,
                (row["top_body_improving"], row["top_body_fixed"]),
                list(row["parameters"]),
                cfg.league.total_frames,
            )
        )
        rows.append(row)
    return Study(tuple(rows), settings)
