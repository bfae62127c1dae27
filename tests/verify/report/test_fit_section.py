"""The report's section "What the paper did not print": the shipped fit, escaped and complete."""

import jupytext
import pytest
from dsclab.verify.report import fit_section as fs
from dsclab.verify.report.build import SOURCE
from dsclab.verify.report.html_page import render_html
from dsclab.verify.report.notebook import Note, Text
from dsclab.verify.report.study_figures import StudyOutputs

from .test_html_study_figures import _page, write_outputs

HOSTILE = "<script>alert(1)</script> *em* $x$ [l](javascript:x)"


def _estimate(name, *, determined=True, half=0.5, at_bound=False):
    return {"name": name, "label": name, "unit": "A", "stated": 1.0, "value": 2.0,
            "half_width_95": half if determined else None, "determined": determined,
            "at_bound": at_bound, "prior": None}


def _info(*, undetermined=(), converged=True, text="rk4 at 1 ms"):
    est = [_estimate("delta1"), *(_estimate(u, determined=False) for u in undetermined)]
    hyps = [{"hypothesis": {"name": f"h{i}", "integrator": "rk4", "dt": 1e-3,
                            "disturbance": i % 2 == 0, "hold": "step", "description": text},
             "mean_square_ratio": 10.0 * (i + 1), "ratios": {}, "evaluations": 5,
             "converged": True, "fitted": {}, "note": ""} for i in range(7)]
    return {"scenario": "paper", "fitted_scenario": "paper-fitted", "converged": converged,
            "message": "budget reached", "best_hypothesis": hyps[0]["hypothesis"],
            "mean_square_ratio": {"stated": 500.0, "fitted": 5.0, "reduction": 100.0},
            "panels": [{"panel": "u1", "before": 2.0, "after": 0.5, "explained": True,
                        "shape": "", "description": ""},
                       {"panel": "a4hat", "before": 320.0, "after": 9.0, "explained": False,
                        "shape": "offset", "description": ""}],
            "hypotheses": hyps, "estimates": est, "undetermined": list(undetermined),
            "after_note": "the fit's own closing note"}


def _markdown(objs):
    return "\n".join(o.markdown for o in objs if isinstance(o, Note))


def _plain(objs):
    return "\n".join(o.text for o in objs if isinstance(o, Text))


def test_an_undetermined_constant_is_named_and_has_no_interval():
    objs = fs.fit_section(StudyOutputs(None, scenario="paper"), info=_info())
    assert "Every fitted constant is determined" in _markdown(objs)
    assert "1.5 … 2.5" in _plain(objs) and "undetermined" not in _plain(objs)
    objs = fs.fit_section(StudyOutputs(None, scenario="paper"), info=_info(undetermined=["x3f0"]))
    assert "do not determine: x3f0" in _markdown(objs)
    row = next(ln for ln in fs.inferred_table(_info(undetermined=["x3f0"])).text.splitlines()
               if ln.startswith("x3f0"))
    assert row.endswith("undetermined")


def test_a_value_on_its_bound_says_so():
    info = _info()
    assert "at its bound" not in fs.inferred_table(info).text
    info["estimates"][0]["at_bound"] = True
    assert "(at its bound)" in fs.inferred_table(info).text


def test_the_caveats_and_a_fit_that_did_not_converge():
    note = fs.caveats(_info()).markdown
    assert "optimistic" in note and "correlated" in note and "did not converge" not in note
    note = fs.caveats(_info(converged=False)).markdown
    assert "did not converge" in note and "budget reached" in note


def test_the_hypotheses_table_shows_the_best_few_ranked():
    t = fs.hypotheses_table(_info(), top=3)
    assert "the best 3 of 7 hypotheses" in t.title
    lines = t.text.splitlines()
    assert [ln.split()[1] for ln in lines[1:]] == ["h0", "h1", "h2"]


def test_the_panels_table_gives_the_verdict():
    text = fs.panels_table(_info()).text
    assert "explained (≤ 3x)" in text and "not explained: offset" in text


def test_the_job_outputs_are_shown_and_another_task_is_said(tmp_path):
    write_outputs(tmp_path, ["fit/fit_fig2.png", "fit/fit_fig3.png"])
    (tmp_path / "fit" / "comparison.txt").write_text("panel paper paper-fitted\nu1 2x 1x\n",
                                                     encoding="utf-8")
    outputs = StudyOutputs(tmp_path, scenario="paper")
    objs = fs.fit_section(outputs, figures=outputs.figures("fit"), info=_info())
    assert [o.name for o in objs if hasattr(o, "name")] == ["fit/fit_fig2.png",
                                                            "fit/fit_fig3.png"]
    assert "u1 2x 1x" in _plain(objs) and "does not track" not in _markdown(objs)
    objs = fs.fit_section(StudyOutputs(None, scenario="x"), info=_info(), compares=False)
    assert "does not track the paper's reference" in _markdown(objs)
    assert not any(hasattr(o, "name") for o in objs)


def test_text_of_the_fit_reaches_the_page_escaped():
    info = _info(text=HOSTILE)
    info["best_hypothesis"]["name"] = HOSTILE
    info["hypotheses"][0]["hypothesis"]["name"] = HOSTILE
    info["after_note"] = HOSTILE
    info["undetermined"] = [HOSTILE]
    info["estimates"].append(_estimate(HOSTILE, determined=False))
    page = render_html(_page([fs.fit_section(StudyOutputs(None, scenario="paper"), info=info)]))
    assert "<script>" not in page and 'href="javascript' not in page
    assert "<em>em</em>" not in page
    assert page.count("alert(1)") >= 5


def test_the_notebook_has_the_section_with_the_filters_tags():
    nb = jupytext.reads(SOURCE.read_text(encoding="utf-8"), fmt="py:percent")
    md = "\n".join(c.source for c in nb.cells if c.cell_type == "markdown")
    assert "### What the paper did not print" in md and "eq16" in md and "eq23" in md
    code = "\n".join(c.source for c in nb.cells if c.cell_type == "code")
    assert "fit_section(" in code


@pytest.mark.parametrize("bad", [None, float("nan"), "x", True])
def test_a_missing_number_is_a_dash(bad):
    info = _info()
    info["estimates"][0]["value"] = bad
    row = fs.inferred_table(info).text.splitlines()[1]
    assert " - " in row


@pytest.mark.parametrize("sensitive, phrase", [(True, "rests on the integration error"),
                                               (False, "does not depend on its step")])
def test_caveats_say_whether_the_fit_rests_on_its_step(sensitive, phrase):
    from dsclab.verify.report.fit_section import caveats
    info = {"converged": True, "step_check": {
        "integrator": "rk4", "dt": 5e-4, "dt_half": 2.5e-4, "msr": 92.5,
        "msr_half": 942.0 if sensitive else 93.0, "step_sensitive": sensitive,
        "max_u_stated": 26.3, "max_u_fitted": 658.0, "max_u_half": 372.0}}
    text = caveats(info).markdown
    assert phrase in text
    assert ("942" in text) == sensitive
