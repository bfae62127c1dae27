"""An error-controlled integrator compiled like the RK4 rollout: Dormand–Prince pairs in C.

The driver (``rk_embedded.c``, shipped beside this module) is one of two
embedded Runge–Kutta methods, chosen by ``method``:

- ``"dop853"`` (the default, :data:`DEFAULT_METHOD`): Dormand–Prince 8(5,3), Hairer's
  DOP853 as ported by scipy (``solve_ivp(method="DOP853")``): 12 stages with FSAL,
  the combined 3rd/5th-order error estimate, scipy's step-size control and the
  7th-order dense output, whose 3 extra stages are computed only for steps that
  contain an output sample;
- ``"dopri5"``: Dormand–Prince 5(4), Hairer's DOPRI5, with FSAL, Hairer's PI
  step-size control and the 4th-order dense output of ``contd5``.

Both start with Hairer's ``hinit`` step (or a step carried over from the
previous call) and read the output samples off the interpolant, so the samples
never shorten a step.  The driver is written as two CasADi *external*
functions and compiled in one translation unit with the CasADi-generated C of
the right-hand side and the outputs (both built from the same
``f(t, X, p, d) -> (Xdot, Y)``, for the closed loop
:func:`~dsclab.design.functions.closed_loop_function`: no law is retyped),
with the system C compiler, and cached on disk by
:func:`~dsclab.design.compile.compiled` (the key hashes the whole source).
All work memory comes from CasADi's ``w``: the functions are reentrant.

``adaptive_chunk(X0, q, E[3×K]) -> (X[nx×K], Y[ny×K], info[9])`` mirrors the RK4
chunk of :mod:`.rollout`: column k of ``E`` is ``(t_k, d1, d2)`` with ``d`` held
over ``[t_k, t_k+1)``; column k of ``X`` is the state at ``t_k+1`` (``t_k + dt``
for the last column), column k of ``Y`` the outputs at ``t_k``.
``adaptive_final(X0, q, E) -> (Xf, info)`` does the same integration without
the per-sample outputs.  ``q = (p, dt, rtol, atol, h0, max_steps, m)``: ``h0 <= 0``
asks for ``hinit``; only the first ``m`` columns are used.  The integration
lands exactly, and restarts the FSAL stage, wherever ``d`` changes from one
column to the next, at the ``jumps`` of the right-hand side (the reference
schedule's segment boundaries) and at the end of the call.  ``info`` is
:data:`INFO_FIELDS`; a status other than 0 means a step-size collapse
(h < 1e-12·max(1, |t|)), an exhausted step budget or an evaluation error, with
``t`` and ``h`` saying where.

Examples
--------
Exponential decay x' = -x + d with d = 1 from t = 0.5 on, sampled every 0.25:

>>> import casadi as ca, numpy as np
>>> t, x, p, d = ca.SX.sym('t'), ca.SX.sym('x'), ca.SX.sym('p', 0), ca.SX.sym('d', 2)
>>> f = ca.Function('f', [t, x, p, d], [-x + d[0], x])
>>> integ = AdaptiveIntegrator.build(f, chunk=4)
>>> E = np.array([[0, .25, .5, .75], [0, 0, 1, 1], [0, 0, 0, 0]], dtype=float)
>>> run = integ.run([1.0], [], E, dt=0.25, rtol=1e-10, atol=1e-12)
>>> exact = [np.exp(-.25), np.exp(-.5), 1 + (np.exp(-.5) - 1) * np.exp(-.25), 1 + (np.exp(-.5) - 1) * np.exp(-.5)]
>>> bool(np.allclose(run.X[0], exact, rtol=0, atol=1e-9)), run.status, run.stops >= 2
(True, 0, True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from typing import Sequence

import casadi as ca
import numpy as np

from ...design.compile import CompiledLibrary, compiled

__all__ = ["AdaptiveIntegrator", "AdaptiveRun", "AdaptiveFailure", "adaptive_for",
           "adaptive_chunks", "INFO_FIELDS", "STATUS", "MAX_STEPS_PER_CHUNK", "HINT",
           "METHODS", "DEFAULT_METHOD"]

#: The embedded pairs of the compiled driver, with the value of its ``DP_METHOD``.
METHODS = {"dopri5": 5, "dop853": 853}
#: The method of ``integrator = "adaptive"``: DOP853 needs about half the
#: right-hand-side evaluations of DOPRI5 at the paper's tolerances (benchmarks/README.md).
DEFAULT_METHOD = "dop853"

#: The entries of the ``info`` output, in order.
INFO_FIELDS = ("status", "t", "h", "steps", "rejected", "rhs_evaluations", "h_next", "stops",
               "samples")
#: What a non-zero status means.
STATUS = {0: "ok", 1: "step size collapsed below 1e-12 max(1, |t|) (stiff or singular)",
          2: "step budget exhausted", 3: "the right-hand side or the outputs returned an error"}
#: Step attempts one chunk call may make before it gives up (status 2).
MAX_STEPS_PER_CHUNK = 1_000_000
#: What to try when the adaptive integrator itself fails.
HINT = ("try --integrator cvodes (implicit, for stiff gain sets), --integrator rk4 with a "
        "smaller --dt, or looser simulation.rtol / simulation.atol in the scenario")


class AdaptiveFailure(RuntimeError):
    """The adaptive integrator failed; ``good`` output samples (0 .. good-1) of ``X`` are valid.

    Attributes
    ----------
    good : int
        Number of valid samples.
    time, step : float
        Where it failed and the step size it last tried (s).
    message : str
        What went wrong, on one line.
    """

    def __init__(self, *, good: int, time: float, step: float, message: str):
        self.good, self.time, self.step, self.message = good, time, step, message
        super().__init__(message)


@dataclass(frozen=True)
class AdaptiveRun:
    """What one call of the compiled driver returned.

    Attributes
    ----------
    X, Y : ndarray or None
        States at the ends and outputs at the starts of the sample intervals
        (``None`` from :meth:`AdaptiveIntegrator.final`).
    xf : ndarray
        State at the end of the last sample interval done.
    info : dict
        :data:`INFO_FIELDS` → value (``status`` and counts as int).
    """

    X: np.ndarray | None
    Y: np.ndarray | None
    xf: np.ndarray
    info: dict

    @property
    def status(self) -> int:
        """0 on success, else a key of :data:`STATUS`."""
        return self.info["status"]

    @property
    def stops(self) -> int:
        """Hard stops (exact landings) made."""
        return self.info["stops"]


def _info(raw) -> dict:
    values = np.asarray(raw, dtype=float).ravel()
    out = dict(zip(INFO_FIELDS, (float(v) for v in values)))
    for key in ("status", "steps", "rejected", "rhs_evaluations", "stops", "samples"):
        out[key] = int(out[key])
    return out


def _driver_source() -> str:
    return resources.files(__package__).joinpath("rk_embedded.c").read_text(encoding="utf-8")


@dataclass(frozen=True)
class AdaptiveIntegrator:
    """The compiled driver (DOP853 or DOPRI5) of one right-hand side.

    Attributes
    ----------
    chunk : int
        Samples (columns of ``E``) per call.
    chunk_fn, final_fn : casadi.Function or None
        ``adaptive_chunk`` and ``adaptive_final`` (None without a C compiler).
    outputs_fn : casadi.Function
        ``adaptive_outputs(t, X, p, d) -> Y``.
    binary : CompiledLibrary
        Where they come from.
    jumps : tuple of float
        Times where the right-hand side jumps (hard stops).
    method : str
        A key of :data:`METHODS`.
    """

    chunk: int
    chunk_fn: ca.Function | None
    final_fn: ca.Function | None
    outputs_fn: ca.Function
    binary: CompiledLibrary
    jumps: tuple[float, ...]
    method: str = DEFAULT_METHOD

    @property
    def native(self) -> bool:
        """Whether the driver is available (it exists only as compiled C)."""
        return self.chunk_fn is not None

    @classmethod
    def build(cls, f: ca.Function, *, chunk: int, jumps: Sequence[float] = (),
              tag: str = "adaptive", force_vm: bool = False,
              method: str = DEFAULT_METHOD) -> "AdaptiveIntegrator":
        """Generate, compile (or fetch from the cache) and load the driver of ``f``.

        Parameters
        ----------
        f
            ``f(t, X[nx], p[np], d[2]) -> (Xdot[nx], Y[ny])``, any CasADi Function
            of that signature (SX or MX; it is inlined into SX).
        chunk
            Samples per call (K).
        jumps
            Times where ``f`` jumps in ``t``: the integration lands there.
        tag
            Name of the cache entry.
        force_vm
            Do not compile: the driver is then unavailable (:attr:`native` is False).
        method
            ``"dop853"`` or ``"dopri5"`` (:data:`METHODS`).

        Raises
        ------
        ValueError
            For a method that does not exist.
        """
        if method not in METHODS:
            raise ValueError(f"method: expected one of {', '.join(map(repr, METHODS))}, "
                             f"got {method!r}")
        nx, npar, ny = f.size1_in(1), f.size1_in(2), f.size1_out(1)
        t, X = ca.SX.sym("t"), ca.SX.sym("X", nx)
        p, d = ca.SX.sym("p", npar), ca.SX.sym("d", f.size1_in(3))
        Xdot, Y = f(t, X, p, d)
        rhs = ca.Function("adaptive_rhs", [t, X, p, d], [Xdot], ["t", "X", "p", "d"], ["Xdot"],
                          {"cse": True})
        outputs = ca.Function("adaptive_outputs", [t, X, p, d], [Y], ["t", "X", "p", "d"], ["Y"],
                              {"cse": True})
        jumps = tuple(sorted(float(j) for j in jumps if math.isfinite(j)))
        defines = [f"#define DP_METHOD {METHODS[method]}", f"#define DP_NX {nx}", f"#define DP_NY {ny}", f"#define DP_NP {npar}",
                   f"#define DP_K {int(chunk)}", f"#define DP_NJ {len(jumps)}"]
        if jumps:
            defines.append("#define DP_JUMPS {" + ", ".join(repr(j) for j in jumps) + "}")
        source = "\n".join(defines) + "\n" + _driver_source()
        lib = compiled([rhs, outputs], tag=f"{tag}_{method}", force_vm=force_vm,
                       extra_source=source, externals=("adaptive_chunk", "adaptive_final"))
        return cls(int(chunk), lib.functions.get("adaptive_chunk"),
                   lib.functions.get("adaptive_final"), lib["adaptive_outputs"], lib, jumps,
                   method)

    def _q(self, p, *, dt, rtol, atol, h0, max_steps, m) -> np.ndarray:
        return np.concatenate([np.asarray(p, dtype=float).ravel(),
                               [dt, rtol, atol, h0, max_steps, m]])

    def _E(self, E) -> tuple[np.ndarray, int]:
        E = np.asarray(E, dtype=float)
        m = E.shape[1]
        if m > self.chunk:
            raise ValueError(f"E has {m} columns; this driver takes at most {self.chunk}")
        full = np.zeros((3, self.chunk))
        full[:, :m] = E
        return full, m

    def run(self, x0, p, E, *, dt: float, rtol: float, atol: float, h0: float = 0.0,
            max_steps: int = MAX_STEPS_PER_CHUNK) -> AdaptiveRun:
        """One call of ``adaptive_chunk`` on at most :attr:`chunk` columns of ``E`` (a plain call)."""
        full, m = self._E(E)
        X, Y, info = self.chunk_fn(x0, self._q(p, dt=dt, rtol=rtol, atol=atol, h0=h0,
                                               max_steps=max_steps, m=m), full)
        info = _info(info)
        X, Y = np.asarray(X)[:, :m], np.asarray(Y)[:, :m]
        done = info["samples"]
        xf = X[:, done - 1] if done else np.asarray(x0, dtype=float)
        return AdaptiveRun(X, Y, xf, info)

    def final(self, x0, p, E, *, dt: float, rtol: float, atol: float, h0: float = 0.0,
              max_steps: int = MAX_STEPS_PER_CHUNK) -> AdaptiveRun:
        """One call of ``adaptive_final``: the state at the end of column ``m - 1`` only.

        Examples
        --------
        >>> import casadi as ca, numpy as np
        >>> t, x, p, d = ca.SX.sym('t'), ca.SX.sym('x'), ca.SX.sym('p', 1), ca.SX.sym('d', 2)
        >>> integ = AdaptiveIntegrator.build(ca.Function('f', [t, x, p, d], [p * x, x]), chunk=1)
        >>> r = integ.final([1.0], [-2.0], [[0.0], [0.0], [0.0]], dt=1.0, rtol=1e-9, atol=1e-12)
        >>> bool(abs(r.xf[0] - np.exp(-2.0)) < 1e-8), r.info['steps'] < 40
        (True, True)
        """
        full, m = self._E(E)
        xf, info = self.final_fn(x0, self._q(p, dt=dt, rtol=rtol, atol=atol, h0=h0,
                                             max_steps=max_steps, m=m), full)
        return AdaptiveRun(None, None, np.asarray(xf).ravel(), _info(info))


def adaptive_for(scenario, *, chunk: int, force_vm: bool = False,
                 method: str = DEFAULT_METHOD) -> AdaptiveIntegrator:
    """The driver of ``scenario``'s closed loop (schedule and controller), cached per process.

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> integ = adaptive_for(Scenario.paper(), chunk=10)
    >>> integ.chunk_fn.size_out(0), integ.method
    ((18, 10), 'dop853')
    """
    limits = scenario.actuator if scenario.actuator.active else None
    return _for(scenario.reference, scenario.controller, int(chunk), bool(force_vm), method,
                limits)


@lru_cache(maxsize=8)
def _for(schedule, controller, chunk: int, force_vm: bool, method: str,
         limits=None) -> AdaptiveIntegrator:
    from ...design.functions import closed_loop_function
    tag = f"adaptive{chunk}" + ("" if controller is None or controller.kind == "dsc"
                                else f"_{controller.kind}") + ("" if limits is None else "_limits")
    # Actuator limits put kinks (the clamp, the current limit) and switches (the freeze
    # factor) into the right-hand side.  The error estimate sees the kink as a large
    # local error, rejects and shrinks the step until the crossing is resolved to
    # rtol/atol, and grows the step again after it: no event location is needed, at the
    # cost of some rejected steps per crossing (meta["step_statistics"]["rejected"]).
    return AdaptiveIntegrator.build(closed_loop_function(schedule, controller, limits=limits),
                                    chunk=chunk,
                                    jumps=[j[0] for j in schedule.jumps()], tag=tag,
                                    force_vm=force_vm, method=method)


def adaptive_chunks(integ: AdaptiveIntegrator, p, t, tau_d, X, Y, *, rtol: float, atol: float,
                    stats: dict, max_steps: int = MAX_STEPS_PER_CHUNK):
    """Fill ``X`` (column 0 given) and ``Y`` on the grid ``t`` chunk by chunk.

    Mirrors the RK4 chunk loop of :func:`~dsclab.verify.sim.simulation.simulate`:
    the driver is evaluated through a CasADi ``FunctionBuffer`` bound to NumPy
    arrays, the step size is carried from one chunk to the next, and each
    ``(start, stop)`` sample range is yielded when done (``X`` up to ``stop``,
    ``Y`` up to ``stop - 1``).  ``stats`` accumulates the step statistics
    (``steps``, ``rejected``, ``rhs_evaluations``, ``stops``) and records the
    ``method``.

    Raises
    ------
    AdaptiveFailure
        On a step-size collapse, an exhausted step budget or an evaluation error.
    """
    n = t.size - 1
    K = integ.chunk
    dt = float(t[1] - t[0]) if n else 0.0
    nx, ny = X.shape[0], Y.shape[0]
    q = integ._q(p, dt=dt, rtol=rtol, atol=atol, h0=0.0, max_steps=max_steps, m=K)
    x0 = np.zeros(nx)
    flat = [np.zeros(3 * K), np.zeros(nx * K), np.zeros(ny * K), np.zeros(len(INFO_FIELDS))]
    E, Xo, Yo = (a.reshape((-1, K), order="F") for a in flat[:3])
    info = flat[3]
    buf, evaluate = integ.chunk_fn.buffer()
    for i, arr in enumerate((x0, q, flat[0])):
        buf.set_arg(i, memoryview(arr))
    for i, arr in enumerate(flat[1:]):
        buf.set_res(i, memoryview(arr))
    stats["method"] = integ.method
    for key in ("steps", "rejected", "rhs_evaluations", "stops"):
        stats.setdefault(key, 0)
    for start in range(0, n, K):
        stop = min(start + K, n)
        m = stop - start
        E[0, :m] = t[start:stop]
        E[1:, :m] = tau_d[:, start:stop]
        q[-1] = m
        x0[:] = X[:, start]
        evaluate()
        if buf.ret() != 0:
            raise RuntimeError(f"compiled adaptive integrator returned error code {buf.ret()}")
        got = _info(info)
        for key in ("steps", "rejected", "rhs_evaluations", "stops"):
            stats[key] += got[key]
        done = got["samples"]
        X[:, start + 1:start + 1 + done] = Xo[:, :done]
        Y[:, start:start + done] = Yo[:, :done]
        if got["status"] != 0:
            raise AdaptiveFailure(good=start + done + 1, time=got["t"], step=got["h"],
                                  message=STATUS.get(got["status"], f"status {got['status']}"))
        q[-3] = got["h_next"]  # carry the step size into the next chunk
        yield start, stop
