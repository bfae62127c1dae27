"""The blocks of the python-control closed loop, built on the compiled CasADi functions.

Three :class:`control.NonlinearIOSystem` blocks with named signals, whose
update and output functions call the plant, controller and reference
Functions of :mod:`dsclab.design.functions` compiled to C once (by
:func:`dsclab.design.compile.compiled`, imported when a block is first built, so
that importing this module compiles nothing):

``robot`` (:func:`robot_system`)
    states ``x, y, theta, v1, v2, ia1, ia2`` (x1, x2, x3 of (6)-(8));
    inputs ``u1, u2, tau_d1, tau_d2``; outputs the states; parameters the
    physical ones (:data:`PHYSICAL_PARAMS`).
``dsc`` (:func:`dsc_system`)
    states ``x2f1, x2f2, x3f1, x3f2, ahat1 .. ahat4`` (filters (16), (23),
    estimates (15), (22), (27)); inputs the measurement ``x .. ia2`` and the
    reference ``x_r, y_r, theta_r, v_r, omega_r, vdot_r``; outputs
    ``u1, u2`` of (26) and ``S11, S12, Sbar13`` of (10); parameters the
    gains (:data:`GAIN_PARAMS`).
``reference`` (:func:`reference_system`)
    states ``x_r, y_r, theta_r`` of (9); no inputs (time-varying through
    ``t``, by the scenario's schedule); outputs the states and
    ``v_r, omega_r, vdot_r``.

Every gain and physical parameter is a scalar python-control parameter
named as in :meth:`Gains.names` and :meth:`PhysicalParams.names`, with the
scenario's value as default.  A block reads the names it needs from the
``params`` dict python-control hands it and ignores the others (an
interconnection gives every block the parameters of all of them); the
closed loop of :mod:`dsclab.design.pcontrol` refuses unknown names.

python-control resolves the blocks' outputs by iterating from all internal
signals at zero; both controllers are finite there (the backstepping chain
evaluates the derivatives of α2's sinc by their series near 0).

Examples
--------
>>> from dsclab.design.scenario import Scenario
>>> dsc = dsc_system(Scenario.paper())
>>> dsc.params['k2'], len(dsc.params) == len(GAIN_PARAMS)
(3.0, True)
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from functools import lru_cache
from typing import Any, Mapping

import casadi as ca
import numpy as np

from .errors import ScenarioError
from .functions import (backstepping_function, controller_function, plant_function,
                        reference_derivatives, reference_function)
from .params import Gains, PhysicalParams
from .scenario import ControllerOptions, Scenario
from .schedule import Schedule

__all__ = [
    "ROBOT_STATES", "ROBOT_INPUTS", "DSC_STATES", "REFERENCE_STATES", "REFERENCE_OUTPUTS",
    "REFERENCE_DERIVATIVES", "DSC_OUTPUTS", "CONTROLLERS", "GAIN_PARAMS", "PHYSICAL_PARAMS",
    "robot_system", "dsc_system", "backstepping_controller_system", "reference_system",
    "check_param",
]

#: Signal names of the robot block (states = outputs) and its inputs.
ROBOT_STATES = ("x", "y", "theta", "v1", "v2", "ia1", "ia2")
ROBOT_INPUTS = ("u1", "u2", "tau_d1", "tau_d2")
#: States of the DSC block, ordered as ``xc`` of the controller Function.
DSC_STATES = ("x2f1", "x2f2", "x3f1", "x3f2", "ahat1", "ahat2", "ahat3", "ahat4")
#: Outputs of the DSC block: u of (26) and S1 = (S11, S12, S̄13) of (10).
DSC_OUTPUTS = ("u1", "u2", "S11", "S12", "Sbar13")
#: States and outputs of the reference robot (9).
REFERENCE_STATES = ("x_r", "y_r", "theta_r")
REFERENCE_OUTPUTS = REFERENCE_STATES + ("v_r", "omega_r", "vdot_r")
#: Extra outputs of the reference block for backstepping: ``ref_hi = (ω̇_r, v̈_r, ω̈_r, v⃛_r)``.
REFERENCE_DERIVATIVES = ("omegadot_r", "vddot_r", "omegaddot_r", "vdddot_r")
#: Controllers :func:`dsclab.design.pcontrol.closed_loop_system` can build.
CONTROLLERS = ("dsc", "backstepping")
#: Parameter names of the controller blocks (:meth:`Gains.names`, in vector order).
GAIN_PARAMS = Gains.names()
#: Parameter names of the robot block (:meth:`PhysicalParams.names`, in vector order).
PHYSICAL_PARAMS = PhysicalParams.names()


def check_param(name: str, value: Any) -> float:
    """One python-control parameter value as ``float``: a finite real scalar.

    Raises
    ------
    ScenarioError
        (a :class:`ValueError`) naming ``params['<name>']`` otherwise.

    Examples
    --------
    >>> check_param('k2', np.float32(6))
    6.0
    >>> check_param('k2', float('inf'))
    Traceback (most recent call last):
    ...
    dsclab.design.errors.ScenarioError: params['k2']: expected a finite number, got inf
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ScenarioError(f"params[{name!r}]", "a finite number", value)
    value = float(value)
    if not math.isfinite(value):
        raise ScenarioError(f"params[{name!r}]", "a finite number", value)
    return value


class _Vector:
    """The parameter vector a compiled Function takes, assembled from python-control's dict.

    python-control passes each block the same dict (its current parameters)
    on every call until the parameters change, so the vector is rebuilt only
    when another dict arrives; the last dict is held, so its identity cannot
    be reused by a new one.  Names missing from the dict take the defaults.
    """

    def __init__(self, defaults: Mapping[str, float]):
        self.defaults = dict(defaults)
        self._key: object = None
        self._vec = np.array(list(self.defaults.values()), dtype=float)

    def __call__(self, params: Mapping[str, Any]) -> np.ndarray:
        if params is not self._key:
            vec = np.array([check_param(n, params.get(n, d)) for n, d in self.defaults.items()])
            self._key, self._vec = params, vec
        return self._vec


# --- compiled pieces ---------------------------------------------------------------------

def _split_controller(f: ca.Function, kind: str) -> tuple[ca.Function, ca.Function]:
    """``f`` split into ``<kind>_xdot -> xc_dot`` and ``<kind>_out -> (u, S1)``.

    python-control calls the update and the output function separately; each
    compiled piece evaluates only what it returns.
    """
    args = [ca.SX.sym(n, f.size1_in(i)) for i, n in enumerate(f.name_in())]
    res = dict(zip(f.name_out(), f(*args)))
    xdot = ca.Function(f"{kind}_xdot", args, [res["xc_dot"]], f.name_in(), ["xc_dot"])
    out = ca.Function(f"{kind}_out", args, [ca.vertcat(res["u"], res["S1"])], f.name_in(),
                      ["y"])
    return xdot, out


@lru_cache(maxsize=1)
def _compiled_plant() -> _Fast:
    from .compile import compiled  # lazily: only when a system is built

    return _Fast(compiled([plant_function()], tag="pcontrol_plant")["plant"])


@lru_cache(maxsize=8)
def _compiled_controller(options: ControllerOptions) -> tuple[_Fast, _Fast]:
    from .compile import compiled

    kind = options.kind
    f = controller_function(options) if kind == "dsc" else backstepping_function(options)
    lib = compiled(list(_split_controller(f, kind)), tag=f"pcontrol_{kind}")
    return _Fast(lib[f"{kind}_xdot"]), _Fast(lib[f"{kind}_out"])


@lru_cache(maxsize=8)
def _compiled_reference(schedule: Schedule) -> tuple[_Fast, _Fast]:
    from .compile import compiled

    lib = compiled([reference_function(schedule), reference_derivatives(schedule)],
                   tag="pcontrol_ref")
    return _Fast(lib["reference"]), _Fast(lib["ref_hi"])


class _Fast:
    """Call a CasADi Function on NumPy vectors through a bound ``FunctionBuffer``.

    Binding the argument and result arrays once avoids converting every
    argument to ``DM`` on each call (python-control calls these functions a
    few times per right-hand side).  Returns fresh copies of the results.
    """

    def __init__(self, f: ca.Function):
        self.args = [np.zeros(f.numel_in(i)) for i in range(f.n_in())]
        self.res = [np.zeros(f.numel_out(i)) for i in range(f.n_out())]
        self._buf, self._eval = f.buffer()
        for i, a in enumerate(self.args):
            self._buf.set_arg(i, memoryview(a))
        for i, r in enumerate(self.res):
            self._buf.set_res(i, memoryview(r))
        self.name = f.name()

    def __call__(self, *args) -> list[np.ndarray]:
        for dst, src in zip(self.args, args):
            dst[:] = src
        self._eval()
        if self._buf.ret() != 0:
            raise RuntimeError(f"CasADi function {self.name} returned error code "
                               f"{self._buf.ret()}")
        return [r.copy() for r in self.res]


# --- blocks ------------------------------------------------------------------------------

def robot_system(scenario: Scenario, *, name: str = "robot"):
    """The electrically driven robot (6)-(8) with the scenario's physical parameters.

    Parameters
    ----------
    scenario
        Supplies :attr:`Scenario.physical` (the parameters' defaults).
    name
        System name in an interconnection.

    Returns
    -------
    control.NonlinearIOSystem
        States and outputs :data:`ROBOT_STATES`, inputs :data:`ROBOT_INPUTS`;
        parameters :data:`PHYSICAL_PARAMS` (scalars).

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> sys = robot_system(Scenario.paper())
    >>> sys.state_labels == list(ROBOT_STATES), sys.input_labels
    (True, ['u1', 'u2', 'tau_d1', 'tau_d2'])
    >>> sys.dynamics(0.0, np.zeros(7), [1.0, 1.0, 0.0, 0.0])[5:].round(3).tolist()
    [20.833, 20.833]
    >>> sys.dynamics(0.0, np.zeros(7), [1.0, 1.0, 0.0, 0.0], params={'la1': 0.1})[5].round(3)
    np.float64(10.0)
    """
    import control

    plant = _compiled_plant()
    defaults = scenario.physical.to_dict()
    phys = _Vector(defaults)

    def update(t, x, u, params):
        out = plant(x[0:3], x[3:5], x[5:7], u[0:2], u[2:4], phys(params))
        return np.concatenate(out)

    return control.nlsys(update, None, inputs=list(ROBOT_INPUTS), outputs=list(ROBOT_STATES),
                         states=list(ROBOT_STATES), name=name, params=defaults)


def _controller_system(scenario: Scenario, kind: str, name: str):
    import control

    options = dataclasses.replace(scenario.controller, kind=kind)
    xdot_fn, out_fn = _compiled_controller(options)
    defaults = scenario.gains.to_dict()
    gains = _Vector(defaults)
    inputs = ROBOT_STATES + REFERENCE_OUTPUTS
    if kind == "dsc":
        def args(xc, u, params):
            return u[0:3], u[3:5], u[5:7], u[7:13], xc, gains(params)
    else:
        inputs += REFERENCE_DERIVATIVES
        phys_defaults = scenario.physical.to_dict()
        phys = _Vector(phys_defaults)
        defaults = {**defaults, **phys_defaults}

        def args(xc, u, params):
            return (u[0:3], u[3:5], u[5:7], u[7:13], xc, gains(params), u[13:17],
                    phys(params))

    def update(t, xc, u, params):
        return xdot_fn(*args(xc, u, params))[0]

    def output(t, xc, u, params):
        return out_fn(*args(xc, u, params))[0]

    return control.nlsys(update, output, inputs=list(inputs), outputs=list(DSC_OUTPUTS),
                         states=list(DSC_STATES), name=name, params=defaults)


def dsc_system(scenario: Scenario, *, name: str = "dsc"):
    """The adaptive DSC controller (10)-(27) with the scenario's gains and adaptation law.

    Parameters
    ----------
    scenario
        Supplies :attr:`Scenario.gains` (the parameters' defaults) and the
        adaptation scheme of :attr:`Scenario.controller` (its ``kind`` is
        ignored: this is always the DSC controller).
    name
        System name in an interconnection.

    Returns
    -------
    control.NonlinearIOSystem
        States :data:`DSC_STATES`; inputs :data:`ROBOT_STATES` followed by
        :data:`REFERENCE_OUTPUTS`; outputs :data:`DSC_OUTPUTS` (with direct
        feedthrough); parameters :data:`GAIN_PARAMS` (scalars).

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> sys = dsc_system(Scenario.paper())
    >>> sys.ninputs, sys.output_labels
    (13, ['u1', 'u2', 'S11', 'S12', 'Sbar13'])
    >>> meas = [0, 0, 0, 0, 0, 0, 0]; ref = [1.0, 0, 0, 0, 0, 0]
    >>> sys.output(0.0, np.zeros(8), meas + ref)[2:].tolist()    # S1 = (1, 0, 0)
    [1.0, 0.0, 0.0]
    """
    return _controller_system(scenario, "dsc", name)


def backstepping_controller_system(scenario: Scenario, *, name: str = "backstepping"):
    """The backstepping baseline (:func:`~dsclab.design.functions.backstepping_function`).

    Same states and outputs as :func:`dsc_system`; the inputs are those of
    :func:`dsc_system` followed by :data:`REFERENCE_DERIVATIVES`.  Its
    nominal model is the physical parameters (:data:`PHYSICAL_PARAMS`, the
    same names as the robot's, so in the closed loop a changed physical
    parameter changes the plant and the model alike, as in
    :func:`dsclab.verify.simulate`).  The filter states are not read: their
    derivatives are dx̄2/dt and dx̄3/dt, so started on x̄2(0), x̄3(0) they
    stay on x̄2, x̄3.

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> sys = backstepping_controller_system(Scenario.paper())
    >>> sys.ninputs, sys.input_labels[-4:]
    (17, ['omegadot_r', 'vddot_r', 'omegaddot_r', 'vdddot_r'])
    """
    return _controller_system(scenario, "backstepping", name)


def reference_system(scenario: Scenario, *, derivatives: bool = False, name: str = "reference"):
    """The reference robot (9) driven by the scenario's schedule (time-varying, no inputs).

    Parameters
    ----------
    scenario
        Supplies :attr:`Scenario.reference`.
    derivatives
        Also output :data:`REFERENCE_DERIVATIVES` (the schedule differentiated
        symbolically, :func:`~dsclab.design.functions.reference_derivatives`),
        which the backstepping controller needs.
    name
        System name in an interconnection.

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> sys = reference_system(Scenario.paper())
    >>> sys.ninputs, sys.output_labels[3:]
    (0, ['v_r', 'omega_r', 'vdot_r'])
    >>> [round(float(v), 6) + 0.0 for v in sys.output(5.0, [2.0, 2.0, 0.0], [])]
    [2.0, 2.0, 0.0, 0.5, 0.0, 0.0]
    >>> reference_system(Scenario.paper(), derivatives=True).noutputs
    10
    """
    import control

    ref, ref_hi = _compiled_reference(scenario.reference)

    def update(t, xr, u, params):
        return ref(t, xr)[1]

    def output(t, xr, u, params):
        y = [np.asarray(xr, dtype=float), ref(t, xr)[0]]
        if derivatives:
            y.append(ref_hi(t)[0])
        return np.concatenate(y)

    outputs = REFERENCE_OUTPUTS + (REFERENCE_DERIVATIVES if derivatives else ())
    return control.nlsys(update, output, inputs=[], outputs=list(outputs),
                         states=list(REFERENCE_STATES), name=name)
