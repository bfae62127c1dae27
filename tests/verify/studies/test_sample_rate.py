"""The sample-rate study (dsclab.verify.studies.sample_rate): verdicts, bisection, files."""

import json
import math

import pytest
from dsclab.design.errors import ScenarioError
from dsclab.design.scenario import Scenario
from dsclab.verify.studies.sample_rate import (
    FILES,
    Candidate,
    SampleRate,
    sample_rate,
    sample_time_grid,
)


def _result(verdicts, *, dt=0.001):
    """A SampleRate over constructed candidates: multiple -> True (pass), False (fail), None (diverged)."""
    cands = []
    for m, v in sorted(verdicts.items()):
        if v is None:
            cands.append(Candidate(m, m * dt, None, None, False, "grid",
                                   {"time": 0.1, "signal": "u[0] (u1)", "value": 1e7}))
        else:
            ratio = 1.1 if v else 2.0
            cands.append(Candidate(m, m * dt, 0.05 * ratio, ratio, v, "grid"))
    return SampleRate(Scenario.paper(), 1.5, 20.0, max(verdicts) * dt, 0.05, "rk4", cands)


def test_grid():
    assert sample_time_grid(0.001, 0.05) == [1, 2, 4, 8, 16, 32, 50]
    assert sample_time_grid(0.001, 0.032) == [1, 2, 4, 8, 16, 32]
    assert sample_time_grid(0.0005, 0.0011) == [1, 2]


def test_limit_resolved_to_one_step():
    r = _result({1: True, 2: True, 4: True, 5: None, 8: None})
    assert r.limit_multiple == 4 and r.limit == pytest.approx(0.004) and r.resolved
    assert r.monotone and "resolved to one dt step" in r.statement()
    assert "0.005 s fails (diverges at t = 0.1 s, u[0] (u1))" in r.statement()
    assert "diverges" not in _result({1: True, 2: False}).statement()


def test_limit_not_resolved_when_the_gap_is_wider():
    r = _result({1: True, 2: True, 4: False})
    assert r.limit_multiple == 2 and not r.resolved and "not resolved" in r.statement()


def test_non_monotone_is_said_and_the_limit_is_below_the_first_failure():
    r = _result({1: True, 2: True, 3: False, 4: True, 8: None})
    assert not r.monotone and r.limit_multiple == 2 and r.resolved
    assert "not monotone" in r.statement() and "0.004 s passes again" in r.statement()
    monotone = _result({1: True, 2: True, 3: False, 4: False, 8: None})
    assert monotone.monotone and "not monotone" not in monotone.statement()


def test_all_pass_and_none_pass():
    r = _result({1: True, 2: True, 4: True})
    assert r.limit_multiple == 4 and not r.resolved and r.first_failing is None
    assert "at least 0.004 s" in r.statement()
    r = _result({1: False, 2: None})
    assert r.limit is None and not r.resolved and "even T_s = dt" in r.statement()


def test_table_names_divergence():
    r = _result({1: True, 2: None})
    assert "diverged at 0.1 s (u[0] (u1))" in r.table()
    assert r.to_dict()["candidates"][1]["diverged"]["signal"] == "u[0] (u1)"


@pytest.fixture(scope="module")
def short():
    return Scenario.load("paper-noise-free").with_simulation(duration=2.0)


def test_factor_flips_the_verdict(short):
    """The same runs pass at factor 1.5 and fail at a factor no run can meet."""
    ok = sample_rate(short, factor=1.5, after=1.0, max_sample_time=0.002)
    assert [c.passed for c in ok.candidates] == [True, True]
    assert all(c.ratio == pytest.approx(1.0, abs=0.05) for c in ok.candidates)
    bad = sample_rate(short, factor=1e-6, after=1.0, max_sample_time=0.002)
    assert [c.passed for c in bad.candidates] == [False, False] and bad.limit is None
    assert [c.rms_position for c in bad.candidates] == [c.rms_position for c in ok.candidates]


@pytest.mark.slow
def test_bisection_finds_the_stability_limit_of_the_paper_run():
    """The paper scenario diverges at T_s = 24 ms and not at 16 ms: bisection to one dt step."""
    s = Scenario.paper().with_simulation(duration=1.0)
    r = sample_rate(s, after=0.5, max_sample_time=0.024)
    stages = {c.multiple: c.stage for c in r.candidates}
    assert [m for m, st in stages.items() if st == "grid"] == [1, 2, 4, 8, 16, 24]
    assert r.resolved and r.first_failing.multiple == r.limit_multiple + 1
    assert r.first_failing.diverged is not None
    assert 16 <= r.limit_multiple < 24 and "bisection" in stages.values()


def test_bad_options(short):
    with pytest.raises(ScenarioError, match="--factor"):
        sample_rate(short, factor=0.0)
    with pytest.raises(ScenarioError, match="--factor"):
        sample_rate(short, factor=math.nan)
    with pytest.raises(ScenarioError, match="--max-sample-time"):
        sample_rate(short, after=1.0, max_sample_time=0.0005)
    with pytest.raises(ScenarioError, match="--max-sample-time"):
        sample_rate(short, after=1.0, max_sample_time=3.0)
    with pytest.raises(ScenarioError, match="--after"):
        sample_rate(short, after=2.0)
    with pytest.raises(ScenarioError, match="controller.kind"):
        sample_rate(short.with_controller(kind="backstepping"), after=1.0)


def test_save_agrees_with_the_report(short, tmp_path):
    r = sample_rate(short, after=1.0, max_sample_time=0.002, out=tmp_path / "sr")
    assert sorted(p.name for p in (tmp_path / "sr").iterdir()) == sorted(FILES)
    data = json.loads((tmp_path / "sr" / "sample_rate.json").read_text())
    text = (tmp_path / "sr" / "sample_rate.txt").read_text()
    assert data["limit"] == r.limit and data["statement"] in text
    assert f"{data['reference']['rms_position']:.6g} m" in text
