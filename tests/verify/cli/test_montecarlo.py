"""Tests of dsclab montecarlo (dsclab.verify.cli.montecarlo): options, exit statuses, files.

The library is tested in tests/verify/studies/test_montecarlo.py.
"""

import argparse

import pytest
from dsclab.design.errors import ScenarioError
from dsclab.design.scenario import Scenario
from dsclab.verify.cli.montecarlo import add_parser, run


@pytest.fixture(scope="module")
def short():
    return Scenario.load("paper").with_simulation(duration=3.0)


def _parser():
    p = argparse.ArgumentParser(prog="dsclab")
    add_parser(p.add_subparsers(dest="command"))
    return p


def test_cli(short, tmp_path, capsys):
    scen = tmp_path / "short.toml"
    short.to_toml(scen)
    args = _parser().parse_args(["montecarlo", "--n", "4", "--spread", "10%", "--scenario",
                                 str(scen), "--t0", "1", "--worst", "1", "--out",
                                 str(tmp_path / "mc"), "--progress", "off"])
    assert args.spread == pytest.approx(0.1)
    assert run(args) == 0
    assert (tmp_path / "mc" / "worst-01.toml").exists()
    assert "Monte Carlo" in capsys.readouterr().out
    with pytest.raises(SystemExit) as info:
        _parser().parse_args(["montecarlo", "--spread", "150%"])
    assert info.value.code == 2
    assert "--spread" in capsys.readouterr().err
    with pytest.raises(ScenarioError, match="--t0"):
        run(_parser().parse_args(["montecarlo", "--scenario", str(scen), "--n", "2"]))
