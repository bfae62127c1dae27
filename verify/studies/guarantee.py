"""Theorem 1 in numbers: what (39) guarantees for a scenario's gains, and the bound against the run.

From the gains and physical parameters (:func:`~dsclab.verify.studies.theorem1.constants`):
ζ's entries of (39), ε, M_m, L_a,M and the sign conditions; p1 = sup‖Ξ1‖ on A1 and
p2 = sup‖Ξ2‖ on A2 at a level μ by multi-start IPOPT
(:mod:`~dsclab.verify.studies.guarantee_sets`, numeric lower bounds); the δ3/δ4 split of
(39) chosen to maximize the margin 2ζ·min(μ − V_p) − ε:

    1/τ2 = 3/4 + p1²/(2δ3) + τ2*,  1/τ3 = 1/2 + p2²/(2δ4) + τ3*,  ε = ε0 + δ3/2 + δ4/2,

so for a target ζ = z the cheapest δ3 = p1²/(2(c2 − z)), δ4 = p2²/(2(c3 − z)) (c2 = 1/τ2 − 3/4,
c3 = 1/τ3 − 1/2) and the margin 2mz − ε0 − p1²/(4(c2 − z)) − p2²/(4(c3 − z)) is concave in z:
its maximum is found by bisection on its derivative.  Then V(0), whether a level μ exists with
V(0) ≤ μ < μ* and a positive margin, the ultimate level (where 2ζ·min(V − V_p) = ε), the bounds
on S11, S12, S13, S̄13 and the position error it implies and the time to reach it
(the comparison equation V̇ = −2ζ·min(V − V_p) + ε from V(0)); and the bound against the
run (:mod:`~dsclab.verify.studies.guarantee_run`).

Examples
--------
>>> best_split(z_cap=0.5, c2=10.0, c3=10.0, eps0=0.1, p1=0.0, p2=0.0, m=1.0).zeta
0.5
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...design.scenario import Scenario
from ...symbolic.checking import Verdict
from .guarantee_run import RunMargin, lyapunov_along, run_margin
from .guarantee_sets import PBound, sup_xi
from .theorem1 import Theorem1Report, mu_minus_vp, theorem1_for_scenario

__all__ = [
    "SIGN_CONDITIONS",
    "Guarantee",
    "Level",
    "Split",
    "best_split",
    "evaluate_level",
    "guarantee",
    "time_to_reach",
    "ultimate_level",
]

#: The sign conditions of (39): what each k_i*, τ_i* > 0 means for the gains.
SIGN_CONDITIONS = (("k2 > 1", lambda G: G.k2 - 1), ("k3 > 1", lambda G: G.k3 - 1),
                   ("k4 > 7/4", lambda G: G.k4 - 7 / 4), ("k5 > 1/2", lambda G: G.k5 - 1 / 2),
                   ("tau2* > 0 (1/tau2 > 3/4)", lambda G: 1 / G.tau2 - 3 / 4),
                   ("tau3* > 0 (1/tau3 > 1/2)", lambda G: 1 / G.tau3 - 1 / 2))


@dataclass(frozen=True)
class Split:
    """The δ3/δ4 split of (39) at one level: ζ, ε and the margin 2ζm − ε (m = min(μ − V_p))."""

    zeta: float
    epsilon: float
    delta3: float
    delta4: float
    margin: float

    def to_dict(self) -> dict:
        return {k: getattr(self, k) for k in ("zeta", "epsilon", "delta3", "delta4", "margin")}


def best_split(*, z_cap: float, c2: float, c3: float, eps0: float, p1: float, p2: float,
               m: float) -> Split:
    """Maximize 2mz − ε0 − p1²/(4(c2 − z)) − p2²/(4(c3 − z)) over 0 < z ≤ z_cap.

    ``z_cap`` is the min of ζ's entries other than τ2*, τ3*; c2, c3 the suprema of τ2*, τ3*.

    Examples
    --------
    >>> s = best_split(z_cap=1.0, c2=2.0, c3=2.0, eps0=0.0, p1=1.0, p2=0.0, m=1.0)
    >>> round(s.zeta, 6), round(s.margin, 6)     # 2 − 1/(4(2 − z)²) = 0 at z = 2 − 1/√8
    (1.0, 1.75)
    """
    if not (math.isfinite(p1) and math.isfinite(p2)) or min(z_cap, c2, c3) <= 0:
        return Split(0.0, math.inf, math.inf, math.inf, -math.inf)
    top = min(z_cap, c2, c3)

    def deriv(z):
        return 2 * m - p1**2 / (4 * (c2 - z)**2) - p2**2 / (4 * (c3 - z)**2)

    def at(z):
        d3 = p1**2 / (2 * (c2 - z)) if p1 > 0 else 0.0
        d4 = p2**2 / (2 * (c3 - z)) if p2 > 0 else 0.0
        eps = eps0 + d3 / 2 + d4 / 2
        return Split(z, eps, d3, d4, 2 * m * z - eps)

    if top < min(c2, c3) and deriv(top) >= 0:
        return at(top)
    hi = top if top < min(c2, c3) else math.nextafter(top, 0.0)
    if deriv(0.0) <= 0:
        return at(0.0)
    lo = 0.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if deriv(mid) > 0 else (lo, mid)
    return at(lo)


def ultimate_level(*, zeta: float, eps: float, k1: float, r: float, v_min: float,
                   mu: float) -> float:
    """The level μ_ult ≤ μ with 2ζ·min(μ_ult − V_p) = ε (inf when none below ``mu``).

    Examples
    --------
    >>> round(ultimate_level(zeta=0.5, eps=1.0, k1=1e6, r=1e-30, v_min=1.0, mu=10.0), 6)
    1.0
    """
    def f(x):
        return 2 * zeta * mu_minus_vp(x, k1v=k1, r_=r, v_min=v_min) - eps

    if zeta <= 0 or f(mu) <= 0:
        return math.inf
    lo, hi = 0.0, mu
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if f(mid) <= 0 else (lo, mid)
    return hi


def time_to_reach(*, V0: float, target: float, zeta: float, eps: float, k1: float, r: float,
                  v_min: float) -> float:
    """Time for the comparison solution of V̇ = −2ζ·min(V − V_p) + ε to fall from V0 to target.

    Examples
    --------
    >>> round(time_to_reach(V0=math.e, target=1.0, zeta=0.5, eps=0.0, k1=1e6, r=1e-30,
    ...                     v_min=1.0), 4)       # V̇ = −V: one time constant
    1.0
    """
    from scipy.integrate import quad
    if V0 <= target:
        return 0.0

    def rate(lv):                        # dt/d(ln V)
        V = math.exp(lv)
        return V / (2 * zeta * mu_minus_vp(V, k1v=k1, r_=r, v_min=v_min) - eps)

    val, _ = quad(rate, math.log(target), math.log(V0), limit=200)
    return float(val)


@dataclass(frozen=True)
class Level:
    """Everything (39) gives at one level μ."""

    mu: float
    p1: PBound
    p2: PBound
    m: float                   # min(μ − V_p) on V = μ
    split: Split
    covers_V0: bool
    works: bool

    def to_dict(self) -> dict:
        return {"mu": self.mu, "p1": self.p1.to_dict(), "p2": self.p2.to_dict(),
                "min_mu_minus_Vp": self.m, "split": self.split.to_dict(),
                "covers_V0": self.covers_V0, "works": self.works}


@dataclass(frozen=True)
class Guarantee:
    """What Theorem 1 guarantees for one scenario, and how the run compares.

    Attributes
    ----------
    scenario
        Its name.
    theorem1
        The necessary conditions (:func:`~dsclab.verify.studies.theorem1.theorem1_for_scenario`).
    level
        The level μ the table reports (the chosen one, see ``mu_choice``); ``levels``
        every level tried by the existence search.
    verdict, reasons, condition
        REFUTED (no level works) or HOLDS_IF (a level works with the numeric p1, p2:
        the condition says how much larger the true sups may be).
    best
        The working level with the smallest ultimate bound, or None.
    ultimate
        dict of the ultimate bound at ``best`` (level, |S11|, |S12|, |S13|, |S̄13|,
        position error, time to reach), or None.
    run
        The run's V̇ margin (:class:`~dsclab.verify.studies.guarantee_run.RunMargin`) and
        the constants it was checked with.
    """

    scenario: str
    theorem1: Theorem1Report
    sign_conditions: tuple[tuple[str, float, bool], ...]
    level: Level
    mu_choice: str
    levels: tuple[Level, ...]
    verdict: Verdict
    reasons: tuple[str, ...]
    condition: str
    best: Level | None
    ultimate: dict | None
    run: RunMargin | None
    run_constants: dict
    observed: dict
    conservatism: float | None
    series: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def run_verdict(self) -> Verdict | None:
        """NUMERIC_ONLY when V̇ ≤ −2ζ(V − V_p) + ε holds at every sample of the run (sampled,
        not proven), REFUTED when it fails somewhere, None without a run."""
        if self.run is None:
            return None
        return Verdict.NUMERIC_ONLY if self.run.holds else Verdict.REFUTED

    @property
    def covered(self) -> bool:
        """Whether some level μ meets every condition (with the numeric p1, p2)."""
        return self.best is not None

    def verdict_line(self) -> str:
        """One plain sentence."""
        t = self.theorem1
        zeta_b = min(t.zeta_entries, key=lambda kv: kv[1])
        if not self.covered:
            bits = [f"ζ ≤ {t.zeta_max:.2g} ({zeta_b[0]})"]
            if t.V0 >= t.mu_star:
                bits.append(f"V(0) = {t.V0:.2g} > μ* = {t.mu_star:.3g}")
            if t.v_r_min <= 0:
                bits.append(f"min v_r = {t.v_r_min:g}")
            if len(bits) == 1:
                bits.append(f"at μ = {self.level.mu:.3g} the margin 2ζ·min(μ − V_p) − ε = "
                            f"{self.level.split.margin:.3g} ≤ 0")
            return "Theorem 1 gives no useful bound for this scenario: " + ", ".join(bits)
        u = self.ultimate
        return (f"Theorem 1 bounds the position error by {u['position_error']:.3g} m after "
                f"{u['time_to_reach']:.3g} s (μ = {self.best.mu:.3g}, ζ = "
                f"{self.best.split.zeta:.3g}, ε = {self.best.split.epsilon:.3g}), if {self.condition}")

    def to_dict(self) -> dict:
        """JSON-ready dict (no arrays; inf and nan written as null)."""
        t = self.theorem1
        return _clean({
            "scenario": self.scenario, "verdict": self.verdict.value, "covered": self.covered,
            "verdict_line": self.verdict_line(), "reasons": list(self.reasons),
            "condition": self.condition,
            "V0": t.V0, "mu_star": t.mu_star, "zeta_max": t.zeta_max,
            "zeta_entries": dict(t.zeta_entries), "epsilon_min": t.epsilon_min,
            "M_m": t.M_m, "L_aM": t.L_aM, "v_r_min": t.v_r_min, "v_r_max": t.v_r_max,
            "sign_conditions": [{"condition": c, "value": v, "holds": ok}
                                for c, v, ok in self.sign_conditions],
            "mu": self.level.mu, "mu_choice": self.mu_choice, "level": self.level.to_dict(),
            "levels": [lv.to_dict() for lv in self.levels],
            "smallest_mu_covering_V0": t.V0,
            "best_mu": None if self.best is None else self.best.mu,
            "ultimate": self.ultimate, "run": None if self.run is None else self.run.to_dict(),
            "run_verdict": None if self.run_verdict is None else self.run_verdict.value,
            "run_constants": self.run_constants, "observed": self.observed,
            "conservatism": self.conservatism,
            "theorem1": t.to_dict(),
        })

    def to_table(self) -> str:
        """Plain-text table."""
        t = self.theorem1
        lv = self.level
        f = _fmt
        lines = [f"Theorem 1 guarantee for scenario {self.scenario!r}", "",
                 "constants of (39):"]
        lines += [f"  zeta entry {k:<17} {f(v)}" for k, v in t.zeta_entries]
        lines += [f"  zeta_max (p -> 0)      {f(t.zeta_max)}",
                  f"  epsilon_min (d3,d4->0) {f(t.epsilon_min)}",
                  f"  M_m = lmin(M^-1 N K_T) {f(t.M_m)}",
                  f"  L_a,M                  {f(t.L_aM)}",
                  "  sign conditions        " + ", ".join(
                      f"{c} {'ok' if ok else 'FAILS'}" for c, _, ok in self.sign_conditions),
                  "", "initial condition and level:",
                  f"  V(0)                   {f(t.V0)}  " + (f"(dominant: {t.dominant().name})"
                                                           if t.V0 > 0 else "(every term 0)"),
                  f"  smallest mu covering   {f(t.V0)}",
                  f"  mu* (eq38-p1p2)        {f(t.mu_star)}",
                  f"  v_r range              [{f(t.v_r_min)}, {f(t.v_r_max)}]",
                  f"  mu                     {f(lv.mu)}  ({self.mu_choice})",
                  f"  {lv.p1.describe()}", f"  {lv.p2.describe()}",
                  f"  min(mu - V_p) on V=mu  {f(lv.m)}",
                  f"  best split             zeta = {f(lv.split.zeta)}, epsilon = "
                  f"{f(lv.split.epsilon)}, delta3 = {f(lv.split.delta3)}, delta4 = "
                  f"{f(lv.split.delta4)}",
                  f"  margin 2 zeta m - eps  {f(lv.split.margin)}"]
        if len(self.levels) > 1:
            lines.append("  levels searched        " + ", ".join(
                f"{f(x.mu)}: {'works' if x.works else 'fails'}" for x in self.levels))
        lines += ["", "guarantee:"]
        if self.ultimate:
            u = self.ultimate
            lines += [f"  ultimate level         {f(u['level'])}  (at mu = {f(self.best.mu)})",
                      f"  |S11|, |S12| <=        {f(u['S11'])}",
                      f"  |S13| <=               {f(u['S13'])}",
                      f"  |Sbar13| (heading) <=  {f(u['Sbar13'])}",
                      f"  position error <=      {f(u['position_error'])} m",
                      f"  time to reach          {f(u['time_to_reach'])} s  (to 1.01 x the "
                      "ultimate level)"]
        else:
            lines.append("  none (no level meets every condition)")
        lines += ["", "bound against the run:"]
        if self.run is not None:
            rc = self.run_constants
            lines += [f"  checked with           zeta = {f(rc['zeta'])}, epsilon = "
                      f"{f(rc['epsilon'])} ({rc['source']})",
                      f"  worst Vdot margin      {f(self.run.worst)} at t = "
                      f"{self.run.t_worst:.4g} s  ({'holds' if self.run.holds else 'violated'}"
                      f" on {100 * (1 - self.run.share_violated):.1f}% of samples: "
                      f"{self.run_verdict.value})",
                      f"  max observed pos. err  {f(self.observed['max_position_error'])} m"
                      f" (after t = {self.observed['after']:.4g} s)",
                      "  conservatism ratio     " + ("no bound" if self.conservatism is None
                                                     else f(self.conservatism))]
        else:
            lines.append("  not evaluated: " + self.run_constants.get("note", ""))
        lines += ["", f"verdict: {'covered' if self.covered else 'not covered'} "
                      f"({self.verdict.value})", f"  {self.verdict_line()}"]
        lines += [f"  - {x}" for x in self.reasons]
        return "\n".join(lines)

    def save(self, out) -> dict[str, Path]:
        """Write guarantee.txt, guarantee.json, guarantee.png to directory ``out``."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        paths = {"txt": out / "guarantee.txt", "json": out / "guarantee.json",
                 "png": out / "guarantee.png"}
        paths["txt"].write_text(self.to_table() + "\n", encoding="utf-8")
        paths["json"].write_text(json.dumps(self.to_dict(), indent=2, allow_nan=False, default=_json_default)
                                 + "\n", encoding="utf-8")
        from .guarantee_plot import plot_guarantee
        plot_guarantee(self, paths["png"])
        return paths


def _fmt(x) -> str:
    if x is None:
        return "-"
    if isinstance(x, float) and math.isinf(x):
        return "∞"
    return f"{x:.4g}"


def _clean(o):
    """Non-finite floats → None, numpy scalars → Python, recursively (strict JSON)."""
    if isinstance(o, dict):
        return {k: _clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_clean(v) for v in o]
    if isinstance(o, (np.floating, np.integer)):
        o = o.item()
    if isinstance(o, float) and not math.isfinite(o):
        return None
    return o


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    raise TypeError(type(o).__name__)


def evaluate_level(scenario: Scenario, rep: Theorem1Report, mu: float, *, starts: int = 8,
                   seed: int = 0) -> Level:
    """p1, p2 at level ``mu`` (IPOPT), min(μ − V_p) and the best δ3/δ4 split: one :class:`Level`.

    ``rep`` is ``theorem1_for_scenario(scenario)``.  A level *works* when V(0) ≤ μ < μ*, the
    margin 2ζ·min(μ − V_p) − ε is positive and the controller is the σ-modification DSC.
    """
    G = scenario.gains
    p1 = sup_xi(scenario, 1, mu=mu, mu_star=rep.mu_star, starts=starts, seed=seed)
    p2 = sup_xi(scenario, 2, mu=mu, mu_star=rep.mu_star, starts=starts, seed=seed)
    m = mu_minus_vp(mu, k1v=G.k1, r_=scenario.physical.r, v_min=rep.v_r_min)
    ent = dict(rep.zeta_entries)
    z_cap = min(v for k, v in rep.zeta_entries if k not in ("tau2*", "tau3*"))
    split = best_split(z_cap=z_cap, c2=ent["tau2*"], c3=ent["tau3*"], eps0=rep.epsilon_min,
                       p1=p1.value, p2=p2.value, m=m)
    covers = rep.V0 <= mu < rep.mu_star
    structural = [x for x in rep.reasons if x.startswith(("controller kind", "adaptation"))]
    works = bool(covers and split.margin > 0 and split.zeta > 0 and not structural)
    return Level(mu, p1, p2, m, split, covers, works)


def _kappa(scenario, rep, lv: Level) -> float:
    """The largest factor κ such that κ·p1, κ·p2 still leave a positive margin."""
    ent = dict(rep.zeta_entries)
    z_cap = min(v for k, v in rep.zeta_entries if k not in ("tau2*", "tau3*"))

    def ok(k):
        return best_split(z_cap=z_cap, c2=ent["tau2*"], c3=ent["tau3*"], eps0=rep.epsilon_min,
                          p1=k * lv.p1.value, p2=k * lv.p2.value, m=lv.m).margin > 0
    lo, hi = 1.0, 2.0
    while ok(hi) and hi < 1e12:
        lo, hi = hi, hi * 2
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def guarantee(scenario: Scenario, *, mu: float | None = None, trace=None, starts: int = 8,
              seed: int = 0, progress: bool = False) -> Guarantee:
    """Theorem 1's guarantee for ``scenario`` in numbers, and the run against it.

    Parameters
    ----------
    scenario
        The scenario (gains, physical parameters, reference, initial state).
    mu
        The level to report; default: the smallest level that covers V(0) and at which
        2ζ·min(μ − V_p) > ε can hold with p1, p2 → 0 (theorem1's range), else V(0) when
        V(0) < μ*, else 0.9 μ* (Ξ1 is bounded only below μ*, eq38-p1p2).
        Without ``mu`` and when the necessary conditions hold, levels across the range
        of theorem1 are searched too.
    trace
        A run of ``scenario`` to check the bound against (default: simulate it).
    starts, seed
        IPOPT starts per p-maximization and the seed of their start points.
    progress
        Progress bar for the simulation.

    Raises
    ------
    ValueError
        ``mu`` not finite and > 0, ``starts`` < 1.
    """
    if mu is not None and not (math.isfinite(mu) and mu > 0):
        raise ValueError(f"mu must be a finite number > 0, got {mu!r}")
    if starts < 1:
        raise ValueError(f"starts must be ≥ 1, got {starts!r}")
    rep = theorem1_for_scenario(scenario)
    G = scenario.gains
    signs = tuple((c, float(f(G)), bool(f(G) > 0)) for c, f in SIGN_CONDITIONS)
    if mu is not None:
        choice = "given"
    elif rep.mu_range is not None:
        mu = max(rep.V0, rep.mu_range[0]) * (1 + 1e-6)
        choice = ("the smallest level covering V(0) at which 2 zeta min(mu - V_p) > eps can "
                  "hold (p -> 0)")
    elif 0 < rep.V0 < rep.mu_star:
        mu = rep.V0
        choice = "the smallest level covering V(0)"
    elif rep.V0 < rep.mu_star:
        mu = 0.5 * rep.mu_star
        choice = "0.5 mu*: V(0) = 0 and no level meets the conditions at p -> 0"
    else:
        mu = 0.9 * rep.mu_star
        choice = ("0.9 mu*: no level covers V(0) >= mu*; below mu* Xi1 is bounded on A1, "
                  "0.9 mu* shows the p's of a large admissible set")
    main = evaluate_level(scenario, rep, mu, starts=starts, seed=seed)
    levels = [main]
    if choice != "given" and rep.mu_range is not None:
        lo, hi = rep.mu_range
        hi = 0.99 * hi if math.isfinite(hi) else 100 * lo
        for m in np.geomspace(max(lo, rep.V0, 1e-12), hi, 4):
            if not math.isclose(m, mu, rel_tol=1e-4):
                levels.append(evaluate_level(scenario, rep, float(m), starts=starts, seed=seed))
    levels.sort(key=lambda x: x.mu)
    ok = [x for x in levels if x.works]
    best, ultimate = None, None
    if ok:
        cands = []
        for x in ok:
            ul = ultimate_level(zeta=x.split.zeta, eps=x.split.epsilon, k1=G.k1,
                                r=scenario.physical.r, v_min=rep.v_r_min, mu=x.mu)
            cands.append((ul, x))
        ul, best = min(cands, key=lambda c: c[0])
        r_, R_ = scenario.physical.r, scenario.physical.R
        s = math.sqrt(2 * r_ * ul)
        s13 = math.sqrt(2 * r_ * ul / R_)
        ultimate = {"level": ul, "S11": s, "S12": s, "S13": s13,
                    "Sbar13": s13 + math.atan(G.k1 * rep.v_r_max * s), "position_error": s,
                    "time_to_reach": time_to_reach(V0=rep.V0, target=1.01 * ul,
                                                   zeta=best.split.zeta, eps=best.split.epsilon,
                                                   k1=G.k1, r=r_, v_min=rep.v_r_min)}
    reasons = list(rep.reasons)
    if not ok and not reasons:
        reasons.append("at every level tried (" + ", ".join(f"{x.mu:.3g}" for x in levels)
                       + ") the margin 2ζ·min(μ − V_p) − ε with the p1, p2 found is ≤ 0 or the"
                       " level does not cover V(0)")
    if ok:
        kappa = _kappa(scenario, rep, best)
        condition = (f"sup‖Ξ1‖ on A1 ≤ {kappa:.3g}·p1 and sup‖Ξ2‖ on A2 ≤ {kappa:.3g}·p2 "
                     f"(p1 ≥ {best.p1.value:.3g}, p2 ≥ {best.p2.value:.3g} are IPOPT lower "
                     f"bounds from {starts} starts) and |τ_di| ≤ d_mi (Assumption 1)")
        verdict = Verdict.HOLDS_IF
    else:
        condition = ""
        verdict = Verdict.REFUTED
    # the run
    run_note = ""
    if trace is None:
        from ..sim.errors import DivergenceError, IntegratorError
        from ..sim.simulation import simulate
        try:
            trace = simulate(scenario, progress=progress)
        except (DivergenceError, IntegratorError) as exc:
            run_note = f"the run diverged, no comparison: {exc}"
    if trace is None:
        return Guarantee(scenario.name, rep, signs, main, choice, tuple(levels), verdict,
                         tuple(reasons), condition, best, ultimate, None,
                         {"note": run_note}, {}, None, {})
    along = lyapunov_along(scenario, trace)
    if best is not None:
        rc = {"zeta": best.split.zeta, "epsilon": best.split.epsilon,
              "source": f"the best split at mu = {best.mu:.4g}"}
    else:
        rc = {"zeta": rep.zeta_max, "epsilon": rep.epsilon_min,
              "source": "p -> 0, delta3, delta4 -> 0: the most favorable constants of (39)"}
    rm = run_margin(along["t"], V=along["V"], Vp=along["Vp"], Vdot=along["Vdot"],
                    zeta=rc["zeta"], eps=rc["epsilon"],
                    atol=1e-9 * max(1.0, float(np.nanmax(np.abs(along["V"])))))
    pos = np.hypot(trace.S1[0], trace.S1[1])
    after = (ultimate["time_to_reach"] if ultimate and ultimate["time_to_reach"]
             < trace.t[-1] else 0.75 * float(trace.t[-1]))
    sel = trace.t >= after
    observed = {"max_position_error": float(np.max(pos[sel])), "after": float(after),
                "max_Vdot_fd_minus_ad": float(np.nanmax(np.abs(along["Vdot_fd"]
                                                                - along["Vdot"])))}
    conservatism = (None if ultimate is None else
                    ultimate["position_error"] / max(observed["max_position_error"], 1e-300))
    series = {"t": along["t"], "V": along["V"], "Vp": along["Vp"], "Vdot": along["Vdot"],
              "bound": -2 * rc["zeta"] * (along["V"] - along["Vp"]) + rc["epsilon"]}
    return Guarantee(scenario.name, rep, signs, main, choice, tuple(levels), verdict,
                     tuple(reasons), condition, best, ultimate, rm, rc, observed, conservatism,
                     series)
