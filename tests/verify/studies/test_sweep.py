"""``dsclab sweep``: specs, rows equal to single runs, streaming, kill-and-resume, Dask."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from dsclab.design.errors import ScenarioError
from dsclab.design.scenario import Scenario
from dsclab.verify.cli import sweep as sweep_cli
from dsclab.verify.studies import sweep as sw
from dsclab.verify.sim.batch import BatchRunner
from dsclab.verify.sim.metrics import METRICS, MetricOptions, trace_metrics
from dsclab.verify.sim.simulation import simulate
from dsclab.verify.studies.sweep import (DaskMissingError, SweepError, SweepSpec, parse_axis,
                                 read_results, run_sweep, sweep_runs)


def short(duration=3.0, noise=True) -> Scenario:
    return Scenario.load("paper").with_noise(noise).with_simulation(duration=duration)


def same(a, b) -> bool:
    """Equal floats, NaN equal to NaN."""
    return a == b or (a != a and b != b)


def run_cli(argv):
    """The sweep command's exit status (argparse errors exit through SystemExit)."""
    try:
        return sweep_cli.main(argv)
    except SystemExit as exc:
        return exc.code


# --------------------------------------------------------------------------------------
# specs
# --------------------------------------------------------------------------------------

@pytest.mark.parametrize("text, name, values, log", [
    ("k1=1:5:5", "k1", (1.0, 2.0, 3.0, 4.0, 5.0), False),
    ("k1=2:2:1", "k1", (2.0,), False),
    ("gamma1=log:0.1:10:3", "gamma1", (0.1, 1.0, 10.0), True),
    ("tau2=log:1e-3:1e-1:3", "tau2", (1e-3, 1e-2, 1e-1), True),
    ("sigma=1e-4,1e-3,1e-2", "sigma", (1e-4, 1e-3, 1e-2), False),
    ("σ2=5,1", "sigma2", (5.0, 1.0), False),
    ("γ3=2", "gamma3", (2.0,), False),
    ("physical.kt1=0.2,0.3", "kt1", (0.2, 0.3), False),
    ("m_c = 20:40:3", "m_c", (20.0, 30.0, 40.0), False),
    ("R=0.5:1:2", "R", (0.5, 1.0), False),
])
def test_specs_parse(text, name, values, log):
    a = parse_axis(text)
    assert a.name == name and a.log is log
    np.testing.assert_allclose(a.values, values, rtol=1e-14)
    assert a.values[0] == values[0] and a.values[-1] == values[-1]   # exact end points


def test_axis_fields_and_sections():
    assert parse_axis("sigma=1,2").fields == ("sigma1", "sigma2", "sigma3", "sigma4")
    assert parse_axis("kt2=1").section == "physical"
    assert parse_axis("delta2=1").section == "gains"
    assert set(sw.PARAMETERS) >= {"k1", "k5", "gamma4", "sigma", "sigma3", "tau3", "delta1",
                                  "kt1", "ra1", "m_c", "I_w", "n2"}


@pytest.mark.parametrize("text, needle", [
    ("k9=1:2:2", "unknown parameter"),
    ("foo=1", "unknown parameter"),
    ("k1=5:1:3", "lo <= hi"),
    ("k1=1:5:0", "n >= 1"),
    ("k1=1:5:-2", "n >= 1"),
    ("k1=1:5:2.5", "integer"),
    ("k1=1:1:3", "lo < hi"),
    ("tau2=0:0.1:3", "time constant"),
    ("tau3=-0.01,0.01", "time constant"),
    ("k1=-1:1:3", "positive"),
    ("kt1=0,0.2", "positive"),
    ("k1=log:0:1:3", "lo > 0"),
    ("k1=log:-1:1:3", "lo > 0"),
    ("k1=log:1:2", "log:lo:hi:n"),
    ("k1=1:2", "lo:hi:n"),
    ("k1=a:b:3", "not a number"),
    ("k1=", "lo:hi:n"),
    ("k1=1,,2", "lo:hi:n"),
    ("k1=1,1", "distinct"),
    ("k1=1:inf:3", "finite"),
    ("k1", "NAME=SPEC"),
])
def test_bad_specs_are_one_line_errors(text, needle):
    with pytest.raises(SweepError) as info:
        parse_axis(text)
    msg = str(info.value)
    assert needle in msg and "\n" not in msg
    assert isinstance(info.value, ScenarioError) and isinstance(info.value, ValueError)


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
])
def test_bad_command_lines_exit_2_with_one_line(argv, needle, capsys, tmp_path):
    code = run_cli([*argv, "--out", str(tmp_path / "o"), "--progress", "off"])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert needle in err and "Traceback" not in err
    assert not (tmp_path / "o" / "results.csv").exists()


def test_unbatchable_scenario_is_refused(tmp_path):
    s = short().with_simulation(integrator="cvodes")
    with pytest.raises(SweepError, match="rk4"):
        run_sweep(s, SweepSpec.parse("k1=1,2"), out=tmp_path)


def test_points_one_at_a_time_and_grid():
    s = short()
    spec = SweepSpec.parse(["k1=1,2", "m_c=20,30,40"])
    runs = sweep_runs(s, spec, seeds=2)
    assert len(runs) == 10 and [r.index for r in runs] == list(range(10))
    assert [(r.varied, r.params["k1"], r.params["m_c"], r.seed) for r in runs[:6]] == [
        ("k1", 1.0, 30.0, 0), ("k1", 1.0, 30.0, 1), ("k1", 2.0, 30.0, 0), ("k1", 2.0, 30.0, 1),
        ("m_c", 3.0, 20.0, 0), ("m_c", 3.0, 20.0, 1)]
    assert runs[4].gains == {} and runs[4].physical == {"m_c": 20.0}
    assert runs[4].scenario(s).gains == s.gains
    grid = sweep_runs(s, SweepSpec.parse(["k1=1,2", "sigma=1e-3,1e-2"], mode="grid"))
    assert [(r.params["k1"], r.params["sigma"]) for r in grid] == [
        (1.0, 1e-3), (1.0, 1e-2), (2.0, 1e-3), (2.0, 1e-2)]
    g = grid[3].scenario(s).gains
    assert (g.k1, g.sigma1, g.sigma2, g.sigma3, g.sigma4) == (2.0, 1e-2, 1e-2, 1e-2, 1e-2)


def test_seeds_follow_the_scenario_seed_and_are_ignored_without_noise():
    s = short().with_noise(True, seed=7)
    assert sw.seed_values(s, 3) == ((7, 8, 9), None)
    seeds, note = sw.seed_values(short(noise=False), 4)
    assert seeds == (0,) and "ignored" in note
    with pytest.raises(SweepError, match="--seeds"):
        sw.seed_values(s, 0)


# --------------------------------------------------------------------------------------
# the rows are the runs
# --------------------------------------------------------------------------------------

@pytest.mark.parametrize("workers", [1, 2])
def test_rows_equal_single_simulations(tmp_path, workers):
    """Every row is bit-for-bit the metrics of simulate() + trace_metrics() at its parameters."""
    s = short(3.0)
    opts = MetricOptions(t0=1.5, max_abs=s.simulation.max_abs)
    spec = SweepSpec.parse(["k1=1.5,4.5", "sigma=log:1e-4:1e-2:2", "kt1=0.2,0.3"])
    r = run_sweep(s, spec, out=tmp_path, workers=workers, seeds=2, metric_options=opts,
                  block=3, plots=False)
    rows = read_results(r.results)
    runs = sweep_runs(s, spec, seeds=2)
    assert [row["index"] for row in rows] == list(range(12)) and r.n_evaluated == 12
    for run, row in zip(runs, rows):
        m = trace_metrics(simulate(run.scenario(s)), opts)
        bad = [k for k in METRICS if not same(m[k], row[k])]
        assert not bad, (run, bad, [(m[k], row[k]) for k in bad])
        assert row["seed"] == run.seed and row["varied"] == run.varied
    # the distinct seeds did change the runs
    assert rows[0]["energy"] != rows[1]["energy"]


def test_spawned_workers_give_the_same_rows(tmp_path, monkeypatch):
    """The process pool started with ``spawn`` (used when threads run) gives the same file."""
    s = short(2.0)
    spec = SweepSpec.parse(["k4=1,3", "n1=50,70"])
    ref = run_sweep(s, spec, out=tmp_path / "ref", workers=1, seeds=2, plots=False)
    monkeypatch.setattr(sw, "_start_method", lambda: "spawn")
    r = run_sweep(s, spec, out=tmp_path / "spawn", workers=2, block=2, seeds=2, plots=False)
    assert r.backend == "local, 2 processes"
    assert r.results.read_text() == ref.results.read_text()


def test_block_evaluation_equals_the_batch_runner():
    s = short(2.0)
    runs = sweep_runs(s, SweepSpec.parse(["k2=2,5", "ra1=2,3"], mode="grid"), seeds=2)
    opts = MetricOptions(t0=1.0, max_abs=s.simulation.max_abs)
    got = sw.evaluate_block(s.to_dict(), tuple(opts.vector()), [r.task() for r in runs])
    want = BatchRunner.for_scenario(s).evaluate([r.scenario(s) for r in runs], options=opts)
    assert [i for i, _ in got] == [r.index for r in runs]
    for (_, vals), w in zip(got, want):
        assert all(same(v, w[k]) for v, k in zip(vals, METRICS))


def test_diverged_runs_are_rows_with_nan_metrics(tmp_path):
    s = short(2.0, noise=False)
    r = run_sweep(s, SweepSpec.parse("gamma1=5,1e9"), out=tmp_path, workers=1)
    rows = r.rows()
    assert [row["diverged"] for row in rows] == [0.0, 1.0] and r.n_diverged == 1
    assert np.isnan(rows[1]["energy"]) and 0 < rows[1]["diverged_time"] <= 2.0
    assert "diverged 1/2" in r.report()
    assert (tmp_path / "plots" / "oat_gamma1.png").stat().st_size > 10_000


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


def test_resume_drops_a_partial_line_and_finishes(tmp_path):
    s = short(2.0)
    spec = SweepSpec.parse(["k1=1:5:5", "delta1=0.5,2"])
    ref = run_sweep(s, spec, out=tmp_path / "ref", workers=1, seeds=2, plots=False)
    text = ref.results.read_text()
    lines = text.splitlines(keepends=True)
    # as if killed: 6 complete rows, written out of order, and half of the next line
    kept = [lines[0], *lines[5:8], *lines[1:4], lines[9][:17]]
    out = tmp_path / "cut"
    out.mkdir()
    (out / "results.csv").write_text("".join(kept))
    (out / "meta.json").write_text((tmp_path / "ref" / "meta.json").read_text())
    r = run_sweep(s, spec, out=out, workers=1, seeds=2, resume=True, plots=False)
    assert (r.n_kept, r.n_evaluated) == (6, 8)
    assert (out / "results.csv").read_text() == text


def test_resume_refuses_rows_of_another_sweep(tmp_path):
    s = short(1.0)
    spec = SweepSpec.parse("k1=1,2,3")
    r = run_sweep(s, spec, out=tmp_path, workers=1, plots=False)
    text = r.results.read_text().replace("\n1,k1,2.0,", "\n1,k1,2.5,")
    r.results.write_text(text)
    with pytest.raises(SweepError, match="does not match run 1"):
        run_sweep(s, spec, out=tmp_path, workers=1, resume=True, plots=False)
    r.meta.unlink()
    with pytest.raises(SweepError, match="meta.json"):
        run_sweep(s, spec, out=tmp_path, workers=1, resume=True, plots=False)


CODE = "import sys; from dsclab.verify.cli.sweep import main; sys.exit(main(sys.argv[1:]))"


def _wait_for_rows(proc, results: Path, more_than: int, timeout: float = 60.0) -> None:
    t_end = time.monotonic() + timeout
    while proc.poll() is None and time.monotonic() < t_end:
        if results.exists() and len(read_results(results)) > more_than:
            return
        time.sleep(0.01)


def test_a_second_sweep_into_the_same_directory_is_refused(tmp_path):
    """While one process holds DIR/.lock, another sweep there stops with a one-line error."""
    holder = subprocess.Popen(
        [sys.executable, "-c", "import fcntl, os, sys, time; fd = os.open(sys.argv[1], "
         "os.O_RDWR | os.O_CREAT); fcntl.lockf(fd, fcntl.LOCK_EX); os.write(fd, b'4242'); "
         "print('locked', flush=True); time.sleep(60)", str(tmp_path / ".lock")],
        stdout=subprocess.PIPE, start_new_session=True)
    try:
        assert holder.stdout.readline().strip() == b"locked"
        with pytest.raises(SweepError, match=r"a sweep \(pid 4242\) is running there"):
            run_sweep(short(1.0), SweepSpec.parse("k1=1,2"), out=tmp_path, workers=1)
        assert not (tmp_path / "results.csv").exists()
    finally:
        holder.kill()
        holder.wait()
    r = run_sweep(short(1.0), SweepSpec.parse("k1=1,2"), out=tmp_path, workers=1, plots=False)
    assert r.n_evaluated == 2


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

def test_dask_cluster_gives_the_local_results(tmp_path):
    pytest.importorskip("dask", reason="dask is not installed (optional extra)")
    distributed = pytest.importorskip("distributed",
                                      reason="dask.distributed is not installed (optional extra)")
    s = short(2.0)
    spec = SweepSpec.parse(["k1=1:5:4", "la1=0.03,0.06"], mode="grid")
    local = run_sweep(s, spec, out=tmp_path / "local", workers=1, seeds=2, plots=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        r = run_sweep(s, spec, out=tmp_path / "dask", seeds=2, block=3, plots=False,
                      scheduler=cluster.scheduler_address)
        assert r.backend.startswith("dask tcp://127.0.0.1")
        with distributed.Client(cluster, set_as_default=False) as client:
            # each worker process built the compiled runner once and evaluated blocks with it
            built = client.run(lambda: len(__import__("dsclab.verify.studies.sweep",
                                                      fromlist=["_"])._EVALUATORS))
            assert len(built) == 2 and all(n == 1 for n in built.values()), built
    assert r.n_evaluated == 16
    assert (tmp_path / "dask" / "results.csv").read_text() == local.results.read_text()


def test_missing_dask_is_a_one_line_error(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)   # import fails
    with pytest.raises(DaskMissingError, match="dask"):
        run_sweep(short(1.0), SweepSpec.parse("k1=1,2"), out=tmp_path, workers=1,
                  scheduler="tcp://127.0.0.1:1")
    code = run_cli(["--duration", "1", "--vary", "k1=1,2", "--out", str(tmp_path / "b"),
                    "--scheduler", "tcp://127.0.0.1:1", "--progress", "off"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "dask" in err
