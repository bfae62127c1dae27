"""comparison.txt's flags: rms difference / reading uncertainty, > FLAG_RATIO flagged, the summary."""

import dataclasses
import json
import math

import numpy as np
import pytest
from dsclab.design.scenario import Scenario
from dsclab.design.schedule import Schedule
from dsclab.verify.studies.paper_data import (
    FLAG_RATIO,
    UNCERTAINTY,
    Comparison,
    PanelDiff,
    compares_with_paper,
)
from dsclab.verify.sim.trace import Trace


def _row(panel: str = "u1", ratio: float = 1.0, *, mean_sign: float = 0.0,
         sim_rms: float = 5.0, n: int = 120) -> PanelDiff:
    """A row whose rms difference is ``ratio`` x the panel's reading uncertainty."""
    unc = UNCERTAINTY[panel]
    rms = ratio * unc
    return PanelDiff(panel, n, rms, 2 * rms, mean_sign * rms, 4.0, "t", 5.0, unc,
                     sim_rms=sim_rms)


def test_flag_threshold_is_three():
    assert FLAG_RATIO == 3.0


@pytest.mark.parametrize("ratio, flagged", [(3.1, True), (2.9, False),
                                            (320.0, True), (0.0, False)])
def test_flagged_above_the_ratio(ratio, flagged):
    r = _row(ratio=ratio)
    assert r.ratio == pytest.approx(ratio, rel=1e-12)   # rounding of ratio * unc / unc only
    assert r.flagged is flagged
    assert (r.flag_text() != "") is flagged
    assert ("> 3x" in Comparison(rows=[r]).to_text().splitlines()[1]) is flagged


def test_nothing_compared_is_not_flagged():
    r = PanelDiff("u2", 0, math.nan, math.nan, math.nan, math.nan, "t", math.nan, 0.16)
    assert math.isnan(r.ratio) and not r.flagged and r.direction == ""
    line = Comparison(rows=[r, _row(ratio=5.0)]).summary_line()
    assert line.startswith("1 of 1 panel differs") and "Not compared" in line and "u2" in line


@pytest.mark.parametrize("sign, direction, text", [(-0.9, "low", "> 3x low"),
                                                    (0.9, "high", "> 3x high"),
                                                    (0.1, "both signs", "> 3x")])
def test_direction_from_the_mean_difference(sign, direction, text):
    r = _row(ratio=10.0, mean_sign=sign)
    assert r.direction == direction and r.flag_text() == text


def test_path_has_no_direction():
    r = PanelDiff("path", 80, 1.0, 2.0, 1.0, 3.0, "x", math.nan, 0.05)
    assert r.flagged and r.direction == "" and r.flag_text() == "> 3x"
    assert math.isnan(r.scale_ratio)


def test_summary_line_names_each_flagged_panel():
    rows = [_row("S11_dsc", 16.0), _row("u1", 2.2),
            _row("a4hat", 320.0, mean_sign=-1.0, sim_rms=3.3e-6),
            _row("a1hat", 3.1, mean_sign=1.0, sim_rms=10.6)]
    rows[2] = PanelDiff(**{**rows[2].__dict__, "paper_rms": 6.73e-5})
    cmp = Comparison(rows=rows)
    assert [r.panel for r in cmp.flagged()] == ["S11_dsc", "a4hat", "a1hat"]
    line = cmp.summary_line()
    assert line.startswith("3 of 4 panels differ from the paper by more than 3x the reading "
                           "uncertainty: ")
    assert "S11_dsc 16x" in line and "u1" not in line
    assert "a4hat 320x (low, the simulation's rms is 0.049x the paper's, about 20x low)" in line
    assert "a1hat 3.1x (high" in line
    assert "\n" not in line


def test_summary_line_with_nothing_flagged():
    line = Comparison(rows=[_row(ratio=1.0), _row("u2", 2.0)]).summary_line()
    assert line == ("0 of 2 panels differ from the paper by more than 3x the reading "
                    "uncertainty.")


def test_to_dict_carries_ratio_and_flag():
    d = Comparison(rows=[_row(ratio=3.1), _row("u2", 2.9)]).to_dict()
    assert d["u1"]["flagged"] is True and d["u2"]["flagged"] is False
    assert d["u1"]["ratio"] == pytest.approx(3.1, rel=1e-12)
    json.loads(json.dumps(d, allow_nan=False))


def test_to_text_without_summary():
    c = Comparison(rows=[_row(ratio=5.0)])
    assert len(c.to_text(summary=False).splitlines()) == 2
    assert c.to_text().splitlines()[-1] == c.summary_line()


# --- which scenarios compare with the paper -----------------------------------------

CIRCLE = Schedule.from_list([{"t_start": 0, "t_end": 60, "v_offset": 0.5, "omega_offset": 0.1}])


@pytest.mark.parametrize("change", [
    lambda s: s,
    lambda s: s.with_noise(False),
    lambda s: s.with_controller(kind="backstepping"),
    lambda s: s.with_simulation(integrator="cvodes", dt=0.002),
    lambda s: s.with_simulation(duration=20.0),
    lambda s: s.replace(name="fitted", gains=s.gains.__class__(**{**s.gains.to_dict(),
                                                                 "k1": 4.2})),
    # the initial values a fit infers (issue 15) do not decide either
    lambda s: s.replace(initial=dataclasses.replace(s.initial, ahat=(1.0, 0.0, 0.0, 0.0))),
    lambda s: s.replace(initial=dataclasses.replace(s.initial, current=(0.5, -0.5))),
    lambda s: s.replace(initial=dataclasses.replace(s.initial, wheel_velocity=(1.0, 2.0))),
    lambda s: s.replace(initial=dataclasses.replace(s.initial, x2f=(0.0, 0.0), x3f=(1.0, 1.0))),
    lambda s: s.replace(figure_time_offset=0.2),
])
def test_paper_variants_compare(change):
    assert compares_with_paper(change(Scenario.paper()))


@pytest.mark.parametrize("change", [
    lambda s: s.replace(reference=CIRCLE),
    lambda s: s.replace(name="paper", reference=CIRCLE),          # the name does not decide
    lambda s: s.replace(initial=dataclasses.replace(s.initial, robot=(1.5, 1.5, 1.5708))),
    lambda s: s.replace(initial=dataclasses.replace(s.initial, robot=(1.6, 1.5, math.pi / 2))),
    lambda s: s.replace(initial=dataclasses.replace(s.initial, reference=(2.0, 2.1, 0.0))),
])
def test_other_scenarios_do_not_compare(change):
    assert not compares_with_paper(change(Scenario.paper()))


def _trace_from_paper_start(n: int = 1201) -> Trace:
    """A trace that starts at the paper's poses and runs the paper's reference velocities."""
    paper = Scenario.paper()
    tr = Trace.empty(n)
    tr.t[:] = np.linspace(0.0, 60.0, n)
    tr.x1[:, 0] = paper.initial.robot
    tr.ref[:3, 0] = paper.initial.reference
    tr.ref[3:5] = np.array([paper.reference.evaluate(float(t))[:2] for t in tr.t]).T
    tr.x2[:, 0], tr.x3[:, 0], tr.ahat[:, 0] = (0.0, 0.0), (0.0, 0.0), 0.0
    return tr


def test_a_trace_with_other_start_values_of_the_fitted_states_compares():
    tr = _trace_from_paper_start()
    assert compares_with_paper(tr)
    tr.x2[:, 0], tr.x3[:, 0], tr.ahat[:, 0] = (3.0, -1.0), (2.0, 2.0), (1.0, 2.0, 3.0, 4.0)
    tr.x2f[:, 0] = tr.x3f[:, 0] = 7.0
    assert compares_with_paper(tr)


@pytest.mark.parametrize("where, row", [("x1", 0), ("x1", 2), ("ref", 1), ("ref", 2)])
def test_a_trace_from_another_pose_does_not_compare(where, row):
    tr = _trace_from_paper_start()
    getattr(tr, where)[row, 0] += 1e-3
    assert not compares_with_paper(tr)


def test_compares_with_paper_refuses_other_types():
    with pytest.raises(TypeError):
        compares_with_paper("paper")
