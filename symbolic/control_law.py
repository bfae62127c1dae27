"""Actual control law, (26).

Examples
--------
>>> from dsclab.symbolic.control_law import eq26_u
>>> eq26_u().shape
(2, 1)
"""

from __future__ import annotations

import sympy as sp

from .regressors import eq20_Phi2
from .signals import S31, S32
from .symbols import ahat4, delta2, k5

__all__ = ["eq26_u"]


def eq26_u() -> sp.Matrix:
    """u = −k5 S3 − â4 Φ2 Φ2ᵀ S3 / (2 δ2²), (26).

    Examples
    --------
    >>> eq26_u()[0].has(k5)
    True
    """
    S3 = sp.Matrix([S31, S32])
    Phi2 = eq20_Phi2()
    return -k5 * S3 - ahat4 * Phi2 * Phi2.T * S3 / (2 * delta2**2)
