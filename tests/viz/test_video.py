"""Match videos: a playable MP4 with the expected frames, the outcome text, the camera."""

from __future__ import annotations

import sys

import imageio.v2 as iio2
import imageio.v3 as iio
import numpy as np
import pytest
from PIL import Image

from poem.genotype import ant_genotype
from poem.sim import gl
from poem.sim.arena import SumoConfig
from poem.viz import video

W, H = 160, 120
CONFIG = SumoConfig(max_steps=40)


def zeros(obs: np.ndarray) -> np.ndarray:
    return np.zeros(8)


def _read_mp4(path) -> list[np.ndarray]:
    # the reader reports nframes=inf, so iterate rather than list() it
    return [frame for frame in iio2.get_reader(str(path))]


@pytest.fixture(scope="module")
def recording(tmp_path_factory, rendering):
    calls: list[tuple[int, ...]] = []

    def watched(obs):
        calls.append(obs.shape)
        return None  # None means zero action

    path = tmp_path_factory.mktemp("video") / "match.mp4"
    rec = video.record_match(
        ant_genotype(),
        ant_genotype(),
        watched,
        zeros,
        CONFIG,
        seed=0,
        path=path,
        width=W,
        height=H,
        gif=True,
        text_seconds=0.5,
    )
    return rec, calls


def test_record_match_writes_a_playable_mp4_with_the_expected_frames(recording):
    rec, calls = recording
    assert rec.path.exists() and rec.path.stat().st_size > 1000
    # zero action: both ants stand still until the time limit
    assert (rec.outcome, rec.reason, rec.n_steps) == ("draw", "timeout", 40)
    assert rec.fps == pytest.approx(1 / CONFIG.physics.control_dt)
    assert rec.n_frames == video.expected_frames(40, every=1, fps=rec.fps, hold_seconds=1.0)
    assert rec.n_frames == 1 + 40 + 40
    frames = _read_mp4(rec.path)
    assert len(frames) == rec.n_frames
    assert frames[0].shape == (H, W, 3)
    assert calls == [(152,)] * 40  # the policy saw every observation
    assert rec.text == "draw: time limit (A (red) vs B (blue))"


def test_outcome_text_is_drawn_on_the_last_second(recording):
    rec, _ = recording
    frames = [f.astype(int) for f in _read_mp4(rec.path)]
    band = slice(int(0.88 * H), H)  # where the banner goes
    first, second, last = frames[0][band], frames[1][band], frames[-1][band]
    assert np.abs(first - second).mean() < 3  # the match frames carry no banner
    assert np.abs(last - first).mean() > 15  # the banner is there at the end
    # it covers the last 0.5 s of play too (20 frames at 40 fps), not earlier frames
    n_play = 1 + rec.n_steps
    assert np.abs(frames[n_play - 20][band] - last).mean() < 6
    assert np.abs(frames[n_play - 22][band] - first).mean() < 6


def _gif_seconds(path) -> float:
    # pillow merges identical consecutive frames (the held final frames) into one longer frame,
    # so compare the GIF's duration rather than its frame count
    with Image.open(path) as img:
        total = 0
        for k in range(img.n_frames):
            img.seek(k)
            total += img.info["duration"]
    return total / 1000


def test_gif_alongside(recording):
    rec, _ = recording
    assert rec.gif_path is not None and rec.gif_path.suffix == ".gif"
    gif = iio.imread(rec.gif_path, index=None)
    assert gif.shape[1:3] == (H, W)
    stride = int(np.ceil(rec.fps / 20))  # GIFs are written at <= 20 fps
    assert _gif_seconds(rec.gif_path) == pytest.approx(
        -(-rec.n_frames // stride) * stride / rec.fps, abs=0.05
    )


def test_every_kth_step_and_gif_only(tmp_path, rendering):
    rec = video.record_match(
        ant_genotype(),
        ant_genotype(),
        zeros,
        zeros,
        SumoConfig(max_steps=9),
        path=tmp_path / "m.gif",
        width=W,
        height=H,
        every=4,
        hold_seconds=0.5,
    )
    assert rec.path.suffix == ".gif" and rec.gif_path is None
    # frames after the reset, steps 4 and 8, and the final step 9; then 0.5 s at 10 fps
    assert rec.fps == pytest.approx(10.0)
    assert rec.n_frames == 1 + 3 + 5 == video.expected_frames(9, 4, 10.0, 0.5)
    assert _gif_seconds(rec.path) == pytest.approx(rec.n_frames / rec.fps, abs=0.05)


def test_bad_arguments(tmp_path):
    g = ant_genotype()
    with pytest.raises(ValueError, match="must end in .mp4 or .gif"):
        video.record_match(g, g, zeros, zeros, CONFIG, path=tmp_path / "m.avi")
    with pytest.raises(ValueError, match="even"):
        video.record_match(g, g, zeros, zeros, CONFIG, path=tmp_path / "m.mp4", width=161)
    with pytest.raises(ValueError, match="every"):
        video.record_match(g, g, zeros, zeros, CONFIG, path=tmp_path / "m.mp4", every=0)


def test_policy_with_a_wrong_action_size_is_named(tmp_path, rendering):
    g = ant_genotype()
    with pytest.raises(ValueError, match=r"policy_b returned an action of shape \(3,\)"):
        video.record_match(
            g, g, zeros, lambda obs: np.zeros(3), CONFIG, path=tmp_path / "m.mp4", width=W, height=H
        )


def test_tracking_camera_frames_both_torsos():
    cam = video.TrackingCamera()
    a, b = np.array([-1.0, 0.0, 0.7]), np.array([1.0, 0.0, 0.7])
    lookat, near, azimuth = cam.target(a, b, 45.0, 4 / 3)
    np.testing.assert_allclose(lookat, [0.0, 0.0, 0.7])
    assert azimuth % 180 == pytest.approx(90.0)  # looking across the line between them
    _, far, _ = cam.target(2 * a, 2 * b, 45.0, 4 / 3)
    assert far > near >= cam.min_distance
    # both torsos inside the horizontal field of view (with the margin)
    half_w = np.tan(np.radians(22.5)) * 4 / 3
    assert far * half_w >= 2.0 + cam.margin - 1e-9
    _, close, _ = cam.target(a * 0.01, b * 0.01, 45.0, 4 / 3)
    assert close == cam.min_distance


def test_outcome_text():
    assert video.outcome_text("a_wins", "pushed_off") == "A (red) wins: B (blue) pushed off"
    assert video.outcome_text("b_wins", "tipped_over", ("x", "y")) == "y wins: x tipped over"
    # a draw names both players too (before, only a win did)
    assert video.outcome_text("draw", "timeout", ("x", "y")) == "draw: time limit (x vs y)"


def test_watch_match_without_display_suggests_poem_render(monkeypatch):
    monkeypatch.setattr(gl.sys, "platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    g = ant_genotype()
    with pytest.raises(gl.DisplayUnavailable, match="poem render"):
        video.watch_match(g, g, zeros, zeros, CONFIG)


def _gif_frames(path) -> list[np.ndarray]:
    with Image.open(path) as img:
        out = []
        for k in range(img.n_frames):
            img.seek(k)
            out.append(np.asarray(img.convert("RGB")).astype(int))
    return out


def test_below_one_fps_the_outcome_banner_and_a_held_frame_remain(tmp_path, rendering, monkeypatch):
    # every=100 at a 25 ms step: 0.4 fps, where round(1 s · fps) = 0 frames of banner and hold;
    # GIFs need no optional extra (Pillow), so block imageio as on a machine without it
    monkeypatch.setitem(sys.modules, "imageio", None)
    monkeypatch.setitem(sys.modules, "imageio.v3", None)
    rec = video.record_match(
        ant_genotype(),
        ant_genotype(),
        zeros,
        zeros,
        SumoConfig(max_steps=9),
        path=tmp_path / "slow.gif",
        width=W,
        height=H,
        every=100,
    )
    assert rec.fps == pytest.approx(0.4)
    # the reset, the final step (banner) and one held final frame (banner)
    assert rec.n_frames == 3 == video.expected_frames(9, every=100, fps=0.4)
    frames = _gif_frames(rec.path)  # pillow merges the identical last two frames
    band = slice(int(0.88 * H), H)
    assert np.abs(frames[-1][band] - frames[0][band]).mean() > 15
    assert _gif_seconds(rec.path) == pytest.approx(3 / 0.4, abs=0.05)


def test_gif_only_recording_reports_the_gifs_frames_and_fps(tmp_path, rendering):
    rec = video.record_match(
        ant_genotype(),
        ant_genotype(),
        zeros,
        zeros,
        SumoConfig(max_steps=9),
        path=tmp_path / "m.gif",
        width=W,
        height=H,
    )
    # 1 + 9 play frames + 40 held at 40 fps, every 2nd of them in the GIF (<= 20 fps)
    assert (rec.fps, rec.n_frames) == (pytest.approx(20.0), 25)
    assert (rec.gif_fps, rec.gif_frames) == (rec.fps, rec.n_frames)
    assert _gif_seconds(rec.path) == pytest.approx(25 / 20, abs=0.05)


def test_paint_bodies_colours_each_side_and_nothing_else():
    from poem.sim.arena import build_match

    model, layout = build_match(ant_genotype(), ant_genotype())
    before = model.geom_rgba.copy()
    blue, red = (0.1, 0.4, 0.7, 1.0), (0.8, 0.2, 0.2, 1.0)
    video.paint_bodies(model, layout.torso, (blue, red))
    root = model.body_rootid[model.geom_bodyid]
    side_a, side_b = root == layout.torso[0], root == layout.torso[1]
    assert side_a.sum() > 5 and side_b.sum() > 5
    np.testing.assert_allclose(model.geom_rgba[side_a], np.tile(blue, (side_a.sum(), 1)), atol=1e-6)
    np.testing.assert_allclose(model.geom_rgba[side_b], np.tile(red, (side_b.sum(), 1)), atol=1e-6)
    rest = ~(side_a | side_b)
    np.testing.assert_array_equal(model.geom_rgba[rest], before[rest])  # floor, platform


def test_subpop_colours_follow_the_figures():
    from matplotlib.colors import to_rgba

    from poem.viz.plots import SUBPOP_COLOURS

    (a, name_a), (b, name_b) = video.subpop_colours("body_improving", "body_fixed")
    assert a == pytest.approx(to_rgba(SUBPOP_COLOURS["body_improving"])) and name_a == "blue"
    assert b == pytest.approx(to_rgba(SUBPOP_COLOURS["body_fixed"])) and name_b == "red"
    (a, name_a), (b, name_b) = video.subpop_colours("body_fixed", "body_fixed")
    assert a != b and name_a != name_b  # one sub-population: still two colours
    with pytest.raises(ValueError, match="unknown sub-population"):
        video.subpop_colours("fixed", "body_fixed")


def test_every_frame_has_a_legend_in_the_bodies_colours(tmp_path, rendering):
    blue, red = (0.12, 0.47, 0.71, 1.0), (0.84, 0.15, 0.16, 1.0)
    rec = video.record_match(
        ant_genotype(),
        ant_genotype(),
        zeros,
        zeros,
        SumoConfig(max_steps=4),
        path=tmp_path / "m.gif",
        width=W,
        height=H,
        every=2,
        colours=(blue, red),
        labels=("#3 body-improving (blue)", "#0 body-fixed (red)"),
    )
    corner = (slice(0, H // 4), slice(W // 3, W))  # the legend, top right
    for frame in _gif_frames(rec.path):
        px = frame[corner].reshape(-1, 3)
        for rgb in (blue, red):
            target = np.array([255 * c for c in rgb[:3]])
            assert (np.abs(px - target).max(axis=1) < 30).sum() >= 4, rgb
