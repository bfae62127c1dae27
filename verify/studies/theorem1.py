"""Theorem 1 against one scenario: does the theorem cover this run?

Theorem 1 needs a level μ with V(0) ≤ μ (the initial condition), μ < μ* (so that
Ξ1, Ξ2 are bounded on A1, A2: check ``eq38-p1p2``) and ζ > ε/(2(μ − V_p)) on
V = μ (the proof's last step, checks ``eq39-zeta``, ``theorem1``).  This study
evaluates each piece with the scenario's numbers:

- V(0) term by term, from (34), (35) of :mod:`dsclab.symbolic.lyapunov` at the
  initial state the simulator builds (:func:`~dsclab.design.initial.initial_state`,
  the controller Function for S1, S2, S3, x̄2, x̄3), with a1 = 1/r, a2 = R/r,
  a3 = ‖W1‖², a4 = ‖W2‖² (W1, W2 of (19), (20)) from the physical parameters;
- μ* = 1/(2 r k1² max_t v_r²) (:func:`dsclab.symbolic.compact_sets.threshold`);
- the largest admissible ζ: the min of :func:`dsclab.symbolic.stability.zeta_bounds`
  with k2* = k2 − 1, k3* = k3 − 1, k4* = k4 − 7/4, k5* = k5 − 1/2 and τ_i* at their
  supremum 1/τ2 − 3/4, 1/τ3 − 1/2 (p_i → 0);
- the smallest ε: :func:`~dsclab.symbolic.stability.epsilon` with δ3, δ4 → 0;
- min over V = μ and t of μ − V_p = μ·min(1, k1 v_min²/√(1 + 2rμk1²v_min²)).

The symbolic pieces are lambdified once (:func:`compiled`), so a call costs a few
milliseconds once warm (an optimization loop can call it).

These are necessary conditions.  "not covered" (``Verdict.REFUTED``) names every
one that fails.  When all hold the run is covered *if* ‖Ξ1‖ ≤ p1 on A1 and
‖Ξ2‖ ≤ p2 on A2 with p1, p2 small enough for the reported margin
(``Verdict.HOLDS_IF``): this study does not bound sup‖Ξ_i‖.

Examples
--------
>>> from dsclab.design.scenario import Scenario
>>> rep = theorem1_for_scenario(Scenario.paper())
>>> rep.verdict.value, f"{rep.V0:.3g}"
('refuted', '1.22e+12')
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import sympy as sp

from ...design.functions import X_LAYOUT, controller_function
from ...design.initial import initial_state
from ...design.scenario import Scenario
from ...symbolic import signals as sg
from ...symbolic.checking import Verdict
from ...symbolic.compact_sets import V_R_MAX, threshold
from ...symbolic.dynamics import eq2_m11, eq2_m12
from ...symbolic.lyapunov import a1, a2, a3, a4, eq34_V1, eq35_V2
from ...symbolic.stability import (
    a_sym,
    delta3,
    delta4,
    epsilon,
    k2s,
    k3s,
    k4s,
    k5s,
    tau2s,
    tau3s,
    zeta_bounds,
)
from ...symbolic.symbols import (
    GAINS,
    PHYSICAL,
    ahat1,
    ahat2,
    ahat3,
    ahat4,
    k1,
    m11,
    m12,
)

__all__ = [
    "ZETA_LABELS",
    "Constants",
    "Theorem1Report",
    "V0Term",
    "compiled",
    "constants",
    "mu_minus_vp",
    "reference_speed_range",
    "theorem1_for_scenario",
    "unknown_constants",
    "v0_terms",
]

_S1 = (sg.S11, sg.S12, sg.S13)
_AHAT = (ahat1, ahat2, ahat3, ahat4)
#: V's terms, by the variables each one holds (V1 of (34), V2 of (35)).
_GROUPS = (("S11²/(2r)", "V1", (sg.S11,)), ("S12²/(2r)", "V1", (sg.S12,)),
           ("R S13²/(2r)", "V1", (sg.S13,)), ("ã1²/(2γ1)", "V1", (ahat1,)),
           ("ã2²/(2γ2)", "V1", (ahat2,)),
           ("½ S2ᵀ(M⁻¹NK_T)⁻¹S2", "V2", (sg.S21, sg.S22)), ("½ S3ᵀL_aS3", "V2", (sg.S31, sg.S32)),
           ("½ y2ᵀy2", "V2", (sg.y21, sg.y22)), ("½ y3ᵀy3", "V2", (sg.y31, sg.y32)),
           ("ã3²/(2γ3)", "V2", (ahat3,)), ("ã4²/(2γ4)", "V2", (ahat4,)))


@dataclass(frozen=True)
class V0Term:
    """One term of V(0): its formula, which of V1, V2 it belongs to, its value."""

    name: str
    part: str
    value: float


@dataclass(frozen=True)
class Theorem1Report:
    """Theorem 1's conditions evaluated for one scenario.

    Attributes
    ----------
    verdict
        ``REFUTED`` (not covered), ``HOLDS_IF`` (covered if p1, p2 are small enough).
    evidence
        One sentence per failed condition, or the μ range and the p-margin.
    reasons
        The binding reasons when not covered.
    terms
        V(0) term by term; ``V0`` their sum.
    a
        (a1, a2, a3, a4) of the scenario.
    mu_star, v_r_max, v_r_min, zeta_max, zeta_entries, epsilon_min
        The threshold of eq38-p1p2, the reference's speed range, the largest
        admissible ζ (with each entry of the min), the smallest ε.
    mu_range
        (lo, hi) of the levels μ meeting the necessary conditions, or None.
    M_m, L_aM
        λ_min(M⁻¹NK_T) and max(l_a1, l_a2), the constants of ζ's min.
    """

    scenario: str
    verdict: Verdict
    evidence: str
    reasons: tuple[str, ...]
    terms: tuple[V0Term, ...]
    a: tuple[float, float, float, float]
    mu_star: float
    v_r_max: float
    v_r_min: float
    zeta_max: float
    zeta_entries: tuple[tuple[str, float], ...]
    epsilon_min: float
    mu_range: tuple[float, float] | None = None
    mu: float | None = None
    notes: tuple[str, ...] = field(default=())
    M_m: float = math.nan
    L_aM: float = math.nan

    @property
    def V0(self) -> float:
        """V(0) = V1(0) + V2(0)."""
        return math.fsum(t.value for t in self.terms)

    @property
    def covered(self) -> bool:
        """Whether the necessary conditions of Theorem 1 hold for this scenario."""
        return self.verdict != Verdict.REFUTED

    def dominant(self) -> V0Term:
        """The largest term of V(0)."""
        return max(self.terms, key=lambda t: t.value)

    def to_dict(self) -> dict:
        """JSON-ready dict of every number and the verdict."""
        return {"scenario": self.scenario, "verdict": self.verdict.value,
                "covered": self.covered, "evidence": self.evidence, "reasons": list(self.reasons),
                "V0": self.V0, "terms": [{"name": t.name, "part": t.part, "value": t.value}
                                         for t in self.terms],
                "a": list(self.a), "mu_star": self.mu_star, "v_r_max": self.v_r_max,
                "v_r_min": self.v_r_min, "zeta_max": self.zeta_max,
                "zeta_entries": {k: v for k, v in self.zeta_entries},
                "epsilon_min": self.epsilon_min,
                "mu_range": None if self.mu_range is None else list(self.mu_range),
                "mu": self.mu, "notes": list(self.notes)}

    def to_table(self) -> str:
        """A plain-text table: V(0)'s terms, the thresholds, the verdict."""
        w = max(len(t.name) for t in self.terms) + 2
        lines = [f"Theorem 1 for scenario {self.scenario!r}", "", "V(0) term by term:"]
        lines += [f"  {t.name:<{w}}{t.part}  {t.value:.6g}" for t in self.terms]
        lines += [f"  {'V(0)':<{w}}     {self.V0:.6g}", "",
                  f"  a1..a4           {', '.join(f'{x:.6g}' for x in self.a)}",
                  f"  v_r range        [{self.v_r_min:.6g}, {self.v_r_max:.6g}]",
                  f"  mu* (eq38-p1p2)  {self.mu_star:.6g}",
                  f"  zeta < {self.zeta_max:.6g}  (min of: "
                  + ", ".join(f"{k} = {v:.3g}" for k, v in self.zeta_entries) + ")",
                  f"  epsilon >= {self.epsilon_min:.6g}  (delta3, delta4 -> 0)"]
        if self.mu_range:
            lines.append(f"  mu range         [{self.mu_range[0]:.6g}, {self.mu_range[1]:.6g})")
        lines += ["", f"verdict: {'covered' if self.covered else 'not covered'} "
                      f"({self.verdict.value})"]
        lines += [f"  - {x}" for x in (self.reasons or (self.evidence,))]
        lines += [f"  note: {n}" for n in self.notes]
        return "\n".join(lines)


def unknown_constants(scenario: Scenario) -> dict[sp.Symbol, float]:
    """a1 = 1/r, a2 = R/r, a3 = ‖W1‖², a4 = ‖W2‖² from the scenario's physical parameters.

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> from dsclab.symbolic.lyapunov import a4
    >>> round(unknown_constants(Scenario.paper())[a4], 4)
    15.6346
    """
    vals = compiled()["a"](*(float(x) for x in scenario.physical.vector()))
    return {a: float(v) for a, v in zip((a1, a2, a3, a4), vals)}


def reference_speed_range(scenario: Scenario) -> tuple[float, float]:
    """(min, max) of |v_r(t)| over t ≥ 0 (the last segment's formula continues).

    Each segment's extremes of v_r are at its ends or where cos(2πt/T) = ±1 inside it;
    |v_r| reaches 0 in a segment whose v_r changes sign (it is continuous there).

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> reference_speed_range(Scenario.paper())
    (0.0, 0.5)
    """
    from ...design.paths import require_segments
    require_segments(scenario.reference, "the Theorem 1 study")
    lo, hi = math.inf, 0.0
    segs = scenario.reference.segments
    for i, s in enumerate(segs):
        last = i == len(segs) - 1
        ts = [s.t_start] + ([] if last else [s.t_end])
        if s.v_amplitude != 0.0:
            half = s.v_period / 2
            k0 = math.ceil(s.t_start / half)
            if last:
                ts += [k0 * half, (k0 + 1) * half]
            else:
                k = k0
                while k * half <= s.t_end:
                    ts.append(k * half)
                    k += 1
        signed = [s.values(t)[0] for t in ts]       # the segment's extremes of v_r
        lo = min(lo, 0.0 if min(signed) <= 0.0 <= max(signed) else min(map(abs, signed)))
        hi = max(hi, max(map(abs, signed)))
    return lo, hi


def _initial_signals(scenario: Scenario) -> dict[sp.Symbol, float]:
    """S1, S13, S2, S3, y2, y3 and â at t = 0, as the simulator's controller computes them."""
    X0 = initial_state(scenario)
    ref = [*X0[X_LAYOUT["xr"]], *scenario.reference.evaluate(0.0)]
    xc = X0[10:18]
    f = controller_function(scenario.controller)
    out = dict(zip(f.name_out(), f(X0[X_LAYOUT["x1"]], X0[X_LAYOUT["x2"]], X0[X_LAYOUT["x3"]],
                                   ref, xc, scenario.gains.vector())))
    flat = {k: np.asarray(v, dtype=float).ravel() for k, v in out.items()}
    y2 = xc[0:2] - flat["xbar2"]
    y3 = xc[2:4] - flat["xbar3"]
    vals = {sg.S11: flat["S1"][0], sg.S12: flat["S1"][1], sg.S13: flat["S13"][0],
            sg.S21: flat["S2"][0], sg.S22: flat["S2"][1], sg.S31: flat["S3"][0],
            sg.S32: flat["S3"][1], sg.y21: y2[0], sg.y22: y2[1], sg.y31: y3[0], sg.y32: y3[1]}
    vals.update(zip(_AHAT, xc[4:8]))
    return {k: float(v) for k, v in vals.items()}


#: Labels of ζ's entries in (39), in the order of :func:`~dsclab.symbolic.stability.zeta_bounds`.
ZETA_LABELS = ("r k2*", "1", "(r/R) k3*", "M_m k4*", "k5*/L_a,M", "tau2*", "tau3*",
               "sigma1 gamma1/2", "sigma2 gamma2/2", "sigma3 gamma3/2", "sigma4 gamma4/2")
_MM, _LAM = sp.Symbol("M_m", positive=True), sp.Symbol("L_aM", positive=True)
_STARS = (k2s, k3s, k4s, k5s, tau2s, tau3s)
_SIGNALS = (sg.S11, sg.S12, sg.S13, sg.S21, sg.S22, sg.S31, sg.S32, sg.y21, sg.y22, sg.y31,
            sg.y32)


@lru_cache(maxsize=1)
def compiled() -> dict:
    """The symbolic pieces of this study, lambdified once (numbers in, floats out).

    ``V`` (signals, â, a3, a4, physical, gains) -> (V1, V2) of (34), (35) with M's
    entries by (2); ``mu_star`` (physical, gains, v_r,max) of eq38-p1p2 (None when h2
    has no real zero); ``zeta`` (physical, gains, k2*..τ3*, M_m, L_a,M) -> the entries of
    (39); ``epsilon`` (gains, δ3, δ4, a1..a4); ``M`` (physical) -> (m11, m12).

    Examples
    --------
    >>> sorted(compiled())
    ['M', 'V', 'a', 'epsilon', 'mu_star', 'zeta']
    """
    from ...symbolic.regressors import eq19_W1, eq20_W2
    V2 = eq35_V2().subs({m11: eq2_m11(), m12: eq2_m12()})
    args_v = [*_SIGNALS, *_AHAT, a3, a4, *PHYSICAL, *GAINS]
    th = threshold()
    return {
        "V": sp.lambdify(args_v, [eq34_V1(), V2], modules="math"),
        "mu_star": None if th.uniform is None else
        sp.lambdify([*PHYSICAL, *GAINS, V_R_MAX], th.uniform, modules="math"),
        "zeta": sp.lambdify([*PHYSICAL, *GAINS, *_STARS, _MM, _LAM],
                            zeta_bounds(M_m=_MM, L_aM=_LAM), modules="math"),
        "epsilon": sp.lambdify([*GAINS, delta3, delta4, *a_sym], epsilon(), modules="math"),
        "M": sp.lambdify(list(PHYSICAL), [eq2_m11(), eq2_m12()], modules="math"),
        "a": sp.lambdify(list(PHYSICAL), [a1, a2, sum(w**2 for w in eq19_W1()),
                                          sum(w**2 for w in eq20_W2())], modules="math"),
    }


@dataclass(frozen=True)
class Constants:
    """The numbers of (39) for one scenario at p1, p2 → 0, δ3, δ4 → 0.

    ``zeta_entries`` are ζ's entries with τ2* = 1/τ2 − 3/4, τ3* = 1/τ3 − 1/2 (their
    supremum); ``epsilon_min`` is ε with δ3 = δ4 = 0.
    """

    a: dict
    gains: dict
    phys: dict
    r: float
    R: float
    mu_star: float
    v_min: float
    v_max: float
    M: tuple[tuple[float, float], tuple[float, float]]
    M_m: float
    L_aM: float
    zeta_entries: tuple[tuple[str, float], ...]
    epsilon_min: float


def constants(scenario: Scenario) -> Constants:
    """:class:`Constants` of ``scenario`` (the formulas of :func:`compiled`).

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> c = constants(Scenario.paper())
    >>> round(c.mu_star, 6), c.v_max
    (1.481481, 0.5)
    """
    fn = compiled()
    pv = [float(x) for x in scenario.physical.vector()]
    gv = [float(x) for x in scenario.gains.vector()]
    phys, gains = dict(zip(PHYSICAL, pv)), dict(zip(GAINS, gv))
    consts = unknown_constants(scenario)
    v_min, v_max = reference_speed_range(scenario)
    mu_star = (math.inf if fn["mu_star"] is None or v_max <= 0
               else float(fn["mu_star"](*pv, *gv, v_max)))
    m11v, m12v = (float(x) for x in fn["M"](*pv))
    M = np.array([[m11v, m12v], [m12v, m11v]])
    P = scenario.physical
    NK = np.diag([P.n1 * P.kt1, P.n2 * P.kt2])
    M_m = float(min(np.linalg.eigvals(np.linalg.solve(M, NK)).real))
    L_aM = max(P.la1, P.la2)
    G = scenario.gains
    star = (G.k2 - 1, G.k3 - 1, G.k4 - 7 / 4, G.k5 - 1 / 2, 1 / G.tau2 - 3 / 4, 1 / G.tau3 - 1 / 2)
    entries = tuple((lab, float(b)) for lab, b in
                    zip(ZETA_LABELS, fn["zeta"](*pv, *gv, *star, M_m, L_aM)))
    eps_min = float(fn["epsilon"](*gv, 0.0, 0.0, *(consts[a] for a in (a1, a2, a3, a4))))
    return Constants(consts, gains, phys, float(P.r), float(P.R), mu_star, v_min, v_max,
                     ((m11v, m12v), (m12v, m11v)), M_m, L_aM, entries, eps_min)


def v0_terms(scenario: Scenario, c: Constants | None = None) -> tuple[V0Term, ...]:
    """V(0) of ``scenario`` term by term (each group of (34), (35) alone, the rest at 0).

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> max(v0_terms(Scenario.paper()), key=lambda t: t.value).name
    'ã4²/(2γ4)'
    """
    c = constants(scenario) if c is None else c
    fn = compiled()["V"]
    init = _initial_signals(scenario)
    exact = {ahat1: c.a[a1], ahat2: c.a[a2], ahat3: c.a[a3], ahat4: c.a[a4]}
    tail = [c.a[a3], c.a[a4], *c.phys.values(), *c.gains.values()]
    terms = []
    for name, part, syms in _GROUPS:
        point = {**{s: 0.0 for s in _SIGNALS}, **exact, **{s: init[s] for s in syms}}
        v1, v2 = fn(*(point[s] for s in _SIGNALS), *(point[s] for s in _AHAT), *tail)
        terms.append(V0Term(name, part, float(v1 if part == "V1" else v2)))
    return tuple(terms)


def mu_minus_vp(mu: float, *, k1v: float, r_: float, v_min: float) -> float:
    """min over V = μ and t of μ − V_p (check ``theorem1``: the ends of a concave function).

    Examples
    --------
    >>> mu_minus_vp(2.0, k1v=1.0, r_=0.5, v_min=0.0)
    0.0
    """
    c = k1v * v_min**2
    return mu * min(1.0, c / math.sqrt(1.0 + 2.0 * r_ * mu * k1v**2 * v_min**2))


def theorem1_for_scenario(scenario: Scenario, *, mu: float | None = None) -> Theorem1Report:
    """Evaluate Theorem 1's conditions for ``scenario`` (optionally at a given level ``mu``).

    Parameters
    ----------
    scenario
        The run to judge.
    mu
        A level to test; default: search (V(0), μ*) for one that works.

    Returns
    -------
    Theorem1Report
    """
    notes = []
    c = constants(scenario)
    consts, gains = c.a, c.gains
    terms = v0_terms(scenario, c)
    # μ*, ζ, ε with the scenario's numbers
    v_min, v_max = c.v_min, c.v_max
    mu_star, M_m, L_aM = c.mu_star, c.M_m, c.L_aM
    entries = c.zeta_entries
    zeta_max = min(v for _, v in entries)
    eps_min = c.epsilon_min
    V0 = math.fsum(t.value for t in terms)
    reasons = []
    if scenario.controller.kind != "dsc":
        reasons.append(f"controller kind {scenario.controller.kind!r}: Theorem 1 is about the DSC "
                       "controller (26)")
    if scenario.controller.adaptation != "sigma":
        reasons.append(f"adaptation {scenario.controller.adaptation!r}: Theorem 1's proof is for "
                       "σ-modification (see remark6-emod, remark6-projection)")
    dom = max(terms, key=lambda t: t.value)
    if V0 >= mu_star:
        reasons.append(f"V(0) = {V0:.4g} ≥ μ* = {mu_star:.4g} (eq38-p1p2): no μ with V(0) ≤ μ < μ*"
                       f"; V(0) is dominated by {dom.name} = {dom.value:.4g}")
    if zeta_max <= 0:
        bad = [k for k, v in entries if v <= 0]
        reasons.append(f"no admissible ζ > 0: {', '.join(bad)} ≤ 0")
    if v_min <= 0:
        reasons.append(f"min_t v_r = {v_min:g}: on V = μ, μ − V_p reaches 0 (all of V in S12, "
                       "check theorem1), so ζ > ε/(2(μ − V_p)) fails for every ζ")
    k1v = gains[k1]
    r_ = c.r
    binding = min(entries, key=lambda kv: kv[1])
    if math.isfinite(mu_star) and zeta_max > 0 and 2 * zeta_max * mu_star <= eps_min:
        reasons.append(f"ζ < {binding[0]} = {zeta_max:.4g}: 2ζ(μ − V_p) ≤ 2ζμ* = "
                       f"{2 * zeta_max * mu_star:.4g} < {eps_min:.4g} ≤ ε for every μ < μ*")

    def works(m: float) -> bool:
        return 2 * zeta_max * mu_minus_vp(m, k1v=k1v, r_=r_, v_min=v_min) > eps_min

    mu_range = None
    if not reasons:
        hi = mu_star
        top = math.nextafter(hi, 0.0) if math.isfinite(hi) else max(1.0, 10 * V0) * 1e6
        if not works(top):
            reasons.append(f"2ζ(μ − V_p) ≤ ε for every μ < μ* = {mu_star:.4g}: ζ < "
                           f"{binding[0]} = {zeta_max:.4g}, ε ≥ {eps_min:.4g}, "
                           f"2ζ·min(μ − V_p) ≤ {2 * zeta_max * mu_minus_vp(top, k1v=k1v, r_=r_, v_min=v_min):.4g}")
        else:
            lo, up = 0.0, top       # works() is increasing in μ: bisect for the smallest level
            for _ in range(200):
                mid = 0.5 * (lo + up)
                lo, up = (lo, mid) if works(mid) else (mid, up)
            mu_range = (max(V0, up), hi)
            if mu_range[0] >= mu_range[1]:
                reasons.append(f"the levels with 2ζ(μ − V_p) > ε start at {up:.4g} ≥ μ* = "
                               f"{mu_star:.4g}")
                mu_range = None
    if mu is not None and not reasons:
        if not (V0 <= mu < mu_star and works(mu)):
            reasons.append(f"at the given μ = {mu:g}: V(0) ≤ μ < μ* and 2ζ(μ − V_p) > ε do not "
                           "all hold")
    if reasons:
        verdict = Verdict.REFUTED
        evidence = "not covered: " + "; ".join(reasons)
    else:
        verdict = Verdict.HOLDS_IF
        m = mu if mu is not None else max(mu_range[0], mu_range[1] * 0.999) \
            if math.isfinite(mu_range[1]) else \
            max(mu_range[0] * 2, 1.0)
        margin = 2 * zeta_max * mu_minus_vp(m, k1v=k1v, r_=r_, v_min=v_min) - eps_min
        evidence = (f"covered if p1, p2 are small enough: μ ∈ [{mu_range[0]:.4g}, {mu_range[1]:.4g}) "
                    f"meets V(0) ≤ μ < μ* and 2ζ(μ − V_p) > ε with ζ → {zeta_max:.4g}, δ3, δ4 → 0; "
                    f"at μ = {m:.4g} the margin 2ζ(μ − V_p) − ε_min = {margin:.4g} must pay for "
                    f"δ3/2 + δ4/2 with p1² ≤ 2δ3(1/τ2 − 3/4 − ζ), p2² ≤ 2δ4(1/τ3 − 1/2 − ζ), i.e. "
                    f"p1²/(4(1/τ2 − 3/4 − ζ)) + p2²/(4(1/τ3 − 1/2 − ζ)) < {margin:.4g} "
                    "(sup‖Ξ1‖ on A1, sup‖Ξ2‖ on A2 are not bounded by this study)")
        notes.append("Verdict 'holds if': the necessary conditions hold; the p1, p2 condition is "
                     "left to the reader")
    return Theorem1Report(scenario.name, verdict, evidence, tuple(reasons), tuple(terms),
                          tuple(consts[a] for a in (a1, a2, a3, a4)), mu_star, v_max, v_min,
                          zeta_max, entries, eps_min, mu_range, mu, tuple(notes), M_m, L_aM)
