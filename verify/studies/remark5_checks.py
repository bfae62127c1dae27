"""Checks of the Remark 5 verdicts against the study's own data.

:func:`piece_contradictions` reads a
:class:`~dsclab.verify.studies.remark5.PieceResult` (every value swept, per
seed) and lists each statement of its verdict that a sampled value
contradicts; :meth:`Remark5Study.contradictions
<dsclab.verify.studies.remark5.Remark5Study.contradictions>` collects them for
the whole study, and the report prints their number.  Errors of two values are
compared on the scenario's disturbance seed (the first; every value has it),
the curve the verdict is read off; a value fails when any seed run at it fails.

Examples
--------
>>> import numpy as np
>>> from dsclab.verify.studies.remark5 import Piece, PieceResult, judge
>>> row = lambda e: {"rms_S11": e, "rms_S12": 0.0, "rms_Sbar13": 0.0, "max_u": 1.0,
...                  "diverged": 0.0, "diverged_time": float("nan")}
>>> x, e = np.array([1.0, 2.0, 4.0]), [3.0, 1.0, 2.0]
>>> p = PieceResult(Piece("k1", "increase"), 2.0, x, [{0: row(v)} for v in e], (0,),
...                 np.ones(3, bool), judge(x, e, diverged=np.zeros(3, bool),
...                 saturated=np.zeros(3, bool)), 10.0, None)
>>> piece_contradictions(p)
[]
>>> p.runs[2] = {0: row(0.5)}          # planted: a smaller error than "smallest at k1 = 2"
>>> piece_contradictions(p)[0]
"'smallest at k1 = 2' (1 m), but k1 = 4 has 0.5 m"
"""

from __future__ import annotations

import numpy as np

__all__ = ["piece_contradictions"]

_EPS = 1e-12      # relative: a tie is no contradiction


def piece_contradictions(p, *, rel_tol: float = 0.01, flat_tol: float = 0.02) -> list[str]:
    """Statements of ``p``'s verdict contradicted by ``p``'s data (see the module docstring).

    ``rel_tol`` and ``flat_tol`` are :func:`~dsclab.verify.studies.remark5.judge`'s.
    """
    v, x, name = p.verdict, p.values, p.piece.label
    E = p.errors[:, :1]          # the scenario seed's sweep (see the module docstring)
    ok = p.ok
    n = len(x)
    out: list[str] = []

    def pair(i, j):
        both = np.isfinite(E[i]) & np.isfinite(E[j])
        return float(np.mean(E[i][both])), float(np.mean(E[j][both]))

    def below(j, i):            # value j has a smaller error than value i
        a, b = pair(i, j)
        return b < a * (1.0 - _EPS)

    def at(i):
        return f"{name} = {x[i]:.4g}"

    tol = None if p.x_tol is None else p.x_tol * (1.0 + 1e-9)
    if v.best is not None:
        b = v.best
        if not ok[b]:
            out.append(f"'smallest at {at(b)}' is a failing value")
        for j in np.flatnonzero(ok):
            if j != b and below(j, b):
                eb, ej = pair(b, j)
                out.append(f"'smallest at {at(b)}' ({eb:.4g} m), but {at(j)} has {ej:.4g} m")
        if (tol is not None and v.kind != "no effect" and 0 < b < n - 1
                and p.located(b) > tol and not p.resolved(b, rel_tol=rel_tol)):
            out.append(f"'smallest at {at(b)}' is not located within {100 * p.x_tol:g} % "
                       f"(sampled neighbours {p.bracket(b)[0]:.4g}, {p.bracket(b)[1]:.4g})")
    if v.limit is None:
        if ok.any():
            out.append("'every run fails', but some run is valid")
        return out
    L = v.limit
    first = int(np.argmax(ok)) if ok.any() else 0
    stretch = [j for j in range(first, L + 1)]
    for j in stretch:
        if not ok[j]:
            out.append(f"the stretch up to {at(L)} contains the failing value {at(j)}")
    good = [j for j in stretch if ok[j]]
    if v.kind in ("holds", "holds up to"):
        run_min = None
        for j in good:
            if run_min is not None:
                a, b = pair(run_min, j)
                if b > a * (1.0 + rel_tol):
                    out.append(f"'holds up to {at(L)}', but the error grows by more than "
                               f"{100 * rel_tol:g} % at {at(j)} ({a:.4g} -> {b:.4g} m)")
            if run_min is None or below(j, run_min):
                run_min = j
        if run_min is not None:
            # the valid run right after X: beyond a failure the text names lower errors
            # ("valid again beyond the failures") and "smallest at" is checked globally
            for j in range(L + 1, n):
                if not ok[j]:
                    break
                if below(j, run_min):
                    out.append(f"'holds up to {at(L)}' (smallest {pair(run_min, j)[0]:.4g} m), "
                               f"but the error beyond it is smaller: {pair(run_min, j)[1]:.4g} m "
                               f"at {at(j)}")
        if good and first == 0:
            e0, emin = pair(good[0], run_min)
            if e0 - emin <= flat_tol * emin:
                out.append(f"'{v.kind}', but the error drops by less than {100 * flat_tol:g} % "
                           f"up to {at(L)}")
    if v.kind == "holds" and L != n - 1:
        out.append(f"'holds over the whole sweep', but the stretch ends at {at(L)}")
    if v.failure is not None:
        if L + 1 >= n:
            out.append(f"'then fails ({v.failure})' after the last value {at(L)}")
        else:
            j = L + 1
            if v.failure == "diverged" and not (p.diverged[j] or not np.isfinite(p.error[j])):
                out.append(f"'then fails (diverged)', but {at(j)} does not diverge")
            elif v.failure == "saturated" and not (p.saturated[j] and not p.diverged[j]):
                out.append(f"'then fails (saturated)', but {at(j)} does not saturate")
            elif v.failure == "error grows":
                if not ok[j]:
                    out.append(f"'then fails (error grows)', but {at(j)} fails")
                elif not below(L, j):
                    out.append(f"'then fails (error grows)', but the error at {at(j)} is not "
                               f"larger than at {at(L)}")
            side = p.limit_side
            limit_stated = v.kind == "holds up to" or (
                v.kind == "no effect" and v.failure in ("diverged", "saturated"))
            if tol is not None and limit_stated and p.located(L, side=side) > tol:
                out.append(f"the limit {at(L)} is not located within {100 * p.x_tol:g} % "
                           f"(next sampled value {x[j]:.4g})")
    if v.kind == "no effect" and good:
        es = np.array([float(np.mean(E[j][np.isfinite(E[j])])) for j in good])
        if (es.max() - es.min()) >= flat_tol * es.min():
            out.append(f"'no effect', but the error changes by "
                       f"{100 * (es.max() - es.min()) / es.min():.1f} % up to {at(L)}")
    if v.kind == "refuted" and good:
        e_first = float(np.mean(E[good[0]][np.isfinite(E[good[0]])]))
        valid = [float(np.mean(E[j][np.isfinite(E[j])])) for j in np.flatnonzero(ok)]
        if e_first > min(valid) * (1.0 + flat_tol) and first == 0:
            out.append(f"'refuted', but the error drops by more than {100 * flat_tol:g} % "
                       f"after {at(good[0])}")
    if v.level is not None and good:
        es = {j: float(np.mean(E[j][np.isfinite(E[j])])) for j in good}
        m = min(es.values())
        for j in good:
            if j >= v.level and abs(es[j] - m) > rel_tol * m * (1.0 + 1e-9):
                out.append(f"'levels off from {x[v.level]:.4g}', but the error at {at(j)} is "
                           f"{100 * (es[j] - m) / m:.1f} % above the minimum")
    return out
