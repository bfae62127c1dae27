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

import numpy as np
import sympy as sp

from .closed_loop import (REFERENCE_RATES, Chain, assemble, eq11_derived, eq13_derived,
                          resolve_chain, state_in_errors, surface_inverse, total_derivative)
from .checking import differs_at, Finding, Verdict, check, evaluate, fmt, matrix_identity, sample_point
from . import signals as sg
from .filters import eq28_y2, eq29_y3
from .regressors import eq19_Phi1
from .signals import (S11, S12, S13, S21, S22, Sb13, ahat1dot, ahat2dot, h1, h2, x2fdot1,
                      x2fdot2, xbar21, xbar22, xbar31, xbar32)
from .symbols import (ahat1, ahat2, ahat3, delta1, delta2, k4, omega_r, omegadot_r, tau2, tau3,
                      v_r, vddot_r, vdot_r, x21, x22, x2f1, x2f2, x3f1, x3f2)
from .virtual_control import eq14_xbar2, eq21_xbar3

__all__ = [
    "total_derivative", "eq28_y2", "eq29_y3", "xbar2_explicit", "kinematic_rates", "eq30_Xi1",
    "eq32_Xi1_printed", "eq31_Xi2", "eq32_Xi2_printed", "check_eq30", "check_eq31",
    "check_eq32_Xi1", "check_eq32_Xi2", "XBAR2_DOT", "XBAR3_DOT",
]


_S1 = (S11, S12, Sb13, S13)


def _key(chain: Chain | None):
    return None if chain is None else tuple(chain.items())


@lru_cache(maxsize=8)
def _kinematic(key) -> tuple[tuple[sp.Expr, sp.Expr], sp.Matrix, dict]:
    """(h1, h2), x̄2 and the rates of S1, â1, â2, z_r, all from the chain and the plant."""
    ch = None if key is None else dict(key)
    chain = resolve_chain(ch)
    sb13 = surface_inverse(chain=ch)[Sb13]

    def explicit(e):                       # in S1, â, z_r: chain substituted, S̄13 by (12)
        return assemble(e, chain=ch, keep=_S1).subs(Sb13, sb13)
    h = (explicit(h1), explicit(h2))
    xb = sp.Matrix([explicit(xbar21), explicit(xbar22)])
    states = state_in_errors(chain=ch)     # x2 = S2 + y2 + x̄2, solved from (17), (28)
    x2 = {x: states[x].subs({xbar21: xb[0], xbar22: xb[1]}) for x in (x21, x22)}
    dyn = eq11_derived(chain=ch)
    raw = {S11: dyn[0], S12: dyn[1], S13: eq13_derived(chain=ch),
           ahat1: chain[ahat1dot], ahat2: chain[ahat2dot], **REFERENCE_RATES}
    return h, xb, {s: explicit(e).subs(x2) for s, e in raw.items()}


def _h_explicit() -> tuple[sp.Expr, sp.Expr]:
    return _kinematic(None)[0]


def _rates() -> dict:
    return _kinematic(None)[2]


def xbar2_explicit(*, chain: Chain | None = None) -> sp.Matrix:
    """x̄2 of the chain (h1 + h2, h1 − h2 of (14)) as a function of S1, â1, â2, v_r, ω_r, v̇_r.

    The chain's h1, h2, α1, α2 are substituted and S̄13 is replaced through (12)
    (:func:`~dsclab.symbolic.closed_loop.surface_inverse`).

    Examples
    --------
    >>> xbar2_explicit().free_symbols >= {S11, S12, S13, ahat1, ahat2, vdot_r}
    True
    """
    return sp.Matrix(_kinematic(_key(chain))[1])


def kinematic_rates(*, chain: Chain | None = None) -> dict:
    """Time derivatives of S1, â1, â2, v_r, ω_r, v̇_r along the closed loop.

    Ṡ11, Ṡ12 are the chain's (10) differentiated along the plant (eq11), Ṡ13 its (12)
    (eq13), â̇1, â̇2 the chain's (15); x2 = S2 + y2 + x̄2 is solved from the chain's
    (17) and (28).  In the variables S1, S2, y2, â1, â2 and the reference
    (v_r, ω_r, v̇_r, ω̇_r, v̈_r).

    Examples
    --------
    >>> sorted(str(s) for s in kinematic_rates())[:3]
    ['S11', 'S12', 'S13']
    """
    return dict(_kinematic(_key(chain))[2])


@lru_cache(maxsize=8)
def _xi1(key) -> sp.Matrix:
    _, xb, rates = _kinematic(key)
    return -total_derivative(xb, rates)


def eq30_Xi1(*, chain: Chain | None = None) -> sp.Matrix:
    """Ξ1 = −dx̄2/dt along the closed loop: what (30) requires (a 2-vector).

    Examples
    --------
    >>> eq30_Xi1().has(vddot_r)
    True
    """
    return sp.Matrix(_xi1(_key(chain)))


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


def eq31_Xi2(*, chain: Chain | None = None) -> sp.Matrix:
    """Ξ2 = −dx̄3/dt with x̄3 of (21): what (31) requires.

    The derivative is taken by the chain rule in x2, ẋ2f (inside Φ1), S2 and
    â3; their rates are the symbols ``<name>_dot``.

    Examples
    --------
    >>> eq31_Xi2().shape
    (2, 1)
    """
    chain = resolve_chain(chain)
    return -total_derivative(sp.Matrix([chain[xbar31], chain[xbar32]]), _D)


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


def _boundary_layer(x_f: sp.Matrix, rate_symbols, xbar: sp.Matrix, paper_xbar: sp.Matrix,
                    keep, y: sp.Matrix, tau: sp.Symbol, xbar_dot: sp.Matrix,
                    printed: sp.Matrix | None, chain: Chain | None) -> Finding:
    """ẏ = d/dt (x_f − x̄) with ẋ_f the chain's filter, against the printed −y/τ + Ξ.

    The filter rate is the chain's (16)/(23) with the chain's x̄ assembled (keeping ``keep``);
    the printed side reads x̄ as the paper's (14)/(21) (``paper_xbar``) and Ξ = −dx̄/dt
    (``xbar_dot``); y is (28)/(29) as printed.
    """
    chain_ = resolve_chain(chain)
    rates = {x: assemble(chain_[r], chain=chain, keep=keep) for x, r in zip(x_f, rate_symbols)}
    rates.update(zip(xbar, xbar_dot))
    derived = total_derivative(y, rates)
    printed = (-y / tau - xbar_dot) if printed is None else sp.Matrix(printed)
    printed = printed.subs(dict(zip(xbar, paper_xbar)))
    return matrix_identity(derived, printed)


@check("eq30", claim="(30): with y2 = x2f − x̄2 (28) and the filter (16), ẏ2 = −y2/τ2 + Ξ1 "
                     "where Ξ1 = −dx̄2/dt",
       method="differentiate (28) with ẋ2f the chain's filter (its x̄2 assembled in h1, h2) and "
              "x̄2 read as (14); the remainder must vanish for every h1, h2 and rate of x̄2",
       order=30.0)
def check_eq30(*, printed: sp.Matrix | None = None, chain: Chain | None = None) -> Finding:
    """(30) from the chain's (16) and (28); ``printed`` is ẏ2 in y2 and ``XBAR2_DOT``.

    ``chain`` replaces the simulator's chain (``chain_map()``), to test an assembly mistake.

    Examples
    --------
    >>> check_eq30().verdict.value
    'holds'
    """
    return _boundary_layer(sp.Matrix([x2f1, x2f2]), (x2fdot1, x2fdot2),
                           sp.Matrix([xbar21, xbar22]), eq14_xbar2(), (h1, h2), eq28_y2(),
                           tau2, XBAR2_DOT, printed, chain)


@check("eq31", claim="(31): with y3 = x3f − x̄3 (29) and the filter (23), ẏ3 = −y3/τ3 + Ξ2 "
                     "where Ξ2 = −dx̄3/dt",
       method="differentiate (29) with ẋ3f the chain's filter (its x̄3 assembled in S2, x2, ẋ2f, "
              "â3) and x̄3 read as (21); the remainder must vanish for every rate of x̄3",
       order=31.0)
def check_eq31(*, printed: sp.Matrix | None = None, chain: Chain | None = None) -> Finding:
    """(31) from the chain's (23) and (29); ``printed`` is ẏ3 in y3 and ``XBAR3_DOT``.

    Examples
    --------
    >>> check_eq31().verdict.value
    'holds'
    """
    return _boundary_layer(sp.Matrix([x3f1, x3f2]), (sg.x3fdot1, sg.x3fdot2),
                           sp.Matrix([xbar31, xbar32]), eq21_xbar3(),
                           (S21, S22, x2fdot1, x2fdot2), eq29_y3(), tau3, XBAR3_DOT, printed,
                           chain)


def _point(exprs, seed: int) -> dict:
    syms = set().union(*(e.free_symbols for e in exprs))
    return sample_point(syms, np.random.default_rng(seed), positive=(0.3, 1.5), real=(-0.8, 0.8))


def _same(a, b, points, rtol=1e-8) -> bool:
    """Whether ``a`` and ``b`` agree at every point (relative to rtol)."""
    pairs = list(zip(a, b)) if isinstance(a, sp.MatrixBase) else [(a, b)]
    for pt in points:
        for ea, eb in pairs:
            va, vb = evaluate(ea, pt), evaluate(eb, pt)
            if not abs(va - vb) <= rtol * max(1.0, abs(va) + abs(vb)):
                return False
    return True


def _xi1_corrected_expr() -> sp.Eq:
    """Ξ1 = −(ḣ1 + ḣ2, ḣ1 − ḣ2) with ḣi by the chain rule in every argument of hi (v̈_r included)."""
    args = (S11, S12, S13, ahat1, ahat2, v_r, omega_r, vdot_r)
    rate = {v_r: vdot_r, omega_r: omegadot_r, vdot_r: vddot_r}
    hd = [sum(sp.Derivative(sp.Function(n)(*args), a)
              * rate.get(a, sp.Symbol(f"{a.name}dot", real=True)) for a in args)
          for n in ("h1", "h2")]
    return sp.Eq(sp.Matrix(sp.symbols("Xi11 Xi12", real=True)),
                 -sp.Matrix([hd[0] + hd[1], hd[0] - hd[1]]))


@check("eq32-Xi1", claim="(32): Ξ1(S1, S2, y2, z_r, â1, â2) as printed is the Ξ1 of (30), "
                         "i.e. −dx̄2/dt along the closed loop",
       method="chain rule of the chain's x̄2 along Ṡ1 derived from the chain and the plant, "
              "the chain's (15), x2 = S2 + y2 + x̄2 solved from the chain; the printed sum (v = "
              "h1, w = h2, z_r = (v_r, ω_r)) is compared at 3 seeded points with −dx̄2/dt and "
              "with the misprints recognised (a scalar for a component, the v̈_r term omitted); "
              "anything else is refuted", order=32.0)
def check_eq32_Xi1(*, printed: sp.Matrix | None = None, seed: int = 0,
                   chain: Chain | None = None) -> Finding:
    """Ξ1 of (32) against −dx̄2/dt.

    Examples
    --------
    >>> f = check_eq32_Xi1()
    >>> f.verdict.value, 'vddot_r' in f.corrected
    ('misprint', True)
    """
    true = eq30_Xi1(chain=chain)
    printed = eq32_Xi1_printed() if printed is None else sp.Matrix(printed)
    no_vdd = true.subs(vddot_r, 0)
    points = [_point(list(true) + list(printed), seed + k) for k in range(3)]
    cex = {k.name: v for k, v in points[0].items()}
    corrected = ("Ξ1 = −dx̄2/dt = −(ḣ1 + ḣ2, ḣ1 − ḣ2)ᵀ, a 2-vector, with ḣi = ∂hi/∂S1 Ṡ1 + "
                 "∂hi/∂â â̇ + ∂hi/∂v_r v̇_r + ∂hi/∂ω_r ω̇_r + ∂hi/∂v̇_r vddot_r (h2 depends on "
                 "v̇_r through α1); so Ξ1 also depends on v̇_r, ω̇_r and v̈_r (vddot_r), which "
                 "must be bounded for p1 to exist")
    misprint = dict(corrected=corrected, corrected_expr=_xi1_corrected_expr())
    if printed.shape == true.shape:
        if _same(sp.Matrix(printed), true, points):
            f = matrix_identity(printed, true, seed=seed)
            if f.verdict == Verdict.HOLDS:
                return Finding(Verdict.HOLDS, "the given Ξ1 equals −dx̄2/dt (difference "
                                              "simplifies to 0)")
            return f
        if _same(sp.Matrix(printed), no_vdd, points):
            return Finding(Verdict.MISPRINT, "the given Ξ1 is −dx̄2/dt without the v̈_r terms "
                           "−∂x̄2/∂v̇_r · v̈_r (agreement at 3 seeded points); it differs from "
                           "−dx̄2/dt at the counterexample", counterexample=cex,
                           refutes=differs_at(printed, true), **misprint)
        return Finding(Verdict.REFUTED, "the given Ξ1 is neither −dx̄2/dt nor a recognised "
                       "misprint of it (v̈_r terms omitted); it differs from −dx̄2/dt at the "
                       "counterexample (seed {seed})".format(seed=seed), counterexample=cex,
                       refutes=differs_at(printed, true))
    if printed.shape != (1, 1):
        return Finding(Verdict.REFUTED, f"(30) needs a vector Ξ1 ∈ R², the given Ξ1 has shape "
                       f"{printed.shape}", counterexample={}, refutes=lambda point: True)
    pt = points[0]
    readings = [(i, full) for i in (0, 1) for full in (True, False)
                if _same(printed[0], (true if full else no_vdd)[i], points)]
    vals = [evaluate(e, pt) for e in (printed[0], true[0], true[1])]
    if not readings:
        return Finding(
            Verdict.REFUTED,
            f"(30) needs a vector Ξ1 ∈ R²; the given scalar matches neither component of "
            f"−dx̄2/dt, with or without its v̈_r term (3 seeded points). At the counterexample: "
            f"given {vals[0]:.6g}, true components {vals[1]:.6g}, {vals[2]:.6g}",
            counterexample=cex, refutes=differs_at(printed[0], true[0]))
    i, full = readings[0]
    miss = evaluate(true[i] - no_vdd[i], pt)
    return Finding(
        Verdict.MISPRINT,
        f"(30) needs a vector Ξ1 ∈ R² but (32) prints a scalar {printed.shape}; it equals "
        f"component {i + 1} of −dx̄2/dt" + ("" if full else " without its term "
        + ("−∂(h1 + h2)/∂v̇_r" if i == 0 else "−∂(h1 − h2)/∂v̇_r") + " · v̈_r")
        + f" (3 seeded points). At the counterexample: printed {vals[0]:.6g}, true components "
        f"{vals[1]:.6g}, {vals[2]:.6g}" + ("" if full else f"; the missing term {miss:.6g}")
        + ". The argument list of Ξ1 also omits v̇_r, ω̇_r, v̈_r",
        counterexample=cex, refutes=differs_at(printed[0], true[i]), **misprint)


@check("eq32-Xi2", claim="(32): Ξ2 as printed, k4 Ṡ2 + (â̇3Φ1Φ1ᵀS2 + ...)/(2δ2²), is the Ξ2 of "
                         "(31), i.e. −dx̄3/dt with x̄3 of (21)",
       method="chain rule of the chain's x̄3 in x2, ẋ2f, S2, â3; printed − derived must be a "
              "gains-only multiple of the product-rule group (a misprint of its coefficient, "
              "named by the gain relation that removes it); anything else is refuted",
       order=32.1)
def check_eq32_Xi2(*, printed: sp.Matrix | None = None, chain: Chain | None = None,
                   seed: int = 0) -> Finding:
    """Ξ2 of (32) against −dx̄3/dt.

    Examples
    --------
    >>> f = check_eq32_Xi2()
    >>> f.verdict.value, f.condition, f.condition_expr
    ('misprint', 'printed = derived only if delta1 = delta2', Eq(delta2, delta1))
    """
    true = eq31_Xi2(chain=chain)
    printed = eq32_Xi2_printed() if printed is None else sp.Matrix(printed)
    if printed.shape != true.shape:
        return Finding(Verdict.REFUTED, f"shapes differ: {printed.shape} vs {true.shape}",
                       counterexample={}, refutes=lambda point: True)
    diff = printed - true
    group = true.subs(k4, 0)                       # (â3 Φ1Φ1ᵀS2)˙ times its coefficient
    if all(sp.expand(e) == 0 for e in diff):
        return Finding(Verdict.HOLDS, "printed Ξ2 − (−dx̄3/dt) expands to 0")
    rng = np.random.default_rng(seed)
    states = sorted(set().union(*(e.free_symbols for e in list(diff) + list(group)))
                    - {delta1, delta2, k4}, key=lambda x: x.name)
    pts = [{x: sp.Rational(int(rng.integers(-9, 10)), int(rng.integers(1, 6))) for x in states}
           for _ in range(3)]
    ratios = {sp.factor(sp.cancel(diff[i].subs(pt) / group[i].subs(pt)))
              for pt in pts for i in range(2) if group[i].subs(pt) != 0}
    npt = _point(list(diff), seed)
    cex = {k.name: v for k, v in npt.items()}
    refutes = differs_at(printed, true)
    phi = eq19_Phi1()
    coeff = sp.cancel((-resolve_chain(chain)[xbar31] - k4 * S21)
                      / (ahat3 * (phi * phi.T * sp.Matrix([S21, S22]))[0]))
    corrected_expr = sp.Eq(sp.Symbol("xi2_group_coefficient"), coeff)
    if len(ratios) == 1 and not (c := ratios.pop()).free_symbols - {delta1, delta2, k4}:
        zeros = [z for z in sp.solve(c, delta2) if z.is_positive is not False]
        cond = " or ".join(f"delta2 = {fmt(z)}" for z in zeros)
        return Finding(
            Verdict.MISPRINT,
            f"printed − derived = ({fmt(c)}) × {fmt(coeff)} (â3 Φ1Φ1ᵀS2)˙ (the product-rule "
            "group of −dx̄3/dt), exactly at 3 seeded rational points: the group's coefficient "
            "is wrong" + (": (32) divides by 2δ2² where x̄3 of (21) has 2δ1²" if zeros else "")
            + ". Ξ2 also depends on â1, â2, v̇_r, v̈_r through ẋ2f and on τ2 (Φ̇1 contains "
            "ẍ2f = (y2/τ2 − Ξ1)/τ2), so p2 grows as τ2 shrinks and τ3 must be chosen after τ2",
            condition=("printed = derived only if " + cond.replace("delta2 = delta1",
                                                                  "delta1 = delta2"))
            if zeros else None,
            condition_expr=sp.Or(*[sp.Eq(delta2, z) for z in zeros]) if zeros else None,
            corrected="Ξ2 = k4 Ṡ2 + (â̇3 Φ1Φ1ᵀS2 + â3 Φ̇1Φ1ᵀS2 + â3 Φ1Φ̇1ᵀS2 + â3 Φ1Φ1ᵀṠ2)"
                      f"·{fmt(coeff)}", corrected_expr=corrected_expr,
            counterexample=cex, refutes=refutes)
    return Finding(
        Verdict.REFUTED,
        "printed Ξ2 − (−dx̄3/dt) is not a gains-only multiple of the product-rule group (ratios "
        f"at 3 seeded rational points: {', '.join(fmt(r) for r in sorted(ratios, key=str)[:3])}"
        "): not a misprint of the coefficient; it differs at the counterexample",
        counterexample=cex, refutes=refutes)
