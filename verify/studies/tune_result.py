"""The result of ``dsclab tune``: stated vs tuned gains, history, validation, files.

Examples
--------
>>> v = Validation(0, (3,), {"rms_pos_own": 0.06, "max_u_own": 26.3},
...                {"rms_pos_own": 0.03, "max_u_own": 25.0}, 0.5)
>>> v.factor
0.5
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ...design.outdir import prepare_output_dir

__all__ = ["HistoryEntry", "StartOutcome", "TuneResult", "Validation"]


@dataclass(frozen=True)
class HistoryEntry:
    """One evaluated point: start, iteration, objective, step (max |Δ ln g|), accepted, max |u|."""

    start: int
    iteration: int
    objective: float
    step: float
    accepted: bool
    max_u: float


@dataclass(frozen=True)
class StartOutcome:
    """One start of the optimizer: where it began and ended, and why it stopped.

    ``gains_after`` is None when the start was infeasible.
    """

    start: int
    gains_before: dict
    gains_after: dict | None
    objective_before: float
    objective_after: float
    iterations: int
    status: str
    max_u_before: float
    max_u_after: float


@dataclass(frozen=True)
class Validation:
    """Re-simulation of both gain sets with the scenario's own seed and with fresh seeds.

    ``stated``, ``tuned``: ``rms_pos_own``, ``max_u_own``, ``objective_own`` (own seed), and
    with fresh seeds ``rms_pos_mean``, ``rms_pos_std``, ``max_u_mean``, ``max_u_std``,
    ``max_u_max``, ``diverged``.  ``factor`` = tuned / stated rms position error, own seed.
    """

    own_seed: int
    fresh_seeds: tuple
    stated: dict
    tuned: dict
    factor: float


def _num(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


@dataclass(frozen=True)
class TuneResult:
    """What :func:`~dsclab.verify.studies.tune.tune` found.

    Attributes
    ----------
    gains_before, gains_after : dict
        The stated and the tuned gains (all 17).
    objective_before, objective_after : float
        The training objective (mean over ``train_seeds``) at both.
    history : tuple of HistoryEntry
        Every evaluated point, per start and iteration.
    starts : tuple of StartOutcome
    constraints : dict
        u_max, the tuned point's max |u| on the training seeds and its u(0) spike,
        the τ floor, the box factor, the gains ending on a bound.
    validation : Validation
    wall_seconds : float
    tuned_scenario : Scenario
        ``"<name>-tuned"``.
    """

    scenario: str
    vary: tuple
    objective: str
    energy_weight: float
    t0: float
    train_seeds: tuple
    validation_seeds: tuple
    own_seed: int
    gains_before: dict
    gains_after: dict
    objective_before: float
    objective_after: float
    history: tuple
    starts: tuple
    constraints: dict
    validation: Validation
    wall_seconds: float
    runs: int
    gradients: int
    tuned_scenario: Any = field(repr=False, compare=False, default=None)
    base_scenario: Any = field(repr=False, compare=False, default=None)

    @property
    def factor(self) -> float:
        """Tuned / stated rms position error re-simulated with the scenario's own seed."""
        return self.validation.factor

    def sign_conditions(self) -> list[dict]:
        """Theorem 1's sign conditions of (39) (k2 > 1, k3 > 1, …) at the tuned gains:
        ``{"condition", "value", "holds"}`` each (a broken one: the theorem says nothing)."""
        from .guarantee import SIGN_CONDITIONS
        G = self.tuned_scenario.gains if self.tuned_scenario is not None else None
        if G is None:
            return []
        return [{"condition": c, "value": float(f(G)), "holds": bool(f(G) > 0)}
                for c, f in SIGN_CONDITIONS]

    def table(self) -> str:
        """The stated vs tuned gains, the objective, the validation, the cost."""
        v = self.validation
        lines = [f"dsclab tune: scenario {self.scenario!r}, objective {self.objective}"
                 + (f" + {self.energy_weight:g} energy" if self.energy_weight else "")
                 + f" after t0 = {self.t0:g} s, training seeds "
                 + ", ".join(map(str, self.train_seeds)), "",
                 f"{'gain':<8}{'stated':>12}{'tuned':>12}{'ratio':>9}"]
        for name in self.vary:
            a, b = self.gains_before[name], self.gains_after[name]
            lines.append(f"{name:<8}{a:>12.5g}{b:>12.5g}{b / a:>9.3f}")
        lines += ["", f"objective (training seeds): {self.objective_before:.5g} -> "
                      f"{self.objective_after:.5g} ({self.objective_after / self.objective_before:.3f}x)"]
        st, tu = v.stated, v.tuned
        lines += [f"re-simulated with the scenario's seed ({v.own_seed}, not used for training):",
                  f"  rms position error {st['rms_pos_own']:.5g} m -> {tu['rms_pos_own']:.5g} m: "
                  f"factor {v.factor:.3f}",
                  f"  max|u| {st['max_u_own']:.4g} V -> {tu['max_u_own']:.4g} V "
                  f"(u_max = {self.constraints['u_max']:.4g} V: "
                  f"{'respected' if tu['max_u_own'] <= self.constraints['u_max'] else 'EXCEEDED'})"]
        if v.fresh_seeds:
            lines += [f"fresh seeds {', '.join(map(str, v.fresh_seeds))} (mean ± std):"]
            for label, e in (("stated", st), ("tuned", tu)):
                lines.append(f"  {label:<7} rms position error {e['rms_pos_mean']:.5g} ± "
                             f"{e['rms_pos_std']:.2g} m, max|u| {e['max_u_mean']:.4g} ± "
                             f"{e['max_u_std']:.2g} V (max {e['max_u_max']:.4g} V)"
                             + (f", {e['diverged']} diverged" if e["diverged"] else "")
                             + (f", {e['over_u_max']} of {len(v.fresh_seeds)} above u_max"
                                if e.get("over_u_max") else ""))
        c = self.constraints
        bound = c["at_lower_bound"] + c["at_upper_bound"]
        lines += ["", f"constraints: max|u| <= {c['u_max']:.4g} V on every training run (tuned: "
                      f"{c['max_u_train']:.4g} V; u(0) spike {c['spike_u0']:.4g} V; later peaks "
                      f"<= {1 - c['peak_margin']:.2f} u_max: {c['later_peak_train']:.4g} V), "
                      "tau2, tau3 >= "
                      f"{c['tau_floor']:.3g} s, box x/÷ {c['bounds_factor']:g}"
                  + (f"; on a bound: {', '.join(bound)}" if bound else ""), "starts:"]
        for o in self.starts:
            lines.append(f"  {o.start}: {o.objective_before:.5g} -> {o.objective_after:.5g} in "
                         f"{o.iterations} iterations ({o.status})")
        lines.append(f"wall time {self.wall_seconds:.1f} s ({self.runs} runs, {self.gradients} "
                     "gradients)")
        return "\n".join(lines)

    def report(self) -> str:
        """Same as :meth:`table`."""
        return self.table()

    def to_dict(self) -> dict:
        """JSON-ready: every number above."""
        v = self.validation
        return {"scenario": self.scenario, "vary": list(self.vary), "objective": self.objective,
                "energy_weight": self.energy_weight, "t0": self.t0,
                "train_seeds": list(self.train_seeds), "own_seed": self.own_seed,
                "gains_before": self.gains_before, "gains_after": self.gains_after,
                "objective_before": self.objective_before,
                "objective_after": self.objective_after, "factor": _num(v.factor),
                "validation": {"own_seed": v.own_seed, "fresh_seeds": list(v.fresh_seeds),
                               "stated": {k: _num(x) for k, x in v.stated.items()},
                               "tuned": {k: _num(x) for k, x in v.tuned.items()}},
                "constraints": {k: _num(x) for k, x in self.constraints.items()},
                "starts": [{"start": o.start, "gains_before": o.gains_before,
                            "gains_after": o.gains_after,
                            "objective_before": _num(o.objective_before),
                            "objective_after": _num(o.objective_after),
                            "iterations": o.iterations, "status": o.status,
                            "max_u_before": _num(o.max_u_before),
                            "max_u_after": _num(o.max_u_after)} for o in self.starts],
                "history": [{"start": h.start, "iteration": h.iteration,
                             "objective": _num(h.objective), "step": h.step,
                             "accepted": bool(h.accepted), "max_u": _num(h.max_u)}
                            for h in self.history],
                "wall_seconds": self.wall_seconds, "runs": self.runs,
                "gradients": self.gradients, "sign_conditions": self.sign_conditions(),
                "tuned_scenario": self.tuned_scenario.name
                if self.tuned_scenario is not None else None}

    def save(self, out: str | Path, *, figures: bool = True) -> dict[str, Path]:
        """Write tuned.toml, tune.txt, tune.json, convergence.png and before_after.png to ``out``."""
        from .tune_figures import before_after, convergence
        out = prepare_output_dir(out)
        files = {"tuned.toml": out / "tuned.toml", "tune.txt": out / "tune.txt",
                 "tune.json": out / "tune.json"}
        self.tuned_scenario.to_toml(files["tuned.toml"])
        files["tune.txt"].write_text(self.table() + "\n", encoding="utf-8")
        files["tune.json"].write_text(json.dumps(self.to_dict(), indent=2) + "\n",
                                      encoding="utf-8")
        if figures:
            files["convergence.png"] = convergence(self, out / "convergence.png")
            files["before_after.png"] = before_after(self.base_scenario, self.tuned_scenario,
                                                     out / "before_after.png")
        return files
