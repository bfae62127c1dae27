"""The results of ``dsclab check`` kept between runs, keyed by the symbolic source.

A check's result depends only on the code of the symbolic and design layers, the
expected-results file it is compared with and the versions of SymPy, CasADi and
NumPy: :func:`checks_key` hashes those
(:func:`~dsclab.verify.studies.result_cache.source_fingerprint`).  Editing any
file of ``symbolic/`` or ``design/`` (or the expected file, or upgrading SymPy)
gives a new key, so every check runs again.

The cache holds each compared result as its JSON record
(:meth:`CheckResult.to_dict` plus the LaTeX of its condition and corrected form,
which the report shows); it is read back as a :class:`CachedCheckResult`, a
:class:`~dsclab.symbolic.checking.CheckResult` whose formulas are text (no
string from the file is ever parsed or evaluated as a formula).  Every field of
every record is type-checked, and its claim and method must be those of the
registered check; a file that fails is ignored with a warning
(:func:`~dsclab.verify.studies.result_cache.read_cached`).  A check that ended in
``error`` is never cached, nor one registered by code outside the hashed packages
(:func:`cacheable`).  The key cannot see changes made in memory (a monkeypatched
function): run such code with ``run_checks(cache=False)`` / ``dsclab check --no-cache``.

Examples
--------
>>> from dsclab.symbolic.checking import CheckResult, Verdict
>>> r = CheckResult('x', 'c', 'm', Verdict.HOLDS, Verdict.HOLDS, 'e', differences=())
>>> rec = record_of_result(r)
>>> back = result_from_record(rec, claim='c', method='m')
>>> back.verdict.value, back.as_expected, back.to_dict() == r.to_dict()
('holds', True, True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from ...symbolic.checking import CheckResult, CheckSpec, Verdict
from ...symbolic.expected import Difference, parse_formula
from .formula_tex import latex
from .result_cache import (FINGERPRINT_PACKAGES, CacheRejected, read_cached, source_fingerprint,
                           write_cached)

__all__ = ["KIND", "CachedCheckResult", "cacheable", "checks_key", "record_of_result", "result_from_record",
           "load_cached_results", "store_results"]

#: The ``kind`` of the check results in the result cache.
KIND = "checks"


@dataclass(frozen=True)
class CachedCheckResult(CheckResult):
    """A :class:`CheckResult` read from the cache: its formulas as the text they were written as.

    ``condition_formula``/``corrected_formula`` are ``sympy.sstr`` of the
    expressions, ``condition_latex``/``corrected_latex`` their LaTeX (what
    :func:`~dsclab.verify.report.notebook.check_record` shows);
    ``condition_expr``/``corrected_expr`` are read back from the formula text by
    the expected file's safe parser (:func:`~dsclab.symbolic.expected.parse_formula`,
    nothing is evaluated), for :func:`~dsclab.symbolic.expected.write_expected`.
    """

    condition_formula: str | None = None
    corrected_formula: str | None = None
    condition_latex: str | None = None
    corrected_latex: str | None = None

    def to_dict(self) -> dict:
        """As :meth:`CheckResult.to_dict`, with the formulas as cached."""
        data = super().to_dict()
        data["condition_formula"] = self.condition_formula
        data["corrected_formula"] = self.corrected_formula
        return data


def cacheable(spec: CheckSpec) -> bool:
    """Whether ``spec``'s result may be cached: its function is dsclab's own, in a package
    whose files the key hashes (a check registered by other code, e.g. a test, never is).

    Examples
    --------
    >>> cacheable(CheckSpec('z', 'claim', 'm', 0, lambda: None))
    False
    """
    module = getattr(spec.func, "__module__", "") or ""
    return module.startswith(tuple(f"dsclab.{pkg}." for pkg in FINGERPRINT_PACKAGES))


def checks_key(expected: str | Path) -> str:
    """The cache key of the check results compared with the file ``expected``."""
    return source_fingerprint(extra=[b"checks compared with\0", Path(expected).read_bytes()])


def record_of_result(result: CheckResult) -> dict:
    """The JSON record of ``result`` kept in the cache (``to_dict`` plus its LaTeX)."""
    data = result.to_dict()
    for key in ("condition", "corrected"):
        expr = getattr(result, f"{key}_expr", None)
        tex = getattr(result, f"{key}_latex", None)
        if tex is None and expr is not None:
            tex = latex(expr)
        if tex is not None:
            data[f"{key}_latex"] = tex
    return data


def _text(rec: Mapping, key: str, *, optional: bool = True) -> str | None:
    value = rec.get(key)
    if value is None and optional:
        return None
    if not isinstance(value, str):
        raise CacheRejected(f"{rec.get('id')!r}: {key} is not text")
    return value


def _number(value: Any, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise CacheRejected(f"{what} is not a number")
    return float(value)


def result_from_record(rec: Any, *, claim: str, method: str) -> CachedCheckResult:
    """The :class:`CachedCheckResult` of a cached record, validated field by field.

    ``claim`` and ``method`` are the registered check's: a record that names
    others was written by other code and is rejected.

    Raises
    ------
    CacheRejected
        For a record that is not what :func:`record_of_result` writes.

    Examples
    --------
    >>> rec = {'id': 'x', 'claim': 'c', 'method': 'm', 'verdict': 'maybe'}
    >>> result_from_record(rec, claim='c', method='m')
    Traceback (most recent call last):
    ...
    dsclab.verify.studies.result_cache.CacheRejected: 'x': verdict 'maybe' is not a verdict
    """
    if not isinstance(rec, dict):
        raise CacheRejected("a record is not a JSON object")
    cid = _text(rec, "id", optional=False)
    if rec.get("claim") != claim or rec.get("method") != method:
        raise CacheRejected(f"{cid!r}: claim or method differs from the registered check")
    try:
        verdict = Verdict(rec.get("verdict"))
        expect = None if rec.get("expected") is None else Verdict(rec.get("expected"))
    except ValueError:
        raise CacheRejected(f"{cid!r}: verdict {rec.get('verdict')!r} is not a verdict") from None
    if verdict is Verdict.ERROR:
        raise CacheRejected(f"{cid!r}: a check that failed is never cached")
    cex = rec.get("counterexample")
    if cex is not None:
        if not isinstance(cex, dict):
            raise CacheRejected(f"{cid!r}: counterexample is not a table")
        cex = {str(k): _number(v, f"{cid!r}: counterexample {k}") for k, v in cex.items()}
    diffs = rec.get("differences")
    if not isinstance(diffs, list):
        raise CacheRejected(f"{cid!r}: differences is not a list")
    differences = []
    for d in diffs:
        if not isinstance(d, dict) or set(d) != {"field", "expected", "got", "note"} \
                or not all(isinstance(v, str) for v in d.values()):
            raise CacheRejected(f"{cid!r}: a difference is not {{field, expected, got, note}}")
        differences.append(Difference(d["field"], d["expected"], d["got"], d["note"]))
    seconds = _number(rec.get("seconds"), f"{cid!r}: seconds")
    if not math.isfinite(seconds) or seconds < 0:
        raise CacheRejected(f"{cid!r}: seconds is not a duration")
    exprs = {}
    for key in ("condition", "corrected"):   # the expected file's own safe parser
        text = _text(rec, f"{key}_formula")
        try:
            exprs[key] = None if text is None else parse_formula(text, where=f"[{cid}].{key}")
        except Exception as exc:
            raise CacheRejected(f"{cid!r}: {key}_formula: {exc}") from None
    return CachedCheckResult(
        cid, claim, method, verdict, expect, _text(rec, "evidence", optional=False),
        condition=_text(rec, "condition"), counterexample=cex,
        corrected=_text(rec, "corrected"), seconds=seconds,
        condition_expr=exprs["condition"], corrected_expr=exprs["corrected"],
        differences=tuple(differences),
        condition_formula=_text(rec, "condition_formula"),
        corrected_formula=_text(rec, "corrected_formula"),
        condition_latex=_text(rec, "condition_latex"),
        corrected_latex=_text(rec, "corrected_latex"))


def load_cached_results(key: str, reg: Mapping[str, CheckSpec]) -> dict[str, CachedCheckResult]:
    """The cached results under ``key`` of the checks in ``reg`` (id → result; {} when none).

    A record for an id that is not registered is left out; a file with any
    invalid record is ignored as a whole (with a warning).  The results read are
    kept in memory while the file stays the same (size and modification time),
    so the report's many small runs parse it once.
    """
    from .result_cache import cache_path
    path = cache_path(KIND, key)
    try:
        st = path.stat() if path is not None else None
    except OSError:
        st = None
    memo_key = None if st is None else (key, st.st_size, st.st_mtime_ns, tuple(reg))
    if memo_key is not None and memo_key in _MEMO:
        return dict(_MEMO[memo_key])

    def validate(payload):
        if not isinstance(payload, dict) or not isinstance(payload.get("results"), dict):
            raise CacheRejected("no 'results' table")
        out = {}
        for cid, rec in payload["results"].items():
            if cid in reg and cacheable(reg[cid]):
                res = result_from_record(rec, claim=reg[cid].claim, method=reg[cid].method)
                if res.id != cid:
                    raise CacheRejected(f"the record under {cid!r} is for {res.id!r}")
                out[cid] = res
        return out
    found = read_cached(KIND, key, validate=validate) or {}
    if memo_key is not None and found:
        _MEMO.clear()   # one file at a time: the newest
        _MEMO[memo_key] = dict(found)
    return found


_MEMO: dict = {}


def store_results(key: str, results: Mapping[str, CheckResult], *, expected_file: str,
                  reg: Mapping[str, CheckSpec] | None = None) -> Path | None:
    """Cache ``results`` (id → compared result) under ``key``; failed checks are left out,
    and so are those of ``reg`` (the registry) that are not :func:`cacheable`."""
    records = {cid: record_of_result(r) for cid, r in results.items()
               if r.verdict is not Verdict.ERROR and r.differences is not None
               and (reg is None or (cid in reg and cacheable(reg[cid])))}
    return write_cached(KIND, key, {"results": records},
                        inputs={"expected_file": expected_file,
                                "hashed": "files of dsclab.symbolic and dsclab.design, the "
                                          "expected file, SymPy/CasADi/NumPy versions"})
