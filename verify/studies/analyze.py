"""Linearization of the DSC closed loop about tracking a straight line: poles, damping, bandwidth.

The error dynamics ė = f(e), the operating point and the python-control cross-check are
those of :mod:`dsclab.verify.studies.error_dynamics` (see its docstring for the error
coordinates and why exact tracking is not an equilibrium of the paper's controller).

Poles are the eigenvalues of A computed in 50-digit arithmetic (mpmath)
from the double-precision exact Jacobian; LAPACK's agree to about 1e-7
relative (:attr:`Analysis.lapack_deviation`) although the estimates' poles
are 10¹⁶ times smaller than the largest: they are well conditioned, their
rows of A being small entrywise (γ_i times the regressor terms).  Damping
ζ = −Re λ / |λ| and natural frequency ω_n = |λ|.  The closed-loop bandwidths are the −3 dB frequencies of the linearized
transfer from the reference speed v_r to the robot's forward speed and from
ω_r to its turn rate.  The figure ``filters.png`` puts the DSC filters
1/(τ s + 1) of (16), (23) next to the motor pole r_a/l_a and these
bandwidths (time-scale separation).

Examples
--------
>>> from dsclab.design.scenario import Scenario
>>> a = analyze(Scenario.load('paper-noise-free'))
>>> a.stable, len(a.poles)
(True, 15)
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
from .error_dynamics import EquilibriumError, error_dynamics, find_equilibrium

__all__ = ["Analysis", "analyze", "filters_figure", "EquilibriumError"]

#: Error-coordinate state labels (the last four only when the estimates are states).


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
        The operating point in error coordinates.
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

    def report(self) -> str:
        """A readable table of the operating point, poles, damping and bandwidths."""
        mode = ("estimates as states (σ-modification equilibrium)" if self.ahat is None
                else f"estimates frozen at â = {list(self.ahat)}")
        lines = [f"Linearization of the DSC closed loop ({self.scenario}) about a straight "
                 f"line at v_r = {self.v_r:g} m/s, ω_r = 0; {mode}",
                 f"error coordinates: {', '.join(self.labels)}",
                 "operating point (‖f‖ = %.1e):" % self.residual]
        lines += [f"  {lb:7s} = {v: .6g}" for lb, v in zip(self.labels, self.equilibrium)]
        lines.append(f"poles ({len(self.poles)}; eigenvalues of the exact Jacobian, 50 digits; "
                     f"LAPACK agrees to {self.lapack_deviation:.1e} relative):")
        lines.append(f"  {'Re λ (1/s)':>14s} {'Im λ (rad/s)':>14s} {'ω_n (rad/s)':>13s} "
                     f"{'ζ':>8s} {'1/|Re λ| (s)':>13s}")
        for p, wn, z in zip(self.poles, self.natural_frequency, self.damping):
            lines.append(f"  {p.real:14.6g} {p.imag:14.6g} {wn:13.6g} {z:8.4f} "
                         f"{1.0 / abs(p.real):13.4g}")
        verdict = ("every pole has a negative real part" if self.stable else
                   "poles not in the open left half plane: "
                   + ", ".join(f"{p:.3g}" for p in self.unstable_poles()))
        lines.append(verdict)
        lines.append(f"bandwidth (-3 dB): v_r -> forward speed {self.bandwidth['speed']:.4g} "
                     f"rad/s, ω_r -> turn rate {self.bandwidth['turn']:.4g} rad/s; "
                     f"largest |pole| {self.natural_frequency.max():.4g} rad/s")
        lines.append("motor electrical pole r_a/l_a: "
                     + ", ".join(f"{w:.4g}" for w in self.electrical_pole)
                     + " rad/s; DSC filter corners 1/τ2, 1/τ3: "
                     + ", ".join(f"{w:.4g}" for w in self.filter_corner) + " rad/s")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """JSON-ready summary (poles as [re, im] pairs)."""
        return {
            "scenario": self.scenario, "v_r": self.v_r,
            "ahat": None if self.ahat is None else list(self.ahat),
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
        }


def analyze(scenario: Scenario, *, v_r: float = 0.5, ahat: str | Sequence[float] = "states",
            out: str | Path | None = None) -> Analysis:
    """Linearize the DSC error dynamics about the straight line at ``v_r`` and report poles.

    Parameters
    ----------
    scenario
        Physical parameters, gains and adaptation law (the schedule and initial
        state are not used).
    v_r
        Reference speed (m/s).
    ahat
        ``"states"`` (the estimates' σ-modification equilibrium) or four
        values at which they are frozen.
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

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> a = analyze(Scenario.paper(), ahat=(10.0, 0.0, 0.0, 0.0))
    >>> len(a.poles), a.stable
    (11, True)
    """
    t0 = time.perf_counter()
    ed = error_dynamics(scenario, ahat=ahat)
    e = find_equilibrium(ed, scenario, v_r=v_r)
    zr, zero = np.array([v_r, 0.0, 0.0]), np.zeros(2)
    A, B_d, B_r, C = (np.asarray(m, dtype=float) for m in ed.jac(e, zr, zero))
    residual = float(np.linalg.norm(np.asarray(ed.f(e, zr, zero)[0], dtype=float)))
    poles, dev = _poles(A)
    bw = {"speed": _bandwidth(A, B_r[:, [0]], C[[0]]),
          "turn": _bandwidth(A, B_r[:, [1]], C[[1]])}
    ph, g = scenario.physical, scenario.gains
    result = Analysis(
        scenario=scenario.name, v_r=float(v_r), ahat=ed.ahat, labels=ed.labels,
        equilibrium=e, residual=residual, A=A, B_d=B_d, B_r=B_r, C=C, poles=poles,
        lapack_deviation=dev, bandwidth=bw, electrical_pole=(ph.ra1 / ph.la1, ph.ra2 / ph.la2),
        filter_corner=(1.0 / g.tau2, 1.0 / g.tau3), seconds=time.perf_counter() - t0)
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        filters_figure(result, scenario, path=out / "filters.png")
        (out / "analysis.txt").write_text(result.report() + "\n", encoding="utf-8")
        (out / "analysis.json").write_text(json.dumps(result.to_dict(), indent=2) + "\n",
                                           encoding="utf-8")
    return result


def filters_figure(analysis: Analysis, scenario: Scenario, *, factors=(0.1, 1.0, 10.0),
                   path: str | Path | None = None):
    """Bode magnitude of the DSC filters 1/(τ s + 1) of (16), (23) against the loop's time scales.

    One panel per filter (τ2 of (16), τ3 of (23)), τ scaled by ``factors``;
    vertical lines at the motor electrical poles r_a/l_a, the closed-loop
    bandwidths of ``analysis`` and its largest |pole|.  Returns the
    :class:`matplotlib.figure.Figure` (Agg canvas, no pyplot); saves it when
    ``path`` is given.

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> s = Scenario.paper()
    >>> fig = filters_figure(analyze(s, ahat=(10.0, 0.0, 0.0, 0.0)), s)
    >>> [ax.get_title(loc='left') for ax in fig.axes]
    ['(16) filter of x̄2, τ2', '(23) filter of x̄3, τ3']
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
    mode = "â as states" if analysis.ahat is None else "â frozen"
    fig.suptitle(f"DSC filters vs time scales of the loop ({mpl_literal(analysis.scenario)}, "
                 f"v_r = {analysis.v_r:g} m/s, {mode})")
    if path is not None:
        fig.savefig(path, dpi=130)
    return fig
