"""Where :func:`~dsclab.verify.studies.analyze.analyze` linearizes: the point a run reaches, or an equilibrium.

The error dynamics of :mod:`dsclab.verify.studies.error_dynamics` are time invariant
while the reference is a straight line (ω_r = 0, v̇_r = 0, v_r ≠ 0).  Three kinds of
operating point are used (:attr:`OperatingPoint.kind`):

``"reached"`` (the default of ``analyze``)
    The estimates â and the reference (v_r, ω_r) read from a run's trace at a
    stated time: the end of the run, or ``at``.  When the reference is not a
    straight line there (v_r = 0, ω_r ≠ 0, v̇_r ≠ 0, or a lone sample where a
    sinusoid is momentarily flat), the last sample before it where it is one is
    used, and :attr:`OperatingPoint.note` says so.  With â frozen at the
    trace's values, the 11 fast states have an equilibrium (found by Newton):
    the loop is linearized there.  With â as states the same point is **not**
    an equilibrium: the estimates still drift (â̇ ≠ 0, stated with the
    result).
``"sigma-equilibrium"``
    The σ-modification equilibrium of all 15 states (estimates included), on a
    straight line at a given v_r.  It is an equilibrium, but its slow estimate
    poles have time constants of 10⁷ s and 10¹² s for the paper's gains: a
    60 s run is nowhere near it (â3 ≈ 7, â4 ≈ 24 there against â3 ≈ 0.03,
    â4 ≈ 4e-6 at the end of the run).
``"given"``
    Estimates frozen at four given values, at a given v_r.

Examples
--------
>>> import numpy as np
>>> from dsclab.verify.sim.trace import Trace
>>> tr = Trace.empty(5); tr.t[:] = np.arange(5.0); tr.ahat[:] = 1.0
>>> tr.ref[:] = 0.0; tr.ref[3] = [0.1, 0.2, 0.5, 0.5, 0.0]   # v_r drops to 0 at t = 4
>>> p = reached_point(tr)
>>> p.time, p.v_r, p.straight_since
(3.0, 0.5, 2.0)
>>> print(p.note)
at t = 4 s the reference is not a straight line (v_r = 0); used t = 3 s, the last sample before where it is one
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ...design.scenario import Disturbance, Scenario
from ..sim.trace import Trace
from .error_dynamics import error_dynamics, find_equilibrium

__all__ = ["OperatingPoint", "OperatingPointError", "POINT_KINDS", "reached_point",
           "straight_mask", "disturbance_text", "trace_source", "run_source", "Reached",
           "locate_reached", "RUN_WINDOW"]

#: The kinds of operating point (see the module docstring).
POINT_KINDS = ("reached", "sigma-equilibrium", "given")

#: Width (s) of the window before the reached time over which the run's state is averaged.
RUN_WINDOW = 1.0

#: Absolute tolerance on ω_r (rad/s), v̇_r (m/s²) and changes of v_r (m/s) for a straight line.
STRAIGHT_ATOL = 1e-9


class OperatingPointError(ValueError):
    """No usable operating point: a time outside the run, or no straight line in the reference.

    Examples
    --------
    >>> issubclass(OperatingPointError, ValueError)
    True
    """


def _num(x: float) -> str:
    return f"{x:.4g}"


def disturbance_text(d: Disturbance) -> str:
    """How a scenario's disturbance reads in a report.

    Examples
    --------
    >>> disturbance_text(Disturbance())
    'with its disturbance τ_d (Gaussian, variance 0.5, seed 0)'
    >>> disturbance_text(Disturbance(kind="none"))
    'without disturbance (τ_d = 0)'
    """
    if d.kind == "none" or d.variance == 0.0:
        return "without disturbance (τ_d = 0)"
    return f"with its disturbance τ_d (Gaussian, variance {d.variance:g}, seed {d.seed})"


@dataclass(frozen=True)
class OperatingPoint:
    """The point a linearization is made at, and where it comes from.

    Attributes
    ----------
    kind : str
        One of :data:`POINT_KINDS`.
    ahat : tuple of float
        The estimates â1..â4 at the point (read from the trace, found, or given).
    v_r, omega_r : float
        The reference speed (m/s) and turn rate (rad/s); ω_r is 0 (a straight line).
    frozen : bool
        Whether the estimates are frozen (left out of the state).
    equilibrium : bool
        Whether the linearization point is an equilibrium of the analysed dynamics.
    time : float or None
        The trace's time of the point (``"reached"`` only), s.
    requested_time : float or None
        The time asked for (the end of the run by default); differs from
        ``time`` when the reference is not a straight line there.
    straight_since : float or None
        Since when (s) the reference has been this straight line at ``time``.
    source : str
        Where the trace came from (e.g. the run of the scenario, with or without
        its disturbance), empty when no trace was used.
    note : str
        Why ``time`` differs from ``requested_time``, else empty.
    ahat_rate : tuple of float or None
        â̇ at the point with the estimates as states, when that is not an
        equilibrium (else None).
    """

    kind: str
    ahat: tuple
    v_r: float
    omega_r: float = 0.0
    frozen: bool = True
    equilibrium: bool = True
    time: float | None = None
    requested_time: float | None = None
    straight_since: float | None = None
    source: str = ""
    note: str = ""
    ahat_rate: tuple | None = None

    def __post_init__(self):
        if self.kind not in POINT_KINDS:
            raise ValueError(f"point: expected one of {', '.join(POINT_KINDS)}, got {self.kind!r}")

    def with_estimates_as_states(self, ahat_rate) -> "OperatingPoint":
        """The same point with â as states: not an equilibrium, â̇ = ``ahat_rate``."""
        return replace(self, frozen=False, equilibrium=False,
                       ahat_rate=tuple(float(a) for a in ahat_rate))

    def describe(self) -> str:
        """One phrase: which point, its â and reference, frozen or not.

        Examples
        --------
        >>> OperatingPoint("reached", (10.6, 3.6, 0.033, 3.5e-6), 0.5, time=60.0).describe()
        'at the point the run reaches at t = 60 s (â = (10.6, 3.6, 0.033, 3.5e-06), v_r = 0.5 m/s, ω_r = 0), estimates frozen'
        """
        ahat = "(" + ", ".join(_num(a) for a in self.ahat) + ")"
        ref = f"v_r = {self.v_r:g} m/s, ω_r = {self.omega_r:g}"
        if self.kind == "reached":
            where = f"at the point the run reaches at t = {self.time:.6g} s (â = {ahat}, {ref})"
        elif self.kind == "sigma-equilibrium":
            where = (f"at the σ-modification equilibrium of the estimates on a straight line "
                     f"(â = {ahat}, {ref})")
        else:
            where = f"at given estimates on a straight line (â = {ahat}, {ref})"
        if self.frozen:
            return where + ", estimates frozen"
        if self.equilibrium:
            return where + ", estimates as states"
        return where + ", estimates as states (not an equilibrium: â̇ ≠ 0)"

    def short(self) -> str:
        """A few words for a figure title.

        Examples
        --------
        >>> OperatingPoint("sigma-equilibrium", (1, 0, 7, 24), 0.5, frozen=False).short()
        'σ-equilibrium, v_r = 0.5 m/s, â as states'
        """
        where = {"reached": f"point reached at t = {self.time:.6g} s" if self.time is not None
                 else "point reached", "sigma-equilibrium": "σ-equilibrium",
                 "given": "given â"}[self.kind]
        return f"{where}, v_r = {self.v_r:g} m/s, " + ("â frozen" if self.frozen
                                                        else "â as states")

    def to_dict(self) -> dict:
        """JSON-ready fields (``point``, ``time``, ``ahat``, ``v_r``, ``omega_r``, ...)."""
        return {"point": self.kind, "time": self.time, "requested_time": self.requested_time,
                "straight_since": self.straight_since, "ahat": list(map(float, self.ahat)),
                "v_r": self.v_r, "omega_r": self.omega_r, "estimates_frozen": self.frozen,
                "is_equilibrium": self.equilibrium, "source": self.source, "note": self.note,
                "ahat_rate": None if self.ahat_rate is None else list(self.ahat_rate)}


def straight_mask(trace: Trace, *, atol: float = STRAIGHT_ATOL) -> np.ndarray:
    """Per sample: whether the reference is a straight line there (and at the sample before).

    A straight line needs |ω_r| ≤ ``atol``, |v̇_r| ≤ ``atol`` and |v_r| > ``atol``
    at the sample and at the one before, with the same v_r (within ``atol``): a
    lone sample where a sinusoidal v_r is momentarily flat does not count.  The
    first sample never counts.

    Examples
    --------
    >>> tr = Trace.empty(4); tr.t[:] = [0, 1, 2, 3]; tr.ref[:] = 0.0
    >>> tr.ref[3] = [0.5, 0.5, 0.5, 0.0]
    >>> straight_mask(tr).tolist()
    [False, True, True, False]
    """
    v, w, vdot = trace.ref[3], trace.ref[4], trace.ref[5]
    ok = (np.abs(w) <= atol) & (np.abs(vdot) <= atol) & (np.abs(v) > atol)
    ok &= np.isfinite(v) & np.isfinite(w) & np.isfinite(vdot)
    out = np.zeros(trace.n, dtype=bool)
    out[1:] = ok[1:] & ok[:-1] & (np.abs(np.diff(v)) <= atol)
    return out


def _why_not(trace: Trace, k: int, atol: float) -> str:
    v, w, vdot = (float(trace.ref[i, k]) for i in (3, 4, 5))
    if not abs(v) > atol:
        return f"v_r = {v:g}"
    if abs(w) > atol:
        return f"ω_r = {w:.4g} rad/s"
    if abs(vdot) > atol:
        return f"v̇_r = {vdot:.4g} m/s²"
    return "it only becomes one at this sample"


def reached_point(trace: Trace, *, at: float | None = None, source: str = "",
                  atol: float = STRAIGHT_ATOL) -> OperatingPoint:
    """The operating point ``trace`` reaches at ``at`` (default: its end), estimates frozen.

    The sample used is the last one at or before ``at``; if the reference is not
    a straight line there (:func:`straight_mask`), the last sample before it
    where it is one, and :attr:`OperatingPoint.note` says so.  â, v_r and ω_r are
    the trace's values at that sample.

    Parameters
    ----------
    trace
        A run of the DSC loop.
    at
        Time (s), finite, within the trace's time span.
    source
        Where the trace came from, for the report.
    atol
        Tolerance of :func:`straight_mask`.

    Raises
    ------
    OperatingPointError
        When ``at`` is not a finite time within the trace, or the reference is
        nowhere a straight line up to it.

    Examples
    --------
    >>> tr = Trace.empty(3); tr.t[:] = [0, 1, 2]; tr.ahat[:] = [[1], [2], [3], [4]]
    >>> tr.ref[:] = 0.0; tr.ref[3] = 0.5
    >>> reached_point(tr, at=1.5).time, reached_point(tr).ahat
    (1.0, (1.0, 2.0, 3.0, 4.0))
    >>> reached_point(tr, at=7.0)
    Traceback (most recent call last):
    ...
    dsclab.verify.studies.operating_point.OperatingPointError: at: expected a time in [0, 2] s (the run), got 7.0
    """
    t = np.asarray(trace.t, dtype=float)
    if trace.n < 2 or not np.all(np.isfinite(t)):
        raise OperatingPointError("the trace needs at least two finite samples")
    end = float(t[-1])
    requested = end if at is None else at
    if not (isinstance(requested, (int, float)) and math.isfinite(requested)
            and t[0] <= requested <= end):
        raise OperatingPointError(f"at: expected a time in [{t[0]:.6g}, {end:.6g}] s (the run), "
                                  f"got {requested!r}")
    requested = float(requested)
    k = int(np.searchsorted(t, requested, side="right")) - 1
    mask = straight_mask(trace, atol=atol)
    note = ""
    if not mask[k]:
        before = np.flatnonzero(mask[:k])
        if before.size == 0:
            raise OperatingPointError(
                f"the reference is nowhere a straight line (ω_r = 0, constant v_r ≠ 0) up to "
                f"t = {requested:.6g} s, so the loop has no operating point there "
                "(use the σ-modification equilibrium at a given v_r instead)")
        why = _why_not(trace, k, atol)
        k = int(before[-1])
        note = (f"at t = {requested:.6g} s the reference is not a straight line ({why}); used "
                f"t = {t[k]:.6g} s, the last sample before where it is one")
    start = k
    while start > 0 and mask[start]:
        start -= 1
    return OperatingPoint(
        kind="reached", ahat=tuple(float(a) for a in trace.ahat[:, k]),
        v_r=float(trace.ref[3, k]), omega_r=float(trace.ref[4, k]) + 0.0, frozen=True,
        equilibrium=True, time=float(t[k]), requested_time=requested,
        straight_since=float(t[start]), source=source, note=note)


def trace_source(trace: Trace) -> str:
    """Where a trace passed in came from, from its ``meta`` (scenario, disturbance, seed).

    Examples
    --------
    >>> tr = Trace.empty(1); tr.meta = {"scenario": "paper", "noise": True, "seed": 0}
    >>> trace_source(tr)
    "the trace passed in (scenario 'paper', disturbance on, seed 0)"
    """
    m = trace.meta or {}
    bits = []
    if "scenario" in m:
        bits.append(f"scenario {m['scenario']!r}")
    if "noise" in m:
        bits.append("disturbance on" if m["noise"] else "disturbance off")
        if m["noise"] and "seed" in m:
            bits.append(f"seed {m['seed']}")
    return "the trace passed in" + (f" ({', '.join(bits)})" if bits else "")


def run_source(scenario: Scenario) -> str:
    """How a run of ``scenario`` made for the analysis reads in a report.

    Examples
    --------
    >>> run_source(Scenario.load("paper-noise-free"))
    "the run of scenario 'paper-noise-free' (0–60 s) without disturbance (τ_d = 0)"
    """
    return (f"the run of scenario {scenario.name!r} (0–{scenario.simulation.duration:g} s) "
            + disturbance_text(scenario.disturbance))


@dataclass(frozen=True, eq=False)
class Reached:
    """The reached point in error coordinates (from :func:`locate_reached`).

    Attributes
    ----------
    point : OperatingPoint
        Kind ``"reached"``, estimates frozen.
    fast : numpy.ndarray
        The equilibrium of the 11 fast states with â frozen at ``point.ahat``.
    with_estimates : numpy.ndarray
        ``fast`` followed by ``point.ahat`` (15 states): not an equilibrium.
    ahat_rate : numpy.ndarray
        â̇ there with the estimates as states.
    run_state : dict
        ``window`` (t0, t1) and ``mean`` (label → the run's mean of that fast
        state over the window, the last :data:`RUN_WINDOW` s of the straight line).
    """

    point: OperatingPoint
    fast: np.ndarray
    with_estimates: np.ndarray
    ahat_rate: np.ndarray
    run_state: dict


def _fast_states(trace: Trace, index) -> np.ndarray:
    """The 11 fast error states (S1, v, i_a, x2f, x3f) of the trace, one column per sample."""
    return np.vstack([np.atleast_2d(getattr(trace, k)[:, index].T).T
                      for k in ("S1", "x2", "x3", "x2f", "x3f")])


def locate_reached(scenario: Scenario, *, trace: Trace | None = None,
                   at: float | None = None, source: str | None = None) -> Reached:
    """The point ``trace`` (default: a run of ``scenario``) reaches at ``at``, in error coordinates.

    :func:`reached_point` picks the time and reads â, v_r, ω_r; Newton (started
    from the run's own state there) finds the equilibrium of the fast states with
    â frozen; â̇ at that point with â as states says how fast the estimates
    still drift.  ``source`` describes the trace in the report (default: from
    its ``meta``, or the run of the scenario made here).

    Raises
    ------
    OperatingPointError
        ``at`` outside the run (checked before running), or no straight line.
    EquilibriumError
        No equilibrium with â frozen.
    ValueError
        A trace of another controller than the DSC.

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> tr = Trace.empty(3); tr.t[:] = [0, 1, 2]; tr.ref[:] = 0.0; tr.ref[3] = 0.5
    >>> tr.ahat[:] = [[10.0], [0.0], [0.0], [0.0]]; tr.x2[:] = 3.3; tr.x2f[:] = 3.3
    >>> tr.S1[:] = tr.x3[:] = tr.x3f[:] = 0.0
    >>> r = locate_reached(Scenario.paper(), trace=tr)
    >>> r.point.time, [round(float(v), 4) for v in r.fast[3:5]], r.run_state["window"]
    (2.0, [3.3333, 3.3333], (1.0, 2.0))
    """
    if trace is None:
        duration = scenario.simulation.duration
        if at is not None and not (isinstance(at, (int, float)) and math.isfinite(at)
                                   and 0.0 <= at <= duration):
            raise OperatingPointError(f"at: expected a time in [0, {duration:g}] s (the run), "
                                      f"got {at!r}")
        from ..sim.simulation import simulate
        source, trace = source or run_source(scenario), simulate(scenario)
    else:
        kind = (trace.meta or {}).get("controller", "dsc")
        if kind != "dsc":
            raise ValueError(f"the trace is a run of the {kind!r} controller; the reached "
                             "point needs a DSC run")
        source = source or trace_source(trace)
    op = reached_point(trace, at=at, source=source)
    k = int(np.searchsorted(trace.t, op.time, side="left"))
    fast = find_equilibrium(error_dynamics(scenario, ahat=op.ahat), scenario, v_r=op.v_r,
                            start=_fast_states(trace, k).ravel())
    full = np.concatenate([fast, op.ahat])
    rate = np.asarray(error_dynamics(scenario).f(full, [op.v_r, op.omega_r, 0.0],
                                                  [0.0, 0.0])[0], dtype=float).ravel()[11:15]
    lo = max(op.straight_since, op.time - RUN_WINDOW)
    window = (trace.t >= lo) & (trace.t <= op.time)
    labels = ("S11", "S12", "Sbar13", "v1", "v2", "ia1", "ia2", "x2f1", "x2f2", "x3f1", "x3f2")
    mean = _fast_states(trace, window).mean(axis=1)
    return Reached(op, fast, full, rate, {"window": (float(lo), float(op.time)),
                                          "mean": dict(zip(labels, map(float, mean)))})
