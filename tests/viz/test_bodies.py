"""Body pictures: right shape, not blank, different bodies differ, one camera for all."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.image import imread

from poem.genotype import ant_genotype
from poem.viz import bodies
from poem.viz.plots import save_figure

W, H = 160, 120


def test_save_png_needs_no_optional_extra(tmp_path, monkeypatch):
    # without the video extra (imageio) PNGs are still written (Pillow, a core dependency)
    import sys

    from PIL import Image

    monkeypatch.setitem(sys.modules, "imageio", None)
    monkeypatch.setitem(sys.modules, "imageio.v3", None)
    img = np.zeros((12, 20, 3), np.uint8)
    img[:, :10] = (200, 30, 10)
    path = bodies.save_png(img, tmp_path / "sub" / "x.png")
    with Image.open(path) as png:
        assert png.format == "PNG"
        np.testing.assert_array_equal(np.asarray(png.convert("RGB")), img)


def _bigger(g):
    """The ant with every size parameter at its upper bound (+10%)."""
    sizes = [n for n in g.parameter_names if n.endswith((".radius", ".length", ".scale"))]
    return g.replace(**{n: 1.1 * g.get(n) for n in sizes})


def _body_pixels(img: np.ndarray) -> int:
    """Pixels of the tan body colour (red clearly above blue), not the grey floor."""
    r, b = img[..., 0].astype(int), img[..., 2].astype(int)
    return int(np.sum(r - b > 60))


@pytest.mark.usefixtures("rendering")
def test_render_body_shape_and_content():
    img = bodies.render_body(ant_genotype(), W, H)
    assert img.shape == (H, W, 3) and img.dtype == np.uint8
    assert img.std() > 10  # not a constant picture
    assert _body_pixels(img) > 0.03 * W * H  # the body is in the frame


@pytest.mark.usefixtures("rendering")
def test_render_body_is_deterministic_and_bodies_differ():
    g = ant_genotype()
    a = bodies.render_body(g, W, H).astype(int)
    b = bodies.render_body(g, W, H).astype(int)
    assert np.abs(a - b).mean() < 0.5
    c = bodies.render_body(_bigger(g), W, H).astype(int)
    assert np.abs(a - c).mean() > 2.0


@pytest.mark.usefixtures("rendering")
def test_same_camera_so_a_bigger_body_looks_bigger():
    g = ant_genotype()
    small = _body_pixels(bodies.render_body(g, W, H))
    big = _body_pixels(bodies.render_body(_bigger(g), W, H))
    assert big > 1.1 * small
    # the camera is not fitted to the body: the body's full extent stays in the frame
    img = bodies.render_body(_bigger(g), W, H)
    border = np.concatenate([img[0], img[-1], img[:, 0], img[:, -1]])
    assert _body_pixels(border[None]) == 0


@pytest.mark.usefixtures("rendering")
def test_save_body_png(tmp_path):
    path = bodies.save_body_png(ant_genotype(), tmp_path / "ant.png", W, H)
    img = imread(path)
    assert img.shape[:2] == (H, W) and path.stat().st_size > 1000


@pytest.mark.usefixtures("rendering")
def test_body_grid(tmp_path):
    g = ant_genotype()
    gens = [g, _bigger(g), g, _bigger(g), g]
    fig = bodies.body_grid(
        gens, [f"body {i}" for i in range(5)], ncols=3, width=W, height=H, suptitle="initial bodies"
    )
    assert len(fig.axes) == 6
    shown = [ax for ax in fig.axes if ax.images]
    assert len(shown) == 5
    assert [ax.get_title() for ax in shown] == [f"body {i}" for i in range(5)]
    assert shown[0].images[0].get_array().shape == (H, W, 3)
    path = save_figure(fig, tmp_path / "grid.png")
    assert path.stat().st_size > 1000
    with pytest.raises(ValueError, match="2 titles for 5 genotypes"):
        bodies.body_grid(gens, ["a", "b"])
    with pytest.raises(ValueError, match="empty"):
        bodies.body_grid([])


@pytest.mark.usefixtures("rendering")
def test_compare_bodies_side_by_side(tmp_path):
    g = ant_genotype()
    fig = bodies.compare_bodies(g, _bigger(g), width=W, height=H)
    assert len(fig.axes) == 2 and all(ax.images for ax in fig.axes)
    assert fig.axes[0].get_title().startswith("original")
    assert "kg" in fig.axes[0].get_xlabel() and "%" in fig.axes[1].get_xlabel()
    assert "%" not in fig.axes[0].get_xlabel()
    # the centre of mass's height above the platform (paper: "a lower center of gravity")
    from poem.analysis.morphology import body_summary

    ref, big = body_summary(g), body_summary(_bigger(g))
    assert f"centre of mass {ref['centre_of_mass_height']:.3f} m" in fig.axes[0].get_xlabel()
    change = 100 * (big["centre_of_mass_height"] / ref["centre_of_mass_height"] - 1)
    assert (
        f"centre of mass {big['centre_of_mass_height']:.3f} m ({change:+.0f}%)"
        in fig.axes[1].get_xlabel()
    )
    assert save_figure(fig, tmp_path / "compare.png").stat().st_size > 1000
