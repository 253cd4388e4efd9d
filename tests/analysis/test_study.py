"""Statistics over k runs: the study's tests and body-change means, and the `poem study` CLI."""

from __future__ import annotations

import json
import shutil

import pytest

from poem.analysis import study as study_mod
from poem.analysis.stats import binomial_test_p
from poem.analysis.study import STUDY_KEYS, Study
from tests.analysis import samples


def _row(win, transplant, top_improving, width, share=0.5, population=0.5):
    return {
        "run": "r",
        "checkpoint": "c",
        "total_frames": 1,
        "top_body_improving": 3,
        "top_body_fixed": 1,
        "elo_gap": 10.0,
        "top_elo_is_body_improving": top_improving,
        "body_improving_share": share,
        "evolved_vs_fixed": {"win_rate": win},
        "transplant_vs_fixed": {"win_rate": transplant},
        "transplant_vs_population": {"win_rate": population},
        "body_relative": {
            "width": width,
            "height": 0.0,
            "mass": 2 * width,
            "centre_of_mass_height": -width,
        },
        "parameters": {"torso.radius": width},
    }


def test_study_statistics_from_rows():
    rows = (
        _row(0.8, 0.5, True, 0.1, population=0.6),
        _row(0.6, 0.7, True, 0.2, population=0.4),
        _row(0.4, 0.9, False, 0.3, population=0.55),
        _row(0.9, 0.2, True, 0.0),
    )
    d = Study(rows, {"matches": 10}).to_json()
    assert set(d) == set(STUDY_KEYS) and d["n_runs"] == 4
    # the paper's three headline statistics, in order
    assert list(d["headline"]) == [
        "top_elo_is_body_improving",
        "evolved_beats_fixed",
        "transplant_vs_population",
    ]
    assert "paper" in d["headline"]["top_elo_is_body_improving"]
    assert "64%" in d["headline"]["transplant_vs_population"]
    e = d["evolved_beats_fixed"]
    assert (e["runs"], e["of"], e["fraction"]) == (3, 4, 0.75)
    assert e["p_value"] == pytest.approx(binomial_test_p(3, 4, 0.5, "greater"))
    assert d["transplant_beats_fixed"]["runs"] == 2  # exactly ½ is not a win
    t = d["transplant_vs_population"]
    assert (t["runs"], t["of"]) == (2, 4)  # 0.6 and 0.55; 0.4 and exactly ½ are not
    assert t["p_value"] == pytest.approx(binomial_test_p(2, 4, 0.5, "greater"))
    assert d["top_elo_is_body_improving"]["runs"] == 3
    assert d["body_change"]["width"]["mean"] == pytest.approx(0.15)
    assert d["body_change"]["mass"]["mean"] == pytest.approx(0.3)
    assert d["body_change"]["centre_of_mass_height"]["mean"] == pytest.approx(-0.15)
    assert d["parameter_change"]["torso.radius"]["std"] == pytest.approx(0.1290994, abs=1e-6)


def test_over_70_percent_of_50_runs_is_p_below_0001_only_from_37_runs():
    """The README's note on the paper's "over 70% of the runs ... p < 0.001" (50 runs)."""
    assert binomial_test_p(36, 50, 0.5, "greater") == pytest.approx(0.0013, abs=1e-4)  # 72%
    assert binomial_test_p(37, 50, 0.5, "greater") < 0.001  # 74%
    assert binomial_test_p(37, 50, 0.5, "two-sided") < 0.001
    rows = tuple(_row(0.6, 0.6, i < 36, 0.1) for i in range(50))
    assert Study(rows, {}).to_json()["top_elo_is_body_improving"]["p_value"] > 0.001


def test_top_elo_test_is_against_the_sub_population_sizes():
    """With 24 body-improving agents of 32 the top agent is body-improving 3 times in 4 by
    chance: 16 of 20 runs is no evidence (against ½ it would look like p = 0.006)."""
    rows = tuple(_row(0.6, 0.6, i < 16, 0.1, share=0.75) for i in range(20))
    t = Study(rows, {}).to_json()["top_elo_is_body_improving"]
    assert t["runs"] == 16 and t["null_probability"] == 0.75
    assert t["p_value"] == pytest.approx(binomial_test_p(16, 20, 0.75, "greater"))
    assert t["p_value"] > 0.3 and binomial_test_p(16, 20, 0.5, "greater") < 0.01
    # runs with different sizes: the Poisson-binomial tail, between the two binomial ones
    mixed = rows[:10] + tuple(_row(0.6, 0.6, i < 6, 0.1, share=0.5) for i in range(10))
    p = Study(mixed, {}).to_json()["top_elo_is_body_improving"]["p_value"]
    k = 10 + 6
    assert binomial_test_p(k, 20, 0.5, "greater") < p < binomial_test_p(k, 20, 0.75, "greater")


def test_a_reusable_evaluation_is_read_typed(tmp_path):
    """The study reuses a run's evaluation.json only when it fits (RunEvaluation.from_json),
    was made with the same settings and at the run's latest checkpoint."""
    ev = samples.evaluation(str(tmp_path))
    settings = {k: ev.settings[k] for k in ("matches", "seed", "deterministic")}
    assert study_mod._reusable(tmp_path, settings, ev.checkpoint) is None  # no file
    (tmp_path / "evaluation.json").write_text(json.dumps(ev.to_json()))
    assert study_mod._reusable(tmp_path, settings, ev.checkpoint) == ev
    assert study_mod._reusable(tmp_path, settings, "ckpt-000000009000") is None
    assert study_mod._reusable(tmp_path, {**settings, "matches": 7}, ev.checkpoint) is None
    doc = ev.to_json()
    del doc["transplant_vs_population"]  # an evaluation.json of poem <= 0.3
    (tmp_path / "evaluation.json").write_text(json.dumps(doc))
    assert study_mod._reusable(tmp_path, settings, ev.checkpoint) is None
    assert study_mod.run_row(ev)["elo_gap"] == 30.0


def test_cli_study_over_two_runs(poem_main, run_copy, tmp_path, capsys, monkeypatch):
    second = tmp_path / "run2"
    shutil.copytree(run_copy, second)
    # run 1 was evaluated with the same settings: the study reuses its evaluation.json
    assert poem_main(["evaluate", str(run_copy), "--matches", "4", "--sample", "--quiet"]) == 0
    capsys.readouterr()
    calls = []
    real = study_mod.evaluate_run
    monkeypatch.setattr(
        study_mod, "evaluate_run", lambda run, *a, **k: calls.append(run.path) or real(run, *a, **k)
    )
    out_dir = tmp_path / "out"
    rc = poem_main(
        [
            "study",
            str(run_copy),
            str(second),
            "--matches",
            "4",
            "--sample",
            "--quiet",
            "--out",
            str(out_dir),
        ]
    )
    assert rc == 0
    assert calls == [second]
    out = capsys.readouterr().out
    assert "binomial test" in out and "mean evolved body" in out
    flat = " ".join(out.split())  # (rich wraps long lines)
    at = [
        flat.index(t)
        for t in (
            "the paper's headline statistics (§3.1) over 2 runs:",
            "1. the top-Elo agent is body-improving (the paper's",
            "2. top vs top",
            "3. transplant test: the body-improving",
        )
    ]
    assert at == sorted(at)
    assert "CoM height" in out
    data = json.loads((out_dir / "study.json").read_text())
    assert set(data) == set(STUDY_KEYS) and data["n_runs"] == 2
    assert Study.from_json(data).to_json() == data
    assert [r["run"] for r in data["runs"]] == [str(run_copy), str(second)]
    # identical runs, identical seeds: identical results
    assert data["runs"][0]["evolved_vs_fixed"] == data["runs"][1]["evolved_vs_fixed"]
    for key in ("evolved_beats_fixed", "transplant_beats_fixed"):
        assert data[key]["of"] == 2 and 0.0 <= data[key]["p_value"] <= 1.0
    assert set(data["body_change"]) == {"width", "height", "mass", "centre_of_mass_height"}
    assert len(data["parameter_change"]) == 25
    for r in data["runs"]:
        assert r["transplant_vs_population"]["controllers"] == 2
        assert r["transplant_vs_population"]["matches_per_pair"] == 20
        assert r["body_evolved"]["centre_of_mass_height"] > 0
    for key in ("transplant_vs_population", "top_elo_is_body_improving"):
        assert data[key]["of"] == 2


def test_cli_study_bad_inputs(poem_main, smoke_run, tmp_path, capsys):
    assert poem_main(["study", str(smoke_run), str(tmp_path / "absent"), "--quiet"]) == 2
    assert "absent" in capsys.readouterr().err
    assert poem_main(["study", str(smoke_run), str(smoke_run), "--quiet"]) == 2
    assert "given twice" in capsys.readouterr().err
    f = tmp_path / "file"
    f.write_text("x")
    assert poem_main(["study", str(smoke_run), "--out", str(f), "--quiet"]) == 2
    assert "not a directory" in capsys.readouterr().err


def test_cli_methods_match_the_estimators():
    from poem.analysis.evaluate import DEFAULT_POPULATION_MATCHES
    from poem.analysis.shapley import METHODS
    from poem.cli import analysis as cli_analysis

    assert cli_analysis.METHODS == METHODS
    assert cli_analysis.POPULATION_MATCHES == DEFAULT_POPULATION_MATCHES
