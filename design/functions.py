"""CasADi Functions of the plant, the controller and the closed loop.

All are translated from :mod:`dsclab.symbolic` by
:mod:`dsclab.design.translate`; nothing here restates a law.  Input and
output order (the calling convention of the whole library):

``plant(x1[3], x2[2], x3[2], u[2], tau_d[2], phys[22]) -> (x1dot, x2dot, x3dot)``
    (6)-(8).  ``phys`` is :meth:`PhysicalParams.vector`.

``controller(x1[3], x2[2], x3[2], ref[6], xc[8], gains[17]) -> (u[2], xc_dot[8], S1[3], S13, S2[2], S3[2], xbar2[2], xbar3[2])``
    (10)-(27).  ``ref = (x_r, y_r, θ_r, v_r, ω_r, v̇_r)``,
    ``xc = (x2f1, x2f2, x3f1, x3f2, â1, â2, â3, â4)``, ``S1 = (S11, S12, S̄13)``,
    ``gains`` is :meth:`Gains.vector`.

``closed_loop(t, X[18], p[39], tau_d[2]) -> (Xdot[18], Y[17])``
    Plant, controller and reference robot (9) with the schedule built in.
    ``X = (x1, x2, x3, x_r, y_r, θ_r, xc)``; ``p = (phys, gains)``;
    ``Y = (u, S1, S13, S2, S3, xbar2, xbar3, v_r, ω_r, v̇_r)``
    (see :data:`Y_LAYOUT`).

Actuator limits (:class:`~dsclab.design.limits.ActuatorLimits`, keyword
``limits`` of :func:`controller_function`, :func:`plant_function` and
:func:`closed_loop_function`) are translated from
:mod:`dsclab.symbolic.saturation`: the voltage clamp and the frozen
adaptation belong to the controller (its ``u`` output is the applied
voltage), the current limit to the plant.  The signatures do not change;
without a limit each Function is the unlimited one, from the same cache.

Examples
--------
>>> from dsclab.design.functions import controller_function
>>> controller_function().name_in()
['x1', 'x2', 'x3', 'ref', 'xc', 'gains']
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

import sympy as sp

from ..symbolic import signals as sg
from ..symbolic.controller import (CONTROLLER_INPUTS, DIAGNOSTICS, U_OUT, XC_DOT,
                                   Definition, controller_chain)
from ..symbolic.plant import PLANT_INPUTS, plant_rhs
from ..symbolic.reference import eq9_reference
from ..symbolic.symbols import ADAPTATION, GAINS, PHYSICAL, t as t_sym, XR, ZR
from .schedule import Schedule
from .translate import lambdify_casadi, translate_chain

__all__ = [
    "plant_function", "controller_function", "backstepping_function", "reference_function",
    "reference_derivatives",
    "closed_loop_function", "controller_initial_state", "initial_state_function", "X_LAYOUT", "Y_LAYOUT",
    "N_X", "N_Y", "N_P", "lower_angle_differences",
]

#: Closed-loop state blocks: name → slice of X.
X_LAYOUT = {"x1": slice(0, 3), "x2": slice(3, 5), "x3": slice(5, 7), "xr": slice(7, 10),
            "x2f": slice(10, 12), "x3f": slice(12, 14), "ahat": slice(14, 18)}
#: Closed-loop output blocks: name → slice of Y.
Y_LAYOUT = {"u": slice(0, 2), "S1": slice(2, 5), "S13": slice(5, 6), "S2": slice(6, 8),
            "S3": slice(8, 10), "xbar2": slice(10, 12), "xbar3": slice(12, 14),
            "zr": slice(14, 17)}
N_X, N_Y, N_P = 18, 17, len(PHYSICAL) + len(GAINS)


def _sym_inputs(spec: dict) -> tuple[list[ca.SX], dict]:
    """One SX vector per named input; env maps each SymPy symbol to its SX element."""
    vectors, env = [], {}
    for name, syms in spec.items():
        v = ca.SX.sym(name, len(syms))
        vectors.append(v)
        env.update({s: v[i] for i, s in enumerate(syms)})
    return vectors, env


def _active(limits):
    """``limits`` when it sets a limit, else None (no limit: today's Functions, same cache)."""
    return limits if limits is not None and limits.active else None


def plant_function(*, limits=None) -> ca.Function:
    """The plant (6)-(8) as a CasADi Function (see module docstring for the signature).

    Parameters
    ----------
    limits
        :class:`~dsclab.design.limits.ActuatorLimits`; its ``i_max`` is the
        drive's current limit (``limits_current`` of
        :mod:`dsclab.symbolic.saturation`): while |i_a,i| ≥ i_max,i and the
        voltage would drive the current further out, di_a,i/dt is held at 0.
        The voltage clamp belongs to the controller Function (the plant gets
        the applied u).  None, or no ``i_max``: the unlimited plant.

    Examples
    --------
    >>> f = plant_function()
    >>> f.size1_out(0), f.size1_out(1), f.size1_out(2)
    (3, 2, 2)
    >>> from dsclab.design.limits import ActuatorLimits
    >>> g = plant_function(limits=ActuatorLimits(i_max=(1.0, 1.0)))
    >>> from dsclab.design.scenario import Scenario
    >>> args = ([0, 0, 0], [0, 0], [1.0, 0.0], [24, 24], [0, 0], Scenario.paper().physical.vector())
    >>> float(g(*args)[2][0]), float(f(*args)[2][0]) > 0
    (0.0, True)
    """
    limits = _active(limits)
    i_max = None if limits is None else limits.i_max
    return _plant_function(i_max)


@lru_cache(maxsize=4)
def _plant_function(i_max) -> ca.Function:
    vectors, env = _sym_inputs(PLANT_INPUTS)
    syms = [s for group in PLANT_INPUTS.values() for s in group]
    exprs = list(plant_rhs())
    values = [env[s] for s in syms]
    if i_max is not None:  # (8) with the drive's current limit, limits_current
        from ..symbolic.saturation import I_MAX, limits_current
        from ..symbolic.symbols import X3
        for k, (ia, lim) in enumerate(zip(X3, I_MAX)):
            exprs[5 + k] = limits_current(exprs[5 + k], ia, lim)
        syms, values = syms + list(I_MAX), values + [ca.DM(float(v)) for v in i_max]
    rhs = lambdify_casadi(syms, exprs)(*values)
    return ca.Function("plant", vectors,
                       [ca.vertcat(*rhs[0:3]), ca.vertcat(*rhs[3:5]), ca.vertcat(*rhs[5:7])],
                       list(PLANT_INPUTS), ["x1dot", "x2dot", "x3dot"])


def lower_angle_differences(chain, symbols) -> list:
    """Numeric lowering: sin/cos of a defined angle difference from the sines and cosines of its parts.

    For each ``s`` in ``symbols`` whose definition is a difference of angles
    (S̄13 := θ_r − x13 of (10)), ``sin(s)`` and ``cos(s)`` in later definitions
    are replaced by new signals defined through ``sympy.expand_trig``
    (sin θ_r cos x13 − cos θ_r sin x13, ...), whose factors the numeric code
    already computes for (9), (10) and (6).  The law is unchanged — only the
    order of evaluation is — and it saves one sine–cosine pair per evaluation.

    Examples
    --------
    >>> from dsclab.symbolic.controller import controller_chain
    >>> from dsclab.symbolic import signals as sg
    >>> lowered = lower_angle_differences(controller_chain(), [sg.Sb13])
    >>> any(d.expr.has(sp.sin(sg.Sb13)) for d in lowered)
    False
    """
    out = []
    rewrite: dict = {}
    for d in chain:
        expr = d.expr.xreplace(rewrite) if rewrite else d.expr
        out.append(Definition(d.symbol, expr, d.eq))
        if d.symbol in symbols:
            s, c = (sp.Symbol(f"{f}_{d.symbol.name}", real=True) for f in ("sin", "cos"))
            out.append(Definition(s, sp.expand_trig(sp.sin(d.expr)), d.eq))
            out.append(Definition(c, sp.expand_trig(sp.cos(d.expr)), d.eq))
            rewrite.update({sp.sin(d.symbol): s, sp.cos(d.symbol): c})
    return out


def _adaptation_constants(options) -> dict:
    """ν and â_max of :class:`ControllerOptions` as numbers for the ADAPTATION symbols."""
    if options is None:
        from .scenario import ControllerOptions
        options = ControllerOptions()
    return dict(zip(ADAPTATION, [*options.nu, *options.ahat_max]))


def _key(options) -> tuple:
    adaptation = "sigma" if options is None else options.adaptation
    consts = tuple(sorted(_adaptation_constants(options).items(), key=lambda kv: kv[0].name))
    return adaptation, (consts if adaptation != "sigma" else ())


def _limit_key(limits) -> tuple:
    """(u_max, freeze) of ``limits`` for the controller's cache: (None, False) without a clamp."""
    limits = _active(limits)
    if limits is None or limits.u_max is None:
        return None, False
    return tuple(float(v) for v in limits.u_max), bool(limits.freeze_adaptation)


def _limit_chain(chain, env: dict, u_max, freeze: bool):
    """``chain`` with the clamp of :mod:`dsclab.symbolic.saturation`, its limits put in ``env``."""
    if u_max is None:
        return chain
    from ..symbolic.saturation import U_MAX, limited_chain
    env.update({sym: ca.DM(value) for sym, value in zip(U_MAX, u_max)})
    return limited_chain(chain, clamp=True, freeze=freeze)


def controller_function(options=None, *, limits=None) -> ca.Function:
    """The DSC controller (10)-(27) as a CasADi Function (signature in the module docstring).

    Parameters
    ----------
    options
        :class:`~dsclab.design.scenario.ControllerOptions` (its ``adaptation``
        scheme and constants); default the paper's σ-modification.
    limits
        :class:`~dsclab.design.limits.ActuatorLimits`: with ``u_max``, the
        output ``u`` is the applied voltage sat(u of (26)) (``limits_sat`` of
        :mod:`dsclab.symbolic.saturation`), and with ``freeze_adaptation`` the
        â entries of ``xc_dot`` are multiplied by the freeze factor
        (``limits_freeze``: 0 while a voltage limit is active).  None or no
        ``u_max``: the paper's controller (the same Function, from the same cache).

    Examples
    --------
    >>> controller_function().name_out()[:2]
    ['u', 'xc_dot']
    >>> from dsclab.design.limits import ActuatorLimits
    >>> controller_function(limits=ActuatorLimits()) is controller_function()
    True
    """
    if options is not None and options.kind != "dsc":
        raise ValueError(f"controller_function is the DSC controller; got kind {options.kind!r} "
                         "(use backstepping_function)")
    return _controller_function(*_key(options), *_limit_key(limits))


@lru_cache(maxsize=16)
def _controller_function(adaptation: str, consts: tuple, u_max=None,
                         freeze: bool = False) -> ca.Function:
    vectors, env = _sym_inputs(CONTROLLER_INPUTS)
    env.update({sym: ca.DM(value) for sym, value in consts})
    chain = _limit_chain(controller_chain(adaptation), env, u_max, freeze)
    values = translate_chain(lower_angle_differences(chain, [sg.Sb13]), env)
    return _controller_outputs("controller", vectors, values, list(CONTROLLER_INPUTS))


def _controller_outputs(name, vectors, values, names) -> ca.Function:
    outs = [ca.vertcat(*[values[s] for s in U_OUT]), ca.vertcat(*[values[s] for s in XC_DOT])]
    outs += [ca.vertcat(*[values[s] for s in group]) for group in DIAGNOSTICS.values()]
    return ca.Function(name, vectors, outs, names, ["u", "xc_dot", *DIAGNOSTICS])


def backstepping_function(options=None, *, limits=None) -> ca.Function:
    """The backstepping baseline of :mod:`dsclab.symbolic.backstepping` as a CasADi Function.

    ``backstepping(x1, x2, x3, ref, xc, gains, ref_hi[4], phys[22]) -> (u, xc_dot, S1, S13, S2,
    S3, xbar2, xbar3)``: the DSC inputs plus ``ref_hi = (ω̇_r, v̈_r, ω̈_r, v⃛_r)`` and the
    **nominal** physical parameters, which the exact derivatives of x̄2, x̄3 need
    (the disturbance is taken as zero).  ``xc``'s filter entries are ignored
    (x2f := x̄2, x3f := x̄3); ``xc_dot`` returns dx̄2/dt and dx̄3/dt there, so
    integrating it keeps x2f = x̄2 and x3f = x̄3 in a simulation.

    Examples
    --------
    >>> backstepping_function().name_in()[-2:]
    ['ref_hi', 'phys']

    ``limits`` clamps u as in :func:`controller_function`; ``freeze_adaptation``
    is refused (ValueError): the baseline's exact derivatives use â̇, which
    would then depend on the clamp of the u they produce.
    """
    u_max, freeze = _limit_key(limits)
    if freeze:
        raise ValueError("actuator.freeze_adaptation: not available with controller.kind = "
                         "\"backstepping\" (its virtual controls differentiate the adaptation "
                         "laws)")
    return _backstepping_function(*_key(options), u_max)


@lru_cache(maxsize=8)
def _backstepping_function(adaptation: str, consts: tuple, u_max=None) -> ca.Function:
    from ..symbolic.backstepping import BACKSTEPPING_INPUTS, backstepping_chain
    spec = {**CONTROLLER_INPUTS, **BACKSTEPPING_INPUTS}
    vectors, env = _sym_inputs(spec)
    env.update({sym: ca.DM(value) for sym, value in consts})
    chain = lower_angle_differences(_limit_chain(backstepping_chain(adaptation), env, u_max,
                                                 False), [sg.Sb13])
    values = translate_chain(chain, env)
    return _controller_outputs("backstepping", vectors, values, list(spec))


def reference_derivatives(schedule: Schedule) -> ca.Function:
    """``ref_hi(t) -> (ω̇_r, v̈_r, ω̈_r, v⃛_r)`` of ``schedule``, differentiated symbolically.

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> f = reference_derivatives(Scenario.paper().reference)
    >>> f.size1_out(0)
    4
    """
    t = ca.SX.sym("t")
    _, w, vd = schedule.expressions()
    exprs = [sp.diff(w, t_sym), sp.diff(vd, t_sym), sp.diff(w, t_sym, 2), sp.diff(vd, t_sym, 2)]
    out = lambdify_casadi([t_sym], exprs)(t)
    return ca.Function("ref_hi", [t], [ca.vertcat(*out)], ["t"], ["ref_hi"])


def reference_function(schedule: Schedule) -> ca.Function:
    """Reference robot (9) driven by ``schedule``: ``ref(t, xr[3]) -> (zr[3], xr_dot[3])``.

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> f = reference_function(Scenario.paper().reference)
    >>> [round(float(v), 6) + 0.0 for v in f(5.0, [0, 0, 0])[0].full().ravel()]
    [0.5, 0.0, 0.0]
    """
    t = ca.SX.sym("t")
    xr = ca.SX.sym("xr", 3)
    zr = lambdify_casadi([t_sym], list(schedule.expressions()))(t)
    syms = list(XR) + list(ZR)
    xr_dot = lambdify_casadi(syms, list(eq9_reference()))(*[xr[i] for i in range(3)], *zr)
    return ca.Function("reference", [t, xr], [ca.vertcat(*zr), ca.vertcat(*xr_dot)],
                       ["t", "xr"], ["zr", "xr_dot"])


def closed_loop_function(schedule: Schedule, options=None, *, limits=None) -> ca.Function:
    """Plant + controller + reference robot: ``closed_loop(t, X, p, tau_d) -> (Xdot, Y)``.

    ``options`` (:class:`~dsclab.design.scenario.ControllerOptions`) selects
    DSC or backstepping and the adaptation scheme; backstepping gets the
    plant's own parameters ``p[:22]`` as its nominal model and the schedule's
    derivatives as ``ref_hi``.  ``limits``
    (:class:`~dsclab.design.limits.ActuatorLimits`) goes to the controller
    (voltage clamp, frozen adaptation) and to the plant (current limit); ``Y``'s
    ``u`` is then the applied voltage.

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> f = closed_loop_function(Scenario.paper().reference)
    >>> f.size1_out(0), f.size1_out(1)
    (18, 17)
    """
    t = ca.SX.sym("t")
    X = ca.SX.sym("X", N_X)
    p = ca.SX.sym("p", N_P)
    tau_d = ca.SX.sym("tau_d", 2)
    phys, gains = p[: len(PHYSICAL)], p[len(PHYSICAL):]
    L = X_LAYOUT
    x1, x2, x3, xr, xc = X[L["x1"]], X[L["x2"]], X[L["x3"]], X[L["xr"]], X[10:18]
    zr, xr_dot = reference_function(schedule)(t, xr)
    if options is not None and options.kind == "backstepping":
        ctrl = backstepping_function(options, limits=limits)(
            x1, x2, x3, ca.vertcat(xr, zr), xc, gains, reference_derivatives(schedule)(t), phys)
    else:
        ctrl = controller_function(options, limits=limits)(x1, x2, x3, ca.vertcat(xr, zr), xc,
                                                           gains)
    u, xc_dot, diag = ctrl[0], ctrl[1], ctrl[2:]
    x1dot, x2dot, x3dot = plant_function(limits=limits)(x1, x2, x3, u, tau_d, phys)
    Xdot = ca.vertcat(x1dot, x2dot, x3dot, xr_dot, xc_dot)
    Y = ca.vertcat(u, *diag, zr)
    return ca.Function("closed_loop", [t, X, p, tau_d], [Xdot, Y],
                       ["t", "X", "p", "tau_d"], ["Xdot", "Y"])


def initial_state_function(options=None) -> ca.Function:
    """xc(0) as a CasADi Function of the measurement, the reference and the gains.

    ``initial_state(x1[3], x2[2], x3[2], ref[6], ahat0[4], gains[17]) -> xc0[8]`` with
    x2f(0) = x̄2(0) of (16) and x3f(0) = x̄3(0) of (23), the way the simulator and the
    generated C start the filters.  x̄2 does not depend on the filter states; x̄3 depends
    on ẋ2f through Φ1, so it is evaluated with x2f(0) = x̄2(0), i.e. ẋ2f(0) = 0.  Built
    from :func:`controller_function` (called twice, symbolically), so it is
    differentiable: a client's own rollout gets d/d(gains) through xc(0) right.

    Parameters
    ----------
    options
        :class:`~dsclab.design.scenario.ControllerOptions`; default the paper's
        σ-modification (xc(0) does not depend on the adaptation law).

    Examples
    --------
    >>> f = initial_state_function()
    >>> f.name_in(), f.name_out()
    (['x1', 'x2', 'x3', 'ref', 'ahat0', 'gains'], ['xc0'])
    """
    return _initial_state_function(*_key(options))


@lru_cache(maxsize=8)
def _initial_state_function(adaptation: str, consts: tuple) -> ca.Function:
    f = _controller_function(adaptation, consts)
    names = f.name_out()
    x1, x2, x3 = ca.SX.sym("x1", 3), ca.SX.sym("x2", 2), ca.SX.sym("x3", 2)
    ref, ahat0, gains = ca.SX.sym("ref", 6), ca.SX.sym("ahat0", 4), ca.SX.sym("gains", len(GAINS))
    xbar2 = f(x1, x2, x3, ref, ca.vertcat(ca.SX.zeros(4), ahat0), gains)[names.index("xbar2")]
    xbar3 = f(x1, x2, x3, ref, ca.vertcat(xbar2, ca.SX.zeros(2), ahat0), gains)[
        names.index("xbar3")]
    return ca.Function("initial_state", [x1, x2, x3, ref, ahat0, gains],
                       [ca.vertcat(xbar2, xbar3, ahat0)],
                       ["x1", "x2", "x3", "ref", "ahat0", "gains"], ["xc0"])


def controller_initial_state(x1, x2, x3, ref, ahat0, gains) -> np.ndarray:
    """xc(0) with x2f(0) = x̄2(0) of (16) and x3f(0) = x̄3(0) of (23), as numbers.

    Evaluates :func:`initial_state_function`.

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> s = Scenario.paper()
    >>> xc0 = controller_initial_state(s.initial.robot, s.initial.wheel_velocity,
    ...     s.initial.current, [2, 2, 0, 0, 0, 0], s.initial.ahat, s.gains.vector())
    >>> xc0.shape
    (8,)
    """
    return np.asarray(initial_state_function()(x1, x2, x3, ref, ahat0, gains),
                      dtype=float).ravel()
