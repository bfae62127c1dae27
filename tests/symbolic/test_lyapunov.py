"""Mutation tests and counterexample re-evaluation for :mod:`dsclab.symbolic.lyapunov`
and :mod:`dsclab.symbolic.lyapunov_v2`.

Checks covered: ``eq36`` (V̇1, both lines), ``eq38`` ((37) → (38)), ``eq35``
(positive definiteness of V2), ``eq37`` (V̇2, first line), ``eq37-young`` and
``eq37-cs``.

The counterexamples of ``eq35`` (an indefinite symmetric part of
(N K_T)⁻¹ M) and ``eq37`` (a non-zero remainder S2ᵀ sym(P) Ṡ2 − S2ᵀ F1) are
recomputed in numpy from the formulas of (2).  Both checks derive their
condition from the P they are given: ``eq35`` refutes a negative definite P
(its counterexample's eigenvalue is recomputed in numpy), and ``eq37`` refutes a
doubled P, whose remainder does not vanish even for identical motors.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
import sympy as sp

from dsclab.symbolic.adaptation import eq22_ahat3_dot, eq27_ahat4_dot
from dsclab.symbolic.checking import REGISTRY, Verdict
from dsclab.symbolic.control_law import eq26_u
from dsclab.symbolic.lyapunov import check_eq36, eq36_V1dot_printed
from dsclab.symbolic.lyapunov_v2 import (check_eq35, check_eq37, check_eq37_cs, check_eq37_young,
                                         check_eq38)
from dsclab.symbolic.regressors import eq19_Phi1
from dsclab.symbolic.signals import (S11, S12, S13, S21, S22, S31, S32, xbar31, xbar32, y22,
                                     y31, y32)
from dsclab.symbolic.symbols import (ahat3, delta1, delta2, gamma3, k1, k2, k3, k4, k5, k_t1,
                                     k_t2, m11, m12, n1, n2, r, sigma3, v_r)
from dsclab.symbolic.virtual_control import eq21_xbar3

_M = sp.Matrix([[m11, m12], [m12, m11]])
_S2 = sp.Matrix([S21, S22])


def _P() -> sp.Matrix:
    """(M⁻¹ N K_T)⁻¹ = (N K_T)⁻¹ M with M's entries symbolic, written out here."""
    return sp.diag(1 / (n1 * k_t1), 1 / (n2 * k_t2)) * _M


def _inertia(p):
    """m11, m12 of (2) in floats."""
    m = p["m_c"] + 2 * p["m_w"]
    inertia = p["m_c"] * p["d"]**2 + 2 * p["m_w"] * p["R"]**2 + p["I_c"] + 2 * p["I_m"]
    q = 0.25 * p["r"]**2 / p["R"]**2
    return q * (m * p["R"]**2 + inertia) + p["I_w"], q * (m * p["R"]**2 - inertia)


# --- recorded verdicts through the keywords ---------------------------------------------------

@pytest.mark.parametrize("cid, run", [
    pytest.param("eq36", lambda: check_eq36(printed=eq36_V1dot_printed()), id="eq36"),
    pytest.param("eq38", lambda: check_eq38(xbar3=eq21_xbar3(), ahat3_dot=eq22_ahat3_dot(),
                                            u=eq26_u(), ahat4_dot=eq27_ahat4_dot()), id="eq38"),
    pytest.param("eq35", lambda: check_eq35(P=_P()), id="eq35"),
    pytest.param("eq37", lambda: check_eq37(P=_P()), id="eq37"),
    pytest.param("eq37-young", lambda: check_eq37_young(), id="eq37-young"),
    pytest.param("eq37-cs", lambda: check_eq37_cs(dims=(10, 6), weight=sp.Integer(1)),
                 id="eq37-cs"),
])
def test_unmutated_expression_through_the_keyword_gives_the_recorded_verdict(cid, run):
    """The paper's expressions passed explicitly reproduce the registry's verdict."""
    assert run().verdict == REGISTRY[cid].expect


# --- eq36 --------------------------------------------------------------------------------------

def _eq36(first_delta=0, second_delta=0, second_subs=None):
    first, second = eq36_V1dot_printed()
    if second_subs:
        second = second.subs(second_subs, simultaneous=True)
    return first + first_delta, second + second_delta


EQ36_MUTATIONS = [
    pytest.param(lambda: _eq36(second_subs={k3: k2}), id="second-line-k3-written-k2"),
    pytest.param(lambda: _eq36(second_delta=S13**4 / 2), id="second-line-S13-quartic-dropped"),
    pytest.param(lambda: _eq36(second_delta=((k1 * v_r)**4 - (k1 * v_r)**2) * S11**4 / 2),
                 id="second-line-power-4-written-2"),
    pytest.param(lambda: _eq36(second_subs={S22: -S22, y22: -y22}),
                 id="second-line-S21-minus-S22-written-plus"),
    pytest.param(lambda: _eq36(first_delta=2 * S12 * v_r * sp.sin(sp.atan(k1 * S12 * v_r)) / r),
                 id="first-line-S12-term-sign"),
]


@pytest.mark.parametrize("printed", EQ36_MUTATIONS)
def test_eq36_mutation_is_refuted(printed):
    """A typo in either line of (36) is refuted with a counterexample."""
    f = check_eq36(printed=printed())
    assert f.verdict == Verdict.REFUTED != REGISTRY["eq36"].expect, f.evidence
    assert f.counterexample


# --- eq38 --------------------------------------------------------------------------------------

EQ38_MUTATIONS = [
    pytest.param(lambda: {"xbar3": eq21_xbar3().subs(delta1, delta2)}, id="xbar3-delta1-written-delta2"),
    pytest.param(lambda: {"xbar3": -k4 * _S2 + ahat3 * eq19_Phi1() * eq19_Phi1().T * _S2
                          / (2 * delta1**2)}, id="xbar3-adaptive-term-sign"),
    pytest.param(lambda: {"u": eq26_u().subs(k5, k4)}, id="u-k5-written-k4"),
    pytest.param(lambda: {"ahat3_dot": eq22_ahat3_dot() + 2 * sigma3 * gamma3 * ahat3},
                 id="ahat3dot-sigma-sign"),
    pytest.param(lambda: {"ahat4_dot": 2 * eq27_ahat4_dot()}, id="ahat4dot-gain-doubled"),
]


@pytest.mark.parametrize("kwargs", EQ38_MUTATIONS)
def test_eq38_mutation_is_refuted(kwargs):
    """A typo in (21), (22), (26) or (27) no longer reduces (37) to (38): refuted."""
    f = check_eq38(**kwargs())
    assert f.verdict == Verdict.REFUTED != REGISTRY["eq38"].expect, f.evidence
    assert f.counterexample


# --- eq35 --------------------------------------------------------------------------------------

def test_eq35_counterexample_has_an_indefinite_symmetric_part_in_numpy():
    """At the reported parameters sym((N K_T)⁻¹ M) has a negative eigenvalue (numpy)."""
    c = check_eq35().counterexample
    assert c and all(v > 0 for v in c.values())
    mm11, mm12 = _inertia(c)
    P = np.diag([1 / (c["n_1"] * c["k_t1"]), 1 / (c["n_2"] * c["k_t2"])]) @ np.array(
        [[mm11, mm12], [mm12, mm11]])
    eig = np.linalg.eigvalsh((P + P.T) / 2)
    assert eig[0] < 0 < eig[1]
    assert abs(mm12) < mm11                      # M itself is positive definite there


def test_eq35_holds_for_a_diagonal_block():
    """With m12 dropped from P the symmetric part is diagonal positive: 'holds if' → 'holds'."""
    f = check_eq35(P=sp.diag(1 / (n1 * k_t1), 1 / (n2 * k_t2)) * sp.diag(m11, m11))
    assert f.verdict == Verdict.HOLDS != REGISTRY["eq35"].expect, f.evidence


def test_eq35_refutes_a_negative_definite_block():
    """P = −(N K_T)⁻¹M is negative definite for every parameter set: V2 is not a candidate.

    At the counterexample the symmetric part has the negative eigenvalue the evidence
    reports (numpy)."""
    f = check_eq35(P=-_P())
    assert f.verdict == Verdict.REFUTED != REGISTRY["eq35"].expect, f.evidence
    c = f.counterexample
    mm11, mm12 = _inertia(c)
    P = -np.diag([1 / (c["n_1"] * c["k_t1"]), 1 / (c["n_2"] * c["k_t2"])]) @ np.array(
        [[mm11, mm12], [mm12, mm11]])
    lam = np.linalg.eigvalsh((P + P.T) / 2)[0]
    reported = float(re.search(r"least eigenvalue is (-?\d+(?:\.\d+)?(?:e[+-]?\d+)?)",
                               f.evidence).group(1))
    assert lam < 0 and np.isclose(lam, reported, rtol=1e-5)


def test_eq35_condition_is_derived_from_the_given_P():
    """The paper's P: the condition is Sylvester's det > 0 written out, and it is automatic
    where P is symmetric; the doubled P has the same condition (same signs of the minors)."""
    f = check_eq35()
    assert f.condition.startswith("m12**2*(k_t1*n_1 + k_t2*n_2)**2 < 4*k_t1*k_t2*m11**2*n_1*n_2")
    assert "always true where P is symmetric" in f.condition and "m12 = 0" in f.condition
    assert check_eq35(P=2 * _P()).condition == f.condition
    # its symmetric part is symmetric everywhere, so nothing is automatic
    g = check_eq35(P=(_P() + _P().T) / 2)
    assert g.verdict == Verdict.HOLDS_IF and "always true" not in g.condition


def test_eq35_refutes_a_block_whose_determinant_is_never_positive():
    """P = [[m12, m11], [m11, m12]]/(n1 k_t1) has det ∝ −(m11² − m12²) < 0 by (2)."""
    f = check_eq35(P=sp.Matrix([[m12, m11], [m11, m12]]) / (n1 * k_t1))
    assert f.verdict == Verdict.REFUTED, f.evidence
    c = f.counterexample
    mm11, mm12 = _inertia(c)
    P = np.array([[mm12, mm11], [mm11, mm12]]) / (c["n_1"] * c["k_t1"])
    assert np.linalg.eigvalsh(P)[0] < 0


# --- eq37 --------------------------------------------------------------------------------------

def _eq37_remainder(p, P, S2, F1):
    """S2ᵀ sym(P) M⁻¹ N K_T F1 − S2ᵀ F1 in numpy (S3 = y = 0, â̇ terms cancel)."""
    mm11, mm12 = _inertia(p)
    M = np.array([[mm11, mm12], [mm12, mm11]])
    G = np.diag([p["n_1"] * p["k_t1"], p["n_2"] * p["k_t2"]])
    return S2 @ ((P + P.T) / 2) @ np.linalg.solve(M, G @ F1) - S2 @ F1


def test_eq37_counterexample_remainder_recomputed_in_numpy():
    """At all parameters 1, n2 = 2, S2 = (1, 0.5), F1 = (0.3, −1) the remainder of V̇2 is
    −0.112734, as the evidence says, and non-zero."""
    f = check_eq37()
    c = f.counterexample
    assert c["n_2"] == 2.0
    mm11, mm12 = _inertia(c)
    assert (mm11, mm12) == (3.25, -0.75)
    G = np.diag([c["n_1"] * c["k_t1"], c["n_2"] * c["k_t2"]])
    P = np.linalg.solve(G, np.array([[mm11, mm12], [mm12, mm11]]))
    rest = _eq37_remainder(c, P, np.array([c["S21"], c["S22"]]), np.array([c["F11"], c["F12"]]))
    number = r"the remainder is (-?\d+(?:\.\d+)?(?:e[+-]?\d+)?)"
    reported = float(re.search(number, f.evidence).group(1))
    assert abs(rest) > 1e-3
    assert np.isclose(rest, reported, rtol=1e-5, atol=0)
    # and the named condition is the right one: with n1 k_t1 = n2 k_t2 it vanishes
    same = {**c, "n_2": 1.0}
    G1 = np.diag([1.0, 1.0])
    P1 = np.linalg.solve(G1, np.array([[mm11, mm12], [mm12, mm11]]))
    assert abs(_eq37_remainder(same, P1, np.array([1.0, 0.5]), np.array([0.3, -1.0]))) < 1e-12


def test_eq37_doubled_P_leaves_a_remainder_even_under_the_stated_condition():
    """With P = 2 (N K_T)⁻¹M and identical motors (the stated condition) the remainder is
    S2ᵀF1 ≠ 0 (numpy): the claim for that P is false, whatever the parameters."""
    c = {k: 1.0 for k in ("R", "d", "r", "m_c", "m_w", "I_c", "I_w", "I_m", "n_1", "n_2",
                          "k_t1", "k_t2")}
    mm11, mm12 = _inertia(c)
    P = 2 * np.array([[mm11, mm12], [mm12, mm11]])
    S2, F1 = np.array([1.0, 0.5]), np.array([0.3, -1.0])
    assert np.isclose(_eq37_remainder(c, P, S2, F1), S2 @ F1, rtol=1e-12)


def test_eq37_refutes_a_doubled_P():
    """The doubled P is wrong even for identical motors (test above): refuted, and the
    counterexample (identical motors) has the non-zero remainder the evidence reports."""
    f = check_eq37(P=2 * _P())
    assert f.verdict == Verdict.REFUTED != REGISTRY["eq37"].expect, f.evidence
    c = f.counterexample
    assert c["n_1"] * c["k_t1"] == c["n_2"] * c["k_t2"]
    mm11, mm12 = _inertia(c)
    G = np.diag([c["n_1"] * c["k_t1"], c["n_2"] * c["k_t2"]])
    P = 2 * np.linalg.solve(G, np.array([[mm11, mm12], [mm12, mm11]]))
    rest = _eq37_remainder(c, P, np.array([c["S21"], c["S22"]]), np.array([c["F11"], c["F12"]]))
    reported = float(re.search(r"the remainder is (-?\d+(?:\.\d+)?(?:e[+-]?\d+)?)",
                               f.evidence).group(1))
    assert abs(rest) > 1e-3 and np.isclose(rest, reported, rtol=1e-5, atol=0)


@pytest.mark.parametrize("P, verdict, says", [
    pytest.param(lambda: _P(), Verdict.HOLDS_IF, ["k_t2 = k_t1*n_1/n_2", "m12 = 0"], id="paper"),
    pytest.param(lambda: _M, Verdict.HOLDS_IF, ["k_t1 = 1/n_1 and k_t2 = 1/n_2"], id="P-is-M"),
    pytest.param(lambda: sp.zeros(2), Verdict.REFUTED, [], id="P-zero"),
    pytest.param(lambda: sp.diag(n1 * k_t1, n2 * k_t2) * _M, Verdict.HOLDS_IF,
                 ["k_t1 = 1/n_1 and k_t2 = 1/n_2"], id="P-is-NKT-M"),
])
def test_eq37_condition_is_derived_for_the_given_P(P, verdict, says):
    """The condition is what makes *this* P's remainder vanish (verified by substitution)."""
    f = check_eq37(P=P())
    assert f.verdict == verdict, f.evidence
    for text in says:
        assert text in f.condition


# --- eq37-young, eq37-cs ---------------------------------------------------------------------

def _second_line(drop=0, w1_scale=1):
    w1, w2 = sp.symbols("w1 w2", real=True)
    xb3, S3, y3 = sp.Matrix([xbar31, xbar32]), sp.Matrix([S31, S32]), sp.Matrix([y31, y32])
    return ((_S2.T * xb3)[0] + w1_scale * w1**2 / (2 * delta1**2) + delta1**2 / 2
            + w2**2 / (2 * delta2**2) + delta2**2 / 2 + (_S2.T * S3)[0] + (_S2.T * y3)[0] - drop)


def test_eq37_young_second_line_rewritten_by_hand_holds():
    """The second line of (37), re-typed here, holds: the mutations below differ only by a typo."""
    assert check_eq37_young(second_line=_second_line()).verdict == Verdict.HOLDS


@pytest.mark.parametrize("second_line", [
    pytest.param(lambda: _second_line(drop=delta1**2 / 2), id="delta1-squared-half-dropped"),
    pytest.param(lambda: _second_line(w1_scale=sp.Rational(1, 2)), id="2-delta1-written-4-delta1"),
])
def test_eq37_young_mutation_is_refuted(second_line):
    """A Young bound with a dropped or shrunk term is no longer ≥ the first line: refuted."""
    f = check_eq37_young(second_line=second_line())
    assert f.verdict == Verdict.REFUTED != REGISTRY["eq37-young"].expect, f.evidence
    assert f.counterexample


def test_eq37_cs_with_half_weight_is_refuted_at_a_point_where_cauchy_schwarz_is_tight():
    """(aᵀb)² ≤ ½‖a‖²‖b‖² is false; the counterexample violates it in floats."""
    f = check_eq37_cs(weight=sp.Rational(1, 2))
    assert f.verdict == Verdict.REFUTED != REGISTRY["eq37-cs"].expect, f.evidence
    c = f.counterexample
    n = sum(1 for k in c if k.startswith("a_"))
    a = np.array([c[f"a_{i}"] for i in range(1, n + 1)])
    b = np.array([c[f"b_{i}"] for i in range(1, n + 1)])
    assert 0.5 * (a @ a) * (b @ b) - (a @ b)**2 < 0


def test_eq37_cs_with_wrong_regressor_width_is_refuted():
    """Φ2 with 5 columns (not the 6 of (20)) is refuted by the shape check."""
    f = check_eq37_cs(dims=(10, 5))
    assert f.verdict == Verdict.REFUTED and "not (10, 5)" in f.evidence


# --- assembly mistakes in the controller chain -------------------------------------------------

from dsclab.symbolic import signals as sg                              # noqa: E402
from dsclab.symbolic.adaptation import remark6_leakage                 # noqa: E402
from dsclab.symbolic.closed_loop import chain_map                      # noqa: E402
from dsclab.symbolic.symbols import u1, u2                             # noqa: E402


def _mutated(adaptation="sigma", **edits):
    """chain_map(adaptation) with some definitions replaced, as a developer's slip would."""
    cm = chain_map(adaptation)
    original = dict(cm)
    for name, make in edits.items():
        sym = {"u1": u1, "u2": u2}.get(name) or getattr(sg, name)
        cm[sym] = make(original)
    return cm


def _swap(a, b):
    return {a: lambda cm: cm[getattr(sg, b)], b: lambda cm: cm[getattr(sg, a)]}


CHAIN_MISTAKES = [
    pytest.param("eq36", _mutated(**_swap("S21", "S22")), id="S2-components-swapped"),
    pytest.param("eq36", _mutated(S12=lambda cm: -cm[sg.S12]), id="S12-sign-flipped"),
    pytest.param("eq36", _mutated(**_swap("xbar21", "xbar22")), id="xbar2-rows-swapped"),
    pytest.param("eq36", _mutated(xbar22=lambda cm: sg.h1 + sg.h2), id="xbar22-wired-h1-plus-h2"),
    pytest.param("eq36", _mutated(xbar21=lambda cm: sg.h1 + sg.h1), id="xbar21-h2-wired-h1"),
    pytest.param("eq38", _mutated(u1=lambda cm: cm[u2], u2=lambda cm: cm[u1]), id="u1-u2-swapped"),
    pytest.param("eq38", _mutated(**_swap("xbar31", "xbar32")), id="xbar3-rows-swapped"),
    pytest.param("eq37-young", _mutated(**_swap("S31", "S32")), id="S3-components-swapped"),
]


@pytest.mark.parametrize("cid, chain", CHAIN_MISTAKES)
def test_chain_assembly_mistake_is_refuted(cid, chain):
    """A chain assembled wrongly no longer gives the paper's line: refuted, with a point."""
    f = REGISTRY[cid].func(chain=chain)
    assert f.verdict == Verdict.REFUTED != REGISTRY[cid].expect, f.evidence
    assert f.counterexample and f.refutes(f.counterexample)


def test_eq37_refutes_swapped_S2_components():
    """With S21 := x22 − x2f2 the S2 block's rate is the swapped one: no parameters rescue V̇2."""
    f = check_eq37(chain=_mutated(**_swap("S21", "S22")))
    assert f.verdict == Verdict.REFUTED != REGISTRY["eq37"].expect, f.evidence


@pytest.mark.parametrize("adaptation", ["e-mod", "projection"])
def test_alternative_adaptation_laws_give_the_paper_lines(adaptation):
    """Remark 6's laws in the chain: (36), (38) hold with that kind's leakage."""
    assert check_eq36(adaptation=adaptation).verdict == Verdict.HOLDS
    assert check_eq38(adaptation=adaptation).verdict == Verdict.HOLDS


@pytest.mark.parametrize("law, cid", [(sg.ahat1dot, "eq36"), (sg.ahat4dot, "eq38")])
def test_e_mod_leakage_sign_flipped_is_refuted(law, cid):
    """e-modification with +ν γ ‖e‖ â instead of −: the leakage no longer matches Remark 6."""
    j = (sg.ahat1dot, sg.ahat2dot, sg.ahat3dot, sg.ahat4dot).index(law)
    cm = chain_map("e-mod")
    cm[law] = cm[law] + 2 * remark6_leakage("e-mod")[j]
    f = REGISTRY[cid].func(adaptation="e-mod", chain=cm)
    assert f.verdict == Verdict.REFUTED, f.evidence


def test_checks_read_the_chain_at_call_time():
    """An unmutated copy of the chain (explicit override) gives the recorded verdicts."""
    cm = chain_map()
    assert check_eq36(chain=cm).verdict == REGISTRY["eq36"].expect
    assert check_eq38(chain=cm).verdict == Verdict.HOLDS


def test_plant_P_is_the_inverse_of_the_plants_current_gain():
    """(M⁻¹NK_T)⁻¹ read off plant_rhs equals (N K_T)⁻¹M written out."""
    from dsclab.symbolic.lyapunov import plant_P
    assert (plant_P() - _P()).applyfunc(sp.simplify) == sp.zeros(2)


def test_condition_exprs_of_eq35_and_eq37():
    """The formula parts: Sylvester's minor > 0 (eq35) and the two admissible solutions (eq37);
    each refutes callable accepts the recorded counterexample and rejects a satisfying point."""
    f = check_eq35()
    assert isinstance(f.condition_expr, sp.StrictGreaterThan)
    assert f.refutes(f.counterexample)
    g = check_eq37()
    assert g.condition_expr.subs({m12: 0}) == sp.true
    assert g.refutes(g.counterexample)
    assert not g.refutes({**g.counterexample, "n_2": 1.0})
