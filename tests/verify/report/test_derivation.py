"""The report notebook's Section IV for scenarios of any length, noise off, and another robot.

The Section IV cells of ``verify/report/derivation.py`` are run in this process (from the
simulation cell to the DSC-vs-backstepping table), which costs a few seconds per scenario;
one full ``build_report`` of a short scenario is behind the ``slow`` marker.
"""

from pathlib import Path

import jupytext
import nbformat
import pytest
from dsclab.design.scenario import Scenario
from dsclab.verify.report.build import SOURCE, build_report
from dsclab.verify.report.study_figures import StudyOutputs

REPO = Path(__file__).resolve().parents[3]
MY_ROBOT = REPO / "examples" / "my_robot.toml"


def _section_iv(scenario: Scenario, capsys) -> str:
    """Run the cells from the Fig. 2 simulation to the tracking table; their printed text."""
    import matplotlib
    matplotlib.use("Agg")
    code = [c.source for c in jupytext.reads(SOURCE.read_text(encoding="utf-8"),
                                             fmt="py:percent").cells if c.cell_type == "code"]
    first = next(i for i, c in enumerate(code) if "from dsclab.verify import" in c)
    last = next(i for i, c in enumerate(code) if "DSC vs backstepping" in c or
                "tracking_table(" in c)
    setup = next(c for c in code if "scenario = Scenario.load(SCENARIO)" in c)
    ns: dict = {}
    exec(setup.split("scenario = Scenario.load(SCENARIO)")[0], ns)   # the imports
    ns["scenario"] = scenario
    ns["outputs"] = StudyOutputs(None, scenario=scenario.name)   # no dsclab paper outputs
    ns["TRACES"] = None   # the notebook's parameter: no runs handed over, simulate them
    capsys.readouterr()
    for cell in code[first:last + 1]:
        exec(cell, ns)
    return capsys.readouterr().out


@pytest.mark.parametrize("duration, table", [
    (0.5, False), (5.0, False), (20.0, False), (20.001, True)])
def test_section_iv_says_what_it_needs_for_short_runs(duration, table, capsys):
    out = _section_iv(Scenario.paper().with_simulation(duration=duration), capsys)
    assert "[figure: Fig. 2" in out and "[figure: Fig. 3" in out
    assert "simulation − paper, per panel" in out
    need = (f"The table of tracking errors after t = 20 s needs a run longer than 20 s; "
            f"the scenario runs {duration:g} s.")
    assert (need in out) is not table
    assert ("tracking errors after t = 20 s\n  controller" in out) is table
    assert f"The scenario runs {duration:g} s; the paper's figures show 60 s" in out


def test_section_iv_with_noise_off(capsys):
    out = _section_iv(Scenario.load("paper-noise-free").with_simulation(duration=5.0), capsys)
    assert "needs a run longer than 20 s; the scenario runs 5 s." in out
    assert "not the paper's robot" not in out


@pytest.mark.slow  # 15-30 s: two 30 s runs and their figures
def test_section_iv_for_another_robot(capsys):
    out = _section_iv(Scenario.load(MY_ROBOT), capsys)
    assert "This scenario is not the paper's robot" in out
    assert "tracking errors after t = 20 s\n  controller" in out
    assert "stopped" not in out.split("tracking errors after t = 20 s")[1].splitlines()[2]


@pytest.mark.slow  # ~35 s: the backstepping loop's cvodes Jacobian is built symbolically
def test_a_stopped_run_is_named_in_the_table(capsys):
    """A run that fails before 20 s (here: cvodes at impossible tolerances) is a row, not a crash."""
    s = Scenario.paper().with_simulation(duration=20.5, integrator="cvodes", rtol=1e-20,
                                         atol=1e-30)
    out = _section_iv(s, capsys)
    assert "The DSC run stopped: integrator cvodes failed at t = 0 s" in out
    assert "DSC           stopped at 0 s, before t = 20 s" in out


@pytest.mark.slow
def test_report_of_a_short_scenario_builds(tmp_path):
    """The whole report for a 5 s run: every cell runs, the table says what it needs."""
    result = build_report(Scenario.paper().with_simulation(duration=5.0), tmp_path / "r")
    nb = nbformat.read(result.files["ipynb"], as_version=4)
    notes = [o.data["text/markdown"] for c in nb.cells if c.cell_type == "code"
             for o in c.outputs if "text/markdown" in o.get("data", {})]
    assert any("needs a run longer than 20 s; the scenario runs 5 s." in n for n in notes)
    assert "derivation.html" in {p.name for p in result.files.values()}


@pytest.mark.parametrize("scenario, says", [
    (Scenario.paper(), "Inferred, not stated"),
    (Scenario.load(MY_ROBOT), "does not track the paper's reference")])
def test_the_section_what_the_paper_did_not_print_runs(scenario, says, capsys, monkeypatch):
    """The cell of the section, on a fit.json of the shipped form (no dsclab paper outputs)."""
    from dsclab.verify.studies.fit import shipped
    monkeypatch.setattr(shipped, "shipped_fit", lambda: {
        "scenario": "paper", "fitted_scenario": "paper-fitted", "converged": True,
        "best_hypothesis": {"name": "h0", "description": "d"}, "undetermined": ["delta2"],
        "mean_square_ratio": {"stated": 9.0, "fitted": 1.0, "reduction": 9.0},
        "estimates": [], "hypotheses": [], "panels": [], "after_note": ""})
    code = [c.source for c in jupytext.reads(SOURCE.read_text(encoding="utf-8"),
                                             fmt="py:percent").cells if c.cell_type == "code"]
    cell = next(c for c in code if "fit_section(" in c)
    setup = next(c for c in code if "scenario = Scenario.load(SCENARIO)" in c)
    ns: dict = {}
    exec(setup.split("scenario = Scenario.load(SCENARIO)")[0], ns)
    ns.update(scenario=scenario, outputs=StudyOutputs(None, scenario=scenario.name))
    capsys.readouterr()
    exec(cell, ns)
    out = capsys.readouterr().out
    assert says in out and "do not determine: delta2" in out and "optimistic" in out
