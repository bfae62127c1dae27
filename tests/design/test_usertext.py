"""Properties of dsclab.design.usertext over hostile strings: every sink keeps text as text.

Hypothesis runs derandomized (same examples on every run) with a bounded number
of examples; the C compiler runs once, on a seeded batch of hostile strings.
"""

import io
import random
import re
import subprocess
from html.parser import HTMLParser

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from dsclab.design.compile import find_compiler
from dsclab.design.usertext import (C_COMMENT_MAX, c_comment, fingerprint, html_text, md_text,
                                    mpl_literal, one_line)

#: Pieces that break a sink when they get through.
BAD = ["*/", "/*", "//", "\\", "\\\n", "??/", "??=", "??'", "?", "*", "/", "\n", "\r", "\x00",
       "\x1b[2J", "\u202e", "\u2028", "\ufeff", "ü", "\U0001F600", "#include <x.h>", "#define",
       "__attribute__((constructor))", "<script>", "</p>", "<img src=x onerror=y>", "&amp;",
       "&#60;", '"', "'", "`", "$", "$x$", "\\$", "\\frac{", "[a](b)", "![i](//h)", "<http://h>",
       "*em*", "_u_", "# h", "| t |", "    ", "@SCENARIO@", "-->", "<!--"]

hostile = st.lists(st.one_of(st.sampled_from(BAD), st.text(max_size=6)), max_size=12).map(
    "".join)

FAST = settings(derandomize=True, max_examples=100, deadline=None,
                suppress_health_check=[HealthCheck.too_slow])


# --------------------------------------------------------------------------------------
# C comments
# --------------------------------------------------------------------------------------

def _comment_safe(s: str, *, max_len: int = C_COMMENT_MAX) -> None:
    assert all(" " <= ch <= "~" for ch in s), s
    for bad in ("*/", "/*", "??"):
        assert bad not in s, (bad, s)
    assert not s.endswith(("\\", "*", "/")), s
    assert len(s) <= max_len


@FAST
@given(hostile, st.integers(16, 200))
def test_c_comment_is_one_safe_line(text, max_len):
    out = c_comment(text, max_len=max_len)
    _comment_safe(out, max_len=max_len)
    if out != text:
        assert out.endswith(" #" + fingerprint(text))


@FAST
@given(hostile, hostile)
def test_c_comment_keeps_distinct_texts_distinct(a, b):
    if a != b and len(a) < 40 and len(b) < 40:
        assert c_comment(a) != c_comment(b)


def _hostile_batch(n: int = 300) -> list[str]:
    rnd = random.Random(12345)
    out = list(BAD)
    for _ in range(n):
        parts = [rnd.choice(BAD) if rnd.random() < 0.6 else chr(rnd.randrange(0, 0x2FFF))
                 for _ in range(rnd.randrange(1, 10))]
        out.append("".join(parts).replace("\ud800", ""))
    return out


def test_c_comments_preprocess_to_nothing_and_compile_clean(tmp_path):
    """gcc -std=c99 (trigraphs on) -E of the comments leaves only the markers between them."""
    cc = find_compiler()
    if cc is None:
        pytest.skip("no C compiler found (set CC or install gcc)")
    batch = _hostile_batch()
    src = "".join(f"/* '{c_comment(t)}' */ int ok_{i};\n" for i, t in enumerate(batch))
    path = tmp_path / "comments.c"
    path.write_text(src, encoding="ascii")
    code = subprocess.run([cc, "-std=c99", "-E", "-P", str(path)], capture_output=True,
                          text=True, check=True).stdout
    assert code.split() == [w for i in range(len(batch)) for w in ("int", f"ok_{i};")]
    subprocess.run([cc, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wcomment",
                    "-Wtrigraphs", "-c", str(path), "-o", str(tmp_path / "c.o")],
                   capture_output=True, text=True, check=True)


# --------------------------------------------------------------------------------------
# Markdown and HTML
# --------------------------------------------------------------------------------------

class _Tags(HTMLParser):
    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.tags: list[str] = []
        self.data: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)

    handle_startendtag = handle_starttag

    def handle_data(self, data):
        self.data.append(data)


def _parsed(page: str) -> _Tags:
    p = _Tags()
    p.feed(page)
    p.close()
    return p


@FAST
@given(hostile)
def test_html_text_gives_no_tag_and_round_trips(text):
    p = _parsed(f'<p title="{html_text(text)}">{html_text(text)}</p>')
    assert p.tags == ["p"]
    assert "".join(p.data) == text.replace("\r\n", "\n").replace("\r", "\n") or "\r" in text


@settings(derandomize=True, max_examples=80, deadline=None)
@given(hostile)
def test_md_text_renders_as_the_text_with_raw_html_on(text):
    from dsclab.verify.report.html_page import markdown_to_html
    for trusted in (True, False):
        page = markdown_to_html(f"Scenario **x** {md_text(text)} end", headings=False,
                                trusted=trusted)
        p = _parsed(page)
        assert p.tags == ["p", "strong"], (text, page)
        shown = " ".join("".join(p.data).split())
        assert shown == " ".join(f"Scenario x {one_line(text)} end".split())


# --------------------------------------------------------------------------------------
# matplotlib
# --------------------------------------------------------------------------------------

@FAST
@given(hostile)
def test_mpl_literal_has_no_unescaped_dollar(text):
    from matplotlib import cbook
    out = mpl_literal(text)
    assert "$" not in out.replace("\\$", "")
    assert not cbook.is_math_text(out)
    assert out.replace("\\$", "$") == "\n".join(one_line(line) for line in text.split("\n"))


@settings(derandomize=True, max_examples=25, deadline=None)
@given(hostile)
@example("$\\frac{a}{$ \\x $x^$")
def test_mpl_literal_draws(text):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=(2, 1))
    FigureCanvasAgg(fig)
    fig.suptitle(mpl_literal(text))
    with _no_error():
        fig.savefig(io.BytesIO(), format="png", dpi=30)


class _no_error:
    """Missing glyphs (CJK, emoji) may warn; any exception fails the test."""

    def __enter__(self):
        import warnings
        self._w = warnings.catch_warnings()
        self._w.__enter__()
        warnings.filterwarnings("ignore", message=r"Glyph \d+ .*missing from", category=UserWarning)

    def __exit__(self, *exc):
        self._w.__exit__(*exc)
        return False


def test_one_line_has_no_control_characters():
    assert re.fullmatch(r"[^\x00-\x1f\x7f]*", one_line("a\x00\n\x1b[2J\x7f\u202e"))
