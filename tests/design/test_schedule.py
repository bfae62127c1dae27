"""Tests of :mod:`dsclab.design.schedule`: repetition, seam jumps and the smooth return."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dsclab.design.errors import ScenarioError
from dsclab.design.scenario import Scenario
from dsclab.design.schedule import Schedule, Segment

PAPER = Scenario.paper().reference


def _values(schedule, times):
    return np.array([schedule.evaluate(t) for t in times])


# --- repeated ------------------------------------------------------------------------

def test_repeated_agrees_with_the_original_one_period_later(rng):
    """(v_r, ω_r, v̇_r) at t + k·60 equal those at t for every copy of the paper schedule."""
    rep = PAPER.repeated(4)
    times = rng.uniform(0.0, 60.0, 200)
    base = _values(PAPER, times)
    for k in range(4):
        # cos(2π(t + 60k)/T) differs from cos(2πt/T) only by rounding of the argument
        np.testing.assert_allclose(_values(rep, times + 60.0 * k), base, rtol=0, atol=1e-12)


def test_repeated_segments_and_end():
    rep = PAPER.repeated(3)
    assert len(rep.segments) == 3 * len(PAPER.segments)
    assert rep.end == 180.0
    assert [s.t_start for s in rep.segments[7:9]] == [60.0, 65.0]
    assert rep.segments[7] == Segment(60.0, 65.0, v_offset=0.25, v_amplitude=-0.25, v_period=10.0)


def test_repeated_once_is_the_schedule():
    assert PAPER.repeated(1) == PAPER


def test_longer_period_stretches_the_last_segment(rng):
    """With period 90 the straight line 50–60 s continues to 90 s, and copies agree 90 s apart."""
    rep = PAPER.repeated(2, period=90.0)
    assert (rep.segments[6].t_start, rep.segments[6].t_end) == (50.0, 90.0)
    assert rep.end == 180.0
    times = rng.uniform(0.0, 90.0, 100)
    np.testing.assert_allclose(_values(rep, times + 90.0), _values(rep, times), rtol=0, atol=1e-12)
    np.testing.assert_allclose(rep.evaluate(75.0), (0.5, 0.0, 0.0), rtol=0, atol=1e-15)


@pytest.mark.parametrize("n", [0, -2, 1.5, True, "2"])
def test_repeated_refuses_bad_n(n):
    with pytest.raises(ScenarioError) as exc:
        PAPER.repeated(n)
    assert exc.value.field == "n"
    assert str(exc.value).startswith("n: expected an integer >= 1")
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("period", [59.0, 65.0, float("nan"), -60.0])
def test_repeated_refuses_bad_period(period):
    """Shorter than the schedule, or not a multiple of its 10 s and 15 s cosine periods."""
    with pytest.raises(ScenarioError) as exc:
        PAPER.repeated(2, period=period)
    assert exc.value.field == "period"


# --- jumps ---------------------------------------------------------------------------

def test_paper_schedule_is_continuous_but_its_seam_jumps():
    """Inside, v_r, ω_r, v̇_r are continuous; end to start v_r drops from 0.5 to 0."""
    assert PAPER.jumps() == []
    (jump,) = PAPER.jumps(period=60.0)
    np.testing.assert_allclose(jump, (60.0, -0.5, 0.0, 0.0), rtol=0, atol=1e-12)
    assert [j[0] for j in PAPER.repeated(3).jumps()] == [60.0, 120.0]


def test_jumps_sees_a_step():
    s = Schedule((Segment(0, 1, v_offset=0.2), Segment(1, 2, v_offset=0.3, omega_offset=0.1)))
    np.testing.assert_allclose(s.jumps(), [(1.0, 0.1, 0.1, 0.0)], rtol=0, atol=1e-15)


# --- looped --------------------------------------------------------------------------

def test_paper_loop_returns_smoothly_to_rest():
    """15 s half-cosine 0.5 → 0 m/s with v̇ = 0 at both ends, then rest until 90 s."""
    cyc = PAPER.looped(ramp=15.0)
    assert cyc.end == 90.0
    assert cyc.segments[:7] == PAPER.segments
    assert cyc.jumps(period=90.0) == []
    assert cyc.repeated(3, period=90.0).jumps() == []
    np.testing.assert_allclose(cyc.evaluate(60.0), (0.5, 0.0, 0.0), rtol=0, atol=1e-12)
    np.testing.assert_allclose(cyc.evaluate(75.0), (0.0, 0.0, 0.0), rtol=0, atol=1e-12)
    np.testing.assert_allclose(cyc.evaluate(67.5), (0.25, 0.0, -0.25 * 2 * math.pi / 30),
                               rtol=1e-12, atol=1e-12)
    v = _values(cyc, np.linspace(60.0, 75.0, 301))[:, 0]
    assert np.all(np.diff(v) < 0)
    np.testing.assert_allclose(_values(cyc, [80.0, 89.9]), 0.0, rtol=0, atol=0)


def test_loop_carries_omega_through_the_ramp():
    """A schedule ending on a turn: ω_r = g·v_r + ω0 on the ramp joins both ends."""
    s = Schedule((Segment(0, 10, v_offset=0.25, v_amplitude=-0.25, v_period=20, omega_gain=0.2),))
    cyc = s.looped(ramp=5.0)
    assert cyc.end == 20.0                      # lcm(20, 10) = 20 ≥ 10 + 5
    assert s.jumps(period=10.0) != []
    assert cyc.jumps(period=20.0) == []
    np.testing.assert_allclose(cyc.evaluate(12.5)[1], 0.2 * cyc.evaluate(12.5)[0],
                               rtol=1e-12, atol=1e-15)


def test_loop_without_hold():
    cyc = PAPER.looped(ramp=15.0, period=90.0)
    assert len(cyc.segments) == 9
    cyc = Schedule((Segment(0, 10, v_offset=0.3),)).looped(ramp=5.0, period=15.0)
    assert len(cyc.segments) == 2 and cyc.end == 15.0


@pytest.mark.parametrize(("schedule", "kwargs", "field"), [
    (PAPER, {"ramp": 7.0}, "ramp"),                    # 60 s is not a multiple of 14 s
    (PAPER, {"ramp": -1.0}, "ramp"),
    (PAPER, {"ramp": 15.0, "period": 70.0}, "period"),  # shorter than 60 + 15
    (PAPER, {"ramp": 15.0, "period": 100.0}, "period"),  # not a multiple of 30 s
    (Schedule((Segment(0, 5, v_offset=0.25, v_amplitude=-0.25, v_period=20),)),
     {"ramp": 2.5}, "ramp"),                           # v̇_r ≠ 0 at the end
    (Schedule((Segment(0, 5, v_offset=0.3), Segment(5, 10, v_offset=0.3, omega_offset=0.1))),
     {"ramp": 2.5}, "ramp"),                           # same v_r at both ends, ω_r differs
])
def test_loop_refuses(schedule, kwargs, field):
    with pytest.raises(ScenarioError) as exc:
        schedule.looped(**kwargs)
    assert exc.value.field == field
    assert "\n" not in str(exc.value)


def test_segment_values_match_the_compiled_schedule(rng):
    times = rng.uniform(0.0, 60.0, 50)
    seg_of = [next(s for s in PAPER.segments if s.t_start <= t < s.t_end) for t in times]
    np.testing.assert_allclose([s.values(t) for s, t in zip(seg_of, times)], _values(PAPER, times),
                               rtol=0, atol=1e-13)   # 2π/T is rounded differently


# --- hold_last ------------------------------------------------------------------------

def test_hold_last_holds_the_last_velocities_with_zero_acceleration():
    """After the end a held schedule keeps (v_r, ω_r) of its end and v̇_r = 0; without
    hold_last the last formula continues (and differs)."""
    ramp = Schedule((Segment(0, 5, v_offset=0.25, v_amplitude=-0.25, v_period=20,
                             omega_gain=0.2),))
    held = Schedule(ramp.segments, hold_last=True)
    end = ramp.segments[-1].values(5.0)
    for t in (5.0, 7.5, 100.0):
        np.testing.assert_allclose(held.evaluate(t), [end[0], end[1], 0.0], rtol=0, atol=1e-12)
    assert abs(ramp.evaluate(7.5)[0] - end[0]) > 0.05        # the formula goes on rising
    np.testing.assert_allclose(held.evaluate(2.5), ramp.evaluate(2.5), rtol=0, atol=1e-15)


def test_hold_last_reports_the_seam_where_the_acceleration_stops():
    ramp = Schedule((Segment(0, 5, v_offset=0.25, v_amplitude=-0.25, v_period=20),))
    (t, dv, dw, dvd), = Schedule(ramp.segments, hold_last=True).jumps()
    assert t == 5.0 and abs(dv) < 1e-12 and abs(dw) < 1e-12
    assert dvd == pytest.approx(-ramp.segments[0].values(5.0)[2], abs=1e-12)
    assert ramp.jumps() == []
    # the paper's schedule ends on a straight line: holding it adds no jump
    assert Schedule(PAPER.segments, hold_last=True).jumps() == []


def test_hold_last_round_trips_and_is_refused_when_not_boolean():
    held = Schedule(PAPER.segments, hold_last=True)
    assert held.to_dict()["hold_last"] is True and "hold_last" not in PAPER.to_dict()
    with pytest.raises(ScenarioError, match="reference.hold_last"):
        Schedule(PAPER.segments, hold_last=1)
