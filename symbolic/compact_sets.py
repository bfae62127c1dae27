"""The constants p1, p2 after (38): ‖Ξ1‖ ≤ p1 on A1, ‖Ξ2‖ ≤ p2 on A2.

The proof says: A1, A2 are compact, so the continuous Ξ1, Ξ2 are bounded on
them.  But Ξ1 = −dx̄2/dt contains h2 of (14), whose denominator

    g = 1 + k1 v_r S11 / (1 + (k1 S12 v_r)²)

vanishes on S11 = −(1 + (k1 S12 v_r)²)/(k1 v_r).  A1 (and {V ≤ μ}) contains
that zero set once μ reaches

    μ*(v_r) = min over the zero set of (S11² + S12²)/(2r) = 1/(2 r k1² v_r²)   (S12 = 0),

and, uniformly over t, μ*(v_r,max).  This module derives μ* from the chain's
h2 and checks the claim (:func:`check_eq38_p1p2`).

Examples
--------
>>> threshold().mu_star
1/(2*k1**2*r*v_r**2)
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from . import signals as sg
from .checking import Finding, Verdict, check, evaluate, fmt, inequality
from .closed_loop import chain_map
from .section4 import SECTION4_GAINS, SECTION4_PHYSICAL, SECTION4_VR_MAX
from .signals import S12
from .stability import mu
from .symbols import k1, r, v_r
from .virtual_control import h2_zero_set

__all__ = ["V_R_MAX", "h2_denominator", "Threshold", "threshold", "check_eq38_p1p2",
           "SECTION4"]

#: max_t |v_r(t)|, for the threshold that holds uniformly in t.
V_R_MAX = sp.Symbol("v_r_max", positive=True)
#: Section IV's numbers for the threshold: r = 0.15, k1 = 3, v_r,max = 0.5 (t = 22.5 s).
SECTION4 = {r: sp.nsimplify(SECTION4_PHYSICAL["r"]), k1: sp.nsimplify(SECTION4_GAINS["k1"]),
            V_R_MAX: sp.nsimplify(SECTION4_VR_MAX)}


def h2_denominator() -> sp.Expr:
    """The factor h2 of the chain divides by (the base of its negative power).

    Examples
    --------
    >>> from dsclab.symbolic.signals import S11
    >>> h2_denominator().subs(S11, 0)
    1
    """
    h2 = chain_map()[sg.h2]
    dens = [b for b, e in (f.as_base_exp() for f in sp.Mul.make_args(h2)) if e.is_negative]
    if len(dens) != 1:
        raise ValueError(f"h2 of the chain has {len(dens)} denominators, expected one: {h2}")
    return dens[0]


@dataclass(frozen=True)
class Threshold:
    """The level μ* at which {V ≤ μ} first meets the zero set of h2's denominator.

    Attributes
    ----------
    zero
        S11 on the zero set, as a function of S12, k1, v_r (None: no real zero).
    mu_star
        min of (S11² + S12²)/(2r) on the zero set (None: no real zero).
    argmin
        S12 at the minimum.
    uniform
        ``mu_star`` with v_r → v_r,max.
    certificate
        Evidence that the minimum is at ``argmin``.
    """

    zero: sp.Expr | None
    mu_star: sp.Expr | None
    argmin: sp.Expr | None
    uniform: sp.Expr | None
    certificate: str


def threshold(denominator: sp.Expr | None = None) -> Threshold:
    """μ* for ``denominator`` (default: the chain's, :func:`h2_denominator`).

    Examples
    --------
    >>> threshold().uniform.subs(SECTION4)
    40/27
    """
    g = h2_denominator() if denominator is None else denominator
    zeros = h2_zero_set(g)
    if not zeros:
        return Threshold(None, None, None, None, f"{fmt(g)} has no real zero in S11")
    z = sp.simplify(zeros[0])
    f = (z**2 + S12**2) / (2 * r)              # V ≥ this on the zero set, = with the rest 0
    f0 = sp.simplify(f.subs(S12, 0))
    diff = sp.expand(f - f0)
    terms = list(sp.Add.make_args(diff)) if diff != 0 else []
    fnd = inequality(diff, certificate=terms, what="V on the zero set − its value at S12 = 0")
    if fnd.verdict != Verdict.HOLDS:
        return Threshold(z, None, None, None, fnd.evidence)
    return Threshold(z, f0, sp.Integer(0), f0.subs(v_r, V_R_MAX), fnd.evidence)


@check("eq38-p1p2", claim="after (38): A1, A2 are compact, so there exist p1, p2 with ‖Ξ1‖ ≤ p1 on "
                          "A1 and ‖Ξ2‖ ≤ p2 on A2 (for any μ)",
       method="read h2's denominator from the chain; solve it for S11; minimise V ≥ (S11² + "
              "S12²)/(2r) over the zero set (certificate: V − V(S12 = 0) is a sum of non-negative "
              "monomials), uniformly over t (v_r → v_r,max); the other denominators of Ξ1 are "
              "listed and shown positive or removable", order=38.5)
def check_eq38_p1p2(*, denominator: sp.Expr | None = None) -> Finding:
    """Whether Ξ1 (and Ξ2) are continuous on A1 (A2), so that p1, p2 exist.

    Parameters
    ----------
    denominator
        h2's denominator (default: the chain's).

    Examples
    --------
    >>> f = check_eq38_p1p2()
    >>> f.verdict.value, f.counterexample['S11']
    ('holds if', -0.6666666666666666)
    """
    g = h2_denominator() if denominator is None else denominator
    th = threshold(g)
    if th.zero is None:
        return Finding(Verdict.HOLDS, f"h2's denominator {fmt(g)} has no real zero in S11, so Ξ1, "
                                      "Ξ2 are continuous (smooth compositions, other denominators "
                                      "positive) and bounded on the compact A1, A2")
    if th.mu_star is None:
        return Finding(Verdict.NUMERIC_ONLY, f"the zero set S11 = {fmt(th.zero)} of {fmt(g)}: the "
                                             f"minimum of V on it is not certified ({th.certificate})")
    mu_star, uniform = th.mu_star, th.uniform
    dmu = sp.simplify(sp.diff(mu_star, v_r))
    decreasing = bool(dmu.is_negative)
    # inside: on {V ≤ μ}, |S11| ≤ √(2rμ), so g ≥ 1 − k1 v_r √(2rμ) = 1 − √(μ/μ*) > 0 for μ < μ*
    margin = sp.simplify(k1 * v_r * sp.sqrt(2 * r * mu_star))
    exact = SECTION4
    mu4 = uniform.subs(exact)
    vmax = float(exact[V_R_MAX])
    s11 = float(th.zero.subs({S12: 0, k1: exact[k1], v_r: exact[V_R_MAX]}))
    mu_cex = float(mu4) * 1.001
    cex = {"r": float(exact[r]), "k1": float(exact[k1]), "v_r": vmax, "R": 0.75, "mu": mu_cex,
           "S11": s11, "S12": 0.0, "S13": 0.0}

    def refutes(point) -> bool:
        sub = {s: point[s.name] for s in g.free_symbols if s.name in point}
        den = evaluate(g, {S12: point.get("S12", 0.0), **sub})
        V = (point["S11"]**2 + point.get("S12", 0.0)**2
             + point.get("R", 0.0) * point.get("S13", 0.0)**2) / (2 * point["r"])
        return abs(den) <= 1e-9 and V <= point["mu"]

    den_at = evaluate(g, {s: cex[s.name] for s in g.free_symbols})
    cond = sp.StrictLessThan(mu, uniform)
    return Finding(
        Verdict.HOLDS_IF,
        f"h2's denominator {fmt(g)} vanishes on S11 = {fmt(th.zero)}; there V ≥ (S11² + S12²)/(2r), "
        f"with equality when every other term of V is 0, and {th.certificate}: the smallest V on "
        f"the zero set is μ*(v_r) = {fmt(mu_star)} (at S12 = 0), "
        + ("decreasing in v_r " if decreasing else "not shown monotone in v_r ")
        + f"(dμ*/dv_r = {fmt(dmu)}), so uniformly in t μ* = {fmt(uniform)}. For μ < μ*, |S11| ≤ "
        f"√(2rμ) on A1 and g ≥ 1 − k1v_r√(2rμ) = 1 − √(μ/μ*) > 0 (k1v_r√(2rμ*) = {fmt(margin)}); "
        "Ξ1's other denominators are 1 + (k1S12v_r)² > 0, its square root, R, and S13 from "
        "d sinc/dS13 (removable: sinc is entire), so Ξ1 is continuous on the compact A1 and p1 "
        "exists; Ξ2 contains x2 = S2 + y2 + x̄2 (through Φ1, Ṡ2), hence h2, and needs the same "
        f"μ < μ* for p2. For μ ≥ μ* A1 meets the zero set and Ξ1 is unbounded on A1: no p1. "
        f"Section IV (r = 0.15, k1 = 3, v_r,max = 0.5 at t = 22.5 s): μ* = {mu4} = "
        f"{float(mu4):.6g}. At the counterexample (μ = 1.001 μ*, S11 = {s11:.6g}, the rest of V "
        f"0) V = μ* ≤ μ and the denominator is {den_at:.3g}",
        condition=f"μ < {fmt(uniform)} (= 1/(2 r k1² max_t v_r²); {float(mu4):.6g} for Section "
                  "IV), and A1, A2 compact (V2's S2 block positive definite, eq35)",
        condition_expr=cond, counterexample=cex, refutes=refutes)
