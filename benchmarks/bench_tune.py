#!/usr/bin/env python
"""Benchmark: the objective + exact gradient of ``dsclab tune`` against central finite differences.

On the paper scenario (60 s, disturbance on), for the default tuned gains
(:data:`~dsclab.verify.studies.tune.DEFAULT_VARY`, 9 of them) and 1 training seed:

- the adjoint: one :meth:`~dsclab.verify.studies.tune.Objective.gradient` call
  (a checkpointed forward pass plus the reverse passes, the X(0) term included);
- central differences of the same objective: 2 × 9 batched runs (in one threaded
  batch, as a finite-difference optimizer would evaluate them);

medians over ``--repeat`` warm calls, and their ratio.  Run
``python benchmarks/bench_tune.py --help``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np
from dsclab.design.scenario import Scenario
from dsclab.verify.sim.batch import BatchRunner
from dsclab.verify.studies.tune import DEFAULT_VARY, Objective


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=3, help="warm calls per method")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    args = p.parse_args(argv)
    s = Scenario.load("paper")
    ob = Objective(s, DEFAULT_VARY, seeds=(s.disturbance.seed + 1,))
    x = ob.x0
    runner = BatchRunner.for_scenario(s)
    h = 1e-4
    trial = [ob.scenario_at(x + d * h * e, ob.seeds[0]) for e in np.eye(x.size) for d in (1, -1)]
    ob.gradient(x)
    runner.evaluate(trial, options=ob.options)                 # warm both
    t_ad, t_fd = [], []
    for _ in range(max(1, args.repeat)):
        t = time.perf_counter()
        _, g = ob.gradient(x)
        t_ad.append(time.perf_counter() - t)
        t = time.perf_counter()
        rows = runner.evaluate(trial, options=ob.options)
        t_fd.append(time.perf_counter() - t)
    fd = np.array([(ob.value(rows[2 * j]) - ob.value(rows[2 * j + 1])) / (2 * h)
                   for j in range(x.size)])
    out = {"gains": list(DEFAULT_VARY), "adjoint_seconds": statistics.median(t_ad),
           "central_differences_seconds": statistics.median(t_fd),
           "ratio_fd_over_adjoint": statistics.median(t_fd) / statistics.median(t_ad),
           "max_relative_difference": float(np.max(np.abs(g - fd) / np.maximum(np.abs(fd), 1e-12)))}
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"objective + exact gradient (9 gains, 60 s): {out['adjoint_seconds']:.3f} s (median)")
        print(f"central differences, 18 batched runs:      {out['central_differences_seconds']:.3f} s "
              f"(median): {out['ratio_fd_over_adjoint']:.2f}x the adjoint")
        print(f"largest relative difference adjoint vs central differences: "
              f"{out['max_relative_difference']:.2g}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
