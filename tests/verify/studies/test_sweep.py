"""``dsclab sweep`` (the library): specs, rows equal to single runs, streaming, resume, Dask.

The command line (exit statuses, Ctrl-C and kill-and-resume) is tested in
tests/verify/cli/test_sweep.py.
"""

import subprocess
import sys

import numpy as np
import pytest
from dsclab.design.errors import ScenarioError
from dsclab.design.scenario import Scenario
from dsclab.verify.sim.batch import BatchRunner
from dsclab.verify.sim.metrics import METRICS, MetricOptions, trace_metrics
from dsclab.verify.sim.simulation import simulate
from dsclab.verify.studies import sweep as sw
from dsclab.verify.studies.sweep import (
    SweepError,
    SweepSpec,
    parse_axis,
    read_results,
    run_sweep,
    sweep_runs,
)
from dsclab.verify.studies.sweep import execute as sweep_execute


def short(duration=3.0, noise=True) -> Scenario:
    return Scenario.load("paper").with_noise(noise).with_simulation(duration=duration)


def same(a, b) -> bool:
    """Equal floats, NaN equal to NaN."""
    return a == b or (a != a and b != b)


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
    monkeypatch.setattr(sweep_execute, "_start_method", lambda: "spawn")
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
# files: resuming, refusing the rows of another sweep, one sweep per directory
# --------------------------------------------------------------------------------------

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
            built = client.run(lambda: len(__import__("dsclab.verify.studies.sweep.execute",
                                                      fromlist=["_"])._EVALUATORS))
            assert len(built) == 2 and all(n == 1 for n in built.values()), built
    assert r.n_evaluated == 16
    assert (tmp_path / "dask" / "results.csv").read_text() == local.results.read_text()


# --------------------------------------------------------------------------------------
# refused before any work: empty metric windows, malformed scheduler addresses, budgets
# --------------------------------------------------------------------------------------

@pytest.mark.parametrize("t0", [1.0, 1.5, 0.9995])
def test_empty_metric_window_is_refused(tmp_path, t0):
    from dsclab.verify.sim.metrics import MetricOptions
    s = Scenario.load("paper-noise-free").with_simulation(duration=1.0)
    with pytest.raises(ScenarioError, match="^--t0: expected less than the duration 1 s"):
        run_sweep(s, SweepSpec.parse("k1=1,2"), out=tmp_path / "o", workers=1,
                  metric_options=MetricOptions(t0=t0))
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("address", ["garbage:::", "tcp://", ":8786", "tcp://h:0",
                                     "tcp://h:65536", "ftp://h:1", "h:port", "[::1", 42])
def test_malformed_scheduler_is_refused_before_connecting(tmp_path, monkeypatch, address):
    monkeypatch.setitem(sys.modules, "distributed", None)   # a connection attempt would fail
    with pytest.raises(SweepError, match="^--scheduler: expected an address"):
        run_sweep(Scenario.load("paper-noise-free").with_simulation(duration=1.0),
                  SweepSpec.parse("k1=1,2"), out=tmp_path / "o", workers=1, scheduler=address)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("address", ["tcp://10.0.0.5:8786", "10.0.0.5:8786", "localhost",
                                     "tls://sched.example.org:8786", "tcp://[::1]:8786"])
def test_well_formed_scheduler_addresses_pass(address):
    from dsclab.verify.studies.sweep.execute import check_scheduler_address
    assert check_scheduler_address(address) == address


def test_runs_over_budget_are_refused_before_listing(tmp_path, monkeypatch):
    from dsclab.design.errors import BudgetError
    from dsclab.verify.sim.budget import limits
    from dsclab.verify.studies.sweep import execute

    def refuse(*a, **k):
        raise AssertionError("runs listed before the budget check")
    monkeypatch.setattr(execute, "sweep_runs", refuse)
    s = Scenario.load("paper").with_simulation(duration=1.0)
    with limits(max_runs=5), pytest.raises(BudgetError, match="got 6 runs .3 points x 2 seeds"):
        run_sweep(s, SweepSpec.parse("k1=1,2,3"), out=tmp_path / "o", workers=1, seeds=2)


# --------------------------------------------------------------------------------------
# actuator limits: the saturated fraction is a column only when a limit is set
# --------------------------------------------------------------------------------------

def test_sweep_with_voltage_limits_reports_the_saturated_fraction(tmp_path):
    from dsclab.design.limits import ActuatorLimits
    s = short(2.0).replace(actuator=ActuatorLimits(u_max=(12.0, 12.0)))
    opts = MetricOptions(t0=1.0, max_abs=s.simulation.max_abs)
    spec = SweepSpec.parse("k4=1,3")        # k4 sets how long the start saturates
    r = run_sweep(s, spec, out=tmp_path / "lim", workers=1, metric_options=opts, plots=False)
    header = r.results.read_text().splitlines()[0].split(",")
    assert header[-1] == "sat_u" and "sat_ia" not in header
    rows = r.rows()
    for run, row in zip(sweep_runs(s, spec), rows):
        m = trace_metrics(simulate(run.scenario(s)), opts)
        assert same(m["sat_u"], row["sat_u"]) and same(m["rms_S11"], row["rms_S11"])
    assert rows[0]["sat_u"] != rows[1]["sat_u"] and all(row["sat_u"] > 0 for row in rows)
    assert "sat_u (fraction of the run with either wheel at its voltage limit)" in r.report()
    # resuming reads the extra column back
    again = run_sweep(s, spec, out=tmp_path / "lim", workers=1, metric_options=opts,
                      resume=True, plots=False)
    assert again.n_kept == 2 and again.n_evaluated == 0
    plain = run_sweep(short(2.0), spec, out=tmp_path / "plain", workers=1,
                      metric_options=opts, plots=False)
    assert "sat_u" not in plain.results.read_text().splitlines()[0]
    assert "sat_u" not in plain.report()
