"""Where and how long each actuator limit was active in a run (``trace.meta["limits"]``).

:func:`limit_activity` reads a :class:`~dsclab.verify.sim.trace.Trace` of a
scenario with actuator limits (:class:`~dsclab.design.limits.ActuatorLimits`)
and, for each limit that is set (``u1``, ``u2``: voltage; ``ia1``, ``ia2``:
current), reports how many samples were at the limit, for how long and in
which intervals.

How "at the limit" is decided (from the recorded, applied signals only):

voltage
    |u_i(t_k)| ≥ u_max,i · (1 − :data:`VOLTAGE_RTOL`).  The trace's ``u`` is
    the applied voltage sat(u of (26)); the clamp returns ±u_max exactly, so a
    sample at the limit equals it to the last bit and one that is not is
    below it.  (The commanded voltage is not recorded: a command exactly equal
    to the limit counts as at the limit, a set of measure zero.)  While a
    voltage limit is active, ``freeze_adaptation`` holds â.
current
    |i_a,i(t_k)| ≥ i_max,i · (1 − :data:`CURRENT_RTOL`).  The drive holds di_a/dt
    at 0 once the current reaches the limit and the voltage pushes further,
    so the current stays at the value it reached: a fixed-step integrator can
    overshoot the limit by at most one step's increment, which ``overshoot``
    (max(|i_a,i| − i_max,i, 0), A) reports.

Each sample k stands for the interval [t_k, t_k+1) (the last sample for no
time), so ``time`` is the summed length of those intervals and ``fraction``
the share of the samples at the limit.  An interval [t_start, t_end] runs
from the first sample at the limit to the first sample after it that is not
(or the last sample of the run).

Examples
--------
>>> import numpy as np
>>> from dsclab.design import Scenario
>>> from dsclab.design.limits import ActuatorLimits
>>> from dsclab.verify.sim.trace import Trace
>>> tr = Trace.empty(5); tr.t[:] = np.arange(5) * 0.5
>>> tr.u[:] = [[12, 12, 3, 12, 0], [0, 0, 0, 0, -12]]; tr.x3[:] = 0.0
>>> s = Scenario.paper().replace(actuator=ActuatorLimits(u_max=(12, 12)))
>>> act = limit_activity(tr, s)
>>> act["u1"]["fraction"], act["u1"]["time"], act["u1"]["intervals"], act["u1"]["first_intervals"]
(0.6, 1.5, 2, [[0.0, 1.0], [1.5, 2.0]])
>>> act["u2"]["time"], act["any_voltage"]["fraction"]
(0.0, 0.8)
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["limit_activity", "at_limit", "VOLTAGE_RTOL", "CURRENT_RTOL", "MAX_INTERVALS",
           "saturated_fraction"]

#: Relative tolerance of "at the voltage limit" (the clamp returns ±u_max exactly).
VOLTAGE_RTOL = 1e-9
#: Relative tolerance of "at the current limit" (the held current is at or just above it).
CURRENT_RTOL = 1e-6
#: Intervals listed per limit in ``first_intervals``.
MAX_INTERVALS = 5


def at_limit(values, limit: float, *, rtol: float) -> np.ndarray:
    """Boolean mask of the samples with |value| ≥ limit · (1 − rtol).

    Examples
    --------
    >>> at_limit([12.0, -12.0, 11.9, 12.0 - 1e-12], 12.0, rtol=VOLTAGE_RTOL).tolist()
    [True, True, False, True]
    """
    return np.abs(np.asarray(values, dtype=float)) >= float(limit) * (1.0 - rtol)


def _intervals(t: np.ndarray, mask: np.ndarray) -> list[list[float]]:
    if not mask.any():
        return []
    edges = np.diff(np.concatenate([[False], mask, [False]]).astype(int))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    last = t.size - 1
    return [[float(t[a]), float(t[min(b, last)])] for a, b in zip(starts, stops)]


def _activity(t: np.ndarray, mask: np.ndarray, limit: float) -> dict[str, Any]:
    widths = np.append(np.diff(t), 0.0)     # sample k stands for [t_k, t_k+1)
    spans = _intervals(t, mask)
    return {"limit": float(limit), "fraction": float(mask.mean()) if mask.size else 0.0,
            "samples": int(mask.sum()), "time": float(np.sum(widths[mask])),
            "intervals": len(spans), "first_intervals": spans[:MAX_INTERVALS]}


def limit_activity(trace, scenario) -> dict[str, Any]:
    """Fraction, time and intervals at each actuator limit of ``scenario`` in ``trace`` (JSON-ready).

    Parameters
    ----------
    trace
        A :class:`~dsclab.verify.sim.trace.Trace` (its ``t``, ``u``, ``x3``).
    scenario
        The :class:`~dsclab.design.scenario.Scenario` it ran (its ``actuator``).

    Returns
    -------
    dict
        ``{"u1": ..., "u2": ..., "ia1": ..., "ia2": ...}`` for the limits that
        are set, each ``{"limit", "fraction", "samples", "time", "intervals",
        "first_intervals"}`` (the current ones also ``"overshoot"``, A);
        ``"any_voltage"`` (``{"fraction", "samples", "time"}``: either wheel
        at its voltage limit, i.e. the adaptation frozen with
        ``freeze_adaptation``) when ``u_max`` is set; ``"max_fraction"`` (the
        largest ``fraction`` of the per-signal entries, 0 without limits) and
        ``"rtol"`` (the tolerances of the module docstring).
    """
    lim = scenario.actuator
    t = np.asarray(trace.t, dtype=float)
    out: dict[str, Any] = {"rtol": {"voltage": VOLTAGE_RTOL, "current": CURRENT_RTOL}}
    masks = []
    if lim.u_max is not None:
        for i, umax in enumerate(lim.u_max):
            mask = at_limit(trace.u[i], umax, rtol=VOLTAGE_RTOL)
            masks.append(mask)
            out[f"u{i + 1}"] = _activity(t, mask, umax)
        either = masks[0] | masks[1]
        a = _activity(t, either, np.nan)
        out["any_voltage"] = {k: a[k] for k in ("fraction", "samples", "time")}
    if lim.i_max is not None:
        for i, imax in enumerate(lim.i_max):
            ia = np.asarray(trace.x3[i], dtype=float)
            entry = _activity(t, at_limit(ia, imax, rtol=CURRENT_RTOL), imax)
            entry["overshoot"] = float(max(np.max(np.abs(ia)) - imax, 0.0)) if ia.size else 0.0
            out[f"ia{i + 1}"] = entry
    fractions = [v["fraction"] for k, v in out.items() if k in ("u1", "u2", "ia1", "ia2")]
    out["max_fraction"] = float(max(fractions)) if fractions else 0.0
    return out


def saturated_fraction(trace, scenario) -> dict[str, float]:
    """The metrics of the limits: ``sat_u`` (either wheel at its voltage limit), ``sat_ia``.

    Only the limits that are set get a key (no column without information).

    Examples
    --------
    >>> import numpy as np
    >>> from dsclab.design import Scenario
    >>> from dsclab.design.limits import ActuatorLimits
    >>> from dsclab.verify.sim.trace import Trace
    >>> tr = Trace.empty(4); tr.t[:] = np.arange(4.0); tr.u[:] = [[12, 0, 0, 0], [0, 0, 12, 0]]
    >>> tr.x3[:] = 0.0
    >>> saturated_fraction(tr, Scenario.paper().replace(actuator=ActuatorLimits(u_max=(12, 12))))
    {'sat_u': 0.5}
    """
    act = limit_activity(trace, scenario)
    out = {}
    if "any_voltage" in act:
        out["sat_u"] = act["any_voltage"]["fraction"]
    if "ia1" in act:
        out["sat_ia"] = max(act["ia1"]["fraction"], act["ia2"]["fraction"])
    return out
