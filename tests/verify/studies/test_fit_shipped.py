"""The shipped fit (design/scenarios/paper-fitted.toml and verify/studies/data/paper-fitted.fit.json).

The issue's target: re-simulating ``paper-fitted`` with the same definitions as ``paper``
reduces the mean over panels of (rms / reading uncertainty)² at least 50-fold; the JSON
written with it states the same figures; every inferred constant has an interval or is
named undetermined.
"""

import math

import pytest
from dsclab.design.scenario import Scenario
from dsclab.verify.sim.simulation import simulate
from dsclab.verify.studies.fit.residuals import mean_square_ratio
from dsclab.verify.studies.fit.shipped import shipped_fit
from dsclab.verify.studies.paper_data import compare, compares_with_paper


def _msr(scenario):
    c = compare(simulate(scenario))
    return mean_square_ratio({r.panel: r.ratio for r in c.rows if r.n > 0}), c


@pytest.fixture(scope="module")
def runs():
    return _msr(Scenario.load("paper")), _msr(Scenario.load("paper-fitted"))


def test_paper_fitted_reduces_the_mean_square_ratio_50_fold(runs):
    (before, _), (after, _) = runs
    assert before / after >= 50.0, (before, after)


def test_the_shipped_json_states_what_the_shipped_scenario_gives(runs):
    (before, cmp_b), (after, cmp_a) = runs
    info = shipped_fit()
    assert math.isclose(info["mean_square_ratio"]["stated"], before, rel_tol=1e-6)
    assert math.isclose(info["mean_square_ratio"]["fitted"], after, rel_tol=1e-6)
    for row in info["panels"]:
        assert math.isclose(row["after"], cmp_a.row(row["panel"]).ratio, rel_tol=1e-6)
        assert math.isclose(row["before"], cmp_b.row(row["panel"]).ratio, rel_tol=1e-6)


def test_every_inferred_constant_has_an_interval_or_is_named_undetermined():
    info = shipped_fit()
    for e in info["estimates"]:
        if e["determined"]:
            assert e["half_width_95"] is not None and e["half_width_95"] >= 0
        else:
            assert e["name"] in info["undetermined"]
    s = Scenario.load("paper-fitted")
    assert s.name == info["fitted_scenario"] == "paper-fitted"
    assert compares_with_paper(s)
    assert s.simulation.integrator == info["best_hypothesis"]["integrator"]
    assert s.simulation.dt == info["best_hypothesis"]["dt"]
