"""Error surfaces (10), (12), (17), (24) and the printed error dynamics (11), (13).

Examples
--------
>>> from dsclab.symbolic.error_surfaces import eq12_S13
>>> eq12_S13()
Sbar13 + atan(S12*k1*v_r)
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import sympy as sp

from .checking import Finding, check, identity, matrix_identity
from .signals import S11, S12, Sb13
from .symbols import (R, k1, omega_r, r, theta_r, v_r, vdot_r, x2f1, x2f2, x3f1, x3f2, x11, x12,
                      x13, x21, x22, x31, x32, x_r, y_r)

if TYPE_CHECKING:   # closed_loop imports the chain, which imports this module
    from .closed_loop import Chain

__all__ = [
    "eq10_error_surface", "eq11_error_dynamics", "eq12_S13", "eq13_alpha1",
    "eq13_heading_gain", "eq13_S13_dot", "eq17_S2", "eq24_S3", "check_eq11", "check_eq13",
]


def eq10_error_surface() -> sp.Matrix:
    """(S11, S12, S̄13) = Rot(x13)ᵀ (x_r − x11, y_r − x12, θ_r − x13), (10).

    Examples
    --------
    >>> eq10_error_surface()[2]
    theta_r - x13
    """
    c, s = sp.cos(x13), sp.sin(x13)
    rot = sp.Matrix([[c, s, 0], [-s, c, 0], [0, 0, 1]])
    return rot * sp.Matrix([x_r - x11, y_r - x12, theta_r - x13])


def eq11_error_dynamics() -> sp.Matrix:
    """The error dynamics as printed in (11), in S11, S12, S̄13 and x2.

    Examples
    --------
    >>> eq11_error_dynamics()[2]
    omega_r - r*(x21 - x22)/(2*R)
    """
    w = r / (2 * R) * (x21 - x22)
    return sp.Matrix([
        w * S12 - r / 2 * (x21 + x22) + v_r * sp.cos(Sb13),
        -w * S11 + v_r * sp.sin(Sb13),
        omega_r - w,
    ])


def eq12_S13() -> sp.Expr:
    """S13 = S̄13 + arctan(k1 S12 v_r), (12).

    Examples
    --------
    >>> eq12_S13().has(k1)
    True
    """
    return Sb13 + sp.atan(k1 * S12 * v_r)


def eq13_alpha1() -> sp.Expr:
    """α1 = (k1 v_r² sin S̄13 + k1 S12 v̇_r) / (1 + (k1 S12 v_r)²), (13).

    Examples
    --------
    >>> eq13_alpha1().has(vdot_r)
    True
    """
    return (k1 * v_r**2 * sp.sin(Sb13) + k1 * S12 * vdot_r) / (1 + (k1 * S12 * v_r)**2)


def eq13_heading_gain() -> sp.Expr:
    """The factor 1 + k1 v_r S11 / (1 + (k1 S12 v_r)²) of (13), which h2 of (14) divides by.

    Examples
    --------
    >>> eq13_heading_gain().subs(S11, 0)
    1
    """
    return 1 + k1 * v_r * S11 / (1 + (k1 * S12 * v_r)**2)


def eq13_S13_dot() -> sp.Expr:
    """Ṡ13 as printed in (13).

    Examples
    --------
    >>> eq13_S13_dot().has(omega_r)
    True
    """
    return omega_r - r * (x21 - x22) / (2 * R) * eq13_heading_gain() + eq13_alpha1()


def eq17_S2() -> sp.Matrix:
    """S2 = x2 − x2f, (17).

    Examples
    --------
    >>> eq17_S2()[0]
    x21 - x2f1
    """
    return sp.Matrix([x21 - x2f1, x22 - x2f2])


def eq24_S3() -> sp.Matrix:
    """S3 = x3 − x3f, (24).

    Examples
    --------
    >>> eq24_S3()[1]
    x32 - x3f2
    """
    return sp.Matrix([x31 - x3f1, x32 - x3f2])


# --- checks ------------------------------------------------------------------


@check("eq11", claim="(11) is the time derivative of the error surface (10) along the "
                     "kinematics (6) and the reference robot (9)",
       method="differentiate the chain's S11, S12, S̄13 (controller_chain) by the chain rule "
              "along the plant's x1 rows (plant_rhs) and (9); express x_r, y_r, θ_r through "
              "S11, S12, S̄13 (surface_inverse); expand_trig and cancel",
       order=11.0)
def check_eq11(*, printed: sp.Matrix | None = None, chain: Chain | None = None) -> Finding:
    """(11) from the chain's (10), the plant's (6) and (9).

    ``chain`` replaces the simulator's chain (``chain_map()``), to test an assembly mistake.

    Examples
    --------
    >>> check_eq11().verdict.value
    'holds'
    """
    # closed_loop imports the chain, which imports this module: imported at call time
    from .closed_loop import eq11_derived
    printed = eq11_error_dynamics() if printed is None else sp.Matrix(printed)
    derived = eq11_derived(chain=chain)
    return matrix_identity(printed, derived)


@check("eq13", claim="(13): Ṡ13 with S13 of (12), α1 included, follows from (11)",
       method="differentiate the chain's S13 (12) along Ṡ1 derived from the chain and the "
              "plant (eq11) with v̇_r; cancel the rational difference", order=13.0)
def check_eq13(*, printed: sp.Expr | None = None, chain: Chain | None = None) -> Finding:
    """(13) from the chain's (12) and the derived (11).

    Examples
    --------
    >>> check_eq13().verdict.value
    'holds'
    """
    from .closed_loop import eq13_derived
    printed = eq13_S13_dot() if printed is None else printed
    derived = eq13_derived(chain=chain)
    return identity(printed, derived, what="(13) − d/dt (12)")
