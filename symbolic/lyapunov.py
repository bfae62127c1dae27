"""The Lyapunov functions (33)–(35) and the derivative of V1, (36).

V = V1 + V2 (33) with

    V1 = S11²/(2r) + S12²/(2r) + R S13²/(2r) + ã1²/(2γ1) + ã2²/(2γ2),          (34)
    V2 = ½ (S2ᵀ (M⁻¹NK_T)⁻¹ S2 + S3ᵀ L_a S3 + y2ᵀy2 + y3ᵀy3 + ã3²/γ3 + ã4²/γ4),  (35)

ã_j = a_j − â_j, a1 = 1/r, a2 = R/r, a3 = ‖W1‖², a4 = ‖W2‖².  The checks
differentiate them along the closed loop and compare with the paper's lines; (35)'s
positive definiteness and (37)–(38) are checked in :mod:`dsclab.symbolic.lyapunov_v2`.

Examples
--------
>>> from dsclab.symbolic.lyapunov import eq34_V1
>>> eq34_V1().has(gamma1)
True
"""

from __future__ import annotations

from functools import lru_cache
from typing import Mapping

import numpy as np
import sympy as sp

from . import signals as sg
from .adaptation import remark6_leakage
from .checking import (differs_at, Finding, Verdict, check, identity, is_zero,
                       sample_point)
from .closed_loop import (assemble, chain_map, closed_loop_rates, eq11_derived, eq13_derived,
                          state_in_errors, surface_inverse, total_derivative)
from .error_surfaces import eq13_heading_gain
from .signals import (S11, S12, S13, S21, S22, S31, S32, Sb13, alpha1, alpha2, y21, y22, y31, y32)
from .symbols import (X2, X3, R, ahat1, ahat2, ahat3, ahat4, gamma1,
                      gamma2, gamma3, gamma4, k1, k2, k3, l_a1, l_a2, m11,
                      m12, omega_r, r, sigma1, sigma2, v_r, x21, x22)

__all__ = [
    "a1", "a2", "a3", "a4", "unknown_constants", "eq34_V1", "eq35_V2", "eq36_V1dot_printed", "check_eq36",
    "ERRORS", "resolve", "in_errors", "plant_P", "eq36_V1dot_derived", "with_chain_x2",
    "compare",
]

#: The unknown constants: a1 = 1/r, a2 = R/r (14); a3 = ‖W1‖² (22), a4 = ‖W2‖² (27) as symbols.
a1, a2 = 1 / r, R / r
a3, a4 = sp.symbols("a3 a4", positive=True)
Xi1 = sp.Matrix(sp.symbols("Xi11 Xi12", real=True))
Xi2 = sp.Matrix(sp.symbols("Xi21 Xi22", real=True))
_S2 = sp.Matrix([S21, S22])
_S3 = sp.Matrix([S31, S32])
_y2 = sp.Matrix([y21, y22])
_y3 = sp.Matrix([y31, y32])


def unknown_constants(physical: Mapping[sp.Symbol, float]) -> dict[sp.Symbol, float]:
    """a1 = 1/r, a2 = R/r, a3 = ‖W1‖², a4 = ‖W2‖² (W1, W2 of (19), (20)) at physical values.

    Examples
    --------
    >>> from dsclab.symbolic.section4 import SECTION4_PHYSICAL
    >>> from dsclab.symbolic.symbols import PHYSICAL
    >>> v = unknown_constants({p: SECTION4_PHYSICAL[p.name] for p in PHYSICAL})
    >>> round(v[a2], 6), round(v[a4], 4)
    (5.0, 15.6346)
    """
    from .regressors import eq19_W1, eq20_W2
    phys = dict(physical)
    return {a1: float(a1.subs(phys)), a2: float(a2.subs(phys)),
            a3: float(sum(w**2 for w in eq19_W1()).subs(phys)),
            a4: float(sum(w**2 for w in eq20_W2()).subs(phys))}


def _dot(a: sp.Matrix, b: sp.Matrix) -> sp.Expr:
    return (a.T * b)[0, 0]


# --- the closed loop as the simulator assembles it ----------------------------------------

#: The error signals a derivation keeps as symbols when it substitutes the chain.
ERRORS = (S11, S12, Sb13, S13, S21, S22, S31, S32)
#: The filter rates in which Φ1 of (19) and Φ2 of (20) are written.
FILTER_RATES = (sg.x2fdot1, sg.x2fdot2, sg.x3fdot1, sg.x3fdot2)
_T = sp.Symbol("T_half", real=True)        # S13 = 2T: sinc(S13/2) and sin S13 in one angle
_LAW_SIGNALS = (sg.ahat1dot, sg.ahat2dot, sg.ahat3dot, sg.ahat4dot)


def resolve(adaptation: str = "sigma", chain: Mapping | None = None) -> dict | None:
    """The chain a check reads: ``chain`` if given, else the simulator's chain for ``adaptation``.

    None stands for the σ-modification chain ``chain_map()``, so that the functions of
    :mod:`~dsclab.symbolic.closed_loop` reuse the pieces they cached for it (a dict would be
    a new cache key); other kinds give ``chain_map(adaptation)``.

    Examples
    --------
    >>> resolve() is None, resolve("e-mod")[sg.S21]
    (True, x21 - x2f1)
    """
    if chain is not None:
        return dict(chain)
    return None if adaptation == "sigma" else chain_map(adaptation)


def in_errors(expr, *, chain: Mapping | None = None, keep=ERRORS):
    """``expr`` with the chain substituted down to ``keep``, and S̄13 by the chain's (12).

    Examples
    --------
    >>> in_errors(sg.xbar21 - sg.xbar22, keep=ERRORS + (sg.h1, sg.h2))
    2*h2
    """
    expr = assemble(expr, chain=chain, keep=keep)
    return expr.subs(Sb13, surface_inverse(chain=chain)[Sb13])


def _laws(chain: Mapping | None) -> list:
    """The chain's â̇1..â̇4; a projection law on its branch where the projection is inactive."""
    cm = chain_map() if chain is None else chain
    return [cm[s].args[-1][0] if isinstance(cm[s], sp.Piecewise) else cm[s] for s in _LAW_SIGNALS]


def _leakage(adaptation: str, laws: tuple[int, ...]) -> sp.Expr:
    """Σ ã_j ℓ_j/γ_j over ``laws``: what −ã_j â̇_j/γ_j leaves beside −ã_j τ_j (σ_j ã_j â_j for σ)."""
    leak = remark6_leakage(adaptation)
    at = (a1 - ahat1, a2 - ahat2, a3 - ahat3, a4 - ahat4)
    gam = (gamma1, gamma2, gamma3, gamma4)
    return sp.Add(*[at[j] * leak[j] / gam[j] for j in laws])


def _ratio(expr):
    return sp.sympify(expr).replace(sp.sinc, lambda x: sp.sin(x) / x)


def compare(lhs, rhs, *, what: str = "lhs − rhs", trials: int = 8, seed: int = 0) -> Finding:
    """``lhs = rhs``: a seeded float screen first (refuted, with the point), then symbolically.

    The symbolic step writes S13 = 2T so that sinc(S13/2) of α2 and sin S13 share one angle.

    Examples
    --------
    >>> compare(sp.sin(S13), 2 * sp.sin(S13 / 2) * sp.cos(S13 / 2)).verdict.value
    'holds'
    >>> compare(S11, S12).verdict.value
    'refuted'
    """
    lhs, rhs = sp.sympify(lhs), sp.sympify(rhs)
    diff = _ratio(lhs - rhs)
    syms = sorted(diff.free_symbols, key=lambda s: s.name)
    f = sp.lambdify(syms, [diff, _ratio(lhs), _ratio(rhs)], modules="math")
    rng = np.random.default_rng(seed)
    for _ in range(trials):
        pt = sample_point(syms, rng)
        try:
            d, a, b = (float(v) for v in f(*[pt[s] for s in syms]))
        except (ZeroDivisionError, ValueError, OverflowError, TypeError):
            continue
        if abs(d) > 1e-8 * max(1.0, abs(a) + abs(b)):
            return Finding(Verdict.REFUTED, f"{what} does not vanish: it is {d:.6g} at the "
                           f"counterexample (seed {seed})",
                           counterexample={s.name: v for s, v in pt.items()},
                           refutes=differs_at(lhs, rhs))
    if is_zero(diff.subs(S13, 2 * _T)):
        return Finding(Verdict.HOLDS, f"{what} simplifies to 0")
    return identity(lhs, rhs, what=what, seed=seed)


@lru_cache(maxsize=1)
def plant_P() -> sp.Matrix:
    """(M⁻¹NK_T)⁻¹ of (35), read off the plant: the inverse of ∂ẋ2/∂x3 of ``plant_rhs``.

    M's entries are the symbols m11, m12 (``closed_loop_rates(m11=m11, m12=m12)``).

    Examples
    --------
    >>> plant_P()[0, 1]
    m12/(k_t1*n_1)
    """
    rates = closed_loop_rates(control=False, m11=m11, m12=m12)
    B = sp.Matrix([[sp.diff(rates[a], b) for b in X3] for a in X2])
    return B.inv().applyfunc(lambda e: sp.factor(sp.cancel(e)))


def eq34_V1() -> sp.Expr:
    """V1 of (34).

    Examples
    --------
    >>> eq34_V1().subs({S11: 0, S12: 0, S13: 0, ahat1: a1, ahat2: a2})
    0
    """
    return (S11**2 / (2 * r) + S12**2 / (2 * r) + R * S13**2 / (2 * r)
            + (a1 - ahat1)**2 / (2 * gamma1) + (a2 - ahat2)**2 / (2 * gamma2))


def eq35_V2() -> sp.Expr:
    """V2 of (35), M's entries as the symbols m11, m12.

    Examples
    --------
    >>> eq35_V2().has(a3, a4)
    True
    """
    return sp.Rational(1, 2) * (_dot(_S2, plant_P() * _S2) + _dot(_S3, sp.diag(l_a1, l_a2) * _S3)
                                + _dot(_y2, _y2) + _dot(_y3, _y3)
                                + (a3 - ahat3)**2 / gamma3 + (a4 - ahat4)**2 / gamma4)


def eq36_V1dot_printed() -> tuple[sp.Expr, sp.Expr]:
    """The two lines of (36): V̇1 before and after substituting (14), (15).

    The first line keeps â̇1, â̇2 (the chain's rate signals ``ahat1dot``, ``ahat2dot``);
    the second is the paper's, with the σ-modification laws substituted.

    Examples
    --------
    >>> first, second = eq36_V1dot_printed()
    >>> second.has(k2), first.has(k2)
    (True, False)
    """
    g = eq13_heading_gain()
    phi = sp.atan(k1 * S12 * v_r)
    at1, at2 = a1 - ahat1, a2 - ahat2
    ad = (sg.ahat1dot, sg.ahat2dot)
    first = (S11 * (-(x21 + x22) / 2 + a1 * v_r * sp.cos(Sb13))
             + S13 * (a2 * (omega_r + alpha1) + a1 * v_r * alpha2 * S12 - g * (x21 - x22) / 2)
             - S12 * v_r * sp.sin(phi) / r - at1 * ad[0] / gamma1 - at2 * ad[1] / gamma2)
    second = (-k2 * S11**2 - S12 * v_r * sp.sin(phi) / r - k3 * S13**2
              - sp.Rational(1, 2) * (k1 * v_r)**4 * S11**4 - sp.Rational(1, 2) * S13**4
              + sigma1 * at1 * ahat1 + sigma2 * at2 * ahat2
              - (S21 + S22 + y21 + y22) / 2 * S11
              - g * (S21 - S22 + y21 - y22) / 2 * S13)
    return first, second


@lru_cache(maxsize=16)
def _V1dot(key) -> sp.Expr:
    chain = None if key is None else dict(key)
    dyn = eq11_derived(chain=chain)
    rates = {S11: dyn[0], S12: dyn[1], S13: eq13_derived(chain=chain),
             ahat1: sg.ahat1dot, ahat2: sg.ahat2dot}
    return in_errors(total_derivative(eq34_V1(), rates), chain=chain)


def eq36_V1dot_derived(*, adaptation: str = "sigma", chain: Mapping | None = None) -> sp.Expr:
    """V̇1 of (34) along the closed loop as the simulator assembles it, in the error variables.

    The rates of S11, S12, S13 are the chain's (10), (12) differentiated along the plant
    and (9) (:func:`~dsclab.symbolic.closed_loop.eq11_derived`, ``eq13_derived``), with
    S̄13 by the chain's (12); â̇1, â̇2 are the chain's laws (substituted with the chain).

    Examples
    --------
    >>> eq36_V1dot_derived().has(sigma1), eq36_V1dot_derived().has(Sb13)
    (True, False)
    """
    ch = resolve(adaptation, chain)
    return _V1dot(None if ch is None else tuple(ch.items()))


def with_chain_x2(expr, *, adaptation: str = "sigma", chain: Mapping | None = None) -> sp.Expr:
    """``expr`` with x2 = S2 + y2 + x̄2 (``state_in_errors``) and the chain's â̇1, â̇2, x̄2.

    A projection law is taken on its branch where the projection is inactive.

    Examples
    --------
    >>> with_chain_x2(x21 - x22).has(sg.h2), with_chain_x2(x21 - x22).has(S21)
    (False, True)
    """
    ch = resolve(adaptation, chain)
    st = state_in_errors(chain=ch)
    expr = sp.sympify(expr).subs({x21: st[x21], x22: st[x22]})
    return in_errors(expr.subs(dict(zip(_LAW_SIGNALS, _laws(ch)))), chain=ch)


@check("eq36", claim="(33)–(36): the derivative of V1 (34) along (11)–(15), (17), (28) equals "
                     "both lines of (36) exactly",
       method="chain rule on (34) with the rates of S11, S12, S13 derived from the chain's "
              "(10), (12) along the plant (6) and (9); first line with the chain's α1, α2; "
              "second with x2 = S2 + y2 + x̄2 and â̇1, â̇2 of the chain (controller_chain); "
              "S̄13 = S13 − arctan(k1S12v_r); float screen, then cancel with S13 = 2T",
       order=36.0)
def check_eq36(*, printed: tuple[sp.Expr, sp.Expr] | None = None, adaptation: str = "sigma",
               chain: Mapping | None = None) -> Finding:
    """V̇1 along the simulator's closed loop against (36).

    Parameters
    ----------
    printed
        The two lines of (36) (default :func:`eq36_V1dot_printed`).
    adaptation
        The chain's adaptation kind; for e-modification or projection the σ terms of the
        second line are replaced by that kind's leakage (Remark 6).
    chain
        A chain map to use instead of ``chain_map(adaptation)``.

    Examples
    --------
    >>> check_eq36().verdict.value
    'holds'
    """
    first, second = eq36_V1dot_printed() if printed is None else printed
    ch = resolve(adaptation, chain)
    f1 = compare(eq36_V1dot_derived(chain=ch), in_errors(first, chain=ch),
                 what="V̇1 (chain and plant) − (36, first line)")
    if f1.verdict != Verdict.HOLDS:
        return f1
    if adaptation != "sigma":
        second = second - _leakage("sigma", (0, 1)) + _leakage(adaptation, (0, 1))
    f2 = compare(with_chain_x2(first, chain=ch), in_errors(second, chain=ch),
                 what="(36, first line) with the chain's x2 = S2 + y2 + x̄2, â̇1, â̇2 − (36, "
                      "second line)")
    if f2.verdict != Verdict.HOLDS:
        return f2
    kind = {"sigma": "", "e-mod": " (σ terms read as the e-modification leakage)",
            "projection": " (projection inactive; no leakage)"}[adaptation]
    return Finding(Verdict.HOLDS, "V̇1 along the chain and the plant − (36, first line), and with "
                                  "the chain's x2 = S2 + y2 + x̄2, â̇1, â̇2, − (36, second line)"
                                  + kind + ", cancel to 0")
