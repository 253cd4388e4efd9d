"""``poem.viz.report``: the HTML report of a run, on a real (tiny) smoke run.

The smoke run is trained once per test session (the ``smoke_run`` fixture of
tests/conftest.py); tests that change the run directory work on a copy.
"""

from __future__ import annotations

import json
import shutil
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from poem.analysis.ablation import AblationResult
from poem.sim.gl import RenderingUnavailable
from poem.viz import plots
from poem.viz import report as rep
from tests.analysis import samples

RUN_FIGURES = {
    "elo",
    "elo_histogram",
    "body_parameters",
    "body_change",
    "body_fixed",
    "initial_bodies",
    "compare_bodies",
    "hparams",
    "throughput",
    "metrics",
}
ANALYSIS_FIGURES = {"evaluation", "shapley", "ablation"}


@pytest.fixture
def run_copy(smoke_run, tmp_path) -> Path:
    dst = tmp_path / "run"
    shutil.copytree(smoke_run, dst, ignore=shutil.ignore_patterns("report"))
    return dst


class _Refs(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.img: list[str] = []
        self.other: list[str] = []
        self.scripts = 0

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.img.append(a.get("src", ""))
        elif tag == "script":
            self.scripts += 1
        for key in ("href", "src"):
            if tag != "img" and a.get(key):
                self.other.append(a[key])


def check_html(index: Path) -> list[str]:
    """Parse the page: only local, existing images; no scripts, no network; returns img srcs."""
    refs = _Refs()
    refs.feed(index.read_text(encoding="utf-8"))
    assert refs.scripts == 0
    for src in refs.img:
        assert src and "://" not in src and not src.startswith(("/", "data:")), src
        assert (index.parent / src).is_file(), f"{src} is referenced but missing"
    for ref in refs.other:  # only in-page anchors
        assert ref.startswith("#"), ref
    return refs.img


@pytest.mark.slow  # ≈10 s; the default tier must stay under 5 min on 2 cores
def test_report_of_a_smoke_run_has_every_run_figure_and_only_local_images(smoke_run, tmp_path):
    out = tmp_path / "report"
    r = rep.build_report(smoke_run, out)
    assert r.index == out / "index.html" and r.index.is_file()
    rendered = set(rep.RENDERED)
    if r.missing.keys() & rendered:  # only a machine without OpenGL may leave them out
        assert all("rendering unavailable" in r.missing[k] for k in rendered)
    expected = RUN_FIGURES - (r.missing.keys() & rendered)
    assert set(r.figures) == expected
    for key, path in r.figures.items():
        assert path == out / rep.FIGURE_FILES[key] and path.stat().st_size > 1000
    # no analysis files in a fresh run: said so, naming the command that makes them
    # nor a scripted evaluation or warm-up match in the smoke preset: said so, naming the keys
    assert set(r.missing) - rendered == ANALYSIS_FIGURES | {"scripted"}
    assert "run.scripted_eval_every_frames" in r.missing["scripted"]
    assert "poem shapley" in r.missing["shapley"]
    srcs = check_html(r.index)
    assert sorted(srcs) == sorted(rep.FIGURE_FILES[k] for k in r.figures)
    page = r.index.read_text(encoding="utf-8")
    for text in (
        "Best agents per sub-population",
        "Evolution events",
        "frames/s",
        "league:",
        "Not in this report",
        "no shapley.json",
        # the smoke preset evaluates against no scripted opponent: nothing to measure
        "time to competence",
        "not measured: no scripted evaluation was logged",
        # the smoke run is shorter than a million frames: its draws are of the whole run
        "draws in the whole run: ",
    ):
        assert text in page


def _fake_analysis(run: Path) -> None:
    """shapley.json, ablation.json and evaluation.json as ``poem shapley``, ``poem ablation``
    and ``poem evaluate`` write them (the typed results' ``to_json``), with made-up numbers
    (tests/analysis/samples.py), computed at checkpoint ``samples.CHECKPOINT``."""
    for name, result in (
        ("shapley.json", samples.shapley(str(run))),
        ("ablation.json", samples.ablation(str(run))),
        ("evaluation.json", samples.evaluation(str(run))),
    ):
        (run / name).write_text(json.dumps(result.to_json()))


@pytest.mark.slow
def test_analysis_files_add_their_figures_and_tables(run_copy):
    _fake_analysis(run_copy)
    r = rep.build_report(run_copy, render=False)
    assert ANALYSIS_FIGURES <= set(r.figures)
    # switched off, and the smoke preset logs no scripted evaluation: nothing else missing
    assert set(r.missing) == set(rep.RENDERED) | {"scripted"}
    srcs = check_html(r.index)
    assert {"shapley.png", "ablation.png", "evaluation.png"} <= set(srcs)
    page = r.index.read_text(encoding="utf-8")
    for text in (
        "top body-improving #3 vs top body-fixed #1",
        "60.0% [39.0, 78.0]",
        "#3&#x27;s controller in the original body vs body-fixed #0",
        "antithetic",
        "pushed_off 14, timeout 6",
        "Shapley values per parameter",
        "Orders applied",
        "Shapley value, highest first",
        "Evolved body",
        "+3.6%",
        "1 parameter(s) without a standard error",
        # the paper's transplant test, pooled, and the centre of mass
        "2 body-improving controllers in the original body vs 2 body-fixed agents "
        "(pooled, 10 matches per pair)",
        "55.0% [40.0, 69.0]",
        "centre of mass height",
        "0.371 m",
        "-3.9%",
    ):
        assert text in page, text
    # the transplant match-up against the top body-fixed agent is listed once
    assert page.count("#3&#x27;s controller in the original body vs top body-fixed #1") == 1


@pytest.mark.slow
def test_without_opengl_or_with_broken_inputs_the_rest_is_made_and_the_page_says_why(
    run_copy, monkeypatch
):
    import poem.viz.bodies as bodies

    def no_gl(*args, **kwargs):
        raise RenderingUnavailable("no OpenGL backend (simulated): install libegl1")

    monkeypatch.setattr(bodies, "make_renderer", no_gl)
    (run_copy / "shapley.json").write_text("{broken")
    ablation = samples.ablation(str(run_copy)).to_json()
    ablation["curves"]["magnitude"]["win_rate"] = "no"
    (run_copy / "ablation.json").write_text(json.dumps(ablation))
    (run_copy / "evaluation.json").write_text(json.dumps([1, 2]))
    stale = run_copy / "report" / "shapley.png"  # from an earlier report
    stale.parent.mkdir(exist_ok=True)
    stale.write_bytes(b"old")
    r = rep.build_report(run_copy)
    assert set(r.figures) == RUN_FIGURES - set(rep.RENDERED)
    for key in rep.RENDERED:
        assert r.missing[key].startswith("rendering unavailable") and "libegl1" in r.missing[key]
    assert not stale.exists()
    notes = " ".join(r.notes)
    assert "shapley.json could not be read" in notes and "is not valid JSON" in notes
    assert "evaluation.json could not be read" in notes and "must hold a JSON object" in notes
    # a document that does not fit its type: the note names the key
    assert "ablation.json: curves.magnitude.win_rate must be a list, got 'no'" in notes
    for key in ANALYSIS_FIGURES:
        assert r.missing[key] == f"{key}.json could not be read (see the notes)"
    page = r.index.read_text(encoding="utf-8")
    for text in ("rendering unavailable", "compare_bodies.png", "is not valid JSON"):
        assert text in page
    check_html(r.index)


def test_missing_run_directory_and_missing_league_log_name_the_path(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        rep.build_report(tmp_path / "nope")
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "config.yaml").write_text("run: {seed: 0}\n")
    with pytest.raises(ValueError, match="league.sqlite"):
        rep.build_report(tmp_path / "run")


def test_the_evaluation_rows_list_each_match_up_once():
    from poem.viz.report.tables import matchup_rows

    rows = matchup_rows(samples.evaluation())
    assert [r.key for r in rows] == [
        "evolved_vs_fixed",
        "transplant_vs_fixed",
        "transplant_vs_all_fixed",  # vs #0; the one vs the top body-fixed agent is (b) itself
        "transplant_vs_population",
    ]
    assert rows[0].label == "top body-improving #3 vs top body-fixed #1"
    assert rows[0].reasons == "pushed_off 14, timeout 6" and rows[0].mean_length == 80.5
    pooled = rows[-1]
    assert (pooled.wins, pooled.draws, pooled.losses, pooled.n_matches) == (19, 6, 15, 40)
    assert pooled.mean_length is None and "pooled, 10 matches per pair" in pooled.label


def test_shapley_bars_of_infinite_stderrs():
    from poem.analysis.body_game import ShapleyAnalysis
    from poem.viz.report.tables import ShapleyBars

    bars = ShapleyBars.of(samples.shapley(n_unchanged=5))
    assert bars.stderr is not None and bars.stderr[0] == 0.0  # unknown: no ±stderr bar
    assert (bars.unknown_stderr, bars.no_bar) == (1, 1)
    assert bars.order()[-5:].tolist() == [20, 21, 22, 23, 24]  # the unchanged, last
    doc = samples.shapley().to_json()
    doc["stderr"] = [None] * 25
    assert ShapleyBars.of(ShapleyAnalysis.from_json(doc)).stderr is None


def _latest_checkpoint(run: Path) -> str:
    from poem.store.checkpoint import list_checkpoints

    return list_checkpoints(run / "checkpoints")[-1].name


@pytest.mark.slow
def test_without_the_video_extra_the_report_is_still_written(run_copy, monkeypatch):
    import sys

    # imageio / imageio-ffmpeg not installed (the optional `video` extra)
    for name in ("imageio", "imageio.v2", "imageio.v3", "imageio_ffmpeg"):
        monkeypatch.setitem(sys.modules, name, None)

    def needs_ffmpeg(self):
        import imageio_ffmpeg  # noqa: F401

    monkeypatch.setattr(rep.FigureBuilder, "fig_throughput", needs_ffmpeg)
    out = run_copy / "report"
    out.mkdir()
    (out / "index.html").write_text("old page")
    (out / "throughput.png").write_bytes(b"old figure")
    r = rep.build_report(run_copy)
    assert r.index.read_text(encoding="utf-8") != "old page"
    # a figure that needs the extra is skipped with the hint; its stale PNG is gone
    assert "needs pip install 'poem[video]'" in r.missing["throughput"]
    assert "imageio_ffmpeg" in r.missing["throughput"]
    assert not (out / "throughput.png").exists()
    assert "needs pip install &#x27;poem[video]&#x27;" in r.index.read_text(encoding="utf-8")
    # body pictures need no extra (PNG through Pillow): made wherever OpenGL works
    for key in rep.RENDERED:
        assert key in r.figures or r.missing[key].startswith("rendering unavailable")
    check_html(r.index)

    def broken(self):  # any other ImportError is a bug and is not hidden
        import poem_no_such_module  # noqa: F401

    monkeypatch.setattr(rep.FigureBuilder, "fig_metrics", broken)
    with pytest.raises(ImportError, match="poem_no_such_module"):
        rep.build_report(run_copy, render=False)


def _spy(monkeypatch, name: str) -> list[tuple[tuple, dict]]:
    calls: list[tuple[tuple, dict]] = []
    real = getattr(plots, name)

    def wrapper(*args, **kwargs):
        calls.append((args, kwargs))
        return real(*args, **kwargs)

    monkeypatch.setattr(plots, name, wrapper)
    return calls


@pytest.mark.slow
def test_shapley_bars_are_the_jsons_intervals_and_unchanged_parameters_are_marked(
    run_copy, monkeypatch
):
    _fake_analysis(run_copy)
    sh = samples.shapley(str(run_copy), n_unchanged=5).to_json()  # the last 5 did not change
    names = sh["names"]
    # Student-t intervals: wider than ±1.96·stderr
    sh["ci_low"][1:20] = [v - 0.05 for v in sh["values"][1:20]]
    sh["ci_high"][1:20] = [v + 0.04 for v in sh["values"][1:20]]
    (run_copy / "shapley.json").write_text(json.dumps(sh))
    ab = json.loads((run_copy / "ablation.json").read_text())
    ab["settings"]["draw_value"] = 0.5  # (a Shapley game of draws as ½)
    (run_copy / "ablation.json").write_text(json.dumps(ab))
    shapley, ablation = _spy(monkeypatch, "plot_shapley"), _spy(monkeypatch, "plot_ablation")
    r = rep.build_report(run_copy, render=False)
    assert "shapley" in r.figures and "ablation" in r.figures
    ((_, kw),) = shapley
    null = [-np.inf if v is None else v for v in sh["ci_low"]]  # unbounded: no interval
    np.testing.assert_allclose(kw["ci_low"], null)
    np.testing.assert_allclose(kw["ci_high"], [np.inf if v is None else v for v in sh["ci_high"]])
    np.testing.assert_array_equal(kw["unchanged"], [False] * 20 + [True] * 5)
    ((_, kw),) = ablation
    assert kw["draw_value"] == 0.5
    page = r.index.read_text(encoding="utf-8")
    assert f"{names[-1]} (unchanged)" in page
    assert "error bars: 95% intervals of shapley.json" in page
    assert "1 parameter(s) without a standard error (1 without an error bar)" in page
    assert "a draw counts ½ of a win" in page
    # without draw_value in the settings it is inferred from a curve's counts
    del ab["settings"]["draw_value"]
    ab["curves"] = {
        "magnitude": dict(
            ab["curves"]["shapley_descending"],
            wins=[5] * 26,
            draws=[10] * 26,
            losses=[5] * 26,
            win_rate=[0.5] * 26,
        )
    }
    assert AblationResult.from_json(ab).draw_value == 0.5


@pytest.mark.slow
def test_training_time_is_in_steps_per_agent(run_copy, monkeypatch):
    elo = _spy(monkeypatch, "plot_elo")
    body = _spy(monkeypatch, "plot_body_parameters")
    r = rep.build_report(run_copy, render=False)
    data = rep.load_run_data(run_copy)
    try:
        total = float(data.ratings.total_frames.max())
        snaps = data.snapshot_frames.astype(float)
    finally:
        data.league.close()
    n_agents = 4  # the smoke preset: 2 body-fixed + 2 body-improving
    ((args, kw),) = elo
    assert max(float(t.max()) for t, _ in args[0].values()) == pytest.approx(total / n_agents)
    assert "per agent" in kw["xlabel"] and f"{n_agents} agents" in kw["xlabel"]
    ((args, kw),) = body
    np.testing.assert_allclose(args[0], snaps / n_agents)
    assert "per agent" in kw["xlabel"]
    assert {"elo", "body_parameters", "throughput", "metrics"} <= set(r.figures)


@pytest.mark.slow  # ≈10 s; the default tier must stay under 5 min on 2 cores
def test_scripted_figure_draws_the_runs_evaluations_and_warmup_matches(run_copy, monkeypatch):
    """The run's own curve of learning the game: ``eval/<kind>/*`` and ``scripted/<kind>/win``
    as logged, per opponent kind, in steps per agent (issue 16)."""
    from poem.store import LeagueLog

    log = LeagueLog(run_copy / "league.sqlite")
    try:
        for frames, win in ((400, 0.0), (800, 0.25), (1200, 0.5)):
            log.log_metrics(
                frames,
                {"eval/standing/win": win, "eval/standing/best_win": 2 * win},
                wall_time=float(frames),
            )
            log.log_metrics(frames + 7, {"scripted/random/win": 1 - win}, wall_time=1.0)
    finally:
        log.close()
    calls = _spy(monkeypatch, "plot_scripted")
    r = rep.build_report(run_copy, render=False)
    assert "scripted" in r.figures and "scripted" not in r.missing
    ((args, kw),) = calls
    (curves,) = args
    assert set(curves) == {"standing", "random"}  # the charger: nothing logged
    assert set(curves["standing"]) == {"win", "best_win"} and set(curves["random"]) == {"training"}
    steps, share = curves["standing"]["best_win"]
    np.testing.assert_allclose(steps, np.array([400, 800, 1200]) / 4)  # 4 agents in smoke
    np.testing.assert_allclose(share, [0.0, 0.5, 1.0])
    np.testing.assert_allclose(curves["random"]["training"][1], [1.0, 0.75, 0.5])
    assert kw["threshold"] == 0.9 and "per agent" in kw["xlabel"]
    page = r.index.read_text(encoding="utf-8")
    assert "scripted.png" in page and "time to competence" in page


@pytest.mark.slow  # ≈10 s; the default tier must stay under 5 min on 2 cores
def test_hyperparameter_figure_shows_the_snapshots_values(run_copy, monkeypatch):
    """The realised hyperparameters over training, per sub-population (issue 17)."""
    calls = _spy(monkeypatch, "plot_hparams")
    r = rep.build_report(run_copy, render=False)
    assert "hparams" in r.figures
    data = rep.load_run_data(run_copy)
    try:
        snaps = data.snapshot_frames
        last = data.league.agents_at()
    finally:
        data.league.close()
    ((args, kw),) = calls
    frames, values, subpop = args
    np.testing.assert_allclose(frames, snaps / 4)
    assert set(values) == set(last[0].hparams) and "per agent" in kw["xlabel"]
    assert subpop == [a.subpop.value for a in last]
    for name, v in values.items():
        assert v.shape == (snaps.size, len(last))
        np.testing.assert_allclose(v[-1], [a.hparams[name] for a in last])
    page = r.index.read_text(encoding="utf-8")
    assert "hparams.png" in page and "hyperparameters the agents had" in page


@pytest.mark.slow
def test_analysis_of_an_older_checkpoint_is_flagged(run_copy):
    _fake_analysis(run_copy)  # computed at ckpt-000000002000
    latest = _latest_checkpoint(run_copy)
    assert latest != "ckpt-000000002000"
    r = rep.build_report(run_copy, render=False)
    assert len(r.warnings) == 3
    page = r.index.read_text(encoding="utf-8")
    for name in ("shapley.json", "ablation.json", "evaluation.json"):
        assert (
            f"{name} was computed at checkpoint ckpt-000000002000, but the run&#x27;s latest "
            f"checkpoint is {latest}" in page
        ), name
    assert page.count('class="stale"') == 3
    for name in ("shapley.json", "ablation.json", "evaluation.json"):  # up to date: no note
        doc = json.loads((run_copy / name).read_text())
        doc["checkpoint"] = latest
        (run_copy / name).write_text(json.dumps(doc))
    r = rep.build_report(run_copy, render=False)
    assert r.warnings == () and 'class="stale"' not in r.index.read_text(encoding="utf-8")
