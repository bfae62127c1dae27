"""X(0) of a scenario: the DSC filter states x2f(0) of (16) and x3f(0) of (23)."""

import dataclasses

import numpy as np
import pytest
from dsclab.design.functions import X_LAYOUT, controller_function, controller_initial_state
from dsclab.design.initial import initial_state
from dsclab.design.scenario import Scenario

X2F, X3F = X_LAYOUT["x2f"], X_LAYOUT["x3f"]


def _with(**initial) -> Scenario:
    s = Scenario.paper()
    return s.replace(initial=dataclasses.replace(s.initial, **initial))


def _xbar(s: Scenario, X0: np.ndarray) -> dict:
    """x̄2, x̄3 of the controller evaluated at the state X0 (its filter states included)."""
    f = controller_function(s.controller)
    ref = [*s.initial.reference, *s.reference.evaluate(0.0)]
    out = f(X0[0:3], X0[3:5], X0[5:7], ref, X0[10:18], s.gains.vector())
    names = f.name_out()
    return {n: np.asarray(out[names.index(n)], dtype=float).ravel() for n in ("xbar2", "xbar3")}


def test_without_filter_states_the_filters_start_on_their_inputs():
    s = Scenario.paper()
    X0 = initial_state(s)
    ini = s.initial
    ref = [*ini.reference, *s.reference.evaluate(0.0)]
    np.testing.assert_array_equal(X0[10:18], controller_initial_state(
        ini.robot, ini.wheel_velocity, ini.current, ref, ini.ahat, s.gains.vector()))
    xbar = _xbar(s, X0)
    # tolerance: the same expressions evaluated twice
    np.testing.assert_allclose(X0[X2F], xbar["xbar2"], rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(X0[X3F], xbar["xbar3"], rtol=1e-14, atol=1e-14)
    assert np.max(np.abs(X0[X3F])) > 1.0       # the default is not zero on the paper's start


def test_given_filter_states_are_used_as_they_are():
    X0 = initial_state(_with(x2f=(0.25, -0.5), x3f=(1.0, 2.0)))
    assert X0[X2F].tolist() == [0.25, -0.5] and X0[X3F].tolist() == [1.0, 2.0]
    # the rest of the state is the paper's
    paper = initial_state(Scenario.paper())
    keep = np.r_[0:10, 14:18]
    np.testing.assert_array_equal(X0[keep], paper[keep])


def test_x3f_alone_leaves_x2f_at_its_default():
    paper = initial_state(Scenario.paper())
    X0 = initial_state(_with(x3f=(0.0, 0.0)))
    np.testing.assert_array_equal(X0[X2F], paper[X2F])
    assert X0[X3F].tolist() == [0.0, 0.0]


def test_x2f_alone_evaluates_xbar3_at_the_given_x2f():
    """x̄3 depends on ẋ2f = (x̄2 − x2f)/τ2: its default follows the given x2f(0)."""
    paper = initial_state(Scenario.paper())
    x2f = tuple(paper[X2F] + np.array([0.3, -0.2]))
    s = _with(x2f=x2f, ahat=(1.0, 2.0, 0.0, 0.0))   # â ≠ 0: x̄3 sees ẋ2f through Φ1
    X0 = initial_state(s)
    assert X0[X2F].tolist() == list(x2f)
    np.testing.assert_allclose(X0[X3F], _xbar(s, X0)["xbar3"], rtol=1e-14, atol=1e-14)
    # and that is not the x̄3 of the default x2f(0) = x̄2(0)
    default = initial_state(_with(ahat=(1.0, 2.0, 0.0, 0.0)))
    assert np.max(np.abs(X0[X3F] - default[X3F])) > 1e-3


def test_x2f_equal_to_its_default_changes_nothing():
    paper = initial_state(Scenario.paper())
    X0 = initial_state(_with(x2f=tuple(paper[X2F])))
    # tolerance: x̄3 evaluated once more from the same numbers
    np.testing.assert_allclose(X0, paper, rtol=1e-14, atol=1e-14)


def test_backstepping_starts_without_filter_states():
    s = Scenario.paper().with_controller(kind="backstepping")
    X0 = initial_state(s)
    assert np.all(np.isfinite(X0))
    with pytest.raises(ValueError, match="no filters"):
        s.replace(initial=dataclasses.replace(s.initial, x2f=(0.0, 0.0)))


@pytest.mark.parametrize("initial", [{}, {"x2f": (0.5, -0.5)}, {"x3f": (1.0, 0.0)},
                                     {"x2f": (0.5, -0.5), "x3f": (1.0, 0.0)}])
def test_the_symbolic_xc0_agrees_with_the_numbers_and_its_gain_jacobian_with_differences(
        initial):
    import casadi as ca
    from dsclab.design.initial import initial_controller_state
    s = _with(ahat=(1.0, 2.0, 0.0, 0.0), **initial)
    g = ca.SX.sym("g", 17)
    xc = initial_controller_state(s, g)
    f = ca.Function("xc0", [g], [xc, ca.jacobian(xc, g)])
    g0 = s.gains.vector()
    value, jac = (np.asarray(v, dtype=float) for v in f(g0))
    np.testing.assert_allclose(value.ravel(), initial_state(s)[10:18], rtol=1e-14, atol=1e-14)
    h = 1e-6 * np.abs(g0)                   # relative steps: gamma4 is 1e-10
    fd = np.column_stack([
        (initial_state(s.replace(gains=s.gains.replace(**{n: g0[j] + h[j]})))[10:18]
         - initial_state(s.replace(gains=s.gains.replace(**{n: g0[j] - h[j]})))[10:18])
        / (2 * h[j]) for j, n in enumerate(s.gains.names())])
    # tolerance: central differences at relative step 1e-6 (truncation ~1e-12 relative,
    # rounding ~1e-10 / h); compared column by column in units of the column's scale
    scale = np.maximum(np.abs(fd).max(axis=0), 1e-300)
    np.testing.assert_allclose(jac / scale, fd / scale, rtol=0, atol=1e-5)
    if "x2f" in initial:
        assert not np.any(jac[0:2])          # a given x2f(0) does not move with the gains
    if "x3f" in initial:
        assert not np.any(jac[2:4])
    else:
        assert np.any(jac[2:4])


def test_initial_controller_state_refuses_backstepping():
    from dsclab.design.initial import initial_controller_state
    with pytest.raises(ValueError, match="no filters"):
        initial_controller_state(Scenario.paper().with_controller(kind="backstepping"))
