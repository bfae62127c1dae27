"""Remark 5, checked against simulation: one-at-a-time gain sweeps.

Remark 5 of the paper: the tracking error bound "can be made small" by
increasing k_i (i = 1..5) and γ_j (j = 1..4) and decreasing τ2, τ3 and σ_j.
``dsclab check remark5`` examines the claim on the bound ε/ζ of (39); this
module tests each of its 15 pieces (:data:`PIECES`) on the closed loop itself.
For each piece one gain is swept alone, from the scenario's value, over a
wide log range (:data:`DEFAULT_POINTS` values, multipliers 10^-2 .. 10^3.5
of the scenario's value for the gains to be increased, 10^-3.5 .. 10^2 for
those to be decreased, in half decades, so the scenario's value is one of
them; with other ``points`` the nearest point is moved onto it), every run
evaluated with the batched runner, and the rms position
error e = √(rms S11² + rms S12²) over t ≥ T0 (20 s) is read along the
direction Remark 5 recommends.

A run *fails* when it diverges or when its peak voltage max |u| exceeds
:attr:`Remark5Study.u_limit`: by default twice the scenario's own peak.  For
the paper that is 2 × 26.3 V = 52.6 V; the 26.3 V peak is the first sample
(t = 0, the step into the initial error), which the paper's Fig. 3(a) does not
show — from 0.5 s on the paper's curves stay below 9.3 V and ours below
9.9 V.  The rollout does not limit u, so "saturated" means "would saturate
an amplifier sized at twice what the paper's own design needs".

The verdict of a piece (:func:`judge`), along the recommended direction:

``holds``
    the error never grows (by more than ``rel_tol`` = 1 % of its running
    minimum) and no run fails after the first valid one; failures at the
    start of the sweep (too small a gain) are consistent with the claim;
``holds up to X, then fails (diverged | saturated | error grows)``
    the error decreases up to X (by more than ``flat_tol`` = 2 % overall),
    then the next value fails;
``no effect``
    the error changes by less than 2 % over the valid runs (``no effect up to X,
    then fails (...)`` when a failure follows);
``refuted``
    the error grows from the start.

A divergence right after X is re-run at dt/10: if that run does not diverge,
the divergence is the fixed-step RK4's (it needs dt < 2.79 τ for the filters
(16), (23)), not the closed loop's, and the report says so.

Examples
--------
>>> import numpy as np
>>> j = judge(np.array([1., 2, 4, 8]), np.array([0.3, 0.2, 0.1, np.nan]),
...           diverged=np.array([0, 0, 0, 1], bool), saturated=np.zeros(4, bool))
>>> j.kind, j.limit, j.failure
('holds up to', 2, 'diverged')
>>> j.text(np.array([1., 2, 4, 8]), 'k1')
'holds up to k1 = 4, then fails (diverged)'
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ...design.errors import ScenarioError
from ...design.scenario import Scenario
from ...design.usertext import mpl_literal
from ..sim.batch import BatchRunner
from ..sim.metrics import MetricOptions
from .sensitivity import check_batchable, evaluate_in_batches

__all__ = ["Piece", "PIECES", "Verdict", "judge", "PieceResult", "Remark5Study",
           "remark5_study", "DEFAULT_POINTS", "FILES", "VERDICTS"]

#: Values per sweep.
DEFAULT_POINTS = 12
#: Decades of the sweeps: multipliers of the scenario's value, for "increase" pieces
#: (mirrored, -3.5 .. 2, for "decrease" pieces).
DEFAULT_DECADES = (-2.0, 3.5)
#: Kinds of verdict (:attr:`Verdict.kind`).
VERDICTS = ("holds", "holds up to", "no effect", "refuted")
#: Files written by :meth:`Remark5Study.save`.
FILES = ("remark5.txt", "remark5.json", "remark5.png")
#: RK4's stability limit on the real axis, |λ dt| < 2.785.
RK4_LIMIT = 2.785

_GREEK = {"gamma": "γ", "sigma": "σ", "tau": "τ"}


@dataclass(frozen=True)
class Piece:
    """One piece of Remark 5: a gain and the direction that should reduce the error.

    Examples
    --------
    >>> Piece('tau2', 'decrease').claim
    'decreasing τ2 reduces the tracking error'
    """

    parameter: str
    direction: str   # "increase" or "decrease"

    @property
    def label(self) -> str:
        """The gain's name as in the paper (γ1, τ2, σ3, k1)."""
        for k, g in _GREEK.items():
            if self.parameter.startswith(k):
                return g + self.parameter[len(k):]
        return self.parameter

    @property
    def claim(self) -> str:
        """What Remark 5 says about this gain."""
        return f"{self.direction[:-1]}ing {self.label} reduces the tracking error"

    @property
    def arrow(self) -> str:
        return "↑" if self.direction == "increase" else "↓"


#: The 15 pieces: k1..k5, γ1..γ4 up; τ2, τ3, σ1..σ4 down.
PIECES = tuple([Piece(f"k{i}", "increase") for i in range(1, 6)]
               + [Piece(f"gamma{j}", "increase") for j in range(1, 5)]
               + [Piece("tau2", "decrease"), Piece("tau3", "decrease")]
               + [Piece(f"sigma{j}", "decrease") for j in range(1, 5)])


@dataclass(frozen=True)
class Verdict:
    """The outcome of :func:`judge` (indices into the sweep, in the recommended order).

    Attributes
    ----------
    kind : str
        One of :data:`VERDICTS`.
    limit : int or None
        Last index of the stretch where the error does not grow (None when
        no run is valid).
    failure : str or None
        What happens at ``limit + 1``: ``"diverged"``, ``"saturated"``,
        ``"error grows"``; None when the stretch reaches the end.
    best : int or None
        Index of the smallest error among the valid runs.
    level : int or None
        First index of the stretch from which the error stays within
        ``rel_tol`` of the stretch's minimum ("levels off"), when that is
        before ``limit``.
    """

    kind: str
    limit: int | None
    failure: str | None
    best: int | None
    level: int | None = None

    def text(self, x: Sequence[float], name: str) -> str:
        """The verdict in words, e.g. ``'holds up to k1 = 3, then fails (error grows)'``."""
        at = (lambda i: f"{name} = {x[i]:.3g}")
        if self.limit is None:
            return "refuted: every run fails"
        tail = f", then fails ({self.failure})" if self.failure else ""
        if self.kind == "holds":
            return "holds over the whole sweep"
        if self.kind == "holds up to":
            return f"holds up to {at(self.limit)}{tail}"
        if self.kind == "no effect":
            return "no effect" + (f" up to {at(self.limit)}{tail}" if self.failure else "")
        return "refuted: the error grows" + (f" from {at(self.best)} on" if self.best else "")


def judge(x: Sequence[float], error: Sequence[float], *, diverged: Sequence[bool],
          saturated: Sequence[bool], rel_tol: float = 0.01, flat_tol: float = 0.02) -> Verdict:
    """Judge one sweep against "the error decreases along ``x``".

    Parameters
    ----------
    x
        The swept values, in the order Remark 5 recommends (increasing for
        k, γ; decreasing for τ, σ).
    error
        The error metric per value (ignored where a run failed).
    diverged, saturated
        Per value: the run diverged; its peak voltage exceeded the limit.
    rel_tol
        Growth above the running minimum that still counts as "not growing".
    flat_tol
        Relative change below which the error is "not affected".

    Examples
    --------
    >>> x = np.arange(6.0); no = np.zeros(6, bool)
    >>> judge(x, [5, 4, 3, 2, 1, 0.5], diverged=no, saturated=no).kind
    'holds'
    >>> judge(x, [1, 1.001, 1.0, 1.002, 1.0, 1.001], diverged=no, saturated=no).kind
    'no effect'
    >>> v = judge(x, [5, 4, 3, 2, 3, 4], diverged=no, saturated=no)
    >>> v.kind, v.limit, v.failure
    ('holds up to', 3, 'error grows')
    >>> judge(x, [1, 1.2, 1.5, 2, 3, 4], diverged=no, saturated=no).kind
    'refuted'
    """
    x = np.asarray(x, dtype=float)
    e = np.asarray(error, dtype=float)
    fail = np.asarray(diverged, dtype=bool) | np.asarray(saturated, dtype=bool) | ~np.isfinite(e)
    n = x.size
    if not (e.size == n == fail.size):
        raise ValueError("judge: x, error, diverged and saturated must have the same length")
    if n == 0 or fail.all():
        return Verdict("refuted", None, "diverged", None)
    y = np.where(fail, np.inf, e)
    valid = ~fail
    first = int(np.argmax(valid))                 # first valid run
    best = int(np.flatnonzero(valid)[np.argmin(e[valid])])
    # the stretch from the start where the error never exceeds its running minimum by rel_tol
    run_min, m = y[0], 0
    for j in range(1, n):
        if fail[j] and j > first:
            break
        if y[j] > run_min * (1.0 + rel_tol):
            break
        run_min = min(run_min, y[j])
        m = j
    failure = None
    if m < n - 1:
        nxt = m + 1
        failure = ("diverged" if np.asarray(diverged, bool)[nxt] or not np.isfinite(e[nxt])
                   else "saturated" if np.asarray(saturated, bool)[nxt] else "error grows")
    seg = e[first:m + 1]
    seg_min = float(np.min(seg))
    drop = (seg[0] - seg_min) / seg_min if first == 0 else np.inf   # ∞ → finite counts
    # first index from which every later point of the stretch stays close to its minimum
    k = len(seg) - 1
    while k >= 1 and abs(seg[k - 1] - seg_min) <= rel_tol * seg_min:
        k -= 1
    level = first + k if first + k < m else None
    spread = (np.max(e[valid]) - np.min(e[valid])) / np.min(e[valid])
    if first == 0 and spread < flat_tol:
        return Verdict("no effect", m, failure, best)
    if drop <= flat_tol:
        if failure == "error grows" or (failure is None and spread >= flat_tol):
            return Verdict("refuted", m, failure, best)
        return Verdict("no effect", m, failure, best)
    if failure is None:
        return Verdict("holds", m, None, best, level)
    return Verdict("holds up to", m, failure, best, level)


@dataclass
class PieceResult:
    """One sweep: the values (in the recommended order), the metrics, the verdict."""

    piece: Piece
    nominal: float
    values: np.ndarray
    rows: list
    verdict: Verdict
    u_limit: float
    fine_check: dict | None = None

    @property
    def error(self) -> np.ndarray:
        """rms position error √(rms S11² + rms S12²) per value (NaN where diverged)."""
        return np.array([math.hypot(r["rms_S11"], r["rms_S12"]) for r in self.rows])

    @property
    def diverged(self) -> np.ndarray:
        return np.array([bool(r["diverged"]) for r in self.rows])

    @property
    def saturated(self) -> np.ndarray:
        return np.array([bool(not r["diverged"] and r["max_u"] > self.u_limit)
                         for r in self.rows])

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
        v, e, name = self.verdict, self.error, self.piece.label
        parts = [v.text(self.values, name)]
        ok = ~(self.diverged | self.saturated)
        if v.best is not None:
            i0 = int(np.argmin(np.abs(np.log(self.values / self.nominal))))
            parts.append(f"error {e[i0]:.4g} m at the scenario's {self.nominal:.3g}, "
                         f"smallest {e[v.best]:.4g} m at {self.values[v.best]:.3g}")
        if v.level is not None:
            parts.append(f"levels off from {self.values[v.level]:.3g} (within 1 %)")
        if v.failure == "error grows" and v.limit is not None:
            after = [j for j in range(v.limit + 1, len(e)) if ok[j]]
            if after:
                j = max(after, key=lambda k: e[k])
                parts.append(f"error up to {e[j]:.4g} m (x{e[j] / e[v.limit]:.2f}) at "
                             f"{self.values[j]:.3g}")
        if self.saturated.any():
            j = int(np.flatnonzero(self.saturated)[0])
            parts.append(f"max |u| > {self.u_limit:.3g} V at {self._ranges(self.saturated)} "
                         f"({self.rows[j]['max_u']:.3g} V at {self.values[j]:.3g}"
                         + (f", error still {e[j]:.4g} m" if np.isfinite(e[j]) else "") + ")")
        if self.diverged.any():
            j = int(np.flatnonzero(self.diverged)[0])
            parts.append(f"diverges at {self._ranges(self.diverged)}")
        if self.fine_check is not None:
            fc = self.fine_check
            head = f"at dt = {fc['dt']:g} s the run at {fc['value']:.3g} "
            if fc["diverged"]:
                parts.append(head + f"diverges too (t = {fc['diverged_time']:g} s), so not "
                                    "because of the step size")
            else:
                why = (f"the RK4 step's (dt/τ = {fc['dt_ratio']:.2g} > {RK4_LIMIT} at dt = "
                       f"{10 * fc['dt']:g} s)" if (fc.get("dt_ratio") or 0) > RK4_LIMIT
                       else "the fixed-step integration's")
                parts.append(head + f"converges (error {fc['error']:.4g} m): the divergence is "
                                    f"{why}, not the closed loop's")
        return "; ".join(parts)

    def to_dict(self) -> dict[str, Any]:
        def clean(v):
            return None if isinstance(v, float) and not math.isfinite(v) else v
        return {"parameter": self.piece.parameter, "direction": self.piece.direction,
                "claim": self.piece.claim, "nominal": self.nominal,
                "verdict": self.verdict.kind, "text": self.text(),
                "limit": None if self.verdict.limit is None else
                float(self.values[self.verdict.limit]),
                "failure": self.verdict.failure,
                "values": [float(v) for v in self.values],
                "error": [clean(float(v)) for v in self.error],
                "rms_Sbar13": [clean(r["rms_Sbar13"]) for r in self.rows],
                "max_u": [clean(r["max_u"]) for r in self.rows],
                "diverged": [bool(v) for v in self.diverged],
                "diverged_time": [clean(r["diverged_time"]) for r in self.rows],
                "saturated": [bool(v) for v in self.saturated],
                "fine_check": self.fine_check}


@dataclass
class Remark5Study:
    """All 15 sweeps of :func:`remark5_study` and their verdicts."""

    scenario: str
    pieces: list
    nominal: dict
    u_limit: float
    t0: float
    seconds: float
    n_runs: int
    files: dict = field(default_factory=dict)

    def counts(self) -> dict[str, int]:
        """Verdict kind → number of pieces."""
        out = {k: 0 for k in VERDICTS}
        for p in self.pieces:
            out[p.verdict.kind] += 1
        return out

    def report(self) -> str:
        """One line per piece (claim, verdict, evidence) and a summary line."""
        e0 = math.hypot(self.nominal["rms_S11"], self.nominal["rms_S12"])
        c = self.counts()
        lines = [f"# Remark 5 checked by simulation: scenario {self.scenario!r}, one gain at a "
                 f"time, rms position error after {self.t0:g} s (scenario: {e0:.4g} m); a run "
                 f"fails when it diverges or max |u| > {self.u_limit:.3g} V ("
                 + ("2x" if math.isclose(self.u_limit, 2 * self.nominal["max_u"]) else
                    "given; it is") + f" the scenario's {self.nominal['max_u']:.3g} V); "
                 f"{self.n_runs} runs in {self.seconds:.1f} s",
                 "  " + ", ".join(f"{n} {k}" for k, n in c.items())]
        for p in self.pieces:
            lines.append(f"  {p.piece.label + ' ' + p.piece.arrow:<5} ({p.piece.claim}): "
                         + p.text())
        lines += [f"  wrote {f}" for f in self.files.values()]
        return "\n".join(lines)

    def table(self) -> str:
        """Every run: value, error, rms S̄13, max |u|, status, per piece."""
        lines = []
        for p in self.pieces:
            lines.append(f"{p.piece.parameter} ({p.piece.direction}, scenario {p.nominal:.4g}): "
                         f"{p.verdict.kind}")
            lines.append(f"  {'value':>11} {'e_pos (m)':>10} {'Sbar13':>9} {'max|u| V':>9}  status")
            for x, r, e, d, s in zip(p.values, p.rows, p.error, p.diverged, p.saturated):
                status = (f"diverged at {r['diverged_time']:g} s" if d else
                          "saturated" if s else "")
                lines.append(f"  {x:>11.4g} {e:>10.4g} {r['rms_Sbar13']:>9.4g} "
                             f"{r['max_u']:>9.4g}  {status}".rstrip())
        return "\n".join(lines)

    def figure(self):
        """A 4×4 grid: the error against each swept gain, failures marked (a Figure)."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.lines import Line2D

        fig = Figure(figsize=(16, 13), layout="constrained")
        FigureCanvasAgg(fig)
        axes = fig.subplots(4, 4).ravel()
        for ax, p in zip(axes, self.pieces):
            x, e = p.values, p.error
            sat, div = p.saturated, p.diverged
            ok = ~(sat | div)
            ax.plot(x[~div], e[~div], color="C0", lw=1.0, zorder=2)
            ax.plot(x[ok], e[ok], "o", color="C0", ms=4, zorder=3)
            ax.plot(x[sat], e[sat], "s", color="C1", ms=5, zorder=3)
            ax.axvline(p.nominal, color="0.5", ls="--", lw=0.8)
            ax.set_xscale("log")
            ax.set_yscale("log")
            fin = e[np.isfinite(e)]
            if fin.size and fin.max() < 1.2 * fin.min():   # a flat curve: show ±20 %, not noise
                mid = math.sqrt(fin.max() * fin.min())
                ax.set_ylim(mid / 1.2, mid * 1.2)
            if div.any():   # at the top of the panel (x in data, y in axes coordinates)
                ax.plot(x[div], np.full(div.sum(), 0.96), "x", color="C3", ms=7, mew=1.5,
                        zorder=3, transform=ax.get_xaxis_transform())
            tw = ax.twinx()
            u = np.array([r["max_u"] for r in p.rows])
            tw.plot(x, u, ":", color="0.45", lw=1.0)
            tw.axhline(self.u_limit, color="C1", lw=0.6, ls="-.")
            tw.set_yscale("log")
            tw.tick_params(labelsize="x-small", colors="0.4")
            ax.tick_params(labelsize="x-small")
            v = p.verdict
            head = {"holds up to": "holds up to " + (f"{x[v.limit]:.3g}" if v.limit is not None
                                                    else ""),
                    "no effect": "no effect" + (f" up to {x[v.limit]:.3g}" if v.failure else "")
                    }.get(v.kind, v.kind)
            if v.failure:
                head += f" ({v.failure})"
            ax.set_title(f"{p.piece.label} {p.piece.arrow}: {head}", fontsize="medium",
                         color={"holds": "C2", "holds up to": "C0", "no effect": "0.4",
                                "refuted": "C3"}[v.kind])
            ax.annotate("Remark 5 " + ("→" if p.piece.direction == "increase" else "←"),
                        xy=(0.98 if p.piece.direction == "increase" else 0.02, 0.03),
                        xycoords="axes fraction", ha="right" if p.piece.direction == "increase"
                        else "left", fontsize="x-small", color="0.3")
            ax.grid(True, lw=0.3, alpha=0.6)
        leg = axes[len(self.pieces)]
        leg.axis("off")
        leg.legend(handles=[
            Line2D([], [], color="C0", marker="o", label="rms position error (m), left axis"),
            Line2D([], [], color="C1", marker="s", ls="none",
                   label=f"saturated: max |u| > {self.u_limit:.3g} V"),
            Line2D([], [], color="C3", marker="x", ls="none", label="diverged"),
            Line2D([], [], color="0.45", ls=":", label="max |u| (V), right axis"),
            Line2D([], [], color="C1", ls="-.", label="voltage limit"),
            Line2D([], [], color="0.5", ls="--", label="scenario's value")],
            loc="center", fontsize="small", frameon=False)
        for ax in axes[len(self.pieces) + 1:]:
            ax.axis("off")
        fig.suptitle(f"Remark 5 by simulation ({mpl_literal(self.scenario)}): increasing k, γ and decreasing "
                     f"τ, σ should reduce the tracking error (rms after {self.t0:g} s)")
        return fig

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: settings, the scenario's metrics, every sweep with its verdict."""
        return {"scenario": self.scenario, "u_limit": self.u_limit, "t0": self.t0,
                "seconds": self.seconds, "n_runs": self.n_runs, "counts": self.counts(),
                "nominal": {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                            for k, v in self.nominal.items()},
                "pieces": [p.to_dict() for p in self.pieces]}

    def save(self, out: str | Path) -> dict[str, Path]:
        """Write :data:`FILES` to ``out``."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        files = {name: out / name for name in FILES}
        self.files.update(files)
        files["remark5.json"].write_text(json.dumps(self.to_dict(), indent=2) + "\n",
                                         encoding="utf-8")
        self.figure().savefig(files["remark5.png"], dpi=110)
        files["remark5.txt"].write_text(self.report() + "\n\n" + self.table() + "\n",
                                        encoding="utf-8")
        return files


def _sweep_values(nominal: float, direction: str, points: int,
                  decades: tuple[float, float]) -> np.ndarray:
    lo, hi = decades
    if direction == "decrease":
        lo, hi = -hi, -lo
    exps = np.linspace(lo, hi, points)
    if lo <= 0.0 <= hi:      # the scenario's own value is always one of the points
        exps[np.argmin(np.abs(exps))] = 0.0
    values = nominal * np.power(10.0, exps)
    return values if direction == "increase" else values[::-1]


def remark5_study(scenario: Scenario, *, out: str | Path | None = None,
                  workers: int | None = None, progress: bool = False,
                  points: int = DEFAULT_POINTS, decades: tuple[float, float] = DEFAULT_DECADES,
                  u_limit: float | None = None, pieces: Sequence[Piece] = PIECES,
                  options: MetricOptions | None = None, fine_check: bool = True,
                  rel_tol: float = 0.01, flat_tol: float = 0.02) -> Remark5Study:
    """Sweep each gain of :data:`PIECES` alone and judge Remark 5 piece by piece.

    Parameters
    ----------
    scenario
        The base run (the paper scenario, with its disturbance, in ``dsclab paper``).
    out
        If given, write :data:`FILES` there.
    points, decades
        Values per sweep and the decades of the multipliers (see the module docstring).
    u_limit
        Voltage above which a run counts as saturated; default 2× the scenario's max |u|.
    fine_check
        Re-run the first divergence after each stretch at dt/10.
    rel_tol, flat_tol
        Of :func:`judge`.

    Examples
    --------
    >>> s = Scenario.load('paper').with_simulation(duration=1.0)
    >>> st = remark5_study(s, points=3, pieces=PIECES[:2], options=MetricOptions(t0=0.5),
    ...                    fine_check=False)
    >>> [p.verdict.kind in VERDICTS for p in st.pieces], st.n_runs
    ([True, True], 7)
    """
    t_start = time.perf_counter()
    check_batchable(scenario)
    if isinstance(points, bool) or not isinstance(points, int) or points < 2:
        raise ScenarioError("points", "an integer >= 2", points)
    opts = MetricOptions(max_abs=scenario.simulation.max_abs) if options is None else options
    if not opts.t0 < scenario.simulation.duration:
        raise ScenarioError("t0", f"less than the duration {scenario.simulation.duration:g} s",
                            opts.t0)
    sweeps = []
    scenarios = [scenario]
    for piece in pieces:
        nominal = float(getattr(scenario.gains, piece.parameter))
        values = _sweep_values(nominal, piece.direction, points, decades)
        sweeps.append((piece, nominal, values))
        scenarios += [scenario.replace(gains=scenario.gains.replace(**{piece.parameter: float(v)}))
                      for v in values]
    rows = evaluate_in_batches(scenarios, workers=workers, options=opts, progress=progress,
                     desc="Remark 5 sweeps")
    base = rows[0]
    if base["diverged"]:
        raise ScenarioError("scenario", "a scenario whose own run converges", scenario.name,
                            detail=f"it diverges at t = {base['diverged_time']:g} s")
    limit = 2.0 * base["max_u"] if u_limit is None else float(u_limit)
    results = []
    k = 1
    for piece, nominal, values in sweeps:
        part = rows[k:k + len(values)]
        k += len(values)
        res = PieceResult(piece, nominal, values, part, Verdict("refuted", None, None, None),
                          limit)
        res.verdict = judge(values, res.error, diverged=res.diverged, saturated=res.saturated,
                            rel_tol=rel_tol, flat_tol=flat_tol)
        results.append(res)
    n_runs = len(scenarios)
    if fine_check:
        n_runs += _fine_checks(scenario, results, workers=workers, options=opts)
    study = Remark5Study(scenario.name, results, base, limit, opts.t0,
                         time.perf_counter() - t_start, n_runs)
    if out is not None:
        study.save(out)
    return study


def _fine_checks(scenario: Scenario, results: list, *, workers, options) -> int:
    """Re-run the first divergence after each stretch at dt/10; returns the number of runs."""
    todo = []
    for res in results:
        v = res.verdict
        if v.failure == "diverged" and v.limit is not None:
            todo.append((res, v.limit + 1))
    if not todo:
        return 0
    dt = scenario.simulation.dt
    fine = scenario.with_simulation(dt=dt / 10)
    scen = [fine.replace(gains=fine.gains.replace(**{res.piece.parameter: float(res.values[i])}))
            for res, i in todo]
    rows = BatchRunner.for_scenario(fine).evaluate(scen, workers=workers, options=options)
    for (res, i), r in zip(todo, rows):
        x = float(res.values[i])
        ratio = dt / x if res.piece.parameter.startswith("tau") else None
        res.fine_check = {"value": x, "dt": dt / 10, "diverged": bool(r["diverged"]),
                          "diverged_time": None if not r["diverged"] else r["diverged_time"],
                          "error": None if r["diverged"] else math.hypot(r["rms_S11"],
                                                                         r["rms_S12"]),
                          "dt_ratio": ratio}
    return len(todo)
