"""The outcome of ``dsclab fit``: tables, JSON, the fitted scenario file and the overlays.

Examples
--------
>>> from dsclab.verify.studies.fit.hypotheses import Hypothesis
>>> row = HypothesisRow(Hypothesis('e', 'euler', 0.01, False), 12.5, {'u1': 3.5}, 9, True, True)
>>> row.to_dict()['mean_square_ratio'], row.to_dict()['hypothesis']['integrator']
(12.5, 'euler')
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ....design.outdir import prepare_output_dir
from ....design.scenario import Scenario
from ..paper_data import FLAG_RATIO
from .hypotheses import Hypothesis
from .residuals import mean_square_ratio

__all__ = ["FitResult", "HypothesisRow", "OUTPUT_FILES"]

#: Files :meth:`FitResult.save` writes.
OUTPUT_FILES = ("paper-fitted.toml", "fit.txt", "fit.json", "fit_fig2.png", "fit_fig3.png")


def _num(v):
    if isinstance(v, (np.floating, np.integer)):
        v = v.item()
    return None if isinstance(v, float) and not math.isfinite(v) else v


def _g(v: float, digits: int = 4) -> str:
    return "-" if v is None or not math.isfinite(v) else f"{v:.{digits}g}"


@dataclass(frozen=True)
class HypothesisRow:
    """One ranked hypothesis: its mean square ratio after its own fit (or evaluation).

    Attributes
    ----------
    hypothesis : Hypothesis
    mean_square_ratio : float
        Mean over panels of (rms / reading uncertainty)² at its fitted point.
    ratios : dict
        panel → ratio there.
    evaluations : int
    converged, fitted : bool
        ``fitted`` is False for an evaluated-only (adaptive) hypothesis.
    note : str
    step_sensitive : bool or None
        Whether its fit rests on the integration error of its step (None: not checked,
        only the candidates better than the base are).
    """

    hypothesis: Hypothesis
    mean_square_ratio: float
    ratios: dict
    evaluations: int
    converged: bool
    fitted: bool
    note: str = ""
    step_sensitive: bool | None = None

    @classmethod
    def from_solution(cls, sol, *, note: str) -> "HypothesisRow":
        """The row of a fitted hypothesis; ``note`` says how it was fitted."""
        if "warm start diverged" in sol.message:
            note += "; the warm start diverged under it, so it started from the stated constants"
        if not sol.converged:
            note += f" (stopped by the budget of {sol.evaluations} evaluations)"
        return cls(sol.hypothesis, sol.mean_square_ratio, dict(sol.ratios), sol.evaluations,
                   sol.converged, True, note)

    def to_dict(self) -> dict:
        return {"hypothesis": self.hypothesis.to_dict(),
                "mean_square_ratio": _num(self.mean_square_ratio),
                "ratios": {k: _num(v) for k, v in self.ratios.items()},
                "evaluations": self.evaluations, "converged": self.converged,
                "fitted": self.fitted, "note": self.note, "step_sensitive": self.step_sensitive}


@dataclass(frozen=True)
class FitResult:
    """Everything ``dsclab fit`` found (see :func:`~dsclab.verify.studies.fit.search.fit`).

    Attributes
    ----------
    scenario, fitted : Scenario
        The stated scenario and the fitted one (``paper-fitted``, under the best hypothesis).
    parameters : ParameterSet
    hypotheses : list of HypothesisRow
        Every hypothesis as screened or evaluated.
    screened, refined : list of Solution
    best : Solution
        The best refinement.
    estimates : list of Estimate
    identifiability : Identifiability
    before, after : Comparison or None
        ``compare`` of the stated and the fitted scenario re-simulated by ``simulate``
        (None when the run failed; ``after_note`` says why).
    verdicts : list of PanelVerdict
    seconds : float
    options : dict
    traces : tuple
        (stated trace, fitted trace) for the figures (None when a run failed).
    step_check : dict
        The fitted scenario re-simulated at half its step (``msr``, ``msr_half``,
        ``step_sensitive``) and the peak voltages (``max_u_stated``, ``max_u_fitted``,
        ``max_u_half``).
    """

    scenario: Scenario
    fitted: Scenario
    parameters: object
    hypotheses: list
    screened: list
    refined: list
    best: object
    estimates: list
    identifiability: object
    before: object
    after: object
    after_note: str
    verdicts: list
    seconds: float
    options: dict
    traces: tuple = field(default=(None, None), repr=False)
    step_check: dict = field(default_factory=dict)

    # -- figures of merit ------------------------------------------------------------------
    @property
    def converged(self) -> bool:
        """Whether the best refinement met a tolerance (not the evaluation budget)."""
        return bool(self.best.converged)

    def _msr(self, comparison) -> float:
        if comparison is None:
            return math.inf
        return mean_square_ratio({r.panel: r.ratio for r in comparison.rows if r.n > 0})

    @property
    def msr_before(self) -> float:
        """Mean over panels of (rms/uncertainty)², stated scenario, re-simulated."""
        return self._msr(self.before)

    @property
    def msr_after(self) -> float:
        """The same for the fitted scenario."""
        return self._msr(self.after)

    @property
    def reduction(self) -> float:
        """msr_before / msr_after."""
        return self.msr_before / self.msr_after if self.msr_after > 0 else math.inf

    def ranked(self) -> list:
        """Hypotheses best first (the refined one with its refined figure)."""
        rows = []
        for r in self.hypotheses:
            if (r.hypothesis.name == self.best.hypothesis.name and r.fitted
                    and r.mean_square_ratio != self.best.mean_square_ratio):
                r = HypothesisRow(r.hypothesis, self.best.mean_square_ratio, dict(self.best.ratios),
                                  r.evaluations + self.best.evaluations, self.best.converged,
                                  True, r.note + "; then refined from there", r.step_sensitive)
            rows.append(r)
        return sorted(rows, key=lambda r: r.mean_square_ratio)

    def undetermined(self) -> list:
        """Names of the estimates the figures cannot determine."""
        return [e.name for e in self.estimates if not e.determined]

    # -- text --------------------------------------------------------------------------------
    def summary_line(self) -> str:
        """One line: best hypothesis, the reduction, converged or not."""
        head = (f"best hypothesis {self.best.hypothesis.name}: mean over panels of "
                f"(rms / reading uncertainty)^2 {_g(self.msr_before)} (stated) -> "
                f"{_g(self.msr_after)} (fitted), {_g(self.reduction, 3)}x lower")
        sc = self.step_check
        if sc.get("step_sensitive"):
            head += (f"; it rests on the integration error of {sc['integrator']} at "
                     f"{sc['dt']:g} s: at half the step the same constants give "
                     f"{_g(sc['msr_half'])}")
        if not self.converged:
            head += (f"; the fit did NOT converge in {self.best.evaluations} evaluations "
                     f"({self.best.message}); the best point found is reported")
        return head

    def to_text(self) -> str:
        """The whole report as aligned plain text."""
        lines = [f"dsclab fit: scenario {self.scenario.name!r}, "
                 f"{len(self.hypotheses)} hypotheses, {len(self.parameters)} free parameters, "
                 f"{self.seconds:.0f} s", self.summary_line(), "",
                 "per panel, rms / reading uncertainty (both scenarios re-simulated by "
                 "dsclab simulate, compared as in dsclab paper):"]
        w = max(len(v.panel) for v in self.verdicts)
        lines.append(f"  {'panel':<{w}}  {'stated':>8}  {'fitted':>8}  verdict")
        for v in self.verdicts:
            lines.append(f"  {v.panel:<{w}}  {_g(v.before):>8}  {_g(v.after):>8}  {v.describe()}")
        if self.after is None:
            lines.append(f"  (the fitted scenario did not run: {self.after_note})")
        sc = self.step_check
        if "msr_half" in sc:
            lines.append(f"  the fitted constants at half the step ({sc['integrator']}, "
                         f"{sc['dt_half']:g} s): mean square ratio {_g(sc['msr_half'])} against "
                         f"{_g(sc['msr'])} at {sc['dt']:g} s; "
                         + ("the fit rests on the integration error of its step"
                            if sc["step_sensitive"] else "the fit does not depend on the step"))
        if "max_u_fitted" in sc:
            lines.append(f"  peak |u|: {_g(sc['max_u_stated'])} V (stated), "
                         f"{_g(sc['max_u_fitted'])} V (fitted)"
                         + (f", {_g(sc['max_u_half'])} V (fitted, half the step)"
                            if "max_u_half" in sc else ""))
        expl = sum(v.explained for v in self.verdicts)
        lines += [f"  {expl} of {len(self.verdicts)} panels explained within {FLAG_RATIO:g}x "
                  "the reading uncertainty", "",
                  "hypotheses, ranked by the mean square ratio after their own fit:"]
        rows = self.ranked()
        wn = max(len(r.hypothesis.name) for r in rows)
        lines.append(f"  {'rank':>4}  {'name':<{wn}}  {'integrator':<10}  {'dt (s)':>8}  "
                     f"{'disturbance':<11}  {'mean sq.':>9}  {'evals':>5}  note")
        for k, r in enumerate(rows, 1):
            h = r.hypothesis
            dist = f"held {h.hold:g} s" if h.disturbance else "off"
            note = r.note + ("; REJECTED: rests on the integration error of its step (worse "
                             "at half the step)" if r.step_sensitive else "")
            lines.append(f"  {k:>4}  {h.name:<{wn}}  {h.integrator:<10}  {h.dt:>8g}  {dist:<11}"
                         f"  {_g(r.mean_square_ratio):>9}  {r.evaluations:>5}  {note}")
        ident = self.identifiability
        lines += ["", f"estimates (95 % intervals from J^T W J with the reading errors as "
                      f"2-sigma, scaled by the reduced chi^2 = {_g(ident.reduced_chi2)}; "
                      "optimistic, the reading errors are correlated):"]
        wl = max(len(e.label) for e in self.estimates)
        lines.append(f"  {'parameter':<{wl}}  {'stated':>11}  {'fitted':>11}  {'± 95 %':>10}  "
                     "determined")
        for e in self.estimates:
            det = "yes" if e.determined else ("at its bound" if e.at_bound else "no")
            unit = f" {e.unit}" if e.unit else ""
            lines.append(f"  {e.label:<{wl}}  {e.stated:>11.5g}  {e.value:>11.5g}  "
                         f"{_g(e.half_width, 3):>10}  {det}{unit}")
        und = self.undetermined()
        lines.append("not determined by the figures: " + (", ".join(und) if und else "none"))
        sv = ident.singular_values
        lines.append(f"singular values of the scaled Jacobian: largest {_g(sv[0], 3)}, smallest "
                     f"{_g(sv[-1], 3)} (ratio {_g(sv[-1] / sv[0], 3)}), rank {ident.rank} of "
                     f"{len(sv)}")
        corr = ident.strongest_correlations(5)
        if corr:
            lines.append("strongest correlations: " + ", ".join(
                f"{a}~{b} {c:+.3f}" for a, b, c in corr))
        lines.append(f"starts of {self.refined[0].hypothesis.name} (seed "
                     f"{self.options.get('seed')}): " + "; ".join(
            f"{s.start_cost:.4g} -> {s.cost:.4g} in {s.evaluations} evaluations"
            + ("" if s.converged else " (budget)") for s in self.refined))
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """JSON-ready: every number above, the estimates and the fitted scenario's name."""
        ident = self.identifiability
        return {
            "scenario": self.scenario.name, "fitted_scenario": self.fitted.name,
            "best_hypothesis": self.best.hypothesis.to_dict(), "converged": self.converged,
            "message": self.best.message,
            "mean_square_ratio": {"stated": _num(self.msr_before), "fitted": _num(self.msr_after),
                                  "reduction": _num(self.reduction)},
            "panels": [v.to_dict() for v in self.verdicts],
            "hypotheses": [r.to_dict() for r in self.ranked()],
            "estimates": [e.to_dict() for e in self.estimates],
            "undetermined": self.undetermined(),
            "identifiability": {
                "names": list(ident.names),
                "singular_values": [float(v) for v in ident.singular_values],
                "correlation": [[_num(float(c)) for c in row] for row in ident.correlation],
                "reduced_chi2": ident.reduced_chi2, "rank": ident.rank},
            "refinement": [{"start_cost": s.start_cost, "cost": s.cost,
                            "evaluations": s.evaluations, "jacobians": s.jacobians,
                            "converged": s.converged, "seconds": s.seconds}
                           for s in self.refined],
            "seconds": self.seconds, "options": {k: _num(v) if not isinstance(v, dict) else v
                                                 for k, v in self.options.items()},
            "after_note": self.after_note,
            "step_check": {k: _num(v) for k, v in self.step_check.items()},
        }

    def save(self, out: str | Path, *, force: bool = False, figures: bool = True) -> dict:
        """Write :data:`OUTPUT_FILES` into the directory ``out``; returns name → path."""
        out = prepare_output_dir(out, force=force, owned=OUTPUT_FILES, what="a fit")
        files = {n: out / n for n in OUTPUT_FILES[:3]}
        self.fitted.to_toml(files["paper-fitted.toml"])
        files["fit.txt"].write_text(self.to_text() + "\n", encoding="utf-8")
        files["fit.json"].write_text(json.dumps(self.to_dict(), indent=2) + "\n",
                                     encoding="utf-8")
        if figures and self.traces[0] is not None:
            from .figures import overlay_fig2, overlay_fig3
            files["fit_fig2.png"] = overlay_fig2(self.traces, out / "fit_fig2.png")
            files["fit_fig3.png"] = overlay_fig3(self.traces, out / "fit_fig3.png")
        return files
