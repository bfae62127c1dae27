"""``dsclab simulate`` draws the paper's digitized curves only for a run that tracks the paper."""

import pytest
from dsclab.design.scenario import Scenario
from dsclab.design.schedule import Schedule
from dsclab.verify.cli import main
from dsclab.verify.report import figures
from dsclab.verify.studies.paper_data import paper_curves


@pytest.fixture
def overlays(monkeypatch):
    """The ``paper`` argument each figure gets (no PNG is drawn)."""
    seen = []
    for name in ("fig2", "fig3"):
        monkeypatch.setattr(figures, name,
                            lambda trace, _n=name, **kw: seen.append((_n, kw["paper"])))
    return seen


@pytest.mark.slow   # builds the controller of a new reference schedule
def test_circle_scenario_gets_no_paper_curves(tmp_path, overlays, capsys):
    circle = Scenario.paper().replace(name="paper", reference=Schedule.from_list(
        [{"t_start": 0, "t_end": 60, "v_offset": 0.5, "omega_offset": 0.1}]))
    path = circle.save(tmp_path / "circle.toml")
    code = main(["simulate", "--scenario", str(path), "--duration", "0.5", "--noise", "off",
                 "--out", str(tmp_path / "c"), "--progress", "off"])
    assert code == 0
    assert overlays == [("fig2", None), ("fig3", None)]


def test_paper_scenario_gets_the_paper_curves(tmp_path, overlays, capsys):
    code = main(["simulate", "--duration", "0.5", "--noise", "off", "--integrator", "rk4",
                 "--out", str(tmp_path / "p"), "--progress", "off"])
    assert code == 0
    assert overlays == [("fig2", paper_curves()), ("fig3", paper_curves())]
