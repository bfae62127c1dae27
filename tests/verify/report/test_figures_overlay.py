"""Fig. 2 / Fig. 3: the paper overlay only where it belongs, equal-aspect paths, visible curves."""

import numpy as np
import pytest
from dsclab.design.scenario import Scenario
from dsclab.design.schedule import Schedule
from dsclab.verify.report import figures as figmod
from dsclab.verify.report.figures import (
    COINCIDE_RTOL,
    COINCIDES_NOTE,
    coincides,
    fig2,
    fig3,
    save_figures,
)
from dsclab.verify.studies.paper_data import paper_curves
from dsclab.verify.sim.trace import Trace

CIRCLE = [{"t_start": 0.0, "t_end": 60.0, "v_offset": 0.5, "omega_offset": 0.1}]


def _circle(name: str = "circle") -> Scenario:
    """The paper's robot and start on a circle of radius 5 m (v_r = 0.5 m/s, ω_r = 0.1 rad/s)."""
    return Scenario.paper().replace(name=name, reference=Schedule.from_list(CIRCLE))


def _trace_of(scenario: Scenario, *, n: int = 601, error: float = 0.0) -> Trace:
    """A made-up run of ``scenario``: its initial state and reference, the robot ``error`` off.

    The reference pose integrates v_r, ω_r of the scenario's schedule (Euler), as the
    simulation's reference robot would.
    """
    tr = Trace.empty(n)
    tr.t[:] = np.linspace(0.0, scenario.simulation.duration, n)
    ini = scenario.initial
    vw = np.array([scenario.reference.evaluate(float(t))[:2] for t in tr.t]).T
    dt = np.diff(tr.t, prepend=0.0)
    th = ini.reference[2] + np.cumsum(vw[1] * dt) - vw[1, 0] * dt[0]
    tr.ref[0] = ini.reference[0] + np.cumsum(vw[0] * np.cos(th) * dt)
    tr.ref[1] = ini.reference[1] + np.cumsum(vw[0] * np.sin(th) * dt)
    tr.ref[2], tr.ref[3:5], tr.ref[5] = th, vw, 0.0
    tr.x1[0], tr.x1[1], tr.x1[2] = tr.ref[0] + error, tr.ref[1], th
    tr.x1[:, 0] = ini.robot
    tr.ref[:3, 0] = ini.reference
    tr.x2[:] = 0.0
    tr.x3[:] = 0.0
    tr.ahat[:] = np.array(ini.ahat)[:, None]
    tr.S1[:] = 0.1 * np.sin(tr.t / 5.0)
    tr.u[:] = 5.0
    tr.meta.update(scenario=scenario.name, integrator="rk4", dt=0.1, noise=False)
    return tr


def _paper_lines(fig):
    return [ln.get_label() for ax in fig.axes for ln in ax.get_lines()
            if ln.get_label().startswith("paper")]


@pytest.fixture(scope="module")
def circle_figures():
    s = _circle()
    tr = _trace_of(s)
    return fig2(tr, scenario=s), fig3(tr, scenario=s)


@pytest.fixture(scope="module")
def paper_figures():
    s = Scenario.paper()
    tr = _trace_of(s)
    return fig2(tr, scenario=s), fig3(tr, scenario=s)


def test_circle_scenario_gets_no_digitized_curve(circle_figures):
    for fig in circle_figures:
        assert _paper_lines(fig) == []
        assert "no paper curves" in fig.get_suptitle()


def test_paper_scenario_gets_the_digitized_curves(paper_figures):
    assert "paper, digitized" in [ln.get_label() for ln in paper_figures[0].axes[0].get_lines()]
    for fig in paper_figures:
        for ax in fig.axes:
            assert any(lb.startswith("paper, digitized") for lb in
                       (ln.get_label() for ln in ax.get_lines())), ax.get_title(loc="left")
        assert "no paper curves" not in fig.get_suptitle()


def test_the_name_does_not_decide():
    """A circle named "paper" is not compared; the paper's schedule under another name is."""
    fake = _circle(name="paper")
    assert _paper_lines(fig2(_trace_of(fake), scenario=fake)) == []
    renamed = Scenario.paper().replace(name="my run").with_noise(False)
    assert _paper_lines(fig2(_trace_of(renamed), scenario=renamed))


def test_without_a_scenario_the_trace_decides():
    assert _paper_lines(fig3(_trace_of(Scenario.paper())))
    assert not _paper_lines(fig3(_trace_of(_circle(name="paper"))))
    moved = _trace_of(Scenario.paper())
    moved.x1[0, 0] += 0.5                      # another initial posture
    assert not _paper_lines(fig3(moved))


def test_paper_none_and_explicit_curves_override_auto():
    s = Scenario.paper()
    tr = _trace_of(s)
    assert _paper_lines(fig2(tr, scenario=s, paper=None)) == []
    assert _paper_lines(fig2(_trace_of(_circle()), paper=paper_curves()))


def test_save_figures_decides_from_the_scenario(tmp_path, monkeypatch):
    seen = []
    monkeypatch.setattr(figmod, "fig2", lambda trace, **kw: seen.append(("fig2", kw["paper"])))
    monkeypatch.setattr(figmod, "fig3", lambda trace, **kw: seen.append(("fig3", kw["paper"])))
    for s in (_circle(), Scenario.paper()):
        save_figures(_trace_of(s, n=121), tmp_path / s.name, scenario=s)
    assert seen == [("fig2", None), ("fig3", None),
                    ("fig2", paper_curves()), ("fig3", paper_curves())]


@pytest.mark.parametrize("make", [_circle, Scenario.paper])
def test_trajectory_axis_has_equal_scales(make):
    """One metre is as long in x as in y on screen (a circle is drawn round)."""
    s = make()
    fig = fig2(_trace_of(s), scenario=s)
    ax = fig.axes[0]
    assert ax.get_aspect() == 1.0
    fig.canvas.draw()
    (x0, y0), (x1, _), (_, y2) = ax.transData.transform([(0, 0), (1, 0), (0, 1)])
    assert abs(x1 - x0) == pytest.approx(abs(y2 - y0), rel=1e-6)


def test_circle_spans_as_much_in_x_as_in_y(circle_figures):
    ax = circle_figures[0].axes[0]
    ref = next(ln for ln in ax.get_lines() if ln.get_label() == "reference path")
    x, y = ref.get_xdata(), ref.get_ydata()
    assert ref.get_linestyle() == "-." and x.size > 100      # drawn as a path
    np.testing.assert_allclose(np.ptp(x), np.ptp(y), rtol=0.02)   # the circle, 10 m across
    np.testing.assert_allclose(np.ptp(x), 10.0, rtol=0.02)


# --- curves that hide each other ------------------------------------------------------

def test_coincides_threshold():
    t = np.linspace(0.0, 10.0, 201)
    y = np.sin(t)                              # range 2
    assert coincides(t, y, t, y + 0.9 * COINCIDE_RTOL * 2)
    assert not coincides(t, y, t, y + 1.1 * COINCIDE_RTOL * 2)
    assert not coincides(t, y, t, np.full_like(t, np.nan))
    assert coincides(t, y, t, y + 0.05, span=20.0)     # relative to a wider axis


def _labels(ax):
    return [ln.get_label() for ln in ax.get_lines()]


def test_identical_other_and_backstepping_say_they_coincide():
    s = Scenario.paper()
    tr = _trace_of(s)
    f2 = fig2(tr, scenario=s, other=tr, other_label="noise-free", backstepping=tr)
    for ax in f2.axes[1:]:
        assert f"backstepping (simulated, {COINCIDES_NOTE})" in _labels(ax)
        assert f"noise-free ({COINCIDES_NOTE})" in _labels(ax)
    assert f"noise-free ({COINCIDES_NOTE})" in _labels(f2.axes[0])
    f3 = fig3(tr, scenario=s, other=tr, other_label="noise-free")
    assert "noise-free (u1, coincides with the simulated u1)" in _labels(f3.axes[0])
    assert "noise-free (coincides with the simulated â4)" in _labels(f3.axes[3])


def test_distinct_curves_do_not_claim_to_coincide():
    s = _circle()
    tr = _trace_of(s)
    other = _trace_of(s, error=0.5)
    other.S1[:] = tr.S1 + 0.05                  # 25 % of the 0.2 m range
    other.u[:] = tr.u + 3.0
    f2 = fig2(tr, scenario=s, other=other, other_label="noise-free", backstepping=other)
    for ax in f2.axes[1:]:
        assert "backstepping (simulated)" in _labels(ax)
        assert "noise-free" in _labels(ax)
    assert "noise-free" in _labels(f2.axes[0])
    f3 = fig3(tr, scenario=s, other=other, other_label="noise-free")
    assert "noise-free (u1)" in _labels(f3.axes[0])


def test_thinner_curves_are_drawn_above_thicker_ones(paper_figures):
    s = Scenario.paper()
    tr = _trace_of(s)
    ax = fig2(tr, scenario=s, other=tr, other_label="nf", backstepping=tr).axes[1]
    by = {ln.get_label().split(" (")[0]: ln for ln in ax.get_lines()}
    dsc, bs, nf = by["DSC"], by["backstepping"], by["nf"]
    marks = by["paper, digitized"]
    assert dsc.get_zorder() < bs.get_zorder() < nf.get_zorder() < marks.get_zorder()
    assert dsc.get_linewidth() > bs.get_linewidth() > nf.get_linewidth()
    assert len({dsc.get_color(), bs.get_color()}) == 2


def test_time_axis_is_the_runs_own_without_the_paper():
    s = _circle().with_simulation(duration=30.0)
    assert tuple(fig2(_trace_of(s), scenario=s).axes[1].get_xlim()) == (0.0, 30.0)
    p = Scenario.paper().with_simulation(duration=30.0)    # the paper's curves span 60 s
    assert tuple(fig3(_trace_of(p), scenario=p).axes[0].get_xlim()) == (0.0, 60.0)


@pytest.mark.parametrize("offset", [0.5, -0.25])
def test_digitized_curves_are_drawn_where_compare_measures_them(offset):
    """A run that is the paper's curves delayed by the figure time offset: compare finds
    (almost) no difference, and every drawn marker lies on the simulated line."""
    from dsclab.verify.studies.paper_data import compare
    s = Scenario.paper()
    tr = _trace_of(s, n=12001)
    c = paper_curves()
    columns = {("S1", 0): "S11_dsc", ("u", 0): "u1", ("ahat", 0): "a1hat"}
    for (signal, i), col in columns.items():
        t, y = c.series(col)
        getattr(tr, signal)[i] = np.interp(tr.t - offset, t, y)
    tr.meta["figure_time_offset"] = offset
    for col in columns.values():
        d = compare(tr).row(col)
        assert d.rms_diff <= 0.02 * d.paper_rms, (col, d.rms_diff)
    panels = {"S11_dsc": (fig2, 1, "paper, digitized (DSC)", "S1"),
              "u1": (fig3, 0, "paper, digitized (u1)", "u"),
              "a1hat": (fig3, 1, "paper, digitized (â1)", "ahat")}
    for col, (fig, k, label, signal) in panels.items():
        f = fig(tr, scenario=s)
        (line,) = [ln for ln in f.axes[k].get_lines() if ln.get_label() == label]
        x, y = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
        t, _ = c.series(col)
        np.testing.assert_allclose(x, t + offset, rtol=0, atol=1e-12)
        inside = (x >= tr.t[0]) & (x <= tr.t[-1])
        on_line = np.interp(x[inside], tr.t, getattr(tr, signal)[0])
        scale = np.ptp(y[inside])
        assert np.max(np.abs(on_line - y[inside])) <= 0.02 * scale, col
        assert f"t + {offset:g} s" in f.get_suptitle()
    # drawn at figure time (offset ignored), the markers leave the line: the check can fail
    tr.meta["figure_time_offset"] = 0.0
    f = fig2(tr, scenario=s)
    (line,) = [ln for ln in f.axes[1].get_lines() if ln.get_label() == "paper, digitized (DSC)"]
    x, y = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
    assert np.max(np.abs(np.interp(x, tr.t, tr.S1[0]) - y)) > 0.02 * np.ptp(y)
    assert "figure_time_offset" not in f.get_suptitle()
