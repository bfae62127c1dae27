"""The closed-loop initial state X(0) of a scenario (shared by the simulator and the C harness).

Examples
--------
>>> from dsclab.design.scenario import Scenario
>>> initial_state(Scenario.paper())[:3].tolist()
[1.5, 1.5, 1.5707963267948966]
"""

from __future__ import annotations

import numpy as np

from .functions import backstepping_function, controller_initial_state, reference_derivatives
from .scenario import Scenario

__all__ = ["initial_state"]


def initial_state(scenario: Scenario) -> np.ndarray:
    """X(0) = (posture, wheel velocities, currents, reference pose, xc(0)), ordered as ``X_LAYOUT``.

    xc(0) starts the filters on their inputs (see
    :func:`~dsclab.design.functions.controller_initial_state`).
    """
    ini = scenario.initial
    ref0 = [*ini.reference, *scenario.reference.evaluate(0.0)]
    if scenario.controller.kind == "backstepping":
        # x2f := x̄2 and x3f := x̄3 exactly (the filter entries of xc are not read)
        f = backstepping_function(scenario.controller)
        out = f(ini.robot, ini.wheel_velocity, ini.current, ref0, [0.0] * 4 + list(ini.ahat),
                scenario.gains.vector(), reference_derivatives(scenario.reference)(0.0),
                scenario.physical.vector())
        names = f.name_out()
        xbar2, xbar3 = (np.asarray(out[names.index(n)]).ravel() for n in ("xbar2", "xbar3"))
        xc0 = np.concatenate([xbar2, xbar3, ini.ahat])
    else:
        xc0 = controller_initial_state(ini.robot, ini.wheel_velocity, ini.current, ref0,
                                       ini.ahat, scenario.gains.vector())
    return np.concatenate([ini.robot, ini.wheel_velocity, ini.current, ini.reference, xc0])
