"""Closed-loop simulation of a scenario: compiled RK4 or Euler, DOP853 (:mod:`.adaptive`), cvodes.

``simulation.integrator = "auto"`` (the default) runs the adaptive integrator
when the disturbance is off and RK4 otherwise
(:meth:`~dsclab.design.scenario.SimulationOptions.resolved`).

Examples
--------
>>> from dsclab.design.scenario import Scenario
>>> s = Scenario.load('paper-noise-free').with_simulation(duration=0.5)
>>> tr = simulate(s)
>>> float(tr.t[-1]), tr.S1.shape
(0.5, (3, 501))
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

from ...design.functions import N_X, X_LAYOUT, Y_LAYOUT
from ...design.initial import initial_state
from ...design.scenario import Scenario
from ...design.errors import ScenarioError
from .adaptive import HINT as ADAPTIVE_HINT
from .adaptive import AdaptiveFailure, adaptive_chunks, adaptive_for
from .cvodes import HINT as CVODES_HINT
from .cvodes import SolverFailure, compiled_rhs, cvodes_chunks
from .errors import DivergenceError, IntegratorError
from .rollout import DEFAULT_CHUNK, Rollout
from .trace import Trace

__all__ = ["simulate", "initial_state", "parameter_vector", "resolve_integrator", "X_NAMES",
           "Y_NAMES", "HINTS", "FAILURE_HINTS"]

_X_LABELS = ["x", "y", "theta", "v1", "v2", "ia1", "ia2", "x_r", "y_r", "theta_r",
             "x2f1", "x2f2", "x3f1", "x3f2", "ahat1", "ahat2", "ahat3", "ahat4"]
_Y_LABELS = ["u1", "u2", "S11", "S12", "Sbar13", "S13", "S21", "S22", "S31", "S32",
             "xbar21", "xbar22", "xbar31", "xbar32", "v_r", "omega_r", "vdot_r"]


def _names(layout, labels):
    out = []
    for block, sl in layout.items():
        for i in range(sl.start, sl.stop):
            out.append(f"{block}[{i - sl.start}] ({labels[i]})")
    return out


#: Readable names of the closed-loop state and output rows, for divergence reports.
X_NAMES = _names(X_LAYOUT, _X_LABELS)
Y_NAMES = _names(Y_LAYOUT, _Y_LABELS)

_GENTLER = "gentler gains (larger tau2/tau3 or delta1/delta2, smaller gamma)"
#: What to try after a divergence, by integrator: never the integrator already in use.
HINTS = {
    "rk4": f"try --integrator cvodes, a smaller --dt, or {_GENTLER}",
    "euler": f"try --integrator rk4, a smaller --dt, or {_GENTLER}",
    "cvodes": (f"try tighter simulation.rtol / simulation.atol, --integrator rk4 with a "
               f"smaller --dt, or {_GENTLER}"),
    "adaptive": (f"try tighter simulation.rtol / simulation.atol, --integrator cvodes, "
                 f"--integrator rk4 with a smaller --dt, or {_GENTLER}"),
}
#: What to try after an integrator failure, by integrator.
FAILURE_HINTS = {"cvodes": CVODES_HINT, "adaptive": ADAPTIVE_HINT}


def parameter_vector(scenario: Scenario) -> np.ndarray:
    """p = (physical, gains), the parameter input of the closed loop.

    Examples
    --------
    >>> parameter_vector(Scenario.paper()).shape
    (39,)
    """
    return np.concatenate([scenario.physical.vector(), scenario.gains.vector()])


def _first_bad(X: np.ndarray, Y: np.ndarray, bound: float):
    """(column, name, value) of the first non-finite or out-of-bound entry, or None."""
    bad_x = ~np.isfinite(X) | (np.abs(X) > bound)
    bad_y = ~np.isfinite(Y) | (np.abs(Y) > bound)
    cols = np.flatnonzero(bad_x.any(axis=0) | bad_y.any(axis=0))
    if cols.size == 0:
        return None
    j = int(cols[0])
    if bad_y[:, j].any():  # column j of Y is a sample before column j of X (see simulate)
        i = int(np.flatnonzero(bad_y[:, j])[0])
        return j, Y_NAMES[i], float(Y[i, j])
    i = int(np.flatnonzero(bad_x[:, j])[0])
    return j, X_NAMES[i], float(X[i, j])


def _to_trace(t, X, Y, tau_d, meta) -> Trace:
    L, M = X_LAYOUT, Y_LAYOUT
    return Trace(
        t=t, x1=X[L["x1"]], x2=X[L["x2"]], x3=X[L["x3"]], x2f=X[L["x2f"]], x3f=X[L["x3f"]],
        ahat=X[L["ahat"]], ref=np.vstack([X[L["xr"]], Y[M["zr"]]]), S1=Y[M["S1"]],
        S13=Y[M["S13"]], S2=Y[M["S2"]], S3=Y[M["S3"]], xbar2=Y[M["xbar2"]],
        xbar3=Y[M["xbar3"]], u=Y[M["u"]], tau_d=tau_d, meta=meta)


def _progress(enabled: bool, total: float, desc: str):
    if not enabled:
        return None
    from tqdm import tqdm
    return tqdm(total=round(total, 6), unit="s sim", desc=desc, leave=False,
                bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.0f}/{total:.0f} s "
                           "[{elapsed}<{remaining}]")


def resolve_integrator(scenario: Scenario, *, controller_lib: bool = False,
                       native: bool = True) -> str:
    """The integrator :func:`simulate` runs for ``scenario``: ``"auto"`` resolved.

    ``"auto"`` is :meth:`~dsclab.design.scenario.SimulationOptions.resolved` with
    the scenario's disturbance, except that it stays ``"rk4"`` when the compiled
    adaptive driver is not available (``native`` false: no C compiler or
    ``force_vm``).  ``"euler"`` and the other names are returned as they are.

    Examples
    --------
    >>> resolve_integrator(Scenario.load('paper-noise-free')), resolve_integrator(Scenario.paper())
    ('adaptive', 'rk4')
    >>> resolve_integrator(Scenario.load('paper-noise-free'), native=False)
    'rk4'
    """
    name = scenario.simulation.resolved(noise=scenario.disturbance.active,
                                        controller_lib=controller_lib)
    if name == "adaptive" and scenario.simulation.integrator == "auto" and not native:
        return "rk4"
    return name


def simulate(scenario: Scenario, *, progress: bool = False, force_vm: bool = False,
             chunk: int = DEFAULT_CHUNK, controller_lib: str | None = None) -> Trace:
    """Run the closed loop of ``scenario`` and return its :class:`Trace`.

    Parameters
    ----------
    scenario
        What to run; ``scenario.simulation`` selects integrator, step and horizon.
    progress
        Show a progress bar on stderr.
    force_vm
        Use CasADi's virtual machine instead of compiled C (``"auto"`` then
        resolves to ``"rk4"``; ``"adaptive"`` exists only as compiled C).
    chunk
        RK4 steps or adaptive output samples per compiled call, or cvodes
        segments per call (divergence is checked and progress shown after each call).
    controller_lib
        Path of a shared library written by ``dsclab codegen``: run its
        compiled ``dsc_controller_step`` (through ``casadi.external``) as a
        sampled-data controller.  Its discretization, and its gains and
        sample period when compiled in, must match the scenario
        (:class:`~dsclab.design.errors.ScenarioError` otherwise).

    Returns
    -------
    Trace
        On the ``dt`` grid whatever the integrator; ``meta["integrator"]`` is the
        integrator that ran (``"auto"`` resolved, the request in
        ``meta["integrator_requested"]``); ``meta["figure_time_offset"]`` is the
        scenario's (what :func:`dsclab.verify.studies.paper_data.compare` shifts
        the digitized curves by); the adaptive integrator adds
        ``meta["step_statistics"]`` (accepted and rejected steps, right-hand-side
        evaluations, hard stops, rtol, atol).  With actuator limits
        (``scenario.actuator``) every integrator runs the clamped loop, and
        ``meta["actuator"]`` (the limits), ``meta["limits"]``
        (:func:`~dsclab.verify.sim.limits.limit_activity`) and ``meta["notes"]``
        (:attr:`~dsclab.design.scenario.Scenario.notes`) are added.  A
        sampled-data scenario (``controller.sample_time``) is run by
        :func:`dsclab.verify.sim.sampled.simulate_sampled`.

    Raises
    ------
    DivergenceError
        When a signal becomes non-finite or exceeds ``simulation.max_abs``;
        it carries the time, the signal and the partial trace up to there.
    IntegratorError
        When cvodes or the adaptive integrator itself fails (a step-size
        collapse, an exhausted step budget); it carries the time, the step size
        and the solver's message, and the partial trace up to the last good
        sample.  Never reported as a divergence.
    ScenarioError
        For ``integrator = "adaptive"`` without a C compiler (or with ``force_vm``),
        for ``integrator = "euler"`` with ``controller_lib`` (a library is a
        sampled-data controller, whose plant is integrated by RK4), and for
        ``controller_lib`` with a sampled-data scenario (``controller.sample_time``).
    """
    from .budget import check_trace
    check_trace(scenario)  # BudgetError before any array: see dsclab.verify.sim.budget
    if scenario.controller.sampled.enabled:
        if controller_lib is not None:
            raise ScenarioError("controller.sample_time", "no value with --controller-lib (a "
                                "controller library runs at the simulation step dt; the "
                                "sampled-data simulation runs the generated step itself)",
                                scenario.controller.sampled.sample_time)
        from .sampled import simulate_sampled
        return simulate_sampled(scenario, progress=progress, force_vm=force_vm)
    opts = scenario.simulation
    n, dt = opts.n_steps, opts.dt
    t = np.arange(n + 1) * dt
    tau_d = scenario.disturbance.sample(t)
    tau_d[:, -1] = 0.0  # no step starts at the last sample
    p = parameter_vector(scenario)
    X = np.empty((N_X, n + 1))
    Y = np.empty((len(Y_NAMES), n + 1))
    X[:, 0] = initial_state(scenario)
    t0 = time.perf_counter()
    integrator = resolve_integrator(scenario, controller_lib=controller_lib is not None)
    if integrator == "euler" and controller_lib is not None:
        raise ScenarioError("simulation.integrator", '"rk4" or "auto" with --controller-lib '
                            "(a compiled controller is sampled-data; its plant is integrated "
                            "by rk4)", opts.integrator)
    if controller_lib is not None:
        from .controller_lib import load_controller_library
        lib = load_controller_library(controller_lib)
        lib.check_scenario(scenario)
    integ = None
    if integrator == "adaptive":
        integ = adaptive_for(scenario, chunk=chunk, force_vm=force_vm)
        # the same rule once it is known whether the driver is compiled C
        integrator = resolve_integrator(scenario, controller_lib=controller_lib is not None,
                                        native=integ.native)
        if not integ.native:
            if integrator == "adaptive":
                raise ScenarioError("simulation.integrator", '"rk4", "cvodes" or "auto" without '
                                    "a C compiler (the adaptive integrator exists only as "
                                    "compiled C)", opts.integrator)
            integ = None   # "auto" without compiled C: resolved to rk4 above
    meta = {"scenario": scenario.name, "integrator": integrator,
            "integrator_requested": opts.integrator, "dt": dt,
            "discretization": opts.discretization, "controller": scenario.controller.kind,
            "adaptation": scenario.controller.adaptation,
            "duration": opts.duration, "noise": scenario.disturbance.kind != "none",
            "seed": scenario.disturbance.seed,
            "figure_time_offset": scenario.figure_time_offset}
    if controller_lib is not None:
        meta["controller_lib"] = str(controller_lib)
    stats: dict = {}
    if integ is not None:
        binary = integ.binary
        native = binary.native

        def outputs(tk, xk, pk):
            return integ.outputs_fn(tk, xk, pk, ca.DM.zeros(2))
        runner = adaptive_chunks(integ, p, t, tau_d, X, Y, rtol=opts.rtol, atol=opts.atol,
                                 stats=stats)
    else:
        # cvodes uses the compiled outputs function of the same build (cached on disk)
        roll = Rollout.build(scenario.reference, chunk=chunk, force_vm=force_vm,
                             discretization=opts.discretization, controller_lib=controller_lib,
                             controller=scenario.controller,
                             method="euler" if integrator == "euler" else "rk4",
                             limits=scenario.actuator)
        binary, outputs = roll.binary, roll.outputs_fn
        if integrator in ("rk4", "euler"):
            native = roll.binary.native or controller_lib is not None
            runner = _fixed_step_chunks(roll, p, dt, t, tau_d, X, Y)
        else:
            native = compiled_rhs(scenario, force_vm=force_vm)[1]  # its right-hand side is C
            runner = cvodes_chunks(scenario, p, t, X, chunk=chunk, force_vm=force_vm)
    meta.update(native=native, compile_seconds=binary.compile_seconds)
    fills_y = integrator in ("rk4", "euler", "adaptive")   # their chunks return Y themselves
    mapped: dict[int, ca.Function] = {}

    def diverged(k: int, name: str, value: float) -> DivergenceError:
        meta["diverged"] = {"time": float(t[k]), "signal": name, "value": value}
        _add_stats(meta, stats, opts)
        partial = _to_trace(t[:k], X[:, :k], Y[:, :k], tau_d[:, :k], meta)
        return DivergenceError(time=float(t[k]), signal=name, value=value,
                               bound=opts.max_abs, hint=HINTS[integrator],
                               partial=partial)

    def outputs_at(start: int, stop: int) -> None:
        m = stop - start
        if m not in mapped:
            mapped[m] = outputs.map(m)
        Y[:, start:stop] = np.asarray(mapped[m](t[start:stop], X[:, start:stop], p))

    def check(start: int, stop: int) -> None:
        bad = _first_bad(X[:, start + 1:stop + 1], Y[:, start:stop], opts.max_abs)
        if bad is not None:
            j, name, value = bad
            # column j of X is sample start+1+j; of Y, sample start+j
            raise diverged(start + j + (1 if name in X_NAMES else 0), name, value)

    t_run = time.perf_counter()
    bar = _progress(progress, opts.duration, f"simulate {scenario.name} ({integrator})")
    try:
        done = 0
        for start, stop in runner:
            if not fills_y:
                outputs_at(start, stop)
            check(start, stop)
            done = stop
            if bar is not None:
                bar.update(round((stop - start) * dt, 6))
    except (SolverFailure, AdaptiveFailure) as exc:
        good = min(exc.good, n + 1)
        if good - 1 > done:  # samples of the failing block that the solver still got right
            if not fills_y:
                outputs_at(done, good - 1)
            check(done, good - 1)
        if good > 0:
            Y[:, good - 1] = np.asarray(outputs(t[good - 1], X[:, good - 1], p)).ravel()
            bad = _first_bad(X[:, good - 1:good], Y[:, good - 1:good], opts.max_abs)
            if bad is not None:
                raise diverged(good - 1, bad[1], bad[2]) from None
        meta["integrator_failed"] = {"time": exc.time, "step": exc.step,
                                     "message": exc.message}
        _add_stats(meta, stats, opts)
        raise IntegratorError(time=exc.time, integrator=integrator, step=exc.step,
                              solver_message=exc.message, hint=FAILURE_HINTS[integrator],
                              partial=_to_trace(t[:good], X[:, :good], Y[:, :good],
                                                tau_d[:, :good], meta)) from None
    finally:
        if bar is not None:
            bar.close()
    Y[:, n] = np.asarray(outputs(t[n], X[:, n], p)).ravel()
    bad = _first_bad(X[:, n:], Y[:, n:], opts.max_abs)
    if bad is not None:
        raise diverged(n, bad[1], bad[2])
    meta["run_seconds"] = time.perf_counter() - t_run
    meta["setup_seconds"] = t_run - t0
    _add_stats(meta, stats, opts)
    trace = _to_trace(t, X, Y, tau_d, meta)
    if scenario.actuator.active:
        from .limits import limit_activity
        meta["actuator"] = scenario.actuator.to_dict()
        meta["limits"] = limit_activity(trace, scenario)
        meta["notes"] = list(scenario.notes)
    return trace


def _add_stats(meta: dict, stats: dict, opts) -> None:
    """The adaptive integrator's step statistics (none for the other integrators)."""
    if stats:
        meta["step_statistics"] = {**stats, "rtol": opts.rtol, "atol": opts.atol}


def _fixed_step_chunks(roll: Rollout, p, dt, t, tau_d, X, Y):
    """Advance X, Y chunk by chunk; yields the (start, stop) sample range just done.

    The compiled chunk is evaluated through a CasADi ``FunctionBuffer`` bound to
    NumPy arrays, which avoids converting 35 000 numbers to and from ``DM`` per call.
    """
    n = t.size - 1
    K = roll.chunk
    q = np.concatenate([p, [dt]])
    x0 = np.zeros(X.shape[0])
    # flat buffers (CasADi binds 1-D contiguous memory), viewed column-major
    flat = [np.zeros(3 * K), np.zeros(X.shape[0] * K), np.zeros(Y.shape[0] * K)]
    E, Xo, Yo = (a.reshape((-1, K), order="F") for a in flat)
    buf, evaluate = roll.chunk_fn.buffer()
    for i, arr in enumerate((x0, q, flat[0])):
        buf.set_arg(i, memoryview(arr))
    buf.set_res(0, memoryview(flat[1]))
    buf.set_res(1, memoryview(flat[2]))
    for start in range(0, n, K):
        stop = min(start + K, n)
        m = stop - start
        E[0, :m] = t[start:stop]
        E[1:, :m] = tau_d[:, start:stop]
        if m < K:  # pad the last chunk; its extra columns are dropped
            E[0, m:] = t[stop - 1] + dt * np.arange(1, K - m + 1)
            E[1:, m:] = 0.0
        x0[:] = X[:, start]
        evaluate()
        if buf.ret() != 0:
            raise RuntimeError(f"compiled rollout returned error code {buf.ret()}")
        X[:, start + 1:stop + 1] = Xo[:, :m]
        Y[:, start:stop] = Yo[:, :m]
        yield start, stop
