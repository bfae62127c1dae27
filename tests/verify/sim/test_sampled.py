"""Sampled-data simulation (dsclab.verify.sim.sampled) and its sensors (dsclab.verify.sim.sensors)."""

import dataclasses
import math

import numpy as np
import pytest
from dsclab.design.discrete import controller_step_function
from dsclab.design.sampling import SampledData
from dsclab.design.scenario import Scenario
from dsclab.verify.sim.errors import DivergenceError
from dsclab.verify.sim.sampled import simulate_sampled
from dsclab.verify.sim.sensors import (
    SensorModel,
    encoder_counts,
    encoder_velocity,
    quantize_current,
    sensor_noise,
)
from dsclab.verify.sim.simulation import simulate
from dsclab.verify.sim.trace import SIGNALS


def _sampled(scenario, **options):
    return scenario.with_controller(sampled=SampledData(**options))


@pytest.fixture(scope="module")
def paper3():
    """The paper scenario (disturbance on) over 3 s."""
    return Scenario.paper().with_simulation(duration=3.0)


def test_sample_time_dt_reproduces_simulate_rk4(paper3):
    """T_s = dt, ideal sensors: the same closed loop as simulate() with discretization rk4."""
    ref = simulate(paper3.with_simulation(discretization="rk4"))
    tr = simulate_sampled(_sampled(paper3, sample_time=paper3.simulation.dt))
    for name in SIGNALS:
        # same arithmetic in a different compiled function: round-off only (seen: 0 exactly)
        np.testing.assert_allclose(getattr(tr, name), getattr(ref, name), rtol=0, atol=1e-12,
                                   err_msg=name)
    assert tr.meta["sample_time"] == paper3.simulation.dt and tr.meta["substeps"] == 1


def test_simulate_dispatches_to_sampled(paper3):
    s = _sampled(paper3, sample_time=0.01)
    a, b = simulate(s), simulate_sampled(s)
    assert a.meta["sample_time"] == 0.01 and a.meta["delay"] is False
    np.testing.assert_array_equal(a.x1, b.x1)


def _step_u(trace, scenario, k_col, ts):
    """u of the controller step evaluated on the trace's own samples (ideal sensors)."""
    f = controller_step_function(discretization="rk4", options=scenario.controller)
    xc = np.concatenate([trace.x2f[:, k_col], trace.x3f[:, k_col], trace.ahat[:, k_col]])
    out = f(trace.x1[:, k_col], trace.x2[:, k_col], trace.x3[:, k_col], trace.ref[:, k_col],
            xc, scenario.gains.vector(), ts)
    return np.asarray(out[0]).ravel()


@pytest.mark.parametrize("delay", [False, True])
def test_u_held_and_delayed_by_one_sample(paper3, delay):
    """u is constant over each sample; with delay it is the step's output one sample earlier."""
    ts, m = 0.01, 10
    s = _sampled(paper3, sample_time=ts, delay=delay)
    tr = simulate_sampled(s)
    for k in range(5):
        block = tr.u[:, k * m:(k + 1) * m]
        np.testing.assert_array_equal(block, block[:, [0] * m])      # zero-order hold
        np.testing.assert_array_equal(tr.ahat[:, k * m:(k + 1) * m],
                                      tr.ahat[:, [k * m] * m])       # xc held too
    for k in (1, 2, 7, 50):
        now = _step_u(tr, s, k * m, ts)
        before = _step_u(tr, s, (k - 1) * m, ts)
        expected, other = (before, now) if delay else (now, before)
        # one step, same inputs: round-off only; the other sample's u differs by > 1e-3
        np.testing.assert_allclose(tr.u[:, k * m], expected, rtol=0, atol=1e-10)
        assert np.max(np.abs(tr.u[:, k * m] - other)) > 1e-6
    if delay:
        np.testing.assert_array_equal(tr.u[:, :m], 0.0)   # nothing computed yet over [t0, t1)
    assert tr.meta["delay"] is delay


def test_encoder_formula_on_a_constructed_case():
    """Counts floor(φN/2π); velocity 2πΔc/(N T_s); the first sample assumes φ_{-1} = -x2(0)T_s."""
    N, ts = 500, 0.02
    model = SensorModel(SampledData(sample_time=ts, encoder_counts=N, current_resolution=0.05),
                        seed=0, n_samples=3)
    x2 = np.array([3.0, -1.7])
    phis = [np.array([0.0, 0.0]), np.array([0.061, -0.035]), np.array([0.13, -0.069])]
    prev = np.floor((phis[0] - x2 * ts) * N / (2 * math.pi))
    for k, phi in enumerate(phis):
        got, cur = model.measure(k, x2=x2, x3=np.array([0.124, -0.376]), phi=phi)
        c = np.floor(phi * N / (2 * math.pi))
        np.testing.assert_allclose(got, 2 * math.pi * (c - prev) / (N * ts), rtol=1e-15)
        np.testing.assert_allclose(cur, [0.1, -0.4], rtol=0, atol=1e-15)
        prev = c
    assert encoder_counts(2 * math.pi * 7.5 / N, N) == 7.0
    assert encoder_velocity(9.0, 7.0, counts=N, sample_time=ts) == pytest.approx(
        4 * math.pi / (N * ts), rel=1e-15)
    assert quantize_current(0.074, 0.05) == pytest.approx(0.05, rel=1e-15)


def test_quantization_reaches_the_loop(paper3):
    """Encoder counts and current resolution change the run, the more the coarser they are.

    An encoder measures the mean velocity over the last sample, not x2(t_k), so even a
    near-ideal encoder (2**30 counts) differs from exact measurements; halving its
    resolution changes the run by far less than 4096 counts and a 0.01 A sensor do.
    """
    def run(**sensors):
        return simulate_sampled(_sampled(paper3, sample_time=0.01, **sensors))
    fine, finer = run(encoder_counts=2**30), run(encoder_counts=2**29)
    coarse = run(encoder_counts=4096, current_resolution=0.01)
    d_fine = np.max(np.abs(fine.S1 - finer.S1))
    d_coarse = np.max(np.abs(coarse.S1 - fine.S1))
    assert d_fine < 1e-6 and d_coarse > 100 * d_fine
    assert coarse.meta["sensors"]["encoder_counts"] == 4096
    assert coarse.meta["sensors"]["posture"] == "exact"


def test_noise_reproducible_and_seeded(paper3):
    s = _sampled(paper3, sample_time=0.01, velocity_noise=0.2, current_noise=0.05)
    a, b = simulate_sampled(s), simulate_sampled(s)
    np.testing.assert_array_equal(a.x2, b.x2)
    other = s.replace(disturbance=dataclasses.replace(s.disturbance, seed=1))
    c = simulate_sampled(other)
    assert np.max(np.abs(c.x2 - a.x2)) > 1e-6
    quiet = simulate_sampled(_sampled(paper3, sample_time=0.01))
    np.testing.assert_array_equal(quiet.tau_d, a.tau_d)   # its own stream: τ_d unchanged
    assert np.max(np.abs(quiet.x2 - a.x2)) > 1e-6
    table = sensor_noise(s.controller.sampled, seed=0, n_samples=4)
    np.testing.assert_array_equal(table, sensor_noise(s.controller.sampled, seed=0, n_samples=4))
    assert not np.array_equal(table, sensor_noise(s.controller.sampled, seed=1, n_samples=4))


def test_duration_not_a_multiple_of_the_sample_time():
    s = _sampled(Scenario.load("paper-noise-free").with_simulation(duration=0.505),
                 sample_time=0.01)
    tr = simulate_sampled(s)
    assert tr.t.size == 506 and np.isfinite(tr.u).all() and np.isfinite(tr.ahat).all()
    np.testing.assert_array_equal(tr.u[:, 500:], tr.u[:, [500] * 6])


def test_divergence_names_the_sample_time():
    s = _sampled(Scenario.load("paper-noise-free").with_simulation(duration=10.0),
                 sample_time=0.2)
    with pytest.raises(DivergenceError, match="controller.sample_time") as info:
        simulate_sampled(s)
    exc = info.value
    assert 0 < exc.time <= 10.0
    assert exc.partial is not None and exc.partial.t.size == round(exc.time / 0.001)
    assert exc.partial.meta["diverged"]["signal"] == exc.signal


def test_refuses_a_continuous_scenario():
    with pytest.raises(ValueError, match="sample_time"):
        simulate_sampled(Scenario.paper())


def test_actuator_limits_reach_the_sampled_loop(paper3):
    """u_max = 12 V: the step's clamp holds every sample of u, and meta records the activity."""
    from dsclab.design.limits import ActuatorLimits
    s = _sampled(paper3, sample_time=0.01).replace(actuator=ActuatorLimits(u_max=(12.0, 12.0)))
    tr = simulate_sampled(s)
    assert np.max(np.abs(tr.u)) <= 12.0 * (1 + 1e-12)
    free = simulate_sampled(_sampled(paper3, sample_time=0.01))
    assert np.max(np.abs(free.u)) > 20.0                 # the unclamped run asks for more
    assert tr.meta["limits"]["u2"]["fraction"] > 0 and "limits" not in free.meta


def test_virtual_machine_gives_the_compiled_run():
    s = _sampled(Scenario.paper().with_simulation(duration=0.2), sample_time=0.01,
                 encoder_counts=4096)
    vm, native = simulate_sampled(s, force_vm=True), simulate_sampled(s)
    assert vm.meta["native"] is False
    # same expressions evaluated by CasADi's VM and by the compiled C: round-off only
    np.testing.assert_allclose(vm.x1, native.x1, rtol=0, atol=1e-12)
    np.testing.assert_allclose(vm.u, native.u, rtol=0, atol=1e-9)
