"""``poem report`` / ``poem render`` / ``poem watch`` (``poem.cli.viz``) on a smoke run."""

from __future__ import annotations

import contextlib
import io
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from poem.cli import viz as cli_viz
from poem.genotype import ant_genotype, save
from tests.viz.test_report import RUN_FIGURES, check_html


@pytest.fixture(scope="module")
def cli_report(smoke_run, tmp_path_factory) -> tuple[Path, int, str]:
    """``poem report RUN --out DIR --no-render --quiet``: (DIR, exit code, stdout)."""
    out = tmp_path_factory.mktemp("cli-report") / "rep"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = cli_viz.main(["report", str(smoke_run), "--out", str(out), "--no-render", "--quiet"])
    return out, rc, buf.getvalue()


def test_report_command_writes_the_page_and_prints_its_path(cli_report):
    out, rc, stdout = cli_report
    assert rc == 0
    assert stdout.strip() == str(out / "index.html")
    srcs = check_html(out / "index.html")
    from poem.viz.report import FIGURE_FILES, RENDERED

    assert sorted(srcs) == sorted(FIGURE_FILES[k] for k in RUN_FIGURES - set(RENDERED))


@pytest.mark.filterwarnings("ignore:os.fork:RuntimeWarning")  # imageio's ffmpeg reader
def test_render_writes_a_playable_mp4_and_gif_of_a_match(smoke_run, tmp_path, capsys, rendering):
    import imageio.v2 as imageio

    video = tmp_path / "match.mp4"
    rc = cli_viz.main(
        [
            "render",
            str(smoke_run),
            "--agents",
            "3",
            "0",
            "--out",
            str(video),
            "--seed",
            "2",
            "--width",
            "96",
            "--height",
            "72",
            "--every",
            "5",
            "--gif",
            "--quiet",
        ]
    )
    out = capsys.readouterr().out
    assert rc == 0, out
    n = int(re.search(r"\((\d+) frames at", out).group(1))
    assert re.search(r"outcome (a_wins|b_wins|draw) \(", out)
    reader = imageio.get_reader(video)
    try:
        assert reader.count_frames() == n > 1
        assert reader.get_data(0).shape == (72, 96, 3)
    finally:
        reader.close()
    assert video.with_suffix(".gif").stat().st_size > 0


def test_render_genotype_writes_a_png(tmp_path, capsys, rendering):
    import imageio.v3 as iio

    g = tmp_path / "ant.json"
    save(ant_genotype(), g)
    png = tmp_path / "body.png"
    assert (
        cli_viz.main(
            ["render", "--genotype", str(g), "--image", str(png), "--width", "80", "--height", "60"]
        )
        == 0
    )
    assert iio.imread(png).shape == (60, 80, 3)
    assert "mass 1.54 kg" in capsys.readouterr().out


def test_render_genotype_builds_the_chosen_mirror(tmp_path, capsys, rendering, monkeypatch):
    """--mirror edge pictures a poem 0.2 run's genotype as it was built."""
    import numpy as np

    from poem.genotype import sample_uniform
    from poem.viz import bodies

    seen = []
    real = bodies.picture_model
    monkeypatch.setattr(
        bodies,
        "picture_model",
        lambda g, physics, rgba: seen.append(physics.mirror) or real(g, physics, rgba),
    )
    g = tmp_path / "evolved.json"
    save(sample_uniform(ant_genotype(), np.random.default_rng(0)), g)
    for mirror in ("edge", "subtree"):
        assert (
            cli_viz.main(
                [
                    "render",
                    "--genotype",
                    str(g),
                    "--image",
                    str(tmp_path / "b.png"),
                    "--width",
                    "40",
                    "--height",
                    "30",
                    "--mirror",
                    mirror,
                ]
            )
            == 0
        )
    assert seen == ["edge", "subtree"]


def _bad_genotype(tmp_path: Path) -> str:
    p = tmp_path / "bad.json"
    p.write_text('{"schema_version": 1, "nodes": []')
    return str(p)


@pytest.mark.parametrize(
    "argv, names",
    [
        (lambda run, tmp: ["report", str(tmp / "nope")], "does not exist"),
        (lambda run, tmp: ["report", str(tmp)], "not a poem run directory"),
        (lambda run, tmp: ["render", str(tmp / "nope")], "does not exist"),
        (
            lambda run, tmp: [
                "render",
                str(run),
                "--agents",
                "0",
                "99",
                "--out",
                str(tmp / "m.mp4"),
            ],
            "agent id 99 is not in run",
        ),
        (lambda run, tmp: ["render", "--genotype", _bad_genotype(tmp)], "bad.json: not valid JSON"),
        (lambda run, tmp: ["render", "--genotype", str(tmp / "missing.json")], "missing.json"),
        (lambda run, tmp: ["render", str(run), "--width", "97"], "even width and height"),
        (lambda run, tmp: ["render", str(run), "--out", str(tmp / "m.avi")], "m.avi"),
        (lambda run, tmp: ["render"], "give a run directory"),
        (lambda run, tmp: ["watch", str(tmp / "nope")], "does not exist"),
    ],
    ids=[
        "report-missing-run",
        "report-not-a-run",
        "render-missing-run",
        "render-unknown-agent",
        "render-corrupt-genotype",
        "render-missing-genotype",
        "render-odd-width",
        "render-bad-suffix",
        "render-nothing",
        "watch-missing-run",
    ],
)
def test_bad_input_exits_2_naming_it(smoke_run, tmp_path, capsys, argv, names):
    assert cli_viz.main(argv(smoke_run, tmp_path)) == 2
    assert names in capsys.readouterr().err


def test_watch_without_a_display_exits_2_suggesting_render(smoke_run, capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")
    assert cli_viz.main(["watch", str(smoke_run), "--agents", "0", "1"]) == 2
    err = capsys.readouterr().err
    assert "needs a display" in err and f"poem render {smoke_run} --agents 0 1" in err


def test_poem_cli_dispatches_the_viz_commands(tmp_path, capsys):
    from poem.cli import build_parser, main

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    assert {"report", "render", "watch"} <= set(sub.choices)
    assert main(["report", str(tmp_path / "nope")]) == 2
    assert "does not exist" in capsys.readouterr().err


CHROMIUM = next(
    (
        shutil.which(c)
        for c in ("chromium", "chromium-headless-shell", "chromium-browser")
        if shutil.which(c)
    ),
    None,
)


@pytest.mark.skipif(CHROMIUM is None, reason="no chromium for a headless screenshot")
def test_report_opens_in_headless_chromium(cli_report, tmp_path):
    """The page loads in a browser (scripts/screenshot_report.sh does the same by hand)."""
    out, rc, _ = cli_report
    assert rc == 0
    shot = tmp_path / "shot.png"
    subprocess.run(
        [
            CHROMIUM,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--hide-scrollbars",
            "--window-size=1280,2000",
            f"--screenshot={shot}",
            (out / "index.html").as_uri(),
        ],
        check=True,
        capture_output=True,
        timeout=60,
    )
    import imageio.v3 as iio

    img = iio.imread(shot)
    assert img.shape[:2] == (2000, 1280) and img.std() > 10  # not a blank page


def _subparser(name: str):
    sub = next(a for a in cli_viz.build_parser()._actions if a.dest == "command")
    return sub.choices[name]


def _help(name: str, option: str) -> str:
    return next(a.help for a in _subparser(name)._actions if option in a.option_strings)


def test_render_help_states_the_real_defaults():
    assert "640" in _help("render", "--width") and "480 for a video" in _help("render", "--width")
    assert "480 with --genotype" in _help("render", "--height")
    every = _help("render", "--every")
    assert "real time" in every and "scaled" in every
    assert _help("render", "--sample") and _help("watch", "--sample")


def test_render_mp4_without_the_video_extra_exits_2_with_the_hint(
    smoke_run, tmp_path, capsys, monkeypatch
):
    import sys

    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # not installed
    rc = cli_viz.main(["render", str(smoke_run), "--out", str(tmp_path / "m.mp4")])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("poem render: error: ") and "pip install 'poem[video]'" in err
    assert "m.gif" in err  # a GIF needs no extra
    assert not (tmp_path / "m.mp4").exists()


class _FakeRun:
    """Stands in for RunAgents in _policies: a controller returns (agent, noise step)."""

    def __init__(self):
        self.calls = []

    def controller(self, agent_id, *, deterministic=True, seed=0):
        self.calls.append((agent_id, deterministic, seed))
        step = [0]

        def policy(obs):
            step[0] += 1
            return (agent_id, None if deterministic else (seed, step[0] - 1))

        return policy


def test_sampled_policies_use_poem_evaluates_noise_steps():
    run = _FakeRun()
    a, b = cli_viz._policies(run, 3, 0, sample=True, seed=7)
    assert run.calls == [(3, False, 7), (0, False, 7)]
    # at control step t side a acts with the noise of step 2t, side b with 2t + 1, as in
    # poem.analysis.matches.play_matches
    assert [a(None) for _ in range(3)] == [(3, (7, 0)), (3, (7, 2)), (3, (7, 4))]
    assert [b(None) for _ in range(3)] == [(0, (7, 1)), (0, (7, 3)), (0, (7, 5))]
    run = _FakeRun()
    a, b = cli_viz._policies(run, 3, 0, sample=False, seed=7)
    assert run.calls == [(3, True, 0), (0, True, 0)] and a(None) == (3, None)


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:os.fork:RuntimeWarning")
def test_render_gif_with_sample_prints_the_gifs_frames_and_fps(
    smoke_run, tmp_path, capsys, monkeypatch, rendering
):
    from poem.analysis.runs import RunAgents

    calls = []
    real = RunAgents.controller

    def spy(self, agent_id, **kwargs):
        calls.append((agent_id, kwargs))
        return real(self, agent_id, **kwargs)

    monkeypatch.setattr(RunAgents, "controller", spy)
    gif = tmp_path / "match.gif"
    rc = cli_viz.main(
        [
            "render",
            str(smoke_run),
            "--agents",
            "3",
            "0",
            "--out",
            str(gif),
            "--seed",
            "5",
            "--sample",
            "--width",
            "96",
            "--height",
            "72",
            "--quiet",
        ]
    )
    out = capsys.readouterr().out
    assert rc == 0, out
    assert calls == [
        (3, {"deterministic": False, "seed": 5}),
        (0, {"deterministic": False, "seed": 5}),
    ]
    assert "sampled actions" in out
    # the GIF's own frame rate (at most 20 fps), not the 40 fps of an MP4
    n, fps = re.search(r"wrote \S+ \((\d+) frames at ([\d.]+) fps\)", out).groups()
    assert float(fps) == 20.0
    from PIL import Image

    with Image.open(gif) as img:  # pillow merges identical held frames: count the time
        total = 0
        for k in range(img.n_frames):
            img.seek(k)
            total += img.info["duration"]
    assert total / 1000 == pytest.approx(int(n) / 20.0, abs=0.05)


def test_render_paints_the_bodies_in_the_figures_colours(smoke_run, tmp_path, capsys, monkeypatch):
    from matplotlib.colors import to_rgba

    import poem.viz.video as video
    from poem.viz.plots import SUBPOP_COLOURS

    seen = {}

    def fake_record(ga, gb, pa, pb, **kwargs):
        seen.update(kwargs)
        return video.MatchRecording(
            path=kwargs["path"],
            outcome="draw",
            reason="timeout",
            n_steps=1,
            n_frames=2,
            fps=40.0,
            returns=(0.0, 0.0),
            text=video.outcome_text("draw", "timeout", kwargs["labels"]),
        )

    monkeypatch.setattr(video, "record_match", fake_record)
    # default agents: the top body-improving agent on side a, the top body-fixed on side b
    assert cli_viz.main(["render", str(smoke_run), "--out", str(tmp_path / "m.gif")]) == 0
    out = capsys.readouterr().out
    a, b = seen["colours"]
    assert a == pytest.approx(to_rgba(SUBPOP_COLOURS["body_improving"]))  # blue, as in figures
    assert b == pytest.approx(to_rgba(SUBPOP_COLOURS["body_fixed"]))  # red
    la, lb = seen["labels"]
    assert "body-improving (blue)" in la and "body-fixed (red)" in lb
    assert la in out and lb in out  # the draw's text names both agents


def test_watch_with_sample_and_with_an_unusable_display(smoke_run, capsys, monkeypatch):
    import poem.sim.gl as gl
    import poem.viz.video as video
    from poem.analysis.runs import RunAgents

    monkeypatch.setattr("sys.platform", "linux")
    monkeypatch.setenv("DISPLAY", ":987")  # set, but no X server there
    assert cli_viz.main(["watch", str(smoke_run), "--agents", "3", "0", "--sample"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("poem watch: error: ") and "cannot be opened" in err
    assert f"poem render {smoke_run} --agents 3 0 --seed 0 --sample" in err

    calls, seen = [], {}
    real = RunAgents.controller
    monkeypatch.setattr(
        RunAgents,
        "controller",
        lambda self, i, **kw: (calls.append((i, kw)), real(self, i, **kw))[1],
    )
    monkeypatch.setattr(gl, "require_display", lambda what="": None)

    def fake_watch(ga, gb, pa, pb, **kwargs):
        seen.update(kwargs)
        return [("draw", "timeout")]

    monkeypatch.setattr(video, "watch_match", fake_watch)
    assert (
        cli_viz.main(["watch", str(smoke_run), "--agents", "3", "0", "--sample", "--seed", "4"])
        == 0
    )
    assert calls == [
        (3, {"deterministic": False, "seed": 4}),
        (0, {"deterministic": False, "seed": 4}),
    ]
    assert seen["colours"] is not None
    assert "sampled actions" in capsys.readouterr().out
