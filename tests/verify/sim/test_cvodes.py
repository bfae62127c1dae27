"""cvodes across the held disturbance: segments, agreement with RK4, failures reported as such."""

import dataclasses

import numpy as np
import pytest
from dsclab.design.scenario import Scenario
from dsclab.verify.cli import main
from dsclab.verify.sim import cvodes
from dsclab.verify.sim.cvodes import parse_cvodes_message, segments
from dsclab.verify.sim.errors import DivergenceError, IntegratorError
from dsclab.verify.sim.simulation import HINTS, simulate


def _with_hold(s: Scenario, hold: float) -> Scenario:
    return s.replace(disturbance=dataclasses.replace(s.disturbance, hold=hold))


# --------------------------------------------------------------------------------------
# where CVODES restarts
# --------------------------------------------------------------------------------------

@pytest.mark.parametrize("dt, hold, n_seg, n_samples", [
    (1e-3, 1e-3, 10, 10),        # the paper: one segment per step
    (0.5e-3, 1e-3, 20, 20),      # hold a multiple of dt: no extra cut
    (1e-3, 0.25e-3, 40, 10),     # dt a multiple of hold: four segments per step
    (1e-3, 0.7e-3, 23, 10),      # neither: 14 hold boundaries, one (7 ms) on the grid
])
def test_segments_cut_the_grid_at_every_hold_boundary(dt, hold, n_seg, n_samples):
    t = np.arange(int(round(0.01 / dt)) + 1) * dt
    seg = segments(t, hold=hold)
    assert seg.n == n_seg
    # the segments tile [0, t_end] and every output sample is a segment end, in order
    np.testing.assert_allclose(seg.start[0], 0.0, atol=0)
    np.testing.assert_allclose(seg.start[1:], seg.start[:-1] + seg.length[:-1], rtol=0, atol=1e-15)
    assert seg.sample[seg.sample >= 0].tolist() == list(range(1, n_samples + 1))
    np.testing.assert_allclose(seg.start[-1] + seg.length[-1], t[-1], rtol=1e-15, atol=0)
    # no sliver segments from rounding of k*hold against k*dt
    assert seg.length.min() > 1e-6 * min(dt, hold)
    # each segment lies inside one hold interval: the held value is constant on it
    first = np.floor(seg.start / hold + 1e-9)
    last = np.floor((seg.start + seg.length) / hold - 1e-9)
    assert np.array_equal(first, last)


def test_parse_cvodes_message_converts_normalized_time():
    t, h, msg = parse_cvodes_message(
        "noise\nAt t = 0.5 and h = 8.84248e-08, the error test failed repeatedly or with "
        "|h| = hmin.\n", t0=0.001, length=0.001)
    np.testing.assert_allclose([t, h], [0.0015, 8.84248e-11], rtol=1e-12, atol=0)
    assert msg == "the error test failed repeatedly or with |h| = hmin"


# --------------------------------------------------------------------------------------
# agreement with RK4 with the disturbance on
# --------------------------------------------------------------------------------------

def _compare(fine, cv, every: int):
    """cvodes against RK4 at a 'every' times finer step, on cvodes' grid."""
    for name in ("x1", "x2", "x3", "ahat", "u", "S1"):
        a, b = getattr(fine, name)[:, ::every], getattr(cv, name)
        scale = np.abs(a).max(axis=1, keepdims=True)
        # RK4 at 0.25 ms is ~1e-9 relative from the exact solution of the held problem
        # (1 ms vs 0.25 ms differ by 1e-6 V in u); cvodes at rtol 1e-10 measured 4e-8.
        # 1e-6 of each signal's range leaves margin; the old NaN-filled cvodes, a wrong
        # hold or a time shift of one hold interval is off by more than 1e-3.
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-6 * float(scale.max()), err_msg=name)


def test_cvodes_with_noise_agrees_with_rk4():
    """The paper with the disturbance: cvodes (rtol 1e-10) vs RK4 at dt = 0.25 ms over 2 s."""
    s = Scenario.paper().with_simulation(duration=2.0)
    fine = simulate(s.with_simulation(dt=0.00025))
    cv = simulate(s.with_simulation(integrator="cvodes"))
    assert cv.meta["integrator"] == "cvodes" and np.abs(cv.tau_d).max() > 0.5
    np.testing.assert_array_equal(cv.tau_d[:, :-1], fine.tau_d[:, :-4:4])
    _compare(fine, cv, 4)


@pytest.mark.parametrize("dt, hold, fine_dt", [
    (1e-3, 0.7e-3, 1e-4),        # hold not a multiple of dt: cuts between samples
    (0.5e-3, 2e-3, 2.5e-4),      # several samples inside one hold interval
    (1e-3, 0.25e-3, 2.5e-4),     # dt a multiple of hold
])
def test_cvodes_when_hold_and_dt_differ(dt, hold, fine_dt):
    """Against RK4 at a step that divides both, so RK4 also sees the exact held signal."""
    s = _with_hold(Scenario.paper(), hold).with_simulation(duration=0.5)
    fine = simulate(s.with_simulation(dt=fine_dt))
    cv = simulate(s.with_simulation(integrator="cvodes", dt=dt))
    every = int(round(dt / fine_dt))
    np.testing.assert_allclose(cv.t, fine.t[::every], rtol=0, atol=1e-15)  # k*dt vs (k*every)*fine_dt
    _compare(fine, cv, every)


def test_cvodes_without_noise_keeps_long_runs(monkeypatch):
    """Disturbance off: one CVODES run per chunk of samples, not one per sample."""
    calls = []
    real = cvodes._call

    def counting(fn, x0, Q):
        calls.append(fn.name())
        return real(fn, x0, Q)

    monkeypatch.setattr(cvodes, "_call", counting)
    s = Scenario.load("paper-noise-free").with_simulation(duration=2.5, integrator="cvodes")
    tr = simulate(s)
    assert calls == ["cvodes_1000", "cvodes_1000", "cvodes_500"] and tr.n == 2501


# --------------------------------------------------------------------------------------
# failures of the solver itself
# --------------------------------------------------------------------------------------

def test_solver_failure_is_an_integrator_error_with_a_partial_trace():
    """Tolerances CVODES cannot meet: IntegratorError with t and message, never divergence."""
    s = Scenario.paper().with_simulation(duration=0.2, integrator="cvodes", rtol=1e-20,
                                         atol=1e-30)
    with pytest.raises(IntegratorError) as info:
        simulate(s)
    err = info.value
    assert not isinstance(err, DivergenceError)
    assert err.integrator == "cvodes" and err.time == 0.0
    assert "too much accuracy requested (CV_TOO_MUCH_ACC)" in err.solver_message
    assert "\n" not in str(err) and "--integrator rk4" in str(err)
    assert err.partial.n == 1 and np.all(np.isfinite(err.partial.x1))


def test_too_many_steps_is_an_integrator_error(monkeypatch):
    monkeypatch.setattr(cvodes, "MAX_NUM_STEPS", 10)
    s = Scenario.paper().with_simulation(duration=0.2, integrator="cvodes")
    with pytest.raises(IntegratorError, match=r"mxstep steps taken before reaching tout "
                                              r"\(CV_TOO_MUCH_WORK\)") as info:
        simulate(s)
    assert 0.0 < info.value.time < 1e-3


@pytest.mark.parametrize("noise", [True, False])
def test_failure_mid_run_keeps_the_good_samples(monkeypatch, noise):
    """A failure at 0.3 s: step and time from the solver's message; the samples before it kept."""
    real = cvodes._call

    def failing(fn, x0, Q):
        start, end = Q[-1], Q[-1] + Q[-2]          # rows of q: ..., length, start
        if end.max() <= 0.3 + 1e-12:
            return real(fn, x0, Q)
        if fn.name() != "cvodes_1" or Q.shape[1] != 1:
            return None, "", "CV_ERR_FAILURE"       # any block that runs past 0.3 s
        if start[0] >= 0.3 - 1e-12:                 # the one-step retry from 0.3 s on
            return None, "At t = 0.25 and h = 1e-08, the error test failed.", "CV_ERR_FAILURE"
        return real(fn, x0, Q)

    s = Scenario.paper().with_noise(noise).with_simulation(duration=1.0, integrator="cvodes")
    good = simulate(s.with_simulation(duration=0.3))
    monkeypatch.setattr(cvodes, "_call", failing)
    with pytest.raises(IntegratorError) as info:
        simulate(s)
    err = info.value
    # the failing segment starts at 0.3 s and is 1 ms long: t = 0.3 + 0.25 ms, h = 1e-11 s
    np.testing.assert_allclose([err.time, err.step], [0.30025, 1e-11], rtol=1e-9, atol=0)
    assert str(err).startswith("integrator cvodes failed at t = 0.30025 s (step 1e-11 s): "
                               "the error test failed (CV_ERR_FAILURE); try --integrator rk4")
    part = err.partial
    assert part.n == 301 and part.t[-1] == pytest.approx(0.3, abs=1e-12)
    # with noise, the retry runs the very segments of the block: the same numbers; without,
    # it restarts at every sample where the block ran through, which moves the result
    # within the solver's tolerance (rtol 1e-10; 1.4e-9 relative measured)
    rtol = 1e-12 if noise else 1e-7
    np.testing.assert_allclose(part.x2, good.x2, rtol=rtol, atol=1e-12)
    np.testing.assert_allclose(part.u, good.u, rtol=rtol, atol=1e-9)


def test_divergence_hint_never_names_the_integrator_in_use():
    s = Scenario.load("paper-noise-free").with_simulation(duration=0.2, max_abs=1.0)
    for integrator, other in (("rk4", "--integrator cvodes"), ("cvodes", "--integrator rk4")):
        with pytest.raises(DivergenceError) as info:
            simulate(s.with_simulation(integrator=integrator))
        msg = str(info.value)
        assert other in msg and f"--integrator {integrator}" not in msg, msg
        assert HINTS[integrator] in msg


def test_cli_reports_an_integrator_failure_in_one_line(tmp_path, capsys):
    path = Scenario.paper().with_simulation(duration=0.1, rtol=1e-20, atol=1e-30).save(
        tmp_path / "tight.toml")
    code = main(["simulate", "--scenario", str(path), "--integrator", "cvodes",
                 "--out", str(tmp_path / "run"), "--progress", "off"])
    err = capsys.readouterr().err
    assert code == 1
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "integrator cvodes failed at t = 0 s" in lines[0], err
    assert "Traceback" not in err and "diverged" not in err


def test_my_robot_example_runs_with_both_integrators():
    """examples/my_robot.toml (the README's example) loads and runs briefly without diverging."""
    from pathlib import Path
    path = Path(__file__).resolve().parents[3] / "examples" / "my_robot.toml"
    s = Scenario.load(path).with_simulation(duration=0.5)
    assert s.name == "my-robot" and s.physical != Scenario.paper().physical
    rk4 = simulate(s.with_simulation(dt=0.00025))
    cv = simulate(s.with_simulation(integrator="cvodes", dt=0.0005))
    # at the example's own tolerances (rtol 1e-8, atol 1e-10): 1e-6 m on S1 is 100x the
    # measured 8e-9 m, and far below a wrong robot or reference (> 1e-3 m)
    np.testing.assert_allclose(cv.S1, rk4.S1[:, ::2], rtol=0, atol=1e-6)
