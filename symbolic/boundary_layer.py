"""Boundary-layer errors (28)–(31) and the functions Ξ1, Ξ2 of (32).

The stability analysis measures how far each DSC filter lags its input:
y2 = x2f − x̄2 (28), y3 = x3f − x̄3 (29).  With the filters (16), (23),

    ẏ2 = −y2/τ2 + Ξ1,  Ξ1 = −dx̄2/dt,        (30)
    ẏ3 = −y3/τ3 + Ξ2,  Ξ2 = −dx̄3/dt,        (31)

so Ξ1 and Ξ2 are fixed by the design: they are the (negated) time derivatives
of the virtual controls along the closed loop.  This module computes them by
the chain rule (:func:`total_derivative`) and holds (32) as printed, so the
checks can compare the two.

Examples
--------
>>> from dsclab.symbolic.boundary_layer import eq30_Xi1, eq32_Xi1_printed
>>> eq30_Xi1().shape, eq32_Xi1_printed().shape
((2, 1), (1, 1))
"""

from __future__ import annotations

from functools import lru_cache
from typing import Mapping

import numpy as np
import sympy as sp

from .adaptation import eq15_ahat_dot
from .closed_loop import total_derivative
from .checking import Finding, Verdict, check, evaluate, fmt, identity, matrix_identity, sample_point
from .error_surfaces import eq11_error_dynamics, eq13_alpha1, eq13_S13_dot
from .filters import eq16_x2f_dot, eq23_x3f_dot, eq28_y2, eq29_y3
from .regressors import eq19_Phi1
from .signals import (S11, S12, S13, S21, S22, Sb13, alpha1, alpha2, x2fdot1, x2fdot2, xbar21,
                      xbar22, xbar31, xbar32, y21, y22)
from .symbols import (ahat1, ahat2, ahat3, delta1, delta2, k1, k4, omega_r, omegadot_r, tau2,
                      tau3, v_r, vddot_r, vdot_r, x21, x22, x2f1, x2f2, x3f1, x3f2)
from .virtual_control import eq14_alpha2, eq14_h1, eq14_h2, eq21_xbar3

__all__ = [
    "total_derivative", "eq28_y2", "eq29_y3", "xbar2_explicit", "kinematic_rates", "eq30_Xi1",
    "eq32_Xi1_printed", "eq31_Xi2", "eq32_Xi2_printed", "check_eq30", "check_eq31",
    "check_eq32_Xi1", "check_eq32_Xi2", "XBAR2_DOT", "XBAR3_DOT",
]


def _explicit(expr):
    """Substitute α1, α2 and S̄13 = S13 − arctan(k1 S12 v_r): a function of S1, â, z_r only."""
    expr = expr.subs({alpha1: eq13_alpha1(), alpha2: eq14_alpha2()})
    return expr.subs(Sb13, S13 - sp.atan(k1 * S12 * v_r))


@lru_cache(maxsize=None)
def _h_explicit() -> tuple[sp.Expr, sp.Expr]:
    return _explicit(eq14_h1()), _explicit(eq14_h2())


def xbar2_explicit() -> sp.Matrix:
    """x̄2 = (h1 + h2, h1 − h2) of (14) as a function of S1, â1, â2, v_r, ω_r, v̇_r.

    Examples
    --------
    >>> xbar2_explicit().free_symbols >= {S11, S12, S13, ahat1, ahat2, vdot_r}
    True
    """
    a, b = _h_explicit()
    return sp.Matrix([a + b, a - b])


@lru_cache(maxsize=None)
def _rates() -> dict:
    # x2 = S2 + x2f = S2 + y2 + x̄2 by (17), (28)
    xb = xbar2_explicit()
    x2 = {x21: S21 + y21 + xb[0], x22: S22 + y22 + xb[1]}
    dyn = eq11_error_dynamics()
    raw = {S11: dyn[0], S12: dyn[1], S13: eq13_S13_dot(),
           ahat1: eq15_ahat_dot()[0], ahat2: eq15_ahat_dot()[1],
           v_r: vdot_r, omega_r: omegadot_r, vdot_r: vddot_r}
    return {s: _explicit(e).subs(x2) for s, e in raw.items()}


def kinematic_rates() -> dict:
    """Time derivatives of S1, â1, â2, v_r, ω_r, v̇_r along the closed loop.

    From (11), (13), (15), with x2 = S2 + y2 + x̄2 by (17), (28), in the
    variables S1, S2, y2, â1, â2 and the reference (v_r, ω_r, v̇_r, ω̇_r, v̈_r).

    Examples
    --------
    >>> sorted(str(s) for s in kinematic_rates())[:3]
    ['S11', 'S12', 'S13']
    """
    return dict(_rates())


def eq30_Xi1() -> sp.Matrix:
    """Ξ1 = −dx̄2/dt along the closed loop: what (30) requires (a 2-vector).

    Examples
    --------
    >>> eq30_Xi1().has(vddot_r)
    True
    """
    return -total_derivative(xbar2_explicit(), _rates())


def eq32_Xi1_printed() -> sp.Matrix:
    """Ξ1 as printed in (32), reading v = h1, w = h2 and z_r = (v_r, ω_r) (a scalar).

    −[∂v/∂v_r v̇_r + ∂v/∂S1 Ṡ1 + ∂v/∂â1 â̇1 + ∂w/∂z_r ż_r + ∂w/∂S1 Ṡ1
    + ∂w/∂â1 â̇1 + ∂w/∂â2 â̇2].

    Examples
    --------
    >>> eq32_Xi1_printed().has(vddot_r)
    False
    """
    v, w = _h_explicit()
    rt = _rates()
    s1 = (S11, S12, S13)
    terms = [sp.diff(v, v_r) * rt[v_r]] + [sp.diff(v, s) * rt[s] for s in s1] \
        + [sp.diff(v, ahat1) * rt[ahat1]] \
        + [sp.diff(w, z) * rt[z] for z in (v_r, omega_r)] + [sp.diff(w, s) * rt[s] for s in s1] \
        + [sp.diff(w, ahat1) * rt[ahat1], sp.diff(w, ahat2) * rt[ahat2]]
    return sp.Matrix([-sp.Add(*terms)])


#: Time-derivative symbols for the generic Ξ2 computation (x2, ẋ2f, S2, â3 as functions of t).
_D = {s: sp.Symbol(f"{s.name}_dot", real=True)
      for s in (x21, x22, x2fdot1, x2fdot2, S21, S22, ahat3)}


def eq31_Xi2() -> sp.Matrix:
    """Ξ2 = −dx̄3/dt with x̄3 of (21): what (31) requires.

    The derivative is taken by the chain rule in x2, ẋ2f (inside Φ1), S2 and
    â3; their rates are the symbols ``<name>_dot``.

    Examples
    --------
    >>> eq31_Xi2().shape
    (2, 1)
    """
    xb3 = eq21_xbar3()
    return -total_derivative(xb3, _D)


def eq32_Xi2_printed() -> sp.Matrix:
    """Ξ2 as printed in (32): k4 Ṡ2 + (â̇3 Φ1Φ1ᵀS2 + â3 Φ̇1Φ1ᵀS2 + â3 Φ1Φ̇1ᵀS2 + â3 Φ1Φ1ᵀṠ2)/(2δ2²).

    Examples
    --------
    >>> eq32_Xi2_printed().has(delta2), eq32_Xi2_printed().has(delta1)
    (True, False)
    """
    P = eq19_Phi1()
    Pd = total_derivative(P, _D)
    S2 = sp.Matrix([S21, S22])
    S2d = sp.Matrix([_D[S21], _D[S22]])
    a, ad = ahat3, _D[ahat3]
    return k4 * S2d + (ad * P * P.T * S2 + a * Pd * P.T * S2 + a * P * Pd.T * S2
                       + a * P * P.T * S2d) / (2 * delta2**2)


# --- checks ------------------------------------------------------------------

#: Rates of the virtual controls, dx̄2/dt and dx̄3/dt, as free symbols for (30), (31).
XBAR2_DOT = sp.Matrix(sp.symbols("xbar21_dot xbar22_dot", real=True))
XBAR3_DOT = sp.Matrix(sp.symbols("xbar31_dot xbar32_dot", real=True))


def _boundary_layer(filter_rhs: sp.Matrix, y: sp.Matrix, tau: sp.Symbol, xbar_dot: sp.Matrix,
                    printed: sp.Matrix | None) -> Finding:
    """ẏ = ẋf − dx̄/dt from the filter, against the printed −y/τ + Ξ with Ξ = −dx̄/dt."""
    printed = (-y / tau - xbar_dot) if printed is None else printed
    return matrix_identity(filter_rhs - xbar_dot, printed)


@check("eq30", claim="(30): with y2 = x2f − x̄2 (28) and the filter (16), ẏ2 = −y2/τ2 + Ξ1 "
                     "where Ξ1 = −dx̄2/dt",
       method="substitute (16) and (28); the remainder must vanish for every x̄2 and its rate",
       order=30.0)
def check_eq30(*, printed: sp.Matrix | None = None) -> Finding:
    """(30) from (16) and (28); ``printed`` is ẏ2 in terms of y2 and ``XBAR2_DOT``.

    Examples
    --------
    >>> check_eq30().verdict.value
    'holds'
    """
    return _boundary_layer(eq16_x2f_dot(), eq28_y2(), tau2, XBAR2_DOT, printed)


@check("eq31", claim="(31): with y3 = x3f − x̄3 (29) and the filter (23), ẏ3 = −y3/τ3 + Ξ2 "
                     "where Ξ2 = −dx̄3/dt",
       method="substitute (23) and (29); the remainder must vanish for every x̄3 and its rate",
       order=31.0)
def check_eq31(*, printed: sp.Matrix | None = None) -> Finding:
    """(31) from (23) and (29); ``printed`` is ẏ3 in terms of y3 and ``XBAR3_DOT``.

    Examples
    --------
    >>> check_eq31().verdict.value
    'holds'
    """
    return _boundary_layer(eq23_x3f_dot(), eq29_y3(), tau3, XBAR3_DOT, printed)


def _point(exprs, seed: int) -> dict:
    syms = set().union(*(e.free_symbols for e in exprs))
    return sample_point(syms, np.random.default_rng(seed), positive=(0.3, 1.5), real=(-0.8, 0.8))


@check("eq32-Xi1", claim="(32): Ξ1(S1, S2, y2, z_r, â1, â2) as printed is the Ξ1 of (30), "
                         "i.e. −dx̄2/dt along the closed loop",
       method="chain rule along (11), (13), (15) with x2 = S2 + y2 + x̄2; compare shape and "
              "values at a seeded point with the printed sum (v = h1, w = h2, z_r = (v_r, ω_r))",
       order=32.0)
def check_eq32_Xi1(*, printed: sp.Matrix | None = None, seed: int = 0) -> Finding:
    """Ξ1 of (32) against −dx̄2/dt.

    Examples
    --------
    >>> f = check_eq32_Xi1()
    >>> f.verdict.value, 'vddot_r' in f.corrected
    ('misprint', True)
    """
    true = eq30_Xi1()
    printed = eq32_Xi1_printed() if printed is None else sp.Matrix(printed)
    corrected = ("Ξ1 = −dx̄2/dt = −(ḣ1 + ḣ2, ḣ1 − ḣ2)ᵀ, a 2-vector, with ḣi = ∂hi/∂S1 Ṡ1 + "
                 "∂hi/∂â â̇ + ∂hi/∂v_r v̇_r + ∂hi/∂ω_r ω̇_r + ∂hi/∂v̇_r vddot_r (h2 depends on "
                 "v̇_r through α1); so Ξ1 also depends on v̇_r, ω̇_r and v̈_r (vddot_r), which "
                 "must be bounded for p1 to exist")
    if printed.shape == true.shape:
        f = matrix_identity(printed, true, seed=seed)
        if f.verdict == Verdict.HOLDS:
            return Finding(Verdict.HOLDS, "the given Ξ1 equals −dx̄2/dt (difference "
                                          "simplifies to 0)")
        return Finding(Verdict.MISPRINT, "the given Ξ1 differs from −dx̄2/dt: " + f.evidence,
                       corrected=corrected, counterexample=f.counterexample)
    pt = _point([true[0], true[1], printed[0]], seed)
    vals = [evaluate(e, pt) for e in (printed[0], true[0], true[1])]
    miss = evaluate(sp.diff(_h_explicit()[1], vdot_r) * vddot_r, pt)
    return Finding(
        Verdict.MISPRINT,
        f"(30) needs a vector Ξ1 ∈ R² but (32) prints a scalar {printed.shape}; read as the "
        "first component −(ḣ1 + ḣ2) it misses the term −∂h2/∂v̇_r · v̈_r. At a seeded point: "
        f"printed {vals[0]:.6g}, true components {vals[1]:.6g}, {vals[2]:.6g}; the missing "
        f"term {miss:.6g}. The argument list of Ξ1 also omits v̇_r, ω̇_r, v̈_r",
        corrected=corrected, counterexample={k.name: v for k, v in pt.items()})


@check("eq32-Xi2", claim="(32): Ξ2 as printed, k4 Ṡ2 + (â̇3Φ1Φ1ᵀS2 + ...)/(2δ2²), is the Ξ2 of "
                         "(31), i.e. −dx̄3/dt with x̄3 of (21)",
       method="chain rule of (21) in x2, ẋ2f, S2, â3; factor printed − derived and name the "
              "parameter factor", order=32.1)
def check_eq32_Xi2(*, printed: sp.Matrix | None = None) -> Finding:
    """Ξ2 of (32) against −dx̄3/dt.

    Examples
    --------
    >>> f = check_eq32_Xi2()
    >>> f.verdict.value, f.condition
    ('misprint', 'printed = derived only if delta1 = delta2')
    """
    true = eq31_Xi2()
    printed = eq32_Xi2_printed() if printed is None else sp.Matrix(printed)
    diff = (printed - true).applyfunc(lambda e: sp.factor(sp.expand(e)))
    if all(e == 0 for e in diff):
        return Finding(Verdict.HOLDS, "printed Ξ2 − (−dx̄3/dt) expands to 0")
    gains_only = {delta1, delta2, k4}
    factors = [f for f in sp.Mul.make_args(diff[0]) if f.free_symbols and f.free_symbols <= gains_only]
    zero_when = [sp.solve(f, delta2) for f in factors]
    conds = [f"delta2 = {fmt(z)}" for zs in zero_when for z in zs if z.is_positive is not False]
    if conds:
        cond = "printed = derived only if " + " or ".join(c.replace("delta2 = delta1", "delta1 = delta2")
                                                        for c in conds)
        return Finding(
            Verdict.MISPRINT,
            "printed − derived = " + " · ".join(f"({fmt(f)})" for f in factors) + " × (a non-zero "
            "polynomial in x2, ẋ2f, S2, â3 and their rates): (32) divides by 2δ2² where x̄3 of "
            "(21) has 2δ1². Ξ2 also depends on â1, â2, v̇_r, v̈_r through ẋ2f and on τ2 (Φ̇1 "
            "contains ẍ2f = (y2/τ2 − Ξ1)/τ2), so p2 grows as τ2 shrinks and τ3 must be chosen "
            "after τ2",
            condition=cond,
            corrected="Ξ2 = k4 Ṡ2 + (â̇3 Φ1Φ1ᵀS2 + â3 Φ̇1Φ1ᵀS2 + â3 Φ1Φ̇1ᵀS2 + â3 Φ1Φ1ᵀṠ2)"
                      "/(2δ1²)")
    f = identity(printed[0], true[0])
    return Finding(Verdict.MISPRINT, "printed Ξ2 differs from −dx̄3/dt: " + f.evidence,
                   counterexample=f.counterexample,
                   corrected="Ξ2 = −dx̄3/dt with x̄3 of (21)")
