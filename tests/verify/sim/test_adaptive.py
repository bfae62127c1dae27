"""The compiled Dormand–Prince integrators (DOP853, DOPRI5): accuracy, order, dense output, stops, guards."""

import casadi as ca
import numpy as np
import pytest
from dsclab.design.errors import ScenarioError
from dsclab.design.scenario import BATCH_INTEGRATORS, Scenario, SimulationOptions
from dsclab.verify.sim import simulation
from dsclab.verify.sim.adaptive import DEFAULT_METHOD, METHODS, AdaptiveFailure, AdaptiveIntegrator
from dsclab.verify.sim.errors import DivergenceError, IntegratorError
from dsclab.verify.sim.rollout import rk4_step
from dsclab.verify.sim.simulation import HINTS, FAILURE_HINTS, simulate


def _system(rhs, ny=1, npar=0, nx=1):
    t, x = ca.SX.sym("t"), ca.SX.sym("x", nx)
    p, d = ca.SX.sym("p", npar), ca.SX.sym("d", 2)
    xdot = rhs(t, x, p, d)
    return ca.Function("f", [t, x, p, d], [xdot, x[:ny]])


def _grid(dt, n, d1=None):
    E = np.zeros((3, n))
    E[0] = np.arange(n) * dt
    if d1 is not None:
        E[1] = d1
    return E


def _states(tr):
    return np.vstack([tr.x1, tr.x2, tr.x3, tr.ref[:3], tr.x2f, tr.x3f, tr.ahat])


def _oscillator_f():
    return _system(lambda t, x, p, d: ca.vertcat(x[1], -x[0]), nx=2)


@pytest.fixture(scope="module", params=sorted(METHODS))
def method(request):
    return request.param


@pytest.fixture(scope="module")
def oscillator(method):
    return AdaptiveIntegrator.build(_oscillator_f(), chunk=50, method=method)


@pytest.fixture(scope="module")
def decay(method):
    """x' = -x + d1: piecewise-constant input d1."""
    return AdaptiveIntegrator.build(_system(lambda t, x, p, d: -x + d[0]), chunk=8, method=method)


def test_dense_output_matches_the_exact_solution(oscillator):
    """Samples every 0.1 s read off the interpolant: steps longer than the grid, exact values."""
    run = oscillator.run([1.0, 0.0], [], _grid(0.1, 50), dt=0.1, rtol=1e-6, atol=1e-9)
    t_end = np.arange(1, 51) * 0.1
    assert run.status == 0
    # measured 3.7e-7 (DOPRI5) and 1.2e-6 (DOP853, scipy's DOP853 gives the same): the
    # interpolant is as accurate as the steps
    np.testing.assert_allclose(run.X[0], np.cos(t_end), rtol=0, atol=3e-6)
    np.testing.assert_allclose(run.X[1], -np.sin(t_end), rtol=0, atol=3e-6)
    np.testing.assert_allclose(run.Y[0], np.cos(t_end - 0.1), rtol=0, atol=3e-6)
    # dense output, not one step per sample: the steps do not shorten to the grid
    assert run.info["steps"] < 50, run.info


def test_dense_output_error_follows_the_tolerance(oscillator):
    errs = []
    for rtol in (1e-6, 1e-9):
        run = oscillator.run([1.0, 0.0], [], _grid(0.1, 50), dt=0.1, rtol=rtol, atol=1e-3 * rtol)
        errs.append(np.abs(run.X[0] - np.cos(np.arange(1, 51) * 0.1)).max())
    assert errs[1] < errs[0] / 100, errs


def test_hard_stops_where_the_held_input_changes(decay):
    """d1 switches at every other sample: exact at 1e-10 only if the driver lands on each switch."""
    dt, d1 = 0.25, np.array([0.0, 0.0, 1.0, 1.0, -2.0, -2.0, 3.0, 3.0])
    run = decay.run([1.0], [], _grid(dt, 8, d1), dt=dt, rtol=1e-11, atol=1e-13)
    x, exact = 1.0, []
    for dk in d1:       # exact solution of x' = -x + d over one interval
        x = dk + (x - dk) * np.exp(-dt)
        exact.append(x)
    np.testing.assert_allclose(run.X[0], exact, rtol=0, atol=1e-10)
    assert run.stops >= 4   # the three switches and the end
    # RK4 with the input held over each interval converges to the same values
    step = rk4_step(decay_f := _system(lambda t, x, p, d: -x + d[0]))
    x, h, rk = np.array([1.0]), dt / 200, []
    for k, dk in enumerate(d1):
        for i in range(200):
            x = np.asarray(step(x, [h], [k * dt + i * h, dk, 0.0])[0]).ravel()
        rk.append(float(x[0]))
    np.testing.assert_allclose(run.X[0], rk, rtol=0, atol=1e-9)
    assert decay_f.size1_in(1) == 1


def test_hard_stop_at_a_jump_of_the_right_hand_side(method):
    """x' = -x + [t >= 0.35]: landing on the jump time given to the builder makes it exact."""
    f = _system(lambda t, x, p, d: -x + ca.if_else(t >= 0.35, 1.0, 0.0))
    exact = np.exp(-1.0) + (1 - np.exp(-(1.0 - 0.35)))
    with_jump = AdaptiveIntegrator.build(f, chunk=1, jumps=[0.35], method=method)
    run = with_jump.final([1.0], [], _grid(1.0, 1), dt=1.0, rtol=1e-11, atol=1e-13)
    assert run.status == 0 and run.stops == 2
    assert abs(run.xf[0] - exact) < 1e-10


def test_step_collapse_is_a_failure_status_with_t_and_h(method):
    """x' = x**2 from 1 blows up at t = 1: the guard stops there (without it: the step budget)."""
    integ = AdaptiveIntegrator.build(_system(lambda t, x, p, d: x ** 2), chunk=1, method=method)
    run = integ.final([1.0], [], _grid(2.0, 1), dt=2.0, rtol=1e-8, atol=1e-10)
    assert run.status == 1, run.info
    assert abs(run.info["t"] - 1.0) < 1e-6
    assert 0 < run.info["h"] < 1e-12 * max(1.0, run.info["t"])


def test_step_budget_is_a_failure_status(decay):
    run = decay.run([1.0], [], _grid(0.25, 8), dt=0.25, rtol=1e-12, atol=1e-14, max_steps=5)
    assert run.status == 2 and run.info["samples"] < 8


@pytest.fixture(scope="module")
def short_paper():
    return Scenario.load("paper-noise-free").with_simulation(duration=2.0)


def _use_method(monkeypatch, method):
    real = simulation.adaptive_for
    monkeypatch.setattr(simulation, "adaptive_for",
                        lambda scenario, **kw: real(scenario, **kw, method=method))


@pytest.mark.parametrize("method, rtol", [("dop853", 1e-9), ("dopri5", 1e-10)])
def test_paper_run_agrees_with_fine_rk4(short_paper, monkeypatch, method, rtol):
    """At the tolerance where each matches RK4 at 1 ms on the 60 s run (benchmarks/README.md)."""
    _use_method(monkeypatch, method)
    ref = simulate(short_paper.with_simulation(integrator="rk4", dt=0.25e-3))
    tr = simulate(short_paper.with_simulation(integrator="adaptive", rtol=rtol, atol=rtol / 100))
    assert tr.meta["step_statistics"]["method"] == method
    X, Xr = _states(tr), _states(ref)[:, ::4]
    assert np.abs(X[:, -1] - Xr[:, -1]).max() < 1e-8
    # along the whole trajectory, including the initial transient of the filters
    assert np.abs(X - Xr).max() < 1e-6
    np.testing.assert_allclose(tr.S1, ref.S1[:, ::4], rtol=0, atol=1e-6)
    np.testing.assert_allclose(tr.u, ref.u[:, ::4], rtol=0, atol=1e-4)


def test_trace_has_the_shape_and_meta_of_rk4(short_paper):
    a = simulate(short_paper.with_simulation(integrator="adaptive"))
    b = simulate(short_paper.with_simulation(integrator="rk4"))
    np.testing.assert_array_equal(a.t, b.t)
    for name in ("x1", "x2", "x3", "x2f", "x3f", "ahat", "ref", "S1", "S13", "S2", "S3",
                 "xbar2", "xbar3", "u", "tau_d"):
        assert getattr(a, name).shape == getattr(b, name).shape, name
    assert set(b.meta) <= set(a.meta)
    assert a.meta["integrator"] == "adaptive" and b.meta["integrator"] == "rk4"
    stats = a.meta["step_statistics"]
    assert stats["steps"] > 0 and stats["rhs_evaluations"] >= 6 * stats["steps"]
    assert stats["rtol"] == short_paper.simulation.rtol
    assert stats["method"] == DEFAULT_METHOD == "dop853"
    assert "step_statistics" not in b.meta
    assert a.summary()["integrator"] == "adaptive"


def test_auto_resolves_by_disturbance_and_controller():
    opts = SimulationOptions()
    assert opts.integrator == "auto"
    assert opts.resolved(noise=False) == "adaptive"
    assert opts.resolved(noise=True) == "rk4"
    assert opts.resolved(noise=False, controller_lib=True) == "rk4"
    assert SimulationOptions(discretization="euler").resolved(noise=False) == "rk4"
    for name in ("rk4", "adaptive", "cvodes"):
        assert SimulationOptions(integrator=name).resolved(noise=True) == name
    assert BATCH_INTEGRATORS == ("rk4", "auto")


def test_auto_in_simulate(short_paper):
    short = short_paper.with_simulation(duration=0.2)
    assert Scenario.paper().simulation.integrator == "auto"
    assert simulate(short).meta["integrator"] == "adaptive"
    assert simulate(short).meta["integrator_requested"] == "auto"
    noisy = Scenario.paper().with_simulation(duration=0.2)
    assert simulate(noisy).meta["integrator"] == "rk4"
    vm = simulate(short, force_vm=True, chunk=50)
    assert vm.meta["integrator"] == "rk4" and not vm.meta["native"]


def test_adaptive_without_compiled_code_is_refused(short_paper):
    s = short_paper.with_simulation(duration=0.2, integrator="adaptive")
    with pytest.raises(ScenarioError, match=r"^simulation\.integrator:"):
        simulate(s, force_vm=True)


def test_failure_is_an_integrator_error_with_the_partial_trace(short_paper, monkeypatch):
    real = simulation.adaptive_chunks

    def failing(integ, p, t, tau_d, X, Y, **kw):
        gen = real(integ, p, t, tau_d, X, Y, **kw)
        yield next(gen)                        # the first chunk is good
        raise AdaptiveFailure(good=101, time=0.1005, step=3e-14, message="step size collapsed")

    monkeypatch.setattr(simulation, "adaptive_chunks", failing)
    s = short_paper.with_simulation(duration=0.5, integrator="adaptive")
    with pytest.raises(IntegratorError) as info:
        simulate(s, chunk=100)
    err = info.value
    assert not isinstance(err, DivergenceError)
    assert err.integrator == "adaptive" and err.time == 0.1005 and err.step == 3e-14
    assert "step size collapsed" in str(err) and "\n" not in str(err)
    assert err.partial.t.size == 101
    assert err.partial.meta["integrator_failed"]["step"] == 3e-14


def test_hints_never_suggest_the_integrator_in_use():
    for name, hint in {**HINTS, **{f"fail-{k}": v for k, v in FAILURE_HINTS.items()}}.items():
        used = name.removeprefix("fail-")
        assert f"--integrator {used}" not in hint, (name, hint)
    assert "adaptive" in HINTS and "adaptive" in FAILURE_HINTS


def test_tolerance_below_round_off_collapses_the_step(short_paper):
    """rtol = 1e-20 cannot be met in double precision: an integrator failure with t and h."""
    s = short_paper.with_simulation(duration=0.2, integrator="adaptive", rtol=1e-20, atol=1e-30)
    with pytest.raises(IntegratorError) as info:
        simulate(s)
    err = info.value
    assert err.integrator == "adaptive" and 0 <= err.time < 0.2
    assert err.step is not None and err.step < 1e-12 * max(1.0, err.time)
    assert err.partial is not None and err.partial.t.size >= 1


def _fixed_steps(method, h, *, t_end, offset=0.0):
    """The oscillator with a hard stop every h (from offset): steps of exactly h, loose tolerance."""
    jumps = np.arange(offset if offset else h, t_end, h)
    return AdaptiveIntegrator.build(_oscillator_f(), chunk=int(round(t_end / 0.25)),
                                    jumps=jumps, method=method)


@pytest.mark.parametrize("method, order", [("dop853", 8), ("dopri5", 5)])
def test_order_of_the_step(method, order):
    """Hard stops every h force steps of h: halving h divides the error by about 2**order.

    A wrong coefficient in A, B or C lowers the order: the ratio then falls to 2**4 or less.
    Measured: 271 (DOP853), 33 (DOPRI5).
    """
    errs = []
    for h in (0.25, 0.125):
        integ = _fixed_steps(method, h, t_end=2.0)
        run = integ.final([1.0, 0.0], [], _grid(0.25, 8), dt=0.25, rtol=1e-2, atol=1e-2, h0=h)
        assert run.status == 0 and run.info["steps"] == round(2.0 / h), run.info
        errs.append(np.abs(run.xf - [np.cos(2.0), -np.sin(2.0)]).max())
    ratio = errs[0] / errs[1]
    assert 2 ** order * 0.6 < ratio < 2 ** order * 1.6, (errs, ratio)


def test_dop853_dense_output_is_7th_order_between_the_steps():
    """Samples at the middle of steps of fixed length h: the interpolant's error falls ~2**8 per halving.

    A cubic Hermite interpolant (F[3:] = 0, a wrong D) would give about 2**4 and errors of 1e-5.
    """
    errs = []
    for h in (0.25, 0.125):
        integ = _fixed_steps("dop853", h, t_end=2.0, offset=h / 2)
        run = integ.run([1.0, 0.0], [], _grid(0.25, 8), dt=0.25, rtol=1e-2, atol=1e-2, h0=h)
        assert run.status == 0 and run.info["steps"] == round(2.0 / h) + 1, run.info
        t_mid = np.arange(1, 9) * 0.25                  # X[:, k] at t_k+1: inside a step
        assert not np.isin(t_mid[:-1], integ.jumps).any()
        errs.append(np.abs(run.X[0, :-1] - np.cos(t_mid[:-1])).max())
    assert errs[0] < 1e-7, errs
    assert 2 ** 8 * 0.5 < errs[0] / errs[1] < 2 ** 8 * 2.0, errs


def test_dop853_dense_stages_only_for_steps_with_a_sample():
    """run() adds 3 evaluations per step holding a sample; final() none (12 per attempt + 2)."""
    integ = AdaptiveIntegrator.build(_oscillator_f(), chunk=4, method="dop853")
    E = _grid(2.5, 4)
    fin = integ.final([1.0, 0.0], [], E, dt=2.5, rtol=1e-12, atol=1e-14)
    run = integ.run([1.0, 0.0], [], E, dt=2.5, rtol=1e-12, atol=1e-14)
    attempts = fin.info["steps"] + fin.info["rejected"]
    assert attempts > 20          # many steps, few samples
    assert fin.info["rhs_evaluations"] == 12 * attempts + 2      # K[0] and hinit's one
    extra = run.info["rhs_evaluations"] - fin.info["rhs_evaluations"]
    assert 0 < extra <= 3 * 4 and extra % 3 == 0, (extra, run.info)
    np.testing.assert_allclose(run.X[0], np.cos(np.arange(1, 5) * 2.5), rtol=0, atol=1e-10)


def test_unknown_method_is_refused():
    with pytest.raises(ValueError, match=r"^method: expected one of 'dopri5', 'dop853'"):
        AdaptiveIntegrator.build(_oscillator_f(), chunk=1, method="rk45")


def test_dop853_is_scipys_dop853():
    """Same steps, same error norm, same controller, same dense output as solve_ivp(DOP853)."""
    from scipy.integrate import solve_ivp
    integ = AdaptiveIntegrator.build(_oscillator_f(), chunk=50, method="dop853")
    t_end = np.arange(1, 51) * 0.1
    for rtol in (1e-6, 1e-9):
        run = integ.run([1.0, 0.0], [], _grid(0.1, 50), dt=0.1, rtol=rtol, atol=1e-3 * rtol)
        ref = solve_ivp(lambda t, y: [y[1], -y[0]], (0.0, 5.0), [1.0, 0.0], method="DOP853",
                        rtol=rtol, atol=1e-3 * rtol, dense_output=True)
        assert run.info["steps"] == ref.t.size - 1, (run.info, ref.t.size)
        # the same numbers up to round-off (summation order differs): 1.6e-15 measured
        np.testing.assert_allclose(run.X, ref.sol(t_end), rtol=0, atol=1e-13)
