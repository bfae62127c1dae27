"""Mutation tests and counterexample re-evaluation for :mod:`dsclab.symbolic.stability`.

Checks covered: ``eq39-young`` (the constants 1, 1, 7/4, 1/2, 3/4, 1/2),
``eq39-abs``, ``eq39-zeta``, ``eq39-gains``, ``eq39-Vp``, ``theorem1`` and
``remark5``.

- Lowering any Young constant must be refuted; the reported counterexample is
  re-evaluated with the cross terms and costs written out in floats and the
  slack is negative there.  Raising a constant gives 'numeric only' (true but
  not certified), which is also not the recorded 'holds'.
- ``theorem1``: at the counterexample (v_r = 0, all of V = μ in S12) μ − V_p is
  0 in floats, so ζ > ε/(2(μ − V_p)) is impossible.  A doubled V_p (for which
  μ − V_p → −μ) must not be reported 'holds' (it was, before the one-line fix
  ``lim != 0`` → ``lim.is_positive`` in ``check_theorem1``).
- ``remark5``: d(ε/ζ)/dσ4 at the Section IV gains is recomputed by hand and
  by a central difference; ``binding`` cannot flip the verdict (every σ_j
  gives 'refuted'), so the flip is shown with a mistyped ζ entry.
"""

from __future__ import annotations

import math

import pytest
import sympy as sp

from dsclab.symbolic import stability as st
from dsclab.symbolic.checking import REGISTRY, Verdict
from dsclab.symbolic.signals import S12
from dsclab.symbolic.symbols import R, gamma1, gamma2, gamma3, gamma4, k1, r, sigma1, sigma4, v_r
from dsclab.symbolic.stability import (PAPER_CONSTANTS, check_eq39_abs, check_eq39_gains,
                                       check_eq39_Vp, check_eq39_young, check_eq39_zeta,
                                       check_remark5, check_theorem1, epsilon, zeta_bounds)

_W = S12 * v_r * sp.sin(sp.atan(k1 * S12 * v_r))      # the S12 term of V_p
_HALF = sp.Rational(1, 2)


# --- recorded verdicts through the keywords ---------------------------------------------------

@pytest.mark.parametrize("cid, run", [
    pytest.param("eq39-young", lambda: check_eq39_young(constants=(1, 1, sp.Rational(7, 4), _HALF,
                                                                   sp.Rational(3, 4), _HALF)),
                 id="eq39-young"),
    pytest.param("eq39-abs", lambda: check_eq39_abs(bound_factor=_HALF), id="eq39-abs"),
    pytest.param("eq39-zeta", lambda: check_eq39_zeta(bounds=None), id="eq39-zeta"),
    pytest.param("eq39-gains", lambda: check_eq39_gains(eps=epsilon()), id="eq39-gains"),
    pytest.param("eq39-Vp", lambda: check_eq39_Vp(term=_W), id="eq39-Vp"),
    pytest.param("theorem1", lambda: check_theorem1(vp=(S12**2 - _W) / (2 * r)), id="theorem1"),
    pytest.param("remark5", lambda: check_remark5(binding=4), id="remark5"),
])
def test_unmutated_expression_through_the_keyword_gives_the_recorded_verdict(cid, run):
    """The paper's expressions passed explicitly reproduce the registry's verdict."""
    assert run().verdict == REGISTRY[cid].expect


# --- eq39-young ----------------------------------------------------------------------------------

def _young_slack(c, constants) -> float:
    """cost − cross terms of the second bound after (38), in floats, at a counterexample.

    cross: (Σσ) |S11|/2 + (1 + |k1v_r||S11|)(Σσ)|S13|/2 + ‖S2‖‖S3‖ + ‖S2‖‖y3‖ + ‖y2‖‖Ξ1‖ +
    ‖y3‖‖Ξ2‖ − ½(k1v_r)⁴S11⁴ − ½S13⁴, Σσ = |S21| + |S22| + |y21| + |y22|; cost: the constants
    times S11², S13², ‖S2‖², ‖S3‖², ‖y2‖², ‖y3‖² plus the δ3, δ4 Young terms.
    """
    A, B, K = c["A"], c["B"], c["K"]
    sig = c["s1"] + c["s2"] + c["q1"] + c["q2"]
    nS2, ny2 = math.hypot(c["s1"], c["s2"]), math.hypot(c["q1"], c["q2"])
    nS3, ny3, X1, X2, d3, d4 = (c[k] for k in ("nS3", "ny3", "X1", "X2", "delta3", "delta4"))
    cross = (sig * A / 2 + (1 + K * A) * sig / 2 * B + nS2 * nS3 + nS2 * ny3 + ny2 * X1 + ny3 * X2
             - 0.5 * K**4 * A**4 - 0.5 * B**4)
    c11, c13, c2, c3, cy2, cy3 = (float(v) for v in constants)
    cost = (c11 * A**2 + c13 * B**2 + c2 * nS2**2 + c3 * nS3**2 + cy2 * ny2**2 + cy3 * ny3**2
            + ny2**2 * X1**2 / (2 * d3) + ny3**2 * X2**2 / (2 * d4) + d3 / 2 + d4 / 2)
    return cost - cross


def _constants(i, value):
    c = list(PAPER_CONSTANTS)
    c[i] = value
    return tuple(c)


YOUNG_LOWERED = [
    pytest.param(_constants(2, sp.Rational(3, 2)), id="S2-7/4-written-3/2"),
    pytest.param(_constants(4, _HALF), id="y2-3/4-written-1/2"),
    pytest.param(_constants(0, _HALF), id="S11-1-written-1/2"),
    pytest.param(_constants(1, sp.Rational(3, 4)), id="S13-1-written-3/4"),
    pytest.param(_constants(3, sp.Rational(1, 4)), id="S3-1/2-written-1/4"),
]


def test_young_float_slack_is_nonnegative_with_the_paper_constants(rng):
    """The float helper is right: with the paper's constants the slack is ≥ 0 at random points."""
    keys = ("A", "B", "K", "s1", "s2", "q1", "q2", "nS3", "ny3", "X1", "X2")
    for _ in range(2000):
        c = {k: rng.uniform(0, 2) for k in keys}
        c.update(delta3=rng.uniform(0.05, 2), delta4=rng.uniform(0.05, 2))
        assert _young_slack(c, PAPER_CONSTANTS) >= -1e-12


@pytest.mark.parametrize("constants", YOUNG_LOWERED)
def test_eq39_young_lowered_constant_is_refuted_with_a_negative_slack_in_floats(constants):
    """A smaller constant is refuted; the slack recomputed in floats is < 0 at the point."""
    f = check_eq39_young(constants=constants)
    assert f.verdict == Verdict.REFUTED != REGISTRY["eq39-young"].expect, f.evidence
    assert f.counterexample
    assert _young_slack(f.counterexample, constants) < -1e-6


def test_eq39_young_raised_constant_is_true_but_not_certified():
    """7/4 → 2 is a valid (looser) bound: no counterexample, but no certificate either."""
    f = check_eq39_young(constants=_constants(2, 2))
    assert f.verdict == Verdict.NUMERIC_ONLY != REGISTRY["eq39-young"].expect
    assert f.counterexample is None


# --- eq39-abs, eq39-zeta, eq39-gains, eq39-Vp --------------------------------------------------

@pytest.mark.parametrize("factor", [sp.Rational(1, 4), sp.Rational(1, 3)])
def test_eq39_abs_smaller_bound_factor_is_refuted_with_a_negative_slack_in_floats(factor):
    """With the factor ½ of the cross terms written smaller, rhs − lhs < 0 at the point."""
    f = check_eq39_abs(bound_factor=factor)
    assert f.verdict == Verdict.REFUTED != REGISTRY["eq39-abs"].expect, f.evidence
    c = f.counterexample
    assert c
    s = [c[k] for k in ("S21", "S22", "y21", "y22")]
    lhs = -(sum(s)) / 2 * c["S11"] - c["G"] * (s[0] - s[1] + s[2] - s[3]) / 2 * c["S13"]
    rhs = float(factor) * (sum(map(abs, s)) * abs(c["S11"]) + abs(c["G"]) * sum(map(abs, s))
                           * abs(c["S13"]))
    assert rhs - lhs < 0


def _bounds(i, value):
    b = zeta_bounds()
    b[i] = value
    return b


@pytest.mark.parametrize("bounds", [
    pytest.param(lambda: _bounds(0, 2 * r * st.k2s), id="r-k2-doubled"),
    pytest.param(lambda: _bounds(1, sp.Integer(2)), id="one-written-two"),
    pytest.param(lambda: _bounds(2, R / r * st.k3s), id="r-over-R-inverted"),
    pytest.param(lambda: _bounds(10, sigma4 * gamma4), id="sigma4-gamma4-half-dropped"),
])
def test_eq39_zeta_mistyped_entry_of_the_min_is_refuted(bounds):
    """An entry of ζ's min larger than the block allows is refuted with a counterexample."""
    f = check_eq39_zeta(bounds=bounds())
    assert f.verdict == Verdict.REFUTED != REGISTRY["eq39-zeta"].expect, f.evidence
    assert f.counterexample


def test_eq39_zeta_doubled_r_k2_counterexample_in_floats():
    """With ζ = 2 r k2*, the S11 block of the slack is −2ζS11²/(2r) + k2*S11² = −k2*S11² < 0."""
    c = check_eq39_zeta(bounds=_bounds(0, 2 * r * st.k2s)).counterexample
    assert set(c) == {"S11", "k2s"}
    rv = 0.37                                           # r cancels: any value
    zeta = 2 * rv * c["k2s"]
    assert -2 * zeta * c["S11"]**2 / (2 * rv) + c["k2s"] * c["S11"]**2 < 0


@pytest.mark.parametrize("eps", [
    pytest.param(lambda: epsilon() - st.delta3 / 2, id="delta3-term-dropped"),
    pytest.param(lambda: epsilon() - sigma1 * st.a_sym[0]**2 / 4, id="sigma1-a1-halved"),
])
def test_eq39_gains_smaller_epsilon_is_refuted(eps):
    """ε missing part of a term no longer dominates the previous bound: refuted."""
    f = check_eq39_gains(eps=eps())
    assert f.verdict == Verdict.REFUTED != REGISTRY["eq39-gains"].expect, f.evidence
    assert f.counterexample


@pytest.mark.parametrize("term, as_float", [
    pytest.param(lambda: -_W, lambda c: -c["S12"] * c["v_r"] * math.sin(
        math.atan(c["k1"] * c["S12"] * c["v_r"])), id="sign-flipped"),
    pytest.param(lambda: S12 * v_r * sp.cos(sp.atan(k1 * S12 * v_r)), lambda c: c["S12"] * c["v_r"]
                 * math.cos(math.atan(c["k1"] * c["S12"] * c["v_r"])), id="sin-written-cos"),
])
def test_eq39_Vp_mutation_is_refuted_where_the_term_is_negative(term, as_float):
    """A mistyped S12 term is refuted; recomputed in floats it is < 0 at the point."""
    f = check_eq39_Vp(term=term())
    assert f.verdict == Verdict.REFUTED != REGISTRY["eq39-Vp"].expect, f.evidence
    assert f.counterexample and as_float(f.counterexample) < 0


# --- theorem1 -------------------------------------------------------------------------------

def _mu_minus_vp(mu, rr, k1_, vr, s12, scale=2.0):
    """μ − V_p with V_p = (S12² − S12 v_r sin(arctan(k1 S12 v_r)))/(scale·r), in floats."""
    w = s12 * vr * math.sin(math.atan(k1_ * s12 * vr))
    return mu - (s12**2 - w) / (scale * rr)


def test_theorem1_counterexample_is_in_section4_range_and_recomputed_in_floats():
    """At the counterexample (r = 0.15, k1 = 3, μ = 1, all of V in S12, 0 < v_r ≤ 0.5 m/s)
    μ − V_p ≤ ε/2 for every δ (ε > Σσ_ja_j²/2), so ζ > ε/(2(μ − V_p)) needs ζ > 1; at v_r = 0
    the gap is 0, and for small v_r it is O(v_r²)."""
    f = check_theorem1()
    c = f.counterexample
    assert 0 < c["v_r"] <= 0.5 and c["r"] == 0.15 and c["k1"] == 3.0
    assert c["S11"] == 0.0 and c["S13"] == 0.0
    assert math.isclose(c["S12"]**2 / (2 * c["r"]), c["mu"], rel_tol=1e-12)      # V = μ
    eps_min = sum(c[f"sigma{j}"] * c[f"a{j}"]**2 for j in range(1, 5)) / 2
    gap = _mu_minus_vp(c["mu"], c["r"], c["k1"], c["v_r"], c["S12"])
    assert 0 < gap <= eps_min / 2
    assert f.refutes(c) and not f.refutes({**c, "v_r": 0.5})
    assert f.refutes({**c, "v_r": 0.0})
    assert abs(_mu_minus_vp(c["mu"], c["r"], 3.0, 0.0, c["S12"])) < 1e-12
    gaps = [_mu_minus_vp(c["mu"], c["r"], 3.0, vr, c["S12"]) for vr in (1e-1, 1e-2, 1e-3)]
    assert all(g > 0 for g in gaps) and gaps[0] > gaps[1] > gaps[2]
    assert math.isclose(gaps[1] / gaps[2], 100.0, rel_tol=1e-3)       # ∝ v_r²


def test_theorem1_condition_expr_is_the_uniform_speed_bound():
    """The formula part: v_r ≥ v_min, ε < 2ζ min(μ, gap(v_min)), ζ < 1."""
    cond = check_theorem1().condition_expr
    assert isinstance(cond, sp.And) and len(cond.args) == 3
    v_min = sp.Symbol("v_min", positive=True)
    assert cond.subs({v_r: 0.1, v_min: 0.2}) == sp.false


@pytest.mark.parametrize("vp", [
    pytest.param(lambda: (S12**2 - _W) / (4 * r), id="V_p-over-4r"),
    pytest.param(lambda: S12**2 / (4 * r), id="V_p-S12-term-and-half-dropped"),
])
def test_theorem1_flips_to_holds_when_V_p_stays_below_mu(vp):
    """A V_p at most μ/2 on V = μ keeps μ − V_p ≥ μ/2: 'holds if' → 'holds'."""
    f = check_theorem1(vp=vp())
    assert f.verdict == Verdict.HOLDS != REGISTRY["theorem1"].expect, f.evidence


def test_theorem1_does_not_hold_for_a_doubled_V_p():
    """Guard of the fix: V_p = (S12² − W)/r makes μ − V_p → −μ as v_r → 0 (floats below); the
    check once called this 'bounded away from 0' (it tested lim ≠ 0, not lim > 0)."""
    mu, rr = 1.0, 0.15
    s12 = math.sqrt(2 * rr * mu)
    assert math.isclose(_mu_minus_vp(mu, rr, 3.0, 1e-6, s12, scale=1.0), -mu, rel_tol=1e-6)
    f = check_theorem1(vp=(S12**2 - _W) / r)
    assert f.verdict != Verdict.HOLDS, f.evidence


# --- remark5 --------------------------------------------------------------------------------

def _eps_over_zeta(c, sig4):
    """ε/ζ with ζ = σ4 γ4 / 2 at the counterexample's σ, γ4, δ, a (σ4 replaced)."""
    eps = (c["delta1"]**2 + c["delta2"]**2 + c["delta3"] + c["delta4"]
           + sum(c[f"sigma{j}"] * c[f"a{j}"]**2 for j in range(1, 4)) + sig4 * c["a4"]**2) / 2
    return eps / (sig4 * c["gamma4"] / 2)


def test_remark5_counterexample_derivative_recomputed_in_floats():
    """At Section IV's σ_j = 0.001, γ4 = 1e-10 and a_j of its parameters (a1 = 1/r, a2 = R/r,
    a4 = ‖W2‖²), δ = 1: d(ε/ζ)/dσ4 = (a4²/2)/ζ − ε(γ4/2)/ζ² < 0 by hand and by a central
    difference — decreasing σ4 increases ε/ζ, against Remark 5 (ii)."""
    f = check_remark5()
    c = f.counterexample
    assert (c["sigma4"], c["gamma4"], c["delta1"]) == (0.001, 1e-10, 1.0)
    assert math.isclose(c["a1"], 1 / 0.15) and math.isclose(c["a2"], 0.75 / 0.15)
    assert math.isclose(c["a4"], 2 * 2.5**2 + 2 * (62.55 * 0.02)**2 + 2 * 0.048**2, rel_tol=1e-12)
    eps = (c["delta1"]**2 + c["delta2"]**2 + c["delta3"] + c["delta4"]
           + sum(c[f"sigma{j}"] * c[f"a{j}"]**2 for j in range(1, 5))) / 2
    zeta = c["sigma4"] * c["gamma4"] / 2
    by_hand = (c["a4"]**2 / 2) / zeta - eps * (c["gamma4"] / 2) / zeta**2
    assert by_hand < 0
    assert math.isclose(c["d(eps/zeta)/dsigma4"], by_hand, rel_tol=1e-9)
    h = 1e-7
    fd = (_eps_over_zeta(c, 0.001 + h) - _eps_over_zeta(c, 0.001 - h)) / (2 * h)
    assert math.isclose(fd, by_hand, rel_tol=1e-5)
    assert _eps_over_zeta(c, 0.0005) > _eps_over_zeta(c, 0.001)
    # with no δ and no other leakage ε = σ4a4²/2 and ε/ζ does not depend on σ4: not refuted there
    flat = {**c, **{f"delta{j}": 0.0 for j in range(1, 5)}, **{f"sigma{j}": 0.0 for j in (1, 2, 3)}}
    assert f.refutes(c) and not f.refutes(flat)


def test_remark5_condition_expr_says_sigma_gamma_must_not_bind():
    """(ii)'s formula part: ζ below every σ_jγ_j/2 (and ζ < 1); false at Section IV's ζ-bound."""
    cond = check_remark5().condition_expr
    pt = {sigma1: 0.001, sigma4: 0.001, gamma1: 5.0, gamma4: 1e-10, st.zeta: 1e-3}
    assert cond.subs(pt).has(gamma2) or cond.subs(pt) == sp.false
    assert cond.subs({**pt, sp.Symbol("sigma2", positive=True): 1, gamma2: 1,
                      sp.Symbol("sigma3", positive=True): 1, gamma3: 1}) == sp.false


def test_eq39_zeta_and_sets_formula_parts():
    """eq39-zeta's condition holds at a point satisfying every bound and fails above one;
    eq39-sets' corrected A2 contains S2's (M⁻¹NK_T)⁻¹ form (m11) and no S3ᵀ(M⁻¹NK_T)⁻¹S3."""
    from dsclab.symbolic.signals import S21, S31
    from dsclab.symbolic.symbols import m11
    cond = check_eq39_zeta().condition_expr
    assert st.zeta in cond.free_symbols and st.p1 in cond.free_symbols
    A2 = st.check_eq39_sets().corrected_expr
    assert isinstance(A2, sp.LessThan)
    assert sp.expand(A2.lhs).coeff(S21**2).has(m11) and not sp.expand(A2.lhs).coeff(S31**2).has(m11)


@pytest.mark.parametrize("binding", [1, 2, 3])
def test_remark5_every_binding_sigma_gives_refuted(binding):
    """Not a flip (the handle cannot make one): for every j, d(ε/(σ_jγ_j/2))/dσ_j < 0."""
    f = check_remark5(binding=binding)
    assert f.verdict == Verdict.REFUTED == REGISTRY["remark5"].expect
    assert f.counterexample[f"d(eps/zeta)/dsigma{binding}"] < 0


def test_remark5_holds_when_zeta_entries_do_not_contain_sigma(monkeypatch):
    """Mutation of ζ's min (σ_jγ_j/2 printed as γ_j/2): then ε/ζ grows with σ_j and
    Remark 5 (ii) holds — the check flips to 'holds'."""
    original = st.zeta_bounds

    def mistyped(**kw):
        return original(**kw)[:7] + [g / 2 for g in (gamma1, gamma2, gamma3, gamma4)]

    monkeypatch.setattr(st, "zeta_bounds", mistyped)
    f = check_remark5()
    assert f.verdict == Verdict.HOLDS != REGISTRY["remark5"].expect, f.evidence
