"""Tests of labkit.plots: the styled figures (plain matplotlib Figures, not pyplot's), what each
standard figure draws, and the report and projector styles."""

from __future__ import annotations

import control as ct
import matplotlib as mpl
import numpy as np
import pytest
from matplotlib.figure import Figure

from labkit.identify import FrequencyResponseEstimate
from labkit.plots import (
    STYLE,
    UNSTABLE_COLOR,
    figure,
    frequency_response_figure,
    pole_map,
    response_figure,
    signal_axes,
    style_context,
)
from labkit.sim import Response

T = np.linspace(0.0, 1.0, 11)


def test_the_projector_style_is_larger_and_the_report_style_comes_back():
    from labkit.plots import figure, use_style

    try:
        use_style("projector")
        big = figure()[0].axes[0].xaxis.label.get_fontsize()
    finally:
        use_style("report")
    assert big > figure()[0].axes[0].xaxis.label.get_fontsize()
    with pytest.raises(ValueError, match="styles"):
        use_style("neon")


def test_a_figure_is_a_plain_figure_with_a_two_dimensional_grid_of_axes():
    fig, axes = figure()
    assert type(fig) is Figure and axes.shape == (1, 1)
    assert fig.get_layout_engine() is not None                  # constrained layout
    fig, axes = figure(2, 3, figsize=(6, 4), sharex=True)
    assert axes.shape == (2, 3) and tuple(fig.get_size_inches()) == (6, 4)
    assert STYLE.is_file()


def test_signal_axes_are_a_new_pair_or_the_pair_given():
    fig, ax_y, ax_u = signal_axes()
    assert len(fig.axes) == 2 and ax_y.get_shared_x_axes().joined(ax_y, ax_u)
    assert ax_y.get_position().height > ax_u.get_position().height   # the output panel: taller
    other, grid = figure(2, 1)
    assert signal_axes(tuple(grid[:, 0])) == (other, grid[0, 0], grid[1, 0])


def _response(label, stable=True, message=""):
    y = 1 - np.exp(-5 * T)
    if not stable:
        y[6:] = np.nan
    return Response(T, np.ones_like(T), y, 2 * np.exp(-5 * T), stable, message, label,
                    "speed ω (rad/s)", "voltage u (V)")


def test_a_response_figure_draws_each_response_and_says_which_diverged():
    fig = response_figure([_response("PI"), _response("P", False, "the output diverged")],
                          title="two loops")
    ax_y, ax_u = fig.axes
    assert [line.get_label() for line in ax_y.lines] == ["reference r", "PI", "P"]
    assert len(ax_u.lines) == 2 and ax_u.lines[1].get_color() == ax_y.lines[2].get_color()
    assert ax_y.get_ylabel() == "speed ω (rad/s)" and ax_u.get_xlabel() == "time t (s)"
    assert ax_y.get_title() == "two loops"
    (warning,) = ax_y.texts
    assert warning.get_text() == "UNSTABLE — P: the output diverged"
    assert mpl.colors.same_color(warning.get_color(), UNSTABLE_COLOR)
    quiet = response_figure([_response("")], show_reference=False)
    assert not quiet.axes[0].lines[0].get_label().startswith("reference")
    assert quiet.axes[0].get_legend() is None and not quiet.axes[0].texts


def test_a_pole_map_puts_each_pole_at_its_real_and_imaginary_part():
    fig, axes = figure()
    art = pole_map(axes[0, 0], np.array([-1 + 2j, -1 - 2j, -5.0]), label="closed loop")
    np.testing.assert_array_equal(art.get_offsets(), [[-1, 2], [-1, -2], [-5, 0]])
    assert art.get_label() == "closed loop"
    assert axes[0, 0].get_xlabel() == "real part (1/s)"


def test_a_frequency_response_figure_draws_only_the_trusted_points_over_the_models():
    w = np.logspace(0, 2, 8)
    g = ct.tf([10.0], [1.0, 10.0])
    est = FrequencyResponseEstimate(omega=w, response=g(1j * w),
                                    coherence=np.array([1, 1, 1, 1, 0.5, 0.5, 1, 1.0]),
                                    segment=2.0)
    fig = frequency_response_figure(est, {"model": g}, min_coherence=0.9, title="sweep")
    ax_m, ax_p, ax_c = fig.axes
    model_line, points = ax_m.lines
    np.testing.assert_allclose(model_line.get_ydata(), 20 * np.log10(np.abs(g(1j * w))))
    assert points.get_xdata().size == 6                       # γ² < 0.9 left out
    np.testing.assert_allclose(points.get_xdata(), w[est.trusted(0.9)] / (2 * np.pi))
    assert ax_c.lines[0].get_ydata().size == 8 and ax_c.get_ylim() == (0.0, 1.05)
    assert ax_m.get_title() == "sweep" and ax_p.get_ylabel() == "phase (°)"
    discrete = frequency_response_figure(est, {"sampled": ct.sample_system(g, 1e-3)})
    assert len(discrete.axes[0].lines) == 2


def test_a_style_block_leaves_the_style_it_found():
    before = figure()[0].axes[0].xaxis.label.get_fontsize()
    with style_context("projector"):
        assert figure()[0].axes[0].xaxis.label.get_fontsize() > before
    assert figure()[0].axes[0].xaxis.label.get_fontsize() == before
    with pytest.raises(ValueError, match=r"style_context: the styles are \['projector', "
                                         r"'report'\], got 'neon'"):
        with style_context("neon"):
            pass
