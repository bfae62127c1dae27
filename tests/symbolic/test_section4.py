"""Tests for :mod:`dsclab.symbolic.section4`: the numbers are the paper scenario's."""

from __future__ import annotations

import numpy as np

from dsclab.design.scenario import Scenario
from dsclab.symbolic.section4 import SECTION4_GAINS, SECTION4_PHYSICAL, SECTION4_VR_MAX


def test_physical_parameters_are_the_paper_scenario():
    scen = Scenario.paper()
    names = [x.name for x in scen.physical.symbols()]
    assert dict(zip(names, scen.physical.to_dict().values())) == SECTION4_PHYSICAL


def test_gains_are_the_paper_scenario():
    scen = Scenario.paper()
    gains = dict(zip([x.name for x in scen.gains.symbols()], scen.gains.to_dict().values()))
    assert {k: gains[k] for k in SECTION4_GAINS} == SECTION4_GAINS


def test_largest_reference_speed_is_the_paper_schedule():
    scen = Scenario.paper()
    ts = np.linspace(0.0, scen.simulation.duration, 6001)
    v = [scen.reference.evaluate(float(t))[0] for t in ts]
    np.testing.assert_allclose(max(v), SECTION4_VR_MAX, rtol=0, atol=1e-12)
