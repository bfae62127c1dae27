"""Actuator limits in the simulator: limit_activity, the clamp on every integrator, freezing,
the drive's current limit, the saturated fraction of the metrics and the batch runner."""

import dataclasses

import numpy as np
import pytest

from dsclab.design import Scenario
from dsclab.design.errors import ScenarioError
from dsclab.design.limits import THEOREM_NOTE, ActuatorLimits
from dsclab.design.sampling import SampledData
from dsclab.verify import simulate
from dsclab.verify.sim.limits import CURRENT_RTOL, limit_activity, saturated_fraction
from dsclab.verify.sim.metrics import trace_metrics
from dsclab.verify.sim.trace import Trace

U12 = ActuatorLimits(u_max=(12.0, 12.0))
FREEZE = ActuatorLimits(u_max=(12.0, 12.0), freeze_adaptation=True)


def _with(limits, *, name="paper-noise-free", **sim):
    return Scenario.load(name).replace(actuator=limits).with_simulation(**sim)


# --- limit_activity on constructed traces ---------------------------------------------------

def _trace(u, ia=None, dt=0.5):
    u = np.asarray(u, dtype=float)
    tr = Trace.empty(u.shape[1])
    tr.t[:] = np.arange(u.shape[1]) * dt
    tr.u[:] = u
    tr.x3[:] = 0.0 if ia is None else ia
    return tr


def test_limit_activity_counts_samples_time_and_intervals():
    s = Scenario.paper().replace(actuator=ActuatorLimits(u_max=(12, 10), i_max=(2, 2)))
    tr = _trace([[12, -12, 3, 0, 12, 12], [0, 0, 0, 0, 0, -10]],
                ia=[[0, 2.0, 2.05, 1.0, 0, 0], [0, 0, 0, 0, 0, 0]])
    act = limit_activity(tr, s)
    assert act["u1"]["samples"] == 4 and act["u1"]["intervals"] == 2
    assert act["u1"]["first_intervals"] == [[0.0, 1.0], [2.0, 2.5]]
    assert act["u1"]["time"] == 1.5                  # the last sample stands for no time
    assert act["u2"]["samples"] == 1 and act["u2"]["time"] == 0.0
    assert act["any_voltage"]["samples"] == 4
    assert act["ia1"]["samples"] == 2 and act["ia1"]["first_intervals"] == [[0.5, 1.5]]
    assert act["ia1"]["overshoot"] == pytest.approx(0.05, abs=1e-12)
    assert act["ia2"]["samples"] == 0 and act["ia2"]["first_intervals"] == []
    assert act["max_fraction"] == pytest.approx(4 / 6)


def test_limit_activity_does_not_count_values_just_inside_the_limit():
    s = Scenario.paper().replace(actuator=ActuatorLimits(u_max=(12, 12), i_max=(2, 2)))
    inside = 12.0 * (1 - 1e-6)                          # far beyond the 1e-9 tolerance
    tr = _trace([[inside, -inside], [0, 0]], ia=[[2 * (1 - 10 * CURRENT_RTOL)] * 2, [0, 0]])
    act = limit_activity(tr, s)
    assert act["u1"]["samples"] == 0 and act["ia1"]["samples"] == 0
    tr.u[0, 0] = 12.0
    tr.x3[0, 1] = 2.0
    act = limit_activity(tr, s)
    assert act["u1"]["samples"] == 1 and act["ia1"]["samples"] == 1


def test_only_the_limits_that_are_set_are_reported():
    tr = _trace([[12, 0], [0, 0]])
    act = limit_activity(tr, Scenario.paper().replace(actuator=ActuatorLimits(i_max=(1, 1))))
    assert "u1" not in act and "any_voltage" not in act and "ia1" in act
    assert saturated_fraction(tr, Scenario.paper().replace(actuator=U12)) == {"sat_u": 0.5}


# --- simulate -------------------------------------------------------------------------------

def test_simulate_clamps_u_and_records_the_limits():
    s = _with(U12, name="paper", duration=1.0)
    tr = simulate(s)
    assert np.max(np.abs(tr.u)) <= 12.0
    act = tr.meta["limits"]
    assert act["any_voltage"]["samples"] > 0 and act["u2"]["first_intervals"][0][0] == 0.0
    summary = tr.summary()
    assert summary["limits"] == act and summary["notes"] == [THEOREM_NOTE]
    assert summary["actuator"] == {"u_max": [12.0, 12.0]}
    free = simulate(s.replace(actuator=ActuatorLimits()))
    assert np.max(np.abs(free.u)) > 20.0 and "limits" not in free.meta


@pytest.mark.parametrize("integrator", ["rk4", "euler", "adaptive", "cvodes"])
def test_every_integrator_runs_the_clamped_loop(integrator):
    tr = simulate(_with(U12, duration=0.3, integrator=integrator))
    assert np.max(np.abs(tr.u)) <= 12.0
    assert tr.meta["limits"]["any_voltage"]["samples"] > 10


def test_sampled_data_discretizations_clamp_too():
    for disc in ("euler", "rk4"):
        tr = simulate(_with(U12, duration=0.3, integrator="rk4", discretization=disc))
        assert np.max(np.abs(tr.u)) <= 12.0 and tr.meta["limits"]["u2"]["samples"] > 10


def _saturated_interior(tr):
    """Samples k where k-1, k, k+1 are all at a voltage limit (every RK4 stage of the steps
    into and out of k sees the clamp)."""
    at = np.max(np.abs(tr.u), axis=0) >= 12.0
    return np.flatnonzero(at[:-2] & at[1:-1] & at[2:]) + 1


def test_freeze_holds_ahat_while_saturated_and_only_then():
    s = _with(FREEZE, duration=1.0, integrator="rk4")
    frozen, free = simulate(s), simulate(s.replace(actuator=U12))
    k = _saturated_interior(frozen)
    assert k.size > 10
    step = np.abs(np.diff(frozen.ahat, axis=1))
    assert np.all(step[:, k] == 0.0)                        # held while clamped
    assert np.any(np.abs(np.diff(free.ahat, axis=1))[:, k] > 0)   # the unfrozen copy moves
    after = np.flatnonzero(np.max(np.abs(frozen.u), axis=0) < 12.0)
    assert np.any(step[:, after[after < step.shape[1]]] > 0)   # and it adapts afterwards


def test_current_limit_with_the_adaptive_integrator_stays_at_the_limit():
    """The error control of DOP853 resolves the kink of the current limit: |i_a| ≤ i_max
    + 1e-6 A (seen: 3e-8 A over the paper-noise-free start), and the run agrees with cvodes."""
    lim = ActuatorLimits(i_max=(1.0, 1.0))
    tr = simulate(_with(lim, duration=2.0, integrator="adaptive"))
    assert np.max(np.abs(tr.x3)) <= 1.0 + 1e-6
    act = tr.meta["limits"]
    assert act["ia2"]["samples"] > 100 and act["ia2"]["overshoot"] <= 1e-6
    ref = simulate(_with(lim, duration=2.0, integrator="cvodes"))
    # both at rtol 1e-9: the posture agrees to 1e-6 m (seen ~1e-9)
    assert np.max(np.abs(tr.x1 - ref.x1)) <= 1e-6


def test_current_limit_with_rk4_overshoots_by_at_most_one_step_and_says_so():
    s = _with(ActuatorLimits(i_max=(1.0, 1.0)), duration=1.0, integrator="rk4")
    tr = simulate(s)
    over = tr.meta["limits"]["ia2"]["overshoot"]
    assert over == pytest.approx(np.max(np.abs(tr.x3[1])) - 1.0, abs=1e-15)
    free = simulate(s.replace(actuator=ActuatorLimits()))
    one_step = np.max(np.abs(np.diff(free.x3, axis=1)))        # largest increment per step
    assert 0 < over <= one_step
    assert np.max(np.abs(tr.x3)) < np.max(np.abs(free.x3))


def test_adaptive_integrator_copes_with_the_clamp_and_the_freeze():
    """Kinks (clamp) and switches (freeze) only cost rejected steps: the adaptive run agrees
    with cvodes to 1e-6 (both at rtol 1e-9)."""
    a = simulate(_with(FREEZE, duration=1.0, integrator="adaptive"))
    c = simulate(_with(FREEZE, duration=1.0, integrator="cvodes"))
    assert np.max(np.abs(a.x1 - c.x1)) <= 1e-6 and np.max(np.abs(a.ahat - c.ahat)) <= 1e-6
    assert a.meta["step_statistics"]["rejected"] > 0


def test_controller_lib_with_a_sampled_scenario_is_refused():
    s = Scenario.paper()
    s = s.replace(controller=dataclasses.replace(s.controller,
                                                 sampled=SampledData(sample_time=0.01)))
    with pytest.raises(ScenarioError, match="controller.sample_time"):
        simulate(s, controller_lib="libdsc.so")


# --- metrics --------------------------------------------------------------------------------

def test_trace_metrics_report_the_saturated_fraction_only_with_limits():
    s = _with(U12, name="paper", duration=1.0)
    tr = simulate(s)
    m = trace_metrics(tr)
    act = tr.meta["limits"]["any_voltage"]
    # the accumulator counts t_0..t_{N-1} over the duration; limit_activity all N samples
    assert m["sat_u"] == pytest.approx(act["time"] / 1.0, abs=2e-3)
    assert m["sat_u"] > 0 and "sat_ia" not in m
    free = trace_metrics(simulate(s.replace(actuator=ActuatorLimits())))
    assert "sat_u" not in free and "sat_ia" not in free


def test_batch_runner_reports_the_saturated_fraction_of_simulate():
    from dsclab.verify.sim.batch import BatchRunner
    s = _with(U12, name="paper", duration=2.0)
    row = BatchRunner.for_scenario(s).evaluate([s])[0]
    m = trace_metrics(simulate(s))
    # the same loop and accumulator: equal to round-off
    assert row["sat_u"] == pytest.approx(m["sat_u"], rel=1e-12)
    np.testing.assert_allclose(row["rms_S11"], m["rms_S11"], rtol=1e-9)
    plain = BatchRunner.for_scenario(s.replace(actuator=ActuatorLimits())).evaluate([s])[0]
    assert "sat_u" not in plain
