"""The ``dsclab`` command line: outputs, help, and one-line errors with exit status 2."""

import json
import subprocess
import sys

import numpy as np
import pytest

from dsclab.verify.cli import main
from dsclab.verify.sim.trace import SIGNALS, Trace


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


def test_simulate_writes_trace_summary_and_figures(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["simulate", "--noise", "off", "--duration", "2", "--out", str(out),
                 "--progress", "off"])
    assert code == 0
    for name in ("trace.npz", "summary.json", "fig2.png", "fig3.png"):
        assert (out / name).stat().st_size > 0, name
    trace = Trace.load(out / "trace.npz")
    assert trace.t[-1] == pytest.approx(2.0)
    with np.load(out / "trace.npz") as data:
        assert {"t", *SIGNALS} <= set(data.files)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["integrator"] == "rk4" and summary["dt"] == 0.001
    assert {"S11", "S12", "Sbar13", "max_abs_u", "final_ahat", "run_seconds"} <= set(summary)
    assert "wrote" in capsys.readouterr().out


def test_divergence_exit_1_and_no_nan_trace(tmp_path, capsys):
    out = tmp_path / "div"
    code = main(["simulate", "--noise", "off", "--dt", "0.03", "--duration", "3",
                 "--out", str(out), "--progress", "off"])
    assert code == 1
    err = capsys.readouterr().err
    assert "diverged at t =" in err and "Traceback" not in err
    assert not (out / "trace.npz").exists()
    partial = Trace.load(out / "trace_partial.npz")
    assert np.all(np.isfinite(partial.x1))
    assert "diverged" in json.loads((out / "summary.json").read_text())


def test_help_for_every_command():
    for argv in (["--help"], ["simulate", "--help"], ["paper", "--help"]):
        proc = subprocess.run([sys.executable, "-m", "dsclab.verify.cli", *argv],
                              capture_output=True, text=True)
        assert proc.returncode == 0
        assert "usage:" in proc.stdout and "--out" in proc.stdout or argv == ["--help"]


@pytest.mark.parametrize("argv, needle", [
    (["codegen"], "--out"),
    (["codegen", "--out", "x", "--real", "half"], "--real"),
    (["codegen", "--out", "x", "--gains", "static"], "--gains"),
    (["codegen", "--out", "x", "--discretization", "continuous"], "--discretization"),
    (["codegen", "--out", "x", "--scenario", "missing.toml"], "missing.toml"),
    (["simulate", "--discretization", "zoh"], "--discretization"),
    (["simulate", "--controller-lib", "no/such/libdsc.so"], "--controller-lib"),
    (["simulate", "--integrator", "cvodes", "--discretization", "euler"], "discretization"),
])
def test_bad_codegen_and_controller_options_are_one_line_exit_2(argv, needle, capsys):
    with pytest.raises(SystemExit) as info:
        raise SystemExit(main(argv))
    assert info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert needle in err


def test_codegen_writes_prints_hash_and_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / "c"
    assert main(["codegen", "--out", str(out), "--harness"]) == 0
    text = capsys.readouterr().out
    assert "sha256 of all files" in text and "floating-point operations per call" in text
    assert (out / "plant_rhs.c").exists()          # --harness implies --with-plant
    first = (out / "MANIFEST.sha256").read_text()
    assert main(["codegen", "--out", str(out), "--harness"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--force" in err and len(err.splitlines()) == 1
    assert main(["codegen", "--out", str(out), "--harness", "--force"]) == 0
    assert (out / "MANIFEST.sha256").read_text() == first
    f = tmp_path / "file"
    f.write_text("")
    assert main(["codegen", "--out", str(f)]) == 2


def test_codegen_float_reports_the_error_against_double(tmp_path, capsys):
    assert main(["codegen", "--out", str(tmp_path), "--real", "float",
                 "--scenario", "paper-noise-free"]) == 0
    text = capsys.readouterr().out
    assert "float vs double" in text and "max |float - double|" in text


def test_simulate_with_controller_lib_from_codegen(tmp_path, capsys):
    from dsclab.verify.sim.cbuild import build
    assert main(["codegen", "--out", str(tmp_path / "c"), "--discretization", "euler"]) == 0
    lib = build(tmp_path / "c").shared_object
    capsys.readouterr()
    assert main(["simulate", "--controller-lib", str(lib), "--noise", "off", "--duration", "1",
                 "--out", str(tmp_path / "run")]) == 0
    assert "controller from libdsc.so, euler sampled-data controller" in capsys.readouterr().out
    assert main(["simulate", "--controller-lib", str(lib), "--dt", "0.002", "--duration", "1",
                 "--out", str(tmp_path / "run")]) == 2
    assert "simulation.dt" in capsys.readouterr().err


def test_simulate_backstepping_and_adaptation_options(tmp_path, capsys):
    assert main(["simulate", "--controller", "backstepping", "--noise", "off", "--duration",
                 "1", "--out", str(tmp_path / "bs")]) == 0
    assert "(backstepping)" in capsys.readouterr().out
    summary = json.loads((tmp_path / "bs" / "summary.json").read_text())
    assert summary["controller"] == "backstepping"
    assert main(["simulate", "--adaptation", "projection", "--duration", "1",
                 "--out", str(tmp_path / "pr")]) == 0
    assert "projection adaptation" in capsys.readouterr().out
    assert main(["simulate", "--controller", "backstepping", "--discretization", "euler",
                 "--out", str(tmp_path / "x")]) == 2
    assert main(["codegen", "--out", str(tmp_path / "c"), "--scenario",
                 str(_bs_scenario(tmp_path))]) == 2
    assert "controller.kind" in capsys.readouterr().err


def _bs_scenario(tmp_path):
    from dsclab.design import Scenario
    path = tmp_path / "bs.toml"
    Scenario.paper().with_controller(kind="backstepping").to_toml(path)
    return path


def test_complexity_command(tmp_path, capsys):
    assert main(["complexity", "--no-timing", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "backstepping / DSC at level 3" in out and (tmp_path / "complexity.png").exists()
    assert main(["complexity", "--no-timing", "--format", "json"]) == 0
    assert json.loads(capsys.readouterr().out)["rows"][0]["level"] == 1


def test_analyze_command(tmp_path, capsys):
    assert main(["analyze", "--ahat-frozen", "10", "3.6", "0.033", "3.5e-6",
                 "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "every pole has a negative real part" in out
    assert (tmp_path / "filters.png").exists()
    with pytest.raises(SystemExit) as info:
        main(["analyze", "--v-r", "-1"])
    assert info.value.code == 2
