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


def test_late_peaks_and_their_times_beside_the_initial_spike():
    """u: a 30 V spike at t = 0 and a 6 V bump at t = 15 s; i_a: 4 A at 0.1 s, 2 A at 12 s."""
    from dsclab.verify.sim.metrics import PEAK_TIMES, UNITS
    tr = _synthetic()                                  # dt = 0.1 s, 201 samples over 20 s
    tr.u[0, 0] = 30.0
    tr.u[1, 150] = -6.0                               # t = 15 s
    tr.u[0, 170] = 5.0
    tr.x3[0, 1] = 4.0                                 # state at t = 0.1 s
    tr.x3[1, 120] = -2.0                              # t = 12 s
    m = trace_metrics(tr, MetricOptions(t0=10.0))
    assert (m["max_u"], m["t_max_u"]) == (30.0, 0.0)
    assert m["max_u_late"] == 6.0 and m["t_max_u_late"] == pytest.approx(15.0, rel=1e-12)
    assert m["max_ia"] == 4.0 and m["t_max_ia"] == pytest.approx(0.1, rel=1e-12)
    assert m["max_ia_late"] == 2.0 and m["t_max_ia_late"] == pytest.approx(12.0, rel=1e-12)
    # a later T0 leaves the bumps out: the late peaks drop, the whole-run ones stay
    m2 = trace_metrics(tr, MetricOptions(t0=18.0))
    assert m2["max_u_late"] == 0.0 and np.isnan(m2["t_max_u_late"])
    assert m2["max_u"] == 30.0 and m2["max_ia_late"] == 0.0
    assert set(PEAK_TIMES) | set(PEAK_TIMES.values()) <= set(METRICS) <= set(UNITS)


def test_the_first_sample_that_reaches_a_peak_gives_its_time():
    tr = _synthetic()
    tr.u[0, [110, 130]] = 3.0
    m = trace_metrics(tr, MetricOptions(t0=10.0))
    assert m["t_max_u_late"] == pytest.approx(11.0, rel=1e-12)


def test_the_late_peak_of_the_paper_run_is_not_the_spike():
    """The whole-run max |u| is the t = 0 spike; the late one is smaller and after T0."""
    tr = simulate(Scenario.load("paper-noise-free").with_simulation(duration=25.0))
    m = trace_metrics(tr)
    assert m["t_max_u"] == 0.0 and m["max_u_late"] < 0.5 * m["max_u"]
    assert 20.0 <= m["t_max_u_late"] <= 25.0 and 20.0 <= m["t_max_ia_late"] <= 25.0
    s = tr.summary(t_settle=20.0)          # the trace summary reports the same peaks
    for key, metric in (("max_abs_u", "max_u"), ("max_abs_u_late", "max_u_late"),
                        ("max_abs_ia", "max_ia"), ("max_abs_ia_late", "max_ia_late")):
        # the summary counts every sample; the accumulator's last u and first i_a differ
        np.testing.assert_allclose(s[key], m[metric], rtol=1e-12)
        np.testing.assert_allclose(s["t_" + key], m["t_" + metric], rtol=1e-12)


@pytest.mark.parametrize("spread,constant", [(0.0, True), (5e-10, True), (2e-9, False),
                                             (0.1, False)])
def test_constant_metrics_flips_at_its_tolerance(spread, constant):
    from dsclab.verify.sim.metrics import constant_metrics
    rows = [{"max_u": 26.32 * (1 + spread * k / 2), "t_max_u": 0.0, "rms_S11": 0.04 + 0.01 * k}
            for k in range(3)]
    found = constant_metrics(rows, ("max_u", "rms_S11"), rtol=1e-9)
    assert ("max_u" in found) is constant and "rms_S11" not in found
    if constant:
        c = found["max_u"]
        assert (c.n, c.n_total, c.time) == (3, 3, 0.0)
        assert c.note() == "constant: 26.32 V in every run (at t = 0 s)"


def test_constant_metrics_leaves_out_diverged_runs_and_needs_two():
    from dsclab.verify.sim.metrics import constant_metrics
    nan = float("nan")
    rows = [{"m": 1.0, "z": 0.0}, {"m": nan, "z": 0.0}, {"m": 1.0, "z": 0.0}]
    found = constant_metrics(rows, ("m", "z"))
    assert found["m"].n == 2 and found["m"].n_total == 3 and found["m"].time is None
    assert "did not diverge" in found["m"].note() and found["z"].value == 0.0
    assert constant_metrics(rows[:1], ("m",)) == {}          # one run: nothing to compare
    assert constant_metrics([{"m": nan}, {"m": nan}], ("m",)) == {}
    assert "m" in constant_metrics([{"m": 0.0}, {"m": 1e-12}], ("m",), atol=1e-9)
    with pytest.raises(ValueError, match="rtol"):
        constant_metrics(rows, ("m",), rtol=-1.0)
    with pytest.raises(KeyError):
        constant_metrics(rows, ("nope",))


def test_axis_labels_name_every_unit_and_never_print_a_dash():
    from dsclab.verify.sim.metrics import UNITS, axis_label, with_unit
    assert "-" not in UNITS.values()
    assert axis_label("ahat3") == "ahat3 (dimensionless)" and axis_label("energy") == "energy (V²·s)"
    assert with_unit("3.6", "ahat2") == "3.6" and with_unit("8.3", "max_u_late") == "8.3 V"
