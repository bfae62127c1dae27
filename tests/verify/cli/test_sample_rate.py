"""Tests of dsclab sample-rate (dsclab.verify.cli.sample_rate): options, exit statuses, files.

The library is tested in tests/verify/studies/test_sample_rate.py.
"""

import argparse

import pytest
from dsclab.design.errors import ScenarioError
from dsclab.design.scenario import Scenario
from dsclab.verify.cli.sample_rate import COMMAND, add_parser, run


def _parser():
    p = argparse.ArgumentParser(prog="dsclab")
    add_parser(p.add_subparsers(dest="command"))
    return p


@pytest.fixture
def scen(tmp_path):
    path = tmp_path / "short.toml"
    Scenario.load("paper-noise-free").with_simulation(duration=2.0).to_toml(path)
    return path


def test_cli_writes_the_study(scen, tmp_path, capsys):
    args = _parser().parse_args([COMMAND, "--scenario", str(scen), "--after", "1",
                                 "--max-sample-time", "0.002", "--out", str(tmp_path / "sr"),
                                 "--progress", "off"])
    assert run(args) == 0
    out = capsys.readouterr().out
    assert "every sample time up to 0.002 s passes" in out and "not resolved" in out
    for name in ("sample_rate.json", "sample_rate.txt", "sample_rate.png"):
        assert (tmp_path / "sr" / name).exists()


@pytest.mark.parametrize("option, value", [("--factor", "0"), ("--factor", "-1"),
                                           ("--factor", "nan"), ("--max-sample-time", "0"),
                                           ("--after", "-1"), ("--factor", "x")])
def test_bad_values_exit_2_naming_the_option(option, value, capsys):
    with pytest.raises(SystemExit) as info:
        _parser().parse_args([COMMAND, option, value])
    assert info.value.code == 2
    assert option in capsys.readouterr().err


def test_options_checked_against_the_scenario(scen, tmp_path):
    base = [COMMAND, "--scenario", str(scen), "--out", str(tmp_path / "x")]
    with pytest.raises(ScenarioError, match="--max-sample-time: expected at least simulation.dt"):
        run(_parser().parse_args(base + ["--after", "1", "--max-sample-time", "0.0001"]))
    with pytest.raises(ScenarioError, match="--after"):
        run(_parser().parse_args(base))          # default --after 20 s > the 2 s duration
    assert not (tmp_path / "x").exists()        # refused before anything is written
