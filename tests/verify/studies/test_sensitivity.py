"""Tests of dsclab.verify.studies.sensitivity: exact gradients, global indices, ranges files.

The AD check: on the paper scenario (with its disturbance) shortened to 10 s, rms
windows over t ≥ 5 s, every one of the 8 smooth metrics is differentiated w.r.t.
every one of the 17 gains by reverse mode, and compared with a central difference of
the same compiled rollout, step h = 1e-4·|p| (measured: truncation error ~1e-7
relative at 1e-4; at h = 1e-6·|p| round-off of the 10 000-step run is ~1e-4 relative
for the smallest sensitivities).  The comparison is on normalized sensitivities
S = ∂ln J/∂ln p: |S_AD − S_FD| ≤ 1e-5·|S_AD| + 1e-8.  Measured worst cases: 9e-7
relative where |S| > 1e-4, 3e-10 absolute elsewhere (σ3, σ4, γ4 on some metrics have
|S| down to 1e-17: "no effect", checked by the absolute term).
"""

import json

import casadi as ca
import numpy as np
import pytest
from dsclab.design.errors import ScenarioError
from dsclab.design.initial import initial_state
from dsclab.design.params import Gains
from dsclab.design.scenario import Scenario
from dsclab.verify.sim.batch import BatchRunner
from dsclab.verify.sim.metrics import (
    SMOOTH_METRICS,
    MetricOptions,
    finalize,
    initial_accumulator,
)
from dsclab.verify.studies.sensitivity import (
    DEFAULT_RANGES,
    GlobalSensitivity,
    Range,
    Ranges,
    global_sensitivity,
    local_sensitivity,
    metric_expressions,
    report_summary,
)

RTOL, ATOL = 1e-5, 1e-8
T0 = 5.0


@pytest.fixture(scope="module")
def short():
    return Scenario.load("paper").with_simulation(duration=10.0, integrator="rk4")


@pytest.fixture(scope="module")
def local(short):
    return local_sensitivity(short, wrt="all", options=MetricOptions(t0=T0))


def _central_differences(scenario, columns, rel=1e-4, *, rebuild_x0=True):
    """∂J/∂q[c] for each q index c, by central differences of the batch runner's rollout.

    A perturbed gain also rebuilds the initial state the simulator would start from
    (the filters start at x̄2(0), x̄3(0), which depend on k1..k5), unless ``rebuild_x0``
    is False."""
    opts = MetricOptions(t0=T0)
    runner = BatchRunner.for_scenario(scenario)
    X0, a0, q, E, mp = runner.inputs(scenario, opts)
    names = Gains.names()
    cols, x0s, steps = [], [], []
    for c in columns:
        h = rel * abs(q[c])
        steps.append(h)
        for sign in (1.0, -1.0):
            qq = q.copy()
            qq[c] += sign * h
            cols.append(qq)
            if rebuild_x0 and 22 <= c < 22 + len(names):
                moved = scenario.replace(gains=scenario.gains.replace(**{names[c - 22]: qq[c]}))
                x0s.append(initial_state(moved))
            else:
                x0s.append(X0)
    n = len(cols)
    X0s = np.column_stack(x0s)
    _, A = runner.run.map(n, "thread", 2)(X0s, np.column_stack([initial_accumulator(x) for x in x0s]),
                                          np.column_stack(cols), np.hstack([E] * n), mp)
    A = np.asarray(A)
    vals = np.array([[finalize(A[:, i], duration=scenario.simulation.duration, t0=T0)[m]
                      for m in SMOOTH_METRICS] for i in range(n)])
    return np.column_stack([(vals[2 * k] - vals[2 * k + 1]) / (2 * h)
                            for k, h in enumerate(steps)])


def test_ad_gradients_agree_with_central_differences_for_every_gain(short, local):
    gains = [local.parameters.index(g) for g in Gains.names()]
    fd = _central_differences(short, [22 + i for i in range(17)])
    ad = local.gradient[:, gains]
    scale = local.point[gains][None, :] / local.values[:, None]
    s_ad, s_fd = ad * scale, fd * scale
    err = np.abs(s_ad - s_fd)
    assert np.all(np.isfinite(s_ad))
    worst = np.max(err / (RTOL * np.abs(s_ad) + ATOL))
    assert worst <= 1.0, f"AD vs FD: worst error {worst:.3g} x tolerance"
    # the test is not vacuous: many entries are large, and a wrong column would fail
    assert np.sum(np.abs(s_ad) > 1e-2) > 40
    assert np.max(np.abs(s_ad[:, 1:] - s_fd[:, :-1]) / (RTOL * np.abs(s_ad[:, 1:]) + ATOL)) > 1e3


def test_the_gain_gradient_includes_the_initial_filter_state(short, local):
    """The gains set x2f(0) = x̄2(0), x3f(0) = x̄3(0): differences that hold X(0) fixed
    (the gradient through q alone) disagree with the total derivative for k2..k5."""
    ks = [22 + Gains.names().index(k) for k in ("k2", "k3", "k4", "k5")]
    held = _central_differences(short, ks, rebuild_x0=False)
    ad = local.gradient[:, [local.parameters.index(k) for k in ("k2", "k3", "k4", "k5")]]
    assert np.max(np.abs(ad - held) / (RTOL * np.abs(ad) + ATOL)) > 10.0


def test_ad_gradient_wrt_physical_parameters(short, local):
    names = ("m_c", "ra1", "kt2", "dm1")
    idx = [local.parameters.index(n) for n in names]
    from dsclab.design.params import PhysicalParams
    fd = _central_differences(short, [PhysicalParams.names().index(n) for n in names])
    ad = local.gradient[:, idx]
    scale = local.point[idx][None, :] / local.values[:, None]
    assert np.all(np.abs(ad - fd) * scale <= RTOL * np.abs(ad * scale) + ATOL)
    # d_m1 only enters W1, which neither the plant nor the controller uses: exactly no effect
    assert np.all(ad[:, names.index("dm1")] == 0.0)
    assert np.all(np.abs(ad[:, :3]).max(axis=0) > 0)


def test_metric_expressions_equal_finalize(rng):
    a = initial_accumulator(rng.normal(size=18))
    a[:3] = rng.uniform(0.1, 2.0, 3)
    a[8] = 123.0
    want = finalize(a, duration=60.0, t0=20.0)
    got = metric_expressions(a, 40.0, SMOOTH_METRICS)
    assert got.tolist() == pytest.approx([want[m] for m in SMOOTH_METRICS], rel=1e-15)
    sym = ca.MX.sym("a", a.size)
    f = ca.Function("f", [sym], [metric_expressions(sym, 40.0)])
    assert np.asarray(f(a)).ravel() == pytest.approx(got, rel=1e-15)
    with pytest.raises(ScenarioError, match="metrics: expected smooth metrics"):
        metric_expressions(a, 40.0, ("max_u",))


def test_local_result_table_normalized_and_files(local, tmp_path):
    assert local.gradient.shape == (8, 39)
    S = local.normalized
    k = local.parameters.index("k5")
    e = local.metrics.index("energy")
    assert S[e, k] == pytest.approx(local.gradient[e, k] * local.point[k] / local.values[e])
    table = local.table()
    assert len(table.splitlines()) == 3 + 39
    assert "d ln J / d ln p" in table.splitlines()[0]
    files = local.save(tmp_path)
    assert {p.name for p in files.values()} == {"sensitivity_local.txt", "sensitivity_local.json",
                                                 "tornado.png"}
    data = json.loads(files["sensitivity_local.json"].read_text())
    assert data["normalized"][e][k] == pytest.approx(S[e, k])
    assert files["tornado.png"].stat().st_size > 10_000
    assert local.seconds > 0 and local.rollout_seconds > 0


def test_local_rejects_bad_input(short):
    with pytest.raises(ScenarioError, match=r"^metrics: expected smooth metrics .*got 'max_u'$"):
        local_sensitivity(short, metrics=("max_u",))
    with pytest.raises(ScenarioError, match=r"^t0: expected less than the duration 10 s"):
        local_sensitivity(short)                       # default t0 = 20 s > 10 s
    with pytest.raises(ScenarioError, match="wrt"):
        local_sensitivity(short, wrt="everything", options=MetricOptions(t0=T0))


def test_local_of_a_diverged_run_raises(short):
    from dsclab.verify.sim.errors import DivergenceError
    bad = short.replace(gains=short.gains.replace(k3=200.0))
    with pytest.raises(DivergenceError, match="no gradient"):
        local_sensitivity(bad, metrics=("rms_S11",), options=MetricOptions(t0=T0))


# -- global ----------------------------------------------------------------------------

TINY = {"ranges": {"k1": {"factor": 1.5}, "gamma2": {"factor": 1.5}, "dm1": [0.4, 0.6],
                   "dummy": [0.0, 1.0]}}


@pytest.fixture(scope="module")
def tiny():
    return Scenario.load("paper").with_simulation(duration=3.0)


@pytest.mark.parametrize("method,n", [("morris", 8), ("sobol", 16)])
def test_global_indices_with_intervals_and_a_dummy_at_zero(tiny, method, n):
    res = global_sensitivity(tiny, Ranges.from_dict(TINY), method=method, n=n, seed=3,
                             metrics=("rms_S11", "energy"), options=MetricOptions(t0=1.0),
                             num_resamples=200)
    assert isinstance(res, GlobalSensitivity)
    assert res.n_runs == (n * 5 if method == "morris" else n * 6) and res.n_diverged == 0
    main, conf = ("mu_star", "mu_star_conf") if method == "morris" else ("ST", "ST_conf")
    for metric in ("rms_S11", "energy"):
        ind = res.indices[metric]
        assert ind[main].shape == (4,) and np.all(np.isfinite(ind[conf])) and np.all(ind[conf] >= 0)
        k1 = res.parameters.index("k1")
        # k1 matters: its index is clearly above zero (above its own interval)
        assert ind[main][k1] > ind[conf][k1] and ind[main][k1] > 0.05 * np.max(ind[main])
        # the dummy and d_m1 (enters nothing the simulation uses) have no effect
        for name in ("dummy", "dm1"):
            j = res.parameters.index(name)
            assert abs(ind[main][j]) <= 1e-9 * np.max(ind[main])
    # the samples are inside the ranges, and reproducible
    k1 = res.ranges[0]
    assert np.all((res.X[:, 0] >= k1.low * (1 - 1e-12)) & (res.X[:, 0] <= k1.high * (1 + 1e-12)))
    again = global_sensitivity(tiny, Ranges.from_dict(TINY), method=method, n=n, seed=3,
                               metrics=("rms_S11", "energy"), options=MetricOptions(t0=1.0),
                               num_resamples=200)
    assert np.array_equal(again.Y, res.Y)
    assert np.array_equal(again.indices["energy"][conf], res.indices["energy"][conf])


def test_global_report_and_files(tiny, tmp_path):
    res = global_sensitivity(tiny, Ranges.from_dict(TINY), method="morris", n=4, seed=0,
                             metrics=("rms_S12",), options=MetricOptions(t0=1.0),
                             num_resamples=50)
    text = res.table()
    assert "mu*" in text and "dummy" in text and "20 runs" in text
    files = res.save(tmp_path)
    assert sorted(files) == ["sensitivity_morris.json", "sensitivity_morris.png",
                             "sensitivity_morris.txt"]
    data = json.loads(files["sensitivity_morris.json"].read_text())
    assert data["ranges"][0]["name"] == "k1" and data["ranges"][0]["scale"] == "log"


def test_global_rejects_bad_options(tiny):
    r = Ranges.from_dict(TINY)
    for kwargs, msg in [({"method": "fast"}, "method"), ({"method": "sobol", "n": 12}, "power of 2"),
                        ({"n": 1}, "n: expected"), ({"seed": -1}, "seed"),
                        ({"metrics": ("diverged",)}, "metrics")]:
        with pytest.raises(ScenarioError, match=msg):
            global_sensitivity(tiny, r, options=MetricOptions(t0=1.0), **kwargs)


def test_diverged_runs_are_censored_and_counted(tiny):
    ranges = Ranges.from_dict({"ranges": {"k3": [1.0, 400.0], "dummy": [0, 1]}})
    res = global_sensitivity(tiny, ranges, method="morris", n=6, seed=1, metrics=("rms_S11",),
                             options=MetricOptions(t0=1.0), num_resamples=50)
    assert 0 < res.n_diverged < res.n_runs
    assert res.metrics == ("rms_S11", "diverged") and np.all(np.isfinite(res.Y))


# -- ranges files ----------------------------------------------------------------------

def test_default_ranges_file_every_gain_and_a_dummy():
    r = Ranges.load("default")
    assert r.source == str(DEFAULT_RANGES)
    resolved = r.resolve(Scenario.load("paper"))
    assert [x.name for x in resolved] == list(Gains.names()) + ["dummy"]
    g4 = resolved[Gains.names().index("gamma4")]
    assert (g4.low, g4.high, g4.scale) == pytest.approx((1e-10 / 1.3, 1.3e-10, "log"))
    assert Range("x", "gains", 1.0, 100.0, "log").to_unit(np.array([0.5]))[0] == pytest.approx(10.0)


@pytest.mark.parametrize("text,field", [
    ("[ranges]\nk9 = [1, 2]", "ranges.k9"),
    ("[ranges]\nk1 = [2, 1]", "ranges.k1"),
    ("[ranges]\nk1 = [0, 1]", "ranges.k1"),
    ("[ranges]\nk1 = [1, 2, 3]", "ranges.k1"),
    ("[ranges]\nk1 = 'wide'", "ranges.k1"),
    ("[ranges]\nk1 = {low = 1, high = 2, scale = 'ln'}", "ranges.k1.scale"),
    ("[ranges]\nk1 = {factor = 0.5}", "ranges.k1.factor"),
    ("[ranges]\nk1 = {low = 1}", "ranges.k1"),
    ("[ranges]\ndummy = {factor = 2}", "ranges.dummy"),
    ("[ranges]\n", "ranges"),
    ("[gains]\nk1 = [1, 2]", "gains"),
    ("k1 = [1, 2]", "k1"),
    ("[ranges\n", "ranges.toml"),
])
def test_bad_ranges_files_give_one_line_errors(tmp_path, text, field):
    path = tmp_path / "ranges.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as info:
        Ranges.load(path)
    msg = str(info.value)
    assert "\n" not in msg and (info.value.field == field or info.value.field.endswith(field))


def test_missing_ranges_file(tmp_path):
    with pytest.raises(ScenarioError, match="a readable ranges file"):
        Ranges.load(tmp_path / "nope.toml")


# -- report summary, scenarios the batched runner cannot run ----------------------------

def test_report_summary_is_text_for_any_scenario(tiny):
    text = report_summary(tiny)     # 3 s < t0 = 20 s: a sentence, no exception
    assert text.startswith("local sensitivity not available") and "t0" in text
    text = report_summary(Scenario.load("paper").with_simulation(duration=21.0))
    assert "d ln J / d ln p" in text and "most sensitive to" in text


def test_scenarios_the_batched_runner_cannot_run_are_refused_in_one_line(tiny):
    for s in (tiny.with_simulation(integrator="cvodes"),
              tiny.with_simulation(discretization="euler")):
        with pytest.raises(ScenarioError, match=r"^simulation: expected integrator = 'rk4'"):
            local_sensitivity(s, options=MetricOptions(t0=1.0))
        with pytest.raises(ScenarioError, match=r"^simulation: "):
            global_sensitivity(s, Ranges.from_dict(TINY), options=MetricOptions(t0=1.0))


def test_samples_are_applied_to_the_named_gain_or_physical_parameter(tiny):
    from dsclab.verify.studies.sensitivity.global_ import _apply
    resolved = Ranges.from_dict(TINY).resolve(tiny)
    s = _apply(tiny, resolved, np.array([2.5, 7.0, 0.45, 0.3]))
    assert (s.gains.k1, s.gains.gamma2, s.physical.dm1) == (2.5, 7.0, 0.45)
    assert s.gains.replace(k1=tiny.gains.k1, gamma2=tiny.gains.gamma2) == tiny.gains
    assert s.physical.replace(dm1=tiny.physical.dm1) == tiny.physical


def test_a_metric_with_zero_gradient_and_inert_parameters_are_said_so():
    """Rows and columns at zero (to ZERO_ATOL) are named in the report and greyed in the plot;
    a row just above the tolerance is not."""
    from dsclab.verify.studies.sensitivity.local import ZERO_ATOL, LocalSensitivity
    grad = np.array([[1.0, -0.5, 0.0], [0.0, 0.0, 0.0], [0.0, 3e-9, 0.0]])
    ls = LocalSensitivity("demo", ("rms_S11", "energy", "ahat4"), ("k1", "k2", "sigma4"),
                          np.array([2.0, 1.0, 1.0]), np.array([1.0, 1.0, 1.0]), grad, 20.0, 60.0)
    assert ls.zero_metrics() == ("energy",) and ls.inert_parameters() == ("sigma4",)
    assert 3e-9 > ZERO_ATOL
    text = ls.report()
    assert "energy      gradient zero" in text and "negligible parameters" in text and "sigma4" in text
    assert ls.to_dict()["zero_gradient"] == ["energy"]
    assert "ahat4       most sensitive to k2" in text
    fig = ls.figure()
    grey = [ax for ax in fig.axes if ax.get_facecolor()[:3] == (0.93, 0.93, 0.93)]
    assert [ax.get_title() for ax in grey] == ["energy = 1 V²·s"]
    assert fig.axes[2].get_title() == "ahat4 = 1"                       # no "-" for no unit
    assert all(ax.get_xlabel() == "∂ln J / ∂ln p (dimensionless)" for ax in fig.axes[:3])


@pytest.mark.parametrize("given", [{"x3f": (0.0, 0.0)}, {"x2f": (0.5, 0.2)}, {}],
                         ids=["x3f-given", "x2f-given", "defaults"])
def test_initial_state_jacobian_matches_central_differences(given):
    """∂X(0)/∂gains against central differences of the X(0) the simulator builds: a
    filter state the scenario gives does not move with the gains, one left out does."""
    import dataclasses
    from dsclab.verify.studies.sensitivity.local import initial_state_jacobian
    s = Scenario.paper()
    s = s.replace(initial=dataclasses.replace(s.initial, **given))
    D = initial_state_jacobian(s)
    g0 = np.asarray(s.gains.vector(), dtype=float)
    fd = np.zeros_like(D)
    for j, name in enumerate(Gains.names()):
        h = 1e-6 * abs(g0[j])
        up, dn = (initial_state(s.replace(gains=s.gains.replace(**{name: g0[j] + sign * h})))
                  for sign in (1.0, -1.0))
        fd[:, j] = (up - dn) / (2 * h)
    np.testing.assert_allclose(D, fd, rtol=1e-6, atol=1e-6)
    moved = np.abs(D).max(axis=1) > 0
    assert moved[10:12].any() == ("x2f" not in given)         # rows x2f(0)
    assert moved[12:14].any() == ("x3f" not in given)         # rows x3f(0)
