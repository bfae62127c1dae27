"""Tests of dsclab.verify.studies.antiwindup on a short horizon of the paper scenario.

The paper's run asks for 26.3 V at t = 0, so a 12 V limit is active over the first tens of
ms and the freeze holds the estimates there: the variants must differ exactly where the
limits act, and the unconstrained run must not be touched by them.
"""

import json

import numpy as np
import pytest

from dsclab.design import Scenario
from dsclab.design.errors import ScenarioError
from dsclab.design.limits import ActuatorLimits
from dsclab.verify.studies.antiwindup import FILES, AntiWindup, Variant, antiwindup


@pytest.fixture(scope="module")
def study():
    s = Scenario.load("paper").with_simulation(duration=2.0)
    return antiwindup(s, u_max=(12.0, 24.0), after=1.0)


def test_variants_and_their_limits(study):
    names = [v.name for v in study.variants]
    assert names == ["unconstrained", "u_max 12 V", "u_max 12 V + freeze", "u_max 24 V",
                     "u_max 24 V + freeze"]
    free = study.variant(None)
    assert free.max_u > 24.0 and free.sat_fraction is None and free.time_at_limit is None
    for v in study.variants[1:]:
        assert v.max_u == v.u_max                       # clamped, and at the limit
        assert v.sat_fraction > 0 and v.time_at_limit > 0 and v.intervals >= 1
    assert study.variant(12.0).time_at_limit > study.variant(24.0).time_at_limit


def test_freeze_changes_the_estimates_and_the_clamp_changes_the_error(study):
    plain, frozen = study.variant(12.0, False), study.variant(12.0, True)
    assert plain.peak_ahat != frozen.peak_ahat
    assert plain.rms["position"] != study.variant(None).rms["position"]
    for v in study.variants:
        assert v.diverged is None and np.isfinite(v.rms["position"])
        assert v.rms["position"] == pytest.approx(np.hypot(v.rms["S11"], v.rms["S12"]),
                                                  rel=1e-12)


def test_notes_agree_with_the_table(study):
    notes = study.notes()
    assert len(notes) == 2
    plain, frozen = study.variant(12.0, False), study.variant(12.0, True)
    assert f"{plain.rms['position']:.5g} m without anti-windup" in notes[0]
    assert f"{frozen.rms['position']:.5g} m with it" in notes[0]
    word = "lowers" if frozen.rms["position"] < plain.rms["position"] else "raises"
    assert f"anti-windup {word} it" in notes[0]


def _variant(name, u_max, freeze, pos):
    return Variant(name, u_max, freeze, {"S11": pos, "S12": 0.0, "Sbar13": 0.0,
                                         "position": pos}, 0.1, 0.5, 1, [1, 1, 1, 1], 12.0)


def test_the_verdict_follows_the_numbers():
    s = Scenario.paper()
    base = _variant("unconstrained", None, False, 0.05)
    up = AntiWindup(s, 20.0, (base, _variant("a", 12.0, False, 0.06),
                              _variant("b", 12.0, True, 0.07)))
    down = AntiWindup(s, 20.0, (base, _variant("a", 12.0, False, 0.07),
                                _variant("b", 12.0, True, 0.06)))
    same = AntiWindup(s, 20.0, (base, _variant("a", 12.0, False, 0.06),
                                _variant("b", 12.0, True, 0.06)))
    assert "raises" in up.notes()[0] and "lowers" in down.notes()[0]
    assert "changes nothing" in same.notes()[0]


def test_a_diverging_variant_is_reported_not_raised():
    s = Scenario.load("paper-noise-free").with_simulation(duration=1.0, max_abs=20.0)
    r = antiwindup(s, u_max=(12.0,), after=0.5)
    free = r.variant(None)                    # 26.3 V at t = 0 exceeds the bound 20
    assert free.diverged is not None and free.diverged["signal"] == "u[1] (u2)"
    assert free.diverged["time"] == 0.0 and free.rms["position"] is None
    assert r.variant(12.0).diverged is None and r.variant(12.0, True).diverged is None
    assert "t = 0 s, u[1] (u2)" in r.table() and "(unconstrained" not in r.notes()[0]


def test_save_writes_the_files_the_report_names(study, tmp_path):
    files = study.save(tmp_path / "out")
    assert sorted(files) == sorted(FILES)
    data = json.loads(files["antiwindup.json"].read_text())
    assert data["variants"][1]["u_max"] == 12.0 and data["after"] == 1.0
    assert data["notes"] == study.notes()
    text = files["antiwindup.txt"].read_text()
    assert study.table() in text and all(str(p) in text for p in files.values())


def test_bad_limits_and_windows_name_the_option():
    s = Scenario.load("paper-noise-free").with_simulation(duration=1.0)
    with pytest.raises(ScenarioError, match="--u-max"):
        antiwindup(s, u_max=(0.0,), after=0.5)
    with pytest.raises(ScenarioError, match="--u-max"):
        antiwindup(s, u_max=(), after=0.5)
    with pytest.raises(ScenarioError, match="--after"):
        antiwindup(s, u_max=(12.0,), after=1.0)


def test_the_scenario_current_limit_is_kept_in_the_limited_variants():
    s = Scenario.load("paper-noise-free").with_simulation(duration=0.5)
    s = s.replace(actuator=ActuatorLimits(i_max=(2.0, 2.0)))
    r = antiwindup(s, u_max=(12.0,), after=0.25)
    free = r.variant(None)
    assert free.max_u > 24.0 and free.max_ia > 2.5     # unconstrained: no limit at all
    for v in r.variants[1:]:                           # adaptive integrator: at the limit
        assert v.max_ia <= 2.0 + 1e-6 and v.max_u == 12.0
