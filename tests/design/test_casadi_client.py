"""A client's own differentiable rollout from the documented CasADi Functions (README, "Using it").

Written as a user would: only ``closed_loop_function``, ``initial_state_function``,
``Scenario`` and CasADi.  d S11(2 s) / d k2 through xc(0) = initial_state(…, gains)
matches central differences; the same rollout with xc(0) frozen at the paper's
numbers does not (so the test can fail).
"""

import casadi as ca
import numpy as np
import pytest

from dsclab.design.functions import N_P, closed_loop_function, initial_state_function
from dsclab.design.params import Gains, PhysicalParams
from dsclab.design.scenario import Scenario

DT, STEPS = 0.001, 2000          # 2 s at the paper's step
K2 = Gains.names().index("k2")


def _client_rollout(scenario: Scenario, *, xc0_from_gains: bool) -> ca.Function:
    """S11(2 s) as a function of the gain vector, RK4 with the disturbance off."""
    f = closed_loop_function(scenario.reference, scenario.controller)
    init = initial_state_function(scenario.controller)
    ini = scenario.initial
    phys = ca.DM(scenario.physical.vector())
    gains = ca.MX.sym("gains", len(Gains.names()))
    ref0 = ca.DM([*ini.reference, *scenario.reference.evaluate(0.0)])
    if xc0_from_gains:
        xc0 = init(ini.robot, ini.wheel_velocity, ini.current, ref0, ini.ahat, gains)
    else:
        xc0 = ca.DM(init(ini.robot, ini.wheel_velocity, ini.current, ref0, ini.ahat,
                         scenario.gains.vector()))
    X0 = ca.vertcat(ca.DM([*ini.robot, *ini.wheel_velocity, *ini.current, *ini.reference]), xc0)

    t, X, p = ca.MX.sym("t"), ca.MX.sym("X", 18), ca.MX.sym("p", N_P)
    rhs = lambda tt, xx: f(tt, xx, p, ca.DM.zeros(2))[0]  # noqa: E731
    k1 = rhs(t, X)
    k2 = rhs(t + DT / 2, X + DT / 2 * k1)
    k3 = rhs(t + DT / 2, X + DT / 2 * k2)
    k4 = rhs(t + DT, X + DT * k3)
    step = ca.Function("step", [t, X, p], [X + DT / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    # the schedule depends on time, so time rides along in the accumulated state
    tx = ca.MX.sym("tx", 19)
    adv = ca.Function("adv", [tx, p], [ca.vertcat(tx[0] + DT, step(tx[0], tx[1:], p))])
    XT = adv.mapaccum("roll", STEPS)(ca.vertcat(0.0, X0), ca.vertcat(phys, gains))[:, -1]
    S11 = f(XT[0], XT[1:], ca.vertcat(phys, gains), ca.DM.zeros(2))[1][2]
    return ca.Function("S11_T", [gains], [S11, ca.jacobian(S11, gains)])


@pytest.fixture(scope="module")
def paper():
    return Scenario.paper().with_noise(False)


def test_gradient_through_the_initial_state_matches_central_differences(paper):
    fn = _client_rollout(paper, xc0_from_gains=True)
    g = np.asarray(paper.gains.vector(), dtype=float)
    _, jac = fn(g)
    h = 1e-5 * g[K2]
    up, down = g.copy(), g.copy()
    up[K2] += h
    down[K2] -= h
    central = (float(fn(up)[0]) - float(fn(down)[0])) / (2 * h)
    # central differences at h = 1e-5 k2 carry O(h²) ≈ 1e-10 relative truncation and
    # about 1e-16/1e-5 = 1e-11 relative rounding: 1e-6 leaves a wide margin
    np.testing.assert_allclose(float(jac[K2]), central, rtol=1e-6, atol=0)


def test_freezing_xc0_gets_the_gradient_wrong(paper):
    """What the issue saw: without initial_state_function the client's d/dk2 is off."""
    good = float(_client_rollout(paper, xc0_from_gains=True)(paper.gains.vector())[1][K2])
    frozen = float(_client_rollout(paper, xc0_from_gains=False)(paper.gains.vector())[1][K2])
    assert abs(frozen - good) > 1e-3 * abs(good)


def test_the_functions_are_documented_for_clients():
    for f in (closed_loop_function, initial_state_function):
        assert "Examples" in f.__doc__
    assert PhysicalParams.names()[0] == "R"
