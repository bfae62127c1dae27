"""python-control closed loop: block signals, wiring, and agreement with the compiled simulator."""

import subprocess
import sys

import numpy as np
import pytest

from dsclab.design.functions import (Y_LAYOUT, closed_loop_function, controller_function,
                                     reference_derivatives)
from dsclab.design.initial import initial_state
from dsclab.design.pcontrol import (DSC_OUTPUTS, DSC_STATES, REFERENCE_DERIVATIVES,
                                    REFERENCE_OUTPUTS, ROBOT_INPUTS, ROBOT_STATES,
                                    backstepping_controller_system, closed_loop_system,
                                    dsc_system, reference_system, robot_system,
                                    simulate_with_control)
from dsclab.design.scenario import Scenario
from dsclab.verify.sim.simulation import parameter_vector, simulate

#: The issue's bound on |ΔS1| between the two integrators (measured: about 1.5e-9).
S1_ATOL = 1e-4


@pytest.fixture(scope="module")
def scenario():
    return Scenario.load("paper-noise-free")


@pytest.fixture(scope="module")
def paper_run(scenario):
    return simulate(scenario)


@pytest.fixture(scope="module")
def control_run(scenario):
    return simulate_with_control(scenario, rtol=1e-10, atol=1e-12, method="LSODA")


def test_block_signal_names(scenario):
    robot, dsc, ref = robot_system(scenario), dsc_system(scenario), reference_system(scenario)
    assert robot.state_labels == robot.output_labels == list(ROBOT_STATES)
    assert robot.input_labels == list(ROBOT_INPUTS) == ["u1", "u2", "tau_d1", "tau_d2"]
    assert dsc.state_labels == list(DSC_STATES)
    assert dsc.input_labels == list(ROBOT_STATES + REFERENCE_OUTPUTS)
    assert dsc.output_labels == list(DSC_OUTPUTS) == ["u1", "u2", "S11", "S12", "Sbar13"]
    assert ref.ninputs == 0 and ref.state_labels == ["x_r", "y_r", "theta_r"]
    assert ref.output_labels == ["x_r", "y_r", "theta_r", "v_r", "omega_r", "vdot_r"]
    bs = backstepping_controller_system(scenario)
    assert bs.input_labels == list(ROBOT_STATES + REFERENCE_OUTPUTS + REFERENCE_DERIVATIVES)
    assert bs.output_labels == dsc.output_labels and bs.state_labels == dsc.state_labels


def test_closed_loop_signals_and_initial_state(scenario):
    cl = closed_loop_system(scenario)
    assert cl.system.input_labels == ["tau_d1", "tau_d2"]
    assert cl.system.output_labels == list(DSC_OUTPUTS)
    assert cl.system.nstates == 18
    np.testing.assert_array_equal(cl.to_layout(cl.x0), initial_state(scenario))
    np.testing.assert_array_equal(cl.from_layout(cl.to_layout(cl.x0)), cl.x0)


@pytest.mark.parametrize("kind", ["dsc", "backstepping"])
def test_interconnection_equals_closed_loop_function(scenario, rng, kind):
    """Ẋ and (u, S1) of the connected blocks equal those of closed_loop_function (wiring check)."""
    s = scenario.with_controller(kind=kind)
    cl = closed_loop_system(s)
    f = closed_loop_function(s.reference, s.controller)
    p = parameter_vector(s)
    X0 = initial_state(s)
    for _ in range(5):
        t = rng.uniform(0.0, 60.0)
        X = X0 + 0.1 * rng.standard_normal(X0.size)
        tau_d = rng.standard_normal(2)
        Xdot, Y = (np.asarray(v).ravel() for v in f(t, X, p, tau_d))
        x = cl.from_layout(X)
        np.testing.assert_allclose(cl.to_layout(cl.system.dynamics(t, x, tau_d)), Xdot,
                                   rtol=1e-12, atol=1e-12)
        y = cl.system.output(t, x, tau_d)
        np.testing.assert_allclose(y[:2], Y[Y_LAYOUT["u"]], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(y[2:], Y[Y_LAYOUT["S1"]], rtol=1e-12, atol=1e-12)


def test_reference_derivative_outputs(scenario):
    ref = reference_system(scenario, derivatives=True)
    hi = reference_derivatives(scenario.reference)
    for t in (2.5, 17.0, 33.3):
        y = ref.output(t, [0.0, 0.0, 0.0], [])
        np.testing.assert_allclose(y[6:], np.asarray(hi(t)).ravel(), rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(y[3:6], scenario.reference.evaluate(t), rtol=1e-12,
                                   atol=1e-14)


def test_agrees_with_simulate_over_the_paper_run(paper_run, control_run):
    """60 s noise-free paper run: solve_ivp (LSODA, rtol 1e-10) vs compiled RK4 at 1 ms."""
    np.testing.assert_array_equal(control_run.t, paper_run.t)
    np.testing.assert_allclose(control_run.S1, paper_run.S1, rtol=0, atol=S1_ATOL)
    # the estimates too (states of the dsc block)
    ahat = np.vstack([control_run.state(f"dsc_ahat{i}") for i in range(1, 5)])
    np.testing.assert_allclose(ahat, paper_run.ahat, rtol=1e-6, atol=1e-9)


@pytest.mark.slow
def test_agrees_with_simulate_dop853(scenario, paper_run):
    """An explicit high-order integrator (DOP853) gives the same 60 s run (about 16 s)."""
    tr = simulate_with_control(scenario, rtol=1e-10, atol=1e-12, method="DOP853")
    np.testing.assert_allclose(tr.S1, paper_run.S1, rtol=0, atol=S1_ATOL)


def test_agreement_detects_a_different_gain(scenario, paper_run):
    """The comparison can fail: k2 = 3.3 instead of 3 moves S1 by much more than 1e-4."""
    other = scenario.replace(gains=scenario.gains.replace(k2=3.3)).with_simulation(duration=10.0)
    tr = simulate_with_control(other, rtol=1e-8, atol=1e-10)
    assert np.abs(tr.S1 - paper_run.S1[:, :tr.t.size]).max() > 100 * S1_ATOL


def test_backstepping_agrees_with_simulate(scenario):
    s = scenario.with_controller(kind="backstepping").with_simulation(duration=10.0)
    ref = simulate(s)
    tr = simulate_with_control(s, rtol=1e-10, atol=1e-12)
    assert tr.controller == "backstepping" and tr.labels[7] == "backstepping_x2f1"
    np.testing.assert_allclose(tr.S1, ref.S1, rtol=0, atol=S1_ATOL)


def test_controller_option_overrides_the_scenario(scenario):
    assert closed_loop_system(scenario, controller="backstepping").controller == "backstepping"
    bs = scenario.with_controller(kind="backstepping")
    assert closed_loop_system(bs).controller == "backstepping"
    assert closed_loop_system(bs, controller="dsc").controller == "dsc"
    with pytest.raises(ValueError, match="controller"):
        closed_loop_system(scenario, controller="pid")


def test_backstepping_block_is_finite_at_the_all_zero_input(scenario):
    """python-control's first pass evaluates every block at zero: no 0/0 there; NaNs propagate."""
    bs = backstepping_controller_system(scenario)
    xc = np.zeros(8)
    assert np.all(np.isfinite(bs.output(0.0, xc, np.zeros(17))))
    u = np.zeros(17)
    u[3] = np.nan
    assert np.isnan(bs.output(0.0, xc, u)).any()


def test_dsc_block_is_the_controller_function(scenario, rng):
    dsc = dsc_system(scenario)
    f = controller_function(scenario.controller)
    g = scenario.gains.vector()
    for _ in range(3):
        meas, ref, xc = rng.standard_normal(7), rng.standard_normal(6), rng.standard_normal(8)
        out = dict(zip(f.name_out(), f(meas[:3], meas[3:5], meas[5:7], ref, xc, g)))
        np.testing.assert_allclose(dsc.dynamics(0.0, xc, np.r_[meas, ref]),
                                   np.asarray(out["xc_dot"]).ravel(), rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(dsc.output(0.0, xc, np.r_[meas, ref]),
                                   np.r_[np.asarray(out["u"]).ravel(),
                                         np.asarray(out["S1"]).ravel()], rtol=1e-13, atol=1e-13)


def test_design_does_not_import_verify():
    code = ("import sys, dsclab.design.pcontrol; "
            "print(any(m.startswith('dsclab.verify') for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
