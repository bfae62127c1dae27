"""``refutes`` callables: whether a point (symbol name → value) violates a check's claim.

A :class:`~dsclab.symbolic.checking.Finding` carries one, so that ``dsclab check`` can
re-evaluate a recorded counterexample against the claim as it is coded today.  A point
that lacks a symbol of the claim, or where the claim cannot be evaluated, does not refute.

Examples
--------
>>> import sympy as sp
>>> x = sp.Symbol('x')
>>> differs_at(2 * x, 3 * x)({'x': 1.0}), slack_refutes(x - 1, 0.0)({'x': 0.5})
(True, True)
"""

from __future__ import annotations

from typing import Callable, Mapping, Sequence

import numpy as np
import sympy as sp

__all__ = ["pointwise", "identity_refutes", "slack_refutes", "differs_at"]


def pointwise(exprs: Sequence[sp.Expr], test: Callable[..., bool]
               ) -> Callable[[Mapping[str, float]], bool]:
    """``point → bool``: ``test(*values of exprs)`` at a point given as symbol name → value;
    False when the point lacks a symbol or the expressions cannot be evaluated there."""
    syms = sorted(set().union(*(sp.sympify(e).free_symbols for e in exprs)),
                  key=lambda s: s.name)
    compiled = []

    def refutes(point: Mapping[str, float]) -> bool:
        try:
            args = [float(point[s.name]) for s in syms]
            if not compiled:
                compiled.append(sp.lambdify(syms, list(exprs), modules="mpmath"))
            vals = [complex(v) for v in compiled[0](*args)]
            return all(np.isfinite(v) for v in vals) and bool(test(*vals))
        except Exception:  # noqa: BLE001 - a point the claim cannot be evaluated at
            return False

    return refutes


def identity_refutes(diff: sp.Expr, scale: sp.Expr, rtol: float):
    """|diff| > rtol·max(|scale|, 1) at the point."""
    return pointwise([diff, scale], lambda d, s: abs(d) / max(abs(s), 1.0) > rtol)


def slack_refutes(expr: sp.Expr, atol: float):
    """A real slack < −atol at the point."""
    return pointwise([expr], lambda v: abs(v.imag) <= 1e-12 * max(1.0, abs(v.real))
                      and v.real < -atol)


def differs_at(lhs, rhs, *, rtol: float = 1e-9) -> Callable[[Mapping[str, float]], bool]:
    """A ``refutes`` for the claim ``lhs = rhs`` (expressions or matrices of one shape).

    The point maps symbol names to numbers; it refutes the claim when some entry of
    ``lhs − rhs`` exceeds ``rtol`` relative to ``max(|lhs| + |rhs|, 1)`` there (the test
    of :func:`identity`).  An entry the point does not determine does not refute.

    Examples
    --------
    >>> x = sp.Symbol('x')
    >>> f = differs_at(2 * x, x + x + sp.Integer(1) / 10**12)
    >>> f({'x': 1.5}), differs_at(2 * x, 3 * x)({'x': 1.0}), differs_at(2 * x, 3 * x)({})
    (False, True, False)
    """
    lhs = lhs if isinstance(lhs, sp.MatrixBase) else sp.Matrix([lhs])
    rhs = rhs if isinstance(rhs, sp.MatrixBase) else sp.Matrix([rhs])
    if lhs.shape != rhs.shape:
        return lambda point: True
    return any_entry(lhs, rhs, rtol)


def any_entry(lhs: sp.Matrix, rhs: sp.Matrix, rtol: float
               ) -> Callable[[Mapping[str, float]], bool]:
    """``point → bool``: some entry of lhs − rhs is refuted there (the identity's test)."""
    entries = [identity_refutes(sp.sympify(a) - sp.sympify(b),
                                 sp.Abs(sp.sympify(a)) + sp.Abs(sp.sympify(b)), rtol)
               for a, b in zip(lhs, rhs)]
    return lambda point: any(entry(point) for entry in entries)
