"""The main job, ``dsclab paper``: the steps that compose the studies and the report."""

from pathlib import Path
from types import SimpleNamespace

from dsclab.design.params import Gains
from dsclab.design.scenario import Scenario
from dsclab.verify.paper import (
    PaperContext,
    _step_compare,
    _step_sensitivity,
    _step_simulate,
    paper_remark5_step,
    paper_report_step,
    paper_sweep_step,
)
from dsclab.verify.report import build as reporting
from dsclab.verify.studies.remark5 import FILES
from dsclab.verify.studies.sweep import read_results


def test_paper_sweep_step(tmp_path):
    scenario = Scenario.load("paper").with_noise(True).with_simulation(duration=2.0)
    ctx = SimpleNamespace(scenario=scenario, out=tmp_path, progress=False, files={}, lines=[])
    paper_sweep_step(ctx, points=2)
    assert ctx.files["sweep/results.csv"].exists() and ctx.files["sweep/meta.json"].exists()
    assert {k for k in ctx.files if k.startswith("sweep/plots/")} == {
        "sweep/plots/oat_overview.png", "sweep/plots/oat_panels.png"}
    rows = read_results(ctx.files["sweep/results.csv"])
    assert len(rows) == 34 and {r["varied"] for r in rows} == set(Gains.names())
    assert rows[0]["k1"] == 1.5 and rows[1]["k1"] == 6.0
    assert any("gain sweep" in ln and "34 runs" in ln for ln in ctx.lines)


def test_paper_remark5_step_appends_lines_and_files(tmp_path):
    s = Scenario.load("paper").with_simulation(duration=21.0)
    ctx = SimpleNamespace(scenario=s, out=tmp_path, progress=False, files={}, lines=[])
    paper_remark5_step(ctx, seeds=1, refine=False)   # the refined study: test_remark5.py
    assert set(FILES) <= set(ctx.files)
    assert any(ln.startswith("# Remark 5 checked by simulation") for ln in ctx.lines)
    assert not any("wrote" in ln for ln in ctx.lines)


def test_the_paper_step_builds_the_report_into_the_main_jobs_directory(tmp_path, monkeypatch):
    calls = []

    def fake_build(scenario, out, **kw):
        calls.append((scenario, Path(out), kw))
        files = {"ipynb": Path(out) / "derivation.ipynb", "html": Path(out) / "derivation.html"}
        return reporting.ReportResult(files, 1.0, 0.5, {"eq6": "holds"}, "paper")

    monkeypatch.setattr(reporting, "build_report", fake_build)
    ctx = SimpleNamespace(scenario=Scenario.load("paper"), out=tmp_path, progress=False,
                          files={}, lines=[])
    paper_report_step(ctx)
    assert calls[0][1] == tmp_path and calls[0][0].name == "paper"
    assert set(ctx.files) == {"derivation.ipynb", "derivation.html"}
    assert "derivation.html" in ctx.lines[-1]


def test_the_main_job_runs_a_scenario_shorter_than_the_settling_time(tmp_path):
    """0.05 s < 20 s: the summary says there is no rms window, the studies take the
    sweep's window (the second half of the run) instead of failing."""
    s = Scenario.load("paper").with_simulation(duration=0.05)
    ctx = PaperContext(scenario=s, out=tmp_path, progress=False)
    for step in (_step_simulate, _step_compare, _step_sensitivity):
        step(ctx)
    assert ctx.lines[0].startswith("noise     : no rms after 20 s (the run ends at 0.05 s)")
    assert (tmp_path / "comparison.txt").exists() and (tmp_path / "tornado.png").exists()
    assert any("sensitivit" in ln.lower() for ln in ctx.lines[4:])


def test_the_comparison_step_flags_panels_and_skips_other_manoeuvres(tmp_path):
    from dsclab.verify.studies.paper_data import compares_with_paper
    paper = Scenario.load("paper").with_simulation(duration=2.0)
    ctx = SimpleNamespace(scenario=paper, out=tmp_path, progress=False, files={}, lines=[],
                          runs={})
    _step_simulate(ctx)
    _step_compare(ctx)
    import json
    data = json.loads((tmp_path / "comparison.json").read_text(encoding="utf-8"))
    assert set(data["noise"]) == {"panels", "flagged", "summary"}
    assert data["noise"]["summary"] in (tmp_path / "comparison.txt").read_text(encoding="utf-8")
    assert all(p["flagged"] == (p["ratio"] is not None and p["ratio"] > 3.0)
               for p in data["noise"]["panels"].values())
    # another reference: the same step writes no distances to the paper's curves
    import dataclasses
    other = paper.replace(initial=dataclasses.replace(paper.initial, robot=(2.5, 1.5, 0.0)))
    assert not compares_with_paper(other)
    ctx.scenario = other
    _step_compare(ctx)
    text = (tmp_path / "comparison.txt").read_text(encoding="utf-8")
    assert "not compared" in text and "rms/unc." not in text


# --------------------------------------------------------------------------------------
# the steps in parallel processes
# --------------------------------------------------------------------------------------

import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import pytest  # noqa: E402

from dsclab.design.errors import ScenarioError  # noqa: E402
from dsclab.verify import paper as paper_mod  # noqa: E402
from dsclab.verify.paper_steps import report_traces  # noqa: E402


def _fake_steps(fail: str | None = None):
    """Quick stand-ins for the steps: each writes one file and one line; the first ones
    sleep longest, so they finish last."""
    steps = []
    for i, (name, _) in enumerate(paper_mod.PAPER_STEPS):
        def step(ctx, i=i, name=name):
            if name == fail:
                raise ScenarioError("simulation.dt", "a positive step", 0.0)
            if name == "simulate":
                ctx.runs["noise"] = "a run"
            if name in paper_mod.PAPER_DEPENDS and name != "derivation report (notebook + HTML)":
                assert ctx.runs == {"noise": "a run"}, "a dependent step lacks the runs"
            time.sleep(0.05 * (len(paper_mod.PAPER_STEPS) - i) / 4)
            path = ctx.out / f"step{i}.txt"
            path.write_text(name, encoding="utf-8")
            ctx.files[f"step{i}"] = path
            ctx.lines.append(f"line of step {i}")
        steps.append((name, step))
    return steps


needs_fork = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="the stand-in steps reach the workers by fork only")


@pytest.fixture
def _fork_workers(monkeypatch):
    """The stand-in steps are monkeypatched here, so workers must be forked from this process.

    ``_start_method`` falls back to spawn when another thread runs (an earlier test may have
    left one), and spawned workers would import the real steps: force fork for these tests.
    """
    monkeypatch.setattr(paper_mod, "_start_method", lambda: "fork")


@needs_fork
@pytest.mark.usefixtures("_fork_workers")
def test_parallel_steps_keep_the_order_of_the_steps(tmp_path, monkeypatch):
    monkeypatch.setattr(paper_mod, "PAPER_STEPS", _fake_steps())
    result = paper_mod.run_paper(Scenario.load("paper"), tmp_path, jobs=2)
    n = len(paper_mod.PAPER_STEPS)
    assert [ln for ln in result.lines if ln.startswith("line of")] == [
        f"line of step {i}" for i in range(n)]
    assert list(result.files)[:n] == [f"step{i}" for i in range(n)]
    meta = json.loads((tmp_path / "paper.json").read_text())
    assert meta["jobs"] == 2 and [s["name"] for s in meta["steps"]] == [
        name for name, _ in paper_mod.PAPER_STEPS]
    assert meta["steps_seconds"] == pytest.approx(sum(s["seconds"] for s in meta["steps"]),
                                                  rel=1e-12, abs=0.0)
    text = (tmp_path / "summary.txt").read_text()
    assert "sum of the steps" in text and "total (wall time)" in text


def test_one_job_runs_in_this_process_with_the_plain_table(tmp_path, monkeypatch):
    monkeypatch.setattr(paper_mod, "PAPER_STEPS", _fake_steps())
    result = paper_mod.run_paper(Scenario.load("paper"), tmp_path, jobs=1)
    assert "sum of the steps" not in result.report()
    assert json.loads((tmp_path / "paper.json").read_text())["jobs"] == 1


@needs_fork
@pytest.mark.usefixtures("_fork_workers")
def test_an_error_in_a_worker_is_raised_here_as_the_same_type(tmp_path, monkeypatch):
    monkeypatch.setattr(paper_mod, "PAPER_STEPS", _fake_steps(fail="measure Remark 3 (complexity)"))
    with pytest.raises(ScenarioError) as info:
        paper_mod.run_paper(Scenario.load("paper"), tmp_path, jobs=2)
    assert info.value.field == "simulation.dt"
    assert any("worker process" in note for note in info.value.__notes__)


@pytest.mark.parametrize("jobs", [0, -1, 1.5, True])
def test_jobs_must_be_a_whole_number(tmp_path, jobs):
    with pytest.raises(ValueError, match="jobs"):
        paper_mod.run_paper(Scenario.load("paper"), tmp_path, jobs=jobs)


def test_the_schedule_puts_each_step_after_what_it_needs():
    waves = paper_mod.schedule()
    at = {name: i for i, wave in enumerate(waves) for name in wave}
    for name, needs in paper_mod.PAPER_DEPENDS.items():
        assert all(at[n] < at[name] for n in needs)
    assert sorted(at) == sorted(n for n, _ in paper_mod.PAPER_STEPS)


@pytest.mark.parametrize("noise", [True, False])
def test_the_report_gets_exactly_the_runs_of_its_own_scenario(tmp_path, noise):
    s = Scenario.load("paper").with_noise(noise)
    ctx = PaperContext(scenario=s, out=tmp_path, progress=False)
    for key in ("noise", "noise-free", "backstepping"):
        ctx.runs[key] = None
        ctx.files[f"{key}/trace"] = tmp_path / key / "trace.npz"
    got = report_traces(ctx)
    if noise:   # the report's runs are the main job's noisy DSC and backstepping runs
        assert got == {"dsc": tmp_path / "noise" / "trace.npz",
                       "backstepping": tmp_path / "backstepping" / "trace.npz"}
    else:       # the main job's backstepping run has the disturbance on: not the report's
        assert got == {"dsc": tmp_path / "noise-free" / "trace.npz"}


def test_an_exception_travels_with_its_class_and_attributes():
    from dsclab.design.errors import OutputError
    exc = OutputError("some/dir", "is a file")
    back = paper_mod._unpack_error(paper_mod._pack_error(exc))
    assert type(back) is OutputError and str(back) == str(exc)
    assert vars(back).items() >= {k: v for k, v in vars(exc).items()
                                  if not k.startswith("__")}.items()


@needs_fork
@pytest.mark.usefixtures("_fork_workers")
def test_a_failing_step_stops_the_workers_still_running(tmp_path, monkeypatch):
    """The same path as a Ctrl-C (any exception in the main job): no worker is left behind."""
    from dsclab.design.compile import process_alive
    import os
    steps = dict(_fake_steps())
    long_name = "Remark 5 by simulation (one-gain sweeps)"

    def long_step(ctx):
        (tmp_path / "pid").write_text(str(os.getpid()))
        time.sleep(120)
    def failing_step(ctx):
        while not (tmp_path / "pid").exists() and time.monotonic() - t0 < 30:
            time.sleep(0.05)   # fail once the long step is surely running
        raise ScenarioError("simulation.dt", "a positive step", 0.0)
    steps[long_name] = long_step
    steps["measure Remark 3 (complexity)"] = failing_step
    t0 = time.monotonic()
    monkeypatch.setattr(paper_mod, "PAPER_STEPS", list(steps.items()))
    with pytest.raises(ScenarioError):
        paper_mod.run_paper(Scenario.load("paper"), tmp_path / "out", jobs=2)
    pid = int((tmp_path / "pid").read_text())
    while process_alive(pid) and time.monotonic() - t0 < 30:
        time.sleep(0.1)
    assert not process_alive(pid)


# --------------------------------------------------------------------------------------
# the fitted scenario beside the stated one (issue 15)
# --------------------------------------------------------------------------------------

from dsclab.verify.paper_steps import fit_comparison, paper_fit_step  # noqa: E402
from dsclab.verify.run import run_simulation  # noqa: E402
from dsclab.verify.studies.fit import shipped  # noqa: E402
from dsclab.verify.studies.paper_data import Comparison, PanelDiff, compare  # noqa: E402


def _fake_fit(undetermined):
    """A fit.json of the shipped form (only what the step reads, and its estimates)."""
    return {"scenario": "paper", "fitted_scenario": "paper-fitted",
            "best_hypothesis": {"name": "hyp-<b>x</b>", "integrator": "rk4", "dt": 0.001,
                                "disturbance": True, "hold": "step", "description": "a test"},
            "mean_square_ratio": {"stated": 100.0, "fitted": 2.0, "reduction": 50.0},
            "undetermined": list(undetermined), "hypotheses": [], "panels": [],
            "converged": not undetermined,
            "estimates": [{"name": "x3f0_2", "label": "x3f(0)[2]", "value": 0.0}]}


@pytest.mark.parametrize("undetermined", [[], ["delta2", "x3f0_2"]])
def test_the_fit_step_labels_the_fitted_run_and_agrees_with_its_data(tmp_path, monkeypatch,
                                                                     undetermined):
    monkeypatch.setattr(shipped, "shipped_fit", lambda: _fake_fit(undetermined))
    paper = Scenario.load("paper").with_simulation(duration=1.0)
    ctx = PaperContext(scenario=paper, out=tmp_path, progress=False)
    ctx.runs["noise"] = run_simulation(paper.with_noise(True), tmp_path / "noise", figures=False)
    paper_fit_step(ctx)
    fit = tmp_path / "fit"
    for name in ("comparison.txt", "comparison.json", "fit_fig2.png", "fit_fig3.png",
                 "inferred.json", "fitted/trace.npz"):
        assert (fit / name).is_file(), name
        assert f"fit/{name.replace('.npz', '')}" in ctx.files or f"fit/{name}" in ctx.files
    data = json.loads((fit / "comparison.json").read_text(encoding="utf-8"))
    inferred = json.loads((fit / "inferred.json").read_text(encoding="utf-8"))
    assert inferred == _fake_fit(undetermined)
    # the numbers are those of the two runs, compared afresh
    from dsclab.verify.sim.trace import Trace
    fitted = Trace.load(fit / "fitted" / "trace.npz")
    assert fitted.t[-1] == pytest.approx(1.0, rel=0, abs=1e-9)   # the job's horizon
    again = fit_comparison(compare(ctx.runs["noise"].trace), compare(fitted))
    for key in ("stated", "fitted", "compared"):
        assert data[key] == again[key], key
    assert data["reduction"] == pytest.approx(again["reduction"], rel=1e-12, abs=0)
    assert data["hypothesis"] == "hyp-<b>x</b>" and data["undetermined"] == undetermined
    text = "\n".join(ctx.lines)
    assert "paper-fitted (inferred by dsclab fit)" in text and "hyp-<b>x</b>" in text
    assert f"(reduction {data['reduction']:.3g}x)" in text
    assert (f"paper {data['stated']['within_3x']} of {data['compared']} panels, paper-fitted "
            f"{data['fitted']['within_3x']} of {data['compared']}") in text
    shown = ", ".join(u.replace("x3f0_2", "x3f(0)[2]") for u in undetermined) or "none"
    assert f"undetermined by the figures: {shown}\n" in text + "\n"
    assert ("did not converge" in text) is bool(undetermined)
    assert (fit / "comparison.txt").read_text(encoding="utf-8").strip() in text


def test_the_fit_step_is_skipped_for_another_manoeuvre(tmp_path, monkeypatch):
    import dataclasses
    monkeypatch.setattr(shipped, "shipped_fit", lambda: pytest.fail("the fit was read"))
    paper = Scenario.load("paper").with_simulation(duration=1.0)
    other = paper.replace(initial=dataclasses.replace(paper.initial, robot=(2.5, 1.5, 0.0)))
    ctx = PaperContext(scenario=other, out=tmp_path, progress=False)
    paper_fit_step(ctx)
    assert "skipped: the scenario does not track the paper's reference" in ctx.lines[-1]
    data = json.loads((tmp_path / "fit" / "comparison.json").read_text(encoding="utf-8"))
    assert set(data) == {"skipped"} and not (tmp_path / "fit" / "fit_fig2.png").exists()


def _cmp(*ratios):
    return Comparison(rows=[PanelDiff(f"p{i}", 5, r * 0.1, r, r * 0.1, 1.0, "t", 1.0, 0.1)
                            for i, r in enumerate(ratios)])


def test_fit_comparison_counts_panels_within_3x_and_skips_empty_panels():
    stated, fitted = _cmp(10.0, 3.5, 1.0), _cmp(2.0, 2.9, 1.0)
    d = fit_comparison(stated, fitted)
    assert (d["stated"]["within_3x"], d["fitted"]["within_3x"]) == (1, 3)
    assert d["fitted"]["mean_square_ratio"] == pytest.approx((4 + 2.9 ** 2 + 1) / 3,
                                                             rel=1e-12, abs=0)
    # one panel just over 3x in the fitted run: the count drops
    assert fit_comparison(stated, _cmp(2.0, 3.1, 1.0))["fitted"]["within_3x"] == 2
    # a panel with no compared point counts neither in the mean nor in the panels
    empty = Comparison(rows=[*_cmp(10.0).rows, PanelDiff("p1", 0, math.nan, math.nan,
                                                         math.nan, 0.0, "t", 1.0, 0.1)])
    d = fit_comparison(empty, empty)
    assert d["compared"] == 1 and d["stated"]["mean_square_ratio"] == pytest.approx(100.0)
    assert d["panels"]["p1"]["stated"] is None and d["reduction"] == pytest.approx(1.0)


def test_the_fit_step_without_a_shipped_fit_says_so(tmp_path, monkeypatch):
    def missing():
        raise FileNotFoundError("paper-fitted.fit.json")
    monkeypatch.setattr(shipped, "shipped_fit", missing)
    ctx = PaperContext(scenario=Scenario.load("paper"), out=tmp_path, progress=False)
    paper_fit_step(ctx)
    assert "skipped: no shipped fit in this installation" in ctx.lines[-1]
    assert "skipped" in json.loads((tmp_path / "fit" / "comparison.json").read_text())
