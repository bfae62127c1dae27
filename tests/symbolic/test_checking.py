"""The check framework: verdict helpers, certificates, the registry decorator."""

import math

import pytest
import sympy as sp

from dsclab.symbolic import checking as ck
from dsclab.symbolic.checking import (REGISTRY, CheckSpec, Finding, Verdict, check, identity,
                                      inequality, matrix_identity, run_check)

x, y = sp.symbols("x y", real=True)
p = sp.Symbol("p", positive=True)


def test_identity_holds_symbolically():
    assert identity(sp.sin(x)**2 + sp.cos(x)**2, sp.Integer(1)).verdict == Verdict.HOLDS


def test_identity_refuted_with_a_counterexample_that_plugs_in():
    f = identity(sp.sin(2 * x), 2 * sp.sin(x))
    assert f.verdict == Verdict.REFUTED
    xv = f.counterexample["x"]
    # plain floats: sin(2x) ≠ 2 sin x away from multiples of π (the sampler avoids them a.s.)
    assert abs(math.sin(2 * xv) - 2 * math.sin(xv)) > 1e-6


def test_identity_falls_back_to_numeric_only(monkeypatch):
    """A true identity that the simplifier cannot prove is 'numeric only', with N trials."""
    monkeypatch.setattr(ck, "is_zero", lambda e: False)
    f = identity(sp.sin(x)**2 + sp.cos(x)**2, sp.Integer(1), trials=50)
    assert f.verdict == Verdict.NUMERIC_ONLY
    assert "50 seeded random trials" in f.evidence


def test_matrix_identity_reports_shape_and_entries():
    assert matrix_identity(sp.Matrix([x]), sp.Matrix([x, x])).verdict == Verdict.REFUTED
    f = matrix_identity(sp.Matrix([x, y]), sp.Matrix([x, -y]))
    assert f.verdict == Verdict.REFUTED and "entry (2,1)" in f.evidence


def test_inequality_with_valid_certificate_holds():
    f = inequality(x**2 + y**2 - 2 * x * y, certificate=[(x - y)**2])
    assert f.verdict == Verdict.HOLDS and "certificate" in f.evidence


def test_inequality_rejects_a_wrong_certificate_but_finds_no_counterexample():
    f = inequality(x**2 + y**2, certificate=[(x - y)**2])
    assert f.verdict == Verdict.NUMERIC_ONLY
    assert "certificate rejected" in f.evidence


def test_inequality_rejects_a_term_that_is_not_manifestly_nonnegative():
    f = inequality(x**2, certificate=[x**2 - y + y])        # sums right, but term is x**2 (ok)
    assert f.verdict == Verdict.HOLDS
    f = inequality(x**2 + y**2, certificate=[x**2 + x * y, y**2 - x * y])
    assert f.verdict == Verdict.NUMERIC_ONLY and "not manifestly" in f.evidence
    assert inequality(sp.Integer(-1)).verdict == Verdict.REFUTED     # a negative constant


def test_inequality_refuted_counterexample_is_negative_in_plain_floats():
    f = inequality(p * x**2 - x + sp.Rational(1, 10))
    assert f.verdict == Verdict.REFUTED
    pv, xv = f.counterexample["p"], f.counterexample["x"]
    assert pv > 0
    assert pv * xv**2 - xv + 0.1 < 0          # exact sign, no tolerance needed


def test_inequality_uses_relations_and_numeric_substitutions():
    n = sp.Symbol("n", nonnegative=True)     # n = |x|, checked modulo n² = x²
    f = inequality(n**2 - x**2 + (n - 1)**2, certificate=[(n - 1)**2], relations={n**2: x**2})
    assert f.verdict == Verdict.HOLDS
    f = inequality(n - x**2, numeric_subs={n: sp.sqrt(x**2)})      # |x| − x² < 0 for |x| > 1
    assert f.verdict == Verdict.REFUTED


def test_check_decorator_enforces_the_name_and_unique_ids():
    with pytest.raises(NameError, match="check_demo_x"):
        @check("demo-x", claim="c", method="m", order=0)
        def wrong_name():
            return Finding(Verdict.HOLDS, "")
    try:
        @check("demo-x", claim="c", method="m", order=0)
        def check_demo_x():
            return Finding(Verdict.HOLDS, "")
        assert REGISTRY["demo-x"].func is check_demo_x
        with pytest.raises(KeyError, match="twice"):
            def other():
                return Finding(Verdict.HOLDS, "")
            other.__name__ = other.__qualname__ = "check_demo_x_other"
            other.__name__ = "check_demo_x"
            check("demo-x", claim="c", method="m", order=0)(other)
    finally:
        REGISTRY.pop("demo-x", None)


def test_run_check_reports_a_crash_as_error_and_times_it():
    spec = CheckSpec("boom", "c", "m", 0.0, lambda: 1 / 0)
    r = run_check(spec)
    assert r.verdict == Verdict.ERROR and not r.as_expected
    assert "ZeroDivisionError" in r.evidence and r.seconds >= 0


def test_result_dict_has_the_documented_fields():
    spec = CheckSpec("ok", "claim", "method", 0.0,
                     lambda: Finding(Verdict.REFUTED, "ev", counterexample={"x": 1.0}))
    d = run_check(spec).to_dict()
    assert set(d) >= {"id", "claim", "method", "verdict", "condition", "counterexample",
                      "evidence", "seconds", "differences"}
    assert d["verdict"] == "refuted" and d["counterexample"] == {"x": 1.0}
    # "ok" has no record in the expected file: that is a difference, never a silent pass
    assert [diff["field"] for diff in d["differences"]] == ["record"]


def test_run_check_compares_with_the_shipped_record():
    from dsclab.verify.studies.checks import registry
    r = run_check(registry()["eq13"])
    assert r.expect == Verdict.HOLDS and r.differences == () and r.as_expected


# --- refutes: the claim re-evaluated at a point ------------------------------------------

def test_identity_refutes_at_its_counterexample_and_not_where_it_holds():
    f = identity(sp.sin(2 * x), 2 * sp.sin(x))
    assert f.refutes(f.counterexample)
    assert not f.refutes({"x": 0.0})                   # sin 0 = 0 both sides
    assert not f.refutes({})                           # a point without x
    assert not f.refutes({"x": "not a number"})
    ok = identity(sp.sin(x)**2 + sp.cos(x)**2, sp.Integer(1))
    assert ok.verdict == Verdict.HOLDS and not ok.refutes({"x": 0.7})


def test_identity_refutes_is_false_where_evaluation_fails():
    f = identity(1 / (x - 1), sp.Integer(0))
    assert f.verdict == Verdict.REFUTED
    assert f.refutes({"x": 3.0}) and not f.refutes({"x": 1.0})     # 1/0 at x = 1


def test_identity_refutes_uses_the_checks_rtol():
    f = identity(x * (1 + sp.Rational(1, 10**6)), x, rtol=1e-3)
    assert f.verdict != Verdict.REFUTED and not f.refutes({"x": 1.0})
    g = identity(x * (1 + sp.Rational(1, 10**6)), x, rtol=1e-9)
    assert g.verdict == Verdict.REFUTED and g.refutes({"x": 1.0})


def test_matrix_identity_refutes_when_any_entry_fails():
    f = matrix_identity(sp.Matrix([x, y]), sp.Matrix([x, -y]))
    assert f.refutes({"x": 0.3, "y": 1.0}) and not f.refutes({"x": 0.3, "y": 0.0})
    ok = matrix_identity(sp.Matrix([x, 2 * x]), sp.Matrix([x, x + x]))
    assert ok.verdict == Verdict.HOLDS and not ok.refutes({"x": 1.0})
    assert matrix_identity(sp.Matrix([x]), sp.Matrix([x, x])).refutes({})


def test_inequality_refutes_below_minus_atol():
    f = inequality(p * x**2 - x + sp.Rational(1, 10))
    assert f.refutes(f.counterexample)
    assert not f.refutes({"p": 1.0, "x": 0.0})          # slack 0.1 ≥ 0
    assert not f.refutes({"p": 1.0})                    # x missing
    tight = inequality(x**2 - sp.Rational(1, 10**12), atol=1e-9)
    assert not tight.refutes({"x": 0.0})                # −1e-12 is within atol
    held = inequality(x**2 + y**2 - 2 * x * y, certificate=[(x - y)**2])
    assert held.verdict == Verdict.HOLDS and not held.refutes({"x": 1.0, "y": 2.0})
    n = sp.Symbol("n", nonnegative=True)
    sub = inequality(n - x**2, numeric_subs={n: sp.sqrt(x**2)})
    assert sub.refutes({"x": 2.0}) and not sub.refutes({"x": 0.5})
    assert inequality(sp.Integer(-1)).refutes({})
