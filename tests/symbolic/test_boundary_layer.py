"""Mutation tests of :mod:`dsclab.symbolic.boundary_layer`: ``eq30``, ``eq31``, ``eq32-Xi1``, ``eq32-Xi2``.

``eq30``/``eq31`` are recorded ``holds``: a sign or time-constant typo in
ẏ = −y/τ + Ξ must be refuted.  ``eq32-Xi1``/``eq32-Xi2`` are recorded
``misprint``: there the verdict can only leave 'misprint' towards 'holds', so
the tests show each outcome: the corrected Ξ flips it to 'holds', a misprint of
the kind the check recognises (Ξ2: the coefficient of the product-rule group;
Ξ1: a scalar for a component, the v̈_r term omitted) stays 'misprint', and any
other wrong form is 'refuted' with a counterexample.

The last section feeds the rewired checks (eq11, eq13, eq19, eq25, eq30,
eq31) controller chains with assembly mistakes through their ``chain``
keyword: each mistake must change at least one verdict.
"""

from __future__ import annotations

import pytest
import sympy as sp

from dsclab.symbolic.boundary_layer import (XBAR2_DOT, XBAR3_DOT, _D, check_eq30, check_eq31,
                                            check_eq32_Xi1, check_eq32_Xi2, eq28_y2, eq29_y3,
                                            eq30_Xi1, eq32_Xi1_printed, eq32_Xi2_printed,
                                            total_derivative)
from dsclab.symbolic import signals as sg
from dsclab.symbolic.checking import REGISTRY, Verdict
from dsclab.symbolic.closed_loop import chain_map
from dsclab.symbolic.error_surfaces import check_eq11, check_eq13
from dsclab.symbolic.regressors import check_eq19, check_eq25, eq19_Phi1
from dsclab.symbolic.signals import S21, S22
from dsclab.symbolic.symbols import ahat3, delta1, delta2, k4, tau2, tau3, vddot_r, x2f1


def _xi2_corrected() -> sp.Matrix:
    """(32)'s Ξ2 with 2δ2² corrected to 2δ1² (the δ of x̄3 in (21))."""
    return eq32_Xi2_printed().subs(delta2, delta1)


def _phi_phidot_term() -> sp.Matrix:
    """â3 Φ1 Φ̇1ᵀ S2 / (2δ1²), one of the four product-rule terms of Ξ2."""
    P = eq19_Phi1()
    return ahat3 * P * total_derivative(P, _D).T * sp.Matrix([S21, S22]) / (2 * delta1**2)


@pytest.mark.parametrize("cid, run", [
    pytest.param("eq30", lambda: check_eq30(printed=-eq28_y2() / tau2 - XBAR2_DOT), id="eq30"),
    pytest.param("eq31", lambda: check_eq31(printed=-eq29_y3() / tau3 - XBAR3_DOT), id="eq31"),
    pytest.param("eq32-Xi1", lambda: check_eq32_Xi1(printed=eq32_Xi1_printed()), id="eq32-Xi1"),
    pytest.param("eq32-Xi2", lambda: check_eq32_Xi2(printed=eq32_Xi2_printed()), id="eq32-Xi2"),
])
def test_unmutated_expression_through_the_keyword_gives_the_recorded_verdict(cid, run):
    """The paper's expressions passed explicitly reproduce the registry's verdict."""
    assert run().verdict == REGISTRY[cid].expect


@pytest.mark.parametrize("check, printed", [
    pytest.param(check_eq30, lambda: eq28_y2() / tau2 - XBAR2_DOT, id="eq30-y2-sign"),
    pytest.param(check_eq30, lambda: -eq28_y2() / tau3 - XBAR2_DOT, id="eq30-tau3-for-tau2"),
    pytest.param(check_eq31, lambda: -eq29_y3() / tau3 + XBAR3_DOT, id="eq31-Xi2-sign"),
    pytest.param(check_eq31, lambda: -eq29_y3() / tau2 - XBAR3_DOT, id="eq31-tau2-for-tau3"),
])
def test_boundary_layer_dynamics_mutation_is_refuted(check, printed):
    """A sign or time-constant typo in (30)/(31) is refuted with a counterexample."""
    f = check(printed=printed())
    assert f.verdict == Verdict.REFUTED, f.evidence
    assert f.counterexample


# --- eq32-Xi2 ----------------------------------------------------------------------------------

def test_eq32_Xi2_corrected_to_delta1_holds():
    """With 2δ1² (as in x̄3 of (21)) Ξ2 of (32) is −dx̄3/dt exactly: misprint → holds."""
    f = check_eq32_Xi2(printed=_xi2_corrected())
    assert f.verdict == Verdict.HOLDS != REGISTRY["eq32-Xi2"].expect, f.evidence


def test_eq32_Xi2_coefficient_typo_in_the_corrected_form_is_a_misprint():
    """2δ1² written δ1² (no δ2 at all): printed − derived is a gains-only multiple of the
    product-rule group, a misprint of its coefficient with no gain relation that removes it."""
    f = check_eq32_Xi2(printed=eq32_Xi2_printed().subs(delta2, delta1 / sp.sqrt(2)))
    assert f.verdict == Verdict.MISPRINT and f.condition is None and f.condition_expr is None
    assert f.counterexample and f.corrected and f.refutes(f.counterexample)


@pytest.mark.parametrize("printed", [
    pytest.param(lambda: _xi2_corrected().subs(k4, -k4), id="k4-sign-flipped"),
    pytest.param(lambda: _xi2_corrected() - _phi_phidot_term(), id="Phi1-Phi1dot-term-dropped"),
    pytest.param(lambda: eq32_Xi2_printed().subs(k4, -k4), id="printed-with-k4-sign-flipped"),
])
def test_eq32_Xi2_wrong_form_is_refuted_with_counterexample(printed):
    """A Ξ2 that is not the derived one up to the coefficient of the product-rule group is
    refuted (no longer reported as a misprint), and the counterexample separates it."""
    f = check_eq32_Xi2(printed=printed())
    assert f.verdict == Verdict.REFUTED != REGISTRY["eq32-Xi2"].expect, f.evidence
    assert f.counterexample and f.refutes(f.counterexample)


def test_eq32_Xi2_paper_condition_is_delta1_equals_delta2():
    """The paper's Ξ2: misprint 'only if δ1 = δ2', as text and as condition_expr."""
    f = check_eq32_Xi2()
    assert f.condition == "printed = derived only if delta1 = delta2"
    assert f.condition_expr == sp.Eq(delta2, delta1)
    assert f.corrected_expr == sp.Eq(sp.Symbol("xi2_group_coefficient"), 1 / (2 * delta1**2))
    assert f.refutes(f.counterexample)


# --- eq32-Xi1 ----------------------------------------------------------------------------------

@pytest.mark.slow
def test_eq32_Xi1_holds_for_the_true_Xi1():
    """Ξ1 = −dx̄2/dt (the 2-vector of (30)) passed as 'printed' flips misprint → holds (≈ 5 s)."""
    f = check_eq32_Xi1(printed=eq30_Xi1())
    assert f.verdict == Verdict.HOLDS != REGISTRY["eq32-Xi1"].expect, f.evidence


def test_eq32_Xi1_paper_form_is_the_first_component_without_the_vddot_term():
    """The printed scalar is recognised as component 1 of −dx̄2/dt without its v̈_r term."""
    f = check_eq32_Xi1()
    assert f.verdict == Verdict.MISPRINT and "component 1" in f.evidence
    assert "without its term" in f.evidence and f.refutes(f.counterexample)
    assert f.corrected_expr.has(vddot_r)


def test_eq32_Xi1_vector_without_the_vddot_terms_is_a_misprint():
    """The right 2-vector with the v̈_r terms dropped is the recognised misprint."""
    f = check_eq32_Xi1(printed=eq30_Xi1().subs(vddot_r, 0))
    assert f.verdict == Verdict.MISPRINT and "without the v̈_r terms" in f.evidence
    assert f.refutes(f.counterexample)


@pytest.mark.parametrize("printed", [
    pytest.param(lambda: sp.Matrix([eq30_Xi1()[1], eq30_Xi1()[0]]), id="components-swapped"),
    pytest.param(lambda: -eq32_Xi1_printed(), id="printed-sign-flipped"),
    pytest.param(lambda: eq32_Xi1_printed() + sp.Matrix([k4]), id="printed-plus-a-gain"),
])
def test_eq32_Xi1_wrong_form_is_refuted_with_counterexample(printed):
    """A Ξ1 that is neither −dx̄2/dt nor one of the recognised misprints is refuted."""
    f = check_eq32_Xi1(printed=printed())
    assert f.verdict == Verdict.REFUTED != REGISTRY["eq32-Xi1"].expect, f.evidence
    assert f.counterexample and f.refutes(f.counterexample)


# --- assembly mistakes in the controller chain ---------------------------------------------------

def _chain(**rows):
    """chain_map() with some definitions replaced (symbol name → new definition)."""
    chain = chain_map()
    by_name = {s.name: s for s in chain}
    for name, expr in rows.items():
        chain[by_name[name]] = expr
    return chain


def _swap(a, b):
    chain = chain_map()
    return {**chain, a: chain[b], b: chain[a]}


#: (id, mutated chain): the mistakes of the issue, each a one-line slip in assembling the chain.
CHAIN_MUTATIONS = [
    pytest.param(lambda: _swap(sg.S11, sg.S12), id="S11-S12-swapped"),
    pytest.param(lambda: {**chain_map(), sg.Sb13: -chain_map()[sg.Sb13]}, id="Sbar13-sign"),
    pytest.param(lambda: _swap(sg.S21, sg.S22), id="S2-rows-swapped"),
    pytest.param(lambda: {**chain_map(), sg.S31: -chain_map()[sg.S31],
                          sg.S32: -chain_map()[sg.S32]}, id="S3-sign"),
    pytest.param(lambda: _swap(sg.xbar21, sg.xbar22), id="xbar2-rows-swapped"),
    pytest.param(lambda: {**chain_map(), sg.x2fdot1: (sg.xbar22 - x2f1) / tau2},
                 id="x2fdot1-wired-to-xbar22"),
]

_REWIRED = {"eq11": check_eq11, "eq13": check_eq13, "eq19": check_eq19, "eq25": check_eq25,
            "eq30": check_eq30, "eq31": check_eq31}


def test_unmutated_chain_through_the_keyword_gives_the_recorded_verdicts():
    """chain_map() passed explicitly reproduces every rewired check's recorded verdict."""
    for cid, run in _REWIRED.items():
        assert run(chain=chain_map()).verdict == REGISTRY[cid].expect, cid


@pytest.mark.parametrize("mutated", CHAIN_MUTATIONS)
def test_assembly_mistake_in_the_chain_changes_a_verdict(mutated):
    """Each mistake in assembling the controller changes the verdict of at least one of
    eq11, eq13, eq19, eq25, eq30, eq31 (they differentiate the chain, not a retyped copy)."""
    chain = mutated()
    changed = {cid: f.verdict for cid, run in _REWIRED.items()
               if (f := run(chain=chain)).verdict != REGISTRY[cid].expect}
    assert changed, "no rewired check noticed the mistake"
    assert Verdict.REFUTED in changed.values(), changed


@pytest.mark.parametrize("mutated, cid", [
    pytest.param(lambda: _swap(sg.S11, sg.S12), "eq11", id="S11-S12-swapped-eq11"),
    pytest.param(lambda: {**chain_map(), sg.Sb13: -chain_map()[sg.Sb13]}, "eq11",
                 id="Sbar13-sign-eq11"),
    pytest.param(lambda: _swap(sg.S21, sg.S22), "eq19", id="S2-rows-swapped-eq19"),
    pytest.param(lambda: {**chain_map(), sg.S31: -chain_map()[sg.S31]}, "eq25", id="S31-sign-eq25"),
    pytest.param(lambda: _swap(sg.xbar21, sg.xbar22), "eq30", id="xbar2-rows-swapped-eq30"),
    pytest.param(lambda: {**chain_map(), sg.x2fdot1: (sg.xbar22 - x2f1) / tau2}, "eq30",
                 id="x2fdot1-wired-to-xbar22-eq30"),
])
def test_each_assembly_mistake_is_refuted_by_the_check_of_its_equation(mutated, cid):
    """The check of the equation the mistake breaks refutes it, with a counterexample its
    ``refutes`` confirms."""
    f = _REWIRED[cid](chain=mutated())
    assert f.verdict == Verdict.REFUTED, f.evidence
    assert f.counterexample and f.refutes(f.counterexample)


def test_S13_sign_in_the_chain_is_refuted_by_eq13():
    """S13 := −(S̄13 + arctan(k1 S12 v_r)) breaks (13) but not (11)."""
    chain = {**chain_map(), sg.S13: -chain_map()[sg.S13]}
    assert check_eq11(chain=chain).verdict == Verdict.HOLDS
    assert check_eq13(chain=chain).verdict == Verdict.REFUTED
