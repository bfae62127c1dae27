"""Mutation tests and counterexample re-evaluation for :mod:`dsclab.symbolic.virtual_control`.

Checks covered: ``eq14-alpha2`` (closed form of α2), ``eq36-sin`` (the sine
identity of the proof of (36)), ``eq14-h2`` (where h2's denominator vanishes)
and ``remark4`` (the set Ψ of Remark 4).

- A mistyped closed form or identity must be refuted; at the counterexample
  the integral ∫₀¹ cos(−arctan(k1 S12 v_r) + η S13) dη of (14), computed by
  Gauss–Legendre quadrature in numpy, differs from the mistyped form.
- ``remark4`` is recorded ``refuted``; a Ψ that does control k1 v_r S11 must
  flip it.  Its counterexample (paper gains k = 3, 3, 2, v_r = 12, S11 = −1/36)
  is recomputed in floats from the denominator of h2 in (14).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from dsclab.symbolic.checking import REGISTRY, Verdict
from dsclab.symbolic.error_surfaces import eq13_heading_gain
from dsclab.symbolic.signals import S11, S12, S13
from dsclab.symbolic.symbols import k1, v_r
from dsclab.symbolic.virtual_control import (REMARK4_PSI, check_eq14_alpha2, check_eq14_h2,
                                             check_eq36_sin, check_remark4, eq14_alpha2)

_A = k1 * S12 * v_r
_HALF = S13 / 2
_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(40)


def _alpha2_quadrature(c) -> float:
    """α2 of (14) as the printed integral, by 40-point Gauss–Legendre on [0, 1]."""
    phi = math.atan(c["k1"] * c["S12"] * c["v_r"])
    eta = (_NODES + 1) / 2
    return float(np.sum(_WEIGHTS / 2 * np.cos(-phi + eta * c["S13"])))


def _sinc(x: float) -> float:
    return 1.0 if x == 0 else math.sin(x) / x


def _heading_gain(k1_, v_r_, s11, s12) -> float:
    """The denominator of h2 in (14): 1 + k1 v_r S11 / (1 + (k1 S12 v_r)²), in floats."""
    return 1 + k1_ * v_r_ * s11 / (1 + (k1_ * s12 * v_r_)**2)


# --- recorded verdicts through the keywords -------------------------------------------------

@pytest.mark.parametrize("cid, run", [
    pytest.param("eq14-alpha2", lambda: check_eq14_alpha2(closed_form=eq14_alpha2()),
                 id="eq14-alpha2"),
    pytest.param("eq36-sin", lambda: check_eq36_sin(
        rhs=-sp.sin(sp.atan(_A)) + S13 * eq14_alpha2()), id="eq36-sin"),
    pytest.param("eq14-h2", lambda: check_eq14_h2(gain=eq13_heading_gain()), id="eq14-h2"),
    pytest.param("remark4", lambda: check_remark4(psi=REMARK4_PSI), id="remark4"),
])
def test_unmutated_expression_through_the_keyword_gives_the_recorded_verdict(cid, run):
    """The paper's expression passed explicitly reproduces the registry's verdict."""
    assert run().verdict == REGISTRY[cid].expect


def test_quadrature_reproduces_the_closed_form_of_alpha2(rng):
    """The float helper is right: quadrature of (14) = sinc(S13/2)(cos + a sin)(S13/2)/√(1+a²)."""
    for _ in range(20):
        c = {"k1": rng.uniform(0.2, 3), "v_r": rng.uniform(0.2, 3), "S12": rng.uniform(-2, 2),
             "S13": rng.uniform(-3, 3)}
        a, h = c["k1"] * c["S12"] * c["v_r"], c["S13"] / 2
        closed = _sinc(h) * (math.cos(h) + a * math.sin(h)) / math.sqrt(1 + a * a)
        assert math.isclose(_alpha2_quadrature(c), closed, rel_tol=1e-12, abs_tol=1e-14)


# --- eq14-alpha2 and eq36-sin ----------------------------------------------------------------

ALPHA2_MUTATIONS = [
    pytest.param(lambda: (sp.cos(_HALF) + _A * sp.sin(_HALF)) / sp.sqrt(1 + _A**2),
                 lambda a, h: (math.cos(h) + a * math.sin(h)) / math.sqrt(1 + a * a),
                 id="sinc-factor-dropped"),
    pytest.param(lambda: sp.sinc(_HALF) * (sp.cos(_HALF) - _A * sp.sin(_HALF)) / sp.sqrt(1 + _A**2),
                 lambda a, h: _sinc(h) * (math.cos(h) - a * math.sin(h)) / math.sqrt(1 + a * a),
                 id="sign-of-a-flipped"),
    pytest.param(lambda: sp.sinc(_HALF) * (sp.cos(_HALF) + _A * sp.sin(_HALF)) / (1 + _A**2),
                 lambda a, h: _sinc(h) * (math.cos(h) + a * math.sin(h)) / (1 + a * a),
                 id="square-root-dropped"),
]


@pytest.mark.parametrize("mutated, as_float", ALPHA2_MUTATIONS)
def test_eq14_alpha2_mutation_is_refuted_where_it_misses_the_integral(mutated, as_float):
    """A mistyped closed form of α2 is refuted; at the point it differs from the quadrature."""
    f = check_eq14_alpha2(closed_form=mutated())
    assert f.verdict == Verdict.REFUTED != REGISTRY["eq14-alpha2"].expect, f.evidence
    c = f.counterexample
    assert c
    a, h = c["k1"] * c["S12"] * c["v_r"], c["S13"] / 2
    assert abs(as_float(a, h) - _alpha2_quadrature(c)) > 1e-6


@pytest.mark.parametrize("mutated, as_float", [
    pytest.param(lambda: sp.sin(sp.atan(_A)) + S13 * eq14_alpha2(),
                 lambda c, phi: math.sin(phi) + c["S13"] * _alpha2_quadrature(c),
                 id="sin-phi-sign-flipped"),
    pytest.param(lambda: -sp.sin(sp.atan(_A)) + S13 / 2 * eq14_alpha2(),
                 lambda c, phi: -math.sin(phi) + c["S13"] / 2 * _alpha2_quadrature(c),
                 id="S13-halved"),
])
def test_eq36_sin_mutation_is_refuted_where_sin_Sbar13_differs(mutated, as_float):
    """A typo in sin S̄13 = −sin φ + S13 α2 is refuted; at the point sin(S13 − φ) ≠ the typo."""
    f = check_eq36_sin(rhs=mutated())
    assert f.verdict == Verdict.REFUTED != REGISTRY["eq36-sin"].expect, f.evidence
    c = f.counterexample
    assert c
    phi = math.atan(c["k1"] * c["S12"] * c["v_r"])
    assert abs(math.sin(c["S13"] - phi) - as_float(c, phi)) > 1e-6


# --- eq14-h2 -------------------------------------------------------------------------------

def test_eq14_h2_counterexample_is_a_zero_of_the_denominator():
    """Recomputed in floats: in the Section IV range (k1 = 3, v_r = 0.5 m/s, S12 = 0) the
    denominator of h2 is 0 at S11 = −2/3; condition_expr and refutes say the same."""
    f = check_eq14_h2()
    c = f.counterexample
    assert c == {"k1": 3.0, "v_r": 0.5, "S12": 0.0, "S11": pytest.approx(-2 / 3, rel=1e-15)}
    assert abs(_heading_gain(c["k1"], c["v_r"], c["S11"], c["S12"])) < 1e-15
    assert f.refutes(c) and not f.refutes({**c, "S11": 0.0})
    assert f.condition_expr == sp.Gt(S11, -S12**2 * k1 * v_r - 1 / (k1 * v_r))
    assert not bool(f.condition_expr.subs({k1: 3, v_r: sp.Rational(1, 2), S12: 0,
                                           S11: sp.Rational(-2, 3)}))


@pytest.mark.parametrize("gain", [
    pytest.param(lambda: 1 + k1 * v_r * S11**2 / (1 + _A**2), id="S11-squared"),
    pytest.param(lambda: 1 + _A**2, id="S11-term-dropped"),
])
def test_eq14_h2_holds_for_a_denominator_without_real_zero(gain):
    """A gain with no real zero in S11 flips 'holds if' to 'holds': the check can say more."""
    f = check_eq14_h2(gain=gain())
    assert f.verdict == Verdict.HOLDS != REGISTRY["eq14-h2"].expect, f.evidence


@pytest.mark.parametrize("gain, sign", [
    pytest.param(lambda: eq13_heading_gain(), 1, id="paper"),
    pytest.param(lambda: 2 - eq13_heading_gain(), 1, id="sign-flipped"),
    pytest.param(lambda: -eq13_heading_gain(), -1, id="negated"),
])
def test_eq14_h2_condition_points_the_right_way_for_a_sign_flipped_gain(gain, sign):
    """The stated region is where the denominator keeps the sign it has at S11 = 0.

    With 1 − k1 v_r S11/(1 + (k1 S12 v_r)²) the denominator is > 0 only *below* its zero:
    on a grid of S11 (k1 = v_r = 1, S12 = 0 and 0.7) the stated condition holds exactly where
    sign · denominator > 0, and both sides of the zero occur on the grid.
    """
    g = gain()
    f = check_eq14_h2(gain=g)
    assert f.verdict == Verdict.HOLDS_IF
    names = {s.name: s for s in (S11, S12, k1, v_r)}
    stated = sp.sympify(f.condition.split(" along")[0], locals=names)
    args = (k1, v_r, S12, S11)
    g_f, stated_f = sp.lambdify(args, g), sp.lambdify(args, stated)
    seen = set()
    for s12 in (0.0, 0.7):
        for s11 in np.linspace(-3, 3, 61):
            value = g_f(1.0, 1.0, s12, s11)
            if abs(value) < 1e-9:
                continue
            inside = bool(stated_f(1.0, 1.0, s12, s11))
            seen.add(inside)
            assert inside == (sign * value > 0), (s11, s12, value)
    assert seen == {True, False}
    # |S11| < 1/(k1 v_r), sufficient for all three, keeps that sign
    for s11 in (-0.99, -0.5, 0.0, 0.5, 0.99):
        assert sign * g_f(1.0, 1.0, 0.3, s11) > 0


def test_eq14_h2_sufficient_conditions_follow_the_sign_of_the_gain():
    """'S11 ≥ 0' is sufficient for the paper's gain and 'S11 ≤ 0' for the sign-flipped one."""
    paper = check_eq14_h2().condition
    flipped = check_eq14_h2(gain=2 - eq13_heading_gain()).condition
    assert "|S11| < 1/(k1*v_r)" in paper and "|S11| < 1/(k1*v_r)" in flipped
    assert "S11 ≥ 0" in paper and "S11 ≤ 0" not in paper
    assert "S11 ≤ 0" in flipped and "S11 ≥ 0" not in flipped


# --- remark4 -------------------------------------------------------------------------------

def test_remark4_counterexample_recomputed_in_floats():
    """At v_r = 0.5 m/s (the reference's maximum), k1 = k2 = 3 as printed and k3 = 1/12 (the
    paper has 2), S12 = 0, S11 = −2/3: inside Ψ, and h2's denominator is 0."""
    f = check_remark4()
    c = f.counterexample
    assert c["k1"] == 3.0 and c["k2"] == 3.0 and c["v_r"] == 0.5
    assert math.isclose(c["k3"], 1 / 12, rel_tol=1e-15)
    assert c["S12"] == 0.0 and math.isclose(c["S11"], -2 / 3, rel_tol=1e-15)
    psi = c["k1"] * c["k2"] * c["k3"] * abs(c["S11"])
    assert math.isclose(psi, 0.5, rel_tol=1e-12) and psi < 1          # the point is in Ψ
    assert abs(_heading_gain(c["k1"], c["v_r"], c["S11"], c["S12"])) <= 1e-15
    assert 1 + sp.Rational(3, 2) * sp.Rational(-2, 3) == 0             # exactly 0
    near = _heading_gain(3.0, 0.5, -2 / 3 * (1 - 1e-7), 0.0)
    assert near > 0 and 1 / near > 1e6                                # h2 ∝ 1/den blows up
    assert f.refutes(c) and not f.refutes({**c, "k3": 2.0})           # paper k3: outside Ψ
    assert "no counterexample exists" in f.evidence and "k3 = 1/12" in f.evidence


def test_remark4_has_no_counterexample_with_the_paper_gains_at_v_r_up_to_half():
    """With (k1, k2, k3) = (3, 3, 2), Ψ's quantity on the zero set is 6 (1 + 9 S12² v_r²)/v_r
    ≥ 12 for every v_r ≤ 0.5: the zero of h2's denominator is outside Ψ (floats, a grid)."""
    for v in np.linspace(0.01, 0.5, 50):
        for s12 in np.linspace(-2, 2, 41):
            s11 = -(1 + (3 * s12 * v)**2) / (3 * v)
            assert abs(_heading_gain(3.0, v, s11, s12)) < 1e-9
            assert 3 * 3 * 2 * abs(s11) >= 12 - 1e-9


@pytest.mark.parametrize("psi, expected", [
    pytest.param(lambda: k1 * v_r * sp.Abs(S11), Verdict.HOLDS, id="psi-k1-v_r-S11"),
    pytest.param(lambda: 2 * k1 * v_r * sp.Abs(S11), Verdict.HOLDS, id="psi-2-k1-v_r-S11"),
    # a valid set whose slack k2k3(1 + a²)/v_r + a² the certificate does not recognise
    pytest.param(lambda: REMARK4_PSI + k1 * v_r * sp.Abs(S11), Verdict.NUMERIC_ONLY,
                 id="psi-plus-k1-v_r-S11"),
])
def test_remark4_flips_for_a_set_that_controls_k1_v_r_S11(psi, expected):
    """A Ψ that involves v_r keeps the zero of h2's denominator out: the verdict leaves 'refuted'."""
    f = check_remark4(psi=psi())
    assert f.verdict == expected != REGISTRY["remark4"].expect, f.evidence


def test_remark4_refutes_a_still_wrong_set_at_v_r_half():
    """Ψ = {k1 k2 k3 v_r |S11| < 1} is also wrong; the clean point at v_r = 0.5 moves with Ψ
    (k3 solved so that Ψ's quantity is 1/2) and is inside it on the zero set (floats)."""
    f = check_remark4(psi=REMARK4_PSI * v_r)
    assert f.verdict == Verdict.REFUTED, f.evidence
    c = f.counterexample
    assert c["v_r"] == 0.5 and c["k1"] == 3.0 and c["k2"] == 3.0
    assert abs(_heading_gain(c["k1"], c["v_r"], c["S11"], c["S12"])) < 1e-12
    assert c["k1"] * c["k2"] * c["k3"] * c["v_r"] * abs(c["S11"]) < 1
    assert f.refutes(c)
