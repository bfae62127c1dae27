"""Build and run generated C code with the system compiler (no make needed).

:func:`build` compiles a directory written by :func:`dsclab.design.codegen.write`
into ``libdsc.so`` and, when present, the ``closed_loop`` harness;
:func:`run_harness` runs the harness and reads its CSV;
:func:`float_error` measures single- against double-precision code on a
scenario's run.

Examples
--------
>>> import tempfile
>>> from dsclab.design.codegen import render, write
>>> from dsclab.design.scenario import Scenario
>>> s = Scenario.paper().with_simulation(duration=0.01)
>>> with tempfile.TemporaryDirectory() as d:
...     _ = write(render(s, harness=True), d)
...     run_harness(build(d)).x1.shape
(3, 11)
"""

from __future__ import annotations

import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...design.codegen import render, write
from ...design.compile import find_compiler
from ...design.scenario import Scenario

__all__ = ["STRICT_CFLAGS", "EXTRA_CFLAGS", "Build", "HarnessRun", "build", "run_harness",
           "float_error", "FloatError", "CompilerMissing", "ns_per_call"]

#: The flags generated code must compile under without a warning.
STRICT_CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2")
#: Further warnings it is clean under too (each .c includes its header, float code casts).
EXTRA_CFLAGS = ("-Wmissing-prototypes", "-Wstrict-prototypes", "-Wshadow", "-Wconversion")


class CompilerMissing(RuntimeError):
    """No C compiler on this machine (set CC or install gcc)."""


@dataclass(frozen=True)
class Build:
    """What :func:`build` produced: the shared library and the harness (or None)."""

    directory: Path
    shared_object: Path
    harness: Path | None


def _cc() -> str:
    cc = find_compiler()
    if cc is None:
        raise CompilerMissing("no C compiler found (set CC or install gcc)")
    return cc


def _run(cmd) -> None:
    proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(map(str, cmd))} failed:\n{proc.stderr[-3000:]}")


def build(directory: str | Path, *, cflags=STRICT_CFLAGS + EXTRA_CFLAGS) -> Build:
    """Compile the generated sources in ``directory`` (library, and harness when present).

    The default flags are :data:`STRICT_CFLAGS` and :data:`EXTRA_CFLAGS`
    (``-Werror``: any warning fails the build).

    Raises
    ------
    CompilerMissing
        Without a C compiler.
    RuntimeError
        When the compiler fails (its message included).
    """
    d = Path(directory)
    cc = _cc()
    sources = [d / n for n in ("dsc_controller.c", "plant_rhs.c", "dsc_reference.c")
               if (d / n).exists()]
    lib = d / "libdsc.so"
    _run([cc, *cflags, "-fPIC", "-shared", *sources, "-o", lib, "-lm"])
    exe = None
    if (d / "closed_loop.c").exists():
        exe = d / "closed_loop"
        _run([cc, *cflags, d / "closed_loop.c", *sources, "-o", exe, "-lm"])
    return Build(d, lib, exe)


@dataclass(frozen=True)
class HarnessRun:
    """The CSV of one harness run, by signal (rows = components, columns = samples)."""

    t: np.ndarray
    x1: np.ndarray
    x2: np.ndarray
    x3: np.ndarray
    u: np.ndarray
    S1: np.ndarray
    ahat: np.ndarray
    path: Path

    def signals(self) -> dict:
        """Name → array, for comparisons."""
        return {"x1": self.x1, "x2": self.x2, "x3": self.x3, "u": self.u, "S1": self.S1,
                "ahat": self.ahat}


def run_harness(built: Build, csv: str | Path | None = None) -> HarnessRun:
    """Run ``built.harness`` (writing ``csv``, default next to it) and read the result."""
    if built.harness is None:
        raise ValueError("this build has no harness (generate with harness=True)")
    csv = Path(csv) if csv is not None else built.directory / "closed_loop.csv"
    proc = subprocess.run([str(built.harness), str(csv)], capture_output=True, text=True)
    if proc.returncode not in (0, 1):
        raise RuntimeError(f"harness failed ({proc.returncode}): {proc.stderr.strip()}")
    a = np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2).T
    return HarnessRun(a[0], a[1:4], a[4:6], a[6:8], a[8:10], a[10:13], a[13:17], csv)


@dataclass(frozen=True)
class FloatError:
    """Single- against double-precision generated code on one run.

    Attributes
    ----------
    max_abs : dict
        Signal → max |float − double| over the run.
    max_rel : dict
        Signal → ``max_abs`` over the signal's max |double|.
    duration : float
        Simulated time (s).
    """

    max_abs: dict
    max_rel: dict
    duration: float

    def report(self) -> str:
        """One line per signal."""
        units = {"x1": "m, m, rad", "x2": "rad/s", "x3": "A", "u": "V", "S1": "m, m, rad",
                 "ahat": "-"}
        lines = [f"float vs double generated code, {self.duration:g} s without disturbance:"]
        for k, v in self.max_abs.items():
            lines.append(f"  {k:5s} max |float - double| = {v:.3g} ({units[k]}), "
                         f"{self.max_rel[k]:.2g} of its max |value|")
        return "\n".join(lines)


def float_error(scenario: Scenario, *, discretization: str = "rk4",
                gains: str = "baked") -> FloatError:
    """Build and run the harness in double and in float; compare the traces.

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> e = float_error(Scenario.paper().with_simulation(duration=1.0))
    >>> e.max_abs["x1"] < 1e-3
    True
    """
    runs = {}
    with tempfile.TemporaryDirectory() as tmp:
        for real in ("double", "float"):
            d = Path(tmp, real)
            write(render(scenario, gains=gains, real=real, discretization=discretization,
                         harness=True), d)
            runs[real] = run_harness(build(d))
    a, b = runs["double"].signals(), runs["float"].signals()
    n = min(runs["double"].t.size, runs["float"].t.size)
    max_abs = {k: float(np.max(np.abs(b[k][:, :n] - a[k][:, :n]))) for k in a}
    max_rel = {k: max_abs[k] / max(float(np.max(np.abs(a[k][:, :n]))), 1e-300) for k in a}
    return FloatError(max_abs, max_rel, float(runs["double"].t[n - 1]))


_TIMING_DRIVER = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "@NAME@.h"
@ARRAYS@
int main(int argc, char **argv) {
  long n = argc > 1 ? atol(argv[1]) : 100000L, k;
  int rep, reps = argc > 2 ? atoi(argv[2]) : 5;
  const casadi_real *arg[@NAME@_SZ_ARG + 1];
  casadi_real *res[@NAME@_SZ_RES + 1];
  casadi_int iw[@NAME@_SZ_IW + 1];
  casadi_real w[@NAME@_SZ_W + 1];
  double sink = 0;
  struct timespec a, b;
@SETUP@
  for (rep = 0; rep < reps; ++rep) {
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (k = 0; k < n; ++k) {
      in0[0] += 1e-12;
      @NAME@(arg, res, iw, w, 0);
      sink += out0[0];
    }
    clock_gettime(CLOCK_MONOTONIC, &b);
    printf("%.3f\n", ((b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec)) / (double)n);
  }
  fprintf(stderr, "%g\n", sink);
  return 0;
}
"""


def ns_per_call(fn, args, *, calls: int = 100_000, repeat: int = 5) -> float:
    """Median wall time (ns) of one call of ``fn`` compiled with ``-O2``, measured in C.

    ``args`` are the input values (dense).  The first input's first entry moves
    by 1e-12 per call and the first output is accumulated, so no call can be
    hoisted out of the loop.

    Examples
    --------
    >>> import casadi as ca
    >>> x = ca.SX.sym('x', 2)
    >>> ns_per_call(ca.Function('f', [x], [ca.sin(x[0]) * x[1]]), [[0.5, 2.0]],
    ...             calls=1000, repeat=1) > 0
    True
    """
    import statistics

    import casadi as ca
    name = fn.name()
    cc = _cc()
    arrays, setup = [], []
    for i in range(fn.n_in()):
        v = np.asarray(ca.DM(args[i]).full(), dtype=float).ravel(order="F")
        if v.size == 0:
            v = np.zeros(1)
        arrays.append(f"static casadi_real in{i}[{v.size}] = {{"
                      + ", ".join(repr(float(x)) for x in v) + "};")
        setup.append(f"  arg[{i}] = in{i};")
    for i in range(fn.n_out()):
        arrays.append(f"static casadi_real out{i}[{max(fn.nnz_out(i), 1)}];")
        setup.append(f"  res[{i}] = out{i};")
    src = (_TIMING_DRIVER.replace("@NAME@", name).replace("@ARRAYS@", "\n".join(arrays))
           .replace("@SETUP@", "\n".join(setup)))
    with tempfile.TemporaryDirectory() as tmp:
        gen = ca.CodeGenerator(f"{name}.c", {"with_header": True})
        gen.add(fn)
        gen.generate(tmp + "/")
        Path(tmp, "driver.c").write_text(src)
        exe = Path(tmp, "driver")
        _run([cc, "-O2", "-I", tmp, Path(tmp, "driver.c"), Path(tmp, f"{name}.c"), "-o", exe,
              "-lm"])
        out = subprocess.run([str(exe), str(calls), str(repeat)], capture_output=True,
                             text=True, check=True).stdout
    return statistics.median(float(x) for x in out.split())
