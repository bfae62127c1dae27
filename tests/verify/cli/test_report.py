"""``dsclab report``: a failing cell is one line (exit 1), the format option is validated."""

import argparse

import nbformat
import pytest
from dsclab.verify.cli.report import add_parser, run
from dsclab.verify.report import build as reporting
from dsclab.verify.report.build import ReportError, build_report


def test_a_failing_cell_is_reported_and_the_partial_notebook_kept(tmp_path, monkeypatch, capsys):
    src = ('# %% tags=["parameters"]\nSCENARIO = "paper"\n\n# %%\nprint("before")\n\n'
           '# %%\nraise ValueError("boom in the report")\n')
    monkeypatch.setattr(reporting, "report_source", lambda: src)
    parser = argparse.ArgumentParser()
    add_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["report", "--out", str(tmp_path), "--progress", "off"])
    assert run(args) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "boom in the report" in err
    nb = nbformat.read(tmp_path / "derivation.ipynb", as_version=4)
    assert nb.cells[2].outputs[0].text == "before\n"
    assert not (tmp_path / "derivation.html").exists()
    with pytest.raises(ReportError, match="boom"):
        build_report("paper", tmp_path / "again", formats="html")


def test_format_option_is_validated():
    parser = argparse.ArgumentParser()
    add_parser(parser.add_subparsers(dest="command"))
    assert parser.parse_args(["report", "--format", "ipynb"]).format == ("ipynb",)
    with pytest.raises(SystemExit):
        parser.parse_args(["report", "--format", "pdf"])
    with pytest.raises(ValueError):
        reporting.parse_formats("")
