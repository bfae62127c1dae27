"""``dsclab simulate``: trace, summary and figures; divergence; controller library and options."""

import json

import numpy as np
import pytest
from dsclab.verify.cli import main
from dsclab.verify.sim.trace import SIGNALS, Trace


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
    # noise off: "auto" resolves to the adaptive integrator, and the summary says both
    assert summary["integrator"] == "adaptive" and summary["dt"] == 0.001
    assert summary["integrator_requested"] == "auto"
    assert summary["step_statistics"]["steps"] > 0
    assert {"S11", "S12", "Sbar13", "max_abs_u", "final_ahat", "run_seconds"} <= set(summary)
    assert "wrote" in capsys.readouterr().out


def test_divergence_exit_1_and_no_nan_trace(tmp_path, capsys):
    out = tmp_path / "div"
    code = main(["simulate", "--noise", "off", "--integrator", "rk4", "--dt", "0.03",
                 "--duration", "3",
                 "--out", str(out), "--progress", "off"])
    assert code == 1
    err = capsys.readouterr().err
    assert "diverged at t =" in err and "Traceback" not in err
    assert not (out / "trace.npz").exists()
    partial = Trace.load(out / "trace_partial.npz")
    assert np.all(np.isfinite(partial.x1))
    assert "diverged" in json.loads((out / "summary.json").read_text())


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


def test_integrator_failure_exit_1_with_its_own_summary(tmp_path, capsys):
    """A cvodes failure is recorded as integrator_failed (not diverged) in summary.json."""
    from dsclab.design.scenario import Scenario
    s = Scenario.load("paper-noise-free").with_simulation(duration=0.01, integrator="cvodes",
                                                          rtol=1e-300, atol=1e-300)
    s.save(tmp_path / "tight.toml")
    assert main(["simulate", "--scenario", str(tmp_path / "tight.toml"), "--out",
                 str(tmp_path / "o"), "--progress", "off"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "integrator cvodes failed at t = " in err[0]
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert "diverged" not in summary
    assert summary["integrator_failed"]["integrator"] == "cvodes"
    assert summary["integrator_failed"]["message"] in err[0]
