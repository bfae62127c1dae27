"""Regressors Φ1, W1 of (19) and Φ2, W2 of (20).

Examples
--------
>>> from dsclab.symbolic.regressors import eq19_Phi1, eq20_Phi2
>>> eq19_Phi1().shape, eq20_Phi2().shape
((2, 10), (2, 6))
"""

from __future__ import annotations

import sympy as sp

from .dynamics import eq2_m11, eq2_m12
from .signals import x2fdot1, x2fdot2, x3fdot1, x3fdot2
from .symbols import (R, d, d11, d22, d_m1, d_m2, k_e1, k_e2, k_t1, k_t2,
                      l_a1, l_a2, m_c, n1, n2, r, r_a1, r_a2, x21, x22, x31,
                      x32)

__all__ = ["eq19_Phi1", "eq19_W1", "eq20_Phi2", "eq20_W2"]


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


def eq19_W1() -> sp.Matrix:
    """W1 (10×1) of (19): the unknown constants of the robot dynamics.

    Examples
    --------
    >>> eq19_W1()[2]
    d_11/(k_t1*n_1)
    """
    g1, g2 = n1 * k_t1, n2 * k_t2
    c = r**3 * m_c * d / (4 * R**2)
    m11, m12 = eq2_m11(), eq2_m12()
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
