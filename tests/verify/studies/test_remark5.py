"""Tests of dsclab.verify.studies.remark5: the verdict logic, its checks against the data, the study."""

import json
import math

import numpy as np
import pytest
from dsclab.design.errors import ScenarioError
from dsclab.design.scenario import Scenario
from dsclab.verify.sim.metrics import MetricOptions
from dsclab.verify.studies.remark5 import (
    DEFAULT_POINTS,
    FILES,
    PIECES,
    VERDICTS,
    Piece,
    PieceResult,
    Remark5Study,
    judge,
    remark5_study,
    study_seeds,
)
from dsclab.verify.studies.sensitivity import evaluate_in_batches

X = np.array([0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0])
NO = np.zeros(X.size, bool)


def _mask(*idx):
    m = NO.copy()
    m[list(idx)] = True
    return m


# -- judge on synthetic curves ------------------------------------------------------------

def test_monotone_decreasing_holds():
    v = judge(X, 1.0 / X, diverged=NO, saturated=NO)
    assert (v.kind, v.limit, v.failure, v.best) == ("holds", 7, None, 7)
    assert v.text(X, "k1") == "holds over the whole sweep"


def test_diverges_at_the_end_holds_up_to():
    e = 1.0 / X
    e[6:] = np.nan
    v = judge(X, e, diverged=_mask(6, 7), saturated=NO)
    assert (v.kind, v.limit, v.failure) == ("holds up to", 5, "diverged")
    assert v.text(X, "k1") == "holds up to k1 = 30, then fails (diverged)"


def test_saturation_ends_the_stretch_even_if_the_error_keeps_falling():
    v = judge(X, 1.0 / X, diverged=NO, saturated=_mask(5, 6, 7))
    assert (v.kind, v.limit, v.failure) == ("holds up to", 4, "saturated")


def test_error_grows_after_a_minimum():
    e = np.array([8, 4, 2, 1, 1.5, 2, 3, 4], float)
    v = judge(X, e, diverged=NO, saturated=NO)
    assert (v.kind, v.limit, v.failure, v.best) == ("holds up to", 3, "error grows", 3)
    assert v.text(X, "γ1") == "holds up to γ1 = 3, then fails (error grows)"


def test_flat_curve_is_no_effect_and_a_failure_after_it_is_named():
    e = 1.0 + 1e-3 * np.sin(np.arange(X.size))
    assert judge(X, e, diverged=NO, saturated=NO).kind == "no effect"
    e2 = e.copy()
    e2[-1] = np.nan
    v = judge(X, e2, diverged=_mask(7), saturated=NO)
    assert (v.kind, v.limit, v.failure) == ("no effect", 6, "diverged")
    assert v.text(X, "γ4") == "no effect up to γ4 = 100, then fails (diverged)"


def test_growing_error_is_refuted():
    v = judge(X, np.linspace(1.0, 2.0, X.size), diverged=NO, saturated=NO)
    assert v.kind == "refuted" and v.failure == "error grows"
    assert v.text(X, "k3").startswith("refuted")


def test_divergence_at_the_start_is_consistent_with_the_claim():
    e = 1.0 / X
    e[:2] = np.nan
    v = judge(X, e, diverged=_mask(0, 1), saturated=NO)
    assert v.kind == "holds"
    e[:2] = np.nan
    e[-1] = np.nan
    v = judge(X, e, diverged=_mask(0, 1, 7), saturated=NO)
    assert (v.kind, v.limit, v.failure) == ("holds up to", 6, "diverged")


def test_small_wiggles_within_tolerance_do_not_stop_the_stretch():
    e = np.array([8, 4, 2, 1, 1.005, 0.9, 0.8, 0.7])
    assert judge(X, e, diverged=NO, saturated=NO).kind == "holds"
    assert judge(X, e, diverged=NO, saturated=NO, rel_tol=0.001).kind == "holds up to"


def test_plateau_is_reported_as_levelling_off():
    e = np.array([8, 4, 2, 1.0, 1.001, 1.0, 0.999, np.nan])
    v = judge(X, e, diverged=_mask(7), saturated=NO)
    assert (v.kind, v.limit, v.level) == ("holds up to", 6, 3)


def test_every_run_failing():
    v = judge(X, np.full(X.size, np.nan), diverged=~NO, saturated=NO)
    assert v.kind == "refuted" and v.limit is None
    with pytest.raises(ValueError, match="same length"):
        judge(X, [1.0], diverged=NO, saturated=NO)


def test_pieces_are_the_fifteen_of_remark5():
    up = [p.parameter for p in PIECES if p.direction == "increase"]
    down = [p.parameter for p in PIECES if p.direction == "decrease"]
    assert up == ["k1", "k2", "k3", "k4", "k5", "gamma1", "gamma2", "gamma3", "gamma4"]
    assert down == ["tau2", "tau3", "sigma1", "sigma2", "sigma3", "sigma4"]
    assert Piece("gamma3", "increase").claim == "increasing γ3 reduces the tracking error"


# -- verdicts checked against their own data -------------------------------------------------

def _row(e, *, diverged=False, u=10.0):
    nan = float("nan")
    return {"rms_S11": nan if diverged else e, "rms_S12": nan if diverged else 0.0,
            "rms_Sbar13": nan if diverged else 0.0, "max_u": nan if diverged else u,
            "diverged": float(diverged), "diverged_time": 1.0 if diverged else nan}


def _piece(x, e, *, seeds=(0, 1), diverged=(), saturated=(), x_tol=0.05, verdict=None,
           spread=1e-4):
    """A hand-made PieceResult: error e[i] at x[i] for every seed (± spread), judged unless given."""
    x = np.asarray(x, float)
    runs = []
    for i, v in enumerate(e):
        runs.append({s: _row(v * (1 + spread * (k - 0.5)), diverged=i in diverged,
                             u=100.0 if i in saturated else 10.0)
                     for k, s in enumerate(seeds)})
    p = PieceResult(Piece("k1", "increase"), float(x[0]), x, runs, tuple(seeds),
                    np.ones(x.size, bool), None, 50.0, x_tol)
    p.verdict = verdict or judge(x, p.sweep_error, diverged=p.diverged, saturated=p.saturated)
    return p


def _dense(lo, hi, n):
    return np.geomspace(lo, hi, n)


def test_a_consistent_hand_made_piece_has_no_contradiction():
    x = _dense(1.0, 10.0, 60)                         # neighbours 4 % apart: located
    e = np.log(x / 4.0) ** 2 + 1.0
    p = _piece(x, e, diverged=(59,))
    assert p.verdict.kind == "holds up to" and p.verdict.failure == "error grows"
    assert p.contradictions() == []
    assert "within 5 %" in p.text() and "± " in p.text()


def test_a_planted_smaller_error_contradicts_smallest_at():
    x = _dense(1.0, 10.0, 60)
    e = np.log(x / 4.0) ** 2 + 1.0
    p = _piece(x, e)
    good = p.verdict
    e2 = e.copy()
    e2[50] = 0.5                                      # a value far beyond the minimum, lower
    q = _piece(x, e2, verdict=good)                   # the old verdict on the new data
    bad = q.contradictions()
    assert any("smallest at" in c and "0.5 m" in c for c in bad)
    assert any("the error beyond it is smaller" in c for c in bad)


def test_a_limit_read_off_a_coarse_grid_is_not_located():
    x = np.array([0.3, 1.0, 3.0, 9.49, 30.0])         # the half-decade grid
    e = np.array([0.17, 0.12, 0.0615, 0.089, 0.082])
    p = _piece(x, e)
    assert (p.verdict.kind, p.verdict.limit) == ("holds up to", 2)
    bad = p.contradictions()
    assert any("not located within 5 %" in c for c in bad)
    assert _piece(x, e, x_tol=None).contradictions() == []   # unrefined: no claim of 5 %


def test_a_wrong_failure_kind_and_a_failure_inside_the_stretch_are_caught():
    x = _dense(1.0, 2.0, 16)
    e = 1.0 / x
    p = _piece(x, e, diverged=(15,))
    assert p.verdict.failure == "diverged" and p.contradictions() == []
    wrong = dataclasses_replace(p.verdict, failure="saturated")
    assert any("does not saturate" in c for c in _piece(x, e, diverged=(15,),
                                                         verdict=wrong).contradictions())
    inside = _piece(x, e, diverged=(7, 15), verdict=p.verdict)
    assert any("contains the failing value" in c for c in inside.contradictions())


def test_no_effect_and_levelling_off_are_checked():
    x = _dense(1.0, 2.0, 16)
    flat = _piece(x, 1.0 + 1e-4 * np.sin(np.arange(16)))
    assert flat.verdict.kind == "no effect" and flat.contradictions() == []
    steep = _piece(x, 1.0 / x, verdict=flat.verdict)
    assert any("'no effect', but the error changes" in c for c in steep.contradictions())
    e = np.r_[1.0 / x[:8], np.full(8, 1.0 / x[7])]
    lev = _piece(x, e)
    assert lev.verdict.level is not None and lev.contradictions() == []
    moved = dataclasses_replace(lev.verdict, level=2)
    assert any("levels off" in c for c in _piece(x, e, verdict=moved).contradictions())


def test_study_contradictions_collects_the_pieces():
    x = np.array([0.3, 1.0, 3.0, 9.49, 30.0])
    p = _piece(x, np.array([0.17, 0.12, 0.0615, 0.089, 0.082]))
    st = Remark5Study("hand-made", [p], {"rms_S11": 0.06, "rms_S12": 0.0, "max_u": 25.0},
                      50.0, 20.0, 0.0, 10, seeds=(0, 1))
    assert st.contradictions() and all(c.startswith("k1: ") for c in st.contradictions())
    assert f"contradicted by their own data: {len(st.contradictions())}" in st.report()


def test_the_verdict_and_its_checks_follow_the_scenario_seed():
    # seed 1 is offset by a different amount at each value, reordering the seed means
    x = _dense(1.0, 10.0, 60)
    e = np.log(x / 4.0) ** 2 + 1.0
    p = _piece(x, e)
    b = p.verdict.best
    for j, r in enumerate(p.runs):
        r[1] = _row(e[j] + (0.0 if j == b else -1e-3 * (1 + j % 2)) + 1e-2)
    q = _piece(x, e, verdict=judge(x, p.sweep_error, diverged=p.diverged, saturated=p.saturated))
    q.runs = p.runs
    assert np.argmin(q.error) != b                    # the seed means would name another best
    assert q.verdict.best == b and q.contradictions() == []
    assert b in q.reported() and q.reported() == sorted(q.reported())


def test_a_replicate_that_fails_makes_its_value_fail():
    x = _dense(1.0, 10.0, 60)
    e = np.log(x / 4.0) ** 2 + 1.0
    p = _piece(x, e)
    b = p.verdict.best
    p.runs[b][1] = _row(e[b], u=100.0)                # another seed saturates at the best
    assert p.saturated[b] and not p.ok[b]
    assert any("failing value" in c for c in p.contradictions())   # the old verdict is wrong
    v = judge(x, p.sweep_error, diverged=p.diverged, saturated=p.saturated)
    assert v.best != b and v.failure == "saturated"


def _fake_evaluate(calls, bad_seed, band=(4.45, 4.75)):
    """A stand-in for the batched runner: k1's error, smallest at 4.6; ``bad_seed`` saturates
    on ``band`` (every seed above k1 = 40), every seed diverges above 90."""
    def evaluate(scenarios, **kw):
        calls.append(len(scenarios))
        rows = []
        for sc in scenarios:
            k1, seed = sc.gains.k1, sc.disturbance.seed
            u = 100.0 if (band[0] < k1 < band[1] and seed == bad_seed) or k1 > 40 else 20.0
            rows.append({"rms_S11": 0.05 + 0.01 * math.log(k1 / 4.6) ** 2 + 1e-5 * (seed % 3),
                         "rms_S12": 0.0, "rms_Sbar13": 0.0, "max_u": u,
                         "diverged": float(k1 > 90),
                         "diverged_time": 1.0 if k1 > 90 else float("nan")})
        return rows
    return evaluate


@pytest.mark.parametrize("bad", [False, True])
def test_refinement_on_one_seed_replicates_the_stated_values_and_repasses_on_failure(
        monkeypatch, bad):
    from dsclab.verify.studies import remark5_run
    s = Scenario.load("paper").with_simulation(duration=3.0, integrator="rk4")
    seeds = study_seeds(s)
    calls = []
    monkeypatch.setattr(remark5_run, "evaluate_in_batches",
                        _fake_evaluate(calls, seeds[-1] if bad else None))
    st = remark5_study(s, pieces=(Piece("k1", "increase"),), options=MetricOptions(t0=1.0),
                       fine_check=False)
    p = st.pieces[0]
    assert st.runs["coarse"] == DEFAULT_POINTS           # the nominal k1 = 3 is the base run
    assert sum(calls) == st.n_runs
    assert np.all(p.n_seeds[p.reported()] == 3)          # the stated values have every seed
    assert (p.n_seeds == 1).sum() > p.values.size // 2   # the others only the scenario's
    assert st.contradictions() == []
    v = p.verdict
    best = p.values[v.best]
    if bad:          # a seed saturates around the seed-0 minimum: the value fails, the best moves
        assert v.failure == "saturated" and p.saturated.any() and not 4.45 < best < 4.75
        assert p.boundary(v.best) is not None            # located on the saturation's edge
    else:
        assert v.failure == "error grows" and best == pytest.approx(4.6, rel=0.05)
        assert p.located(v.best) <= 0.05 * (1 + 1e-9)


def dataclasses_replace(obj, **kw):
    import dataclasses
    return dataclasses.replace(obj, **kw)


# -- the study -----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def short_study(tmp_path_factory):
    s = Scenario.load("paper").with_simulation(duration=3.0, integrator="rk4")
    out = tmp_path_factory.mktemp("remark5")
    return remark5_study(s, out=out, points=4, options=MetricOptions(t0=1.0)), out


def test_study_gives_a_verdict_per_piece_and_writes_files(short_study):
    st, out = short_study
    assert [p.piece for p in st.pieces] == list(PIECES)
    assert all(p.verdict.kind in VERDICTS for p in st.pieces)
    assert sum(st.counts().values()) == 15
    assert st.runs["coarse"] == 1 + 15 * 3 and st.n_runs == sum(st.runs.values())
    assert st.seeds == study_seeds(Scenario.load("paper")) and len(st.seeds) == 3
    for p in st.pieces:
        assert p.coarse.sum() == 4
        x = p.values if p.piece.direction == "increase" else p.values[::-1]
        assert np.all(np.diff(x) > 0)                      # ordered along Remark 5
        assert np.isclose(p.values, p.nominal).any()       # the scenario's value is swept
        assert np.all(p.n_seeds[p.reported()] == 3)        # every stated value has every seed
        if p.verdict.failure == "diverged":
            assert p.fine_check is not None and p.fine_check["dt"] == pytest.approx(1e-4)
    assert st.u_limit == pytest.approx(2 * st.nominal["max_u"])
    lines = st.report().splitlines()
    assert sum(1 for ln in lines if "reduces the tracking error" in ln) == 15
    assert sorted(st.files) == sorted(FILES)
    data = json.loads((out / "remark5.json").read_text())
    assert [p["verdict"] for p in data["pieces"]] == [p.verdict.kind for p in st.pieces]
    assert (out / "remark5.png").stat().st_size > 50_000
    assert "status" in (out / "remark5.txt").read_text()


def test_the_short_study_refines_and_contradicts_none_of_its_verdicts(short_study):
    st, _ = short_study
    assert st.runs["replicate"] > 0 and st.runs["refine"] > 0
    assert st.contradictions() == []
    assert "contradicted by their own data: 0" in st.report()
    for p in st.pieces:
        v = p.verdict
        if v.kind == "holds up to":                        # the limit is located within 5 %
            side = "both" if v.failure == "error grows" else "next"
            assert p.located(v.limit, side=side) <= 0.05 * (1 + 1e-9)


def test_the_json_lets_a_reader_recheck_the_verdicts(short_study):
    st, out = short_study
    data = json.loads((out / "remark5.json").read_text())
    assert data["seeds"] == list(st.seeds) and data["contradictions"] == []
    for p, d in zip(st.pieces, data["pieces"]):
        # the scenario seed's error of the valid values, recomputed from the per-seed runs
        sweep = {}
        for pt in d["points"]:
            runs = pt["runs"]
            if not any(r["diverged"] or r["saturated"] for r in runs):
                sweep[pt["value"]] = [r["error"] for r in runs if r["seed"] == st.seeds[0]][0]
        if d["best"] is not None and sweep:
            assert min(sweep, key=sweep.get) == pytest.approx(d["best"]["value"], rel=1e-12)
            assert d["best"]["n_seeds"] == 3 and d["best"]["sd"] is not None
        assert len(d["points"]) == p.values.size


def test_study_rejects_bad_settings():
    s = Scenario.load("paper").with_simulation(duration=3.0, integrator="rk4")
    with pytest.raises(ScenarioError, match="t0"):
        remark5_study(s)
    with pytest.raises(ScenarioError, match="points"):
        remark5_study(s, points=1, options=MetricOptions(t0=1.0))
    with pytest.raises(ScenarioError, match="seeds"):
        remark5_study(s, seeds=0, options=MetricOptions(t0=1.0))
    with pytest.raises(ScenarioError, match="x_tol"):
        remark5_study(s, x_tol=0.0, options=MetricOptions(t0=1.0))


def test_seeds_come_from_the_scenarios_disturbance_seed():
    s = Scenario.load("paper")
    a, b = study_seeds(s.with_noise(True, seed=5)), study_seeds(s.with_noise(True, seed=6))
    assert a[0] == 5 and b[0] == 6 and a != b and a == study_seeds(s.with_noise(True, seed=5))
    assert study_seeds(s, 1) == (s.disturbance.seed,)


def test_explicit_voltage_limit_marks_saturation():
    s = Scenario.load("paper").with_simulation(duration=2.0, integrator="rk4")
    st = remark5_study(s, points=3, pieces=[Piece("k5", "increase")], u_limit=1.0,
                       options=MetricOptions(t0=1.0), fine_check=False, seeds=1, refine=False)
    p = st.pieces[0]
    u = np.array([r["max_u"] for r in p.rows])
    assert np.array_equal(p.saturated, ~p.diverged & (u > 1.0)) and p.saturated.any()
    assert "max |u| > 1 V" in p.text()
    if p.verdict.limit is not None and p.verdict.limit + 1 < len(u):
        assert p.verdict.failure != "error grows" or not p.saturated[p.verdict.limit + 1]


@pytest.mark.slow
def test_k1_best_on_the_paper_lies_between_the_grid_points_and_matches_a_fine_sweep():
    """k1 alone on the paper scenario (about 150 runs): refined best vs 25 log-spaced values."""
    s = Scenario.load("paper")
    st = remark5_study(s, pieces=(Piece("k1", "increase"),))
    p = st.pieces[0]
    assert st.contradictions() == []
    b = p.verdict.best
    x_best, e_best = p.values[b], p.error[b]
    assert 3.0 < x_best < 9.487 and p.located(b) <= 0.05 * (1 + 1e-9)
    fine = np.geomspace(3.0, 9.487, 25)
    scen = [s.replace(gains=s.gains.replace(k1=float(v)),
                      disturbance=dataclasses_replace(s.disturbance, seed=seed))
            for seed in st.seeds for v in fine]
    rows = evaluate_in_batches(scen)
    err = np.array([np.hypot(r["rms_S11"], r["rms_S12"]) for r in rows]).reshape(3, 25)
    mean = err.mean(axis=0)
    x_fine = fine[int(np.argmin(mean))]
    # the fine grid's own step is 4.9 %, so its argmin is within half of it of the truth:
    # the two agree within the study's 5 % plus half a fine step
    assert abs(math.log(x_best / x_fine)) <= math.log(1.05) + 0.5 * math.log(fine[1] / fine[0])
    # and the errors agree within 2 % (a 5 % shift in x costs less than that near the minimum)
    assert e_best == pytest.approx(mean.min(), rel=0.02)


@pytest.mark.slow
def test_paper_verdicts_recorded():
    """The full study of the paper scenario: the verdicts found when it was written."""
    st = remark5_study(Scenario.load("paper"))
    assert st.contradictions() == []
    kinds = {p.piece.parameter: p.verdict.kind for p in st.pieces}
    assert kinds["k3"] == "refuted"
    assert kinds["sigma3"] == kinds["sigma4"] == "no effect"
    assert kinds["k1"] == "holds up to" and kinds["sigma2"] == "holds"
    k1 = st.pieces[0]
    assert 3.0 < k1.values[k1.verdict.limit] < 9.487
    tau2 = st.pieces[[p.piece.parameter for p in st.pieces].index("tau2")]
    assert tau2.verdict.failure == "diverged" and tau2.fine_check["diverged"] is False
