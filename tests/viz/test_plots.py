"""Each plot on small synthetic data: artists drawn, labels present, PNG written."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.collections import PolyCollection, QuadMesh
from matplotlib.figure import Figure
from matplotlib.image import imread
from matplotlib.patches import Rectangle

from poem.genotype import ANT_PARAMETER_NAMES
from poem.viz import plots

NAMES = list(ANT_PARAMETER_NAMES)


def _check_png(fig: Figure, tmp_path, name: str) -> None:
    path = plots.save_figure(fig, tmp_path / name)
    assert path.suffix == ".png" and path.stat().st_size > 1000
    img = imread(path)
    assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100
    assert img.std() > 0.01  # not a blank canvas


def _labelled(ax) -> None:
    assert ax.get_title() and ax.get_xlabel() and ax.get_ylabel()


def _elo_data():
    rng = np.random.default_rng(0)
    frames, subpop = {}, {}
    for i in range(5):
        t = np.sort(rng.uniform(0, 1e6, 30))
        frames[f"a{i}"] = (t, 1200 + np.cumsum(rng.normal(0, 10, 30)))
        subpop[f"a{i}"] = "body_fixed" if i < 3 else "body_improving"
    return frames, subpop


def test_plot_elo_draws_every_agent_and_the_means(tmp_path):
    frames, subpop = _elo_data()
    fig = plots.plot_elo(frames, subpop)
    ax = fig.axes[0]
    assert len(ax.lines) == 5 + 2  # one per agent, one mean per sub-population
    assert sorted(ln.get_linewidth() for ln in ax.lines)[-2:] == [2.8, 2.8]
    _labelled(ax)
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "body-fixed mean" in legend and "body-improving mean" in legend
    assert any("n=3" in t for t in legend)
    colours = {ln.get_color() for ln in ax.lines}
    assert colours == set(plots.SUBPOP_COLOURS.values())
    _check_png(fig, tmp_path, "elo.png")


def test_plot_elo_mean_on_a_common_grid_and_without_means():
    frames = {
        "x": (np.array([0.0, 10.0]), np.array([1000.0, 1000.0])),
        "y": (np.array([0.0, 5.0, 10.0]), np.array([1200.0, 1200.0, 1200.0])),
    }
    fig = plots.plot_elo(frames, {"x": "body_fixed", "y": "body_fixed"})
    mean = fig.axes[0].lines[-1]
    np.testing.assert_allclose(mean.get_ydata(), 1100.0)
    fig = plots.plot_elo(frames, {"x": "body_fixed", "y": "body_fixed"}, mean=False)
    assert len(fig.axes[0].lines) == 2


def test_plot_elo_on_a_given_axes_and_bad_input():
    frames, subpop = _elo_data()
    fig = Figure()
    ax = fig.add_subplot()
    assert plots.plot_elo(frames, subpop, ax=ax) is fig
    with pytest.raises(ValueError, match="'a0' has no entry in subpop"):
        plots.plot_elo(frames, {})
    with pytest.raises(ValueError, match="expected one of"):
        plots.plot_elo(frames, {k: "fixed" for k in frames})
    with pytest.raises(ValueError, match="empty"):
        plots.plot_elo({}, {})


def test_plot_elo_histogram_bars_per_subpopulation(tmp_path):
    frames, subpop = _elo_data()
    final = {k: float(v[1][-1]) for k, v in frames.items()}
    fig = plots.plot_elo_histogram(final, subpop, bins=10)
    ax = fig.axes[0]
    bars = [p for p in ax.patches if isinstance(p, Rectangle)]
    assert len(bars) == 2 * 10
    assert sum(b.get_height() for b in bars) == len(final)
    assert len(ax.lines) == 2  # the best agent of each sub-population
    _labelled(ax)
    assert ax.get_legend() is not None
    _check_png(fig, tmp_path, "hist.png")


def _body_parameter_data(t=8, n=4, p=25):
    rng = np.random.default_rng(1)
    x = rng.uniform(-0.1, 0.1, (t, n, p))
    x[:, :, 8] = 0.0  # a parameter whose body-fixed value is 0
    x[0, 0, :] = np.nan  # an agent without a body at one snapshot
    return np.linspace(0, 2e6, t), x


def test_plot_body_parameters_small_multiples(tmp_path):
    frames, rel = _body_parameter_data()
    fig = plots.plot_body_parameters(frames, rel, NAMES)
    panels = [ax for ax in fig.axes if ax.axison]
    assert len(panels) == 25
    assert [ax.get_title() for ax in panels] == NAMES
    for ax in panels:
        assert any(isinstance(c, PolyCollection) for c in ax.collections)  # the band
        assert len(ax.lines) == 1 + 1 + 2  # mean, zero, two bounds
    # the mean line is in percent
    with np.errstate(all="ignore"):
        expected = 100 * np.nanmean(rel[:, :, 3], axis=1)
    np.testing.assert_allclose(panels[3].lines[0].get_ydata(), expected)
    assert fig.get_suptitle() and any(ax.get_xlabel() for ax in panels)
    _check_png(fig, tmp_path, "params.png")


def test_plot_body_parameters_heatmap(tmp_path):
    frames, rel = _body_parameter_data()
    fig = plots.plot_body_parameters(frames, rel, NAMES, kind="heatmap")
    ax = fig.axes[0]
    mesh = next(c for c in ax.collections if isinstance(c, QuadMesh))
    assert mesh.get_array().shape == (25, 8)
    assert [t.get_text() for t in ax.get_yticklabels()] == NAMES
    assert ax.get_title() and ax.get_xlabel()
    _check_png(fig, tmp_path, "heatmap.png")


def test_plot_body_parameters_rejects_bad_shapes():
    frames, rel = _body_parameter_data()
    with pytest.raises(ValueError, match="rel_change has shape"):
        plots.plot_body_parameters(frames[:-1], rel, NAMES)
    with pytest.raises(ValueError, match="24 names for 25 parameters"):
        plots.plot_body_parameters(frames, rel, NAMES[:-1])
    with pytest.raises(ValueError, match="kind"):
        plots.plot_body_parameters(frames, rel, NAMES, kind="violin")


def test_plot_hparams_medians_per_subpopulation(tmp_path):
    t = np.linspace(0, 1e6, 6)
    rng = np.random.default_rng(0)
    subpop = ["body_fixed"] * 3 + ["body_improving"] * 3
    values = {
        "actor_lr": 3e-4 * np.exp(rng.normal(0, 0.3, (6, 6))),
        "discount": 1 - 0.01 * np.exp(rng.normal(0, 0.3, (6, 6))),
    }
    values["discount"][0, 0] = np.nan  # an agent without a value at one snapshot
    fig = plots.plot_hparams(t, values, subpop)
    panels = [ax for ax in fig.axes if ax.axison]
    assert [ax.get_title() for ax in panels] == ["actor_lr", "discount"]
    assert panels[0].get_yscale() == "log" and panels[1].get_yscale() == "linear"
    for ax in panels:
        assert len(ax.lines) == 2  # one median per sub-population
        assert sum(isinstance(c, PolyCollection) for c in ax.collections) == 2  # the bands
    np.testing.assert_allclose(
        panels[1].lines[0].get_ydata(), np.nanmedian(values["discount"][:, :3], axis=1)
    )
    np.testing.assert_allclose(
        panels[0].lines[1].get_ydata(), np.median(values["actor_lr"][:, 3:], axis=1)
    )
    assert panels[0].lines[0].get_color() == plots.SUBPOP_COLOURS["body_fixed"]
    _check_png(fig, tmp_path, "hparams.png")
    with pytest.raises(ValueError, match=r"values\['actor_lr'\] has shape"):
        plots.plot_hparams(t[:-1], values, subpop)
    with pytest.raises(ValueError, match="unknown sub-population"):
        plots.plot_hparams(t, values, ["x"] * 6)


def test_plot_scripted_one_panel_per_opponent_with_the_given_curves(tmp_path):
    t = np.array([1e4, 2e4, 3e4])
    curves = {
        "standing": {"win": (t, [0.0, 0.2, 0.5]), "draw": (t, [1.0, 0.7, 0.4])},
        "charger": {"best_win": (t, [0.1, 0.3, 0.6]), "training": (t[:2], [0.0, 0.1])},
    }
    fig = plots.plot_scripted(curves, threshold=0.9)
    standing, charger = fig.axes
    assert [standing.get_title(), charger.get_title()] == ["vs standing", "vs charger"]
    np.testing.assert_allclose(standing.lines[0].get_ydata(), [0.0, 0.2, 0.5])
    assert standing.lines[1].get_linestyle() == ":"  # the draw share
    assert standing.lines[2].get_ydata()[0] == 0.9  # the threshold, on the standing panel only
    assert len(charger.lines) == 2
    np.testing.assert_allclose(charger.lines[1].get_xdata(), t[:2])
    _check_png(fig, tmp_path, "scripted.png")
    with pytest.raises(ValueError, match=r"curves\['standing'\] has keys \['loss'\]"):
        plots.plot_scripted({"standing": {"loss": (t, t)}})
    with pytest.raises(ValueError, match="standing/win shares has shape"):
        plots.plot_scripted({"standing": {"win": (t, [0.1, 0.2])}})
    with pytest.raises(ValueError, match="curves is empty"):
        plots.plot_scripted({})


def test_plot_body_change_one_bar_per_parameter(tmp_path):
    rel = np.linspace(-0.1, 0.1, 25)
    fig = plots.plot_body_change(rel, NAMES)
    ax = fig.axes[0]
    bars = [p for p in ax.patches if isinstance(p, Rectangle)]
    assert len(bars) == 25
    np.testing.assert_allclose([b.get_width() for b in bars], 100 * rel)
    assert ax.get_yticklabels()[0].get_text() == NAMES[0]
    assert ax.get_title() and ax.get_xlabel()
    fig = plots.plot_body_change(rel, NAMES, sort=True)
    widths = [b.get_width() for b in fig.axes[0].patches]
    assert widths == sorted(widths, reverse=True)
    _check_png(fig, tmp_path, "change.png")


def test_plot_shapley_sorted_descending_with_error_bars(tmp_path):
    rng = np.random.default_rng(2)
    values = rng.normal(0, 0.02, 25)
    stderr = np.full(25, 0.004)
    fig = plots.plot_shapley(values, stderr, NAMES)
    ax = fig.axes[0]
    bars = [p for p in ax.patches if isinstance(p, Rectangle)]
    assert len(bars) == 25
    widths = np.array([b.get_width() for b in bars])
    np.testing.assert_allclose(widths, np.sort(values)[::-1])
    labels = [t.get_text() for t in ax.get_yticklabels()]
    assert labels[0] == NAMES[int(np.argmax(values))]
    # error bars of ±1.96·stderr: one LineCollection with 25 segments
    segments = ax.collections[0].get_segments()
    assert len(segments) == 25
    np.testing.assert_allclose([abs(s[1][0] - s[0][0]) for s in segments], 2 * 1.96 * 0.004)
    assert ax.get_title() and "Shapley" in ax.get_xlabel()
    _check_png(fig, tmp_path, "shapley.png")
    assert len(plots.plot_shapley(values, None, NAMES).axes[0].collections) == 0


def test_plot_ablation_curves_with_intervals(tmp_path):
    k = np.arange(26)
    w = np.linspace(0.4, 0.7, 26)
    curves = {
        "Shapley, descending": (k, w, w - 0.03, w + 0.03),
        "Shapley, ascending": (k, w[::-1], w[::-1] - 0.03, w[::-1] + 0.03),
        "|change|, descending": (k, w * 0.9, w * 0.9 - 0.03, w * 0.9 + 0.03),
    }
    fig = plots.plot_ablation(curves, reference=0.5)
    ax = fig.axes[0]
    assert len(ax.lines) == 3 + 1
    assert sum(isinstance(c, PolyCollection) for c in ax.collections) == 3
    assert [t.get_text() for t in ax.get_legend().get_texts()][:3] == list(curves)
    assert ax.get_ylim() == (0.0, 1.0)
    _labelled(ax)
    _check_png(fig, tmp_path, "ablation.png")
    with pytest.raises(ValueError, match="expected \\(n_changes, win_rate, lo, hi\\)"):
        plots.plot_ablation({"bad": (k, w)})


def test_plot_win_rates_stacked_bars(tmp_path):
    fig = plots.plot_win_rates(
        {"improving vs fixed": (60, 10, 30), "evolved vs original": (0.5, 0.2, 0.3)},
        {"improving vs fixed": (0.5, 0.69)},
    )
    ax = fig.axes[0]
    bars = [p for p in ax.patches if isinstance(p, Rectangle)]
    assert len(bars) == 2 * 3
    np.testing.assert_allclose(bars[0].get_width(), 0.6)  # counts are normalised per row
    assert ax.get_title() and ax.get_xlabel()
    _check_png(fig, tmp_path, "win_rates.png")
    with pytest.raises(ValueError, match="wins, draws, losses"):
        plots.plot_win_rates({"x": (1, 2)})


def test_save_figure_adds_png_suffix(tmp_path):
    frames, subpop = _elo_data()
    path = plots.save_figure(plots.plot_elo(frames, subpop), tmp_path / "sub" / "elo")
    assert path == tmp_path / "sub" / "elo.png" and path.exists()


def _ticks_in_view(ax) -> np.ndarray:
    lo, hi = ax.get_xlim()
    t = np.asarray(ax.get_xticks())
    return t[(t >= lo - 1e-9) & (t <= hi + 1e-9)]


@pytest.mark.parametrize("x0", [0.0, 1500.0])
def test_one_logged_snapshot_draws_markers_on_a_sensible_axis(x0):
    # a run with one snapshot: lines through one point are invisible, and matplotlib's default
    # range around a single x (±0.05 at 0) reads "-40m..20m" with the engineering formatter
    frames = {"x": (np.array([x0]), np.array([1200.0])), "y": (np.array([x0]), np.array([1210.0]))}
    ax = plots.plot_elo(frames, {"x": "body_fixed", "y": "body_improving"}).axes[0]
    assert all(ln.get_marker() == "o" for ln in ax.lines)  # agents and both means
    lo, hi = ax.get_xlim()
    assert lo < x0 < hi and hi - lo >= 2.0
    ticks = _ticks_in_view(ax)
    assert ticks.size >= 2 and np.all(ticks == np.round(ticks))  # whole steps, no "m" ticks
    rel = np.random.default_rng(0).uniform(-0.1, 0.1, (1, 3, 25))
    fig = plots.plot_body_parameters(np.array([x0]), rel, NAMES)
    panel = fig.axes[0]
    assert panel.lines[0].get_marker() == "o"  # the mean
    band = next(c for c in panel.collections if isinstance(c, PolyCollection))
    xy = band.get_paths()[0].vertices
    assert np.ptp(xy[:, 0]) > 0 and np.ptp(xy[:, 1]) > 0  # the band is a visible box
    lo, hi = panel.get_xlim()
    assert lo < x0 < hi and hi - lo >= 2.0
    heat = plots.plot_body_parameters(np.array([x0]), rel, NAMES, kind="heatmap").axes[0]
    lo, hi = heat.get_xlim()
    assert lo < x0 < hi and np.all(_ticks_in_view(heat) == np.round(_ticks_in_view(heat)))


def test_training_time_axes_say_steps_per_agent():
    frames, subpop = _elo_data()
    assert "per agent" in plots.plot_elo(frames, subpop).axes[0].get_xlabel()
    label = plots.steps_label(16)
    assert "per agent" in label and "16 agents" in label
    t, rel = _body_parameter_data()
    fig = plots.plot_body_parameters(t, rel, NAMES, xlabel=label)
    assert label in [ax.get_xlabel() for ax in fig.axes]


def test_plot_shapley_draws_the_given_intervals_and_greys_unchanged_parameters():
    values = np.array([0.05, -0.02, 0.0, 0.01])
    stderr = np.array([0.01, 0.01, 0.0, 0.01])
    names = ["p0", "p1", "p2", "p3"]
    # Student-t intervals, wider than ±1.96·stderr and asymmetric about nothing in particular
    lo = np.array([0.01, -0.07, 0.0, np.nan])  # p3: no interval, falls back to ±1.96·stderr
    hi = np.array([0.10, 0.03, 0.0, np.nan])
    fig = plots.plot_shapley(
        values,
        stderr,
        names,
        ci_low=lo,
        ci_high=hi,
        unchanged=np.array([False, False, True, False]),
    )
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_yticklabels()]
    assert labels == ["p0", "p3", "p1", "p2 (unchanged)"]  # unchanged below the changed ones
    assert ax.get_yticklabels()[-1].get_color() != ax.get_yticklabels()[0].get_color()
    bars = [p for p in ax.patches if isinstance(p, Rectangle)]
    assert len(bars) == 4
    assert bars[-1].get_facecolor() != bars[0].get_facecolor()  # greyed out
    segments = ax.collections[0].get_segments()
    assert len(segments) == 3  # no error bar on the unchanged parameter
    spans = sorted((round(float(s[0][0]), 6), round(float(s[1][0]), 6)) for s in segments)
    assert spans == sorted(
        [(0.01, 0.10), (-0.07, 0.03), (round(0.01 - 1.96 * 0.01, 6), round(0.01 + 1.96 * 0.01, 6))]
    )
    assert "95% intervals" in ax.get_xlabel() and "unchanged" in ax.get_xlabel()
    with pytest.raises(ValueError, match="both ci_low and ci_high"):
        plots.plot_shapley(values, stderr, names, ci_low=lo)


def test_plot_ablation_says_how_draws_count():
    k = np.arange(3.0)
    w = np.array([0.5, 0.6, 0.7])
    ax = plots.plot_ablation({"c": (k, w, w - 0.1, w + 0.1)}, draw_value=0.5).axes[0]
    assert "draws count ½" in ax.get_ylabel()
    ax = plots.plot_ablation({"c": (k, w, w - 0.1, w + 0.1)}).axes[0]
    assert "draws" not in ax.get_ylabel()
