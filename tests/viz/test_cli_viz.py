"""``poem report`` / ``poem render`` / ``poem watch`` (``poem.cli_viz``) on a smoke run."""

from __future__ import annotations

import contextlib
import io
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from poem import cli_viz
from poem.genotype import ant_genotype, save
from tests.viz.test_report import RUN_FIGURES, check_html


@pytest.fixture(scope="module")
def cli_report(smoke_run, tmp_path_factory) -> tuple[Path, int, str]:
    """``poem report RUN --out DIR --no-render --quiet``: (DIR, exit code, stdout)."""
    out = tmp_path_factory.mktemp("cli-report") / "rep"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = cli_viz.main(["report", str(smoke_run), "--out", str(out), "--no-render",
                           "--quiet"])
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
    rc = cli_viz.main(["render", str(smoke_run), "--agents", "3", "0", "--out", str(video),
                       "--seed", "2", "--width", "96", "--height", "72", "--every", "5",
                       "--gif", "--quiet"])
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
    assert cli_viz.main(["render", "--genotype", str(g), "--image", str(png), "--width", "80",
                         "--height", "60"]) == 0
    assert iio.imread(png).shape == (60, 80, 3)
    assert "mass 1.54 kg" in capsys.readouterr().out


def _bad_genotype(tmp_path: Path) -> str:
    p = tmp_path / "bad.json"
    p.write_text('{"schema_version": 1, "nodes": []')
    return str(p)


@pytest.mark.parametrize("argv, names", [
    (lambda run, tmp: ["report", str(tmp / "nope")], "does not exist"),
    (lambda run, tmp: ["report", str(tmp)], "not a poem run directory"),
    (lambda run, tmp: ["render", str(tmp / "nope")], "does not exist"),
    (lambda run, tmp: ["render", str(run), "--agents", "0", "99", "--out", str(tmp / "m.mp4")],
     "agent id 99 is not in run"),
    (lambda run, tmp: ["render", "--genotype", _bad_genotype(tmp)], "bad.json: not valid JSON"),
    (lambda run, tmp: ["render", "--genotype", str(tmp / "missing.json")], "missing.json"),
    (lambda run, tmp: ["render", str(run), "--width", "97"], "even width and height"),
    (lambda run, tmp: ["render", str(run), "--out", str(tmp / "m.avi")], "m.avi"),
    (lambda run, tmp: ["render"], "give a run directory"),
    (lambda run, tmp: ["watch", str(tmp / "nope")], "does not exist"),
], ids=["report-missing-run", "report-not-a-run", "render-missing-run", "render-unknown-agent",
        "render-corrupt-genotype", "render-missing-genotype", "render-odd-width",
        "render-bad-suffix", "render-nothing", "watch-missing-run"])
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
    if "report" not in sub.choices:
        pytest.skip("poem.cli.build_parser does not register poem.cli_viz's commands yet")
    assert main(["report", str(tmp_path / "nope")]) == 2
    assert "does not exist" in capsys.readouterr().err


CHROMIUM = next((shutil.which(c) for c in ("chromium", "chromium-headless-shell",
                                           "chromium-browser") if shutil.which(c)), None)


@pytest.mark.skipif(CHROMIUM is None, reason="no chromium for a headless screenshot")
def test_report_opens_in_headless_chromium(cli_report, tmp_path):
    """The page loads in a browser (scripts/screenshot_report.sh does the same by hand)."""
    out, rc, _ = cli_report
    assert rc == 0
    shot = tmp_path / "shot.png"
    subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                    "--window-size=1280,2000", f"--screenshot={shot}",
                    (out / "index.html").as_uri()], check=True, capture_output=True, timeout=60)
    import imageio.v3 as iio

    img = iio.imread(shot)
    assert img.shape[:2] == (2000, 1280) and img.std() > 10  # not a blank page
