"""The building blocks of the report's cells: LaTeX names, MIME bundles, check cards, CheckLog."""

import base64

import pytest
import sympy as sp
from dsclab.symbolic import symbols as sy
from dsclab.symbolic.checking import REGISTRY, run_check
from dsclab.symbolic.kinematics import eq6_kinematics
from dsclab.verify.report import notebook as nbk
from dsclab.verify.studies.checks import registry


@pytest.mark.parametrize("name, tex", [
    ("x2f1", "x_{2f1}"), ("x3f2", "x_{3f2}"), ("x2fdot1", r"\dot{x}_{2f1}"),
    ("ahat4dot", r"\dot{\hat{a}}_{4}"), ("S21_dot", r"\dot{S}_{21}"),
    ("xbar21_dot", r"\dot{\bar{x}}_{21}"), ("x2fdot2_dot", r"\ddot{x}_{2f2}"),
    ("ahat_max3", r"\hat{a}_{\max,3}"),
])
def test_latex_names_follow_the_paper(name, tex):
    assert nbk.latex_name(name) == tex
    assert nbk.latex(sp.Symbol(name)) == tex


def test_plain_names_are_left_to_sympy():
    assert nbk.latex_name("x21") is None
    assert nbk.latex(sy.ahat1 + sy.x21) == sp.latex(sy.ahat1 + sy.x21)


def test_equation_bundle_is_latex_and_text():
    data, meta = nbk.Equation(r"\dot{x}_1", eq6_kinematics())._repr_mimebundle_()
    assert data["text/latex"].startswith(r"$$\dot{x}_1 = \left[\begin{matrix}")
    assert data["text/latex"].endswith("$$")
    assert "cos(x13)" in data["text/plain"] and meta == {}


def test_display_prints_plain_text_outside_a_kernel(capsys):
    nbk.show("y", sp.Integer(3), relation=r"\le")
    nbk.display(nbk.Note("a *note*"), nbk.Text("body", title="head"))
    assert capsys.readouterr().out.splitlines() == [r"y \le 3", "a *note*", "head", "body"]


def test_picture_is_a_png_with_alt_text():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=(2, 1))
    FigureCanvasAgg(fig)
    fig.subplots().plot([0, 1], [1, 0])
    data, meta = nbk.Picture(fig, alt="a line", dpi=50)._repr_mimebundle_()
    png = base64.b64decode(data["image/png"])
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 200
    assert meta["image/png"]["alt"] == "a line"


def test_check_card_carries_the_record_and_shows_the_evidence():
    rec = nbk.check_record(run_check(REGISTRY["eq11"]))
    data, _ = nbk.CheckCard(rec)._repr_mimebundle_()
    assert data[nbk.CHECK_MIME]["verdict"] == "holds"
    assert 'data-verdict="holds"' in data["text/html"]
    assert rec["evidence"] in data["text/plain"]


def test_a_mutated_expression_changes_the_card():
    """A perturbed (6) is refuted by check_eq6; the card says so, with the counterexample."""
    spec = registry()["eq6"]
    printed = sp.Matrix(eq6_kinematics())
    printed[2] = printed[2] * 2
    rec = nbk.check_record(run_check(spec, printed=printed))
    assert rec["verdict"] == "refuted"
    card = nbk.check_card_html(rec)
    assert 'data-verdict="refuted"' in card
    assert "counterexample" in card and "verdict: expected holds, got refuted" in card
    text = nbk.CheckCard(rec)._repr_mimebundle_()[0]["text/plain"]
    assert "refuted" in text and "differs from symbolic/expected.toml" in text


def test_check_table_lists_records_with_verdict_colours():
    recs = [{"id": "eq6", "verdict": "holds", "claim": "c6"},
            {"id": "remark4", "verdict": "refuted", "claim": "c4", "evidence": "boom"}]
    table = nbk.check_table_html(recs)
    assert table.count("<tr class=") == 2
    assert 'href="#check-remark4"' in table and "boom" in table
    assert nbk.VERDICT_STYLE["refuted"][1] in table
    data, _ = nbk.CheckTable(recs)._repr_mimebundle_()
    assert data[nbk.TABLE_MIME] == {"ids": ["eq6", "remark4"]}


def test_check_record_is_json_safe():
    rec = nbk.check_record({"id": "x", "verdict": "holds", "counterexample": {"a": float("inf")}})
    assert rec["counterexample"] == {"a": "inf"}


def test_check_log_runs_named_checks_in_order_and_knows_the_rest(capsys):
    log = nbk.CheckLog()
    log.run("eq8", "eq6")
    assert list(log.records) == ["eq8", "eq6"]
    assert all(r["verdict"] == "holds" for r in log.records.values())
    rest = log.remaining()
    assert "eq6" not in rest and "eq8" not in rest and "eq36" in rest
    assert len(rest) == len(registry()) - 2
    log.table()
    out = capsys.readouterr().out
    assert "2 checks: 2 holds" in out


def test_feature_detects_modules():
    assert nbk.feature("dsclab.verify.report.figures")
    assert not nbk.feature("dsclab.verify.sensitivity_that_does_not_exist")
