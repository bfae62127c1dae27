"""``dsclab analyze``: the report, the files, the operating point and bad options."""

import pytest
from dsclab.verify.cli import main


def test_analyze_command(tmp_path, capsys):
    assert main(["analyze", "--ahat-frozen", "10", "3.6", "0.033", "3.5e-6",
                 "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0].startswith("Linearization of the DSC closed loop (paper) at "
                                          "given estimates")
    assert "every pole has a negative real part" in out
    assert (tmp_path / "filters.png").exists()
    with pytest.raises(SystemExit) as info:
        main(["analyze", "--v-r", "-1"])
    assert info.value.code == 2


@pytest.mark.parametrize("value, message", [
    ("75", "argument --at: expected a time in [0, 60] s (the scenario's run), got 75"),
    ("-1", "argument --at: expected a time in [0, 60] s (the scenario's run), got -1"),
    ("nan", "argument --at: expected a finite number (seconds), got 'nan'"),
    ("inf", "argument --at: expected a finite number (seconds), got 'inf'"),
    ("abc", "argument --at: expected a finite number (seconds), got 'abc'"),
])
def test_at_out_of_range_is_one_line_exit_2(value, message, capsys):
    try:
        code = main(["analyze", "--at", value])
    except SystemExit as exc:       # argparse refuses what is not a finite number
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("dsclab analyze: error: ")
    assert message in err


@pytest.mark.parametrize("argv, option", [
    (["--point", "sigma-equilibrium", "--at", "3"], "--at"),
    (["--ahat-frozen", "1", "0", "0", "0", "--at", "3"], "--at"),
    (["--v-r", "1"], "--v-r"),
    (["--point", "reached", "--ahat-frozen", "1", "0", "0", "0"], "--ahat-frozen"),
    (["--point", "somewhere"], "--point"),
])
def test_conflicting_options_are_one_line_exit_2(argv, option, capsys):
    try:
        code = main(["analyze", *argv])
    except SystemExit as exc:
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and option in err


def test_backstepping_scenario_is_refused(tmp_path, capsys):
    from dsclab.design.scenario import Scenario
    toml = Scenario.paper().with_controller(kind="backstepping").save(tmp_path / "bs.toml")
    assert main(["analyze", "--scenario", str(toml)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "DSC" in err


@pytest.mark.slow
def test_default_is_the_reached_point_and_says_so(capsys):
    assert main(["analyze", "--at", "55"]) == 0
    first, second = capsys.readouterr().out.splitlines()[:2]
    assert first.startswith("Linearization of the DSC closed loop (paper) at the point the run "
                            "reaches at t = 55 s (â = (")
    assert first.endswith("v_r = 0.5 m/s, ω_r = 0), estimates frozen")
    assert "with its disturbance τ_d (Gaussian, variance 0.5, seed 0)" in second


def test_no_straight_line_in_the_reference_is_one_line_exit_2(tmp_path, capsys):
    """examples/my_robot.toml-like: a circle; the reached point needs a straight line."""
    from dsclab.design.schedule import Schedule, Segment
    from dsclab.design.scenario import Scenario
    s = Scenario.paper().replace(reference=Schedule((Segment(0.0, 60.0, v_offset=0.4,
                                                             omega_gain=0.25),)))
    s = s.with_simulation(duration=2.0)
    toml = s.save(tmp_path / "circle.toml")
    assert main(["analyze", "--scenario", str(toml)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "nowhere a straight line" in err
