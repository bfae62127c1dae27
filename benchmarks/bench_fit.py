#!/usr/bin/env python
"""Benchmark: the exact Jacobian of ``dsclab fit`` against central finite differences.

On the paper scenario (60 s, RK4 at 1 ms with the disturbance: the stated step), for
the 15 default free parameters of the fit, at the stated constants (time offset 0.3 ms):

- the exact Jacobian of the ~1 200 weighted residuals: forward sensitivities
  integrated with the state (two passes of 8 directions through the compiled step);
- central differences of the same residuals: 2 × 15 residual evaluations, the
  alternative a user of ``scipy.optimize.least_squares`` would otherwise get
  (``jac='2-point'`` needs 15, ``'3-point'`` 30);
- one residual evaluation (what every trial point of the optimizer costs);
- the per-call cost of a compiled chunk through CasADi's Python call and through its
  zero-copy buffer (the fit uses the buffer: its runs make thousands of short calls).

Medians over ``--repeat`` warm calls, and their ratios.  Run
``python benchmarks/bench_fit.py --help``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np
from dsclab.design.scenario import Scenario
from dsclab.verify.studies.fit.hypotheses import Hypothesis
from dsclab.verify.studies.fit.model import _NA, _NQ, DIRECTIONS, _Fast
from dsclab.verify.studies.fit.parameters import ParameterSet
from dsclab.verify.studies.fit.residuals import Panels
from dsclab.verify.studies.fit.solve import Problem


def _median(f, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=3, help="warm calls per method")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    args = p.parse_args(argv)
    s = Scenario.load("paper")
    ps = ParameterSet.for_scenario(s)
    pb = Problem(s, Hypothesis("rk4-1ms-noise", "rk4", 0.001, True), ps, Panels.paper())
    th = ps.stated.copy()
    # off the 1 ms grid: at a grid point the sample's time derivative has a kink (the
    # interpolation is linear between steps), and a central difference straddles it
    th[ps.offset_column] = 3e-4
    k = [0]

    def fresh():                       # a new θ each call: the problem caches the last one
        k[0] += 1
        return th + k[0] * 1e-12 * ps.scale

    pb.evaluate(fresh(), jacobian=True)        # warm: load the compiled library
    exact = _median(lambda: pb.evaluate(fresh(), jacobian=True), args.repeat)
    nominal = _median(lambda: pb.evaluate(fresh(), jacobian=False), args.repeat)

    def central():
        x = fresh()
        cols = []
        for j in range(len(ps)):
            e = 1e-4 * ps.scale[j]
            up, dn = x.copy(), x.copy()
            up[j] += e
            dn[j] -= e
            cols.append((pb.evaluate(up, jacobian=False).r
                         - pb.evaluate(dn, jacobian=False).r) / (2 * e))
        return np.column_stack(cols)
    fd_time = _median(central, max(1, args.repeat // 2))
    J = pb.evaluate(th, jacobian=True).J
    fd = central()
    rel = float(np.max(np.linalg.norm(J - fd, axis=0) / np.linalg.norm(fd, axis=0)))
    fn = pb.model.lib["fit_nom1"]
    z, q, T = np.zeros(_NA), np.r_[np.zeros(_NQ - 1), 1e-3], np.zeros((2, 1))
    fast = _Fast(fn)
    n = 2000
    py_call = _median(lambda: [fn(z, q, T) for _ in range(n)], 3) / n
    buf_call = _median(lambda: [fast(z, q, T.T) for _ in range(n)], 3) / n
    out = {"parameters": len(ps), "residuals": int(J.shape[0]), "directions": DIRECTIONS,
           "exact_jacobian_s": exact, "central_differences_s": fd_time,
           "ratio_central_over_exact": fd_time / exact, "residual_evaluation_s": nominal,
           "max_column_rel_difference": rel, "python_call_us": py_call * 1e6,
           "buffer_call_us": buf_call * 1e6, "ratio_call": py_call / buf_call}
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"dsclab fit, paper scenario 60 s, RK4 1 ms with the disturbance, "
          f"{out['parameters']} parameters, {out['residuals']} residuals "
          f"(medians of {args.repeat} warm calls)")
    print(f"  exact Jacobian (forward sensitivities)   {exact:8.3f} s")
    print(f"  central differences (30 evaluations)     {fd_time:8.3f} s   "
          f"{out['ratio_central_over_exact']:.2f}x the exact Jacobian")
    print(f"  one residual evaluation                  {nominal:8.3f} s")
    print(f"  largest column difference exact vs central: {rel:.2g} (relative)")
    print(f"  one compiled step: Python call {out['python_call_us']:.1f} us, zero-copy buffer "
          f"{out['buffer_call_us']:.1f} us ({out['ratio_call']:.0f}x)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
