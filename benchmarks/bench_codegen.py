#!/usr/bin/env python
"""Benchmark: one ``dsc_controller_step`` call in generated C, against the same step from Python.

In one process:

1. ``dsclab.design.codegen.render`` for the paper's scenario (baked gains, double,
   for each discretization), written to a temporary directory; lines of C and
   floating-point operations per call (``operation_count``);
2. a C driver (written here, compiled with ``-O2`` together with the generated
   source) calls ``dsc_controller_step`` ``--calls`` times (default 10⁶) in a loop,
   feeding ``xc_next`` back and moving the reference a little every call so no call
   can be hoisted; ``clock_gettime(CLOCK_MONOTONIC)`` around the loop; repeated
   ``--repeat`` times, median reported in ns per call;
3. the same step from Python: the CasADi Function (virtual machine) called with
   NumPy arrays, and the compiled library through ``casadi.external`` — what a
   user would otherwise run — median µs per call over ``--py-calls`` calls;
4. a table with the ratios and the target (a step well under 1 µs here).

Run ``python benchmarks/bench_codegen.py --help`` for the options.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

_DRIVER = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "dsc_controller.h"

int main(int argc, char **argv) {
  long n = argc > 1 ? atol(argv[1]) : 1000000L, k;
  int rep, reps = argc > 2 ? atoi(argv[2]) : 5, i;
  double x1[3] = {1.5, 1.5, 1.5707963267948966}, x2[2] = {0.1, 0.2}, x3[2] = {0.3, 0.4};
  double ref[6] = {2.0, 2.0, 0.0, 0.5, 0.0, 0.0}, xc[8] = {0}, xn[8], u[2], sink = 0;
  const double *arg[dsc_controller_step_SZ_ARG];
  double *res[dsc_controller_step_SZ_RES];
  long long iw[dsc_controller_step_SZ_IW + 1];
  double w[dsc_controller_step_SZ_W + 1];
  struct timespec a, b;
  for (i = 0; i < dsc_controller_step_SZ_RES; ++i) res[i] = 0;
  arg[0] = x1; arg[1] = x2; arg[2] = x3; arg[3] = ref; arg[4] = xc;
  res[0] = u; res[1] = xn;
  for (rep = 0; rep < reps; ++rep) {
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (k = 0; k < n; ++k) {
      ref[0] += 1e-7; ref[1] -= 1e-7;
      dsc_controller_step(arg, res, iw, w, 0);
      for (i = 0; i < 8; ++i) xc[i] = xn[i];
      sink += u[0];
    }
    clock_gettime(CLOCK_MONOTONIC, &b);
    printf("%.3f\n", ((b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec)) / (double)n);
  }
  fprintf(stderr, "sink %g\n", sink);
  return 0;
}
"""


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--calls", type=int, default=1_000_000, help="C calls per repetition")
    p.add_argument("--repeat", type=int, default=7, help="C repetitions (median reported)")
    p.add_argument("--py-calls", type=int, default=20_000, help="Python calls per variant")
    p.add_argument("--json", type=Path, default=None, help="also write the figures as JSON")
    return p.parse_args(argv)


def _python_us(fn, args, n):
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(n // 5):
            fn(*args)
        times.append((time.perf_counter() - t0) / (n // 5) * 1e6)
    return statistics.median(times)


def main(argv=None) -> int:
    args = parse_args(argv)
    import casadi as ca
    import numpy as np

    from dsclab.design import Scenario
    from dsclab.design.codegen import render, write
    from dsclab.design.discrete import controller_step_function
    from dsclab.verify.sim.cbuild import build
    from dsclab.design.compile import find_compiler

    cc = find_compiler()
    if cc is None:
        print("no C compiler: nothing to benchmark", file=sys.stderr)
        return 1
    s = Scenario.paper()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for disc in ("euler", "rk4"):
            d = Path(tmp, disc)
            gen = render(s, discretization=disc)
            write(gen, d)
            lib = build(d).shared_object
            (d / "bench.c").write_text(_DRIVER)
            exe = d / "bench"
            subprocess.run([cc, "-std=c99", "-O2", "-I", str(d), str(d / "bench.c"),
                            str(d / "dsc_controller.c"), "-o", str(exe), "-lm"], check=True)
            out = subprocess.run([str(exe), str(args.calls), str(args.repeat)],
                                 capture_output=True, text=True, check=True).stdout
            c_ns = statistics.median(float(v) for v in out.split())
            x = [np.array([1.5, 1.5, 1.5707963267948966]), np.array([0.1, 0.2]),
                 np.array([0.3, 0.4]), np.array([2.0, 2.0, 0, 0.5, 0, 0]), np.zeros(8)]
            vm = controller_step_function(discretization=disc, gains=s.gains.vector(),
                                          h=s.simulation.dt)
            ext = ca.external("dsc_controller_step", str(lib))
            vm_us = _python_us(vm, x, args.py_calls)
            ext_us = _python_us(ext, x, args.py_calls)
            st = gen.stats["step"]
            rows.append({"discretization": disc, "c_ns_per_step": c_ns,
                         "python_vm_us_per_step": vm_us, "python_external_us_per_step": ext_us,
                         "ratio_vm_over_c": vm_us * 1e3 / c_ns,
                         "ratio_external_over_c": ext_us * 1e3 / c_ns,
                         "flops": st["flops"], "transcendental": st["transcendental"],
                         "n_instructions": st["n_instructions"],
                         "lines_dsc_controller_c": gen.lines()["dsc_controller.c"],
                         "lines_all_c": sum(gen.lines().values())})
    print(f"dsc_controller_step, paper gains baked, double, {args.calls} C calls x "
          f"{args.repeat} (median), {args.py_calls} Python calls")
    print(f"{'step':6s} {'C ns/call':>10s} {'CasADi VM us':>13s} {'external us':>12s} "
          f"{'VM/C':>7s} {'ext/C':>7s} {'flops':>6s} {'ns/flop':>8s} {'C lines':>8s}")
    for r in rows:
        print(f"{r['discretization']:6s} {r['c_ns_per_step']:10.1f} "
              f"{r['python_vm_us_per_step']:13.2f} {r['python_external_us_per_step']:12.2f} "
              f"{r['ratio_vm_over_c']:7.0f} {r['ratio_external_over_c']:7.0f} {r['flops']:6d} "
              f"{r['c_ns_per_step'] / r['flops']:8.3f} {r['lines_dsc_controller_c']:8d}")
    worst = max(r["c_ns_per_step"] for r in rows)
    print(f"target: a step well under 1 us -> worst {worst:.0f} ns "
          f"({'met' if worst < 1000 else 'NOT met'}); a 1 kHz loop leaves "
          f"{100 * (1 - worst * 1e-9 / 1e-3):.3f} % of the period free on this machine")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
