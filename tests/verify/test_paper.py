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
    from dsclab.verify.report.paper_data import compares_with_paper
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
