#!/usr/bin/env python
"""Benchmark: the cost of exact gradients through the whole run, relative to one rollout.

On the paper scenario (60 s at dt = 1 ms, with its disturbance), warm (everything built
and compiled before timing), median of repeated calls:

1. one rollout: the batch runner's compiled ``run`` (the metrics accumulator only);
2. the full gradient of :func:`dsclab.verify.studies.sensitivity.local_sensitivity`: all 8 smooth
   metrics w.r.t. all 40 entries of q = (physical, gains, dt) — the 8 × 17 gain
   Jacobian and the physical parameters for free — by reverse-mode AD: two adjoint
   sweeps of 4 directions, in parallel threads;
3. the gradient of one metric (rms S11) w.r.t. all parameters: one sweep of 1 direction;
4. for comparison, central finite differences of the 17 gains: 34 perturbed rollouts,
   batched over the same threads.

The target is a full gradient in less than 5 rollouts.  Run
``python benchmarks/bench_sensitivity.py --help`` for the options.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description="Time reverse-mode gradients through the whole "
                                             "run against one rollout and against finite "
                                             "differences (paper scenario, 60 s).")
    ap.add_argument("--repeat", type=int, default=7, help="timed calls per figure (median)")
    ap.add_argument("--workers", type=int, default=None,
                    help="threads (default: the machine's cores)")
    ap.add_argument("--json", metavar="FILE", help="also write the figures to FILE")
    return ap.parse_args(argv)


def median_time(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(argv=None) -> int:
    args = parse_args(argv)
    import numpy as np

    from dsclab.design.scenario import Scenario
    from dsclab.verify.sim.batch import BatchRunner, default_workers
    from dsclab.verify.sim.metrics import SMOOTH_METRICS, MetricOptions
    from dsclab.verify.studies.sensitivity.local import _jacobian, _prepared

    workers = default_workers() if args.workers is None else args.workers
    scenario = Scenario.load("paper")
    opts = MetricOptions(max_abs=scenario.simulation.max_abs)
    t_build = time.perf_counter()
    runner = BatchRunner.for_scenario(scenario)
    full_fn, full_args = _prepared(scenario, tuple(SMOOTH_METRICS), opts, workers)
    one_fn, one_args = _prepared(scenario, ("rms_S11",), opts, workers)
    X0, a0, q, E, mp = full_args[:5]
    cols = []
    for c in range(22, 39):
        for sign in (1.0, -1.0):
            qq = q.copy()
            qq[c] += sign * 1e-4 * abs(q[c])
            cols.append(qq)
    fd_fn = runner.run.map(len(cols), "thread", workers)
    fd_args = [X0, a0, np.column_stack(cols), np.hstack([E] * len(cols)), mp]
    # warm up every path once (compiles on a cache miss)
    runner.run(X0, a0, q, E, mp)
    _jacobian(full_fn, full_args, len(SMOOTH_METRICS), opts)
    _jacobian(one_fn, one_args, 1, opts)
    fd_fn(*fd_args)
    build = time.perf_counter() - t_build

    rollout = median_time(lambda: runner.run(X0, a0, q, E, mp), args.repeat)
    full = median_time(lambda: _jacobian(full_fn, full_args, len(SMOOTH_METRICS), opts),
                       args.repeat)
    one = median_time(lambda: _jacobian(one_fn, one_args, 1, opts), args.repeat)
    fd = median_time(lambda: fd_fn(*fd_args), max(3, args.repeat // 2))

    rows = [("one rollout (batch runner run)", rollout),
            (f"full gradient: {len(SMOOTH_METRICS)} metrics x 40 parameters (AD)", full),
            ("one metric x 40 parameters (AD)", one),
            ("central differences, 17 gains (34 rollouts)", fd)]
    print(f"dsclab sensitivity benchmark: paper scenario, 60 s at 1 ms, {workers} thread(s), "
          f"{os.cpu_count()} CPU(s), {platform.processor() or platform.machine()}; "
          f"median of {args.repeat}; build + warm-up {build:.1f} s")
    print(f"  {'what':<52}{'seconds':>10}{'x rollout':>11}")
    for name, t in rows:
        print(f"  {name:<52}{t:>10.4f}{t / rollout:>11.1f}")
    ratio = full / rollout
    print(f"  target: full gradient < 5 rollouts -> {ratio:.1f} "
          + ("(met)" if ratio < 5 else "(not met)")
          + f"; one metric: {one / rollout:.1f}; AD is {fd / full:.1f}x faster than "
            "central differences of the gains alone")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump({"workers": workers, "repeat": args.repeat, "build_seconds": build,
                       **{name: t for name, t in rows}, "full_over_rollout": ratio,
                       "one_over_rollout": one / rollout}, f, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
