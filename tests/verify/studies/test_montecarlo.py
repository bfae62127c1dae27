"""Tests of dsclab.verify.studies.montecarlo: spread parsing, reproducibility, worst cases that reproduce."""

import json
import math

import numpy as np
import pytest
from dsclab.design.errors import ScenarioError
from dsclab.design.params import PhysicalParams
from dsclab.design.scenario import Scenario
from dsclab.verify import simulate
from dsclab.verify.sim.errors import DivergenceError
from dsclab.verify.sim.metrics import METRICS, MetricOptions, trace_metrics
from dsclab.verify.studies.montecarlo import (
    montecarlo,
    parse_spread,
    perturbed_scenarios,
)

OPTS = MetricOptions(t0=1.0)


@pytest.fixture(scope="module")
def short():
    return Scenario.load("paper").with_simulation(duration=3.0)


@pytest.mark.parametrize("text,value", [("20%", 0.2), ("0.2", 0.2), (0.2, 0.2), ("5 %", 0.05),
                                        (0, 0.0), ("0%", 0.0), ("99.5%", 0.995)])
def test_spread_accepts_fractions_and_percentages(text, value):
    assert parse_spread(text) == pytest.approx(value)


@pytest.mark.parametrize("bad", ["abc", "-5%", "100%", 1.0, "1", True, None, float("nan"),
                                 "20%%", ""])
def test_spread_validation_one_line(bad):
    with pytest.raises(ScenarioError) as info:
        parse_spread(bad)
    assert info.value.field == "--spread" and "\n" not in str(info.value)


def test_perturbation_every_parameter_within_spread(short):
    variants, factors, seeds = perturbed_scenarios(short, n=50, spread=0.2, seed=11)
    assert factors.shape == (50, 22)
    assert np.all((factors >= 0.8) & (factors <= 1.2))
    assert np.all(factors.std(axis=0) > 0.05)             # every parameter is perturbed
    assert len(set(seeds.tolist())) == 50
    base = short.physical.vector()
    for v, f, sd in zip(variants[:3], factors, seeds):
        assert np.array_equal(v.physical.vector(), base * f)
        assert v.disturbance.seed == sd and v.gains == short.gains
    with pytest.raises(ScenarioError, match="--n"):
        perturbed_scenarios(short, n=0, spread=0.2)


def test_reproducible_with_a_seed(short):
    a = montecarlo(short, n=6, spread="20%", seed=5, options=OPTS, worst=2)
    b = montecarlo(short, n=6, spread=0.2, seed=5, options=OPTS, worst=2)
    c = montecarlo(short, n=6, spread=0.2, seed=6, options=OPTS, worst=2)
    assert np.array_equal(a.factors, b.factors) and np.array_equal(a.seeds, b.seeds)
    assert [r["rms_S11"] for r in a.rows] == [r["rms_S11"] for r in b.rows]
    assert a.worst == b.worst
    assert not np.array_equal(a.factors, c.factors)
    assert [r["rms_S11"] for r in a.rows] != [r["rms_S11"] for r in c.rows]


def test_worst_case_files_reproduce_their_metrics(short, tmp_path):
    mc = montecarlo(short, n=8, spread=0.3, seed=2, options=OPTS, worst=3, out=tmp_path)
    errs = [math.hypot(mc.rows[i]["rms_S11"], mc.rows[i]["rms_S12"]) for i in mc.worst]
    assert errs == sorted(errs, reverse=True)
    assert max(errs) == max(math.hypot(r["rms_S11"], r["rms_S12"]) for r in mc.rows)
    for rank, i in enumerate(mc.worst):
        path = tmp_path / f"worst-{rank + 1:02d}.toml"
        scen = Scenario.load(path)
        assert scen.name.endswith(f"montecarlo-worst-{rank + 1:02d}")
        want = mc.rows[i]
        try:
            got = trace_metrics(simulate(scen), OPTS)
        except DivergenceError:
            assert want["diverged"]
            continue
        for m in METRICS:
            if math.isnan(want[m]):
                assert math.isnan(got[m]), m
            else:
                assert abs(got[m] - want[m]) <= 1e-12 * max(1.0, abs(want[m])), m
        meta = json.loads((tmp_path / f"worst-{rank + 1:02d}.json").read_text())
        assert meta["run"] == i and meta["options"]["t0"] == 1.0


def test_band_fraction_and_outputs(short, tmp_path):
    mc = montecarlo(short, n=10, spread=0.2, seed=0, band=0.3, options=OPTS, worst=1,
                    out=tmp_path)
    by_hand = np.mean([(not r["diverged"]) and max(r["max_S11"], r["max_S12"]) <= 0.3
                       for r in mc.rows])
    assert mc.fraction_in_band == pytest.approx(by_hand)
    tighter = montecarlo(short, n=10, spread=0.2, seed=0, band=0.01, options=OPTS, worst=0)
    assert tighter.fraction_in_band <= mc.fraction_in_band
    assert {"montecarlo.txt", "montecarlo.json", "montecarlo.png", "worst-01.toml"} <= set(mc.files)
    data = json.loads((tmp_path / "montecarlo.json").read_text())
    assert len(data["runs"]) == 10 and data["parameters"] == list(PhysicalParams.names())
    text = mc.report()
    assert "within the tracking band" in text and "rank-correlated" in text
    with pytest.raises(ScenarioError, match="--band"):
        montecarlo(short, n=2, band=-1.0, options=OPTS)


def test_a_constant_metric_is_reported_and_not_drawn(short, tmp_path):
    """max |u| is the t = 0 spike in every run: said once, greyed; the late peak varies."""
    mc = montecarlo(short, n=6, spread=0.2, seed=0, options=OPTS, worst=0, out=tmp_path)
    const = mc.constant()
    assert "max_u" in const and "max_u_late" not in const and const["max_u"].time == 0.0
    assert const["max_u"].value == pytest.approx(mc.nominal["max_u"], rel=1e-12)
    late = mc.values("max_u_late")
    assert np.ptp(late) > 1e-3 * late.max()                  # the late peak does move
    assert np.all(mc.values("t_max_u_late") >= OPTS.t0)
    text = mc.report()
    assert "max_u: constant: " in text and "not drawn" in text
    assert "max_u_late" in text and "(constant)" not in text.split("max_u_late", 1)[1].split("\n")[0]
    data = json.loads((tmp_path / "montecarlo.json").read_text())
    assert set(data["constant"]) == set(const) and data["constant"]["max_u"]["time"] == 0.0


def test_the_constant_flag_flips_when_a_metric_varies(short):
    """Feed the study rows whose max |u| varies: it is no longer reported constant."""
    mc = montecarlo(short, n=4, spread=0.2, seed=0, options=OPTS, worst=0)
    assert "max_u" in mc.constant()
    mc.rows[1]["max_u"] *= 1.01
    assert "max_u" not in mc.constant() and "max_u: constant" not in mc.report()
