"""Metrics of one closed-loop run, defined once as a CasADi accumulator.

A run is judged by (:data:`METRICS`, in this order):

``rms_S11, rms_S12, rms_Sbar13``
    root mean square of the tracking errors (10) over ``t ≥ T0`` (default 20 s);
``max_S11, max_S12, max_Sbar13``
    max |·| of the same over ``t ≥ T0``;
``settle_time``
    the last time max(|S11|, |S12|) is outside the band (default 0.1 m): after
    it, the position error stays inside; 0 if never outside;
``max_u``
    max |u_i| (V) over the whole run;
``energy``
    control energy ∫ uᵀu dt (V²·s);
``max_ia``
    max |i_a,i| (A);
``ahat1 .. ahat4``
    the estimates at the end of the run;
``diverged``
    1 when a state became non-finite or exceeded the bound (``max_abs``), else 0;
    ``diverged_time`` is when (NaN if never).

The accumulator :func:`accumulator_step` advances over one sample
(``Y_k`` at ``t_k``, and ``X_{k+1}``, the state after the step), so the same
definition serves a recorded :class:`~dsclab.verify.sim.trace.Trace`
(:func:`trace_metrics`) and the compiled batch runner of
:mod:`dsclab.verify.sim.batch`, which never stores the trajectory.  The rms,
energy and final estimates are smooth in the parameters (their gradients are
exact, :mod:`dsclab.verify.studies.sensitivity`); the max, settle time and diverged
flag are not.

Examples
--------
>>> from dsclab.design.scenario import Scenario
>>> from dsclab.verify import simulate
>>> tr = simulate(Scenario.load('paper-noise-free').with_simulation(duration=25.0))
>>> m = trace_metrics(tr)
>>> round(m['max_u'], 2), m['diverged']
(26.32, 0.0)
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from ...design.functions import N_X, N_Y, X_LAYOUT, Y_LAYOUT

__all__ = ["METRICS", "SMOOTH_METRICS", "MetricOptions", "accumulator_step", "N_ACC",
           "initial_accumulator", "finalize", "trace_metrics"]

#: Metric names, in the order of :func:`finalize`'s vector.
METRICS = ("rms_S11", "rms_S12", "rms_Sbar13", "max_S11", "max_S12", "max_Sbar13",
           "settle_time", "max_u", "energy", "max_ia", "ahat1", "ahat2", "ahat3", "ahat4",
           "diverged", "diverged_time")
#: Metrics that are differentiable in the parameters (away from divergence).
SMOOTH_METRICS = ("rms_S11", "rms_S12", "rms_Sbar13", "energy", "ahat1", "ahat2", "ahat3",
                  "ahat4")
#: Units, for tables and plots.
UNITS = {"rms_S11": "m", "rms_S12": "m", "rms_Sbar13": "rad", "max_S11": "m", "max_S12": "m",
         "max_Sbar13": "rad", "settle_time": "s", "max_u": "V", "energy": "V²·s",
         "max_ia": "A", "ahat1": "-", "ahat2": "-", "ahat3": "-", "ahat4": "-",
         "diverged": "-", "diverged_time": "s"}

# accumulator layout
_A = {"s2": slice(0, 3), "m": slice(3, 6), "last_out": slice(6, 7), "umax": slice(7, 8),
      "energy": slice(8, 9), "iamax": slice(9, 10), "ahat": slice(10, 14),
      "bad": slice(14, 15), "t_bad": slice(15, 16)}
N_ACC = 16


@dataclass(frozen=True)
class MetricOptions:
    """Settings of the metrics: settling time T0 (s), tracking band (m), divergence bound.

    Examples
    --------
    >>> MetricOptions().vector().tolist()
    [20.0, 0.1, 1000000.0]
    """

    t0: float = 20.0
    band: float = 0.1
    max_abs: float = 1e6

    def __post_init__(self):
        for name in ("t0", "band", "max_abs"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v >= 0):
                raise ValueError(f"{name}: expected a non-negative number, got {v!r}")

    def vector(self) -> np.ndarray:
        """(T0, band, max_abs), the ``mp`` input of :func:`accumulator_step`."""
        return np.array([self.t0, self.band, self.max_abs], dtype=float)


@lru_cache(maxsize=1)
def accumulator_step() -> ca.Function:
    """``acc(a[16], X_next[18], Y[17], t, dt, mp[3]) -> a_next``: one sample of every metric.

    Examples
    --------
    >>> accumulator_step().name_in()
    ['a', 'X_next', 'Y', 't', 'dt', 'mp']
    """
    a = ca.SX.sym("a", N_ACC)
    X = ca.SX.sym("X_next", N_X)
    Y = ca.SX.sym("Y", N_Y)
    t, dt = ca.SX.sym("t"), ca.SX.sym("dt")
    mp = ca.SX.sym("mp", 3)
    t0, band, bound = mp[0], mp[1], mp[2]
    S1 = Y[Y_LAYOUT["S1"]]
    u = Y[Y_LAYOUT["u"]]
    ia = X[X_LAYOUT["x3"]]
    w = t >= t0
    s2 = a[_A["s2"]] + w * S1 * S1 * dt
    m = ca.fmax(a[_A["m"]], w * ca.fabs(S1))
    e = ca.fmax(ca.fabs(S1[0]), ca.fabs(S1[1]))
    last_out = ca.if_else(e > band, t, a[_A["last_out"]])
    umax = ca.fmax(a[_A["umax"]], ca.mmax(ca.fabs(u)))
    energy = a[_A["energy"]] + ca.dot(u, u) * dt
    iamax = ca.fmax(a[_A["iamax"]], ca.mmax(ca.fabs(ia)))
    ahat = X[X_LAYOUT["ahat"]]
    # NaN and inf fail every comparison: "not (Σ|·| ≤ 1e300)" catches them (x != x would be
    # simplified away by CasADi), and fmax-based max ignores NaN
    total = ca.sum1(ca.fabs(X)) + ca.sum1(ca.fabs(Y))
    now_bad = ca.logic_or(ca.logic_not(total <= 1e300),
                          ca.fmax(ca.mmax(ca.fabs(X)), ca.mmax(ca.fabs(Y))) > bound)
    bad = ca.fmax(a[_A["bad"]], now_bad)
    t_bad = ca.if_else(ca.logic_and(now_bad, a[_A["bad"]] == 0), t + dt, a[_A["t_bad"]])
    out = ca.vertcat(s2, m, last_out, umax, energy, iamax, ahat, bad, t_bad)
    return ca.Function("metrics_acc", [a, X, Y, t, dt, mp], [out],
                       ["a", "X_next", "Y", "t", "dt", "mp"], ["a_next"])


@lru_cache(maxsize=8)
def _compiled_accumulator(n: int) -> ca.Function:
    """:func:`accumulator_step` folded over ``n`` samples, compiled to C (cached on disk)."""
    from ...design.compile import compiled
    fn = accumulator_step().mapaccum(f"acc_trace{n}", n)
    return compiled([fn], tag=f"metrics_acc{n}")[fn.name()]


def initial_accumulator(X0) -> np.ndarray:
    """The accumulator before the first sample (â = â(0), no divergence).

    Examples
    --------
    >>> initial_accumulator(np.zeros(18)).shape
    (16,)
    """
    a = np.zeros(N_ACC)
    a[_A["ahat"]] = np.asarray(X0, dtype=float)[X_LAYOUT["ahat"]]
    a[_A["t_bad"]] = np.nan
    return a


def finalize(a, *, duration: float, t0: float) -> dict:
    """Metric name → value from a final accumulator (NaN metrics when diverged).

    Examples
    --------
    >>> a = initial_accumulator(np.zeros(18)); a[0] = 4.0 * 40   # ∫ S11² = 160 over 40 s
    >>> finalize(a, duration=60.0, t0=20.0)['rms_S11']
    2.0
    """
    a = np.asarray(a, dtype=float).ravel()
    span = max(duration - t0, 0.0)
    rms = np.sqrt(a[_A["s2"]] / span) if span > 0 else np.full(3, np.nan)
    vals = [*rms, *a[_A["m"]], a[6], a[7], a[8], a[9], *a[_A["ahat"]], a[14], a[15]]
    out = dict(zip(METRICS, (float(v) for v in vals)))
    if out["diverged"]:
        for k in METRICS:
            if k not in ("diverged", "diverged_time"):
                out[k] = float("nan")
    return out


def trace_metrics(trace, options: MetricOptions | None = None) -> dict:
    """The metrics of a recorded run (same definition as the batch runner).

    Sample k contributes ``Y`` at ``t_k`` and the state at ``t_{k+1}``, for
    k = 0 .. N−2, exactly as the compiled rollout produces them.
    """
    opts = MetricOptions() if options is None else options
    t = np.asarray(trace.t)
    n = t.size - 1
    if n < 1:
        raise ValueError("trace: expected at least two samples")
    dt = float(t[1] - t[0])
    X = np.vstack([trace.x1, trace.x2, trace.x3, trace.ref[0:3], trace.x2f, trace.x3f,
                   trace.ahat])
    Y = np.vstack([trace.u, trace.S1, trace.S13, trace.S2, trace.S3, trace.xbar2, trace.xbar3,
                   trace.ref[3:6]])
    acc = _compiled_accumulator(n)
    a = acc(initial_accumulator(X[:, 0]), X[:, 1:], Y[:, :n], t[:n], dt, opts.vector())
    a_final = np.asarray(a)[:, -1]
    return finalize(a_final, duration=float(t[-1] - t[0]), t0=opts.t0)
