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
>>> report.results[0].verdict.value, report.ok
('holds', True)
"""

from __future__ import annotations

import importlib
import json
import textwrap
import time
from dataclasses import dataclass
from typing import Callable, Iterable, Sequence

from ...symbolic.checking import REGISTRY, CheckResult, CheckSpec, run_check

__all__ = ["CHECK_MODULES", "CheckReport", "UnknownCheckError", "registry", "run_checks"]

#: Modules that define checks (imported to fill the registry), in paper order.
CHECK_MODULES = (
    "dsclab.symbolic.kinematics",
    "dsclab.symbolic.dynamics",
    "dsclab.symbolic.lagrangian",
    "dsclab.symbolic.actuator",
    "dsclab.design.assumptions",
    "dsclab.symbolic.error_surfaces",
    "dsclab.symbolic.virtual_control",
    "dsclab.symbolic.regressors",
    "dsclab.symbolic.boundary_layer",
    "dsclab.symbolic.lyapunov",
    "dsclab.symbolic.stability",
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
    """The results of one ``dsclab check`` run.

    Examples
    --------
    >>> CheckReport((), 0.0).ok
    True
    """

    results: tuple[CheckResult, ...]
    seconds: float

    @property
    def ok(self) -> bool:
        """True when every verdict is the one recorded in the registry."""
        return all(r.as_expected for r in self.results)

    @property
    def unexpected(self) -> list[CheckResult]:
        """The checks whose verdict differs from the recorded expectation."""
        return [r for r in self.results if not r.as_expected]

    def to_dict(self) -> dict:
        """JSON-ready: ``{"ok", "seconds", "checks": [per-check dicts]}``."""
        return {"ok": self.ok, "seconds": round(self.seconds, 3),
                "checks": [r.to_dict() for r in self.results]}

    def to_json(self) -> str:
        """:meth:`to_dict` as indented JSON text."""
        return json.dumps(self.to_dict(), indent=2, ensure_ascii=False)

    def to_table(self, *, width: int = 118) -> str:
        """Plain-text table: id, verdict, time, claim, then method, condition,
        corrected form, counterexample and evidence (wrapped).

        Verdicts that differ from the registry's expectation are marked ``!``.
        """
        lines = [f"{'id':<18} {'verdict':<13} {'s':>6}  claim / method / evidence",
                 "-" * width]
        indent = " " * 41
        wrap = textwrap.TextWrapper(width=width, initial_indent=indent,
                                    subsequent_indent=indent + "  ")
        head = textwrap.TextWrapper(width=width, initial_indent="", subsequent_indent=indent)
        for r in self.results:
            mark = "" if r.as_expected else f"  ! expected {r.expect.value}"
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
        counts: dict[str, int] = {}
        for r in self.results:
            counts[r.verdict.value] = counts.get(r.verdict.value, 0) + 1
        lines.append("-" * width)
        lines.append(f"{len(self.results)} checks in {self.seconds:.1f} s: "
                     + ", ".join(f"{n} {v}" for v, n in counts.items())
                     + ("; all as recorded" if self.ok else
                        f"; {len(self.unexpected)} differ from the recorded verdict: "
                        + ", ".join(r.id for r in self.unexpected)))
        return "\n".join(lines)


def run_checks(*, only: Iterable[str] | None = None,
               progress: Callable[[CheckSpec], None] | None = None) -> CheckReport:
    """Run the registered checks (all, or the ids in ``only``) in paper order.

    Raises
    ------
    UnknownCheckError
        When ``only`` names an id that is not registered (the message lists the
        valid ids).
    """
    reg = registry()
    if only is not None:
        only = list(only)
        unknown = [i for i in only if i not in reg]
        if unknown:
            raise UnknownCheckError(unknown, list(reg))
        reg = {k: v for k, v in reg.items() if k in set(only)}
    t0 = time.perf_counter()
    results = []
    for spec in reg.values():
        if progress is not None:
            progress(spec)
        results.append(run_check(spec))
    return CheckReport(tuple(results), time.perf_counter() - t0)
