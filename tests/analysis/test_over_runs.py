"""The body analyses over a study's runs: Shapley values, ablation curves and body spread
gathered per run and summarised across runs, and the `poem study` output that shows them."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from scipy import stats as scipy_stats

from poem.analysis import over_runs
from poem.analysis.ablation import ORDERS
from poem.analysis.stats import interval_text, mean_interval
from poem.errors import UserError
from poem.genotype import relative_change
from poem.store.league import LeagueLog
from tests.analysis import samples


def test_mean_interval_is_students_t_and_has_none_for_one_run():
    x = [0.1, 0.3, 0.2, 0.6]
    d = mean_interval(x)
    lo, hi = scipy_stats.t.interval(0.95, 3, loc=np.mean(x), scale=scipy_stats.sem(x))
    assert d["mean"] == pytest.approx(0.3) and d["n"] == 4
    assert (d["ci_low"], d["ci_high"]) == (pytest.approx(lo), pytest.approx(hi))
    assert mean_interval([0.4]) == {
        "mean": 0.4,
        "std": 0.0,
        "n": 1,
        "ci_low": None,
        "ci_high": None,
    }
    assert interval_text(mean_interval([0.1, 0.3])) == "+0.200 [-1.071, +1.471]"
    assert interval_text(mean_interval([0.4]), ".2f") == "0.40 (one run)"
    with pytest.raises(ValueError, match="at least one finite value"):
        mean_interval([])
    with pytest.raises(ValueError, match="finite"):
        mean_interval([0.1, float("nan")])


def _shapley_row(values: dict[str, float], half: float = 0.01, draw_value: float = 0.0) -> dict:
    return {
        "shapley": {
            "evaluations": 100,
            "episodes": 8,
            "draw_value": draw_value,
            "values": values,
            "ci_low": {n: v - half for n, v in values.items()},
            "ci_high": {n: v + half for n, v in values.items()},
            "players": [n for n in values if n != "d"],  # d unchanged in every run
        }
    }


def test_shapley_over_runs_means_intervals_and_top_three_counts():
    rows = [
        _shapley_row({"a": 0.30, "b": 0.10, "c": 0.05, "d": 0.0, "e": 0.01}),
        _shapley_row({"a": 0.20, "b": -0.10, "c": 0.15, "d": 0.0, "e": 0.0}),
        _shapley_row({"a": 0.10, "b": 0.02, "c": -0.05, "d": 0.0, "e": -0.06}, half=0.03),
        {"shapley": None},  # a run without a usable shapley.json does not count
        # a game that credits a draw ½: another scale, left out
        _shapley_row({"a": 9.0, "b": 9.0, "c": 9.0, "d": 0.0, "e": 9.0}, draw_value=0.5),
    ]
    s = over_runs.shapley_over_runs(rows)
    assert (s["n_runs"], s["left_out"], s["draw_value"]) == (3, 1, 0.0)
    assert s["ranking"][0] == "a"
    a, b, c, d, e = (s["parameters"][n] for n in "abcde")
    assert a["mean"] == pytest.approx(0.2)
    assert a["ci_low"] == pytest.approx(mean_interval([0.3, 0.2, 0.1])["ci_low"])
    assert (a["top3_runs"], a["positive_runs"]) == (3, 3)
    # the top 3 of the changed parameters: run 2 ranks e (0.0) above b (−0.1), and the
    # unchanged d never counts, though its 0 is above every negative value
    assert (b["top3_runs"], c["top3_runs"], d["top3_runs"], e["top3_runs"]) == (2, 3, 0, 1)
    assert (b["positive_runs"], c["positive_runs"], d["positive_runs"]) == (2, 2, 0)
    assert a["run_ci_halfwidth"] == pytest.approx((0.01 + 0.01 + 0.03) / 3)
    assert d["changed_runs"] == 0 and d["run_ci_halfwidth"] is None
    # an unbounded interval (a single sample) leaves the mean half-width unknown
    rows[0]["shapley"]["ci_high"]["a"] = None
    assert over_runs.shapley_over_runs(rows)["parameters"]["a"]["run_ci_halfwidth"] is None
    assert over_runs.shapley_over_runs([{"shapley": None}]) == {"n_runs": 0}


def _ablation_row(desc, asc, mag) -> dict:
    return {"ablation": {"curves": dict(zip(ORDERS, (desc, asc, mag), strict=True))}}


def test_ablation_over_runs_averages_the_curves_and_pairs_the_areas():
    rows = [
        _ablation_row([0.4, 0.6, 0.8], [0.4, 0.4, 0.8], [0.4, 0.5, 0.8]),
        _ablation_row([0.2, 0.5, 0.6], [0.2, 0.3, 0.6], [0.2, 0.6, 0.6]),
        {"ablation": None},
    ]
    a = over_runs.ablation_over_runs(rows)
    assert a["n_runs"] == 2
    d = a["orders"]["shapley_descending"]
    assert d["mean"] == pytest.approx([0.3, 0.55, 0.7])
    assert d["area"]["mean"] == pytest.approx((0.6 + 1.3 / 3) / 2)
    # run 1: descending first; run 2: magnitude's area (1.4/3) beats descending's (1.3/3)
    assert a["descending_best_runs"] == 1
    assert a["descending_minus"]["shapley_ascending"]["mean"] == pytest.approx(0.2 / 3)
    assert a["descending_minus"]["magnitude"]["mean"] == pytest.approx(0.0)
    with pytest.raises(UserError, match="different lengths"):
        over_runs.ablation_over_runs(rows[:1] + [_ablation_row([0.1], [0.1], [0.1])])


def test_spread_over_runs_interpolates_on_fractions_of_the_budget():
    rows = [
        {"body_spread": {"fraction": [0.0, 0.5, 1.0], "spread": [0.04, 0.02, 0.0]}},
        {"body_spread": {"fraction": [0.0, 1.0], "spread": [0.08, 0.04]}},
        {"body_spread": {"fraction": [0.0, 0.5], "spread": [0.02, 0.02]}},  # stopped halfway
        {"body_spread": {"frames": [], "fraction": [], "spread": []}},  # no snapshots
    ]
    s = over_runs.spread_over_runs(rows)
    assert s["n_runs"] == 3 and s["fraction"][0] == 0.0 and s["fraction"][-1] == 1.0

    def at(f):
        i = int(np.flatnonzero(np.isclose(s["fraction"], f))[0])
        return s["mean"][i], s["min"][i], s["max"][i]

    assert at(0.0) == pytest.approx((0.14 / 3, 0.02, 0.08))
    assert at(0.25) == pytest.approx((0.12 / 3, 0.02, 0.07))
    assert at(0.5) == pytest.approx((0.1 / 3, 0.02, 0.06))
    assert at(1.0) == pytest.approx((0.02, 0.0, 0.04))  # the third run does not reach 1.0
    assert s["runs_at"][0] == 3 and s["runs_at"][-1] == 2
    # a run whose snapshots fall between the grid's points has no point on it: no spread
    off_grid = [{"body_spread": {"fraction": [0.37], "spread": [0.01]}}]
    assert over_runs.spread_over_runs(off_grid) == {"n_runs": 0}


def test_even_indices_keep_the_ends():
    assert over_runs.even_indices(3, 41).tolist() == [0, 1, 2]
    idx = over_runs.even_indices(1000, 5)
    assert idx.tolist() == [0, 250, 500, 749, 999]  # round(249.75), round(749.25)


def _top_and_checkpoint(run) -> tuple[int, int, str]:
    ev = json.loads((run / "evaluation.json").read_text())
    return ev["top_body_improving"]["id"], ev["top_body_fixed"]["id"], ev["checkpoint"]


def _write(path, result, **settings) -> None:
    doc = result.to_json()
    doc["settings"].update(settings)
    path.write_text(json.dumps(doc))


def test_cli_study_gathers_each_runs_shapley_ablation_and_spread(
    poem_main, run_copy, tmp_path, capsys
):
    second = tmp_path / "run2"
    shutil.copytree(run_copy, second)
    for run in (run_copy, second):
        assert poem_main(["evaluate", str(run), "--matches", "4", "--sample", "--quiet"]) == 0
    top, fixed, ckpt = _top_and_checkpoint(run_copy)
    ids = {"agent": top, "baseline": fixed}
    # run 1: Shapley values and ablation curves of its top body at its latest checkpoint
    _write(run_copy / "shapley.json", samples.shapley(str(run_copy), ckpt), **ids)
    _write(run_copy / "ablation.json", samples.ablation(str(run_copy), ckpt), **ids)
    # run 2: a shapley.json of an older checkpoint, and an ablation of another agent's body
    old = samples.shapley(str(second), "ckpt-000000000001")
    _write(second / "shapley.json", old, **ids)
    _write(second / "ablation.json", samples.ablation(str(second), ckpt), **{**ids, "agent": 99})
    capsys.readouterr()
    out_dir = tmp_path / "out"
    argv = ["study", str(run_copy), str(second), "--matches", "4", "--sample", "--quiet"]
    assert poem_main([*argv, "--out", str(out_dir)]) == 0
    flat = " ".join(capsys.readouterr().out.split())
    data = json.loads((out_dir / "study.json").read_text())
    r1, r2 = data["runs"]
    sample = samples.shapley()
    assert r1["shapley"]["values"] == dict(zip(sample.names, sample.values.tolist(), strict=True))
    assert (
        r1["ablation"]["curves"]["magnitude"]
        == samples.ablation().curves["magnitude"].win_rate.tolist()
    )
    assert r2["shapley"] is None and r2["ablation"] is None
    assert any("computed at checkpoint ckpt-000000000001" in n for n in r2["notes"])
    assert any(f"of agent #99 against #{fixed}, not the run's top" in n for n in r2["notes"])
    assert "computed at checkpoint ckpt-000000000001" in flat and "left out" in flat
    sh = data["shapley_over_runs"]
    assert sh["n_runs"] == 1 and sh["ranking"] == sample.ranking()
    assert "Shapley values of the top evolved bodies over 1 runs" in flat
    assert sh["ranking"][0] in flat
    assert data["ablation_over_runs"]["n_runs"] == 1
    assert "descending Shapley first in" in flat
    # the body spread: the body-improving agents' snapshots, recomputed here at the last one
    sp = r1["body_spread"]
    assert sp["spread"] and sp == r2["body_spread"] and all(0 <= f <= 1 for f in sp["fraction"])
    with LeagueLog(run_copy / "league.sqlite", readonly=True) as log:
        agents = log.agents_at(sp["frames"][-1]).by_subpop("body_improving")
        rel = np.stack([relative_change(a.genotype) for a in agents])
    assert sp["spread"][-1] == pytest.approx(rel.std(axis=0, ddof=1).mean())
    assert data["body_spread"]["n_runs"] == 2 and "spread of the body-improving bodies" in flat
    assert data["top_body_spread"] == pytest.approx(0.0)  # two copies of one run


def test_a_one_run_study_has_no_spread_of_top_bodies():
    one = samples.study().to_json()
    assert one["top_body_spread"] is not None  # two runs
    from poem.analysis.study import Study

    single = Study(samples.study().rows[:1], {}).to_json()
    assert single["top_body_spread"] is None and single["n_runs"] == 1
