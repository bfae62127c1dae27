"""User text made safe for each place it is written: C comments, Markdown, HTML, figures.

Scenario names, descriptions, assumptions, file names and every other string
a user supplies are data.  They reach generated C, the generated README, the
HTML report and matplotlib figures only through the functions of this module,
one per sink, each with the rule that keeps the text from becoming code or
markup there:

:func:`c_comment`
    printable ASCII on one line, no ``/*``, ``*/``, ``??`` (trigraphs) or
    trailing backslash; a short hash of the original when anything changed.
:func:`md_text`
    one line of Markdown that renders as the text itself: every ASCII
    punctuation character backslash-escaped (no emphasis, link, image, raw
    HTML, entity or ``$`` math), invisible characters shown as ``<U+XXXX>``.
:func:`html_text`
    :func:`html.escape` with quotes, for element text and attribute values.
:func:`mpl_literal`
    ``$`` escaped, so matplotlib never starts mathtext; invisible characters
    shown as ``<U+XXXX>`` (no missing-glyph warnings).
:func:`one_line`
    one printable line for a terminal or a log (no escape sequences).

Characters that cannot be shown are written ``<U+XXXX>`` (their code point):
nothing is dropped silently, and distinct texts stay distinct.

Examples
--------
>>> c_comment("x */ int evil; /*")
'x * / int evil; / * #d427f208'
>>> print(md_text("<b>**bold**</b>"))
\\<b\\>\\*\\*bold\\*\\*\\<\\/b\\>
>>> print(mpl_literal("cost $x^2$"))
cost \\$x^2\\$
"""

from __future__ import annotations

import hashlib
import html
import string
import unicodedata

__all__ = ["c_comment", "md_text", "html_text", "mpl_literal", "one_line", "fingerprint",
           "C_COMMENT_MAX"]

#: Default :func:`c_comment` length (characters), hash included.
C_COMMENT_MAX = 80

#: Unicode categories never shown as themselves: controls, format (bidi overrides,
#: zero-width), line/paragraph separators, private use, surrogates, unassigned.
_INVISIBLE = frozenset({"Cc", "Cf", "Cs", "Co", "Cn", "Zl", "Zp"})
_MD_PUNCT = frozenset(string.punctuation)


def fingerprint(text: str) -> str:
    """Eight hex digits of the SHA-256 of ``text`` (UTF-8; lone surrogates kept).

    Examples
    --------
    >>> fingerprint("paper")
    '382635c9'
    """
    data = text.encode("utf-8", "surrogatepass")
    return hashlib.sha256(data).hexdigest()[:8]


def _code_point(ch: str) -> str:
    return f"<U+{ord(ch):04X}>"


def _visible(ch: str, *, ascii_only: bool) -> str:
    """``ch`` itself when it can be shown, else ``<U+XXXX>``."""
    if ascii_only:
        return ch if " " <= ch <= "~" else _code_point(ch)
    if ch == " " or unicodedata.category(ch) not in _INVISIBLE and not ch.isspace():
        return ch
    return _code_point(ch)


def c_comment(text: str, *, max_len: int = C_COMMENT_MAX) -> str:
    """``text`` as words for the inside of a C block comment, on one line.

    The result holds only printable ASCII (other characters, newlines
    included, become ``<U+XXXX>``), never ``*/`` or ``/*`` (a space is put
    between the two characters), never ``??`` (no trigraph such as ``??/``)
    and does not end in a backslash, so it cannot end the comment, splice
    the next line into it or start a preprocessor line.  When anything was
    changed, the text was cut to ``max_len`` (``...``) or it ends in ``*`` or
    ``/`` (which could join what follows), `` #`` and the :func:`fingerprint`
    of the original are appended, so that distinct texts stay distinct.

    Parameters
    ----------
    text
        Any string.
    max_len
        Longest result (at least 16), the hash included.

    Returns
    -------
    str

    Examples
    --------
    >>> c_comment("paper")
    'paper'
    >>> c_comment("a\\nb ??/ \\u00fc\\\\")
    'a<U+000A>b ? ?/ <U+00FC><U+005C> #cfa18d4b'
    >>> len(c_comment("k" * 500, max_len=40))
    40
    """
    if max_len < 16:
        raise ValueError(f"max_len: expected at least 16, got {max_len}")
    pieces: list[str] = []
    prev = ""
    for ch in text:
        piece = _visible(ch, ascii_only=True)
        if (prev, piece) in (("*", "/"), ("/", "*"), ("?", "?")):
            piece = " " + piece
        pieces.append(piece)
        prev = piece[-1]
    if pieces and pieces[-1] == "\\":
        pieces[-1] = _code_point("\\")
    out = "".join(pieces)
    if out == text and len(out) <= max_len and out[-1:] not in ("*", "/"):
        return out
    tag = " #" + fingerprint(text)
    if len(out) + len(tag) <= max_len:
        return out + tag
    room, kept = max_len - len(tag) - 3, []
    for piece in pieces:
        if len(piece) > room:
            break
        kept.append(piece)
        room -= len(piece)
    body = "".join(kept) + "..."
    return body + tag


def md_text(text: str) -> str:
    """``text`` as one line of Markdown (CommonMark, raw HTML on) that shows exactly ``text``.

    Every ASCII punctuation character is backslash-escaped, which CommonMark
    defines as the literal character: no emphasis, code, link, image,
    heading, list, table cell, raw HTML tag, entity or ``$...$`` math can
    start.  Newlines, controls and invisible format characters (such as bidi
    overrides) are shown as ``<U+XXXX>``.

    Examples
    --------
    >>> print(md_text("a_b [x](y)"))
    a\\_b \\[x\\]\\(y\\)
    >>> print(md_text("line\\nnext"))
    line\\<U\\+000A\\>next
    """
    out = []
    for ch in text:
        shown = _visible(ch, ascii_only=False)
        out.append("".join("\\" + c if c in _MD_PUNCT else c for c in shown))
    return "".join(out)


def html_text(text: str) -> str:
    """``text`` escaped for HTML element content and quoted attribute values.

    Examples
    --------
    >>> html_text('<img src=x onerror="alert(1)">')
    '&lt;img src=x onerror=&quot;alert(1)&quot;&gt;'
    """
    return html.escape(text, quote=True)


def mpl_literal(text: str, *, max_len: int = 120) -> str:
    """``text`` for a matplotlib title, label or legend entry, drawn as written.

    Matplotlib parses a string with an even number of unescaped ``$`` as
    mathtext; with every ``$`` written ``\\$`` none is unescaped, and outside
    math matplotlib draws ``\\$`` as ``$`` and every other backslash as
    itself.  Invisible characters (newlines stay: they break the line) are
    shown as ``<U+XXXX>``.  Text longer than ``max_len`` characters is cut and
    ends in ``…`` (a figure title has no room for more, and laying out a
    100 000-character title takes minutes).  Meant for the default renderer
    (``text.usetex`` off, as dsclab draws).

    Examples
    --------
    >>> mpl_literal("$\\\\frac{a}{$ \\\\x")
    '\\\\$\\\\frac{a}{\\\\$ \\\\x'
    >>> mpl_literal("bidi\\u202e")
    'bidi<U+202E>'
    >>> mpl_literal("n" * 500, max_len=8)
    'nnnnnnn…'
    """
    if len(text) > max_len:
        text = text[:max(max_len - 1, 0)] + "…"
    return "\n".join(one_line(line) for line in text.split("\n")).replace("$", r"\$")


def one_line(text: str) -> str:
    """``text`` on one printable line (terminal, log): no newline, escape sequence or control.

    Examples
    --------
    >>> one_line("red\\x1b[31m\\nnext")
    'red<U+001B>[31m<U+000A>next'
    """
    return "".join(_visible(ch, ascii_only=False) for ch in text)
