"""The main job's steps beyond the paper, and the README blocks they feed."""

from __future__ import annotations

import dataclasses
import json
import warnings
from pathlib import Path
from types import SimpleNamespace

import pytest

from dsclab.design.errors import DsclabWarning, ScenarioError
from dsclab.design.limits import ActuatorLimits
from dsclab.design.scenario import Scenario
from dsclab.verify import readme_realism
from dsclab.verify.cli.args import scenario_from_args
from dsclab.verify.paper_realism import example_row_text, paper_examples_step
from dsclab.verify.paper_steps import PaperContext


def _short_example(tmp_path: Path, name: str = "figure8", duration: float = 1.0) -> Path:
    s = Scenario.load(name).with_simulation(duration=duration)
    return s.save(tmp_path / f"{name}.toml")


def test_the_examples_step_writes_what_the_readme_block_reads(tmp_path):
    ctx = PaperContext(scenario=Scenario.paper(), out=tmp_path / "paper", progress=False)
    paper_examples_step(ctx, names=(str(_short_example(tmp_path)),))
    data = json.loads((ctx.out / "examples" / "examples.json").read_text())
    (row,) = data["examples"]
    assert row["reference"] == "lemniscate" and row["diverged"] is None
    assert row["t_settle"] > 1.0 and row["rms_position"] is None   # no sample after 20 s
    assert "no sample after 20 s" in (ctx.out / "examples" / "examples.txt").read_text()
    block = readme_realism.examples_block(ctx.out)
    assert "| lemniscate | — |" in block
    assert any(p.name == "drive.png" and p.is_file() for p in ctx.files.values())


def test_a_diverged_example_is_reported_not_raised(tmp_path):
    s = Scenario.load("figure8").with_simulation(duration=0.5)
    s = s.with_simulation(dt=0.05)              # RK4 at 50 ms diverges with the paper's gains
    path = s.save(tmp_path / "bad.toml")
    ctx = PaperContext(scenario=Scenario.paper(), out=tmp_path / "paper", progress=False)
    paper_examples_step(ctx, names=(str(path),))
    (row,) = json.loads((ctx.out / "examples" / "examples.json").read_text())["examples"]
    assert row["diverged"]["time"] <= 0.5
    assert example_row_text(row).startswith(f"{'figure8':10s} lemniscate   diverged at t = ")


def test_copy_figures_copies_what_exists_and_skips_the_rest(tmp_path):
    paper = tmp_path / "paper"
    (paper / "examples" / "figure8").mkdir(parents=True)
    (paper / "examples" / "figure8" / "fig2.png").write_bytes(b"\x89PNG")
    written = readme_realism.copy_figures(paper, tmp_path / "README.md")
    assert written == ["docs/readme/figure8-fig2.png"]
    assert (tmp_path / "docs" / "readme" / "figure8-fig2.png").read_bytes() == b"\x89PNG"


@pytest.mark.parametrize("change, warned", [
    ({}, False),
    ({"actuator": ActuatorLimits(u_max=(12.0, 12.0))}, True),
])
def test_studies_that_leave_out_the_limits_say_so(tmp_path, change, warned):
    path = Scenario.paper().replace(**change).save(tmp_path / "s.toml")
    args = SimpleNamespace(scenario=str(path), allow=False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scenario_from_args(args, ignores="dsclab guarantee")
        scenario_from_args(args)                      # a command that models the limits
    found = [str(w.message) for w in caught if issubclass(w.category, DsclabWarning)]
    assert len(found) == (1 if warned else 0)
    if warned:
        assert found[0].startswith("dsclab guarantee studies the loop without") \
            and "[actuator] limits" in found[0]


def test_batchable_excludes_a_sampled_controller_and_the_local_gradient_limits():
    s = Scenario.paper()
    sampled = s.replace(controller=dataclasses.replace(
        s.controller, sampled=dataclasses.replace(s.controller.sampled, sample_time=0.002)))
    assert s.batchable and not sampled.batchable
    from dsclab.verify.studies.sensitivity import local_sensitivity
    with pytest.raises(ScenarioError, match="^actuator: .*unconstrained loop"):
        local_sensitivity(s.replace(actuator=ActuatorLimits(u_max=(12.0, 12.0))))
    assert "sampled-data" in " ".join(sampled.notes) and s.notes == ()


def test_freeze_with_backstepping_is_refused_in_one_line():
    s = Scenario.paper().replace(actuator=ActuatorLimits(u_max=(12.0, 12.0),
                                                         freeze_adaptation=True))
    with pytest.raises(ScenarioError, match="^actuator.freeze_adaptation: expected false with "
                                            "controller.kind"):
        s.with_controller(kind="backstepping")


def test_a_hostile_scenario_name_reaches_the_readme_escaped(tmp_path):
    (tmp_path / "examples").mkdir()
    row = {"scenario": "x | <script>alert(1)</script> `*y*`", "reference": "circle",
           "t_settle": 20.0, "rms_position": 0.01, "max_position": 0.02, "rms_S11": 0.01,
           "rms_S12": 0.01, "rms_Sbar13": 0.01, "max_abs_u": 1.0, "max_abs_u_late": 1.0,
           "diverged": None}
    (tmp_path / "examples" / "examples.json").write_text(json.dumps({"examples": [row]}))
    line = readme_realism.examples_block(tmp_path).splitlines()[4]
    assert "<script>" not in line and "\\<script\\>" in line
    assert line.count(" | ") == 8          # the name's "|" does not open a column
