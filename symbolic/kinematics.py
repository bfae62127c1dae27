"""Robot kinematics, (1) and (6).

Examples
--------
>>> from dsclab.symbolic.kinematics import eq6_kinematics
>>> eq6_kinematics().shape
(3, 1)
"""

from __future__ import annotations

import sympy as sp

from .checking import Finding, Verdict, check, matrix_identity
from .symbols import R, r, x13, x21, x22

__all__ = ["eq1_J", "eq6_kinematics", "theta_dot", "rolling_kinematics", "check_eq6"]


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


# --- checks ------------------------------------------------------------------

def rolling_kinematics() -> sp.Matrix:
    """q̇ solved from the wheel constraints: no side slip of P0 and pure rolling.

    The constraints, with v = (ẋ cos θ + ẏ sin θ) the speed of P0 along the
    heading: −ẋ sin θ + ẏ cos θ = 0, v + R θ̇ = r v1 (right wheel),
    v − R θ̇ = r v2 (left wheel).

    Examples
    --------
    >>> rolling_kinematics()[2]
    r*(x21 - x22)/(2*R)
    """
    xd, yd, thd = sp.symbols("xdot ydot thetadot", real=True)
    c, s = sp.cos(x13), sp.sin(x13)
    along = xd * c + yd * s
    sol = sp.solve([-xd * s + yd * c, along + R * thd - r * x21, along - R * thd - r * x22],
                   [xd, yd, thd], dict=True)[0]
    return sp.Matrix([sp.simplify(sol[v]) for v in (xd, yd, thd)])


@check("eq6", claim="(6) ẋ1 = J(x1) x2, i.e. (1), follows from rolling without slipping of "
                    "both wheels and no side slip of P0",
       method="solve the three velocity constraints for q̇ and compare with J(q) z entry by "
              "entry (symbolic)", order=6.0)
def check_eq6(*, printed: sp.Matrix | None = None) -> Finding:
    """(6) against the velocity constraints.

    Examples
    --------
    >>> check_eq6().verdict.value
    'holds'
    """
    printed = eq6_kinematics() if printed is None else printed
    f = matrix_identity(printed, rolling_kinematics())
    if f.verdict == Verdict.HOLDS:
        return Finding(Verdict.HOLDS, "q̇ solved from −ẋ sinθ + ẏ cosθ = 0, v ± Rθ̇ = r v1,2 "
                                      "equals J(q) z of (1)/(6) entry by entry")
    return f
