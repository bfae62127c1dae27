"""The closed loop as python-control input/output systems, built on the compiled CasADi functions.

Three :class:`control.NonlinearIOSystem` blocks with named signals, whose
update and output functions call the plant, controller and reference
Functions of :mod:`dsclab.design.functions` compiled to C once (by
:func:`dsclab.design.compile.compiled`, imported when a system is first built, so
that importing this module compiles nothing):

``robot`` (:func:`robot_system`)
    states ``x, y, theta, v1, v2, ia1, ia2`` (x1, x2, x3 of (6)-(8));
    inputs ``u1, u2, tau_d1, tau_d2``; outputs the states.
``dsc`` (:func:`dsc_system`)
    states ``x2f1, x2f2, x3f1, x3f2, ahat1 .. ahat4`` (filters (16), (23),
    estimates (15), (22), (27)); inputs the measurement ``x .. ia2`` and the
    reference ``x_r, y_r, theta_r, v_r, omega_r, vdot_r``; outputs
    ``u1, u2`` of (26) and ``S11, S12, Sbar13`` of (10).
``reference`` (:func:`reference_system`)
    states ``x_r, y_r, theta_r`` of (9); no inputs (time-varying through
    ``t``, by the scenario's schedule); outputs the states and
    ``v_r, omega_r, vdot_r``.

:func:`closed_loop_system` connects them with :func:`control.interconnect`
(signals are matched by name; ``tau_d1, tau_d2`` stay external inputs;
outputs ``u1, u2, S11, S12, Sbar13``) and :func:`simulate_with_control` runs
:func:`control.input_output_response` on it — an independent integrator
(SciPy's ``solve_ivp``) for the same model as
:func:`dsclab.verify.sim.simulation.simulate`.

``controller="backstepping"`` puts the backstepping baseline
(:func:`backstepping_controller_system`, block ``backstepping``, same
states, outputs and the DSC inputs plus ``omegadot_r, vddot_r, omegaddot_r,
vdddot_r``) in place of ``dsc``; the reference block then also outputs those
derivatives of the schedule (:data:`REFERENCE_DERIVATIVES`, from
:func:`~dsclab.design.functions.reference_derivatives`, the schedule's
expressions differentiated by SymPy).  Both controllers use the adaptation
law of ``scenario.controller``.

python-control resolves the blocks' outputs by iterating from all internal
signals at zero; both controllers are finite there (the backstepping chain
evaluates the derivatives of α2's sinc by their series near 0).

Examples
--------
>>> from dsclab.design.scenario import Scenario
>>> cl = closed_loop_system(Scenario.load('paper-noise-free'))
>>> cl.system.input_labels, cl.system.output_labels
(['tau_d1', 'tau_d2'], ['u1', 'u2', 'S11', 'S12', 'Sbar13'])
>>> cl.system.nstates, cl.x0[:3].tolist()
(18, [1.5, 1.5, 1.5707963267948966])
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from functools import lru_cache

import casadi as ca
import numpy as np

from .functions import (backstepping_function, controller_function, plant_function,
                        reference_derivatives, reference_function)
from .initial import initial_state
from .scenario import ControllerOptions, Scenario
from .schedule import Schedule

__all__ = [
    "ROBOT_STATES", "ROBOT_INPUTS", "DSC_STATES", "REFERENCE_STATES", "REFERENCE_OUTPUTS",
    "REFERENCE_DERIVATIVES", "DSC_OUTPUTS", "CONTROLLERS", "ClosedLoopSystem",
    "ControlTrace", "robot_system", "dsc_system", "backstepping_controller_system",
    "reference_system", "closed_loop_system", "simulate_with_control",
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
#: Controllers :func:`closed_loop_system` can build.
CONTROLLERS = ("dsc", "backstepping")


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
        Supplies :attr:`Scenario.physical` (default of the ``phys`` parameter).
    name
        System name in an interconnection.

    Returns
    -------
    control.NonlinearIOSystem
        States and outputs :data:`ROBOT_STATES`, inputs :data:`ROBOT_INPUTS`;
        parameter ``phys`` (22 values, :meth:`PhysicalParams.vector`).

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> sys = robot_system(Scenario.paper())
    >>> sys.state_labels == list(ROBOT_STATES), sys.input_labels
    (True, ['u1', 'u2', 'tau_d1', 'tau_d2'])
    >>> sys.dynamics(0.0, np.zeros(7), [1.0, 1.0, 0.0, 0.0])[5:].round(3).tolist()
    [20.833, 20.833]
    """
    import control

    plant = _compiled_plant()

    def update(t, x, u, params):
        out = plant(x[0:3], x[3:5], x[5:7], u[0:2], u[2:4], params["phys"])
        return np.concatenate(out)

    return control.nlsys(update, None, inputs=list(ROBOT_INPUTS), outputs=list(ROBOT_STATES),
                         states=list(ROBOT_STATES), name=name,
                         params={"phys": scenario.physical.vector()})


def _controller_system(scenario: Scenario, kind: str, name: str):
    import control

    options = dataclasses.replace(scenario.controller, kind=kind)
    xdot_fn, out_fn = _compiled_controller(options)
    params = {"gains": scenario.gains.vector()}
    inputs = ROBOT_STATES + REFERENCE_OUTPUTS
    if kind == "dsc":
        def args(xc, u, params):
            return u[0:3], u[3:5], u[5:7], u[7:13], xc, params["gains"]
    else:
        inputs += REFERENCE_DERIVATIVES
        params["phys"] = scenario.physical.vector()

        def args(xc, u, params):
            return (u[0:3], u[3:5], u[5:7], u[7:13], xc, params["gains"], u[13:17],
                    params["phys"])

    def update(t, xc, u, params):
        return xdot_fn(*args(xc, u, params))[0]

    def output(t, xc, u, params):
        return out_fn(*args(xc, u, params))[0]

    return control.nlsys(update, output, inputs=list(inputs), outputs=list(DSC_OUTPUTS),
                         states=list(DSC_STATES), name=name, params=params)


def dsc_system(scenario: Scenario, *, name: str = "dsc"):
    """The adaptive DSC controller (10)-(27) with the scenario's gains and adaptation law.

    Parameters
    ----------
    scenario
        Supplies :attr:`Scenario.gains` (default of the ``gains`` parameter)
        and the adaptation scheme of :attr:`Scenario.controller` (its
        ``kind`` is ignored: this is always the DSC controller).
    name
        System name in an interconnection.

    Returns
    -------
    control.NonlinearIOSystem
        States :data:`DSC_STATES`; inputs :data:`ROBOT_STATES` followed by
        :data:`REFERENCE_OUTPUTS`; outputs :data:`DSC_OUTPUTS` (with direct
        feedthrough); parameter ``gains`` (17 values, :meth:`Gains.vector`).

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
    nominal model is the scenario's physical parameters (parameter
    ``phys``).  The filter states are not read: their derivatives are
    dx̄2/dt and dx̄3/dt, so started on x̄2(0), x̄3(0) they stay on x̄2, x̄3.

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


# --- closed loop -------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class ClosedLoopSystem:
    """The interconnected closed loop and its initial state.

    Attributes
    ----------
    system : control.InterconnectedSystem
        Inputs ``tau_d1, tau_d2``; outputs :data:`DSC_OUTPUTS`.
    x0 : numpy.ndarray
        X(0) of :func:`dsclab.design.initial.initial_state`, reordered as
        ``system.state_labels``.
    blocks : dict
        ``robot``, ``controller``, ``reference``: the subsystems.
    controller : str
        ``"dsc"`` or ``"backstepping"`` (also the name of the controller block).

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> cl = closed_loop_system(Scenario.paper())
    >>> cl.state_index('dsc_ahat1'), cl.controller
    (11, 'dsc')
    """

    system: object
    x0: np.ndarray
    blocks: dict = field(repr=False)
    controller: str = "dsc"

    def state_index(self, label: str) -> int:
        """Position of a state label (``'robot_x'``, ``'dsc_ahat1'``, ...) in the state vector."""
        return self.system.state_labels.index(label)

    def to_layout(self, states: np.ndarray) -> np.ndarray:
        """States (rows ordered as ``system.state_labels``) reordered as ``X_LAYOUT``.

        Examples
        --------
        >>> from dsclab.design.scenario import Scenario
        >>> from dsclab.design.initial import initial_state
        >>> s = Scenario.paper()
        >>> cl = closed_loop_system(s)
        >>> bool(np.array_equal(cl.to_layout(cl.x0), initial_state(s)))
        True
        """
        return np.asarray(states)[self.layout_order]

    @property
    def layout_order(self) -> list[int]:
        """Index in the state vector of each ``X_LAYOUT`` entry (x1, x2, x3, xr, xc).

        Examples
        --------
        >>> from dsclab.design.scenario import Scenario
        >>> closed_loop_system(Scenario.paper()).layout_order[7:10]
        [15, 16, 17]
        """
        return [self.state_index(s) for s in _layout_labels(self.controller)]

    def from_layout(self, X: np.ndarray) -> np.ndarray:
        """The inverse of :meth:`to_layout`: an ``X_LAYOUT`` state ordered as ``state_labels``.

        Examples
        --------
        >>> from dsclab.design.scenario import Scenario
        >>> cl = closed_loop_system(Scenario.paper())
        >>> bool(np.array_equal(cl.from_layout(cl.to_layout(cl.x0)), cl.x0))
        True
        """
        out = np.empty_like(np.asarray(X, dtype=float))
        out[self.layout_order] = X
        return out


def _layout_labels(controller: str) -> tuple[str, ...]:
    """Interconnect state labels in ``X_LAYOUT`` order (x1, x2, x3, xr, xc)."""
    return (tuple(f"robot_{s}" for s in ROBOT_STATES)
            + tuple(f"reference_{s}" for s in REFERENCE_STATES)
            + tuple(f"{controller}_{s}" for s in DSC_STATES))


def closed_loop_system(scenario: Scenario, *, controller: str | None = None) -> ClosedLoopSystem:
    """Robot, controller and reference robot connected by signal name.

    Parameters
    ----------
    scenario
        Physical parameters, gains, adaptation law, schedule and initial state.
    controller
        ``"dsc"`` (the paper's controller, :func:`dsc_system`) or
        ``"backstepping"`` (:func:`backstepping_controller_system`; the
        reference block then also outputs :data:`REFERENCE_DERIVATIVES`);
        default ``scenario.controller.kind``.

    Returns
    -------
    ClosedLoopSystem

    Raises
    ------
    ValueError
        For an unknown ``controller``.

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> cl = closed_loop_system(Scenario.paper())
    >>> cl.system.state_labels[:2], cl.system.state_labels[-1]
    (['robot_x', 'robot_y'], 'reference_theta_r')
    >>> closed_loop_system(Scenario.paper(), controller='backstepping').system.state_labels[7]
    'backstepping_x2f1'
    """
    import control

    controller = scenario.controller.kind if controller is None else controller
    if controller not in CONTROLLERS:
        raise ValueError(f"controller: expected one of {', '.join(map(repr, CONTROLLERS))}, "
                         f"got {controller!r}")
    if controller != scenario.controller.kind:
        scenario = scenario.with_controller(kind=controller)  # X(0) depends on the kind
    if controller == "dsc":
        ctrl = dsc_system(scenario)
    else:
        ctrl = backstepping_controller_system(scenario)
    blocks = {"robot": robot_system(scenario), "controller": ctrl,
              "reference": reference_system(scenario, derivatives=controller == "backstepping")}
    sys = control.interconnect(list(blocks.values()), inputs=list(ROBOT_INPUTS[2:]),
                               outputs=list(DSC_OUTPUTS), name="closed_loop")
    by_label = dict(zip(_layout_labels(controller), initial_state(scenario)))
    x0 = np.array([by_label[s] for s in sys.state_labels])
    return ClosedLoopSystem(sys, x0, blocks, controller)


@dataclass(frozen=True, eq=False)
class ControlTrace:
    """Result of :func:`simulate_with_control`.

    Attributes
    ----------
    t : numpy.ndarray
        Sample times (s).
    states : numpy.ndarray
        (n_states, len(t)), ordered as ``labels``.
    labels : list of str
        Interconnect state labels.
    u, S1 : numpy.ndarray
        (2, len(t)) and (3, len(t)) outputs.
    seconds : float
        Wall-clock time of :func:`control.input_output_response`.
    method, rtol, atol
        The ``solve_ivp`` settings used.
    controller : str
        ``"dsc"`` or ``"backstepping"``.

    Examples
    --------
    >>> tr = ControlTrace(np.zeros(1), np.zeros((18, 1)), [], np.zeros((2, 1)),
    ...                   np.zeros((3, 1)), 0.0, 'LSODA', 1e-8, 1e-10, 'dsc')
    >>> tr.S1.shape
    (3, 1)
    """

    t: np.ndarray
    states: np.ndarray
    labels: list
    u: np.ndarray
    S1: np.ndarray
    seconds: float
    method: str
    rtol: float
    atol: float
    controller: str = "dsc"

    def state(self, label: str) -> np.ndarray:
        """One state trajectory by interconnect label, e.g. ``'dsc_ahat1'``."""
        return self.states[self.labels.index(label)]


def simulate_with_control(scenario: Scenario, *, t_eval=None, rtol: float = 1e-10,
                          atol: float = 1e-12, method: str = "LSODA",
                          controller: str | None = None) -> ControlTrace:
    """Run the closed loop with :func:`control.input_output_response` (SciPy ``solve_ivp``).

    Parameters
    ----------
    scenario
        What to run.  The disturbance is sampled on ``t_eval`` and, as
        python-control does, interpolated linearly between samples (the
        compiled simulator holds it over each step instead): compare the two
        on noise-free scenarios.
    t_eval
        Output times; default the scenario's grid ``0, dt, ..., duration``.
    rtol, atol
        Tolerances of ``solve_ivp``.
    method
        ``solve_ivp`` method (``'LSODA'``, ``'DOP853'``, ``'RK45'``, ``'Radau'``, ...).
    controller
        ``"dsc"`` or ``"backstepping"``, passed to :func:`closed_loop_system`;
        default ``scenario.controller.kind``.

    Returns
    -------
    ControlTrace

    Raises
    ------
    RuntimeError
        When ``solve_ivp`` fails.

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> s = Scenario.load('paper-noise-free')
    >>> tr = simulate_with_control(s, t_eval=np.linspace(0.0, 0.05, 6), rtol=1e-6, atol=1e-8)
    >>> tr.S1.shape, tr.S1[:, 0].round(3).tolist()
    ((3, 6), [0.5, -0.5, -1.571])
    """
    import control

    cl = closed_loop_system(scenario, controller=controller)
    if t_eval is None:
        opts = scenario.simulation
        t_eval = np.arange(opts.n_steps + 1) * opts.dt
    t_eval = np.asarray(t_eval, dtype=float)
    tau_d = scenario.disturbance.sample(t_eval)
    t0 = time.perf_counter()
    resp = control.input_output_response(
        cl.system, t_eval, tau_d, cl.x0, solve_ivp_method=method,
        solve_ivp_kwargs={"rtol": rtol, "atol": atol})
    seconds = time.perf_counter() - t0
    y = np.asarray(resp.outputs)
    return ControlTrace(t=np.asarray(resp.time), states=np.asarray(resp.states),
                        labels=list(cl.system.state_labels), u=y[0:2], S1=y[2:5],
                        seconds=seconds, method=method, rtol=rtol, atol=atol,
                        controller=cl.controller)
