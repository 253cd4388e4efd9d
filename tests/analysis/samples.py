"""Typed analysis results with made-up numbers, as ``poem evaluate``, ``poem shapley``,
``poem ablation`` and ``poem study`` would write them (for the round-trip tests and the
report's tests; no training run needed)."""

from __future__ import annotations

import math

import numpy as np

from poem.analysis.ablation import ORDERS, AblationCurve, AblationResult
from poem.analysis.body_game import ShapleyAnalysis
from poem.analysis.evaluate import (
    AgentRow,
    ContestantRow,
    HeadToHead,
    PairResult,
    PopulationTest,
    RunEvaluation,
)
from poem.analysis.shapley import ShapleyResult
from poem.analysis.study import Study, run_row
from poem.genotype import ANT_PARAMETER_NAMES

CHECKPOINT = "ckpt-000000002000"


def head_to_head(**kw) -> HeadToHead:
    """Top body-improving #3 against top body-fixed #1: 9 wins, 6 draws, 5 losses of 20."""
    base = dict(
        x=ContestantRow("top body-improving #3", 3, "b3b3"),
        y=ContestantRow("top body-fixed #1", 1, "b1b1"),
        wins=9,
        draws=6,
        losses=5,
        n_matches=20,
        win_rate=0.6,
        ci_low=0.39,
        ci_high=0.78,
        reasons={"pushed_off": 14, "timeout": 6},
        reasons_by_result={"win": {"pushed_off": 9}, "draw": {"timeout": 6}, "loss": {}},
        mean_length=80.5,
        deterministic=True,
        x_side_a_matches=10,
    )
    return HeadToHead(**{**base, **kw})


def evaluation(run: str = "run", checkpoint: str = CHECKPOINT) -> RunEvaluation:
    """An evaluation of a run of 2 body-fixed (#0, #1) and 2 body-improving agents (#2, #3)."""
    transplant = head_to_head(
        x=ContestantRow("#3's controller in the original body", 3, "b1b1"),
        wins=0,
        draws=20,
        losses=0,
        win_rate=0.5,
        ci_low=0.3,
        ci_high=0.7,
        reasons={"timeout": 20},
        reasons_by_result={"win": {}, "draw": {"timeout": 20}, "loss": {}},
    )
    other = head_to_head(
        x=transplant.x,
        y=ContestantRow("body-fixed #0", 0, "b1b1"),
        wins=0,
        draws=20,
        losses=0,
        win_rate=0.5,
        ci_low=0.3,
        ci_high=0.7,
    )
    pairs = (
        PairResult(2, 0, 5, 1, 4, 0.55),
        PairResult(2, 1, 5, 2, 3, 0.6),
        PairResult(3, 0, 4, 2, 4, 0.5),
        PairResult(3, 1, 5, 1, 4, 0.55),
    )
    agents = (
        AgentRow(3, "body_improving", 1040.0, 1, 1200, "b3b3"),
        AgentRow(1, "body_fixed", 1010.0, 0, 1200, "b1b1"),
        AgentRow(2, "body_improving", 990.0, 0, 1100, "b2b2"),
        AgentRow(0, "body_fixed", 960.0, 0, 1100, "b1b1"),
    )
    summary = {"width": 1.4, "height": 0.68, "mass": 1.54, "centre_of_mass_height": 0.386}
    evolved = {"width": 1.45, "height": 0.7, "mass": 1.6, "centre_of_mass_height": 0.371}
    return RunEvaluation(
        run=run,
        checkpoint=checkpoint,
        total_frames=2000,
        settings={
            "matches": 20,
            "seed": 0,
            "deterministic": True,
            "all_fixed": True,
            "population_matches": 10,
            "draw_value": 0.5,
        },
        top_body_improving=agents[0],
        top_body_fixed=agents[1],
        evolved_vs_fixed=head_to_head(),
        transplant_vs_fixed=transplant,
        transplant_vs_all_fixed=(other, transplant),
        transplant_vs_population=PopulationTest(
            pairs=pairs,
            controllers=(2, 3),
            opponents=(0, 1),
            matches_per_pair=10,
            wins=19,
            draws=6,
            losses=15,
            win_rate=0.55,
            ci_low=0.4,
            ci_high=0.69,
        ),
        agents=agents,
        body={
            "original": summary,
            "evolved": evolved,
            "relative": {
                "width": 0.036,
                "height": 0.03,
                "mass": 0.04,
                "centre_of_mass_height": -0.039,
            },
            "parameters": {n: 0.01 * (i % 3) for i, n in enumerate(ANT_PARAMETER_NAMES)},
        },
    )


def shapley(
    run: str = "run", checkpoint: str = CHECKPOINT, n_unchanged: int = 0
) -> ShapleyAnalysis:
    """A Shapley analysis of the ant's 25 parameters, the last ``n_unchanged`` unchanged; the
    first parameter has an infinite standard error (and so an unbounded interval)."""
    names = tuple(ANT_PARAMETER_NAMES)
    n = len(names)
    changed = np.arange(n) < n - n_unchanged
    values = np.where(changed, np.random.default_rng(0).normal(0, 0.02, n), 0.0)
    sampling = np.where(changed, 0.008, 0.0)
    sampling[0] = math.inf
    seed = np.where(changed, 0.006, 0.0)
    stderr = np.sqrt(sampling**2 + seed**2)
    half = np.where(changed, 0.02, 0.0)
    half[0] = math.inf
    result = ShapleyResult(
        values=values[changed],
        stderr=sampling[changed],
        n_evaluations=1200,
        method="antithetic",
        n_samples=23,
        value_empty=0.4,
        value_full=0.4 + float(values.sum()),
    )
    return ShapleyAnalysis(
        result=result,
        values=values,
        stderr=stderr,
        sampling_stderr=sampling,
        seed_stderr=seed,
        ci_low=values - half,
        ci_high=values + half,
        names=names,
        players=tuple(nm for nm, c in zip(names, changed, strict=True) if c),
        noise_std=0.03,
        settings={
            "agent": 3,
            "baseline": 1,
            "method": "antithetic",
            "budget": 1200,
            "seed": 0,
            "episode_seed": 0,
            "episodes": 64,
            "endpoint_episodes": 256,
            "deterministic": True,
            "draw_value": 0.0,
            "seed_blocks": 16,
        },
        matches_simulated=70000,
        matches_cached=6000,
        relative_change=np.where(changed, 0.05, 0.0),
        run=run,
        checkpoint=checkpoint,
    )


def ablation(run: str = "run", checkpoint: str = CHECKPOINT) -> AblationResult:
    """The three ablation curves over the ant's 25 parameters, 20 matches per body."""
    names = tuple(ANT_PARAMETER_NAMES)
    k = np.arange(len(names) + 1)
    wins = np.minimum(8 + k // 3, 20)
    draws = np.full(k.size, 2)
    losses = 20 - wins - draws

    def curve(order: tuple[str, ...]) -> AblationCurve:
        rate = wins / 20
        return AblationCurve(
            order, k, rate, rate - 0.1, np.minimum(rate + 0.1, 1.0), wins, draws, losses
        )

    return AblationResult(
        run=run,
        checkpoint=checkpoint,
        settings={
            "matches": 20,
            "seed": 0,
            "seed_stream": 2,
            "agent": 3,
            "baseline": 1,
            "deterministic": True,
            "draw_value": 0.0,
        },
        names=names,
        curves={o: curve(names if i % 2 == 0 else names[::-1]) for i, o in enumerate(ORDERS)},
    )


def study() -> Study:
    """A study of two runs (the sample evaluation, the second with a losing top agent)."""
    first = evaluation("run1")
    second = evaluation("run2")
    second = RunEvaluation(
        **{**second.__dict__, "evolved_vs_fixed": head_to_head(wins=5, losses=9, win_rate=0.4)}
    )
    return Study(
        (run_row(first), run_row(second)),
        {"matches": 20, "seed": 0, "deterministic": True, "population_matches": 10},
    )
