"""Closed-loop simulation: convergence, agreement of integrators, behaviour of the paper run."""

import numpy as np
import pytest
from dsclab.design.scenario import Scenario
from dsclab.verify.sim.errors import DivergenceError
from dsclab.verify.sim.simulation import initial_state, simulate


@pytest.fixture(scope="module")
def paper_run():
    return simulate(Scenario.load("paper-noise-free").with_simulation(integrator="rk4"))


def _S1_at(trace, times):
    return trace.sample(times)["S1"]


CHECK_TIMES = [5.0, 10.0, 30.0, 60.0]


@pytest.mark.slow
def test_rk4_converges_in_dt(paper_run):
    """RK4 at 1 ms agrees with 0.25 ms: S1 at 5, 10, 30, 60 s within 1e-5 (issue target)."""
    fine = simulate(Scenario.load("paper-noise-free").with_simulation(integrator="rk4",
                                                                        dt=0.00025))
    np.testing.assert_allclose(_S1_at(paper_run, CHECK_TIMES), _S1_at(fine, CHECK_TIMES),
                               rtol=0, atol=1e-5)


@pytest.mark.slow
def test_rk4_agrees_with_cvodes(paper_run):
    """Two independent integrators, cvodes at rtol 1e-10: S1 and the estimates agree to 1e-6."""
    cv = simulate(Scenario.load("paper-noise-free").with_simulation(integrator="cvodes"))
    # 1e-6 covers the RK4 truncation error at 1 ms (~1e-9 on S1) with a wide margin, while a
    # wrong stage, time shift or sign in either integrator would be off by >1e-3.
    np.testing.assert_allclose(paper_run.S1, cv.S1, rtol=0, atol=1e-6)
    np.testing.assert_allclose(paper_run.ahat, cv.ahat, rtol=1e-6, atol=1e-9)


def test_noise_free_paper_run_converges(paper_run):
    """The tracking error becomes small and stays bounded; u and â stay bounded."""
    t, S1 = paper_run.t, paper_run.S1
    last = t >= 55.0
    # After the last manoeuvre (straight line from 50 s), the error decays: the paper's
    # Fig. 2 reads S11(60) = 0.0115 ± 0.002 m, |S12(60)|, |S̄13(60)| ≈ 0.001; we allow 2x that
    # reading plus the 0.005 m S11 reading uncertainty as the band.
    assert abs(S1[0, -1] - 0.0115) < 0.005
    assert np.abs(S1[1, last]).max() < 0.005
    assert np.abs(S1[2, last]).max() < 0.02
    # decreasing over the final straight line
    mid = (t >= 50.0) & (t < 55.0)
    assert np.abs(S1[:, last]).max() < np.abs(S1[:, mid]).max()
    assert np.abs(paper_run.u).max() < 30.0          # volts; Fig. 3(a) peaks near ±13 V at t ≈ 0
    assert np.all(np.isfinite(paper_run.ahat))
    assert np.abs(paper_run.ahat).max() < 20.0


def test_initial_controller_state_is_the_virtual_control(paper_run):
    """x2f(0) = x̄2(0) and x3f(0) = x̄3(0), as (16), (23) prescribe."""
    np.testing.assert_allclose(paper_run.x2f[:, 0], paper_run.xbar2[:, 0], rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(paper_run.x3f[:, 0], paper_run.xbar3[:, 0], rtol=1e-14, atol=1e-14)


def test_initial_state_from_scenario():
    s = Scenario.paper()
    X0 = initial_state(s)
    np.testing.assert_array_equal(X0[:3], [1.5, 1.5, np.pi / 2])
    np.testing.assert_array_equal(X0[7:10], [2.0, 2.0, 0.0])


def test_noise_changes_the_run_and_seed_reproduces_it():
    base = Scenario.paper().with_simulation(duration=2.0)
    a = simulate(base)
    b = simulate(base)
    c = simulate(base.with_noise(True, seed=7))
    d = simulate(base.with_noise(False))
    np.testing.assert_array_equal(a.x1, b.x1)
    assert np.abs(a.x2 - c.x2).max() > 1e-6
    assert np.abs(a.x2 - d.x2).max() > 1e-6
    assert np.abs(d.tau_d).max() == 0.0
    assert np.std(a.tau_d[:, :-1]) == pytest.approx(np.sqrt(0.5), rel=0.05)


def test_divergence_is_detected_and_reported():
    """A far too large step makes RK4 blow up: reported with time and signal, no NaN trace."""
    s = Scenario.load("paper-noise-free").with_simulation(integrator="rk4", dt=0.03,
                                                          duration=5.0)
    with pytest.raises(DivergenceError) as info:
        simulate(s)
    err = info.value
    assert 0.0 < err.time < 5.0
    assert "[" in err.signal and "cvodes" in str(err)
    partial = err.partial
    assert partial.t[-1] < err.time
    for name in ("x1", "x2", "x3", "u", "S1", "ahat"):
        assert np.all(np.isfinite(getattr(partial, name))), name


def test_divergence_bound_is_configurable():
    """A bound below the normal signal range trips the detector on a healthy run."""
    s = Scenario.load("paper-noise-free").with_simulation(duration=1.0, max_abs=1.0)
    with pytest.raises(DivergenceError, match="exceeds the bound 1"):
        simulate(s)


def test_virtual_machine_matches_compiled_code():
    """CasADi's VM and the compiled C give the same rollout (same operations, same order)."""
    s = Scenario.load("paper-noise-free").with_simulation(integrator="rk4", duration=0.3)
    a = simulate(s)
    b = simulate(s, force_vm=True, chunk=100)
    assert a.meta["native"] and not b.meta["native"]
    # identical arithmetic up to compiler contraction/reassociation: 1e-12 relative
    np.testing.assert_allclose(a.x2, b.x2, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(a.u, b.u, rtol=1e-11, atol=1e-11)


def test_chunking_does_not_change_the_result():
    s = Scenario.load("paper").with_simulation(duration=0.5)
    a = simulate(s)
    b = simulate(s, chunk=64)  # 500 steps: 7 full chunks + a padded one
    np.testing.assert_array_equal(a.x1, b.x1)
    np.testing.assert_array_equal(a.u, b.u)


def test_first_bad_names_the_signal_and_column():
    """The detector reports the first bad column and the row's readable name; NaN says 'not finite'."""
    import sys
    sim = sys.modules["dsclab.verify.sim.simulation"]
    X = np.zeros((18, 5))
    Y = np.zeros((17, 5))
    Y[0, 3] = 2e6            # u1 too large at column 3
    X[5, 2] = np.nan          # ia1 not finite earlier, at column 2
    j, name, value = sim._first_bad(X, Y, 1e6)
    assert (j, name) == (2, "x3[0] (ia1)") and np.isnan(value)
    msg = str(DivergenceError(time=0.1, signal=name, value=value, bound=1e6, hint="h"))
    assert "is not finite" in msg and "x3[0] (ia1)" in msg
    X[5, 2] = 0.0
    assert sim._first_bad(X, Y, 1e6)[:2] == (3, "u[0] (u1)")


def test_the_first_bad_sample_is_an_output_before_the_next_state():
    """Column j of Y is sample start+j, of X sample start+j+1: a bad u at the same column
    is the earlier sample, so it is named and the partial trace stops before it."""
    import numpy as np

    from dsclab.verify.sim.simulation import X_NAMES, Y_NAMES, _first_bad
    X, Y = np.zeros((len(X_NAMES), 3)), np.zeros((len(Y_NAMES), 3))
    X[0, 1], Y[0, 1] = np.inf, -1e17
    assert _first_bad(X, Y, 1e6) == (1, Y_NAMES[0], -1e17)
    Y[0, 1] = 0.0
    assert _first_bad(X, Y, 1e6) == (1, X_NAMES[0], np.inf)


# --- the fields dsclab fit writes: filter initial states, the figure time offset ----------

def test_simulate_starts_from_the_given_filter_states_and_records_the_offset():
    import dataclasses
    from dsclab.verify.studies.paper_data import compare
    base = Scenario.load("paper-noise-free").with_simulation(duration=1.0, integrator="rk4")
    s = base.replace(initial=dataclasses.replace(base.initial, x3f=(0.0, 0.0)),
                     figure_time_offset=0.25)
    tr, plain = simulate(s), simulate(base)
    assert tr.x3f[:, 0].tolist() == [0.0, 0.0] and plain.x3f[:, 0].tolist() != [0.0, 0.0]
    # x3f(0) = 0 lowers the initial voltage spike (issue 15: 26 V -> 16 V on the paper run)
    assert np.max(np.abs(tr.u[:, 0])) < np.max(np.abs(plain.u[:, 0]))
    assert tr.meta["figure_time_offset"] == 0.25 and plain.meta["figure_time_offset"] == 0.0
    assert compare(tr).to_dict() == compare(tr, time_offset=0.25).to_dict()
    assert compare(tr).to_dict() != compare(tr, time_offset=0.0).to_dict()
