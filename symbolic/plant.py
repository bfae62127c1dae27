"""The electrically driven robot (6)-(8) and the reference robot (9) as one plant.

Examples
--------
>>> from dsclab.symbolic.plant import plant_rhs
>>> plant_rhs().shape
(7, 1)
"""

from __future__ import annotations

import sympy as sp

from .actuator import eq8_actuator
from .dynamics import eq7_dynamics
from .kinematics import eq6_kinematics
from .symbols import PHYSICAL, TAU_D, U, X1, X2, X3

__all__ = ["plant_rhs", "PLANT_INPUTS"]

#: Inputs of the plant right-hand side, in order.
PLANT_INPUTS = {"x1": X1, "x2": X2, "x3": X3, "u": U, "tau_d": TAU_D, "phys": PHYSICAL}


def plant_rhs(**inertia) -> sp.Matrix:
    """(ẋ1, ẋ2, ẋ3) of (6)-(8), stacked (7×1).

    ``inertia`` (``m11=..., m12=...``) is passed to
    :func:`~dsclab.symbolic.dynamics.eq7_dynamics`, to keep M's entries as symbols.

    Examples
    --------
    >>> from dsclab.symbolic.symbols import u1
    >>> plant_rhs()[5].has(u1)
    True
    """
    return sp.Matrix.vstack(eq6_kinematics(), eq7_dynamics(**inertia), eq8_actuator())
