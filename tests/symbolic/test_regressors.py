"""Mutation tests and counterexample re-evaluation for :mod:`dsclab.symbolic.regressors`.

Checks covered: ``eq19`` (the factorization (N K_T)⁻¹ M Ṡ2 = Φ1 W1 + x3),
``eq18`` (its componentwise inequality reading), ``eq19-bound``, ``eq25`` and
``remark2``.

The counterexamples of ``eq18`` and ``eq19`` are re-evaluated with an
independent numpy implementation of (2), (7) and (19) (:func:`_model`), written
from the paper's formulas, at seeded random states.  The tests also pin down two
mutations that do *not* flip a verdict:

- ``eq19``: a typo in W1's disturbance entries (9, 10) keeps 'holds if'; only
  the condition on τ_d moves (by design the check solves the remainder for τ_d).
- ``eq18``: with W1's disturbance entries sign-flipped, (18) is false for every
  parameter value (shown in numpy below), and the check refutes it with a
  counterexample that is re-evaluated in numpy.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from dsclab.symbolic.checking import REGISTRY, Verdict
from dsclab.symbolic.regressors import (W1_of_disturbance, check_eq18, check_eq19,
                                        check_eq19_bound, check_eq25, check_remark2, eq19_Phi1,
                                        eq19_W1, eq20_Phi2, eq20_W2)
from dsclab.symbolic.signals import x2fdot1, x2fdot2
from dsclab.symbolic.symbols import (PHYSICAL, I_c, I_m, I_w, R, d, d11, d22, d_m1, d_m2, k_e2,
                                     k_t1, k_t2, m11, m12, m_c, m_w, n1, n2, r, x21, x22)

#: The Section IV numbers (design/scenarios/paper.toml), in the symbols' names.
PAPER = {"R": 0.75, "d": 0.3, "r": 0.15, "m_c": 30.0, "m_w": 1.0, "I_c": 15.625, "I_w": 0.005,
         "I_m": 0.0025, "d_11": 5.0, "d_22": 5.0, "k_t1": 0.2613, "k_t2": 0.2613,
         "n_1": 62.55, "n_2": 62.55, "d_m1": 0.5, "d_m2": 0.5}


def _model(p, x2, x3, x2fdot, tau_d, *, dm_sign=1.0):
    """(M, G, Ṡ2, Φ1 W1 + x3) from (2), (7), (19), in numpy.

    ``dm_sign`` multiplies W1's disturbance entries (−1: the sign-flipped typo).
    """
    m = p["m_c"] + 2 * p["m_w"]
    inertia = p["m_c"] * p["d"]**2 + 2 * p["m_w"] * p["R"]**2 + p["I_c"] + 2 * p["I_m"]
    q = 0.25 * p["r"]**2 / p["R"]**2
    mm11, mm12 = q * (m * p["R"]**2 + inertia) + p["I_w"], q * (m * p["R"]**2 - inertia)
    M = np.array([[mm11, mm12], [mm12, mm11]])
    thetadot = p["r"] * (x2[0] - x2[1]) / (2 * p["R"])
    C = 0.5 * p["r"]**2 * p["m_c"] * p["d"] / p["R"] * np.array([[0, thetadot], [-thetadot, 0]])
    D = np.diag([p["d_11"], p["d_22"]])
    g1, g2 = p["n_1"] * p["k_t1"], p["n_2"] * p["k_t2"]
    G = np.diag([g1, g2])
    x2dot = np.linalg.solve(M, -C @ x2 - D @ x2 - tau_d + G @ x3)            # (7)
    c = p["r"]**3 * p["m_c"] * p["d"] / (4 * p["R"]**2)
    W1 = np.array([c / g1, c / g2, p["d_11"] / g1, p["d_22"] / g2, mm11 / g1, mm12 / g1,
                   mm11 / g2, mm12 / g2, dm_sign * p["d_m1"] / g1, dm_sign * p["d_m2"] / g2])
    w = x2[0] - x2[1]
    Phi1 = np.array([[-w * x2[1], 0, -x2[0], 0, -x2fdot[0], -x2fdot[1], 0, 0, 1, 0],
                     [0, w * x2[0], 0, -x2[1], 0, 0, -x2fdot[1], -x2fdot[0], 0, 1]])
    return M, G, x2dot - x2fdot, Phi1 @ W1 + x3


def _states(rng, n=5):
    return [tuple(rng.uniform(-3, 3, 2) for _ in range(3)) for _ in range(n)]


def _slack18(p, tau_d, rng, **kw):
    """M⁻¹ N K_T (Φ1 W1 + x3) − Ṡ2 of (18) at several random states (rows)."""
    out = []
    for x2, x3, x2fdot in _states(rng):
        M, G, S2dot, rhs = _model(p, x2, x3, x2fdot, np.asarray(tau_d, float), **kw)
        out.append(np.linalg.solve(M, G @ rhs) - S2dot)
    return np.array(out)


def _entry(W, i, value):
    W = W.copy()
    W[i] = value
    return W


def _W1():
    return eq19_W1(m11=m11, m12=m12)


# --- recorded verdicts through the keywords ---------------------------------------------------

@pytest.mark.parametrize("cid, run", [
    pytest.param("eq19", lambda: check_eq19(Phi1=eq19_Phi1(), W1=_W1()), id="eq19"),
    pytest.param("eq18", lambda: check_eq18(W1=_W1()), id="eq18"),
    pytest.param("eq19-bound", lambda: check_eq19_bound(W1=eq19_W1()), id="eq19-bound"),
    pytest.param("eq25", lambda: check_eq25(Phi2=eq20_Phi2(), W2=eq20_W2()), id="eq25"),
    pytest.param("remark2", lambda: check_remark2(W1=eq19_W1(), W2=eq20_W2(), claimed=16),
                 id="remark2"),
])
def test_unmutated_expression_through_the_keyword_gives_the_recorded_verdict(cid, run):
    """The paper's regressors passed explicitly reproduce the registry's verdict."""
    assert run().verdict == REGISTRY[cid].expect


def test_numpy_model_agrees_with_the_exact_factorization(rng):
    """The float helper is right: with W1(t) (entries −τ_di/(n_i k_ti)) (19) is exact, so
    (N K_T)⁻¹ M Ṡ2 − (Φ1 W1 + x3) = −(d_m + τ_d)/(n k_t) for the printed W1."""
    p = {k: rng.uniform(0.3, 3.0) for k in PAPER}
    tau_d = rng.uniform(-1, 1, 2)
    for x2, x3, x2fdot in _states(rng):
        M, G, S2dot, rhs = _model(p, x2, x3, x2fdot, tau_d)
        rest = np.linalg.solve(G, M @ S2dot) - rhs
        dm = np.array([p["d_m1"], p["d_m2"]])
        np.testing.assert_allclose(rest, -(dm + tau_d) / np.diag(G), rtol=1e-9, atol=1e-12)


# --- eq19 ------------------------------------------------------------------------------------

@pytest.mark.parametrize("kwargs", [
    pytest.param(lambda: {"Phi1": _entry(eq19_Phi1(), (0, 2), x21)}, id="Phi1-x21-sign"),
    pytest.param(lambda: {"Phi1": _entry(_entry(eq19_Phi1(), (0, 4), -x2fdot2), (0, 5), -x2fdot1)},
                 id="Phi1-x2fdot-indices-swapped"),
    pytest.param(lambda: {"W1": _entry(_entry(_W1(), 4, _W1()[5]), 5, _W1()[4])},
                 id="W1-m11-m12-swapped"),
    pytest.param(lambda: {"W1": _entry(_W1(), 2, d11 / (n2 * k_t2))}, id="W1-d11-over-wrong-gain"),
])
def test_eq19_mutation_of_a_state_dependent_term_is_refuted(kwargs):
    """A typo in Φ1 or in W1's model entries cannot be absorbed by τ_d: refuted."""
    f = check_eq19(**kwargs())
    assert f.verdict == Verdict.REFUTED != REGISTRY["eq19"].expect, f.evidence
    assert f.counterexample


def test_eq19_holds_with_the_disturbance_entries_read_as_W1_of_t():
    """With W1's entries 9, 10 = −τ_di/(n_i k_ti) the factorization is exact: 'holds'."""
    f = check_eq19(W1=W1_of_disturbance(m11=m11, m12=m12))
    assert f.verdict == Verdict.HOLDS != REGISTRY["eq19"].expect, f.evidence


@pytest.mark.parametrize("entry9, condition", [
    pytest.param(-d_m1 / (n1 * k_t1), "tau_d1 = d_m1 ", id="d_m1-sign-flipped"),
    pytest.param(d_m2 / (n1 * k_t1), "tau_d1 = -d_m2 ", id="d_m1-written-d_m2"),
])
def test_eq19_disturbance_entry_typo_moves_the_condition_but_not_the_verdict(entry9, condition):
    """Non-flip (by design): a typo in W1's entry 9 is absorbed by the τ_d condition.

    The verdict stays 'holds if' and the condition follows the typo (so the
    keyword is not ignored).
    """
    f = check_eq19(W1=_entry(_W1(), 8, entry9))
    assert f.verdict == Verdict.HOLDS_IF == REGISTRY["eq19"].expect
    assert f.condition.startswith(condition)
    assert f.condition != check_eq19().condition


def test_eq19_counterexample_recomputed_in_numpy(rng):
    """The counterexample is the Section IV parameter set with τ_d = 0 (the disturbance's mean):
    there the printed (19) misses (N K_T)⁻¹ M Ṡ2 by −(d_m1, d_m2)/(n k_t) ≈ −0.0306 at every
    state, and ``refutes`` says so."""
    f = check_eq19()
    c = f.counterexample
    assert {k: c[k] for k in PAPER} == PAPER and c["tau_d1"] == c["tau_d2"] == 0.0
    assert f.refutes(c) and not f.refutes({**c, "tau_d1": -0.5, "tau_d2": -0.5})
    tau_d = np.array([c["tau_d1"], c["tau_d2"]])
    want = -np.array([c["d_m1"], c["d_m2"]]) / (c["n_1"] * c["k_t1"])
    for x2, x3, x2fdot in _states(rng):
        M, G, S2dot, rhs = _model(c, x2, x3, x2fdot, tau_d)
        np.testing.assert_allclose(np.linalg.solve(G, M @ S2dot) - rhs, want,
                                   rtol=1e-9, atol=1e-12)   # exact up to float rounding


@pytest.mark.parametrize("entry9, text, value", [
    pytest.param(None, "tau_d1 at its lower bound −d_m1", -d_m1, id="paper"),
    pytest.param(-d_m1 / (n1 * k_t1), "tau_d1 at its upper bound d_m1", d_m1, id="sign-flipped"),
    pytest.param(d_m2 / (n1 * k_t1), "admissible under Assumption 1 only if |-d_m2| ≤ d_m1",
                 -d_m2, id="d_m2-for-d_m1"),
])
def test_eq19_condition_is_derived_from_the_solve_result(entry9, text, value):
    """The condition's prose and condition_expr follow the solved τ_d, not fixed text."""
    W1 = _W1() if entry9 is None else _entry(_W1(), 8, entry9)
    f = check_eq19(W1=W1)
    from dsclab.symbolic.symbols import tau_d1, tau_d2
    assert f.condition_expr == sp.And(sp.Eq(tau_d1, value), sp.Eq(tau_d2, -d_m2))
    assert text in f.condition


# --- eq18 ------------------------------------------------------------------------------------

def test_eq18_counterexample_has_a_negative_slack_entry_in_numpy(rng):
    """At the reported parameters and τ_d = (d_m1, −d_m2), M⁻¹ N K_T(Φ1W1 + x3) − Ṡ2 has a
    negative second entry at every state: the componentwise (18) fails there."""
    c = check_eq18().counterexample
    assert c["tau_d1"] == c["d_m1"] and c["tau_d2"] == -c["d_m2"]
    slack = _slack18(c, (c["tau_d1"], c["tau_d2"]), rng)
    assert np.all(slack[:, 1] < 0)
    # state-independent, = M⁻¹ (d_m + τ_d) as the evidence says
    M, *_ = _model(c, *_states(rng, 1)[0], np.zeros(2))
    expected = np.linalg.solve(M, [c["d_m1"] + c["tau_d1"], c["d_m2"] + c["tau_d2"]])
    np.testing.assert_allclose(slack, np.tile(expected, (len(slack), 1)), rtol=1e-8, atol=1e-12)
    # the sign condition named by the check is violated: m12 > 0 there
    m = c["m_c"] + 2 * c["m_w"]
    inertia = c["m_c"] * c["d"]**2 + 2 * c["m_w"] * c["R"]**2 + c["I_c"] + 2 * c["I_m"]
    assert m * c["R"]**2 - inertia > 0


def test_eq18_refutes_a_state_dependent_typo_in_W1():
    """d11 written d22 in W1 leaves a state-dependent slack: refuted with a counterexample."""
    f = check_eq18(W1=_entry(_W1(), 2, d22 / (n1 * k_t1)))
    assert f.verdict == Verdict.REFUTED != REGISTRY["eq18"].expect, f.evidence
    assert f.counterexample


def test_eq18_holds_with_W1_of_t():
    """With W1(t) the slack is 0 at every vertex: 'holds'."""
    f = check_eq18(W1=W1_of_disturbance(m11=m11, m12=m12))
    assert f.verdict == Verdict.HOLDS != REGISTRY["eq18"].expect, f.evidence


def test_eq18_with_sign_flipped_disturbance_entries_is_false_for_every_parameter(rng):
    """With W1's entries 9, 10 = −d_mi/(n_i k_ti), the slack at τ_d = −d_m is M⁻¹(−2 d_m), which
    has a negative entry for every positive parameter set (m11 > |m12|): (18) is false."""
    for p in [PAPER] + [{k: rng.uniform(0.05, 5.0) for k in PAPER} for _ in range(200)]:
        slack = _slack18(p, (-p["d_m1"], -p["d_m2"]), rng, dm_sign=-1.0)
        assert slack.min() < 0, p


def test_eq18_refutes_sign_flipped_disturbance_entries(rng):
    """The mutated (18) is false everywhere (test above), so the check refutes it; at the
    counterexample's τ_d the mutated slack has a negative entry at every state (numpy)."""
    W1 = _entry(_entry(_W1(), 8, -d_m1 / (n1 * k_t1)), 9, -d_m2 / (n2 * k_t2))
    f = check_eq18(W1=W1)
    assert f.verdict == Verdict.REFUTED != REGISTRY["eq18"].expect, f.evidence
    c = f.counterexample
    assert abs(c["tau_d1"]) == c["d_m1"] and abs(c["tau_d2"]) == c["d_m2"]
    slack = _slack18(c, (c["tau_d1"], c["tau_d2"]), rng, dm_sign=-1.0)
    assert np.all(slack.min(axis=1) < 0)


@pytest.mark.parametrize("W1, verdict", [
    pytest.param(lambda: _entry(_W1(), 8, d_m1 / (2 * n1 * k_t1)), Verdict.REFUTED,
                 id="d_m1-halved"),
    pytest.param(lambda: _entry(_W1(), 8, -d_m1 / (n1 * k_t1)), Verdict.REFUTED,
                 id="d_m1-sign-flipped"),
    pytest.param(lambda: _entry(_entry(_W1(), 8, 2 * d_m1 / (n1 * k_t1)), 9, 2 * d_m2 / (n2 * k_t2)),
                 Verdict.HOLDS_IF, id="d_m-doubled"),
])
def test_eq18_disturbance_entry_mutations(W1, verdict):
    """A bound smaller than d_mi (halved, or of the wrong sign) fails at τ_di = −d_mi for
    every parameter set: refuted.  A doubled bound weakens the condition on m12."""
    f = check_eq18(W1=W1())
    assert f.verdict == verdict, f.evidence
    if verdict == Verdict.HOLDS_IF:
        assert f.condition != check_eq18().condition and "m12" in f.condition


def test_eq18_condition_is_computed_not_fixed_text():
    """The paper's condition: m12 ≤ 0 in the physical parameters, the reading solved for m12 and
    rearranged from the sign factor; the implied vertex conditions are reported as implied."""
    f = check_eq18()
    assert f.condition == ("I_c + 2*I_m - R**2*m_c + d**2*m_c ≥ 0 (i.e. m12 ≤ 0: R**2*m_c ≤ "
                           "I_c + 2*I_m + d**2*m_c — M⁻¹ has no negative entry)")
    assert "follow from -m12 ≥ 0" in f.evidence


# --- eq19-bound, eq25, remark2 -----------------------------------------------------------------

@pytest.mark.parametrize("W1", [
    pytest.param(lambda: _entry(eq19_W1(), 8, d_m1 / (2 * n1 * k_t1)), id="d_m1-halved"),
    pytest.param(lambda: _entry(_entry(eq19_W1(), 8, 0), 9, 0), id="disturbance-entries-dropped"),
])
def test_eq19_bound_mutation_is_refuted(W1):
    """A W1 whose disturbance entries are smaller than d_mi no longer bounds ‖W1(t)‖²."""
    f = check_eq19_bound(W1=W1())
    assert f.verdict == Verdict.REFUTED != REGISTRY["eq19-bound"].expect, f.evidence
    assert f.counterexample


@pytest.mark.parametrize("kwargs", [
    pytest.param(lambda: {"W2": _entry(eq20_W2(), 2, n1 * k_e2)}, id="W2-k_e-index"),
    pytest.param(lambda: {"Phi2": -eq20_Phi2()}, id="Phi2-sign"),
    pytest.param(lambda: {"Phi2": eq20_Phi2().subs({x21: x22, x22: x21}, simultaneous=True)},
                 id="Phi2-wheel-indices-swapped"),
])
def test_eq25_mutation_is_refuted(kwargs):
    """A typo in Φ2 or W2 of (20) breaks L_a Ṡ3 = u + Φ2 W2: refuted with a counterexample."""
    f = check_eq25(**kwargs())
    assert f.verdict == Verdict.REFUTED != REGISTRY["eq25"].expect, f.evidence
    assert f.counterexample


@pytest.mark.parametrize("kwargs, says", [
    pytest.param({"claimed": 14}, "16 entries, not 14", id="claimed-14"),
    pytest.param({"W2": eq20_W2()[:5, :]}, "15 entries, not 16", id="W2-entry-dropped"),
])
def test_remark2_wrong_count_is_refuted(kwargs, says):
    """A count that does not match the entries is refuted (no numeric counterexample applies)."""
    f = check_remark2(**kwargs)
    assert f.verdict == Verdict.REFUTED != REGISTRY["remark2"].expect
    assert says in f.evidence


def test_remark2_holds_when_the_entries_are_independent():
    """Ten independent physical parameters as W1: full Jacobian rank, 'holds'."""
    W1 = sp.Matrix([m_c, m_w, I_c, I_w, I_m, R, d, r, d11, d22])
    f = check_remark2(W1=W1)
    assert f.verdict == Verdict.HOLDS != REGISTRY["remark2"].expect, f.evidence
    assert len(PHYSICAL) == 22
