#!/usr/bin/env python
"""Benchmark: runs per second of ``dsclab sweep`` (batched, compiled) vs a loop of ``simulate()``.

Everything uses the paper scenario (60 s, dt = 1 ms, with the disturbance):

1. warm-up: the compiled batch runner and the compiled rollout (built, or found in the
   on-disk cache), outside every timing;
2. the sweep: ``run_sweep`` over a 10 × 10 × 10 grid of k1, k2, k5 (each from half to
   twice its value, log-spaced) = 1000 gain sets, local worker processes, results
   streamed to a temporary ``results.csv`` (plots off); wall time, runs/s, and CPU
   seconds per run (this process and its workers);
3. the loop: ``simulate()`` + ``trace_metrics()`` on 20 of those gain sets (seeded
   choice), timed and extrapolated to the sweep's size; the metrics are checked to be
   identical to the sweep's rows;
4. for reference: one block of runs through ``BatchRunner.evaluate`` in this process,
   with CasADi's thread map over ``workers`` threads and with one thread (runs/s and
   CPU time / wall time: whether the threads run in parallel on this machine);
5. the target: 1000 runs in under 30 s.

Run ``python benchmarks/bench_sweep.py --help`` for the options.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import sys
import tempfile
import time

TARGET_SECONDS = 30.0
TARGET_RUNS = 1000


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description="Runs per second of the batched sweep vs single "
                                             "simulate() runs on the 60 s paper scenario.")
    ap.add_argument("--points", type=int, default=10, metavar="N",
                    help="values per gain of the k1 × k2 × k5 grid (default 10: 1000 runs)")
    ap.add_argument("--single", type=int, default=20, metavar="N",
                    help="single simulate() runs to time (default 20)")
    ap.add_argument("--workers", type=int, default=None, metavar="N",
                    help="worker processes of the sweep (default: the machine's cores)")
    ap.add_argument("--json", metavar="FILE", help="also write every figure to FILE")
    return ap.parse_args(argv)


def cpu_seconds() -> float:
    """CPU time of this process and its waited-for children (user + system)."""
    s = resource.getrusage(resource.RUSAGE_SELF)
    c = resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


def say(*parts):
    print(*parts, flush=True)


def main() -> int:
    args = parse_args()
    import casadi as ca
    import numpy as np

    from dsclab.design.scenario import Scenario
    from dsclab.verify.sim.batch import BatchRunner, default_workers
    from dsclab.verify.sim.metrics import METRICS, trace_metrics
    from dsclab.verify.sim.simulation import simulate
    from dsclab.verify.studies.sweep import SweepSpec, run_sweep, sweep_runs

    workers = args.workers or default_workers()
    base = Scenario.load("paper")
    g = base.gains
    spec = SweepSpec.parse([f"{n}=log:{v / 2!r}:{v * 2!r}:{args.points}"
                            for n, v in (("k1", g.k1), ("k2", g.k2), ("k5", g.k5))], mode="grid")
    n_runs = spec.n_points
    env = {"python": platform.python_version(), "casadi": ca.__version__,
           "numpy": np.__version__, "cpus": os.cpu_count(), "workers": workers,
           "load_average_before": [round(x, 2) for x in os.getloadavg()]}
    report: dict = {"environment": env, "runs": n_runs}
    say("== dsclab sweep benchmark: paper scenario (60 s, dt = 1 ms, disturbance on) ==")
    say("environment: " + ", ".join(f"{k} {v}" for k, v in env.items()))

    # 1. warm-up (compile or load from the cache), not timed
    t0 = time.perf_counter()
    runner = BatchRunner.for_scenario(base)
    simulate(base.with_simulation(duration=1.0))
    report["warmup_seconds"] = time.perf_counter() - t0
    say(f"warm-up (batch runner + rollout, compiled or from the cache): "
        f"{report['warmup_seconds']:.2f} s")

    # 2. the sweep
    with tempfile.TemporaryDirectory(prefix="dsclab-bench-sweep-") as tmp:
        c0, t0 = cpu_seconds(), time.perf_counter()
        result = run_sweep(base, spec, out=tmp, workers=workers, plots=False)
        wall = time.perf_counter() - t0
        cpu = cpu_seconds() - c0
        rows = result.rows()
    rate = n_runs / wall
    report["sweep"] = {"wall_seconds": wall, "eval_seconds": result.eval_seconds,
                       "runs_per_second": rate, "cpu_seconds_per_run": cpu / n_runs,
                       "diverged": result.n_diverged, "backend": result.backend}
    say(f"\n[sweep] {n_runs} runs ({spec.describe()}) with {result.backend}: {wall:.2f} s "
        f"wall ({result.eval_seconds:.2f} s evaluating, worker start-up included) -> "
        f"{rate:.1f} runs/s; CPU {cpu / n_runs * 1e3:.1f} ms per run; "
        f"{result.n_diverged} diverged")

    # 3. the loop of single runs
    runs = sweep_runs(base, spec)
    rng = np.random.default_rng(2010)
    pick = sorted(rng.choice(n_runs, size=min(args.single, n_runs), replace=False).tolist())
    times, sim_times, mismatches = [], [], 0
    for i in pick:
        t0 = time.perf_counter()
        tr = simulate(runs[i].scenario(base))
        t1 = time.perf_counter()
        m = trace_metrics(tr)
        times.append(time.perf_counter() - t0)
        sim_times.append(t1 - t0)
        row = rows[i]
        mismatches += sum(1 for k in METRICS if not (m[k] == row[k] or (m[k] != m[k]
                                                                        and row[k] != row[k])))
    per_single = statistics.mean(times)
    per_sim = statistics.mean(sim_times)
    single_total = per_single * n_runs
    report["single"] = {"runs": len(pick), "mean_seconds": per_single,
                        "median_seconds": statistics.median(times),
                        "simulate_mean_seconds": per_sim,
                        "extrapolated_seconds": single_total,
                        "simulate_only_extrapolated_seconds": per_sim * n_runs,
                        "metric_mismatches_vs_sweep": mismatches}
    say(f"[single] simulate() + trace_metrics() on {len(pick)} of the gain sets: mean "
        f"{per_single * 1e3:.1f} ms per run (median {statistics.median(times) * 1e3:.1f} ms; "
        f"simulate() alone {per_sim * 1e3:.1f} ms) -> {1 / per_single:.2f} runs/s; {n_runs} "
        f"runs would take {single_total:.1f} s ({per_sim * n_runs:.1f} s without the "
        f"metrics); metrics identical to the sweep's rows: {'yes' if mismatches == 0 else 'NO'}")
    speedup = single_total / wall
    report["speedup"] = speedup
    report["speedup_vs_simulate_only"] = per_sim * n_runs / wall
    say(f"[ratio] sweep vs a loop of simulate() + trace_metrics(): {speedup:.1f}x; vs a loop "
        f"of simulate() alone (a trace, no metrics): {per_sim * n_runs / wall:.1f}x")

    # 4. threads (CasADi thread map) vs one thread, one block in this process
    block = [r.scenario(base) for r in runs[:4 * workers]]
    thread_rates = {}
    for w in sorted({1, workers}):
        runner.evaluate(block[:2], workers=w)       # the map's first call
        c0, t0 = time.process_time(), time.perf_counter()
        runner.evaluate(block, workers=w)
        dt = time.perf_counter() - t0
        thread_rates[w] = {"runs_per_second": len(block) / dt,
                           "cpu_over_wall": (time.process_time() - c0) / dt}
    report["threads"] = thread_rates
    say("[threads] BatchRunner.evaluate, one process, " + "; ".join(
        f"{w} thread{'s' if w > 1 else ''}: {v['runs_per_second']:.1f} runs/s "
        f"(CPU/wall {v['cpu_over_wall']:.2f})" for w, v in thread_rates.items()))

    # 5. target
    per_1000 = wall / n_runs * TARGET_RUNS
    met = per_1000 < TARGET_SECONDS
    env["load_average_after"] = [round(x, 2) for x in os.getloadavg()]
    report["target"] = {"seconds_per_1000_runs": per_1000, "target_seconds": TARGET_SECONDS,
                        "met": met}
    say(f"\ntarget: {TARGET_RUNS} runs in under {TARGET_SECONDS:g} s: "
        f"{'MET' if met else 'NOT MET'} ({per_1000:.1f} s per {TARGET_RUNS} runs; "
        f"{cpu / n_runs * TARGET_RUNS / workers:.1f} s if the {workers} cores were all ours: "
        f"CPU per run / workers)")
    say(f"load average before {env['load_average_before']}, after "
        f"{env['load_average_after']} (other jobs on the machine slow the wall time)")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(report, fh, indent=2)
        say(f"figures written to {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
