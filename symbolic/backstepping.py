"""The backstepping baseline: the DSC chain with the filters (16), (23) replaced by exact derivatives.

Backstepping uses the same error surfaces, virtual controls and adaptation
laws as the DSC controller of :mod:`dsclab.symbolic.controller`, but where
DSC passes x̄2 and x̄3 through the first-order filters (16) and (23), it
takes them directly (x2f := x̄2, x3f := x̄3) and needs their time derivatives
ẋ2f := dx̄2/dt and ẋ3f := dx̄3/dt exactly.  This is what Remark 3 calls the
"explosion of complexity": dx̄3/dt contains the second derivative of x̄2.

The derivatives are generated, not typed: :func:`differentiate` applies
forward-mode differentiation to the chain of definitions.  Every defined
signal s := e(a, b, ...) gets a new definition
D_s := ∂e/∂a · D_a + ∂e/∂b · D_b + ..., and every input gets its rate:

* the posture x1 and the wheel speeds x2 move along the **nominal model**
  (6), (7) without disturbance, τ_d = 0, with the physical parameters taken
  as known (a controller input ``phys``; the controller cannot know the true
  ones nor the disturbance, so backstepping here is given the nominal model
  that the DSC design never needs);
* the reference pose moves by (9); v_r, ω_r, v̇_r have the rates v̇_r, ω̇_r,
  v̈_r and these in turn ω̈_r, v⃛_r (:data:`~dsclab.symbolic.symbols.REF_HI`);
* the estimates â_j move by their adaptation laws (15), (22);
* gains and parameters are constant.

The chain stays a chain (nothing is expanded), so it can be translated to
CasADi like the DSC chain and counted like it (Remark 3,
:mod:`dsclab.verify.studies.complexity`).

Examples
--------
>>> chain = backstepping_chain()
>>> [d.symbol.name for d in chain if d.symbol.name.startswith('x2fdot')]
['x2fdot1', 'x2fdot2']
>>> from dsclab.symbolic.symbols import tau2
>>> any(d.symbol.name == 'x2fdot1' and d.expr.has(tau2) for d in chain)
False
"""

from __future__ import annotations

from functools import lru_cache
from typing import Iterable, Mapping

import sympy as sp

from . import signals as sg
from .controller import Definition, controller_chain
from .plant import plant_rhs
from .reference import eq9_reference
from .symbols import (ADAPTATION, GAINS, PHYSICAL, REF_HI, TAU_D, X1, X2, XR, ahat1,
                      ahat2, ahat3, omega_r, omegadot_r, omegaddot_r, u1, u2, v_r,
                      vdot_r, vddot_r, vdddot_r, x2f1, x2f2, x3f1, x3f2)

__all__ = ["differentiate", "backstepping_chain", "BACKSTEPPING_INPUTS", "input_rates"]

#: Inputs of the backstepping controller: those of DSC, the higher reference
#: derivatives and the nominal physical parameters.
BACKSTEPPING_INPUTS = {"ref_hi": REF_HI, "phys": PHYSICAL}


class _Sinc(sp.Function):
    """sinc whose derivatives stay symbolic (:class:`_SincD`), so they can be evaluated safely."""

    nargs = 1

    def fdiff(self, argindex=1):
        return _SincD(self.args[0], 1)


class _SincD(sp.Function):
    """The n-th derivative of sinc at x (arguments x, n)."""

    nargs = 2

    def fdiff(self, argindex=1):
        if argindex != 1:
            raise sp.ArgumentIndexError(self, argindex)
        return _SincD(self.args[0], self.args[1] + 1)


#: Below this |x| the derivatives of sinc use their Taylor series (the closed forms are 0/0 at 0).
SINC_SERIES_BELOW = 1e-2


def _lower_sinc(expr: sp.Expr) -> sp.Expr:
    """Replace :class:`_Sinc` by sinc and :class:`_SincD` by a form that is finite at 0.

    Examples
    --------
    >>> x = sp.Symbol('x', real=True)
    >>> e = _lower_sinc(sp.diff(_Sinc(x), x))
    >>> float(e.subs(x, 0)), round(float(e.subs(x, 0.5)), 12) == round(float(sp.diff(sp.sinc(x), x).subs(x, 0.5)), 12)
    (0.0, True)
    """
    z = sp.Dummy("z", real=True)

    def d(x, n):
        n = int(n)
        exact = sp.diff(sp.sin(z) / z, z, n)
        series = sp.series(sp.sin(z) / z, z, 0, 12).removeO().diff(z, n)
        return sp.Piecewise((series.subs(z, x), sp.Abs(x) < SINC_SERIES_BELOW),
                            (exact.subs(z, x), True))
    return expr.replace(_SincD, d).replace(_Sinc, sp.sinc)


def input_rates() -> dict:
    """Rates of the controller's inputs along the nominal closed loop (see module docstring).

    Examples
    --------
    >>> from dsclab.symbolic.symbols import v_r, vdot_r
    >>> input_rates()[v_r] == vdot_r
    True
    """
    f = plant_rhs().subs({tau: 0 for tau in TAU_D})
    rates = {s: f[i] for i, s in enumerate(X1)}
    rates.update({s: f[3 + i] for i, s in enumerate(X2)})
    xr_dot = eq9_reference()
    rates.update({s: xr_dot[i] for i, s in enumerate(XR)})
    rates.update({v_r: vdot_r, omega_r: omegadot_r, vdot_r: vddot_r,
                  omegadot_r: omegaddot_r, vddot_r: vdddot_r})
    rates.update({ahat1: sg.ahat1dot, ahat2: sg.ahat2dot, ahat3: sg.ahat3dot})
    return rates


def differentiate(targets: Iterable[sp.Symbol], defined: Mapping[sp.Symbol, sp.Expr],
                  rates: Mapping[sp.Symbol, sp.Expr], *, constants=frozenset(),
                  known: dict | None = None) -> tuple[list[Definition], dict]:
    """Forward-mode time derivatives of ``targets`` through a chain of definitions.

    Parameters
    ----------
    targets
        Symbols to differentiate.
    defined
        symbol → expression of every defined signal (the chain so far).
    rates
        d/dt of each input symbol (an expression; it may use defined symbols).
    constants
        Symbols with zero rate.
    known
        symbol → symbol of its derivative, already defined (extended in place).

    Returns
    -------
    (list of Definition, dict)
        New definitions ``D_s := ...`` in dependency order, and ``known``.

    Raises
    ------
    ValueError
        When a symbol has neither a definition, a rate nor is constant.

    Examples
    --------
    >>> x, y, a = sp.symbols('x y a')
    >>> defs, d = differentiate([y], {y: a * x**2}, {x: sp.Integer(1)}, constants={a})
    >>> defs[-1].expr
    2*D_x*a*x
    """
    known = {} if known is None else known
    rate_defs: dict = {}
    out: list[Definition] = []
    # sinc's derivative is 0/0 at 0 in closed form: differentiate a symbolic stand-in
    table = {k: v.replace(sp.sinc, _Sinc) for k, v in defined.items()}

    def D(s):
        if s in known:
            return known[s]
        if s in constants:
            return sp.S.Zero
        if s in table:
            expr = table[s]
        elif s in rates:
            expr = rate_defs.setdefault(s, rates[s])
        else:
            raise ValueError(f"{s} has no definition, no rate and is not constant")
        ds = sp.Symbol(f"D_{s.name}", real=True)
        if s in table:      # a defined signal: chain rule through its definition
            total = sp.S.Zero
            for a in sorted(expr.free_symbols, key=lambda z: z.name):
                da = D(a)
                if da != 0:
                    total += sp.diff(expr, a) * da
        else:               # an input: its rate is the definition
            total = expr
        known[s] = ds
        out.append(Definition(ds, _lower_sinc(total), f"d/dt {s.name}"))
        table[ds] = total
        return ds

    for s in targets:
        D(s)
    return out, known


@lru_cache(maxsize=4)
def backstepping_chain(adaptation: str = "sigma", *, level: int = 3) -> tuple[Definition, ...]:
    """The backstepping controller as an ordered chain (``level`` 3 = the full controller).

    ``level`` truncates the design for the complexity study of Remark 3: 1 ends
    at x̄2 (kinematics), 2 at x̄3 with ẋ2f exact (+ robot dynamics), 3 at u with
    ẋ3f exact (+ actuator dynamics).  The chain defines the DSC signals with
    the same names, so outputs and diagnostics read alike; x2f, x3f are defined
    (= x̄2, x̄3) instead of being states, and ẋ2f, ẋ3f are their exact derivatives.

    Examples
    --------
    >>> len(backstepping_chain(level=1)) < len(backstepping_chain(level=2))
    True
    """
    dsc = {d.symbol: d for d in controller_chain(adaptation)}
    const = frozenset(GAINS) | frozenset(PHYSICAL) | frozenset(ADAPTATION)
    rates = input_rates()

    def take(*syms):
        return [dsc[s] for s in syms]

    chain = take(sg.S11, sg.S12, sg.Sb13, sg.S13, sg.alpha1, sg.alpha2, sg.h1, sg.h2,
                 sg.xbar21, sg.xbar22)
    if level == 1:
        return tuple(chain)
    chain += take(sg.ahat1dot, sg.ahat2dot)
    chain += [Definition(x2f1, sg.xbar21, "backstepping"),
              Definition(x2f2, sg.xbar22, "backstepping")]
    known: dict = {}
    defs, known = differentiate([sg.xbar21, sg.xbar22], {d.symbol: d.expr for d in chain},
                                rates, constants=const, known=known)
    chain += defs
    chain += [Definition(sg.x2fdot1, known[sg.xbar21], "backstepping"),
              Definition(sg.x2fdot2, known[sg.xbar22], "backstepping")]
    chain += take(sg.S21, sg.S22, sg.xbar31, sg.xbar32)
    if level == 2:
        return tuple(chain)
    chain += take(sg.ahat3dot)
    chain += [Definition(x3f1, sg.xbar31, "backstepping"),
              Definition(x3f2, sg.xbar32, "backstepping")]
    defs, known = differentiate([sg.xbar31, sg.xbar32], {d.symbol: d.expr for d in chain},
                                rates, constants=const, known=known)
    chain += defs
    chain += [Definition(sg.x3fdot1, known[sg.xbar31], "backstepping"),
              Definition(sg.x3fdot2, known[sg.xbar32], "backstepping")]
    chain += take(sg.S31, sg.S32, u1, u2, sg.ahat4dot)
    return tuple(chain)
