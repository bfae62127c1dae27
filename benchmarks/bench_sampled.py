#!/usr/bin/env python
"""Benchmark: the sampled-data simulator (a controller at its own rate) against the alternatives.

On the paper scenario (60 s, RK4 plant at dt = 1 ms, the disturbance on), warm caches:

- ``simulate_sampled`` at T_s = dt (Python calls the compiled controller step and the
  compiled plant block once per sample), against ``discretization = "rk4"`` (the same
  loop compiled into one rollout, which supports only T_s = dt and ideal sensors);
- ``simulate_sampled`` at T_s = 10 ms, with ideal sensors and with a 4096-count encoder,
  0.01 A current resolution, noise and a one-sample delay (the per-sample Python work
  of the sensor model);
- the per-sample cost of the Python loop.

Medians over ``--repeat`` runs and their ratios.  Run ``python benchmarks/bench_sampled.py``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import time

from dsclab.design.scenario import Scenario
from dsclab.verify.sim.sampled import simulate_sampled
from dsclab.verify.sim.simulation import simulate


def _median(f, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _sampled(s: Scenario, **fields) -> Scenario:
    return s.replace(controller=dataclasses.replace(
        s.controller, sampled=dataclasses.replace(s.controller.sampled, **fields)))


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=3, help="runs per case (median)")
    p.add_argument("--duration", type=float, default=60.0, help="simulated seconds")
    args = p.parse_args(argv)
    base = Scenario.paper().with_simulation(duration=args.duration)
    cases = {
        "rollout, discretization rk4 (T_s = dt)": base.with_simulation(discretization="rk4"),
        "sampled, T_s = dt": _sampled(base, sample_time=base.simulation.dt),
        "sampled, T_s = 10 ms": _sampled(base, sample_time=0.01),
        "sampled, T_s = 10 ms, sensors + delay": _sampled(
            base, sample_time=0.01, encoder_counts=4096, current_resolution=0.01,
            velocity_noise=0.05, current_noise=0.01, delay=True),
    }
    out = {}
    for name, s in cases.items():
        run = simulate if s.simulation.discretization != "continuous" else simulate_sampled
        run(s)                                          # compile, warm the cache
        out[name] = _median(lambda s=s, run=run: run(s), args.repeat)
    n_dt = base.simulation.n_steps
    print(f"paper scenario, {args.duration:g} s, medians of {args.repeat}:")
    for name, sec in out.items():
        print(f"  {name:40s} {sec:8.3f} s")
    ratio = out["sampled, T_s = dt"] / out["rollout, discretization rk4 (T_s = dt)"]
    print(f"  sampled loop / compiled rollout at T_s = dt: {ratio:.1f}x "
          f"({1e6 * out['sampled, T_s = dt'] / n_dt:.1f} µs per sample)")
    sens = out["sampled, T_s = 10 ms, sensors + delay"] / out["sampled, T_s = 10 ms"]
    print(f"  sensors + delay / ideal at 10 ms: {sens:.2f}x")
    result = {"seconds": out, "ratio_loop_vs_rollout": ratio, "ratio_sensors": sens}
    return result


if __name__ == "__main__":
    print(json.dumps(main(), indent=2))
