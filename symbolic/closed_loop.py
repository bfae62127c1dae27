"""The closed loop as the simulator assembles it, as substitution maps for the checks.

The numeric back ends translate :func:`~dsclab.symbolic.controller.controller_chain`
and :func:`~dsclab.symbolic.plant.plant_rhs` (with the reference robot (9));
the derivation checks must differentiate *those* objects, not a retyped copy.
This module gives them in the forms a derivation needs:

- :func:`chain_map` — the chain as ``symbol → definition`` (one adaptation kind);
- :func:`assemble` — substitute the chain into an expression (keeping chosen signals);
- :func:`closed_loop_rates` — ``state → time derivative`` for the plant (6)–(8), the
  reference robot (9), the controller state (16), (23), (15), (22), (27) and the
  reference signals, exactly as the closed-loop Function integrates them;
- :func:`surface_inverse` — x_r, y_r, θ_r, S̄13 in terms of the error surfaces,
  solved from the chain's rows (10), (12);
- :func:`state_in_errors` — x2, x3, x2f, x3f in terms of S2, S3 and the boundary-layer
  errors y2, y3, solved from the chain's rows (17), (24) and (28), (29).

Examples
--------
>>> from dsclab.symbolic import signals as sg
>>> from dsclab.symbolic.symbols import x21, x2f1
>>> chain_map()[sg.S21]
x21 - x2f1
>>> state_in_errors()[x21]
S21 + xbar21 + y21
"""

from __future__ import annotations

from functools import lru_cache
from typing import Iterable, Mapping

import sympy as sp

from . import signals as sg
from .controller import controller_chain
from .filters import eq28_y2, eq29_y3
from .plant import plant_rhs
from .reference import eq9_reference
from .symbols import (X1, X2, X3, XC, XR, omega_r, omegadot_r, u1, u2, v_r, vddot_r, vdot_r,
                      x2f1, x2f2, x3f1, x3f2)

__all__ = [
    "chain_map", "assemble", "total_derivative", "closed_loop_rates", "controller_rates",
    "surface_inverse", "state_in_errors", "REFERENCE_RATES",
]

#: The reference signals' own rates: v_r → v̇_r, ω_r → ω̇_r, v̇_r → v̈_r.
REFERENCE_RATES = {v_r: vdot_r, omega_r: omegadot_r, vdot_r: vddot_r}


def chain_map(adaptation: str = "sigma") -> dict[sp.Symbol, sp.Expr]:
    """The controller chain as an ordered ``symbol → definition`` dict.

    Examples
    --------
    >>> from dsclab.symbolic import signals as sg
    >>> list(chain_map())[:3]
    [S11, S12, Sbar13]
    """
    return {d.symbol: d.expr for d in controller_chain(adaptation)}


def assemble(expr, *, adaptation: str = "sigma", keep: Iterable[sp.Symbol] = ()):
    """Substitute the chain's definitions into ``expr``, last definition first.

    Signals in ``keep`` are left as symbols (their definitions are not
    substituted), so a derivation can stop at, say, S2 or x̄2.

    Examples
    --------
    >>> from dsclab.symbolic import signals as sg
    >>> assemble(sg.xbar21, keep=(sg.h1, sg.h2))
    h1 + h2
    >>> assemble(sg.S21)
    x21 - x2f1
    """
    keep = set(keep)
    for sym, definition in reversed(list(chain_map(adaptation).items())):
        if sym not in keep:
            expr = expr.subs(sym, definition)
    return expr


def total_derivative(expr, rates: Mapping[sp.Symbol, sp.Expr]):
    """d/dt of ``expr`` by the chain rule, ``rates`` mapping each symbol to its derivative.

    Examples
    --------
    >>> x, y = sp.symbols('x y')
    >>> total_derivative(x * y, {x: 1, y: 2})
    2*x + y
    """
    if isinstance(expr, sp.MatrixBase):
        return expr.applyfunc(lambda e: total_derivative(e, rates))
    return sp.Add(*[sp.diff(expr, s) * r for s, r in rates.items() if expr.has(s)])


def controller_rates(adaptation: str = "sigma") -> dict[sp.Symbol, sp.Expr]:
    """Controller state → its rate as the chain defines it (in chain signals).

    Examples
    --------
    >>> from dsclab.symbolic.symbols import x2f1
    >>> controller_rates()[x2f1]
    (-x2f1 + xbar21)/tau2
    """
    cm = chain_map(adaptation)
    rate_symbols = (sg.x2fdot1, sg.x2fdot2, sg.x3fdot1, sg.x3fdot2,
                    sg.ahat1dot, sg.ahat2dot, sg.ahat3dot, sg.ahat4dot)
    return {x: cm[s] for x, s in zip(XC, rate_symbols)}


def closed_loop_rates(adaptation: str = "sigma", *, control: bool = True,
                      **inertia) -> dict[sp.Symbol, sp.Expr]:
    """Every state of the closed loop → its time derivative, as the simulator integrates it.

    Parameters
    ----------
    adaptation
        The adaptation kind of the chain.
    control
        Substitute the chain's u of (26) into the plant (default); ``False`` keeps
        u1, u2 as symbols (for (25), which is stated in u).
    **inertia
        ``m11=..., m12=...`` passed to :func:`~dsclab.symbolic.plant.plant_rhs`
        (e.g. the symbols of :mod:`~dsclab.symbolic.symbols` to keep M's entries open).

    Returns
    -------
    dict
        x1, x2, x3 by (6)–(8); x_r, y_r, θ_r by (9); x2f, x3f, â by the chain;
        v_r, ω_r, v̇_r by :data:`REFERENCE_RATES`.  Right-hand sides are in
        states, the reference signals and chain signals (not expanded).

    Examples
    --------
    >>> from dsclab.symbolic.symbols import x31
    >>> closed_loop_rates()[x31].has(u1), closed_loop_rates(control=False)[x31].has(u1)
    (False, True)
    """
    plant = plant_rhs(**inertia)
    rates = dict(zip(X1 + X2 + X3, plant))
    if control:
        cm = chain_map(adaptation)
        rates = {k: v.subs({u1: cm[u1], u2: cm[u2]}) for k, v in rates.items()}
    rates.update(zip(XR, eq9_reference()))
    rates.update(controller_rates(adaptation))
    rates.update(REFERENCE_RATES)
    return rates


@lru_cache(maxsize=4)
def surface_inverse(adaptation: str = "sigma") -> dict[sp.Symbol, sp.Expr]:
    """x_r, y_r, θ_r and S̄13 in terms of S11, S12, S̄13 / S13, solved from the chain.

    The chain's rows (10) are linear in the reference pose; (12) is solved for S̄13.

    Examples
    --------
    >>> from dsclab.symbolic.symbols import theta_r
    >>> from dsclab.symbolic import signals as sg
    >>> surface_inverse()[theta_r]
    Sbar13 + x13
    >>> surface_inverse()[sg.Sb13]
    S13 - atan(S12*k1*v_r)
    """
    cm = chain_map(adaptation)
    eqs = [sp.Eq(s, cm[s]) for s in (sg.S11, sg.S12, sg.Sb13)]
    sol = sp.solve(eqs, list(XR), dict=True)
    if len(sol) != 1:
        raise ValueError(f"the chain's error surface (10) is not invertible in x_r, y_r, "
                         f"theta_r: {len(sol)} solutions")
    out = {k: sp.trigsimp(sp.simplify(v)) for k, v in sol[0].items()}
    sb = sp.solve(sp.Eq(sg.S13, cm[sg.S13]), sg.Sb13)
    if len(sb) != 1:
        raise ValueError(f"the chain's (12) is not solvable for Sbar13: {len(sb)} solutions")
    out[sg.Sb13] = sb[0]
    return out


@lru_cache(maxsize=4)
def state_in_errors(adaptation: str = "sigma") -> dict[sp.Symbol, sp.Expr]:
    """x2, x3 and the filter states in terms of S2, S3, y2, y3 and x̄2, x̄3.

    Solved from the chain's rows (17) S2 := ..., (24) S3 := ... for x2, x3, and
    from (28) y2 = x2f − x̄2, (29) y3 = x3f − x̄3 for x2f, x3f; the filter
    states are substituted into x2, x3, so ``x2 = S2 + y2 + x̄2`` comes out of
    the chain rather than being typed.

    Examples
    --------
    >>> from dsclab.symbolic.symbols import x32, x3f2
    >>> state_in_errors()[x32], state_in_errors()[x3f2]
    (S32 + xbar32 + y32, xbar32 + y32)
    """
    cm = chain_map(adaptation)
    y = sp.Matrix([sg.y21, sg.y22, sg.y31, sg.y32])
    filt = sp.solve(list(y - sp.Matrix.vstack(eq28_y2(), eq29_y3())),
                    [x2f1, x2f2, x3f1, x3f2], dict=True)
    states = sp.solve([sp.Eq(s, cm[s]) for s in (sg.S21, sg.S22, sg.S31, sg.S32)],
                      list(X2 + X3), dict=True)
    if len(filt) != 1 or len(states) != 1:
        raise ValueError("the chain's (17), (24) or (28), (29) are not solvable for x2, x3, "
                         "x2f, x3f")
    out = {k: sp.expand(v.subs(filt[0])) for k, v in states[0].items()}
    out.update(filt[0])
    return out
