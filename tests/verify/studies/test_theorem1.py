"""Theorem 1 against scenarios: the paper's run is not covered, a constructed one is."""

import math

import numpy as np
import pytest

from dsclab.design.scenario import Initial, Scenario
from dsclab.design.schedule import Schedule
from dsclab.symbolic.checking import Verdict
from dsclab.symbolic.stability import a_sym, delta3, delta4, epsilon, zeta_bounds
from dsclab.symbolic.symbols import GAINS
from dsclab.verify.studies.theorem1 import (reference_speed_range, theorem1_for_scenario,
                                            unknown_constants)


@pytest.fixture(scope="module")
def paper():
    return theorem1_for_scenario(Scenario.paper())


def test_paper_not_covered(paper):
    assert paper.verdict == Verdict.REFUTED and not paper.covered
    # a4 = 2·2.5² + 2·(62.55·0.02)² + 2·0.048², ã4(0) = a4, γ4 = 1e-10: a4²/(2γ4)
    a4_exact = 2 * 2.5**2 + 2 * (62.55 * 0.02)**2 + 2 * 0.048**2
    # the ten other terms add about 1.83e3, i.e. 1.5e-9 of V(0): rtol 1e-8 leaves room for them
    np.testing.assert_allclose(paper.V0, a4_exact**2 / 2e-10, rtol=1e-8)
    assert paper.dominant().name == "ã4²/(2γ4)"
    np.testing.assert_allclose(paper.mu_star, 40 / 27, rtol=1e-12)
    np.testing.assert_allclose(paper.zeta_max, 0.001 * 1e-10 / 2, rtol=1e-12)
    assert any("μ*" in x for x in paper.reasons) and any("v_r" in x for x in paper.reasons)
    assert paper.to_dict()["covered"] is False
    assert "not covered" in paper.to_table()


def test_paper_v1_terms(paper):
    t = {x.name: x.value for x in paper.terms}
    # S1(0) = (0.5, −0.5), S13(0) = −π/2 (v_r(0) = 0), ã1 = 1/r, ã2 = R/r
    np.testing.assert_allclose([t["S11²/(2r)"], t["R S13²/(2r)"], t["ã1²/(2γ1)"]],
                               [0.25 / 0.3, 0.75 * (math.pi / 2)**2 / 0.3, (1 / 0.15)**2 / 10],
                               rtol=1e-9)
    assert t["½ y2ᵀy2"] == pytest.approx(0, abs=1e-20)   # x2f(0) = x̄2(0) by (16)


def test_numbers_agree_with_stability_formulas(paper):
    s = Scenario.paper()
    g = s.gains
    c = unknown_constants(s)
    gd = dict(zip(GAINS, g.vector()))
    eps = epsilon().subs({**gd, delta3: 0, delta4: 0, **dict(zip(a_sym, c.values()))})
    np.testing.assert_allclose(paper.epsilon_min, float(eps), rtol=1e-12)
    last = zeta_bounds()[-1].subs(gd)
    np.testing.assert_allclose(dict(paper.zeta_entries)["sigma4 gamma4/2"], float(last), rtol=1e-12)
    assert reference_speed_range(s) == (0.0, 0.5)


def _constructed():
    s = Scenario.paper()
    g = s.gains.replace(k1=0.1, k2=5.0, k3=4.0, **{f"gamma{j}": 1e4 for j in range(1, 5)},
                        **{f"sigma{j}": 1e-4 for j in range(1, 5)}, delta1=0.1, delta2=0.1)
    w = 0.5 / s.physical.r
    ini = Initial(robot=(2.0, 2.0, 0.0), reference=(2.0, 2.0, 0.0), wheel_velocity=(w, w),
                  current=(0.0, 0.0), ahat=tuple(unknown_constants(s).values()))
    ref = Schedule.from_list([{"t_start": 0.0, "t_end": 60.0, "v_offset": 0.5}])
    return s.replace(name="constructed", gains=g, initial=ini, reference=ref)


def test_constructed_scenario_covered_if_p_small():
    rep = theorem1_for_scenario(_constructed())
    assert rep.verdict == Verdict.HOLDS_IF and rep.covered
    assert rep.V0 < 1e-9      # starts on the reference with exact estimates
    np.testing.assert_allclose(rep.mu_star, 1 / (2 * 0.15 * 0.01 * 0.25), rtol=1e-12)
    lo, hi = rep.mu_range
    assert rep.V0 <= lo < hi == rep.mu_star
    # a level below the range fails, one inside passes
    assert theorem1_for_scenario(_constructed(), mu=lo / 2).verdict == Verdict.REFUTED
    assert theorem1_for_scenario(_constructed(), mu=0.5 * (lo + hi)).covered


def test_constructed_with_paper_gamma4_not_covered():
    s = _constructed()
    rep = theorem1_for_scenario(s.replace(gains=s.gains.replace(gamma4=1e-10)))
    assert rep.verdict == Verdict.REFUTED
    assert any("sigma4 gamma4/2" in x for x in rep.reasons)


def test_speed_range_sees_a_zero_crossing_inside_a_segment():
    """v_r = 0.1 + 0.5 cos(2πt/10) changes sign inside the segment: min |v_r| is 0."""
    sched = Schedule.from_list([{"t_start": 0.0, "t_end": 10.0, "v_offset": 0.1,
                                 "v_amplitude": 0.5, "v_period": 10.0}])
    sched = Schedule(sched.segments, hold_last=True)     # the paper's run is 60 s long
    lo, hi = reference_speed_range(Scenario.paper().replace(reference=sched))
    assert lo == 0.0 and math.isclose(hi, 0.6, rel_tol=1e-12)
