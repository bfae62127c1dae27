#!/usr/bin/env python
"""Benchmark: the compiled adaptive integrators (DOP853, DOPRI5) against RK4 and scipy's solve_ivp.

On the noise-free paper scenario (60 s), in one process:

1. the reference: RK4 at dt = 0.25 ms; the warm RK4 ``simulate()`` at 1 ms;
2. warm ``simulate()`` on the 1 ms output grid with the default integrator
   ("auto" = compiled DOP853 at the scenario's rtol / atol) and with each
   method at the tolerance where it is at least as accurate as RK4 at 1 ms;
3. final state only: the compiled driver (``adaptive_final`` through a
   FunctionBuffer) and ``scipy.integrate.solve_ivp`` (LSODA, DOP853) on the same
   compiled right-hand side through a FunctionBuffer, each on a tolerance
   ladder (atol = rtol / 100), matched at a final-state error <= 1e-8; scipy also
   with the 1 ms ``t_eval`` grid;
4. the paper with the disturbance on (5 s): why "auto" picks RK4 there.

``bench_rollout.py`` runs the same section (3c) inside its own report; this
script runs it on its own.  Run ``python benchmarks/bench_adaptive.py --help``.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import json
import statistics
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

from dsclab.design.functions import N_P, N_X, X_LAYOUT
from dsclab.design.scenario import Scenario
from dsclab.verify.sim import simulation as _simulation
from dsclab.verify.sim.adaptive import DEFAULT_METHOD, INFO_FIELDS, METHODS, adaptive_for
from dsclab.verify.sim.simulation import X_NAMES, initial_state, parameter_vector, simulate

DURATION = 60.0
DT = 1e-3
DT_REF = 0.25e-3
WARM_TARGET_S = 0.03              # issue target for the warm default-integrator run
WARM_TARGET_RATIO = 0.55          # ... as a ratio to RK4 (the machine is ~4x slower today)
ADAPTIVE_TARGET_ERR = 1e-8        # issue target: final-state error at most this
ADAPTIVE_SPEEDUP_TARGET = 5.0     # ... at least this much faster than solve_ivp(LSODA)
IVP_LADDER = [10.0 ** -k for k in range(6, 13)]   # rtol 1e-6 ... 1e-12, atol = rtol / 100
#: rtol (atol = rtol / 100) where each method's paper run is at least as accurate as RK4 at
#: 1 ms, in the final state (8.2e-10) and along the trajectory (3.5e-6): measured, see README
MATCHED_RTOL = {"dop853": 1e-9, "dopri5": 1e-10}


def say(*parts):
    print(*parts, flush=True)


def trace_states(tr) -> np.ndarray:
    """The closed-loop state X (18 × N, X_LAYOUT order) reassembled from a Trace."""
    X = np.empty((N_X, tr.t.size))
    L = X_LAYOUT
    X[L["x1"]], X[L["x2"]], X[L["x3"]] = tr.x1, tr.x2, tr.x3
    X[L["xr"]], X[L["x2f"]], X[L["x3f"]], X[L["ahat"]] = tr.ref[0:3], tr.x2f, tr.x3f, tr.ahat
    return X


def final_error(x: np.ndarray, ref: np.ndarray) -> dict:
    """Max-abs final-state error, its normwise relative version, and the worst component."""
    diff = np.abs(np.asarray(x, dtype=float) - ref)
    i = int(np.argmax(diff))
    return {"abs": float(diff.max()), "rel": float(diff.max() / np.abs(ref).max()),
            "worst": X_NAMES[i]}


def timed(fn, reps: int) -> dict:
    """Call fn() reps times; wall times by time.perf_counter; the last result is kept."""
    times, out = [], None
    for _ in range(reps):
        gc.collect()
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return {"median": statistics.median(times), "min": min(times), "max": max(times),
            "reps": reps, "times": times, "result": out}


def fmt_s(x: float) -> str:
    return f"{x:.4f}" if x < 10 else f"{x:.2f}"


def strip(d: dict) -> dict:
    return {k: v for k, v in d.items() if k != "result"}


@contextlib.contextmanager
def method_of_simulate(method: str):
    """simulate() with ``integrator = "adaptive"`` runs ``method`` inside the block."""
    real = _simulation.adaptive_for
    _simulation.adaptive_for = lambda scenario, **kw: real(scenario, **kw, method=method)
    try:
        yield
    finally:
        _simulation.adaptive_for = real


def _final_driver(base, method: str, n: int):
    """adaptive_final of ``method`` over n samples through a FunctionBuffer: rtol -> (xf, info)."""
    integ = adaptive_for(base, chunk=n, method=method)
    x0 = initial_state(base)
    E = np.zeros(3 * n)
    E[0::3] = np.arange(n) * DT
    q = np.concatenate([parameter_vector(base), [DT, 0.0, 0.0, 0.0, 1e7, n]])
    xf, info = np.zeros(N_X), np.zeros(len(INFO_FIELDS))
    buf, ev = integ.final_fn.buffer()
    for i, a in enumerate((x0, q, E)):
        buf.set_arg(i, memoryview(a))
    buf.set_res(0, memoryview(xf))
    buf.set_res(1, memoryview(info))

    def final(rtol):
        q[N_P + 1], q[N_P + 2] = rtol, rtol / 100
        ev()
        return xf.copy(), dict(zip(INFO_FIELDS, info.tolist()))
    final.keep = (buf, x0, q, E, integ)   # the buffer's memory must outlive it
    return final


def _scipy_rhs(base, n: int):
    """The compiled adaptive_rhs through a FunctionBuffer, as scipy's fun(t, x)."""
    rhs = adaptive_for(base, chunk=n).binary["adaptive_rhs"]
    buf, ev = rhs.buffer()
    b_t, b_x, b_p, b_d, b_out = (np.zeros(1), np.zeros(N_X), parameter_vector(base),
                                 np.zeros(2), np.zeros(N_X))
    for i, a in enumerate((b_t, b_x, b_p, b_d)):
        buf.set_arg(i, memoryview(a))
    buf.set_res(0, memoryview(b_out))

    def fun(t, x):
        b_t[0] = t
        b_x[:] = x
        ev()
        return b_out.copy()
    fun.keep = (buf, b_t, b_x, b_p, b_d, b_out)
    return fun


def adaptive_section(report: dict, base, X_ref, X_ref_traj, rk4_median: float, *,
                     quick: bool) -> None:
    """The compiled drivers and scipy's solve_ivp at matched accuracy; fills report["adaptive"]."""
    say()
    reps = 5 if quick else 21
    s_auto = base.with_simulation(dt=DT, duration=DURATION)   # default integrator
    sims = {}
    for label, method, rtol in [("default", DEFAULT_METHOD, None),
                                *((m, m, MATCHED_RTOL[m]) for m in sorted(METHODS))]:
        s = s_auto if rtol is None else s_auto.with_simulation(integrator="adaptive", rtol=rtol,
                                                               atol=rtol / 100)
        with method_of_simulate(method):
            simulate(s)
            tm = timed(lambda s=s: simulate(s), reps)
        X = trace_states(tm["result"])
        st = tm["result"].meta.get("step_statistics", {})
        sims[label] = {"integrator": tm["result"].meta["integrator"], "method": st.get("method"),
                       "rtol": s.simulation.rtol, "atol": s.simulation.atol,
                       "timing": strip(tm), "error": final_error(X[:, -1], X_ref),
                       "trajectory_error": float(np.abs(X - X_ref_traj[:, ::4]).max()),
                       "step_statistics": st, "ratio_vs_rk4_simulate": tm["median"] / rk4_median}
        r = sims[label]
        say(f"[adaptive] warm simulate(), 1 ms grid, {label} ({r['integrator']}/{r['method']}, "
            f"rtol {r['rtol']:g}, atol {r['atol']:g}): median {tm['median']:.4f} s = "
            f"{r['ratio_vs_rk4_simulate']:.2f} x RK4; final err {r['error']['abs']:.2e}, "
            f"trajectory err {r['trajectory_error']:.2e}; {st.get('steps')} steps, "
            f"{st.get('rejected')} rejected, {st.get('rhs_evaluations')} RHS evaluations")

    noisy = Scenario.paper().with_simulation(duration=5.0)
    t_n = {name: timed(lambda n=name: simulate(noisy.with_simulation(integrator=n)), 3)
           for name in ("rk4", "adaptive")}
    st_n = t_n["adaptive"]["result"].meta["step_statistics"]
    say(f"[adaptive] with the disturbance on ('paper', 5 s): rk4 {t_n['rk4']['median']:.4f} s, "
        f"adaptive {t_n['adaptive']['median']:.4f} s "
        f"({t_n['adaptive']['median'] / t_n['rk4']['median']:.1f} x): {st_n['stops']} hard stops "
        f"for {noisy.simulation.n_steps} samples, {st_n['rhs_evaluations']} RHS evaluations "
        f"(RK4: {4 * noisy.simulation.n_steps}) -- why 'auto' picks rk4 there")

    n = int(round(DURATION / DT))
    x0 = initial_state(base)
    drivers = {m: _final_driver(base, m, n) for m in sorted(METHODS)}
    fun = _scipy_rhs(base, n)
    nfev: dict = {}

    def ivp(m, rtol, **kw):
        res = solve_ivp(fun, (0.0, DURATION), x0, method=m, rtol=rtol, atol=rtol / 100, **kw)
        nfev[(m, rtol, bool(kw))] = (int(res.nfev), res.t.size - 1 if not kw else None)
        return res.y[:, -1]

    methods = {f"compiled {m.upper()}, final only": (lambda r, m=m: drivers[m](r)[0])
               for m in sorted(METHODS)}
    for m in ("LSODA", "DOP853"):
        methods[f"solve_ivp {m}, final only"] = lambda r, m=m: ivp(m, r)
    say(f"[adaptive] tolerance ladders (atol = rtol / 100), matched at final error <= "
        f"{ADAPTIVE_TARGET_ERR:g}; scipy calls the compiled adaptive_rhs through a FunctionBuffer")
    matched = {}
    for name, fn in methods.items():
        matched[name] = IVP_LADDER[-1]
        for rtol in IVP_LADDER:
            t0 = time.perf_counter()
            err = final_error(fn(rtol), X_ref)
            say(f"  {name:<32} rtol {rtol:7.0e}: final err {err['abs']:.3e} in "
                f"{time.perf_counter() - t0:.3f} s")
            if err["abs"] <= ADAPTIVE_TARGET_ERR:
                matched[name] = rtol
                break
    rows: dict = {}
    for label, r in sims.items():
        rows[f"simulate() {label}, 1 ms grid"] = {
            "rtol": r["rtol"], "timing": r["timing"], "error": r["error"],
            "rhs_evaluations": r["step_statistics"].get("rhs_evaluations"),
            "steps": r["step_statistics"].get("steps")}
    for name, fn in methods.items():
        rtol = matched[name]
        compiled_row = name.startswith("compiled")
        tm = timed(lambda: fn(rtol), reps if compiled_row else 3)
        row = {"rtol": rtol, "timing": strip(tm), "error": final_error(tm["result"], X_ref)}
        if compiled_row:
            info = drivers[name.split()[1].rstrip(",").lower()](rtol)[1]
            row.update(rhs_evaluations=int(info["rhs_evaluations"]), steps=int(info["steps"]))
        else:
            ev, steps = nfev[(name.split()[1].rstrip(","), rtol, False)]
            row.update(rhs_evaluations=ev, steps=steps)
        rows[name] = row
    T_1ms = np.linspace(0.0, DURATION, n + 1)
    for m in ("LSODA", "DOP853"):
        rtol = matched[f"solve_ivp {m}, final only"]
        tm = timed(lambda m=m, rtol=rtol: ivp(m, rtol, t_eval=T_1ms), 3)
        rows[f"solve_ivp {m}, t_eval 1 ms"] = {
            "rtol": rtol, "timing": strip(tm), "error": final_error(tm["result"], X_ref),
            "rhs_evaluations": nfev[(m, rtol, True)][0], "steps": None}
    base_final = rows[f"compiled {DEFAULT_METHOD.upper()}, final only"]["timing"]["median"]
    say(f"  {'method':<36} {'rtol':>7} {'final err':>10} {'median [s]':>10} {'x RK4':>6} "
        f"{'x final':>7} {'RHS evals':>9} {'steps':>6}")
    say(f"  {'RK4 simulate(), dt 1 ms':<36} {'-':>7} {'':>10} {fmt_s(rk4_median):>10} "
        f"{1.0:6.2f} {rk4_median / base_final:7.1f} {4 * n:9d} {n:6d}")
    for name, row in rows.items():
        med = row["timing"]["median"]
        row["ratio_vs_rk4_simulate"] = med / rk4_median
        row["ratio_vs_adaptive_final"] = med / base_final
        say(f"  {name:<36} {row['rtol']:7.0e} {row['error']['abs']:10.3e} {fmt_s(med):>10} "
            f"{med / rk4_median:6.2f} {med / base_final:7.1f} {row['rhs_evaluations']:9d} "
            f"{row['steps'] if row['steps'] is not None else '-':>6}")
    speedup = rows["solve_ivp LSODA, final only"]["timing"]["median"] / base_final
    ok_err = rows[f"compiled {DEFAULT_METHOD.upper()}, final only"]["error"]["abs"] \
        <= ADAPTIVE_TARGET_ERR
    met = ok_err and speedup >= ADAPTIVE_SPEEDUP_TARGET
    warm = sims["default"]["timing"]["median"]
    ratio = warm / rk4_median
    say(f"target: compiled {DEFAULT_METHOD.upper()} final error <= {ADAPTIVE_TARGET_ERR:g} at >= "
        f"{ADAPTIVE_SPEEDUP_TARGET:g}x faster than solve_ivp(LSODA) (final state only): "
        f"{'MET' if met else 'NOT MET'} (measured {speedup:.1f}x)")
    say(f"target: warm default-integrator simulate() <= {WARM_TARGET_S:g} s: "
        f"{'MET' if warm <= WARM_TARGET_S else 'NOT MET'} (measured {warm:.4f} s); "
        f"<= {WARM_TARGET_RATIO:g} x RK4 on this machine: "
        f"{'MET' if ratio <= WARM_TARGET_RATIO else 'NOT MET'} (measured {ratio:.2f} x)")
    report["adaptive"] = {
        "simulate": sims, "simulate_default": sims["default"],
        "noisy_paper_5s": {k: strip(v) for k, v in t_n.items()} | {"step_statistics": st_n},
        "matched": rows, "rk4_simulate_seconds": rk4_median,
        "targets": {"speedup_vs_lsoda": speedup, "met": met, "warm_simulate_seconds": warm,
                    "warm_met": warm <= WARM_TARGET_S, "warm_ratio_vs_rk4": ratio,
                    "warm_ratio_met": ratio <= WARM_TARGET_RATIO}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Time the compiled adaptive integrators against "
                                             "RK4 and solve_ivp on the noise-free paper scenario.")
    ap.add_argument("--quick", action="store_true", help="fewer repetitions")
    ap.add_argument("--json", metavar="FILE", help="also write all figures to FILE as JSON")
    args = ap.parse_args(argv)
    base = Scenario.load("paper-noise-free")
    say("== dsclab adaptive-integrator benchmark: noise-free paper scenario, 0..60 s ==")
    ref = simulate(base.with_simulation(dt=DT_REF, duration=DURATION, integrator="rk4"))
    X_ref_traj = trace_states(ref)
    rk = base.with_simulation(dt=DT, duration=DURATION, integrator="rk4")
    simulate(rk)
    rk4 = timed(lambda: simulate(rk), 5 if args.quick else 21)
    X_rk = trace_states(rk4["result"])
    say(f"[rk4] warm simulate() at 1 ms: median {rk4['median']:.4f} s; final err "
        f"{final_error(X_rk[:, -1], X_ref_traj[:, -1])['abs']:.2e}, trajectory err "
        f"{np.abs(X_rk - X_ref_traj[:, ::4]).max():.2e} (reference RK4 at 0.25 ms)")
    report: dict = {"mode": "quick" if args.quick else "default",
                    "rk4_simulate": strip(rk4)}
    adaptive_section(report, base, X_ref_traj[:, -1], X_ref_traj, rk4["median"],
                     quick=args.quick)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(report, fh, indent=2, default=float)
        say(f"figures written to {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
