#!/usr/bin/env python
"""Benchmark: dsclab's compiled RK4 and adaptive rollouts against python-control and scipy at matched accuracy.

Everything runs in one process:

1. a first (cold-process) call of ``simulate`` on the noise-free paper scenario at
   dt = 1 ms, timed on its own (symbolic build, C code generation, compilation or a
   cache hit, loading);
2. the reference: the same scenario with RK4 at dt = 0.25 ms (plus a 0.5 ms run to
   check the 4th-order convergence and estimate the reference's own error);
3. dsclab: the median wall time of warm ``simulate`` runs at dt = 1 ms, and its
   final-state error against the reference; also the whole run as the single CasADi
   Function ``Rollout.build(schedule).full(60)`` called directly;
3c. the adaptive integrators (``bench_adaptive.adaptive_section``): warm
   ``simulate()`` with the default integrator ("auto" = compiled DOP853 here) and
   with DOP853 / DOPRI5 at their RK4-matched tolerances on the 1 ms output grid, and
   the final-state-only drivers through a FunctionBuffer, against
   ``scipy.integrate.solve_ivp`` (LSODA, DOP853) on the same compiled right-hand
   side through a FunctionBuffer, each on a tolerance ladder, matched at a
   final-state error <= 1e-8, final state only and with the 1 ms ``t_eval`` grid;
4. python-control: the same closed loop (``closed_loop_function``, evaluated in
   CasADi's virtual machine from Python) wrapped in ``control.nlsys`` and run with
   ``control.input_output_response(..., solve_ivp_method='LSODA')``; LSODA's
   tolerances are tightened (atol = 1e-6, 1e-7, ..., rtol = 1e3 * atol) until its
   final-state error is at most dsclab's, and the matched run is timed;
5. a table, the targets, and optionally a JSON file with every figure.

Run ``python benchmarks/bench_rollout.py --help`` for the options; see
``benchmarks/README.md`` for what is measured.
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import os
import platform
import shutil
import statistics
import sys
import tempfile
import time


def parse_args(argv=None):
    ap = argparse.ArgumentParser(
        description="Time dsclab's compiled RK4 rollout against python-control (LSODA) "
                    "at matched final-state accuracy on the noise-free paper scenario.")
    ap.add_argument("--quick", action="store_true",
                    help="fewer repetitions; the tolerance ladder stops at the first match")
    ap.add_argument("--json", metavar="FILE", help="also write all figures to FILE as JSON")
    ap.add_argument("--cold-cache", action="store_true",
                    help="use a fresh, temporary compiled-library cache so that the first call "
                         "includes the C compilation (removed at exit)")
    ap.add_argument("--rung-cap", type=float, default=60.0, metavar="SECONDS",
                    help="stop the tolerance ladder after a rung that takes longer than this "
                         "(default 60 s)")
    return ap.parse_args(argv)


ARGS = parse_args()
_TMP_CACHE = None
if ARGS.cold_cache:
    # must be set before dsclab compiles anything (the cache directory is read per call)
    _TMP_CACHE = tempfile.mkdtemp(prefix="dsclab-bench-cache-")
    os.environ["DSCLAB_CACHE_DIR"] = _TMP_CACHE

import casadi as ca  # noqa: E402
import control  # noqa: E402
import numpy as np  # noqa: E402
import scipy  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

from dsclab.design.functions import N_X, closed_loop_function  # noqa: E402
from dsclab.design.scenario import Scenario  # noqa: E402
from dsclab.verify.sim.rollout import Rollout  # noqa: E402
from dsclab.verify.sim.simulation import (X_NAMES, initial_state, parameter_vector,  # noqa: E402
                                    simulate)

# the helpers and section 3c live in bench_adaptive.py (beside this script)
from bench_adaptive import (adaptive_section, final_error, fmt_s, say, strip,  # noqa: E402
                            timed, trace_states)

DURATION = 60.0
DT = 1e-3
DT_REF = 0.25e-3
DT_HALF = 0.5e-3
RTOL_OVER_ATOL = 1e3
LADDER_ATOL = [10.0 ** -k for k in range(6, 17)]  # 1e-6 ... 1e-16 (rtol 1e-3 ... 1e-13)
SPEEDUP_TARGET = 20.0
WARM_TARGET_S = 0.03


# ----------------------------------------------------------------------------- main
def main() -> int:
    quick = ARGS.quick
    reps_dsc = 5 if quick else 21
    reps_pc_max = 5 if quick else 7
    report: dict = {"mode": "quick" if quick else "default", "cold_cache": ARGS.cold_cache}

    env = {"python": platform.python_version(), "numpy": np.__version__,
           "scipy": scipy.__version__, "casadi": ca.__version__, "control": control.__version__,
           "machine": platform.machine(), "system": platform.system(),
           "cpus": os.cpu_count()}
    report["environment"] = env
    say("== dsclab rollout benchmark: noise-free paper scenario, 0..60 s ==")
    say("environment: " + ", ".join(f"{k} {v}" for k, v in env.items()))
    say(f"mode: {report['mode']}" + (" (fresh compiled-library cache)" if ARGS.cold_cache else ""))

    base = Scenario.load("paper-noise-free")
    s_1ms = base.with_simulation(dt=DT, duration=DURATION, integrator="rk4")
    schedule = base.reference
    p = parameter_vector(base)
    x0 = initial_state(base)

    # -- 1. first call: includes the symbolic build, codegen and compile (or a cache hit)
    t0 = time.perf_counter()
    tr_first = simulate(s_1ms)
    first_s = time.perf_counter() - t0
    lib = Rollout.build(schedule).binary
    first = {"seconds": first_s, "native": bool(tr_first.meta["native"]),
             "cache_hit": bool(lib.cached), "compile_seconds": float(lib.compile_seconds),
             "setup_seconds": float(tr_first.meta["setup_seconds"]),
             "run_seconds": float(tr_first.meta["run_seconds"])}
    report["dsclab_first_call"] = first
    say()
    say(f"[dsclab] first simulate() call (dt = 1 ms): {first_s:.3f} s "
        f"(setup {first['setup_seconds']:.3f} s, of which C compile "
        f"{first['compile_seconds']:.3f} s; "
        f"{'compiled library found in cache' if first['cache_hit'] else 'library compiled now'}; "
        f"run {first['run_seconds']:.3f} s)")
    if not first["native"]:
        say("WARNING: no C compiler: dsclab is running in CasADi's virtual machine; "
            "its timings below are not representative")

    # -- 2. reference
    t0 = time.perf_counter()
    tr_ref = simulate(base.with_simulation(dt=DT_REF, duration=DURATION, integrator="rk4"))
    ref_s = time.perf_counter() - t0
    X_ref_traj = trace_states(tr_ref)
    X_ref = X_ref_traj[:, -1]
    tr_half = simulate(base.with_simulation(dt=DT_HALF, duration=DURATION, integrator="rk4"))
    e_half = final_error(trace_states(tr_half)[:, -1], X_ref)
    say()
    say(f"[reference] RK4 at dt = 0.25 ms: {tr_ref.t.size - 1} steps, {ref_s:.3f} s, "
        f"t_end = {tr_ref.t[-1]:g} s")

    # -- 3. dsclab warm runs
    run_secs = []

    def warm_run():
        tr = simulate(s_1ms)
        run_secs.append(tr.meta["run_seconds"])
        return tr

    warm = timed(warm_run, reps_dsc)
    tr_dsc = warm["result"]
    X_dsc_traj = trace_states(tr_dsc)
    e_dsc = final_error(X_dsc_traj[:, -1], X_ref)
    run_only = statistics.median(run_secs)
    order_ratio = e_dsc["abs"] / e_half["abs"] if e_half["abs"] > 0 else math.inf
    ref_err_est = e_dsc["abs"] / 255.0  # RK4: e(h) - e(h/4) = C h^4 (1 - 1/256)
    traj_diff = np.abs(X_dsc_traj - X_ref_traj[:, ::4])
    traj_dsc = float(traj_diff.max())
    i_w, k_w = np.unravel_index(int(np.argmax(traj_diff)), traj_diff.shape)
    traj_where = {"signal": X_NAMES[i_w], "time": float(tr_dsc.t[k_w])}
    report["reference"] = {"dt": DT_REF, "seconds": ref_s, "final_state": X_ref.tolist(),
                           "error_estimate": ref_err_est,
                           "half_step_error": e_half, "order_ratio_1ms_over_0p5ms": order_ratio}
    say(f"[reference] check: error(1 ms) / error(0.5 ms) = {order_ratio:.1f} (4th order with a "
        f"h/4 reference: 17); estimated reference error ~ {ref_err_est:.1e}")
    say()
    say(f"[dsclab] warm simulate() at dt = 1 ms: median {warm['median']:.4f} s over "
        f"{warm['reps']} runs (min {warm['min']:.4f}, max {warm['max']:.4f}); "
        f"chunk loop alone (median) {run_only:.4f} s")
    say(f"[dsclab] final-state error vs reference: {e_dsc['abs']:.3e} abs, {e_dsc['rel']:.3e} rel "
        f"(worst {e_dsc['worst']}); over the whole 1 ms trajectory {traj_dsc:.3e} "
        f"({traj_where['signal']} at t = {traj_where['time']:.3f} s)")
    report["dsclab"] = {"dt": DT, "timing": strip(warm), "error": e_dsc,
                        "trajectory_error": traj_dsc, "trajectory_error_at": traj_where}

    # -- 3b. the whole run as one CasADi Function, called directly
    roll = Rollout.build(schedule)
    n_chunks = int(round(DURATION / DT)) // roll.chunk
    t0 = time.perf_counter()
    F = roll.full(n_chunks)
    full_build_s = time.perf_counter() - t0
    n = n_chunks * roll.chunk
    q = np.concatenate([p, [DT]])
    E = np.zeros((3, n))
    E[0] = np.arange(n) * DT

    def full_plain():
        Xs, Ys = F(x0, q, E)
        return np.asarray(Xs), np.asarray(Ys)

    fbuf, fevaluate = F.buffer()
    f_x0, f_q, f_E = x0.copy(), q.copy(), np.asfortranarray(E).ravel(order="F")
    f_X, f_Y = np.zeros(N_X * n), np.zeros(roll.chunk_fn.size1_out(1) * n)
    for i, a in enumerate((f_x0, f_q, f_E)):
        fbuf.set_arg(i, memoryview(a))
    fbuf.set_res(0, memoryview(f_X))
    fbuf.set_res(1, memoryview(f_Y))

    def full_buffer():
        fevaluate()
        if fbuf.ret() != 0:
            raise RuntimeError(f"rollout returned error code {fbuf.ret()}")
        return f_X.reshape((N_X, n), order="F")

    full_plain()  # warm-up
    full_buffer()
    t_plain = timed(full_plain, reps_dsc)
    t_buf = timed(full_buffer, reps_dsc)
    xf_full = t_buf["result"][:, -1]
    full_vs_sim = float(np.abs(xf_full - X_dsc_traj[:, -1]).max())
    e_full = final_error(xf_full, X_ref)
    report["dsclab_full_function"] = {
        "n_chunks": n_chunks, "build_seconds": full_build_s, "plain_call": strip(t_plain),
        "buffer_call": strip(t_buf), "error": e_full, "max_abs_diff_vs_simulate": full_vs_sim}
    say(f"[dsclab] Rollout.build(schedule).full({n_chunks}) as one Function (built in "
        f"{full_build_s:.3f} s): median {t_plain['median']:.4f} s per run with a plain call "
        f"F(X0, q, E) + conversion to NumPy, {t_buf['median']:.4f} s through a FunctionBuffer; "
        f"final state differs from simulate() by {full_vs_sim:.1e}")

    # -- 3c. the adaptive integrator and scipy's solve_ivp on the same compiled RHS
    adaptive_section(report, base, X_ref, X_ref_traj, warm["median"], quick=quick)

    # -- 4. python-control
    say()
    t0 = time.perf_counter()
    f = closed_loop_function(schedule)
    f_build_s = time.perf_counter() - t0
    tau0 = np.zeros(2)
    p_dm, tau_dm = ca.DM(p), ca.DM(tau0)

    def upd_plain(t, x, u, params):
        return np.asarray(f(t, x, p, tau0)[0]).ravel()

    def upd_call(t, x, u, params):
        return f.call([t, x, p_dm, tau_dm])[0].full().ravel()

    buf, evaluate = f.buffer()
    b_t, b_x, b_p, b_d = np.zeros(1), np.zeros(N_X), p.copy(), tau0.copy()
    b_xdot, b_y = np.zeros(N_X), np.zeros(f.size1_out(1))
    for i, a in enumerate((b_t, b_x, b_p, b_d)):
        buf.set_arg(i, memoryview(a))
    buf.set_res(0, memoryview(b_xdot))
    buf.set_res(1, memoryview(b_y))

    def upd_buffer(t, x, u, params):
        b_t[0] = t
        b_x[:] = x
        evaluate()
        return b_xdot.copy()

    variants = {"f(t, x, p, d)": upd_plain, "f.call with DM args": upd_call,
                "FunctionBuffer": upd_buffer}
    rng = np.random.default_rng(1)
    xs = x0 + 0.1 * rng.standard_normal((50, N_X))
    chk = [upd_plain(0.5, x, None, None) for x in xs]
    per_call = {}
    for name, fn in variants.items():
        if name != "f(t, x, p, d)":
            worst = max(float(np.abs(fn(0.5, x, None, None) - c).max()) for x, c in zip(xs, chk))
            if worst != 0.0:
                raise RuntimeError(f"RHS variant {name!r} differs from f(...) by {worst}")
        n_calls = 3000 if quick else 10000
        fn(0.1, x0, None, None)
        t0 = time.perf_counter()
        for _ in range(n_calls):
            fn(0.1, x0, None, None)
        per_call[name] = (time.perf_counter() - t0) / n_calls
    best = min(per_call, key=per_call.get)
    updfcn = variants[best]
    report["python_control_rhs"] = {"closed_loop_build_seconds": f_build_s,
                                    "per_call_seconds": per_call, "chosen": best,
                                    "casadi_class": f.class_name()}
    say(f"[python-control] closed_loop_function built in {f_build_s:.3f} s "
        f"({f.class_name()}, CasADi VM); updfcn cost per call: "
        + ", ".join(f"{k} {v * 1e6:.1f} us" for k, v in per_call.items())
        + f"; using the fastest ({best}); all variants give identical Xdot")

    calls = [0]

    def counting(fn):
        def wrapped(t, x, u, params):
            calls[0] += 1
            return fn(t, x, u, params)
        return wrapped

    def make_sys(fn):
        return control.nlsys(fn, None, states=N_X, inputs=0, outputs=N_X,
                             name="dsc_closed_loop")

    sys_count = make_sys(counting(updfcn))
    sys_pc = make_sys(updfcn)
    sys_call = make_sys(upd_call)
    T_1ms = np.linspace(0.0, DURATION, int(round(DURATION / DT)) + 1)
    T_1s = np.linspace(0.0, DURATION, int(round(DURATION)) + 1)

    def run_pc(system, T, atol):
        return control.input_output_response(
            system, T, 0, x0, solve_ivp_method="LSODA",
            solve_ivp_kwargs={"rtol": RTOL_OVER_ATOL * atol, "atol": atol})

    say(f"[python-control] tolerance ladder: LSODA, rtol = {RTOL_OVER_ATOL:g} x atol, "
        f"output grid T = 1 ms ({T_1ms.size} points), one run per rung; "
        f"target error <= dsclab's {e_dsc['abs']:.3e}")
    say(f"  {'atol':>7} {'rtol':>7} {'final err':>10} {'rel err':>10} {'RHS calls':>9} "
        f"{'wall [s]':>9}")
    ladder, capped = [], None
    for atol in LADDER_ATOL:
        calls[0] = 0
        gc.collect()
        t0 = time.perf_counter()
        try:
            res = run_pc(sys_count, T_1ms, atol)
            wall = time.perf_counter() - t0
            if abs(res.time[-1] - DURATION) > 1e-9:
                raise RuntimeError(f"response ends at t = {res.time[-1]}")
            err = final_error(res.states[:, -1], X_ref)
            status = "ok"
        except RuntimeError as exc:  # solve_ivp failure
            wall, err, status = time.perf_counter() - t0, None, f"failed: {exc}"
        rung = {"atol": atol, "rtol": RTOL_OVER_ATOL * atol, "error": err,
                "rhs_calls": calls[0], "seconds": wall, "status": status}
        ladder.append(rung)
        if err is None:
            say(f"  {atol:7.0e} {rung['rtol']:7.0e} {status}")
        else:
            say(f"  {atol:7.0e} {rung['rtol']:7.0e} {err['abs']:10.3e} {err['rel']:10.3e} "
                f"{calls[0]:9d} {wall:9.3f}")
        if wall > ARGS.rung_cap:
            capped = f"stopped after atol = {atol:.0e}: the rung took {wall:.1f} s " \
                     f"> cap {ARGS.rung_cap:g} s"
            break
        if quick and err is not None and err["abs"] <= e_dsc["abs"]:
            capped = "quick mode: stopped at the first matching rung"
            break
    if capped:
        say(f"  ({capped})")
    else:
        say(f"  (ladder ran to its end, atol = {LADDER_ATOL[-1]:.0e}; rtol would fall below "
            f"what LSODA accepts soon after)")
    ok = [r for r in ladder if r["error"] is not None]
    hits = [r for r in ok if r["error"]["abs"] <= e_dsc["abs"]]
    if hits:
        chosen, matched = hits[0], True
    else:
        chosen, matched = min(ok, key=lambda r: r["error"]["abs"]), False
    atol_m, rtol_m = chosen["atol"], chosen["rtol"]
    e_pc = chosen["error"]
    say(f"[python-control] matched tolerances: rtol = {rtol_m:.0e}, atol = {atol_m:.0e} "
        f"(final error {e_pc['abs']:.3e} "
        + ("<= dsclab's)" if matched else "-- NOT matched: the closest it gets)"))
    report["python_control_ladder"] = {"rtol_over_atol": RTOL_OVER_ATOL, "rungs": ladder,
                                       "stopped": capped, "matched": matched,
                                       "chosen_atol": atol_m, "chosen_rtol": rtol_m}

    # timing of the matched run: median of >= 5 if a run is < 20 s, else >= 3
    reps_pc = reps_pc_max if chosen["seconds"] < 20 else 3
    pc_note = "" if reps_pc >= 5 else " (runs >= 20 s: only 3 repetitions)"
    t_pc = timed(lambda: run_pc(sys_pc, T_1ms, atol_m), reps_pc)
    res_pc = t_pc["result"]
    e_pc = final_error(res_pc.states[:, -1], X_ref)
    traj_pc_diff = np.abs(res_pc.states - X_ref_traj[:, ::4])
    traj_pc = float(traj_pc_diff.max())
    i_w, k_w = np.unravel_index(int(np.argmax(traj_pc_diff)), traj_pc_diff.shape)
    traj_pc_where = {"signal": X_NAMES[i_w], "time": float(res_pc.time[k_w])}
    traj_pc_dsc = float(np.abs(res_pc.states - X_dsc_traj).max())
    say(f"[python-control] matched run, T = 1 ms grid: median {t_pc['median']:.4f} s over "
        f"{reps_pc} runs (min {t_pc['min']:.4f}, max {t_pc['max']:.4f}){pc_note}")

    t_pc_1s = timed(lambda: run_pc(sys_pc, T_1s, atol_m), reps_pc)
    e_pc_1s = final_error(t_pc_1s["result"].states[:, -1], X_ref)
    say(f"[python-control] matched run, T = 1 s grid ({T_1s.size} points, final state only "
        f"needed): median {t_pc_1s['median']:.4f} s; final error {e_pc_1s['abs']:.3e} "
        f"(LSODA's steps do not depend on the output grid)")

    reps_call = 3 if quick else 5
    t_pc_call = timed(lambda: run_pc(sys_call, T_1ms, atol_m), reps_call)
    e_pc_call = final_error(t_pc_call["result"].states[:, -1], X_ref)
    say(f"[python-control] matched run, T = 1 ms grid, updfcn via f.call (no FunctionBuffer): "
        f"median {t_pc_call['median']:.4f} s over {reps_call} runs")

    def rhs_ivp(t, x):
        return upd_buffer(t, x, None, None)

    def run_ivp():
        return solve_ivp(rhs_ivp, (0.0, DURATION), x0, method="LSODA", t_eval=T_1ms,
                         rtol=rtol_m, atol=atol_m)

    t_ivp = timed(run_ivp, reps_pc)
    e_ivp = final_error(t_ivp["result"].y[:, -1], X_ref)
    say(f"[scipy] solve_ivp(LSODA) directly, same RHS and tolerances, t_eval = 1 ms grid: "
        f"median {t_ivp['median']:.4f} s ({t_ivp['result'].nfev} RHS calls); the rest of the "
        f"python-control time is its per-sample post-processing")

    # agreement check (a disagreement beyond both errors would mean a bug somewhere)
    bound = 10.0 * (traj_dsc + traj_pc) + 1e-12
    agree = traj_pc_dsc <= bound
    say(f"[check] whole 1 ms trajectory: |dsclab - ref| <= {traj_dsc:.2e}, "
        f"|python-control - ref| <= {traj_pc:.2e}, |python-control - dsclab| <= "
        f"{traj_pc_dsc:.2e}: " + ("consistent" if agree else "DISAGREE (check for a bug)"))
    ref_traj_est = traj_dsc / 255.0
    say(f"        largest python-control trajectory error: {traj_pc_where['signal']} at "
        f"t = {traj_pc_where['time']:.3f} s; the reference's own trajectory error is "
        f"~{ref_traj_est:.1e} (dsclab's / 255), so differences below that are not resolved")
    report["python_control"] = {
        "T_1ms": {"timing": strip(t_pc), "error": e_pc, "trajectory_error": traj_pc,
                  "trajectory_error_at": traj_pc_where},
        "T_1s": {"timing": strip(t_pc_1s), "error": e_pc_1s},
        "T_1ms_fcall": {"timing": strip(t_pc_call), "error": e_pc_call},
        "scipy_solve_ivp_T_1ms": {"timing": strip(t_ivp), "error": e_ivp,
                                  "nfev": int(t_ivp["result"].nfev)},
        "trajectory_diff_vs_dsclab": traj_pc_dsc, "consistent": agree,
        "reference_trajectory_error_estimate": ref_traj_est}

    # -- 5. table and targets
    base_t = warm["median"]
    tol = f"rtol {rtol_m:.0e}, atol {atol_m:.0e}"
    rows = [
        ("dsclab simulate() (compiled RK4)", "dt 1 ms", e_dsc, warm),
        ("dsclab Rollout.full(60), plain call", "dt 1 ms", e_full, t_plain),
        ("dsclab Rollout.full(60), FunctionBuffer", "dt 1 ms", e_full, t_buf),
        (f"python-control LSODA, T 1 ms [{best}]", tol, e_pc, t_pc),
        (f"python-control LSODA, T 1 s [{best}]", tol, e_pc_1s, t_pc_1s),
        ("python-control LSODA, T 1 ms [f.call]", tol, e_pc_call, t_pc_call),
        ("scipy solve_ivp LSODA, t_eval 1 ms", tol, e_ivp, t_ivp),
    ]
    say()
    w = max(len(r[0]) for r in rows)
    head = (f"{'method':<{w}}  {'tolerance / dt':<23} {'final err':>10} {'rel err':>10} "
            f"{'median [s]':>10} {'runs':>4} {'x dsclab':>8}")
    say(head)
    say("-" * len(head))
    table = []
    for name, setting, err, tm in rows:
        ratio = tm["median"] / base_t
        say(f"{name:<{w}}  {setting:<23} {err['abs']:10.3e} {err['rel']:10.3e} "
            f"{fmt_s(tm['median']):>10} {tm['reps']:4d} {ratio:8.2f}")
        table.append({"method": name, "setting": setting, "error_abs": err["abs"],
                      "error_rel": err["rel"], "median_seconds": tm["median"],
                      "reps": tm["reps"], "ratio_vs_dsclab_simulate": ratio})
    say("(x dsclab = median wall time / median wall time of the warm dsclab simulate() run; "
        "errors: max over the 18 states of |X(60) - X_ref(60)|, rel = that / max|X_ref(60)|)")
    say(f"dsclab first call (compile/caching): {first_s:.3f} s "
        f"({'cache hit' if first['cache_hit'] else 'compiled in this process'}), not included "
        f"above")
    report["table"] = table

    ratio = t_pc["median"] / base_t
    ratio_1s = t_pc_1s["median"] / base_t
    acc = "matched accuracy" if matched else "closest python-control accuracy (NOT matched)"
    say()
    say(f"target: dsclab >= {SPEEDUP_TARGET:g}x faster at matched accuracy: "
        f"{'MET' if ratio >= SPEEDUP_TARGET else 'NOT MET'} (measured {ratio:.1f}x, "
        f"python-control with the 1 ms output grid, {acc})")
    say(f"  note: with a 1 s output grid (final state only) python-control is {ratio_1s:.1f}x "
        f"slower: {'MET' if ratio_1s >= SPEEDUP_TARGET else 'NOT MET'} on that basis")
    say(f"target: <= {WARM_TARGET_S:g} s per warm dsclab run: "
        f"{'MET' if base_t <= WARM_TARGET_S else 'NOT MET'} (measured {base_t:.4f} s)")
    say(f"  note: the single Function Rollout.full({n_chunks}) takes {t_buf['median']:.4f} s "
        f"through a FunctionBuffer, {t_plain['median']:.4f} s with a plain call")
    report["targets"] = {
        "speedup": {"target": SPEEDUP_TARGET, "measured": ratio, "met": ratio >= SPEEDUP_TARGET,
                    "basis": "python-control T = 1 ms grid", "matched": matched,
                    "measured_T_1s": ratio_1s, "met_T_1s": ratio_1s >= SPEEDUP_TARGET},
        "warm_run": {"target_seconds": WARM_TARGET_S, "measured_seconds": base_t,
                     "met": base_t <= WARM_TARGET_S,
                     "full_function_buffer_seconds": t_buf["median"],
                     "full_function_plain_seconds": t_plain["median"]}}

    # -- 6. dsclab's own python-control systems, and backstepping vs DSC per call in C
    say()
    say("6. dsclab.design.pcontrol: the interconnected python-control systems (compiled "
        "blocks) vs simulate(), noise-free paper run, 60 s")
    from dsclab.design.pcontrol import simulate_with_control
    scen = Scenario.load("paper-noise-free")
    pc_times, pc_trace = [], None
    for _ in range(1 if ARGS.quick else 3):
        t0 = time.perf_counter()
        pc_trace = simulate_with_control(scen, rtol=1e-10, atol=1e-12, method="LSODA")
        pc_times.append(time.perf_counter() - t0)
    sim_tr = simulate(scen.with_simulation(integrator="rk4"))
    k = np.searchsorted(sim_tr.t, pc_trace.t)
    dS1 = float(np.max(np.abs(pc_trace.S1 - sim_tr.S1[:, k])))
    pc_med = statistics.median(pc_times)
    say(f"   input_output_response (LSODA, rtol 1e-10, atol 1e-12): median {pc_med:.2f} s, "
        f"max |dS1| vs simulate() = {dS1:.2e}; simulate() warm {base_t:.4f} s -> "
        f"ratio {pc_med / base_t:.0f}x")
    from dsclab.design.functions import backstepping_function, controller_function
    from dsclab.verify.sim.cbuild import CompilerMissing, ns_per_call
    X0 = initial_state(scen)
    ref0 = np.r_[X0[7:10], scen.reference.evaluate(1.0)]
    common = [X0[0:3], X0[3:5] + 0.1, X0[5:7] + 0.1, ref0, X0[10:18], scen.gains.vector()]
    try:
        ns_dsc = ns_per_call(controller_function(), common)
        ns_bs = ns_per_call(backstepping_function(),
                            [*common, np.full(4, 0.01), scen.physical.vector()])
        say(f"   one controller call in C (-O2, all outputs): DSC {ns_dsc:.0f} ns, "
            f"backstepping {ns_bs:.0f} ns -> ratio {ns_bs / ns_dsc:.2f}")
    except CompilerMissing:
        ns_dsc = ns_bs = None
        say("   no C compiler: per-call C timing skipped")
    report["pcontrol"] = {"median_seconds": pc_med, "max_abs_dS1": dS1,
                          "ratio_vs_dsclab_simulate": pc_med / base_t,
                          "ns_per_call_dsc": ns_dsc, "ns_per_call_backstepping": ns_bs}

    if ARGS.json:
        with open(ARGS.json, "w", encoding="utf-8") as fh:
            json.dump(report, fh, indent=2)
        say(f"figures written to {ARGS.json}")
    return 0


if __name__ == "__main__":
    try:
        code = main()
    finally:
        if _TMP_CACHE is not None:
            shutil.rmtree(_TMP_CACHE, ignore_errors=True)
    sys.exit(code)
