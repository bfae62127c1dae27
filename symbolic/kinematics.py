"""Robot kinematics, (1) and (6).

Examples
--------
>>> from dsclab.symbolic.kinematics import eq6_kinematics
>>> eq6_kinematics().shape
(3, 1)
"""

from __future__ import annotations

import sympy as sp

from .symbols import R, r, x13, x21, x22

__all__ = ["eq1_J", "eq6_kinematics", "theta_dot"]


def eq1_J(theta: sp.Expr = x13) -> sp.Matrix:
    """The Jacobian J(q) of (1), mapping wheel velocities z to q̇.

    Examples
    --------
    >>> eq1_J()[2, 0]
    r/(2*R)
    """
    half_r = r / 2
    return half_r * sp.Matrix([
        [sp.cos(theta), sp.cos(theta)],
        [sp.sin(theta), sp.sin(theta)],
        [1 / R, -1 / R],
    ])


def eq6_kinematics() -> sp.Matrix:
    """ẋ1 = J(x1) x2, (6) (which is (1) in the state variables).

    Examples
    --------
    >>> eq6_kinematics()[2]
    r*(x21 - x22)/(2*R)
    """
    return sp.simplify(eq1_J(x13) * sp.Matrix([x21, x22]))


def theta_dot() -> sp.Expr:
    """The heading rate θ̇ = ẋ13 = r (x21 − x22) / (2R), the third row of (6).

    Examples
    --------
    >>> theta_dot()
    r*(x21 - x22)/(2*R)
    """
    return eq6_kinematics()[2]
