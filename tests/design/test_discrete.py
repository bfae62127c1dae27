"""The sampled-data controller step: built from the controller Function, baked or runtime."""

import casadi as ca
import numpy as np
import pytest

from dsclab.design import Scenario
from dsclab.design.discrete import (controller_info_function, controller_rhs_function,
                                    controller_step_function, sampled_step_function)
from dsclab.design.errors import ScenarioError
from dsclab.design.functions import controller_function


def _flat(v):
    return np.asarray(ca.DM(v).full()).ravel()


def _point(rng):
    return (rng.uniform(-3, 3, 3), rng.uniform(-5, 5, 2), rng.uniform(-2, 2, 2),
            np.r_[rng.uniform(-3, 3, 3), rng.uniform(0.1, 1, 1), rng.uniform(-1, 1, 2)],
            np.r_[rng.uniform(-5, 5, 4), rng.uniform(0, 5, 4)])


def test_euler_step_is_one_euler_step_of_the_controller_rhs(rng):
    """xc_next = xc + h·ẋc and u equal the continuous controller's at the same point."""
    g = Scenario.paper().gains.vector()
    step = controller_step_function(discretization="euler")
    ctrl = controller_function()
    for _ in range(20):
        x1, x2, x3, ref, xc = _point(rng)
        h = rng.uniform(1e-4, 1e-2)
        out = step(x1, x2, x3, ref, xc, g, h)
        c = ctrl(x1, x2, x3, ref, xc, g)
        np.testing.assert_allclose(_flat(out[0]), _flat(c[0]), rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(_flat(out[1]), xc + h * _flat(c[1]),
                                   rtol=1e-13, atol=1e-13)


def test_rk4_step_converges_at_fourth_order(rng):
    """Halving h divides the rk4 step's error (against a fine Euler reference) by about 16."""
    g = Scenario.paper().gains.vector()
    x1, x2, x3, ref, xc = _point(rng)
    step4 = controller_step_function(discretization="rk4")
    euler = controller_step_function(discretization="euler")

    def fine(h, n=20000):
        z = xc.copy()
        for _ in range(n):
            z = _flat(euler(x1, x2, x3, ref, z, g, h / n)[1])
        return z

    H = 0.02
    e1 = np.abs(_flat(step4(x1, x2, x3, ref, xc, g, H)[1]) - fine(H)).max()
    e2 = np.abs(_flat(step4(x1, x2, x3, ref, xc, g, H / 2)[1]) - fine(H / 2)).max()
    # Euler reference error (~h/n) limits the ratio; fourth order shows as a ratio near 16–32
    assert e1 / e2 > 8, (e1, e2)


def test_baked_gains_match_runtime_gains(rng):
    """Compiling gains and h in changes nothing but the inputs; a different gain is detected."""
    s = Scenario.paper()
    g, h = s.gains.vector(), s.simulation.dt
    runtime = controller_step_function(discretization="rk4")
    baked = controller_step_function(discretization="rk4", gains=g, h=h)
    other = controller_step_function(discretization="rk4", gains=g * (1 + 1e-6), h=h)
    assert baked.name_in() == ["x1", "x2", "x3", "ref", "xc"]
    x1, x2, x3, ref, xc = _point(rng)
    a = _flat(runtime(x1, x2, x3, ref, xc, g, h)[0])
    np.testing.assert_allclose(_flat(baked(x1, x2, x3, ref, xc)[0]), a, rtol=1e-13, atol=1e-13)
    assert np.abs(_flat(other(x1, x2, x3, ref, xc)[0]) - a).max() > 1e-9


def test_rhs_function_outputs_u_and_xc_dot():
    f = controller_rhs_function()
    assert f.name_out() == ["u", "xc_dot"] and f.name_in()[-1] == "gains"


def test_info_function_records_the_build():
    g = Scenario.paper().gains.vector()
    info = controller_info_function(discretization="euler", gains=g, h=0.001)()
    np.testing.assert_array_equal(_flat(info["gains"]), g)
    assert float(info["h"]) == 0.001 and float(info["discretization"]) == 1.0
    runtime = controller_info_function(discretization="rk4", gains=None, h=None)()
    assert np.isnan(float(runtime["h"])) and np.isnan(_flat(runtime["gains"])).all()


@pytest.mark.parametrize("kwargs, needle", [
    ({"discretization": "trapezoid"}, "discretization"),
    ({"discretization": "rk4", "gains": np.ones(17)}, "gains, h"),
    ({"discretization": "rk4", "gains": np.ones(3), "h": 0.001}, "gains"),
    ({"discretization": "rk4", "gains": np.ones(17), "h": -1.0}, "h:"),
])
def test_bad_step_options_name_the_argument(kwargs, needle):
    with pytest.raises(ValueError, match=needle):
        controller_step_function(**kwargs)


def test_sampled_step_holds_u_over_the_period():
    """With u held, the plant's velocity change over h is RK4 of (7)–(8) at constant u."""
    s = Scenario.load("paper-noise-free")
    f = sampled_step_function(s.reference, controller_step_function(discretization="euler"))
    from dsclab.design.initial import initial_state
    from dsclab.verify.sim.simulation import parameter_vector
    X0 = initial_state(s)
    q = np.r_[parameter_vector(s), 1e-3]
    X1, Y0 = (_flat(v) for v in f(X0, q, [0.0, 0.0, 0.0]))
    assert X1.shape == (18,) and Y0.shape == (17,)
    # u at t = 0 is the continuous controller's u at X0
    ctrl = controller_function()
    ref0 = np.r_[X0[7:10], s.reference.evaluate(0.0)]
    u0 = _flat(ctrl(X0[0:3], X0[3:5], X0[5:7], ref0, X0[10:18], s.gains.vector())[0])
    np.testing.assert_allclose(Y0[:2], u0, rtol=1e-14, atol=1e-14)
    assert isinstance(f, ca.Function)


def test_sampled_controller_needs_rk4_integrator():
    s = Scenario.paper()
    with pytest.raises(ScenarioError, match="simulation.discretization"):
        s.with_simulation(integrator="cvodes", discretization="euler")
    with pytest.raises(ScenarioError, match="simulation.discretization"):
        s.with_simulation(discretization="zoh")


# --- actuator limits ----------------------------------------------------------------------

def _limits(**kw):
    from dsclab.design.limits import ActuatorLimits
    return ActuatorLimits(**kw)


def _u_scale(rng):
    """Median |u| of the unlimited controller at the points of :func:`_point` (per wheel)."""
    g = Scenario.paper().gains.vector()
    ctrl = controller_function()
    us = [np.abs(_flat(ctrl(*_point(rng), g)[0])) for _ in range(40)]
    return tuple(float(v) for v in np.median(us, axis=0))


@pytest.mark.parametrize("discretization", ["euler", "rk4"])
def test_step_with_limits_clamps_u_and_freezes_ahat(rng, discretization):
    g, h = Scenario.paper().gains.vector(), 1e-3
    u_max = _u_scale(np.random.default_rng(7))
    free = controller_step_function(discretization=discretization)
    clamp = controller_step_function(discretization=discretization, limits=_limits(u_max=u_max))
    frozen = controller_step_function(discretization=discretization,
                                      limits=_limits(u_max=u_max, freeze_adaptation=True))
    seen = set()
    for _ in range(30):
        args = [*_point(rng), g, h]
        a, b, c = free(*args), clamp(*args), frozen(*args)
        u = _flat(a[0])
        np.testing.assert_array_equal(_flat(b[0]), np.clip(u, np.negative(u_max), u_max))
        np.testing.assert_array_equal(_flat(c[0]), _flat(b[0]))
        clamped = bool(np.any(np.abs(u) > u_max))
        seen.add(clamped)
        xc = args[4]
        if discretization == "euler":   # one stage: the freeze factor is the one at the start
            if clamped:
                np.testing.assert_array_equal(_flat(c[1])[4:], xc[4:])
            else:
                np.testing.assert_array_equal(_flat(c[1]), _flat(b[1]))
    assert seen == {True, False}


def test_step_without_limits_is_the_same_function():
    assert (controller_step_function(discretization="rk4", limits=_limits(i_max=(1.0, 1.0)))
            is controller_step_function(discretization="rk4"))


def test_sampled_step_applies_the_drive_current_limit():
    """With both currents at i_max on the side the voltage pushes them, the limited plant
    holds them exactly (every RK4 stage sees di/dt = 0); the unlimited plant moves them."""
    s = Scenario.paper()
    from dsclab.design.initial import initial_state
    q = np.r_[s.physical.vector(), s.gains.vector(), 1e-3]
    step = controller_step_function(discretization="rk4")
    free = sampled_step_function(s.reference, step).expand()
    lim = sampled_step_function(s.reference, step, limits=_limits(i_max=(1.0, 1.0))).expand()
    X0 = initial_state(s)
    moved = _flat(free(X0, q, [0, 0, 0])[0])[5:7] - X0[5:7]
    X0[5:7] = np.sign(moved)            # at the limit, on the side the loop pushes towards
    a, b = _flat(free(X0, q, [0, 0, 0])[0]), _flat(lim(X0, q, [0, 0, 0])[0])
    pushed = np.sign(a[5:7] - X0[5:7]) == np.sign(X0[5:7])
    assert pushed.any()
    for i in range(2):
        if pushed[i]:
            assert b[5 + i] == X0[5 + i] and a[5 + i] != X0[5 + i]
