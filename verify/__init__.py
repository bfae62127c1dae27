"""dsclab.verify — closed-loop simulation and reproduction of the paper's figures.

Examples
--------
>>> from dsclab.verify import simulate
>>> callable(simulate)
True
"""

from .errors import CompilerWarning, DivergenceError, DsclabWarning
from .simulation import simulate
from .trace import Trace

__all__ = ["simulate", "Trace", "DivergenceError", "DsclabWarning", "CompilerWarning"]
