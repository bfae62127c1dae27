"""The controller as a sampled-data (discrete-time) step, and the closed loop around it.

A deployed controller runs once per sample period ``h``: it reads the
measurement and the reference sample, outputs ``u`` and advances its own
state ``xc = (x2f, x3f, â)`` over ``h`` with the measurement and reference
held (zero-order hold).  Both are built here from
:func:`dsclab.design.functions.controller_function`, so the step computes
exactly the laws (10)-(27) of the simulator; only the time discretization of
the filters (16), (23) and adaptation laws (15), (22), (27) is added:

``euler``
    ``xc⁺ = xc + h·f(xc)``.
``rk4``
    classical Runge–Kutta on ``ẋc = f(xc)`` with the measurement and the
    reference held over the step.

Signature of :func:`controller_step_function` (runtime gains):

``dsc_controller_step(x1[3], x2[2], x3[2], ref[6], xc[8], gains[17], h) ->
(u[2], xc_next[8], S1[3], S13, S2[2], S3[2], xbar2[2], xbar3[2])``

With baked gains, the ``gains`` and ``h`` inputs are gone (compiled-in
constants).  The diagnostic outputs after ``xc_next`` are the signals at
the start of the step; generated C skips every output whose pointer is NULL.

:func:`controller_init_function` starts the step: ``dsc_controller_init(x1,
x2, x3, ref, ahat0[4], gains[17]) -> xc0[8]`` is
:func:`dsclab.design.functions.initial_state_function` (x2f(0) = x̄2(0) of
(16), x3f(0) = x̄3(0) of (23)) under the step's name, its gains baked the
same way.

Examples
--------
>>> f = controller_step_function(discretization="euler")
>>> f.name_in()
['x1', 'x2', 'x3', 'ref', 'xc', 'gains', 'h']
>>> f.name_out()[:2]
['u', 'xc_next']
"""

from __future__ import annotations

from functools import lru_cache
from typing import Sequence

import casadi as ca
import numpy as np

from .functions import (N_P, N_X, X_LAYOUT, controller_function, initial_state_function,
                        plant_function, reference_function)
from .limits import ActuatorLimits
from .schedule import Schedule

__all__ = ["rk4", "DISCRETIZATIONS", "controller_step_function", "controller_rhs_function",
           "controller_init_function", "controller_info_function", "sampled_step_function",
           "STEP_OUTPUTS"]

#: Controller discretizations, with the integer code stored in generated libraries.
DISCRETIZATIONS = {"euler": 1, "rk4": 2}
#: Outputs of the step, in order.
STEP_OUTPUTS = ("u", "xc_next", "S1", "S13", "S2", "S3", "xbar2", "xbar3")


def rk4(f, t, z, h, *, k1=None):
    """One classical Runge–Kutta 4 step of ż = f(t, z) (symbolic or numeric); ``k1`` = f(t, z) if known.

    The one RK4 formula of dsclab: the compiled rollout, the sampled-data
    plant and the controller's ``rk4`` discretization all use it.

    Examples
    --------
    >>> round(rk4(lambda t, z: -z, 0.0, 1.0, 0.1), 10)   # exp(-0.1) to 4th order
    0.9048375
    """
    k1 = f(t, z) if k1 is None else k1
    k2 = f(t + h / 2, z + h / 2 * k1)
    k3 = f(t + h / 2, z + h / 2 * k2)
    k4 = f(t + h, z + h * k3)
    return z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def _check_discretization(discretization: str) -> None:
    if discretization not in DISCRETIZATIONS:
        raise ValueError(f"discretization: expected one of {', '.join(DISCRETIZATIONS)}, "
                         f"got {discretization!r}")


def _inputs(options=None):
    f = controller_function(options)  # the inputs do not depend on the limits
    return [ca.SX.sym(n, f.size1_in(i)) for i, n in enumerate(f.name_in())]


def _bake(fn: ca.Function, gains: Sequence[float] | None, h: float | None,
          name: str) -> ca.Function:
    """``fn`` with the inputs ``gains`` (and ``h``) replaced by constants, when given."""
    if gains is None:
        return fn
    gains = np.asarray(gains, dtype=float)
    if gains.shape != (fn.size1_in(fn.index_in("gains")),):
        raise ValueError(f"gains: expected {fn.size1_in(fn.index_in('gains'))} values, "
                         f"got shape {gains.shape}")
    keep = [n for n in fn.name_in() if n not in ("gains", "h")]
    syms = {n: ca.SX.sym(n, fn.size1_in(fn.index_in(n))) for n in keep}
    args = {**syms, "gains": ca.DM(gains)}
    if "h" in fn.name_in():
        if h is None or not h > 0:
            raise ValueError(f"h: expected a positive sample period, got {h!r}")
        args["h"] = float(h)
    out = fn.call(args)
    return ca.Function(name, [syms[n] for n in keep], [out[n] for n in fn.name_out()],
                       keep, fn.name_out(), {"cse": True})


def _limits(limits):
    """The controller's part of ``limits`` (voltage clamp, freeze), or None without a clamp."""
    if limits is None or limits.u_max is None:
        return None
    return ActuatorLimits(u_max=limits.u_max, freeze_adaptation=limits.freeze_adaptation)


def controller_rhs_function(*, gains: Sequence[float] | None = None,
                            name: str = "dsc_controller_rhs", options=None,
                            limits=None) -> ca.Function:
    """The continuous-time controller: ``(x1, x2, x3, ref, xc[, gains]) -> (u, xc_dot)``.

    Parameters
    ----------
    gains
        :meth:`Gains.vector` to compile in, or None for a ``gains`` input.
    name
        Name of the Function (and of the C symbol).
    options
        :class:`~dsclab.design.scenario.ControllerOptions` (adaptation scheme);
        only the DSC controller (``kind = "dsc"``) has a sampled-data form.
    limits
        :class:`~dsclab.design.limits.ActuatorLimits`: ``u`` clamped to
        ±u_max and, with ``freeze_adaptation``, â̇ = 0 while clamped (see
        :func:`~dsclab.design.functions.controller_function`); the current
        limit ``i_max`` is the drive's and not part of the controller.

    Examples
    --------
    >>> from dsclab.design import Gains
    >>> controller_rhs_function(gains=Gains.paper().vector()).name_in()
    ['x1', 'x2', 'x3', 'ref', 'xc']
    """
    x1, x2, x3, ref, xc, g = _inputs(options)
    out = controller_function(options, limits=_limits(limits))(x1, x2, x3, ref, xc, g)
    fn = ca.Function(name, [x1, x2, x3, ref, xc, g], [out[0], out[1]],
                     ["x1", "x2", "x3", "ref", "xc", "gains"], ["u", "xc_dot"], {"cse": True})
    return _bake(fn, gains, None, name)


@lru_cache(maxsize=16)
def _runtime_step(discretization: str, name: str, options, limits=None) -> ca.Function:
    x1, x2, x3, ref, xc, g = _inputs(options)
    h = ca.SX.sym("h")
    ctrl = controller_function(options, limits=limits)
    out = ctrl(x1, x2, x3, ref, xc, g)

    def f(_t, z):  # measurement and reference held over the step
        return ctrl(x1, x2, x3, ref, z, g)[1]

    if discretization == "euler":
        xc_next = xc + h * out[1]
    else:
        xc_next = rk4(f, 0.0, xc, h, k1=out[1])
    return ca.Function(name, [x1, x2, x3, ref, xc, g, h], [out[0], xc_next, *out[2:]],
                       ["x1", "x2", "x3", "ref", "xc", "gains", "h"], list(STEP_OUTPUTS),
                       {"cse": True})


def controller_step_function(*, discretization: str = "rk4",
                             gains: Sequence[float] | None = None, h: float | None = None,
                             name: str = "dsc_controller_step", options=None,
                             limits=None) -> ca.Function:
    """The discrete-time controller step (signature in the module docstring).

    Parameters
    ----------
    discretization
        ``"euler"`` or ``"rk4"``.
    gains, h
        Compile in these gains (:meth:`Gains.vector`) and sample period (s);
        both or neither.
    name
        Name of the Function (and of the C symbol).
    options
        :class:`~dsclab.design.scenario.ControllerOptions` (adaptation scheme).
    limits
        :class:`~dsclab.design.limits.ActuatorLimits`: the step's ``u`` is
        clamped to ±u_max (the limits are compiled-in constants, whatever
        ``gains``); with ``freeze_adaptation`` each stage's â̇ is 0 while its
        commanded u is beyond a limit.  None or no ``u_max``: the paper's step.

    Examples
    --------
    >>> from dsclab.design import Scenario
    >>> s = Scenario.paper()
    >>> f = controller_step_function(gains=s.gains.vector(), h=s.simulation.dt)
    >>> f.name_in()
    ['x1', 'x2', 'x3', 'ref', 'xc']
    """
    _check_discretization(discretization)
    if (gains is None) != (h is None):
        raise ValueError("gains, h: give both (baked) or neither (runtime inputs)")
    return _bake(_runtime_step(discretization, name, options, _limits(limits)), gains, h, name)


def controller_init_function(*, gains: Sequence[float] | None = None,
                             name: str = "dsc_controller_init", options=None) -> ca.Function:
    """The controller state to start the step from: ``(x1, x2, x3, ref, ahat0[, gains]) -> xc0``.

    :func:`~dsclab.design.functions.initial_state_function` (what the
    simulator starts from) renamed, with ``gains`` compiled in when given,
    exactly as :func:`controller_step_function` bakes them; it has no ``h``.

    Parameters
    ----------
    gains
        :meth:`Gains.vector` to compile in, or None for a ``gains`` input.
    name
        Name of the Function (and of the C symbol).
    options
        :class:`~dsclab.design.scenario.ControllerOptions`.

    Examples
    --------
    >>> from dsclab.design import Gains
    >>> f = controller_init_function(gains=Gains.paper().vector())
    >>> f.name_in(), f.name_out()
    (['x1', 'x2', 'x3', 'ref', 'ahat0'], ['xc0'])
    """
    f = initial_state_function(options)
    args = [ca.SX.sym(n, f.size1_in(i)) for i, n in enumerate(f.name_in())]
    fn = ca.Function(name, args, f.call(args), f.name_in(), f.name_out(), {"cse": True})
    return _bake(fn, gains, None, name)


def controller_info_function(*, discretization: str, gains: Sequence[float] | None,
                             h: float | None, name: str = "dsc_controller_info",
                             limits=None) -> ca.Function:
    """What a generated library was built with: ``info() -> (gains[17], h, discretization, u_max[2], freeze)``.

    ``gains`` and ``h`` are NaN when they are runtime inputs; ``discretization``
    is the code of :data:`DISCRETIZATIONS`; ``u_max`` the compiled-in voltage
    limits (NaN: no clamp) and ``freeze`` 1 when the adaptation freezes while
    clamped (``limits``: :class:`~dsclab.design.limits.ActuatorLimits`).

    Examples
    --------
    >>> f = controller_info_function(discretization="rk4", gains=None, h=None)
    >>> float(f()["discretization"]), [float(v) for v in f()["u_max"].full().ravel()]
    (2.0, [nan, nan])
    """
    _check_discretization(discretization)
    n = controller_function().size1_in(5)
    g = ca.DM(np.full(n, np.nan) if gains is None else np.asarray(gains, dtype=float))
    u_max = getattr(limits, "u_max", None)
    freeze = bool(getattr(limits, "freeze_adaptation", False))
    return ca.Function(name, [], [g, ca.DM(np.nan if h is None else float(h)),
                                  ca.DM(DISCRETIZATIONS[discretization]),
                                  ca.DM(np.full(2, np.nan) if u_max is None else list(u_max)),
                                  ca.DM(1.0 if freeze else 0.0)],
                       [], ["gains", "h", "discretization", "u_max", "freeze"])


def sampled_step_function(schedule: Schedule, step: ca.Function, *,
                          limits=None) -> ca.Function:
    """One sample period of the sampled-data closed loop: ``(X[18], q[40], e[3]) -> (X_next, Y)``.

    Same layout as :func:`dsclab.verify.sim.rollout.rk4_step` (``q = (phys,
    gains, h)``, ``e = (t, τ_d1, τ_d2)``, ``Y`` at ``t``), so the simulator
    runs it unchanged.  At ``t`` the controller ``step`` (a runtime-gains
    :func:`controller_step_function`, or a loaded library with the same
    inputs) gives ``u`` and ``xc⁺``; the plant (6)-(8) and the reference
    robot (9) are integrated over ``[t, t + h]`` by one classical RK4 step
    with ``u`` and ``τ_d`` held.  This is what the generated C harness does.
    ``limits`` (:class:`~dsclab.design.limits.ActuatorLimits`) gives the
    plant its drive current limit ``i_max``; the voltage clamp is ``step``'s
    own (build it with the same ``limits``).

    Returns an MX Function (``expand()`` it when ``step`` is symbolic).

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> f = sampled_step_function(Scenario.paper().reference,
    ...                           controller_step_function(discretization="euler"))
    >>> f.size1_out(0), f.size1_out(1)
    (18, 17)
    """
    ref_fn = reference_function(schedule)
    plant = plant_function(limits=limits)
    n_phys = plant.size1_in(5)
    X = ca.MX.sym("X", N_X)
    q = ca.MX.sym("q", N_P + 1)
    e = ca.MX.sym("e", 3)
    phys, gains, h = q[:n_phys], q[n_phys:N_P], q[N_P]
    t, tau_d = e[0], e[1:3]
    L = X_LAYOUT
    xr, xc = X[L["xr"]], X[10:18]
    zr = ref_fn(t, xr)[0]
    out = step(X[L["x1"]], X[L["x2"]], X[L["x3"]], ca.vertcat(xr, zr), xc, gains, h)
    u, xc_next = out[0], out[1]

    def g(tt, z):  # plant + reference robot, u and τ_d held
        d = plant(z[0:3], z[3:5], z[5:7], u, tau_d, phys)
        return ca.vertcat(*d, ref_fn(tt, z[7:10])[1])

    z_next = rk4(g, t, X[0:10], h)
    Y = ca.vertcat(u, *out[2:], zr)
    return ca.Function("sampled_step", [X, q, e], [ca.vertcat(z_next, xc_next), Y],
                       ["X", "q", "e"], ["X_next", "Y"])
