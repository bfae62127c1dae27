"""``dsclab tune``: the optimizer's gradient, its line search, a tiny tune, the certified search."""

from __future__ import annotations

import json

import numpy as np
import pytest
from dsclab.design.errors import ScenarioError
from dsclab.design.scenario import Scenario
from dsclab.verify.sim.metrics import MetricOptions
from dsclab.verify.studies.tune import Objective, TuneInfeasibleError, tau_floor, tune
from dsclab.verify.studies.tune_certified import shifted_reference, tune_certified

VARY = ("k1", "k4", "gamma1", "tau2")
RTOL = 2e-4     # central differences with h = 1e-4 in ln g: truncation ~1e-8, round-off ~1e-9


@pytest.fixture(scope="module")
def short():
    return Scenario.load("paper").with_simulation(duration=2.0)


@pytest.fixture(scope="module")
def objective(short):
    return Objective(short, VARY, seeds=(1, 2), options=MetricOptions(t0=1.0))


def _central(ob, x, h=1e-4):
    g = np.zeros(x.size)
    for j in range(x.size):
        e = np.zeros(x.size)
        e[j] = h
        g[j] = (ob.evaluate(x + e)["f"] - ob.evaluate(x - e)["f"]) / (2 * h)
    return g


def _agrees(g, fd):
    return np.allclose(g, fd, rtol=RTOL, atol=1e-10)


def test_gradient_agrees_with_central_differences(objective):
    x = objective.x0 + np.array([0.1, -0.05, 0.2, 0.1])
    f, g = objective.gradient(x)
    assert f == pytest.approx(objective.evaluate(x)["f"], rel=1e-10)
    fd = _central(objective, x)
    assert _agrees(g, fd), (g, fd)


def test_a_wrong_gradient_fails_the_same_comparison(objective):
    x = objective.x0 + np.array([0.1, -0.05, 0.2, 0.1])
    fd = _central(objective, x)
    _, wrong = objective.gradient(x, scale=np.array([1.0, 1.0, 1.01, 1.0]))
    assert not _agrees(wrong, fd)


def test_energy_weighted_objective_gradient(short):
    ob = Objective(short, ("k5", "tau3"), seeds=(1,), objective="rms_S12", energy_weight=1e-3,
                   options=MetricOptions(t0=1.0))
    x = ob.x0
    _, g = ob.gradient(x)
    assert _agrees(g, _central(ob, x))


def test_spike_jacobian_is_exact(objective):
    x = objective.x0
    c, A = objective.spike(x)
    h = 1e-6
    for j in range(x.size):
        e = np.zeros(x.size)
        e[j] = h
        fd = (objective.spike(x + e)[0] - objective.spike(x - e)[0]) / (2 * h)
        np.testing.assert_allclose(A[:, j], fd, rtol=1e-6, atol=1e-8)
    assert np.max(c) == pytest.approx(objective.evaluate(x)["max_u"], rel=1e-12)


def test_u_max_below_the_start_peak_is_infeasible(short):
    peak = Objective(short, ("k1",), seeds=(0,), options=MetricOptions(t0=1.0)).evaluate(
        np.log([3.0]))["max_u"]
    with pytest.raises(TuneInfeasibleError) as err:
        tune(short, vary=("k1", "k2"), t0=1.0, seeds=1, starts=1, max_iter=2,
             u_max=peak * 0.999, validation_seeds=0)
    assert err.value.constraint == "max_u" and "max|u|" in str(err.value)


def test_line_search_rejects_trials_above_u_max(short):
    # k2 raises the spike at t = 0: with u_max at the start's own peak, no accepted point exceeds it
    res = tune(short, vary=("k2", "k3"), t0=1.0, seeds=1, starts=1, max_iter=3,
               validation_seeds=1)
    u_max = res.constraints["u_max"]
    assert all(h.max_u <= u_max for h in res.history if h.accepted)
    assert res.validation.tuned["max_u_own"] <= u_max


def test_tiny_tune_lowers_the_objective_and_respects_u_max(short, tmp_path):
    res = tune(short, vary=("k1", "k2"), t0=1.0, seeds=1, starts=2, max_iter=3,
               validation_seeds=2)
    assert res.objective_after < res.objective_before
    assert res.train_seeds == (1,) and res.validation_seeds == (2, 3)
    u_max = res.constraints["u_max"]
    assert res.validation.tuned["max_u_own"] <= u_max
    assert res.validation.tuned["max_u_max"] <= u_max
    files = res.save(tmp_path / "t")
    assert sorted(files) == ["before_after.png", "convergence.png", "tune.json", "tune.txt",
                             "tuned.toml"]
    back = Scenario.load(files["tuned.toml"])
    assert back.name == "paper-tuned" and back.gains.k1 == pytest.approx(res.gains_after["k1"])
    data = json.loads(files["tune.json"].read_text())
    assert data["factor"] == pytest.approx(res.factor)
    assert "factor" in files["tune.txt"].read_text()


def test_tau_stays_above_the_rk4_floor(short):
    s = short.replace(gains=short.gains.replace(tau2=tau_floor(short.simulation.dt) * 1.01))
    res = tune(s, vary=("tau2",), t0=1.0, seeds=1, starts=1, max_iter=2, validation_seeds=0,
               bounds_factor=50.0)
    assert res.gains_after["tau2"] >= tau_floor(short.simulation.dt) * (1 - 1e-12)


@pytest.mark.parametrize("kw, field", [({"vary": ("k9",)}, "vary"),
                                       ({"objective": "max_u"}, "objective"),
                                       ({"u_max": 0.0}, "u_max"), ({"seeds": 0}, "seeds")])
def test_bad_options_name_the_field(short, kw, field):
    with pytest.raises(ScenarioError, match=field):
        tune(short, **kw)


@pytest.mark.slow
def test_certified_on_paper_says_none_exist_and_why():
    res = tune_certified(Scenario.paper(), starts=2, simulate=False)
    assert not res.covered_after
    assert any("v_r(0) = 0" in r for r in res.gain_independent)
    assert "whatever the gains" in res.report()
    # the gain-dependent conditions are still optimized: far better than the stated gains
    assert res.conditions_after["V0"] < res.conditions_after["mu_star"]
    assert res.conditions_before["V0"] > res.conditions_before["mu_star"]


@pytest.mark.slow
def test_certified_finds_a_covered_point_when_v_r_stays_positive():
    res = tune_certified(shifted_reference(Scenario.paper()), starts=2, simulate=False)
    assert res.covered_after and not res.gain_independent
    assert res.mu_range_after[0] < res.mu_range_after[1]
    assert "non-vacuous" in res.report()


def test_peak_rule_flips_on_an_interior_peak_near_u_max(objective):
    from dsclab.verify.studies.tune_search import PEAK_MARGIN, _peak_ok
    x = objective.x0
    spike = float(np.max(objective.spike(x)[0]))
    interior = objective.interior_peak(x)
    assert interior < spike                     # on the paper the spike at t = 0 is the peak
    ev = objective.evaluate(x)
    assert _peak_ok(objective, x, ev, spike)
    # u_max just above the later peak: that peak is within the margin, the trial is refused
    assert not _peak_ok(objective, x, {**ev, "max_u": interior}, interior * (1 + PEAK_MARGIN / 2))
    assert _peak_ok(objective, x, {**ev, "max_u": interior}, interior * (1 + 2 * PEAK_MARGIN))
    assert not _peak_ok(objective, x, {**ev, "diverged": True}, spike)


def test_table_flags_a_bound_exceeded_in_validation(short):
    import dataclasses
    res = tune(short, vary=("k1",), t0=1.0, seeds=1, starts=1, max_iter=1, validation_seeds=2)
    assert "EXCEEDED" not in res.table() and "above u_max" not in res.table()
    v = res.validation
    bad = dataclasses.replace(v, tuned={**v.tuned, "max_u_own": 1e3, "over_u_max": 2})
    text = dataclasses.replace(res, validation=bad).table()
    assert "EXCEEDED" in text and "2 of 2 above u_max" in text


@pytest.mark.parametrize("given", [{"x3f": (0.1, -0.2)}, {"x2f": (0.5, 0.2)}],
                         ids=["x3f-given", "x2f-given"])
def test_spike_starts_from_the_scenario_filter_states(short, given):
    """With initial.x2f or initial.x3f set, u(0) and its gain derivative follow the
    simulator's own start (the default filter states would give another u(0))."""
    import dataclasses
    from dsclab.verify.sim import simulate
    s = short.replace(initial=dataclasses.replace(short.initial, **given))
    s = s.with_simulation(duration=0.01).with_noise(False)
    ob = Objective(s, VARY, seeds=(1,), options=MetricOptions(t0=0.005))
    x = ob.x0 + np.array([0.1, -0.05, 0.2, 0.1])
    u_sim = simulate(ob.scenario_at(x, 1)).u[:, 0]
    c, A = ob.spike(x)
    np.testing.assert_allclose(c, np.abs(u_sim), rtol=1e-12, atol=1e-12)
    default = Objective(short, VARY, seeds=(1,), options=MetricOptions(t0=1.0)).spike(x)[0]
    assert np.max(np.abs(default - c)) > 1.0                  # the fields do change u(0)
    h = 1e-6
    for j in range(x.size):
        e = np.zeros(x.size)
        e[j] = h
        fd = (np.abs(simulate(ob.scenario_at(x + e, 1)).u[:, 0])
              - np.abs(simulate(ob.scenario_at(x - e, 1)).u[:, 0])) / (2 * h)
        np.testing.assert_allclose(A[:, j], fd, rtol=1e-5, atol=1e-7)
