"""dsclab.design — numeric functions generated from :mod:`dsclab.symbolic`.

Value types (:class:`PhysicalParams`, :class:`Gains`, :class:`Scenario`) and
CasADi Functions of the plant, the controller and the closed loop, all
translated from the symbolic source by :mod:`dsclab.design.translate`, compiled with
the system C compiler by :mod:`dsclab.design.compile` (a content-addressed cache), and
written out as C by :mod:`dsclab.design.codegen`.

Examples
--------
>>> from dsclab.design import Scenario
>>> Scenario.paper().gains.k2
3.0
"""

from .errors import ScenarioError
from .params import Gains, PhysicalParams
from .scenario import Scenario
from .schedule import Schedule, Segment

__all__ = ["ScenarioError", "Gains", "PhysicalParams", "Scenario", "Schedule", "Segment"]
