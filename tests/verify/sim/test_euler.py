"""Explicit Euler: one step is X + dt·f, first order convergence to RK4, the refusals."""

import json

import numpy as np
import pytest
from dsclab.design.errors import ScenarioError
from dsclab.design.functions import closed_loop_function
from dsclab.design.initial import initial_state
from dsclab.design.scenario import Scenario
from dsclab.verify.sim.rollout import Rollout, euler_step, rk4_step
from dsclab.verify.sim.simulation import HINTS, parameter_vector, simulate


def _point(rng):
    """A closed-loop state near the paper's start, a time, a disturbance (seeded)."""
    s = Scenario.paper()
    X = initial_state(s) + 0.1 * rng.standard_normal(18)
    return s, X, float(rng.uniform(0.0, 60.0)), rng.normal(0.0, 0.7, size=2)


def test_one_euler_step_is_x_plus_dt_times_the_closed_loop(rng):
    s, X, t, tau = _point(rng)
    p, dt = parameter_vector(s), 1e-3
    f = closed_loop_function(s.reference, s.controller)
    Xdot, Y = (np.asarray(v, dtype=float).ravel() for v in f(t, X, p, tau))
    expected = X + dt * Xdot
    X1, Y1 = (np.asarray(v, dtype=float).ravel()
              for v in euler_step(f)(X, np.append(p, dt), np.r_[t, tau]))
    # tolerance: the same floating-point operations, cse may only reorder a few of them
    np.testing.assert_allclose(X1, expected, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(Y1, Y, rtol=1e-14, atol=1e-14)
    # and it is not RK4: the two steps differ by far more than rounding
    X_rk4 = np.asarray(rk4_step(f)(X, np.append(p, dt), np.r_[t, tau])[0], dtype=float).ravel()
    assert np.max(np.abs(X_rk4 - X1)) > 1e-8


def test_the_compiled_euler_chunk_repeats_the_step(rng):
    s, X, t, tau = _point(rng)
    p, dt = parameter_vector(s), 5e-4
    roll = Rollout.build(s.reference, chunk=4, method="euler")
    assert roll.method == "euler" and roll.chunk_fn.name() == "euler_chunk"
    E = np.vstack([t + dt * np.arange(4), np.tile(tau[:, None], (1, 4))])
    Xs = np.asarray(roll.chunk_fn(X, np.append(p, dt), E)[0], dtype=float)
    f = closed_loop_function(s.reference, s.controller)
    x = X.copy()
    for k in range(4):
        x = x + dt * np.asarray(f(E[0, k], x, p, tau)[0], dtype=float).ravel()
        # tolerance: compiled C against CasADi's virtual machine, a few ulps per step
        np.testing.assert_allclose(Xs[:, k], x, rtol=1e-13, atol=1e-13)


def test_rollout_refuses_an_unknown_method_and_sampled_data_euler():
    ref = Scenario.paper().reference
    with pytest.raises(ValueError, match="method"):
        Rollout.build(ref, chunk=4, method="heun")
    with pytest.raises(ValueError, match="continuous controller only"):
        Rollout.build(ref, chunk=4, method="euler", discretization="euler")


def test_euler_converges_to_rk4_at_first_order():
    """Halving dt halves the error on a 1 s paper run (first order; RK4 at 0.1 ms as truth)."""
    base = Scenario.load("paper-noise-free").with_simulation(duration=1.0)
    truth = simulate(base.with_simulation(integrator="rk4", dt=1e-4))
    times = np.linspace(0.0, 1.0, 11)
    ref = truth.sample(times)
    errors = []
    for dt in (1e-3, 5e-4, 2.5e-4):
        tr = simulate(base.with_simulation(integrator="euler", dt=dt))
        assert tr.meta["integrator"] == "euler" and tr.meta["integrator_requested"] == "euler"
        got = tr.sample(times)
        errors.append({k: float(np.max(np.abs(got[k] - ref[k]))) for k in ("x1", "x2", "ahat")})
    for coarse, fine in zip(errors, errors[1:]):
        for k in coarse:
            # first order: the ratio is 2 up to higher-order terms (seen: 1.98 .. 2.08)
            assert 1.8 < coarse[k] / fine[k] < 2.3, (k, coarse[k], fine[k])
    assert errors[-1]["x1"] < 5e-5   # and it converges to the RK4 run, not elsewhere


def test_euler_runs_with_the_disturbance_and_backstepping():
    s = Scenario.paper().with_simulation(duration=0.2, integrator="euler")
    noisy = simulate(s)
    assert noisy.meta["noise"] and noisy.meta["integrator"] == "euler"
    assert np.all(np.isfinite(noisy.x1))
    bs = simulate(s.with_controller(kind="backstepping"))
    assert bs.meta["controller"] == "backstepping" and np.all(np.isfinite(bs.u))
    # the same step, the same noise: not the RK4 result
    assert np.max(np.abs(noisy.x3 - simulate(s.with_simulation(integrator="rk4")).x3)) > 1e-6


def test_euler_divergence_names_a_hint_for_euler():
    s = Scenario.load("paper-noise-free").with_simulation(integrator="euler", dt=0.03,
                                                          duration=3.0)
    from dsclab.verify.sim.errors import DivergenceError
    with pytest.raises(DivergenceError) as info:
        simulate(s)
    assert HINTS["euler"] in str(info.value) and "--integrator rk4" in HINTS["euler"]


def test_euler_with_a_controller_library_is_refused_before_it_is_loaded(tmp_path):
    s = Scenario.paper().with_simulation(duration=0.1, integrator="euler")
    with pytest.raises(ScenarioError, match=r"^simulation\.integrator:.*controller-lib"):
        simulate(s, controller_lib=str(tmp_path / "libdsc.so"))


def test_batch_studies_refuse_euler_in_one_line(tmp_path):
    from dsclab.verify.studies.sensitivity.common import check_batchable
    from dsclab.verify.studies.sweep import SweepError, SweepSpec, run_sweep
    s = Scenario.paper().with_simulation(duration=1.0, integrator="euler")
    with pytest.raises(ScenarioError) as info:
        check_batchable(s)
    assert "euler" in str(info.value) and "\n" not in str(info.value)
    with pytest.raises(SweepError, match="rk4"):
        run_sweep(s, SweepSpec.parse("k1=1,2"), out=tmp_path)


def test_cli_simulate_accepts_euler_and_sweep_refuses_it(tmp_path, capsys):
    from dsclab.verify.cli import main
    out = tmp_path / "run"
    code = main(["simulate", "--integrator", "euler", "--duration", "0.05", "--out", str(out),
                 "--progress", "off"])
    assert code == 0
    assert json.loads((out / "summary.json").read_text())["integrator"] == "euler"
    path = Scenario.paper().with_simulation(duration=1.0, integrator="euler").save(
        tmp_path / "euler.toml")
    capsys.readouterr()
    code = main(["sweep", "--scenario", str(path), "--vary", "k1=1,2", "--out",
                 str(tmp_path / "sweep")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "rk4" in err[0], err
