"""The backstepping baseline: generated exact derivatives of x̄2 and x̄3."""

import casadi as ca
import numpy as np
import pytest
import sympy as sp

from dsclab.design import Scenario
from dsclab.design.functions import backstepping_function, reference_derivatives
from dsclab.symbolic import signals as sg
from dsclab.symbolic.backstepping import backstepping_chain, differentiate
from dsclab.symbolic.symbols import tau2, tau3
from dsclab.verify import simulate


def test_differentiate_is_the_chain_rule():
    """D(y) for y := sin(x)·a with ẋ = x² is a·cos(x)·x², through an intermediate signal."""
    x, a, z, y = sp.symbols("x a z y")
    defs, known = differentiate([y], {z: sp.sin(x), y: a * z}, {x: x**2}, constants={a})
    env = {}
    for d in defs:
        env[d.symbol] = d.expr.subs(env)
    assert sp.simplify(env[known[y]] - a * sp.cos(x) * x**2) == 0


def test_differentiate_refuses_unknown_inputs():
    x, y = sp.symbols("x y")
    with pytest.raises(ValueError, match="no rate"):
        differentiate([y], {y: 2 * x}, {})


def test_filters_are_gone_and_chain_grows():
    chain = backstepping_chain()
    assert not any(d.expr.has(tau2) or d.expr.has(tau3) for d in chain)
    sizes = [sum(d.expr.count_ops() for d in backstepping_chain(level=k)) for k in (1, 2, 3)]
    assert sizes[0] < sizes[1] < sizes[2]


@pytest.fixture(scope="module")
def runs():
    s = Scenario.load("paper-noise-free").with_controller(kind="backstepping")
    return {"free": simulate(s.with_simulation(duration=20.0)),
            "noise": simulate(Scenario.paper().with_controller(kind="backstepping")
                              .with_simulation(duration=20.0)),
            "dsc": simulate(Scenario.load("paper-noise-free").with_simulation(duration=20.0))}


def _inside_increments(tr, f, g):
    """Per-step changes of f − g, without the steps that straddle a schedule boundary.

    The schedule is piecewise: v̈_r (and with it x̄2's derivative) jumps where segments
    meet, so one RK4 step across a boundary cannot integrate dx̄2/dt exactly.
    """
    e = f - g
    de = np.abs(np.diff(e, axis=1)).max(axis=0)
    edges = np.array([seg.t_end for seg in Scenario.paper().reference.segments])
    near = np.min(np.abs(tr.t[:-1, None] + 0.0005 - edges[None, :]), axis=1) < 0.002
    return de[~near], de[near]


def test_integrated_derivative_reproduces_xbar2_and_xbar3(runs):
    """x2f = x̄2(0) + ∫ D(x̄2) follows x̄2 step by step (and x3f follows x̄3), τ_d = 0."""
    tr = runs["free"]
    inside, _ = _inside_increments(tr, tr.x2f, tr.xbar2)
    assert inside.max() <= 1e-11, inside.max()
    inside3, _ = _inside_increments(tr, tr.x3f, tr.xbar3)
    assert inside3.max() <= 1e-9 * max(1.0, np.max(np.abs(tr.xbar3))), inside3.max()
    # the same measure on DSC shows the filter lag: the test can fail
    dsc = runs["dsc"]
    assert _inside_increments(dsc, dsc.x2f, dsc.xbar2)[0].max() > 1e-6


def test_nominal_model_caveat_is_visible_with_disturbance(runs):
    """With τ_d ≠ 0, dx̄2/dt stays exact (x̄2 depends on x1 only) but dx̄3/dt does not."""
    tr = runs["noise"]
    assert _inside_increments(tr, tr.x2f, tr.xbar2)[0].max() <= 1e-11
    assert _inside_increments(tr, tr.x3f, tr.xbar3)[0].max() > 1e-6


def test_derivatives_equal_central_differences_along_the_run(runs):
    """ẋ2f, ẋ3f from the backstepping Function vs central differences of x̄2, x̄3 (rtol 1e-4)."""
    s = Scenario.load("paper-noise-free").with_controller(kind="backstepping")
    tr = runs["free"]
    f = backstepping_function()
    k = np.arange(1000, tr.t.size - 1, 37)             # away from t = 0, every 37th sample
    # away from the schedule's segment boundaries, where v̈_r and higher jump
    edges = np.array([seg.t_end for seg in s.reference.segments])
    k = k[np.min(np.abs(tr.t[k][:, None] - edges[None, :]), axis=1) > 0.01]
    n = k.size
    hi = reference_derivatives(s.reference).map(n)(tr.t[k])
    xc = np.vstack([tr.x2f[:, k], tr.x3f[:, k], tr.ahat[:, k]])
    out = f.map(n)(tr.x1[:, k], tr.x2[:, k], tr.x3[:, k], tr.ref[:, k], xc,
                   np.tile(s.gains.vector()[:, None], (1, n)), hi,
                   np.tile(s.physical.vector()[:, None], (1, n)))
    xc_dot = np.asarray(out[1])
    dt = tr.t[1] - tr.t[0]
    for rows, signal in ((slice(0, 2), tr.xbar2), (slice(2, 4), tr.xbar3)):
        fd = (signal[:, k + 1] - signal[:, k - 1]) / (2 * dt)
        scale = np.max(np.abs(fd))
        err = np.max(np.abs(xc_dot[rows] - fd))
        assert err <= 1e-4 * scale, (signal is tr.xbar2, err, scale)
    # a wrong derivative (the DSC filter's) fails the same comparison
    g = s.gains.vector()
    dsc_rate = (tr.xbar2[:, k] - tr.x2f[:, k] + 0.01) / g[13]
    fd = (tr.xbar2[:, k + 1] - tr.xbar2[:, k - 1]) / (2 * dt)
    assert np.max(np.abs(dsc_rate - fd)) > 1e-2 * np.max(np.abs(fd))
    assert isinstance(f, ca.Function)


def test_backstepping_diagnostics_match_dsc_signals_at_t0():
    """Both controllers start from the same S1 and x̄2 (the designs agree up to step 1)."""
    from dsclab.design.initial import initial_state
    a = initial_state(Scenario.paper())
    b = initial_state(Scenario.paper().with_controller(kind="backstepping"))
    np.testing.assert_allclose(a[10:12], b[10:12], rtol=1e-14, atol=1e-14)   # x̄2(0)
    assert sg.xbar21 in {d.symbol for d in backstepping_chain(level=1)}


def test_backstepping_is_finite_and_continuous_where_S13_vanishes():
    """sinc's derivatives are 0/0 at 0 in closed form; the generated controller stays finite."""
    s = Scenario.paper()
    f = backstepping_function()
    g, p = s.gains.vector(), s.physical.vector()

    def u(theta_r):  # robot at the origin heading 0, reference pose (0, 0, theta_r): S13 ∝ theta_r
        out = f([0, 0, 0], [1, 1], [0.1, 0.1], [0, 0, theta_r, 0.5, 0, 0], [0] * 8, g,
                [0] * 4, p)
        return np.r_[np.asarray(out[0]).ravel(), np.asarray(out[1]).ravel()]

    assert np.all(np.isfinite(u(0.0)))
    # across the switch to the Taylor series of the sinc derivatives (|x| = 1e-2)
    a, b = u(2e-2 * (1 - 1e-9)), u(2e-2 * (1 + 1e-9))
    np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(u(1e-7), u(0.0), rtol=1e-6, atol=1e-6)
