"""The closed-loop initial state X(0) of a scenario (shared by the simulator and the C harness).

Examples
--------
>>> from dsclab.design.scenario import Scenario
>>> initial_state(Scenario.paper())[:3].tolist()
[1.5, 1.5, 1.5707963267948966]
"""

from __future__ import annotations

import numpy as np

from .functions import controller_initial_state
from .scenario import Scenario

__all__ = ["initial_state"]


def initial_state(scenario: Scenario) -> np.ndarray:
    """X(0) = (posture, wheel velocities, currents, reference pose, xc(0)), ordered as ``X_LAYOUT``.

    xc(0) starts the filters on their inputs (see
    :func:`~dsclab.design.functions.controller_initial_state`).
    """
    ini = scenario.initial
    ref0 = [*ini.reference, *scenario.reference.evaluate(0.0)]
    xc0 = controller_initial_state(ini.robot, ini.wheel_velocity, ini.current, ref0, ini.ahat,
                                   scenario.gains.vector())
    return np.concatenate([ini.robot, ini.wheel_velocity, ini.current, ini.reference, xc0])
