"""``poem report DIR/study.json``: the page of a study over runs, from the study file alone
(made-up rows: no training run needed)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from poem.analysis.ablation import ORDERS
from poem.cli import main
from poem.viz import plots
from poem.viz.report.study import STUDY_FIGURES, build_study_report
from tests.analysis import samples


def _study_doc(with_analyses: bool = True) -> dict:
    doc = samples.study().to_json()
    names = list(doc["runs"][0]["parameters"])
    for i, r in enumerate(doc["runs"]):
        r["run"] = f"/runs/run-00{i}"
        if not with_analyses:
            for key in ("elo", "shapley", "ablation", "body_spread", "notes"):
                r.pop(key, None)
            continue
        values = {n: 0.01 * ((j + i) % 5 - 1) for j, n in enumerate(names)}
        r["shapley"] = {
            "evaluations": 300,
            "episodes": 16,
            "values": values,
            "ci_low": {n: v - 0.02 for n, v in values.items()},
            "ci_high": {n: v + 0.02 for n, v in values.items()},
            "players": names[:-2],
            "draw_value": 0.0,
        }
        r["ablation"] = {
            "draw_value": 0.0,
            "curves": {k: list(np.linspace(0.3, 0.5 + 0.1 * j, 26)) for j, k in enumerate(ORDERS)},
        }
        r["body_spread"] = {
            "frames": [0, 500, 1000],
            "fraction": [0.0, 0.5, 1.0],
            "spread": [0.05, 0.02 + 0.01 * i, 0.01],
        }
        r["notes"] = ["shapley.json left out: an example"] if i else []
    return doc


def test_study_page_has_every_figure_and_the_paper_statistics(tmp_path, capsys):
    path = tmp_path / "study.json"
    path.write_text(json.dumps(_study_doc()))
    assert main(["report", str(path), "--quiet"]) == 0
    index = tmp_path / "report" / "index.html"
    assert capsys.readouterr().out.strip() == str(index)
    html = index.read_text()
    for key, name in STUDY_FIGURES.items():
        assert (tmp_path / "report" / name).stat().st_size > 1000, key
        assert f'src="{name}"' in html
    assert "The paper's statistics over 2 runs" in html
    assert "the top-Elo agent is body-improving" in html and "p = " in html
    assert "run-000" in html and "run-001" in html and "an example" in html
    assert "runs in top 3" in html and "descending minus magnitude" in html
    # the mean Shapley values are the rows' means (the first parameter: 0.01·(0−1) and 0)
    first = list(_study_doc()["runs"][0]["parameters"])[0]
    assert f'<td>{first}</td><td class="num">-0.0050 [' in html


def test_an_older_study_makes_a_page_without_the_figures_it_lacks(tmp_path, capsys):
    (tmp_path / "study.json").write_text(json.dumps(_study_doc(with_analyses=False)))
    rep = build_study_report(tmp_path)  # the folder that holds study.json
    assert set(rep.figures) == {"study_bodies"}
    assert "no run has a shapley.json" in rep.missing["study_shapley"]
    assert "an earlier poem" in rep.missing["study_elo"]
    html = rep.index.read_text()
    assert "not made" in html and "study_bodies.png" in html
    # a later report of the same folder leaves no stale figure behind
    (tmp_path / "report" / "study_spread.png").write_bytes(b"old")
    build_study_report(tmp_path)
    assert not (tmp_path / "report" / "study_spread.png").exists()


def test_a_run_directory_is_still_reported_as_a_run(tmp_path, capsys):
    (tmp_path / "study.json").write_text("{}")
    (tmp_path / "league.sqlite").write_text("")
    from poem.cli.viz import _is_study

    assert not _is_study(tmp_path) and _is_study(tmp_path / "study.json")
    assert main(["report", str(tmp_path / "study.json")]) == 2
    assert "runs" in capsys.readouterr().err  # a malformed study.json is named
    # a study written into a run directory gets its own folder, not the run's report/
    (tmp_path / "study.json").write_text(json.dumps(_study_doc()))
    rep = build_study_report(tmp_path / "study.json")
    assert rep.index == tmp_path / "study_report" / "index.html"
    assert not (tmp_path / "report").exists()


def test_a_malformed_row_is_named_not_a_traceback(tmp_path):
    from poem.errors import UserError

    doc = _study_doc()
    doc["runs"][1]["shapley"]["ci_low"] = {"torso.radius": "wide"}
    (tmp_path / "study.json").write_text(json.dumps(doc))
    with pytest.raises(UserError, match=r"runs\[1\]\.shapley\.ci_low.*numbers or nulls"):
        build_study_report(tmp_path)
    doc = _study_doc()
    doc["runs"][0]["body_spread"]["fraction"] = [0.0]
    (tmp_path / "study.json").write_text(json.dumps(doc))
    with pytest.raises(UserError, match=r"runs\[0\]\.body_spread\.fraction"):
        build_study_report(tmp_path)


def test_study_plots_check_their_inputs():
    with pytest.raises(ValueError, match="no runs"):
        plots.plot_study_elo([], [])
    with pytest.raises(ValueError, match=r"expected \(runs ≥ 1, P\)"):
        plots.plot_top_bodies(np.zeros((0, 3)), ["a", "b", "c"])
    with pytest.raises(ValueError, match="equal 1-D"):
        plots.plot_body_spread([0.0, 1.0], [0.1], [0.1], [0.1])
    fig = plots.plot_study_elo(
        [{"body_fixed": [1000, 1010], "body_improving": [1020]}], ["run-000"]
    )
    assert len(fig.axes[0].collections) == 4  # two sub-populations: dots and the best circled
