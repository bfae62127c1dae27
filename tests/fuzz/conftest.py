"""Fixtures of the fuzz suite: the case runner, the outcome table, the figure stub.

Every case's outcome is collected in a session-wide table; at the end of the
run it is written as ``fuzz-outcomes.json`` in pytest's base temporary
directory and summarized in the terminal report (counts per outcome class,
then every case that broke the contract).
"""

from __future__ import annotations

import collections
import json
import sys
import tempfile
from pathlib import Path

import pytest

from .harness import run_case

_TABLE: list[dict] = []


@pytest.fixture(scope="session")
def outcome_table(tmp_path_factory):
    """The list every case's outcome (a dict) is appended to; written as JSON at the end."""
    path = tmp_path_factory.getbasetemp() / "fuzz-outcomes.json"
    yield _TABLE
    path.write_text(json.dumps(_TABLE, indent=1) + "\n", encoding="utf-8")
    _TABLE_PATH.append(path)


_TABLE_PATH: list = []


@pytest.fixture
def no_figures(monkeypatch):
    """Skip fig2/fig3 (3 s of matplotlib layout per run); the str-* cases draw them for real."""
    import dsclab.verify.report.figures as figures
    monkeypatch.setattr(figures, "save_figures", lambda *args, **kwargs: {})


@pytest.fixture
def fuzz(outcome_table, tmp_path):
    """``fuzz(case)``: run one case in its own directory, record it, fail with its reproducer."""
    def run(case, *, part: str):
        workdir = Path(tempfile.mkdtemp(prefix="case-", dir=tmp_path))
        outcome = run_case(case, workdir, backstop_file=sys.__stderr__)
        row = outcome.to_dict()
        row["part"] = part
        outcome_table.append(row)
        if not outcome.ok:
            pytest.fail(outcome.message(), pytrace=False)
        return outcome
    return run


def pytest_terminal_summary(terminalreporter):
    if not _TABLE:
        return
    tr = terminalreporter
    counts = collections.Counter(r["class"] for r in _TABLE)
    seconds = collections.defaultdict(float)
    for r in _TABLE:
        seconds[r["part"]] += r["seconds"]
    tr.section("fuzz outcomes")
    tr.write_line(f"{len(_TABLE)} cases ("
                  + ", ".join(f"{p}: {s:.1f} s in main()" for p, s in sorted(seconds.items()))
                  + ")")
    for klass, n in counts.most_common():
        tr.write_line(f"  {klass:26s} {n:5d}")
    bad = [r for r in _TABLE if r["class"] not in _OK and not r["class"].startswith("process-exit")]
    for r in bad:
        tr.write_line(f"  VIOLATION {r['class']:22s} {r['id']}: {r['detail'][:160]}")
    if _TABLE_PATH:
        tr.write_line(f"outcome table: {_TABLE_PATH[0]}")


from .harness import OK_CLASSES as _OK  # noqa: E402
