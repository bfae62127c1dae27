"""The ``dsclab`` command line: outputs, help, and one-line errors with exit status 2."""

import argparse
import subprocess
import sys

import pytest
from dsclab.verify.cli import COMMANDS, build_parser, main


def _paper_text():
    from pathlib import Path

    import dsclab.design
    return (Path(dsclab.design.__file__).parent / "scenarios" / "paper.toml").read_text()


@pytest.mark.parametrize("argv, needle", [
    (["simulate", "--dt", "abc"], "--dt"),
    (["simulate", "--dt", "-1"], "--dt"),
    (["simulate", "--dt", "nan"], "--dt"),
    (["simulate", "--duration", "0"], "--duration"),
    (["simulate", "--seed", "-3"], "--seed"),
    (["simulate", "--integrator", "ode45"], "--integrator"),
    (["simulate", "--noise", "maybe"], "--noise"),
    (["simulate", "--bogus"], "--bogus"),
    (["simulate", "--scenario", "no-such-file.toml"], "no-such-file.toml"),
    (["simulate", "--duration", "0.01", "--dt", "0.1"], "--dt"),
    (["frobnicate"], "frobnicate"),
])
def test_bad_cli_input_is_one_line_exit_2(argv, needle, capsys):
    with pytest.raises(SystemExit) as info:
        code = main(argv)
        raise SystemExit(code)
    assert info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert needle in err
    assert "Traceback" not in err


@pytest.mark.parametrize("edit, field", [
    (("k3 = 2.0\n", ""), "gains.k3"),
    (("k1 = 3.0\n", "k1 = 3.0\nk9 = 1.0\n"), "gains.k9"),
    (("tau2 = 0.01", "tau2 = 0"), "gains.tau2"),
    (("la1 = 0.048", "la1 = -0.048"), "physical.la1"),
    (("k2 = 3.0", "k2 = nan"), "gains.k2"),
    (("k1 = 3.0", 'k1 = "three"'), "gains.k1"),
    (('integrator = "auto"', 'integrator = "ode45"'), "simulation.integrator"),
])
def test_bad_scenario_file_is_one_line_exit_2(tmp_path, edit, field, capsys):
    text = _paper_text()
    assert edit[0] in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(edit[0], edit[1], 1))
    code = main(["simulate", "--scenario", str(path), "--out", str(tmp_path / "o")])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and field in err, err


def test_help_for_every_command():
    for argv in (["--help"], ["simulate", "--help"], ["paper", "--help"]):
        proc = subprocess.run([sys.executable, "-m", "dsclab.verify.cli", *argv],
                              capture_output=True, text=True)
        assert proc.returncode == 0
        assert "usage:" in proc.stdout and "--out" in proc.stdout or argv == ["--help"]


@pytest.mark.parametrize("command", COMMANDS)
def test_help_states_each_default_once(command):
    """One formatter for every subcommand: no '(default: None)', no default stated twice."""
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    p = sub.choices[command]
    formatter = p._get_formatter()
    for action in p._actions:
        text = formatter._expand_help(action) if action.help else ""
        assert "(default: None)" not in text, (command, action.option_strings, text)
        assert text.count("(default") <= 1, (command, action.option_strings, text)
        if action.nargs != 0 and action.default not in (None, argparse.SUPPRESS) and action.help:
            assert "default" in text, (command, action.option_strings, text)


def test_the_formatter_check_can_fail():
    p = argparse.ArgumentParser(formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    a = p.add_argument("--x", default=None, help="x (default: the scenario's)")
    assert p._get_formatter()._expand_help(a).count("(default") == 2


def test_dsclab_warnings_print_as_one_line(capsys, monkeypatch):
    """A DsclabWarning raised inside a command is one ``dsclab: warning:`` line on stderr."""
    import warnings

    from dsclab.design.errors import DsclabWarning
    from dsclab.verify.cli import check

    def warn_and_succeed(args):
        with warnings.catch_warnings():
            warnings.simplefilter("always")
            warnings.warn("first line\nsecond line", DsclabWarning, stacklevel=1)
        return 0

    monkeypatch.setattr(check, "run", warn_and_succeed)
    assert main(["check"]) == 0
    assert capsys.readouterr().err == "dsclab: warning: first line second line\n"
    assert warnings.showwarning.__name__ != "show"   # restored after main


def test_exit_statuses_are_documented_in_the_readme_and_the_help():
    """Every status of EXIT_STATUSES is in README's table and in ``dsclab --help``."""
    import re
    from pathlib import Path

    from dsclab.verify.cli import EXIT_STATUSES
    readme = (Path(__file__).parents[3] / "README.md").read_text(encoding="utf-8")
    table = readme[readme.index("| exit | meaning |"):].split("\n\n")[0]
    documented = {int(n) for row in table.splitlines()[2:]
                  for n in re.findall(r"\d+", row.split("|")[1])}
    assert documented == set(EXIT_STATUSES)
    epilog = build_parser().epilog
    assert all(f"{n} " in epilog for n in EXIT_STATUSES)
