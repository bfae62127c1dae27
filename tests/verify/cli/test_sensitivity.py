"""Tests of dsclab sensitivity (dsclab.verify.cli.sensitivity): options, exit statuses, files.

The library is tested in tests/verify/studies/test_sensitivity.py.
"""

import pytest
from dsclab.design.errors import ScenarioError
from dsclab.design.scenario import Scenario
from dsclab.verify.cli.sensitivity import add_parser, run


@pytest.fixture(scope="module")
def tiny():
    return Scenario.load("paper").with_simulation(duration=3.0)


def _parser():
    import argparse
    p = argparse.ArgumentParser(prog="dsclab")
    sub = p.add_subparsers(dest="command")
    add_parser(sub)
    return p


def test_cli_local_and_morris(tmp_path, tiny, capsys):
    scen = tmp_path / "short.toml"
    tiny.to_toml(scen)
    args = _parser().parse_args(["sensitivity", "--scenario", str(scen), "--t0", "1",
                                 "--out", str(tmp_path / "loc")])
    assert run(args) == 0
    assert (tmp_path / "loc" / "tornado.png").exists()
    ranges = tmp_path / "r.toml"
    ranges.write_text("[ranges]\nk1 = [2.0, 4.0]\ndummy = [0, 1]\n")
    args = _parser().parse_args(["sensitivity", "--method", "morris", "--n", "3", "--ranges",
                                 str(ranges), "--scenario", str(scen), "--t0", "1",
                                 "--out", str(tmp_path / "m"), "--progress", "off"])
    assert run(args) == 0
    out = capsys.readouterr().out
    assert "morris sensitivity" in out and "sensitivity_morris.png" in out


def test_cli_errors(tmp_path, tiny):
    scen = tmp_path / "short.toml"
    tiny.to_toml(scen)
    p = _parser()
    with pytest.raises(ScenarioError, match=r"^--n: "):
        run(p.parse_args(["sensitivity", "--n", "4", "--scenario", str(scen),
                          "--t0", "1"]))
    with pytest.raises(ScenarioError, match=r"^--t0: expected less than"):
        run(p.parse_args(["sensitivity", "--scenario", str(scen)]))
    with pytest.raises(ScenarioError, match=r"^--n: expected a power of 2"):
        run(p.parse_args(["sensitivity", "--method", "sobol", "--n", "12",
                          "--scenario", str(scen), "--t0", "1"]))
    with pytest.raises(SystemExit) as info:
        p.parse_args(["sensitivity", "--method", "fast"])
    assert info.value.code == 2
    with pytest.raises(SystemExit):
        p.parse_args(["sensitivity", "--n", "0"])
