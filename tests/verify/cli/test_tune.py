"""Tests of dsclab tune (dsclab.verify.cli.tune): options, exit statuses, files.

The library is tested in tests/verify/studies/test_tune.py.
"""

import json

import pytest
from dsclab.design.scenario import Scenario
from dsclab.verify.cli import main


@pytest.fixture(scope="module")
def short_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("scen") / "short.toml"
    Scenario.load("paper").with_simulation(duration=2.0).to_toml(path)
    return str(path)


@pytest.mark.parametrize("argv, option", [
    (["--vary", "k1,k9"], "--vary"),
    (["--objective", "max_u"], "--objective"),
    (["--u-max", "0"], "--u-max"),
    (["--u-max", "-3"], "--u-max"),
    (["--seeds", "0"], "--seeds"),
])
def test_bad_input_is_one_line_and_exit_2(argv, option, capsys, tmp_path, short_file):
    try:
        code = main(["tune", "--scenario", short_file, "--t0", "1", "--out",
                     str(tmp_path / "o"), *argv])
    except SystemExit as exc:          # argparse's one-line error for a malformed value
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and option in err
    assert not (tmp_path / "o").exists()


def test_a_tune_over_the_run_budget_is_refused_before_any_run(capsys, tmp_path, short_file):
    """The upper bound of the runs (starts x iterations x seeds x (trials + a gradient)) is
    checked against --max-runs; a bound one run higher passes the same check."""
    argv = ["tune", "--scenario", short_file, "--t0", "1", "--vary", "k1", "--starts", "2",
            "--max-iter", "3", "--seeds", "1", "--validation-seeds", "1", "--progress", "off",
            "--out", str(tmp_path / "o")]
    code = main([*argv, "--max-runs", "50"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "--starts, --max-iter, --seeds" in err and "--max-runs" in err
    from dsclab.verify.sim.budget import limits
    from dsclab.verify.studies.tune import _check_budget
    runs = 2 * 3 * 1 * (8 + 8) + 4 * 2 + 2 * 2     # the bound the docstring states
    with limits(max_runs=runs):
        _check_budget(Scenario.load(short_file), starts=2, max_iter=3, seeds=1,
                      validation_seeds=1, workers=1)


def test_infeasible_is_one_line_and_exit_1(capsys, tmp_path, short_file):
    code = main(["tune", "--scenario", short_file, "--t0", "1", "--vary", "k1,k2",
                 "--u-max", "5", "--starts", "2", "--max-iter", "1", "--seeds", "1",
                 "--out", str(tmp_path / "o"), "--progress", "off"])
    err = capsys.readouterr().err
    assert code == 1
    line = err.strip().splitlines()
    assert len(line) == 1 and "no feasible start" in line[0] and "max|u| <= u_max" in line[0]
    assert "k1 = " in line[0]


def test_tiny_tune_writes_its_files(capsys, tmp_path, short_file):
    out = tmp_path / "t"
    code = main(["tune", "--scenario", short_file, "--t0", "1", "--vary", "k1,k2",
                 "--starts", "1", "--max-iter", "2", "--seeds", "1", "--validation-seeds", "1",
                 "--out", str(out), "--progress", "off"])
    text = capsys.readouterr().out
    assert code == 0
    assert "factor" in text and "wrote" in text
    data = json.loads((out / "tune.json").read_text())
    assert data["objective_after"] <= data["objective_before"]
    assert data["vary"] == ["k1", "k2"]
    assert (out / "tuned.toml").exists() and (out / "before_after.png").exists()


@pytest.mark.slow
def test_certified_on_paper_says_why_and_writes_files(capsys, tmp_path):
    out = tmp_path / "c"
    code = main(["tune", "--certified", "--starts", "2", "--out", str(out), "--progress", "off"])
    text = capsys.readouterr().out
    assert code == 0
    assert "whatever the gains" in text and "v_r(0) = 0" in text
    data = json.loads((out / "tune.json").read_text())
    assert data["covered_after"] is False and data["gain_independent"]
    assert Scenario.load(out / "tuned.toml").name == "paper-certified"
