"""V2 of (35) and its derivative, (37)–(38): the second and third design steps in the proof.

(35) must be positive definite in (S2, S3, y2, y3, ã3, ã4) (check ``eq35``); V̇2 is
computed along the closed loop as the simulator assembles it (the chain and the plant,
:mod:`dsclab.symbolic.closed_loop`) and compared with the lines of (37) and (38).
V1, V2 and the shared helpers live in :mod:`dsclab.symbolic.lyapunov`.

Examples
--------
>>> from dsclab.symbolic.lyapunov_v2 import check_eq37_young
>>> check_eq37_young().verdict.value
'holds'
"""

from __future__ import annotations

from typing import Mapping

import numpy as np
import sympy as sp

from . import signals as sg
from .checking import Finding, Verdict, check, evaluate, fmt, inequality, is_zero, sample_point
from .closed_loop import closed_loop_rates, state_in_errors, total_derivative
from .filters import eq28_y2, eq29_y3
from .lyapunov import (ERRORS, FILTER_RATES, Xi1, Xi2, _S2, _S3, _dot, _laws, _leakage, _y2, _y3,
                       a3, a4, compare, in_errors, plant_P, resolve)
from .regressors import S2_dot, S3_dot, W1_of_disturbance, eq19_Phi1, eq20_Phi2, eq20_W2
from .sign_conditions import feasibility, rearranged, sign_part
from .signals import S21, S22, S31, S32, xbar31, xbar32
from .symbols import (PHYSICAL, ahat3, ahat4, delta1, delta2, gamma3, gamma4, k4, k5, l_a1, l_a2,
                      m11, m12, n2, tau2, tau3, tau_d1, tau_d2, u1, u2, x21, x22, x2f1, x2f2, x31,
                      x32, x3f1, x3f2)

__all__ = ["check_eq35", "check_eq37", "check_eq37_young", "check_eq37_cs", "check_eq38",
           "eq37_V2dot_derived"]


def _physical(expr: sp.Expr) -> sp.Expr:
    return sp.sympify(expr).subs({m11: _m11(), m12: _m12()})


def _positive_by_2(expr: sp.Expr) -> bool:
    """Positive by the symbols' assumptions, or once M's entries are those of (2)."""
    return bool(expr.is_positive or sp.expand(_physical(expr)).is_positive)


def _violates_positive(exprs) -> callable:
    """``refutes``: whether some expression (M's entries by (2)) is ≤ 0 at a point."""
    def refutes(point) -> bool:
        for e in exprs:
            if not {x.name for x in e.free_symbols} <= set(point):
                return False
            if evaluate(e, {x: float(point[x.name]) for x in e.free_symbols}) <= 0:
                return True
        return False
    return refutes


def _symmetry_conditions(P: sp.Matrix) -> list[dict]:
    """Admissible parameter values that make P symmetric (solve P − Pᵀ = 0), each verified."""
    anti = [sp.numer(sp.together(e)) for e in (P - P.T) if e != 0]
    anti = [e for e in anti if not is_zero(e)]
    if not anti:
        return [{}]
    syms = sorted(set().union(*[e.free_symbols for e in anti]), key=lambda s: s.name)
    try:
        sols = sp.solve(anti, syms, dict=True)
    except NotImplementedError:  # pragma: no cover
        return []
    return [s for s in sols if _admissible(s)
            and all(is_zero(e.subs(s)) for e in (P - P.T))]


def _admissible(sol: dict) -> bool:
    """A solution that does not contradict the symbols' assumptions or make M singular."""
    for k, v in sol.items():
        if (k.is_positive and v.is_positive is False) or (k.is_real and v.is_real is False):
            return False
    det_m = sp.expand((m11**2 - m12**2).subs(sol))
    return not (det_m.is_nonpositive or is_zero(det_m))


def _solution_text(sol: dict) -> str:
    """``{k_t2: k_t1 n_1/n_2}`` → ``'k_t2 = k_t1*n_1/n_2'`` (M's entries also by (2))."""
    parts = []
    for k, v in sol.items():
        text = f"{k} = {fmt(v)}"
        if k in (m11, m12):
            poly = sign_part(sp.expand(_physical(k - v)))
            text += " (impossible by (2))" if poly.is_number else f" (by (2): {fmt(poly)} = 0)"
        parts.append(text)
    return " and ".join(parts)


@check("eq35", claim="(35): V2 is a positive definite function of (S2, S3, y2, y3, ã3, ã4), so V "
                     "is a Lyapunov function candidate",
       method="Sylvester's criterion on the symmetric part of (N K_T)⁻¹M, M's entries symbolic: "
              "leading minors, positive factors dropped (assumptions, (2)); what is left is the "
              "condition, searched for a parameter set that satisfies it (else refuted) and one "
              "that violates it", order=35.0)
def check_eq35(*, P: sp.Matrix | None = None, trials: int = 200, seed: int = 0) -> Finding:
    """Positive definiteness of the S2 block of V2.

    Examples
    --------
    >>> f = check_eq35()
    >>> f.verdict.value, f.condition.split(' (')[0]
    ('holds if', 'm12**2*(k_t1*n_1 + k_t2*n_2)**2 < 4*k_t1*k_t2*m11**2*n_1*n_2')
    """
    P = plant_P() if P is None else P
    Ps = (P + P.T) / 2
    n = Ps.shape[0]
    minors = [sp.factor(sp.cancel(Ps[:k, :k].det())) for k in range(1, n + 1)]
    signs = [sign_part(mn) for mn in minors]
    shown = "; ".join(f"minor {k + 1} = {fmt(mn)}" for k, mn in enumerate(minors))
    others = ("S3ᵀL_aS3, y2ᵀy2, y3ᵀy3 and the ã² terms are sums of squares with positive "
              "weights; ")
    if all(s.is_positive for s in signs):
        return Finding(Verdict.HOLDS, others + f"the symmetric part of the S2 block has leading "
                                               f"minors {shown}, all manifestly > 0 (Sylvester)")
    ones = {p: 1.0 for p in PHYSICAL}
    ones.update({s: 1.0 for s in sorted(_physical(Ps).free_symbols - set(ones), key=str)})

    def at(point):         # float sym P at a parameter point, its least eigenpair
        full = {**ones, **point}
        A = np.array([[evaluate(_physical(e), full) for e in row] for row in Ps.tolist()])
        w, V = np.linalg.eigh(A)
        return w[0], V[:, 0]

    for k, s in enumerate(signs):
        if s.is_nonpositive:       # this minor is ≤ 0 for every admissible parameter set
            lam, vec = at({})
            return Finding(
                Verdict.REFUTED,
                others + f"but the symmetric part of the S2 block has {shown}; minor {k + 1} has "
                f"the sign of {fmt(s)}, so it is {'<' if s.is_negative else '≤'} 0 for every "
                f"admissible parameter set and "
                f"the S2 block is never positive definite. At the counterexample (every "
                f"parameter 1) its least eigenvalue is {lam:.6g}, with S2 = ({vec[0]:.6g}, "
                f"{vec[1]:.6g}) giving S2ᵀ(N K_T)⁻¹M S2 = {lam:.6g} < 0",
                counterexample={p.name: 1.0 for p in PHYSICAL})
    open_ = [(k, s, _physical(s)) for k, s in enumerate(signs) if not _positive_by_2(s)]
    if not open_:
        return Finding(Verdict.HOLDS, others + f"the symmetric part of the S2 block has {shown}; "
                                               "all > 0 once M's entries are those of (2)")
    # a parameter set where every remaining minor is > 0, else refuted
    feasible, good, first_bad = feasibility([ps for _, _, ps in open_], trials=trials,
                                            seed=seed, strict=True)
    condition = " and ".join(rearranged(s, ">") for _, s, _ in open_)
    if good is None:
        lam, vec = at(first_bad)
        return Finding(
            Verdict.REFUTED,
            others + f"but the symmetric part of the S2 block has {shown}; positive "
            f"definiteness needs {condition}, which none of {trials} seeded parameter sets "
            f"(seed {seed}) satisfies, nor a local maximisation from the best 8 (numeric: no "
            f"symbolic proof that it is unsatisfiable). At the counterexample the least "
            f"eigenvalue is {lam:.6g} (S2 = ({vec[0]:.6g}, {vec[1]:.6g}))",
            counterexample={p.name: v for p, v in {**ones, **first_bad}.items()})
    k0, s0, ps0 = open_[0]
    f = inequality(ps0, what=f"sign factor of minor {k0 + 1} of sym P", atol=0.0)
    # where P is symmetric (the case the paper's algebra assumes), is the condition automatic?
    symmetric = _symmetry_conditions(P)
    automatic = []
    for sol in symmetric:
        if sol and all(_positive_by_2(sign_part(s.subs(sol))) for _, s, _ in open_):
            automatic.append(_solution_text(sol))
    if f.counterexample:
        lam, _ = at({s: f.counterexample[s.name] for s in ps0.free_symbols})
        note = (f"; it fails at the counterexample: {f.evidence}, where sym P has the "
                f"eigenvalue {lam:.6g}")
    else:
        note = "; no parameter set violating it was found: " + f.evidence
    where = ("is symmetric" if {} in symmetric else
             "is symmetric only where " + " or ".join(_solution_text(s) for s in symmetric)
             if symmetric else "is never symmetric")
    return Finding(
        Verdict.HOLDS_IF,
        others + f"the S2 block (N K_T)⁻¹M {where}; its symmetric part has {shown}; positive "
        f"factors dropped, Sylvester needs {condition}; {feasible} of {trials} seeded parameter "
        "sets satisfy it" + ("" if feasible else " (a local maximisation found one)") + note,
        condition_expr=sp.And(*[sp.StrictGreaterThan(sg_, 0) for _, sg_, _ in open_]),
        refutes=_violates_positive([ps for _, _, ps in open_]),
        condition=condition
        + (f" (always true where P is symmetric — {' or '.join(automatic)} — the minors are "
           "then positive by (2))" if automatic else ""),
        counterexample=f.counterexample)


def _m11():
    from .dynamics import eq2_m11
    return eq2_m11()


def _m12():
    from .dynamics import eq2_m12
    return eq2_m12()


def _nonzero_remainder(rest: sp.Expr, signals) -> callable:
    """``refutes`` of eq37: the remainder (M's entries by (2), absent signals 0) is not 0."""
    flat = _physical(rest)

    def refutes(point) -> bool:
        pt = {s: 0.0 for s in signals}
        pt.update({s: float(point[s.name]) for s in flat.free_symbols if s.name in point})
        if not flat.free_symbols <= set(pt):
            return False
        value = evaluate(flat, pt)
        return bool(np.isfinite(value) and abs(value) > 1e-9)
    return refutes


def eq37_V2dot_derived(*, P: sp.Matrix | None = None, adaptation: str = "sigma",
                       chain: Mapping | None = None) -> tuple[sp.Expr, dict]:
    """V̇2 of (35) along the plant and the chain, and the change of variables it is written in.

    Ṡ2, Ṡ3 are the chain's (17), (24) differentiated along the plant with u symbolic
    (:func:`~dsclab.symbolic.regressors.S2_dot`, ``S3_dot``, M's entries symbolic); ẏ2, ẏ3
    are (28), (29) differentiated along the chain's filters with dx̄2/dt = −Ξ1, dx̄3/dt = −Ξ2
    (the definitions of (30), (31)) and x2f, x3f by ``state_in_errors``; â̇3, â̇4 stay
    symbols.  Then u = F2 − Φ2W2 and x3 = F1 − Φ1W1(t) (an invertible change of variables,
    F1, F2 the brackets of (37)).

    Returns
    -------
    V2dot, F
        The derivative, and ``{'F1': ..., 'F2': ...}`` (the new variables as matrices).

    Examples
    --------
    >>> V2dot, F = eq37_V2dot_derived()
    >>> V2dot.has(u1), V2dot.has(F['F1'][0])
    (False, True)
    """
    ch = resolve(adaptation, chain)
    P = plant_P() if P is None else P
    F1 = sp.Matrix(sp.symbols("F11 F12", real=True))      # x3 + Φ1 W1(t), (18)–(19) exact
    F2 = sp.Matrix(sp.symbols("F21 F22", real=True))      # u + Φ2 W2, (25)
    Sd2, Sd3 = S2_dot(chain=ch), S3_dot(chain=ch)
    loop = closed_loop_rates(chain=ch, control=False, m11=m11, m12=m12)
    st = state_in_errors(chain=ch)
    ydot = {}
    for y, ys, xbar, xi, xf in ((eq28_y2(), _y2, (sg.xbar21, sg.xbar22), Xi1, (x2f1, x2f2)),
                                (eq29_y3(), _y3, (sg.xbar31, sg.xbar32), Xi2, (x3f1, x3f2))):
        rates = {**{x: loop[x] for x in xf}, **{b: -e for b, e in zip(xbar, xi)}}
        ydot.update({yi: e.subs(st) for yi, e in zip(ys, total_derivative(y, rates))})
    V2 = (sp.Rational(1, 2) * (_dot(_S2, P * _S2) + _dot(_S3, sp.diag(l_a1, l_a2) * _S3)
                               + _dot(_y2, _y2) + _dot(_y3, _y3)
                               + (a3 - ahat3)**2 / gamma3 + (a4 - ahat4)**2 / gamma4))
    rates = {S21: Sd2[0], S22: Sd2[1], S31: Sd3[0], S32: Sd3[1], **ydot,
             ahat3: sg.ahat3dot, ahat4: sg.ahat4dot}
    V2dot = total_derivative(V2, rates)
    PW2 = eq20_Phi2() * eq20_W2()
    PW1 = eq19_Phi1() * W1_of_disturbance(m11=m11, m12=m12)
    V2dot = V2dot.subs({u1: F2[0] - PW2[0], u2: F2[1] - PW2[1]})
    V2dot = V2dot.subs({x31: F1[0] - PW1[0], x32: F1[1] - PW1[1]})
    return V2dot, {"F1": F1, "F2": F2}


@check("eq37", claim="(37), first line: V̇2 along (18), (25), (30), (31) is S2ᵀ(x3 + Φ1W1) + "
                     "S3ᵀ(u + Φ2W2) − y2ᵀ(y2/τ2 − Ξ1) − y3ᵀ(y3/τ3 − Ξ2) − ã3â̇3/γ3 − ã4â̇4/γ4",
       method="chain rule on (35) with Ṡ2 = ẋ2 (plant_rhs, M's entries symbolic) − ẋ2f and "
              "Ṡ3 = ẋ3 − ẋ3f from the chain's (17), (24), ẏ from its filters and (28)–(31); "
              "u = F2 − Φ2W2, x3 = F1 − Φ1W1(t); solve the remainder's coefficients (as a "
              "polynomial in the signals) for the parameters, keep the admissible solutions "
              "under which the remainder cancels to 0 (refuted when there is none)",
       order=37.0)
def check_eq37(*, P: sp.Matrix | None = None, adaptation: str = "sigma",
               chain: Mapping | None = None) -> Finding:
    """The derivative of V2 behind the first line of (37).

    Parameters
    ----------
    P
        The S2 block of V2 (default :func:`plant_P`, from the plant).
    adaptation, chain
        The chain to read (see :func:`check_eq36`).

    Examples
    --------
    >>> f = check_eq37()
    >>> f.verdict.value, 'n_1' in f.condition or 'n1' in f.condition
    ('holds if', True)
    """
    V2dot, F = eq37_V2dot_derived(P=P, adaptation=adaptation, chain=chain)
    F1, F2 = F["F1"], F["F2"]
    ad3, ad4 = sg.ahat3dot, sg.ahat4dot
    printed = (_dot(_S2, F1) + _dot(_S3, F2) - _dot(_y2, _y2 / tau2 - Xi1)
               - _dot(_y3, _y3 / tau3 - Xi2) - (a3 - ahat3) * ad3 / gamma3
               - (a4 - ahat4) * ad4 / gamma4)
    rest = sp.factor(sp.cancel(V2dot - printed))
    if rest == 0:
        return Finding(Verdict.HOLDS, "V̇2 − (37, first line) cancels to 0")
    # V̇2 − (37) vanishes identically iff every coefficient of its numerator, as a polynomial
    # in the signals, vanishes: solve those equations for the parameters, verify each solution
    signals = [*_S2, *_S3, *_y2, *_y3, *F1, *F2, *Xi1, *Xi2, ad3, ad4, ahat3, ahat4, x21, x22,
               *FILTER_RATES, *(sg.xbar21, sg.xbar22, sg.xbar31, sg.xbar32), tau_d1, tau_d2]
    num, den = sp.fraction(sp.cancel(rest))
    present = [s for s in signals if num.has(s)]
    coeffs = sp.Poly(num, *present).coeffs() if present else [num]
    params = sorted(set().union(*[c.free_symbols for c in coeffs]), key=lambda s: s.name)
    try:
        sols = sp.solve(coeffs, params, dict=True) if params else []
    except NotImplementedError:  # pragma: no cover
        sols = None
    verified, rejected = [], []
    for sol in sols or []:
        ok = (_admissible(sol) and not is_zero(den.subs(sol))
              and is_zero(sp.cancel(rest.subs(sol))))
        (verified if ok else rejected).append(sol)
    # a point where the remainder is not 0 (so, if any, every verified condition fails there)
    others = sorted(rest.free_symbols - set(signals) - set(PHYSICAL) - {m11, m12},
                    key=lambda s: s.name)
    base = {**{p: 1.0 for p in PHYSICAL}, **{s: 1.0 for s in others}}
    rng = np.random.default_rng(0)
    candidates = [base, {**base, n2: 2.0}] + [{**base, **sample_point(PHYSICAL, rng)}
                                              for _ in range(20)]
    pt, num_rest = None, 0.0
    fixed = {S21: 1.0, S22: 0.5, F1[0]: 0.3, F1[1]: -1.0}
    for vals in (fixed, {**fixed, **sample_point([s for s in signals if s not in fixed], rng)}):
        flat = _physical(rest).subs({s: 0 for s in signals if s not in vals})
        for cand in candidates:
            num_rest = evaluate(flat, {**cand, **vals})
            if np.isfinite(num_rest) and abs(num_rest) > 1e-9:
                pt = cand
                break
        if pt is not None:
            break
    cex = None if pt is None else {**{p.name: v for p, v in pt.items()},
                                   **{s.name: v for s, v in vals.items()}}
    at_cex = (f"At the counterexample ({'S3 = y = 0' if vals is fixed else 'other signals 0'}) "
              f"the remainder is {num_rest:.6g}"
              if pt is not None else "No sampled point gave a non-zero remainder")
    shown = f"V̇2 − (37, first line) = {fmt(rest)}"
    if not verified:
        if sols is None:
            why = "the solver gave no answer"
        elif not params:
            why = f"its {len(coeffs)} coefficients (as a polynomial in the signals) are numbers"
        else:
            why = (f"solving its {len(coeffs)} coefficient equations (the numerator as a "
                   f"polynomial in the signals) for {', '.join(p.name for p in params)} gives "
                   + (" or ".join("{" + _solution_text(s) + "}" for s in rejected)
                      + ", where M is singular or the remainder does not cancel" if rejected
                      else "no solution"))
        return Finding(
            Verdict.REFUTED,
            f"{shown}; it is not identically 0 and no admissible parameter values make it so: "
            f"{why}. {at_cex}", counterexample=cex, refutes=_nonzero_remainder(rest, signals))
    alternatives = [_solution_text(s) for s in verified]
    poly = [sign_part(sp.numer(sp.together(k - v))) for s in verified for k, v in s.items()
            if len(s) == 1]
    return Finding(
        Verdict.HOLDS_IF,
        f"{shown}; the S2ᵀ(M⁻¹NK_T)⁻¹S2 term differentiates to S2ᵀ sym(P) Ṡ2, which is S2ᵀ(x3 + "
        f"Φ1W1) only when sym(P) M⁻¹ N K_T = I. Solving the {len(coeffs)} coefficient equations of "
        f"the remainder (a polynomial in the signals) for {', '.join(p.name for p in params)} "
        f"gives {len(verified)} admissible solution(s), each verified: the remainder cancels to "
        f"0 under it" + (f" ({len(rejected)} rejected: M singular or no cancellation)"
                         if rejected else "") + f". {at_cex}. Also: with W1 as printed (entries "
        "d_mi/(n_i k_ti)) the first line is only an upper bound when S2ᵢ(τ_di + d_mi) ≥ 0 — read "
        "W1 as W1(t) (eq19) and it is exact",
        condition_expr=sp.Or(*[sp.And(*[sp.Eq(k, v) for k, v in sol.items()])
                               for sol in verified]),
        refutes=_nonzero_remainder(rest, signals),
        condition=" or ".join(alternatives)
        + (f" (i.e. {fmt(sp.Mul(*poly))} = 0)" if len(poly) == len(verified) and len(poly) > 1
           else ""),
        counterexample=cex)


@check("eq37-young", claim="(37), second line: S2ᵀx3 = S2ᵀx̄3 + S2ᵀS3 + S2ᵀy3 and Young's "
                           "inequality S2ᵀΦ1W1 ≤ (S2ᵀΦ1W1)²/(2δ1²) + δ1²/2 (and for S3ᵀΦ2W2, δ2)",
       method="x3 = S3 + y3 + x̄3 solved from the chain's (24) and (29) (state_in_errors); "
              "certificate: the slack is "
              "(w1 − δ1²)²/(2δ1²) + (w2 − δ2²)²/(2δ2²)", order=37.1)
def check_eq37_young(*, second_line: sp.Expr | None = None, adaptation: str = "sigma",
                     chain: Mapping | None = None) -> Finding:
    """Line 1 → line 2 of (37).

    Examples
    --------
    >>> check_eq37_young().verdict.value
    'holds'
    """
    w1, w2 = sp.symbols("w1 w2", real=True)     # S2ᵀΦ1W1, S3ᵀΦ2W2
    xb3 = sp.Matrix([xbar31, xbar32])
    st = state_in_errors(chain=resolve(adaptation, chain))     # x3 from the chain's (24), (29)
    x3 = sp.Matrix([st[x31], st[x32]])
    first = _dot(_S2, x3) + w1 + w2
    second = (_dot(_S2, xb3) + w1**2 / (2 * delta1**2) + delta1**2 / 2
              + w2**2 / (2 * delta2**2) + delta2**2 / 2 + _dot(_S2, _S3) + _dot(_S2, _y3)) \
        if second_line is None else second_line
    return inequality(second - first, certificate=[(w1 - delta1**2)**2 / (2 * delta1**2),
                                                   (w2 - delta2**2)**2 / (2 * delta2**2)],
                      what="(37, line 2) − (37, line 1)")


def _lagrange_identity_terms(a, b):
    n = len(a)
    return [(a[i] * b[j] - a[j] * b[i])**2 for i in range(n) for j in range(i + 1, n)]


@check("eq37-cs", claim="(37), third line: (S2ᵀΦ1W1)² ≤ a3 S2ᵀΦ1Φ1ᵀS2 with a3 = ‖W1‖², and "
                        "(S3ᵀΦ2W2)² ≤ a4 S3ᵀΦ2Φ2ᵀS3 with a4 = ‖W2‖² (Cauchy–Schwarz)",
       method="certificate by Lagrange's identity ‖a‖²‖b‖² − (aᵀb)² = Σ_{i<j}(a_i b_j − a_j b_i)² "
              "for a = ΦᵀS ∈ R¹⁰ (R⁶), b = W", order=37.2)
def check_eq37_cs(*, dims: tuple[int, int] = (10, 6), weight: sp.Expr = sp.Integer(1)) -> Finding:
    """Cauchy–Schwarz with a3, a4.

    Examples
    --------
    >>> check_eq37_cs().verdict.value
    'holds'
    """
    if (eq19_Phi1().shape[1], eq20_Phi2().shape[1]) != dims:
        return Finding(Verdict.REFUTED, f"Φ1, Φ2 have {eq19_Phi1().shape[1]}, "
                                        f"{eq20_Phi2().shape[1]} columns, not {dims}")
    for n, label in zip(dims, ("Φ1ᵀS2, W1", "Φ2ᵀS3, W2")):
        a = sp.symbols(f"a_1:{n + 1}", real=True)
        b = sp.symbols(f"b_1:{n + 1}", real=True)
        slack = weight * sum(x**2 for x in b) * sum(x**2 for x in a) - sum(x * y for x, y in zip(a, b))**2
        f = inequality(slack, certificate=_lagrange_identity_terms(a, b), what=f"slack ({label})")
        if f.verdict != Verdict.HOLDS:
            return f
    return Finding(Verdict.HOLDS, f"Lagrange's identity verified symbolically in R^{dims[0]} and "
                                  f"R^{dims[1]}: slack = Σ_(i<j) (a_i b_j − a_j b_i)² "
                                  f"({dims[0] * (dims[0] - 1) // 2} and "
                                  f"{dims[1] * (dims[1] - 1) // 2} squares); with W1(t), "
                                  "a3 ≥ ‖W1(t)‖² by eq19-bound")


@check("eq38", claim="(38): substituting (21), (22), (26), (27) into (37) gives −k4‖S2‖² − "
                     "k5‖S3‖² + σ3ã3â3 + σ4ã4â4 for the S2, S3, ã3, ã4 terms",
       method="expand the terms of (37) with x̄3, u, â̇3, â̇4 as the chain defines them "
              "(controller_chain, down to S2, S3 and the filter rates; Φ1, Φ2 of (19), (20) in "
              "the printed quadratic terms) and compare with (38)", order=38.0)
def check_eq38(*, xbar3: sp.Matrix | None = None, ahat3_dot: sp.Expr | None = None,
               u: sp.Matrix | None = None, ahat4_dot: sp.Expr | None = None,
               adaptation: str = "sigma", chain: Mapping | None = None) -> Finding:
    """(37) → (38) with the chain's x̄3, u and laws.

    ``xbar3``, ``u``, ``ahat3_dot``, ``ahat4_dot`` replace the chain's; for e-modification
    or projection the σ terms of (38) are replaced by that kind's leakage (Remark 6).

    Examples
    --------
    >>> check_eq38().verdict.value
    'holds'
    """
    ch = resolve(adaptation, chain)
    keep = ERRORS + FILTER_RATES
    laws = _laws(ch)

    def chained(given, expr):
        return in_errors(expr, chain=ch, keep=keep) if given is None else given
    xbar3 = chained(xbar3, sp.Matrix([xbar31, xbar32]))
    u = chained(u, sp.Matrix([u1, u2]))
    ahat3_dot = chained(ahat3_dot, laws[2])
    ahat4_dot = chained(ahat4_dot, laws[3])
    P1, P2 = eq19_Phi1(), eq20_Phi2()
    q1 = _dot(_S2, P1 * P1.T * _S2)
    q2 = _dot(_S3, P2 * P2.T * _S3)
    line3 = (_dot(_S2, xbar3) + a3 * q1 / (2 * delta1**2) + _dot(_S3, u)
             + a4 * q2 / (2 * delta2**2) - (a3 - ahat3) * ahat3_dot / gamma3
             - (a4 - ahat4) * ahat4_dot / gamma4)
    eq38 = -k4 * _dot(_S2, _S2) - k5 * _dot(_S3, _S3) + _leakage(adaptation, (2, 3))
    return compare(line3, eq38, what="(37, line 3) − (38)")
