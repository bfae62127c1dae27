"""The last step of the proof: from (36) and (38) to (39), Theorem 1 and Remark 5.

Each inequality of the chain is checked with a certificate: the slack
(right side minus left side) is written as a sum of terms that are manifestly
non-negative — squares, products of non-negative symbols — or, where an
assumption is needed, non-negative *under a named condition* (then the
verdict is "holds if" and the condition is the list of those factors).
Absolute values are removed by a sign-case split (x = ±p, p ≥ 0).

Examples
--------
>>> from dsclab.symbolic.stability import check_eq39_young
>>> check_eq39_young().verdict.value
'holds'
"""

from __future__ import annotations

import itertools
from typing import Sequence

import sympy as sp

from .checking import Finding, Verdict, check, fmt, inequality, is_zero
from .error_surfaces import eq13_heading_gain
from .signals import S11, S12, S13
from .section4 import SECTION4_GAINS, SECTION4_PHYSICAL, SECTION4_VR_MAX
from .symbols import (R, delta1, delta2, gamma1, gamma2, gamma3, gamma4, k1, k_t1, k_t2, l_a1,
                      l_a2, n1, n2, r,
                      sigma1, sigma2, sigma3, sigma4, v_r)

__all__ = [
    "check_eq39_abs", "check_eq39_young", "check_eq39_gains", "check_eq39_Vp", "check_eq39_zeta",
    "check_eq39_sets", "check_theorem1", "check_remark5", "zeta_bounds", "epsilon",
]

_nn = dict(nonnegative=True)
# magnitudes |S11|, |S13|, |S21|, |S22|, |y21|, |y22|, ‖S3‖, ‖y3‖, ‖Ξ1‖, ‖Ξ2‖, |k1 v_r|, ‖S2‖, ‖y2‖
A, B, s1, s2, q1, q2, nS3, ny3, X1, X2, K, nS2, ny2 = sp.symbols(
    "A B s1 s2 q1 q2 nS3 ny3 X1 X2 K nS2 ny2", **_nn)
delta3, delta4 = sp.symbols("delta3 delta4", positive=True)
k2s, k3s, k4s, k5s, tau2s, tau3s = sp.symbols("k2s k3s k4s k5s tau2s tau3s", positive=True)
p1, p2, zeta, mu = sp.symbols("p1 p2 zeta mu", positive=True)
a_sym = sp.symbols("a1:5", positive=True)
at_sym = sp.symbols("atilde1:5", real=True)
SIGMAS = (sigma1, sigma2, sigma3, sigma4)
GAMMAS = (gamma1, gamma2, gamma3, gamma4)




def section4_a() -> dict[str, float]:
    """a1 = 1/r, a2 = R/r, a3 = ‖W1‖², a4 = ‖W2‖² at the Section IV parameters (W of (19), (20)).

    Examples
    --------
    >>> round(section4_a()["a2"], 6)
    5.0
    """
    from .lyapunov import unknown_constants   # lyapunov imports the chain's checks
    from .symbols import PHYSICAL
    values = unknown_constants({p: SECTION4_PHYSICAL[p.name] for p in PHYSICAL})
    return dict(zip(("a1", "a2", "a3", "a4"), values.values()))


def _sign_cases(expr: sp.Expr, variables: Sequence[sp.Symbol]):
    """Yield ``expr`` with each variable replaced by ±p (p ≥ 0), so Abs(·) disappears."""
    mags = [sp.Symbol(f"{v.name}_abs", nonnegative=True) for v in variables]
    for signs in itertools.product((1, -1), repeat=len(variables)):
        yield signs, sp.expand(expr.subs({v: s * m for v, s, m in zip(variables, signs, mags)}))


@check("eq39-abs", claim="(36) + (38) ≤ the first bound after (38): the cross terms of (36) are "
                         "bounded by their absolute values, S2ᵀS3, S2ᵀy3, y2ᵀΞ1, y3ᵀΞ2 by norms",
       method="sign-case split (2⁷ cases) of the (36) cross terms, each case a sum of "
              "non-negative monomials; Cauchy–Schwarz by the certificate ‖a‖‖b‖(‖a‖‖b‖ − aᵀb) = "
              "½‖‖b‖a − ‖a‖b‖²", order=39.0)
def check_eq39_abs(*, bound_factor: sp.Expr = sp.Rational(1, 2)) -> Finding:
    """Absolute values and norms in the first bound of V̇.

    Examples
    --------
    >>> check_eq39_abs().verdict.value
    'holds'
    """
    S21, S22, y21, y22, G = sp.symbols("S21 S22 y21 y22 G", real=True)   # G: heading gain of (13)
    lhs = (-(S21 + S22 + y21 + y22) / 2 * S11 - G * (S21 - S22 + y21 - y22) / 2 * S13)
    rhs = bound_factor * ((sp.Abs(S21) + sp.Abs(S22) + sp.Abs(y21) + sp.Abs(y22)) * sp.Abs(S11)
                          + sp.Abs(G) * (sp.Abs(S21) + sp.Abs(S22) + sp.Abs(y21) + sp.Abs(y22))
                          * sp.Abs(S13))
    n = 0
    for signs, case in _sign_cases(rhs - lhs, (S11, S13, S21, S22, y21, y22, G)):
        n += 1
        if not (case == 0 or case.is_nonnegative):
            f = inequality(rhs - lhs, what="slack of the (36) cross terms")
            return Finding(f.verdict if f.verdict != Verdict.HOLDS else Verdict.REFUTED,
                           f"sign case {signs}: slack {fmt(case)} not ≥ 0; " + f.evidence,
                           counterexample=f.counterexample)
    # Cauchy–Schwarz for 2-vectors: ‖a‖‖b‖(‖a‖‖b‖ − aᵀb) = ½‖ ‖b‖a − ‖a‖b ‖², so the slack is
    # ≥ 0 where ‖a‖‖b‖ > 0 (and 0 where it vanishes); checked modulo ‖a‖² = Σa², ‖b‖² = Σb²
    a = sp.symbols("u1 u2", real=True)
    b = sp.symbols("w1 w2", real=True)
    na, nb = sp.symbols("na nb", nonnegative=True)
    cs = na * nb * (na * nb - (a[0] * b[0] + a[1] * b[1])) \
        - sum((nb * ai - na * bi)**2 for ai, bi in zip(a, b)) / 2
    cs = sp.expand(sp.expand(cs).subs({na**2: a[0]**2 + a[1]**2}).subs({nb**2: b[0]**2 + b[1]**2}))
    if not is_zero(cs):
        return Finding(Verdict.NUMERIC_ONLY, f"Cauchy–Schwarz certificate not verified: {fmt(cs)}")
    return Finding(Verdict.HOLDS, f"{n} sign cases of the (36) cross terms, each slack a sum of "
                                  "non-negative monomials; ‖a‖‖b‖(‖a‖‖b‖ − aᵀb) = ½‖‖b‖a − ‖a‖b‖² "
                                  "for S2ᵀS3, S2ᵀy3, y2ᵀΞ1, y3ᵀΞ2")


#: The constants of the second bound after (38): coefficients of S11², S13², ‖S2‖², ‖S3‖², ‖y2‖², ‖y3‖².
PAPER_CONSTANTS = (1, 1, sp.Rational(7, 4), sp.Rational(1, 2), sp.Rational(3, 4), sp.Rational(1, 2))


@check("eq39-young", claim="the second bound after (38): with |k1 v_r S11/(1 + (k1 v_r S12)²)| ≤ "
                           "|k1 v_r S11| and Young's inequality the cross terms cost exactly 1·S11², "
                           "1·S13², 7/4‖S2‖², 1/2‖S3‖², 3/4‖y2‖², 1/2‖y3‖² (plus the δ3, δ4 terms)",
       method="certificate: slack = Σ_σ[¼(σ−|S11|)² + ¼(σ−|S13|)² + ¼(|k1v_rS11||S13|−σ)² + "
              "⅛((k1v_rS11)²−S13²)²] + ½(‖S2‖−‖S3‖)² + ½(‖S2‖−‖y3‖)² + Young terms in δ3, δ4, "
              "modulo ‖S2‖² = S21² + S22², ‖y2‖² = y21² + y22²; numeric search if it fails",
       order=39.1)
def check_eq39_young(*, constants: Sequence[sp.Expr] = PAPER_CONSTANTS, seed: int = 0) -> Finding:
    """The Young step with the paper's constants 7/4, 3/4, 1, 1/2.

    Examples
    --------
    >>> check_eq39_young(constants=(1, 1, sp.Rational(3, 2), sp.Rational(1, 2),
    ...                             sp.Rational(3, 4), sp.Rational(1, 2))).verdict.value
    'refuted'
    """
    cS11, cS13, cS2, cS3, cy2, cy3 = (sp.nsimplify(c) for c in constants)
    sig = (s1, s2, q1, q2)
    cross = (sum(sig) * A / 2 + (1 + K * A) * sum(sig) / 2 * B + nS2 * nS3 + nS2 * ny3
             + ny2 * X1 + ny3 * X2 - sp.Rational(1, 2) * K**4 * A**4 - sp.Rational(1, 2) * B**4)
    cost = (cS11 * A**2 + cS13 * B**2 + cS2 * nS2**2 + cS3 * nS3**2 + cy2 * ny2**2 + cy3 * ny3**2
            + ny2**2 * X1**2 / (2 * delta3) + ny3**2 * X2**2 / (2 * delta4) + delta3 / 2 + delta4 / 2)
    cert = [t for sg in sig for t in (
        (sg - A)**2 / 4, (sg - B)**2 / 4, (K * A * B - sg)**2 / 4, (K**2 * A**2 - B**2)**2 / 8)]
    cert += [(nS2 - nS3)**2 / 2, (nS2 - ny3)**2 / 2, (ny2 * X1 - delta3)**2 / (2 * delta3),
             (ny3 * X2 - delta4)**2 / (2 * delta4)]
    f = inequality(cost - cross, certificate=cert,
                   relations={nS2**2: s1**2 + s2**2, ny2**2: q1**2 + q2**2},
                   numeric_subs={nS2: sp.sqrt(s1**2 + s2**2), ny2: sp.sqrt(q1**2 + q2**2)},
                   seed=seed, box=2.0, trials=600, what="cost − cross terms")
    # the gain factor: |G| ≤ 1 + |k1 v_r S11|, G the heading gain of (13)
    g = eq13_heading_gain()
    gap = sp.factor(sp.Abs(k1 * v_r * S11) - sp.Abs(g - 1))
    if not gap.is_nonnegative:
        return Finding(Verdict.NUMERIC_ONLY, f"|gain − 1| ≤ |k1 v_r S11| not shown: {fmt(gap)}")
    if f.verdict == Verdict.HOLDS:
        # tightness: every square of the certificate vanishes at one point, so no constant
        # can be lowered (the slack would be negative there)
        tight = {A: 1, B: 1, K: 1, s1: 1, s2: 1, q1: 1, q2: 1, nS3: sp.sqrt(2), ny3: sp.sqrt(2),
                 X1: delta3 / sp.sqrt(2), X2: delta4 / sp.sqrt(2)}
        at = sp.simplify((cost - cross).subs({nS2: sp.sqrt(2), ny2: sp.sqrt(2)}).subs(tight))
        return Finding(Verdict.HOLDS, f.evidence + "; and |k1v_rS11| − |gain − 1| = "
                       f"{fmt(gap)} ≥ 0, so |gain| ≤ 1 + |k1 v_r S11|. The slack is {fmt(at)} at "
                       "|S11| = |S13| = |S2i| = |y2i| = |k1 v_r| = 1, ‖S3‖ = ‖y3‖ = √2, ‖Ξi‖ = "
                       "δ_{i+2}/√2: the constants are tight and cannot be lowered")
    return f


def epsilon() -> sp.Expr:
    """ε of (39): (δ1² + δ2² + δ3 + δ4 + Σ σ_j a_j²)/2.

    Examples
    --------
    >>> epsilon().has(delta3)
    True
    """
    return (delta1**2 + delta2**2 + delta3 + delta4
            + sum(s * a**2 for s, a in zip(SIGMAS, a_sym))) / 2


@check("eq39-gains", claim="(39), first line: with k2 = 1 + k2*, k3 = 1 + k3*, k4 = 7/4 + k4*, "
                           "k5 = 1/2 + k5*, 1/τ2 = 3/4 + p1²/(2δ3) + τ2*, 1/τ3 = 1/2 + p2²/(2δ4) + "
                           "τ3* and σ_j ã_j â_j ≤ −σ_j ã_j²/2 + σ_j a_j²/2 the bound becomes (39) "
                           "with ε = (δ1² + δ2² + δ3 + δ4 + Σσ_j a_j²)/2",
       method="substitute the gains, â_j = a_j − ã_j; certificate: slack = Σ σ_j â_j²/2",
       order=39.2)
def check_eq39_gains(*, eps: sp.Expr | None = None) -> Finding:
    """The gain substitution and the σ-modification bound.

    Examples
    --------
    >>> check_eq39_gains().verdict.value
    'holds'
    """
    eps = epsilon() if eps is None else eps
    k2, k3, k4, k5 = 1 + k2s, 1 + k3s, sp.Rational(7, 4) + k4s, sp.Rational(1, 2) + k5s
    inv_tau2 = sp.Rational(3, 4) + p1**2 / (2 * delta3) + tau2s
    inv_tau3 = sp.Rational(1, 2) + p2**2 / (2 * delta4) + tau3s
    Vp_term = sp.Symbol("W_S12", nonnegative=True)           # (1/r) S12 v_r sin(arctan(k1 S12 v_r))
    ahat = [a - at for a, at in zip(a_sym, at_sym)]
    before = (-(k2 - 1) * A**2 - Vp_term - (k3 - 1) * B**2 - (k4 - sp.Rational(7, 4)) * nS2**2
              - (k5 - sp.Rational(1, 2)) * nS3**2 - (inv_tau2 - sp.Rational(3, 4)) * ny2**2
              - (inv_tau3 - sp.Rational(1, 2)) * ny3**2 + ny2**2 * X1**2 / (2 * delta3)
              + ny3**2 * X2**2 / (2 * delta4) + delta3 / 2 + delta4 / 2 + delta1**2 / 2
              + delta2**2 / 2 + sum(s * at * ah for s, at, ah in zip(SIGMAS, at_sym, ahat)))
    after = (-k2s * A**2 - Vp_term - k3s * B**2 - k4s * nS2**2 - k5s * nS3**2
             - sum(s * at**2 / 2 for s, at in zip(SIGMAS, at_sym))
             - (tau2s * ny2**2 + (1 - X1**2 / p1**2) * p1**2 * ny2**2 / (2 * delta3))
             - (tau3s * ny3**2 + (1 - X2**2 / p2**2) * p2**2 * ny3**2 / (2 * delta4)) + eps)
    cert = [s * ah**2 / 2 for s, ah in zip(SIGMAS, ahat)]
    return inequality(after - before, certificate=cert, what="(39, first line) − previous bound")


@check("eq39-Vp", claim="S12 v_r sin(arctan(k1 S12 v_r)) ≥ 0 for all S12 and t, so V_p ≤ "
                        "S12²/(2r) and the S12 term of (39) is non-positive",
       method="sin(arctan x) = x/√(1+x²): the term is k1 v_r² S12²/√(1 + (k1 S12 v_r)²) "
              "(certificate, for every real v_r, not only v_r > 0)", order=39.3)
def check_eq39_Vp(*, term: sp.Expr | None = None) -> Finding:
    """Non-negativity of the S12 term.

    Examples
    --------
    >>> check_eq39_Vp().verdict.value
    'holds'
    """
    vr = sp.Symbol("v_r", real=True)                  # any sign: the claim does not need v_r > 0
    term = S12 * vr * sp.sin(sp.atan(k1 * S12 * vr)) if term is None else term.subs(v_r, vr)
    form = k1 * (S12 * vr)**2 / sp.sqrt(1 + (k1 * S12 * vr)**2)
    return inequality(term, certificate=[form], what="S12 v_r sin(arctan(k1 S12 v_r))")


def zeta_bounds(*, M_m: sp.Expr = sp.Symbol("M_m", positive=True),
                L_aM: sp.Expr = sp.Symbol("L_aM", positive=True)) -> list[sp.Expr]:
    """The entries of ζ's min in (39): r k2*, 1, (r/R) k3*, M_m k4*, k5*/L_aM, τ2*, τ3*, σ_jγ_j/2.

    Examples
    --------
    >>> len(zeta_bounds())
    11
    """
    return ([r * k2s, sp.Integer(1), r / R * k3s, M_m * k4s, k5s / L_aM, tau2s, tau3s]
            + [s * g / 2 for s, g in zip(SIGMAS, GAMMAS)])


@check("eq39-zeta", claim="(39), last step: the first line of (39) ≤ −2ζ(V − V_p) + ε with "
                          "0 < ζ < min[r k2*, 1, (r/R)k3*, M_m k4*, k5*/L_a,M, τ2*, τ3*, σ_jγ_j/2]",
       method="block by block: slack = Σ (bound_i − ζ)·(manifestly non-negative) + "
              "(1 − ‖Ξ_i‖²/p_i²)(…); sign cases for m12 and for the larger L_a entry; the "
              "factors that are not manifestly ≥ 0 are the conditions", order=39.4)
def check_eq39_zeta(*, bounds: Sequence[sp.Expr] | None = None) -> Finding:
    """The final comparison with V (symmetric P, i.e. n1 k_t1 = n2 k_t2 = g).

    Examples
    --------
    >>> f = check_eq39_zeta()
    >>> f.verdict.value, 'A1' in f.condition
    ('holds if', True)
    """
    g, mu12, m11 = sp.symbols("g mu12 m11", positive=True)
    S21, S22, S31, S32 = sp.symbols("S21 S22 S31 S32", real=True)
    Wt = sp.Symbol("W_S12", nonnegative=True)     # S12 v_r sin(arctan(...)) ≥ 0 (eq39-Vp)
    cases = []
    for sgn, (lhi, llo) in itertools.product((1, -1), ((l_a1, l_a2), (l_a2, l_a1))):
        m12 = sgn * mu12
        M_m = g / (m11 + mu12)                          # λ_min(M⁻¹ N K_T) for N K_T = g I
        b = zeta_bounds(M_m=M_m, L_aM=lhi) if bounds is None else list(bounds)
        quadS2 = (m11 * (S21**2 + S22**2) + 2 * m12 * S21 * S22) / g       # S2ᵀ(M⁻¹NK_T)⁻¹S2
        quadS3 = lhi * S31**2 + llo * S32**2
        lhs = (-k2s * S11**2 - Wt / r - k3s * S13**2 - k4s * (S21**2 + S22**2)
               - k5s * (S31**2 + S32**2) - sum(s * at**2 / 2 for s, at in zip(SIGMAS, at_sym))
               - tau2s * ny2**2 - tau3s * ny3**2)
        V_minus_Vp = (S11**2 / (2 * r) + Wt / (2 * r) + R * S13**2 / (2 * r)
                      + sum(at**2 / (2 * gm) for at, gm in zip(at_sym, GAMMAS))
                      + quadS2 / 2 + quadS3 / 2 + ny2**2 / 2 + ny3**2 / 2)
        slack = sp.expand(-2 * zeta * V_minus_Vp - lhs)
        gap = sp.Symbol("Delta", nonnegative=True)   # L_aM − the smaller entry
        terms = [(b[0] - zeta) * S11**2 / r, (b[1] - zeta) * Wt / r, (b[2] - zeta) * R * S13**2 / r,
                 (b[3] - zeta) * (m11 + mu12) / g * (S21**2 + S22**2),
                 zeta * mu12 / g * (S21 - sgn * S22)**2,
                 (b[4] - zeta) * lhi * (S31**2 + S32**2), zeta * gap * S32**2,
                 (b[5] - zeta) * ny2**2, (b[6] - zeta) * ny3**2] + \
            [(bj - zeta) * at**2 / gm for bj, at, gm in zip(b[7:], at_sym, GAMMAS)]
        rest = sp.expand(sp.expand(slack - sp.Add(*terms)).subs(llo, lhi - gap))
        if not is_zero(rest):
            return _zeta_counterexample(slack.subs(llo, lhi - gap), terms, b, rest, sgn, lhi)
        cases.append((sgn, lhi))
    return Finding(
        Verdict.HOLDS_IF,
        f"in all {len(cases)} cases (sign of m12 × larger L_a entry) slack = Σ (bound_i − ζ)·"
        "(non-negative) + ζ|m12|(S21 ∓ S22)²/g + ζ(L_a,M − l_a,min)S3j², with M_m = g/(m11 + |m12|)"
        " the smallest eigenvalue of M⁻¹NK_T. The dropped terms −Σ(1 − ‖Ξ_i‖²/p_i²)p_i²‖y_{i+1}‖²"
        "/(2δ_{i+2}) are ≤ 0 only where ‖Ξ_i‖ ≤ p_i",
        condition_expr=sp.And(*[zeta <= b for b in zeta_bounds(M_m=sp.Symbol("M_m", positive=True),
                                                                L_aM=sp.Symbol("L_aM", positive=True))],
                              sp.Eq(n1 * k_t1, n2 * k_t2), X1 <= p1, X2 <= p2),
        condition="ζ ≤ every entry of the min (each factor bound_i − ζ ≥ 0); (M⁻¹NK_T)⁻¹ symmetric, "
                  "i.e. n1 k_t1 = n2 k_t2 (see eq37) so that λ_max((M⁻¹NK_T)⁻¹) = 1/M_m; the state "
                  "in A1 ∩ A2, where ‖Ξ1‖ ≤ p1, ‖Ξ2‖ ≤ p2")


def _zeta_counterexample(slack, terms, b, rest, sgn, lhi) -> Finding:
    """The certificate failed: take ζ equal to the bound of a failing block, search that block."""
    state = {S11, S13, ny2, ny3, sp.Symbol("W_S12", nonnegative=True), *at_sym,
             *sp.symbols("S21 S22 S31 S32", real=True)}
    for i, bound in enumerate(b):
        blk = [t for t in terms if t.has(bound)]
        own = set().union(*(t.free_symbols & state for t in blk))
        if not own or not (rest.free_symbols & own):
            continue
        local = slack.subs({v: 0 for v in state - own}).subs(zeta, bound)
        f = inequality(local, what=f"slack with ζ = {fmt(bound)}")
        if f.verdict == Verdict.REFUTED:
            return Finding(Verdict.REFUTED, f"case m12 = {sgn}·|m12|, L_a,M = {lhi}: with ζ at the "
                           f"bound {fmt(bound)} " + f.evidence, counterexample=f.counterexample)
    return Finding(Verdict.NUMERIC_ONLY, f"certificate fails (slack − Σ terms = {fmt(rest)}), no "
                                         "counterexample found")


def _state_vars(expr) -> set:
    """Names of closed-loop state variables an expression depends on."""
    names = {"S11", "S12", "S13", "S21", "S22", "S31", "S32", "y21", "y22", "y31", "y32",
             "ahat1", "ahat2", "ahat3", "ahat4"}
    return {s.name for s in expr.free_symbols if s.name in names}


def _A2_corrected() -> sp.Rel:
    """The corrected A2 of eq39-sets as a relational; (M⁻¹NK_T)⁻¹ read off the plant."""
    from .lyapunov import plant_P
    from .signals import S21, S22, S31, S32, y21, y22, y31, y32
    S2 = sp.Matrix([S21, S22])
    form = (S11**2 / r + S12**2 / r + R * S13**2 / r + (S2.T * plant_P() * S2)[0]
            + l_a1 * S31**2 + l_a2 * S32**2 + y21**2 + y22**2 + y31**2 + y32**2
            + sum(at**2 / g for at, g in zip(at_sym[:3], GAMMAS[:3])))
    return sp.Le(form, 2 * mu)


@check("eq39-sets", claim="A1 and A2 after (38) are compact in R⁹ and R¹⁴ and contain the "
                          "variables of Ξ1 and Ξ2, so ‖Ξ1‖ ≤ p1 on A1 and ‖Ξ2‖ ≤ p2 on A2",
       method="count the variables of A1 and A2 as printed; collect the state variables Ξ1 "
              "(from −dx̄2/dt) and Ξ2 (from −dx̄3/dt with the rates of x2, ẋ2f, S2, â3) depend on",
       order=39.5)
def check_eq39_sets(*, A2_S_block: str = "S3") -> Finding:
    """The sets A1, A2 of the proof.

    Parameters
    ----------
    A2_S_block
        Which vector the (M⁻¹NK_T)⁻¹ quadratic form of A2 is written in: the
        paper prints ``S3``; ``S2`` is the corrected set.

    Examples
    --------
    >>> f = check_eq39_sets()
    >>> f.verdict.value, 'S2' in f.corrected
    ('misprint', True)
    """
    from .boundary_layer import eq30_Xi1, kinematic_rates
    from .virtual_control import eq21_xbar3
    from .adaptation import eq22_ahat3_dot
    A1 = {"S11", "S12", "S13", "S21", "S22", "y21", "y22", "ahat1", "ahat2"}
    block = {"S2": {"S21", "S22"}, "S3": {"S31", "S32"}}[A2_S_block]
    A2 = {"S11", "S12", "S13", "S31", "S32", "y21", "y22", "y31", "y32",
          "ahat1", "ahat2", "ahat3"} | block
    xi1 = _state_vars(eq30_Xi1())
    # Ξ2 = −dx̄3/dt: x̄3 and â̇3 depend on S2, x2, ẋ2f, â3; x2 = S2 + y2 + x̄2 (S1, â1, â2);
    # ẋ2f = −y2/τ2 with rate (y2/τ2 − Ξ1)/τ2; ẋ2 = M⁻¹(… N K_T x3) with x3 = S3 + y3 + x̄3
    x2 = {"S21", "S22", "y21", "y22"} | _state_vars(sum(kinematic_rates().values()))
    xi2 = (_state_vars(eq21_xbar3()) | _state_vars(eq22_ahat3_dot()) | x2 | xi1
           | {"S31", "S32", "y31", "y32", "ahat3"})
    miss1, miss2 = sorted(xi1 - A1), sorted(xi2 - A2)
    dims = (len(A1), len(A2))
    if dims == (9, 14) and not miss1 and not miss2:
        return Finding(Verdict.HOLDS, f"A1 has {dims[0]} variables ⊇ those of Ξ1, A2 has {dims[1]} "
                                      "⊇ those of Ξ2; compact when V2's S2 block is positive "
                                      "definite (eq35)")
    return Finding(
        Verdict.MISPRINT,
        f"A1: {dims[0]} variables (R⁹ as claimed), Ξ1 depends on {sorted(xi1)}"
        + (f", missing {miss1}" if miss1 else " ⊆ A1") + f"; A2 as printed: {dims[1]} variables "
        f"(not 14), and Ξ2 depends on {miss2} which A2 does not bound (Ξ2 contains S2 through x̄3 "
        "and Ṡ2). Both sets are compact only when V2's S2 block is positive definite (eq35)",
        corrected_expr=_A2_corrected(),
        corrected="A2 := {(1/r)S11² + (1/r)S12² + (R/r)S13² + S2ᵀ(M⁻¹NK_T)⁻¹S2 + S3ᵀL_aS3 + "
                  "Σ y_{i+1}ᵀy_{i+1} + Σ_{i≤3} ã_i²/γ_i ≤ 2μ} ⊂ R¹⁴ (S2, not S3, in the "
                  "(M⁻¹NK_T)⁻¹ form)")


@check("theorem1", claim="Theorem 1 / proof: (39) makes {V ≤ μ} invariant once ζ > ε/(2(μ − V_p)), "
                         "under Assumptions 1–3 (v_r > 0)",
       method="minimise μ − V_p over the level set V = μ (concave in S12², so at an end point), "
              "take v_r → 0", order=39.6)
def check_theorem1(*, vp: sp.Expr | None = None) -> Finding:
    """Whether the invariance argument needs more than v_r > 0.

    Examples
    --------
    >>> f = check_theorem1()
    >>> f.verdict.value, f.counterexample['v_r']
    ('holds if', 0.16)
    """
    s = sp.Symbol("s", nonnegative=True)          # S12²
    vp = (S12**2 - S12 * v_r * sp.sin(sp.atan(k1 * S12 * v_r))) / (2 * r) if vp is None else vp
    # on V = μ with S12² = s, the rest of V is μ − s/(2r) ≥ 0: μ − V_p = (μ − s/(2r)) + W(s)/(2r)
    W = sp.simplify((S12 * v_r * sp.sin(sp.atan(k1 * S12 * v_r))).subs(S12, sp.sqrt(s)))
    gap = mu - s / (2 * r) + sp.simplify(s / (2 * r) - vp.subs(S12, sp.sqrt(s)))
    d2 = sp.simplify(sp.diff(gap, s, 2))
    concave = (-d2).is_nonnegative
    ends = [sp.simplify(gap.subs(s, 0)), sp.simplify(gap.subs(s, 2 * r * mu))]
    low = ends[1]
    lim = sp.limit(low, v_r, 0)
    # a counterexample in Section IV's range: r, k1 and σ_j, a_j of Section IV, μ = 1, all of
    # V in S12, the largest v_r ≤ 0.5 m/s where μ − V_p ≤ ε/2 for every δ (ε > Σσ_j a_j²/2)
    a4s = section4_a()
    sec = {r: SECTION4_PHYSICAL["r"], k1: SECTION4_GAINS["k1"], mu: 1.0}
    eps_min = sum(SECTION4_GAINS[f"sigma{j}"] * a4s[f"a{j}"]**2 for j in range(1, 5)) / 2
    low_v = sp.lambdify(v_r, low.subs(sec))
    grid = [round(SECTION4_VR_MAX - 0.01 * i, 2) for i in range(int(SECTION4_VR_MAX * 100))]
    v_in = next((v for v in grid if float(low_v(v)) <= eps_min / 2), None)
    cex = {"v_r": 0.0 if v_in is None else v_in, "mu": 1.0, "r": SECTION4_PHYSICAL["r"],
           "k1": SECTION4_GAINS["k1"], "S12": float(sp.sqrt(2 * SECTION4_PHYSICAL["r"])), "S11": 0.0,
           "S13": 0.0, **{f"sigma{j}": SECTION4_GAINS[f"sigma{j}"] for j in range(1, 5)}, **a4s}
    if lim.is_positive and concave:
        return Finding(Verdict.HOLDS, f"min of μ − V_p on V = μ is min({fmt(ends[0])}, {fmt(low)}), "
                                      "bounded away from 0")
    v_min, eps = sp.Symbol("v_min", positive=True), sp.Symbol("epsilon", positive=True)
    at_vmin = low.subs(v_r, v_min)
    in_range = (f"In Section IV's range (r = 0.15 m, k1 = 3, σ_j = 0.001 and a_j of its "
                f"parameters, so ε > Σσ_ja_j²/2 = {eps_min:.4g} whatever δ1–δ4): at v_r = "
                f"{v_in} m/s, μ = 1, all of V in S12, μ − V_p = {float(low_v(v_in)):.4g} ≤ ε/2, "
                "so ζ > ε/(2(μ − V_p)) needs ζ > 1; Section IV's v_r passes below it near "
                "t = 0, 15, 30, 45 s, where it is 0 (assumption3)" if v_in is not None else
                "No v_r in (0, 0.5] m/s violates it at Section IV's values; the counterexample "
                "is v_r = 0 (Section IV at t = 0, 15, 30, 45 s)")
    return Finding(
        Verdict.HOLDS_IF,
        f"μ − V_p on V = μ is {'concave' if concave else 'not shown concave'} in S12² "
        f"(second derivative {fmt(d2)}), so its minimum is at an end: min(μ, {fmt(low)}); W = "
        f"S12 v_r sin(arctan k1S12v_r) = {fmt(W)} at S12² = s. As v_r → 0 the minimum → {lim}: "
        "ζ > ε/(2(μ − V_p)) then needs ζ → ∞, but ζ < 1 (eq39-zeta). " + in_range,
        condition="v_r(t) ≥ v_min > 0 for all t (uniformly, not only v_r > 0), with ε < 2ζμ·min(1, "
                  "k1 v_min²/√(1 + 2rμ k1² v_min²)) and ζ < 1",
        condition_expr=sp.And(v_r >= v_min, eps < 2 * zeta * sp.Min(mu, at_vmin), zeta < 1),
        counterexample=cex, refutes=_theorem1_refutes(vp))


def _theorem1_refutes(vp: sp.Expr):
    """``refutes`` of theorem1: at the point μ − V_p ≤ ε/2 (ε ≥ Σσ_ja_j²/2 + δ terms)."""
    gap = mu - vp

    def refutes(point) -> bool:
        names = {x.name: x for x in gap.free_symbols}
        if not set(names) <= set(point):
            return False
        value = float(gap.subs({x: point[n] for n, x in names.items()}))
        eps = (sum(point.get(f"sigma{j}", 0.0) * point.get(f"a{j}", 0.0)**2 for j in range(1, 5))
               + sum(point.get(f"delta{j}", 0.0)**e for j, e in ((1, 2), (2, 2), (3, 1), (4, 1))))
        return value <= eps / 4
    return refutes


@check("remark5", claim="Remark 5: (i) larger k_i, γ_j and smaller τ2, τ3 increase ζ and reduce the "
                        "error bound ε/ζ; (ii) smaller σ_j decreases ε and reduces ε/ζ",
       method="ζ's min (eq39-zeta) contains 1 and σ_jγ_j/2; differentiate ε/ζ with respect to σ_j "
              "where σ_jγ_j/2 is the smallest entry (the case of the Section IV gains)",
       order=39.7)
def check_remark5(*, binding: int = 4) -> Finding:
    """Remark 5's tuning advice against ε and ζ of (39).

    Examples
    --------
    >>> f = check_remark5()
    >>> f.verdict.value
    'refuted'
    """
    sj, aj = SIGMAS[binding - 1], a_sym[binding - 1]
    zeta_b = zeta_bounds()[6 + binding]
    ratio = epsilon() / zeta_b
    d = sp.simplify(sp.diff(ratio, sj))
    rest = sp.simplify(epsilon() - sj * aj**2 / 2)
    in_zeta = set().union(*(b.free_symbols for b in zeta_bounds()))
    k1_free = k1 not in in_zeta and k1 not in epsilon().free_symbols
    a4s = section4_a()                  # Section IV's σ_j, γ_j and a_j; δ_j are not printed: 1
    pt = {x: SECTION4_GAINS[x.name] for x in SIGMAS + GAMMAS}
    pt.update({delta1: 1.0, delta2: 1.0, delta3: 1.0, delta4: 1.0,
               **{a: a4s[a.name] for a in a_sym}})
    dval = float(d.subs(pt))
    zval = float(zeta_b.subs(pt))
    cex = {**{k.name: v for k, v in pt.items()}, "d(eps/zeta)/d" + sj.name: dval}
    if dval >= 0:
        return Finding(Verdict.HOLDS, f"d(ε/ζ)/d{sj} = {fmt(d)} ≥ 0 where σγ/2 binds")
    return Finding(
        Verdict.REFUTED,
        f"where ζ is limited by σ{binding}γ{binding}/2, ε/ζ = {fmt(ratio)} and d(ε/ζ)/dσ{binding} = "
        f"{fmt(d)} < 0 (since ε − σ{binding}a{binding}²/2 = {fmt(rest)} > 0): decreasing σ"
        f"{binding} increases the bound, against (ii). At the counterexample (Section IV's σ_j = 0.001, "
        f"γ_j and a_j of its parameters; δ_j are not printed, 1 here — any δ gives the same sign) "
        f"d(ε/ζ)/dσ{binding} = {dval:.4g}. With γ3 = 1e-5, γ4 = 1e-10 this is the binding entry: ζ < σ4γ4/2 = {zval:.3g}, so the "
        "guaranteed ultimate bound ε/(2ζ) exceeds 10¹³·ε. On (i): ζ < 1 whatever the gains (the "
        "S12 term), so larger gains cannot push ε/(2ζ) below ε/2; "
        + ("k1 appears in neither ζ nor ε" if k1_free else "k1 enters ζ or ε"),
        condition="(i) holds only while the entry being raised is the smallest in ζ's min and "
                  "ζ < 1; (ii) holds only when σ_jγ_j/2 is not the smallest entry",
        condition_expr=sp.And(zeta < 1, *[zeta < sg_ * g / 2 for sg_, g in zip(SIGMAS, GAMMAS)]),
        counterexample=cex, refutes=_remark5_refutes(d))


def _remark5_refutes(d: sp.Expr):
    """``refutes`` of remark5: d(ε/ζ)/dσ_j < 0 at the point (σ_jγ_j/2 the binding entry)."""
    def refutes(point) -> bool:
        names = {x.name: x for x in d.free_symbols}
        if not set(names) <= set(point):
            return False
        return float(d.subs({x: point[n] for n, x in names.items()})) < 0
    return refutes

