"""The slowest controller rate that keeps the tracking error near the continuous-time controller's.

:func:`sample_rate` runs a scenario twice over:

reference
    the continuous-time controller: the scenario with ``controller.sample_time``
    removed and ``simulation.discretization = "continuous"`` (the scenario as
    it is when it has neither), by :func:`~dsclab.verify.sim.simulation.simulate`;
candidates
    the sampled-data controller (:mod:`dsclab.verify.sim.sampled`: the step
    ``dsclab codegen`` emits, with the scenario's sensors and delay, if any) at
    sample times T_s = m·dt on a geometric grid m = 1, 2, 4, ... up to
    ``max_sample_time``, then refined by bisection on the whole multiples of
    dt between the last grid point below which every candidate passes and the
    first failing one, until they are one dt apart.

A candidate passes when it does not diverge and its rms position error
√(rms S11² + rms S12²) over t ≥ ``after`` (S1 the true tracking error at every
dt) is at most ``factor`` times the reference's.  The *limit* is the slowest
evaluated T_s below which every evaluated candidate passes; it is *resolved*
when the next multiple of dt was evaluated and failed.  When a slower
candidate passes again above a failing one, passing is not monotone in T_s: the
result says so and still reports the limit as defined (not the slowest
passing T_s).

Examples
--------
>>> from dsclab.design.scenario import Scenario
>>> s = Scenario.load('paper-noise-free').with_simulation(duration=4.0)
>>> r = sample_rate(s, factor=1.5, after=2.0, max_sample_time=0.004)
>>> [c.multiple for c in r.candidates], r.limit_multiple, r.resolved
([1, 2, 4], 4, False)
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ...design.errors import ScenarioError
from ...design.outdir import prepare_output_dir
from ...design.scenario import Scenario
from ...design.usertext import mpl_literal
from ..sim.budget import check_runs, check_window
from ..sim.errors import DivergenceError
from ..sim.metrics import MetricOptions, position_error, trace_metrics
from ..sim.sampled import step_discretization
from ..sim.simulation import simulate

__all__ = ["Candidate", "SampleRate", "sample_rate", "sample_time_grid", "FILES"]

#: Files :meth:`SampleRate.save` writes.
FILES = ("sample_rate.json", "sample_rate.txt", "sample_rate.png")


@dataclass(frozen=True)
class Candidate:
    """One sampled-data run: T_s = ``multiple``·dt, its error, and whether it passed.

    ``rms_position`` (m) and ``ratio`` (to the continuous controller's) are None
    when it diverged; ``diverged`` is then ``{"time", "signal", "value"}``.
    ``stage`` is ``"grid"`` or ``"bisection"``.
    """

    multiple: int
    sample_time: float
    rms_position: float | None
    ratio: float | None
    passed: bool
    stage: str
    diverged: dict | None = None
    seconds: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def sample_time_grid(dt: float, max_sample_time: float) -> list[int]:
    """The geometric grid of multiples m of ``dt``: 1, 2, 4, ... and the largest m·dt ≤ the maximum.

    Examples
    --------
    >>> sample_time_grid(0.001, 0.05)
    [1, 2, 4, 8, 16, 32, 50]
    >>> sample_time_grid(0.001, 0.001)
    [1]
    """
    top = math.floor(max_sample_time / dt * (1 + 1e-9))
    grid, m = [], 1
    while m < top:
        grid.append(m)
        m *= 2
    return grid + [top]


@dataclass
class SampleRate:
    """Result of :func:`sample_rate`: the reference error, every candidate, the rate limit."""

    scenario: Scenario
    factor: float
    after: float
    max_sample_time: float
    reference_rms: float
    reference_integrator: str
    candidates: list[Candidate]
    seconds: float = 0.0
    files: dict[str, Path] = field(default_factory=dict)

    @property
    def dt(self) -> float:
        return self.scenario.simulation.dt

    @property
    def limit_multiple(self) -> int | None:
        """The largest m such that every evaluated candidate with multiple ≤ m passed (None: m = 1 failed)."""
        best = None
        for c in self.candidates:   # sorted by multiple
            if not c.passed:
                break
            best = c.multiple
        return best

    @property
    def limit(self) -> float | None:
        """The slowest sample time (s) below which every evaluated candidate passes."""
        m = self.limit_multiple
        return None if m is None else m * self.dt

    @property
    def first_failing(self) -> Candidate | None:
        """The fastest failing candidate, or None when all passed."""
        return next((c for c in self.candidates if not c.passed), None)

    @property
    def resolved(self) -> bool:
        """Whether the limit is known to one dt step (the next multiple was evaluated and failed)."""
        m, f = self.limit_multiple, self.first_failing
        return m is not None and f is not None and f.multiple == m + 1

    @property
    def monotone(self) -> bool:
        """Whether no candidate passes above a failing one (over the evaluated candidates)."""
        f = self.first_failing
        return f is None or not any(c.passed for c in self.candidates if c.multiple > f.multiple)

    def statement(self) -> str:
        """The limit in one sentence (what the text report and the figure title say)."""
        f, m = self.first_failing, self.limit_multiple
        crit = (f"rms position error after {self.after:g} s within {self.factor:g} x the "
                f"continuous-time controller's {self.reference_rms:.4g} m")
        if m is None:
            return (f"no sample time passes ({crit}): even T_s = dt = {self.dt:g} s fails, "
                    "the limit is not resolved (try a smaller simulation.dt)")
        if f is None:
            return (f"every sample time up to {self.limit:g} s passes ({crit}); the limit is "
                    f"not resolved: it is at least {self.limit:g} s (raise --max-sample-time)")
        why = ("" if f.diverged is None else
               f" (diverges at t = {f.diverged['time']:g} s, {f.diverged['signal']})")
        how = (f"resolved to one dt step ({self.dt:g} s): {f.sample_time:g} s fails{why}"
               if self.resolved else f"not resolved: the next candidate evaluated, "
               f"{f.sample_time:g} s, fails{why}")
        out = f"slowest rate: T_s = {self.limit:g} s ({1 / self.limit:.4g} Hz) with {crit}; {how}"
        if not self.monotone:
            slow = max(c.sample_time for c in self.candidates if c.passed)
            out += (f"; passing is not monotone in T_s (T_s = {slow:g} s passes again above "
                    f"a failing one): {self.limit:g} s is the slowest T_s below which every "
                    "candidate passes")
        return out

    def table(self) -> str:
        """One line per candidate: T_s, rate, rms position error, ratio, verdict."""
        lines = [f"  {'T_s (s)':>10}{'rate (Hz)':>11}{'rms pos (m)':>13}{'ratio':>9}  "
                 f"{'stage':<11}verdict"]
        for c in self.candidates:
            if c.diverged is not None:
                err, ratio = f"{'-':>13}", f"{'-':>9}"
                verdict = (f"diverged at {c.diverged['time']:g} s ({c.diverged['signal']})")
            else:
                err, ratio = f"{c.rms_position:>13.4g}", f"{c.ratio:>9.4g}"
                verdict = "pass" if c.passed else "fail"
            lines.append(f"  {c.sample_time:>10g}{1 / c.sample_time:>11.5g}{err}{ratio}  "
                         f"{c.stage:<11}{verdict}")
        return "\n".join(lines)

    def report(self) -> str:
        """The text of ``sample_rate.txt``: settings, reference, the limit, the table."""
        s = self.scenario
        sensors = s.controller.sampled.to_dict()
        sensors.pop("sample_time", None)
        lines = [f"Sample rate, scenario {s.name!r}: dt = {self.dt:g} s, duration "
                 f"{s.simulation.duration:g} s, candidates up to {self.max_sample_time:g} s; "
                 f"{self.seconds:.1f} s",
                 f"  sensors and delay: {json.dumps(sensors) if sensors else 'ideal, none'}; "
                 f"controller step discretization {step_discretization(s)}, plant RK4 at dt",
                 f"  reference (continuous-time controller, {self.reference_integrator}): rms "
                 f"position error after {self.after:g} s = {self.reference_rms:.6g} m",
                 f"  {self.statement()}",
                 self.table()]
        lines += [f"  wrote {p}" for p in self.files.values()]
        return "\n".join(lines)

    def figure(self):
        """rms error ratio vs sample time (log x), the factor dashed, the limit and divergences marked."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        fig = Figure(figsize=(7.5, 4.5), layout="constrained")
        FigureCanvasAgg(fig)
        ax = fig.subplots()
        ok = [c for c in self.candidates if c.diverged is None]
        ts = np.array([c.sample_time for c in ok])
        ratio = np.array([c.ratio for c in ok])
        ax.plot(ts, ratio, "-", color="0.6", lw=0.8, zorder=1)
        for passed, color, label in ((True, "C0", "passes"), (False, "C3", "fails")):
            sel = [c.passed == passed for c in ok]
            if any(sel):
                ax.plot(ts[sel], ratio[sel], "o", color=color, label=label, zorder=2)
        ax.axhline(self.factor, color="k", ls="--", lw=1.0, label=f"factor {self.factor:g}")
        div = [c for c in self.candidates if c.diverged is not None]
        top = max([self.factor * 1.2, *ratio.tolist()]) if ok else self.factor * 1.2
        if div:
            ax.plot([c.sample_time for c in div], [top] * len(div), "x", color="C3", ms=9,
                    mew=2, label="diverged (drawn at the top)", zorder=3)
        if self.limit is not None:
            ax.axvline(self.limit, color="C2", lw=1.2,
                       label=f"limit {self.limit:g} s" + ("" if self.resolved else
                                                          " (not resolved)"))
        ax.set_xscale("log")
        ax.set_xlabel("controller sample time T_s (s)")
        ax.set_ylabel("rms position error / continuous-time controller's")
        ax.grid(True, which="both", lw=0.4, alpha=0.6)
        ax.legend(fontsize="small")
        ax.set_title(f"Sample rate, {mpl_literal(self.scenario.name)}: rms position error after "
                     f"{self.after:g} s", fontsize="medium")
        return fig

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (``sample_rate.json``)."""
        return {"scenario": self.scenario.name, "dt": self.dt, "factor": self.factor,
                "after": self.after, "max_sample_time": self.max_sample_time,
                "sensors": {k: v for k, v in self.scenario.controller.sampled.to_dict().items()
                            if k != "sample_time"},
                "step_discretization": step_discretization(self.scenario),
                "reference": {"integrator": self.reference_integrator,
                              "rms_position": self.reference_rms},
                "limit": self.limit, "limit_multiple": self.limit_multiple,
                "resolved": self.resolved, "monotone": self.monotone,
                "first_failing": (None if self.first_failing is None
                                  else self.first_failing.sample_time),
                "statement": self.statement(), "seconds": self.seconds,
                "candidates": [c.to_dict() for c in self.candidates]}

    def save(self, out: str | Path) -> dict[str, Path]:
        """Write :data:`FILES` to ``out``."""
        out = prepare_output_dir(out)
        files = {name: out / name for name in FILES}
        files["sample_rate.json"].write_text(json.dumps(self.to_dict(), indent=2) + "\n",
                                             encoding="utf-8")
        self.figure().savefig(files["sample_rate.png"], dpi=130)
        self.files.update(files)
        files["sample_rate.txt"].write_text(self.report() + "\n", encoding="utf-8")
        return files


def _continuous(scenario: Scenario) -> Scenario:
    """The scenario with the continuous-time controller (no sample time, no discretization)."""
    s = scenario.with_controller(sampled=type(scenario.controller.sampled)())   # all defaults
    if s.simulation.discretization != "continuous":
        s = s.with_simulation(discretization="continuous")
    return s


def _with_sample_time(scenario: Scenario, sample_time: float) -> Scenario:
    sampled = dataclasses.replace(scenario.controller.sampled, sample_time=sample_time)
    return scenario.with_controller(sampled=sampled)


def _check_number(name: str, value, *, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScenarioError(name, what, value)
    return float(value)


def sample_rate(scenario: Scenario, *, factor: float = 1.5, after: float = 20.0,
                max_sample_time: float = 0.05, progress: bool = False,
                out: str | Path | None = None) -> SampleRate:
    """Find the slowest controller rate within ``factor`` of the continuous controller (module docstring).

    Parameters
    ----------
    scenario
        A DSC scenario; its sensors and delay (``[controller]``), if any, are kept
        in every candidate, its own ``sample_time`` is replaced.
    factor
        Allowed rms position error after ``after``, relative to the
        continuous-time controller's (> 0).
    after
        Start of the rms window (s): the transient is excluded.
    max_sample_time
        The slowest candidate (s), at least ``simulation.dt``.
    progress
        Progress bars on stderr (one per run).
    out
        If given, :meth:`SampleRate.save` writes there (checked before any run).

    Raises
    ------
    ScenarioError
        Naming ``--factor``, ``--after`` or ``--max-sample-time`` for a bad value;
        ``controller.kind`` for the backstepping controller.
    DivergenceError
        When the continuous-time reference itself diverges (candidates that
        diverge are reported, not raised).
    """
    t_start = time.perf_counter()
    if scenario.controller.kind != "dsc":
        raise ScenarioError("controller.kind", '"dsc" (only the DSC controller has a '
                            "sampled-data form)", scenario.controller.kind)
    factor = _check_number("--factor", factor, what="a positive number")
    if not factor > 0:
        raise ScenarioError("--factor", "a positive number", factor)
    opts = scenario.simulation
    after = _check_number("--after", after, what="a non-negative number of seconds")
    if after < 0:
        raise ScenarioError("--after", "a non-negative number of seconds", after)
    check_window(opts.duration, after, opts.dt, field="--after")
    max_ts = _check_number("--max-sample-time", max_sample_time,
                           what="a positive number of seconds")
    if not max_ts >= opts.dt * (1 - 1e-9):
        raise ScenarioError("--max-sample-time", f"at least simulation.dt = {opts.dt:g} s",
                            max_sample_time)
    if max_ts > opts.duration:
        raise ScenarioError("--max-sample-time", f"at most the duration {opts.duration:g} s",
                            max_sample_time)
    grid = sample_time_grid(opts.dt, max_ts)
    # the grid, the reference and at most log2(largest gap) bisection runs
    check_runs(len(grid) + 1 + math.ceil(math.log2(max(2, grid[-1]))), field="--max-sample-time")
    if out is not None:
        prepare_output_dir(out)
    metric = MetricOptions(t0=after, max_abs=opts.max_abs)
    ref = simulate(_continuous(scenario), progress=progress)
    ref_rms = position_error(trace_metrics(ref, metric))
    done: dict[int, Candidate] = {}

    def run(m: int, stage: str) -> Candidate:
        t0 = time.perf_counter()
        ts = m * opts.dt
        try:
            tr = simulate(_with_sample_time(scenario, ts), progress=progress)
        except DivergenceError as exc:
            c = Candidate(m, ts, None, None, False, stage,
                          {"time": exc.time, "signal": exc.signal, "value": exc.value},
                          time.perf_counter() - t0)
        else:
            rms = position_error(trace_metrics(tr, metric))
            ratio = rms / ref_rms if ref_rms > 0 else (math.inf if rms > 0 else 1.0)
            c = Candidate(m, ts, rms, ratio, bool(ratio <= factor), stage, None,
                          time.perf_counter() - t0)
        done[m] = c
        return c

    for m in grid:
        run(m, "grid")
    lo = None
    hi = None
    for m in grid:
        if done[m].passed:
            lo = m
        else:
            hi = m
            break
    if lo is not None and hi is not None:
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if run(mid, "bisection").passed:
                lo = mid
            else:
                hi = mid
    result = SampleRate(scenario, factor, after, max_ts, ref_rms, ref.meta.get("integrator", ""),
                        [done[m] for m in sorted(done)])
    result.seconds = time.perf_counter() - t_start
    if out is not None:
        result.save(out)
    return result
