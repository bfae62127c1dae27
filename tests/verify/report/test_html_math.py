"""Conditions and corrected forms of the checks as math: MathML in the page, $...$ in Markdown."""

import re

import pytest
import sympy as sp
from dsclab.symbolic.checking import CheckResult, Verdict
from dsclab.verify.report.cards import (
    CHECK_MIME,
    CheckCard,
    card_markdown,
    check_card_html,
    formula_parts,
    prose,
)
from dsclab.verify.report.html_page import latex_to_mathml, render_html
from dsclab.verify.report.notebook import check_record

S11, S12, k1, v_r = sp.symbols("S11 S12 k1 v_r", real=True)


def _page(records):
    outs = [{"output_type": "display_data", "metadata": {},
             "data": CheckCard(r)._repr_mimebundle_()[0]} for r in records]
    return render_html({"metadata": {}, "cells": [
        {"cell_type": "code", "source": "", "metadata": {}, "outputs": outs}]})


def _card(page, cid):
    return re.search(rf'<div class="check" id="check-{cid}".*?</dl></div>', page, re.S).group(0)


def _condition(card):
    return re.search(r"<dt>condition</dt><dd>(.*?)</dd>", card, re.S).group(1)


@pytest.fixture(scope="module")
def real_records():
    """The records of eq14-h2 and eq35 as the report's CheckLog makes them."""
    from dsclab.verify.studies.checks import run_checks
    return {r.id: check_record(r) for r in run_checks(only=["eq14-h2", "eq35"]).results}


def test_known_conditions_appear_as_mathml_not_sympy_syntax(real_records):
    page = _page(list(real_records.values()))
    for cid in ("eq14-h2", "eq35"):
        rec = real_records[cid]
        assert rec["condition_latex"] and "**" in rec["condition"]   # what used to be shown
        card = _card(page, cid)
        assert "<math" in _condition(card), cid
        assert "**" not in card, cid
    # eq14-h2: the formula starts the sentence; its prose follows it, once
    cond = _condition(_card(page, "eq14-h2"))
    assert cond.startswith('<span class="formula"><math')
    assert cond.count("along the trajectory") == 1 and "S11 &gt; -S12" not in cond
    # the table of findings at the top shows them as math too
    summary = re.search(r'<div class="summary">.*?</table>', page, re.S).group(0)
    assert summary.count("<math") >= 2 and "**" not in summary


def test_the_record_carries_the_latex_of_the_sympy_objects():
    r = CheckResult("c", "claim", "m", Verdict.HOLDS_IF, None, "e",
                    condition="S11 > -S12**2*k1*v_r along the path",
                    condition_expr=sp.Gt(S11, -S12**2 * k1 * v_r),
                    corrected="Ψ = {k1 |S11| < 1}", corrected_expr=sp.Lt(k1 * sp.Abs(S11), 1))
    rec = check_record(r)
    assert rec["condition_latex"] == sp.latex(sp.Gt(S11, -S12**2 * k1 * v_r))
    assert rec["corrected_latex"] == r"k_{1} \left|{S_{11}}\right| < 1"
    assert formula_parts(rec, "condition") == (rec["condition_latex"], "along the path", True)
    assert formula_parts(rec, "corrected")[1:] == ("Ψ = {k1 |S11| < 1}", False)
    # without the SymPy objects: no LaTeX, the text as before
    plain = check_record(CheckResult("c", "claim", "m", Verdict.HOLDS_IF, None, "e",
                                     condition="a**2 > 0"))
    assert "condition_latex" not in plain
    card = check_card_html(plain, math=latex_to_mathml)
    assert "<math" not in card and "a² &gt; 0" in card


def test_the_page_shows_what_the_latex_says():
    """A changed formula changes the MathML (the card is rebuilt from the record)."""
    rec = {"id": "c", "verdict": "holds if", "claim": "x", "condition": "x > 1 always",
           "condition_formula": "x > 1", "condition_latex": "x > 1"}
    before = _condition(_card(_page([rec]), "c"))
    after = _condition(_card(_page([dict(rec, condition_latex="x > 2")]), "c"))
    assert "<mn>1</mn>" in before and "<mn>2</mn>" in after and "<mn>1</mn>" not in after


def test_a_formula_that_does_not_convert_falls_back_to_its_text():
    rec = {"id": "c", "verdict": "holds if", "claim": "x", "condition": "x**2 > 1",
           "condition_latex": r"\nosuchmacro{x}"}
    cond = _condition(_card(_page([rec]), "c"))
    assert "<math" not in cond and "nosuchmacro" not in cond and "x² &gt; 1" in cond


def test_latex_cannot_carry_markup_into_the_page():
    rec = {"id": "c", "verdict": "holds if", "claim": "x", "condition": "<b>x</b>",
           "condition_latex": r"\href{https://h/}{x} > 0"}
    card = _card(_page([rec]), "c")
    assert "https://h/" not in card and "<b>" not in card


def test_the_notebook_markdown_has_dollar_math_and_escaped_prose():
    rec = {"id": "eq35", "verdict": "holds if", "claim": "V2 > 0",
           "condition": "m12**2 < 4*m11**2 (always *true*)",
           "condition_formula": "m12**2 < 4*m11**2",
           "condition_latex": r"m_{12}^{2} < 4 m_{11}^{2}"}
    md = card_markdown(rec)
    assert r"- condition: $m_{12}^{2} < 4 m_{11}^{2}$ \(always \*true\*\)" in md
    data, _ = CheckCard(rec)._repr_mimebundle_()
    assert data["text/markdown"] == md and data[CHECK_MIME] == rec
    assert "$m_{12}^{2} &lt; 4 m_{11}^{2}$" in data["text/html"]      # Jupyter typesets it


@pytest.mark.parametrize("text, shown", [
    ("S12**2*k1*v_r", "S12²·k1·v_r"), ("x**(-1) + y**-2", "x^(-1) + y⁻²"),
    ("k2*, k3* and a * b", "k2*, k3* and a * b"), ("1/(2*delta1**2)", "1/(2·delta1²)")])
def test_prose_shows_sympy_syntax_readably(text, shown):
    assert prose(text) == shown
