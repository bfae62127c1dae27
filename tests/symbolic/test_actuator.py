"""Mutation tests of the checks ``eq5`` and ``eq8`` (:mod:`dsclab.symbolic.actuator`).

A dropped gear ratio, a swapped wheel index or a sign typo in (5) or (8) must
be refuted with a counterexample; the unmutated expressions through the same
keywords give the recorded verdict ``holds``.  At each counterexample the
mutated entry is compared in plain floats with the motor model (3)–(4):
τ_1 = n1 k_t1 i_a1, u_1 = r_a1 i_a1 + l_a1 i̇_a1 + n1 k_e1 v_1.
"""

from __future__ import annotations

import pytest
import sympy as sp

from dsclab.symbolic.actuator import (K_E, K_T, L_a, N, R_a, check_eq5, check_eq8,
                                      eq5_torque, eq5_voltage, eq8_actuator)
from dsclab.symbolic.checking import REGISTRY, Verdict
from dsclab.symbolic.symbols import n1, n2, r_a1, r_a2, u1, u2, x21, x22, x31, x32

X2 = sp.Matrix([x21, x22])
X3 = sp.Matrix([x31, x32])


def _u1(c):
    """u_1 of (3)–(4) in floats (first wheel)."""
    return c["r_a1"] * c["x31"] + c["l_a1"] * c["iadot_1"] + c["n_1"] * c["k_e1"] * c["x21"]


@pytest.mark.parametrize("cid, run", [
    pytest.param("eq5", lambda: check_eq5(torque=eq5_torque(), voltage=eq5_voltage()), id="eq5"),
    pytest.param("eq8", lambda: check_eq8(printed=eq8_actuator()), id="eq8"),
])
def test_unmutated_expression_through_the_keyword_gives_the_recorded_verdict(cid, run):
    """The paper's (5) and (8) passed explicitly hold, as recorded."""
    assert run().verdict == REGISTRY[cid].expect == Verdict.HOLDS


def test_eq5_torque_without_gear_ratio_is_refuted_at_a_point_where_it_differs():
    """τ = K_T i_a (N dropped) is refuted; there k_t1 i_a1 ≠ n1 k_t1 i_a1."""
    f = check_eq5(torque=K_T() * X3)
    assert f.verdict == Verdict.REFUTED != REGISTRY["eq5"].expect, f.evidence
    c = f.counterexample
    assert c and abs(c["k_t1"] * c["x31"] - c["n_1"] * c["k_t1"] * c["x31"]) > 1e-6


@pytest.mark.parametrize("voltage, entry", [
    pytest.param(lambda: R_a() * X3 + L_a() * sp.Matrix(sp.symbols("iadot_1 iadot_2", real=True))
                 + K_E() * X2,
                 lambda c: c["r_a1"] * c["x31"] + c["l_a1"] * c["iadot_1"] + c["k_e1"] * c["x21"],
                 id="back-emf-without-gear-ratio"),
    pytest.param(lambda: eq5_voltage().subs({n1: n2, n2: n1}, simultaneous=True),
                 lambda c: c["r_a1"] * c["x31"] + c["l_a1"] * c["iadot_1"]
                 + c["n_2"] * c["k_e1"] * c["x21"], id="gear-indices-swapped"),
])
def test_eq5_voltage_mutation_is_refuted_at_a_separating_point(voltage, entry):
    """A typo in the voltage line of (5) is refuted; at the point u_1 ≠ the motor model's."""
    f = check_eq5(voltage=voltage())
    assert f.verdict == Verdict.REFUTED != REGISTRY["eq5"].expect, f.evidence
    c = f.counterexample
    assert c and abs(entry(c) - _u1(c)) > 1e-6


@pytest.mark.parametrize("mutated", [
    pytest.param(lambda: L_a().inv() * (sp.Matrix([u1, u2]) - R_a() * X3 + N() * K_E() * X2),
                 id="back-emf-sign-flipped"),
    pytest.param(lambda: eq8_actuator().subs({r_a1: r_a2, r_a2: r_a1}, simultaneous=True),
                 id="resistance-indices-swapped"),
])
def test_eq8_mutation_is_refuted(mutated):
    """A sign or index typo in (8) is refuted with a counterexample."""
    f = check_eq8(printed=mutated())
    assert f.verdict == Verdict.REFUTED != REGISTRY["eq8"].expect, f.evidence
    assert f.counterexample
