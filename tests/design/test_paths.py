"""Tests of dsclab.design.paths (and splines, csv_path): references given as paths."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dsclab.design import csv_path
from dsclab.design.errors import ScenarioError
from dsclab.design.functions import reference_derivatives, reference_function
from dsclab.design.paths import MAX_WAYPOINTS, is_path, reference_from_dict
from dsclab.design.scenario import Scenario

_T = [round(0.1 * k, 10) for k in range(401)]            # 40 s sampled at 10 Hz
KINDS = {
    "lemniscate": {"kind": "lemniscate", "a": 2.0, "period": 40.0, "center": [2.0, 2.0]},
    "circle": {"kind": "circle", "radius": 1.5, "speed": 0.4, "center": [1.0, 1.0],
               "clockwise": True},
    "line": {"kind": "line", "start": [1.0, -1.0], "heading": 0.7, "speed": 0.3},
    "waypoints": {"kind": "waypoints", "points": [[0, 0], [4, 1], [8, -1], [12, 1]],
                  "speed": 0.4},
    "waypoints-times": {"kind": "waypoints", "points": [[0, 0], [3, 1], [6, 0], [9, 2]],
                        "times": [0, 10, 18, 30], "hold_last": True},
    "csv": {"kind": "csv", "t": _T, "x": [0.3 * t for t in _T],
            "y": [math.sin(0.2 * t) for t in _T], "knot_spacing": 2.0},
}
#: Times inside every path's data (the csv ends at 40 s, the waypoints at about 31 s).
TIMES = np.array([0.7, 3.3, 9.1, 14.2, 21.7, 28.4])
H = 1e-4                       # central-difference step (s)
TOL = 1e-6                     # |analytic − central difference|, scaled by max(1, |value|)

_REFS: dict = {}


def _ref(name):
    if name not in _REFS:
        _REFS[name] = reference_from_dict(KINDS[name], None)[0]
    return _REFS[name]


def _cd(f, t):
    return (f(t + H) - f(t - H)) / (2 * H)


def _mismatch(got, want) -> float:
    return float(np.max(np.abs(got - want) / np.maximum(1.0, np.abs(want))))


def _pose_differences(ref, t):
    """(v_r, ω_r) from central differences of pose(t)."""
    xp, yp, thp = ref.pose(t + H)
    xm, ym, thm = ref.pose(t - H)
    v = np.hypot(xp - xm, yp - ym) / (2 * H)
    w = np.remainder(thp - thm + math.pi, 2 * math.pi) - math.pi
    return v, w / (2 * H)


def _zr(ref, t):
    return np.array([ref.evaluate(x) for x in np.atleast_1d(t)]).T


@pytest.mark.parametrize("name", list(KINDS))
def test_velocities_agree_with_differences_of_the_pose(name):
    """v_r, ω_r against central differences of pose(t), v̇_r against those of v_r; a wrong
    ω_r (×1.01) or v_r (×1.01) fails the same comparison."""
    ref = _ref(name)
    v, w, vd = _zr(ref, TIMES)
    v_fd, w_fd = _pose_differences(ref, TIMES)
    vd_fd = _cd(lambda s: _zr(ref, s)[0], TIMES)
    assert _mismatch(v, v_fd) < TOL and _mismatch(w, w_fd) < TOL and _mismatch(vd, vd_fd) < TOL
    assert _mismatch(1.01 * v, v_fd) > 10 * TOL
    if np.max(np.abs(w)) > 1e-3:     # a straight line has ω_r = 0: nothing to scale
        assert _mismatch(1.01 * w, w_fd) > 10 * TOL


@pytest.mark.parametrize("name", ["lemniscate", "circle", "waypoints",
                                  pytest.param("csv", marks=pytest.mark.slow)])   # ~17 s build
def test_compiled_derivatives_agree_with_differences(name):
    """The compiled reference (v_r, ω_r, v̇_r) equals evaluate(); ref_hi = (ω̇_r, v̈_r, ω̈_r,
    v⃛_r) of reference_derivatives against central differences of ω_r, v̇_r, ω̇_r, v̈_r."""
    ref = _ref(name)
    zr_fn, hi_fn = reference_function(ref), reference_derivatives(ref)

    def zr(t):
        return np.array([np.asarray(zr_fn(x, [0, 0, 0])[0]).ravel() for x in t]).T

    def hi(t):
        return np.array([np.asarray(hi_fn(x)).ravel() for x in t]).T

    np.testing.assert_allclose(zr(TIMES), _zr(ref, TIMES), rtol=0, atol=1e-12)
    got = hi(TIMES)
    want = np.array([_cd(lambda s: zr(s)[1], TIMES), _cd(lambda s: zr(s)[2], TIMES),
                     _cd(lambda s: hi(s)[0], TIMES), _cd(lambda s: hi(s)[1], TIMES)])
    for row in range(4):
        assert _mismatch(got[row], want[row]) < TOL, row
    np.testing.assert_allclose(got, ref.signals(TIMES)[4:], rtol=0, atol=1e-12)
    # the comparison can fail: the largest of them scaled by 1.01 (a circle has none: all 0)
    k = int(np.argmax(np.max(np.abs(want), axis=1)))
    if np.max(np.abs(want[k])) > 1e-3:
        assert _mismatch(1.01 * got[k], want[k]) > 10 * TOL
    else:
        assert name == "circle" and np.max(np.abs(got)) < 1e-12


@pytest.mark.slow
@pytest.mark.parametrize("name", ["figure8", "waypoints"])
def test_the_simulated_reference_pose_stays_on_the_path(name):
    """The simulator integrates (9) from initial.reference; over the shipped 60 s run
    (RK4, 1 ms) it stays within 1e-7 m, rad of pose(t) (measured: 3e-14 for figure8,
    2.6e-9 for waypoints, whose spline has a jump in its 5th derivative at every waypoint)."""
    from dsclab.verify.sim.simulation import simulate
    s = Scenario.load(name)
    tr = simulate(s)
    x, y, th = s.reference.pose(tr.t)
    err = np.max(np.abs(tr.ref[:2] - np.array([x, y])))
    err_th = np.max(np.abs(np.remainder(tr.ref[2] - th + math.pi, 2 * math.pi) - math.pi))
    assert err < 1e-7 and err_th < 1e-7, (err, err_th)


@pytest.mark.slow
def test_backstepping_runs_on_the_lemniscate():
    from dsclab.verify.sim.simulation import simulate
    s = (Scenario.load("figure8").with_noise(False).with_simulation(duration=8.0)
         .with_controller(kind="backstepping"))
    tr = simulate(s)
    assert np.all(np.isfinite(tr.S1)) and np.all(np.isfinite(tr.u))
    # it tracks: after the transient (the error first grows to about 1 m at 2 s) the
    # position error is below half its start (0.5 m, 0.5 m off the path); measured 0.32 m
    assert np.hypot(*tr.S1[:2, -1]) < 0.5 * np.hypot(*tr.S1[:2, 0])


@pytest.mark.parametrize("name", list(KINDS))
def test_scenario_round_trip_for_each_kind(name, tmp_path):
    doc = Scenario.paper().to_dict()
    doc["reference"] = KINDS[name]
    del doc["initial"]["reference"]
    doc["simulation"]["duration"] = 25.0
    s = Scenario.from_dict(doc)
    assert is_path(s.reference) and s.initial.reference == tuple(s.reference.pose(0.0))
    assert Scenario.load(s.save(tmp_path / "s.toml")) == s
    assert hash(s.reference) == hash(Scenario.load(tmp_path / "s.toml").reference)


def test_csv_file_is_relative_to_the_scenario_and_saved_inline(tmp_path):
    lines = ["t,x,y,extra"] + [f"{t},{0.3 * t},{math.sin(0.2 * t)},1" for t in _T]
    (tmp_path / "rec").mkdir()
    (tmp_path / "rec" / "path.csv").write_text("\n".join(lines) + "\n", encoding="utf-8")
    doc = Scenario.paper().with_simulation(duration=30.0).to_dict()
    doc["reference"] = {"kind": "csv", "file": "path.csv"}
    del doc["initial"]["reference"]
    import tomli_w
    (tmp_path / "rec" / "s.toml").write_text(tomli_w.dumps(doc), encoding="utf-8")
    s = Scenario.load(tmp_path / "rec" / "s.toml")
    assert s.reference == _ref("csv")               # the same samples, the default spacing
    saved = s.save(tmp_path / "elsewhere" / "copy.toml")
    (tmp_path / "rec" / "path.csv").unlink()
    assert Scenario.load(saved) == s


def test_the_smoothing_filter_follows_a_smooth_recording():
    """The least-squares quintic reproduces a smooth recording to 1 mm, and its velocity."""
    ref = _ref("csv")
    x, y, _ = ref.pose(TIMES)
    assert np.max(np.abs(x - 0.3 * TIMES)) < 1e-3
    assert np.max(np.abs(y - np.sin(0.2 * TIMES))) < 1e-3
    v = np.hypot(0.3, 0.2 * np.cos(0.2 * TIMES))
    assert np.max(np.abs(_zr(ref, TIMES)[0] - v)) < 1e-3


def test_waypoints_pass_through_the_points_at_their_times():
    ref = _ref("waypoints-times")
    x, y, _ = ref.pose(np.array([0.0, 10.0, 18.0, 30.0]))
    np.testing.assert_allclose(np.array([x, y]).T, KINDS["waypoints-times"]["points"],
                               rtol=0, atol=1e-9)
    # clamped ends: zero acceleration, so ω_r = v̇_r = 0 at both ends
    for t in (0.0, 30.0):
        v, w, vd = ref.evaluate(t)
        assert v > 0 and abs(w) < 1e-9 and abs(vd) < 1e-9


def test_hold_last_goes_straight_on_at_the_end_velocity():
    ref = _ref("waypoints-times")
    v_end = ref.evaluate(30.0)[0]
    for t in (31.0, 100.0):
        v, w, vd = ref.evaluate(t)
        assert v == pytest.approx(v_end, abs=1e-12) and abs(w) < 1e-12 and vd == 0.0
    x0, y0, th = ref.pose(30.0)
    x1, y1, th1 = ref.pose(40.0)
    assert (x1, y1) == pytest.approx((x0 + 10 * v_end * math.cos(th), y0 + 10 * v_end
                                      * math.sin(th)), abs=1e-9)
    assert ref.jumps() == [] or all(abs(j[1]) < 1e-9 for j in ref.jumps())
    nohold = reference_from_dict({**KINDS["waypoints-times"], "hold_last": False}, None)[0]
    assert nohold.end == 30.0 and not nohold.hold_last
    doc = Scenario.paper().to_dict()
    doc["reference"] = {**KINDS["waypoints-times"], "hold_last": False}
    del doc["initial"]["reference"]
    with pytest.raises(ScenarioError, match="reference.hold_last = true"):
        Scenario.from_dict(doc)                   # 60 s past a 30 s path


def test_initial_reference_is_filled_or_refused():
    table = KINDS["circle"]
    ref, ini = reference_from_dict(table, {"robot": [0, 0, 0]})
    assert ini == {"robot": [0, 0, 0], "reference": list(ref.pose(0.0))}
    assert reference_from_dict(table, {"reference": list(ref.pose(0.0))})[0] == ref
    with pytest.raises(ScenarioError, match=r"^initial.reference: expected the path's pose"):
        reference_from_dict(table, {"reference": [0, 0, 0]})


def _err(table, base_dir=None) -> str:
    with pytest.raises(ScenarioError) as info:
        reference_from_dict(table, None, base_dir=base_dir)
    msg = str(info.value)
    assert "\n" not in msg
    return msg


WP = {"kind": "waypoints", "speed": 0.4}


@pytest.mark.parametrize("table, field", [
    ({**WP, "points": [[0, 0]]}, "reference.points"),
    ({**WP, "points": [[0, 0], [1, 1], [1, 1]]}, "reference.points[2]"),
    ({**WP, "points": [[0, 0], [1, "a"]]}, "reference.points[1][1]"),
    ({**WP, "points": [[0, 0], [1, 1]], "speed": 0}, "reference.speed"),
    ({"kind": "waypoints", "points": [[0, 0], [1, 1]]}, "reference.speed"),
    ({**WP, "points": [[0, 0], [1, 1]], "times": [0, 1]}, "reference.speed"),
    ({"kind": "waypoints", "points": [[0, 0], [1, 1], [2, 0]], "times": [0, 2, 2]},
     "reference.times[2]"),
    ({"kind": "waypoints", "points": [[0, 0], [1, 1], [2, 0]], "times": [0, 2]},
     "reference.times"),
    ({"kind": "waypoints", "points": [[0, 0], [1, 1]], "times": [1, 2]}, "reference.times[0]"),
    ({**WP, "points": [[k, k % 2] for k in range(MAX_WAYPOINTS + 1)]}, "reference.points"),
    ({"kind": "lemniscate", "a": 0, "period": 40}, "reference.a"),
    ({"kind": "lemniscate", "a": 2, "period": -1}, "reference.period"),
    ({"kind": "lemniscate", "a": 2}, "reference.period"),
    ({"kind": "circle", "radius": 0, "speed": 1}, "reference.radius"),
    ({"kind": "circle", "radius": 1, "speed": 1, "clockwise": "yes"}, "reference.clockwise"),
    ({"kind": "circle", "radius": 1, "speed": 1, "foo": 1}, "reference.foo"),
    ({"kind": "circle", "radius": 1, "speed": 1, "segments": []}, "reference.segments"),
    ({"kind": "circle", "radius": 1, "speed": 1, "omega_max": 0}, "reference.omega_max"),
    ({"kind": "line", "start": [0, 0], "heading": 0, "speed": -1}, "reference.speed"),
    ({"kind": "line", "start": [0], "heading": 0, "speed": 1}, "reference.start"),
    ({"kind": "spiral"}, "reference.kind"),
    ({"kind": "__import__('os').system('true')"}, "reference.kind"),
    ({"kind": "csv"}, "reference.file"),
    ({"kind": "csv", "t": [0, 1, 1], "x": [0, 1, 2], "y": [0, 0, 0]}, "reference.t[2]"),
    ({"kind": "csv", "t": [0, 1, 2], "x": [0, 1], "y": [0, 0, 0]}, "reference.x"),
    ({"kind": "csv", "t": [0, 1], "x": [0, 1], "y": [0, 0], "file": "a.csv"}, "reference.t"),
    ({"kind": "csv", "t": [0.0], "x": [0.0], "y": [0.0]}, "reference.t"),
    ({"kind": "csv", "t": _T, "x": _T, "y": _T, "knot_spacing": 0.01}, "reference.knot_spacing"),
    ({"kind": "csv", "t": _T, "x": _T, "y": _T, "knot_spacing": 0}, "reference.knot_spacing"),
])
def test_bad_path_tables_are_one_line_naming_the_field(table, field):
    assert _err(table).startswith(f"{field}: ")


@pytest.mark.parametrize("content, needle", [
    ("t,x\n0,0\n1,1\n", "lacks y"),
    ("", "is empty"),
    ("t,x,y\n0,0,0\n1,1,nan\n", "a finite number in column y"),
    ("t,x,y\n0,0,0\n1,__import__('os'),0\n", "a number in column x"),
    ("t,x,y\n0,0,0\n2,1,0\n1,2,0\n", "reference.t[2]"),
    ("t,x,y\n0,0,0\n1,1\n", "a number in column y"),
])
def test_bad_csv_files_are_one_line(tmp_path, content, needle):
    (tmp_path / "p.csv").write_text(content, encoding="utf-8")
    msg = _err({"kind": "csv", "file": "p.csv"}, base_dir=tmp_path)
    assert needle in msg


def test_csv_size_and_row_caps_and_unreadable_files(tmp_path, monkeypatch):
    rows = "t,x,y\n" + "".join(f"{k},{k},0\n" for k in range(50))
    (tmp_path / "p.csv").write_text(rows, encoding="utf-8")
    monkeypatch.setattr(csv_path, "MAX_CSV_BYTES", 100)
    assert "at most 100 bytes" in _err({"kind": "csv", "file": "p.csv"}, base_dir=tmp_path)
    monkeypatch.setattr(csv_path, "MAX_CSV_BYTES", 2**20)
    monkeypatch.setattr(csv_path, "MAX_CSV_ROWS", 10)
    assert "at most 10 rows" in _err({"kind": "csv", "file": "p.csv"}, base_dir=tmp_path)
    assert _err({"kind": "csv", "file": "missing.csv"}, base_dir=tmp_path).startswith(
        "reference.file: expected a readable CSV file")
    assert _err({"kind": "csv", "file": "."}, base_dir=tmp_path).startswith("reference.file")
    (tmp_path / "b.csv").write_bytes(b"t,x,y\n\x00")
    assert "NUL" in _err({"kind": "csv", "file": "b.csv"}, base_dir=tmp_path)


def test_studies_that_need_segments_refuse_a_path_in_one_line():
    from dsclab.verify.studies.theorem1 import reference_speed_range
    from dsclab.verify.studies.tune_certified import shifted_reference
    s = Scenario.load("figure8")
    for study in (reference_speed_range, shifted_reference):
        with pytest.raises(ScenarioError, match=r'^reference.kind: expected "segments"'):
            study(s)
    assert reference_speed_range(Scenario.paper()) == (0.0, 0.5)
