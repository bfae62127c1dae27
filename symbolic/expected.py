"""What ``dsclab check`` expects of each check, read from ``symbolic/expected.toml``.

The expected results live in their own reviewed file, not next to the checks
they judge.  One table per check id::

    [eq14-h2]
    verdict = "holds if"                                     # required
    condition = "S11 > -S12**2*k1*v_r - 1/(k1*v_r)"          # SymPy syntax
    condition_text = "S11 > ... along the trajectory; ..."   # prose, optional
    corrected = "Eq(Xi1, ...)"                               # SymPy syntax (misprints)
    corrected_text = "..."                                   # prose, optional

    [eq14-h2.counterexample]                                 # symbol name -> number
    S11 = -1.0
    k1 = 1.0

:func:`compare` judges a :class:`~dsclab.symbolic.checking.CheckResult`
against its record field by field (verdict; condition and corrected form by
symbolic equivalence, :mod:`dsclab.symbolic.equivalence`; counterexample by its
numbers *and* by re-evaluating the claim there).  :func:`write_expected` writes
the file for a set of results, so a developer can regenerate it and review
the diff.

Formula strings are parsed with SymPy's parser in a namespace of the
project's symbols and SymPy's own classes and functions only; a string with
quotes, ``__``, ``;``, a Python keyword or more than 4000 characters is refused.

Examples
--------
>>> expected_for('eq11').verdict.value
'holds'
>>> parse_formula('S11 > -1/(k1*v_r)', where='demo.condition').rhs
-1/(k1*v_r)
"""

from __future__ import annotations

import keyword
import math
import re
import tokenize
import tomllib
import types
from dataclasses import dataclass, field
from functools import lru_cache
from io import StringIO
from pathlib import Path
from typing import Iterable, Mapping

import sympy as sp
from sympy.logic.boolalg import Boolean
from sympy.parsing.sympy_parser import parse_expr

from . import signals, symbols
from .checking import CheckResult, Verdict
from .equivalence import equivalent_conditions, equivalent_forms

__all__ = ["EXPECTED_FILE", "HEADER", "Expected", "Difference", "ExpectedFileError",
           "parse_formula", "formula_text", "load_expected", "expected_for", "compare", "record_of",
           "expected_toml", "write_expected"]

#: The reviewed file of expected results, shipped with the package.
EXPECTED_FILE = Path(__file__).with_name("expected.toml")

#: The comment that opens the file (kept by :func:`write_expected`).
HEADER = """\
# Expected results of `dsclab check`, one table per check id: the verdict and, where the
# check has one, the condition, the corrected form and the counterexample. This file is
# reviewed: change it only with the evidence that the new result is right. Regenerate it
# with `dsclab check --write-expected FILE` and review the diff. `condition` and
# `corrected` are SymPy formulas, compared by symbolic equivalence; `*_text` is the prose;
# a counterexample is re-evaluated against the claim. See README, "Expected results".
"""

_FIELDS = ("verdict", "condition", "condition_text", "corrected", "corrected_text",
           "counterexample")
_MAX_CHARS = 4000
_FORBIDDEN = ("__", ";", "lambda", "import", "'", '"', "\\")
#: SymPy names that evaluate strings, do I/O or change global state: not in the namespace.
_DENIED = {"sympify", "S", "var", "symbols", "evaluate", "lambdify", "parse_expr", "preview",
           "test", "doctest", "init_printing", "init_session", "interactive", "pprint",
           "pprint_use_unicode", "pprint_try_use_unicode", "print_gtk", "print_tree",
           "textplot", "source", "ask", "refine"}
_TOLERANCE = dict(rel_tol=1e-9, abs_tol=1e-12)


class ExpectedFileError(ValueError):
    """The expected-results file is missing, does not parse or has a bad entry."""


@lru_cache(maxsize=1)
def _namespaces() -> tuple[dict, dict]:
    """(local, global) dicts of the parser: project symbols by name, SymPy's public API."""
    glob = {k: v for k, v in sp.__dict__.items()
            if not k.startswith("_") and k not in _DENIED and not k.startswith("plot")
            and not isinstance(v, types.ModuleType)}
    local = {}
    for mod in (symbols, signals):
        for value in vars(mod).values():
            if isinstance(value, sp.Symbol):
                local[value.name] = value
    return local, glob


def _short(text: str, limit: int = 160) -> str:
    """``repr`` of ``text`` cut to ``limit`` characters (one line, for messages)."""
    shown = repr(text)
    return shown if len(shown) <= limit else shown[:limit - 5] + "...'"


def formula_text(expr: sp.Basic) -> str:
    """``expr`` in SymPy syntax on one line (:func:`sympy.sstr`, matrices without newlines).

    Examples
    --------
    >>> formula_text(sp.Matrix([[1], [sp.Symbol('x')]]))
    'Matrix([[1],[x]])'
    """
    return sp.sstr(expr).replace("\n", "")


def parse_formula(text: str, *, where: str) -> sp.Basic:
    """Parse a SymPy-syntax formula of the expected file, safely.

    Names of the project's symbols (:mod:`dsclab.symbolic.symbols`,
    :mod:`dsclab.symbolic.signals`) get those symbols, SymPy's names its
    constants, classes and functions (a SymPy function's name that is not
    called, such as ``zeta`` alone, is a symbol), any other name a real
    ``Symbol`` (a ``Function`` when called).

    Parameters
    ----------
    text
        The formula, as :func:`sympy.sstr` prints it.
    where
        ``file: [id].field``, for the error message.

    Raises
    ------
    ExpectedFileError
        One line naming ``where`` and what is wrong.

    Examples
    --------
    >>> parse_formula('Eq(h2, 1/(1 + k1*v_r*S11))', where='x').lhs.is_real
    True
    >>> try:
    ...     parse_formula('__import__("os")', where='f: [x].condition')
    ... except ExpectedFileError as exc:
    ...     print(exc)
    f: [x].condition: refused: contains '__'
    """
    if not isinstance(text, str):
        raise ExpectedFileError(f"{where}: expected a string, got {type(text).__name__}")
    if len(text) > _MAX_CHARS:
        raise ExpectedFileError(f"{where}: refused: longer than {_MAX_CHARS} characters")
    for bad in _FORBIDDEN:
        if bad in text:
            raise ExpectedFileError(f"{where}: refused: contains {bad!r}")
    local, glob = _namespaces()
    local = dict(local)
    try:
        tokens = list(tokenize.generate_tokens(StringIO(text).readline))
    except (tokenize.TokenError, SyntaxError) as exc:
        raise ExpectedFileError(f"{where}: cannot parse {_short(text)}: {exc}") from None
    for tok, nxt in zip(tokens, tokens[1:] + tokens[-1:]):
        if tok.type != tokenize.NAME:
            continue
        name = tok.string
        if keyword.iskeyword(name) and name not in ("True", "False"):
            raise ExpectedFileError(f"{where}: refused: the Python keyword {name!r}")
        if name in ("True", "False"):
            continue
        called = nxt.type == tokenize.OP and nxt.string == "("
        if name in local:
            if called and isinstance(local[name], sp.Symbol):
                local[name] = sp.Function(name)        # a signal applied: h1(S11, ...)
            continue
        if name not in glob:
            local[name] = sp.Function(name) if called else sp.Symbol(name, real=True)
        elif not called and not isinstance(glob[name], sp.Basic):
            local[name] = sp.Symbol(name, real=True)   # 'zeta', 'gamma' used as a symbol
    try:
        expr = parse_expr(text, local_dict=local, global_dict=glob)
    except Exception as exc:  # noqa: BLE001 - any parser failure is a bad entry
        msg = " ".join(str(exc).split()) or type(exc).__name__
        raise ExpectedFileError(f"{where}: cannot parse {_short(text)}: {msg}") from None
    if isinstance(expr, bool):
        expr = sp.true if expr else sp.false
    if isinstance(expr, sp.MatrixBase):
        expr = sp.ImmutableMatrix(expr)
    elif isinstance(expr, tuple):
        expr = sp.Tuple(*expr)
    if not isinstance(expr, sp.Basic):
        raise ExpectedFileError(f"{where}: {_short(text)} is not a SymPy formula")
    return expr


@dataclass(frozen=True)
class Expected:
    """The expected result of one check (a record of ``expected.toml``).

    ``condition`` and ``corrected`` are SymPy-syntax strings, parsed on
    construction into ``condition_expr`` / ``corrected_expr``.

    Examples
    --------
    >>> rec = Expected('x', Verdict.HOLDS_IF, condition='a > b')
    >>> rec.condition_expr
    a > b
    >>> try:
    ...     Expected('x', Verdict.HOLDS_IF, condition='a >')
    ... except ExpectedFileError as exc:
    ...     print(exc)
    [x].condition: cannot parse 'a >': invalid syntax (<string>, line 1)
    """

    id: str
    verdict: Verdict
    condition: str | None = None
    corrected: str | None = None
    counterexample: Mapping[str, float] | None = None
    condition_text: str | None = None
    corrected_text: str | None = None
    condition_expr: sp.Basic | None = field(default=None, compare=False, repr=False)
    corrected_expr: sp.Basic | None = field(default=None, compare=False, repr=False)
    where: str = field(default="", compare=False, repr=False)

    def __post_init__(self):
        at = f"{self.where}: " if self.where else ""
        if self.condition is not None and self.condition_expr is None:
            expr = parse_formula(self.condition, where=f"{at}[{self.id}].condition")
            if not isinstance(expr, Boolean):
                raise ExpectedFileError(f"{at}[{self.id}].condition: {self.condition!r} is "
                                        "not a condition (a relational, And/Or of them)")
            object.__setattr__(self, "condition_expr", expr)
        if self.corrected is not None and self.corrected_expr is None:
            object.__setattr__(self, "corrected_expr",
                               parse_formula(self.corrected, where=f"{at}[{self.id}].corrected"))


@dataclass(frozen=True)
class Difference:
    """One field of a check whose result differs from its record.

    Examples
    --------
    >>> str(Difference('verdict', 'holds', 'refuted'))
    'verdict: expected holds, got refuted'
    """

    field: str
    expected: str
    got: str
    note: str = ""

    def __str__(self) -> str:
        return (f"{self.field}: expected {self.expected}, got {self.got}"
                + (f" ({self.note})" if self.note else ""))

    def to_dict(self) -> dict:
        """``{"field", "expected", "got", "note"}``."""
        return {"field": self.field, "expected": self.expected, "got": self.got,
                "note": self.note}


def _record(cid: str, rec, where: str) -> Expected:
    at = f"{where}: [{cid}]"
    if not isinstance(rec, dict) or "verdict" not in rec:
        raise ExpectedFileError(f"{at}: expected a table with a 'verdict'")
    unknown = sorted(set(rec) - set(_FIELDS))
    if unknown:
        raise ExpectedFileError(f"{at}: unknown key {unknown[0]!r}; valid keys: "
                                + ", ".join(_FIELDS))
    try:
        verdict = Verdict(rec["verdict"])
    except (ValueError, TypeError):
        raise ExpectedFileError(f"{at}.verdict: expected one of "
                                + ", ".join(v.value for v in Verdict)
                                + f", got {rec['verdict']!r}") from None
    for key in _FIELDS[1:5]:
        if key in rec and not isinstance(rec[key], str):
            raise ExpectedFileError(f"{at}.{key}: expected a string, got "
                                    f"{type(rec[key]).__name__}")
    cex = rec.get("counterexample")
    if cex is not None:
        if not isinstance(cex, dict):
            raise ExpectedFileError(f"{at}.counterexample: expected a table of name = number, "
                                    f"got {type(cex).__name__}")
        for name, value in cex.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ExpectedFileError(f"{at}.counterexample.{name}: expected a number, got "
                                        f"{value!r}")
        cex = {k: float(v) for k, v in cex.items()}
    return Expected(cid, verdict, rec.get("condition"), rec.get("corrected"), cex,
                    rec.get("condition_text"), rec.get("corrected_text"), where=where)


def _parse(text: str, where: str) -> dict[str, Expected]:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ExpectedFileError(f"{where}: not valid TOML: {exc}") from None
    return {cid: _record(cid, rec, where) for cid, rec in data.items()}


@lru_cache(maxsize=8)
def _load(path: Path, stamp: tuple[int, int]) -> dict[str, Expected]:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ExpectedFileError(f"{path}: cannot read the expected results: {exc}") from None
    return _parse(text, str(path))


def load_expected(path: str | Path = EXPECTED_FILE) -> dict[str, Expected]:
    """Every record of ``path``, by check id (re-read when the file changes).

    Raises
    ------
    ExpectedFileError
        One line naming the file, the id and the field that is wrong.

    Examples
    --------
    >>> load_expected()['eq14-h2'].verdict.value
    'holds if'
    """
    path = Path(path)
    try:
        st = path.stat()
    except OSError as exc:
        raise ExpectedFileError(f"{path}: cannot read the expected results: "
                                f"{exc.strerror or exc}") from None
    return _load(path, (st.st_mtime_ns, st.st_size))


def expected_for(cid: str) -> Expected | None:
    """The expected record of check ``cid`` in the shipped file (None when it has none)."""
    return load_expected().get(cid)


# --------------------------------------------------------------------------
# comparison
# --------------------------------------------------------------------------

def _show(expr) -> str:
    return "none" if expr is None else formula_text(expr)


def _prose(text) -> str | None:
    return None if text is None else " ".join(str(text).replace("\u2212", "-").split())


def _formula_field(name: str, want_expr, want_text, got_expr, got_text, equivalent):
    """The difference of a condition / corrected form, or None."""
    if want_expr is None and got_expr is None:      # prose only: compared as normalised text
        if _prose(want_text) == _prose(got_text):
            return None
        return Difference(name, want_text or "none", got_text or "none",
                          f"no formula on either side; the {name} text differs")
    if want_expr is None or got_expr is None:
        return Difference(name, _show(want_expr), _show(got_expr),
                          "only one side has a formula")
    same = equivalent(got_expr, want_expr)
    if same:
        return None
    note = same.how + ("" if not same.point else " at " + ", ".join(
        f"{k} = {v:.6g}" for k, v in same.point.items()))
    return Difference(name, _show(want_expr), _show(got_expr), note)


def _cex_text(cex) -> str:
    return "none" if cex is None else "{" + ", ".join(f"{k} = {v!r}" for k, v in cex.items()) + "}"


def _close(a, b) -> bool:
    try:
        return math.isclose(float(a), float(b), **_TOLERANCE)
    except (TypeError, ValueError):
        return False


def _refutes(result: CheckResult, point) -> bool | None:
    if result.refutes is None:
        return None
    try:
        return bool(result.refutes(dict(point)))
    except Exception:  # noqa: BLE001 - a point the claim cannot be evaluated at
        return False


def _counterexample_field(want, result: CheckResult):
    got = result.counterexample
    if want is None and got is None:
        return None
    if want is None or got is None:
        return Difference("counterexample", _cex_text(want), _cex_text(got),
                          "only one side has a counterexample")
    same = set(want) == set(got) and all(_close(want[k], got[k]) for k in want)
    still = _refutes(result, want)
    if not same:
        new = _refutes(result, got)
        note = "" if new is None else ("the new counterexample refutes the claim" if new else
                                       "the new counterexample does not refute the claim")
        if still is False:
            note += ("; " if note else "") + "the recorded counterexample no longer refutes the claim"
        return Difference("counterexample", _cex_text(want), _cex_text(got), note)
    if still is False:
        return Difference("counterexample", _cex_text(want), _cex_text(got),
                          "the recorded counterexample no longer refutes the claim")
    return None


def compare(expected: Expected | None, result: CheckResult) -> tuple[Difference, ...]:
    """Every field where ``result`` differs from its record ``expected``.

    - ``verdict``: equal;
    - ``condition`` / ``corrected``: when both sides have a formula, by
      :func:`~dsclab.symbolic.equivalence.equivalent_conditions` /
      :func:`~dsclab.symbolic.equivalence.equivalent_forms`; a formula on one
      side only is a difference; with no formula on either side the prose
      (``condition_text`` vs the result's ``condition``) is compared after
      normalising whitespace and the Unicode minus;
    - ``counterexample``: the same names and numbers (relative 1e-9, absolute
      1e-12), and, when the check supplies ``refutes``, the recorded point must
      still violate the claim;
    - no record at all: one difference, field ``record``.

    Examples
    --------
    >>> from dsclab.symbolic.checking import CheckResult
    >>> r = CheckResult('d', 'c', 'm', Verdict.HOLDS_IF, None, 'e', condition='x > 1',
    ...                 condition_expr=sp.Symbol('x') > 1)
    >>> compare(Expected('d', Verdict.HOLDS_IF, condition='2*x > 2'), r)
    ()
    >>> (d,) = compare(Expected('d', Verdict.HOLDS_IF, condition='x > 2'), r)
    >>> d.field, d.expected, d.got, d.note.split(' at ')[0]
    ('condition', 'x > 2', 'x > 1', 'the truth values differ (got True, expected False)')
    """
    if expected is None:
        return (Difference("record", "a record in the expected file", "none",
                           "the check has no expected result; regenerate with "
                           "--write-expected and review"),)
    out = []
    if expected.verdict != result.verdict:
        out.append(Difference("verdict", expected.verdict.value, result.verdict.value))
    for diff in (
            _formula_field("condition", expected.condition_expr, expected.condition_text,
                           result.condition_expr, result.condition, equivalent_conditions),
            _formula_field("corrected", expected.corrected_expr, expected.corrected_text,
                           result.corrected_expr, result.corrected, equivalent_forms),
            _counterexample_field(expected.counterexample, result)):
        if diff is not None:
            out.append(diff)
    return tuple(out)


# --------------------------------------------------------------------------
# writing
# --------------------------------------------------------------------------

_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def _toml_str(text: str) -> str:
    out = []
    for ch in text:
        if ch == "\\":
            out.append("\\\\")
        elif ch == '"':
            out.append('\\"')
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_key(key: str) -> str:
    return key if _BARE.match(key) else _toml_str(key)


def _toml_float(value: float) -> str:
    value = float(value)
    if math.isnan(value):
        return "nan"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return repr(value)


def record_of(result: CheckResult) -> Expected:
    """The record that says "expect exactly this result".

    Examples
    --------
    >>> r = CheckResult('d', 'c', 'm', Verdict.REFUTED, None, 'e', counterexample={'x': 0.5})
    >>> record_of(r).counterexample
    {'x': 0.5}
    """
    cond = None if result.condition_expr is None else formula_text(result.condition_expr)
    corr = None if result.corrected_expr is None else formula_text(result.corrected_expr)
    cex = None
    if result.counterexample is not None:
        cex = {}
        for k, v in result.counterexample.items():
            try:
                cex[str(k)] = float(v)
            except (TypeError, ValueError):
                raise ExpectedFileError(f"[{result.id}].counterexample.{k}: {v!r} is not a "
                                        "number; the check must give numbers") from None
    return Expected(result.id, result.verdict, cond, corr, cex, result.condition,
                    result.corrected)


def expected_toml(records: Iterable[Expected], *, header: str = HEADER) -> str:
    """The TOML text of ``records`` (strings escaped, floats by ``repr`` so they round-trip).

    Examples
    --------
    >>> print(expected_toml([Expected('d-1', Verdict.REFUTED, counterexample={'a/b': 0.1})],
    ...                     header=''))
    [d-1]
    verdict = "refuted"
    <BLANKLINE>
    [d-1.counterexample]
    "a/b" = 0.1
    <BLANKLINE>
    """
    lines = [header.rstrip("\n")] if header else []
    for rec in records:
        if lines:
            lines.append("")
        lines.append(f"[{_toml_key(rec.id)}]")
        lines.append(f"verdict = {_toml_str(rec.verdict.value)}")
        for key in ("condition", "condition_text", "corrected", "corrected_text"):
            value = getattr(rec, key)
            if value is not None:
                lines.append(f"{key} = {_toml_str(value)}")
        if rec.counterexample is not None:
            lines.append("")
            lines.append(f"[{_toml_key(rec.id)}.counterexample]")
            lines += [f"{_toml_key(k)} = {_toml_float(v)}" for k, v in rec.counterexample.items()]
    return "\n".join(lines) + "\n"


def write_expected(path: str | Path, results: Iterable[CheckResult]) -> tuple[Difference, ...]:
    """Write the expected file for ``results`` and read it back.

    Raises
    ------
    ExpectedFileError
        When a result cannot be recorded (a counterexample value that is not a
        number); nothing is written then.

    Returns
    -------
    tuple of Difference
        What the file read back fails to reproduce (empty when the round trip
        is exact), each ``field`` prefixed with the check id.

    Examples
    --------
    >>> import tempfile
    >>> r = CheckResult('d', 'c', 'm', Verdict.HOLDS_IF, None, 'e', condition='x > 1',
    ...                 condition_expr=sp.Symbol('x') > 1)
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     write_expected(Path(tmp) / 'e.toml', [r])
    ()
    """
    results = list(results)
    text = expected_toml([record_of(r) for r in results])
    path = Path(path)
    back = _parse(text, str(path))            # a record that cannot be read back: not written
    path.write_text(text, encoding="utf-8")
    return tuple(Difference(f"{r.id}.{d.field}", d.expected, d.got, d.note)
                 for r in results for d in compare(back.get(r.id), r))
