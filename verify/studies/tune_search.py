"""The search of ``dsclab tune``: a projected BFGS in log space with a feasibility-checking line search.

See :mod:`dsclab.verify.studies.tune` for the method and why it is this one.
:func:`minimize_start` runs one start on an :class:`~dsclab.verify.studies.tune.Objective`;
:func:`random_starts` draws the seeded random feasible starts.

A coordinate on a bound of the box with the gradient pushing it outward is held
(the projection of the search direction leaves it alone):

Examples
--------
>>> x, lo, hi = np.array([0.0, 1.0, 0.5]), np.zeros(3), np.ones(3)
>>> _free(x, np.array([1.0, -1.0, 1.0]), lo, hi).tolist()    # descent moves along -g
[False, False, True]
>>> _free(x, np.array([-1.0, 1.0, 1.0]), lo, hi).tolist()    # pointing inward: free
[True, True, True]
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..sim.errors import DivergenceError
from .tune_result import HistoryEntry, StartOutcome

if TYPE_CHECKING:
    from .tune import Objective

__all__ = ["PEAK_MARGIN", "minimize_start", "random_starts"]

#: Every peak of |u| after the first sample (the spike u(0)) must stay this fraction below
#: u_max on the training seeds: the disturbance moves those peaks, fresh seeds must not cross.
PEAK_MARGIN = 0.01
_ARMIJO = 1e-4
_SHRINK = 0.35
_TRIALS = 8
_FIRST_STEP = 0.25      # largest |Δ ln g| of the first (steepest-descent) step
_FTOL = 1e-4


def _peak_ok(ob: Objective, x, ev: dict, u_max: float) -> bool:
    """Whether a run set respects u_max: not diverged, max |u| ≤ u_max, and every peak after
    the first sample (the spike u(0)) at least :data:`PEAK_MARGIN` below u_max.

    The later peaks are what the disturbance moves (on the paper's scenario a second
    transient peak at t ≈ 0.05 s, within 0.1 V of the spike): they are read from one more
    batched run of the training seeds with the peak window starting after t = 0
    (:meth:`Objective.interior_peak`), only for a trial that passes everything else.
    """
    if ev["diverged"] or not ev["max_u"] <= u_max:
        return False
    return ob.interior_peak(x) <= u_max * (1 - PEAK_MARGIN)


def _free(x, g, lo, hi) -> np.ndarray:
    """Coordinates not held by the box (at a bound with the gradient pushing outward)."""
    eps = 1e-12
    return ~(((x <= lo + eps) & (g > 0)) | ((x >= hi - eps) & (g < 0)))


def _restore(ob: Objective, x, lo, hi, u_max: float, free) -> np.ndarray:
    """Pull ``x`` back onto |u_i(0)| ≤ u_max (Newton steps along the active rows, free coordinates)."""
    target = u_max * (1.0 - 1e-7)
    for _ in range(6):
        c, A = ob.spike(x)
        bad = c > target
        if not bad.any():
            return x
        A = A[bad][:, free]
        r = c[bad] - target * (1.0 - 1e-6)
        if not np.any(A):
            return x
        step = np.zeros_like(x)
        step[free] = np.linalg.lstsq(A, -r, rcond=None)[0]
        x = np.clip(x + step, lo, hi)
    return x


def _project(d, ob: Objective, x, u_max: float, free) -> np.ndarray:
    """The direction ``d`` projected onto the tangent of the active spike constraints it would raise."""
    c, A = ob.spike(x)
    act = (c >= u_max * (1.0 - 1e-4)) & (A @ d > 0)
    if not act.any():
        return d
    A = A[act] * free[None, :]
    if not np.any(A):
        return d
    return d - A.T @ np.linalg.lstsq(A @ A.T, A @ d, rcond=None)[0]


def minimize_start(ob: Objective, x0, lo, hi, *, u_max: float, max_iter: int, start: int,
              history: list, tick) -> StartOutcome:
    """One start of the projected BFGS with a feasibility-checking Armijo line search."""
    x = np.asarray(x0, dtype=float)
    ev = ob.evaluate(x)
    if not _peak_ok(ob, x, ev, u_max):
        why = ("diverged" if ev["diverged"] else f"max|u| = {ev['max_u']:.4g} V > u_max"
               if ev["max_u"] > u_max else f"a peak after t = 0 within {PEAK_MARGIN:.0%} of "
               "u_max")
        return StartOutcome(start, ob.gains(x).to_dict(), None, ev["f"], ev["f"], 0,
                            f"infeasible start ({why})", ev["max_u"], ev["max_u"])
    f, g = ob.gradient(x)
    f_start = f
    history.append(HistoryEntry(start, 0, f, 0.0, True, ev["max_u"]))
    max_u0, max_u = ev["max_u"], ev["max_u"]
    n = x.size
    H, fresh = None, True
    status, small = "iteration limit", 0
    it = 0
    for it in range(1, max_iter + 1):
        free = _free(x, g, lo, hi)
        if H is None:
            gmax = float(np.max(np.abs(g[free]))) if free.any() else 0.0
            H, fresh = np.eye(n) * (_FIRST_STEP / gmax if gmax > 0 else 1.0), True
        d = np.zeros(n)
        d[free] = -H[np.ix_(free, free)] @ g[free]
        if g @ d >= 0:
            gmax = float(np.max(np.abs(g[free]))) if free.any() else 0.0
            H, fresh = np.eye(n) * (_FIRST_STEP / gmax if gmax > 0 else 1.0), True
            d = np.zeros(n)
            d[free] = -H[np.ix_(free, free)] @ g[free]
        d = _project(d, ob, x, u_max, free)
        if fresh and np.any(d):        # a steepest-descent step: its largest |Δ ln g| fixed
            d *= _FIRST_STEP / float(np.max(np.abs(d)))
        if not free.any() or g @ d >= 0 or not np.any(d):
            status = "no descent direction left in the box and on the u(0) bound"
            break
        alpha, accepted = 1.0, None
        for _ in range(_TRIALS):
            xt = _restore(ob, np.clip(x + alpha * d, lo, hi), lo, hi, u_max, free)
            trial = ob.evaluate(xt)
            ok = bool(_peak_ok(ob, xt, trial, u_max)
                      and trial["f"] <= f + _ARMIJO * float(g @ (xt - x)))
            history.append(HistoryEntry(start, it, trial["f"], float(np.max(np.abs(xt - x))),
                                        ok, trial["max_u"]))
            if ok:
                accepted = (xt, trial)
                break
            alpha *= _SHRINK
        tick()
        if accepted is None:
            if not fresh:          # the quasi-Newton model misled: retry steepest descent
                H = None
                continue
            status = "line search found no feasible decrease"
            break
        xt, trial = accepted
        try:
            ft, gt = ob.gradient(xt)
        except DivergenceError:       # cannot happen after an accepted trial; be safe
            status = "gradient run diverged"
            break
        s, y = xt - x, gt - g
        if s @ y > 1e-12 * max(1.0, float(np.linalg.norm(s) * np.linalg.norm(y))):
            rho = 1.0 / float(s @ y)
            if fresh:                                   # scale the first model (Nocedal–Wright)
                H = np.eye(n) * float(s @ y) / float(y @ y)
            V = np.eye(n) - rho * np.outer(s, y)
            H = V @ H @ V.T + rho * np.outer(s, s)
            fresh = False
        small = small + 1 if f - ft <= _FTOL * abs(f) else 0
        x, f, g, max_u = xt, ft, gt, trial["max_u"]
        if small >= 2:
            status = "converged (relative decrease < 1e-4 twice)"
            break
    return StartOutcome(start, ob.gains(x0).to_dict(), ob.gains(x).to_dict(), f_start, f, it,
                        status, max_u0, max_u)


def random_starts(ob: Objective, lo, hi, u_max: float, count: int, seed: int) -> list:
    """``count`` seeded random points, log-uniform in the box, pulled onto the spike bound, feasible."""
    if count <= 0:
        return []
    rng = np.random.default_rng(seed)
    out, tries = [], 0
    while len(out) < count and tries < 4:
        tries += 1
        cand = [_restore(ob, rng.uniform(lo, hi), lo, hi, u_max, np.ones(lo.size, bool))
                for _ in range(4 * count)]
        ev = [ob.evaluate(c, seeds=ob.seeds[:1]) for c in cand]
        out += [c for c, e in zip(cand, ev) if _peak_ok(ob, c, e, u_max)]
    return out[:count]
