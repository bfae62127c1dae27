"""Mutation tests of :mod:`dsclab.symbolic.boundary_layer`: ``eq30``, ``eq31``, ``eq32-Xi1``, ``eq32-Xi2``.

``eq30``/``eq31`` are recorded ``holds``: a sign or time-constant typo in
ẏ = −y/τ + Ξ must be refuted.  ``eq32-Xi1``/``eq32-Xi2`` are recorded
``misprint``: there the verdict can only leave 'misprint' towards 'holds', so
the tests show (i) the corrected Ξ flips it to 'holds', (ii) a typo put into
the corrected Ξ flips it back to 'misprint' with a counterexample, and (iii) a
second typo on top of the printed Ξ2 changes the diagnosis (the δ1 = δ2
condition disappears), so the check does not just echo 'misprint'.
"""

from __future__ import annotations

import pytest
import sympy as sp

from dsclab.symbolic.boundary_layer import (XBAR2_DOT, XBAR3_DOT, _D, check_eq30, check_eq31,
                                            check_eq32_Xi1, check_eq32_Xi2, eq28_y2, eq29_y3,
                                            eq30_Xi1, eq32_Xi1_printed, eq32_Xi2_printed,
                                            total_derivative)
from dsclab.symbolic.checking import REGISTRY, Verdict
from dsclab.symbolic.regressors import eq19_Phi1
from dsclab.symbolic.signals import S21, S22
from dsclab.symbolic.symbols import ahat3, delta1, delta2, k4, tau2, tau3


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


@pytest.mark.parametrize("printed", [
    pytest.param(lambda: _xi2_corrected().subs(k4, -k4), id="k4-sign-flipped"),
    pytest.param(lambda: _xi2_corrected() - _phi_phidot_term(), id="Phi1-Phi1dot-term-dropped"),
    pytest.param(lambda: eq32_Xi2_printed().subs(delta2, delta1 / sp.sqrt(2)),
                 id="2-delta-squared-written-delta-squared"),
])
def test_eq32_Xi2_typo_in_the_corrected_form_is_a_misprint_with_counterexample(printed):
    """Starting from the corrected Ξ2 (which holds), a typo flips it back to 'misprint'."""
    f = check_eq32_Xi2(printed=printed())
    assert f.verdict == Verdict.MISPRINT != check_eq32_Xi2(printed=_xi2_corrected()).verdict
    assert f.counterexample and f.corrected


def test_eq32_Xi2_second_typo_changes_the_diagnosis():
    """The printed Ξ2 is a misprint 'only if δ1 = δ2'; with k4 also sign-flipped no such
    condition exists: the verdict is still misprint but the δ-diagnosis is gone."""
    paper = check_eq32_Xi2()
    f = check_eq32_Xi2(printed=eq32_Xi2_printed().subs(k4, -k4))
    assert paper.condition == "printed = derived only if delta1 = delta2"
    assert f.verdict == Verdict.MISPRINT and f.condition is None
    assert f.counterexample


# --- eq32-Xi1 ----------------------------------------------------------------------------------

@pytest.mark.slow
def test_eq32_Xi1_holds_for_the_true_Xi1():
    """Ξ1 = −dx̄2/dt (the 2-vector of (30)) passed as 'printed' flips misprint → holds (≈ 5 s)."""
    f = check_eq32_Xi1(printed=eq30_Xi1())
    assert f.verdict == Verdict.HOLDS != REGISTRY["eq32-Xi1"].expect, f.evidence


def test_eq32_Xi1_vector_with_swapped_components_is_a_misprint_with_counterexample():
    """A 2-vector of the right shape but with its components swapped is compared entry by
    entry (not by the scalar-shape branch) and reported with a counterexample."""
    xi = eq30_Xi1()
    f = check_eq32_Xi1(printed=sp.Matrix([xi[1], xi[0]]))
    assert f.verdict == Verdict.MISPRINT
    assert "differs from −dx̄2/dt" in f.evidence
    assert f.counterexample and "vddot_r" in f.corrected
