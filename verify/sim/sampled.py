"""Sampled-data simulation: the generated controller step at its own rate inside the plant.

:func:`simulate_sampled` runs a scenario whose ``controller.sample_time`` is set
(:class:`~dsclab.design.sampling.SampledData`); :func:`~dsclab.verify.sim.simulation.simulate`
dispatches here for such scenarios.

The controller
    is the Function ``dsclab codegen`` emits,
    :func:`~dsclab.design.discrete.controller_step_function` with runtime gains,
    ``h = sample_time`` and the scenario's controller options and actuator
    limits.  Its discretization is ``simulation.discretization`` when that is
    ``"euler"`` or ``"rk4"``, else (``"continuous"``) ``"rk4"``.  It runs once
    per sample t_k = k·T_s on the measurements of :mod:`.sensors` (posture
    exact) and the reference sample at t_k.
The plant
    (6)-(8), the reference robot (9) and the wheel angles (φ̇ = x2, for the
    encoders) are advanced by classical RK4 at ``simulation.dt`` — m =
    T_s / dt substeps per sample, one compiled CasADi Function — with u held
    over the sample (zero-order hold) and the disturbance
    ``scenario.disturbance.sample(t)`` held over each dt, as in
    :func:`~dsclab.verify.sim.simulation.simulate`.
Delay
    with ``delay = true`` the u computed at sample k is applied over
    [t_{k+1}, t_{k+2}); u = 0 over [t_0, t_1), before the first output.

With T_s = dt, ideal sensors and no delay this is
:func:`~dsclab.design.discrete.sampled_step_function`, which ``simulate()``
runs for ``simulation.discretization = "rk4"`` (the tests compare the two to
1e-12).

The trace is on the dt grid.  The plant, the wheel velocities and currents,
the reference and the disturbance are the true signals at every dt.  The
controller's state xc = (x2f, x3f, â), its diagnostics (S13, S2, S3, x̄2, x̄3)
and u are what the controller holds: the values of the last sample (u: the
voltage applied, i.e. with ``delay`` the previous sample's output).  S1 is the
true tracking error (10) at every dt (the posture is measured exactly, so at the
sample instants it is the controller's own S1).  ``meta["held"]`` says so.

Examples
--------
>>> from dsclab.design.scenario import Scenario
>>> from dsclab.design.sampling import SampledData
>>> s = Scenario.load('paper-noise-free').with_simulation(duration=0.5)
>>> s = s.with_controller(sampled=SampledData(sample_time=0.01))
>>> tr = simulate_sampled(s)
>>> tr.S1.shape, tr.meta["sample_time"], tr.meta["substeps"]
((3, 501), 0.01, 10)
>>> bool((tr.u[:, 0:10] == tr.u[:, [0]]).all())   # u held over the first sample
True
"""

from __future__ import annotations

import time
from functools import lru_cache

import casadi as ca
import numpy as np

from ...design.compile import CompiledLibrary, compiled
from ...design.discrete import controller_step_function, rk4
from ...design.functions import (
    N_X,
    X_LAYOUT,
    Y_LAYOUT,
    controller_function,
    plant_function,
    reference_function,
)
from ...design.initial import initial_state
from ...design.scenario import Scenario
from ...design.schedule import Schedule
from .errors import DivergenceError
from .sensors import SensorModel
from .simulation import X_NAMES, _first_bad, _progress, _to_trace, parameter_vector
from .trace import Trace

__all__ = ["simulate_sampled", "step_discretization", "HELD", "N_Z"]

#: Plant block state: x1[3], x2[2], x3[2], reference pose[3], wheel angles φ[2].
N_Z = 12
#: What the trace holds between samples (``meta["held"]``).
HELD = ("x2f, x3f, ahat, u (applied), S13, S2, S3, xbar2, xbar3 held from the last sample; "
        "x1, x2, x3, ref, tau_d and S1 (the true tracking error of (10)) at every dt")
#: Samples between divergence checks and progress updates (at most, about 1 s at 1 ms).
CHECK_EVERY = 1000


def step_discretization(scenario: Scenario) -> str:
    """The controller step's discretization: ``simulation.discretization`` if euler/rk4, else rk4.

    Examples
    --------
    >>> step_discretization(Scenario.paper()), step_discretization(
    ...     Scenario.paper().with_simulation(discretization="euler"))
    ('rk4', 'euler')
    """
    d = scenario.simulation.discretization
    return d if d in ("euler", "rk4") else "rk4"


def _hint(scenario: Scenario) -> str:
    ts = scenario.controller.sampled.sample_time
    return (f"try a shorter controller.sample_time (now {ts:g} s), "
            "gentler gains (larger tau2/tau3 or delta1/delta2, smaller gamma), or a smaller --dt")


#: Layout of the flat controller call ``controller_sample(w[21], gains, h) -> out[22]``:
#: w = (x1, x2 measured, x3 measured, ref[6], xc[8]); out = the step's outputs in order.
W_XC = slice(13, 21)
OUT = {"u": slice(0, 2), "xc_next": slice(2, 10), "S1": slice(10, 13), "S13": slice(13, 14),
       "S2": slice(14, 16), "S3": slice(16, 18), "xbar2": slice(18, 20), "xbar3": slice(20, 22)}


@lru_cache(maxsize=16)
def _library(schedule: Schedule, m: int, discretization: str, controller, limits,
             force_vm: bool) -> CompiledLibrary:
    """Compiled ``plant_block`` (m RK4 substeps), controller step, reference and S1 functions."""
    plant = plant_function(limits=limits)
    ref_fn = reference_function(schedule)
    n_phys = plant.size1_in(5)
    z, u, phys = ca.SX.sym("z", N_Z), ca.SX.sym("u", 2), ca.SX.sym("phys", n_phys)
    e, h = ca.SX.sym("e", 3), ca.SX.sym("h")

    def g(tt, zz):  # plant (6)-(8) + reference robot (9) + wheel angles, u and τ_d held
        d = plant(zz[0:3], zz[3:5], zz[5:7], u, e[1:3], phys)
        return ca.vertcat(*d, ref_fn(tt, zz[7:10])[1], zz[3:5])

    sub = ca.Function("plant_substep", [z, u, phys, e, h], [rk4(g, e[0], z, h)],
                      ["z", "u", "phys", "e", "h"], ["z_next"], {"cse": True})
    Z0, U, P = ca.MX.sym("z0", N_Z), ca.MX.sym("u", 2), ca.MX.sym("phys", n_phys)
    E, H = ca.MX.sym("E", 3, m), ca.MX.sym("h")
    Zs = sub.mapaccum("substeps", m)(Z0, ca.repmat(U, 1, m), ca.repmat(P, 1, m), E,
                                     ca.repmat(H, 1, m))
    block = ca.Function("plant_block", [Z0, U, P, E, H], [Zs], ["z0", "u", "phys", "E", "h"],
                        ["Z"])
    # the Function dsclab codegen emits, called with its inputs and outputs stacked
    step = controller_step_function(discretization=discretization, options=controller,
                                    limits=limits)
    w, gw, hw = ca.MX.sym("w", 21), ca.MX.sym("gains", step.size1_in(5)), ca.MX.sym("h")
    out = step(w[0:3], w[3:5], w[5:7], w[7:13], w[W_XC], gw, hw)
    flat = ca.Function("controller_sample", [w, gw, hw], [ca.vertcat(*out)],
                       ["w", "gains", "h"], ["out"])
    # S1 of (10) depends on the posture and the reference only (a free symbol would raise here)
    ctrl = controller_function(controller)
    syms = [ca.SX.sym(n, ctrl.size1_in(i)) for i, n in enumerate(ctrl.name_in())]
    s1 = ca.Function("tracking_error", [syms[0], syms[3]],
                     [ctrl(*syms)[ctrl.name_out().index("S1")]], ["x1", "ref"], ["S1"])
    tt = ca.SX.sym("t")
    zr = ca.Function("reference_sample", [tt], [ref_fn(tt, ca.SX.zeros(3))[0]], ["t"], ["zr"])
    return compiled([block, flat, s1, zr], tag=f"sampled{m}_{discretization}", force_vm=force_vm)


class _Buffered:
    """A CasADi Function evaluated through a ``FunctionBuffer`` bound to NumPy arrays."""

    def __init__(self, fn: ca.Function):
        self.args = [np.zeros(fn.nnz_in(i)) for i in range(fn.n_in())]
        self.res = [np.zeros(fn.nnz_out(i)) for i in range(fn.n_out())]
        self._buf, self._eval = fn.buffer()
        for i, a in enumerate(self.args):
            self._buf.set_arg(i, memoryview(a))
        for i, r in enumerate(self.res):
            self._buf.set_res(i, memoryview(r))
        self.name = fn.name()

    def __call__(self) -> None:
        self._eval()
        if self._buf.ret() != 0:
            raise RuntimeError(f"compiled {self.name} returned error code {self._buf.ret()}")


def simulate_sampled(scenario: Scenario, *, progress: bool = False,
                     force_vm: bool = False) -> Trace:
    """Run ``scenario`` with its sampled-data controller (module docstring); returns a :class:`Trace`.

    Parameters
    ----------
    scenario
        A scenario with ``controller.sampled.sample_time`` set (a whole
        multiple of ``simulation.dt``, checked by the scenario).
    progress
        Show a progress bar on stderr.
    force_vm
        Use CasADi's virtual machine instead of compiled C.

    Returns
    -------
    Trace
        On the dt grid; ``meta`` as :func:`~dsclab.verify.sim.simulation.simulate`'s
        (``integrator`` is ``"rk4"``, the plant's) plus ``sample_time``,
        ``substeps`` (m = T_s/dt), ``step_discretization``, ``sensors``
        (:meth:`~dsclab.verify.sim.sensors.SensorModel.describe`), ``delay``,
        ``held`` (:data:`HELD`) and, with actuator limits, ``limits``
        (:func:`dsclab.verify.sim.limits.limit_activity`).

    Raises
    ------
    DivergenceError
        When a signal becomes non-finite or exceeds ``simulation.max_abs``,
        with the time, the signal, the partial trace and a hint naming
        ``controller.sample_time``.
    ValueError
        For a scenario without ``controller.sample_time``.
    """
    from .budget import check_trace
    sampled = scenario.controller.sampled
    if not sampled.enabled:
        raise ValueError("simulate_sampled: the scenario has no controller.sample_time "
                         "(simulate() runs it)")
    check_trace(scenario)
    t0 = time.perf_counter()
    opts = scenario.simulation
    n, dt, ts = opts.n_steps, opts.dt, sampled.sample_time
    m = round(ts / dt)
    n_samples = -(-n // m)                    # samples that start before t_n
    t = np.arange(n + 1) * dt
    tau_d = scenario.disturbance.sample(t)
    tau_d[:, -1] = 0.0
    disc = step_discretization(scenario)
    lib = _library(scenario.reference, m, disc, scenario.controller, scenario.actuator, force_vm)
    block, step = _Buffered(lib["plant_block"]), _Buffered(lib["controller_sample"])
    p = parameter_vector(scenario)
    n_phys = scenario.physical.vector().size
    M = Y_LAYOUT
    X = np.zeros((N_X, n + 1))
    Y = np.zeros((M["zr"].stop, n + 1))   # S1 rows are filled at the end (_finish)
    X[:, 0] = initial_state(scenario)
    Y[M["zr"]] = np.asarray(lib["reference_sample"].map(n + 1)(t))
    sensors = SensorModel(sampled, seed=scenario.disturbance.seed, n_samples=n_samples + 1)
    # per sample k: the step's outputs, the controller state it started from, the u applied
    out = np.zeros((n_samples + 1, 22))
    xc = np.zeros((n_samples + 2, 8))
    u_app = np.zeros((n_samples + 1, 2))
    xc[0] = X[10:18, 0]
    n_pad = n_samples * m   # the last block may run past t_n: padded, computed, dropped
    E_all = np.zeros((3, n_pad))
    E_all[0] = np.arange(n_pad) * dt
    E_all[1:, :n] = tau_d[:, :n]
    z_out = block.res[0].reshape((N_Z, m), order="F")
    z_in, E_buf, w = block.args[0], block.args[3].reshape((3, m), order="F"), step.args[0]
    block.args[2][:] = p[:n_phys]
    block.args[4][0] = dt
    step.args[1][:] = p[n_phys:]
    step.args[2][0] = ts
    res = step.res[0]
    meta = {"scenario": scenario.name, "integrator": "rk4", "integrator_requested": opts.integrator,
            "dt": dt, "discretization": opts.discretization, "step_discretization": disc,
            "controller": scenario.controller.kind,
            "adaptation": scenario.controller.adaptation, "duration": opts.duration,
            "noise": scenario.disturbance.kind != "none", "seed": scenario.disturbance.seed,
            "figure_time_offset": scenario.figure_time_offset, "sample_time": ts,
            "substeps": m, "sensors": sensors.describe(), "delay": sampled.delay,
            "held": HELD, "native": lib.native, "compile_seconds": lib.compile_seconds}
    ideal = sensors.ideal

    def control(k: int, j: int) -> None:
        """The controller step at sample k (column j of the grid): fills ``out[k]``."""
        w[0:10] = X[0:10, j]          # x1, x2, x3, reference pose (x_r, y_r, θ_r)
        if not ideal:
            w[3:5], w[5:7] = sensors.measure(k, x2=X[3:5, j], x3=X[5:7, j], phi=z_in[10:12])
        w[10:13] = Y[M["zr"], j]
        w[W_XC] = xc[k]
        step()
        out[k] = res
        xc[k + 1] = res[OUT["xc_next"]]
        if not sampled.delay:
            u_app[k] = res[OUT["u"]]
        elif k > 0:                   # delay: u of sample k-1; u = 0 before the first output
            u_app[k] = out[k - 1, OUT["u"]]

    def expand(k0: int, k1: int) -> tuple[int, int]:
        """Fill the grid columns held from samples k0 .. k1-1; returns their range."""
        j0, j1 = k0 * m, min(k1 * m, n + 1)
        idx = np.arange(j0, j1) // m
        X[10:18, j0:j1] = xc[idx].T
        Y[M["u"], j0:j1] = u_app[idx].T
        for name in ("S13", "S2", "S3", "xbar2", "xbar3"):
            Y[M[name], j0:j1] = out[idx, OUT[name]].T
        return j0, j1

    def diverged(j: int, name: str, value: float) -> DivergenceError:
        meta["diverged"] = {"time": float(t[j]), "signal": name, "value": value}
        partial = _finish(lib, t[:j], X[:, :j], Y[:, :j], tau_d[:, :j], meta)
        return DivergenceError(time=float(t[j]), signal=name, value=value, bound=opts.max_abs,
                               hint=_hint(scenario), partial=partial)

    def check(j0: int, j1: int) -> None:   # X columns j0+1 .. j1 and Y columns j0 .. j1-1
        bad = _first_bad(X[:, j0 + 1:j1 + 1], Y[:, j0:j1], opts.max_abs)
        if bad is not None:
            c, name, value = bad
            raise diverged(j0 + c + (1 if name in X_NAMES else 0), name, value)

    t_run = time.perf_counter()
    bar = _progress(progress, opts.duration, f"simulate {scenario.name} (sampled {ts:g} s)")
    every = max(1, CHECK_EVERY // m)
    try:
        k_done = 0
        for k in range(n_samples):
            j = k * m
            control(k, j)
            z_in[0:10] = X[0:10, j]
            block.args[1][:] = u_app[k]
            E_buf[:] = E_all[:, j:j + m]
            block()
            stop = min(j + m, n)
            X[0:10, j + 1:stop + 1] = z_out[0:10, :stop - j]
            z_in[10:12] = z_out[10:12, m - 1]   # wheel angles at t_{k+1} (encoders)
            if (k + 1) % every == 0 or k == n_samples - 1:
                j0, _ = expand(k_done, k + 1)
                check(j0, min((k + 1) * m, n))
                if bar is not None:
                    bar.update(round((min((k + 1) * m, n) - j0) * dt, 6))
                k_done = k + 1
        if n % m == 0:   # t_n is a sample instant: the controller's outputs there
            control(n_samples, n)
            expand(n_samples, n_samples + 1)
        else:            # t_n inside the last hold
            expand(n_samples - 1, n_samples)
        bad = _first_bad(X[:, n:], Y[:, n:], opts.max_abs)
        if bad is not None:
            raise diverged(n, bad[1], bad[2])
    finally:
        if bar is not None:
            bar.close()
    meta["run_seconds"] = time.perf_counter() - t_run
    meta["setup_seconds"] = t_run - t0
    trace = _finish(lib, t, X, Y, tau_d, meta)
    if scenario.actuator.active:
        from .limits import limit_activity
        trace.meta["actuator"] = scenario.actuator.to_dict()
        trace.meta["limits"] = limit_activity(trace, scenario)
    trace.meta["notes"] = list(scenario.notes)
    return trace


def _finish(lib: CompiledLibrary, t, X, Y, tau_d, meta) -> Trace:
    """The trace, with S1 the true tracking error (10) at every sample."""
    if t.size:
        ref = np.vstack([X[X_LAYOUT["xr"]], Y[Y_LAYOUT["zr"]]])
        Y[Y_LAYOUT["S1"]] = np.asarray(lib["tracking_error"].map(t.size)(X[X_LAYOUT["x1"]], ref))
    return _to_trace(t, X, Y, tau_d, meta)
