"""Virtual controls: x̄2 of (14) with h1, h2, α2, and x̄3 of (21).

α2 of (14) is the integral ∫₀¹ cos(−arctan(k1 S12 v_r) + η S13) dη.  Its closed
form is

    α2 = [sin(S13 − φ) + sin φ] / S13 = sinc(S13/2) · cos(S13/2 − φ)
       = sinc(S13/2) · (cos(S13/2) + a sin(S13/2)) / √(1 + a²),
    φ = arctan a,  a = k1 S12 v_r,

by the sum-to-product identity and cos φ = 1/√(1+a²), sin φ = a/√(1+a²).
The last form has no division by S13: SymPy's ``sinc`` is entire
(sinc(0) = 1) and the CasADi translator evaluates it with a Taylor branch near
zero, so α2 is finite, exact in the limit S13 → 0 and smooth for automatic
differentiation; it needs one sine–cosine pair of S13/2 and no arctangent.

Examples
--------
>>> import sympy as sp
>>> from dsclab.symbolic.virtual_control import eq14_alpha2
>>> from dsclab.symbolic.signals import S13
>>> sp.simplify(eq14_alpha2().subs(S13, 0))
1/sqrt(S12**2*k1**2*v_r**2 + 1)
"""

from __future__ import annotations

import sympy as sp

from .checking import Finding, Verdict, check, evaluate, fmt, identity, inequality
from .error_surfaces import eq13_heading_gain
from .regressors import eq19_Phi1
from .section4 import SECTION4_GAINS, SECTION4_VR_MAX
from .signals import (S11, S12, S13, S21, S22, Sb13, alpha1, alpha2, h1, h2)
from .symbols import (ahat1, ahat2, ahat3, delta1, k1, k2, k3, k4, omega_r,
                      v_r)

__all__ = [
    "eq14_alpha2", "eq14_alpha2_integral", "eq14_h1", "eq14_h2", "eq14_xbar2",
    "eq21_xbar3", "eta", "REMARK4_PSI", "check_eq14_alpha2", "check_eq36_sin", "check_eq14_h2",
    "check_remark4", "SECTION4_POINT", "h2_zero_set",
]

#: Integration variable of α2 in (14).
eta = sp.Symbol("eta", real=True)


def eq14_alpha2_integral() -> sp.Integral:
    """α2 as printed in (14): ∫₀¹ cos(−arctan(k1 S12 v_r) + η S13) dη (unevaluated).

    Examples
    --------
    >>> isinstance(eq14_alpha2_integral(), sp.Integral)
    True
    """
    return sp.Integral(sp.cos(-sp.atan(k1 * S12 * v_r) + eta * S13), (eta, 0, 1))


def eq14_alpha2() -> sp.Expr:
    """α2 of (14) in closed form, sinc(S13/2) (cos(S13/2) + a sin(S13/2)) / √(1 + a²), a = k1 S12 v_r.

    Examples
    --------
    >>> eq14_alpha2().has(sp.sinc), eq14_alpha2().has(sp.atan)
    (True, False)
    """
    a = k1 * S12 * v_r
    half = S13 / 2
    return sp.sinc(half) * (sp.cos(half) + a * sp.sin(half)) / sp.sqrt(1 + a**2)


def eq14_h1() -> sp.Expr:
    """h1 = â1 v_r cos S̄13 + k2 S11 + ½ (k1 v_r)⁴ S11³, (14).

    Examples
    --------
    >>> eq14_h1().has(ahat1)
    True
    """
    return ahat1 * v_r * sp.cos(Sb13) + k2 * S11 + sp.Rational(1, 2) * (k1 * v_r)**4 * S11**3


def eq14_h2() -> sp.Expr:
    """h2 = (1 + k1 v_r S11/(1 + (k1 S12 v_r)²))⁻¹ (â1 α2 v_r S12 + â2 (ω_r + α1) + k3 S13 + ½ S13³), (14).

    Examples
    --------
    >>> eq14_h2().has(alpha2)
    True
    """
    return (ahat1 * alpha2 * v_r * S12 + ahat2 * (omega_r + alpha1) + k3 * S13
            + sp.Rational(1, 2) * S13**3) / eq13_heading_gain()


def eq14_xbar2() -> sp.Matrix:
    """x̄2 = (h1 + h2, h1 − h2), (14).

    Examples
    --------
    >>> eq14_xbar2()[1]
    h1 - h2
    """
    return sp.Matrix([h1 + h2, h1 - h2])


def eq21_xbar3() -> sp.Matrix:
    """x̄3 = −k4 S2 − â3 Φ1 Φ1ᵀ S2 / (2 δ1²), (21).

    Examples
    --------
    >>> eq21_xbar3().shape
    (2, 1)
    """
    S2 = sp.Matrix([S21, S22])
    Phi1 = eq19_Phi1()
    return -k4 * S2 - ahat3 * Phi1 * Phi1.T * S2 / (2 * delta1**2)


# --- checks ------------------------------------------------------------------

#: Section IV's k1, k2, k3 and largest reference speed v_r (m/s), exact, by symbol: the
#: operating range where counterexamples are placed first (:mod:`~dsclab.symbolic.section4`).
SECTION4_POINT = {**{s: sp.nsimplify(SECTION4_GAINS[s.name]) for s in (k1, k2, k3)},
                  v_r: sp.nsimplify(SECTION4_VR_MAX)}


def _sinc_as_ratio(expr: sp.Expr) -> sp.Expr:
    return expr.replace(sp.sinc, lambda x: sp.sin(x) / x)


@check("eq14-alpha2", claim="α2 of (14), ∫₀¹ cos(−arctan(k1 S12 v_r) + η S13) dη, equals "
                            "dsclab's closed form sinc(S13/2)(cos(S13/2) + a sin(S13/2))/√(1+a²), "
                            "a = k1 S12 v_r, including S13 = 0",
       method="integrate symbolically (both branches of the Piecewise), expand_trig and cancel",
       order=14.1)
def check_eq14_alpha2(*, closed_form: sp.Expr | None = None) -> Finding:
    """The closed form of α2 used by every numeric back end, against (14).

    Examples
    --------
    >>> check_eq14_alpha2().verdict.value
    'holds'
    """
    closed = eq14_alpha2() if closed_form is None else closed_form
    integral = eq14_alpha2_integral().doit()
    pieces = integral.args if isinstance(integral, sp.Piecewise) else ((integral, sp.true),)
    for expr, cond in pieces:
        at_zero = isinstance(integral, sp.Piecewise) and bool(cond.subs(S13, 0))
        target = closed.subs(S13, 0) if at_zero else closed
        f = identity(_sinc_as_ratio(target), expr, what=f"closed form − integral where {cond}")
        if f.verdict != Verdict.HOLDS:
            return f
    return Finding(Verdict.HOLDS, "∫₀¹ cos(−φ + ηS13) dη = (sin(S13 − φ) + sin φ)/S13 "
                                  "(S13 ≠ 0), cos φ (S13 = 0); both branches equal the closed "
                                  "form after expand_trig")


@check("eq36-sin", claim="sin S̄13 = −sin(arctan(k1 S12 v_r)) + S13 α2, the identity the proof "
                         "of (36) starts from", method="S̄13 = S13 − arctan(k1 S12 v_r) from (12), "
                                                       "α2 in closed form; expand_trig and cancel",
       order=35.9)
def check_eq36_sin(*, rhs: sp.Expr | None = None) -> Finding:
    """The sine identity used for (36).

    Examples
    --------
    >>> check_eq36_sin().verdict.value
    'holds'
    """
    phi = sp.atan(k1 * S12 * v_r)
    rhs = (-sp.sin(phi) + S13 * eq14_alpha2()) if rhs is None else rhs
    lhs = sp.sin(S13 - phi)          # S̄13 by (12)
    return identity(_sinc_as_ratio(lhs), _sinc_as_ratio(rhs), what="sin S̄13 − (−sin φ + S13 α2)")


def h2_zero_set(gain: sp.Expr) -> list[sp.Expr]:
    """The values of S11 (not provably non-real) where the heading gain of (13) vanishes.

    Examples
    --------
    >>> from dsclab.symbolic.error_surfaces import eq13_heading_gain
    >>> h2_zero_set(eq13_heading_gain())
    [-S12**2*k1*v_r - 1/(k1*v_r)]
    """
    return [z for z in sp.solve(sp.together(gain).as_numer_denom()[0], S11)
            if z.is_real is not False and not z.has(sp.I)]


def _positive(expr: sp.Expr) -> bool:
    """Whether ``expr`` is manifestly positive once factored (assumptions of its symbols)."""
    return bool(sp.factor(sp.cancel(expr)).is_positive)


@check("eq14-h2", claim="h2 of (14) is well defined: its denominator 1 + k1 v_r S11/(1 + (k1 S12 "
                        "v_r)²) does not vanish",
       method="solve the denominator for S11; its sign on each side of the zero is proved by "
              "substituting S11 = zero ± t (t > 0), and the side that holds S11 = 0 is the "
              "condition; candidate sufficient conditions are kept only when proved the same "
              "way", order=14.2)
def check_eq14_h2(*, gain: sp.Expr | None = None) -> Finding:
    """Where the denominator of h2 vanishes.

    Examples
    --------
    >>> f = check_eq14_h2()
    >>> f.verdict.value, f.counterexample['v_r'], f.condition.split(' along')[0]
    ('holds if', 0.5, 'S11 > -S12**2*k1*v_r - 1/(k1*v_r)')
    """
    gain = eq13_heading_gain() if gain is None else gain
    zeros = h2_zero_set(gain)
    if not zeros:
        return Finding(Verdict.HOLDS, f"{fmt(gain)} has no real zero in S11 (it is "
                                      f"{fmt(sp.simplify(gain.subs(S11, 0)))} at S11 = 0)")
    others = sorted(gain.free_symbols - {S11}, key=lambda s: s.name)
    # the zero in the Section IV operating range: the printed gains, v_r at its maximum 0.5
    pt = {s: float(SECTION4_POINT.get(s, 0.0 if s == S12 else 1.0)) for s in others}
    z = sp.simplify(zeros[0])
    try:                                   # the zero at a plain point: the denominator is 0
        cex = {**{s.name: v for s, v in pt.items()}, "S11": float(z.subs(pt))}
    except TypeError:                      # not real there
        cex = None
    at0 = sp.simplify(gain.subs(S11, 0))
    t = sp.Dummy("t", positive=True)
    u = sp.Dummy("u", positive=True)

    def sign_on(e):                      # +1 / −1 when manifest, else 0
        return 1 if _positive(e) else (-1 if _positive(-e) else 0)
    above = sign_on(gain.subs(S11, z + t)) if len(zeros) == 1 else 0
    below = sign_on(gain.subs(S11, z - t)) if len(zeros) == 1 else 0
    word = {1: "positive", -1: "negative"}
    if above and above == below:
        sgn, region = above, f"S11 != {fmt(z)}"
        region_expr = sp.Ne(S11, z)
        side = f"{word[sgn]} on both sides of it"
    elif above and below:
        # the side that holds S11 = 0 when the zero's sign is manifest, else the positive one
        up = True if z.is_negative else False if z.is_positive else above > 0
        sgn = above if up else below
        region = f"S11 {'>' if up else '<'} {fmt(z)}"
        region_expr = (sp.Gt if up else sp.Lt)(S11, z)
        side = (f"{word[sgn]} for {'larger' if up else 'smaller'} S11, {word[-sgn]} for "
                f"{'smaller' if up else 'larger'} S11 (proved at S11 = zero ± t, t > 0)")
    else:
        sgn, region = 1, f"{fmt(gain)} > 0"
        region_expr = sp.Gt(gain, 0)
        side = "of no proved sign on either side of it"
    # sufficient conditions, each proved to keep that sign for every other variable:
    # |S11| < |zero at S12 = 0| (S11 = b (u − 1)/(u + 1), u > 0, covers (−b, b)), S11 ≥ 0, S11 ≤ 0
    sufficient = []
    b = sp.simplify(sp.Abs(z.subs(S12, 0))) if len(zeros) == 1 else None
    if b is not None and b.is_positive and _positive(sgn * gain.subs(S11, b * (u - 1) / (u + 1))):
        sufficient.append(f"|S11| < {fmt(b)}")
    for text, s11 in (("S11 ≥ 0", t), ("S11 ≤ 0", -t)):
        if _positive(sgn * gain.subs(S11, s11)) and _positive(sgn * gain.subs(S11, 0)):
            sufficient.append(text)
    return Finding(
        Verdict.HOLDS_IF,
        f"the denominator {fmt(gain)} vanishes exactly at S11 = {fmt(z)}"
        + (f" (and {len(zeros) - 1} other real zero(s))" if len(zeros) > 1 else "")
        + f"; it is {side}, and {fmt(at0)} at S11 = 0"
        + (f"; counterexample in the Section IV operating range (k1 = 3, v_r = 0.5 m/s, "
           f"S12 = 0): S11 = {cex['S11']:.6g}" if cex else ""),
        condition=f"{region} along the trajectory"
        + (f"; sufficient (each proved to keep it {word.get(sgn)} for every S12): "
           + " or ".join(sufficient) if sufficient else ""),
        condition_expr=region_expr, counterexample=cex, refutes=_vanishes(gain))


def _vanishes(expr: sp.Expr, *, atol: float = 1e-9):
    """``point → bool``: whether ``expr`` is 0 (within atol) at a point (names → values)."""
    names = {x.name: x for x in expr.free_symbols}

    def refutes(point) -> bool:
        if not set(names) <= set(point):
            return False
        return abs(evaluate(expr, {names[n]: float(point[n]) for n in names})) <= atol
    return refutes


#: Remark 4's set Ψ(k1, k2, k3), as the quantity that must be < 1.
REMARK4_PSI = k1 * k2 * k3 * sp.Abs(S11)


@check("remark4", claim="Remark 4: on Ψ(k1, k2, k3) = {k1 k2 k3 |S11| < 1} the function h2 of "
                        "(14) is well defined, and Ω1 ⊂ Ψ ⊂ Ω",
       method="evaluate Ψ's defining quantity on the zero set of h2's denominator; search "
              "(seeded random + local minimisation) for a zero of the denominator inside Ψ",
       order=39.4)
def check_remark4(*, psi: sp.Expr | None = None) -> Finding:
    """Remark 4 against the zero set of h2's denominator.

    Parameters
    ----------
    psi
        The quantity that Ψ requires to be < 1 (default ``k1 k2 k3 |S11|``).

    Examples
    --------
    >>> f = check_remark4()
    >>> f.verdict.value, sorted(f.counterexample)
    ('refuted', ['S11', 'S12', 'k1', 'k2', 'k3', 'v_r'])
    """
    psi = REMARK4_PSI if psi is None else psi
    zero = sp.simplify(h2_zero_set(eq13_heading_gain())[0])
    on_zero = sp.simplify(psi.subs(S11, zero))          # Ψ's quantity where h2 blows up
    slack = sp.simplify(on_zero - 1)                     # must be ≥ 0 for Ψ to avoid the zero
    f = inequality(slack, certificate=[slack] if slack.is_nonnegative else None,
                   what="Ψ quantity − 1 on the zero set")
    if f.verdict == Verdict.HOLDS:
        return Finding(Verdict.HOLDS, f"on the zero set S11 = {fmt(zero)} the quantity "
                                      f"{fmt(psi)} = {fmt(on_zero)} ≥ 1, so Ψ excludes it")
    if f.verdict == Verdict.NUMERIC_ONLY:
        return f
    # with the paper's gains and v_r ≤ 0.5 (Section IV): is the zero set outside Ψ?
    paper = {k: sp.nsimplify(v) for k, v in SECTION4_POINT.items() if k in (k1, k2, k3)}
    vmax = SECTION4_POINT[v_r]
    worst = sp.simplify(on_zero.subs(paper).subs({S12: 0, v_r: vmax}))   # smallest on the set
    paper_ok = bool(worst >= 1) and bool(sp.diff(on_zero.subs(paper).subs(S12, 0), v_r)
                                         .subs(v_r, vmax) <= 0)
    # a clean point at v_r = 0.5, S12 = 0 with the paper's k1, k2 and k3 lowered until the
    # zero S11 = −1/(k1 v_r) lies inside Ψ (quantity 1/2)
    k3s = [z for z in sp.solve(sp.Eq(on_zero.subs({k1: paper[k1], k2: paper[k2], S12: 0,
                                                   v_r: vmax}), sp.Rational(1, 2)), k3)
           if z.is_positive]
    k3_new = sp.nsimplify(k3s[0]) if k3s else paper[k3]
    pt = {k1: paper[k1], k2: paper[k2], k3: k3_new, S12: 0, v_r: vmax,
          S11: -1 / (paper[k1] * vmax)}
    cex = {s.name: float(v) for s, v in pt.items()}
    inside = psi.subs(pt)
    g = eq13_heading_gain().subs(pt)
    in_range = bool(inside < 1) and g == 0
    if not in_range:                  # the clean point does not apply to this Ψ: the search's
        cex = f.counterexample
    refutes = _inside_on_zero(psi)
    return Finding(
        Verdict.REFUTED,
        f"h2's denominator vanishes at S11 = {fmt(zero)}, where Ψ's quantity is {fmt(on_zero)}: "
        f"this is < 1 whenever v_r > k2 k3 (1 + (k1 S12 v_r)²). With the paper's gains "
        f"(k1, k2, k3) = (3, 3, 2) and v_r ≤ 0.5 m/s no counterexample exists: on the zero set "
        f"the quantity is ≥ {fmt(worst)} (at S12 = 0, v_r = 0.5){'' if paper_ok else ' (not proved)'}"
        + (f". Counterexample at v_r = 0.5 m/s (the reference's maximum) with k3 = {k3_new} "
           f"instead of the paper's 2 (k1 = 3, k2 = 3 as printed): S12 = 0, S11 = "
           f"{fmt(pt[S11])}: k1 k2 k3 |S11| = {inside} < 1 and the denominator is {g}"
           if in_range else "; the counterexample is the search's")
        + ". Ψ does not involve v_r, so it cannot control k1 v_r S11. Also "
        "Ψ is unbounded in S12, S13, â1, â2 (e.g. S11 = 0, S12 → ∞) while Ω = {V ≤ μ} is "
        "bounded, so Ψ ⊂ Ω cannot hold. A set that works: {k1 ‖v_r‖∞ |S11| < 1} (see eq14-h2)",
        corrected="Ψ = {k1 ‖v_r‖∞ |S11| < 1}",
        corrected_expr=sp.Lt(k1 * v_r * sp.Abs(S11), 1),
        counterexample=cex, refutes=refutes)


def _inside_on_zero(psi: sp.Expr):
    """``point → bool``: the point lies in Ψ (quantity < 1) and h2's denominator vanishes."""
    inside, zero = sp.Lt(psi, 1), _vanishes(eq13_heading_gain())

    def refutes(point) -> bool:
        names = {x.name: x for x in psi.free_symbols}
        if not set(names) <= set(point) or not zero(point):
            return False
        return bool(inside.subs({names[n]: float(point[n]) for n in names}))
    return refutes
