"""The HTML renderer: MathML, anchors, check cards from the JSON records, no external resource."""

import copy
import re

import pytest
from dsclab.verify.report.build import notebook_for
from dsclab.verify.report.html_page import (
    ReportRenderError,
    external_references,
    latex_to_mathml,
    markdown_to_html,
    render_html,
)
from dsclab.verify.report.notebook import CHECK_MIME, TABLE_MIME


def external_refs(page: str) -> list:
    return external_references(page)


def _card(cid, verdict, **extra):
    rec = {"id": cid, "verdict": verdict, "expected": verdict, "claim": f"claim {cid}",
           "method": "m", "evidence": f"evidence {cid}", **extra}
    return {"output_type": "display_data", "metadata": {},
            "data": {CHECK_MIME: rec, "text/html": "<b>ignored</b>", "text/plain": cid}}


def _notebook():
    table = {"output_type": "display_data", "metadata": {},
             "data": {TABLE_MIME: {"ids": ["eq6", "remark4"]}, "text/plain": "table"}}
    png = ("iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR42mP8z8BQDwAEhQGAhKmMIQ"
           "AAAABJRU5ErkJggg==")
    return {"metadata": {"dsclab": {"scenario": "paper", "dsclab": "0.1.0"}}, "cells": [
        {"cell_type": "markdown", "source": "# The title\n\nIntro with $a_1$."},
        {"cell_type": "markdown", "source": "## Step 1, (6)\n\n$$\\dot{x}_1 = J x_2 \\tag{6}$$"},
        {"cell_type": "code", "source": "show(...)", "metadata": {}, "outputs": [
            {"output_type": "display_data", "metadata": {},
             "data": {"text/latex": "$$\\hat{a}_1 = \\frac{1}{r}$$", "text/plain": "a"}},
            _card("eq6", "holds"),
            _card("remark4", "refuted", counterexample={"k1": 3.0})]},
        {"cell_type": "code", "source": "fig", "metadata": {}, "outputs": [
            {"output_type": "display_data", "metadata": {"image/png": {"alt": "one pixel"}},
             "data": {"image/png": png, "text/plain": "fig"}},
            {"output_type": "stream", "name": "stdout", "text": "x < y & z\n"}]},
        {"cell_type": "code", "source": "checks.table()", "metadata": {}, "outputs": [table]},
    ]}


def test_latex_to_mathml_converts_and_strips_the_namespace():
    out = latex_to_mathml(r"\dot{\hat{a}}_1 = \frac{\gamma_1}{2}", display=True)
    assert out.startswith('<math display="block">') and "xmlns" not in out
    assert "\\" not in out


def test_latex_to_mathml_spaces_function_names():
    assert '<mi>cos</mi><mspace width="0.17em">' in latex_to_mathml(r"\cos x")


def test_latex_to_mathml_aligns_aligned_as_an_array():
    out = latex_to_mathml(r"\begin{aligned} a &= b \\ c &= d \end{aligned}", display=True)
    assert "<mtable" in out and "<mi>&amp;</mi>" not in out and "<mi>&</mi>" not in out


@pytest.mark.parametrize("tex", [r"\nosuchmacro{x}", r"\frac{1}{"])
def test_latex_that_does_not_convert_is_an_error(tex):
    with pytest.raises(ReportRenderError):
        latex_to_mathml(tex)


def test_markdown_headings_and_numbered_equations_get_anchors():
    out = markdown_to_html("### (21) The virtual control $\\bar{x}_3$\n\n"
                           "$$\\bar{x}_3 = -k_4 S_2 \\tag{21}$$\n\ntext $x$ and *emph*")
    assert 'id="sec-21-the-virtual-control"' in out
    assert 'id="eq21"' in out and '<span class="eqno">(21)</span>' in out
    assert "<em>emph</em>" in out and out.count("<math") == 3


def test_render_builds_cards_from_the_json_records_not_the_html():
    page = render_html(_notebook())
    assert "<b>ignored</b>" not in page
    assert page.count('id="check-eq6"') == 1 and page.count('id="check-remark4"') == 1
    assert 'data-verdict="refuted"' in page and "k1 = 3" in page


def test_render_has_toc_equation_index_summary_and_table():
    page = render_html(_notebook())
    nav = re.search(r'<nav id="toc".*?</nav>', page, re.S).group(0)
    assert 'href="#eq6"' in nav and 'href="#sec-step-1-6"' in nav
    assert "<title>The title</title>" in page
    assert "scenario: paper" in page
    summary = re.search(r'<div class="summary">.*?</table>', page, re.S).group(0)
    assert "remark4" in summary and "check-eq6" not in summary   # only findings other than holds
    table = re.search(r'<div id="all-checks-table">.*?</table>', page, re.S).group(0)
    assert table.count("<tr class=") == 2


def test_render_embeds_images_and_escapes_text():
    page = render_html(_notebook())
    assert 'src="data:image/png;base64,iVBOR' in page and 'alt="one pixel"' in page
    assert "x &lt; y &amp; z" in page


def test_changing_a_verdict_changes_what_the_report_shows():
    nb = _notebook()
    before = render_html(nb)
    mutated = copy.deepcopy(nb)
    rec = mutated["cells"][2]["outputs"][1]["data"][CHECK_MIME]
    rec["verdict"] = "refuted"                       # eq6 was 'holds', expected 'holds'
    after = render_html(mutated)
    assert after != before
    card = re.search(r'<div class="check" id="check-eq6".*?</dl></div>', after, re.S).group(0)
    assert 'data-verdict="refuted"' in card and "verdict: expected holds, got refuted" in card
    assert "differ from their records" in after and "differ from their records" not in before
    chips = re.search(r'<div class="chips">.*?</div>', after, re.S).group(0)
    assert '<span class="count">2</span>' in chips      # two refuted now


def test_no_external_resources_in_a_rendered_page():
    page = render_html(_notebook())
    assert external_refs(page) == []
    assert external_refs('<img src="https://x/y.png"><link href="//cdn/x.css">') == [
        ("img", "src", "https://x/y.png"), ("link", "href", "//cdn/x.css")]
    assert external_refs('<p style="background:url(http://x/i.png)">') == [
        ("style", "url", "http://x/i.png")]


def test_every_statement_of_the_notebook_source_renders_with_its_number():
    """The committed source, not executed: all 39 equation numbers, all LaTeX converts."""
    page = render_html(notebook_for("paper"))
    tags = re.findall(r'<div class="eq numbered" id="eq(\d+)"', page)
    assert sorted(map(int, tags)) == list(range(1, 40))
    assert external_refs(page) == []
    prose = re.sub(r"<pre.*?</pre>", "", page, flags=re.S)     # code may hold LaTeX strings
    assert not re.search(r">[^<]*\\(frac|begin|tag|dot|hat|bar|left)\b", prose)
