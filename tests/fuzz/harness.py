"""Run one fuzz case through ``dsclab.verify.cli.main`` and classify how it ended.

The contract of issue 12 (item 8): every input ends in exactly one of

* exit 0 with finite outputs (every ``.npz`` array, ``.json`` number and ``.csv``
  field written under the case's directory, and the numbers printed on stdout);
* exit 1 with a divergence or integrator message, and for ``simulate`` a partial
  trace (``trace_partial.npz``) and a ``summary.json`` that records it (a run bad
  at its very first sample has no finite part: its summary records t = 0);
* exit 2 with exactly one non-empty line on stderr;

never a traceback, never an internal error (exit 3), never a hang.  A case runs
in-process under a ``SIGALRM`` timer (it interrupts Python code; a hang inside C
code is caught by the :mod:`faulthandler` backstop, which dumps the stacks and
ends the test process, and by the subprocess cases of ``test_process_fuzz.py``).

Each :class:`Outcome` carries a reproducer: the argv and the scenario text.
"""

from __future__ import annotations

import contextlib
import faulthandler
import io
import json
import math
import os
import re
import signal
import sys
import tempfile
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["Case", "Outcome", "run_case", "OK_CLASSES"]

#: Outcome classes that keep the contract; every other class is a violation.
OK_CLASSES = ("exit0-finite", "exit1-diverged", "exit1-study", "exit2-one-line",
              "exit130", "exit141")

_TRACEBACK = "Traceback (most recent call last)"
_EXIT1_MESSAGE = re.compile(r"diverged at t =|integrator \S+ failed")
_NONFINITE_WORD = re.compile(r"(?<![\w.])[-+]?(nan|inf|infinity)(?![\w])", re.IGNORECASE)
#: extra seconds after the SIGALRM timeout before faulthandler ends the process
_BACKSTOP = 120.0


class CaseTimeout(BaseException):
    """Raised by the SIGALRM handler; a BaseException so ``main``'s ``except Exception`` lets it out."""


@dataclass(frozen=True)
class Case:
    """One input: an argv (``{dir}`` and ``{scenario}`` are filled in) and a scenario file.

    ``scenario`` is the file's bytes (written to ``{dir}/scenario.toml``) or None.
    ``timeout`` bounds the case in seconds.  ``expect`` optionally restricts the
    allowed exit statuses (e.g. ``(2,)`` for work that must be refused before it
    starts).
    """

    id: str
    argv: tuple[str, ...]
    scenario: bytes | None = None
    timeout: float = 20.0
    expect: tuple[int, ...] | None = None
    note: str = ""
    files: tuple[tuple[str, bytes], ...] = ()

    def reproducer(self) -> str:
        """The argv as a shell line, and the scenario text (shortened when huge)."""
        argv = " ".join(_quote(a) for a in self.argv)
        text = f"dsclab {argv}"
        if self.scenario is not None:
            body = self.scenario
            if len(body) > 1500:
                body = body[:1200] + f"\n... ({len(self.scenario)} bytes in all) ...".encode()
            text += ("\n--- {scenario} = scenario.toml (repr of the bytes if not UTF-8) ---\n"
                     + _show(body))
        for name, body in self.files:
            text += f"\n--- {{dir}}/{name} ---\n" + _show(body[:1500])
        return text


def _quote(arg: str) -> str:
    return arg if re.fullmatch(r"[\w@%+=:,./{}-]+", arg) else repr(arg)


def _show(body: bytes) -> str:
    try:
        return body.decode("utf-8")
    except UnicodeDecodeError:
        return repr(body)


@dataclass
class Outcome:
    """How a case ended: ``status`` (None for a timeout or an escaped exception) and its class."""

    case: Case
    status: int | None
    klass: str
    detail: str
    seconds: float
    stdout: str = ""
    stderr: str = ""
    warnings: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.klass in OK_CLASSES

    def message(self) -> str:
        """A failure message: the class, the detail, the reproducer, the captured stderr."""
        err = self.stderr if len(self.stderr) < 4000 else self.stderr[-4000:]
        return (f"fuzz case {self.case.id}: {self.klass} (exit {self.status}, "
                f"{self.seconds:.2f} s): {self.detail}\nreproducer:\n{self.case.reproducer()}"
                f"\n--- stderr ---\n{err}")

    def to_dict(self) -> dict:
        return {"id": self.case.id, "status": self.status, "class": self.klass,
                "detail": self.detail, "seconds": round(self.seconds, 3),
                "argv": list(self.case.argv),
                "scenario": None if self.case.scenario is None else _show(self.case.scenario[:2000]),
                "stderr_first_line": next((ln for ln in self.stderr.splitlines() if ln.strip()), ""),
                "warnings": self.warnings, "note": self.case.note}


@contextlib.contextmanager
def _captured_fds():
    """Redirect fds 1 and 2 (C-level output, e.g. SUNDIALS' messages) to temporary files."""
    saved, files = {}, {}
    try:
        for fd in (1, 2):
            sys.stdout.flush() if fd == 1 else sys.stderr.flush()
            files[fd] = tempfile.TemporaryFile()
            saved[fd] = os.dup(fd)
            os.dup2(files[fd].fileno(), fd)
        yield files
    finally:
        for fd, orig in saved.items():
            os.dup2(orig, fd)
            os.close(orig)


def _read(f) -> str:
    f.seek(0)
    return f.read().decode("utf-8", "replace")


def _alarm(signum, frame):  # pragma: no cover - only on a hang
    raise CaseTimeout()


def run_case(case: Case, workdir: Path, *, backstop_file=None) -> Outcome:
    """Run ``case`` in ``workdir`` (its cwd, ``{dir}``) and classify the result.

    Parameters
    ----------
    case
        The input.
    workdir
        An empty directory of its own (relative default ``--out`` land here).
    backstop_file
        A file with a ``fileno`` that :func:`faulthandler.dump_traceback_later`
        writes the stacks to if the case hangs in C code past its timeout.
    """
    from dsclab.verify.cli import main

    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    scen = workdir / "scenario.toml"
    if case.scenario is not None:
        scen.write_bytes(case.scenario)
    for name, body in case.files:
        (workdir / name).parent.mkdir(parents=True, exist_ok=True)
        (workdir / name).write_bytes(body)
    argv = [a.replace("{dir}", str(workdir)).replace("{scenario}", str(scen)) for a in case.argv]

    py_out, py_err = io.StringIO(), io.StringIO()
    status: int | None = None
    escaped: BaseException | None = None
    escaped_tb = ""
    timed_out = False
    old_cwd = os.getcwd()
    old_handler = signal.signal(signal.SIGALRM, _alarm)
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught, _captured_fds() as fds:
        warnings.simplefilter("always")   # recorded, neither errors nor printed
        if backstop_file is not None:
            faulthandler.dump_traceback_later(case.timeout + _BACKSTOP, exit=True,
                                              file=backstop_file)
        try:
            os.chdir(workdir)
            signal.setitimer(signal.ITIMER_REAL, case.timeout)
            with contextlib.redirect_stdout(py_out), contextlib.redirect_stderr(py_err):
                try:
                    status = main(argv)
                except SystemExit as exc:     # argparse: what the console script would exit with
                    code = exc.code
                    if code is None:
                        status = 0
                    elif isinstance(code, int):
                        status = code
                    else:
                        print(code, file=sys.stderr)
                        status = 1
        except CaseTimeout:
            timed_out = True
        except BaseException as exc:  # noqa: BLE001 - the point is to see anything escape
            import traceback
            escaped, escaped_tb = exc, traceback.format_exc()
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, old_handler)
            if backstop_file is not None:
                faulthandler.cancel_dump_traceback_later()
            os.chdir(old_cwd)
            sys.stdout.flush()
            sys.stderr.flush()
        fd_out, fd_err = _read(fds[1]), _read(fds[2])
        for f in fds.values():
            f.close()
    seconds = time.perf_counter() - t0
    stdout = py_out.getvalue() + fd_out
    stderr = py_err.getvalue() + fd_err
    warned = [f"{w.category.__name__}: {' '.join(str(w.message).split())[:200]}" for w in caught]
    if isinstance(escaped, KeyboardInterrupt):
        raise escaped
    klass, detail = _classify(case, argv, workdir, status, stdout, stderr, timed_out,
                              escaped, escaped_tb)
    return Outcome(case, status, klass, detail, seconds, stdout, stderr + escaped_tb, warned)


def _classify(case, argv, workdir, status, stdout, stderr, timed_out, escaped, escaped_tb):
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    if timed_out:
        return "timeout", f"no exit within {case.timeout:g} s"
    if escaped is not None:
        last = escaped_tb.strip().splitlines()[-1] if escaped_tb.strip() else repr(escaped)
        return "escaped-exception", f"an exception left main(): {last}"
    if _TRACEBACK in stderr:
        return "traceback", "a traceback on stderr"
    if status == 3:
        return "exit3-internal", lines[-1] if lines else "exit 3"
    if case.expect is not None and status not in case.expect:
        return "unexpected-status", f"expected exit {case.expect}, got {status}"
    if status == 2:
        if len(lines) != 1:
            return "exit2-lines", f"{len(lines)} non-empty stderr lines (expected 1)"
        return "exit2-one-line", lines[0]
    if status == 0:
        bad = _nonfinite_outputs(workdir, stdout)
        if bad:
            return "exit0-nonfinite", "; ".join(bad[:5])
        return "exit0-finite", ""
    if status == 1:
        command = next((a for a in argv if not a.startswith("-")), "")
        if command in ("simulate", "paper"):
            if not _EXIT1_MESSAGE.search(stderr):
                return "exit1-message", "no divergence or integrator message on stderr"
            partial = list(workdir.rglob("trace_partial.npz"))
            if not partial and not _fails_at_start(workdir):
                return "exit1-no-partial", "no trace_partial.npz written"
            bad = [b for p in partial for b in _nonfinite_npz(p)]
            if bad:
                return "exit1-partial-nonfinite", "; ".join(bad[:5])
            return "exit1-diverged", lines[-1] if lines else ""
        if not lines:
            return "exit1-silent", "exit 1 with nothing on stderr"
        return "exit1-study", lines[-1]
    if status in (130, 141):
        return f"exit{status}", ""
    return "bad-status", f"exit status {status!r} is not one of EXIT_STATUSES"


def _fails_at_start(workdir: Path) -> bool:
    """A run whose first sample is already bad has no finite part: its summary says t = 0."""
    for summary in workdir.rglob("summary.json"):
        data = json.loads(summary.read_text())
        event = data.get("diverged") or data.get("integrator_failed") or {}
        if event.get("time") == 0.0:
            return True
    return False


def _nonfinite_npz(path: Path) -> list[str]:
    bad = []
    try:
        with np.load(path, allow_pickle=False) as data:
            for key in data.files:
                arr = data[key]
                if arr.dtype.kind in "fc" and not np.all(np.isfinite(arr)):
                    bad.append(f"{path.name}[{key}] has {int(np.sum(~np.isfinite(arr)))} "
                               "non-finite values")
    except Exception as exc:  # noqa: BLE001
        bad.append(f"{path.name} unreadable: {type(exc).__name__}: {exc}")
    return bad


def _nonfinite_json(path: Path) -> list[str]:
    found: list[str] = []

    def constant(name):
        found.append(name)
        return float(name.replace("Infinity", "inf"))
    try:
        json.loads(path.read_text(encoding="utf-8"), parse_constant=constant)
    except Exception as exc:  # noqa: BLE001
        return [f"{path.name} unreadable: {type(exc).__name__}: {exc}"]
    return [f"{path.name} has {', '.join(sorted(set(found)))}"] if found else []


def _nonfinite_csv(path: Path) -> list[str]:
    import csv
    bad = []
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    for row in rows:
        diverged = row.get("diverged") not in (None, "", "0", "0.0", "False")
        for key, val in row.items():
            if key == "diverged_time" or diverged:
                continue        # a diverged run's metrics are NaN by design (its flag says so)
            try:
                x = float(val)
            except (TypeError, ValueError):
                continue
            if not math.isfinite(x):
                bad.append(f"{path.name} row {row.get('index', '?')} {key} = {val}")
                break
    return bad


def _nonfinite_outputs(workdir: Path, stdout: str) -> list[str]:
    bad = []
    for p in sorted(workdir.rglob("*")):
        if not p.is_file():
            continue
        if p.suffix == ".npz":
            bad += _nonfinite_npz(p)
        elif p.suffix == ".json":
            bad += _nonfinite_json(p)
        elif p.suffix == ".csv":
            bad += _nonfinite_csv(p)
    m = _NONFINITE_WORD.search(stdout)
    if m:
        line = next(ln for ln in stdout.splitlines() if m.group(0) in ln)
        bad.append(f"stdout shows {m.group(0)!r}: {line.strip()[:160]}")
    return bad
