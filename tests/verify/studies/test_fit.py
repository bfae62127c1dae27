"""Tests of dsclab.verify.studies.fit: the Jacobian, the residual definitions, the analysis.

The CLI is tested in tests/verify/cli/test_fit.py.
"""

import dataclasses
import math

import numpy as np
import pytest
from dsclab.design.errors import ScenarioError
from dsclab.design.initial import initial_state
from dsclab.design.scenario import Scenario
from dsclab.verify.studies.paper_data import compare
from dsclab.verify.sim.simulation import simulate
from dsclab.verify.studies.fit import fit, load_hypotheses, parse_release
from dsclab.verify.studies.fit.analysis import estimates, shape_of
from dsclab.verify.studies.fit.hypotheses import Hypothesis
from dsclab.verify.studies.fit.parameters import ParameterSet
from dsclab.verify.studies.fit.residuals import Panels, mean_square_ratio
from dsclab.verify.studies.fit.solve import Problem

RK4_1MS = Hypothesis("rk4-1ms-noise", "rk4", 0.001, True)
EULER_10MS = Hypothesis("euler-10ms", "euler", 0.01, False)


@pytest.fixture(scope="module")
def paper():
    return Scenario.load("paper")


def _moved(ps):
    """θ away from the stated point, with the offset off the 1 ms grid."""
    th = ps.stated.copy()
    for name, v in (("delta1", 0.7), ("x3f_1", -2.0), ("ahat_4", 3e-6),
                    ("time_offset", 0.0123), ("z_2", 0.05)):
        th[ps.names.index(name)] += v
    return th


@pytest.mark.parametrize("hyp", [RK4_1MS, EULER_10MS], ids=lambda h: h.name)
def test_jacobian_agrees_with_central_differences(paper, hyp):
    """Every column of the exact Jacobian (forward sensitivities through the compiled rollout)
    against central differences of the same residuals; a copy with one column scaled by
    1.01 fails the same comparison."""
    ps = ParameterSet.for_scenario(paper, release={"gamma4": 0.2})
    pb = Problem(paper, hyp, ps, Panels.paper(until=3.0))
    th = _moved(ps)
    J = pb.evaluate(th, jacobian=True).J
    fd = np.empty_like(J)
    for j in range(len(ps)):
        e = 1e-4 * ps.scale[j]
        up, dn = th.copy(), th.copy()
        up[j] += e
        dn[j] -= e
        fd[:, j] = (pb.evaluate(up, jacobian=False).r - pb.evaluate(dn, jacobian=False).r) / (2 * e)
    err = np.linalg.norm(J - fd, axis=0) / np.maximum(np.linalg.norm(fd, axis=0), 1e-300)
    assert np.all(err < 1e-4), dict(zip(ps.names, err))
    bad = J.copy()
    bad[:, ps.names.index("x3f_1")] *= 1.01
    err_bad = np.linalg.norm(bad - fd, axis=0) / np.linalg.norm(fd, axis=0)
    assert err_bad.max() > 1e-3


@pytest.mark.slow
def test_fit_residuals_are_the_simulators_comparison(paper):
    """At a moved θ (offset included), the fit's per-panel ratios equal compare() of
    simulate() on the scenario the fit writes: the same definitions."""
    ps = ParameterSet.for_scenario(paper)
    pb = Problem(paper, RK4_1MS, ps, Panels.paper())
    th = _moved(ps)
    mine = pb.evaluate(th, jacobian=False).ratios
    s = RK4_1MS.apply(ps.apply(paper, th))
    s = s.replace(reference=dataclasses.replace(s.reference, hold_last=True))  # past 60 s
    s = s.with_simulation(duration=60.1)
    cmp = compare(simulate(s))
    for panel, v in mine.items():
        tol = 2e-3 if panel == "path" else 1e-6
        assert math.isclose(v, cmp.row(panel).ratio, rel_tol=tol), panel


def test_apply_writes_the_fitted_constants_into_the_scenario(paper):
    ps = ParameterSet.for_scenario(paper, release={"kt1": 0.1})
    th = _moved(ps)
    th[ps.names.index("kt1")] *= 1.05
    s = ps.apply(paper, th)
    x0, q, *_ = ps.rollout_inputs(th, 1e-3)
    np.testing.assert_allclose(initial_state(s), x0, rtol=0, atol=0)
    assert s.physical.kt1 == pytest.approx(paper.physical.kt1 * 1.05, rel=1e-12)
    assert s.figure_time_offset == pytest.approx(0.0123, abs=1e-15)
    assert Scenario.from_dict(s.to_dict()) == s


@pytest.mark.parametrize("items, field", [
    (["k9"], "--release"), (["delta1"], "--release"), (["k1", "k1"], "--release"),
    (["k1=0"], "--release k1"), (["k1=-5%"], "--release k1"), (["k1=abc"], "--release k1"),
    (["k1=nan"], "--release k1"), (["k1=2000%"], "--release k1"),
])
def test_bad_release_names_the_option(items, field):
    with pytest.raises(ScenarioError) as exc:
        parse_release(items)
    assert str(exc.value).startswith(field + ":")


def test_release_priors():
    assert parse_release(["k1", "gamma4=10%", "R=0.05"]) == {"k1": 0.2, "gamma4": 0.1, "R": 0.05}


@pytest.mark.parametrize("text, field", [
    ("[[hypothesis]]\nname = 'a'\n", "hypothesis[0]"),
    ("[[hypothesis]]\nname = 'a'\nintegrator = 'ode45'\ndt = 0.001\ndisturbance = false\n",
     "integrator"),
    ("[[hypothesis]]\nname = 'a'\nintegrator = 'rk4'\ndt = -1\ndisturbance = false\n", "dt"),
    ("[[hypothesis]]\nname = 'a'\nintegrator = 'rk4'\ndt = 0.001\ndisturbance = 'yes'\n",
     "disturbance"),
    ("[[hypothesis]]\nname = 'a'\nintegrator = 'rk4'\ndt = 0.001\ndisturbance = false\n"
     "colour = 1\n", "hypothesis[0]"),
    ("[[hypothesis]]\nname = 'a'\nintegrator = 'rk4'\ndt = 0.001\ndisturbance = false\n"
     "[[hypothesis]]\nname = 'a'\nintegrator = 'rk4'\ndt = 0.01\ndisturbance = false\n",
     "hypothesis[1].name"),
    ("[[hypothesis]]\nname = '<script>'\nintegrator = 'rk4'\ndt = 0.001\ndisturbance = false\n",
     "hypothesis.name"),
    ("not = toml = at all", "valid TOML"),
    ("name = 'x'\n", "hypothesis"),
])
def test_bad_hypotheses_file_is_one_line(tmp_path, text, field):
    f = tmp_path / "h.toml"
    f.write_text(text)
    with pytest.raises(ScenarioError) as exc:
        load_hypotheses(f)
    msg = str(exc.value)
    assert field in msg and "\n" not in msg


@pytest.mark.parametrize("kind", ["offset", "lag", "scale"])
def test_shape_of_names_the_shape_that_was_put_in(kind):
    t = np.linspace(0.5, 30, 300)
    y = np.sin(0.4 * t) + 0.3 * np.cos(1.3 * t)
    d = {"offset": 0.05 + 0 * t, "lag": 0.2 * np.gradient(y, t), "scale": 0.1 * y}[kind]
    shape, value, frac = shape_of(d, t, y)
    assert shape == kind and frac > 0.99
    expected = {"offset": 0.05, "lag": 0.2, "scale": 1 / 0.9}[kind]
    assert value == pytest.approx(expected, rel=1e-2)


def test_estimates_name_what_the_data_cannot_tell_apart(paper):
    """A column that only duplicates another makes both undetermined; independent
    informative columns are determined."""
    ps = ParameterSet.for_scenario(paper)
    pan = Panels.paper()
    n = sum(pan.count(p) for p in pan.names)
    rng = np.random.default_rng(0)
    J = rng.normal(size=(n, len(ps))) * 50 / ps.scale[None, :]
    est, ident = estimates(ps, pan, ps.stated, np.zeros(n), J)
    assert all(e.determined for e in est) and ident.rank == len(ps)
    J[:, 1] = J[:, 0] * ps.scale[0] / ps.scale[1]
    est, ident = estimates(ps, pan, ps.stated, np.zeros(n), J)
    assert not est[0].determined and not est[1].determined and est[2].determined
    assert ident.rank == len(ps) - 1


def test_fit_refuses_a_scenario_that_is_not_the_papers_task(paper):
    other = paper.replace(initial=dataclasses.replace(paper.initial, robot=(0.0, 0.0, 0.0)))
    with pytest.raises(ScenarioError, match="scenario"):
        fit(other, hypotheses=[EULER_10MS], until=2.0)


@pytest.fixture(scope="module")
def small_fit(paper):
    hyps = [EULER_10MS, Hypothesis("rk4-10ms", "rk4", 0.01, False),
            Hypothesis("adaptive", "adaptive", 0.01, False)]
    return fit(paper.with_simulation(duration=4.0), hypotheses=hyps, screen=3,
               max_evaluations=6, starts=2, workers=1)


def test_small_fit_end_to_end(small_fit, tmp_path):
    r = small_fit
    assert {row.hypothesis.name for row in r.hypotheses} == {"euler-10ms", "rk4-10ms", "adaptive"}
    assert r.msr_after <= r.msr_before
    assert r.best.cost <= min(s.cost for s in r.screened) + 1e-9
    adaptive = next(row for row in r.hypotheses if row.hypothesis.name == "adaptive")
    assert not adaptive.fitted and "evaluated at the point of" in adaptive.note
    files = r.save(tmp_path / "out")
    assert sorted(p.name for p in files.values()) == sorted(
        ["paper-fitted.toml", "fit.txt", "fit.json", "fit_fig2.png", "fit_fig3.png"])
    s = Scenario.load(files["paper-fitted.toml"])
    assert s.name == "paper-fitted" and s.initial.x3f is not None
    text = r.to_text()
    assert "not determined by the figures" in text and "rank" in text
    # the printed reduction is the re-simulated comparison's
    assert math.isclose(r.msr_before, mean_square_ratio(
        {row.panel: row.ratio for row in r.before.rows if row.n > 0}))


def test_small_fit_does_not_claim_convergence_within_a_budget_of_one(paper):
    r = fit(paper.with_simulation(duration=2.0), hypotheses=[EULER_10MS], screen=1,
            max_evaluations=1, starts=1, workers=1)
    assert not r.converged and "did NOT converge" in r.summary_line()



def test_a_fit_that_rests_on_its_step_is_flagged(paper):
    """_rests_on_step re-simulates at half the step: a fit whose own figure is what half the
    step gives passes; one that claims 10x better than that is flagged."""
    import dataclasses as dc

    from dsclab.verify.studies.fit.search import (STEP_SENSITIVE, _ratios, _rests_on_step,
                                                  _simulate_ratios)
    from dsclab.verify.studies.fit.solve import Solution
    s = paper.with_simulation(duration=3.0)
    ps = ParameterSet.for_scenario(s)
    half = EULER_10MS.apply(s).with_simulation(dt=0.005)
    real = _ratios(_simulate_ratios(half)[0])
    sol = Solution(EULER_10MS, ps.stated, ps.stated, 0.0, 0.0, real, 0, 0, True, "", 0.0)
    assert not _rests_on_step(s, ps, sol)
    small = {k: v / math.sqrt(10 * STEP_SENSITIVE) for k, v in real.items()}
    assert _rests_on_step(s, ps, dc.replace(sol, ratios=small))
