"""Still pictures of bodies (paper Fig. 2a/2d, Fig. 4, Fig. 7) with MuJoCo's offscreen renderer.

Every picture is taken with the **same fixed camera** (:class:`BodyCamera`; not fitted to the
body), so bodies drawn by these functions can be compared by size: a 10% wider body is 10% wider
in the picture. The body stands in its rest pose (the pose the genotype expresses, all hinges at
0) with its lowest point just above a floor; the floor is a checkerboard of 0.25 m squares as a
scale reference. The scene is built from the same parts as :func:`poem.sim.body.body_model`
(:func:`~poem.sim.body.new_spec`, :func:`~poem.sim.body.add_body`,
:func:`~poem.sim.body.standing_height`), plus the floor's texture and lights.

    img = render_body(ant_genotype(), 480, 360)            # (360, 480, 3) uint8
    fig = compare_bodies(ant_genotype(), evolved)          # side by side, with size changes
    fig = body_grid(initial_bodies, ncols=4)               # Fig. 4 / Fig. 7

Raises :class:`poem.sim.gl.RenderingUnavailable` (naming ``libegl1``) where no OpenGL backend
can be loaded.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from matplotlib.figure import Figure

from poem.analysis.morphology import body_summary
from poem.genotype import Genotype
from poem.sim.body import PhysicsConfig, add_body, new_spec, standing_height
from poem.sim.gl import make_renderer

DEFAULT_PHYSICS = PhysicsConfig()
"""The physical constants pictures are built with by default (``PhysicsConfig()``)."""

BODY_RGBA = (0.85, 0.6, 0.35, 1.0)
"""Default colour of a pictured body (the body-fixed ant's warm tan)."""


@dataclass(frozen=True)
class BodyCamera:
    """A fixed free camera looking at the world origin area (same for every body).

    The defaults frame the body-fixed ant (≈1.6 m across with its legs) with room for bodies
    10% larger; change them only for every picture of a comparison at once.
    """

    lookat: tuple[float, float, float] = (0.0, 0.0, 0.12)
    """Point the camera looks at, metres (world frame; the body's torso is above the origin)."""
    distance: float = 3.1
    """Distance from ``lookat``, metres."""
    azimuth: float = 120.0
    """Degrees around the vertical axis (MuJoCo's convention)."""
    elevation: float = -28.0
    """Degrees; negative looks down on the body."""

    def mjv_camera(self) -> mujoco.MjvCamera:
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = self.lookat
        cam.distance = self.distance
        cam.azimuth = self.azimuth
        cam.elevation = self.elevation
        return cam


TOP_VIEW = BodyCamera(lookat=(0.0, 0.0, 0.0), distance=3.2, azimuth=90.0, elevation=-89.9)
"""Straight down from above: shows leg directions and widths."""


def picture_model(
    genotype: Genotype,
    physics: PhysicsConfig = DEFAULT_PHYSICS,
    rgba: tuple[float, float, float, float] = BODY_RGBA,
) -> mujoco.MjModel:
    """The model pictured by :func:`render_body`: one body on a checkered floor, lit."""
    spec = new_spec(physics)
    spec.add_texture(
        name="sky",
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        width=64,
        height=64,
        rgb1=[0.92, 0.94, 0.97],
        rgb2=[0.65, 0.72, 0.82],
    )
    spec.add_texture(
        name="grid",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        width=64,
        height=64,
        rgb1=[0.72, 0.72, 0.7],
        rgb2=[0.6, 0.6, 0.58],
    )
    # a 2×2 checker repeated 4 times per 2 m of plane (MuJoCo maps a uniform texture per 2
    # units of a plane): squares of 0.25 m
    spec.add_material(
        name="grid",
        textures=["", "grid"],
        texrepeat=[4.0, 4.0],
        texuniform=True,
        reflectance=0.0,
        specular=0.1,
    )
    spec.worldbody.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[30, 30, 0.1], material="grid"
    )
    # a directional key light: its shadow map spans the whole scene (a spot light's cone edge
    # leaves shadow-acne speckles on the floor inside the picture)
    spec.worldbody.add_light(
        pos=[1.5, -1.5, 4.0],
        dir=[-0.35, 0.35, -1.0],
        castshadow=True,
        type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
        diffuse=[0.55, 0.55, 0.55],
        specular=[0.2, 0.2, 0.2],
    )
    spec.worldbody.add_light(
        pos=[-2.0, 2.0, 3.0],
        dir=[0.5, -0.5, -1.0],
        castshadow=False,
        diffuse=[0.2, 0.2, 0.2],
        specular=[0.0, 0.0, 0.0],
    )
    add_body(
        spec,
        genotype,
        physics=physics,
        pos=(0.0, 0.0, standing_height(genotype, physics.mirror)),
        rgba=rgba,
    )
    spec.visual.headlight.ambient = [0.3, 0.3, 0.3]
    spec.visual.headlight.diffuse = [0.2, 0.2, 0.2]
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]
    return spec.compile()


def render_body(
    genotype: Genotype,
    width: int = 480,
    height: int = 360,
    *,
    camera: BodyCamera = BodyCamera(),
    physics: PhysicsConfig = DEFAULT_PHYSICS,
    rgba: tuple[float, float, float, float] = BODY_RGBA,
) -> np.ndarray:
    """A picture (height, width, 3) uint8 of ``genotype`` standing on the floor, rest pose."""
    model = picture_model(genotype, physics, rgba)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    renderer = make_renderer(model, width, height)
    try:
        renderer.update_scene(data, camera=camera.mjv_camera())
        return renderer.render().copy()
    finally:
        renderer.close()


def save_png(image: np.ndarray, path: str | Path) -> Path:
    """Write an (H, W, 3) uint8 image as PNG (with Pillow, no optional extra); returns the path."""
    from PIL import Image

    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.ascontiguousarray(image, dtype=np.uint8)).save(p, format="PNG")
    return p


def save_body_png(
    genotype: Genotype, path: str | Path, width: int = 480, height: int = 360, **kwargs
) -> Path:
    """:func:`render_body` written to ``path`` as PNG (kwargs go to :func:`render_body`)."""
    return save_png(render_body(genotype, width, height, **kwargs), path)


def _size_caption(
    genotype: Genotype, physics: PhysicsConfig, reference: dict[str, float] | None
) -> str:
    s = body_summary(genotype, physics)
    parts = []
    for key, label, unit, fmt in (
        ("mass", "mass", "kg", ".2f"),
        ("width", "width", "m", ".2f"),
        ("height", "height", "m", ".2f"),
        ("centre_of_mass_height", "centre of mass", "m", ".3f"),
    ):
        text = f"{label} {s[key]:{fmt}} {unit}"
        if reference is not None and reference[key] > 0:
            text += f" ({100 * (s[key] / reference[key] - 1):+.0f}%)"
        parts.append(text)
    return "\n".join(parts)


def body_grid(
    genotypes: Sequence[Genotype],
    titles: Sequence[str] | None = None,
    ncols: int = 4,
    *,
    width: int = 320,
    height: int = 240,
    camera: BodyCamera = BodyCamera(),
    physics: PhysicsConfig = DEFAULT_PHYSICS,
    suptitle: str | None = None,
) -> Figure:
    """A grid of body pictures, all from the same camera (paper Fig. 4 and Fig. 7)."""
    if len(genotypes) == 0:
        raise ValueError("body_grid: genotypes is empty; expected at least one genotype")
    if titles is not None and len(titles) != len(genotypes):
        raise ValueError(
            f"body_grid: got {len(titles)} titles for {len(genotypes)} genotypes; expected one each"
        )
    if ncols < 1:
        raise ValueError(f"body_grid: ncols must be >= 1, got {ncols!r}")
    ncols = min(ncols, len(genotypes))
    nrows = -(-len(genotypes) // ncols)
    panel_w = 3.2
    panel_h = panel_w * height / width + (0.35 if titles is not None else 0.1)
    fig = Figure(
        figsize=(panel_w * ncols, panel_h * nrows + (0.5 if suptitle else 0.0)),
        layout="constrained",
    )
    axes = fig.subplots(nrows, ncols, squeeze=False)
    for i, ax in enumerate(axes.flat):
        ax.set_axis_off()
        if i >= len(genotypes):
            continue
        ax.imshow(render_body(genotypes[i], width, height, camera=camera, physics=physics))
        if titles is not None:
            ax.set_title(titles[i], fontsize=11)
    if suptitle:
        fig.suptitle(suptitle, fontsize=14)
    return fig


def compare_bodies(
    original: Genotype,
    evolved: Genotype,
    titles: tuple[str, str] = ("original (body-fixed)", "evolved"),
    *,
    width: int = 480,
    height: int = 360,
    camera: BodyCamera = BodyCamera(),
    physics: PhysicsConfig = DEFAULT_PHYSICS,
    sizes: bool = True,
) -> Figure:
    """Two bodies side by side from the same camera (paper Fig. 2a vs 2d).

    With ``sizes`` each picture is captioned with mass (kg), width, height and the height of the
    centre of mass above the platform (m) of its rest pose
    (:func:`poem.analysis.morphology.body_summary`), the evolved one also with its change
    relative to the original, in percent — the numbers the paper quotes for its evolved ant
    ("15% wider, 6% higher, 25% heavier … a lower center of gravity").
    """
    fig = Figure(
        figsize=(10, 10 / 2 * height / width + (1.25 if sizes else 0.4)), layout="constrained"
    )
    axes = fig.subplots(1, 2)
    ref = body_summary(original, physics) if sizes else None
    for ax, g, title, is_evolved in zip(
        axes, (original, evolved), titles, (False, True), strict=True
    ):
        ax.imshow(render_body(g, width, height, camera=camera, physics=physics))
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(title, fontsize=13)
        if sizes:
            ax.set_xlabel(_size_caption(g, physics, ref if is_evolved else None), fontsize=11)
    return fig
