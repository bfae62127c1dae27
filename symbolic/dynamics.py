"""Robot dynamics, (2), and its state-space form (7).

Examples
--------
>>> from dsclab.symbolic.dynamics import eq2_M
>>> eq2_M().is_symmetric()
True
"""

from __future__ import annotations

import sympy as sp

from .actuator import eq5_torque
from .checking import Finding, Verdict, check, fmt, inequality, is_zero, matrix_identity
from .kinematics import theta_dot
from .symbols import (I_c, I_m, I_w, R, d, d11, d22, m_c, m_w, r, tau_d1,
                      tau_d2, x21, x22)

__all__ = [
    "eq2_m", "eq2_I", "eq2_m11", "eq2_m12", "eq2_M", "eq2_C", "eq2_D",
    "eq2_tau_d", "eq7_dynamics", "check_property_M", "check_eq7",
]


def eq2_m() -> sp.Expr:
    """Total mass m = m_c + 2 m_w, (2).

    Examples
    --------
    >>> eq2_m()
    m_c + 2*m_w
    """
    return m_c + 2 * m_w


def eq2_I() -> sp.Expr:
    """Total inertia I = m_c d² + 2 m_w R² + I_c + 2 I_m, (2).

    Examples
    --------
    >>> eq2_I()
    I_c + 2*I_m + 2*R**2*m_w + d**2*m_c
    """
    return m_c * d**2 + 2 * m_w * R**2 + I_c + 2 * I_m


def eq2_m11() -> sp.Expr:
    """m11 = 0.25 R⁻² r² (m R² + I) + I_w, (2).

    Examples
    --------
    >>> from dsclab.symbolic.symbols import I_w
    >>> eq2_m11().has(I_w)
    True
    """
    return sp.Rational(1, 4) * r**2 / R**2 * (eq2_m() * R**2 + eq2_I()) + I_w


def eq2_m12() -> sp.Expr:
    """m12 = 0.25 R⁻² r² (m R² − I), (2).

    Examples
    --------
    >>> from dsclab.symbolic.symbols import I_w
    >>> eq2_m12().has(I_w)
    False
    """
    return sp.Rational(1, 4) * r**2 / R**2 * (eq2_m() * R**2 - eq2_I())


def eq2_M(*, m11: sp.Expr | None = None, m12: sp.Expr | None = None) -> sp.Matrix:
    """Inertia matrix M = [[m11, m12], [m12, m11]], (2).

    ``m11``, ``m12`` replace the entries of M of (2) (e.g. by the symbols
    ``symbols.m11``, ``symbols.m12`` for checks that hold for every symmetric M).

    Examples
    --------
    >>> eq2_M().shape
    (2, 2)
    """
    m11 = eq2_m11() if m11 is None else m11
    m12 = eq2_m12() if m12 is None else m12
    return sp.Matrix([[m11, m12], [m12, m11]])


def eq2_C(thetadot: sp.Expr | None = None) -> sp.Matrix:
    """Coriolis matrix C(q̇) = 0.5 R⁻¹ r² m_c d [[0, θ̇], [−θ̇, 0]], (2).

    Parameters
    ----------
    thetadot
        The heading rate; defaults to θ̇ of (6) in the state variables.

    Examples
    --------
    >>> eq2_C(sp.Symbol('w'))[0, 1]
    d*m_c*r**2*w/(2*R)
    """
    w = theta_dot() if thetadot is None else thetadot
    return sp.Rational(1, 2) * r**2 * m_c * d / R * sp.Matrix([[0, w], [-w, 0]])


def eq2_D() -> sp.Matrix:
    """Damping D = diag(d11, d22), (2).

    Examples
    --------
    >>> eq2_D()[1, 1]
    d_22
    """
    return sp.diag(d11, d22)


def eq2_tau_d() -> sp.Matrix:
    """Disturbance torque τ_d = [τ_d1, τ_d2]ᵀ, (2).

    Examples
    --------
    >>> eq2_tau_d().shape
    (2, 1)
    """
    return sp.Matrix([tau_d1, tau_d2])


def eq7_dynamics(*, m11: sp.Expr | None = None, m12: sp.Expr | None = None) -> sp.Matrix:
    """ẋ2 = M⁻¹(−C(ẋ1) x2 − D x2 − τ_d + N K_T x3), (7).

    ``m11``, ``m12`` replace the entries of M of (2) (e.g. by the symbols
    ``symbols.m11``, ``symbols.m12`` for checks that hold for every symmetric M).

    Examples
    --------
    >>> from dsclab.symbolic.symbols import x31
    >>> eq7_dynamics()[0].has(x31)
    True
    """
    x2 = sp.Matrix([x21, x22])
    rhs = -eq2_C() * x2 - eq2_D() * x2 - eq2_tau_d() + eq5_torque()
    m11 = eq2_m11() if m11 is None else m11
    m12 = eq2_m12() if m12 is None else m12
    # M⁻¹ of the symmetric 2×2 M, kept in m11, m12 (SymPy's inv() would expand it).
    M_inv = sp.Matrix([[m11, -m12], [-m12, m11]]) / (m11**2 - m12**2)
    return M_inv * rhs


# --- checks ------------------------------------------------------------------

@check("property-M", claim="Property: the inertia matrix M of (2) is symmetric and positive "
                           "definite, for every positive value of the physical parameters",
       method="symmetry by structure; positive definiteness by certificate: the eigenvalues "
              "m11 ± m12 expand to sums of positive terms (no numbers assumed)",
       order=2.5)
def check_property_M(*, M: sp.Matrix | None = None) -> Finding:
    """The Property of Section II for M of (2).

    Examples
    --------
    >>> check_property_M().verdict.value
    'holds'
    """
    M = eq2_M() if M is None else sp.Matrix(M)
    if not is_zero(M[0, 1] - M[1, 0]):
        return Finding(Verdict.REFUTED, f"M is not symmetric: m12 − m21 = {fmt(M[0, 1] - M[1, 0])}",
                       counterexample=None)
    a, b, c = M[0, 0], M[0, 1], M[1, 1]
    # eigenvalue certificate for the persymmetric case m22 = m11: λ = m11 ± m12
    if is_zero(a - c):
        lam = [sp.expand(a + b), sp.expand(a - b)]
        if all(v.is_positive for v in lam):
            return Finding(Verdict.HOLDS,
                           f"M = Mᵀ; eigenvalues m11 + m12 = {fmt(lam[0])} and m11 − m12 = "
                           f"{fmt(lam[1])} are sums of positive terms")
    # otherwise: leading minors, certificate or numeric search for a negative one
    for name, minor in (("m11", a), ("det M", sp.expand(a * c - b**2))):
        if not sp.expand(minor).is_positive:
            f = inequality(minor, what=name, atol=0.0)
            if f.verdict == Verdict.REFUTED:
                return Finding(Verdict.REFUTED, f"{name} ≤ 0 for some positive parameters: "
                               + f.evidence, counterexample=f.counterexample)
            return Finding(Verdict.NUMERIC_ONLY, f"{name} > 0 not proved: " + f.evidence)
    return Finding(Verdict.HOLDS, "M = Mᵀ and its leading minors are sums of positive terms")


@check("eq7", claim="(7) is (2) solved for ż with τ = N K_T i_a of (5) and x2 = z, x3 = i_a",
       method="solve M ż = N K_T x3 − C(ẋ1) x2 − D x2 − τ_d symbolically and compare with (7)",
       order=7.0)
def check_eq7(*, printed: sp.Matrix | None = None) -> Finding:
    """(7) from (2) and (5).

    Examples
    --------
    >>> check_eq7().verdict.value
    'holds'
    """
    printed = eq7_dynamics() if printed is None else printed
    zdot = sp.Matrix(sp.symbols("zdot1 zdot2", real=True))
    x2 = sp.Matrix([x21, x22])
    residual = eq5_torque() - (eq2_M() * zdot + eq2_C() * x2 + eq2_D() * x2 + eq2_tau_d())
    sol = sp.solve(list(residual), list(zdot), dict=True)[0]
    return matrix_identity(printed, sp.Matrix([sol[zdot[0]], sol[zdot[1]]]))
