"""V_p of (39): the part of V that the S12 term of V̇ does not pay for.

The last line of (39) bounds V̇ ≤ −2ζ(V − V_p) + ε with

    V_p = (S12² − S12 v_r sin(arctan(k1 S12 v_r)))/(2r),

since the S12 term of (36), −S12 v_r sin(arctan(k1 S12 v_r))/r, is all that V̇ holds
of S12²/(2r) (checks ``eq39-Vp``, ``theorem1``).  The numeric studies evaluate V − V_p
along a run; this module is where they read it from.

Examples
--------
>>> from dsclab.symbolic.signals import S12
>>> eq39_Vp().subs(S12, 0)
0
"""

from __future__ import annotations

import sympy as sp

from .signals import S12
from .symbols import k1, r, v_r

__all__ = ["eq39_Vp"]


def eq39_Vp() -> sp.Expr:
    """V_p of (39), as the check ``theorem1`` minimizes μ − V_p with it.

    Claim (eq39): V − V_p ≥ V − S12²/(2r), i.e. 0 ≤ V_p ≤ S12²/(2r), because
    S12 v_r sin(arctan(k1 S12 v_r)) = k1 (S12 v_r)²/√(1 + (k1 S12 v_r)²) ≥ 0 (eq39-Vp).

    Examples
    --------
    >>> sp.simplify(eq39_Vp().subs({v_r: 0}) - S12**2 / (2 * r))
    0
    """
    return (S12**2 - S12 * v_r * sp.sin(sp.atan(k1 * S12 * v_r))) / (2 * r)
