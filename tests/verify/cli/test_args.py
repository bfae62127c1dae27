"""Tests of :mod:`dsclab.verify.cli.args` and the budgets it sets: ``--max-memory``,
``--max-runs``, ``--max-time``; every refusal is one line, exit 2, before any work."""

from __future__ import annotations

import contextvars
import dataclasses

import numpy as np
import pytest

from dsclab.design.scenario import Scenario
from dsclab.verify.cli import main
from dsclab.verify.sim import budget


def _one_line(capsys, argv, needle, *, code=2):
    rc = main(argv)
    err = capsys.readouterr().err.strip()
    assert rc == code, err
    assert len(err.splitlines()) == 1, err
    assert "Traceback" not in err
    for n in ([needle] if isinstance(needle, str) else needle):
        assert n in err, err
    return err


def _held_paper(tmp_path) -> str:
    """A scenario file: the paper's, its schedule held after 60 s (any duration is covered)."""
    s = Scenario.load("paper")
    s = s.replace(reference=dataclasses.replace(s.reference, hold_last=True))
    return str(s.save(tmp_path / "held.toml"))


@pytest.fixture
def small_default(monkeypatch):
    """Budgets small enough that tiny runs exceed them, so raising them can be shown."""
    def set_(**kw):
        monkeypatch.setattr(budget, "_BUDGET", contextvars.ContextVar(
            "dsclab_budget_test", default=budget.Budget(**kw)))
    return set_


@pytest.fixture
def no_arange(monkeypatch):
    def refuse(*a, **k):
        raise AssertionError("np.arange ran before the budget check")
    monkeypatch.setattr(np, "arange", refuse)


@pytest.mark.parametrize("option, value", [
    ("--max-memory", "2X"), ("--max-memory", "-1"), ("--max-memory", "0"),
    ("--max-memory", "nan"), ("--max-runs", "0"), ("--max-runs", "1e9"),
    ("--max-runs", "9" * 5000), ("--max-time", "soon"), ("--max-time", "-5m"),
])
@pytest.mark.parametrize("command", ["simulate", "sweep", "sensitivity", "montecarlo", "paper",
                                     "analyze", "report"])
def test_bad_budget_option_is_one_line(capsys, command, option, value):
    with pytest.raises(SystemExit) as info:
        main([command, option, value, *(["--vary", "k1=1,2"] if command == "sweep" else [])])
    assert info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and option in err, err


@pytest.mark.parametrize("argv", [
    ["simulate", "--dt", "1e-9"],
    ["simulate", "--duration", "1e12"],
    ["simulate", "--duration", "1e300", "--dt", "1e-300"],
])
def test_simulate_refuses_huge_traces_before_allocating(capsys, tmp_path, no_arange, argv):
    _one_line(capsys, [*argv, "--scenario", _held_paper(tmp_path), "--out", str(tmp_path / "o")],
              "--dt")


@pytest.mark.slow
def test_max_memory_raises_the_budget(capsys, tmp_path, small_default):
    small_default(max_memory=100_000)        # a 1 s trace needs 297 KiB
    argv = ["simulate", "--noise", "off", "--duration", "1", "--out", str(tmp_path / "o")]
    _one_line(capsys, argv, ["got 297 KiB", "--max-memory raises the budget"])
    assert main([*argv, "--max-memory", "1M"]) == 0
    assert (tmp_path / "o" / "trace.npz").is_file()


def test_max_time_refuses_long_cvodes_runs(capsys, tmp_path, no_arange):
    argv = ["simulate", "--integrator", "cvodes", "--duration", "6000", "--max-memory", "4G",
            "--max-time", "10m", "--scenario", _held_paper(tmp_path), "--out", str(tmp_path / "o")]
    _one_line(capsys, argv, ["--max-time raises the budget", "about 1.67 h"])


def test_grid_sweep_refused_before_listing_runs(capsys, tmp_path, monkeypatch):
    from dsclab.verify.studies.sweep import execute

    def refuse(*a, **k):
        raise AssertionError("runs listed before the budget check")
    monkeypatch.setattr(execute, "sweep_runs", refuse)
    argv = ["sweep", "--vary", "k1=1:2:1000", "--vary", "k2=1:2:1000", "--vary", "k3=1:2:1000",
            "--grid", "--out", str(tmp_path / "o")]
    _one_line(capsys, argv, ["--vary", "1e+09 runs", "--max-runs raises the budget"])
    assert not (tmp_path / "o").exists()


def test_sweep_seeds_refused_before_listing_them(capsys, tmp_path):
    argv = ["sweep", "--vary", "k1=1,2", "--seeds", "9" * 30, "--out", str(tmp_path / "o")]
    _one_line(capsys, argv, ["--seeds", "--max-runs"])


@pytest.mark.slow
def test_max_runs_raises_the_sweep_budget(capsys, tmp_path, small_default):
    small_default(max_runs=2)
    argv = ["sweep", "--scenario", "paper-noise-free", "--vary", "k1=2,3,4", "--duration", "1",
            "--workers", "1", "--no-plots", "--out", str(tmp_path / "o")]
    _one_line(capsys, argv, ["--vary, --seeds: expected at most 2 runs, got 3 runs"])
    assert main([*argv, "--max-runs", "3"]) == 0


def test_morris_refused_before_sampling(capsys, tmp_path, monkeypatch):
    pytest.importorskip("SALib")
    import SALib.sample.morris as morris

    def refuse(*a, **k):
        raise AssertionError("sampled before the budget check")
    monkeypatch.setattr(morris, "sample", refuse)
    argv = ["sensitivity", "--method", "morris", "--n", "1000000000", "--out", str(tmp_path)]
    _one_line(capsys, argv, ["--n", "--max-runs raises the budget"])


def test_sobol_refused_by_a_lower_max_runs(capsys, tmp_path):
    pytest.importorskip("SALib")
    argv = ["sensitivity", "--method", "sobol", "--n", "64", "--max-runs", "100",
            "--out", str(tmp_path)]
    _one_line(capsys, argv, ["--n", "1280 runs", "--max-runs"])


def test_local_gradient_refused_above_max_memory(capsys, tmp_path, monkeypatch):
    from dsclab.verify.studies.sensitivity import local

    def refuse(*a, **k):
        raise AssertionError("gradient built before the budget check")
    monkeypatch.setattr(local, "_prepared", refuse)
    argv = ["sensitivity", "--method", "local", "--max-memory", "1M", "--out", str(tmp_path)]
    _one_line(capsys, argv, ["gradient's tape", "--max-memory raises the budget"])


def test_montecarlo_refused_before_drawing(capsys, tmp_path, monkeypatch):
    from dsclab.verify.studies import montecarlo

    def refuse(*a, **k):
        raise AssertionError("drawn before the budget check")
    monkeypatch.setattr(montecarlo, "perturbed_scenarios", refuse)
    argv = ["montecarlo", "--n", "1000000000", "--out", str(tmp_path)]
    _one_line(capsys, argv, ["--n", "--max-runs raises the budget"])


@pytest.mark.parametrize("argv", [
    ["montecarlo", "--n", "9" * 400],
    ["sweep", "--vary", "k1=1,2", "--seeds", "9" * 400],
    ["sensitivity", "--method", "morris", "--n", "9" * 400],
])
def test_counts_beyond_the_float_range(capsys, tmp_path, argv):
    _one_line(capsys, [*argv, "--out", str(tmp_path / "o")], ["--max-runs", "digits"])


@pytest.mark.parametrize("content, needle", [
    (b"[ranges]\nk1 = [1, " + b"9" * 400 + b"]\n", "ranges.k1"),
    (b"[ranges]\nk1 = [1, 2]\x00", "NUL byte"),
    (b"[ranges]\nk1 = [\xff, 2]\n", "UTF-8"),
    (b"[ranges]\nk1 = " + b"[" * 3000 + b"]" * 3000, "nested"),
])
def test_bad_ranges_files_are_one_line(capsys, tmp_path, content, needle):
    pytest.importorskip("SALib")
    f = tmp_path / "ranges.toml"
    f.write_bytes(content)
    _one_line(capsys, ["sensitivity", "--method", "morris", "--ranges", str(f),
                       "--out", str(tmp_path / "o")], needle)


def _paper_text() -> str:
    from importlib.resources import files
    return (files("dsclab.design") / "scenarios" / "paper.toml").read_text(encoding="utf-8")


@pytest.mark.parametrize("make, needle", [
    (lambda f: f.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00"), "NUL byte"),
    (lambda f: f.write_bytes(_paper_text().encode().replace(b"paper", b"p\xe4per", 1)), "UTF-8"),
    (lambda f: f.write_bytes(b"x = " + b"{a = " * 4000 + b"1" + b"}" * 4000), "nested"),
    (lambda f: f.write_bytes(b"x = 1\n" * 300_000), "at most 1048576 bytes"),
    (lambda f: f.mkdir(), "is a directory"),
    (lambda f: f.write_text(_paper_text().replace("[simulation]", "[controller]\nnu = 0.5\n"
                                                  "[simulation]")), "controller.nu"),
    (lambda f: f.write_text(_paper_text().replace("seed = 0", "seed = " + "9" * 30)),
     "disturbance.seed"),
    (lambda f: f.write_text(_paper_text().replace("k1 = 3.0", "k1 = 1" + "0" * 400)), "gains.k1"),
    (lambda f: f.write_text(_paper_text().replace("hold = 0.001", "hold = 1e-300")
                            if "hold = 0.001" in _paper_text() else
                            _paper_text().replace("seed = 0", "seed = 0\nhold = 1e-300")),
     "disturbance.hold"),
])
@pytest.mark.parametrize("command", ["simulate", "sweep", "montecarlo"])
def test_bad_scenario_files_are_one_line(capsys, tmp_path, make, needle, command):
    f = tmp_path / "bad.toml"
    make(f)
    extra = ["--vary", "k1=1,2"] if command == "sweep" else []
    _one_line(capsys, [command, "--scenario", str(f), *extra, "--out", str(tmp_path / "o")],
              needle)


@pytest.mark.skipif(not __import__("os").path.exists("/dev/zero"), reason="no /dev/zero")
def test_endless_scenario_is_refused_at_once(capsys, tmp_path):
    _one_line(capsys, ["simulate", "--scenario", "/dev/zero", "--out", str(tmp_path / "o")],
              "/dev/zero")
