"""The report's section "What the paper did not print": the shipped fit of ``dsclab fit``.

The paper leaves constants open (δ1, δ2, the initial states x2f(0), x3f(0) of the
filters (16), (23), z(0), ia(0), â(0), and how it integrated).  ``dsclab fit``
infers them from the paper's own figures; the package ships the result
(``paper-fitted`` and its fit.json, :func:`~dsclab.verify.studies.fit.shipped.shipped_fit`).
This module turns that fit.json into the section's display objects: the inferred
values with their 95 % intervals (and which the figures cannot determine), the
ranked hypotheses, the per-panel ratios before and after, the job's own
comparison of the two runs (``fit/comparison.txt`` of ``dsclab paper``) and its
overlays, and the caveats.  Tables are :class:`~dsclab.verify.report.notebook.Text`
(escaped by the page), sentences :class:`~dsclab.verify.report.notebook.Note`
with every string of the fit.json through :func:`~dsclab.design.usertext.md_text`.

Examples
--------
>>> info = {'estimates': [{'name': 'delta1', 'label': 'δ1', 'unit': '', 'stated': 1.0,
...          'value': 1.5, 'half_width_95': 0.25, 'determined': True, 'at_bound': False,
...          'prior': None}, {'name': 'x3f0_1', 'label': 'x3f(0)[0]', 'unit': 'A',
...          'stated': 2.0, 'value': 0.4, 'half_width_95': None, 'determined': False,
...          'at_bound': False, 'prior': None}]}
>>> print(inferred_table(info).text)
constant   unit  stated  inferred  95 % interval
δ1                    1       1.5  1.25 … 1.75
x3f(0)[0]  A          2       0.4  undetermined
"""

from __future__ import annotations

import math
from typing import Any

from ...design.usertext import md_text
from .notebook import Note, Text

__all__ = ["inferred_table", "hypotheses_table", "panels_table", "caveats", "fit_section",
           "CAVEAT"]

#: Said with every interval of the fit: the reading errors of one curve are not independent.
CAVEAT = ("The 95 % intervals come from JᵀWJ with independent reading errors; the errors of "
          "neighbouring digitized points of one curve are correlated, so the intervals are "
          "optimistic (too narrow).")


def _g(v: Any, digits: int = 4) -> str:
    if v is None or isinstance(v, bool) or not isinstance(v, (int, float)) \
            or not math.isfinite(v):
        return "-"
    return f"{v:.{digits}g}"


def _table(header: list[str], rows: list[list[str]], *, right: int = 0) -> str:
    """Plain-text columns; the columns from index ``right`` on are right-aligned."""
    cols = list(zip(header, *rows)) if rows else [(h,) for h in header]
    widths = [max(len(str(c)) for c in col) for col in cols]

    def line(cells):
        out = [f"{c:>{w}}" if right and i >= right and i < len(cells) - 1 else f"{c:<{w}}"
               for i, (c, w) in enumerate(zip(cells, widths))]
        return "  ".join(out).rstrip()
    return "\n".join(line(r) for r in [header, *rows])


def inferred_table(info: dict) -> Text:
    """The inferred constants: stated value, inferred value, 95 % interval or "undetermined".

    A value on its search box says so (its interval is then not meaningful).
    """
    rows = []
    for e in info.get("estimates", []):
        hw, value = e.get("half_width_95"), e.get("value")
        if not e.get("determined", False) or _g(hw) == "-":
            interval = "undetermined"
        elif _g(value) == "-":
            interval = "-"
        else:
            interval = f"{_g(value - hw)} … {_g(value + hw)}"
        if e.get("at_bound"):
            interval += " (at its bound)"
        rows.append([str(e.get("label") or e.get("name")), str(e.get("unit") or ""),
                     _g(e.get("stated")), _g(e.get("value")), interval])
    return Text(_table(["constant", "unit", "stated", "inferred", "95 % interval"], rows,
                       right=2), title="what the paper did not print, inferred by dsclab fit "
                "(stated: the assumption of the stated run)")


def hypotheses_table(info: dict, *, top: int = 5) -> Text:
    """The ``top`` best discrete hypotheses (integrator, step, disturbance, hold), best first."""
    rows = []
    for i, h in enumerate(info.get("hypotheses", [])[:top], 1):
        hyp = h.get("hypothesis", {})
        rows.append([str(i), str(hyp.get("name")), str(hyp.get("integrator")),
                     _g(hyp.get("dt")), "on" if hyp.get("disturbance") else "off",
                     _g(h.get("mean_square_ratio")), str(h.get("note") or "")])
    n = len(info.get("hypotheses", []))
    return Text(_table(["#", "hypothesis", "integrator", "dt (s)", "disturbance",
                        "mean ratio²", "note"], rows),
                title=f"the best {min(top, n)} of {n} hypotheses, ranked by the mean over "
                      "panels of (rms / reading uncertainty)² after the fit")


def panels_table(info: dict) -> Text:
    """Per panel rms / reading uncertainty before (stated) and after (fitted), and the verdict."""
    rows = []
    for p in info.get("panels", []):
        verdict = "explained (≤ 3x)" if p.get("explained") else \
            f"not explained: {p.get('shape') or '?'}"
        rows.append([str(p.get("panel")), _g(p.get("before"), 3), _g(p.get("after"), 3),
                     verdict])
    return Text(_table(["panel", "stated", "fitted", "verdict"], rows, right=1),
                title="rms / reading uncertainty per panel, as dsclab fit computed it")


def caveats(info: dict) -> Note:
    """The caveats: optimistic intervals, convergence, and the fit's own closing note."""
    parts = [CAVEAT]
    if not info.get("converged", True):
        parts.append("The fit did not converge; what is shown is the best point it found ("
                     + md_text(str(info.get("message", ""))) + ").")
    if info.get("after_note"):
        parts.append(md_text(str(info["after_note"])))
    sc = info.get("step_check") or {}
    if sc.get("msr_half") is not None:
        parts.append(
            f"At half its step ({md_text(str(sc.get('integrator')))}, "
            f"{md_text(_g(sc.get('dt_half')))} s) the same constants give a mean square ratio "
            f"of {md_text(_g(sc['msr_half']))} instead of {md_text(_g(sc.get('msr')))}: "
            + ("**the fit rests on the integration error of its step** (a start transient "
               f"the step does not resolve: peak |u| {md_text(_g(sc.get('max_u_fitted')))} V, "
               f"{md_text(_g(sc.get('max_u_half')))} V at half the step, "
               f"{md_text(_g(sc.get('max_u_stated')))} V with the stated constants)."
               if sc.get("step_sensitive") else "the fit does not depend on its step."))
    return Note(" ".join(parts))


def _summary(info: dict) -> Note:
    msr = info.get("mean_square_ratio") or {}
    best = info.get("best_hypothesis") or {}
    labels = {e.get("name"): e.get("label") or e.get("name") for e in info.get("estimates", [])}
    und = [labels.get(u, u) for u in info.get("undetermined") or []]
    return Note(
        f"**Inferred, not stated.** `{md_text(str(info.get('fitted_scenario')))}` is the "
        f"scenario `{md_text(str(info.get('scenario')))}` with these constants fitted to the "
        f"paper's figures under the hypothesis **{md_text(str(best.get('name')))}** "
        f"({md_text(str(best.get('description', '')))}). The mean over panels of "
        f"(rms / reading uncertainty)² goes from {md_text(_g(msr.get('stated'), 3))} to "
        f"{md_text(_g(msr.get('fitted'), 3))} "
        f"(reduction {md_text(_g(msr.get('reduction'), 3))}×). "
        + ("The figures do not determine: " + ", ".join(md_text(str(u)) for u in und) + "."
           if und else "Every fitted constant is determined by the figures.")
        + " The stated-assumption run above stays the reproduction.")


def fit_section(outputs, *, figures: list | None = None, info: dict | None = None,
                compares: bool = True) -> list:
    """The display objects of the section, in order.

    Parameters
    ----------
    outputs
        The report's :class:`~dsclab.verify.report.study_figures.StudyOutputs`
        (``fit/comparison.txt`` and the overlays ``fit/fit_fig2.png``, ``fit_fig3.png``
        of ``dsclab paper``, when there).
    figures
        The overlays to show (the notebook passes ``outputs.figures("fit")``);
        default asked from ``outputs``.
    info
        The fit.json as a dict; default the shipped one.
    compares
        Whether the report's scenario tracks the paper's reference (otherwise a
        note says that the fit belongs to the paper's task, not to this scenario).
    """
    if info is None:
        from ..studies.fit import shipped
        try:
            info = shipped.shipped_fit()
        except OSError:
            return [Note("No shipped fit in this installation ("
                         + md_text(shipped.SHIPPED_JSON.name) + " is missing).")]
        except ValueError as exc:
            return [Note("The shipped " + md_text(shipped.SHIPPED_JSON.name)
                         + " does not parse: " + md_text(str(exc)) + ".")]
    objs: list = []
    if not compares:
        objs.append(Note("This scenario does not track the paper's reference from the "
                         "paper's initial state: the fit below belongs to the paper's task, "
                         "not to this scenario."))
    objs += [_summary(info), inferred_table(info), hypotheses_table(info), panels_table(info)]
    table = outputs.table("fit/comparison.txt")
    if table is not None:
        objs.append(Text(table.text, title="dsclab paper: the fitted run beside this run, "
                                           "re-simulated (fit/comparison.txt)"))
    objs += outputs.figures("fit") if figures is None else [f for f in figures if f]
    objs.append(caveats(info))
    return objs
