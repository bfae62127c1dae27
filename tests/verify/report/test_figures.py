"""Tests of dsclab.verify.report.figures: Fig. 2 / Fig. 3 layout, overlays and saved PNGs."""

import io

import numpy as np
import pytest
from dsclab.verify.report.figures import DPI, fig2, fig3, save_figures
from dsclab.verify.studies.paper_data import paper_curves
from dsclab.verify.sim.trace import Trace
from matplotlib.figure import Figure

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _trace(*, t_end: float = 60.0, n: int = 241, scenario: str = "synthetic",
           scale: float = 1.0) -> Trace:
    """A smooth made-up run with every plotted signal filled."""
    tr = Trace.empty(n)
    tr.t[:] = np.linspace(0.0, t_end, n)
    s = np.sin(tr.t / 7.0) * scale
    tr.x1[0] = 1.5 + tr.t / 3.0
    tr.x1[1] = 2.0 + s
    tr.x1[2] = 0.0
    tr.ref[:] = 0.0
    tr.ref[0], tr.ref[1] = tr.x1[0] + 0.1, 2.0
    tr.S1[:] = 0.1 * s
    tr.u[0], tr.u[1] = 5 * s, 5 * np.cos(tr.t / 7.0)
    tr.ahat[:] = [[10.0], [3.0], [0.03], [6.7e-5]]
    tr.meta.update(scenario=scenario, integrator="rk4", dt=0.25, noise=False)
    return tr


@pytest.fixture(scope="module")
def figures():
    """Figures of a made-up run with the paper's curves overlaid on request."""
    tr = _trace()
    return fig2(tr, paper=paper_curves()), fig3(tr, paper=paper_curves())


def _labels(ax):
    return [ln.get_label() for ln in ax.get_lines()]


def _line(ax, label):
    (line,) = [ln for ln in ax.get_lines() if ln.get_label() == label]
    return line


@pytest.mark.parametrize("k, titles", [
    (0, ["(a) trajectory", "(b) tracking error S11", "(c) tracking error S12",
         "(d) tracking error S̄13"]),
    (1, ["(a) control inputs", "(b) estimates â1, â2", "(c) estimate â3", "(d) estimate â4"]),
])
def test_four_panels_with_paper_titles(figures, k, titles):
    fig = figures[k]
    assert isinstance(fig, Figure) and len(fig.axes) == 4
    assert [ax.get_title(loc="left") for ax in fig.axes] == titles


@pytest.mark.parametrize("k, panels", [(0, [1, 2, 3]), (1, [0, 1, 2, 3])])
def test_time_axes_span_0_to_60_s(figures, k, panels):
    for i in panels:
        ax = figures[k].axes[i]
        assert tuple(ax.get_xlim()) == (0.0, 60.0)
        assert "(s)" in ax.get_xlabel()


def test_time_axis_extends_for_a_longer_run():
    ax = fig2(_trace(t_end=80.0)).axes[1]
    assert tuple(ax.get_xlim()) == (0.0, 80.0)


def test_trajectory_panel(figures):
    ax = figures[0].axes[0]
    assert ax.get_xlabel() == "x (m)" and ax.get_ylabel() == "y (m)"
    path = _line(ax, "paper, digitized")
    assert path.get_linestyle() == "None" and path.get_marker() == "o"
    np.testing.assert_array_equal(path.get_xydata().T, paper_curves().path)
    assert _line(ax, "reference path").get_linestyle() == "-."
    assert _line(ax, "robot (simulated)").get_linestyle() == "-"


@pytest.mark.parametrize("i, column", [(1, "S11_dsc"), (2, "S12_dsc"), (3, "S13_dsc")])
def test_error_panels_overlay_the_digitized_dsc_curve(figures, i, column):
    ax = figures[0].axes[i]
    marks = _line(ax, "paper, digitized (DSC)")
    t, y = paper_curves().series(column)
    np.testing.assert_array_equal(marks.get_xdata(), t)
    np.testing.assert_array_equal(marks.get_ydata(), y)
    assert _line(ax, "DSC (simulated)").get_linestyle() == "-"
    assert ax.get_legend() is not None


def test_backstepping_markers_only_where_digitized(figures):
    labels = [_labels(ax) for ax in figures[0].axes]
    assert "paper, digitized (backstepping)" in labels[1]
    assert not any("backstepping" in lb for panel in labels[2:] for lb in panel)
    t, _ = paper_curves().series("S11_bs")
    np.testing.assert_array_equal(_line(figures[0].axes[1],
                                        "paper, digitized (backstepping)").get_xdata(), t)


def test_fig3_two_curve_panels(figures):
    a, b = figures[1].axes[:2]
    assert _line(a, "u1 (simulated)").get_linestyle() == "-"
    assert _line(a, "u2 (simulated)").get_linestyle() == "-."
    assert {"paper, digitized (u1)", "paper, digitized (u2)"} <= set(_labels(a))
    assert {"paper, digitized (â1)", "paper, digitized (â2)"} <= set(_labels(b))
    assert "(V)" in a.get_ylabel()
    # u2 is blank where it merges with u1: the markers skip those times
    assert _line(a, "paper, digitized (u2)").get_xdata().size == 68


def test_voltage_axis_is_the_papers_and_names_off_scale_values():
    tr = _trace()
    ax = fig3(tr).axes[0]
    assert tuple(ax.get_ylim()) == (-15.0, 15.0) and not ax.texts
    tr.u[1, 0] = 26.3
    ax = fig3(tr).axes[0]
    assert tuple(ax.get_ylim()) == (-15.0, 15.0)
    assert [t.get_text() for t in ax.texts] == ["off scale: u2 = 26.3 V at t = 0 s"]


def test_a4hat_axis_in_scientific_notation(figures):
    fig = figures[1]
    fig.savefig(io.BytesIO(), format="png")          # draw, so the offset text exists
    assert "10^{−5}" in fig.axes[3].yaxis.get_offset_text().get_text()
    marks = _line(fig.axes[3], "paper, digitized (â4)")
    assert np.nanmax(marks.get_ydata()) < 1e-4        # absolute units, not "x 1e-5"


def test_suptitle_names_scenario_and_integrator(figures):
    for fig in figures:
        title = fig.get_suptitle()
        assert "synthetic" in title and "rk4" in title and "dt = 0.25 s" in title


def test_other_trace_is_a_thin_dashed_line():
    tr, other = _trace(), _trace(scale=0.5)
    f2, f3 = (f(tr, other=other, other_label="noise-free") for f in (fig2, fig3))
    for ax in f2.axes:
        line = _line(ax, "noise-free")
        assert line.get_linestyle() == "--" and line.get_linewidth() < 1.0
        # above the (thicker) DSC line, so it stays visible where they overlap
        dsc = ax.get_lines()[0 if ax is not f2.axes[0] else 1]
        assert line.get_zorder() > dsc.get_zorder() and line.get_linewidth() < dsc.get_linewidth()
    np.testing.assert_array_equal(_line(f2.axes[0], "noise-free").get_xdata(), other.x1[0])
    # u2 is the same in both made-up runs: its label says so
    assert {"noise-free (u1)", "noise-free (u2, coincides with the simulated u2)"} <= set(
        _labels(f3.axes[0]))
    assert "noise-free (coincides with the simulated â4)" in _labels(f3.axes[3])


def test_no_other_lines_without_other(figures):
    for fig in figures:
        for ax in fig.axes:
            assert not any(lb.startswith("other") for lb in _labels(ax))


def test_options_are_keyword_only():
    with pytest.raises(TypeError):
        fig2(_trace(), paper_curves())
    with pytest.raises(TypeError):
        fig2(_trace(), paper="yes")
    with pytest.raises(TypeError):
        fig3(_trace(), colour="red")


@pytest.mark.parametrize("make", [fig2, fig3])
def test_path_option_saves_a_png(tmp_path, make):
    out = tmp_path / "f.png"
    make(_trace(), path=out)
    assert out.read_bytes()[:8] == PNG_MAGIC


def test_save_figures_writes_both_pngs(tmp_path):
    out = save_figures(_trace(), tmp_path / "new" / "dir")
    assert set(out) == {"fig2", "fig3"}
    for name, path in out.items():
        assert path.name == f"{name}.png" and path.parent == tmp_path / "new" / "dir"
        data = path.read_bytes()
        assert data[:8] == PNG_MAGIC and len(data) > 20_000
        # PNG IHDR: width, height in pixels = figure inches * DPI
        width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
        assert (width, height) == (round(12 * DPI), round(8.2 * DPI))
