"""Reference robot, (9).

Examples
--------
>>> from dsclab.symbolic.reference import eq9_reference
>>> eq9_reference()[2]
omega_r
"""

from __future__ import annotations

import sympy as sp

from .symbols import omega_r, theta_r, v_r

__all__ = ["eq9_reference"]


def eq9_reference() -> sp.Matrix:
    """(ẋ_r, ẏ_r, θ̇_r) = (v_r cos θ_r, v_r sin θ_r, ω_r), (9).

    Examples
    --------
    >>> eq9_reference()[0]
    v_r*cos(theta_r)
    """
    return sp.Matrix([v_r * sp.cos(theta_r), v_r * sp.sin(theta_r), omega_r])
