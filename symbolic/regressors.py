"""Regressors Φ1, W1 of (19) and Φ2, W2 of (20).

Examples
--------
>>> from dsclab.symbolic.regressors import eq19_Phi1, eq20_Phi2
>>> eq19_Phi1().shape, eq20_Phi2().shape
((2, 10), (2, 6))
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from functools import lru_cache

import numpy as np
import sympy as sp

from .actuator import L_a
from .checking import (Finding, Verdict, check, evaluate, fmt, inequality, is_zero,
                       matrix_identity)
from .dynamics import eq2_M, eq2_m11, eq2_m12
from .section4 import SECTION4_PHYSICAL
from .sign_conditions import feasibility, implies, physical_M, rearranged, sign_part, solved_for
from .signals import S21, S22, S31, S32, x2fdot1, x2fdot2, x3fdot1, x3fdot2
from .symbols import (PHYSICAL, m11, m12, X2, X3, XC, R, d, d11, d22, d_m1, d_m2, k_e1, k_e2,
                      k_t1, k_t2, l_a1, l_a2, m_c, n1, n2, r, r_a1, r_a2, tau_d1,
                      tau_d2, u1, u2, x21, x22, x2f1, x2f2, x31, x32, x3f1, x3f2)

if TYPE_CHECKING:   # closed_loop imports the chain, which imports this module
    from .closed_loop import Chain

__all__ = [
    "eq19_Phi1", "eq19_W1", "eq20_Phi2", "eq20_W2", "W1_of_disturbance", "check_eq18",
    "check_eq19", "check_eq19_bound", "check_eq25", "check_remark2", "S2_dot", "S3_dot",
]


def eq19_Phi1() -> sp.Matrix:
    """Φ1 (2×10) of (19), in x2 and ẋ2f.

    Examples
    --------
    >>> eq19_Phi1()[0, 8], eq19_Phi1()[1, 9]
    (1, 1)
    """
    w = x21 - x22
    return sp.Matrix([
        [-w * x22, 0, -x21, 0, -x2fdot1, -x2fdot2, 0, 0, 1, 0],
        [0, w * x21, 0, -x22, 0, 0, -x2fdot2, -x2fdot1, 0, 1],
    ])


def eq19_W1(*, m11: sp.Expr | None = None, m12: sp.Expr | None = None) -> sp.Matrix:
    """W1 (10×1) of (19): the unknown constants of the robot dynamics.

    ``m11``, ``m12`` replace the entries of M of (2) (e.g. by the symbols
    ``symbols.m11``, ``symbols.m12`` for checks that hold for every symmetric M).

    Examples
    --------
    >>> eq19_W1()[2]
    d_11/(k_t1*n_1)
    """
    g1, g2 = n1 * k_t1, n2 * k_t2
    c = r**3 * m_c * d / (4 * R**2)
    m11 = eq2_m11() if m11 is None else m11
    m12 = eq2_m12() if m12 is None else m12
    return sp.Matrix([c / g1, c / g2, d11 / g1, d22 / g2, m11 / g1, m12 / g1,
                      m11 / g2, m12 / g2, d_m1 / g1, d_m2 / g2])


def eq20_Phi2() -> sp.Matrix:
    """Φ2 (2×6) of (20), in x3, x2 and ẋ3f.

    Examples
    --------
    >>> eq20_Phi2()[0, 4]
    -x3fdot1
    """
    return sp.Matrix([
        [-x31, 0, -x21, 0, -x3fdot1, 0],
        [0, -x32, 0, -x22, 0, -x3fdot2],
    ])


def eq20_W2() -> sp.Matrix:
    """W2 = (r_a1, r_a2, n1 k_e1, n2 k_e2, l_a1, l_a2)ᵀ, (20).

    Examples
    --------
    >>> eq20_W2()[2]
    k_e1*n_1
    """
    return sp.Matrix([r_a1, r_a2, n1 * k_e1, n2 * k_e2, l_a1, l_a2])


# --- checks ------------------------------------------------------------------

def _gains_matrix() -> sp.Matrix:
    return sp.diag(n1 * k_t1, n2 * k_t2)


@lru_cache(maxsize=16)
def _S2_dot_of(key) -> sp.Matrix:
    from . import closed_loop as cl    # closed_loop imports the chain, which imports this module
    chain = cl.resolve_chain(None if key is None else dict(key))
    rates = cl.closed_loop_rates(chain=chain, control=False, m11=m11, m12=m12)
    rates = {x21: rates[x21], x22: rates[x22], x2f1: x2fdot1, x2f2: x2fdot2}
    return cl.total_derivative(sp.Matrix([chain[S21], chain[S22]]), rates)


def S2_dot(*, chain: Chain | None = None) -> sp.Matrix:
    """Ṡ2: d/dt of the chain's S2 (17) along the plant's x2 rows (M's entries as symbols).

    ẋ2 comes from ``plant_rhs(m11=m11, m12=m12)`` (via ``closed_loop_rates``); the filter
    rate ẋ2f is kept as the chain's rate symbols x2fdot1, x2fdot2, in which Φ1 of (19)
    is written.

    Examples
    --------
    >>> S2_dot()[0].has(x2fdot1), S2_dot()[0].has(m11)
    (True, True)
    """
    return sp.Matrix(_S2_dot_of(None if chain is None else tuple(chain.items())))


@lru_cache(maxsize=16)
def _S3_dot_of(key) -> sp.Matrix:
    from . import closed_loop as cl
    chain = cl.resolve_chain(None if key is None else dict(key))
    rates = cl.closed_loop_rates(chain=chain, control=False)
    rates = {x31: rates[x31], x32: rates[x32], x3f1: x3fdot1, x3f2: x3fdot2}
    return cl.total_derivative(sp.Matrix([chain[S31], chain[S32]]), rates)


def S3_dot(*, chain: Chain | None = None) -> sp.Matrix:
    """Ṡ3: d/dt of the chain's S3 (24) along the plant's x3 rows with u symbolic.

    Examples
    --------
    >>> S3_dot()[0].has(u1), S3_dot()[0].has(x3fdot1)
    (True, True)
    """
    return sp.Matrix(_S3_dot_of(None if chain is None else tuple(chain.items())))


def W1_of_disturbance(**inertia) -> sp.Matrix:
    """W1 of (19) with its last two entries read as −τ_di/(n_i k_ti): the exact factorization.

    Examples
    --------
    >>> W1_of_disturbance()[8]
    -tau_d1/(k_t1*n_1)
    """
    W = eq19_W1(**inertia)
    return sp.Matrix(list(W[:8]) + [-tau_d1 / (n1 * k_t1), -tau_d2 / (n2 * k_t2)])


def _bound_text(sym, value, bound) -> str:
    """Where ``sym = value`` lies with respect to Assumption 1's |sym| ≤ bound, in words."""
    if sp.simplify(value + bound) == 0:
        return f"{sym} at its lower bound −{bound}"
    if sp.simplify(value - bound) == 0:
        return f"{sym} at its upper bound {bound}"
    return f"{sym} = {fmt(value)}, admissible under Assumption 1 only if |{fmt(value)}| ≤ {bound}"


@check("eq19", claim="(18)–(19): (N K_T)⁻¹ M Ṡ2 = Φ1 W1 + x3 exactly, with Φ1, W1 as printed "
                     "in (19)", method="compute (N K_T)⁻¹ M Ṡ2 with Ṡ2 = d/dt of the chain's S2 "
                                       "along the plant's x2 rows (plant_rhs) and subtract "
                                       "Φ1 W1 + x3; solve the remainder for τ_d",
       order=19.0)
def check_eq19(*, Phi1: sp.Matrix | None = None, W1: sp.Matrix | None = None,
               chain: Chain | None = None) -> Finding:
    """The factorization behind (18), and what W1's disturbance entries stand for.

    ``chain`` replaces the simulator's chain (``chain_map()``), to test an assembly mistake.
    The counterexample is the Section IV parameter set with τ_d = 0 (the disturbance's mean).

    Examples
    --------
    >>> f = check_eq19()
    >>> f.verdict.value, f.condition_expr
    ('holds if', Eq(tau_d1, -d_m1) & Eq(tau_d2, -d_m2))
    """
    Phi1 = eq19_Phi1() if Phi1 is None else Phi1
    W1 = eq19_W1(m11=m11, m12=m12) if W1 is None else W1
    lhs = _gains_matrix().inv() * eq2_M(m11=m11, m12=m12) * S2_dot(chain=chain)
    rhs = Phi1 * W1 + sp.Matrix([x31, x32])
    rest = (lhs - rhs).applyfunc(sp.cancel)
    if all(is_zero(e) for e in rest):
        return Finding(Verdict.HOLDS, "(N K_T)⁻¹ M Ṡ2 − Φ1 W1 − x3 simplifies to 0")
    sol = sp.solve(list(rest), [tau_d1, tau_d2], dict=True)
    state = set(X2 + X3 + (x2fdot1, x2fdot2))
    if not (len(sol) == 1 and set(sol[0]) == {tau_d1, tau_d2}
            and not any(v.free_symbols & state for v in sol[0].values())):
        return matrix_identity(lhs, rhs)
    sol = sol[0]
    exact = matrix_identity(lhs, Phi1 * W1_of_disturbance(m11=m11, m12=m12)
                            + sp.Matrix([x31, x32]))
    cond_expr = sp.And(*[sp.Eq(k, sol[k]) for k in (tau_d1, tau_d2)])
    where = "; ".join(_bound_text(k, sol[k], b) for k, b in ((tau_d1, d_m1), (tau_d2, d_m2)))
    general = ("; in general W1's disturbance entries stand for −τ_di/(n_i k_ti), which vary "
               "with time" if exact.verdict == Verdict.HOLDS else
               "; W1 with −τ_di/(n_i k_ti) does not make it exact either "
               f"({exact.verdict.value})")
    # the counterexample: Section IV parameters, τ_d = 0 (mean of the disturbance), any state
    point = {**SECTION4_PHYSICAL, "tau_d1": 0.0, "tau_d2": 0.0}
    rest_names = {x.name: x for e in rest for x in e.free_symbols}
    values = {rest_names[n]: v for n, v in point.items() if n in rest_names}
    state_pt = {x: 0.3 for x in rest_names.values() if x not in values}
    at = [evaluate(physical_M(e), {**values, **state_pt}) for e in rest]
    refutes = _remainder_refutes(rest)
    cex = point if refutes(point) else None
    return Finding(
        Verdict.HOLDS_IF,
        f"remainder (N K_T)⁻¹ M Ṡ2 − Φ1W1 − x3 = {fmt(list(rest))} (Ṡ2 from the chain and "
        f"the plant); with W1's entries 9, 10 read as −τ_di/(n_i k_ti) the identity is "
        f"{exact.verdict.value}; the proof only needs ‖W1(t)‖² ≤ a3 (eq19-bound). "
        + (f"Counterexample in the Section IV operating range (paper parameters, τ_d = 0, the "
           f"disturbance's mean; any state): remainder ({at[0]:.6g}, {at[1]:.6g})"
           if cex else "No counterexample at the Section IV parameters with τ_d = 0"),
        condition=" and ".join(f"{k} = {fmt(sol[k])}" for k in (tau_d1, tau_d2))
        + f" ({where}){general}",
        condition_expr=cond_expr, counterexample=cex, refutes=refutes)


def _remainder_refutes(rest: sp.Matrix):
    """``point → bool``: whether the state-free remainder of (19) is non-zero at the point."""
    rest = sp.Matrix([physical_M(e) for e in rest])

    def refutes(point) -> bool:
        names = {x.name: x for e in rest for x in e.free_symbols}
        if not set(names) <= set(point):
            return False
        vals = [evaluate(e, {names[n]: float(point[n]) for n in names}) for e in rest]
        return any(abs(v) > 1e-12 for v in vals)
    return refutes


@check("eq18", claim="(18): Ṡ2 ≤ M⁻¹ N K_T (Φ1 W1 + x3) componentwise, for every disturbance "
                     "with |τ_di| ≤ d_mi (Assumption 1)",
       method="the slack is linear in τ_d: evaluate it at the four vertices τ_di = ±d_mi, strip "
              "factors positive by assumption or by (2), drop sign conditions implied by the "
              "others, and name what is left (refuted when it fails for every sampled parameter "
              "set)",
       order=18.0)
def check_eq18(*, W1: sp.Matrix | None = None, trials: int = 200, seed: int = 0,
               chain: Chain | None = None) -> Finding:
    """The componentwise reading of the inequality (18).

    M's entries are kept as symbols m11 > 0, m12 during the algebra; the sign
    conditions found are then stated in the physical parameters and searched
    (``trials`` seeded parameter sets) for a set that satisfies them all.

    Examples
    --------
    >>> f = check_eq18()
    >>> f.verdict.value, 'I_c' in f.condition
    ('holds if', True)
    """
    W1 = eq19_W1(m11=m11, m12=m12) if W1 is None else W1
    M = eq2_M(m11=m11, m12=m12)
    slack = (M.inv() * _gains_matrix() * (eq19_Phi1() * W1 + sp.Matrix([x31, x32]))
             - S2_dot(chain=chain)).applyfunc(sp.cancel)
    state = set(X2 + X3 + (x2fdot1, x2fdot2))
    ones = {p.name: 1.0 for p in PHYSICAL}
    found: dict[sp.Expr, tuple[dict, int, sp.Expr]] = {}    # sign condition → (vertex, entry, slack)
    for s1 in (1, -1):
        for s2 in (-1, 1):
            vertex = {tau_d1: s1 * d_m1, tau_d2: s2 * d_m2}
            for i, e in enumerate(slack.subs(vertex).applyfunc(sp.factor)):
                if e.free_symbols & state:
                    return inequality(physical_M(e), what="slack of (18)")
                c = sign_part(e)
                if c.is_nonnegative:
                    continue
                if c.is_negative:          # negative for every admissible parameter value
                    extra = sorted(physical_M(e).free_symbols - set(PHYSICAL), key=str)
                    point = {s: 1.0 for s in (*PHYSICAL, *extra)}
                    tau = {"tau_d1": float(s1), "tau_d2": float(s2)}      # d_m = 1
                    value = evaluate(physical_M(e), point)
                    return Finding(
                        Verdict.REFUTED,
                        f"at the vertex τ_d = ({fmt(vertex[tau_d1])}, {fmt(vertex[tau_d2])}) "
                        f"entry {i + 1} of the slack M⁻¹N K_T(Φ1W1 + x3) − Ṡ2 is {fmt(e)}, "
                        f"whose sign is that of {fmt(c)}: negative for every admissible "
                        f"parameter set (det M > 0 by (2)); at the counterexample (every "
                        f"parameter 1, any state) it is {value:.6g}",
                        counterexample={**{s.name: v for s, v in point.items()}, **tau})
                found.setdefault(c, (vertex, i, e))
    if not found:
        return Finding(Verdict.HOLDS, "the slack is ≥ 0 at every vertex τ_di = ±d_mi, hence "
                                      "(linear in τ_d) for every admissible disturbance")
    conditions = list(found)
    dropped: list[sp.Expr] = []
    for c in conditions:                  # drop what the remaining conditions imply
        if any(implies(o, c) for o in conditions if o is not c and o not in dropped):
            dropped.append(c)
    kept = [c for c in conditions if c not in dropped]
    physical = [sign_part(sp.expand(physical_M(c))) for c in kept]
    # a parameter set that satisfies every kept condition, or a refutation
    feasible, good, first_bad = feasibility(physical, trials=trials, seed=seed)

    def _cex(pt, k):
        vertex, i, e = found[kept[k]]
        cex = {**ones, **{s.name: float(v) for s, v in pt.items()}}
        cex.update(tau_d1=float(vertex[tau_d1].subs(d_m1, cex["d_m1"])),
                   tau_d2=float(vertex[tau_d2].subs(d_m2, cex["d_m2"])))
        point = {p: cex[p.name] for p in PHYSICAL}
        return cex, vertex, i, e, evaluate(physical_M(e), point)
    if good is None:
        syms = sorted(set().union(*[c.free_symbols for c in physical]), key=lambda s: s.name)
        k = next(k for k, c in enumerate(physical)
                 if evaluate(c, {s: first_bad[s] for s in syms}) < 0)
        cex, vertex, i, e, value = _cex(first_bad, k)
        return Finding(
            Verdict.REFUTED,
            "the vertex slacks need " + " and ".join(f"{fmt(c)} ≥ 0" for c in physical)
            + f", which none of {trials} seeded parameter sets (seed {seed}) satisfies, nor a "
            "local maximisation of the smallest from the best 8 (numeric: no symbolic proof "
            f"that it is unsatisfiable); at the counterexample entry {i + 1} of the slack at "
            f"τ_d = ({fmt(vertex[tau_d1])}, {fmt(vertex[tau_d2])}) is {value:.6g} < 0 (any "
            "state)", counterexample=cex)
    cex, where = None, "; no parameter set violating it was found"
    paper = {p: SECTION4_PHYSICAL[p.name] for p in PHYSICAL}
    at_paper = [evaluate(pc, paper) for pc in physical]
    in_range = all(v >= 0 for v in at_paper)
    where_paper = ("; the Section IV parameters satisfy it (" + ", ".join(
        f"{fmt(pc)} = {v:.4g}" for pc, v in zip(physical, at_paper)) + "), so no counterexample "
        "exists at the paper's parameters" if in_range else
        "; the Section IV parameters violate it")
    for k, pc in enumerate(physical):      # violated with one Section IV parameter changed
        near = _near_section4(pc) if in_range else {s: paper[s] for s in pc.free_symbols}
        if near is not None and evaluate(pc, near) < 0:
            cex, vertex, i, e, value = _cex(near, k)
            changed = [f"{n} = {cex[n]:.6g} (paper {SECTION4_PHYSICAL[n]:g})"
                       for n in SECTION4_PHYSICAL if cex[n] != SECTION4_PHYSICAL[n]]
            where = (f"{where_paper}; counterexample: the Section IV parameters with "
                     f"{', '.join(changed) or 'none changed'}: entry {i + 1} of the slack at "
                     f"τ_d = ({fmt(vertex[tau_d1])}, {fmt(vertex[tau_d2])}) is {value:.6g} < 0")
            break
    for k, pc in enumerate(physical if cex is None else ()):   # else any violating point
        f = inequality(pc, what="sign factor")
        if f.counterexample:
            pt = {s: f.counterexample[s.name] for s in pc.free_symbols}
            cex, vertex, i, e, value = _cex(pt, k)
            where = (f"; the counterexample violates {fmt(pc)} ≥ 0: entry {i + 1} of the "
                     f"slack at τ_d = ({fmt(vertex[tau_d1])}, {fmt(vertex[tau_d2])}) is "
                     f"{value:.6g} < 0 there")
            break
    # the slack's structure, for the evidence: M⁻¹ v with v free of M's entries?
    v = (M * slack).applyfunc(sp.cancel)
    form = (f"M⁻¹ ({', '.join(fmt(x) for x in v)})" if not any(x.free_symbols & {m11, m12}
                                                            for x in v) else fmt(list(slack)))
    readings = []
    for c, pc in zip(kept, physical):
        solved = solved_for(c)
        readings.append((f"{solved}: " if solved and c != pc else "") + rearranged(pc, "≥"))
    minv = {sign_part(x) for x in M.inv()} - {sp.Integer(1)}
    no_negative = " — M⁻¹ has no negative entry" if set(kept) == minv else ""
    return Finding(
        Verdict.HOLDS_IF,
        f"the slack M⁻¹N K_T(Φ1W1 + x3) − Ṡ2 is {form}, state-independent; at the vertices "
        "τ_di = ±d_mi its entries have the signs of " + ", ".join(fmt(c) for c in conditions)
        + " (positive factors dropped, det M > 0 by (2))"
        + (f"; {' and '.join(f'{fmt(c)} ≥ 0' for c in dropped)} follow from "
           + " and ".join(f"{fmt(c)} ≥ 0" for c in kept) if dropped else "")
        + f"; {feasible} of {trials} seeded parameter sets satisfy the condition"
        + ("" if feasible else " (a local maximisation found one)") + where
        + ". The proof does not need this reading: it uses the exact identity with W1(t) "
          "(eq19) and ‖W1(t)‖² ≤ a3 (eq19-bound)",
        condition=" and ".join(f"{fmt(c)} ≥ 0" for c in physical)
        + " (i.e. " + "; ".join(readings) + no_negative + ")",
        condition_expr=sp.And(*[sp.Ge(pc, 0) for pc in physical]),
        counterexample=cex, refutes=_violates(physical))


def _violates(conditions: list[sp.Expr]):
    """``point → bool``: whether a point (names → values) makes some condition negative."""
    def refutes(point) -> bool:
        for c in conditions:
            names = {x.name: x for x in c.free_symbols}
            if set(names) <= set(point) and evaluate(
                    c, {names[n]: float(point[n]) for n in names}) < 0:
                return True
        return False
    return refutes


def _near_section4(cond: sp.Expr) -> dict | None:
    """The Section IV parameters with the one parameter changed least (relative) that makes
    ``cond`` negative: the boundary value of that parameter moved by 10 % past it."""
    paper = {p: SECTION4_PHYSICAL[p.name] for p in PHYSICAL}
    best = None
    for sym in sorted(cond.free_symbols, key=lambda x: x.name):
        rest = {k: v for k, v in paper.items() if k != sym}
        for b in sp.solve(sp.nsimplify(cond).subs({k: sp.nsimplify(v) for k, v in rest.items()}),
                          sym):
            if not (b.is_real and b > 0):
                continue
            for v in (0.9 * float(b), 1.1 * float(b)):
                if evaluate(cond, {**rest, sym: v}) < 0:
                    change = abs(v - paper[sym]) / paper[sym]
                    if best is None or change < best[0]:
                        best = (change, {**paper, sym: v})
    return None if best is None else best[1]


@check("eq19-bound", claim="a3 = ‖W1‖² bounds ‖W1(t)‖² (W1 with −τ_di/(n_i k_ti)) under "
                           "Assumption 1, as the Young step of (37) needs",
       method="certificate: with p_i = d_mi − τ_di ≥ 0, q_i = d_mi + τ_di ≥ 0 the slack is "
              "Σ p_i q_i/(n_i k_ti)²", order=19.1)
def check_eq19_bound(*, W1: sp.Matrix | None = None) -> Finding:
    """‖W1(t)‖² ≤ ‖W1‖² = a3.

    Examples
    --------
    >>> check_eq19_bound().verdict.value
    'holds'
    """
    W1 = eq19_W1() if W1 is None else W1
    p1, p2, q1, q2 = sp.symbols("p1 p2 q1 q2", nonnegative=True)
    slack = ((W1.T * W1)[0, 0] - (W1_of_disturbance().T * W1_of_disturbance())[0, 0])
    slack = sp.expand(slack.subs({tau_d1: (q1 - p1) / 2, tau_d2: (q2 - p2) / 2})
                      .subs({d_m1: (p1 + q1) / 2, d_m2: (p2 + q2) / 2}))
    return inequality(slack, certificate=[p1 * q1 / (n1 * k_t1)**2, p2 * q2 / (n2 * k_t2)**2],
                      what="a3 − ‖W1(t)‖²")


@check("eq25", claim="(25): L_a Ṡ3 = u + Φ2 W2 along (8), with Φ2, W2 of (20)",
       method="compute L_a Ṡ3 with Ṡ3 = d/dt of the chain's S3 along the plant's x3 rows "
              "(plant_rhs, u symbolic) and ẋ3f the chain's rate symbols; subtract u + Φ2 W2",
       order=25.0)
def check_eq25(*, Phi2: sp.Matrix | None = None, W2: sp.Matrix | None = None,
               chain: Chain | None = None) -> Finding:
    """(25) with (20).

    ``chain`` replaces the simulator's chain (``chain_map()``), to test an assembly mistake.

    Examples
    --------
    >>> check_eq25().verdict.value
    'holds'
    """
    Phi2 = eq20_Phi2() if Phi2 is None else Phi2
    W2 = eq20_W2() if W2 is None else W2
    lhs = L_a() * S3_dot(chain=chain)
    rhs = sp.Matrix([u1, u2]) + Phi2 * W2
    return matrix_identity(lhs, rhs)


@check("remark2", claim="Remark 2: W1 and W2 hold 16 unknown parameters, and the controller "
                        "needs only four tuning (adapted) parameters",
       method="count entries; Jacobian rank of (W1, W2) w.r.t. the 22 physical parameters at a "
              "seeded rational point (exact arithmetic) and the identities between entries; "
              "count the adapted estimates of the controller state", order=27.5)
def check_remark2(*, W1: sp.Matrix | None = None, W2: sp.Matrix | None = None,
                  claimed: int = 16, seed: int = 0) -> Finding:
    """Remark 2's counts.

    Examples
    --------
    >>> f = check_remark2()
    >>> f.verdict.value, '14' in f.condition
    ('holds if', True)
    """
    W1 = eq19_W1() if W1 is None else W1
    W2 = eq20_W2() if W2 is None else W2
    W = sp.Matrix.vstack(W1, W2)
    n_entries = W.shape[0]
    rng = np.random.default_rng(seed)
    point = {p: sp.Rational(int(rng.integers(2, 50)), int(rng.integers(2, 50))) for p in PHYSICAL}
    rank = W.jacobian(PHYSICAL).subs(point).rank()
    relations = [W1[0] * W1[6] - W1[1] * W1[4], W1[0] * W1[7] - W1[1] * W1[5]]
    rel_ok = all(is_zero(r) for r in relations)
    n_adapted = len([s for s in XC if s.name.startswith("ahat")])
    if n_entries != claimed:
        return Finding(Verdict.REFUTED, f"W1 and W2 have {n_entries} entries, not {claimed}",
                       counterexample=None)
    if n_adapted != 4:
        return Finding(Verdict.REFUTED, f"the controller adapts {n_adapted} estimates, not 4")
    if rank == n_entries:
        return Finding(Verdict.HOLDS, f"{n_entries} entries, all independent (Jacobian rank "
                                      f"{rank}); {n_adapted} adapted estimates â1..â4")
    return Finding(
        Verdict.HOLDS_IF,
        f"W1 ({W1.shape[0]}) + W2 ({W2.shape[0]}) = {n_entries} entries, but the Jacobian w.r.t. "
        f"the 22 physical parameters has rank {rank} at a seeded rational point (exact), and "
        + ("the identities W1₁·W1₇ = W1₂·W1₅ and W1₁·W1₈ = W1₂·W1₆ hold symbolically (both "
           "rows share the factor 1/(n_i k_ti))" if rel_ok else "no identity was confirmed")
        + f"; the controller adapts {n_adapted} estimates â1..â4 (gains γ1..γ4), plus 13 other "
          "design constants (k1..k5, σ1..σ4, τ2, τ3, δ1, δ2)",
        condition=f"'16 unknown parameters' counts entries of W1, W2; only {rank} combinations "
                  "of the physical parameters are independent",
        condition_expr=sp.Eq(sp.Symbol("independent_parameters", integer=True), rank))
