"""Remark 6: e-modification and projection in place of σ-modification, in the proof.

The proof of Theorem 1 uses the adaptation laws in two places.  The terms
−ã_j â̇_j/γ_j of V̇ (from (34), (35)) split, with â̇_j = γ_j τ_j − (leakage), into
−ã_j τ_j, which cancels the unknown-parameter terms of (36) and (38), and the
*remainder*

    R_j = ã_j (γ_j τ_j − â̇_j)/γ_j,

which for σ-modification is σ_j ã_j â_j, bounded in (39) by
σ_j ã_j â_j ≤ −σ_j ã_j²/2 + σ_j a_j²/2 (check ``eq39-gains``).  The constant
decay σ_j/2 of ã_j² is what puts σ_jγ_j/2 into ζ's min and gives
V̇ ≤ −2ζ(V − V_p) + ε with *constant* ζ, ε.

This module reads the laws of each kind from the controller chain
(:func:`~dsclab.symbolic.closed_loop.chain_map`), takes γ_j τ_j from the chain's
σ-law with σ_j = 0, and checks what the remainder becomes:

``remark6-emod``
    R_j = ν_j‖e_j‖ ã_j â_j ≤ −ν_j‖e_j‖ã_j²/2 + ν_j‖e_j‖a_j²/2: the decay vanishes on
    e = 0, so the σ step has no counterpart (refuted for the proof as written).
``remark6-projection``
    R_j ≤ 0 case by case on the Piecewise when a_j ≤ â_max,j: no worse than the
    unmodified law, no decay; the bound survives with ε + ζ Σ â_max,j²/γ_j since
    the projection keeps |ã_j| ≤ â_max,j.

Examples
--------
>>> f = check_remark6_projection()
>>> f.verdict.value
'holds if'
"""

from __future__ import annotations

import itertools
from typing import Sequence

import sympy as sp

from . import signals as sg
from .checking import Finding, Verdict, check, evaluate, fmt, inequality, is_zero
from .closed_loop import chain_map
from .lyapunov import a1, a2, a3, a4, eq36_V1dot_printed
from .symbols import (ahat1, ahat2, ahat3, ahat4, ahat_max1, ahat_max2, ahat_max3, ahat_max4,
                      delta1, delta2, gamma1, gamma2, gamma3, gamma4, sigma1, sigma2, sigma3,
                      sigma4)

__all__ = ["RATE_SYMBOLS", "chain_laws", "updates", "remainders", "check_remark6_emod",
           "check_remark6_projection", "ERROR_SIGNALS"]

#: The chain's symbols of â̇1..â̇4.
RATE_SYMBOLS = (sg.ahat1dot, sg.ahat2dot, sg.ahat3dot, sg.ahat4dot)
#: The error signals e of the proof (S1, S2, S3, y2, y3); on e = 0 every non-adaptation
#: term of V̇ vanishes.
ERROR_SIGNALS = (sg.S11, sg.S12, sg.S13, sg.S21, sg.S22, sg.S31, sg.S32,
                 sg.y21, sg.y22, sg.y31, sg.y32)
_AHAT = (ahat1, ahat2, ahat3, ahat4)
_GAMMA = (gamma1, gamma2, gamma3, gamma4)
_SIGMA = (sigma1, sigma2, sigma3, sigma4)
_AMAX = (ahat_max1, ahat_max2, ahat_max3, ahat_max4)
_A = (a1, a2, a3, a4)
#: S̄13 at e = 0 (S12 = S13 = 0 in (12)) and the chain's α1 there: the update terms vanish.
_AT_ZERO = {**{s: 0 for s in ERROR_SIGNALS}, sg.Sb13: 0}


def chain_laws(kind: str) -> tuple[sp.Expr, ...]:
    """(â̇1, …, â̇4) as the controller chain of ``kind`` defines them.

    Examples
    --------
    >>> chain_laws("projection")[0].has(ahat_max1)
    True
    """
    cm = chain_map(kind)
    return tuple(cm[s] for s in RATE_SYMBOLS)


def updates() -> tuple[sp.Expr, ...]:
    """γ_j τ_j: the chain's σ-laws with σ_j = 0 (the part that cancels (36), (38)).

    Examples
    --------
    >>> updates()[1].has(sigma2)
    False
    """
    return tuple(law.subs(s, 0) for law, s in zip(chain_laws("sigma"), _SIGMA))


def remainders(laws: Sequence[sp.Expr]) -> tuple[sp.Expr, ...]:
    """R_j = ã_j (γ_j τ_j − â̇_j)/γ_j, the adaptation terms of V̇ left after the cancellation.

    Examples
    --------
    >>> sp.factor(remainders(chain_laws("sigma"))[0])
    -ahat1*sigma1*(ahat1*r - 1)/r
    """
    return tuple(sp.expand((a - ah) * (u - law) / g)
                 for a, ah, u, law, g in zip(_A, _AHAT, updates(), laws, _GAMMA))


def _leak_coefficients(laws):
    """c_j with γ_j τ_j − â̇_j = c_j γ_j â_j, or None when the leakage is not of that form."""
    out = []
    for u, law, g, ah in zip(updates(), laws, _GAMMA, _AHAT):
        c = sp.simplify(sp.expand(u - law) / (g * ah))
        out.append(None if c.has(ah) else c)
    return out


@check("remark6-emod", claim="Remark 6: an e-modification (leakage ν_jγ_j‖e_j‖â_j) can replace "
                             "σ-modification in (15), (22), (27) and the proof of Theorem 1 still "
                             "gives V̇ ≤ −2ζ(V − V_p) + ε (39)",
       method="laws read from the e-mod chain, γ_jτ_j from the σ chain at σ_j = 0; remainder "
              "c_jã_jâ_j with c_j = ν_j‖e_j‖; certificate c_jã_jâ_j ≤ −c_jã_j²/2 + c_ja_j²/2 "
              "(slack c_jâ_j²/2); decay c_j at e = 0; exact V̇ there (the (36), (37) terms carry "
              "a factor of S or y) against −2ζ(V − V_p) + ε", order=39.8)
def check_remark6_emod(*, laws: Sequence[sp.Expr] | None = None) -> Finding:
    """e-modification in the proof of Theorem 1.

    Parameters
    ----------
    laws
        (â̇1, …, â̇4) to check (default: the e-mod chain's).

    Examples
    --------
    >>> f = check_remark6_emod()
    >>> f.verdict.value, f.counterexample['ahat1']
    ('refuted', -20.0)
    """
    laws = chain_laws("e-mod") if laws is None else tuple(laws)
    coeffs = _leak_coefficients(laws)
    if any(c is None for c in coeffs):
        j = coeffs.index(None) + 1
        return Finding(Verdict.NUMERIC_ONLY, f"the leakage of law {j}, {fmt(sp.expand(updates()[j - 1] - laws[j - 1]))}, "
                                             "is not of the form c·γ_j·â_j; not analysed")
    at, a = sp.Symbol("atilde", real=True), sp.Symbol("a", positive=True)
    steps = []
    for j, c in enumerate(coeffs, 1):
        # R_j = c ã â with â = a − ã; bound −c ã²/2 + c a²/2; slack c â²/2
        slack = (-c * at**2 / 2 + c * a**2 / 2) - c * at * (a - at)
        f = inequality(slack, certificate=[c * (a - at)**2 / 2],
                       what=f"(−c{j}ã²/2 + c{j}a²/2) − c{j}ãâ")
        if f.verdict != Verdict.HOLDS:
            def bound_fails(point, slack=slack) -> bool:
                val = evaluate(slack, {s: point[s.name] for s in slack.free_symbols})
                return val == val and val < 0
            return Finding(Verdict.REFUTED if f.verdict == Verdict.REFUTED else f.verdict,
                           f"law {j}: remainder c{j}ã{j}â{j} with c{j} = {fmt(c)}; the leakage "
                           f"bound fails: {f.evidence}", counterexample=f.counterexample,
                           refutes=bound_fails if f.counterexample else None)
        steps.append(f.evidence)
    floors = [sp.simplify(c.subs(_AT_ZERO)) for c in coeffs]
    constant = all(not (c.free_symbols & (set(ERROR_SIGNALS) | {sg.Sb13})) for c in coeffs)
    if constant or all(fl.is_positive for fl in floors):
        return Finding(Verdict.HOLDS_IF, f"the leakage coefficients c_j = {fmt(tuple(coeffs))} "
                       f"have positive floors {fmt(tuple(floors))} at e = 0: the σ step of (39) "
                       "holds with σ_j := c_j; " + "; ".join(steps),
                       condition="the conditions of eq39-zeta with σ_jγ_j/2 replaced by "
                                 "c_j(0)γ_j/2 in ζ's min"
                                 + ("" if constant else ", and c_j bounded on {V ≤ μ} (ε then "
                                    "holds Σ max c_j a_j²/2)"))
    # on e = 0: every term of (36) but the adaptation remainder vanishes (each has S1 or y2
    # as a factor), and so do (37)'s S2, S3, y terms; what is left is Σ −ã_j â̇_j/γ_j
    v1_rest = sp.expand(eq36_V1dot_printed()[1] - sigma1 * (a1 - ahat1) * ahat1
                        - sigma2 * (a2 - ahat2) * ahat2)
    if not is_zero(v1_rest.subs(_AT_ZERO)):
        return Finding(Verdict.NUMERIC_ONLY, "the non-adaptation part of (36) does not vanish "
                                             f"on e = 0: {fmt(v1_rest.subs(_AT_ZERO))}")
    taus0 = [sp.simplify(u.subs(_AT_ZERO)) for u in updates()]
    vdot0 = sp.expand(sum(-(aj - ah) * law.subs(_AT_ZERO) / g
                          for aj, ah, law, g in zip(_A, _AHAT, laws, _GAMMA)))
    zeta, eps = sp.symbols("zeta epsilon", positive=True)
    V0 = sum((aj - ah)**2 / (2 * g) for aj, ah, g in zip(_A, _AHAT, _GAMMA))   # V − V_p on e = 0
    gap = sp.expand(vdot0 - (-2 * zeta * V0 + eps))                         # > 0 violates (39)

    def refutes(point) -> bool:
        if any(abs(point.get(s.name, 0.0)) > 0 for s in ERROR_SIGNALS):
            return False                           # the exact V̇ is only known here on e = 0
        val = evaluate(gap, {s: point[s.name] for s in gap.free_symbols if s.name in point})
        return val == val and val > 0

    nums = {"r": 0.15, "R": 0.75, "a3": 1.0, "a4": 1.0, "gamma1": 5.0, "gamma2": 5.0,
            "gamma3": 1.0, "gamma4": 1.0, "ahat1": -20.0, "ahat2": 5.0, "ahat3": 1.0,
            "ahat4": 1.0, "zeta": 0.1, "epsilon": 2.0, "nu1": 0.001, "nu2": 0.001, "nu3": 0.001,
            "nu4": 0.001, **{s.name: 0.0 for s in ERROR_SIGNALS}}
    at_cex = evaluate(gap, {s: nums[s.name] for s in gap.free_symbols})
    cex = {**nums, "Vdot": evaluate(vdot0, {s: nums[s.name] for s in vdot0.free_symbols}),
           "rhs_of_39": evaluate(-2 * zeta * V0 + eps,
                                 {s: nums[s.name] for s in (V0.free_symbols | {zeta, eps})})}
    zero = [j + 1 for j, fl in enumerate(floors) if is_zero(fl)]
    return Finding(
        Verdict.REFUTED,
        f"remainders R_j = c_jã_jâ_j with c_j = {fmt(tuple(coeffs))}; the bound R_j ≤ −c_jã_j²/2 "
        f"+ c_ja_j²/2 holds ({steps[0]}), so (39)'s first line becomes −(state terms) − "
        "Σc_jã_j²/2 + (δ1² + δ2² + δ3 + δ4)/2 + Σc_ja_j²/2: decay and constant are state-"
        f"dependent and the decay of ã_j (j = {zero}) is 0 on e = 0. There γ_jτ_j = "
        f"{fmt(tuple(taus0))} and the exact V̇ is Σ −ã_jâ̇_j/γ_j = {fmt(vdot0)} (the (36), (37) "
        "terms carry S or y), while −2ζ(V − V_p) + ε = ε − ζΣã_j²/γ_j → −∞ as |ã| grows: "
        "V̇ ≤ −2ζ(V − V_p) + ε fails for every constant ζ > 0, ε (take ã_1² > εγ_1/ζ). At the "
        f"counterexample V̇ − (−2ζ(V − V_p) + ε) = {at_cex:.6g} > 0. What follows instead "
        "(Young: ν‖e‖a²/2 ≤ κ‖e‖²/2 + ν²a⁴/(8κ), certificate κ/2(‖e‖ − νa²/(2κ))²): V̇ < 0 "
        "outside D = {(state decay with k* − κ/2) + Σν_j‖e_j‖ã_j²/2 ≤ ε0 + Σν_j²a_j⁴/(8κ_j)}, "
        "κ_j < 2k_j*; D bounds the tracking errors but contains e = 0 × every ã, so "
        "boundedness of ã (and invariance of {V ≤ μ}) does not follow from the bound",
        counterexample=cex, refutes=refutes)


# --- projection --------------------------------------------------------------------------

def _constraint(rel) -> tuple[sp.Expr, bool] | None:
    """A relational as (g, strict) with g ≥ 0 (g > 0 when strict); None for = / ≠."""
    if isinstance(rel, (sp.GreaterThan, sp.StrictGreaterThan)):
        return sp.expand(rel.lhs - rel.rhs), isinstance(rel, sp.StrictGreaterThan)
    if isinstance(rel, (sp.LessThan, sp.StrictLessThan)):
        return sp.expand(rel.rhs - rel.lhs), isinstance(rel, sp.StrictLessThan)
    return None


def _sign_on(f: sp.Expr, G: Sequence[tuple[sp.Expr, bool]]) -> int | None:
    """+1 (f ≥ 0) / −1 (f ≤ 0) when ±f is a sum of at most 3 of the constraints g ≥ 0, 0 if f ≡ 0."""
    f = sp.expand(f)
    if f == 0:
        return 0
    for n in range(1, min(3, len(G)) + 1):
        for sub in itertools.combinations([g for g, _ in G], n):
            if sp.expand(f - sp.Add(*sub)) == 0:
                return 1
            if sp.expand(f + sp.Add(*sub)) == 0:
                return -1
    return None


def _infeasible(G: Sequence[tuple[sp.Expr, bool]]) -> bool:
    """Constraints whose sum is ≡ 0 with one of them strict (or a constant g < 0)."""
    if any(g.is_number and (g < 0 or (s and g <= 0)) for g, s in G):
        return True
    for n in (2, 3):
        for sub in itertools.combinations(G, n):
            if any(s for _, s in sub) and sp.expand(sp.Add(*[g for g, _ in sub])) == 0:
                return True
    return False


def _cases(law: sp.Expr):
    """(value, conjunction of relationals) for each branch × disjunct of a Piecewise law."""
    if not isinstance(law, sp.Piecewise):
        yield law, ()
        return
    previous = []
    for value, cond in law.args:
        branch = sp.And(cond, *[sp.Not(c) for c in previous])
        previous.append(cond)
        if branch is sp.false:
            continue
        dnf = sp.to_dnf(branch, simplify=False)
        for conj in (dnf.args if isinstance(dnf, sp.Or) else (dnf,)):
            yield value, (conj.args if isinstance(conj, sp.And) else
                          () if conj is sp.true else (conj,))


@check("remark6-projection", claim="Remark 6: a projection operator (â_j kept in [0, â_max,j]) "
                                   "can replace σ-modification in (15), (22), (27) and the proof "
                                   "of Theorem 1 still gives (39)",
       method="laws read from the projection chain, γ_jτ_j from the σ chain at σ_j = 0; "
              "remainder ã_j(γ_jτ_j − Proj_j)/γ_j split by the Piecewise's branches (DNF); sign "
              "of each factor as ± a sum of the branch's constraints and 0 ≤ a_j ≤ â_max,j; "
              "|ã_j| ≤ â_max,j on the box by a factored certificate", order=39.81)
def check_remark6_projection(*, laws: Sequence[sp.Expr] | None = None) -> Finding:
    """Projection in the proof of Theorem 1.

    Parameters
    ----------
    laws
        (â̇1, …, â̇4) to check (default: the projection chain's).

    Examples
    --------
    >>> f = check_remark6_projection()
    >>> sp.Le(1 / sp.Symbol('r', positive=True), ahat_max1) in f.condition_expr.args
    True
    """
    laws = chain_laws("projection") if laws is None else tuple(laws)
    n_cases, bad, invariant_fails = 0, None, []
    for j, (law, u_expr) in enumerate(zip(laws, updates()), 1):
        u = sp.Symbol(f"u{j}", real=True)                    # γ_jτ_j
        law_u = law.xreplace({u_expr: u})
        if law_u.free_symbols & set(ERROR_SIGNALS):
            return Finding(Verdict.NUMERIC_ONLY, f"law {j} is not a function of the update "
                                                 f"γ{j}τ{j}, â{j}, â_max{j}: not analysed")
        aj, ah, amax = sp.Symbol(f"a{j}", positive=True), _AHAT[j - 1], _AMAX[j - 1]
        box = [(aj, False), (sp.expand(amax - aj), False)]
        pp, ww = sp.Symbol("p", nonnegative=True), sp.Symbol("w", positive=True)
        for uv in (ww, -ww):           # the box is invariant: â̇ ≤ 0 at â ≥ â_max, ≥ 0 at â ≤ 0
            hi, lo = law_u.subs({ah: amax + pp, u: uv}), law_u.subs({ah: -pp, u: uv})
            if not (sp.sympify(hi).is_nonpositive and sp.sympify(lo).is_nonnegative):
                invariant_fails.append((j, fmt(uv), fmt(hi), fmt(lo)))
        for value, conj in _cases(law_u):
            G = box + [c for c in map(_constraint, conj) if c is not None]
            if len(G) - len(box) < len(conj) or _infeasible(G):
                if len(G) - len(box) < len(conj):
                    return Finding(Verdict.NUMERIC_ONLY, f"law {j}: a branch condition is not an "
                                                         f"inequality: {conj}")
                continue
            n_cases += 1
            f1, f2 = sp.expand(aj - ah), sp.expand(u - value)       # R_j = f1 f2 / γ_j
            s2 = _sign_on(f2, G)
            s1 = None if s2 == 0 else _sign_on(f1, G)
            if s2 == 0 or (s1 is not None and s2 is not None and s1 * s2 <= 0):
                continue
            bad = (j, value, conj, s1, s2)
            break
        if bad:
            break
    if bad:
        j, value, conj, s1, s2 = bad
        amax, ahv = 2.0, None
        pt = {f"a{j}": 1.0, f"ahat_max{j}": amax, f"gamma{j}": 1.0}
        ah, u = _AHAT[j - 1], sp.Symbol(f"u{j}", real=True)
        for ahv, uv in itertools.product((amax, 0.0, 0.5, 3.0, -1.0), (1.0, -1.0)):
            sub = {ah: ahv, u: uv, _AMAX[j - 1]: amax}
            if all(bool(c.subs(sub)) for c in conj) and (1.0 - ahv) * float((u - value).subs(sub)) > 0:
                pt.update({ah.name: ahv, f"u{j}": uv})
                break
        else:
            return Finding(Verdict.NUMERIC_ONLY, f"law {j}: the sign of the remainder on the "
                                                 f"branch {value} if {conj} is not proved")
        R = (pt[f"a{j}"] - pt[ah.name]) * float((u - value).subs({ah: pt[ah.name], u: pt[f'u{j}'],
                                                                  _AMAX[j - 1]: amax}))
        pt[f"R{j}"] = R

        def refutes(point, j=j, value=value, conj=conj) -> bool:
            ahs, us = _AHAT[j - 1], sp.Symbol(f"u{j}", real=True)
            sub = {ahs: point[ahs.name], us: point[f"u{j}"], _AMAX[j - 1]: point[f"ahat_max{j}"]}
            inside = all(bool(c.subs(sub)) for c in conj)
            r = (point[f"a{j}"] - point[ahs.name]) * float((us - value).subs(sub)) / point[f"gamma{j}"]
            return inside and r > 0

        return Finding(
            Verdict.REFUTED,
            f"law {j}: on the branch â̇{j} = {fmt(value)} where {' ∧ '.join(map(str, conj))}, the "
            f"remainder ã{j}(γ{j}τ{j} − â̇{j})/γ{j} has the factor signs (ã: {s1}, γτ − â̇: {s2}), "
            f"so it is ≥ 0 there: the projection is worse than no modification. At the "
            f"counterexample R{j} = {R:g} > 0 (u{j} = γ{j}τ{j})",
            counterexample=pt, refutes=refutes)
    if invariant_fails:
        j, uv, hi, lo = invariant_fails[0]
        return Finding(Verdict.REFUTED,
                       f"law {j}: the remainder is ≤ 0 on every branch, but the box [0, â_max,{j}] is "
                       f"not invariant: with γ{j}τ{j} = {uv}, â̇{j} = {hi} at â{j} = â_max + p and {lo} at "
                       f"â{j} = −p (p ≥ 0), so â{j} can leave the box and |ã{j}| ≤ â_max,{j} fails",
                       counterexample={f"ahat{j}": 3.0, f"ahat_max{j}": 2.0, f"u{j}": 1.0})
    # |ã_j| ≤ â_max,j in the box: â_max² − (a − â)² = (â_max − a + â)(â_max + a − â)
    a_, ah_, am_ = sp.symbols("a ahat ahat_max", positive=True)
    q, p, w = sp.symbols("q p w", nonnegative=True)   # â_max − a, â, â_max − â
    ident = is_zero(sp.expand(am_**2 - (a_ - ah_)**2 - (am_ - a_ + ah_) * (am_ + a_ - ah_)))
    cert = ((q + p) * (w + a_)).is_nonnegative
    if not (ident and cert):  # pragma: no cover - algebra
        return Finding(Verdict.NUMERIC_ONLY, "box bound |ã| ≤ â_max not certified")
    condition_expr = sp.And(*[sp.Le(aj, am) for aj, am in zip(_A, _AMAX)])
    return Finding(
        Verdict.HOLDS_IF,
        f"{n_cases} feasible branch cases of the 4 projected laws: on each the remainder "
        "ã_j(γ_jτ_j − Proj_j)/γ_j is 0 (inside, or the update points inwards) or ã_j·γ_jτ_j/γ_j with "
        "ã_j ≤ 0 ≤ γ_jτ_j (â_j ≥ â_max,j ≥ a_j) or ã_j ≥ 0 ≥ γ_jτ_j (â_j ≤ 0 < a_j), each sign "
        "a sum of the branch's constraints: Σ R_j ≤ 0 (and â̇_j ≤ 0 at â_j ≥ â_max,j, ≥ 0 at "
        "â_j ≤ 0: the box is invariant), no worse than the unmodified law, but "
        "without the −σ_jã_j²/2 decay. (39)'s first line holds without the σ terms, with ε0 = "
        "(δ1² + δ2² + δ3 + δ4)/2; since the box is invariant and â_max² − ã² = (â_max − a + â)"
        "(â_max + a − â) ≥ 0 in it, V̇ ≤ −2ζ(V − V_p) + ε0 + ζΣ_jâ_max,j²/γ_j with ζ's min "
        "without the σ_jγ_j/2 entries",
        condition="a_j ≤ â_max,j for j = 1..4 (a1 = 1/r, a2 = R/r, a3 = ‖W1‖², a4 = ‖W2‖²) and "
                  "â_j(0) ∈ [0, â_max,j]; then ε := (δ1² + δ2² + δ3 + δ4)/2 + ζΣ_j â_max,j²/γ_j",
        condition_expr=condition_expr,
        corrected="V̇ ≤ −2ζ(V − V_p) + (δ1² + δ2² + δ3 + δ4)/2 + ζ Σ_j â_max,j²/γ_j, "
                  "0 < ζ < min[r k2*, 1, (r/R)k3*, M_m k4*, k5*/L_a,M, τ2*, τ3*]",
        corrected_expr=sp.Eq(sp.Symbol("epsilon"), (delta1**2 + delta2**2 + sp.Symbol("delta3")
                                                   + sp.Symbol("delta4")) / 2
                             + sp.Symbol("zeta") * sum(am**2 / g for am, g in zip(_AMAX, _GAMMA))))
