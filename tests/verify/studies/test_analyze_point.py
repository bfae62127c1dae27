"""Which operating point ``analyze`` uses: the one the run reaches (default) or the σ-equilibrium."""

import json

import numpy as np
import pytest
from dsclab.design.scenario import Scenario
from dsclab.verify import simulate
from dsclab.verify.sim.trace import Trace
from dsclab.verify.studies.analyze import analyze, analyze_both, filters_figure
from dsclab.verify.studies.operating_point import (
    OperatingPoint,
    OperatingPointError,
    reached_point,
    straight_mask,
)

#: The σ-modification equilibrium of the paper's gains at v_r = 0.5 m/s (as the README states).
SIGMA_POLES = (-3216.89, -3212.45, -99.5907, -99.5438, -27.6553 + 420.692j,
               -25.8295 + 436.991j, -0.229047 + 0.373305j, -0.203083 + 0.764563j, -0.005)


def _trace(v, w=None, vdot=None, dt=1.0):
    """A synthetic trace with reference v_r = ``v`` (ω_r, v̇_r zero unless given), â = (t, 1, 2, 3)."""
    n = len(v)
    tr = Trace.empty(n)
    tr.t[:] = np.arange(n) * dt
    tr.ref[:] = 0.0
    tr.ref[3] = v
    if w is not None:
        tr.ref[4] = w
    if vdot is not None:
        tr.ref[5] = vdot
    tr.ahat[:] = np.vstack([tr.t, np.ones(n), 2 * np.ones(n), 3 * np.ones(n)])
    return tr


# --- choosing the time (synthetic traces: no run) ---------------------------------------

def test_end_of_a_straight_run_is_used_as_is():
    p = reached_point(_trace([0.2, 0.5, 0.5, 0.5]))
    assert (p.kind, p.time, p.requested_time, p.note) == ("reached", 3.0, 3.0, "")
    assert p.ahat == (3.0, 1.0, 2.0, 3.0) and p.v_r == 0.5 and p.straight_since == 1.0
    assert p.frozen and p.equilibrium


@pytest.mark.parametrize("change, why", [
    (dict(v=[0.5, 0.5, 0.5, 0.0]), "v_r = 0"),
    (dict(v=[0.5] * 4, w=[0, 0, 0, 0.2]), "ω_r = 0.2"),
    (dict(v=[0.5] * 4, vdot=[0, 0, 0, 0.1]), "v̇_r = 0.1"),
])
def test_the_end_is_not_a_straight_line_the_last_straight_sample_is_used_and_said(change, why):
    p = reached_point(_trace(**change))
    assert p.time == 2.0 and p.requested_time == 3.0 and p.ahat[0] == 2.0
    assert why in p.note and "used t = 2 s" in p.note


def test_a_lone_flat_sample_of_a_sinusoid_is_not_a_straight_line():
    """v̇_r momentarily 0 (peak of a sinusoid) with ω_r = 0: not a straight line."""
    t = np.arange(0.0, 3.0, 0.25)
    v = 0.25 + 0.25 * np.sin(np.pi * t)
    tr = _trace(v, vdot=0.25 * np.pi * np.cos(np.pi * t), dt=0.25)
    tr.ref[5, 2] = 0.0                  # t = 0.5: the peak, exactly flat
    assert not straight_mask(tr).any()
    tr.ref[3, 3], tr.ref[5, 3] = tr.ref[3, 2], 0.0   # two flat samples, same v_r: a line
    assert straight_mask(tr).tolist() == [i == 3 for i in range(t.size)]


def test_at_picks_the_sample_at_or_before_it():
    tr = _trace([0.5] * 5)
    assert reached_point(tr, at=2.7).time == 2.0
    assert reached_point(tr, at=0.0 + 1.0).time == 1.0


@pytest.mark.parametrize("at", [-0.1, 4.5, float("nan"), float("inf")])
def test_at_outside_the_run_is_refused(at):
    with pytest.raises(OperatingPointError, match=r"at: expected a time in \[0, 4\] s"):
        reached_point(_trace([0.5] * 5), at=at)


def test_no_straight_line_at_all_is_refused():
    with pytest.raises(OperatingPointError, match="nowhere a straight line"):
        reached_point(_trace([0.5] * 4, w=[0.1] * 4))
    with pytest.raises(OperatingPointError, match="nowhere a straight line"):
        reached_point(_trace([0.5, 0.5, 0.0, 0.0]), at=0.0)   # the first sample never counts


def test_the_point_names_itself():
    p = OperatingPoint("reached", (10.6, 3.6, 0.033, 3.5e-6), 0.5, time=60.0)
    assert p.describe().startswith("at the point the run reaches at t = 60 s (â = (10.6, ")
    assert p.describe().endswith("v_r = 0.5 m/s, ω_r = 0), estimates frozen")
    drift = p.with_estimates_as_states([1.0, 0.0, 0.0, 0.0])
    assert not drift.equilibrium and "not an equilibrium" in drift.describe()
    d = p.to_dict()
    assert (d["point"], d["time"], d["v_r"], d["omega_r"]) == ("reached", 60.0, 0.5, 0.0)
    assert d["ahat"] == [10.6, 3.6, 0.033, 3.5e-6] and d["estimates_frozen"] is True


def test_conflicting_options(tmp_path):
    s = Scenario.paper()
    with pytest.raises(ValueError, match="reached"):
        analyze(s, point="reached", v_r=0.5)
    with pytest.raises(ValueError, match="reached"):
        analyze(s, point="reached", ahat=(1.0, 0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="at= and trace="):
        analyze(s, point="sigma-equilibrium", at=3.0)
    with pytest.raises(ValueError, match="sigma-equilibrium"):
        analyze(s, point="sigma-equilibrium", ahat=(1.0, 0.0, 0.0, 0.0))
    with pytest.raises(OperatingPointError, match="at: expected a time in \\[0, 60\\] s"):
        analyze(s, at=61.0)            # refused before the run
    bs = _trace([0.5] * 3)
    bs.meta = {"controller": "backstepping"}
    with pytest.raises(ValueError, match="DSC run"):
        analyze(s, trace=bs)


# --- the paper scenario --------------------------------------------------------------

@pytest.fixture(scope="module")
def paper():
    return Scenario.paper()


@pytest.fixture(scope="module")
def trace(paper):
    return simulate(paper)


@pytest.fixture(scope="module")
def pair(paper, trace, tmp_path_factory):
    out = tmp_path_factory.mktemp("analysis")
    return analyze_both(paper, trace=trace, out=out), out


def _dominant_velocity_pair(a):
    """The complex pair with the largest |Im| (the velocity loop)."""
    return a.poles[np.argmax(np.abs(a.poles.imag))]


@pytest.mark.slow
def test_reached_point_of_the_paper_run(pair, trace):
    a = pair[0].reached
    p = a.point
    assert (p.kind, p.time, p.v_r, p.omega_r, p.frozen) == ("reached", 60.0, 0.5, 0.0, True)
    assert p.ahat == tuple(trace.ahat[:, -1])          # read from the trace, not found
    assert p.straight_since == 50.0 and p.note == ""
    assert len(a.poles) == 11 and a.stable and a.residual < 1e-9
    assert a.report().splitlines()[0] == (
        "Linearization of the DSC closed loop (paper) " + p.describe())
    assert a.report().splitlines()[1].startswith(
        "point read from the trace passed in (scenario 'paper', disturbance on, seed 0)")


@pytest.mark.slow
def test_reached_poles_are_those_of_the_run_not_of_the_sigma_equilibrium(pair):
    """At t = 60 s: ≈ −146, −145, −99.5, −99, −31 ± 54j (ζ ≈ 0.5), −31 ± 57j; none near −3217.

    Fails if the reached point fell back to the σ-equilibrium (poles −3217, ζ ≈ 0.06)."""
    a = pair[0].reached
    assert np.abs(a.poles).max() < 200.0
    assert np.abs(pair[0].sigma.poles).max() > 3000.0     # the criterion tells them apart
    want = np.array([-146.0, -144.7, -99.5, -99.0])
    np.testing.assert_allclose(np.sort(a.poles.real)[:4], want, rtol=0.02)
    vel = _dominant_velocity_pair(a)
    assert vel.real == pytest.approx(-30.8, rel=0.05) and abs(vel.imag) == pytest.approx(56.9,
                                                                                        rel=0.05)
    pair_54 = a.poles[np.argmin(np.abs(a.poles - (-31.2 + 54.2j)))]
    assert abs(pair_54 - (-31.2 + 54.2j)) < 1.0
    zeta = a.damping[np.abs(a.poles.imag) > 10]
    assert np.all((zeta > 0.4) & (zeta < 0.6))
    assert a.point.ahat[2] < 0.1 and a.point.ahat[3] < 1e-4     # far from â3 ≈ 7, â4 ≈ 24


@pytest.mark.slow
def test_sigma_equilibrium_keeps_todays_numbers(pair):
    s = pair[0].sigma
    assert s.point.kind == "sigma-equilibrium" and not s.point.frozen and s.point.equilibrium
    assert s.point.ahat[2] == pytest.approx(6.988, rel=1e-3)
    assert s.point.ahat[3] == pytest.approx(24.368, rel=1e-3)
    upper = s.poles[s.poles.imag > -1e-9]
    for want in SIGMA_POLES:
        assert np.min(np.abs(upper - want)) <= 1e-4 * abs(want), want
    assert _dominant_velocity_pair(s).real == pytest.approx(-25.83, rel=1e-3)
    assert s.damping[np.abs(s.poles.imag) > 100].max() < 0.07


@pytest.mark.slow
def test_estimates_as_states_at_the_reached_point_are_not_an_equilibrium(pair):
    a = pair[0].reached
    w = a.with_estimates
    assert len(w.poles) == 15 and not w.point.equilibrium and not w.point.frozen
    rate = np.asarray(w.point.ahat_rate)
    assert abs(rate[0]) > 1e-3                        # â1 still drifts
    np.testing.assert_allclose(w.equilibrium[:11], a.equilibrium, rtol=0, atol=0)
    assert w.residual == pytest.approx(np.linalg.norm(rate), rel=1e-6)
    assert "is NOT an equilibrium" in a.report()


@pytest.mark.slow
def test_both_written_and_labelled(pair):
    result, out = pair
    data = json.loads((out / "analysis.json").read_text())
    assert set(data) == {"reached", "sigma_equilibrium", "errors"} and data["errors"] == {}
    assert data["reached"]["point"] == "reached" and data["reached"]["time"] == 60.0
    assert data["reached"]["ahat"] == list(result.reached.point.ahat)
    assert data["reached"]["estimates_as_states"]["is_equilibrium"] is False
    assert data["sigma_equilibrium"]["point"] == "sigma-equilibrium"
    assert data["sigma_equilibrium"]["v_r"] == data["reached"]["v_r"]
    text = (out / "analysis.txt").read_text()
    assert text.index("## at the point the run reaches") < text.index(
        "## at the σ-modification equilibrium")
    assert "at the point the run reaches at t = 60 s" in text
    assert (out / "filters.png").stat().st_size > 10_000
    title = filters_figure(result.reached, Scenario.paper()).get_suptitle()
    assert "point reached at t = 60 s, v_r = 0.5 m/s, â frozen" in title


@pytest.mark.slow
def test_fallback_on_the_paper_reference(trace):
    """At t = 30 s the paper's reference turns (v_r = 0 there): the straight line of 5–10 s."""
    p = reached_point(trace, at=30.0)
    assert p.time == 10.0 and p.straight_since == 5.0     # v_r(10) = 0.5, v̇_r(10) = 0
    assert "at t = 30 s the reference is not a straight line" in p.note
    assert "used t = 10 s" in p.note


@pytest.mark.slow
def test_default_runs_the_scenario_and_says_so(tmp_path):
    s = Scenario.load("paper-noise-free")
    a = analyze(s, out=tmp_path)
    assert a.point.kind == "reached" and a.point.time == 60.0
    first = (tmp_path / "analysis.txt").read_text().splitlines()
    assert first[0].startswith("Linearization of the DSC closed loop (paper-noise-free) at the "
                               "point the run reaches at t = 60 s (â = (")
    assert first[0].endswith("estimates frozen")
    assert "the run of scenario 'paper-noise-free' (0–60 s) without disturbance" in first[1]
    d = json.loads((tmp_path / "analysis.json").read_text())
    assert (d["point"], d["time"], d["estimates_frozen"]) == ("reached", 60.0, True)
    assert np.abs(a.poles).max() < 200.0
