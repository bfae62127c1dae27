"""Mutation tests and counterexample re-evaluation for :mod:`dsclab.design.assumptions`.

``assumption1`` (bounded disturbance) and ``assumption3`` (v_r > 0) are
recorded ``refuted`` for the Section IV scenario.

- The counterexamples are recomputed without the check's helpers:
  P(|τ_di| > d_mi) = erfc(d_m/(σ√2)) = erfc(0.5) ≈ 0.4795 with ``math.erfc``
  (σ² = 0.5, d_m = 0.5 as printed), and a seeded Gaussian sample drawn here
  with numpy; v_r = 0 at t = 0, 15, 30, 45 s from the printed reference
  formulas with ``math.cos``.
- A disturbance-free scenario and a reference lifted away from 0 flip the
  verdicts to ``holds``; the unmutated scenario data through the same keywords
  give the recorded verdicts.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from dsclab.design.assumptions import check_assumption1, check_assumption3
from dsclab.design.scenario import Disturbance, Scenario
from dsclab.design.schedule import Schedule, Segment
from dsclab.symbolic.checking import REGISTRY, Verdict

SIGMA2, D_M = 0.5, 0.5            # Section IV: variance 0.5, d_m1 = d_m2 = 0.5


def v_r_paper(t: float) -> float:
    """v_r of Section IV, written from the paper's piecewise schedule (t in s)."""
    if t < 5:
        return 0.25 * (1 - math.cos(math.pi * t / 5))
    if t < 10:
        return 0.5
    if t < 15:
        return 0.25 * (1 + math.cos(math.pi * t / 5))
    if t < 45:
        return 0.25 * (1 - math.cos(2 * math.pi * t / 15))
    if t < 50:
        return 0.25 * (1 + math.cos(math.pi * t / 5))
    return 0.5


@pytest.mark.parametrize("cid, run", [
    pytest.param("assumption1", lambda: check_assumption1(
        disturbance=Scenario.paper().disturbance, d_m=(D_M, D_M)), id="assumption1"),
    pytest.param("assumption3", lambda: check_assumption3(schedule=Scenario.paper().reference),
                 id="assumption3"),
])
def test_unmutated_scenario_through_the_keyword_gives_the_recorded_verdict(cid, run):
    """The Section IV data passed explicitly reproduce the registry's verdict (refuted)."""
    assert run().verdict == REGISTRY[cid].expect == Verdict.REFUTED


# --- assumption1 -------------------------------------------------------------------------------

def test_assumption1_exceedance_probability_is_erfc_one_half():
    """P(|N(0, 0.5)| > 0.5) = erfc(0.5/(√0.5·√2)) = erfc(0.5) = 0.4795…, recomputed with math.erfc."""
    c = check_assumption1().counterexample
    p = math.erfc(D_M / (math.sqrt(SIGMA2) * math.sqrt(2)))
    assert math.isclose(p, math.erfc(0.5), rel_tol=1e-15)
    assert math.isclose(p, 0.4795001221869535, rel_tol=1e-12)
    assert math.isclose(c["P_exceed"], p, rel_tol=1e-12)


def test_assumption1_reported_draw_exceeds_the_bound_and_the_tail_matches_a_fresh_sample():
    """The reported draw breaks |τ_d1| ≤ d_m1, and a seeded Gaussian sample drawn here exceeds
    d_m about erfc(0.5) of the time (60 000 × 2 draws: ±0.01 is > 7 standard errors)."""
    c = check_assumption1().counterexample
    (key,) = [k for k in c if k.startswith("tau_d")]
    wheel = key[-1]
    assert abs(c[key]) > c[f"d_m{wheel}"] == D_M
    assert 0.0 <= c["t"] < 60.0 and math.isclose(c["t"] * 1000, round(c["t"] * 1000), abs_tol=1e-6)
    draws = np.random.default_rng(2024).normal(0.0, math.sqrt(SIGMA2), size=(60_000, 2))
    share = float(np.mean(np.abs(draws) > D_M))
    assert abs(share - math.erfc(0.5)) < 0.01


def test_assumption1_reported_draw_is_the_largest_of_the_seeded_realization():
    """Re-drawn with numpy as the scenario describes it (default_rng(0), one N(0, 0.5) pair per
    1 ms hold, 60 s): the largest |τ_d| and its time are the ones the check reports."""
    c = check_assumption1().counterexample
    table = np.random.default_rng(0).normal(0.0, math.sqrt(SIGMA2), size=(60_000, 2)).T
    i, k = np.unravel_index(np.argmax(np.abs(table)), table.shape)
    assert c[f"tau_d{i + 1}"] == pytest.approx(table[i, k], rel=1e-12)
    assert c["t"] == pytest.approx(k * 1e-3, abs=1e-9)


@pytest.mark.parametrize("disturbance", [
    pytest.param(Disturbance(kind="none"), id="no-disturbance"),
    pytest.param(Disturbance(variance=0.0), id="zero-variance"),
])
def test_assumption1_holds_without_disturbance(disturbance):
    """No noise: |τ_d| = 0 ≤ d_m, 'refuted' → 'holds'."""
    f = check_assumption1(disturbance=disturbance)
    assert f.verdict == Verdict.HOLDS != REGISTRY["assumption1"].expect


def test_assumption1_stays_refuted_for_a_larger_bound():
    """Not a flip, rightly: a Gaussian is unbounded, so d_m = 2 is still exceeded, with
    P = erfc(2/(√0.5·√2)) = erfc(2) ≈ 0.0047 > 0 (math.erfc)."""
    f = check_assumption1(d_m=(2.0, 2.0))
    assert f.verdict == Verdict.REFUTED
    assert math.isclose(f.counterexample["P_exceed"], math.erfc(2.0), rel_tol=1e-12)
    assert f.counterexample["P_exceed"] > 0


# --- assumption3 -------------------------------------------------------------------------------

def test_assumption3_zeros_of_v_r_recomputed_with_math_cos():
    """v_r = 0 at t = 0, 15, 30, 45 s by the printed formulas, ≥ 0 everywhere (so min v_r = 0),
    and the check's counterexample (t = 15 s) is one of them."""
    c = check_assumption3().counterexample
    for t in (0.0, 15.0, 30.0, 45.0):
        assert abs(v_r_paper(t)) < 1e-15, t
    assert c["t"] == 15.0 and abs(c["v_r"]) < 1e-15
    assert abs(c["v_r"] - v_r_paper(c["t"])) < 1e-15
    assert c["omega_r"] == pytest.approx(0.2 * v_r_paper(c["t"]), abs=1e-15)   # ω_r = v_r/5
    grid = np.linspace(0.0, 60.0, 60_001)
    values = np.array([v_r_paper(t) for t in grid])
    assert values.min() > -1e-15 and np.isclose(values.max(), 0.5)


def test_assumption3_check_reports_the_same_zeros():
    """The evidence names exactly the zeros recomputed above."""
    assert "t = 0, 15, 30, 45 s" in check_assumption3().evidence


@pytest.mark.parametrize("schedule", [
    pytest.param(lambda: Schedule(tuple(dataclasses.replace(s, v_offset=s.v_offset + 0.05)
                                        for s in Scenario.paper().reference.segments)),
                 id="reference-lifted-by-0.05"),
    pytest.param(lambda: Schedule((Segment(0, 60, v_offset=0.5),)), id="constant-0.5"),
])
def test_assumption3_holds_for_a_reference_bounded_away_from_zero(schedule):
    """A schedule with min v_r > 0 flips 'refuted' → 'holds'."""
    f = check_assumption3(schedule=schedule())
    assert f.verdict == Verdict.HOLDS != REGISTRY["assumption3"].expect, f.evidence


def test_assumption_counterexamples_are_confirmed_by_refutes():
    """Each refuted assumption's ``refutes`` accepts its counterexample and rejects a point
    that satisfies the assumption."""
    from dsclab.design.assumptions import check_assumption1, check_assumption3
    f1, f3 = check_assumption1(), check_assumption3()
    assert f1.refutes(f1.counterexample) and f3.refutes(f3.counterexample)
    i = next(k for k in f1.counterexample if k.startswith("tau_d"))
    assert not f1.refutes({**f1.counterexample, i: 0.0})
    assert not f3.refutes({**f3.counterexample, "v_r": 0.25})
