"""Remark 6 study: σ-modification, e-modification and projection over a long noisy run.

The paper's σ-modification (15), (22), (27) keeps the estimates â bounded in
theory; Remark 6 names e-modification and projection as alternatives.  The
paper shows 60 s only, too short to see parameter drift.  :func:`adaptation_study`
runs the scenario's reference again and again (with the paper's Gaussian
disturbance on) for ``duration`` seconds under each scheme and compares

* the tracking error S1 = (S11, S12, S̄13): rms and max |·| over the first
  and over the last ``window`` seconds, and per window the rms position
  error ‖(S11, S12)‖ (m) and the rms heading error |S̄13| (rad), kept apart
  because their units differ (``window_rms_S1``, ‖S1‖ over all three, mixes
  m and rad and is kept in the JSON only for older readers);
* the peak |u| over the run (said once when it is the same for every law: the spike at
  t = 0), after the first window, and per window;
* the estimates: final value, maximum, minimum, and the slope of a linear fit
  over the last ``slope_window`` seconds (the drift rate);
* whether the run diverged.

The seam
--------
The paper's schedule ends on a straight line at v_r = 0.5 m/s and starts from
rest, so repeating it as it is makes v_r jump by −0.5 m/s at every t = 60 k.
The closed loop does not survive that: the filters (16), (23) differentiate the
step and the run diverges at t = 60.001 s (u ≈ −8·10¹⁶ V).  With ``seam =
"ramp"`` (default) each cycle is therefore the reference followed by a
half-cosine return to the initial velocities (:meth:`Schedule.looped
<dsclab.design.schedule.Schedule.looped>`): for the paper 60 s as printed, a
15 s ramp 0.5 → 0 m/s and 15 s at rest, i.e. a 90 s cycle (the shortest
multiple of the schedule's 10 s and 15 s periods that fits the ramp).  With
the default 600 s the last 60 s window, [540, 600] s, is exactly the paper's
60 s of the seventh cycle, so "first 60 s" and "last 60 s" compare the same
manoeuvres, 540 s of adaptation apart.  ``seam = "jump"`` repeats the
schedule unchanged (the run is reported as diverged).

Default constants
-----------------
:data:`DEFAULT_NU` (e-modification, leakage −ν_j γ_j ‖e_j‖ â_j) is chosen so
that the leakage equals the paper's σ_j = 0.001 when the error has its typical
size: ν_j = σ_j / mean ‖e_j‖, with mean ‖e_j‖ over 60–600 s of the σ run of
the paper scenario (‖(S11, S12, S13)‖ ≈ 0.055, ‖S2‖ ≈ 1.24, ‖S3‖ ≈ 2.4, all in
the controller's units), rounded to one digit: ν = (0.02, 0.02, 0.0008,
0.0004).  Like-for-like leakage, which vanishes where the error does.

:data:`DEFAULT_AHAT_MAX` (projection onto [0, â_max,j]) is about what the σ
run's estimates hold at the end of the paper's 60 s, (10.6, 3.6, 0.033,
3.6·10⁻⁶), rounded down: â_max = (10, 3.5, 0.035, 3.5·10⁻⁶), the bound one
would set from the paper's own run.  Each is below the σ run's maximum over
600 s (12.3, 4.05, 0.125, 6.9·10⁻⁶), so the projection acts on every estimate
(on â1, â2 in the first transient, on â3, â4 from about 60 s on).  The
scenario default â_max = 100 would never act, nor would ν = 0.001 do much.

With the paper's γ3 = 10⁻⁵ and γ4 = 10⁻¹⁰ the σ leakage of â3, â4 has time
constants 1/(σγ) = 10⁸ s and 10¹³ s, and the e-modification's is as slow:
neither can stop the noise-driven growth of â3, â4 on any practical horizon
(their updates are non-negative quadratic forms); only projection bounds them.

Examples
--------
>>> from dsclab.design.scenario import Scenario
>>> s = study_scenario(Scenario.load('paper'), 'projection', duration=200.0)
>>> s.controller.adaptation, s.controller.ahat_max[3], s.simulation.duration
('projection', 3.5e-06, 200.0)
>>> s.reference.end, len(s.reference.segments)   # three 90 s cycles of 9 segments
(270.0, 27)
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
from ...design.params import check_number
from ...design.scenario import Scenario
from ...design.usertext import mpl_literal
from ...symbolic.adaptation import ADAPTATION_KINDS
from ..sim.errors import DivergenceError
from ..sim.metrics import constant_metrics
from ..sim.simulation import resolve_integrator, simulate
from ..sim.trace import Trace

__all__ = ["adaptation_study", "study_scenario", "AdaptationStudy", "SchemeResult",
           "DEFAULT_NU", "DEFAULT_AHAT_MAX", "DEFAULT_RAMP", "FILES"]

#: e-modification constants ν1..ν4: the paper's σ_j = 0.001 divided by the σ run's mean ‖e_j‖.
DEFAULT_NU = (0.02, 0.02, 0.0008, 0.0004)
#: Projection bounds â_max,1..4: about the σ run's estimates at 60 s, below its 600 s maxima.
DEFAULT_AHAT_MAX = (10.0, 3.5, 0.035, 3.5e-6)
#: Length of the half-cosine return to the initial velocities at the end of each cycle (s).
DEFAULT_RAMP = 15.0
#: Files written by :meth:`AdaptationStudy.save`.
FILES = ("adaptation.png", "adaptation.json", "adaptation.txt")

_SEAMS = ("ramp", "jump")
_S1_NAMES = ("S11", "S12", "Sbar13")
_PLOT_STEP = 0.1   # s between the stored points of the â curves
#: y labels of the â panels: a1 = 1/r, a2 = R/r, a3 = ‖W1‖², a4 = ‖W2‖² (W of (19), (20)).
_AHAT_YLABELS = ("â1 (1/m)", "â2 (1)", "â3, estimate of ‖W1‖² (SI)",
                 "â4, estimate of ‖W2‖² (SI)")
#: The per-window panels of :meth:`AdaptationStudy.figure`: one unit per axis.
_WINDOW_PANELS = (
    ("window_rms_position", "(e) rms position error per {w:g} s window",
     "rms ‖(S11, S12)‖ (m)"),
    ("window_rms_heading", "(f) rms heading error per {w:g} s window", "rms |S̄13| (rad)"),
    ("window_peak_u", "(g) peak |u| per {w:g} s window", "max |u1|, |u2| (V)"),
)


def _cycle(scenario: Scenario, seam: str, ramp: float):
    """(schedule of one cycle, its period, description)."""
    ref = scenario.reference
    if not ref.jumps(period=ref.end):
        return ref, ref.end, f"{ref.end:g} s schedule, continuous at the seam"
    if seam == "jump":
        return ref, ref.end, (f"{ref.end:g} s schedule repeated as is (v_r jumps by "
                              f"{ref.jumps(period=ref.end)[-1][1]:+g} m/s at the seam)")
    cyc = ref.looped(ramp=ramp)
    hold = cyc.end - ref.end - ramp
    return cyc, cyc.end, (f"{cyc.end:g} s cycle: the {ref.end:g} s schedule, a {ramp:g} s "
                          f"half-cosine return to the initial velocities"
                          + (f", {hold:g} s hold" if hold > 0 else ""))


def study_scenario(scenario: Scenario, scheme: str, *, duration: float = 600.0,
                   nu: Sequence[float] = DEFAULT_NU,
                   ahat_max: Sequence[float] = DEFAULT_AHAT_MAX, seam: str = "ramp",
                   ramp: float = DEFAULT_RAMP) -> Scenario:
    """The scenario one run of :func:`adaptation_study` simulates.

    ``scenario`` with its reference cycle (see the module docstring) repeated
    to cover ``duration``, the disturbance on, and adaptation ``scheme`` with
    constants ``nu`` and ``ahat_max``.

    Examples
    --------
    >>> s = study_scenario(Scenario.load('paper-noise-free'), 'e-mod', duration=100.0)
    >>> s.disturbance.kind, s.controller.nu, s.reference.end
    ('gaussian', (0.02, 0.02, 0.0008, 0.0004), 180.0)
    """
    if scheme not in ADAPTATION_KINDS:
        raise ScenarioError("schemes", f"one of {', '.join(map(repr, ADAPTATION_KINDS))}", scheme)
    if seam not in _SEAMS:
        raise ScenarioError("seam", f"one of {', '.join(map(repr, _SEAMS))}", seam)
    duration = check_number("duration", duration, positive=True)
    cyc, period, _ = _cycle(scenario, seam, ramp)
    n = max(1, math.ceil(duration / period - 1e-9))
    return (scenario.replace(reference=cyc.repeated(n, period=period))
            .with_noise(True)
            .with_simulation(duration=duration)
            .with_controller(adaptation=scheme, nu=tuple(nu), ahat_max=tuple(ahat_max)))


def _stats(x: np.ndarray) -> dict[str, float | None]:
    if x.size == 0:
        return {"rms": None, "max_abs": None}
    return {"rms": float(np.sqrt(np.mean(x**2))), "max_abs": float(np.max(np.abs(x)))}


def _slope(t: np.ndarray, y: np.ndarray) -> float | None:
    """Least-squares slope of y(t) (centred, so â4 ~ 1e-6 keeps its digits)."""
    if t.size < 2:
        return None
    tc = t - t.mean()
    return float(np.dot(tc, y - y.mean()) / np.dot(tc, tc))


def _late_peak(window_peak_u: Sequence[float | None]) -> float | None:
    """The largest per-window peak |u| after the first window (None if there is none).

    Examples
    --------
    >>> _late_peak([26.3, 8.3, None, 9.3]), _late_peak([26.3])
    (9.3, None)
    """
    later = [v for v in window_peak_u[1:] if v is not None]
    return max(later) if later else None


@dataclass
class SchemeResult:
    """Metrics of one adaptation scheme's run (see :func:`adaptation_study`).

    Attributes
    ----------
    first, last : dict
        ``{"S11" | "S12" | "Sbar13": {"rms", "max_abs"}}`` over the first and the
        last ``window`` seconds (``None`` where a diverged run has no samples).
    peak_u : float
        max |u1|, |u2| over the run (V).
    final_ahat, max_ahat, min_ahat, ahat_slope : tuple of 4 floats
        â at the end, its extremes over the run, and the slope (1/s) of a
        linear fit over the last ``slope_window`` seconds.
    window_start, window_rms_S1, window_peak_u : list
        Per window of ``window`` seconds: start (s), rms ‖(S11, S12, S̄13)‖
        (mixes m and rad) and max |u| (V).
    window_rms_position, window_rms_heading : list
        Per window: rms of ‖(S11, S12)‖ (m) and of S̄13 (rad).
    diverged : bool
        Whether the run stopped with a :class:`~dsclab.verify.sim.errors.DivergenceError`
        (its message in ``divergence``; the metrics cover the samples before).
    seconds : float
        Wall time of the run (build, compile on a cache miss, simulate).

    Examples
    --------
    >>> SchemeResult.from_trace('sigma', _demo_trace(), window=1.0, slope_window=2.0).last['S11']
    {'rms': 1.0, 'max_abs': 1.0}
    """

    scheme: str
    first: dict
    last: dict
    peak_u: float
    final_ahat: tuple
    max_ahat: tuple
    min_ahat: tuple
    ahat_slope: tuple
    window_start: list
    window_rms_S1: list
    window_peak_u: list
    diverged: bool = False
    divergence: str | None = None
    seconds: float = 0.0
    run_seconds: float | None = None
    window_rms_position: list = field(default_factory=list)
    window_rms_heading: list = field(default_factory=list)
    t_plot: np.ndarray = field(default=None, repr=False, compare=False)
    ahat_plot: np.ndarray = field(default=None, repr=False, compare=False)

    @classmethod
    def from_trace(cls, scheme: str, trace: Trace, *, window: float, slope_window: float,
                   duration: float | None = None, divergence: str | None = None,
                   seconds: float = 0.0) -> "SchemeResult":
        """The metrics of ``trace`` (possibly the partial trace of a diverged run)."""
        t, S1, u, ahat = trace.t, trace.S1, trace.u, trace.ahat
        duration = float(t[-1]) if duration is None else duration
        first = t < window
        last = t >= duration - window - 1e-9
        tail = t >= duration - slope_window - 1e-9
        starts = [k * window for k in range(int(math.floor(duration / window + 1e-9)))]
        w_rms, w_u, w_pos, w_head = [], [], [], []
        for a in starts:
            m = (t >= a - 1e-9) & (t < a + window - 1e-9)
            w_rms.append(float(np.sqrt(np.mean(np.sum(S1[:, m]**2, axis=0)))) if m.any() else None)
            w_pos.append(float(np.sqrt(np.mean(np.sum(S1[:2, m]**2, axis=0)))) if m.any()
                         else None)
            w_head.append(float(np.sqrt(np.mean(S1[2, m]**2))) if m.any() else None)
            w_u.append(float(np.max(np.abs(u[:, m]))) if m.any() else None)
        step = max(1, int(round(_PLOT_STEP / float(np.median(np.diff(t)))))) if t.size > 1 else 1
        return cls(
            scheme=scheme,
            first={n: _stats(S1[i, first]) for i, n in enumerate(_S1_NAMES)},
            last={n: _stats(S1[i, last]) for i, n in enumerate(_S1_NAMES)},
            peak_u=float(np.max(np.abs(u))),
            final_ahat=tuple(float(v) for v in ahat[:, -1]),
            max_ahat=tuple(float(v) for v in ahat.max(axis=1)),
            min_ahat=tuple(float(v) for v in ahat.min(axis=1)),
            ahat_slope=tuple(_slope(t[tail], ahat[j, tail]) for j in range(4)),
            window_start=starts, window_rms_S1=w_rms, window_peak_u=w_u,
            window_rms_position=w_pos, window_rms_heading=w_head,
            diverged=divergence is not None, divergence=divergence, seconds=seconds,
            run_seconds=trace.meta.get("run_seconds"),
            t_plot=t[::step].copy(), ahat_plot=ahat[:, ::step].copy())

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready values (without the stored â curves)."""
        keys = ("scheme", "first", "last", "peak_u", "final_ahat", "max_ahat", "min_ahat",
                "ahat_slope", "window_start", "window_rms_S1", "window_rms_position",
                "window_rms_heading", "window_peak_u", "diverged",
                "divergence", "seconds", "run_seconds")
        return {k: (list(v) if isinstance(v, tuple) else v)
                for k, v in ((k, getattr(self, k)) for k in keys)}


@dataclass
class AdaptationStudy:
    """The result of :func:`adaptation_study`: settings and one :class:`SchemeResult` per scheme.

    Examples
    --------
    >>> r = SchemeResult.from_trace('sigma', _demo_trace(), window=1.0, slope_window=2.0)
    >>> st = AdaptationStudy(scenario='demo', duration=2.0, cycle='2 s', period=2.0,
    ...                      window=1.0, slope_window=2.0, nu=DEFAULT_NU,
    ...                      ahat_max=DEFAULT_AHAT_MAX, results={'sigma': r})
    >>> print(st.report().splitlines()[4])
    S11 rms, first 1 s     [m]          1
    >>> st.to_dict()['results']['sigma']['final_ahat']
    [1.0, 2.0, 3.0, 4.0]
    """

    scenario: str
    duration: float
    cycle: str
    period: float
    window: float
    slope_window: float
    nu: tuple
    ahat_max: tuple
    results: dict[str, SchemeResult]
    disturbance: str = ""
    seconds: float = 0.0
    files: dict[str, Path] = field(default_factory=dict)

    def report(self) -> str:
        """A text table: one column per scheme."""
        names = list(self.results)
        w = 14
        head = (f"Remark 6 adaptation study: scenario {self.scenario!r}, {self.duration:g} s "
                f"({self.cycle}, repeated){'; ' + self.disturbance if self.disturbance else ''}")
        lines = [head,
                 "e-mod nu = " + ", ".join(f"{v:g}" for v in self.nu)
                 + "; projection ahat_max = " + ", ".join(f"{v:g}" for v in self.ahat_max), "",
                 f"{'':30s}" + "".join(f"{n:>{w}s}" for n in names)]

        def row(label, values, fmt="{:.4g}"):
            cells = ["—" if v is None else fmt.format(v) for v in values]
            lines.append(f"{label:30s}" + "".join(f"{c:>{w}s}" for c in cells))

        res = [self.results[n] for n in names]
        units = {"S11": "m", "S12": "m", "Sbar13": "rad"}
        for part, span in (("first", f"first {self.window:g} s"), ("last", f"last {self.window:g} s")):
            for s1 in _S1_NAMES:
                for stat, label in (("rms", "rms"), ("max_abs", "max")):
                    row(f"{s1} {label}, {span}".ljust(23) + f"[{units[s1]}]",
                        [getattr(r, part)[s1][stat] for r in res])
        same = constant_metrics([{"peak_u": r.peak_u} for r in res], ("peak_u",))
        if same:   # the spike at the start, the same for every law: say it once, no row
            spike = f"peak |u| over the run: {same['peak_u'].value:.4g} V for every scheme"
        else:
            row("peak |u| over the run   [V]", [r.peak_u for r in res])
        row(f"peak |u| after {self.window:g} s [V]",
            [_late_peak(r.window_peak_u) for r in res])
        for j in range(4):
            row(f"ahat{j + 1} final", [r.final_ahat[j] for r in res])
            row(f"ahat{j + 1} max", [r.max_ahat[j] for r in res])
            row(f"ahat{j + 1} slope, last {self.slope_window:g} s [1/s]",
                [r.ahat_slope[j] for r in res])
        row("diverged", [("yes" if r.diverged else "no") for r in res], fmt="{}")
        row("run time [s]", [r.seconds for r in res], fmt="{:.2f}")
        lines.append("")
        for key, what in (("window_rms_position", "rms position error ‖(S11, S12)‖ [m]"),
                          ("window_rms_heading", "rms heading error S̄13 [rad]")):
            lines.append(f"{what} per {self.window:g} s window:")
            for r in res:
                lines.append(f"  {r.scheme:11s}" + " ".join(
                    "—" if v is None else f"{v:.4f}" for v in getattr(r, key)))
        if same:
            lines.append(spike + " (the step into the initial error, before any law acts)")
        lines.append(f"peak |u| per {self.window:g} s window [V]:")
        for r in res:
            lines.append(f"  {r.scheme:11s}" + " ".join(
                "—" if v is None else f"{v:.2f}" for v in r.window_peak_u))
        for r in res:
            if r.diverged:
                lines.append(f"{r.scheme}: {r.divergence}")
        lines.append(f"total {self.seconds:.1f} s")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """Settings and per-scheme metrics as plain JSON-ready values."""
        return {"scenario": self.scenario, "duration": self.duration, "cycle": self.cycle,
                "period": self.period, "window": self.window, "slope_window": self.slope_window,
                "disturbance": self.disturbance, "nu": list(self.nu),
                "ahat_max": list(self.ahat_max), "seconds": self.seconds,
                "results": {k: r.to_dict() for k, r in self.results.items()}}

    def figure(self):
        """â1..â4 vs t per scheme; per window the rms position error (m), the rms heading
        error (rad) and the peak |u| (V), each on its own axis (a matplotlib Figure)."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        fig = Figure(figsize=(13, 11), layout="constrained")
        FigureCanvasAgg(fig)
        grid = fig.add_gridspec(3, 6)
        axes = [fig.add_subplot(grid[r, c:c + 3]) for r in (0, 1) for c in (0, 3)]
        axes += [fig.add_subplot(grid[2, c:c + 2]) for c in (0, 2, 4)]
        colors = {"sigma": "C0", "e-mod": "C1", "projection": "C2"}
        styles = {"sigma": "-", "e-mod": "--", "projection": "-."}
        for j in range(4):
            ax = axes[j]
            for name, r in self.results.items():
                ax.plot(r.t_plot, r.ahat_plot[j], color=colors.get(name), ls=styles.get(name, "-"),
                        lw=1.1, label=name)
            if "projection" in self.results:
                ax.axhline(self.ahat_max[j], color="0.4", ls=":", lw=0.9,
                           label=f"â_max = {self.ahat_max[j]:g}")
            ax.set_title(f"({'abcd'[j]}) estimate â{j + 1}", loc="left")
            ax.set_xlabel("time t (s)")
            ax.set_ylabel(_AHAT_YLABELS[j])
            ax.set_xlim(0.0, self.duration)
        for ax, (key, title, ylabel) in zip(axes[4:], _WINDOW_PANELS):
            for name, r in self.results.items():
                x = [a + self.window / 2 for a, v in zip(r.window_start, getattr(r, key))
                     if v is not None]
                y = [v for v in getattr(r, key) if v is not None]
                ax.plot(x, y, color=colors.get(name), ls=styles.get(name, "-"), marker="o",
                        ms=4, lw=1.1, label=name)
            ax.set_yscale("log")
            ax.set_title(title.format(w=self.window), loc="left")
            ax.set_xlabel("window centre t (s)")
            ax.set_ylabel(ylabel)
            ax.set_xlim(0.0, self.duration)
        for ax in axes:
            ax.grid(True, lw=0.4, alpha=0.6)
            ax.legend(fontsize="small")
        fig.suptitle(f"Remark 6: adaptation schemes over {self.duration:g} s, scenario "
                     f"{mpl_literal(repr(self.scenario))}\n{self.cycle}, repeated\n"
                     f"{self.disturbance}",
                     fontsize="medium")
        return fig

    def save(self, out: str | Path) -> dict[str, Path]:
        """Write :data:`FILES` (figure, JSON, text table) into ``out``; returns name → path."""
        from ..sim.trace import DPI
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        png, js, txt = (out / n for n in FILES)
        self.figure().savefig(png, dpi=DPI)
        js.write_text(json.dumps(self.to_dict(), indent=2) + "\n", encoding="utf-8")
        txt.write_text(self.report() + "\n", encoding="utf-8")
        self.files.update({p.name: p for p in (png, js, txt)})
        return {p.name: p for p in (png, js, txt)}


def adaptation_study(scenario: Scenario, *, duration: float = 600.0,
                     schemes: Sequence[str] = ("sigma", "e-mod", "projection"),
                     nu: Sequence[float] = DEFAULT_NU,
                     ahat_max: Sequence[float] = DEFAULT_AHAT_MAX, seam: str = "ramp",
                     ramp: float = DEFAULT_RAMP, window: float = 60.0,
                     slope_window: float = 300.0, progress: bool = False,
                     out: str | Path | None = None) -> AdaptationStudy:
    """Run ``scenario`` for ``duration`` s under each adaptation scheme and compare (Remark 6).

    Parameters
    ----------
    scenario
        The base scenario (its integrator, step, gains and disturbance seed
        are kept; the disturbance is switched on).
    duration
        Simulated time per scheme (s), at least ``window``.
    schemes
        Adaptation schemes to run, from ``"sigma"``, ``"e-mod"``, ``"projection"``.
    nu, ahat_max
        e-modification constants and projection bounds (module docstring).
    seam, ramp
        How the reference is repeated: ``"ramp"`` (a ``ramp``-second return to
        the initial velocities closes each cycle) or ``"jump"`` (as is).
    window, slope_window
        Length of the first / last / per-window statistics and of the linear
        fit of the estimates' drift (s).
    progress
        Progress bars on stderr.
    out
        When given, a directory to write ``adaptation.png``, ``adaptation.json``
        and ``adaptation.txt`` to.

    Returns
    -------
    AdaptationStudy

    Examples
    --------
    >>> st = adaptation_study(Scenario.load('paper'), duration=1.0, window=0.5,
    ...                       slope_window=0.5, schemes=('sigma',))
    >>> st.results['sigma'].diverged, len(st.results['sigma'].window_rms_S1)
    (False, 2)
    """
    duration = check_number("duration", duration, positive=True)
    window = check_number("window", window, positive=True)
    slope_window = check_number("slope_window", slope_window, positive=True)
    if window > duration:
        raise ScenarioError("window", f"at most the duration {duration:g} s", window)
    schemes = tuple(schemes)
    if not schemes or len(set(schemes)) != len(schemes):
        raise ScenarioError("schemes", "a non-empty list of distinct adaptation schemes", schemes)
    t0 = time.perf_counter()
    _, period, cycle = _cycle(scenario, seam, ramp)
    results: dict[str, SchemeResult] = {}
    dist = scenario.disturbance
    for scheme in schemes:
        scen = study_scenario(scenario, scheme, duration=duration, nu=nu, ahat_max=ahat_max,
                              seam=seam, ramp=ramp)
        t_run = time.perf_counter()
        try:
            trace, divergence = simulate(scen, progress=progress), None
        except DivergenceError as exc:
            trace, divergence = exc.partial, str(exc)
        results[scheme] = SchemeResult.from_trace(
            scheme, trace, window=window, slope_window=slope_window, duration=duration,
            divergence=divergence, seconds=time.perf_counter() - t_run)
        del trace
    opts = scenario.simulation
    study = AdaptationStudy(
        scenario=scenario.name, duration=duration, cycle=cycle, period=period, window=window,
        slope_window=slope_window, nu=tuple(float(v) for v in nu),
        ahat_max=tuple(float(v) for v in ahat_max), results=results,
        disturbance=(f"Gaussian τ_d, variance {dist.variance:g}, seed {dist.seed}; "
                     f"{resolve_integrator(scenario)} dt = {opts.dt:g} s"),
        seconds=time.perf_counter() - t0)
    if out is not None:
        study.save(out)
    return study


def _demo_trace() -> Trace:
    """A 3-sample trace for the examples: S1 = 1, u = 2, â = (1, 2, 3, 4)."""
    tr = Trace.empty(3)
    tr.t[:] = [0.0, 1.0, 2.0]
    tr.S1[:] = 1.0
    tr.u[:] = 2.0
    tr.ahat[:] = np.array([[1.0], [2.0], [3.0], [4.0]])
    return tr
