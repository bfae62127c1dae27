"""Remark 5, checked against simulation: one-at-a-time gain sweeps, refined and replicated.

Remark 5 of the paper: the tracking error bound "can be made small" by
increasing k_i (i = 1..5) and γ_j (j = 1..4) and decreasing τ2, τ3 and σ_j.
``dsclab check remark5`` examines the claim on the bound ε/ζ of (39); this
module tests each of its 15 pieces (:data:`PIECES`) on the closed loop itself,
by the rms position error e = √(rms S11² + rms S12²) over t ≥ T0 (20 s).

Three stages, all through the batched runner:

1. *coarse*: each gain alone, from the scenario's value, over a wide log range
   (:data:`DEFAULT_POINTS` values, multipliers 10^-2 .. 10^3.5 of the scenario's
   value for the gains to be increased, 10^-3.5 .. 10^2 for those to be
   decreased, in half decades, so the scenario's value is one of them; with
   other ``points`` the nearest point is moved onto it), with the scenario's
   disturbance seed; the scenario's own value is one run shared by every sweep;
2. *refine* (:mod:`dsclab.verify.studies.refine`), on the scenario's seed:
   around every interior local minimum of the curve (both neighbours converge,
   one is more than ``rel_tol`` above it; not for a curve flatter than
   ``flat_tol``) parabolic steps in log space with a bisection safeguard, and
   between every neighbouring pair that works / fails a bisection, each until
   the located value is within ``x_tol`` (5 %) of the next sampled value on
   either side.  Up to 6 passes
   (:data:`~dsclab.verify.studies.remark5_run.PASSES`): a minimum that shows up
   while a transition is bisected is refined in the next pass;
3. *replicate*: the values the report states (the scenario's, the smallest
   error, the limit) are re-run with the other disturbance seeds (``seeds`` = 3
   by default: the scenario's own ``disturbance.seed`` and ``seeds - 1`` more
   drawn from ``numpy.random.default_rng(seed)``; one seed when the scenario
   has no disturbance); their error is the mean over the seeds, ± the standard
   deviation.  A value *fails* when any of its seeds fails: a failing replicate
   starts another pass (refine, judge, replicate).

The seeds shift the error almost uniformly (sd about 5e-5 m on the paper
scenario against differences of 1e-3 m between sampled values), so one seed
locates the values and the others measure the spread of what is reported.

The verdict (:func:`judge`) is read off the merged coarse + refined values on the
scenario's seed (:attr:`PieceResult.sweep_error`), so
"smallest at", "holds up to" and "levels off from" name sampled values whose
sampled neighbours are within ``x_tol`` (the report gives the bracket).
:meth:`Remark5Study.contradictions` checks every verdict against the same data.

A run *fails* when it diverges or when its peak voltage max |u| exceeds
:attr:`Remark5Study.u_limit`: by default twice the scenario's own peak.  For
the paper that is 2 × 26.3 V = 52.6 V; the 26.3 V peak is the first sample
(t = 0, the step into the initial error), which the paper's Fig. 3(a) does not
show.  The rollout does not limit u, so "saturated" means "would saturate an
amplifier sized at twice what the paper's own design needs".

A divergence right after the stretch is re-run at dt/10: if that run does not
diverge, the divergence is the fixed-step RK4's (it needs dt < 2.79 τ for the
filters (16), (23)), not the closed loop's, and the report says so.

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
from ...design.params import paper_name
from ...design.scenario import MAX_SEED, Scenario
from ..sim.batch import BatchRunner
from ..sim.metrics import MetricOptions, position_error
from .refine import DEFAULT_REL_TOL
from .remark5_piece import PieceResult
from .sensitivity import check_batchable

__all__ = ["Piece", "PIECES", "Verdict", "judge", "PieceResult", "Remark5Study",
           "remark5_study", "study_seeds", "DEFAULT_POINTS", "DEFAULT_SEEDS", "FILES",
           "VERDICTS"]

#: Values per coarse sweep.
DEFAULT_POINTS = 12
#: Disturbance seeds per value (the scenario's own and two more).
DEFAULT_SEEDS = 3
#: Decades of the sweeps: multipliers of the scenario's value, for "increase" pieces
#: (mirrored, -3.5 .. 2, for "decrease" pieces).
DEFAULT_DECADES = (-2.0, 3.5)
#: Kinds of verdict (:attr:`Verdict.kind`).
VERDICTS = ("holds", "holds up to", "no effect", "refuted")
#: Files written by :meth:`Remark5Study.save`.
FILES = ("remark5.txt", "remark5.json", "remark5.png")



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
        return paper_name(self.parameter)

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
        Last index of the stretch where the error does not grow; when the
        stretch ends because the error grows, the stretch's smallest error
        (None when no run is valid).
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
            # an "error grows" after no effect is below flat_tol: not a limit worth naming
            return "no effect" + (f" up to {at(self.limit)}{tail}"
                                  if self.failure in ("diverged", "saturated") else "")
        return "refuted: the error grows" + (f" from {at(self.best)} on" if self.best else "")


def judge(x: Sequence[float], error: Sequence[float], *, diverged: Sequence[bool],
          saturated: Sequence[bool], rel_tol: float = 0.01, flat_tol: float = 0.02) -> Verdict:
    """Judge one sweep against "the error decreases along ``x``".

    The study calls it on the merged coarse + refined values with the
    scenario seed's errors, a value failing when any seed fails.  Along ``x`` the
    *stretch* runs from the start while the error stays within ``rel_tol`` of
    its running minimum and no run fails after the first valid one; the
    verdict, with ``drop`` the relative decrease over the stretch and
    ``spread`` that over all valid runs:

    ``holds``
        the stretch reaches the end and the error drops (by more than ``flat_tol``);
    ``holds up to X, then fails (diverged | saturated | error grows)``
        it drops, then the next value fails; X is the stretch's last value,
        or its smallest error when the failure is "error grows";
    ``no effect``
        ``spread`` (or ``drop``, when no growth follows) is below ``flat_tol``;
    ``refuted``
        the error grows from the start.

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
    >>> judge(x, [5, 4, 2, 2.01, 3, 4], diverged=no, saturated=no).limit   # the minimum
    2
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
    if failure == "error grows":       # up to the smallest error: beyond it the error grows
        m = first + int(np.argmin(e[first:m + 1]))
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
class Remark5Study:
    """All sweeps of :func:`remark5_study` and their verdicts.

    ``runs`` counts the runs per stage (``coarse``, ``replicate``, ``refine``,
    ``fine_check``); ``n_runs`` is their sum.
    """

    scenario: str
    pieces: list
    nominal: dict
    u_limit: float
    t0: float
    seconds: float
    n_runs: int
    files: dict = field(default_factory=dict)
    seeds: tuple = (0,)
    x_tol: float | None = DEFAULT_REL_TOL
    runs: dict = field(default_factory=dict)
    rel_tol: float = 0.01
    flat_tol: float = 0.02

    def counts(self) -> dict[str, int]:
        """Verdict kind → number of pieces."""
        out = {k: 0 for k in VERDICTS}
        for p in self.pieces:
            out[p.verdict.kind] += 1
        return out

    def contradictions(self) -> list[str]:
        """Every verdict statement that the study's own data contradict, as ``'k1: ...'``."""
        return [f"{p.piece.parameter}: {c}" for p in self.pieces
                for c in p.contradictions(rel_tol=self.rel_tol, flat_tol=self.flat_tol)]

    def report(self) -> str:
        """One line per piece (claim, verdict, evidence) and a summary line."""
        e0 = math.hypot(self.nominal["rms_S11"], self.nominal["rms_S12"])
        c = self.counts()
        stages = ", ".join(f"{n} {k}" for k, n in self.runs.items() if n)
        refined = (f"refined to within {100 * self.x_tol:g} % in x" if self.x_tol is not None
                   else "not refined")
        lines = [f"# Remark 5 checked by simulation: scenario {self.scenario!r}, one gain at a "
                 f"time, rms position error after {self.t0:g} s (scenario, seed {self.seeds[0]}: "
                 f"{e0:.4g} m); a run "
                 f"fails when it diverges or max |u| > {self.u_limit:.3g} V ("
                 + ("2x" if math.isclose(self.u_limit, 2 * self.nominal["max_u"]) else
                    "given; it is") + f" the scenario's {self.nominal['max_u']:.3g} V); "
                 + (f"swept on seed {self.seeds[0]}, the stated values (the scenario's, "
                    f"the smallest, the limit) replicated: their errors are means ± sd over "
                    f"{len(self.seeds)} disturbance seeds ({', '.join(map(str, self.seeds))}), "
                    if len(self.seeds) > 1 else f"one disturbance seed ({self.seeds[0]}), ")
                 + f"{refined}; {self.n_runs} runs ({stages}) in {self.seconds:.1f} s",
                 "  " + ", ".join(f"{n} {k}" for k, n in c.items())]
        for p in self.pieces:
            lines.append(f"  {p.piece.label + ' ' + p.piece.arrow:<5} ({p.piece.claim}): "
                         + p.text())
        bad = self.contradictions()
        lines.append(f"  verdicts contradicted by their own data: {len(bad)}"
                     + "".join(f"\n    {b}" for b in bad))
        lines += [f"  wrote {f}" for f in self.files.values()]
        return "\n".join(lines)

    def table(self) -> str:
        """Every value: stage, seeds, error (mean, sd), rms S̄13, max |u|, status, per piece."""
        lines = []
        for p in self.pieces:
            lines.append(f"{p.piece.parameter} ({p.piece.direction}, scenario {p.nominal:.4g}): "
                         f"{p.verdict.kind}")
            lines.append(f"  {'value':>11} {'stage':>7} {'seeds':>5} {'e_pos (m)':>10} "
                         f"{'sd (m)':>8} {'Sbar13':>9} {'max|u| V':>9}  status")
            for x, c, run, e, sd, d, s in zip(p.values, p.coarse, p.runs, p.error, p.sd,
                                               p.diverged, p.saturated):
                r0 = run[p.seeds[0]]
                t = [r["diverged_time"] for r in run.values() if r["diverged"]]
                status = (f"diverged at {min(t):g} s" if d else "saturated" if s else "")
                u = max(r["max_u"] for r in run.values())
                lines.append(f"  {x:>11.4g} {'coarse' if c else 'refined':>7} {len(run):>5} "
                             f"{e:>10.4g} {sd:>8.2g} {r0['rms_Sbar13']:>9.4g} {u:>9.4g}  "
                             f"{status}".rstrip())
        return "\n".join(lines)

    def figure(self):
        """The error against each swept gain, refined points and located values marked."""
        from .remark5_figure import remark5_figure
        return remark5_figure(self)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: settings, the scenario's metrics, every value and run with the verdicts."""
        return {"scenario": self.scenario, "u_limit": self.u_limit, "t0": self.t0,
                "seconds": self.seconds, "n_runs": self.n_runs, "runs": self.runs,
                "seeds": list(self.seeds), "x_tol": self.x_tol, "rel_tol": self.rel_tol,
                "flat_tol": self.flat_tol, "counts": self.counts(),
                "contradictions": self.contradictions(),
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


def study_seeds(scenario: Scenario, n: int = DEFAULT_SEEDS) -> tuple[int, ...]:
    """The disturbance seeds: the scenario's own, then ``n - 1`` drawn from it (one if noise-free).

    Examples
    --------
    >>> s = Scenario.load('paper')
    >>> seeds = study_seeds(s)
    >>> seeds[0] == s.disturbance.seed, len(set(seeds)), seeds == study_seeds(s)
    (True, 3, True)
    >>> study_seeds(s.with_noise(False))
    (0,)
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ScenarioError("seeds", "an integer >= 1", n)
    d = scenario.disturbance
    s0 = int(d.seed)
    if d.kind == "none" or d.variance == 0.0:
        return (s0,)
    rng = np.random.default_rng(s0)
    out = [s0]
    while len(out) < n:
        s = int(rng.integers(0, MAX_SEED))
        if s not in out:
            out.append(s)
    return tuple(out)


def remark5_study(scenario: Scenario, *, out: str | Path | None = None,
                  workers: int | None = None, progress: bool = False,
                  points: int = DEFAULT_POINTS, decades: tuple[float, float] = DEFAULT_DECADES,
                  u_limit: float | None = None, pieces: Sequence[Piece] = PIECES,
                  options: MetricOptions | None = None, fine_check: bool = True,
                  rel_tol: float = 0.01, flat_tol: float = 0.02, seeds: int = DEFAULT_SEEDS,
                  refine: bool = True, x_tol: float = DEFAULT_REL_TOL) -> Remark5Study:
    """Sweep each gain of :data:`PIECES` alone, refine, replicate, and judge Remark 5 piece by piece.

    Parameters
    ----------
    scenario
        The base run (the paper scenario, with its disturbance, in ``dsclab paper``).
    out
        If given, write :data:`FILES` there.
    points, decades
        Values per coarse sweep and the decades of the multipliers (see the module docstring).
    u_limit
        Voltage above which a run counts as saturated; default 2× the scenario's max |u|.
    fine_check
        Re-run the first divergence after each stretch at dt/10.
    rel_tol, flat_tol
        Of :func:`judge`.
    seeds
        Disturbance seeds per value (:func:`study_seeds`).
    refine, x_tol
        Refine minima and transitions until located within ``x_tol`` (relative, in x).

    Examples
    --------
    >>> s = Scenario.load('paper').with_simulation(duration=1.0)
    >>> st = remark5_study(s, points=3, pieces=PIECES[:2], options=MetricOptions(t0=0.5),
    ...                    fine_check=False, seeds=1, refine=False)
    >>> [p.verdict.kind in VERDICTS for p in st.pieces], st.n_runs   # 1 + 2 x 2: k = 3 is the base
    ([True, True], 5)
    """
    from .remark5_run import run_study
    t_start = time.perf_counter()
    check_batchable(scenario)
    if isinstance(points, bool) or not isinstance(points, int) or points < 2:
        raise ScenarioError("points", "an integer >= 2", points)
    if not (isinstance(x_tol, (int, float)) and 0.0 < x_tol < 1.0):
        raise ScenarioError("x_tol", "a number in (0, 1)", x_tol)
    opts = MetricOptions(max_abs=scenario.simulation.max_abs) if options is None else options
    if not opts.t0 < scenario.simulation.duration:
        raise ScenarioError("t0", f"less than the duration {scenario.simulation.duration:g} s",
                            opts.t0)
    seed_list = study_seeds(scenario, seeds)
    sweeps = []
    for piece in pieces:
        nominal = float(getattr(scenario.gains, piece.parameter))
        sweeps.append((piece, nominal, _sweep_values(nominal, piece.direction, points, decades)))
    study = run_study(scenario, sweeps, seeds=seed_list, workers=workers, options=opts,
                      progress=progress, u_limit=u_limit, refine=refine, x_tol=x_tol,
                      rel_tol=rel_tol, flat_tol=flat_tol)
    if fine_check:
        study.runs["fine_check"] = _fine_checks(scenario, study.pieces, workers=workers,
                                                options=opts)
    study.n_runs = sum(study.runs.values())
    study.seconds = time.perf_counter() - t_start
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
                          "error": None if r["diverged"] else position_error(r), "dt_ratio": ratio}
    return len(todo)
