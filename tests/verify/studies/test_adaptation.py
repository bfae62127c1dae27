"""Tests of :mod:`dsclab.verify.studies.adaptation`: the Remark 6 comparison of adaptation schemes."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from dsclab.design.errors import ScenarioError
from dsclab.design.scenario import Scenario
from dsclab.verify import simulate
from dsclab.verify.sim.trace import Trace
from dsclab.verify.studies.adaptation import (
    DEFAULT_AHAT_MAX,
    FILES,
    AdaptationStudy,
    SchemeResult,
    adaptation_study,
    study_scenario,
)

DURATION = 120.0        # two 90 s cycles of the paper's reference, cut at 120 s
SCHEMES = ("sigma", "e-mod", "projection")


@pytest.fixture(scope="module")
def study():
    return adaptation_study(Scenario.load("paper"), duration=DURATION)


def test_structure(study):
    assert list(study.results) == list(SCHEMES)
    assert study.period == 90.0 and study.duration == DURATION
    d = json.loads(json.dumps(study.to_dict()))      # JSON-ready
    assert set(d["results"]) == set(SCHEMES)
    for name, r in study.results.items():
        assert r.scheme == name and not r.diverged and r.divergence is None
        assert r.window_start == [0.0, 60.0]
        assert len(r.window_rms_S1) == len(r.window_peak_u) == 2
        for part in (r.first, r.last):
            assert set(part) == {"S11", "S12", "Sbar13"}
            assert all(0 < v["rms"] <= v["max_abs"] for v in part.values())
        assert len(r.final_ahat) == len(r.max_ahat) == len(r.ahat_slope) == 4
        assert r.peak_u > 0
        assert r.t_plot[-1] == pytest.approx(DURATION, abs=0.1)
        # the first window holds the initial transient (S1(0) = (0.71, 0, π/2) in size)
        assert r.first["S11"]["rms"] > 2 * r.last["S11"]["rms"]
    text = study.report()
    assert all(name in text.splitlines()[3] for name in SCHEMES)
    assert "ahat3 slope, last 300 s" in text and "diverged" in text


def test_schemes_give_different_estimates(study):
    """Each pair of schemes differs somewhere on the â curves by more than 1 % of the range."""
    curves = {k: r.ahat_plot for k, r in study.results.items()}
    for a in SCHEMES:
        for b in SCHEMES:
            if a < b:
                scale = np.abs(curves[a]).max(axis=1)
                diff = np.abs(curves[a] - curves[b]).max(axis=1) / scale
                assert diff.max() > 1e-2, (a, b, diff)


def test_projection_keeps_the_estimates_in_bounds(study):
    """Where σ-modification exceeds â_max, projection stops at it (and never goes below 0).

    The projection switches the rate off once â_j ≥ â_max,j, so the fixed 1 ms
    step can overshoot by one step's increment: allowed 1e-3 relative.
    """
    sigma, proj = study.results["sigma"], study.results["projection"]
    bound = np.array(DEFAULT_AHAT_MAX)
    assert np.all(np.array(sigma.max_ahat) > 1.05 * bound)   # the bounds are active
    assert np.all(np.array(proj.max_ahat) <= bound * (1 + 1e-3))
    assert np.all(np.array(proj.max_ahat) >= bound * (1 - 1e-3))  # and reached
    assert np.all(np.array(proj.min_ahat) >= -1e-3 * bound)
    # â3, â4 only grow (their updates are quadratic forms): they end pinned at the bound
    np.testing.assert_allclose(proj.final_ahat[2:], bound[2:], rtol=1e-3, atol=0)


def test_sigma_matches_a_direct_simulation(study):
    """The study's σ run is the paper scenario with the looped reference, simulated directly."""
    paper = Scenario.load("paper")
    scen = (paper.replace(reference=paper.reference.looped(ramp=15.0).repeated(2))
            .with_simulation(duration=DURATION))
    tr = simulate(scen)
    np.testing.assert_allclose(study.results["sigma"].final_ahat, tr.ahat[:, -1],
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(study.results["sigma"].peak_u, np.abs(tr.u).max(),
                               rtol=0, atol=1e-12)
    last = tr.t >= DURATION - 60.0
    np.testing.assert_allclose(study.results["sigma"].last["S12"]["rms"],
                               np.sqrt(np.mean(tr.S1[1, last] ** 2)), rtol=1e-12, atol=0)


def test_save_writes_the_files(study, tmp_path):
    files = study.save(tmp_path)
    assert sorted(files) == sorted(FILES)
    assert (tmp_path / "adaptation.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert json.loads((tmp_path / "adaptation.json").read_text()) == json.loads(
        json.dumps(study.to_dict()))
    assert (tmp_path / "adaptation.txt").read_text().startswith("Remark 6 adaptation study")


def test_study_scenario():
    s = study_scenario(Scenario.load("paper-noise-free"), "projection", duration=300.0,
                       ahat_max=(1.0, 2.0, 3.0, 4.0))
    assert s.disturbance.kind == "gaussian"
    assert s.controller.adaptation == "projection" and s.controller.ahat_max == (1.0, 2.0, 3.0, 4.0)
    assert s.reference.end == 360.0 and s.reference.jumps() == []
    assert s.simulation.duration == 300.0
    jump = study_scenario(Scenario.load("paper"), "sigma", duration=300.0, seam="jump")
    assert jump.reference.end == 300.0 and len(jump.reference.jumps()) == 4


def test_jump_seam_diverges():
    """Repeating the paper's schedule as is makes v_r step at 60 s: the run blows up there."""
    st = adaptation_study(Scenario.load("paper"), duration=70.0, window=5.0, slope_window=5.0,
                          schemes=("sigma",), seam="jump")
    r = st.results["sigma"]
    # the first bad sample is u at the step itself (t = 60 s; the state follows one step later)
    assert r.diverged and re.search(r"diverged at t = 60(\.00\d*)? s: u", r.divergence)
    assert r.first["S11"]["rms"] is not None and r.last["S11"]["rms"] is None
    assert re.search(r"diverged at t = 60(\.00\d*)? s", st.report())


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"duration": 30.0}, "window"),
    ({"duration": -1.0}, "duration"),
    ({"schemes": ()}, "schemes"),
    ({"schemes": ("sigma", "sigma")}, "schemes"),
    ({"schemes": ("leaky",)}, "schemes"),
    ({"seam": "wrap"}, "seam"),
])
def test_refuses_bad_options(kwargs, field):
    with pytest.raises(ScenarioError) as exc:
        adaptation_study(Scenario.load("paper"), **kwargs)
    assert exc.value.field == field


def test_metrics_of_a_known_trace():
    """Window statistics and the drift slope of a synthetic trace, against hand values."""
    t = np.arange(0.0, 10.0 + 1e-9, 0.01)
    tr = Trace.empty(t.size)
    tr.t[:] = t
    tr.S1[:] = np.vstack([np.where(t < 5.0, 2.0, 1.0), np.zeros_like(t), np.zeros_like(t)])
    tr.u[:] = np.vstack([np.sin(t), 3.0 * np.cos(t)])
    tr.ahat[:] = np.vstack([1.0 + 0.5 * t, 2.0 - 1e-7 * t, np.full_like(t, 3.0), t**2])
    r = SchemeResult.from_trace("sigma", tr, window=5.0, slope_window=4.0)
    assert r.first["S11"] == {"rms": 2.0, "max_abs": 2.0}
    assert r.last["S11"] == {"rms": 1.0, "max_abs": 1.0}
    assert r.window_start == [0.0, 5.0]
    np.testing.assert_allclose(r.window_rms_S1, [2.0, 1.0], rtol=1e-15, atol=0)
    np.testing.assert_allclose(r.window_rms_position, [2.0, 1.0], rtol=1e-15, atol=0)
    np.testing.assert_allclose(r.window_rms_heading, [0.0, 0.0], rtol=0, atol=0)
    assert r.peak_u == 3.0
    # linear fit over [6, 10]: exact for the lines, 2·t̄ = 16 for t² on a symmetric grid
    np.testing.assert_allclose(r.ahat_slope, [0.5, -1e-7, 0.0, 16.0], rtol=1e-9, atol=1e-12)
    assert r.final_ahat == (6.0, 2.0 - 1e-6, 3.0, 100.0)


def test_position_and_heading_are_kept_apart():
    """S̄13 (rad) enters only the heading rms, S11, S12 (m) only the position rms."""
    t = np.arange(0.0, 2.0 + 1e-9, 0.01)
    tr = Trace.empty(t.size)
    tr.t[:] = t
    tr.S1[:] = np.vstack([np.full_like(t, 3.0), np.full_like(t, 4.0), np.full_like(t, 0.5)])
    tr.u[:] = 1.0
    tr.ahat[:] = 1.0
    r = SchemeResult.from_trace("sigma", tr, window=1.0, slope_window=1.0)
    np.testing.assert_allclose(r.window_rms_position, [5.0, 5.0], rtol=1e-14, atol=0)
    np.testing.assert_allclose(r.window_rms_heading, [0.5, 0.5], rtol=1e-14, atol=0)


def test_figure_has_one_unit_per_axis(study):
    """Every axis has a y label; no axis carries both m and rad; one colour per scheme."""
    fig = study.figure()
    assert len(fig.axes) == 7
    for ax in fig.axes:
        label = ax.get_ylabel()
        assert label and ax.get_xlabel(), ax.get_title(loc="left")
        assert not ("(m)" in label and "(rad)" in label)
    assert [ax.get_ylabel().rsplit(" ", 1)[-1] for ax in fig.axes[4:]] == ["(m)", "(rad)", "(V)"]
    for ax in fig.axes:
        schemes = [ln for ln in ax.get_lines() if ln.get_label() in SCHEMES]
        assert len({ln.get_color() for ln in schemes}) == len(SCHEMES)
    text = study.report()
    assert "rms position error" in text and "rms heading error" in text
    assert "S11, S12 in m, S̄13 in rad" not in text


def test_a_peak_that_is_the_same_for_every_law_is_said_once_not_tabled():
    """The whole-run peak |u| is the t = 0 spike for every law: one line, not a flat row."""
    t = np.arange(0.0, 10.0 + 1e-9, 0.01)
    results = {}
    for scheme, late in (("sigma", 1.0), ("e-mod", 2.0)):
        tr = Trace.empty(t.size)
        tr.t[:] = t
        tr.u[:] = np.vstack([np.where(t < 0.1, 26.0, late * np.sin(t)), np.zeros_like(t)])
        results[scheme] = SchemeResult.from_trace(scheme, tr, window=5.0, slope_window=4.0)
    study = AdaptationStudy(scenario="x", duration=10.0, cycle="c", period=10.0, window=5.0,
                            slope_window=4.0, nu=(0.0,) * 4, ahat_max=(1.0,) * 4,
                            results=results)
    text = study.report()
    assert "peak |u| over the run: 26 V for every scheme" in text
    assert "peak |u| over the run   [V]" not in text
    late = [ln for ln in text.splitlines() if ln.startswith("peak |u| after 5 s [V]")]
    want = [f"{np.abs(late_amp * np.sin(t[t >= 5.0])).max():.4g}" for late_amp in (1.0, 2.0)]
    assert len(late) == 1 and late[0].split()[-2:] == want
    results["e-mod"].peak_u = 30.0     # the laws differ: the row is back
    assert "peak |u| over the run   [V]" in study.report()
