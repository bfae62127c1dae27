"""The derivation report as one self-contained HTML file: MathML, embedded figures, no network.

:func:`render_html` turns an executed notebook (``nbformat`` node or plain dict)
into a single HTML page that needs nothing else to display or print:

- Markdown cells are parsed with markdown-it (CommonMark + tables) and its
  dollar-math plugin; every ``$...$`` / ``$$...$$`` segment and every
  ``text/latex`` output is converted to MathML by latex2mathml
  (:func:`latex_to_mathml`).  A ``\\tag{N}`` in display math becomes the
  equation number on the right and the anchor ``id="eqN"``.  A formula that
  does not convert raises :class:`ReportRenderError` (no raw LaTeX ever reaches
  the page).
- Code cells are shown as highlighted source; their outputs as: check results
  (:data:`~dsclab.verify.report.cards.CHECK_MIME`) as colour-coded cards rebuilt from
  the JSON record (conditions and corrected forms as MathML), the check-table marker as the table of those records,
  Markdown, math, PNG/SVG images as ``data:`` URIs, HTML as is, text as ``<pre>``.
- A navigation column holds the table of contents (headings and, under each,
  links to its equation numbers) and an index of all equation numbers; the top
  of the page summarises the verdicts and lists every finding that is not
  "holds".  ``@media print`` drops the sticky layout.

Examples
--------
>>> nb = {'cells': [
...     {'cell_type': 'markdown', 'source': '# Title\\n\\n$$a = b \\\\tag{1}$$'},
...     {'cell_type': 'code', 'source': 'x = 1', 'outputs': [
...         {'output_type': 'display_data', 'metadata': {},
...          'data': {'text/plain': 'x = 1', 'text/latex': '$$x = 1$$'}}]}],
...     'metadata': {}}
>>> page = render_html(nb)
>>> 'id="eq1"' in page, '<math' in page, 'http' in page
(True, True, False)
"""

from __future__ import annotations

import html
import re
from dataclasses import dataclass, field
from html.parser import HTMLParser
from typing import Any, Mapping, Sequence

from ...design.usertext import html_text
from .cards import (
    CHECK_MIME,
    TABLE_MIME,
    VERDICT_ORDER,
    VERDICT_STYLE,
    check_card_html,
    check_table_html,
    record_differences,
    verdict_badge,
)

__all__ = ["render_html", "latex_to_mathml", "markdown_to_html", "external_references",
           "ReportRenderError", "CSS"]


class ReportRenderError(ValueError):
    """A formula or cell of the notebook could not be rendered to HTML."""


# --------------------------------------------------------------------------------------
# LaTeX → MathML
# --------------------------------------------------------------------------------------

_TAG = re.compile(r"\\tag\*?\{([^{}]*)\}")
_ALIGNED = re.compile(r"\\begin\{(aligned|align\*?|split)\}(.*?)\\end\{\1\}", re.S)
_XMLNS = re.compile(r'\s+xmlns="[^"]*"')
#: Attributes latex2mathml writes from the LaTeX (``\\href``, ``\\style``, ``\\class``): links
#: and style sheets the page never takes from a formula.
_MATH_ATTRS = re.compile(r'\s(?:href|style|class|id)="[^"]*"')
_RAW_TEX = re.compile(r">[^<]*\\[A-Za-z]+[^<]*<")
#: Function names after which MathML Core (no operator dictionary for <mi>) needs a thin space.
_FUNCTIONS = re.compile(r"<mi>(sin|cos|tan|cot|sec|csc|arcsin|arccos|arctan|atan|sinh|cosh|"
                        r"tanh|exp|log|ln|min|max|sinc|diag|det|sgn|sign)</mi>")


def latex_to_mathml(tex: str, *, display: bool = False) -> str:
    """``<math>`` element for the LaTeX ``tex`` (latex2mathml), without ``\\tag``.

    ``aligned`` environments are read as ``array{rl…}`` (latex2mathml does not
    align them).  Raises :class:`ReportRenderError` when the conversion fails or
    leaves a LaTeX command as text.

    Examples
    --------
    >>> latex_to_mathml(r'\\hat{a}_1')[:30]
    '<math display="inline"><mrow><'
    >>> latex_to_mathml(r'\\nosuchcommand x')
    Traceback (most recent call last):
    ...
    dsclab.verify.report.html_page.ReportRenderError: LaTeX not converted to MathML: \\nosuchcommand x
    """
    import latex2mathml.converter

    body = _TAG.sub("", tex).strip()
    body = _ALIGNED.sub(lambda m: r"\begin{array}{" + "rl" * 4 + "}" + m.group(2)
                        + r"\end{array}", body)
    try:
        out = latex2mathml.converter.convert(body, display="block" if display else "inline")
    except Exception as exc:  # latex2mathml raises many exception types
        raise ReportRenderError(f"LaTeX not converted to MathML ({type(exc).__name__}: {exc}): "
                                f"{tex}") from None
    out = _MATH_ATTRS.sub("", _XMLNS.sub("", out, count=1))
    out = _FUNCTIONS.sub(r'<mi>\1</mi><mspace width="0.17em"></mspace>', out)
    if _RAW_TEX.search(out):
        raise ReportRenderError(f"LaTeX not converted to MathML: {tex}")
    return out


# --------------------------------------------------------------------------------------
# Markdown with math
# --------------------------------------------------------------------------------------

@dataclass
class _Section:
    level: int
    anchor: str
    title_html: str
    equations: list[str] = field(default_factory=list)


@dataclass
class _State:
    """What rendering collects across cells: headings, equation anchors, check records."""

    sections: list[_Section] = field(default_factory=list)
    equations: list[str] = field(default_factory=list)
    anchors: set[str] = field(default_factory=set)
    records: dict[str, dict] = field(default_factory=dict)

    def unique(self, anchor: str) -> str:
        base, n = anchor, 2
        while anchor in self.anchors:
            anchor, n = f"{base}-{n}", n + 1
        self.anchors.add(anchor)
        return anchor


def _display_math(tex: str, state: _State) -> str:
    tags = _TAG.findall(tex)
    math = latex_to_mathml(tex, display=True)
    if not tags:
        return f'<div class="eq">{math}</div>\n'
    tag = tags[0].strip()
    anchor = "eq" + re.sub(r"[^0-9A-Za-z]+", "-", tag).strip("-")
    attrs = ""
    if anchor not in state.anchors:
        state.anchors.add(anchor)
        attrs = f' id="{anchor}"'
        state.equations.append(tag)
        if state.sections:
            state.sections[-1].equations.append(tag)
    return (f'<div class="eq numbered"{attrs} data-tag="{html.escape(tag)}">'
            f'<div class="eqbody">{math}</div>'
            f'<span class="eqno">({html.escape(tag)})</span></div>\n')


def _slug(text: str) -> str:
    text = re.sub(r"<[^>]+>", "", text)
    text = re.sub(r"\$[^$]*\$", "", text)
    text = re.sub(r"[^0-9A-Za-z]+", "-", text.lower()).strip("-")
    return "sec-" + (text[:48].rstrip("-") or "section")


#: What Markdown produced at run time (cell outputs, which may quote user text) cannot do.
_UNTRUSTED_RULES = ["link", "image", "autolink", "html_inline", "html_block", "reference"]


def _markdown(state: _State, *, trusted: bool = True):
    from markdown_it import MarkdownIt
    from mdit_py_plugins.dollarmath import dollarmath_plugin

    md = MarkdownIt("commonmark", {"html": trusted}).enable("table")
    if not trusted:
        md.disable(_UNTRUSTED_RULES)
    md.use(dollarmath_plugin, allow_labels=False, allow_space=True, allow_digits=True,
           double_inline=True)

    def inline(self, tokens, idx, options, env):
        return latex_to_mathml(tokens[idx].content, display=False)

    def block(self, tokens, idx, options, env):
        return _display_math(tokens[idx].content, state)

    md.add_render_rule("math_inline", inline)
    md.add_render_rule("math_inline_double", block)
    md.add_render_rule("math_block", block)
    md.add_render_rule("math_block_label", block)
    return md


def markdown_to_html(text: str, *, state: _State | None = None, headings: bool = True,
                     trusted: bool = True) -> str:
    """HTML of Markdown ``text`` with its math as MathML (see :func:`latex_to_mathml`).

    Headings get ``id`` anchors (``sec-...``); numbered display math gets ``id="eqN"``.
    ``trusted=False`` (Markdown written at run time, such as a cell's output, which
    may quote user text): raw HTML is shown as text, and links, images and link
    reference definitions are not made.

    Examples
    --------
    >>> out = markdown_to_html('## (10) Step $S_1$\\n\\n$$S = 0 \\\\tag{10}$$')
    >>> 'id="sec-10-step"' in out, 'id="eq10"' in out, '<span class="eqno">(10)</span>' in out
    (True, True, True)
    >>> markdown_to_html('<b>x</b> ![i](//h/i.png)', headings=False, trusted=False)
    '<p>&lt;b&gt;x&lt;/b&gt; ![i](//h/i.png)</p>\\n'
    """
    state = _State() if state is None else state
    md = _markdown(state, trusted=trusted)
    env: dict = {}
    tokens = md.parse(text, env)
    for i, tok in enumerate(tokens):
        if tok.type == "heading_open" and headings:
            inline_tok = tokens[i + 1]
            anchor = state.unique(_slug(inline_tok.content))
            tok.attrSet("id", anchor)
            level = int(tok.tag[1])
            title = md.renderer.render(inline_tok.children or [], md.options, env)
            state.sections.append(_Section(level, anchor, title))
    return md.renderer.render(tokens, md.options, env)


# --------------------------------------------------------------------------------------
# cells and outputs
# --------------------------------------------------------------------------------------

def _text(value: Any) -> str:
    return "".join(value) if isinstance(value, list) else str(value)


_ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")


def _code_html(source: str) -> str:
    try:
        from pygments import highlight
        from pygments.formatters import HtmlFormatter
        from pygments.lexers import PythonLexer
    except ImportError:  # pragma: no cover - pygments comes with IPython
        return f'<pre class="code">{html.escape(source)}</pre>'
    body = highlight(source, PythonLexer(), HtmlFormatter(noclasses=True, nowrap=True,
                                                          style="default"))
    return f'<pre class="code">{body}</pre>'


def _image(mime: str, data: Any, meta: Mapping[str, Any]) -> str:
    alt = html_text(str((meta.get(mime) or {}).get("alt", "figure")))
    payload = re.sub(r"[^A-Za-z0-9+/=]", "", _text(data))  # base64 only: nothing else gets in
    if mime == "image/svg+xml":
        import base64
        payload = base64.b64encode(_text(data).encode("utf-8")).decode("ascii")
    return (f'<figure class="output"><img src="data:{mime};base64,{payload}" alt="{alt}">'
            f'<figcaption>{alt}</figcaption></figure>')


def _output_html(out: Mapping[str, Any], state: _State) -> str:
    kind = out.get("output_type")
    if kind == "stream":
        cls = "stderr" if out.get("name") == "stderr" else "stdout"
        return f'<pre class="output {cls}">{html.escape(_ANSI.sub("", _text(out.get("text", ""))))}</pre>'
    if kind == "error":
        tb = _ANSI.sub("", "\n".join(out.get("traceback", [])))
        return (f'<pre class="output error">{html.escape(out.get("ename", ""))}: '
                f'{html.escape(out.get("evalue", ""))}\n{html.escape(tb)}</pre>')
    data = out.get("data", {})
    meta = out.get("metadata", {}) or {}
    if CHECK_MIME in data:
        record = dict(data[CHECK_MIME])
        state.records[str(record.get("id"))] = record
        return check_card_html(record, math=latex_to_mathml)
    if TABLE_MIME in data:
        ids = list(data[TABLE_MIME].get("ids", []))
        return ('<div id="all-checks-table">' + check_table_html(
            [state.records[i] for i in ids if i in state.records], math=latex_to_mathml)
            + "</div>")
    if "text/markdown" in data:
        return ('<div class="output note">'
                + markdown_to_html(_text(data["text/markdown"]), state=state, headings=False,
                                   trusted=False)
                + "</div>")
    if "text/latex" in data:
        tex = _text(data["text/latex"]).strip()
        if tex.startswith("$$") and tex.endswith("$$"):
            tex = tex[2:-2]
        elif tex.startswith("$") and tex.endswith("$"):
            tex = tex[1:-1]
        return f'<div class="output derived">{_display_math(tex, state)}</div>'
    for mime in ("image/png", "image/svg+xml", "image/jpeg"):
        if mime in data:
            return _image(mime, data[mime], meta)
    if "text/html" in data:
        return f'<div class="output html">{_text(data["text/html"])}</div>'
    if "text/plain" in data:
        return f'<pre class="output">{html.escape(_text(data["text/plain"]))}</pre>'
    return ""


def _cell_html(cell: Mapping[str, Any], state: _State) -> str:
    kind = cell.get("cell_type")
    source = _text(cell.get("source", ""))
    if kind == "markdown":
        return f'<div class="md">{markdown_to_html(source, state=state)}</div>\n'
    if kind == "code":
        tags = (cell.get("metadata") or {}).get("tags", [])
        parts = []
        if source.strip():
            label = "parameters" if ("parameters" in tags or "injected-parameters" in tags) else "code"
            parts.append(f'<div class="cell-code" data-kind="{label}">{_code_html(source)}</div>')
        parts += [_output_html(o, state) for o in cell.get("outputs", [])]
        return '<section class="cell">' + "".join(parts) + "</section>\n"
    return ""  # raw cells are not shown


# --------------------------------------------------------------------------------------
# page
# --------------------------------------------------------------------------------------

#: The page's style sheet (screen and print); no external fonts or resources.
CSS = """
:root { --fg:#1f2328; --muted:#59636e; --line:#d1d9e0; --code:#f6f8fa; --accent:#0969da; }
* { box-sizing: border-box; }
html { font-size: 16px; }
body { margin: 0; color: var(--fg); background: #fff; line-height: 1.5;
  font-family: "DejaVu Serif", "Noto Serif", Georgia, "Times New Roman", serif;
  display: grid; grid-template-columns: 16.5rem minmax(0, 1fr); }
math { font-family: "DejaVu Math TeX Gyre", "STIX Two Math", "Latin Modern Math",
  "Cambria Math", math; font-size: 1.05em; }
nav#toc { position: sticky; top: 0; height: 100vh; overflow-y: auto; padding: 1rem .9rem;
  border-right: 1px solid var(--line); background: #fbfcfd; font-size: .82rem;
  font-family: "DejaVu Sans", "Noto Sans", Arial, sans-serif; }
nav#toc h2 { font-size: .9rem; margin: 0 0 .4rem; }
nav#toc ul { list-style: none; margin: 0; padding: 0; }
nav#toc li { margin: .15rem 0; }
nav#toc li li { margin-left: .8rem; }
nav#toc a { color: var(--accent); text-decoration: none; }
nav#toc a:hover { text-decoration: underline; }
nav#toc .eqlinks a { font-size: .75rem; margin-right: .3rem; color: var(--muted); }
nav#toc .eqindex { margin-top: .8rem; line-height: 1.9; }
nav#toc .eqindex a { display: inline-block; min-width: 1.9rem; text-align: center;
  border: 1px solid var(--line); border-radius: 3px; margin: 0 .1rem .15rem 0;
  font-size: .75rem; }
main { padding: 1.2rem 2rem 4rem; max-width: 60rem; min-width: 0; }
header.top { border-bottom: 1px solid var(--line); margin-bottom: 1rem; }
header.top h1 { font-size: 1.55rem; line-height: 1.25; margin: .2rem 0 .4rem; }
.meta { color: var(--muted); font-size: .85rem; margin: .2rem 0 .6rem;
  font-family: "DejaVu Sans", Arial, sans-serif; }
.chips { margin: .4rem 0 .6rem; font-family: "DejaVu Sans", Arial, sans-serif;
  font-size: .9rem; }
.chips .chip { display: inline-block; margin: 0 .4rem .3rem 0; text-decoration: none; }
.chips .count { font-weight: 700; margin-right: .2rem; color: var(--fg); }
h2 { font-size: 1.3rem; margin: 2rem 0 .5rem; border-bottom: 1px solid var(--line); }
h3 { font-size: 1.08rem; margin: 1.4rem 0 .3rem; }
h4 { font-size: 1rem; margin: 1rem 0 .2rem; }
p { margin: .45rem 0; }
.eq { overflow-x: auto; overflow-y: hidden; margin: .5rem 0; padding: .15rem 0; }
.eq.numbered { display: flex; align-items: center; gap: 1rem; overflow: visible; }
.eqbody { flex: 1 1 auto; min-width: 0; overflow-x: auto; overflow-y: hidden; padding: .1rem 0; }
mtd[columnalign="left"] { text-align: left; }
mtd[columnalign="right"] { text-align: right; }
.eqno { flex: 0 0 auto; color: var(--muted); font-family: "DejaVu Sans", Arial, sans-serif; }
.output.derived .eq { background: #f4f8fb; border-left: 3px solid #8cb4d9; padding: .2rem .6rem; }
.cell { margin: .5rem 0 .9rem; }
pre { font-family: "DejaVu Sans Mono", "Noto Sans Mono", Consolas, monospace; font-size: .78rem;
  overflow-x: auto; margin: .3rem 0; }
pre.code { background: var(--code); border: 1px solid var(--line); border-radius: 4px;
  padding: .45rem .6rem; }
pre.output { padding: .3rem .6rem; border-left: 3px solid var(--line); }
pre.stderr { color: #7d4e00; }
pre.error { color: #a40e26; border-left-color: #a40e26; }
code { font-family: "DejaVu Sans Mono", Consolas, monospace; font-size: .88em; }
.check { border-radius: 3px; font-size: .9rem; }
.check-head { font-family: "DejaVu Sans", Arial, sans-serif; }
.check .claim { font-weight: 600; }
.check .secs { color: var(--muted); font-size: .8em; }
.check .differs { color: #a40e26; font-weight: 700; }
.check dl { margin: .3rem 0 .1rem; display: grid; grid-template-columns: 8.5rem minmax(0, 1fr);
  gap: .1rem .6rem; }
.check dt { color: var(--muted); font-family: "DejaVu Sans", Arial, sans-serif; font-size: .85em; }
.check dd { margin: 0; overflow-wrap: anywhere; min-width: 0; }
.check dd div.formula { overflow-x: auto; overflow-y: hidden; max-height: 24rem; padding: .1rem 0; }
.check dd .prose { display: block; }
table { border-collapse: collapse; margin: .6rem 0; font-size: .84rem; }
th, td { border: 1px solid var(--line); padding: .2rem .45rem; vertical-align: top; text-align: left; }
th { background: #f0f3f6; font-family: "DejaVu Sans", Arial, sans-serif; }
table.checks td:last-child { overflow-wrap: anywhere; }
figure.output { margin: .6rem 0; }
figure.output img { max-width: 100%; height: auto; border: 1px solid var(--line); }
figure.output figcaption { color: var(--muted); font-size: .8rem; }
.output.note { border-left: 3px solid #d4a72c; padding: .1rem .7rem; background: #fffbea; }
.cell-code[data-kind="parameters"] pre.code { border-style: dashed; }
@media (max-width: 64rem) {
  body { display: block; }
  nav#toc { position: static; height: auto; border-right: 0; border-bottom: 1px solid var(--line); }
  main { padding: 1rem; }
}
@media print {
  @page { margin: 14mm 12mm; }
  body { display: block; font-size: 10pt; }
  nav#toc { position: static; height: auto; border: 0; background: none; break-after: page; }
  nav#toc .eqindex { display: none; }
  main { max-width: none; padding: 0; }
  .eq, .eqbody, pre { overflow: visible; white-space: pre-wrap; }
  math[display="block"] { font-size: .9em; }
  .eq.numbered { break-inside: avoid; }
  .check, figure.output, table, tr { break-inside: avoid; }
  h2, h3 { break-after: avoid; }
  a { color: inherit; text-decoration: none; }
}
"""


def _toc(state: _State) -> str:
    items, open_sub = [], False
    for sec in state.sections:
        if sec.level == 1:
            continue
        eqs = "".join(f'<a href="#eq{re.sub(r"[^0-9A-Za-z]+", "-", t).strip("-")}">({html.escape(t)})</a>'
                      for t in sec.equations)
        entry = (f'<a href="#{sec.anchor}">{sec.title_html}</a>'
                 + (f'<div class="eqlinks">{eqs}</div>' if eqs else ""))
        if sec.level == 2:
            if open_sub:
                items.append("</ul></li>")
                open_sub = False
            items.append(f"<li>{entry}<ul>")
            open_sub = True
        else:
            items.append(f"<li>{entry}</li>")
    if open_sub:
        items.append("</ul></li>")
    html_items = "".join(items).replace("<ul></ul>", "")
    index = "".join(f'<a href="#eq{re.sub(r"[^0-9A-Za-z]+", "-", t).strip("-")}">{html.escape(t)}</a>'
                    for t in state.equations)
    return (f'<nav id="toc" aria-label="Contents"><h2>Contents</h2><ul>{html_items}'
            f'<li><a href="#all-checks-table">All checks (table)</a></li></ul>'
            f'<div class="eqindex"><strong>Equations</strong><br>{index}</div></nav>')


def _summary(records: Sequence[Mapping[str, Any]]) -> str:
    counts = {v: 0 for v in VERDICT_ORDER}
    for r in records:
        counts[str(r.get("verdict"))] = counts.get(str(r.get("verdict")), 0) + 1
    chips = "".join(
        f'<a class="chip" href="#all-checks-table" title="{html.escape(VERDICT_STYLE[v][2])}">'
        f'<span class="count">{n}</span>{verdict_badge(v)}</a>'
        for v, n in counts.items() if n and v in VERDICT_STYLE)
    findings = [r for r in records if r.get("verdict") != "holds"]
    differ = [r for r in records if record_differences(r)]
    warn = ""
    if differ:
        warn = ('<p class="differs-summary" style="color:#a40e26;font-weight:700">'
                f'{len(differ)} check(s) differ from their records in symbolic/expected.toml: '
                + ", ".join(f'<a href="#check-{html.escape(str(r["id"]))}">'
                            f'{html.escape(str(r["id"]))}</a>' for r in differ) + "</p>")
    table = (check_table_html(findings, math=latex_to_mathml,
                              caption="What the checks find (every verdict other than "
                                      "“holds”)") if findings else
             "<p>Every check holds.</p>")
    return (f'<div class="summary"><div class="chips"><strong>{len(records)} checks:</strong> '
            f'{chips}</div>{warn}{table}</div>')


def render_html(notebook: Any, *, title: str | None = None) -> str:
    """One self-contained HTML page of an executed report notebook (see the module docstring).

    Parameters
    ----------
    notebook
        An ``nbformat.NotebookNode`` or the equivalent dict (cells, metadata).
    title
        The page title; default: the first level-1 heading.

    Returns
    -------
    str
        The HTML text (UTF-8, no external resource).

    Raises
    ------
    ReportRenderError
        When a formula does not convert to MathML.

    Examples
    --------
    >>> card = {'output_type': 'display_data', 'metadata': {}, 'data': {
    ...     'application/vnd.dsclab.check+json': {'id': 'eq6', 'verdict': 'misprint',
    ...         'claim': 'c', 'corrected': 'x = 1'}, 'text/plain': 'eq6'}}
    >>> nb = {'metadata': {}, 'cells': [{'cell_type': 'code', 'source': '', 'outputs': [card]}]}
    >>> page = render_html(nb, title='t')
    >>> 'data-verdict="misprint"' in page, 'x = 1' in page
    (True, True)
    """
    state = _State()
    cells = list(notebook["cells"])
    meta = dict(notebook.get("metadata", {}) or {}).get("dsclab", {}) or {}
    head_html = ""
    if cells and cells[0].get("cell_type") == "markdown":
        head_html = markdown_to_html(_text(cells[0].get("source", "")), state=state)
        cells = cells[1:]
    body = "".join(_cell_html(c, state) for c in cells)
    page_title = title
    if page_title is None:
        first = next((s for s in state.sections if s.level == 1), None)
        page_title = (html.unescape(re.sub(r"<[^>]+>", "", first.title_html)) if first
                      else "dsclab report")
    meta_bits = [f"{k}: {html_text(str(meta[k]))}" for k in
                 ("scenario", "dsclab", "python", "built") if meta.get(k)]
    meta_line = f'<p class="meta">{" · ".join(meta_bits)}</p>' if meta_bits else ""
    records = list(state.records.values())
    summary = _summary(records) if records else ""
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>{html_text(page_title)}</title><style>{CSS}</style></head>\n<body>"
            f"{_toc(state)}<main><header class=\"top\">{head_html}{meta_line}{summary}</header>"
            f"{body}</main></body></html>\n")


class _References(HTMLParser):
    """Collects every attribute that loads or links something: (tag, attribute, value)."""

    _ATTRS = ("src", "href", "srcset", "data", "poster", "action", "xlink:href", "background")

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.refs: list[tuple[str, str, str]] = []

    def handle_starttag(self, tag, attrs):
        self.refs += [(tag, k, v or "") for k, v in attrs if k in self._ATTRS]

    handle_startendtag = handle_starttag


_REMOTE = re.compile(r"\s*(?:[a-z][a-z0-9+.-]*:)?//", re.I)


def external_references(page: str) -> list[tuple[str, str, str]]:
    """What in ``page`` would load or link a network resource.

    Every ``src``/``href``/``srcset``/... attribute of any element whose value is a
    URL with a host (``http://``, ``https://``, ``//host``, any ``scheme://``), and
    every ``url(...)`` with a host or ``@import`` in a style sheet or ``style``
    attribute.  Empty for a self-contained page.

    Examples
    --------
    >>> external_references('<img src="data:image/png;base64,AA"><a href="#eq1">1</a>')
    []
    >>> external_references('<script src="https://cdn.x/mathjax.js"></script>')
    [('script', 'src', 'https://cdn.x/mathjax.js')]
    >>> external_references('<style>@import "x.css"; b { background: url(//h/i.png) }</style>')
    [('style', '@import', '@import "x.css"'), ('style', 'url', '//h/i.png')]
    """
    parser = _References()
    parser.feed(page)
    bad = [r for r in parser.refs if _REMOTE.match(r[2])]
    styles = re.findall(r"<style[^>]*>(.*?)</style>", page, re.S | re.I)
    styles += re.findall(r'style\s*=\s*"([^"]*)"', page, re.I)
    for css in styles:
        bad += [("style", "@import", m.strip()) for m in re.findall(r"@import[^;]*", css)]
        bad += [("style", "url", u) for u in
                re.findall(r"url\(\s*['\"]?((?:[a-z][a-z0-9+.-]*:)?//[^)'\"]*)", css, re.I)]
    return bad
