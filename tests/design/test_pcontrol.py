"""python-control closed loop: block signals, wiring, and agreement with the compiled simulator."""

import subprocess
import sys

import control
import numpy as np
import pytest

from dsclab.design.functions import (Y_LAYOUT, closed_loop_function, controller_function,
                                     reference_derivatives)
from dsclab.design.initial import initial_state
from dsclab.design.params import Gains, PhysicalParams
from dsclab.design.pcontrol import (DSC_OUTPUTS, DSC_STATES, PARAMS, REFERENCE_DERIVATIVES,
                                    REFERENCE_OUTPUTS, ROBOT_INPUTS, ROBOT_STATES,
                                    ClosedLoopSystem, backstepping_controller_system,
                                    closed_loop_system, dsc_system, reference_system,
                                    robot_system, simulate_with_control)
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
    assert cl.input_labels == ["tau_d1", "tau_d2"]
    assert cl.output_labels == list(DSC_OUTPUTS)
    assert cl.nstates == 18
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
        np.testing.assert_allclose(cl.to_layout(cl.dynamics(t, x, tau_d)), Xdot,
                                   rtol=1e-12, atol=1e-12)
        y = cl.output(t, x, tau_d)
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


# --- the closed loop as a python-control system -----------------------------------------

#: A short run: 0.5 s on a 10 ms grid, loose tolerances (the tests compare runs of it).
T_SHORT = np.linspace(0.0, 0.5, 51)
FAST = {"solve_ivp_method": "LSODA", "solve_ivp_kwargs": {"rtol": 1e-8, "atol": 1e-10}}


@pytest.fixture(scope="module")
def cl(scenario):
    return closed_loop_system(scenario)


def _run(cl, params=None, x0=None):
    x0 = cl.initial_state(params=params) if x0 is None else x0
    return control.input_output_response(cl, T_SHORT, 0.0, x0, params=params, **FAST)


def test_closed_loop_is_a_python_control_system(cl):
    assert isinstance(cl, ClosedLoopSystem) and isinstance(cl, control.InterconnectedSystem)
    assert cl.system is cl and cl.name == "closed_loop"
    assert cl.state_labels[:7] == [f"robot_{s}" for s in ROBOT_STATES]
    assert set(cl.params) == set(PARAMS) == set(Gains.names()) | set(PhysicalParams.names())
    assert cl.params["k2"] == 3.0 and cl.params["ra1"] == cl.scenario.physical.ra1
    # python-control's copy keeps the class, the helpers and the callable state_index
    cp = cl.copy()
    assert type(cp) is ClosedLoopSystem and cp.state_index("dsc_ahat1") == 11
    np.testing.assert_array_equal(cp.to_layout(cp.x0), cl.to_layout(cl.x0))
    with pytest.raises(ValueError, match="state label.*'robot_z'"):
        cl.state_index("robot_z")


def test_response_signals_are_named(cl):
    resp = _run(cl)
    assert isinstance(resp, control.TimeResponseData)
    assert resp.output_labels == list(DSC_OUTPUTS) and resp.state_labels == cl.state_labels
    np.testing.assert_array_equal(resp.outputs["S11"], resp.outputs[2])
    np.testing.assert_array_equal(resp.states["dsc_ahat1"], resp.states[cl.state_index["dsc_ahat1"]])
    assert resp.outputs["S11"][0] == 0.5


def test_a_named_gain_changes_the_run(cl, scenario):
    """params={'k2': 6.0} reaches the controller: the run equals the loop built with k2 = 6."""
    base, k2 = _run(cl), _run(cl, {"k2": 6.0})
    assert np.abs(k2.outputs - base.outputs).max() > 1e-2
    other = closed_loop_system(scenario.replace(gains=scenario.gains.replace(k2=6.0)))
    np.testing.assert_array_equal(cl.initial_state(params={"k2": 6.0}), other.x0)
    np.testing.assert_allclose(k2.outputs, _run(other).outputs, rtol=0, atol=1e-12)
    # python-control starts every call from the defaults again
    np.testing.assert_array_equal(_run(cl).outputs, base.outputs)


@pytest.mark.parametrize("kind", ["dsc", "backstepping"])
@pytest.mark.parametrize("name, value", [("k1", 4.0), ("gamma1", 12.0), ("ra1", 2.0),
                                         ("n2", 50.0), ("k4", 7.0)])
def test_each_named_param_reaches_its_block(scenario, rng, kind, name, value):
    """Ẋ and y with params={name: value} equal those of the loop built with that value."""
    s = scenario.with_controller(kind=kind)
    cl = closed_loop_system(s)
    field = "gains" if name in Gains.names() else "physical"
    other = closed_loop_system(s.replace(**{field: getattr(s, field).replace(**{name: value})}))
    x, u, t = cl.x0 + 0.1 * rng.standard_normal(cl.nstates), rng.standard_normal(2), 3.0
    moved = cl.dynamics(t, x, u, params={name: value})
    np.testing.assert_allclose(moved, other.dynamics(t, x, u), rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(cl.output(t, x, u, params={name: value}), other.output(t, x, u),
                               rtol=1e-13, atol=1e-13)
    assert np.abs(moved - cl.dynamics(t, x, u)).max() > 1e-9


@pytest.mark.parametrize("kind", ["dsc", "backstepping"])
def test_every_named_param_is_read(scenario, rng, kind):
    """Each name moves Ẋ or y, but the disturbance bounds (not in the model) and the filters'
    time constants for backstepping (no filters)."""
    cl = closed_loop_system(scenario.with_controller(kind=kind))
    u = rng.standard_normal(2)
    # a random state, and X(0) with random estimates: there the filters sit on their inputs,
    # so the quadratic term of â4's law is 0 and σ4's term is not lost below its rounding
    ahat = [cl.state_index[f"{kind}_ahat{i}"] for i in range(1, 5)]
    x_rand, x_est = cl.x0 + 0.1 * rng.standard_normal(cl.nstates), cl.x0.copy()
    x_est[ahat] = rng.uniform(0.5, 1.0, 4)

    def f(params=None):
        params = {"gamma4": 1.0, **(params or {})}   # the paper's 1e-10 hides σ4 too
        return np.concatenate([g(3.0, x, u, params=params) for x in (x_rand, x_est)
                               for g in (cl.dynamics, cl.output)])

    base = f()
    inert = {n for n in PARAMS if np.array_equal(f({n: 1.1 * cl.params[n]}), base)}
    assert inert == ({"dm1", "dm2"} | ({"tau2", "tau3"} if kind == "backstepping" else set()))


@pytest.mark.parametrize("call", ["input_output_response", "linearize", "find_eqpt", "dynamics"])
def test_an_unknown_param_is_refused_by_every_entry(cl, call):
    bad = {"k2": 6.0, "k22": 6.0}
    with pytest.raises(ValueError, match=r"params\['k22'\]: expected one of k1, k2, .* dm2 "
                                         r"\(unknown parameter\)"):
        if call == "input_output_response":
            control.input_output_response(cl, T_SHORT, 0.0, cl.x0, params=bad)
        elif call == "linearize":
            control.linearize(cl, cl.x0, [0.0, 0.0], params=bad)
        elif call == "find_eqpt":
            control.find_eqpt(cl, cl.x0, [0.0, 0.0], params=bad)
        else:
            cl.dynamics(0.0, cl.x0, [0.0, 0.0], params=bad)


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -np.inf, "6", True, [6.0]])
def test_a_non_finite_or_non_number_param_is_refused(cl, value):
    with pytest.raises(ValueError, match=r"params\['k2'\]: expected a finite number"):
        control.input_output_response(cl, T_SHORT, 0.0, cl.x0, params={"k2": value})


def test_initial_state_by_label_block_or_vector(cl, scenario):
    np.testing.assert_array_equal(cl.initial_state(), cl.x0)
    np.testing.assert_array_equal(cl.to_layout(cl.x0), initial_state(scenario))
    x = cl.initial_state({"robot_x": 1.0, "dsc_ahat2": 0.5, "reference": [0.0, 1.0, 0.2]})
    changed = {cl.state_labels[i] for i in np.flatnonzero(x != cl.x0)}
    assert changed == {"robot_x", "dsc_ahat2", "reference_x_r", "reference_y_r",
                       "reference_theta_r"}
    assert x[cl.state_index["robot_x"]] == 1.0 and x[-3:].tolist() == [0.0, 1.0, 0.2]
    np.testing.assert_array_equal(cl.initial_state(list(x)), x)
    # a dict x0 starts a run as python-control's vector does
    np.testing.assert_array_equal(_run(cl, x0=cl.initial_state({"robot_x": 1.0})).states[0, 0],
                                  1.0)


@pytest.mark.parametrize("x0, match", [
    (np.zeros(7), r"x0: expected 18 values ordered as state_labels, got 7"),
    (np.zeros(19), r"x0: expected 18 values .* got 19"),
    (np.r_[np.zeros(17), np.nan], r"x0: expected finite values"),
    ({"robot_z": 1.0}, r"x0\['robot_z'\]: expected a state label or block name"),
    ({"robot": [1.0, 2.0]}, r"x0\['robot'\]: expected 7 values, got 2"),
    ({"robot_x": np.inf}, r"x0\['robot_x'\]: expected finite values"),
])
def test_a_bad_initial_state_is_refused(cl, x0, match):
    with pytest.raises(ValueError, match=match):
        cl.initial_state(x0)


def test_linearize_equals_that_of_the_plain_interconnection(cl, scenario):
    """control.linearize on the object gives the A, B of the former cl.system (interconnect)."""
    blocks = [robot_system(scenario), dsc_system(scenario), reference_system(scenario)]
    plain = control.interconnect(blocks, inputs=["tau_d1", "tau_d2"], outputs=list(DSC_OUTPUTS))
    assert plain.state_labels == cl.state_labels
    lin, ref = control.linearize(cl, cl.x0, [0.0, 0.0]), control.linearize(plain, cl.x0, [0, 0])
    np.testing.assert_array_equal(lin.A, ref.A)
    np.testing.assert_array_equal(lin.B, ref.B)
    moved = control.linearize(cl, cl.x0, [0.0, 0.0], params={"k2": 6.0})
    assert np.abs(moved.A - lin.A).max() > 1.0


# python-control counts the outputs as constraints even when no y0 is given (it does not use them)
@pytest.mark.filterwarnings("ignore:number of constraints:UserWarning")
@pytest.mark.parametrize("params", [None, {"k2": 6.0}])
def test_find_eqpt_puts_the_filters_on_their_inputs(cl, params):
    """With everything else held, the filters' equilibrium is x̄2, x̄3: their X(0)."""
    filters = [cl.state_index[f"dsc_{n}"] for n in ("x2f1", "x2f2", "x3f1", "x3f2")]
    held = [i for i in range(cl.nstates) if i not in filters]
    guess = cl.initial_state({f"dsc_{n}": 0.0 for n in ("x2f1", "x2f2", "x3f1", "x3f2")},
                             params=params)
    xeq, ueq = control.find_eqpt(cl, guess, [0.0, 0.0], ix=held, iu=[0, 1], idx=filters,
                                 params=params)
    np.testing.assert_allclose(xeq, cl.initial_state(params=params), rtol=0, atol=1e-9)


def test_simulate_with_control_takes_named_params(scenario):
    s = scenario.with_simulation(duration=0.5)
    tr = simulate_with_control(s, t_eval=T_SHORT, rtol=1e-8, atol=1e-10, params={"k2": 6.0})
    other = s.replace(gains=s.gains.replace(k2=6.0))
    ref = simulate_with_control(other, t_eval=T_SHORT, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(tr.S1, ref.S1, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="k22"):
        simulate_with_control(s, t_eval=T_SHORT, params={"k22": 1.0})
