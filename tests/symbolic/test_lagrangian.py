"""The independent Lagrangian derivation of (2) and the check ``eq2-lagrange``.

The check must hold for the paper's M and C(q̇) z and flip to ``refuted`` (with a
counterexample that really separates the two) for each mutation; the derived
model must be physically sane (M symmetric positive definite, A S = 0, no slip
of the contact points) and must not be built from the paper's formulas.
"""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from dsclab.symbolic import dynamics, kinematics, lagrangian
from dsclab.symbolic.checking import REGISTRY, Verdict, run_check
from dsclab.symbolic.dynamics import eq2_C, eq2_M, eq2_m11, eq2_m12
from dsclab.symbolic.kinematics import eq1_J
from dsclab.symbolic.lagrangian import (check_eq2_lagrange, lagrange_Cz, lagrange_M,
                                        lagrange_model)
from dsclab.symbolic.symbols import (I_c, I_m, I_w, R, d, m_c, m_w, r, x13, x21, x22)

PARAMS = (R, d, r, m_c, m_w, I_c, I_w, I_m)
SOURCE = Path(lagrangian.__file__)


def _paper_Cz() -> sp.Matrix:
    return eq2_C() * sp.Matrix([x21, x22])


def _m12_sign_flipped() -> sp.Matrix:
    m11, m12 = eq2_m11(), eq2_m12()
    return sp.Matrix([[m11, -m12], [-m12, m11]])


def _Cz_swapped() -> sp.Matrix:
    Cz = _paper_Cz()
    return sp.Matrix([Cz[1], Cz[0]])


def test_registered_with_expected_verdict():
    spec = REGISTRY["eq2-lagrange"]
    assert spec.func is check_eq2_lagrange
    assert spec.expect == Verdict.HOLDS and spec.order == 2.2


def test_check_holds_and_names_what_was_matched():
    f = check_eq2_lagrange()
    assert f.verdict == Verdict.HOLDS, f.evidence
    assert f.counterexample is None
    for name in ("m11", "m12", "C z"):
        assert name in f.evidence


@pytest.mark.parametrize("overrides", [
    pytest.param(lambda: {"M": _m12_sign_flipped()}, id="M-m12-sign-flipped"),
    pytest.param(lambda: {"M": eq2_M().subs(I_m, 0)}, id="M-without-I_m"),
    pytest.param(lambda: {"Cz": 2 * _paper_Cz()}, id="Cz-factor-2"),
    pytest.param(lambda: {"Cz": _Cz_swapped()}, id="Cz-entries-swapped"),
    pytest.param(lambda: {"Cz": -_paper_Cz()}, id="Cz-sign-flipped"),
])
def test_mutations_are_refuted_with_a_counterexample(overrides):
    kwargs = overrides()
    f = check_eq2_lagrange(**kwargs)
    assert f.verdict == Verdict.REFUTED, f.evidence
    assert f.counterexample
    # The counterexample is a genuine witness: derived and mutated differ there.
    # The counterexample names the symbols of the first entry that failed.
    (key, mutated), = kwargs.items()
    derived = lagrange_M() if key == "M" else lagrange_Cz()
    point = {s: f.counterexample[s.name] for s in derived.free_symbols | mutated.free_symbols
             if s.name in f.counterexample}
    gaps = [float(sp.Abs(e.subs(point))) for e in derived - mutated
            if e.free_symbols <= set(point)]
    assert gaps and max(gaps) > 1e-9


def test_run_check_holds_from_a_cold_cache():
    # Its time is measured by benchmarks/bench_checks.py, not asserted here (shared, noisy
    # machines: a wall-time assertion failed under load while the check itself was right).
    lagrangian.lagrange_model.cache_clear()
    lagrangian._geometry.cache_clear()
    result = run_check(REGISTRY["eq2-lagrange"])
    assert result.as_expected, result.evidence
    assert result.seconds > 0.0


def test_derived_M_is_symmetric_positive_definite(rng):
    M = lagrange_M()
    assert (M - M.T).is_zero_matrix                      # exactly, symbolically
    f = sp.lambdify(PARAMS, M, modules="numpy")
    for _ in range(200):
        vals = rng.uniform(0.1, 10.0, size=len(PARAMS))
        Mn = np.array(f(*vals), dtype=float)
        eig = np.linalg.eigvalsh(Mn)
        # eigvalsh is backward stable: |error| ≲ n·eps·‖M‖ ≈ 4e-16·λmax, so a margin
        # of 1e-12·λmax is far above rounding; for parameters in [0.1, 10] the true
        # λmin ≥ I_w ≥ 0.1 and λmax ≲ 1e7, so λmin/λmax ≥ 1e-8 and no false failure.
        assert eig[0] > 1e-12 * eig[-1], (vals, eig)


def test_constraints_are_consistent_with_kinematics_1():
    m = lagrange_model()
    assert (m.A * m.S).applyfunc(sp.simplify).is_zero_matrix
    assert m.slip.is_zero_matrix
    # The derived admissible velocities reproduce J(q) of (1), i.e. the right
    # wheel is on the side that makes θ̇ = r (v1 − v2) / (2R).
    assert (m.S[:3, :] - eq1_J(x13)).applyfunc(sp.simplify).is_zero_matrix
    assert m.S[3:, :] == sp.eye(2)
    assert m.input_gain == sp.eye(2)


def test_results_are_free_of_dynamicsymbols():
    m = lagrange_model()
    assert m.M.free_symbols <= set(PARAMS)
    assert m.Cz.free_symbols <= set(PARAMS) | {x21, x22}
    assert m.S.free_symbols <= set(PARAMS) | {x13}


def test_lagrange_M_returns_a_copy_of_the_cache():
    M = lagrange_M()
    M[0, 0] = 0
    assert lagrange_M()[0, 0] != 0


#: The paper's formulas for the model; the derivation must not touch them.
PAPER_NAMES = {n for n in (*dynamics.__all__, *kinematics.__all__) if not n.startswith("check_")}


def test_paper_formulas_only_used_as_defaults_of_the_check():
    tree = ast.parse(SOURCE.read_text(encoding="utf-8"))
    allowed = {id(n) for fn in ast.walk(tree)
               if isinstance(fn, ast.FunctionDef) and fn.name == "check_eq2_lagrange"
               for n in ast.walk(fn)}
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module in ("dynamics", "kinematics"):
            imported |= {a.name for a in node.names}
            assert node.module == "dynamics"                 # nothing from (1)/(6)
    assert imported <= {"eq2_M", "eq2_C"}
    uses = [n for n in ast.walk(tree) if isinstance(n, ast.Name) and n.id in PAPER_NAMES]
    assert uses, "check_eq2_lagrange should default to the paper's eq2_M / eq2_C"
    assert all(id(n) in allowed for n in uses), [n.id for n in uses if id(n) not in allowed]


def test_derivation_runs_with_the_paper_formulas_disabled(monkeypatch):
    def boom(*args, **kwargs):
        raise AssertionError("the derivation called a formula of the paper")

    reference = lagrange_model()
    for module in (dynamics, kinematics, lagrangian):
        for name in PAPER_NAMES:
            if hasattr(module, name):
                monkeypatch.setattr(module, name, boom)
    lagrangian.lagrange_model.cache_clear()
    lagrangian._geometry.cache_clear()
    try:
        fresh = lagrange_model()
    finally:
        lagrangian.lagrange_model.cache_clear()
    assert fresh == reference

