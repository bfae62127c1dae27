"""eq38-p1p2: the level μ* where {V ≤ μ} meets the zero set of h2's denominator."""

import sympy as sp

from dsclab.symbolic.checking import Verdict, evaluate
from dsclab.symbolic.compact_sets import (SECTION4, V_R_MAX, check_eq38_p1p2, h2_denominator,
                                          threshold)
from dsclab.symbolic.error_surfaces import eq13_heading_gain
from dsclab.symbolic.signals import S11, S12
from dsclab.symbolic.stability import mu
from dsclab.symbolic.symbols import k1, r, v_r


def test_denominator_read_from_chain_is_the_heading_gain():
    assert sp.simplify(h2_denominator() - eq13_heading_gain()) == 0


def test_threshold_formula_and_section4_value():
    th = threshold()
    assert sp.simplify(th.mu_star - 1 / (2 * r * k1**2 * v_r**2)) == 0
    assert th.uniform.subs(SECTION4) == sp.Rational(40, 27)


def test_minimum_is_not_undercut_on_the_zero_set():
    # brute force over S12 at Section IV numbers: V on the zero set never drops below μ*
    th = threshold()
    f = ((th.zero**2 + S12**2) / (2 * r)).subs({r: 0.15, k1: 3, v_r: 0.5})
    vals = [evaluate(f, {S12: s}) for s in [i / 50 - 2 for i in range(201)]]
    assert min(vals) >= 40 / 27 - 1e-12   # exact minimum 40/27 at S12 = 0


def test_finding():
    f = check_eq38_p1p2()
    assert f.verdict == Verdict.HOLDS_IF
    assert sp.simplify(f.condition_expr.rhs - 1 / (2 * r * k1**2 * V_R_MAX**2)) == 0
    assert f.condition_expr.lhs == mu
    assert f.refutes(f.counterexample)
    # below μ* the same point is not in {V ≤ μ}
    assert not f.refutes({**f.counterexample, "mu": 1.48})


def test_dropped_k1_changes_threshold():
    f = check_eq38_p1p2(denominator=1 + v_r * S11 / (1 + (k1 * S12 * v_r)**2))
    assert f.verdict == Verdict.HOLDS_IF
    assert sp.simplify(f.condition_expr.rhs - 1 / (2 * r * V_R_MAX**2)) == 0


def test_denominator_without_real_zero_holds():
    g = 1 + (k1 * v_r * S11)**2 / (1 + (k1 * S12 * v_r)**2)
    assert check_eq38_p1p2(denominator=g).verdict == Verdict.HOLDS
