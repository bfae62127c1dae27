"""Tests of dsclab.verify.studies.remark5: the verdict logic on synthetic curves, the study, the paper step."""

import json

import numpy as np
import pytest
from dsclab.design.errors import ScenarioError
from dsclab.design.scenario import Scenario
from dsclab.verify.sim.metrics import MetricOptions
from dsclab.verify.studies.remark5 import (
    FILES,
    PIECES,
    VERDICTS,
    Piece,
    judge,
    remark5_study,
)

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


# -- the study -----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def short_study(tmp_path_factory):
    s = Scenario.load("paper").with_simulation(duration=3.0)
    out = tmp_path_factory.mktemp("remark5")
    return remark5_study(s, out=out, points=4, options=MetricOptions(t0=1.0)), out


def test_study_gives_a_verdict_per_piece_and_writes_files(short_study):
    st, out = short_study
    assert [p.piece for p in st.pieces] == list(PIECES)
    assert all(p.verdict.kind in VERDICTS for p in st.pieces)
    assert sum(st.counts().values()) == 15
    assert st.n_runs >= 1 + 15 * 4
    for p in st.pieces:
        assert p.values.size == 4
        x = p.values if p.piece.direction == "increase" else p.values[::-1]
        assert np.all(np.diff(x) > 0)                      # ordered along Remark 5
        assert np.isclose(p.values, p.nominal).any()       # the scenario's value is swept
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


def test_study_rejects_bad_settings():
    s = Scenario.load("paper").with_simulation(duration=3.0)
    with pytest.raises(ScenarioError, match="t0"):
        remark5_study(s)
    with pytest.raises(ScenarioError, match="points"):
        remark5_study(s, points=1, options=MetricOptions(t0=1.0))


def test_explicit_voltage_limit_marks_saturation():
    s = Scenario.load("paper").with_simulation(duration=2.0)
    st = remark5_study(s, points=3, pieces=[Piece("k5", "increase")], u_limit=1.0,
                       options=MetricOptions(t0=1.0), fine_check=False)
    p = st.pieces[0]
    u = np.array([r["max_u"] for r in p.rows])
    assert np.array_equal(p.saturated, ~p.diverged & (u > 1.0)) and p.saturated.any()
    assert "max |u| > 1 V" in p.text()
    if p.verdict.limit is not None and p.verdict.limit + 1 < len(u):
        assert p.verdict.failure != "error grows" or not p.saturated[p.verdict.limit + 1]


@pytest.mark.slow
def test_paper_verdicts_recorded():
    """The full study of the paper scenario (about 25 s): the verdicts found when it was written."""
    st = remark5_study(Scenario.load("paper"))
    kinds = {p.piece.parameter: p.verdict.kind for p in st.pieces}
    assert kinds["k3"] == "refuted"
    assert kinds["sigma3"] == kinds["sigma4"] == "no effect"
    assert kinds["k1"] == "holds up to" and kinds["sigma2"] == "holds"
    tau2 = st.pieces[[p.piece.parameter for p in st.pieces].index("tau2")]
    assert tau2.verdict.failure == "diverged" and tau2.fine_check["diverged"] is False
    assert st.seconds < 120
