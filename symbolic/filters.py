"""First-order DSC filters (16), (23) and their boundary-layer errors (28), (29).

Examples
--------
>>> from dsclab.symbolic.filters import eq16_x2f_dot
>>> eq16_x2f_dot()[0]
(-x2f1 + xbar21)/tau2
"""

from __future__ import annotations

import sympy as sp

from .signals import xbar21, xbar22, xbar31, xbar32
from .symbols import tau2, tau3, x2f1, x2f2, x3f1, x3f2

__all__ = ["eq16_x2f_dot", "eq23_x3f_dot", "eq28_y2", "eq29_y3"]


def eq16_x2f_dot() -> sp.Matrix:
    """τ2 ẋ2f + x2f = x̄2, i.e. ẋ2f = (x̄2 − x2f)/τ2, (16).

    Examples
    --------
    >>> eq16_x2f_dot().shape
    (2, 1)
    """
    return sp.Matrix([(xbar21 - x2f1) / tau2, (xbar22 - x2f2) / tau2])


def eq23_x3f_dot() -> sp.Matrix:
    """τ3 ẋ3f + x3f = x̄3, i.e. ẋ3f = (x̄3 − x3f)/τ3, (23).

    Examples
    --------
    >>> eq23_x3f_dot()[1]
    (-x3f2 + xbar32)/tau3
    """
    return sp.Matrix([(xbar31 - x3f1) / tau3, (xbar32 - x3f2) / tau3])


def eq28_y2() -> sp.Matrix:
    """y2 = x2f − x̄2, (28).

    Examples
    --------
    >>> eq28_y2()[0]
    x2f1 - xbar21
    """
    return sp.Matrix([x2f1 - xbar21, x2f2 - xbar22])


def eq29_y3() -> sp.Matrix:
    """y3 = x3f − x̄3, (29).

    Examples
    --------
    >>> eq29_y3()[1]
    x3f2 - xbar32
    """
    return sp.Matrix([x3f1 - xbar31, x3f2 - xbar32])
