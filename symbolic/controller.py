"""The DSC controller of Section III-A as one ordered chain of definitions.

Each :class:`Definition` assigns an intermediate signal (a symbol of
:mod:`dsclab.symbolic.signals`) from the expression of its equation.  Read
top to bottom, the chain *is* the controller: (10) → (12) → (13) → (14) →
(16) → (17) → (21) → (23) → (24) → (26), plus the adaptation laws (15), (22),
(27).  Numeric back ends translate the chain in order, so no law is typed
twice and every intermediate signal keeps its paper name.

Examples
--------
>>> from dsclab.symbolic.controller import controller_chain
>>> [d.eq for d in controller_chain()][:4]
['eq10', 'eq10', 'eq10', 'eq12']
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import sympy as sp

from . import signals as sg
from .adaptation import adaptation_laws
from .control_law import eq26_u
from .error_surfaces import (eq10_error_surface, eq12_S13, eq13_alpha1,
                             eq17_S2, eq24_S3)
from .filters import eq16_x2f_dot, eq23_x3f_dot
from .symbols import GAINS, REF, X1, X2, X3, XC, u1, u2
from .virtual_control import (eq14_alpha2, eq14_h1, eq14_h2, eq14_xbar2,
                              eq21_xbar3)

__all__ = [
    "Definition", "controller_chain", "CONTROLLER_INPUTS", "U_OUT", "XC_DOT",
    "DIAGNOSTICS", "expand_chain",
]


@dataclass(frozen=True)
class Definition:
    """One assignment ``symbol := expr`` of the controller, tagged with its equation.

    Examples
    --------
    >>> import sympy as sp
    >>> Definition(sp.Symbol('a'), sp.Integer(1), 'eq0').eq
    'eq0'
    """

    symbol: sp.Symbol
    expr: sp.Expr
    eq: str


#: Inputs of the controller, in order: measurement, reference, controller state, gains.
CONTROLLER_INPUTS = {"x1": X1, "x2": X2, "x3": X3, "ref": REF, "xc": XC, "gains": GAINS}
#: The control output u of (26).
U_OUT = (u1, u2)
#: The controller-state derivative, ordered as ``XC``.
XC_DOT = (sg.x2fdot1, sg.x2fdot2, sg.x3fdot1, sg.x3fdot2,
          sg.ahat1dot, sg.ahat2dot, sg.ahat3dot, sg.ahat4dot)
#: Diagnostic signals, by name and order.
DIAGNOSTICS = {
    "S1": (sg.S11, sg.S12, sg.Sb13),
    "S13": (sg.S13,),
    "S2": (sg.S21, sg.S22),
    "S3": (sg.S31, sg.S32),
    "xbar2": (sg.xbar21, sg.xbar22),
    "xbar3": (sg.xbar31, sg.xbar32),
}


@lru_cache(maxsize=4)
def controller_chain(adaptation: str = "sigma") -> tuple[Definition, ...]:
    """The controller as an ordered tuple of definitions.

    Every expression only uses controller inputs (:data:`CONTROLLER_INPUTS`)
    and symbols defined earlier in the chain.  ``adaptation`` selects the
    robustifying term of (15), (22), (27) (:func:`~dsclab.symbolic.adaptation.adaptation_laws`;
    the e-modification and projection laws also use the constants of
    :data:`~dsclab.symbolic.symbols.ADAPTATION`).

    Examples
    --------
    >>> chain = controller_chain()
    >>> chain[-1].symbol
    ahat4dot
    """
    S1 = eq10_error_surface()
    xbar2 = eq14_xbar2()
    x2fdot = eq16_x2f_dot()
    S2 = eq17_S2()
    xbar3 = eq21_xbar3()
    x3fdot = eq23_x3f_dot()
    S3 = eq24_S3()
    u = eq26_u()
    laws = adaptation_laws(adaptation)
    rows = [
        (sg.S11, S1[0], "eq10"), (sg.S12, S1[1], "eq10"), (sg.Sb13, S1[2], "eq10"),
        (sg.S13, eq12_S13(), "eq12"),
        (sg.alpha1, eq13_alpha1(), "eq13"),
        (sg.alpha2, eq14_alpha2(), "eq14"),
        (sg.h1, eq14_h1(), "eq14"), (sg.h2, eq14_h2(), "eq14"),
        (sg.xbar21, xbar2[0], "eq14"), (sg.xbar22, xbar2[1], "eq14"),
        (sg.x2fdot1, x2fdot[0], "eq16"), (sg.x2fdot2, x2fdot[1], "eq16"),
        (sg.S21, S2[0], "eq17"), (sg.S22, S2[1], "eq17"),
        (sg.xbar31, xbar3[0], "eq21"), (sg.xbar32, xbar3[1], "eq21"),
        (sg.x3fdot1, x3fdot[0], "eq23"), (sg.x3fdot2, x3fdot[1], "eq23"),
        (sg.S31, S3[0], "eq24"), (sg.S32, S3[1], "eq24"),
        (u1, u[0], "eq26"), (u2, u[1], "eq26"),
        (sg.ahat1dot, laws[0], "eq15"), (sg.ahat2dot, laws[1], "eq15"),
        (sg.ahat3dot, laws[2], "eq22"),
        (sg.ahat4dot, laws[3], "eq27"),
    ]
    return tuple(Definition(s, e, q) for s, e, q in rows)


def expand_chain(expr: sp.Expr, *, upto: sp.Symbol | None = None) -> sp.Expr:
    """Substitute the chain into ``expr`` so it depends on controller inputs only.

    Parameters
    ----------
    expr
        Any expression in intermediate signals and inputs.
    upto
        Stop after substituting this symbol's definition (default: whole chain).

    Examples
    --------
    >>> from dsclab.symbolic import signals as sg
    >>> from dsclab.symbolic.symbols import x13, theta_r
    >>> expand_chain(sg.Sb13)
    theta_r - x13
    """
    defs = controller_chain()
    if upto is not None:
        names = [d.symbol for d in defs]
        defs = defs[: names.index(upto) + 1]
    for definition in reversed(defs):
        expr = expr.subs(definition.symbol, definition.expr)
    return expr
