#!/usr/bin/env python
"""Benchmark: the cost of exact gradients through the whole run, relative to one rollout.

On the paper scenario (60 s at dt = 1 ms, with its disturbance), warm (everything built
and compiled before timing), median of repeated calls; 1-3 are timed in interleaved
rounds (rollout, full gradient, one metric) and the ratios are medians of the per-round
ratios, so a change of the machine's load between figures does not skew them:

1. one rollout: the batch runner's compiled ``run`` (the metrics accumulator only);
2. the full gradient of :func:`dsclab.verify.studies.sensitivity.local_sensitivity`: all 8 smooth
   metrics w.r.t. all 40 entries of q = (physical, gains, dt) — the 8 × 17 gain
   Jacobian and the physical parameters for free — by reverse-mode AD: one forward
   pass that keeps the state after every step (the checkpoints), then two reverse
   passes of 4 directions over them, in parallel threads;
3. the gradient of one metric (rms S11) w.r.t. all parameters: one reverse pass of 1
   direction;
4. for comparison, central finite differences of the 17 gains: 34 perturbed rollouts,
   batched over the same threads.

The target is a full gradient in at most 5 rollouts.  Memory: the checkpoints' bytes
(:func:`dsclab.verify.sim.batch.checkpoint_bytes`), the work memory of the compiled call
(CasADi's work vector: the checkpoints, the inputs' slices and the threads' buffers) and the
largest growth of the resident set size during the first full gradient (everything built
before it; sampled every 2 ms; memory freed while building may be reused, so it can read
lower than the work memory).  The build line
gives the gcc time of the gradient library when the cache was cold (0 when it hit).  Run
``python benchmarks/bench_sensitivity.py --help`` for the options.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import threading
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


def _rss() -> int:
    """Resident set size of this process now (bytes; Linux /proc, else the peak so far)."""
    try:
        with open("/proc/self/statm", encoding="ascii") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def rss_growth(fn) -> float:
    """The largest resident-set growth (bytes) while ``fn()`` runs, sampled every 2 ms."""
    base = _rss()
    peak = [base]
    done = threading.Event()

    def sample():
        while not done.is_set():
            peak[0] = max(peak[0], _rss())
            done.wait(0.002)
    th = threading.Thread(target=sample, daemon=True)
    th.start()
    try:
        fn()
    finally:
        done.set()
        th.join()
    return float(max(peak[0], _rss()) - base)


def interleaved(fns: dict, repeat: int) -> dict:
    """Wall times of ``repeat`` rounds, each calling every function of ``fns`` once, in order."""
    times = {k: [] for k in fns}
    for _ in range(repeat):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[k].append(time.perf_counter() - t0)
    return times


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
    from dsclab.verify.sim.batch import (
        BatchRunner,
        checkpoint_bytes,
        compiled_gradient,
        default_workers,
    )
    from dsclab.verify.sim.metrics import SMOOTH_METRICS, MetricOptions
    from dsclab.verify.studies.sensitivity.local import _jacobian, _prepared

    workers = default_workers() if args.workers is None else args.workers
    scenario = Scenario.load("paper")
    opts = MetricOptions(max_abs=scenario.simulation.max_abs)
    t_build = time.perf_counter()
    runner = BatchRunner.for_scenario(scenario)
    gcc = compiled_gradient(scenario.reference, scenario.controller, runner.chunk).compile_seconds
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
    growth = rss_growth(lambda: _jacobian(full_fn, full_args, len(SMOOTH_METRICS), opts))
    ckpt = checkpoint_bytes(runner.n_steps)
    work, work_one = 8.0 * full_fn.sz_w(), 8.0 * one_fn.sz_w()   # CasADi's work vector (doubles)
    _jacobian(one_fn, one_args, 1, opts)
    fd_fn(*fd_args)
    build = time.perf_counter() - t_build

    # interleaved rounds: the rollout and the gradients of one round see the same machine
    # load; the ratios are the medians of the per-round ratios
    rounds = interleaved({
        "rollout": lambda: runner.run(X0, a0, q, E, mp),
        "full": lambda: _jacobian(full_fn, full_args, len(SMOOTH_METRICS), opts),
        "one": lambda: _jacobian(one_fn, one_args, 1, opts)}, args.repeat)
    rollout, full, one = (statistics.median(rounds[k]) for k in ("rollout", "full", "one"))
    ratio = statistics.median(f / r for f, r in zip(rounds["full"], rounds["rollout"]))
    ratio_one = statistics.median(f / r for f, r in zip(rounds["one"], rounds["rollout"]))
    fd = median_time(lambda: fd_fn(*fd_args), max(3, args.repeat // 2))

    rows = [("one rollout (batch runner run)", rollout),
            (f"full gradient: {len(SMOOTH_METRICS)} metrics x 40 parameters (AD)", full),
            ("one metric x 40 parameters (AD)", one),
            ("central differences, 17 gains (34 rollouts)", fd)]
    print(f"dsclab sensitivity benchmark: paper scenario, 60 s at 1 ms, {workers} thread(s), "
          f"{os.cpu_count()} CPU(s), {platform.processor() or platform.machine()}; "
          f"median of {args.repeat}; build + warm-up {build:.1f} s (gcc of the gradient "
          f"library: {gcc:.1f} s, 0 when cached)")
    print(f"  {'what':<52}{'seconds':>10}{'x rollout':>11}")
    for name, t in rows:
        print(f"  {name:<52}{t:>10.4f}{t / rollout:>11.1f}")
    print(f"  memory: checkpoints {ckpt / 1e6:.1f} MB ({runner.n_steps} steps); work memory of "
          f"the full gradient's call {work / 1e6:.1f} MB (one metric: {work_one / 1e6:.1f} MB); "
          f"resident set growth during the first full gradient {growth / 1e6:.1f} MB")
    print(f"  target: full gradient <= 5 rollouts -> {ratio:.1f} "
          + ("(met)" if ratio <= 5 else "(not met)")
          + f"; one metric: {ratio_one:.1f} (medians of the per-round ratios); AD is "
            f"{fd / full:.1f}x faster than "
            "central differences of the gains alone")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump({"workers": workers, "repeat": args.repeat, "build_seconds": build,
                       "gradient_compile_seconds": gcc, "checkpoint_bytes": ckpt,
                       "work_bytes": work, "work_bytes_one_metric": work_one,
                       "rss_growth_bytes": growth,
                       **{name: t for name, t in rows}, "full_over_rollout": ratio,
                       "one_over_rollout": ratio_one,
                       "rounds": rounds}, f, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
