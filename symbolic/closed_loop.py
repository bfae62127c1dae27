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
  errors y2, y3, solved from the chain's rows (17), (24) and (28), (29);
- :func:`eq11_derived`, :func:`eq13_derived` — the chain's (10) and (12) differentiated
  along the plant and (9): what (11) and (13) must equal.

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

from collections.abc import Iterable, Mapping
from functools import lru_cache

import sympy as sp

from . import signals as sg
from .controller import controller_chain
from .filters import eq28_y2, eq29_y3
from .plant import plant_rhs
from .reference import eq9_reference
from .symbols import (
    X1,
    X2,
    X3,
    XC,
    XR,
    U,
    omega_r,
    omegadot_r,
    theta_r,
    v_r,
    vddot_r,
    vdot_r,
    x2f1,
    x2f2,
    x3f1,
    x3f2,
    x11,
    x12,
    x13,
    x_r,
    y_r,
)

__all__ = [
    "REFERENCE_RATES",
    "Chain",
    "assemble",
    "chain_map",
    "closed_loop_rates",
    "controller_rates",
    "eq11_derived",
    "eq13_derived",
    "resolve_chain",
    "state_in_errors",
    "surface_inverse",
    "total_derivative",
]

#: A controller chain ``symbol → definition`` (what :func:`chain_map` returns).  Every
#: function below takes ``chain=`` to derive from another chain (a test's mutated copy)
#: instead of the simulator's; results are cached per chain.
Chain = Mapping[sp.Symbol, sp.Expr]

#: The reference signals' own rates: v_r → v̇_r, ω_r → ω̇_r, v̇_r → v̈_r.
REFERENCE_RATES = {v_r: vdot_r, omega_r: omegadot_r, vdot_r: vddot_r}


def chain_map(adaptation: str = "sigma") -> dict[sp.Symbol, sp.Expr]:
    """The controller chain as an ordered ``symbol → definition`` dict.

    Examples
    --------
    >>> list(chain_map())[:3]
    [S11, S12, Sbar13]
    """
    return {d.symbol: d.expr for d in controller_chain(adaptation)}


def _key(chain: Chain | None, adaptation: str):
    return ("kind", adaptation) if chain is None else ("chain", tuple(chain.items()))


@lru_cache(maxsize=16)
def _chain_of(key) -> dict:
    return chain_map(key[1]) if key[0] == "kind" else dict(key[1])


def resolve_chain(chain: Chain | None = None, adaptation: str = "sigma") -> dict:
    """``chain`` as a dict, or the simulator's chain for ``adaptation`` when None.

    Examples
    --------
    >>> from dsclab.symbolic import signals as sg
    >>> resolve_chain()[sg.Sb13]
    theta_r - x13
    """
    return dict(_chain_of(_key(chain, adaptation)))


@lru_cache(maxsize=32)
def _expansion(key, keep: frozenset) -> dict:
    """Each chain signal not in ``keep`` → its definition with every earlier one expanded."""
    out: dict = {}
    for sym, definition in _chain_of(key).items():
        if sym not in keep:
            out[sym] = sp.sympify(definition).xreplace(out)
    return out


def assemble(expr, *, adaptation: str = "sigma", chain: Chain | None = None,
             keep: Iterable[sp.Symbol] = ()):
    """Substitute the chain's definitions into ``expr``, down to the controller inputs.

    Signals in ``keep`` are left as symbols (their definitions are not
    substituted), so a derivation can stop at, say, S2 or x̄2.  The chain is
    expanded once per (chain, keep), in order, each definition with the
    expansions of the earlier ones (``xreplace``), and cached: the same result as
    substituting the definitions last first with ``subs`` (a test checks it), in a
    fraction of the time.

    Examples
    --------
    >>> from dsclab.symbolic import signals as sg
    >>> assemble(sg.xbar21, keep=(sg.h1, sg.h2))
    h1 + h2
    >>> assemble(sg.S21)
    x21 - x2f1
    """
    return sp.sympify(expr).xreplace(_expansion(_key(chain, adaptation), frozenset(keep)))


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


_RATE_SIGNALS = (sg.x2fdot1, sg.x2fdot2, sg.x3fdot1, sg.x3fdot2,
                 sg.ahat1dot, sg.ahat2dot, sg.ahat3dot, sg.ahat4dot)


def controller_rates(adaptation: str = "sigma", *,
                     chain: Chain | None = None) -> dict[sp.Symbol, sp.Expr]:
    """Controller state → its rate as the chain defines it (in chain signals).

    Examples
    --------
    >>> from dsclab.symbolic.symbols import x2f1
    >>> controller_rates()[x2f1]
    (-x2f1 + xbar21)/tau2
    """
    cm = _chain_of(_key(chain, adaptation))
    return {x: cm[s] for x, s in zip(XC, _RATE_SIGNALS)}


@lru_cache(maxsize=8)
def _plant(m11, m12) -> dict:
    inertia = {k: v for k, v in (("m11", m11), ("m12", m12)) if v is not None}
    return dict(zip(X1 + X2 + X3, plant_rhs(**inertia)))


@lru_cache(maxsize=32)
def _rates(key, control: bool, m11, m12) -> dict:
    rates = dict(_plant(m11, m12))
    cm = _chain_of(key)
    if control:
        u = {s: cm[s] for s in U}
        rates.update({x: rates[x].subs(u) for x in X3})
    rates.update(zip(XR, eq9_reference()))
    rates.update({x: cm[s] for x, s in zip(XC, _RATE_SIGNALS)})
    rates.update(REFERENCE_RATES)
    return rates


def closed_loop_rates(adaptation: str = "sigma", *, chain: Chain | None = None,
                      control: bool = True, m11=None, m12=None) -> dict[sp.Symbol, sp.Expr]:
    """Every state of the closed loop → its time derivative, as the simulator integrates it.

    Parameters
    ----------
    adaptation
        The adaptation kind of the chain.
    chain
        Another chain to use instead (default: the simulator's for ``adaptation``).
    control
        Substitute the chain's u of (26) into the plant (default); ``False`` keeps
        u1, u2 as symbols (for (25), which is stated in u).
    m11, m12
        Passed to :func:`~dsclab.symbolic.plant.plant_rhs` (e.g. the symbols of
        :mod:`~dsclab.symbolic.symbols` to keep M's entries open).

    Returns
    -------
    dict
        x1, x2, x3 by (6)–(8); x_r, y_r, θ_r by (9); x2f, x3f, â by the chain;
        v_r, ω_r, v̇_r by :data:`REFERENCE_RATES`.  Right-hand sides are in
        states, the reference signals and chain signals (not expanded).

    Examples
    --------
    >>> from dsclab.symbolic.symbols import u1, x31
    >>> closed_loop_rates()[x31].has(u1), closed_loop_rates(control=False)[x31].has(u1)
    (False, True)
    """
    return dict(_rates(_key(chain, adaptation), bool(control), m11, m12))


def _solve_rows(chain: dict, signals, unknowns) -> dict:
    sol = sp.solve([sp.Eq(s, chain[s]) for s in signals], list(unknowns), dict=True)
    if len(sol) != 1:
        raise ValueError(f"the chain's rows {', '.join(map(str, signals))} are not uniquely "
                         f"solvable for {', '.join(map(str, unknowns))}: {len(sol)} solutions")
    return sol[0]


@lru_cache(maxsize=16)
def _inverse(key) -> dict:
    cm = _chain_of(key)
    out = {k: sp.trigsimp(sp.simplify(v))
           for k, v in _solve_rows(cm, (sg.S11, sg.S12, sg.Sb13), XR).items()}
    out.update(_solve_rows(cm, (sg.S13,), (sg.Sb13,)))
    return out


def surface_inverse(adaptation: str = "sigma", *,
                    chain: Chain | None = None) -> dict[sp.Symbol, sp.Expr]:
    """x_r, y_r, θ_r and S̄13 in terms of S11, S12, S̄13 / S13, solved from the chain.

    The chain's rows (10) are linear in the reference pose; (12) is solved for S̄13.

    Raises
    ------
    ValueError
        When the chain's rows are not uniquely solvable (a broken chain).

    Examples
    --------
    >>> from dsclab.symbolic.symbols import theta_r
    >>> from dsclab.symbolic import signals as sg
    >>> surface_inverse()[theta_r]
    Sbar13 + x13
    >>> surface_inverse()[sg.Sb13]
    S13 - atan(S12*k1*v_r)
    """
    return dict(_inverse(_key(chain, adaptation)))


@lru_cache(maxsize=16)
def _in_errors(key) -> dict:
    cm = _chain_of(key)
    y = sp.Matrix([sg.y21, sg.y22, sg.y31, sg.y32])
    filt = sp.solve(list(y - sp.Matrix.vstack(eq28_y2(), eq29_y3())),
                    [x2f1, x2f2, x3f1, x3f2], dict=True)
    if len(filt) != 1:
        raise ValueError("(28), (29) are not solvable for x2f, x3f")
    states = _solve_rows(cm, (sg.S21, sg.S22, sg.S31, sg.S32), X2 + X3)
    out = {k: sp.expand(v.subs(filt[0])) for k, v in states.items()}
    out.update(filt[0])
    return out


def state_in_errors(adaptation: str = "sigma", *,
                    chain: Chain | None = None) -> dict[sp.Symbol, sp.Expr]:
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
    return dict(_in_errors(_key(chain, adaptation)))


def _trig_reduce(expr: sp.Expr) -> sp.Expr:
    """expand_trig, then sin² x13 = 1 − cos² x13: the heading drops out of (11)."""
    return sp.expand(sp.expand(sp.expand_trig(expr)).subs(sp.sin(x13)**2, 1 - sp.cos(x13)**2))


@lru_cache(maxsize=16)
def _eq11(key) -> sp.Matrix:
    cm = _chain_of(key)
    rates = _rates(key, False, None, None)
    pose = {x: rates[x] for x in (x11, x12, x13, x_r, y_r, theta_r)}
    inverse = {k: v for k, v in _inverse(key).items() if k in XR}
    rows = [total_derivative(cm[s], pose).subs(inverse) for s in (sg.S11, sg.S12, sg.Sb13)]
    return sp.ImmutableMatrix([_trig_reduce(e) for e in rows])


def eq11_derived(adaptation: str = "sigma", *, chain: Chain | None = None) -> sp.Matrix:
    """d/dt of the chain's S11, S12, S̄13 along the plant's x1 rows and (9), in S1 and x2.

    The chain's (10) is differentiated along :func:`closed_loop_rates` and x_r, y_r, θ_r
    are re-expressed by :func:`surface_inverse`: what (11) must equal.

    Examples
    --------
    >>> eq11_derived()[2]
    omega_r - r*x21/(2*R) + r*x22/(2*R)
    """
    return sp.Matrix(_eq11(_key(chain, adaptation)))


@lru_cache(maxsize=16)
def _eq13(key) -> sp.Expr:
    dyn = _eq11(key)
    rates = {sg.S11: dyn[0], sg.S12: dyn[1], sg.Sb13: dyn[2], **REFERENCE_RATES}
    return total_derivative(_chain_of(key)[sg.S13], rates)


def eq13_derived(adaptation: str = "sigma", *, chain: Chain | None = None) -> sp.Expr:
    """d/dt of the chain's S13 of (12) along :func:`eq11_derived` and v_r → v̇_r.

    Examples
    --------
    >>> eq13_derived().has(vdot_r)
    True
    """
    return _eq13(_key(chain, adaptation))
