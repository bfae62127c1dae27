"""The drive figure: limits drawn only when set, the time at the limit in the legend."""

from __future__ import annotations

import numpy as np
import pytest

from dsclab.verify.report.drive_figure import drive_figure
from dsclab.verify.sim.limits import VOLTAGE_RTOL, at_limit
from dsclab.verify.sim.metrics import position_error_series
from dsclab.verify.sim.trace import Trace


def _trace(n=201, u_peak=20.0):
    tr = Trace.empty(n)
    tr.t[:] = np.linspace(0.0, 40.0, n)
    for k in ("x1", "x2", "x3", "ref", "u", "S1"):
        getattr(tr, k)[:] = 0.0
    tr.u[0] = np.clip(u_peak * np.cos(tr.t), -12.0, 12.0)
    tr.x1[0] = 0.1
    tr.meta["scenario"] = "my $x^2$ robot"
    return tr


def _labels(ax):
    return [ln.get_label() for ln in ax.get_lines()]


def test_limits_are_drawn_when_set_and_only_then():
    tr = _trace()
    with_limits = drive_figure(tr, u_max=(12.0, 12.0), i_max=(3.0, 2.0))
    a, b = with_limits.axes[:2]
    assert "u_max = ±12 V" in _labels(a)
    assert {"i_max,1 = ±3 A", "i_max,2 = ±2 A"} <= set(_labels(b))
    assert any("at the limit" in lab for lab in _labels(a))
    plain = drive_figure(tr)
    assert not any("max" in lab for ax in plain.axes for lab in _labels(ax))
    assert "no actuator limits" in plain._suptitle.get_text()


def test_the_time_at_the_limit_flips_with_the_data():
    assert np.mean(at_limit([12.0, -12.0, 11.9], 12.0, rtol=VOLTAGE_RTOL)) == pytest.approx(2 / 3)
    assert not at_limit([11.99, -11.99], 12.0, rtol=VOLTAGE_RTOL).any()  # inside: not counted
    tr = _trace(u_peak=5.0)                                             # never reaches 12 V
    labels = _labels(drive_figure(tr, u_max=(12.0, 12.0)).axes[0])
    assert not any("at the limit" in lab for lab in labels)


def test_position_error_and_its_rms_in_the_title():
    tr = _trace()
    tr.S1[:] = 0.0
    tr.S1[0] = 0.1                      # ‖(S11, S12)‖: the error in the robot's frame
    assert np.allclose(position_error_series(tr), 0.1, rtol=0, atol=1e-15)
    title = drive_figure(tr, t_settle=20.0).axes[3].get_title(loc="left")
    assert "rms 0.1 m, t ≥ 20 s" in title


def test_a_hostile_scenario_name_is_escaped_for_matplotlib(tmp_path):
    fig = drive_figure(_trace(), path=tmp_path / "drive.png")
    assert (tmp_path / "drive.png").stat().st_size > 0
    assert r"\$x^2\$" in fig._suptitle.get_text()


def test_fig3_draws_the_voltage_limit_of_a_limited_scenario():
    from dsclab.design.limits import ActuatorLimits
    from dsclab.design.scenario import Scenario
    from dsclab.verify.report.figures import fig3
    tr = _trace()
    tr.ahat[:] = 0.0
    s = Scenario.load("figure8")
    limited = s.replace(actuator=ActuatorLimits(u_max=(12.0, 12.0)))
    assert "u_max = ±12 V" in _labels(fig3(tr, scenario=limited).axes[0])
    assert not any("u_max" in lab for lab in _labels(fig3(tr, scenario=s).axes[0]))


def test_save_figures_hands_the_scenario_to_both_figures(tmp_path, monkeypatch):
    """Fig. 2 marks the waypoints and Fig. 3 draws the limits of the scenario it is given."""
    from dsclab.design.limits import ActuatorLimits
    from dsclab.design.scenario import Scenario
    from dsclab.verify.report import figures
    s = Scenario.load("waypoints").replace(actuator=ActuatorLimits(u_max=(12.0, 12.0)))
    tr = _trace()
    tr.ahat[:] = 0.0
    tr.S1[:] = 0.0
    seen = {}
    for name in ("fig2", "fig3"):
        real = getattr(figures, name)

        def spy(*args, _real=real, _name=name, **kwargs):
            seen[_name] = _real(*args, **kwargs)
            return seen[_name]
        monkeypatch.setattr(figures, name, spy)
    figures.save_figures(tr, tmp_path, scenario=s)
    assert "waypoints" in _labels(seen["fig2"].axes[0])
    assert "u_max = ±12 V" in _labels(seen["fig3"].axes[0])
