"""The closed-loop initial state X(0) of a scenario (shared by the simulator and the C harness).

Examples
--------
>>> from dsclab.design.scenario import Scenario
>>> initial_state(Scenario.paper())[:3].tolist()
[1.5, 1.5, 1.5707963267948966]
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .functions import (
    backstepping_function,
    controller_function,
    initial_state_function,
    reference_derivatives,
)
from .scenario import Scenario

__all__ = ["initial_state", "initial_controller_state"]


def initial_state(scenario: Scenario) -> np.ndarray:
    """X(0) = (posture, wheel velocities, currents, reference pose, xc(0)), ordered as ``X_LAYOUT``.

    xc(0) = (x2f(0), x3f(0), â(0)) is :func:`initial_controller_state` at the
    scenario's gains: a filter state given in the scenario (``initial.x2f``,
    ``initial.x3f``) is used as it is, one left out starts the filter on its
    input.  The backstepping controller has no filters (a scenario refuses
    ``x2f``, ``x3f`` with it): its xc(0) holds x̄2(0), x̄3(0), which it does not read.

    Examples
    --------
    >>> import dataclasses
    >>> s = Scenario.paper()
    >>> s = s.replace(initial=dataclasses.replace(s.initial, x3f=(0.0, 0.0)))
    >>> initial_state(s)[12:14].tolist()
    [0.0, 0.0]
    """
    ini = scenario.initial
    if scenario.controller.kind == "backstepping":
        # x2f := x̄2 and x3f := x̄3 exactly (the filter entries of xc are not read)
        ref0 = [*ini.reference, *scenario.reference.evaluate(0.0)]
        f = backstepping_function(scenario.controller)
        out = f(ini.robot, ini.wheel_velocity, ini.current, ref0, [0.0] * 4 + list(ini.ahat),
                scenario.gains.vector(), reference_derivatives(scenario.reference)(0.0),
                scenario.physical.vector())
        names = f.name_out()
        xbar2, xbar3 = (np.asarray(out[names.index(n)]).ravel() for n in ("xbar2", "xbar3"))
        xc0 = np.concatenate([xbar2, xbar3, ini.ahat])
    else:
        xc0 = np.asarray(initial_controller_state(scenario), dtype=float).ravel()
    return np.concatenate([ini.robot, ini.wheel_velocity, ini.current, ini.reference, xc0])


def initial_controller_state(scenario: Scenario, gains=None):
    """xc(0) = (x2f(0), x3f(0), â(0)) of the DSC controller, as a function of the gains.

    Each filter state given in the scenario (``initial.x2f``, ``initial.x3f``) is
    used as it is; one left out starts the filter on its input, as (16) and (23)
    state: x2f(0) = x̄2(0), x3f(0) = x̄3(0)
    (:func:`~dsclab.design.functions.initial_state_function`).  x̄3 depends on
    ẋ2f = (x̄2 − x2f)/τ2 through Φ1, so x̄3(0) is evaluated with the x2f(0) the run
    starts from: with ``x2f`` left out that is x̄2(0) (ẋ2f(0) = 0); with ``x2f``
    given, x3f(0) = x̄3(0) at that x2f(0).

    Parameters
    ----------
    scenario
        A scenario with ``controller.kind = "dsc"``.
    gains
        The 17 gains: numbers, or a CasADi symbol for a differentiable xc(0)
        (e.g. d xc(0) / d gains); default the scenario's.

    Returns
    -------
    casadi.DM, SX or MX
        8 × 1, of the type of ``gains``.

    Raises
    ------
    ValueError
        For the backstepping controller (it has no filters).

    Examples
    --------
    >>> import casadi as ca, dataclasses
    >>> s = Scenario.paper()
    >>> s = s.replace(initial=dataclasses.replace(s.initial, x2f=(0.5, 0.5)))
    >>> g = ca.SX.sym("g", 17)
    >>> d = ca.jacobian(initial_controller_state(s, g), g)   # x2f(0) given: no gain moves it
    >>> d[:2, :].nnz(), d[2:4, :].nnz() > 0
    (0, True)
    """
    if scenario.controller.kind != "dsc":
        raise ValueError(f"initial_controller_state: the {scenario.controller.kind} controller "
                         "has no filters")
    ini = scenario.initial
    if gains is None:
        gains = ca.DM(scenario.gains.vector())
    ref0 = [*ini.reference, *scenario.reference.evaluate(0.0)]
    meas = (list(ini.robot), list(ini.wheel_velocity), list(ini.current), ref0)
    default = initial_state_function()(*meas, list(ini.ahat), gains)
    x2f = default[0:2] if ini.x2f is None else ca.DM(ini.x2f)
    if ini.x3f is not None:
        x3f = ca.DM(ini.x3f)
    elif ini.x2f is not None:
        f = controller_function(scenario.controller)
        xc = ca.vertcat(x2f, ca.DM.zeros(2), ca.DM(ini.ahat))
        x3f = f(*meas, xc, gains)[f.name_out().index("xbar3")]
    else:
        x3f = default[2:4]
    return ca.vertcat(x2f, x3f, default[4:8])
