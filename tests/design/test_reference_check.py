"""Tests of dsclab.design.reference_check (Assumption 3 along a path) and the CLI's --allow."""

from __future__ import annotations

import io
from types import SimpleNamespace

import numpy as np
import pytest

from dsclab.design.assumptions import check_assumption3
from dsclab.design.paths import Lemniscate, reference_from_dict
from dsclab.design.reference_check import (V_ZERO, PathAssumptionError, check_reference)
from dsclab.design.scenario import Scenario
from dsclab.symbolic.checking import Verdict
from dsclab.verify.cli import main
from dsclab.verify.cli.args import check_scenario_reference

FIGURE8 = Scenario.load("figure8")


def _max_abs_omega(ref, duration, n=600_001):
    t = np.linspace(0.0, duration, n)
    return float(np.max(np.abs(ref.signals(t)[2])))


def test_the_shipped_paths_pass():
    for name in ("figure8", "waypoints"):
        s = Scenario.load(name)
        r = check_reference(s.reference, s.simulation.duration)
        assert r.ok and not r.exempt and r.message.startswith("reference: v_r > 0"), name


def test_omega_bound_flips_the_verdict_at_the_largest_turn_rate():
    """figure8's |ω_r| peaks at w* (dense-grid value); a bound just below it fails, with the
    refined peak at least the grid's and within 1e-9 rad/s of it; a bound just above passes."""
    ref, T = FIGURE8.reference, 60.0
    peak = _max_abs_omega(ref, T)
    below = check_reference(ref, T, omega_max=peak - 1e-4)
    assert not below.ok and {v.signal for v in below.violations} == {"omega_r"}
    best = max(abs(v.value) for v in below.violations)
    assert peak - 1e-9 <= best <= peak + 1e-9
    assert check_reference(ref, T, omega_max=peak + 1e-4).ok
    # the one line names the time and the value
    v = below.violations[0]
    assert f"at t = {v.t:.6g} s" in below.message and f"{abs(v.value):.4g} rad/s" in below.message
    assert "\n" not in below.message


def test_a_too_fast_path_fails_with_each_violation_listed():
    r = check_reference(Lemniscate(a=2.0, period=10.0), 20.0)
    assert not r.ok and len(r.violations) == 8          # two tips of each lobe per 10 s period
    times = [v.t for v in r.violations]
    assert times == sorted(times)
    peaks = np.abs([v.value for v in r.violations])
    assert np.all(peaks > 1.0) and np.ptp(peaks) < 1e-6    # every tip turns equally fast


def test_a_path_that_stops_is_refused_at_the_stop():
    t = [0.1 * k for k in range(201)]
    ref, _ = reference_from_dict({"kind": "csv", "t": t, "x": [(s - 10.0) ** 2 for s in t],
                                  "y": [0.0] * len(t)}, None)
    r = check_reference(ref, 20.0, omega_max=1e9)
    assert not r.ok
    stop = [v for v in r.violations if v.signal == "v_r"]
    assert len(stop) == 1 and abs(stop[0].t - 10.0) < 1e-3 and stop[0].value <= V_ZERO
    assert "v_r = " in r.message and "the path stops" in r.message


def test_the_papers_schedule_is_exempt_but_the_finding_stays():
    paper = Scenario.paper()
    r = check_reference(paper.reference, 60.0)
    assert r.ok and r.exempt and "exempt" in r.message
    assert check_assumption3().verdict == Verdict.REFUTED


def test_the_reference_omega_max_field_is_the_default_bound():
    fast = Lemniscate(a=2.0, period=10.0)
    assert not check_reference(fast, 20.0).ok
    loose = Lemniscate(a=2.0, period=10.0, omega_max=2.5)
    assert check_reference(loose, 20.0).ok
    assert loose.to_dict()["omega_max"] == 2.5 and "omega_max" not in fast.to_dict()


def test_check_scenario_reference_refuses_or_warns():
    fast = FIGURE8.replace(reference=Lemniscate(a=2.0, period=10.0, center=(2.0, 2.0)))
    with pytest.raises(PathAssumptionError) as info:
        check_scenario_reference(fast, SimpleNamespace(allow=False))
    assert str(info.value).endswith("(--allow runs it anyway)")
    err = io.StringIO()
    assert check_scenario_reference(fast, SimpleNamespace(allow=True), stderr=err) is fast
    assert err.getvalue().startswith("dsclab: warning: reference: |omega_r|")
    quiet = io.StringIO()
    assert check_scenario_reference(FIGURE8, SimpleNamespace(allow=False), stderr=quiet) is FIGURE8
    assert quiet.getvalue() == ""


def _fast_file(tmp_path):
    """figure8 with a bound below its largest turn rate (0.498 rad/s at t = 5.7 s)."""
    doc = FIGURE8.to_dict()
    doc["reference"]["omega_max"] = 0.3
    s = Scenario.from_dict(doc)
    return str(s.save(tmp_path / "fast.toml", force=True))


def test_simulate_refuses_a_failing_path_with_exit_2_and_one_line(tmp_path, capsys):
    """Checked over the run's own duration: 8 s reaches the first peak (t = 5.7 s), 3 s not."""
    short = Scenario.load(_fast_file(tmp_path)).with_simulation(duration=3.0)
    assert check_scenario_reference(short, SimpleNamespace(allow=False)) is short
    code = main(["simulate", "--scenario", _fast_file(tmp_path), "--duration", "8",
                 "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, err
    assert err.startswith("dsclab simulate: error: reference: |omega_r| = ")
    assert "over [0, 8] s" in err and "--allow" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_simulate_runs_a_failing_path_with_allow_and_warns(tmp_path, capsys):
    code = main(["simulate", "--scenario", _fast_file(tmp_path), "--duration", "8",
                 "--noise", "off", "--allow", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 0, err
    assert "dsclab: warning: reference: |omega_r| = " in err
    assert (tmp_path / "o" / "trace.npz").is_file()
