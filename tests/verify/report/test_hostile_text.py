"""Hostile user text in the HTML report and in figures: never a tag, never mathtext.

The HTML page is rendered from a notebook that carries user text the way the
derivation does (a Markdown note, a text table, a figure's alt text, the page
title and the metadata line); the page must contain no element or attribute
that a plain name does not give.  Figures draw the scenario name literally.
"""

import io
from html.parser import HTMLParser

import numpy as np
import pytest
from matplotlib import cbook
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from dsclab.design.usertext import md_text, mpl_literal, one_line
from dsclab.verify.report.figures import fig2, fig3
from dsclab.verify.report.html_page import render_html
from dsclab.verify.sim.trace import Trace

HOSTILE = [
    "<script>alert(1)</script>",
    '<img src=x onerror="alert(1)">',
    "\"><svg onload=alert(1)>",
    "x' onmouseover='alert(1)",
    "[click](javascript:alert(1)) ![i](//example.invalid/i.png) <https://example.invalid>",
    "&lt;script&gt; &#60;b&#62; &amp;",
    "$\\href{javascript:alert(1)}{x}$ $\\style{background:url(//h/i)}{y}$",
    "$\\frac{a}{$ \\x $x^$",
    "# heading\n\n| a | b |\n|---|---|\n| <b>c</b> | d |",
    "line\nbreak\r\x00\x1b[31m\u202e ü 中文",
    "`code` **bold** _em_ \\",
    "<!-- comment --> <![CDATA[x]]> </div></main>",
]

#: Markdown formatting without attributes (what an unquoted note may still make).
FORMATTING = {"em", "strong", "code", "p", "pre", "ul", "ol", "li", "blockquote", "hr", "br",
              "h1", "h2", "h3", "h4", "h5", "h6", "table", "thead", "tbody", "tr", "th", "td"}

#: What a plain name gives, to compare against.
PLAIN = "plain"


class _Elements(HTMLParser):
    """Every (tag, attribute names), link/style value and all text of a page."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.elements: set = set()
        self.links: set = set()
        self.text: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.elements.add((tag, tuple(sorted(k for k, _ in attrs))))
        self.links |= {v for k, v in attrs if k in ("href", "src", "style")}

    handle_startendtag = handle_starttag

    def handle_data(self, data):
        self.text.append(data)


def _parse(page: str) -> _Elements:
    p = _Elements()
    p.feed(page)
    p.close()
    return p


def _png(alt: str) -> dict:
    return {"output_type": "display_data", "metadata": {"image/png": {"alt": alt}},
            "data": {"image/png": "iVBORw0KGgo=", "text/plain": "fig"}}


def _notebook(name: str, *, quoted: bool) -> dict:
    """The outputs of the derivation that show user text; ``quoted``: name through md_text."""
    shown = md_text(name) if quoted else name
    outputs = [
        {"output_type": "display_data", "metadata": {},
         "data": {"text/markdown": f"Scenario for Section IV: **{shown}** — {shown}",
                  "text/plain": "note"}},
        {"output_type": "display_data", "metadata": {},
         "data": {"text/plain": f"physical parameters of the scenario {name!r}\n  - {name}"}},
        {"output_type": "stream", "name": "stdout", "text": f"scenario {name}\n"},
        _png(f"Fig. 2 of scenario {name}"),
    ]
    return {"metadata": {"dsclab": {"scenario": name, "dsclab": "0"}},
            "cells": [{"cell_type": "markdown", "source": "# Report\n\n## Section"},
                      {"cell_type": "code", "source": "", "outputs": outputs}]}


@pytest.fixture(scope="module")
def plain():
    return _parse(render_html(_notebook(PLAIN, quoted=True), title=PLAIN))


@pytest.mark.parametrize("name", HOSTILE)
def test_quoted_user_text_gives_no_tag_and_is_shown(name, plain):
    parsed = _parse(render_html(_notebook(name, quoted=True), title=name))
    assert parsed.elements <= plain.elements, parsed.elements - plain.elements
    text = " ".join("".join(parsed.text).split())
    assert " ".join(one_line(name).split()) in text        # the note, literally
    assert parsed.links <= plain.links, parsed.links - plain.links


@pytest.mark.parametrize("name", [n for n in HOSTILE if "$" not in n])
def test_unquoted_markdown_output_still_gives_no_tag(name, plain):
    """Defence in depth: a note that forgot md_text shows raw HTML and links as text."""
    parsed = _parse(render_html(_notebook(name, quoted=False), title=name))
    extra = parsed.elements - plain.elements
    assert all(tag in FORMATTING and not attrs for tag, attrs in extra), extra
    assert parsed.links <= plain.links, parsed.links - plain.links


def test_math_cannot_carry_a_link_or_style():
    nb = _notebook("$\\href{javascript:alert(1)}{x}$ $\\style{color:red}{y}$", quoted=False)
    page = render_html(nb)
    assert "href=\"javascript" not in page and 'style="color:red"' not in page


# --------------------------------------------------------------------------------------
# figures
# --------------------------------------------------------------------------------------

FIG_NAMES = ["$\\frac{a}{$ \\x $x^$", "$x$", "a\\$b", "100$ and \\$5", "\\", "$",
             "tab\tnul\x00 bidi\u202e"]


def _trace(name: str) -> Trace:
    tr = Trace.empty(61)
    tr.t[:] = np.linspace(0.0, 60.0, 61)
    for k in ("x1", "ref", "S1", "u", "ahat"):
        getattr(tr, k)[:] = 0.0
    tr.meta.update(scenario=name, integrator="rk4", dt=0.25, noise=False)
    return tr


def _drawn(text) -> str:
    """The string matplotlib draws for a Text (mathtext off: no ``$`` left to parse)."""
    s = text.get_text()
    assert not cbook.is_math_text(s), s
    return s.replace("\\$", "$")


@pytest.mark.parametrize("make", [fig2, fig3])
def test_figures_draw_the_scenario_name_literally(make):
    name = "$\\frac{a}{$ \\x $x^$ a\\$b\tc \\"   # one figure takes seconds to draw
    fig = make(_trace(name), other=_trace(name), other_label=name)
    fig.savefig(io.BytesIO(), format="png", dpi=40)
    # the first line names the run; a second may say that no paper curves are drawn
    assert _drawn(fig._suptitle).split("\n")[0].endswith(
        f"scenario {one_line(name)} (rk4, dt = 0.25 s, noise-free)".replace("\t", "<U+0009>"))
    labels = [t for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]
    assert any(_drawn(t).startswith(one_line(name)) for t in labels)


@pytest.mark.parametrize("name", FIG_NAMES)
def test_mpl_literal_draws_with_agg(name):
    fig = Figure(figsize=(2, 1))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    ax.set_title(mpl_literal(name))
    ax.plot([0, 1], label=mpl_literal(name))
    ax.legend()
    fig.savefig(io.BytesIO(), format="png", dpi=40)
    assert _drawn(ax.title) == one_line(name)
