"""``dsclab tune --certified``: gains for which Theorem 1's guarantee is non-vacuous, or why none exist.

Theorem 1 covers a run when a level μ exists with V(0) ≤ μ < μ* and
2ζ(μ − V_p) > ε on V = μ (:func:`~dsclab.verify.studies.theorem1.theorem1_for_scenario`).
Of these, one condition does not depend on the gains: when the reference speed
v_r reaches 0 (the paper's schedule starts at v_r(0) = 0), μ − V_p reaches 0 on
V = μ and no gain can make the run covered.  The gain-dependent conditions are
closed-form in the gains and the initial signals:

- V(0) < μ* = 1/(2 r k1² max v_r²) (the ã_j²/(2γ_j) terms and the initial
  surfaces S1, S2, S3 through k1..k5);
- ζ_max > 0 and 2 ζ_max (μ* − V_p) > ε_min, with ζ_max the min of (39)'s entries
  (r k2*, (r/R) k3*, M_m k4*, k5*/L_a,M, τ2*, τ3*, σ_jγ_j/2, 1) and
  ε_min = (δ1² + δ2² + Σ σ_j a_j²)/2 (μ − V_p = μ when v_r reaches 0: the
  condition on the gains alone).

:func:`tune_certified` searches the wide box :data:`WIDE_BOX` (γ and σ over
decades) for gains meeting both with a factor :data:`MARGIN` to spare, and
among those the one closest (in log distance) to the stated gains: the smallest
change that makes Theorem 1 say something.  The conditions are evaluated with the study's own lambdified formulas
(:func:`~dsclab.verify.studies.theorem1.constants`,
:func:`~dsclab.verify.studies.theorem1.v0_terms`), minimized by
scipy's bounded Powell method (no gradient: the objective has kinks where a
condition becomes active), multi-start; the result is then judged by
:func:`~dsclab.verify.studies.theorem1.theorem1_for_scenario` itself and
re-simulated (rms position error, max |u|) to show what the guarantee costs.

Examples
--------
>>> from dsclab.design.scenario import Scenario
>>> res = tune_certified(Scenario.paper(), starts=2, simulate=False)
>>> res.covered_after, any('v_r' in r for r in res.gain_independent)
(False, True)
>>> res.conditions_after['V0'] < res.conditions_after['mu_star']
True
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ...design.outdir import prepare_output_dir
from ...design.params import Gains
from ...design.scenario import Scenario
from .theorem1 import constants, mu_minus_vp, theorem1_for_scenario, v0_terms

__all__ = [
    "MARGIN",
    "WIDE_BOX",
    "CertifiedResult",
    "certified_conditions",
    "shifted_reference",
    "tune_certified",
]

#: The box of the certified search: (low, high) per gain, absolute; the surface gains and
#: filter constants ×/÷ 10 of the scenario's value instead (see :func:`_box`).
WIDE_BOX = {"gamma": (1e-12, 1e6), "sigma": (1e-9, 1e2), "delta": (1e-4, 10.0),
            "tau": (None, 1.0), "k_factor": 10.0}
#: Each gain-dependent condition must hold by this factor (V(0)·MARGIN < μ*, ε·MARGIN < 2ζ(μ* − V_p)).
MARGIN = 2.0


class _Fast:
    """The gain-dependent conditions of Theorem 1 at given gains (theorem1's compiled formulas:
    ``constants``, ``v0_terms``, ``mu_minus_vp``)."""

    def __init__(self, scenario: Scenario):
        self.scenario = scenario

    def conditions(self, gains: np.ndarray) -> dict:
        """V0, μ*, ζ_max, ε_min and the margin 2ζ(μ* − V_p) at the 17 gains."""
        G = Gains(**dict(zip(Gains.names(), map(float, gains))))
        s = self.scenario.replace(gains=G)
        c = constants(s)
        V0 = math.fsum(t.value for t in v0_terms(s, c))
        mu, zeta, eps = c.mu_star, min(v for _, v in c.zeta_entries), c.epsilon_min
        mvp = (mu if (c.v_min <= 0 or not math.isfinite(mu)) else
               mu_minus_vp(math.nextafter(mu, 0.0), k1v=G.k1, r_=c.r, v_min=c.v_min))
        return {"V0": V0, "mu_star": mu, "zeta_max": zeta, "epsilon_min": eps,
                "two_zeta_mu_minus_vp": 2 * zeta * mvp if math.isfinite(mvp) else math.inf}

    def deficiency(self, gains: np.ndarray, margin: float = MARGIN) -> float:
        """Σ of the log-shortfalls of the conditions (0 when both hold by ``margin``)."""
        c = self.conditions(gains)
        d = max(0.0, math.log(c["V0"] * margin / c["mu_star"])) if math.isfinite(c["mu_star"]) else 0.0
        if c["zeta_max"] <= 0:
            return d + 50.0 + 10.0 * (-c["zeta_max"])
        if math.isfinite(c["two_zeta_mu_minus_vp"]):
            d += max(0.0, math.log(c["epsilon_min"] * margin / c["two_zeta_mu_minus_vp"]))
        return d


def certified_conditions(scenario: Scenario) -> dict:
    """The gain-dependent conditions at ``scenario``'s gains (see the module docstring).

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> c = certified_conditions(Scenario.paper())
    >>> f"{c['V0']:.3g}", c['zeta_max'] < 1e-12
    ('1.22e+12', True)
    """
    return _Fast(scenario).conditions(np.asarray(scenario.gains.vector(), dtype=float))


def shifted_reference(scenario: Scenario, shift: float = 0.1) -> Scenario:
    """``scenario`` with every segment's v_r raised by ``shift`` (m/s): v_r ≥ shift on the paper's schedule.

    Named ``"<name>-vr+<shift>"``; a reference whose speed stays away from 0, so that
    μ − V_p does not reach 0 and Theorem 1 can cover the run.

    Examples
    --------
    >>> from dsclab.verify.studies.theorem1 import reference_speed_range
    >>> s = shifted_reference(Scenario.paper())
    >>> s.name, [round(v, 12) for v in reference_speed_range(s)]
    ('paper-vr+0.1', [0.1, 0.6])
    """
    import dataclasses

    from ...design.paths import require_segments
    require_segments(scenario.reference, "the certified tuning (tune --certified)")
    segs = tuple(dataclasses.replace(g, v_offset=g.v_offset + shift)
                 for g in scenario.reference.segments)
    return scenario.replace(name=f"{scenario.name}-vr+{shift:g}",
                            reference=dataclasses.replace(scenario.reference, segments=segs))


def _structured_start(scenario: Scenario, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The start the conditions' structure suggests: V(0) falls as 1/γ_j, ε as σ_j and δ², μ* as 1/k1².

    γ_j = 10⁴, σ_j = 10⁻⁶ (σ_jγ_j/2 = 5·10⁻³), δ1 = δ2 = 10⁻³, k1 at its lower bound, the
    rest as stated (each clipped to the box).
    """
    x = np.log(np.asarray(scenario.gains.vector(), dtype=float))
    for j, name in enumerate(Gains.names()):
        if name.startswith("gamma"):
            x[j] = math.log(1e4)
        elif name.startswith("sigma"):
            x[j] = math.log(1e-6)
        elif name.startswith("delta"):
            x[j] = math.log(1e-3)
        elif name == "k1":
            x[j] = lo[j]
    return np.clip(x, lo, hi)


def _box(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """ln(low), ln(high) per gain of :data:`WIDE_BOX`."""
    from .tune import tau_floor
    lo, hi = [], []
    for name, v in scenario.gains.to_dict().items():
        if name.startswith(("gamma", "sigma", "delta")):
            a, b = WIDE_BOX[name.rstrip("1234")]
        elif name.startswith("tau"):
            a, b = tau_floor(scenario.simulation.dt), WIDE_BOX["tau"][1]
        else:
            a, b = v / WIDE_BOX["k_factor"], v * WIDE_BOX["k_factor"]
        lo.append(math.log(min(a, v)))
        hi.append(math.log(max(b, v)))
    return np.array(lo), np.array(hi)


@dataclass(frozen=True)
class CertifiedResult:
    """What :func:`tune_certified` found: the conditions, Theorem 1's verdicts, the cost."""

    scenario: str
    gains_before: dict
    gains_after: dict
    conditions_before: dict
    conditions_after: dict
    deficiency_after: float
    covered_before: bool
    covered_after: bool
    reasons_after: tuple
    gain_independent: tuple
    mu_range_after: tuple | None
    performance: dict
    starts: int
    wall_seconds: float
    tuned_scenario: Any = field(repr=False, compare=False, default=None)

    @property
    def found(self) -> bool:
        """Whether the gain-dependent conditions hold (by :data:`MARGIN`) at the tuned gains."""
        return self.deficiency_after == 0.0

    def report(self) -> str:
        """The verdict, the conditions before/after, the changed gains and the cost."""
        cb, ca_ = self.conditions_before, self.conditions_after
        lines = [f"dsclab tune --certified: scenario {self.scenario!r}", ""]
        if self.covered_after:
            lines.append(f"found gains for which Theorem 1 is non-vacuous: a level mu in "
                         f"[{self.mu_range_after[0]:.4g}, {self.mu_range_after[1]:.4g}) covers "
                         f"V(0) = {ca_['V0']:.4g}")
        elif self.gain_independent:
            lines.append("no gains in the box make Theorem 1 cover this run, whatever the gains: "
                         + "; ".join(self.gain_independent))
            lines.append("best gains for the gain-dependent conditions (V(0) < mu*, "
                         "2 zeta (mu* - V_p) > epsilon): "
                         + ("both hold" if self.found else
                            f"not met (log-shortfall {self.deficiency_after:.3g})"))
        else:
            lines.append("no gains found in the box for which Theorem 1 covers this run: "
                         + "; ".join(self.reasons_after))
        lines += ["", f"{'condition':<26}{'stated':>12}{'tuned':>12}"]
        for key, label in (("V0", "V(0)"), ("mu_star", "mu*"), ("zeta_max", "zeta_max"),
                           ("epsilon_min", "epsilon_min"),
                           ("two_zeta_mu_minus_vp", "2 zeta (mu* - V_p)")):
            lines.append(f"{label:<26}{cb[key]:>12.4g}{ca_[key]:>12.4g}")
        lines += ["", f"{'gain':<8}{'stated':>12}{'tuned':>12}"]
        for k, v in self.gains_before.items():
            if not math.isclose(v, self.gains_after[k], rel_tol=1e-9):
                lines.append(f"{k:<8}{v:>12.4g}{self.gains_after[k]:>12.4g}")
        p = self.performance
        if p:
            lines += ["", f"cost in simulated performance (scenario seed "
                          f"{p['seed']}, rms after {p['t0']:g} s):"]
            for label in ("stated", "tuned"):
                e = p[label]
                lines.append(f"  {label:<7} " + (
                    f"diverged at t = {e['diverged_time']:g} s" if e["diverged"] else
                    f"rms position error {e['rms_pos']:.5g} m, max|u| {e['max_u']:.4g} V"))
            for group, e in p.get("groups", {}).items():
                lines.append(f"  stated gains with only the tuned {group}: " + (
                    f"diverged at t = {e['diverged_time']:g} s" if e["diverged"] else
                    f"rms position error {e['rms_pos']:.5g} m, max|u| {e['max_u']:.4g} V"))
        lines.append(f"wall time {self.wall_seconds:.1f} s ({self.starts} starts)")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        def num(d):
            return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                    for k, v in d.items()}
        return {"scenario": self.scenario, "gains_before": self.gains_before,
                "gains_after": self.gains_after, "conditions_before": num(self.conditions_before),
                "conditions_after": num(self.conditions_after), "found": self.found,
                "deficiency_after": self.deficiency_after, "covered_before": self.covered_before,
                "covered_after": self.covered_after, "reasons_after": list(self.reasons_after),
                "gain_independent": list(self.gain_independent),
                "mu_range_after": None if self.mu_range_after is None else list(self.mu_range_after),
                "performance": self.performance, "margin": MARGIN,
                "box": {k: v for k, v in WIDE_BOX.items()}, "starts": self.starts,
                "wall_seconds": self.wall_seconds}

    def save(self, out: str | Path) -> dict[str, Path]:
        """Write tuned.toml (the certified gains), tune.txt and tune.json to ``out``."""
        out = prepare_output_dir(out)
        files = {"tuned.toml": out / "tuned.toml", "tune.txt": out / "tune.txt",
                 "tune.json": out / "tune.json"}
        self.tuned_scenario.to_toml(files["tuned.toml"])
        files["tune.txt"].write_text(self.report() + "\n", encoding="utf-8")
        files["tune.json"].write_text(json.dumps(self.to_dict(), indent=2) + "\n",
                                      encoding="utf-8")
        return files


def tune_certified(scenario: Scenario, *, starts: int = 3, seed: int = 0, simulate: bool = True,
                   progress: bool = False, max_evals: int = 4000) -> CertifiedResult:
    """Gains in :data:`WIDE_BOX` for which Theorem 1 says something (module docstring).

    Parameters
    ----------
    starts
        The stated gains, the structured start of :func:`_structured_start`, and
        ``starts − 2`` seeded random points of the box.
    simulate
        Re-simulate both gain sets with the scenario's seed (rms position error, max |u|).
    """
    from scipy.optimize import minimize

    wall = time.perf_counter()
    fast = _Fast(scenario)
    x0 = np.log(np.asarray(scenario.gains.vector(), dtype=float))
    lo, hi = _box(scenario)

    def J(x):
        x = np.clip(x, lo, hi)
        return 100.0 * fast.deficiency(np.exp(x)) + float(np.mean((x - x0) ** 2))

    rng = np.random.default_rng(seed)
    points = [x0] + ([_structured_start(scenario, lo, hi)] if starts >= 2 else [])
    points += [rng.uniform(lo, hi) for _ in range(max(0, starts - 2))]
    ends = []
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(points), unit="start", desc="tune --certified", leave=False)
    try:
        for p in points:
            res = minimize(J, p, method="Powell", bounds=list(zip(lo, hi)),
                           options={"maxfev": max_evals, "xtol": 1e-6, "ftol": 1e-10})
            ends.append(np.clip(res.x, lo, hi))
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    cands = [scenario.replace(name=f"{scenario.name}-certified",
                              gains=Gains(**dict(zip(Gains.names(), map(float, np.exp(x))))),
                              description=f"{scenario.name} with gains from dsclab tune "
                                          "--certified") for x in ends]
    # the end points that meet the conditions first; among them the best simulated one
    # (a run that diverges last), then the closest to the stated gains
    rank = [(fast.deficiency(np.exp(x)) > 0, J(x)) for x in ends]
    if simulate:
        rows = _rows(scenario, cands)
        rank = [(d, row["diverged"] != 0, 0.0 if row["diverged"] else position_error_of(row), j)
                for (d, j), row in zip(rank, rows)]
    k = min(range(len(ends)), key=lambda i: rank[i])
    best, tuned = ends[k], cands[k]
    gains_after = np.exp(best)
    G = tuned.gains
    rep0 = theorem1_for_scenario(scenario)
    rep1 = theorem1_for_scenario(tuned)
    independent = tuple(r for r in rep1.reasons if "v_r" in r or "controller kind" in r
                        or "adaptation" in r)
    v_r0 = float(np.asarray(scenario.reference.evaluate(0.0), dtype=float).ravel()[0])
    if any("v_r" in r for r in independent) and v_r0 == 0.0:
        independent = ("the reference starts at v_r(0) = 0, so min_t v_r = 0 (gain-independent)",
                       ) + independent
    perf = _performance(scenario, tuned) if simulate else {}
    return CertifiedResult(scenario.name, scenario.gains.to_dict(), G.to_dict(),
                           fast.conditions(np.exp(x0)), fast.conditions(gains_after),
                           float(fast.deficiency(gains_after)), rep0.covered, rep1.covered,
                           tuple(rep1.reasons), independent, rep1.mu_range, perf, len(points),
                           time.perf_counter() - wall, tuned)


def _rows(stated: Scenario, scenarios: list) -> list:
    from ..sim.batch import BatchRunner
    from ..sim.metrics import MetricOptions
    from .sensitivity.common import check_batchable
    check_batchable(stated)
    return BatchRunner.for_scenario(stated).evaluate(
        list(scenarios), options=MetricOptions(max_abs=stated.simulation.max_abs))


def position_error_of(row) -> float:
    from ..sim.metrics import position_error
    return position_error(row)


_GROUPS = {"k1..k5": ("k1", "k2", "k3", "k4", "k5"),
           "gamma1..gamma4": ("gamma1", "gamma2", "gamma3", "gamma4"),
           "sigma1..sigma4": ("sigma1", "sigma2", "sigma3", "sigma4"),
           "tau2, tau3": ("tau2", "tau3"), "delta1, delta2": ("delta1", "delta2")}


def _performance(stated: Scenario, tuned: Scenario) -> dict:
    """rms position error and max |u| of both gain sets with the scenario's seed.

    When the tuned run diverges, also the stated gains with one group of tuned gains at a
    time (``groups``: which change alone makes the run diverge).
    """
    from ..sim.metrics import MetricOptions
    rows = _rows(stated, [stated, tuned])
    out = {"seed": stated.disturbance.seed, "t0": MetricOptions().t0}
    for label, row in zip(("stated", "tuned"), rows):
        out[label] = _perf_row(row)
    if out["tuned"]["diverged"]:
        after = tuned.gains.to_dict()
        variants = [stated.replace(gains=stated.gains.replace(**{k: after[k] for k in names}))
                    for names in _GROUPS.values()]
        out["groups"] = {g: _perf_row(r) for g, r in zip(_GROUPS, _rows(stated, variants))}
    return out


def _perf_row(row) -> dict:
    d = bool(row["diverged"])
    return {"diverged": d, "rms_pos": None if d else position_error_of(row),
            "max_u": None if d else float(row["max_u"]),
            "diverged_time": float(row["diverged_time"]) if d else None}
