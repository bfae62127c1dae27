"""Metrics of one closed-loop run, defined once as a CasADi accumulator.

A run is judged by (:data:`METRICS`, in this order):

``rms_S11, rms_S12, rms_Sbar13``
    root mean square of the tracking errors (10) over ``t ≥ T0`` (default 20 s);
``max_S11, max_S12, max_Sbar13``
    max |·| of the same over ``t ≥ T0``;
``settle_time``
    the last time max(|S11|, |S12|) is outside the band (default 0.1 m): after
    it, the position error stays inside; 0 if never outside;
``max_u``, ``t_max_u``
    max |u_i| (V) over the whole run, and when it occurs (s; the first sample
    that reaches it).  On the paper's scenarios this is the spike at t = 0 (the
    initial errors through the gains, before any estimate has moved): it does
    not depend on the robot or the disturbance;
``max_u_late``, ``t_max_u_late``
    max |u_i| (V) over ``t ≥ T0`` only, and when (s): the voltage the loop needs
    once it tracks;
``energy``
    control energy ∫ uᵀu dt (V²·s);
``max_ia``, ``t_max_ia``
    max |i_a,i| (A) over the whole run (the current after the initial voltage
    spike, a few ms in), and when (s);
``max_ia_late``, ``t_max_ia_late``
    max |i_a,i| (A) over ``t ≥ T0``, and when (s);
``ahat1 .. ahat4``
    the estimates at the end of the run;
``diverged``
    1 when a state became non-finite or exceeded the bound (``max_abs``), else 0;
    ``diverged_time`` is when (NaN if never).

With actuator limits (:class:`~dsclab.design.limits.ActuatorLimits`), and only
then, two more (:data:`LIMIT_METRICS`, the keys that limit is set for):

``sat_u``
    the fraction of the run with either wheel's applied voltage at its limit
    (|u_i| ≥ u_max,i·(1 − 1e-9), :mod:`dsclab.verify.sim.limits`): the
    saturated fraction;
``sat_ia``
    the same for the armature currents at i_max (relative tolerance 1e-6).

The accumulator :func:`accumulator_step` advances over one sample
(``Y_k`` at ``t_k``, and ``X_{k+1}``, the state after the step), so the same
definition serves a recorded :class:`~dsclab.verify.sim.trace.Trace`
(:func:`trace_metrics`) and the compiled batch runner of
:mod:`dsclab.verify.sim.batch`, which never stores the trajectory.  The rms,
energy and final estimates are smooth in the parameters (their gradients are
exact, :mod:`dsclab.verify.studies.sensitivity`); the max (and their times),
settle time and diverged flag are not.  The times of the peaks are NaN when the
window holds no sample (T0 at or after the end).

A study that varies something should not draw a metric that does not move:
:func:`constant_metrics` finds the metrics whose values are the same in every
run (relative spread at most :data:`CONSTANT_RTOL`), the one criterion the
sweep plots, the Monte Carlo histograms and their reports use.

Examples
--------
>>> from dsclab.design.scenario import Scenario
>>> from dsclab.verify import simulate
>>> tr = simulate(Scenario.load('paper-noise-free').with_simulation(duration=25.0))
>>> m = trace_metrics(tr)
>>> round(m['max_u'], 2), m['t_max_u'], m['diverged']
(26.32, 0.0, 0.0)
>>> bool(m['max_u_late'] < m['max_u']) and m['t_max_u_late'] >= 20.0
True
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from ...design.functions import N_X, N_Y, X_LAYOUT, Y_LAYOUT

__all__ = ["position_error_series", "METRICS", "LIMIT_METRICS", "limit_metrics", "SMOOTH_METRICS", "UNITS", "PEAK_TIMES", "CONSTANT_RTOL", "MetricOptions",
           "accumulator_step", "N_ACC", "initial_accumulator", "finalize", "trace_metrics",
           "Constant", "constant_metrics", "axis_label", "with_unit", "position_error"]

#: Metric names, in the order of :func:`finalize`'s vector.
METRICS = ("rms_S11", "rms_S12", "rms_Sbar13", "max_S11", "max_S12", "max_Sbar13",
           "settle_time", "max_u", "t_max_u", "max_u_late", "t_max_u_late", "energy",
           "max_ia", "t_max_ia", "max_ia_late", "t_max_ia_late", "ahat1", "ahat2", "ahat3",
           "ahat4", "diverged", "diverged_time")
#: Metrics of the actuator limits, reported only for a scenario that sets that limit.
LIMIT_METRICS = ("sat_u", "sat_ia")
#: Peak metric → the metric holding the time it occurs.
PEAK_TIMES = {"max_u": "t_max_u", "max_u_late": "t_max_u_late", "max_ia": "t_max_ia",
              "max_ia_late": "t_max_ia_late"}
#: Metrics that are differentiable in the parameters (away from divergence).
SMOOTH_METRICS = ("rms_S11", "rms_S12", "rms_Sbar13", "energy", "ahat1", "ahat2", "ahat3",
                  "ahat4")
#: Units, for tables and plots ("" for a dimensionless number: the estimates â1..â4 are
#: printed in the paper's units, which it does not state, and ``diverged`` is a flag).
UNITS = {"rms_S11": "m", "rms_S12": "m", "rms_Sbar13": "rad", "max_S11": "m", "max_S12": "m",
         "max_Sbar13": "rad", "settle_time": "s", "max_u": "V", "t_max_u": "s",
         "max_u_late": "V", "t_max_u_late": "s", "energy": "V²·s", "max_ia": "A",
         "t_max_ia": "s", "max_ia_late": "A", "t_max_ia_late": "s", "ahat1": "", "ahat2": "",
         "ahat3": "", "ahat4": "", "diverged": "", "diverged_time": "s", "sat_u": "",
         "sat_ia": ""}
#: Default relative tolerance of :func:`constant_metrics`: a spread (max − min) at most this
#: fraction of the largest |value| counts as no variation (round-off is ~1e-15 relative).
CONSTANT_RTOL = 1e-9

# accumulator layout (new entries go at the end: the sensitivity study reads slots by name)
_A = {"s2": slice(0, 3), "m": slice(3, 6), "last_out": slice(6, 7), "umax": slice(7, 8),
      "energy": slice(8, 9), "iamax": slice(9, 10), "ahat": slice(10, 14),
      "bad": slice(14, 15), "t_bad": slice(15, 16), "t_umax": slice(16, 17),
      "umax_late": slice(17, 18), "t_umax_late": slice(18, 19), "t_iamax": slice(19, 20),
      "iamax_late": slice(20, 21), "t_iamax_late": slice(21, 22), "sat_u": slice(22, 23),
      "sat_ia": slice(23, 24)}
N_ACC = 24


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


def limit_metrics(limits) -> tuple[str, ...]:
    """The :data:`LIMIT_METRICS` that ``limits`` (ActuatorLimits or None) gives information on.

    Examples
    --------
    >>> from dsclab.design.limits import ActuatorLimits
    >>> limit_metrics(None), limit_metrics(ActuatorLimits(u_max=(12, 12)))
    ((), ('sat_u',))
    """
    if limits is None:
        return ()
    return tuple(name for name, v in zip(LIMIT_METRICS, (limits.u_max, limits.i_max))
                 if v is not None)


def _bounds(limits) -> tuple:
    """(u_max, i_max) thresholds of "at the limit" for the accumulator; inf when not set."""
    from .limits import CURRENT_RTOL, VOLTAGE_RTOL
    out = []
    for vec, rtol in ((None if limits is None else limits.u_max, VOLTAGE_RTOL),
                      (None if limits is None else limits.i_max, CURRENT_RTOL)):
        out.append((np.inf, np.inf) if vec is None else tuple(float(v) * (1 - rtol) for v in vec))
    return tuple(out)


def accumulator_step(limits=None) -> ca.Function:
    """``acc(a[24], X_next[18], Y[17], t, dt, mp[3]) -> a_next``: one sample of every metric.

    ``limits`` (:class:`~dsclab.design.limits.ActuatorLimits`) sets the
    thresholds of the ``sat_u``, ``sat_ia`` slots (compiled-in constants; without
    a limit they never count).

    ``Y`` (the controller's outputs, u among them) belongs to ``t``, the state
    ``X_next`` (the currents among them) to ``t + dt``: the late windows and
    the peak times follow that (|u| counts when t ≥ T0, |i_a| when t + dt ≥ T0).
    A peak's time is that of the first sample reaching it.

    Examples
    --------
    >>> accumulator_step().name_in()
    ['a', 'X_next', 'Y', 't', 'dt', 'mp']
    """
    return _accumulator_step(_bounds(limits))


@lru_cache(maxsize=8)
def _accumulator_step(bounds: tuple) -> ca.Function:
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
    u_abs = ca.mmax(ca.fabs(u))
    ia_abs = ca.mmax(ca.fabs(ia))
    umax, t_umax = _peak(a, "umax", "t_umax", u_abs, t)
    umax_late, t_umax_late = _peak(a, "umax_late", "t_umax_late", w * u_abs, t, when=w)
    energy = a[_A["energy"]] + ca.dot(u, u) * dt
    iamax, t_iamax = _peak(a, "iamax", "t_iamax", ia_abs, t + dt)
    w_next = t + dt >= t0
    iamax_late, t_iamax_late = _peak(a, "iamax_late", "t_iamax_late", w_next * ia_abs, t + dt,
                                     when=w_next)
    ahat = X[X_LAYOUT["ahat"]]
    # NaN and inf fail every comparison: "not (Σ|·| ≤ 1e300)" catches them (x != x would be
    # simplified away by CasADi), and fmax-based max ignores NaN
    total = ca.sum1(ca.fabs(X)) + ca.sum1(ca.fabs(Y))
    now_bad = ca.logic_or(ca.logic_not(total <= 1e300),
                          ca.fmax(ca.mmax(ca.fabs(X)), ca.mmax(ca.fabs(Y))) > bound)
    bad = ca.fmax(a[_A["bad"]], now_bad)
    t_bad = ca.if_else(ca.logic_and(now_bad, a[_A["bad"]] == 0), t + dt, a[_A["t_bad"]])
    (u1m, u2m), (i1m, i2m) = bounds
    # a sample at a limit counts for its interval [t, t + dt) (u at t; the current at t is
    # the previous sample's X_next: the current slot counts the state after the step)
    sat_u = a[_A["sat_u"]] + dt * ca.logic_or(ca.fabs(u[0]) >= u1m, ca.fabs(u[1]) >= u2m)
    sat_ia = a[_A["sat_ia"]] + dt * ca.logic_or(ca.fabs(ia[0]) >= i1m, ca.fabs(ia[1]) >= i2m)
    out = ca.vertcat(s2, m, last_out, umax, energy, iamax, ahat, bad, t_bad, t_umax,
                     umax_late, t_umax_late, t_iamax, iamax_late, t_iamax_late, sat_u, sat_ia)
    return ca.Function("metrics_acc", [a, X, Y, t, dt, mp], [out],
                       ["a", "X_next", "Y", "t", "dt", "mp"], ["a_next"])


def _peak(a, slot: str, t_slot: str, value, t, *, when=None):
    """(running max, time of its first sample) after one more sample ``value`` at ``t``."""
    old = a[_A[slot]]
    new = value > old if when is None else ca.logic_and(when, value > old)
    return ca.fmax(old, value), ca.if_else(new, t, a[_A[t_slot]])


@lru_cache(maxsize=8)
def _compiled_accumulator(n: int, limits=None) -> ca.Function:
    """:func:`accumulator_step` folded over ``n`` samples, compiled to C (cached on disk)."""
    from ...design.compile import compiled
    fn = accumulator_step(limits).mapaccum(f"acc_trace{n}", n)
    return compiled([fn], tag=f"metrics_acc{n}")[fn.name()]


def initial_accumulator(X0) -> np.ndarray:
    """The accumulator before the first sample (â = â(0), no divergence).

    Examples
    --------
    >>> initial_accumulator(np.zeros(18)).shape
    (24,)
    """
    a = np.zeros(N_ACC)
    a[_A["ahat"]] = np.asarray(X0, dtype=float)[X_LAYOUT["ahat"]]
    for slot in ("t_bad", "t_umax", "t_umax_late", "t_iamax", "t_iamax_late"):
        a[_A[slot]] = np.nan
    return a


def finalize(a, *, duration: float, t0: float, limits=None) -> dict:
    """Metric name → value from a final accumulator (NaN metrics when diverged).

    ``limits`` adds the :func:`limit_metrics` of those limits (fractions of
    ``duration``), after :data:`METRICS`.

    Examples
    --------
    >>> a = initial_accumulator(np.zeros(18)); a[0] = 4.0 * 40   # ∫ S11² = 160 over 40 s
    >>> finalize(a, duration=60.0, t0=20.0)['rms_S11']
    2.0
    """
    a = np.asarray(a, dtype=float).ravel()
    span = max(duration - t0, 0.0)
    rms = np.sqrt(a[_A["s2"]] / span) if span > 0 else np.full(3, np.nan)
    one = {k: float(a[v.start]) for k, v in _A.items() if v.stop - v.start == 1}
    vals = [*rms, *a[_A["m"]], one["last_out"], one["umax"], one["t_umax"], one["umax_late"],
            one["t_umax_late"], one["energy"], one["iamax"], one["t_iamax"], one["iamax_late"],
            one["t_iamax_late"], *a[_A["ahat"]], one["bad"], one["t_bad"]]
    out = dict(zip(METRICS, (float(v) for v in vals)))
    for name in limit_metrics(limits):
        out[name] = float(one[name] / duration) if duration > 0 else float("nan")
    if out["diverged"]:
        for k in METRICS:
            if k not in ("diverged", "diverged_time"):
                out[k] = float("nan")
    return out


def axis_label(name: str) -> str:
    """``name (unit)`` for an axis: ``"max_u (V)"``, ``"ahat1 (dimensionless)"``.

    Examples
    --------
    >>> axis_label('max_u_late'), axis_label('ahat1'), axis_label('k1')
    ('max_u_late (V)', 'ahat1 (dimensionless)', 'k1')
    """
    if name not in UNITS:
        return name
    return f"{name} ({UNITS[name] or 'dimensionless'})"


def with_unit(value: str, name: str) -> str:
    """``value`` followed by the unit of ``name`` (nothing for a dimensionless one).

    Examples
    --------
    >>> with_unit('26.32', 'max_u'), with_unit('10.6', 'ahat1')
    ('26.32 V', '10.6')
    """
    unit = UNITS.get(name, "")
    return f"{value} {unit}" if unit else value


@dataclass(frozen=True)
class Constant:
    """A metric that took one value in every run (:func:`constant_metrics`).

    Attributes
    ----------
    name : str
    value : float
        Its value (the mean of the finite runs, which agree to ``rtol``).
    n : int
        Finite runs it was seen in (diverged runs are NaN and left out).
    n_total : int
        Runs in all.
    time : float or None
        For a peak with a time metric (:data:`PEAK_TIMES`) that is itself the same
        in every run: that time (s), else None.
    """

    name: str
    value: float
    n: int
    n_total: int
    time: float | None = None

    def note(self) -> str:
        """One phrase: ``"constant: 26.32 V in every run (at t = 0 s)"``.

        Examples
        --------
        >>> Constant('max_u', 26.3179, 200, 200, 0.0).note()
        'constant: 26.32 V in every run (at t = 0 s)'
        >>> Constant('max_u', 26.3179, 18, 20).note()
        'constant: 26.32 V in all 18 runs that did not diverge (of 20)'
        """
        runs = ("in every run" if self.n == self.n_total else
                f"in all {self.n} runs that did not diverge (of {self.n_total})")
        at = "" if self.time is None else f" (at t = {self.time:.4g} s)"
        return f"constant: {with_unit(f'{self.value:.4g}', self.name)} {runs}{at}"


def constant_metrics(rows, metrics, *, rtol: float = CONSTANT_RTOL,
                     atol: float = 0.0) -> dict[str, Constant]:
    """The metrics among ``metrics`` that do not vary over ``rows``.

    A metric is constant when its finite values (diverged runs give NaN and are
    left out; at least two are needed) satisfy max − min ≤ rtol·max|v| + atol.
    This is the one criterion by which the studies grey out or drop a metric.

    Parameters
    ----------
    rows : sequence of mapping
        One mapping metric → value per run (a row of :func:`finalize`, of a
        sweep's results.csv, ...).
    metrics : sequence of str
        The metrics to look at (a missing key is an error: ``KeyError``).
    rtol, atol : float
        Relative and absolute tolerance of the spread.

    Returns
    -------
    dict
        name → :class:`Constant`, in the order of ``metrics``.

    Examples
    --------
    >>> rows = [{'max_u': 26.32, 'rms_S11': 0.04, 't_max_u': 0.0},
    ...         {'max_u': 26.32 * (1 + 1e-15), 'rms_S11': 0.05, 't_max_u': 0.0},
    ...         {'max_u': float('nan'), 'rms_S11': float('nan'), 't_max_u': float('nan')}]
    >>> c = constant_metrics(rows, ('rms_S11', 'max_u'))
    >>> list(c), c['max_u'].n, c['max_u'].time
    (['max_u'], 2, 0.0)
    >>> constant_metrics(rows, ('max_u',), rtol=0.0)
    {}
    """
    if not (np.isfinite(rtol) and rtol >= 0 and np.isfinite(atol) and atol >= 0):
        raise ValueError(f"rtol, atol: expected non-negative numbers, got {rtol!r}, {atol!r}")
    rows = list(rows)
    out: dict[str, Constant] = {}
    for name in metrics:
        v = np.array([r[name] for r in rows], dtype=float)
        ok = np.isfinite(v)
        if ok.sum() < 2 or not _flat(v[ok], rtol, atol):
            continue
        time = None
        if name in PEAK_TIMES and all(PEAK_TIMES[name] in r for r in rows):
            tv = np.array([r[PEAK_TIMES[name]] for r in rows], dtype=float)[ok]
            if np.all(np.isfinite(tv)) and _flat(tv, rtol, atol):
                time = float(tv[0])
        out[name] = Constant(name, float(np.mean(v[ok])), int(ok.sum()), len(rows), time)
    return out


def _flat(v: np.ndarray, rtol: float, atol: float) -> bool:
    return bool(v.max() - v.min() <= rtol * np.max(np.abs(v)) + atol)


def trace_metrics(trace, options: MetricOptions | None = None, *, limits=None) -> dict:
    """The metrics of a recorded run (same definition as the batch runner).

    Sample k contributes ``Y`` at ``t_k`` and the state at ``t_{k+1}``, for
    k = 0 .. N−2, exactly as the compiled rollout produces them.  ``limits``
    (the scenario's :class:`~dsclab.design.limits.ActuatorLimits`; default the
    limits recorded in ``trace.meta["actuator"]``, if any) adds ``sat_u`` /
    ``sat_ia`` for the limits that are set.
    """
    if limits is None and trace.meta.get("actuator"):
        from ...design.limits import ActuatorLimits
        limits = ActuatorLimits.from_dict(trace.meta["actuator"])
    if limits is not None and not limits.active:
        limits = None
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
    acc = _compiled_accumulator(n, limits)
    a = acc(initial_accumulator(X[:, 0]), X[:, 1:], Y[:, :n], t[:n], dt, opts.vector())
    a_final = np.asarray(a)[:, -1]
    return finalize(a_final, duration=float(t[-1] - t[0]), t0=opts.t0, limits=limits)


def position_error_series(trace) -> np.ndarray:
    """The position error ‖(x − x_r, y − y_r)‖ = ‖(S11, S12)‖ at every sample of ``trace`` (m).

    Its rms over the metrics window is :func:`position_error` of the run's metrics row.

    Examples
    --------
    >>> from dsclab.verify.sim.trace import Trace
    >>> tr = Trace.empty(2); tr.S1[:] = 0.0; tr.S1[0] = 3.0; tr.S1[1] = 4.0
    >>> position_error_series(tr).tolist()
    [5.0, 5.0]
    """
    return np.hypot(trace.S1[0], trace.S1[1])


def position_error(row) -> float:
    """The rms position error √(rms S11² + rms S12²) (m) of a row of metrics.

    The one error Remark 5 and the Monte Carlo study rank runs by.

    Examples
    --------
    >>> position_error({"rms_S11": 0.03, "rms_S12": 0.04})
    0.05
    """
    return float(np.hypot(row["rms_S11"], row["rms_S12"]))
