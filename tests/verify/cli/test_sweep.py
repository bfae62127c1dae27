"""``dsclab sweep`` on the command line: one-line errors and exit statuses, outputs, refusing
and resuming, Ctrl-C and kill-and-resume in a subprocess, a missing dask."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from dsclab.design.scenario import Scenario
from dsclab.verify.cli import sweep as sweep_cli
from dsclab.verify.sim.metrics import METRICS
from dsclab.verify.studies.sweep import (
    DaskMissingError,
    SweepSpec,
    read_results,
    run_sweep,
)


def short(duration=3.0, noise=True) -> Scenario:
    return Scenario.load("paper").with_noise(noise).with_simulation(duration=duration)


def run_cli(argv):
    """The sweep command's exit status (argparse errors exit through SystemExit)."""
    try:
        return sweep_cli.main(argv)
    except SystemExit as exc:
        return exc.code


# --------------------------------------------------------------------------------------
# one-line errors, exit status 2
# --------------------------------------------------------------------------------------

@pytest.mark.parametrize("argv, needle", [
    (["--vary", "k9=1:2:2"], "unknown parameter"),
    (["--vary", "tau2=0:0.1:3"], "time constant"),
    (["--vary", "k1=log:0:1:3"], "lo > 0"),
    (["--vary", "k1=5:1:3"], "lo <= hi"),
    (["--vary", "k1=1:5:0"], "n >= 1"),
    (["--vary", "k1=1::3"], "not a number"),
    (["--vary", "k1=1,2", "--seeds", "0"], "--seeds"),
    (["--vary", "k1=1,2", "--workers", "x"], "--workers"),
    (["--vary", "k1=1,2", "--grid", "--oat"], "--oat"),
    (["--vary", "k1=1,2", "--resume", "--force"], "--force"),
    (["--vary", "sigma=1,2", "--vary", "sigma1=1,2"], "sigma1..sigma4"),
    (["--vary", "k1=1,2", "--vary", "k1=3,4"], "given twice"),
    (["--vary", "k1=1,2", "--scenario", "no-such-file.toml"], "no-such-file.toml"),
    ([], "--vary"),
    (["--vary", "k1=1,2", "--scheduler", "garbage:::"], "--scheduler"),
    (["--vary", "k1=1,2", "--scheduler", "tcp://"], "--scheduler"),
    (["--vary", "k1=1,2", "--scheduler", "tcp://host:99999"], "--scheduler"),
    (["--vary", "k1=1,2", "--scheduler", "http://host:8786"], "--scheduler"),
    (["--vary", "k1=1,2", "--scheduler", "a b:1"], "--scheduler"),
    (["--vary", "k1=1,2", "--scheduler", ""], "--scheduler"),
    (["--vary", "k1=1,2", "--duration", "2", "--t0", "5"], "--t0"),
    (["--vary", "k1=1,2", "--duration", "2", "--t0", "2"], "--t0"),
    (["--vary", "k1=1,2", "--duration", "2", "--t0", "1.9999"], "--t0"),
])
def test_bad_command_lines_exit_2_with_one_line(argv, needle, capsys, tmp_path):
    code = run_cli([*argv, "--out", str(tmp_path / "o"), "--progress", "off"])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert needle in err and "Traceback" not in err
    assert not (tmp_path / "o" / "results.csv").exists()


# --------------------------------------------------------------------------------------
# files: meta.json, results.csv, plots, refusing and resuming
# --------------------------------------------------------------------------------------

def test_outputs_meta_and_plots(tmp_path, capsys):
    out = tmp_path / "o"
    code = run_cli(["--scenario", "paper", "--duration", "2", "--vary", "k1=1:4:3",
                    "--vary", "tau3=log:0.005:0.02:3", "--grid", "--seeds", "2", "--workers",
                    "1", "--out", str(out), "--progress", "on"])
    assert code == 0
    cap = capsys.readouterr()
    assert "18 runs" in cap.out and "3 × 3 grid" in cap.out
    assert "runs" in cap.err and "sweep paper" in cap.err          # the progress bar
    with open(out / "results.csv", newline="") as fh:
        table = list(csv.reader(fh))
    assert table[0] == ["index", "varied", "k1", "tau3", "seed", *METRICS]
    assert len(table) == 19 and all(row[1] == "grid" for row in table[1:])
    meta = json.loads((out / "meta.json").read_text())
    d = meta["definition"]
    assert meta["status"] == "complete" and meta["n_runs"] == 18 and meta["n_done"] == 18
    assert d["mode"] == "grid" and [a["name"] for a in d["vary"]] == ["k1", "tau3"]
    assert d["seeds"] == [0, 1] and d["scenario"]["simulation"]["duration"] == 2.0
    assert d["metric_options"]["t0"] == 1.0
    inv = meta["invocations"][0]
    assert inv["command"][:4] == ["dsclab", "sweep", "--scenario", "paper"]
    assert inv["versions"]["casadi"] and inv["evaluated"] == 18
    assert [p.name for p in (out / "plots").iterdir()] == ["grid_k1_tau3.png"]


def test_existing_results_are_refused_without_resume_or_force(tmp_path, capsys):
    args = ["--duration", "1", "--vary", "k1=1,2", "--workers", "1", "--out", str(tmp_path),
            "--progress", "off", "--no-plots"]
    assert run_cli(args) == 0
    before = (tmp_path / "results.csv").read_text()
    capsys.readouterr()
    assert run_cli(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--resume" in err and "--force" in err
    assert (tmp_path / "results.csv").read_text() == before
    # a different sweep cannot be resumed into this directory
    assert run_cli([*args[:3], "k1=1,3", *args[4:], "--resume"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "differs in vary" in err
    # resuming a complete sweep evaluates nothing; --force starts over
    assert run_cli([*args, "--resume"]) == 0
    assert "0 evaluated" in capsys.readouterr().out
    assert run_cli([*args[:3], "k1=1,3", *args[4:], "--force"]) == 0
    assert [r["k1"] for r in read_results(tmp_path / "results.csv")] == [1.0, 3.0]
    # a results.csv with its header only (a sweep that failed before its first block)
    # holds no rows to protect
    header = (tmp_path / "results.csv").read_text().splitlines(keepends=True)[0]
    (tmp_path / "results.csv").write_text(header)
    assert run_cli(args) == 0
    assert [r["k1"] for r in read_results(tmp_path / "results.csv")] == [1.0, 2.0]


# --------------------------------------------------------------------------------------
# interrupted and killed sweeps (subprocesses), resumed
# --------------------------------------------------------------------------------------

CODE = "import sys; from dsclab.verify.cli.sweep import main; sys.exit(main(sys.argv[1:]))"


def _wait_for_rows(proc, results: Path, more_than: int, timeout: float = 60.0) -> None:
    t_end = time.monotonic() + timeout
    while proc.poll() is None and time.monotonic() < t_end:
        if results.exists() and len(read_results(results)) > more_than:
            return
        time.sleep(0.01)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="uses /proc")
def test_ctrl_c_keeps_the_rows_and_resume_finishes(tmp_path):
    scen = tmp_path / "scenario.toml"
    short(30.0).to_toml(scen)
    out = tmp_path / "o"
    args = ["--scenario", str(scen), "--vary", "k1=log:1:6:40", "--out", str(out),
            "--block", "2", "--workers", "2", "--progress", "off", "--no-plots"]
    proc = subprocess.Popen([sys.executable, "-c", CODE, *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True)
    _wait_for_rows(proc, out / "results.csv", 0)
    os.killpg(proc.pid, signal.SIGINT)          # as a terminal does: the whole group
    _, err = proc.communicate(timeout=60)
    err = err.decode().strip()
    assert proc.returncode == 130, err
    assert len(err.splitlines()) == 1 and "interrupted" in err and "--resume" in err
    rows = read_results(out / "results.csv")
    assert 0 < len(rows) < 40
    assert json.loads((out / "meta.json").read_text())["status"] == "incomplete"
    assert not _session_pids(proc.pid)
    assert sweep_cli.main([*args, "--resume"]) == 0
    assert [r["index"] for r in read_results(out / "results.csv")] == list(range(40))


def _session_pids(sid: int) -> list[int]:
    """Processes of session ``sid`` still alive (Linux /proc), zombies excluded."""
    pids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2:].split()
        if int(fields[3]) == sid and fields[0] != "Z":
            pids.append(int(d.name))
    return pids


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="uses /proc and SIGKILL")
def test_killed_sweeps_resume_to_the_uninterrupted_result(tmp_path, rng):
    """SIGKILL a sweep at random moments, resume each time: every row once, same values."""
    scen = tmp_path / "scenario.toml"
    short(30.0).to_toml(scen)
    vary = ["--vary", "k1=log:1:6:10", "--vary", "k3=1:4:10", "--vary", "sigma=log:1e-4:1e-1:10",
            "--vary", "m_c=20:40:10"]
    out = tmp_path / "killed"
    args = ["--scenario", str(scen), *vary, "--seeds", "2", "--out", str(out), "--block", "3",
            "--workers", "2", "--progress", "off", "--no-plots"]
    ref = run_sweep(Scenario.load(scen), SweepSpec.parse([v for v in vary if v != "--vary"]),
                    out=tmp_path / "ref", workers=1, seeds=2, plots=False)
    assert ref.n_runs == 80
    interrupted, attempts = 0, 0
    while attempts < 12:
        attempts += 1
        proc = subprocess.Popen([sys.executable, "-c", CODE, *args, "--resume"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                start_new_session=True)
        n0 = len(read_results(out / "results.csv")) if (out / "results.csv").exists() else 0
        _wait_for_rows(proc, out / "results.csv", n0)       # a new block, then a random delay
        time.sleep(float(rng.uniform(0.0, 0.3)))
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGKILL)     # the sweep only: its workers must notice
        proc.wait(timeout=30)
        # the worker processes notice and exit
        t_end = time.monotonic() + 10
        while _session_pids(proc.pid) and time.monotonic() < t_end:
            time.sleep(0.1)
        left = _session_pids(proc.pid)
        for pid in left:
            os.kill(pid, signal.SIGKILL)
        assert not left, "worker processes outlived the killed sweep"
        rows = read_results(out / "results.csv")
        idx = [r["index"] for r in rows]
        assert len(idx) == len(set(idx))
        if proc.returncode == 0:
            break
        assert proc.returncode == -signal.SIGKILL, proc.stderr.read().decode()
        interrupted += len(idx) < 80
    print(f"\n{attempts} attempts, {interrupted} interrupted the sweep")
    assert interrupted >= 3, f"only {interrupted} kills interrupted the sweep"
    if proc.returncode != 0:   # finish it
        assert sweep_cli.main([*args, "--resume"]) == 0
    assert (out / "results.csv").read_text() == ref.results.read_text()
    meta = json.loads((out / "meta.json").read_text())
    assert meta["status"] == "complete" and len(meta["invocations"]) >= interrupted + 1


# --------------------------------------------------------------------------------------
# Dask
# --------------------------------------------------------------------------------------

def test_missing_dask_is_a_one_line_error(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)   # import fails
    with pytest.raises(DaskMissingError, match="dask"):
        run_sweep(short(1.0), SweepSpec.parse("k1=1,2"), out=tmp_path, workers=1,
                  scheduler="tcp://127.0.0.1:1")
    code = run_cli(["--duration", "1", "--vary", "k1=1,2", "--out", str(tmp_path / "b"),
                    "--scheduler", "tcp://127.0.0.1:1", "--progress", "off"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "dask" in err


def test_unreachable_scheduler_fails_fast_in_one_line(tmp_path, monkeypatch, capsys):
    pytest.importorskip("distributed", reason="dask.distributed is not installed (optional extra)")
    from dsclab.verify.studies.sweep import execute
    monkeypatch.setattr(execute, "SCHEDULER_TIMEOUT", 0.5)
    code = run_cli(["--duration", "1", "--vary", "k1=1,2", "--out", str(tmp_path / "o"),
                    "--scheduler", "tcp://127.0.0.1:1", "--progress", "off"])
    err = capsys.readouterr().err.strip()
    assert code == 1 and len(err.splitlines()) == 1, err
    assert "--scheduler tcp://127.0.0.1:1: cannot connect" in err
