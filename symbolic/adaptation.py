"""Adaptation laws (15), (22), (27), with σ-modification.

Examples
--------
>>> from dsclab.symbolic.adaptation import eq15_ahat_dot
>>> len(eq15_ahat_dot())
2
"""

from __future__ import annotations

import sympy as sp

from .regressors import eq19_Phi1, eq20_Phi2
from .signals import (S11, S12, S13, S21, S22, S31, S32, Sb13, alpha1, alpha2)
from .symbols import (ahat1, ahat2, ahat3, ahat4, delta1, delta2, gamma1,
                      gamma2, gamma3, gamma4, omega_r, sigma1, sigma2, sigma3,
                      sigma4, v_r)

__all__ = ["eq15_ahat_dot", "eq22_ahat3_dot", "eq27_ahat4_dot"]


def eq15_ahat_dot() -> sp.Matrix:
    """(â̇1, â̇2) of (15).

    Examples
    --------
    >>> eq15_ahat_dot()[1].has(alpha1)
    True
    """
    return sp.Matrix([
        gamma1 * (v_r * S11 * sp.cos(Sb13) + alpha2 * v_r * S12 * S13) - sigma1 * gamma1 * ahat1,
        gamma2 * (omega_r + alpha1) * S13 - sigma2 * gamma2 * ahat2,
    ])


def eq22_ahat3_dot() -> sp.Expr:
    """â̇3 = γ3 S2ᵀΦ1Φ1ᵀS2 / (2δ1²) − σ3 γ3 â3, (22).

    Examples
    --------
    >>> eq22_ahat3_dot().has(delta1)
    True
    """
    S2 = sp.Matrix([S21, S22])
    Phi1 = eq19_Phi1()
    quad = (S2.T * Phi1 * Phi1.T * S2)[0, 0]
    return gamma3 * quad / (2 * delta1**2) - sigma3 * gamma3 * ahat3


def eq27_ahat4_dot() -> sp.Expr:
    """â̇4 = γ4 S3ᵀΦ2Φ2ᵀS3 / (2δ2²) − σ4 γ4 â4, (27).

    Examples
    --------
    >>> eq27_ahat4_dot().has(delta2)
    True
    """
    S3 = sp.Matrix([S31, S32])
    Phi2 = eq20_Phi2()
    quad = (S3.T * Phi2 * Phi2.T * S3)[0, 0]
    return gamma4 * quad / (2 * delta2**2) - sigma4 * gamma4 * ahat4
