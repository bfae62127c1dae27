"""The ``dsclab`` command line: outputs, help, and one-line errors with exit status 2."""

import subprocess
import sys

import pytest
from dsclab.verify.cli import main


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
    (["simulate", "--integrator", "euler"], "--integrator"),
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
    (('integrator = "rk4"', 'integrator = "euler"'), "simulation.integrator"),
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
