"""Run metrics: one definition, for recorded traces and for the batch runner."""

import numpy as np
import pytest
from dsclab.design import Scenario
from dsclab.verify import simulate
from dsclab.verify.sim.metrics import (
    METRICS,
    MetricOptions,
    finalize,
    initial_accumulator,
    trace_metrics,
)
from dsclab.verify.sim.trace import Trace


def _synthetic(n=201, T=20.0):
    tr = Trace.empty(n)
    tr.t[:] = np.linspace(0.0, T, n)
    for name in ("x1", "x2", "x3", "x2f", "x3f", "ahat", "ref", "S1", "S13", "S2", "S3",
                 "xbar2", "xbar3", "u", "tau_d"):
        getattr(tr, name)[:] = 0.0
    return tr


def test_metrics_of_a_known_signal():
    """S11 = 0.2 m before t = 5 s, 0.05 m after; u = (3, −4) V: rms, max, settle, energy."""
    tr = _synthetic()
    tr.S1[0] = np.where(tr.t < 5.0, 0.2, 0.05)
    tr.u[0], tr.u[1] = 3.0, -4.0
    tr.x3[1] = -2.5
    tr.ahat[2, -1] = 7.0
    m = trace_metrics(tr, MetricOptions(t0=10.0, band=0.1))
    assert m["rms_S11"] == pytest.approx(0.05, rel=1e-12)
    assert m["max_S11"] == pytest.approx(0.05, rel=1e-12)
    assert m["settle_time"] == pytest.approx(4.9, rel=1e-12)     # last sample outside the band
    assert m["max_u"] == 4.0 and m["max_ia"] == 2.5
    assert m["energy"] == pytest.approx(25.0 * 20.0, rel=1e-12)   # Σ uᵀu dt over 200 samples
    assert m["ahat3"] == 7.0 and m["diverged"] == 0.0


def test_divergence_is_flagged_with_its_time():
    tr = _synthetic()
    tr.x2[0, 120:] = np.nan
    m = trace_metrics(tr)
    assert m["diverged"] == 1.0 and m["diverged_time"] == pytest.approx(tr.t[120], rel=1e-12)
    assert np.isnan(m["rms_S11"])
    tr2 = _synthetic()
    tr2.x3[0, 50] = 2e6                                           # beyond max_abs = 1e6
    assert trace_metrics(tr2)["diverged"] == 1.0


def test_finalize_order_and_options():
    a = initial_accumulator(np.zeros(18))
    assert list(finalize(a, duration=60.0, t0=20.0)) == list(METRICS)
    with pytest.raises(ValueError, match="band"):
        MetricOptions(band=-1.0)


def test_batch_runner_equals_trace_metrics_bit_for_bit():
    """The compiled batch (two parameter sets, with disturbance) = simulate + trace_metrics."""
    from dsclab.verify.sim.batch import BatchRunner
    s = Scenario.paper().with_simulation(duration=25.0)
    other = s.replace(gains=s.gains.replace(k2=5.0, tau3=0.02)).with_noise(True, seed=3)
    rows = BatchRunner.for_scenario(s).evaluate([s, other], workers=2)
    for scen, row in zip((s, other), rows):
        ref = trace_metrics(simulate(scen))
        for k in METRICS:
            if k == "diverged_time":
                continue
            assert row[k] == ref[k], (k, row[k], ref[k])
    assert rows[0]["rms_S11"] != rows[1]["rms_S11"]


def test_batch_runner_flags_a_diverging_gain_set_and_simulate_agrees():
    """γ3 = 10 blows up within the first steps: flagged, with the time simulate() reports."""
    from dsclab.verify.sim.batch import BatchRunner
    from dsclab.verify.sim.errors import DivergenceError
    s = Scenario.paper().with_simulation(duration=20.0)
    bad = s.replace(gains=s.gains.replace(gamma3=10.0))
    good, wild = BatchRunner.for_scenario(s).evaluate([s, bad])
    assert good["diverged"] == 0.0 and wild["diverged"] == 1.0 and np.isnan(wild["max_u"])
    with pytest.raises(DivergenceError) as info:
        simulate(bad)
    assert wild["diverged_time"] == pytest.approx(info.value.time, abs=2 * s.simulation.dt)
