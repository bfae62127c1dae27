"""Mutation tests of the checks ``property-M`` and ``eq7`` (:mod:`dsclab.symbolic.dynamics`).

``property-M`` must refute a non-symmetric or indefinite inertia matrix (and
keep ``holds`` for a changed matrix that is still positive definite), ``eq7``
must refute a mistyped state-space form of (2).  The unmutated expressions
passed through the same keywords give the recorded verdicts.  The indefinite
counterexample is re-evaluated with the hand-written formulas of (2).
"""

from __future__ import annotations

import pytest
import sympy as sp

from dsclab.symbolic.actuator import eq5_torque
from dsclab.symbolic.checking import REGISTRY, Verdict
from dsclab.symbolic.dynamics import (check_eq7, check_property_M, eq2_C, eq2_D, eq2_M,
                                      eq2_m11, eq2_m12, eq2_tau_d, eq7_dynamics)
from dsclab.symbolic.symbols import I_w, x21, x22


def _m12(c) -> float:
    """m12 = r²/(4R²) (m R² − I) of (2), in floats."""
    m = c["m_c"] + 2 * c["m_w"]
    inertia = c["m_c"] * c["d"]**2 + 2 * c["m_w"] * c["R"]**2 + c["I_c"] + 2 * c["I_m"]
    return 0.25 * c["r"]**2 / c["R"]**2 * (m * c["R"]**2 - inertia)


def _eq7(*, tau_sign=-1, m12_sign=-1) -> sp.Matrix:
    """(7) written out by hand, with optional sign typos."""
    x2 = sp.Matrix([x21, x22])
    m11, m12 = eq2_m11(), eq2_m12()
    rhs = -eq2_C() * x2 - eq2_D() * x2 + tau_sign * eq2_tau_d() + eq5_torque()
    M_inv = sp.Matrix([[m11, m12_sign * m12], [m12_sign * m12, m11]]) / (m11**2 - m12**2)
    return M_inv * rhs


@pytest.mark.parametrize("cid, run", [
    pytest.param("property-M", lambda: check_property_M(M=eq2_M()), id="property-M"),
    pytest.param("eq7", lambda: check_eq7(printed=eq7_dynamics()), id="eq7"),
    pytest.param("eq7", lambda: check_eq7(printed=_eq7()), id="eq7-written-by-hand"),
])
def test_unmutated_expression_through_the_keyword_gives_the_recorded_verdict(cid, run):
    """The paper's M and (7) (also re-typed by hand) give the recorded verdict, holds."""
    assert run().verdict == REGISTRY[cid].expect == Verdict.HOLDS


def test_property_M_refutes_an_asymmetric_M():
    """m21 = −m12 (a sign typo in one entry) is refuted as 'not symmetric'."""
    M = eq2_M()
    f = check_property_M(M=sp.Matrix([[M[0, 0], M[0, 1]], [-M[0, 1], M[0, 0]]]))
    assert f.verdict == Verdict.REFUTED != REGISTRY["property-M"].expect
    assert "not symmetric" in f.evidence


def test_property_M_refutes_swapped_entries_at_a_point_where_m12_is_not_positive():
    """With m11 and m12 swapped, the (1,1) entry m12 can be ≤ 0: the counterexample shows it."""
    M = eq2_M()
    f = check_property_M(M=sp.Matrix([[M[0, 1], M[0, 0]], [M[0, 0], M[0, 1]]]))
    assert f.verdict == Verdict.REFUTED != REGISTRY["property-M"].expect, f.evidence
    assert f.counterexample
    assert all(v > 0 for v in f.counterexample.values())      # physical parameters
    assert _m12(f.counterexample) <= 0.0


def test_property_M_keeps_holds_for_a_change_that_leaves_M_positive_definite():
    """Not over-eager: without I_w, M is still positive definite (m11 − m12 = r² I/(2R²))."""
    assert check_property_M(M=eq2_M().subs(I_w, 0)).verdict == Verdict.HOLDS


@pytest.mark.parametrize("mutated", [
    pytest.param(lambda: _eq7(tau_sign=+1), id="disturbance-sign-flipped"),
    pytest.param(lambda: _eq7(m12_sign=+1), id="M-inverse-off-diagonal-sign"),
])
def test_eq7_mutation_is_refuted(mutated):
    """A sign typo in (7) is refuted with a counterexample."""
    f = check_eq7(printed=mutated())
    assert f.verdict == Verdict.REFUTED != REGISTRY["eq7"].expect, f.evidence
    assert f.counterexample
