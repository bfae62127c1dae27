"""The Lyapunov functions (33)–(35) and the derivative identities (36)–(38).

V = V1 + V2 (33) with

    V1 = S11²/(2r) + S12²/(2r) + R S13²/(2r) + ã1²/(2γ1) + ã2²/(2γ2),          (34)
    V2 = ½ (S2ᵀ (M⁻¹NK_T)⁻¹ S2 + S3ᵀ L_a S3 + y2ᵀy2 + y3ᵀy3 + ã3²/γ3 + ã4²/γ4),  (35)

ã_j = a_j − â_j, a1 = 1/r, a2 = R/r, a3 = ‖W1‖², a4 = ‖W2‖².  The checks
differentiate them along the closed loop and compare with the paper's lines.

Examples
--------
>>> from dsclab.symbolic.lyapunov import eq34_V1
>>> eq34_V1().has(gamma1)
True
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from .adaptation import eq15_ahat_dot, eq22_ahat3_dot, eq27_ahat4_dot
from .checking import (Finding, Verdict, check, evaluate, fmt, identity, inequality, is_zero,
                       sample_point)
from .control_law import eq26_u
from .error_surfaces import eq11_error_dynamics, eq13_alpha1, eq13_heading_gain, eq13_S13_dot
from .regressors import eq19_Phi1, eq20_Phi2, feasibility, rearranged, sign_part
from .signals import (S11, S12, S13, S21, S22, S31, S32, Sb13, alpha1, alpha2, xbar31,
                      xbar32, y21, y22, y31, y32)
from .symbols import (PHYSICAL, R, ahat1, ahat2, ahat3, ahat4, delta1, delta2, gamma1, gamma2,
                      gamma3, gamma4, k1, k2, k3, k4, k5, k_t1, k_t2, l_a1, l_a2, m11, m12,
                      n1, n2, omega_r, r, sigma1, sigma2, sigma3, sigma4, tau2, tau3, v_r, x21,
                      x22)
from .virtual_control import eq14_h1, eq14_h2, eq21_xbar3

__all__ = [
    "a1", "a2", "a3", "a4", "eq34_V1", "eq35_V2", "eq36_V1dot_printed", "check_eq36",
    "check_eq35", "check_eq37", "check_eq37_young", "check_eq37_cs", "check_eq38",
]

#: The unknown constants: a1 = 1/r, a2 = R/r (14); a3 = ‖W1‖² (22), a4 = ‖W2‖² (27) as symbols.
a1, a2 = 1 / r, R / r
a3, a4 = sp.symbols("a3 a4", positive=True)
Xi1 = sp.Matrix(sp.symbols("Xi11 Xi12", real=True))
Xi2 = sp.Matrix(sp.symbols("Xi21 Xi22", real=True))
_S2 = sp.Matrix([S21, S22])
_S3 = sp.Matrix([S31, S32])
_y2 = sp.Matrix([y21, y22])
_y3 = sp.Matrix([y31, y32])


def _dot(a: sp.Matrix, b: sp.Matrix) -> sp.Expr:
    return (a.T * b)[0, 0]


def eq34_V1() -> sp.Expr:
    """V1 of (34).

    Examples
    --------
    >>> eq34_V1().subs({S11: 0, S12: 0, S13: 0, ahat1: a1, ahat2: a2})
    0
    """
    return (S11**2 / (2 * r) + S12**2 / (2 * r) + R * S13**2 / (2 * r)
            + (a1 - ahat1)**2 / (2 * gamma1) + (a2 - ahat2)**2 / (2 * gamma2))


def _P(m11_=m11, m12_=m12) -> sp.Matrix:
    """(M⁻¹ N K_T)⁻¹ = (N K_T)⁻¹ M."""
    return sp.diag(1 / (n1 * k_t1), 1 / (n2 * k_t2)) * sp.Matrix([[m11_, m12_], [m12_, m11_]])


def eq35_V2() -> sp.Expr:
    """V2 of (35), M's entries as the symbols m11, m12.

    Examples
    --------
    >>> eq35_V2().has(a3, a4)
    True
    """
    return sp.Rational(1, 2) * (_dot(_S2, _P() * _S2) + _dot(_S3, sp.diag(l_a1, l_a2) * _S3)
                                + _dot(_y2, _y2) + _dot(_y3, _y3)
                                + (a3 - ahat3)**2 / gamma3 + (a4 - ahat4)**2 / gamma4)


def eq36_V1dot_printed() -> tuple[sp.Expr, sp.Expr]:
    """The two lines of (36): V̇1 before and after substituting (14), (15).

    Examples
    --------
    >>> first, second = eq36_V1dot_printed()
    >>> second.has(k2), first.has(k2)
    (True, False)
    """
    g = eq13_heading_gain()
    phi = sp.atan(k1 * S12 * v_r)
    at1, at2 = a1 - ahat1, a2 - ahat2
    ad = eq15_ahat_dot()
    first = (S11 * (-(x21 + x22) / 2 + a1 * v_r * sp.cos(Sb13))
             + S13 * (a2 * (omega_r + alpha1) + a1 * v_r * alpha2 * S12 - g * (x21 - x22) / 2)
             - S12 * v_r * sp.sin(phi) / r - at1 * ad[0] / gamma1 - at2 * ad[1] / gamma2)
    second = (-k2 * S11**2 - S12 * v_r * sp.sin(phi) / r - k3 * S13**2
              - sp.Rational(1, 2) * (k1 * v_r)**4 * S11**4 - sp.Rational(1, 2) * S13**4
              + sigma1 * at1 * ahat1 + sigma2 * at2 * ahat2
              - (S21 + S22 + y21 + y22) / 2 * S11
              - g * (S21 - S22 + y21 - y22) / 2 * S13)
    return first, second


@check("eq36", claim="(33)–(36): the derivative of V1 (34) along (11)–(15), (17), (28) equals "
                     "both lines of (36) exactly",
       method="chain rule on (34) with (11), (13) (checks eq11, eq13), sin S̄13 = −sin φ + S13 α2 "
              "(check eq36-sin), x2 = S2 + y2 + x̄2; cancel the rational difference",
       order=36.0)
def check_eq36(*, printed: tuple[sp.Expr, sp.Expr] | None = None) -> Finding:
    """V̇1 against (36).

    Examples
    --------
    >>> check_eq36().verdict.value
    'holds'
    """
    first, second = eq36_V1dot_printed() if printed is None else printed
    phi = sp.atan(k1 * S12 * v_r)
    sin_id = {sp.sin(Sb13): -sp.sin(phi) + S13 * alpha2}
    dyn = eq11_error_dynamics()
    rates = {S11: dyn[0], S12: dyn[1], S13: eq13_S13_dot() - eq13_alpha1() + alpha1,
             ahat1: eq15_ahat_dot()[0], ahat2: eq15_ahat_dot()[1]}
    V1 = eq34_V1()
    V1dot = sp.Add(*[sp.diff(V1, s) * e for s, e in rates.items()]).subs(sin_id)
    first = first.subs(sin_id)
    f1 = identity(V1dot, first, what="V̇1 − (36, first line)")
    if f1.verdict != Verdict.HOLDS:
        return f1
    x2 = {x21: S21 + y21 + eq14_h1() + eq14_h2(), x22: S22 + y22 + eq14_h1() - eq14_h2()}
    f2 = identity(first.subs(x2), second.subs(sin_id), what="(36, first line) − (36, second line) "
                                                             "with (14), (17), (28)")
    if f2.verdict != Verdict.HOLDS:
        return f2
    return Finding(Verdict.HOLDS, "V̇1 − (36, first line) and, with x2 = S2 + y2 + x̄2 and (14), "
                                  "(15), (36, first line) − (36, second line) cancel to 0")


def _physical(expr: sp.Expr) -> sp.Expr:
    return sp.sympify(expr).subs({m11: _m11(), m12: _m12()})


def _positive_by_2(expr: sp.Expr) -> bool:
    """Positive by the symbols' assumptions, or once M's entries are those of (2)."""
    return bool(expr.is_positive or sp.expand(_physical(expr)).is_positive)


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
    P = _P() if P is None else P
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


@check("eq37", claim="(37), first line: V̇2 along (18), (25), (30), (31) is S2ᵀ(x3 + Φ1W1) + "
                     "S3ᵀ(u + Φ2W2) − y2ᵀ(y2/τ2 − Ξ1) − y3ᵀ(y3/τ3 − Ξ2) − ã3â̇3/γ3 − ã4â̇4/γ4",
       method="chain rule on (35) with Ṡ2 = M⁻¹NK_T F1, L_a Ṡ3 = F2 (checks eq19, eq25), M's "
              "entries symbolic; solve the remainder's coefficients (as a polynomial in the "
              "signals) for the parameters, keep the admissible solutions under which the "
              "remainder cancels to 0 (refuted when there is none)",
       order=37.0)
def check_eq37(*, P: sp.Matrix | None = None) -> Finding:
    """The derivative of V2 behind the first line of (37).

    Examples
    --------
    >>> f = check_eq37()
    >>> f.verdict.value, 'n_1' in f.condition or 'n1' in f.condition
    ('holds if', True)
    """
    P = _P() if P is None else P
    F1 = sp.Matrix(sp.symbols("F11 F12", real=True))      # x3 + Φ1 W1(t), (18)–(19) exact
    F2 = sp.Matrix(sp.symbols("F21 F22", real=True))      # u + Φ2 W2, (25)
    G = sp.diag(n1 * k_t1, n2 * k_t2)
    M = sp.Matrix([[m11, m12], [m12, m11]])
    ad3, ad4 = sp.symbols("ahat3dot ahat4dot", real=True)
    rates_S2 = M.inv() * G * F1
    rates_S3 = sp.diag(1 / l_a1, 1 / l_a2) * F2
    V2 = (sp.Rational(1, 2) * (_dot(_S2, P * _S2) + _dot(_S3, sp.diag(l_a1, l_a2) * _S3)
                               + _dot(_y2, _y2) + _dot(_y3, _y3)
                               + (a3 - ahat3)**2 / gamma3 + (a4 - ahat4)**2 / gamma4))
    rates = {S21: rates_S2[0], S22: rates_S2[1], S31: rates_S3[0], S32: rates_S3[1],
             y21: -y21 / tau2 + Xi1[0], y22: -y22 / tau2 + Xi1[1],
             y31: -y31 / tau3 + Xi2[0], y32: -y32 / tau3 + Xi2[1], ahat3: ad3, ahat4: ad4}
    V2dot = sp.Add(*[sp.diff(V2, s) * e for s, e in rates.items()])
    printed = (_dot(_S2, F1) + _dot(_S3, F2) - _dot(_y2, _y2 / tau2 - Xi1)
               - _dot(_y3, _y3 / tau3 - Xi2) - (a3 - ahat3) * ad3 / gamma3
               - (a4 - ahat4) * ad4 / gamma4)
    rest = sp.factor(sp.cancel(V2dot - printed))
    if rest == 0:
        return Finding(Verdict.HOLDS, "V̇2 − (37, first line) cancels to 0")
    # V̇2 − (37) vanishes identically iff every coefficient of its numerator, as a polynomial
    # in the signals, vanishes: solve those equations for the parameters, verify each solution
    signals = [*_S2, *_S3, *_y2, *_y3, *F1, *F2, *Xi1, *Xi2, ad3, ad4, ahat3, ahat4]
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
            f"{why}. {at_cex}", counterexample=cex)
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
        condition=" or ".join(alternatives)
        + (f" (i.e. {fmt(sp.Mul(*poly))} = 0)" if len(poly) == len(verified) and len(poly) > 1
           else ""),
        counterexample=cex)


@check("eq37-young", claim="(37), second line: S2ᵀx3 = S2ᵀx̄3 + S2ᵀS3 + S2ᵀy3 and Young's "
                           "inequality S2ᵀΦ1W1 ≤ (S2ᵀΦ1W1)²/(2δ1²) + δ1²/2 (and for S3ᵀΦ2W2, δ2)",
       method="x3 = S3 + y3 + x̄3 by (24), (29); certificate: the slack is "
              "(w1 − δ1²)²/(2δ1²) + (w2 − δ2²)²/(2δ2²)", order=37.1)
def check_eq37_young(*, second_line: sp.Expr | None = None) -> Finding:
    """Line 1 → line 2 of (37).

    Examples
    --------
    >>> check_eq37_young().verdict.value
    'holds'
    """
    w1, w2 = sp.symbols("w1 w2", real=True)     # S2ᵀΦ1W1, S3ᵀΦ2W2
    xb3 = sp.Matrix([xbar31, xbar32])
    x3 = _S3 + _y3 + xb3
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
       method="expand the terms of (37) with x̄3, â̇3, u, â̇4 of (21), (22), (26), (27) "
              "(Φ1, Φ2 as in (19), (20)) and compare with (38)", order=38.0)
def check_eq38(*, xbar3: sp.Matrix | None = None, ahat3_dot: sp.Expr | None = None,
               u: sp.Matrix | None = None, ahat4_dot: sp.Expr | None = None) -> Finding:
    """(37) → (38).

    Examples
    --------
    >>> check_eq38().verdict.value
    'holds'
    """
    xbar3 = eq21_xbar3() if xbar3 is None else xbar3
    ahat3_dot = eq22_ahat3_dot() if ahat3_dot is None else ahat3_dot
    u = eq26_u() if u is None else u
    ahat4_dot = eq27_ahat4_dot() if ahat4_dot is None else ahat4_dot
    P1, P2 = eq19_Phi1(), eq20_Phi2()
    q1 = _dot(_S2, P1 * P1.T * _S2)
    q2 = _dot(_S3, P2 * P2.T * _S3)
    line3 = (_dot(_S2, xbar3) + a3 * q1 / (2 * delta1**2) + _dot(_S3, u)
             + a4 * q2 / (2 * delta2**2) - (a3 - ahat3) * ahat3_dot / gamma3
             - (a4 - ahat4) * ahat4_dot / gamma4)
    eq38 = (-k4 * _dot(_S2, _S2) - k5 * _dot(_S3, _S3) + sigma3 * (a3 - ahat3) * ahat3
            + sigma4 * (a4 - ahat4) * ahat4)
    return identity(line3, eq38, what="(37, line 3) − (38)")


