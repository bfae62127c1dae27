"""Regressors Φ1, W1 of (19) and Φ2, W2 of (20).

Examples
--------
>>> from dsclab.symbolic.regressors import eq19_Phi1, eq20_Phi2
>>> eq19_Phi1().shape, eq20_Phi2().shape
((2, 10), (2, 6))
"""

from __future__ import annotations

import sympy as sp

import numpy as np

from .actuator import L_a, eq8_actuator
from .checking import Finding, Verdict, check, fmt, inequality, is_zero, matrix_identity
from .dynamics import eq2_M, eq2_m11, eq2_m12, eq7_dynamics
from .signals import x2fdot1, x2fdot2, x3fdot1, x3fdot2
from .symbols import (PHYSICAL, m11, m12, X2, X3, XC, R, d, d11, d22, d_m1, d_m2, k_e1, k_e2,
                      k_t1, k_t2, l_a1, l_a2, m_c, n1, n2, r, r_a1, r_a2, tau_d1,
                      tau_d2, u1, u2, x21, x22, x31, x32)

__all__ = [
    "eq19_Phi1", "eq19_W1", "eq20_Phi2", "eq20_W2", "W1_of_disturbance", "check_eq18",
    "check_eq19", "check_eq19_bound", "check_eq25", "check_remark2",
]


def eq19_Phi1() -> sp.Matrix:
    """Φ1 (2×10) of (19), in x2 and ẋ2f.

    Examples
    --------
    >>> eq19_Phi1()[0, 8], eq19_Phi1()[1, 9]
    (1, 1)
    """
    w = x21 - x22
    return sp.Matrix([
        [-w * x22, 0, -x21, 0, -x2fdot1, -x2fdot2, 0, 0, 1, 0],
        [0, w * x21, 0, -x22, 0, 0, -x2fdot2, -x2fdot1, 0, 1],
    ])


def eq19_W1(*, m11: sp.Expr | None = None, m12: sp.Expr | None = None) -> sp.Matrix:
    """W1 (10×1) of (19): the unknown constants of the robot dynamics.

    ``m11``, ``m12`` replace the entries of M of (2) (e.g. by the symbols
    ``symbols.m11``, ``symbols.m12`` for checks that hold for every symmetric M).

    Examples
    --------
    >>> eq19_W1()[2]
    d_11/(k_t1*n_1)
    """
    g1, g2 = n1 * k_t1, n2 * k_t2
    c = r**3 * m_c * d / (4 * R**2)
    m11 = eq2_m11() if m11 is None else m11
    m12 = eq2_m12() if m12 is None else m12
    return sp.Matrix([c / g1, c / g2, d11 / g1, d22 / g2, m11 / g1, m12 / g1,
                      m11 / g2, m12 / g2, d_m1 / g1, d_m2 / g2])


def eq20_Phi2() -> sp.Matrix:
    """Φ2 (2×6) of (20), in x3, x2 and ẋ3f.

    Examples
    --------
    >>> eq20_Phi2()[0, 4]
    -x3fdot1
    """
    return sp.Matrix([
        [-x31, 0, -x21, 0, -x3fdot1, 0],
        [0, -x32, 0, -x22, 0, -x3fdot2],
    ])


def eq20_W2() -> sp.Matrix:
    """W2 = (r_a1, r_a2, n1 k_e1, n2 k_e2, l_a1, l_a2)ᵀ, (20).

    Examples
    --------
    >>> eq20_W2()[2]
    k_e1*n_1
    """
    return sp.Matrix([r_a1, r_a2, n1 * k_e1, n2 * k_e2, l_a1, l_a2])


# --- checks ------------------------------------------------------------------

def _gains_matrix() -> sp.Matrix:
    return sp.diag(n1 * k_t1, n2 * k_t2)


def _S2_dot() -> sp.Matrix:
    """Ṡ2 = ẋ2 − ẋ2f along (7), with ẋ2f as the symbols of (19), M's entries as symbols."""
    return eq7_dynamics(m11=m11, m12=m12) - sp.Matrix([x2fdot1, x2fdot2])


def W1_of_disturbance(**inertia) -> sp.Matrix:
    """W1 of (19) with its last two entries read as −τ_di/(n_i k_ti): the exact factorization.

    Examples
    --------
    >>> W1_of_disturbance()[8]
    -tau_d1/(k_t1*n_1)
    """
    W = eq19_W1(**inertia)
    return sp.Matrix(list(W[:8]) + [-tau_d1 / (n1 * k_t1), -tau_d2 / (n2 * k_t2)])


def _strip_positive(expr: sp.Expr) -> sp.Expr:
    """Drop the manifestly positive factors of a product (to state a sign condition)."""
    expr = sp.factor(expr)
    factors = sp.Mul.make_args(expr)
    keep = [f for f in factors if not f.is_positive]
    return sp.Mul(*keep)


@check("eq19", claim="(18)–(19): (N K_T)⁻¹ M Ṡ2 = Φ1 W1 + x3 exactly, with Φ1, W1 as printed "
                     "in (19)", method="compute (N K_T)⁻¹ M (ẋ2 − ẋ2f) along (7) and subtract "
                                       "Φ1 W1 + x3; solve the remainder for τ_d",
       expect="holds if", order=19.0)
def check_eq19(*, Phi1: sp.Matrix | None = None, W1: sp.Matrix | None = None) -> Finding:
    """The factorization behind (18), and what W1's disturbance entries stand for.

    Examples
    --------
    >>> f = check_eq19()
    >>> f.verdict.value
    'holds if'
    """
    Phi1 = eq19_Phi1() if Phi1 is None else Phi1
    W1 = eq19_W1(m11=m11, m12=m12) if W1 is None else W1
    lhs = _gains_matrix().inv() * eq2_M(m11=m11, m12=m12) * _S2_dot()
    rest = (lhs - Phi1 * W1 - sp.Matrix([x31, x32])).applyfunc(sp.cancel)
    if all(is_zero(e) for e in rest):
        return Finding(Verdict.HOLDS, "(N K_T)⁻¹ M Ṡ2 − Φ1 W1 − x3 simplifies to 0")
    sol = sp.solve(list(rest), [tau_d1, tau_d2], dict=True)
    if sol and not any(v.free_symbols & set(X2 + X3 + (x2fdot1, x2fdot2)) for v in sol[0].values()):
        exact = matrix_identity(lhs, Phi1 * W1_of_disturbance(m11=m11, m12=m12)
                                + sp.Matrix([x31, x32]))
        point = {"tau_d1": 0.0, "tau_d2": 0.0, **{s.name: 1.0 for s in (d_m1, d_m2, n1, n2, k_t1, k_t2)}}
        return Finding(
            Verdict.HOLDS_IF,
            f"remainder (N K_T)⁻¹ M Ṡ2 − Φ1W1 − x3 = {fmt(list(rest))}; with W1's entries 9, 10 "
            f"read as −τ_di/(n_i k_ti) the identity is exact ({exact.verdict.value}); the "
            "proof only needs ‖W1(t)‖² ≤ a3 (eq19-bound)",
            condition=" and ".join(f"{k} = {fmt(v)}" for k, v in sol[0].items())
            + " (the disturbance at its bound); in general W1's disturbance entries stand for "
              "−τ_di/(n_i k_ti), which vary with time",
            counterexample=point)
    return matrix_identity(lhs, Phi1 * W1 + sp.Matrix([x31, x32]))


@check("eq18", claim="(18): Ṡ2 ≤ M⁻¹ N K_T (Φ1 W1 + x3) componentwise, for every disturbance "
                     "with |τ_di| ≤ d_mi (Assumption 1)",
       method="the slack is linear in τ_d: evaluate it at the four vertices τ_di = ±d_mi, strip "
              "manifestly positive factors, and name the sign condition left",
       expect="holds if", order=18.0)
def check_eq18(*, W1: sp.Matrix | None = None) -> Finding:
    """The componentwise reading of the inequality (18).

    M's entries are kept as symbols m11 > 0, m12 during the algebra; the sign
    condition found is then stated in the physical parameters.

    Examples
    --------
    >>> f = check_eq18()
    >>> f.verdict.value, 'I_c' in f.condition
    ('holds if', True)
    """
    W1 = eq19_W1(m11=m11, m12=m12) if W1 is None else W1
    M = eq2_M(m11=m11, m12=m12)
    slack = (M.inv() * _gains_matrix() * (eq19_Phi1() * W1 + sp.Matrix([x31, x32]))
             - _S2_dot()).applyfunc(sp.cancel)
    conditions = []
    for s1 in (-1, 1):
        for s2 in (-1, 1):
            at = slack.subs({tau_d1: s1 * d_m1, tau_d2: s2 * d_m2}).applyfunc(sp.factor)
            for e in at:
                if e.free_symbols & set(X2 + X3 + (x2fdot1, x2fdot2)):
                    return inequality(e.subs({m11: eq2_m11(), m12: eq2_m12()}),
                                      what="slack of (18)")
                num = _strip_positive(sp.fraction(sp.factor(e))[0])   # det M > 0: property-M
                if not (num.is_number or num.is_nonnegative):
                    conditions.append(num)
    if not conditions:
        return Finding(Verdict.HOLDS, "the slack M⁻¹(d_m + τ_d) is ≥ 0 at every vertex")
    conditions = list(dict.fromkeys(conditions))
    basic = [c for c in conditions if c.free_symbols <= {m12, m11}]
    physical = [_strip_positive(sp.expand(c.subs({m11: eq2_m11(), m12: eq2_m12()})))
                for c in (basic or conditions)]
    f = inequality(physical[0], what="sign factor")
    cex = None
    if f.counterexample:   # complete it: every parameter, and the vertex τ_d = (d_m1, −d_m2)
        cex = {p.name: f.counterexample.get(p.name, 1.0) for p in PHYSICAL}
        cex.update(tau_d1=cex["d_m1"], tau_d2=-cex["d_m2"])
    return Finding(
        Verdict.HOLDS_IF,
        "the slack is M⁻¹ (d_m + τ_d), an inequality through M⁻¹ = [[m11, −m12], [−m12, m11]]/det "
        "M, which mixes the wheels; at the vertices τ_di = ±d_mi its entries are positive "
        "multiples of " + ", ".join(f"{fmt(c)}" for c in conditions) + ", all ≥ 0 when "
        + " and ".join(f"{fmt(c)} ≥ 0" for c in (basic or conditions)) + " (m11 > 0); the "
        "counterexample violates it at τ_d = (d_m1, −d_m2). The proof does not "
        "need this reading: it uses the exact identity with W1(t) (eq19) and ‖W1(t)‖² ≤ a3 "
        "(eq19-bound)",
        condition=" and ".join(f"{fmt(c)} ≥ 0" for c in physical)
        + (" (i.e. m12 ≤ 0, m_c R² ≤ m_c d² + I_c + 2 I_m: M⁻¹ has no negative entry)"
           if basic else ""),
        counterexample=cex)


@check("eq19-bound", claim="a3 = ‖W1‖² bounds ‖W1(t)‖² (W1 with −τ_di/(n_i k_ti)) under "
                           "Assumption 1, as the Young step of (37) needs",
       method="certificate: with p_i = d_mi − τ_di ≥ 0, q_i = d_mi + τ_di ≥ 0 the slack is "
              "Σ p_i q_i/(n_i k_ti)²", expect="holds", order=19.1)
def check_eq19_bound(*, W1: sp.Matrix | None = None) -> Finding:
    """‖W1(t)‖² ≤ ‖W1‖² = a3.

    Examples
    --------
    >>> check_eq19_bound().verdict.value
    'holds'
    """
    W1 = eq19_W1() if W1 is None else W1
    p1, p2, q1, q2 = sp.symbols("p1 p2 q1 q2", nonnegative=True)
    slack = ((W1.T * W1)[0, 0] - (W1_of_disturbance().T * W1_of_disturbance())[0, 0])
    slack = sp.expand(slack.subs({tau_d1: (q1 - p1) / 2, tau_d2: (q2 - p2) / 2})
                      .subs({d_m1: (p1 + q1) / 2, d_m2: (p2 + q2) / 2}))
    return inequality(slack, certificate=[p1 * q1 / (n1 * k_t1)**2, p2 * q2 / (n2 * k_t2)**2],
                      what="a3 − ‖W1(t)‖²")


@check("eq25", claim="(25): L_a Ṡ3 = u + Φ2 W2 along (8), with Φ2, W2 of (20)",
       method="compute L_a (ẋ3 − ẋ3f) along (8) and subtract u + Φ2 W2 (symbolic)",
       expect="holds", order=25.0)
def check_eq25(*, Phi2: sp.Matrix | None = None, W2: sp.Matrix | None = None) -> Finding:
    """(25) with (20).

    Examples
    --------
    >>> check_eq25().verdict.value
    'holds'
    """
    Phi2 = eq20_Phi2() if Phi2 is None else Phi2
    W2 = eq20_W2() if W2 is None else W2
    lhs = L_a() * (eq8_actuator() - sp.Matrix([x3fdot1, x3fdot2]))
    return matrix_identity(lhs, sp.Matrix([u1, u2]) + Phi2 * W2)


@check("remark2", claim="Remark 2: W1 and W2 hold 16 unknown parameters, and the controller "
                        "needs only four tuning (adapted) parameters",
       method="count entries; Jacobian rank of (W1, W2) w.r.t. the 22 physical parameters at a "
              "seeded rational point (exact arithmetic) and the identities between entries; "
              "count the adapted estimates of the controller state", expect="holds if",
       order=27.5)
def check_remark2(*, W1: sp.Matrix | None = None, W2: sp.Matrix | None = None,
                  claimed: int = 16, seed: int = 0) -> Finding:
    """Remark 2's counts.

    Examples
    --------
    >>> f = check_remark2()
    >>> f.verdict.value, '14' in f.condition
    ('holds if', True)
    """
    W1 = eq19_W1() if W1 is None else W1
    W2 = eq20_W2() if W2 is None else W2
    W = sp.Matrix.vstack(W1, W2)
    n_entries = W.shape[0]
    rng = np.random.default_rng(seed)
    point = {p: sp.Rational(int(rng.integers(2, 50)), int(rng.integers(2, 50))) for p in PHYSICAL}
    rank = W.jacobian(PHYSICAL).subs(point).rank()
    relations = [W1[0] * W1[6] - W1[1] * W1[4], W1[0] * W1[7] - W1[1] * W1[5]]
    rel_ok = all(is_zero(r) for r in relations)
    n_adapted = len([s for s in XC if s.name.startswith("ahat")])
    if n_entries != claimed:
        return Finding(Verdict.REFUTED, f"W1 and W2 have {n_entries} entries, not {claimed}",
                       counterexample=None)
    if n_adapted != 4:
        return Finding(Verdict.REFUTED, f"the controller adapts {n_adapted} estimates, not 4")
    if rank == n_entries:
        return Finding(Verdict.HOLDS, f"{n_entries} entries, all independent (Jacobian rank "
                                      f"{rank}); {n_adapted} adapted estimates â1..â4")
    return Finding(
        Verdict.HOLDS_IF,
        f"W1 ({W1.shape[0]}) + W2 ({W2.shape[0]}) = {n_entries} entries, but the Jacobian w.r.t. "
        f"the 22 physical parameters has rank {rank} at a seeded rational point (exact), and "
        + ("the identities W1₁·W1₇ = W1₂·W1₅ and W1₁·W1₈ = W1₂·W1₆ hold symbolically (both "
           "rows share the factor 1/(n_i k_ti))" if rel_ok else "no identity was confirmed")
        + f"; the controller adapts {n_adapted} estimates â1..â4 (gains γ1..γ4), plus 13 other "
          "design constants (k1..k5, σ1..σ4, τ2, τ3, δ1, δ2)",
        condition=f"'16 unknown parameters' counts entries of W1, W2; only {rank} combinations "
                  "of the physical parameters are independent")
