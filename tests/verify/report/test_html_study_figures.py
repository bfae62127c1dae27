"""The study figures of ``dsclab paper`` in the report: each one embedded once, in its section."""

import base64
import json
import re
import struct
import zlib

import jupytext
import pytest

from dsclab.design.usertext import md_text
from dsclab.verify.report.build import ReportResult, _embedded_files, report_source
from dsclab.verify.report.html_page import external_references, render_html
from dsclab.verify.report.study_figures import FILE_KEY, STUDY_FIGURES, StudyOutputs

#: Every figure name the main job writes today (sweep/plots, tune and fit hold two).
NAMES = ["fig2.png", "fig3.png", "complexity.png", "adaptation.png", "remark5.png",
         "filters.png", "sweep/plots/oat_overview.png", "sweep/plots/oat_panels.png",
         "tornado.png", "guarantee.png", "tune/convergence.png", "tune/before_after.png",
         "fit/fit_fig2.png", "fit/fit_fig3.png", "examples/figure8/fig2.png",
         "examples/figure8/drive.png", "examples/waypoints/fig2.png", "antiwindup/antiwindup.png",
         "sample-rate/sample_rate.png"]


def tiny_png(level: int) -> bytes:
    """A valid 1x1 grey PNG; ``level`` makes each file's bytes (and base64) distinct."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 1, 1, 8, 0, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(bytes([0, level]))) + chunk(b"IEND", b""))


def write_outputs(root, names=NAMES, *, scenario="paper"):
    """A fake ``dsclab paper`` output directory: tiny PNGs and the run's summary."""
    data = {}
    for i, name in enumerate(names):
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(tiny_png(10 + i))
        data[name] = base64.b64encode(path.read_bytes()).decode("ascii")
    (root / "noise").mkdir(exist_ok=True)
    (root / "noise" / "summary.json").write_text(json.dumps({"scenario": scenario}))
    return data


def _page(outputs_per_cell):
    """A notebook of one code cell per list of display objects, rendered."""
    cells = []
    for objs in outputs_per_cell:
        outs = []
        for obj in objs:
            data, meta = obj._repr_mimebundle_()
            outs.append({"output_type": "display_data", "data": data, "metadata": meta})
        cells.append({"cell_type": "code", "source": "", "metadata": {}, "outputs": outs})
    return {"metadata": {}, "cells": cells}


def _sections_in_order(outputs):
    """What the notebook asks for, section by section, then the leftovers."""
    cells = [[outputs.figure("fig2.png"), outputs.figure("fig3.png")]]
    cells += [outputs.figures(s) for s in ("theorem1", "remark3", "remark6", "remark5", "analysis",
                                           "sweep", "sensitivity", "tune", "fit", "realism")]
    cells.append(outputs.leftover())
    return [[o for o in objs if o is not None] for objs in cells]


def test_every_study_figure_is_embedded_exactly_once(tmp_path):
    data = write_outputs(tmp_path, NAMES + ["extra.png"])       # a figure of a later step too
    outputs = StudyOutputs(tmp_path, scenario="paper")
    assert outputs.usable and outputs.missing() == [] and outputs.missing_note() is None
    nb = _page(_sections_in_order(outputs))
    page = render_html(nb)
    for name, b64 in data.items():
        assert page.count(b64) == 1, name
    assert page.count("<img ") == len(data)
    assert set(_embedded_files(_nbnode(nb))) == set(data)
    assert external_references(page) == []
    # asked again: nothing is handed out twice
    assert outputs.figure("fig2.png") is None and outputs.figures("sweep") == []
    assert outputs.leftover() == []


def _nbnode(nb):
    import nbformat
    return nbformat.from_dict(nb)


def test_figures_carry_their_caption_and_section(tmp_path):
    write_outputs(tmp_path)
    outputs = StudyOutputs(tmp_path, scenario="paper")
    page = render_html(_page([outputs.figures("remark5"), outputs.figures("sweep")]))
    alts = re.findall(r'<img src="data:image/png;base64,[^"]+" alt="([^"]+)"', page)
    assert alts[0].startswith("Remark 5 by simulation")
    assert [a.rsplit("(", 1)[1] for a in alts[1:]] == ["oat_overview)", "oat_panels)"]
    assert all(f"<figcaption>{a}</figcaption>" in page for a in alts)


def test_without_main_job_outputs_a_one_line_note_names_the_missing_figures(tmp_path):
    outputs = StudyOutputs(tmp_path, scenario="paper")
    note = outputs.missing_note().markdown
    assert "\n" not in note and "`dsclab paper --out DIR`" in note
    listed = note.split(": ", 1)[1].split("; ")[0].split(", ")   # the names, as escaped
    for fig in STUDY_FIGURES:
        assert (md_text(fig.pattern) in listed) == (not fig.drawn_here and not fig.paper_task), \
            fig.pattern
    assert _sections_in_order(outputs) == [[]] * 12
    # one figure arrives: it leaves the note
    write_outputs(tmp_path, ["tornado.png"])
    again = StudyOutputs(tmp_path, scenario="paper")
    assert "tornado" not in again.missing_note().markdown and "remark5" in again.missing_note().markdown


def test_outputs_of_another_scenario_are_not_shown(tmp_path):
    write_outputs(tmp_path, scenario="x'><b>other")
    outputs = StudyOutputs(tmp_path, scenario="paper")
    assert not outputs.usable and outputs.figure("fig2.png") is None
    assert outputs.leftover() == [] and outputs.text("remark5.txt") is None
    note = outputs.missing_note()
    page = render_html(_page([[note]]))
    assert "<b>other" not in page and "other, not of this report" in page


def test_a_file_that_is_not_a_png_is_not_embedded(tmp_path):
    write_outputs(tmp_path, ["fig2.png"])
    (tmp_path / "tornado.png").write_text("<script>alert(1)</script>")
    outputs = StudyOutputs(tmp_path, scenario="paper")
    assert outputs.figure("tornado.png") is None and "tornado.png" in outputs.missing()
    assert [p.name for p in outputs.leftover()] == ["fig2.png"]


def test_a_hostile_file_name_is_escaped(tmp_path):
    write_outputs(tmp_path, ['x"><img src=x onerror=alert(1)>.png'])
    page = render_html(_page([StudyOutputs(tmp_path, scenario="paper").leftover()]))
    assert page.count("<img ") == 1 and "onerror=alert(1)>" not in page
    assert 'x&quot;&gt;&lt;img src=x onerror=alert(1)&gt;.png' in page


def test_the_notebook_asks_for_every_section():
    """derivation.py shows each section of STUDY_FIGURES, and hands out the rest at the end."""
    nb = jupytext.reads(report_source(), fmt="py:percent")
    code = "\n".join(c.source for c in nb.cells if c.cell_type == "code")
    for fig in STUDY_FIGURES:
        asked = (f'outputs.figures("{fig.section}")' in code
                 or f'outputs.figure("{fig.pattern}")' in code)
        assert asked, fig.pattern
    assert "outputs.leftover()" in code and "outputs.missing_note()" in code


@pytest.mark.parametrize("missing, line", [
    ((), None), (("tornado.png",), "study figures not included: tornado.png")])
def test_the_build_summary_names_what_is_not_included(missing, line):
    text = ReportResult({}, 1.0, 0.5, {}, "paper", figures=("fig2.png",), missing=missing).report()
    assert "1 study figures of dsclab paper embedded" in text
    assert (line in text) if line else "not included" not in text


def test_the_embedded_file_names_are_read_from_the_outputs(tmp_path):
    write_outputs(tmp_path, ["fig3.png"])
    nb = _nbnode(_page([StudyOutputs(tmp_path, scenario="paper").leftover()]))
    assert _embedded_files(nb) == ("fig3.png",)
    assert nb.cells[0].outputs[0].metadata["image/png"][FILE_KEY] == "fig3.png"
