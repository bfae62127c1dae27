"""Fuzz cases that need a real process (issue 12, item 8): ``slow``.

A hang inside C code (a compiler, SUNDIALS, a blocking ``open``) is not
interrupted by the in-process SIGALRM timer, and an unbudgeted allocation could
take the test process down; these cases run ``python -m dsclab.verify.cli`` as
a subprocess with a timeout (the hang is killed and reported) and an address
space limit, under the same contract as the in-process cases.
"""

from __future__ import annotations

import os
import re
import resource
import subprocess
import sys
from pathlib import Path

import pytest

from .cases import base_text, work_size_cases
from .harness import Case

pytestmark = pytest.mark.slow

#: Address-space limit of a subprocess case (bytes): a missing budget ends in
#: MemoryError (a traceback or exit 3 below), not in the machine swapping.
MEMORY_LIMIT = 4 << 30


def _limits():  # pragma: no cover - runs in the child
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))


def _run(case: Case, workdir: Path, *, env=None, stdout=subprocess.PIPE, close_stdout=False,
         stdin=None):
    workdir.mkdir(parents=True, exist_ok=True)
    scen = workdir / "scenario.toml"
    if case.scenario is not None:
        scen.write_bytes(case.scenario)
    for name, body in case.files:
        (workdir / name).write_bytes(body)
    argv = [a.replace("{dir}", str(workdir)).replace("{scenario}", str(scen))
            for a in case.argv]
    cmd = [sys.executable, "-m", "dsclab.verify.cli", *argv]
    base_env = dict(os.environ if env is None else env)
    base_env.pop("DSCLAB_TRACEBACK", None)
    if close_stdout:
        r, w = os.pipe()
        os.close(r)             # the reader is gone before the first byte: EPIPE
        try:
            proc = subprocess.run(cmd, stdout=w, stderr=subprocess.PIPE, cwd=workdir,
                                  env=base_env, timeout=case.timeout, preexec_fn=_limits)
        finally:
            os.close(w)
        return proc.returncode, "", proc.stderr.decode("utf-8", "replace")
    try:
        proc = subprocess.run(cmd, stdout=stdout, stderr=subprocess.PIPE, cwd=workdir,
                              env=base_env, timeout=case.timeout, preexec_fn=_limits,
                              stdin=stdin)
    except subprocess.TimeoutExpired:
        pytest.fail(f"fuzz case {case.id}: timeout: no exit within {case.timeout:g} s\n"
                    f"reproducer:\n{case.reproducer()}", pytrace=False)
    return (proc.returncode, (proc.stdout or b"").decode("utf-8", "replace"),
            proc.stderr.decode("utf-8", "replace"))


def _check(case, status, stderr, outcome_table, *, allowed=(0, 1, 2)):
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    klass = "ok"
    if "Traceback (most recent call last)" in stderr:
        klass = "traceback"
    elif status == 3:
        klass = "exit3-internal"
    elif status < 0:
        klass = f"killed-by-signal-{-status}"
    elif status not in allowed:
        klass = "unexpected-status"
    elif status == 2 and len(lines) != 1:
        klass = "exit2-lines"
    outcome_table.append({"id": case.id, "status": status, "class": klass if klass != "ok"
                          else f"process-exit{status}", "part": "slow-process",
                          "detail": lines[-1][:300] if lines else "", "seconds": 0.0,
                          "argv": list(case.argv)})
    if klass != "ok":
        pytest.fail(f"fuzz case {case.id}: {klass} (exit {status}, allowed {allowed})\n"
                    f"reproducer:\n{case.reproducer()}\n--- stderr ---\n{stderr[-3000:]}",
                    pytrace=False)


_SIM = ("simulate", "--scenario", "{scenario}", "--out", "{dir}/out", "--progress", "off")


@pytest.mark.parametrize("case", [Case(c.id, c.argv, c.scenario, 60.0, c.expect, c.note,
                                       c.files) for c in work_size_cases()], ids=lambda c: c.id)
def test_work_size_is_refused_first(case, tmp_path, outcome_table):
    status, _, stderr = _run(case, tmp_path)
    _check(case, status, stderr, outcome_table, allowed=case.expect or (0, 1, 2))


def test_dev_zero_as_scenario(tmp_path, outcome_table):
    if not Path("/dev/zero").exists():
        pytest.skip("no /dev/zero on this system")
    case = Case("process-dev-zero", ("simulate", "--scenario", "/dev/zero", "--out",
                                     "{dir}/out"), timeout=60.0)
    status, _, stderr = _run(case, tmp_path)
    _check(case, status, stderr, outcome_table, allowed=(2,))


def test_fifo_as_scenario(tmp_path, outcome_table):
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    case = Case("process-fifo", ("simulate", "--scenario", str(fifo), "--out", "{dir}/out"),
                timeout=60.0, note="a named pipe nobody writes: must not block")
    status, _, stderr = _run(case, tmp_path)
    _check(case, status, stderr, outcome_table, allowed=(2,))


@pytest.mark.parametrize("argv", [("--help",), ("simulate", "--help"),
                                  ("check", "--only", "eq36"),
                                  ("simulate", "--scenario", "{scenario}", "--out", "{dir}/out")],
                         ids=lambda a: "-".join(re.sub(r"\W", "", x) for x in a)[:40])
def test_closed_stdout_pipe(argv, tmp_path, outcome_table):
    case = Case("process-closed-pipe-" + "-".join(argv)[:40], argv, base_text(), timeout=120.0)
    status, _, stderr = _run(case, tmp_path, close_stdout=True)
    _check(case, status, stderr, outcome_table, allowed=(141,))


def test_home_unset(tmp_path, outcome_table):
    env = {k: v for k, v in os.environ.items() if k not in ("HOME", "DSCLAB_CACHE_DIR",
                                                              "XDG_CACHE_HOME")}
    case = Case("process-home-unset", _SIM, base_text(), timeout=180.0)
    status, _, stderr = _run(case, tmp_path, env=env)
    _check(case, status, stderr, outcome_table, allowed=(0,))


@pytest.mark.parametrize("kind", ["a-file", "under-a-file", "nul-free-unwritable"])
def test_unusable_cache_dir(kind, tmp_path, outcome_table):
    (tmp_path / "afile").write_text("x\n")
    where = {"a-file": tmp_path / "afile", "under-a-file": tmp_path / "afile" / "cache",
             "nul-free-unwritable": Path(os.devnull) / "cache"}[kind]
    env = dict(os.environ, DSCLAB_CACHE_DIR=str(where))
    case = Case(f"process-cache-{kind}", _SIM, base_text(), timeout=180.0,
                note=f"DSCLAB_CACHE_DIR={where}")
    status, _, stderr = _run(case, tmp_path, env=env)
    _check(case, status, stderr, outcome_table, allowed=(0, 2))
