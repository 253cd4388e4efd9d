"""Videos of sumo matches: play one match in :class:`poem.sim.env.SumoEnv` and record it.

    rec = record_match(g_a, g_b, policy_a, policy_b, seed=0, path="match.mp4")
    rec.outcome, rec.reason, rec.n_frames          # "a_wins", "pushed_off", 121

A policy is any callable ``policy(obs) -> action``: ``obs`` is the player's egocentric
observation (D,) float32 (:func:`poem.sim.rules.observe`), ``action`` (J,) in [−1, 1] (J = 8 for
the ant); returning None means zero action. The caller wraps learned policies (normalisation,
network, deterministic mean) into such callables. Body a is red, body b blue (the arena's
colours) unless ``colours`` paints them otherwise (``poem render`` uses the figures' colours of
the agents' sub-populations: :func:`subpop_colours`); ``labels`` names them in a legend drawn on
every frame (a colour swatch per body) and in the outcome text.

Frames: one picture after the reset, then one every ``every`` control steps and always the
final state, so ``1 + ceil(n_steps / every)`` frames of play; the outcome text is drawn on the
last ``text_seconds`` of them (at most the last half of a short match) and on ``hold_seconds``
of repeated final frames appended at the end (so the result stays readable even when a match
ends abruptly) — at least one frame each, even at frame rates below 1 fps. The default frame
rate is real time (``1 / (control_dt · every)``: 40 fps for the default 25 ms control step, so
a video of every K-th step still plays in real time).

The camera tracks the match (:class:`TrackingCamera`): a free camera whose look-at point is the
midpoint of the two torsos, whose distance grows with their separation so that both bodies stay
in view, and whose azimuth turns slowly to look across the line between them; all three are
smoothed so the picture does not shake.

MP4 is written with imageio-ffmpeg (H.264, yuv420p: plays in browsers and common players; width
and height must be even; the optional ``video`` extra, ``pip install 'poem[video]'``); a GIF
(Pillow, a core dependency; at most 20 fps) optionally or instead. Raises
:class:`poem.sim.gl.RenderingUnavailable` (naming ``libegl1``) where no OpenGL backend loads.
:func:`watch_match` opens MuJoCo's interactive viewer instead, where a display exists.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from poem.errors import UserError
from poem.genotype import Genotype
from poem.sim import rules
from poem.sim.arena import SumoConfig
from poem.sim.env import AGENTS, SumoEnv
from poem.sim.gl import make_renderer, require_display

Policy = Callable[[np.ndarray], "np.ndarray | None"]
"""obs (D,) float32 → action (J,) in [−1, 1], or None for zero action."""

DEFAULT_CONFIG = SumoConfig()
"""The game recorded by default (``SumoConfig()``)."""
DEFAULT_LABELS = ("A (red)", "B (blue)")
_SIDE_RGB = ((217, 89, 64), (64, 115, 217))  # the arena's body colours, as banner tints
_DRAW_RGB = (90, 90, 90)
_GIF_MAX_FPS = 20.0

RGBA = tuple[float, float, float, float]
SECOND_SHADE = {"body_fixed": ("#ff9896", "light red"), "body_improving": ("#aec7e8", "light blue")}
"""The colour of side b when both agents are of one sub-population (side a has the figures')."""


@dataclass(frozen=True)
class MatchRecording:
    """What :func:`record_match` produced."""

    path: Path
    """The video written (MP4, or GIF when ``path`` ends in .gif)."""
    outcome: str
    """"a_wins", "b_wins" or "draw" (:data:`poem.sim.rules.OUTCOME_NAMES`)."""
    reason: str
    """"pushed_off", "tipped_over", "timeout", "double" or "unstable"."""
    n_steps: int
    """Control steps played."""
    n_frames: int
    """Frames in the video ``path`` (play frames plus the held final frames)."""
    fps: float
    """Frame rate of the video ``path`` (a GIF alongside an MP4 may be slower: ``gif_fps``)."""
    returns: tuple[float, float]
    """Undiscounted sum of rewards of player a and player b."""
    text: str
    """The outcome text drawn on the last frames."""
    gif_path: Path | None = None
    """The GIF written alongside the MP4, if requested."""
    gif_frames: int | None = None
    """Frames in the GIF (``path`` when it is a .gif, else ``gif_path``); None without one."""
    gif_fps: float | None = None
    """Frame rate of that GIF (at most 20 fps: every k-th frame of the MP4's)."""


@dataclass(frozen=True)
class TrackingCamera:
    """A free camera that keeps both torsos in view (see the module docstring)."""

    elevation: float = -30.0
    """Degrees; negative looks down."""
    margin: float = 1.1
    """Metres of view kept beyond each torso along the line between them (a body's reach)."""
    min_distance: float = 3.0
    """Closest the camera comes to the look-at point, metres."""
    follow_seconds: float = 0.3
    """Time constant of the look-at point and distance smoothing, seconds."""
    turn_seconds: float = 2.0
    """Time constant of the azimuth turning to look across the line between the torsos, s."""

    def target(
        self, xyz_a: np.ndarray, xyz_b: np.ndarray, fovy_deg: float, aspect: float
    ) -> tuple[np.ndarray, float, float]:
        """(look-at (3,), distance m, azimuth deg) that frames two torsos, before smoothing.

        The azimuth returned is one of the two directions perpendicular to the torso–torso line
        (the caller picks the one nearer the current azimuth).
        """
        mid = (np.asarray(xyz_a, float) + np.asarray(xyz_b, float)) / 2
        delta = np.asarray(xyz_b, float)[:2] - np.asarray(xyz_a, float)[:2]
        sep = float(np.hypot(*delta))
        half_w = math.tan(math.radians(fovy_deg) / 2) * aspect  # tan of the horizontal half-FOV
        distance = max(self.min_distance, (sep / 2 + self.margin) / max(half_w, 1e-3))
        line = math.degrees(math.atan2(delta[1], delta[0])) if sep > 1e-6 else 0.0
        return mid, distance, line + 90.0


@dataclass
class _CameraState:
    spec: TrackingCamera
    fovy: float
    aspect: float
    cam: mujoco.MjvCamera = field(default_factory=mujoco.MjvCamera)
    started: bool = False

    def update(self, xyz_a: np.ndarray, xyz_b: np.ndarray, dt: float) -> mujoco.MjvCamera:
        lookat, distance, azimuth = self.spec.target(xyz_a, xyz_b, self.fovy, self.aspect)
        cam = self.cam
        if not self.started:
            cam.type = mujoco.mjtCamera.mjCAMERA_FREE
            cam.lookat[:] = lookat
            cam.distance = distance
            cam.azimuth = azimuth
            cam.elevation = self.spec.elevation
            self.started = True
            return cam
        a_follow = 1.0 - math.exp(-dt / max(self.spec.follow_seconds, 1e-6))
        a_turn = 1.0 - math.exp(-dt / max(self.spec.turn_seconds, 1e-6))
        cam.lookat[:] = cam.lookat + a_follow * (lookat - cam.lookat)
        cam.distance = cam.distance + a_follow * (distance - cam.distance)
        # of the two perpendicular views, turn towards the nearer one (never flip sides)
        diff = (azimuth - cam.azimuth + 180.0) % 360.0 - 180.0
        if abs(diff) > 90.0:
            diff -= math.copysign(180.0, diff)
        cam.azimuth = cam.azimuth + a_turn * diff
        return cam


def outcome_text(outcome: str, reason: str, labels: tuple[str, str] = DEFAULT_LABELS) -> str:
    """A readable sentence for an outcome naming both players, e.g. "A (red) wins: B (blue)
    pushed off" or "draw: time limit (A (red) vs B (blue))"."""
    if outcome in ("a_wins", "b_wins"):
        w, l = (0, 1) if outcome == "a_wins" else (1, 0)
        how = {"pushed_off": "pushed off", "tipped_over": "tipped over"}.get(reason, reason)
        return f"{labels[w]} wins: {labels[l]} {how}"
    why = {
        "timeout": "time limit",
        "double": "both lost at once",
        "unstable": "physics blow-up",
    }.get(reason, reason)
    return f"draw: {why} ({labels[0]} vs {labels[1]})"


def _rgba(colour) -> RGBA:
    from matplotlib.colors import to_rgba

    r, g, b, a = to_rgba(colour)
    return (float(r), float(g), float(b), float(a))


def subpop_colours(subpop_a: str, subpop_b: str) -> tuple[tuple[RGBA, str], tuple[RGBA, str]]:
    """((rgba, colour name) of side a, of side b) in the figures' sub-population colours
    (:data:`poem.viz.plots.SUBPOP_COLOURS`: body-fixed red, body-improving blue); when both
    sides are of one sub-population, side b gets a lighter shade (:data:`SECOND_SHADE`)."""
    from poem.viz.plots import SUBPOP_COLOURS

    names = {"body_fixed": "red", "body_improving": "blue"}
    for sp in (subpop_a, subpop_b):
        if sp not in SUBPOP_COLOURS:
            raise ValueError(
                f"subpop_colours: unknown sub-population {sp!r}; expected one of "
                f"{tuple(SUBPOP_COLOURS)}"
            )
    a = (_rgba(SUBPOP_COLOURS[subpop_a]), names[subpop_a])
    if subpop_b == subpop_a:
        hex_b, name_b = SECOND_SHADE[subpop_b]
        return a, (_rgba(hex_b), name_b)
    return a, (_rgba(SUBPOP_COLOURS[subpop_b]), names[subpop_b])


def paint_bodies(
    model: mujoco.MjModel, torsos: tuple[int, int], colours: tuple[RGBA, RGBA]
) -> None:
    """Colour every geom of each body (the kinematic tree under torso ``torsos[i]``) with
    ``colours[i]``, in the compiled ``model`` (``model.geom_rgba``; the arena is unchanged)."""
    root = model.body_rootid[model.geom_bodyid]
    for torso, rgba in zip(torsos, colours, strict=True):
        if len(rgba) != 4:
            raise ValueError(f"paint_bodies: a colour must be (r, g, b, a), got {rgba!r}")
        model.geom_rgba[root == int(torso)] = np.asarray(rgba, dtype=np.float32)


def _rgb255(rgba) -> tuple[int, int, int]:
    return tuple(int(round(255 * float(c))) for c in rgba[:3])  # type: ignore[return-value]


def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except (TypeError, OSError):  # old pillow or no FreeType: fixed bitmap font
        return ImageFont.load_default()


def draw_banner(frame: np.ndarray, text: str, rgb: tuple[int, int, int] = _DRAW_RGB) -> np.ndarray:
    """``frame`` (H, W, 3) uint8 with ``text`` centred on a tinted band across its bottom."""
    from PIL import Image, ImageDraw

    h, w = frame.shape[:2]
    band = max(14, int(round(0.14 * h)))
    img = Image.fromarray(np.ascontiguousarray(frame)).convert("RGBA")
    overlay = Image.new("RGBA", img.size, (0, 0, 0, 0))
    draw = ImageDraw.Draw(overlay)
    draw.rectangle([0, h - band, w, h], fill=(*rgb, 215))
    size = max(8, int(band * 0.6))
    font = _font(size)
    # shrink the font until the text fits the width
    while size > 8 and draw.textlength(text, font=font) > 0.95 * w:
        size -= 1
        font = _font(size)
    draw.text((w / 2, h - band / 2), text, fill=(255, 255, 255, 255), font=font, anchor="mm")
    return np.asarray(Image.alpha_composite(img, overlay).convert("RGB"))


def draw_legend(
    frame: np.ndarray,
    labels: tuple[str, str],
    rgbs: tuple[tuple[int, int, int], tuple[int, int, int]],
) -> np.ndarray:
    """``frame`` with a legend in its top-right corner: a colour swatch and a label per body."""
    from PIL import Image, ImageDraw

    h, w = frame.shape[:2]
    img = Image.fromarray(np.ascontiguousarray(frame))
    draw = ImageDraw.Draw(img)
    size = max(8, int(round(0.045 * h)))
    font = _font(size)
    while size > 8 and max(draw.textlength(t, font=font) for t in labels) + 2 * size > 0.6 * w:
        size -= 1
        font = _font(size)
    pad = max(2, size // 3)
    for k, (label, rgb) in enumerate(zip(labels, rgbs, strict=True)):
        y = pad + k * (size + pad)
        right = w - pad
        tw = draw.textlength(label, font=font)
        draw.text(
            (right, y),
            label,
            fill=(255, 255, 255),
            font=font,
            anchor="ra",
            stroke_width=max(1, size // 8),
            stroke_fill=(0, 0, 0),
        )
        x1 = right - tw - pad
        draw.rectangle([x1 - size, y, x1, y + size], fill=tuple(rgb), outline=(0, 0, 0))
    return np.asarray(img)


def draw_clock(frame: np.ndarray, seconds: float) -> np.ndarray:
    """``frame`` with the match time "t = 1.25 s" in its top-left corner."""
    from PIL import Image, ImageDraw

    h = frame.shape[0]
    img = Image.fromarray(np.ascontiguousarray(frame))
    draw = ImageDraw.Draw(img)
    size = max(8, int(round(0.05 * h)))
    pad = max(2, size // 3)
    draw.text(
        (pad, pad),
        f"t = {seconds:.2f} s",
        fill=(255, 255, 255),
        font=_font(size),
        stroke_width=max(1, size // 8),
        stroke_fill=(0, 0, 0),
    )
    return np.asarray(img)


class _Sink:
    """Writes frames to an MP4 (streamed) and/or keeps the GIF's frames."""

    def __init__(self, mp4: Path | None, gif: Path | None, size: tuple[int, int], fps: float):
        self.mp4, self.gif, self.fps = mp4, gif, fps
        self.gif_stride = max(1, math.ceil(fps / _GIF_MAX_FPS))
        self.gif_frames: list[np.ndarray] = []
        self.count = 0
        self._writer = None
        if mp4 is not None:
            import imageio_ffmpeg

            mp4.parent.mkdir(parents=True, exist_ok=True)
            self._writer = imageio_ffmpeg.write_frames(
                str(mp4),
                size,
                fps=fps,
                codec="libx264",
                pix_fmt_out="yuv420p",
                quality=7,
                macro_block_size=1,
                ffmpeg_log_level="error",
            )
            self._writer.send(None)

    def write(self, frame: np.ndarray) -> None:
        if self._writer is not None:
            self._writer.send(np.ascontiguousarray(frame))
        if self.gif is not None and self.count % self.gif_stride == 0:
            self.gif_frames.append(frame)
        self.count += 1

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None
        if self.gif is not None and self.gif_frames:
            from PIL import Image

            self.gif.parent.mkdir(parents=True, exist_ok=True)
            images = [Image.fromarray(np.ascontiguousarray(f)) for f in self.gif_frames]
            images[0].save(
                self.gif,
                format="GIF",
                save_all=True,
                append_images=images[1:],
                duration=1000.0 * self.gif_stride / self.fps,
                loop=0,
            )

    @property
    def gif_fps(self) -> float:
        return self.fps / self.gif_stride


def _act(policy: Policy, obs: np.ndarray, n_joints: int, name: str) -> np.ndarray:
    a = policy(obs)
    if a is None:
        return np.zeros(n_joints)
    a = np.asarray(a, dtype=np.float64).reshape(-1)
    if a.shape != (n_joints,):
        raise ValueError(f"{name} returned an action of shape {a.shape}; expected ({n_joints},)")
    return a


def record_match(
    genotype_a: Genotype,
    genotype_b: Genotype,
    policy_a: Policy,
    policy_b: Policy,
    config: SumoConfig = DEFAULT_CONFIG,
    seed: int = 0,
    path: str | Path = "match.mp4",
    fps: float | None = None,
    width: int = 480,
    height: int = 360,
    gif: bool = False,
    *,
    every: int = 1,
    labels: tuple[str, str] = DEFAULT_LABELS,
    text_seconds: float = 1.0,
    hold_seconds: float = 1.0,
    clock: bool = True,
    camera: TrackingCamera = TrackingCamera(),
    colours: tuple[RGBA, RGBA] | None = None,
    legend: bool = True,
) -> MatchRecording:
    """Play one match (start drawn from ``seed``) and write it as a video; see the module doc.

    Args:
      genotype_a, genotype_b: the two bodies (a red, b blue unless ``colours``).
      policy_a, policy_b: obs (D,) → action (J,) (or None for zeros).
      config: rules, arena and physics of the match (``max_steps`` bounds its length).
      seed: episode seed of :meth:`SumoEnv.reset` (start angle and noise).
      path: output file; ``.mp4`` (H.264) or ``.gif`` (GIF only).
      fps: frame rate; default real time, 1 / (control_dt · every) (below 1 fps for
        ``every`` > 40 at the default 25 ms step).
      width, height: pixels (even for MP4).
      gif: also write a GIF next to the MP4 (same name, ``.gif``).
      every: render every ``every``-th control step (and always the final one).
      labels: names of body a and body b in the legend and the outcome text.
      text_seconds: the outcome text is drawn on this many seconds of final play frames...
      hold_seconds: ...and on this many seconds of the final frame repeated at the end (each
        at least one frame when > 0).
      clock: draw the match time in the top-left corner.
      camera: the tracking camera's settings.
      colours: (rgba of body a, of body b), each in [0, 1]; default the arena's red and blue.
        The winner's banner is tinted with its body's colour.
      legend: draw the legend (a swatch of each body's colour and its label) on every frame.
    """
    out = Path(path)
    suffix = out.suffix.lower()
    if suffix not in (".mp4", ".gif"):
        raise UserError(f"record_match: path {str(out)!r} must end in .mp4 or .gif")
    if every < 1:
        raise UserError(f"record_match: every must be >= 1, got {every!r}")
    if suffix == ".mp4" and (width % 2 or height % 2):
        raise UserError(
            f"record_match: width and height must be even for H.264 MP4, got {width}x{height}"
        )
    if text_seconds < 0 or hold_seconds < 0:
        raise UserError(
            f"record_match: text_seconds and hold_seconds must be >= 0, got "
            f"{text_seconds!r}, {hold_seconds!r}"
        )
    dt = config.physics.control_dt
    fps = float(fps) if fps is not None else 1.0 / (dt * every)
    if not (math.isfinite(fps) and fps > 0):
        raise UserError(f"record_match: fps must be > 0, got {fps!r}")

    env = SumoEnv(genotypes=(genotype_a, genotype_b), config=config)
    obs, _ = env.reset(seed=seed)
    # the env's model is its own (compiled for this env): brighten its headlight for video
    # and paint the bodies, which changes nothing but the pictures
    env.model.vis.headlight.ambient = [0.35, 0.35, 0.35]
    env.model.vis.headlight.diffuse = [0.45, 0.45, 0.45]
    torso = env.layout.torso
    side_rgb = _SIDE_RGB
    if colours is not None:
        paint_bodies(env.model, (int(torso[0]), int(torso[1])), colours)
        side_rgb = (_rgb255(colours[0]), _rgb255(colours[1]))
    renderer = make_renderer(env.model, width, height, shadow_size=1024)
    cam = _CameraState(camera, float(env.model.vis.global_.fovy), width / height)
    sink = _Sink(
        out if suffix == ".mp4" else None,
        out.with_suffix(".gif") if (gif or suffix == ".gif") else None,
        (width, height),
        fps,
    )
    tail: deque[np.ndarray] = deque(maxlen=max(1, int(round(text_seconds * fps))))

    def snapshot(step: int, since_last: float) -> None:
        c = cam.update(env.data.xpos[torso[0]], env.data.xpos[torso[1]], since_last)
        renderer.update_scene(env.data, camera=c)
        frame = renderer.render().copy()
        if clock:
            frame = draw_clock(frame, step * dt)
        if legend:
            frame = draw_legend(frame, labels, side_rgb)
        if len(tail) == tail.maxlen:
            sink.write(tail[0])
        tail.append(frame)

    returns = np.zeros(2)
    steps = 0
    outcome, reason = "draw", "timeout"
    try:
        snapshot(0, 0.0)
        last_rendered = 0
        while env.agents:
            actions = {
                AGENTS[0]: _act(policy_a, obs[AGENTS[0]], env.layout.n_joints, "policy_a"),
                AGENTS[1]: _act(policy_b, obs[AGENTS[1]], env.layout.n_joints, "policy_b"),
            }
            obs, rew, term, trunc, infos = env.step(actions)
            steps += 1
            returns += [rew[AGENTS[0]], rew[AGENTS[1]]]
            done = not env.agents
            if done:
                outcome = infos[AGENTS[0]]["outcome"]
                reason = infos[AGENTS[0]]["reason"]
            if done or steps % every == 0:
                snapshot(steps, (steps - last_rendered) * dt)
                last_rendered = steps
        text = outcome_text(outcome, reason, labels)
        rgb = {"a_wins": side_rgb[0], "b_wins": side_rgb[1]}.get(outcome, _DRAW_RGB)
        final = list(tail)
        # never more than half of a short match, so the text does not announce the result
        # long before it happens; at least the final frame (below 1 fps a second rounds to 0)
        n_play = 1 + math.ceil(steps / every)
        n_text = min(_at_least_one(text_seconds, fps), max(1, n_play // 2))
        for i, frame in enumerate(final):
            sink.write(draw_banner(frame, text, rgb) if i >= len(final) - n_text else frame)
        held = draw_banner(final[-1], text, rgb)
        for _ in range(_at_least_one(hold_seconds, fps)):
            sink.write(held)
    finally:
        sink.close()
        renderer.close()
        env.close()
    gif_frames = len(sink.gif_frames) if sink.gif is not None else None
    gif_fps = sink.gif_fps if sink.gif is not None else None
    gif_only = suffix == ".gif"
    return MatchRecording(
        path=out,
        outcome=outcome,
        reason=reason,
        n_steps=steps,
        n_frames=gif_frames if gif_only else sink.count,  # type: ignore[arg-type]
        fps=gif_fps if gif_only else fps,  # type: ignore[arg-type]
        returns=(float(returns[0]), float(returns[1])),
        text=text,
        gif_path=None if gif_only else sink.gif,
        gif_frames=gif_frames,
        gif_fps=gif_fps,
    )


def _at_least_one(seconds: float, fps: float) -> int:
    """Frames of ``seconds`` at ``fps``: 0 for 0 s, else at least 1 (even below 1 fps)."""
    return 0 if seconds <= 0 else max(1, int(round(seconds * fps)))


def expected_frames(
    n_steps: int, every: int = 1, fps: float = 40.0, hold_seconds: float = 1.0
) -> int:
    """Frames :func:`record_match` writes (to an MP4, at ``fps``) for a match of ``n_steps``
    control steps."""
    return 1 + math.ceil(n_steps / every) + _at_least_one(hold_seconds, fps)


def watch_match(
    genotype_a: Genotype,
    genotype_b: Genotype,
    policy_a: Policy,
    policy_b: Policy,
    config: SumoConfig = DEFAULT_CONFIG,
    seed: int = 0,
    *,
    realtime: float = 1.0,
    n_matches: int = 1,
    camera: TrackingCamera = TrackingCamera(),
    colours: tuple[RGBA, RGBA] | None = None,
) -> list[tuple[str, str]]:
    """Play matches in MuJoCo's interactive viewer (``mujoco.viewer.launch_passive``).

    Seeds ``seed, seed+1, ...``; ``realtime`` scales the playback speed (1.0: real time). The
    viewer's free camera tracks the match (pick a fixed camera in the viewer to stop that).
    ``colours`` paints the bodies as in :func:`record_match`.
    Returns the (outcome, reason) of each match played (fewer if the window is closed early). Raises
    :class:`poem.sim.gl.DisplayUnavailable` without a display (record with ``poem render`` /
    :func:`record_match` instead). On macOS run it under ``mjpython``.
    """
    require_display("watch_match (MuJoCo's interactive viewer)")
    import mujoco.viewer

    if realtime <= 0:
        raise UserError(f"watch_match: realtime must be > 0, got {realtime!r}")
    env = SumoEnv(genotypes=(genotype_a, genotype_b), config=config)
    dt = config.physics.control_dt
    results: list[tuple[str, str]] = []
    obs, _ = env.reset(seed=seed)
    if colours is not None:
        paint_bodies(env.model, (int(env.layout.torso[0]), int(env.layout.torso[1])), colours)
    with mujoco.viewer.launch_passive(env.model, env.data) as viewer:
        tracker = _CameraState(camera, float(env.model.vis.global_.fovy), 4 / 3, viewer.cam)
        torso = env.layout.torso
        for k in range(n_matches):
            if k:
                obs, _ = env.reset(seed=seed + k)
            info: dict = {}
            while env.agents and viewer.is_running():
                tick = time.perf_counter()
                actions = {
                    AGENTS[0]: _act(policy_a, obs[AGENTS[0]], env.layout.n_joints, "policy_a"),
                    AGENTS[1]: _act(policy_b, obs[AGENTS[1]], env.layout.n_joints, "policy_b"),
                }
                obs, _, _, _, infos = env.step(actions)
                info = infos[AGENTS[0]]
                with viewer.lock():
                    if viewer.cam.type == mujoco.mjtCamera.mjCAMERA_FREE:
                        tracker.update(env.data.xpos[torso[0]], env.data.xpos[torso[1]], dt)
                viewer.sync()
                time.sleep(max(0.0, dt / realtime - (time.perf_counter() - tick)))
            if not viewer.is_running():
                break
            results.append(
                (
                    info.get("outcome", rules.OUTCOME_NAMES[rules.DRAW]),
                    info.get("reason", "timeout"),
                )
            )
    env.close()
    return results
