"""The check results of the derivation report: cards, tables, and their formulas as math.

A check's record (:func:`~dsclab.verify.report.notebook.check_record`, the JSON of
:data:`CHECK_MIME`) carries its condition and corrected form twice: as text
(``condition``, ``corrected``: SymPy syntax and prose, as ``dsclab check`` prints
them) and, when the check built them as SymPy objects, as LaTeX
(``condition_latex``, ``corrected_latex``).  The cards and tables here show the
LaTeX as math and keep the prose: when the text starts with the formula
(``condition_formula``), only what follows it is kept; what is left in SymPy
syntax is shown with superscripts and ``·`` (:func:`prose`).  ``math`` turns the
LaTeX into HTML: MathML in the page (:func:`~dsclab.verify.report.html_page.latex_to_mathml`),
``$...$`` for Jupyter, which typesets it, by default.

Examples
--------
>>> rec = {'id': 'eq14-h2', 'verdict': 'holds if', 'claim': 'h2 is defined',
...        'condition': 'S11 > -S12**2*k1 along the trajectory',
...        'condition_formula': 'S11 > -S12**2*k1', 'condition_latex': r'S_{11} > - S_{12}^{2} k_{1}'}
>>> formula_parts(rec, 'condition')
('S_{11} > - S_{12}^{2} k_{1}', 'along the trajectory', True)
>>> print(card_markdown(rec).splitlines()[1])
- condition: $S_{11} > - S_{12}^{2} k_{1}$ along the trajectory
"""

from __future__ import annotations

import html
import re
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

from ...design.usertext import md_text

__all__ = ["CHECK_MIME", "TABLE_MIME", "VERDICT_STYLE", "VERDICT_ORDER", "verdict_badge",
           "record_differences", "check_card_html", "check_table_html", "card_markdown",
           "formula_parts", "prose", "CheckCard", "CheckTable", "TABLE_MATH_LIMIT"]

#: MIME type of one check's result (the dict of :meth:`CheckResult.to_dict`) in a cell output.
CHECK_MIME = "application/vnd.dsclab.check+json"
#: MIME type of the check table's marker (``{"ids": [...]}``) in a cell output.
TABLE_MIME = "application/vnd.dsclab.check-table+json"

#: Verdict → (text colour, background, one-line meaning), the colour code of every report.
VERDICT_STYLE: dict[str, tuple[str, str, str]] = {
    "holds": ("#116329", "#dafbe1", "proved symbolically"),
    "holds if": ("#7d4e00", "#fff1b8", "true only under the condition shown"),
    "numeric only": ("#0550ae", "#ddf4ff", "no proof; supported by seeded trials"),
    "misprint": ("#6e40c9", "#f3e8ff", "the printed statement differs from the derivation"),
    "refuted": ("#a40e26", "#ffe4e6", "false; a counterexample is given"),
    "error": ("#ffffff", "#82071e", "the check itself failed"),
}
#: Verdicts in the order the report lists them.
VERDICT_ORDER = tuple(VERDICT_STYLE)
#: Longest LaTeX (characters) a table cell shows as math; a longer formula is left to its card.
TABLE_MATH_LIMIT = 400

MathRenderer = Callable[[str], str]


def _dollar_math(tex: str) -> str:
    return html.escape(f"${tex}$")


# --------------------------------------------------------------------------------------
# formulas and prose
# --------------------------------------------------------------------------------------

_SUPERSCRIPT = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")
_POWER = re.compile(r"\*\*(-?\d+)")
_TIMES = re.compile(r"(?<=[\w)\]])\*(?=[\w(\[])")


def prose(text: str) -> str:
    """``text`` with what is left in SymPy syntax made readable: ``**n`` as a superscript,
    another ``**`` as ``^``, a ``*`` between two operands as ``·`` (a ``*`` elsewhere,
    as in ``k2*``, stays).

    Examples
    --------
    >>> prose('m12**2*(k_t1*n_1)**2 < 4*k_t1, x**(-1), k2*, a*b**c')
    'm12²·(k_t1·n_1)² < 4·k_t1, x^(-1), k2*, a·b^c'
    """
    text = _POWER.sub(lambda m: m.group(1).translate(_SUPERSCRIPT), text)
    return _TIMES.sub("·", text.replace("**", "^"))


def _normal(text: str) -> str:
    return text.replace(">=", "≥").replace("<=", "≤").replace("!=", "≠")


def formula_parts(record: Mapping[str, Any], key: str) -> tuple[str | None, str, bool]:
    """(LaTeX, prose, inline) of the record's ``key`` (``"condition"`` or ``"corrected"``).

    LaTeX is ``record[key + "_latex"]`` (None without one).  When the text starts
    with the formula (``record[key + "_formula"]``, up to ``>=``/``≥`` and the like),
    the prose is the rest of it and ``inline`` is True (the math reads as the
    start of the sentence); otherwise the prose is the whole text.  Prose is
    returned as written (see :func:`prose` for display).

    Examples
    --------
    >>> formula_parts({'corrected': 'Ψ = {k1 |S11| < 1}', 'corrected_formula': 'k1*Abs(S11) < 1',
    ...                'corrected_latex': r'k_{1} \\left|{S_{11}}\\right| < 1'}, 'corrected')
    ('k_{1} \\\\left|{S_{11}}\\\\right| < 1', 'Ψ = {k1 |S11| < 1}', False)
    >>> formula_parts({'condition': 'a > 0'}, 'condition')
    (None, 'a > 0', False)
    """
    text = str(record.get(key) or "")
    tex = record.get(f"{key}_latex") or None
    formula = _normal(str(record.get(f"{key}_formula") or ""))
    if tex and formula and _normal(text).startswith(formula):
        return tex, _normal(text)[len(formula):].strip(), True
    return tex, text, False


def _formula_html(record: Mapping[str, Any], key: str, math: MathRenderer, *,
                  limit: int | None = None, block: bool = True) -> str:
    """HTML of a record's condition or corrected form: the math, then the escaped prose.

    Without LaTeX, with LaTeX longer than ``limit``, or when ``math`` cannot
    convert it, the text (:func:`prose`) alone; ``limit`` also shortens the prose.
    """
    tex, rest, inline = formula_parts(record, key)
    text = str(record.get(key) or "")
    if limit is not None:
        rest = rest if len(rest) <= limit // 2 else rest[:limit // 2 - 3].rstrip() + "…"
        text = text if len(text) <= 220 else text[:217].rstrip() + "…"
    shown = None
    if tex and (limit is None or len(tex) <= limit):
        try:
            shown = math(tex)
        except ValueError:  # a formula the renderer cannot convert: its text instead
            shown = None
    if shown is None:
        return html.escape(prose(text))
    words = html.escape(prose(rest))
    if inline or not block:
        return (f'<span class="formula">{shown}</span>'
                + (("" if inline else ";") + f" {words}" if words else ""))
    return (f'<div class="formula">{shown}</div>'
            + (f'<span class="prose">{words}</span>' if words else ""))


# --------------------------------------------------------------------------------------
# badges, cards, tables
# --------------------------------------------------------------------------------------

def verdict_badge(verdict: str) -> str:
    """An inline-styled HTML badge for ``verdict`` (colour code of :data:`VERDICT_STYLE`).

    Examples
    --------
    >>> 'holds if' in verdict_badge('holds if')
    True
    """
    fg, bg, meaning = VERDICT_STYLE.get(verdict, VERDICT_STYLE["error"])
    return (f'<span class="verdict" style="color:{fg};background:{bg};border:1px solid {fg};'
            f'border-radius:3px;padding:0 .35em;white-space:nowrap;font-weight:600" '
            f'title="{html.escape(meaning)}">{html.escape(verdict)}</span>')


def _counterexample_text(cex: Mapping[str, Any] | None) -> str:
    if not cex:
        return ""
    return ", ".join(f"{k} = {v:.6g}" if isinstance(v, (int, float)) else f"{k} = {v}"
                     for k, v in cex.items())


def record_differences(record: Mapping[str, Any]) -> list[str]:
    """What differs from ``symbolic/expected.toml`` in a check record, one line each.

    Reads the record's ``differences`` (field, expected, got, note), and compares
    ``verdict`` with ``expected`` (a record edited after the run keeps its old list).

    Examples
    --------
    >>> record_differences({'verdict': 'holds', 'differences': [{'field': 'condition',
    ...     'expected': 'x > 0', 'got': 'x >= 0', 'note': ''}]})
    ['condition: expected x > 0, got x >= 0']
    >>> record_differences({'verdict': 'refuted', 'expected': 'holds'})
    ['verdict: expected holds, got refuted']
    """
    diffs = list(record.get("differences") or [])
    expected = record.get("expected")
    if (expected is not None and expected != record.get("verdict")
            and not any(d.get("field") == "verdict" for d in diffs)):
        diffs.insert(0, {"field": "verdict", "expected": expected, "got": record.get("verdict")})
    return [f"{d.get('field')}: expected {d.get('expected')}, got {d.get('got')}"
            + (f" ({d['note']})" if d.get("note") else "") for d in diffs]


def check_card_html(record: Mapping[str, Any], *, math: MathRenderer | None = None) -> str:
    """The HTML card of one check: verdict, id, claim, then method, condition, corrected
    form, counterexample and evidence; ``id="check-<id>"``, ``data-verdict`` set.

    The condition and corrected form are shown as math when the record has their
    LaTeX (``math`` renders it; default ``$...$`` for Jupyter), with their prose;
    SymPy syntax left in the prose and the evidence is shown by :func:`prose`.

    Examples
    --------
    >>> card = check_card_html({'id': 'eq6', 'verdict': 'refuted', 'expected': 'holds',
    ...                         'claim': '(6)', 'method': 'm', 'evidence': 'e',
    ...                         'counterexample': {'r': 1.5}, 'seconds': 0.1})
    >>> 'id="check-eq6"' in card, 'data-verdict="refuted"' in card, 'r = 1.5' in card
    (True, True, True)
    >>> 'verdict: expected holds, got refuted' in card
    True
    >>> '<span class="formula">$x_{1} &gt; 0$</span> for t' in check_card_html({'id': 'c', 'verdict': 'holds if',
    ...     'condition': 'x1 > 0 for t > 0', 'condition_formula': 'x1 > 0',
    ...     'condition_latex': 'x_{1} > 0'})
    True
    """
    math = math or _dollar_math
    verdict = str(record.get("verdict", "error"))
    fg, bg, _ = VERDICT_STYLE.get(verdict, VERDICT_STYLE["error"])
    cid = str(record.get("id", "?"))
    differs = "".join(f' <span class="differs">differs from symbolic/expected.toml: '
                      f'{html.escape(d)}</span>' for d in record_differences(record))
    secs = record.get("seconds")
    secs = f'<span class="secs">{float(secs):.2f} s</span>' if isinstance(secs, (int, float)) else ""
    rows = []
    for label, key in (("method", "method"), ("condition", "condition"),
                       ("corrected", "corrected"), ("counterexample", "counterexample"),
                       ("evidence", "evidence")):
        value = record.get(key)
        if key in ("condition", "corrected"):
            if value or record.get(f"{key}_latex"):
                rows.append(f"<dt>{label}</dt><dd>{_formula_html(record, key, math)}</dd>")
            continue
        text = _counterexample_text(value) if key == "counterexample" else value
        if text:
            text = prose(str(text)) if key == "evidence" else str(text)
            rows.append(f"<dt>{label}</dt><dd>{html.escape(text)}</dd>")
    return (f'<div class="check" id="check-{html.escape(cid)}" data-check="{html.escape(cid)}" '
            f'data-verdict="{html.escape(verdict)}" style="border-left:4px solid {fg};'
            f'background:{bg}22;padding:.3em .7em;margin:.5em 0">'
            f'<div class="check-head">{verdict_badge(verdict)} <code class="check-id">'
            f'{html.escape(cid)}</code> <span class="claim">'
            f'{html.escape(str(record.get("claim", "")))}</span> {secs}{differs}</div>'
            f'<dl class="check-body">{"".join(rows)}</dl></div>')


def _one_line(record: Mapping[str, Any]) -> str:
    text = record.get("condition") or record.get("corrected") or ""
    if not text and record.get("verdict") == "refuted":
        text = record.get("evidence") or ""
    text = str(text)
    return text if len(text) <= 220 else text[:217].rstrip() + "…"


def _one_line_html(record: Mapping[str, Any], math: MathRenderer) -> str:
    """The table's finding: the condition (or corrected form) as math with a short prose."""
    key = ("condition" if (record.get("condition") or record.get("condition_latex"))
           else "corrected")
    if not (record.get(key) or record.get(f"{key}_latex")):
        return html.escape(prose(_one_line(record)))
    return _formula_html(record, key, math, limit=TABLE_MATH_LIMIT, block=False)


def check_table_html(records: Sequence[Mapping[str, Any]], *, link: bool = True,
                     caption: str | None = None, math: MathRenderer | None = None) -> str:
    """A table of check records: id (a link to its card), verdict, claim, finding.

    Examples
    --------
    >>> t = check_table_html([{'id': 'eq6', 'verdict': 'holds', 'claim': 'c'}])
    >>> 'href="#check-eq6"' in t, 'class="v-holds"' in t
    (True, True)
    """
    math = math or _dollar_math
    rows = []
    for r in records:
        cid = html.escape(str(r.get("id", "?")))
        verdict = str(r.get("verdict", "error"))
        fg, bg, _ = VERDICT_STYLE.get(verdict, VERDICT_STYLE["error"])
        name = f'<a href="#check-{cid}">{cid}</a>' if link else cid
        rows.append(f'<tr class="v-{verdict.replace(" ", "-")}" data-verdict="{html.escape(verdict)}"'
                    f' style="background:{bg}"><td><code>{name}</code></td>'
                    f'<td>{verdict_badge(verdict)}</td>'
                    f'<td>{html.escape(str(r.get("claim", "")))}</td>'
                    f'<td>{_one_line_html(r, math)}</td></tr>')
    cap = f"<caption>{html.escape(caption)}</caption>" if caption else ""
    return ('<table class="checks">' + cap + '<thead><tr><th>check</th><th>verdict</th>'
            '<th>claim</th><th>condition / correction / counterexample</th></tr></thead><tbody>'
            + "".join(rows) + "</tbody></table>")


def card_markdown(record: Mapping[str, Any]) -> str:
    """The card as Markdown: every text escaped (:func:`~dsclab.design.usertext.md_text`),
    the condition and corrected form as ``$...$`` LaTeX with their prose.

    Examples
    --------
    >>> print(card_markdown({'id': 'eq6', 'verdict': 'holds', 'claim': 'x_1 *is* fine'}))
    **eq6**: holds — x\\_1 \\*is\\* fine
    """
    head = (f"**{md_text(str(record.get('id', '?')))}**: {md_text(str(record.get('verdict')))}"
            f" — {md_text(str(record.get('claim', '')))}")
    lines = [head] + [f"- ! differs from symbolic/expected.toml: {md_text(d)}"
                      for d in record_differences(record)]
    for key in ("method", "condition", "corrected", "counterexample", "evidence"):
        if key in ("condition", "corrected"):
            tex, rest, inline = formula_parts(record, key)
            if tex:
                words = md_text(prose(rest)) if rest else ""
                text = f"${tex}$" + ((" " if inline else "; ") + words if words else "")
                lines.append(f"- {key}: {text}")
                continue
        value = record.get(key)
        text = _counterexample_text(value) if key == "counterexample" else value
        if text:
            lines.append(f"- {key}: {md_text(prose(str(text)) if key != 'method' else str(text))}")
    return "\n".join(lines)


@dataclass(frozen=True)
class CheckCard:
    """One check's result as a displayable card (JSON record + HTML + Markdown + text).

    Examples
    --------
    >>> data, _ = CheckCard({'id': 'eq6', 'verdict': 'holds', 'claim': 'c',
    ...                      'method': 'm', 'evidence': 'e'})._repr_mimebundle_()
    >>> data[CHECK_MIME]['verdict'], data['text/plain'].splitlines()[0]
    ('holds', 'eq6: holds — c')
    """

    record: Mapping[str, Any]

    def _repr_mimebundle_(self, include=None, exclude=None):
        r = self.record
        lines = [f"{r.get('id')}: {r.get('verdict')} — {r.get('claim', '')}"]
        lines += [f"  ! differs from symbolic/expected.toml: {d}" for d in record_differences(r)]
        for key in ("condition", "corrected", "counterexample", "evidence"):
            value = r.get(key)
            text = _counterexample_text(value) if key == "counterexample" else value
            if text:
                lines.append(f"  {key}: {text}")
        return ({CHECK_MIME: dict(r), "text/html": check_card_html(r),
                 "text/markdown": card_markdown(r), "text/plain": "\n".join(lines)}, {})


@dataclass(frozen=True)
class CheckTable:
    """The table of the given check records (and a marker the HTML renderer fills in).

    Examples
    --------
    >>> data, _ = CheckTable([{'id': 'a', 'verdict': 'holds'},
    ...                       {'id': 'b', 'verdict': 'refuted'}])._repr_mimebundle_()
    >>> data[TABLE_MIME], data['text/plain'].splitlines()[0]
    ({'ids': ['a', 'b']}, '2 checks: 1 holds, 1 refuted')
    """

    records: Sequence[Mapping[str, Any]]

    def _repr_mimebundle_(self, include=None, exclude=None):
        counts = {v: 0 for v in VERDICT_ORDER}
        for r in self.records:
            counts[str(r.get("verdict"))] = counts.get(str(r.get("verdict")), 0) + 1
        head = f"{len(self.records)} checks: " + ", ".join(
            f"{n} {v}" for v, n in counts.items() if n)
        lines = [head] + [f"  {r.get('id'):<16} {r.get('verdict'):<13} {_one_line(r)}"
                          for r in self.records]
        return ({TABLE_MIME: {"ids": [str(r.get("id")) for r in self.records]},
                 "text/html": check_table_html(self.records), "text/plain": "\n".join(lines)},
                {})
