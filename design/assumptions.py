"""Assumptions 1–3 of Section II checked against what Section IV actually simulates.

The theory assumes a bounded disturbance (Assumption 1: |τ_di| ≤ d_mi) and a
reference with v_r > 0 (Assumption 3).  These checks take the Section IV
scenario (:meth:`dsclab.design.scenario.Scenario.paper`) as data and test the
assumptions on it, symbolically for the reference schedule and exactly (erfc)
for the Gaussian disturbance.

Examples
--------
>>> check_assumption3().verdict.value
'refuted'
"""

from __future__ import annotations

import math

import numpy as np
import sympy as sp

from ..symbolic.checking import Finding, Verdict, check
from ..symbolic.symbols import t as t_sym
from .scenario import Disturbance, Scenario
from .schedule import Schedule

__all__ = ["reference_zeros", "check_assumption1", "check_assumption3"]


def reference_zeros(schedule: Schedule) -> tuple[float, list[float]]:
    """The minimum of v_r over the schedule and the times where v_r ≤ 0 is attained.

    Each segment's cosine is minimised exactly on its closed interval (end
    points and the zeros of its derivative).

    Examples
    --------
    >>> vmin, where = reference_zeros(Scenario.paper().reference)
    >>> vmin, where
    (0.0, [0.0, 15.0, 30.0, 45.0])
    """
    vmin, where = math.inf, []
    for seg in schedule.segments:
        off, amp = sp.nsimplify(seg.v_offset), sp.nsimplify(seg.v_amplitude)
        t0, t1 = sp.nsimplify(seg.t_start), sp.nsimplify(seg.t_end)
        if amp == 0:
            v, cands = off + 0 * t_sym, [t0]
        else:
            w = 2 * sp.pi / sp.nsimplify(seg.v_period)
            v = off + amp * sp.cos(w * t_sym)
            crit = sp.solveset(sp.sin(w * t_sym), t_sym, sp.Interval(t0, t1))
            cands = [t0, t1] + (list(crit) if isinstance(crit, sp.FiniteSet) else [])
        for tc in cands:
            val = float(v.subs(t_sym, tc))
            if val < vmin - 1e-15:
                vmin, where = val, []
            if val <= max(vmin, 0.0) + 1e-15 and val <= 0.0:
                where.append(float(tc))
    return vmin, sorted(set(where))


@check("assumption3", claim="Assumption 3 holds for the Section IV reference: z_r = (v_r, ω_r) is "
                            "bounded and v_r > 0",
       method="exact minimum of each segment's v_r(t) on its closed interval (end points and "
              "critical points, SymPy solveset)", order=9.5)
def check_assumption3(*, schedule: Schedule | None = None) -> Finding:
    """Assumption 3 against the reference velocities of Section IV.

    Examples
    --------
    >>> check_assumption3().counterexample['v_r']
    0.0
    """
    schedule = Scenario.paper().reference if schedule is None else schedule
    vmin, where = reference_zeros(schedule)
    if vmin > 0:
        return Finding(Verdict.HOLDS, f"min v_r = {vmin:.6g} > 0 over the schedule; v_r, ω_r are "
                                      "finite sums of cosines, hence bounded")
    t_bad = where[1] if len(where) > 1 else where[0]
    v, w, vd = schedule.evaluate(t_bad)
    return Finding(
        Verdict.REFUTED,
        f"v_r reaches {vmin:g} at t = {', '.join(f'{x:g}' for x in where)} s (e.g. 0.25(1 − "
        "cos(2π·15/15)) = 0 at t = 15 s); z_r is bounded. The proof needs more than v_r > 0: a "
        "uniform bound v_r ≥ v_min > 0 (theorem1), and bounded v̇_r, v̈_r, ω̇_r (eq32-Xi1)",
        counterexample={"t": t_bad, "v_r": v, "omega_r": w, "vdot_r": vd},
        refutes=lambda point: float(point["v_r"]) <= 0.0)


@check("assumption1", claim="Assumption 1 holds for the Section IV disturbance: |τ_di| ≤ d_mi "
                            "with d_mi = 0.5 for 'Gaussian random noises with mean 0 and "
                            "variance 0.5'",
       method="exact tail probability P(|τ_di| > d_mi) = erfc(d_mi/(σ√2)); the largest draw "
              "of the seeded 60 s realization", order=2.6)
def check_assumption1(*, disturbance: Disturbance | None = None,
                      d_m: tuple[float, float] | None = None) -> Finding:
    """Assumption 1 against the Gaussian disturbance of Section IV.

    Examples
    --------
    >>> f = check_assumption1()
    >>> f.verdict.value, round(f.counterexample['P_exceed'], 4)
    ('refuted', 0.4795)
    """
    scen = Scenario.paper()
    dist = scen.disturbance if disturbance is None else disturbance
    d_m = (scen.physical.dm1, scen.physical.dm2) if d_m is None else d_m
    if dist.kind == "none" or dist.variance == 0.0:
        return Finding(Verdict.HOLDS, "no disturbance: |τ_d| = 0 ≤ d_m")
    sigma = sp.sqrt(sp.nsimplify(dist.variance))
    p = [float(sp.erfc(sp.nsimplify(dm) / (sigma * sp.sqrt(2)))) for dm in d_m]
    grid = np.arange(0.0, scen.simulation.duration, dist.hold)
    tau = dist.sample(grid)
    i, k = np.unravel_index(np.argmax(np.abs(tau)), tau.shape)
    share = float(np.mean(np.abs(tau[0]) > d_m[0]))
    return Finding(
        Verdict.REFUTED,
        f"a Gaussian is unbounded: P(|τ_di| > d_mi) = erfc(d_m/(σ√2)) = {p[0]:.4f} for σ² = "
        f"{dist.variance:g}, d_m = {d_m[0]:g}; in the seeded realization (seed {dist.seed}, "
        f"{grid.size} draws per wheel) {100 * share:.1f}% of the draws of τ_d1 exceed d_m1 and the "
        f"largest |τ_d| is {abs(tau[i, k]):.3f} at t = {grid[k]:.3f} s. The proof's a3 = ‖W1‖² "
        "(eq19-bound) does not bound ‖W1(t)‖² then",
        counterexample={"t": float(grid[k]), f"tau_d{i + 1}": float(tau[i, k]),
                        f"d_m{i + 1}": float(d_m[i]), "P_exceed": p[0]},
        refutes=_exceeds)


def _exceeds(point) -> bool:
    """Whether a point (names → values) has some |τ_di| > d_mi."""
    return any(abs(float(point[f"tau_d{j}"])) > float(point[f"d_m{j}"])
               for j in (1, 2) if f"tau_d{j}" in point and f"d_m{j}" in point)
