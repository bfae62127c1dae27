"""Sign conditions on the physical parameters: drop positive factors, rearrange, search.

The checks of (18), (35) and (37) reduce a claim to conditions such as
``I_c + 2 I_m − R² m_c + d² m_c ≥ 0``: what is left once every factor that is
positive by the symbols' assumptions (or, for M's entries m11 ± m12, by the
formulas of (2)) is dropped.  These helpers find that sign part, write it as
``negative terms ≤ positive terms``, test implications between conditions and
search for parameter sets that satisfy them.

Examples
--------
>>> from dsclab.symbolic.symbols import d_m2, m11, m12
>>> sign_part(-2 * d_m2 * m12 / ((m11 - m12) * (m11 + m12)))
-m12
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from .checking import fmt, sample_point
from .dynamics import eq2_m11, eq2_m12
from .symbols import m11, m12

__all__ = ["physical_M", "sign_part", "rearranged", "implies", "solved_for", "feasibility"]


def physical_M(expr: sp.Expr) -> sp.Expr:
    """M's entry symbols m11, m12 replaced by their formulas of (2)."""
    return sp.sympify(expr).subs({m11: eq2_m11(), m12: eq2_m12()})


def _positive_factor(f: sp.Expr) -> bool:
    """Whether ``f`` is positive by the symbols' assumptions or, for M's entries, by (2)."""
    if f.is_positive:
        return True
    if f.free_symbols & {m11, m12}:
        return bool(sp.expand(physical_M(f)).is_positive)
    return False


def sign_part(expr: sp.Expr) -> sp.Expr:
    """A factor of ``expr`` with the same sign: positive factors dropped, coefficient ±1.

    Factors of the numerator and the denominator that are positive by the
    symbols' assumptions (or, for m11 ± m12 and the like, by the formulas of (2))
    are dropped; what is left has the sign of ``expr`` wherever ``expr`` is defined.

    Examples
    --------
    >>> from dsclab.symbolic.symbols import d_m2
    >>> sign_part(-2 * d_m2 * m12 / ((m11 - m12) * (m11 + m12)))
    -m12
    >>> sign_part(-2 * d_m2 * m11 / ((m11 - m12) * (m11 + m12)))
    -1
    """
    expr = sp.factor(sp.cancel(sp.sympify(expr)))
    if expr == 0:
        return sp.Integer(0)
    sign, keep = 1, []
    for part in sp.fraction(expr):
        coeff, rest = part.as_coeff_Mul()
        if coeff < 0:
            sign = -sign
        for f in sp.Mul.make_args(rest):
            content, f = f.as_content_primitive()   # 2 a − 2 b → 2 (a − b)
            if content < 0:
                sign, f = -sign, -f
            if not _positive_factor(f):
                keep.append(f)
    return sign * sp.Mul(*keep)


def rearranged(expr: sp.Expr, rel: str) -> str:
    """``expr rel 0`` written with the negative terms moved to the left: ``neg rel' pos``.

    ``rel`` is ``'≥'`` or ``'>'``; the text reads ``Σ|negative terms| ≤ (<) Σ positive terms``.

    Examples
    --------
    >>> from dsclab.symbolic.symbols import I_c, R, d, m_c
    >>> rearranged(I_c + d**2 * m_c - R**2 * m_c, '≥')
    'R**2*m_c ≤ I_c + d**2*m_c'
    """
    terms = sp.Add.make_args(sp.expand(expr))
    neg = sp.factor(-sp.Add(*[t for t in terms if t.as_coeff_Mul()[0] < 0]))
    pos = sp.factor(sp.Add(*[t for t in terms if t.as_coeff_Mul()[0] > 0]))
    return f"{fmt(neg)} {'≤' if rel == '≥' else '<'} {fmt(pos)}"


def implies(premise: sp.Expr, claim: sp.Expr) -> bool:
    """Whether ``premise ≥ 0`` implies ``claim ≥ 0`` (given the symbols' assumptions).

    Proved by solving ``premise = t`` (t ≥ 0) for a symbol it is linear in, with a
    coefficient of fixed sign, and finding ``claim`` manifestly ≥ 0 after substitution.
    """
    t = sp.Dummy("t", nonnegative=True)
    for s in sorted(premise.free_symbols, key=lambda s: s.name):
        poly = sp.Poly(sp.expand(premise), s)
        if poly.degree() != 1 or not sign_part(poly.coeffs()[0]).is_number:
            continue
        (value,) = sp.solve(sp.Eq(premise, t), s)
        if sign_part(claim.subs(s, value)).is_nonnegative:
            return True
    return False


def solved_for(cond: sp.Expr) -> str | None:
    """``cond ≥ 0`` solved for a symbol it is linear in (coefficient of fixed sign), as text."""
    for s in sorted(cond.free_symbols, key=lambda s: s.name):
        poly = sp.Poly(sp.expand(cond), s)
        if poly.degree() != 1:
            continue
        a = poly.coeffs()[0]
        sa = sign_part(a)
        if not sa.is_number:
            continue
        bound = sp.factor(-(sp.expand(cond) - a * s) / a)
        return f"{s} {'≥' if sa > 0 else '≤'} {fmt(bound)}"
    return None


def feasibility(conditions: list[sp.Expr], *, trials: int = 200, seed: int = 0,
                strict: bool = False) -> tuple[int, dict | None, dict | None]:
    """Search for a point where every condition is ≥ 0 (> 0 when ``strict``).

    Seeded random points (positive symbols in [0.2, 3]), then, if none qualifies, bounded
    local maximisation of the smallest condition from the best 8 points.

    Returns
    -------
    n_ok, good, bad
        How many of the random points satisfy all conditions, a point that does (or None),
        and the first random point that does not (or None).

    Examples
    --------
    >>> n_ok, good, bad = feasibility([-m12, m12 + 1])
    >>> good is not None and -1 <= good[m12] <= 0
    True
    """
    syms = sorted(set().union(*[c.free_symbols for c in conditions]), key=lambda s: s.name)
    if not syms:
        ok = all((float(c) > 0) if strict else (float(c) >= 0) for c in conditions)
        return int(ok), ({} if ok else None), (None if ok else {})
    f = sp.lambdify(syms, conditions, modules="numpy")
    rng = np.random.default_rng(seed)

    def worst(x):
        with np.errstate(all="ignore"):
            v = min(float(c) for c in f(*x))
        return v if np.isfinite(v) else -np.inf

    n_ok, good, bad, scored = 0, None, None, []
    for _ in range(trials):
        pt = sample_point(syms, rng)
        x = [pt[s] for s in syms]
        w = worst(x)
        scored.append((w, x))
        if w > 0 or (w >= 0 and not strict):
            n_ok += 1
            good = good or pt
        elif bad is None:
            bad = pt
    if good is None:
        from scipy.optimize import minimize
        bounds = [(0.05, 3.0) if s.is_positive else (-3.0, 3.0) for s in syms]
        for w, x in sorted(scored, key=lambda t: -t[0])[:8]:
            res = minimize(lambda y: -worst(y), x, method="L-BFGS-B", bounds=bounds,
                           options={"maxiter": 300})
            if -res.fun > 0 or (-res.fun >= 0 and not strict):
                good = {s: float(v) for s, v in zip(syms, res.x)}
                break
    return n_ok, good, bad
