"""The closed loop as a python-control system, built on the compiled CasADi functions.

:func:`closed_loop_system` returns a :class:`ClosedLoopSystem`: a
:class:`control.InterconnectedSystem` (a subclass, so
:func:`control.input_output_response`, :func:`control.linearize`,
:func:`control.find_eqpt` and the rest take it as it is) of the three blocks
of :mod:`dsclab.design.pcontrol_blocks` (re-exported here): the plant
``robot``, the controller ``dsc`` (or ``backstepping``) and the reference
robot ``reference``, connected by signal name.

Signals
    inputs ``tau_d1, tau_d2`` (the disturbance torques); outputs
    :data:`DSC_OUTPUTS` ``u1, u2, S11, S12, Sbar13``; states named
    ``<block>_<state>`` (``robot_x``, ``dsc_ahat1``, ``reference_theta_r``),
    in the order python-control gives them (block by block).  A response of
    :func:`control.input_output_response` is a :class:`control.TimeResponseData`
    with these labels: ``resp.outputs['S11']``, ``resp.states['dsc_ahat1']``.
Parameters
    every gain (:data:`GAIN_PARAMS`: ``k1 .. k5, gamma1 .. gamma4,
    sigma1 .. sigma4, tau2, tau3, delta1, delta2``) and physical parameter
    (:data:`PHYSICAL_PARAMS`) is a scalar python-control parameter, default
    the scenario's value: ``params={'k2': 6.0}`` runs the controller with
    k2 = 6.  An unknown name or a value that is not a finite real number
    raises :class:`~dsclab.design.errors.ScenarioError` (a
    :class:`ValueError`) naming it, whichever python-control function gets
    the ``params``.
Initial state
    :attr:`ClosedLoopSystem.x0` is X(0) of
    :func:`dsclab.design.initial.initial_state`, already in the system's
    state order; :meth:`ClosedLoopSystem.initial_state` takes changes by
    state label or block name, or a whole vector, and checks its length.

:func:`simulate_with_control` runs the loop with
:func:`control.input_output_response` — an independent integrator (SciPy's
``solve_ivp``) for the same model as :func:`dsclab.verify.simulate` — and
returns a :class:`ControlTrace`.

``controller="backstepping"`` puts the backstepping baseline in place of
``dsc``; the reference block then also outputs the derivatives of the
schedule it needs (:data:`REFERENCE_DERIVATIVES`).  Both controllers use the
adaptation law of ``scenario.controller``.

Examples
--------
>>> import control
>>> from dsclab.design.scenario import Scenario
>>> cl = closed_loop_system(Scenario.load('paper-noise-free'))
>>> isinstance(cl, control.InterconnectedSystem), cl.input_labels, cl.output_labels
(True, ['tau_d1', 'tau_d2'], ['u1', 'u2', 'S11', 'S12', 'Sbar13'])
>>> cl.nstates, cl.x0[:3].tolist()
(18, [1.5, 1.5, 1.5707963267948966])
>>> p = {'k2': 6.0}
>>> resp = control.input_output_response(cl, [0.0, 0.5, 1.0], 0.0, cl.initial_state(params=p),
...                                      params=p)
>>> resp.outputs['S11'].round(3).tolist()
[0.5, 0.483, 0.429]
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Mapping

import control
import numpy as np

from .errors import ScenarioError
from .initial import initial_state as _layout_initial_state
from .pcontrol_blocks import (CONTROLLERS, DSC_OUTPUTS, DSC_STATES, GAIN_PARAMS,
                              PHYSICAL_PARAMS, REFERENCE_DERIVATIVES, REFERENCE_OUTPUTS,
                              REFERENCE_STATES, ROBOT_INPUTS, ROBOT_STATES,
                              backstepping_controller_system, check_param, dsc_system,
                              reference_system, robot_system)
from .scenario import Scenario

__all__ = [
    "ROBOT_STATES", "ROBOT_INPUTS", "DSC_STATES", "REFERENCE_STATES", "REFERENCE_OUTPUTS",
    "REFERENCE_DERIVATIVES", "DSC_OUTPUTS", "CONTROLLERS", "GAIN_PARAMS", "PHYSICAL_PARAMS",
    "PARAMS", "ClosedLoopSystem", "ControlTrace", "robot_system", "dsc_system",
    "backstepping_controller_system", "reference_system", "closed_loop_system",
    "simulate_with_control",
]

#: Every parameter of the closed loop: the gains, then the physical parameters.
PARAMS = GAIN_PARAMS + PHYSICAL_PARAMS


class _LabelIndex(dict):
    """python-control's ``state_index`` (label → index), also callable as ``state_index(label)``.

    Examples
    --------
    >>> idx = _LabelIndex({'robot_x': 0})
    >>> idx['robot_x'], idx('robot_x')
    (0, 0)
    """

    def __call__(self, label: str) -> int:
        try:
            return self[label]
        except KeyError:
            raise ScenarioError("state label", f"one of {', '.join(self)}", label) from None


def _connections(syslist) -> list[list[str]]:
    """Each block input fed by the block outputs of the same name (as ``interconnect`` matches)."""
    found = []
    for dst in syslist:
        for sig in dst.input_labels:
            src = [f"{s.name}.{sig}" for s in syslist if sig in s.output_labels]
            if src:
                found.append([f"{dst.name}.{sig}", *src])
    return found


def _layout_labels(controller: str) -> tuple[str, ...]:
    """Interconnect state labels in ``X_LAYOUT`` order (x1, x2, x3, xr, xc)."""
    return (tuple(f"robot_{s}" for s in ROBOT_STATES)
            + tuple(f"reference_{s}" for s in REFERENCE_STATES)
            + tuple(f"{controller}_{s}" for s in DSC_STATES))


class ClosedLoopSystem(control.InterconnectedSystem):
    """Robot, controller and reference robot connected by signal name: a python-control system.

    Build it with :func:`closed_loop_system`.  Everything python-control
    offers for an :class:`control.InterconnectedSystem` works on it (it is
    one); the attributes and methods below are dsclab's additions.
    Parameters reach the blocks through python-control's ``params``
    (checked by :meth:`check_params` on every call that takes them).
    It works inside a larger :func:`control.interconnect` as long as the
    other systems there have no parameters: python-control hands each
    subsystem the parameters of all of them, and this one refuses names it
    does not know.

    Attributes
    ----------
    x0 : numpy.ndarray
        X(0) of :func:`dsclab.design.initial.initial_state` for the
        scenario, ordered as ``state_labels`` (what :meth:`initial_state`
        returns without arguments).
    blocks : dict
        ``robot``, ``controller``, ``reference``: the subsystems.
    controller : str
        ``"dsc"`` or ``"backstepping"`` (also the name of the controller block).
    scenario : Scenario
        What the loop was built from (the parameters' defaults, X(0)).
    state_index : dict
        python-control's label → position; ``state_index(label)`` also works
        (and raises a :class:`ValueError` naming an unknown label).
    system : ClosedLoopSystem
        The object itself (kept for code written when this was a wrapper).

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> cl = closed_loop_system(Scenario.paper())
    >>> cl.state_index('dsc_ahat1'), cl.state_index['dsc_ahat1'], cl.controller
    (11, 11, 'dsc')
    >>> cl.params['k2'], cl.system is cl
    (3.0, True)
    """

    def __init__(self, scenario: Scenario, *, controller: str | None = None):
        controller = scenario.controller.kind if controller is None else controller
        if controller not in CONTROLLERS:
            raise ValueError(f"controller: expected one of "
                             f"{', '.join(map(repr, CONTROLLERS))}, got {controller!r}")
        if controller != scenario.controller.kind:
            scenario = scenario.with_controller(kind=controller)  # X(0) depends on the kind
        ctrl = (dsc_system if controller == "dsc" else backstepping_controller_system)(scenario)
        blocks = {"robot": robot_system(scenario), "controller": ctrl,
                  "reference": reference_system(scenario,
                                                derivatives=controller == "backstepping")}
        syslist = list(blocks.values())
        super().__init__(syslist, connections=_connections(syslist),
                         inplist=[f"robot.{s}" for s in ROBOT_INPUTS[2:]],
                         outlist=[f"{controller}.{s}" for s in DSC_OUTPUTS],
                         inputs=list(ROBOT_INPUTS[2:]), outputs=list(DSC_OUTPUTS),
                         name="closed_loop", connection_type="implicit")
        self.check_unused_signals()  # as interconnect(): warns about a dropped signal
        self.scenario, self.blocks, self.controller = scenario, blocks, controller
        self.x0 = self.initial_state()

    # python-control stores ``state_index`` as an attribute; keep it callable
    @property
    def state_index(self) -> _LabelIndex:
        return self._state_index

    @state_index.setter
    def state_index(self, value: Mapping[str, int]) -> None:
        self._state_index = _LabelIndex(value)

    @property
    def system(self) -> ClosedLoopSystem:
        return self

    # --- parameters ----------------------------------------------------------------------

    def check_params(self, params: Mapping[str, Any] | None) -> dict[str, float] | None:
        """``params`` checked: known names (:data:`PARAMS`), finite real values, as floats.

        Raises
        ------
        ScenarioError
            (a :class:`ValueError`) naming the first unknown name (and listing
            the valid ones) or bad value.

        Examples
        --------
        >>> from dsclab.design.scenario import Scenario
        >>> cl = closed_loop_system(Scenario.paper())
        >>> cl.check_params({'k2': 6})
        {'k2': 6.0}
        >>> cl.check_params({'k22': 6})
        Traceback (most recent call last):
        ...
        dsclab.design.errors.ScenarioError: params['k22']: expected one of k1, ... (unknown parameter)
        """
        if params is None:
            return None
        if not isinstance(params, Mapping):
            raise ScenarioError("params", "a dict of parameter name to value",
                                type(params).__name__)
        for name in params:
            if name not in self.params:
                raise ScenarioError(f"params[{name!r}]", f"one of {', '.join(PARAMS)}",
                                    detail="unknown parameter")
        return {name: check_param(name, value) for name, value in params.items()}

    def _update_params(self, params):
        # python-control's one entry for the params of input_output_response,
        # linearize, find_eqpt, dynamics, output, ...: check them here
        super()._update_params(self.check_params(params))

    def scenario_with(self, params: Mapping[str, Any] | None) -> Scenario:
        """The scenario with ``params`` (checked) replacing its gains and physical values.

        Examples
        --------
        >>> from dsclab.design.scenario import Scenario
        >>> closed_loop_system(Scenario.paper()).scenario_with({'k2': 6.0}).gains.k2
        6.0
        """
        params = self.check_params(params) or {}
        gains = {k: v for k, v in params.items() if k in GAIN_PARAMS}
        phys = {k: v for k, v in params.items() if k in PHYSICAL_PARAMS}
        s = self.scenario
        return s.replace(gains=s.gains.replace(**gains), physical=s.physical.replace(**phys))

    # --- states --------------------------------------------------------------------------

    def initial_state(self, x0: Mapping[str, Any] | Any = None, *,
                      params: Mapping[str, Any] | None = None) -> np.ndarray:
        """An initial state in the system's state order, for python-control's ``X0``.

        Parameters
        ----------
        x0
            ``None``: X(0) of the scenario (:attr:`x0`).  A dict: changes to
            it, by state label (``{'robot_x': 1.0}``) or by block name with
            all its states (``{'robot': [...7 values]}``); the states not
            named keep X(0).  Otherwise a vector of ``nstates`` values in the
            order of ``state_labels`` (returned as a checked copy).
        params
            Take X(0) of the scenario with these parameters: the filters
            start on their inputs x̄2(0), x̄3(0), which depend on the gains.
            Pass the ``params`` of the run to start it as
            :func:`dsclab.verify.simulate` would.

        Raises
        ------
        ScenarioError
            (a :class:`ValueError`) naming an unknown label or block, a
            vector of the wrong length (and the expected one), or a
            value that is not finite.

        Examples
        --------
        >>> from dsclab.design.scenario import Scenario
        >>> cl = closed_loop_system(Scenario.paper())
        >>> x = cl.initial_state({'robot_x': 1.0, 'reference': [0.0, 0.5, 0.0]})
        >>> x[:2].tolist(), x[-3:].tolist()
        ([1.0, 1.5], [0.0, 0.5, 0.0])
        >>> cl.initial_state(np.zeros(7))
        Traceback (most recent call last):
        ...
        dsclab.design.errors.ScenarioError: x0: expected 18 values ordered as state_labels, got 7
        """
        if params is None and "x0" in vars(self):
            base = self.x0
        else:
            by_label = dict(zip(_layout_labels(self.controller),
                                _layout_initial_state(self.scenario_with(params))))
            base = np.array([by_label[s] for s in self.state_labels])
        if x0 is None:
            return base.copy()
        if isinstance(x0, Mapping):
            out = base.copy()
            names = {s.name: s for s in self.syslist}
            for key, value in x0.items():
                if key in self.state_index:
                    out[self.state_index[key]] = _finite(f"x0[{key!r}]", value, 1)[0]
                elif key in names:
                    offset = self.state_offset[self.syslist_index[key]]
                    n = names[key].nstates
                    out[offset:offset + n] = _finite(f"x0[{key!r}]", value, n)
                else:
                    raise ScenarioError(f"x0[{key!r}]", "a state label or block name (one of "
                                        f"{', '.join([*names, *self.state_labels])})",
                                        detail="unknown")
            return out
        return _finite("x0", x0, self.nstates, what="ordered as state_labels")

    def to_layout(self, states: np.ndarray) -> np.ndarray:
        """States (rows ordered as ``state_labels``) reordered as ``X_LAYOUT``.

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
        return [self.state_index[s] for s in _layout_labels(self.controller)]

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


def _finite(field: str, value: Any, n: int, *, what: str = "") -> np.ndarray:
    """``value`` as a float vector of ``n`` finite entries (a scalar counts as one)."""
    try:
        vec = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ScenarioError(field, f"{n} finite number(s)", value) from None
    if vec.size != n:
        raise ScenarioError(field, f"{n} values {what}".strip(), vec.size)
    if not np.isfinite(vec).all():
        raise ScenarioError(field, "finite values", vec.tolist())
    return vec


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
        A :class:`control.InterconnectedSystem`.

    Raises
    ------
    ValueError
        For an unknown ``controller``.

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> cl = closed_loop_system(Scenario.paper())
    >>> cl.state_labels[:2], cl.state_labels[-1]
    (['robot_x', 'robot_y'], 'reference_theta_r')
    >>> closed_loop_system(Scenario.paper(), controller='backstepping').state_labels[7]
    'backstepping_x2f1'
    """
    return ClosedLoopSystem(scenario, controller=controller)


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
                          controller: str | None = None,
                          params: Mapping[str, Any] | None = None) -> ControlTrace:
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
    params
        Named gains and physical parameters of the run (python-control's
        ``params``); X(0) is that of the scenario with them.

    Returns
    -------
    ControlTrace

    Raises
    ------
    RuntimeError
        When ``solve_ivp`` fails.
    ValueError
        For an unknown parameter name or a non-finite value.

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> s = Scenario.load('paper-noise-free')
    >>> tr = simulate_with_control(s, t_eval=np.linspace(0.0, 0.05, 6), rtol=1e-6, atol=1e-8)
    >>> tr.S1.shape, tr.S1[:, 0].round(3).tolist()
    ((3, 6), [0.5, -0.5, -1.571])
    """
    cl = closed_loop_system(scenario, controller=controller)
    if t_eval is None:
        opts = scenario.simulation
        t_eval = np.arange(opts.n_steps + 1) * opts.dt
    t_eval = np.asarray(t_eval, dtype=float)
    tau_d = scenario.disturbance.sample(t_eval)
    x0 = cl.initial_state(params=params)
    t0 = time.perf_counter()
    resp = control.input_output_response(
        cl, t_eval, tau_d, x0, params=params, solve_ivp_method=method,
        solve_ivp_kwargs={"rtol": rtol, "atol": atol})
    seconds = time.perf_counter() - t0
    y = np.asarray(resp.outputs)
    return ControlTrace(t=np.asarray(resp.time), states=np.asarray(resp.states),
                        labels=list(cl.state_labels), u=y[0:2], S1=y[2:5],
                        seconds=seconds, method=method, rtol=rtol, atol=atol,
                        controller=cl.controller)
