"""dsclab.symbolic — the single symbolic source of the model and the control law.

Every law of Park, Yoo, Park & Choi (2010) is written here once, as SymPy
expressions named after their equation number (``eq14_h1``, ``eq26_u``).
Numeric functions (:mod:`dsclab.design`) are generated from these.

Examples
--------
>>> from dsclab.symbolic import controller_chain, plant_rhs
>>> len(controller_chain()) > 20, plant_rhs().shape
(True, (7, 1))
"""

from .controller import Definition, controller_chain, expand_chain
from .plant import plant_rhs
from .reference import eq9_reference

__all__ = ["Definition", "controller_chain", "expand_chain", "plant_rhs", "eq9_reference"]
