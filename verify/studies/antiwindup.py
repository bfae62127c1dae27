"""Voltage limits and the anti-windup of the adaptive laws: what they do to the tracking.

:func:`antiwindup` runs a scenario

unconstrained
    without any actuator limit (the paper's assumption in Theorem 1);
clamped
    for each voltage limit V of ``u_max``: ``[actuator] u_max = [V, V]``, the
    adaptation laws (15), (22), (27) integrating while the voltage is clamped;
clamped + freeze
    the same with ``freeze_adaptation = true``: â̇ = 0 while either commanded
    voltage of (26) is beyond its limit (``limits_freeze`` of
    :mod:`dsclab.symbolic.saturation`).

The scenario's own current limit (``actuator.i_max``), if any, is kept in the
limited variants.  For each run: the rms of S11, S12, S̄13 and the rms position
error √(rms S11² + rms S12²) over t ≥ ``after`` (default 20 s, after the
transient; the metrics of :mod:`dsclab.verify.sim.metrics`), the saturated
fraction and total time at the limit
(:func:`~dsclab.verify.sim.limits.limit_activity`: either wheel at its voltage
limit), the peak |â_i| over the run, the peak |u|, and the divergence (time and
signal) if the run diverges or its integrator fails.  The runs are made with
the scenario's own integrator settings.

Examples
--------
>>> from dsclab.design.scenario import Scenario
>>> s = Scenario.load('paper-noise-free').with_simulation(duration=1.0)
>>> r = antiwindup(s, u_max=(12.0,), after=0.5)
>>> [v.name for v in r.variants]
['unconstrained', 'u_max 12 V', 'u_max 12 V + freeze']
>>> r.variants[1].max_u, r.variants[1].sat_fraction > 0
(12.0, True)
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
from ...design.limits import THEOREM_NOTE, ActuatorLimits
from ...design.outdir import prepare_output_dir
from ...design.scenario import Scenario
from ...design.usertext import mpl_literal
from ..sim.budget import check_runs, check_window
from ..sim.errors import DivergenceError, IntegratorError
from ..sim.limits import limit_activity
from ..sim.metrics import MetricOptions, position_error, position_error_series, trace_metrics
from ..sim.simulation import simulate
from ..sim.trace import Trace

__all__ = ["Variant", "AntiWindup", "antiwindup", "FILES", "DEFAULT_U_MAX"]

#: Files :meth:`AntiWindup.save` writes.
FILES = ("antiwindup.json", "antiwindup.txt", "antiwindup.png")
#: Voltage limits (V) of ``dsclab antiwindup``: 12 V and 24 V motor classes.
DEFAULT_U_MAX = (12.0, 24.0)


@dataclass(frozen=True)
class Variant:
    """One run of the study (see the module docstring for the quantities).

    Attributes
    ----------
    name : str
    u_max : float or None
        The voltage limit of both wheels (V); None unconstrained.
    freeze : bool
        Whether the adaptation froze while clamped.
    rms : dict
        ``S11``, ``S12`` (m), ``Sbar13`` (rad), ``position`` (m) over t ≥ after;
        None each when the run did not finish.
    sat_fraction, time_at_limit : float or None
        Share of the samples and total time (s) with either wheel at its
        voltage limit (None unconstrained).
    intervals : int or None
        Separate intervals at the limit.
    peak_ahat : list of float
        max |â_i| over the run (up to the divergence, if any).
    max_u : float
        max |u_i| over the run (V).
    max_ia : float
        max |i_a,i| over the run (A).
    diverged : dict or None
        ``{"time", "signal", "value"}`` when the run diverged or its integrator
        failed (``signal`` is then the solver's message).
    """

    name: str
    u_max: float | None
    freeze: bool
    rms: dict
    sat_fraction: float | None
    time_at_limit: float | None
    intervals: int | None
    peak_ahat: list
    max_u: float
    max_ia: float = float("nan")
    diverged: dict | None = None
    series: dict = field(default_factory=dict, repr=False, compare=False)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "u_max": self.u_max, "freeze_adaptation": self.freeze,
                "rms": self.rms, "sat_fraction": self.sat_fraction,
                "time_at_limit": self.time_at_limit, "intervals": self.intervals,
                "peak_ahat": self.peak_ahat, "max_u": self.max_u, "max_ia": self.max_ia,
                "diverged": self.diverged}


def _fmt(v, spec=".4g") -> str:
    """``format(v, spec)``, or "-" (right-aligned to the spec's width) for a missing value."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        width = "".join(c for c in spec.split(".")[0] if c.isdigit())
        return "-".rjust(int(width)) if width else "-"
    return format(v, spec)


@dataclass
class AntiWindup:
    """The result of :func:`antiwindup`: the variants, in run order.

    Attributes
    ----------
    scenario : Scenario
        The scenario as given (its limits, if any, are replaced per variant).
    after : float
        Start of the rms window (s).
    variants : tuple of Variant
    seconds : float
        Wall time of the study.
    files : dict
        What :meth:`save` wrote.
    """

    scenario: Scenario
    after: float
    variants: tuple
    seconds: float = 0.0
    files: dict = field(default_factory=dict)

    def variant(self, u_max: float | None, freeze: bool = False) -> Variant:
        """The variant with this limit (None: unconstrained) and freeze switch."""
        for v in self.variants:
            if v.u_max == u_max and v.freeze == freeze:
                return v
        raise KeyError((u_max, freeze))

    def table(self) -> str:
        """One row per variant (the columns of ``antiwindup.json``)."""
        head = (f"{'variant':24s} {'rms pos (m)':>12s} {'rms S11':>10s} {'rms S12':>10s} "
                f"{'rms S13b':>10s} {'sat frac':>9s} {'t at lim':>9s} {'max|u|':>7s} "
                f"{'peak|ahat_i| (1..4)':>36s}  diverged")
        rows = [head, "-" * len(head)]
        for v in self.variants:
            div = ("-" if v.diverged is None else
                   f"t = {v.diverged['time']:.4g} s, {v.diverged['signal']}")
            ahat = " ".join(_fmt(a, ".3g") for a in v.peak_ahat)
            rows.append(f"{v.name:24s} {_fmt(v.rms['position'], '12.5g')} "
                        f"{_fmt(v.rms['S11'], '10.4g')} {_fmt(v.rms['S12'], '10.4g')} "
                        f"{_fmt(v.rms['Sbar13'], '10.4g')} {_fmt(v.sat_fraction, '9.3g')} "
                        f"{_fmt(v.time_at_limit, '9.4g')} {_fmt(v.max_u, '7.3g')} "
                        f"{ahat:>36s}  {div}")
        return "\n".join(rows)

    def notes(self) -> list[str]:
        """One closing sentence per voltage limit: the tracking error with and without anti-windup."""
        out = []
        free = self.variant(None).rms["position"]
        for u in sorted({v.u_max for v in self.variants if v.u_max is not None}):
            plain, frozen = self.variant(u, False), self.variant(u, True)
            a, b = plain.rms["position"], frozen.rms["position"]
            if a is None or b is None:
                which = " and ".join(v.name for v in (plain, frozen) if v.rms["position"] is None)
                out.append(f"u_max {u:g} V: {which} did not finish (see 'diverged').")
                continue
            if a == b:
                verdict = "anti-windup changes nothing"
            else:
                verdict = (f"anti-windup {'lowers' if b < a else 'raises'} it by "
                           f"{abs(b - a):.3g} m ({abs(b - a) / a:.2g} relative)")
            base = "" if free is None else f" (unconstrained {free:.5g} m)"
            out.append(f"u_max {u:g} V: at the limit {plain.time_at_limit:.4g} s "
                       f"({plain.sat_fraction:.3g} of the samples); rms position error after "
                       f"{self.after:g} s {a:.5g} m without anti-windup, {b:.5g} m with it"
                       f"{base}: {verdict}.")
        return out

    def report(self) -> str:
        """The text of ``antiwindup.txt``: settings, the table, the closing notes."""
        s = self.scenario
        lines = [f"Anti-windup, scenario {s.name!r}: duration {s.simulation.duration:g} s, dt "
                 f"{s.simulation.dt:g} s; rms over t >= {self.after:g} s (after the "
                 f"transient); {self.seconds:.1f} s",
                 f"  {THEOREM_NOTE}.",
                 "  'sat frac' / 't at lim': either wheel's applied voltage at its limit "
                 "(|u_i| >= u_max (1 - 1e-9)); freeze: dahat/dt = 0 while clamped.",
                 self.table(), *[f"  {n}" for n in self.notes()]]
        lines += [f"  wrote {p}" for p in self.files.values()]
        return "\n".join(lines)

    def figure(self):
        """Position error (log) over the run, u1 and u2 over the start (limits dashed), and
        over the run the estimate â_i whose peak differs most (relatively) between the variants."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        fig = Figure(figsize=(8.5, 9.0), layout="constrained")
        FigureCanvasAgg(fig)
        ax_e, ax_u1, ax_u2, ax_a = fig.subplots(4, 1)
        ends = [iv[1] for v in self.variants for iv in v.series.get("intervals", [])]
        window = max([0.25, *[3.0 * e for e in ends]])
        window = min(window, self.scenario.simulation.duration)
        styles = ["-", "--", ":", "-.", (0, (5, 1)), (0, (1, 1))]
        peaks = np.array([v.peak_ahat for v in self.variants if len(v.peak_ahat) == 4])
        spread = ((peaks.max(axis=0) - peaks.min(axis=0)) / np.maximum(peaks.max(axis=0), 1e-300)
                  if peaks.size else np.zeros(4))
        which = int(np.argmax(spread))
        for k, v in enumerate(self.variants):
            if not v.series:
                continue
            t, ls = v.series["t"], styles[k % len(styles)]
            color = f"C{k}"
            ax_e.semilogy(t, np.maximum(v.series["e"], 1e-12), ls=ls, color=color, lw=0.9,
                          label=v.name)
            early = t <= window
            for i, ax in enumerate((ax_u1, ax_u2)):
                ax.plot(t[early], v.series["u"][i][early], ls=ls, color=color, lw=0.9,
                        label=v.name)
            ax_a.plot(t, v.series["ahat"][which], ls=ls, color=color, lw=0.9, label=v.name)
        for u in sorted({v.u_max for v in self.variants if v.u_max is not None}):
            for ax in (ax_u1, ax_u2):
                for sign in (1, -1):
                    ax.axhline(sign * u, color="k", ls="--", lw=0.8)
        ax_e.axvline(self.after, color="0.5", lw=0.8, ls=":")
        ax_e.set_ylabel("position error |(S11, S12)| (m)")
        ax_u1.set_ylabel("u1 (V)")
        ax_u2.set_ylabel("u2 (V)")
        ax_u2.set_xlabel(f"t (s), first {window:g} s; limits dashed")
        ax_a.set_ylabel(f"ahat{which + 1} (peak spread {spread[which]:.2g})")
        ax_a.set_xlabel("t (s)")
        for ax in (ax_e, ax_u1, ax_u2, ax_a):
            ax.grid(True, lw=0.4, alpha=0.6)
        ax_e.legend(fontsize="small", ncol=2)
        ax_e.set_title(f"Anti-windup, {mpl_literal(self.scenario.name)}: rms window "
                       f"t >= {self.after:g} s (dotted)", fontsize="medium")
        return fig

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (``antiwindup.json``)."""
        return {"scenario": self.scenario.name, "after": self.after,
                "duration": self.scenario.simulation.duration, "dt": self.scenario.simulation.dt,
                "seconds": self.seconds, "variants": [v.to_dict() for v in self.variants],
                "notes": self.notes()}

    def save(self, out: str | Path) -> dict[str, Path]:
        """Write :data:`FILES` to ``out``."""
        out = prepare_output_dir(out)
        files = {name: out / name for name in FILES}
        files["antiwindup.json"].write_text(json.dumps(self.to_dict(), indent=2) + "\n",
                                            encoding="utf-8")
        self.figure().savefig(files["antiwindup.png"], dpi=130)
        self.files.update(files)
        files["antiwindup.txt"].write_text(self.report() + "\n", encoding="utf-8")
        return files


def _series(trace, stride: int) -> dict:
    e = position_error_series(trace)
    return {"t": trace.t[::stride], "e": e[::stride], "u": trace.u[:, ::stride],
            "ahat": trace.ahat[:, ::stride]}


def _run(name: str, scenario: Scenario, u_max, freeze: bool, after: float) -> Variant:
    failure = None
    try:
        tr = simulate(scenario)
    except (DivergenceError, IntegratorError) as exc:
        tr = exc.partial if exc.partial is not None else Trace.empty(0)
        if isinstance(exc, DivergenceError):
            failure = {"time": exc.time, "signal": exc.signal, "value": exc.value}
        else:
            failure = {"time": exc.time, "signal": f"integrator failed: {exc.solver_message}",
                       "value": None}
    rms = {"S11": None, "S12": None, "Sbar13": None, "position": None}
    if failure is None:
        m = trace_metrics(tr, MetricOptions(t0=after, max_abs=scenario.simulation.max_abs))
        rms = {"S11": m["rms_S11"], "S12": m["rms_S12"], "Sbar13": m["rms_Sbar13"],
               "position": position_error(m)}
    act = limit_activity(tr, scenario) if u_max is not None and tr.n else None
    sat = None if act is None else act["any_voltage"]
    intervals = [] if act is None else [iv for k in ("u1", "u2")
                                        for iv in act[k]["first_intervals"]]
    stride = max(1, tr.n // 20000)
    series = _series(tr, stride) if tr.n else {}
    if series:
        series["intervals"] = intervals
    return Variant(name, u_max, freeze, rms,
                   None if sat is None else sat["fraction"],
                   None if sat is None else sat["time"],
                   None if act is None else max(act["u1"]["intervals"], act["u2"]["intervals"]),
                   [float(v) for v in np.max(np.abs(tr.ahat), axis=1)] if tr.n else [],
                   float(np.max(np.abs(tr.u))) if tr.n else float("nan"),
                   float(np.max(np.abs(tr.x3))) if tr.n else float("nan"), failure, series)


def _limits(value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
            math.isfinite(value) and value > 0):
        raise ScenarioError("--u-max", "positive voltages (V)", value)
    return float(value)


def antiwindup(scenario: Scenario, *, u_max: Sequence[float] = DEFAULT_U_MAX,
               after: float = 20.0, progress: bool = False,
               out: str | Path | None = None) -> AntiWindup:
    """Run ``scenario`` unconstrained and, per limit in ``u_max``, clamped with and without freeze.

    Parameters
    ----------
    scenario
        Any scenario; its ``[actuator]`` table is replaced per variant (its
        ``i_max`` kept in the limited ones).
    u_max
        Voltage limits (V), each applied to both wheels.
    after
        Start of the rms window (s), at least one step before the end.
    progress
        A progress bar over the runs on stderr.
    out
        Claimed before the runs and written after them (:meth:`AntiWindup.save`).

    Raises
    ------
    ScenarioError
        A non-positive limit (field ``--u-max``), an empty rms window
        (``--after``), a study above the run budget.
    """
    t_start = time.perf_counter()
    limits = sorted({_limits(v) for v in u_max})
    if not limits:
        raise ScenarioError("--u-max", "at least one voltage (V)", list(u_max))
    after = check_window(scenario.simulation.duration, float(after), scenario.simulation.dt,
                         field="--after")
    check_runs(1 + 2 * len(limits), field="--u-max")
    if out is not None:
        prepare_output_dir(out)
    i_max = scenario.actuator.i_max
    plan = [("unconstrained", scenario.replace(actuator=ActuatorLimits()), None, False)]
    for v in limits:
        for freeze in (False, True):
            lim = ActuatorLimits(u_max=(v, v), i_max=i_max, freeze_adaptation=freeze)
            name = f"u_max {v:g} V" + (" + freeze" if freeze else "")
            plan.append((name, scenario.replace(actuator=lim), v, freeze))
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(plan), unit="run", desc=f"antiwindup {scenario.name}", leave=False)
    variants = []
    try:
        for name, s, v, freeze in plan:
            variants.append(_run(name, s, v, freeze, after))
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    result = AntiWindup(scenario, after, tuple(variants), time.perf_counter() - t_start)
    if out is not None:
        result.save(out)
    return result
