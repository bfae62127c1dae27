"""``dsclab check``: run the registry of derivation checks and report the verdicts.

The checks live in the modules of the things they check (``check_eq11`` in
:mod:`dsclab.symbolic.error_surfaces`, ``check_remark4`` in
:mod:`dsclab.symbolic.virtual_control`, ...); importing the modules listed in
:data:`CHECK_MODULES` registers them in
:data:`dsclab.symbolic.checking.REGISTRY`.

Examples
--------
>>> reg = registry()
>>> 'eq36' in reg and 'remark4' in reg
True
>>> report = run_checks(only=['eq11'])
>>> report.results[0].verdict.value, report.ok, report.results[0].differences
('holds', True, ())

Each result is compared with its record in the reviewed file
``symbolic/expected.toml`` (:mod:`dsclab.symbolic.expected`): verdict,
condition and corrected form by symbolic equivalence, counterexample by its
numbers and by re-evaluating the claim there.  :attr:`CheckReport.ok` is
"no differences".
"""

from __future__ import annotations

import importlib
import json
import textwrap
import time
from dataclasses import dataclass
from typing import Callable, Iterable, Sequence

from pathlib import Path

from ...symbolic.checking import REGISTRY, CheckResult, CheckSpec, execute_check
from ...symbolic.expected import (EXPECTED_FILE, Difference, Expected, ExpectedFileError,
                                  compare, load_expected, write_expected)

__all__ = ["CHECK_MODULES", "CheckReport", "UnknownCheckError", "registry", "run_checks",
           "compare", "Difference", "Expected", "ExpectedFileError", "EXPECTED_FILE",
           "write_expected"]

#: Modules that define checks (imported to fill the registry), in paper order.
CHECK_MODULES = (
    "dsclab.symbolic.kinematics",
    "dsclab.symbolic.dynamics",
    "dsclab.symbolic.lagrangian",
    "dsclab.symbolic.actuator",
    "dsclab.symbolic.flatness",
    "dsclab.design.assumptions",
    "dsclab.symbolic.error_surfaces",
    "dsclab.symbolic.virtual_control",
    "dsclab.symbolic.assembly",
    "dsclab.symbolic.regressors",
    "dsclab.symbolic.boundary_layer",
    "dsclab.symbolic.lyapunov",
    "dsclab.symbolic.lyapunov_v2",
    "dsclab.symbolic.compact_sets",
    "dsclab.symbolic.stability",
    "dsclab.symbolic.remark6",
    "dsclab.design.agreement",
    "dsclab.design.units",
)


class UnknownCheckError(KeyError):
    """``--only`` named a check id that is not registered."""

    def __init__(self, unknown: Sequence[str], valid: Sequence[str]):
        self.unknown, self.valid = list(unknown), list(valid)
        super().__init__(f"unknown check id {', '.join(map(repr, unknown))}; valid ids: "
                         + ", ".join(valid))

    def __str__(self) -> str:
        return self.args[0]


def registry() -> dict[str, CheckSpec]:
    """Every registered check, in paper order (imports :data:`CHECK_MODULES`)."""
    for name in CHECK_MODULES:
        importlib.import_module(name)
    return dict(sorted(REGISTRY.items(), key=lambda kv: (kv[1].order, kv[0])))


@dataclass(frozen=True)
class CheckReport:
    """The results of one ``dsclab check`` run, compared with the expected file.

    ``orphans`` are the ids recorded in the expected file that no registered
    check has (filled for a full run only); each is a difference too.
    ``from_cache`` counts the results read from the check cache instead of
    computed; ``computed_seconds`` is the sum of the checks' own times (for a
    cached result, the time it took when it was computed), ``seconds`` the wall
    time of this run.

    Examples
    --------
    >>> CheckReport((), 0.0).ok
    True
    >>> CheckReport((), 0.0, orphans=('eq99',)).differences
    {'eq99': (Difference(field='record', expected='a registered check', got='none', note='the expected file has a record for an id no check has'),)}
    """

    results: tuple[CheckResult, ...]
    seconds: float
    orphans: tuple[str, ...] = ()
    expected_file: str = str(EXPECTED_FILE.name)
    compare_seconds: float = 0.0
    from_cache: int = 0
    computed_seconds: float = 0.0

    @property
    def differences(self) -> dict[str, tuple[Difference, ...]]:
        """Check id → its differences from the record, for every check that differs."""
        out = {r.id: tuple(r.differences) if r.differences is not None
               else (Difference("verdict", str(r.expect and r.expect.value), r.verdict.value),)
               for r in self.results if not r.as_expected}
        for cid in self.orphans:
            out[cid] = (Difference("record", "a registered check", "none",
                                   "the expected file has a record for an id no check has"),)
        return out

    @property
    def ok(self) -> bool:
        """True when no check differs from its record (and no record lacks a check)."""
        return not self.orphans and all(r.as_expected for r in self.results)

    @property
    def unexpected(self) -> list[CheckResult]:
        """The checks whose result differs from the recorded one."""
        return [r for r in self.results if not r.as_expected]

    def to_dict(self) -> dict:
        """JSON-ready: ``{"ok", "seconds", "compare_seconds", "from_cache",
        "computed_seconds", "expected_file", "checks":
        [per-check dicts, each with its "differences"], "records_without_check": [ids]}``."""
        return {"ok": self.ok, "seconds": round(self.seconds, 3),
                "compare_seconds": round(self.compare_seconds, 3),
                "from_cache": self.from_cache,
                "computed_seconds": round(self.computed_seconds, 3),
                "expected_file": self.expected_file,
                "checks": [r.to_dict() for r in self.results],
                "records_without_check": list(self.orphans)}

    def to_json(self) -> str:
        """:meth:`to_dict` as indented JSON text."""
        return json.dumps(self.to_dict(), indent=2, ensure_ascii=False)

    def to_table(self, *, width: int = 118) -> str:
        """Plain-text table: id, verdict, time, claim, then method, condition,
        corrected form, counterexample and evidence (wrapped).

        A check that differs from its record is marked ``!`` (``! expected
        <verdict>`` when the verdict differs) and gets, per differing field,
        ``expected: ...`` and ``got: ...`` lines; the summary names the checks
        that differ.
        """
        lines = [f"{'id':<18} {'verdict':<13} {'s':>6}  claim / method / evidence",
                 "-" * width]
        indent = " " * 41
        wrap = textwrap.TextWrapper(width=width, initial_indent=indent,
                                    subsequent_indent=indent + "  ")
        head = textwrap.TextWrapper(width=width, initial_indent="", subsequent_indent=indent)
        diffs = self.differences
        for r in self.results:
            mark = ""
            if r.id in diffs:
                mark = (f"  ! expected {r.expect.value}" if r.expect is not None
                        and r.expect != r.verdict else "  ! differs from the record")
            lines += head.wrap(f"{r.id:<18} {r.verdict.value:<13} {r.seconds:6.2f}  "
                               f"{r.claim}{mark}")
            parts = [("method", r.method)]
            if r.condition:
                parts.append(("condition", r.condition))
            if r.corrected:
                parts.append(("corrected", r.corrected))
            if r.counterexample:
                parts.append(("counterexample", ", ".join(
                    f"{k} = {v:.6g}" for k, v in r.counterexample.items())))
            parts.append(("evidence", r.evidence))
            for label, text in parts:
                lines += wrap.wrap(f"{label}: {text}")
            lines += _difference_lines(diffs.get(r.id, ()), wrap)
        for cid in self.orphans:
            lines += head.wrap(f"{cid:<18} {'-':<13} {'':>6}  (no registered check)  ! "
                               "differs from the record")
            lines += _difference_lines(diffs[cid], wrap)
        counts: dict[str, int] = {}
        for r in self.results:
            counts[r.verdict.value] = counts.get(r.verdict.value, 0) + 1
        lines.append("-" * width)
        lines.append(f"{len(self.results)} checks in {self.seconds:.1f} s"
                     + (f" ({self.from_cache} read from the check cache; computing them "
                        f"took {self.computed_seconds:.1f} s)" if self.from_cache else "")
                     + ": "
                     + ", ".join(f"{n} {v}" for v, n in counts.items())
                     + (f"; all as recorded in {self.expected_file}" if self.ok else
                        f"; {len(diffs)} differ from the records in {self.expected_file}: "
                        + ", ".join(diffs)))
        return "\n".join(lines)


def _difference_lines(diffs, wrap: textwrap.TextWrapper) -> list[str]:
    lines = []
    for d in diffs:
        lines += wrap.wrap(f"! {d.field} differs" + (f" ({d.note})" if d.note else ""))
        for label, text in (("expected: ", d.expected), ("got:      ", d.got)):
            inner = textwrap.TextWrapper(width=wrap.width,
                                         initial_indent=wrap.initial_indent + "    " + label,
                                         subsequent_indent=wrap.initial_indent + " " * 14)
            lines += inner.wrap(text) or [inner.initial_indent.rstrip()]
    return lines


def run_checks(*, only: Iterable[str] | None = None,
               progress: Callable[[CheckSpec], None] | None = None,
               expected: str | Path | None = None, compared: bool = True,
               cache: bool = True) -> CheckReport:
    """Run the registered checks (all, or the ids in ``only``) in paper order, and
    compare each with its record.

    Parameters
    ----------
    only
        Check ids to run (default: all).
    progress
        Called with each check's spec as it starts.
    expected
        The expected-results file (default: the shipped ``symbolic/expected.toml``).
    compared
        False: run the checks only (no file is read; every result's
        ``differences`` is None), e.g. to write a fresh expected file.
    cache
        Reuse the compared results of an earlier run with the same symbolic
        source, expected file and library versions, and keep the new ones
        (:mod:`~dsclab.verify.studies.check_cache`; :attr:`CheckReport.from_cache`
        counts the reused ones).  False: run every check (``dsclab check
        --no-cache``).  Runs with ``compared=False`` are never cached.

    Raises
    ------
    UnknownCheckError
        When ``only`` names an id that is not registered (the message lists the
        valid ids).
    ExpectedFileError
        When the expected file is missing or malformed (one line naming the
        file, the id and the field).
    """
    reg = registry()
    records = load_expected(EXPECTED_FILE if expected is None else Path(expected)) \
        if compared else {}
    orphans: tuple[str, ...] = ()
    if only is not None:
        only = list(only)
        unknown = [i for i in only if i not in reg]
        if unknown:
            raise UnknownCheckError(unknown, list(reg))
        reg = {k: v for k, v in reg.items() if k in set(only)}
    elif compared:
        orphans = tuple(cid for cid in records if cid not in reg)
    t0 = time.perf_counter()
    key = stored = None
    if cache and compared:
        from .check_cache import checks_key, load_cached_results
        key = checks_key(EXPECTED_FILE if expected is None else expected)
        stored = load_cached_results(key, registry())
    results, comparing, reused, fresh = [], 0.0, 0, False
    for spec in reg.values():
        if stored and spec.id in stored:
            results.append(stored[spec.id])
            reused += 1
            continue
        if progress is not None:
            progress(spec)
        result = execute_check(spec)
        t1 = time.perf_counter()
        results.append(result.compared(records.get(spec.id)) if compared else result)
        comparing += time.perf_counter() - t1
        fresh = True
    if key is not None and fresh:
        from .check_cache import store_results
        store_results(key, {**(stored or {}), **{r.id: r for r in results}},
                      expected_file=EXPECTED_FILE.name if expected is None else str(expected),
                      reg=registry())
    name = EXPECTED_FILE.name if expected is None else str(expected)
    return CheckReport(tuple(results), time.perf_counter() - t0, orphans, name, comparing,
                       from_cache=reused,
                       computed_seconds=sum(r.seconds for r in results))
