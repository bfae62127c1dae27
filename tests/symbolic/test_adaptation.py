"""Adaptation laws (15), (22), (27) and the Remark 6 alternatives."""

import numpy as np
import pytest
import sympy as sp

from dsclab.design import Scenario
from dsclab.symbolic.adaptation import (adaptation_laws, eq15_ahat_dot, eq22_ahat3_dot,
                                        eq27_ahat4_dot, remark6_leakage)
from dsclab.symbolic.symbols import (ahat1, ahat3, ahat_max1, gamma1, nu1, nu3, sigma1, sigma3)
from dsclab.symbolic import signals as sg
from dsclab.verify import simulate


def test_sigma_laws_are_the_papers():
    laws = adaptation_laws("sigma")
    assert laws[0] == eq15_ahat_dot()[0] and laws[1] == eq15_ahat_dot()[1]
    assert laws[2] == eq22_ahat3_dot() and laws[3] == eq27_ahat4_dot()


def test_e_mod_replaces_sigma_by_the_error_norm():
    emod, sig = adaptation_laws("e-mod"), adaptation_laws("sigma")
    diff = sp.simplify(emod[2] - sig[2])
    expected = sigma3 * sp.Symbol("gamma3", positive=True) * ahat3 \
        - nu3 * sp.Symbol("gamma3", positive=True) * sp.sqrt(sg.S21**2 + sg.S22**2) * ahat3
    assert sp.simplify(diff - expected) == 0
    assert not emod[0].has(sigma1) and emod[0].has(nu1)


def test_projection_stops_outward_updates_only():
    law = adaptation_laws("projection")[0]
    update = sp.Symbol("U")
    tau = sp.expand(eq15_ahat_dot()[0] + sigma1 * gamma1 * ahat1)
    # evaluate at points where the unprojected update is positive / negative
    pts = {gamma1: 1.0, sg.S11: 1.0, sg.S12: 0.0, sg.S13: 0.0, sg.Sb13: 0.0,
           sp.Symbol("v_r", positive=True): 1.0, sg.alpha2: 0.0, ahat_max1: 2.0}
    vr = [s for s in law.free_symbols if s.name == "v_r"][0]
    pts = {(vr if getattr(k, "name", "") == "v_r" else k): v for k, v in pts.items()}
    assert float(tau.subs(pts).subs(ahat1, 1.0)) > 0
    assert float(law.subs(pts).subs(ahat1, 1.0)) > 0        # inside: unchanged
    assert float(law.subs(pts).subs(ahat1, 2.5)) == 0.0      # at the top, pointing out: stop
    neg = {**pts, sg.S11: -1.0}
    assert float(law.subs(neg).subs(ahat1, 2.5)) < 0         # at the top, pointing in: keep
    assert float(law.subs(neg).subs(ahat1, 0.0)) == 0.0      # at zero, pointing out: stop
    assert update not in law.free_symbols


def test_bad_kind():
    with pytest.raises(ValueError, match="adaptation"):
        remark6_leakage("leaky")


def test_projection_keeps_estimates_in_bounds_in_closed_loop():
    """â1 exceeds 3 with σ-modification on the paper run; projection to [0, 3] holds it there."""
    s = Scenario.paper().with_simulation(duration=30.0)
    free = simulate(s)
    assert free.ahat[0].max() > 3.0
    proj = simulate(s.with_controller(adaptation="projection",
                                      ahat_max=(3.0, 3.0, 100.0, 100.0)))
    assert proj.ahat[0].max() <= 3.0 + 1e-3 and proj.ahat[0].min() >= -1e-3
    assert np.max(np.abs(proj.ahat[0] - free.ahat[0])) > 1.0
