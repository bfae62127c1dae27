"""Tests of dsclab antiwindup (dsclab.verify.cli.antiwindup): options, help, errors, files.

The library is tested in tests/verify/studies/test_antiwindup.py.  The command is run
through its own parser (as ``dsclab`` registers it).
"""

import json

import pytest

from dsclab.design.errors import ScenarioError
from dsclab.design.scenario import Scenario
from dsclab.verify.cli.antiwindup import add_parser, run
from dsclab.verify.cli.args import Parser


def _parser():
    p = Parser(prog="dsclab")
    add_parser(p.add_subparsers(dest="command", parser_class=Parser))
    return p


def test_defaults_and_help(capsys):
    a = _parser().parse_args(["antiwindup"])
    assert a.u_max == [12.0, 24.0] and a.after == 20.0 and a.scenario == "paper"
    assert str(a.out) == "out/antiwindup" and a.progress == "auto"
    with pytest.raises(SystemExit):
        _parser().parse_args(["antiwindup", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for needle in ("--u-max V [V ...]", "freeze_adaptation", "(default: 12 24)", "--out DIR",
                   "Theorem 1 assumes no limits", "--progress"):
        assert needle in text, needle


@pytest.mark.parametrize("argv, needle", [(["--u-max", "0"], "--u-max"),
                                          (["--u-max", "-12"], "--u-max"),
                                          (["--u-max"], "--u-max"),
                                          (["--after", "x"], "--after")])
def test_bad_options_are_one_line_with_exit_2(argv, needle, capsys):
    with pytest.raises(SystemExit) as info:
        _parser().parse_args(["antiwindup", *argv])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1


def test_run_writes_the_files_and_prints_the_table(tmp_path, capsys):
    scen = tmp_path / "short.toml"
    Scenario.load("paper-noise-free").with_simulation(duration=1.0).to_toml(scen)
    out = tmp_path / "aw"
    args = _parser().parse_args(["antiwindup", "--scenario", str(scen), "--u-max", "12",
                                 "--after", "0.5", "--out", str(out), "--progress", "off"])
    assert run(args) == 0
    text = capsys.readouterr().out
    assert "u_max 12 V + freeze" in text and "rms over t >= 0.5 s" in text
    data = json.loads((out / "antiwindup.json").read_text())
    assert [v["name"] for v in data["variants"]] == ["unconstrained", "u_max 12 V",
                                                    "u_max 12 V + freeze"]
    assert (out / "antiwindup.png").stat().st_size > 0
    assert (out / "antiwindup.txt").read_text().startswith("Anti-windup")


def test_an_empty_rms_window_names_after(tmp_path):
    scen = tmp_path / "short.toml"
    Scenario.load("paper-noise-free").with_simulation(duration=1.0).to_toml(scen)
    with pytest.raises(ScenarioError, match="--after"):
        run(_parser().parse_args(["antiwindup", "--scenario", str(scen), "--after", "5",
                                  "--out", str(tmp_path / "x"), "--progress", "off"]))
    assert not (tmp_path / "x").exists()      # refused before anything is written
