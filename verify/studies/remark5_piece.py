"""One piece of the Remark 5 study: every value swept, per disturbance seed, and its verdict.

:class:`PieceResult` holds the runs of one gain's sweep (coarse and refined
values, each with the runs of every seed) and turns them into the text of the
report (:meth:`PieceResult.text`), the JSON of ``remark5.json``
(:meth:`PieceResult.to_dict`) and the list of statements its own data
contradict (:meth:`PieceResult.contradictions`).  The study itself is
:func:`dsclab.verify.studies.remark5.remark5_study`.

Examples
--------
>>> import numpy as np
>>> from dsclab.verify.studies.remark5 import Piece, judge
>>> row = lambda e: {"rms_S11": e, "rms_S12": 0.0, "rms_Sbar13": 0.0, "max_u": 1.0,
...                  "diverged": 0.0, "diverged_time": float("nan")}
>>> x = np.array([1.0, 1.04, 1.08])
>>> runs = [{0: row(e), 1: row(e * 1.01)} for e in (3.0, 1.0, 2.0)]
>>> p = PieceResult(Piece("k1", "increase"), 1.0, x, runs, (0, 1), np.ones(3, bool), None, 10.0)
>>> p.verdict = judge(x, p.error, diverged=p.diverged, saturated=p.saturated)
>>> p.text().split("; ")[0]
'holds up to k1 = 1.04 (bracket 1–1.08, within 5 %), then fails (error grows)'
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..sim.metrics import position_error
from .refine import DEFAULT_REL_TOL

__all__ = ["PieceResult", "RK4_LIMIT", "RUN_FIELDS"]

#: RK4's stability limit on the real axis, |λ dt| < 2.785.
RK4_LIMIT = 2.785
#: Metrics kept per run in remark5.json.
RUN_FIELDS = ("rms_S11", "rms_S12", "rms_Sbar13", "max_u", "diverged", "diverged_time")


@dataclass
class PieceResult:
    """One piece: every value swept (coarse and refined, in the recommended order), per seed.

    Attributes
    ----------
    values : ndarray
        The values, ordered along Remark 5's direction.
    runs : list of dict
        Per value, disturbance seed → the run's metrics.
    seeds : tuple of int
        The study's seeds (the first is the scenario's).
    coarse : ndarray of bool
        Per value: a point of the coarse grid (else added by the refinement).
    """

    piece: Any          # remark5.Piece
    nominal: float
    values: np.ndarray
    runs: list
    seeds: tuple
    coarse: np.ndarray
    verdict: Any        # remark5.Verdict
    u_limit: float
    x_tol: float | None = DEFAULT_REL_TOL
    fine_check: dict | None = None
    judge_tol: tuple = (0.01, 0.02)    # rel_tol, flat_tol of judge

    def _per_seed(self, f) -> np.ndarray:
        return np.array([[f(r[s]) if s in r else np.nan for s in self.seeds] for r in self.runs],
                        dtype=float).reshape(len(self.runs), len(self.seeds))

    @property
    def errors(self) -> np.ndarray:
        """rms position error per value and seed (NaN: not run or diverged)."""
        return self._per_seed(lambda r: math.nan if r["diverged"] else position_error(r))

    @property
    def n_seeds(self) -> np.ndarray:
        """Seeds run per value."""
        return np.array([len(r) for r in self.runs])

    @property
    def error(self) -> np.ndarray:
        """Seed-mean rms position error √(rms S11² + rms S12²) per value (NaN where one diverges).

        Saturated values keep their error; :attr:`ok` says which values count.
        """
        e = self.errors
        return np.array([np.mean(r[np.isfinite(r)]) if n and np.isfinite(r).sum() == n
                         else np.nan for r, n in zip(e, self.n_seeds)])

    @property
    def sweep_error(self) -> np.ndarray:
        """The scenario seed's rms position error per value (NaN where it diverged).

        The verdict is read off this curve (every value has that seed); the other
        seeds replicate the values the report states (:meth:`reported`), whose
        :attr:`error` is then the mean over the seeds.
        """
        return self.errors[:, 0]

    def reported(self) -> list[int]:
        """Indices of the values the report states: the scenario's, the smallest, the limit.

        The study runs every seed on them (the text gives their mean ± sd).
        """
        v = self.verdict
        i0 = int(np.argmin(np.abs(np.log(self.values / self.nominal))))
        return sorted({i for i in (i0, v.best, v.limit) if i is not None})

    @property
    def sd(self) -> np.ndarray:
        """Standard deviation of the error over the seeds (NaN with one seed)."""
        return np.array([np.std(r[np.isfinite(r)], ddof=1) if np.isfinite(r).sum() > 1
                         else np.nan for r in self.errors])

    @property
    def ok(self) -> np.ndarray:
        """Per value: every seed ran without diverging or saturating."""
        return np.isfinite(self.error) & ~self.diverged & ~self.saturated

    @property
    def diverged(self) -> np.ndarray:
        """Per value: some seed diverged."""
        return np.array([any(bool(r["diverged"]) for r in run.values()) for run in self.runs])

    @property
    def saturated(self) -> np.ndarray:
        """Per value: no seed diverged and some seed's max |u| exceeds the limit."""
        return np.array([not d and any(r["max_u"] > self.u_limit for r in run.values())
                         for d, run in zip(self.diverged, self.runs)])

    @property
    def rows(self) -> list:
        """The scenario seed's run per value (every value has one)."""
        return [r[self.seeds[0]] for r in self.runs]

    def bracket(self, i: int) -> tuple[float, float]:
        """The sampled values next to ``values[i]`` (itself at an end of the sweep)."""
        order = np.argsort(self.values)
        k = int(np.flatnonzero(order == i)[0])
        v = self.values
        return (float(v[order[max(k - 1, 0)]]), float(v[order[min(k + 1, len(v) - 1)]]))

    @property
    def limit_side(self) -> str:
        """How the verdict's limit is located: "both" (a minimum) or "next" (before a failure)."""
        return "both" if self.verdict.failure == "error grows" else "next"

    def side_bracket(self, i: int, *, side: str = "both") -> tuple[float, float]:
        """:meth:`bracket`, or with ``side`` = "next" only the part along Remark 5's direction.

        A limit set by a failure is located between the last valid value and the first
        failing one after it; the text and ``remark5.json`` both print this bracket.
        """
        lo, hi = self.bracket(i)
        if side == "next":
            x = float(self.values[i])
            lo, hi = (x, hi) if self.piece.direction == "increase" else (lo, x)
        return lo, hi

    def located(self, i: int, *, side: str = "both") -> float:
        """Relative distance to the sampled neighbour(s): max(hi/x, x/lo) - 1.

        ``side`` = "next" takes only the neighbour along Remark 5's direction.
        """
        lo, hi = self.bracket(i)
        x = float(self.values[i])
        up = self.piece.direction == "increase"
        if side == "next":
            return (hi / x if up else x / lo) - 1.0
        return max(hi / x, x / lo) - 1.0

    def flat_band(self, i: int, *, rel_tol: float = 0.01) -> tuple[int, int]:
        """Indices (along the sweep) of the run of valid values around ``i`` within ``rel_tol``."""
        e, ok = self.sweep_error, self.ok
        a = b = i
        while a > 0 and ok[a - 1] and e[a - 1] <= e[i] * (1 + rel_tol):
            a -= 1
        while b < len(e) - 1 and ok[b + 1] and e[b + 1] <= e[i] * (1 + rel_tol):
            b += 1
        return a, b

    def boundary(self, i: int) -> int | None:
        """Index of a failing sampled neighbour of ``values[i]`` within :attr:`x_tol` (else None).

        The smallest error next to it lies on the edge of the valid range, located by
        the bisection of that transition.
        """
        x = float(self.values[i])
        k = {float(v): j for j, v in enumerate(self.values)}
        for nb in self.bracket(i):
            j = k[nb]
            if j != i and not self.ok[j] and \
                    max(nb / x, x / nb) - 1.0 <= (self.x_tol or 0.0) * (1 + 1e-9):
                return j
        return None

    def resolved(self, i: int, *, rel_tol: float = 0.01) -> bool:
        """``values[i]`` is located: next to a located failure (:meth:`boundary`), or each
        sampled neighbour is within :attr:`x_tol` in x or, valid, within ``rel_tol`` in
        error (a shallow minimum there)."""
        if self.boundary(i) is not None:
            return True
        x, e = float(self.values[i]), self.sweep_error[i]
        k = {float(v): j for j, v in enumerate(self.values)}
        for nb in self.bracket(i):
            j = k[nb]
            close = max(nb / x, x / nb) - 1.0 <= (self.x_tol or 0.0) * (1 + 1e-9)
            flat = bool(self.ok[j]) and self.sweep_error[j] <= e * (1 + rel_tol)
            if j != i and not (close or flat):
                return False
        return True

    def _smallest(self, i: int, rel_tol: float) -> str:
        """Where the smallest error is: located with its bracket, or the flat band around it."""
        if i in (0, len(self.values) - 1) or self.x_tol is None or \
                self.located(i) <= self.x_tol * (1 + 1e-9):
            return self._at(i)
        j = self.boundary(i)
        lab = f"{self.piece.label} = {self.values[i]:.3g}"
        if j is not None:
            what = "diverges" if self.diverged[j] else "saturates"
            w = max(self.values[j] / self.values[i], self.values[i] / self.values[j]) - 1.0
            return (f"{lab}, the last valid value before the run {what} at "
                    f"{self.values[j]:.3g} (within {100 * w:.1f} %)")
        a, b = self.flat_band(i, rel_tol=rel_tol)
        lo, hi = self.bracket(i)
        return (f"{lab} (bracket {lo:.3g}–{hi:.3g}; a shallow minimum, within "
                f"{100 * rel_tol:g} % of it from {self.values[a]:.3g} to {self.values[b]:.3g})")

    def _at(self, i: int, *, side: str = "both") -> str:
        """``'k1 = 4.3'`` with the bracket: ``' (bracket 4.1–4.5, within 5 %)'``."""
        lab = f"{self.piece.label} = {self.values[i]:.3g}"
        if i in (0, len(self.values) - 1) and side == "both":
            return lab + " (the end of the sweep)"
        lo, hi = self.side_bracket(i, side=side)
        w = self.located(i, side=side)
        tol = self.x_tol
        how = (f"within {100 * tol:g} %" if tol is not None and w <= tol * (1 + 1e-9)
               else f"within {100 * w:.0f} %")
        return f"{lab} (bracket {lo:.3g}–{hi:.3g}, {how})"

    def _pm(self, i: int) -> str:
        e, sd, n = self.error[i], self.sd[i], self.n_seeds[i]
        if not np.isfinite(sd):
            return f"{e:.4g} m"
        return f"{e:.4g} ± {sd:.1g} m over {n} seeds"

    def _ranges(self, mask: np.ndarray) -> str:
        """The values where ``mask`` holds, as 'a' or 'a … b' runs of consecutive points."""
        out, i, x = [], 0, self.values
        while i < len(mask):
            if mask[i]:
                j = i
                while j + 1 < len(mask) and mask[j + 1]:
                    j += 1
                out.append(f"{x[i]:.3g}" if i == j else f"{x[i]:.3g} … {x[j]:.3g}")
                i = j + 1
            else:
                i += 1
        return ", ".join(out)

    def text(self) -> str:
        """The verdict with the evidence: errors, where runs diverge or saturate."""
        v, e, x = self.verdict, self.sweep_error, self.values
        if v.limit is None:
            parts = [v.text(x, self.piece.label)]
        elif v.kind == "holds up to" or (v.kind == "no effect"
                                         and v.failure in ("diverged", "saturated")):
            parts = [("holds up to " if v.kind == "holds up to" else "no effect up to ")
                     + self._at(v.limit, side=self.limit_side) + f", then fails ({v.failure})"]
        else:
            parts = [v.text(x, self.piece.label)]
        ok = ~(self.diverged | self.saturated)
        if v.best is not None:
            i0 = int(np.argmin(np.abs(np.log(x / self.nominal))))
            parts.append(f"error {self._pm(i0)} at the scenario's {self.nominal:.3g}")
            if v.kind == "no effect":
                parts.append(f"smallest {self._pm(v.best)} at {x[v.best]:.3g}")
            else:
                parts.append(f"smallest {self._pm(v.best)} at "
                             f"{self._smallest(v.best, self.judge_tol[0])}")
        if v.level is not None and v.limit is not None and (
                self.x_tol is None or max(x[v.level] / x[v.limit], x[v.limit] / x[v.level])
                > (1.0 + self.x_tol) ** 2):   # a plateau, not the minimum's own bracket
            parts.append(f"levels off from {x[v.level]:.3g} (within "
                         f"{100 * self.judge_tol[0]:g} % up to {x[v.limit]:.3g})")
        if v.failure == "error grows" and v.limit is not None:
            after = [j for j in range(v.limit + 1, len(e)) if ok[j]]
            if after:
                j = max(after, key=lambda k: e[k])
                parts.append(f"error up to {e[j]:.4g} m (x{e[j] / e[v.limit]:.2f}) at {x[j]:.3g}")
        if v.limit is not None and v.kind in ("holds up to", "no effect"):
            stop = next((j for j in range(v.limit + 1, len(e)) if not ok[j]), None)
            later = [j for j in range(stop + 1, len(e)) if ok[j]] if stop is not None else []
            if later:
                j = min(later, key=lambda k: e[k])
                if e[j] < e[v.limit]:
                    parts.append(f"valid again beyond the failures, down to {e[j]:.4g} m at "
                                 f"{x[j]:.3g}")
        if self.saturated.any():
            j = int(np.flatnonzero(self.saturated)[0])
            u = max(r["max_u"] for r in self.runs[j].values())
            raw = self.error[j]
            parts.append(f"max |u| > {self.u_limit:.3g} V at {self._ranges(self.saturated)} "
                         f"({u:.3g} V at {x[j]:.3g}"
                         + (f", error still {raw:.4g} m" if np.isfinite(raw) else "") + ")")
        if self.diverged.any():
            parts.append(f"diverges at {self._ranges(self.diverged)}")
        if self.fine_check is not None:
            parts.append(_fine_text(self.fine_check))
        return "; ".join(parts)

    def contradictions(self, *, rel_tol: float = 0.01, flat_tol: float = 0.02) -> list[str]:
        """Statements of :meth:`text` that the piece's own data contradict (empty: none).

        Checks, on the scenario seed's errors (the curve the verdict is read off):
        no valid value has a smaller error than "smallest at"; along the
        direction the stretch up to "holds up to X" has no failure and does
        not grow by more than ``rel_tol``, the value after X fails as stated,
        and no valid value beyond X is below the stretch's minimum; X and
        the smallest are located within :attr:`x_tol` (when refined);
        "no effect" spreads by less than ``flat_tol``; "levels off from L"
        stays within ``rel_tol`` of the minimum from L on.
        """
        from .remark5_checks import piece_contradictions
        return piece_contradictions(self, rel_tol=rel_tol, flat_tol=flat_tol)

    def to_dict(self) -> dict[str, Any]:
        def clean(v):
            v = float(v)
            return None if not math.isfinite(v) else v
        v = self.verdict
        pts = []
        for x, c, run, e, sd in zip(self.values, self.coarse, self.runs, self.error, self.sd):
            pts.append({"value": float(x), "stage": "coarse" if c else "refined",
                        "error": clean(e), "sd": clean(sd),
                        "runs": [{"seed": s, "error": clean(position_error(r)),
                                  "saturated": bool(not r["diverged"]
                                                    and r["max_u"] > self.u_limit),
                                  **{k: (bool(r[k]) if k == "diverged" else clean(r[k]))
                                     for k in RUN_FIELDS}}
                                 for s, r in run.items()]})

        def where(i, side="both"):
            if i is None:
                return None
            lo, hi = self.side_bracket(i, side=side)
            return {"value": float(self.values[i]), "bracket": [lo, hi],
                    "rel_width": self.located(i, side=side), "error": clean(self.error[i]),
                    "sd": clean(self.sd[i]), "n_seeds": int(self.n_seeds[i])}
        return {"parameter": self.piece.parameter, "direction": self.piece.direction,
                "claim": self.piece.claim, "nominal": self.nominal,
                "verdict": v.kind, "text": self.text(),
                "limit": None if v.limit is None else float(self.values[v.limit]),
                "limit_at": where(v.limit, self.limit_side),
                "best": where(v.best),
                "level": None if v.level is None else float(self.values[v.level]),
                "failure": v.failure, "seeds": list(self.seeds),
                "values": [float(x) for x in self.values],
                "error": [clean(x) for x in self.error],
                "sd": [clean(x) for x in self.sd],
                "diverged": [bool(x) for x in self.diverged],
                "saturated": [bool(x) for x in self.saturated],
                "points": pts, "fine_check": self.fine_check,
                "contradictions": self.contradictions()}


def _fine_text(fc: dict) -> str:
    head = f"at dt = {fc['dt']:g} s the run at {fc['value']:.3g} "
    if fc["diverged"]:
        return head + f"diverges too (t = {fc['diverged_time']:g} s), so not because of the step size"
    why = (f"the RK4 step's (dt/τ = {fc['dt_ratio']:.2g} > {RK4_LIMIT} at dt = "
           f"{10 * fc['dt']:g} s)" if (fc.get("dt_ratio") or 0) > RK4_LIMIT
           else "the fixed-step integration's")
    return head + f"converges (error {fc['error']:.4g} m): the divergence is {why}, not the closed loop's"
