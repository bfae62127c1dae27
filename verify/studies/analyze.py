"""Linearization of the DSC closed loop at the operating point a run reaches: poles, damping, bandwidth.

The error dynamics ė = f(e), the equilibria and the python-control cross-check are
those of :mod:`dsclab.verify.studies.error_dynamics` (see its docstring for the error
coordinates and why exact tracking is not an equilibrium of the paper's controller);
the operating points are those of :mod:`dsclab.verify.studies.operating_point`.

**Which point.**  By default (``point="reached"``) the loop is linearized where the
scenario's run gets to: the estimates â and the reference (v_r, ω_r) are read from
the run's trace at the end of the run (or at ``at``; if the reference is not a
straight line there, at the last time before where it is, and the report says
so).  With â frozen at those values the 11 fast states have an equilibrium, and
its poles are those of the tracking loop (:attr:`Analysis.poles`).  The same
point with â as states is linearized too (:attr:`Analysis.with_estimates`); it
is *not* an equilibrium (â̇ ≠ 0 there: the estimates still drift, slowly), so
those 15 poles describe the local dynamics only as long as â stays near the
values read.  ``point="sigma-equilibrium"`` is the σ-modification equilibrium of
all 15 states, estimates included: an equilibrium, but for the paper's gains one
a 60 s run is nowhere near (â3 ≈ 7, â4 ≈ 24 there; 0.03 and 4e-6 at the end of
the run), with current-loop poles near −3200 and a velocity loop with ζ ≈ 0.06,
against ≈ −146 and ζ ≈ 0.5 at the reached point.  :func:`analyze_both` gives
both, labelled, as ``dsclab paper`` reports them.

Poles are the eigenvalues of A computed in 50-digit arithmetic (mpmath)
from the double-precision exact Jacobian; LAPACK's agree to about 1e-7
relative (:attr:`Analysis.lapack_deviation`) although the estimates' poles
are 10¹⁶ times smaller than the largest: they are well conditioned, their
rows of A being small entrywise (γ_i times the regressor terms).  Damping
ζ = −Re λ / |λ| and natural frequency ω_n = |λ|.  The closed-loop bandwidths
are the −3 dB frequencies of the linearized transfer from the reference speed
v_r to the robot's forward speed and from ω_r to its turn rate.  The figure
``filters.png`` puts the DSC filters 1/(τ s + 1) of (16), (23) next to the
motor pole r_a/l_a and these bandwidths (time-scale separation).

Examples
--------
>>> from dsclab.design.scenario import Scenario
>>> a = analyze(Scenario.load('paper-noise-free'), point="sigma-equilibrium")
>>> a.stable, len(a.poles), a.point.kind
(True, 15, 'sigma-equilibrium')
>>> round(float(a.equilibrium_value('S11')), 4)
0.0133
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from ...design.scenario import Scenario
from ...design.usertext import mpl_literal
from ..sim.trace import Trace
from .error_dynamics import EquilibriumError, error_dynamics, find_equilibrium
from .operating_point import OperatingPoint, OperatingPointError, locate_reached

__all__ = ["Analysis", "AnalysisPair", "analyze", "analyze_both", "filters_figure",
           "EquilibriumError", "OperatingPointError"]


def _poles(A: np.ndarray, *, digits: int = 50) -> tuple[np.ndarray, float]:
    """Eigenvalues of A in ``digits``-digit arithmetic (mpmath), sorted by real part, and the
    largest relative deviation of LAPACK's eigenvalues from them."""
    import mpmath

    lapack = np.linalg.eigvals(A)
    with mpmath.workdps(digits):
        ev = mpmath.eig(mpmath.matrix(A.tolist()), left=False, right=False)
        precise = np.array([complex(v) for v in ev])
    order = np.lexsort((precise.imag, precise.real))
    precise = precise[order]
    dev = max(np.min(np.abs(lapack - p)) / max(abs(p), np.finfo(float).tiny) for p in precise)
    return precise, float(dev)


def _bandwidth(A, B, C) -> float:
    """−3 dB bandwidth (rad/s) of the SISO C (sI − A)⁻¹ B, NaN when it has none."""
    import control

    bw = control.bandwidth(control.ss(A, B, C, 0.0))
    return float(bw) if np.isfinite(bw) else float("nan")


@dataclass(frozen=True, eq=False)
class Analysis:
    """Result of :func:`analyze` (see the module docstring for the method).

    Attributes
    ----------
    scenario : str
        Scenario name.
    v_r : float
        Reference speed (m/s).
    ahat : tuple or None
        Frozen estimates, or None when they are states.
    labels : tuple of str
        Error-state labels.
    equilibrium : numpy.ndarray
        The operating point in error coordinates (an equilibrium unless
        ``point.equilibrium`` is False).
    residual : float
        ‖f(equilibrium)‖ (unscaled).
    A, B_d, B_r, C : numpy.ndarray
        Exact Jacobians: state, disturbance τ_d, reference (v_r, ω_r);
        C maps e to (forward speed, turn rate).
    poles : numpy.ndarray
        Eigenvalues of A (50-digit mpmath), sorted by real part.
    lapack_deviation : float
        Largest relative difference of LAPACK's eigenvalues from ``poles``.
    bandwidth : dict
        −3 dB bandwidths (rad/s): ``speed`` (v_r → forward speed) and
        ``turn`` (ω_r → turn rate).
    electrical_pole : tuple of float
        r_a,i / l_a,i of each motor (rad/s).
    filter_corner : tuple of float
        1/τ2 and 1/τ3 (rad/s).
    seconds : float
        Wall-clock time of the analysis.
    point : OperatingPoint or None
        Which point (kind, time, â, v_r, ω_r, frozen, equilibrium or not, source).
    with_estimates : Analysis or None
        ``"reached"`` only: the same point with â as states (15 states; not an
        equilibrium, â̇ in ``with_estimates.point.ahat_rate``).
    run_state : dict or None
        ``"reached"`` only: the run's own fast states averaged over the
        :data:`~dsclab.verify.studies.operating_point.RUN_WINDOW` before the point (``window`` [t0, t1] and ``mean``
        label → value), to compare with the frozen-â equilibrium.
    """

    scenario: str
    v_r: float
    ahat: tuple | None
    labels: tuple
    equilibrium: np.ndarray
    residual: float
    A: np.ndarray
    B_d: np.ndarray
    B_r: np.ndarray
    C: np.ndarray
    poles: np.ndarray
    lapack_deviation: float
    bandwidth: dict
    electrical_pole: tuple
    filter_corner: tuple
    seconds: float = 0.0
    point: OperatingPoint | None = None
    with_estimates: "Analysis | None" = None
    run_state: dict | None = None

    @property
    def natural_frequency(self) -> np.ndarray:
        """ω_n = |λ| of each pole (rad/s)."""
        return np.abs(self.poles)

    @property
    def damping(self) -> np.ndarray:
        """ζ = −Re λ / |λ| of each pole."""
        return -self.poles.real / np.abs(self.poles)

    @property
    def stable(self) -> bool:
        """Whether every pole has a negative real part."""
        return bool(np.all(self.poles.real < 0.0))

    def unstable_poles(self) -> np.ndarray:
        """Poles with real part ≥ 0 (empty when :attr:`stable`)."""
        return self.poles[self.poles.real >= 0.0]

    def equilibrium_value(self, label: str) -> float:
        """One entry of the operating point by label, e.g. ``'S11'``."""
        return float(self.equilibrium[self.labels.index(label)])

    def _pole_lines(self) -> list[str]:
        lines = [f"poles ({len(self.poles)}; eigenvalues of the exact Jacobian, 50 digits; "
                 f"LAPACK agrees to {self.lapack_deviation:.1e} relative):",
                 f"  {'Re λ (1/s)':>14s} {'Im λ (rad/s)':>14s} {'ω_n (rad/s)':>13s} "
                 f"{'ζ':>8s} {'1/|Re λ| (s)':>13s}"]
        for p, wn, z in zip(self.poles, self.natural_frequency, self.damping):
            lines.append(f"  {p.real:14.6g} {p.imag:14.6g} {wn:13.6g} {z:8.4f} "
                         f"{1.0 / abs(p.real):13.4g}")
        lines.append("every pole has a negative real part" if self.stable else
                     "poles not in the open left half plane: "
                     + ", ".join(f"{p:.3g}" for p in self.unstable_poles()))
        return lines

    def _point_lines(self) -> list[str]:
        p = self.point
        if p is None:
            return []
        n = len(self.labels)
        if p.kind == "reached":
            lines = [f"point read from {p.source}; the reference is this straight line since "
                     f"t = {p.straight_since:.6g} s"]
            if p.note:
                lines.append(p.note)
            lines.append(f"an equilibrium of the {n} fast states with â frozen (Newton); with â "
                         "as states it is not one (see below)")
            if self.run_state:
                t0, t1 = self.run_state["window"]
                m = self.run_state["mean"]
                lines.append(
                    f"the run itself, mean over {t0:.6g}–{t1:.6g} s: "
                    + ", ".join(f"{k} = {m[k]:.4g}" for k in ("S11", "S12", "Sbar13"))
                    + "; the equilibrium: "
                    + ", ".join(f"{k} = {self.equilibrium_value(k):.4g}"
                                for k in ("S11", "S12", "Sbar13")))
            return lines
        if p.kind == "sigma-equilibrium":
            return [f"an equilibrium of all {n} states, estimates included (continuation); "
                    "not read from a run"]
        return [f"an equilibrium of the {n} fast states with â frozen at the given values"]

    def report(self) -> str:
        """A readable table: the point (first line), its origin, poles, damping, bandwidths."""
        if self.point is not None:
            first = (f"Linearization of the DSC closed loop ({self.scenario}) "
                     + self.point.describe())
        else:
            first = f"Linearization of the DSC closed loop ({self.scenario}), v_r = {self.v_r:g}"
        lines = [first, *self._point_lines(),
                 f"error coordinates: {', '.join(self.labels)}",
                 "operating point (‖f‖ = %.1e):" % self.residual]
        lines += [f"  {lb:7s} = {v: .6g}" for lb, v in zip(self.labels, self.equilibrium)]
        lines += self._pole_lines()
        lines.append(f"bandwidth (-3 dB): v_r -> forward speed {self.bandwidth['speed']:.4g} "
                     f"rad/s, ω_r -> turn rate {self.bandwidth['turn']:.4g} rad/s; "
                     f"largest |pole| {self.natural_frequency.max():.4g} rad/s")
        lines.append("motor electrical pole r_a/l_a: "
                     + ", ".join(f"{w:.4g}" for w in self.electrical_pole)
                     + " rad/s; DSC filter corners 1/τ2, 1/τ3: "
                     + ", ".join(f"{w:.4g}" for w in self.filter_corner) + " rad/s")
        w = self.with_estimates
        if w is not None:
            rate = np.asarray(w.point.ahat_rate)
            ahat = np.asarray(w.point.ahat)
            with np.errstate(divide="ignore", invalid="ignore"):
                tc = np.abs(ahat) / np.abs(rate)
            lines.append(
                f"the same point with the estimates as states ({len(w.labels)} states) is NOT "
                "an equilibrium: â̇ = (" + ", ".join(f"{r:.3g}" for r in rate)
                + ") per second there (|â/â̇| = " + ", ".join(f"{v:.3g}" for v in tc)
                + " s); its linearization, valid while â stays near these values:")
            lines += ["  " + ln for ln in w._pole_lines()]
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """JSON-ready summary: the point's fields (``point``, ``time``, ``ahat``, ``v_r``,
        ``omega_r``, ``estimates_frozen``, ``is_equilibrium``, ...), then the results
        (poles as [re, im] pairs)."""
        head = {"scenario": self.scenario}
        if self.point is not None:
            head.update(self.point.to_dict())
        else:
            head.update({"v_r": self.v_r,
                         "ahat": None if self.ahat is None else list(self.ahat)})
        head.update({
            "labels": list(self.labels),
            "equilibrium": dict(zip(self.labels, map(float, self.equilibrium))),
            "residual": self.residual,
            "poles": [[float(p.real), float(p.imag)] for p in self.poles],
            "natural_frequency": self.natural_frequency.tolist(),
            "damping": self.damping.tolist(),
            "stable": self.stable,
            "lapack_deviation": self.lapack_deviation,
            "bandwidth": dict(self.bandwidth),
            "electrical_pole": list(self.electrical_pole),
            "filter_corner": list(self.filter_corner),
        })
        if self.run_state is not None:
            head["run_state"] = {"window": list(self.run_state["window"]),
                                 "mean": dict(self.run_state["mean"])}
        if self.with_estimates is not None:
            head["estimates_as_states"] = self.with_estimates.to_dict()
        return head

    def write(self, out: str | Path, scenario: Scenario) -> dict[str, Path]:
        """Write ``filters.png``, ``analysis.txt`` and ``analysis.json`` into ``out``."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        files = {"filters.png": out / "filters.png", "analysis.txt": out / "analysis.txt",
                 "analysis.json": out / "analysis.json"}
        filters_figure(self, scenario, path=files["filters.png"])
        files["analysis.txt"].write_text(self.report() + "\n", encoding="utf-8")
        files["analysis.json"].write_text(json.dumps(self.to_dict(), indent=2) + "\n",
                                          encoding="utf-8")
        return files


def _linearize(scenario: Scenario, ed, e: np.ndarray, point: OperatingPoint, t0: float,
               **extra) -> Analysis:
    zr, zero = np.array([point.v_r, point.omega_r, 0.0]), np.zeros(2)
    A, B_d, B_r, C = (np.asarray(m, dtype=float) for m in ed.jac(e, zr, zero))
    residual = float(np.linalg.norm(np.asarray(ed.f(e, zr, zero)[0], dtype=float)))
    poles, dev = _poles(A)
    bw = {"speed": _bandwidth(A, B_r[:, [0]], C[[0]]),
          "turn": _bandwidth(A, B_r[:, [1]], C[[1]])}
    ph, g = scenario.physical, scenario.gains
    return Analysis(
        scenario=scenario.name, v_r=float(point.v_r), ahat=ed.ahat, labels=ed.labels,
        equilibrium=np.asarray(e, dtype=float), residual=residual, A=A, B_d=B_d, B_r=B_r, C=C,
        poles=poles, lapack_deviation=dev, bandwidth=bw,
        electrical_pole=(ph.ra1 / ph.la1, ph.ra2 / ph.la2),
        filter_corner=(1.0 / g.tau2, 1.0 / g.tau3), seconds=time.perf_counter() - t0,
        point=point, **extra)


def _resolve_point(point, v_r, ahat, at, trace) -> str:
    if point is None:
        if ahat is None and v_r is None:
            point = "reached"
        else:
            point = "sigma-equilibrium" if ahat in (None, "states") else "given"
    if point == "reached" and (v_r is not None or ahat is not None):
        raise ValueError("point='reached' takes â and v_r from the run; v_r= and ahat= apply "
                         "to point='sigma-equilibrium' and to given estimates")
    if point == "sigma-equilibrium" and ahat not in (None, "states"):
        raise ValueError("point='sigma-equilibrium' keeps the estimates as states; frozen "
                         "estimates are point='given'")
    if point == "given" and (ahat is None or isinstance(ahat, str)):
        raise ValueError("point='given' needs ahat=(â1, â2, â3, â4)")
    if point not in ("reached", "sigma-equilibrium", "given"):
        raise ValueError(f"point: expected 'reached', 'sigma-equilibrium' or 'given', "
                         f"got {point!r}")
    if point != "reached" and (at is not None or trace is not None):
        raise ValueError(f"at= and trace= apply to point='reached', not {point!r}")
    return point


def analyze(scenario: Scenario, *, point: str | None = None, at: float | None = None,
            trace: Trace | None = None, v_r: float | None = None,
            ahat: str | Sequence[float] | None = None, source: str | None = None,
            out: str | Path | None = None) -> Analysis:
    """Linearize the DSC error dynamics at an operating point and report poles.

    Parameters
    ----------
    scenario
        Physical parameters, gains and adaptation law; with ``point="reached"``
        also the run (schedule, initial state, disturbance) when no ``trace``
        is given.
    point
        ``"reached"``: â and (v_r, ω_r) from the run at ``at`` (default: its end),
        â frozen; ``"sigma-equilibrium"``: the σ-modification equilibrium of all
        states at ``v_r``; ``"given"``: â frozen at ``ahat``, at ``v_r``.  Default
        ``"reached"``, or the point ``v_r``/``ahat`` describe when either is given.
    at
        Time (s) within the run, ``"reached"`` only.
    trace
        The run to read the point from (``"reached"`` only); default: run the
        scenario with :func:`dsclab.verify.simulate`, disturbance as the
        scenario sets it (the report says which).
    v_r
        Reference speed (m/s) of the straight line, default 0.5 (not for
        ``"reached"``).
    ahat
        ``"states"`` (the σ-modification equilibrium) or four values at which
        the estimates are frozen (not for ``"reached"``).
    source
        How the report names the trace (``"reached"`` only; default: from its
        ``meta``, or the run made here).
    out
        Directory: writes ``filters.png``, ``analysis.txt`` (:meth:`Analysis.report`)
        and ``analysis.json`` (:meth:`Analysis.to_dict`).

    Returns
    -------
    Analysis

    Raises
    ------
    EquilibriumError
        When no operating point is found.
    OperatingPointError
        When ``at`` is outside the run or the reference is nowhere a straight line.
    ValueError
        For conflicting options, or a scenario whose controller is not the DSC.

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> a = analyze(Scenario.paper(), ahat=(10.0, 0.0, 0.0, 0.0))
    >>> len(a.poles), a.stable, a.point.kind
    (11, True, 'given')
    """
    t0 = time.perf_counter()
    kind = _resolve_point(point, v_r, ahat, at, trace)
    if scenario.controller.kind != "dsc":
        raise ValueError(f"analyze linearizes the DSC closed loop; got controller.kind "
                         f"{scenario.controller.kind!r}")
    if kind == "reached":
        result = _analyze_reached(scenario, at=at, trace=trace, source=source, t0=t0)
    elif kind == "sigma-equilibrium":
        v = 0.5 if v_r is None else float(v_r)
        ed = error_dynamics(scenario)
        e = find_equilibrium(ed, scenario, v_r=v)
        op = OperatingPoint("sigma-equilibrium", tuple(float(a) for a in e[11:15]), v,
                            frozen=False, equilibrium=True)
        result = _linearize(scenario, ed, e, op, t0)
    else:
        v = 0.5 if v_r is None else float(v_r)
        ed = error_dynamics(scenario, ahat=ahat)
        e = find_equilibrium(ed, scenario, v_r=v)
        result = _linearize(scenario, ed, e, OperatingPoint("given", ed.ahat, v), t0)
    if out is not None:
        result.write(out, scenario)
    return result


def _analyze_reached(scenario: Scenario, *, at, trace, source, t0) -> Analysis:
    found = locate_reached(scenario, trace=trace, at=at, source=source)
    ed = error_dynamics(scenario, ahat=found.point.ahat)
    drift = _linearize(scenario, error_dynamics(scenario), found.with_estimates,
                       found.point.with_estimates_as_states(found.ahat_rate), t0)
    return _linearize(scenario, ed, found.fast, found.point, t0, with_estimates=drift,
                      run_state=found.run_state)


@dataclass(frozen=True, eq=False)
class AnalysisPair:
    """Result of :func:`analyze_both`: the reached point and the σ-equilibrium, labelled.

    Attributes
    ----------
    reached : Analysis or None
        At the point the run reaches (None when there is none: see ``errors``).
    sigma : Analysis or None
        At the σ-modification equilibrium, same v_r (None when not found).
    errors : dict
        ``"reached"`` / ``"sigma_equilibrium"`` → why that analysis is missing.
    files : dict
        Name → path of what was written.
    """

    reached: Analysis | None
    sigma: Analysis | None
    errors: dict
    files: dict

    def comparison(self) -> str:
        """One line: how far the run's estimates are from the σ-equilibrium's."""
        if self.reached is None or self.sigma is None:
            return ""
        r, s = self.reached.point, self.sigma.point
        ratio = ", ".join(f"â{i + 1} {a:.4g} vs {b:.4g}"
                          for i, (a, b) in enumerate(zip(r.ahat, s.ahat)))
        slow = 1.0 / np.abs(self.sigma.poles.real).min()
        return (f"the run's estimates at t = {r.time:.6g} s against the σ-equilibrium's: {ratio}; "
                f"the σ-equilibrium's slowest pole has time constant {slow:.3g} s")

    def report(self) -> str:
        """Both analyses, each under a heading saying which point it is."""
        parts = ["# linear analysis at two operating points: the point the run reaches "
                 "(the default of dsclab analyze) and the σ-modification equilibrium"]
        for key, title, a in (("reached", "## at the point the run reaches", self.reached),
                              ("sigma_equilibrium", "## at the σ-modification equilibrium "
                               "(--point sigma-equilibrium)", self.sigma)):
            parts.append(title)
            parts.append(a.report() if a is not None else f"not available: {self.errors[key]}")
        line = self.comparison()
        if line:
            parts.append(line)
        return "\n".join(parts)

    def to_dict(self) -> dict:
        """``{"reached": ..., "sigma_equilibrium": ..., "errors": ...}`` (each :meth:`Analysis.to_dict`)."""
        return {"reached": None if self.reached is None else self.reached.to_dict(),
                "sigma_equilibrium": None if self.sigma is None else self.sigma.to_dict(),
                "errors": dict(self.errors)}


def analyze_both(scenario: Scenario, *, trace: Trace | None = None, at: float | None = None,
                 source: str | None = None, out: str | Path | None = None) -> AnalysisPair:
    """:func:`analyze` at the reached point and at the σ-modification equilibrium (same v_r).

    Parameters
    ----------
    scenario, trace, at, source
        As :func:`analyze` with ``point="reached"``; the σ-equilibrium uses the
        reached point's v_r (0.5 m/s when there is none).
    out
        Directory: ``analysis.txt`` (both, labelled), ``analysis.json``
        (``{"reached": ..., "sigma_equilibrium": ...}``) and ``filters.png``
        (for the reached point, else the σ-equilibrium).

    Raises
    ------
    EquilibriumError, OperatingPointError
        Only when neither point can be analysed (the first error).

    Examples
    --------
    >>> import numpy as np
    >>> from dsclab.design.scenario import Scenario
    >>> from dsclab.verify.sim.trace import Trace
    >>> s = Scenario.paper()
    >>> tr = Trace.empty(3); tr.t[:] = [0, 1, 2]; tr.ref[:] = 0.0; tr.ref[3] = 0.5
    >>> tr.ahat[:] = [[10.0], [0.0], [0.0], [0.0]]; tr.x2[:] = 3.3; tr.x2f[:] = 3.3
    >>> tr.S1[:] = tr.x3[:] = tr.x3f[:] = 0.0
    >>> pair = analyze_both(s, trace=tr)
    >>> pair.reached.point.kind, pair.sigma.point.kind, pair.sigma.v_r
    ('reached', 'sigma-equilibrium', 0.5)
    """
    errors: dict = {}
    reached = sigma = None
    try:
        reached = analyze(scenario, point="reached", trace=trace, at=at, source=source)
    except (EquilibriumError, OperatingPointError) as exc:
        errors["reached"] = str(exc)
        first = exc
    try:
        v = reached.v_r if reached is not None else 0.5
        sigma = analyze(scenario, point="sigma-equilibrium", v_r=v)
    except EquilibriumError as exc:
        errors["sigma_equilibrium"] = str(exc)
        if reached is None:
            raise first from None
    files: dict = {}
    pair = AnalysisPair(reached, sigma, errors, files)
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        files["filters.png"] = out / "filters.png"
        filters_figure(reached if reached is not None else sigma, scenario,
                       path=files["filters.png"])
        files["analysis.txt"] = out / "analysis.txt"
        files["analysis.txt"].write_text(pair.report() + "\n", encoding="utf-8")
        files["analysis.json"] = out / "analysis.json"
        files["analysis.json"].write_text(json.dumps(pair.to_dict(), indent=2) + "\n",
                                          encoding="utf-8")
    return pair


def filters_figure(analysis: Analysis, scenario: Scenario, *, factors=(0.1, 1.0, 10.0),
                   path: str | Path | None = None):
    """Bode magnitude of the DSC filters 1/(τ s + 1) of (16), (23) against the loop's time scales.

    One panel per filter (τ2 of (16), τ3 of (23)), τ scaled by ``factors``;
    vertical lines at the motor electrical poles r_a/l_a, the closed-loop
    bandwidths of ``analysis`` and its largest |pole|.  The title names the
    operating point.  Returns the :class:`matplotlib.figure.Figure` (Agg
    canvas, no pyplot); saves it when ``path`` is given.

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> s = Scenario.paper()
    >>> fig = filters_figure(analyze(s, ahat=(10.0, 0.0, 0.0, 0.0)), s)
    >>> [ax.get_title(loc='left') for ax in fig.axes]
    ['(16) filter of x̄2, τ2', '(23) filter of x̄3, τ3']
    >>> "given â" in fig.get_suptitle()
    True
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    g = scenario.gains
    fig = Figure(figsize=(11, 5.0), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2, sharey=True)
    wn = analysis.natural_frequency
    marks = [(w, f"motor r_a/l_a = {w:.3g} rad/s", "tab:red", "-")
             for w in sorted(set(np.round(analysis.electrical_pole, 12)))]
    for key, name in (("speed", "v_r → speed"), ("turn", "ω_r → turn rate")):
        w = analysis.bandwidth[key]
        if np.isfinite(w):
            marks.append((w, f"closed-loop bandwidth {name} = {w:.3g} rad/s",
                          "tab:green" if key == "speed" else "tab:olive",
                          "--" if key == "speed" else ":"))
    marks.append((wn.max(), f"largest |pole| = {wn.max():.3g} rad/s", "0.3", "-."))
    lo = min(0.1 / max(g.tau2, g.tau3) / max(factors), 0.3 * min(m[0] for m in marks))
    hi = max(10.0 / min(g.tau2, g.tau3) / min(factors), 3.0 * max(m[0] for m in marks))
    w = np.logspace(np.log10(lo), np.log10(hi), 600)
    for ax, (tau, title) in zip(axes, ((g.tau2, "(16) filter of x̄2, τ2"),
                                       (g.tau3, "(23) filter of x̄3, τ3"))):
        shades = iter(("#6baed6", "#08306b", "#2171b5", "#9ecae1", "#4292c6"))
        for k in factors:
            mag = 1.0 / np.sqrt(1.0 + (k * tau * w) ** 2)
            ax.semilogx(w, 20 * np.log10(mag), lw=2.0 if k == 1.0 else 1.1,
                        color=next(shades, "tab:blue"),
                        label=f"τ = {k:g} × {tau:g} s (corner {1 / (k * tau):.3g} rad/s)")
        for value, label, color, ls in marks:
            ax.axvline(value, color=color, ls=ls, lw=1.0, label=label)
        ax.axhline(-3.0, color="0.6", lw=0.6)
        ax.set_title(title, loc="left")
        ax.set_xlabel("ω (rad/s)")
        ax.grid(True, which="both", alpha=0.3)
        ax.set_ylim(-45, 3)
    axes[0].set_ylabel("|1/(τ jω + 1)| (dB)")
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncol=3,
               fontsize=8)
    if analysis.point is not None:
        where = analysis.point.short()
    else:
        where = f"v_r = {analysis.v_r:g} m/s, " + ("â as states" if analysis.ahat is None
                                                   else "â frozen")
    fig.suptitle(f"DSC filters vs time scales of the loop ({mpl_literal(analysis.scenario)}, "
                 f"{where})")
    if path is not None:
        fig.savefig(path, dpi=130)
    return fig
