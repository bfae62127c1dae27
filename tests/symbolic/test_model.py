"""Symbolic regression tests of the model (2)-(9) and the printed error dynamics (11), (13).

Each identity is checked as ``sympy.simplify(a - b) == 0``.  They overlap with the
derivation checks of :mod:`dsclab.verify`, but are cheap guards on the symbolic source.
"""

from __future__ import annotations

import sympy as sp

from dsclab.symbolic.actuator import K_E, K_T, L_a, N, R_a, eq8_actuator
from dsclab.symbolic.dynamics import (eq2_C, eq2_D, eq2_I, eq2_M, eq2_m11, eq2_m12,
                                      eq2_tau_d, eq7_dynamics)
from dsclab.symbolic.error_surfaces import (eq10_error_surface, eq11_error_dynamics,
                                            eq12_S13, eq13_S13_dot)
from dsclab.symbolic.kinematics import eq1_J, eq6_kinematics
from dsclab.symbolic.reference import eq9_reference
from dsclab.symbolic.signals import S11, S12, S13, Sb13
from dsclab.symbolic.symbols import (X1, X2, X3, XR, I_w, R, k1, r, u1, u2, v_r, vdot_r,
                                     x13)
from dsclab.symbolic.virtual_control import eq14_alpha2


def _is_zero(expr) -> bool:
    if isinstance(expr, sp.MatrixBase):
        return all(sp.simplify(e) == 0 for e in expr)
    return sp.simplify(expr) == 0


def test_M_is_symmetric():
    M = eq2_M()
    assert _is_zero(M - M.T)


def test_M_is_positive_definite():
    # Eigenvalues of [[m11, m12], [m12, m11]] are m11 ± m12; both are sums of positive terms.
    m11, m12 = eq2_m11(), eq2_m12()
    assert _is_zero(m11 - m12 - (r**2 * eq2_I() / (2 * R**2) + I_w))
    assert (r**2 * eq2_I() / (2 * R**2) + I_w).is_positive
    assert (sp.expand(m11 + m12)).is_positive


def test_eq6_is_J_times_z():
    assert _is_zero(eq6_kinematics() - eq1_J(x13) * sp.Matrix(X2))


def test_eq7_equals_naive_inverse():
    x2, x3 = sp.Matrix(X2), sp.Matrix(X3)
    rhs = -eq2_C() * x2 - eq2_D() * x2 - eq2_tau_d() + N() * K_T() * x3
    assert _is_zero(eq7_dynamics() - eq2_M().inv() * rhs)


def test_eq8_equals_naive_inverse():
    u, x2, x3 = sp.Matrix([u1, u2]), sp.Matrix(X2), sp.Matrix(X3)
    assert _is_zero(eq8_actuator() - L_a().inv() * (u - R_a() * x3 - N() * K_E() * x2))


def test_eq11_is_time_derivative_of_eq10():
    """d/dt (10) along the robot (6) and the reference robot (9) equals the printed (11)."""
    S = eq10_error_surface()
    S_dot = S.jacobian(X1) * eq6_kinematics() + S.jacobian(XR) * eq9_reference()
    printed = eq11_error_dynamics().subs({S11: S[0], S12: S[1], Sb13: S[2]}, simultaneous=True)
    assert _is_zero(S_dot - printed)


def test_eq13_is_time_derivative_of_eq12():
    """d/dt (12), with Ṡ12 and dS̄13/dt from (11) and dv_r/dt = v̇_r, equals the printed (13)."""
    S13_expr = eq12_S13()
    _, S12_dot, Sb13_dot = eq11_error_dynamics()
    S13_dot = (sp.diff(S13_expr, Sb13) * Sb13_dot + sp.diff(S13_expr, S12) * S12_dot
               + sp.diff(S13_expr, v_r) * vdot_r)
    assert _is_zero(S13_dot - eq13_S13_dot())


def test_alpha2_closed_form_times_S13():
    """S13 α2 = sin(S13 − φ) + sin φ, the integral of (14) evaluated (φ = arctan(k1 S12 v_r))."""
    phi = sp.atan(k1 * S12 * v_r)
    alpha2 = eq14_alpha2().replace(sp.sinc, lambda a: sp.sin(a) / a)   # S13 ≠ 0 here
    assert _is_zero(sp.expand_trig(S13 * alpha2 - (sp.sin(S13 - phi) + sp.sin(phi))))
