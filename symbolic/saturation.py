"""Actuator limits as equation-tagged definitions: voltage clamp, drive current limit, freeze factor.

The paper's Theorem 1 assumes the voltage u of (26) is applied whatever its
size.  A real drive clamps it, may limit its current, and an adaptive law
that keeps integrating while the voltage is clamped winds up.  The three
laws below are written once, here, and every numeric back end (the
simulator's closed loop, the sampled-data step, the generated C) translates
them from these definitions:

``limits_sat``
    sat(u_i) = min(max(u_i, −u_max,i), u_max,i): the applied voltage is the
    commanded one of (26), clamped per wheel.
``limits_freeze``
    φ = 0 while any voltage limit is active (|u_c,i| > u_max,i, i.e. the
    commanded u differs from the applied one), else 1; with
    ``freeze_adaptation`` the adaptation laws (15), (22), (27) are multiplied
    by φ, so â is held while the actuator saturates (a standard anti-windup
    for adaptive laws).
``limits_current``
    the drive's current limit, a property of the plant (8), not of the
    controller: while |i_a,i| ≥ i_max,i and the voltage would drive the
    current further out, di_a,i/dt is held at 0 (the drive applies the voltage
    that holds the current).

:func:`limited_chain` turns a controller chain (:func:`~dsclab.symbolic.controller.controller_chain`
or the backstepping one) into the limited controller: (26) now defines the
commanded voltage u_c, and u := sat(u_c) follows it.

Examples
--------
>>> import sympy as sp
>>> from dsclab.symbolic.saturation import limits_sat, U_MAX
>>> limits_sat(sp.Integer(30), U_MAX[0]).subs(U_MAX[0], 12)
12
>>> limits_sat(sp.Integer(-5), U_MAX[0]).subs(U_MAX[0], 12)
-5
"""

from __future__ import annotations

import sympy as sp

from . import signals as sg
from .controller import Definition
from .symbols import U, u1, u2

__all__ = ["U_MAX", "I_MAX", "U_CMD", "FREEZE", "AHAT_DOT", "limits_sat", "limits_freeze",
           "limits_current", "limited_chain"]

#: Voltage limits u_max,1, u_max,2 (V).
U_MAX = sp.symbols("u_max1 u_max2", positive=True)
#: Current limits i_max,1, i_max,2 (A).
I_MAX = sp.symbols("i_max1 i_max2", positive=True)
#: Commanded voltages u_c of (26), before the clamp.
U_CMD = sp.symbols("u_c1 u_c2", real=True)
#: Freeze factor φ of the adaptation laws (1: adapting, 0: frozen).
FREEZE = sp.Symbol("phi_freeze", real=True)
#: The adaptation rates of (15), (22), (27) in the order of ``xc``.
AHAT_DOT = (sg.ahat1dot, sg.ahat2dot, sg.ahat3dot, sg.ahat4dot)
#: Raw adaptation rates before the freeze factor (one per entry of :data:`AHAT_DOT`).
_AHAT_LAW = tuple(sp.Symbol(f"{s.name}_law", real=True) for s in AHAT_DOT)


def limits_sat(u: sp.Expr, u_max: sp.Expr) -> sp.Expr:
    """sat(u) = min(max(u, −u_max), u_max): the voltage a drive with limit ``u_max`` applies.

    Examples
    --------
    >>> import sympy as sp
    >>> u, m = sp.symbols('u m', positive=True)
    >>> limits_sat(u, m)
    Min(m, u)
    """
    return sp.Min(sp.Max(u, -u_max), u_max)


def limits_freeze(u_cmd=U_CMD, u_max=U_MAX) -> sp.Expr:
    """φ: 0 while any commanded voltage is beyond its limit (the clamp is active), else 1.

    Examples
    --------
    >>> f = limits_freeze()
    >>> f.subs({U_CMD[0]: 13, U_CMD[1]: 0, U_MAX[0]: 12, U_MAX[1]: 12})
    0
    >>> f.subs({U_CMD[0]: 11, U_CMD[1]: -12, U_MAX[0]: 12, U_MAX[1]: 12})
    1
    """
    active = sp.Or(*(sp.Abs(c) > m for c, m in zip(u_cmd, u_max)))
    return sp.Piecewise((sp.Integer(0), active), (sp.Integer(1), True))


def limits_current(iadot: sp.Expr, ia: sp.Expr, i_max: sp.Expr) -> sp.Expr:
    """di_a/dt of a drive with current limit ``i_max``: 0 at the limit when pushed further out.

    Examples
    --------
    >>> import sympy as sp
    >>> d, i = sp.symbols('d i', real=True)
    >>> [limits_current(d, i, 2).subs({d: dv, i: iv}) for dv, iv in
    ...  [(5, 2), (-5, 2), (5, 1), (-5, -2), (5, -2)]]
    [0, -5, 5, 0, 5]
    """
    held = sp.Or(sp.And(ia >= i_max, iadot > 0), sp.And(ia <= -i_max, iadot < 0))
    return sp.Piecewise((sp.Integer(0), held), (iadot, True))


def limited_chain(chain, *, clamp: bool, freeze: bool = False) -> tuple[Definition, ...]:
    """``chain`` with the voltage clamp (and, with ``freeze``, the frozen adaptation laws).

    The definitions of u1, u2 (eq26) now define the commanded u_c1, u_c2,
    followed by u_i := sat(u_c,i) (``limits_sat``) and, with ``freeze``,
    φ := :func:`limits_freeze` (``limits_freeze``).  Each adaptation law
    ``ahat_idot := law`` (eq15, eq22, eq27) becomes ``ahat_idot_law := law``
    followed by ``ahat_idot := φ·ahat_idot_law`` (``limits_freeze``).  The
    limits are the symbols :data:`U_MAX`.  With ``clamp`` false, ``chain``
    is returned unchanged.

    Examples
    --------
    >>> from dsclab.symbolic.controller import controller_chain
    >>> c = limited_chain(controller_chain(), clamp=True, freeze=True)
    >>> [d.eq for d in c if d.symbol in (u1, u2, FREEZE)]
    ['limits_sat', 'limits_sat', 'limits_freeze']
    >>> limited_chain(controller_chain(), clamp=False) == controller_chain()
    True
    """
    chain = tuple(chain)
    if not clamp:
        if freeze:
            raise ValueError("freeze: the adaptation freezes while the voltage clamp is active; "
                             "it needs clamp=True")
        return chain
    out: list[Definition] = []
    rates = dict(zip(AHAT_DOT, _AHAT_LAW))
    for d in chain:
        if d.symbol in U:
            i = U.index(d.symbol)
            out.append(Definition(U_CMD[i], d.expr, d.eq))
            out.append(Definition(d.symbol, limits_sat(U_CMD[i], U_MAX[i]), "limits_sat"))
            if freeze and d.symbol == u2:
                out.append(Definition(FREEZE, limits_freeze(), "limits_freeze"))
        elif freeze and d.symbol in rates:
            out.append(Definition(rates[d.symbol], d.expr, d.eq))
            out.append(Definition(d.symbol, FREEZE * rates[d.symbol], "limits_freeze"))
        else:
            out.append(d)
    defined = [d.symbol for d in out]
    if u1 not in defined or u2 not in defined or (freeze and not set(AHAT_DOT) <= set(defined)):
        raise ValueError("chain: expected definitions of u1, u2 (eq26) and of the adaptation "
                         "rates")
    if freeze and defined.index(FREEZE) > min(defined.index(s) for s in AHAT_DOT):
        raise ValueError("chain: the adaptation laws must follow (26)")
    return tuple(out)
