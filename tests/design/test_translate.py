"""Tests of :mod:`dsclab.design.translate`, the SymPy → CasADi translator.

The central test is differential: every ``eqN_*`` expression of
:mod:`dsclab.symbolic` is translated onto ``casadi.SX`` symbols and compared with
SymPy's own numeric evaluation (mpmath) at seeded random points.
"""

from __future__ import annotations

import importlib
import itertools
import math
import pkgutil
import re
from types import SimpleNamespace

import casadi as ca
import mpmath
import numpy as np
import pytest
import sympy as sp

import dsclab.symbolic as symbolic
from dsclab.design.translate import (CasadiPrinter, TranslationError, casadi_sinc,
                                     lambdify_casadi, translate_chain)
from dsclab.symbolic.virtual_control import eq14_alpha2_integral

N_POINTS = 50


# --- collecting every eqN_* function of the symbolic package ---------------------------

def _collect_eq_functions() -> dict[str, object]:
    """name → function, for every public callable named ``eq*`` in a symbolic module's ``__all__``."""
    found: dict[str, object] = {}
    for info in pkgutil.iter_modules(symbolic.__path__):
        if info.name == "printed":   # the paper's forms restated for the assembly checks, which
            continue                 # compare them with the chain (tests/symbolic/test_assembly.py)
        module = importlib.import_module(f"{symbolic.__name__}.{info.name}")
        for name in getattr(module, "__all__", ()):
            obj = getattr(module, name)
            if re.match(r"eq\d", name) and callable(obj):   # equation-tagged: eq<number>_…
                assert found.get(name, obj) is obj, f"two different functions named {name}"
                found[name] = obj
    return dict(sorted(found.items()))


EQ_FUNCTIONS = _collect_eq_functions()

#: Functions not translated here, with the reason.
SKIPPED = {
    # Returns a dict of substitutions {θ̇_mj: n_j v_j, τ_j: n_j τ_mj}, not an expression;
    # its values are the products of eq3_motor / eq5_torque, which are tested.
    "eq4_gear": dict,
    # The printed α2 of (14) as an unevaluated Integral: the translator must refuse it
    # (test_integral_is_refused); its closed form eq14_alpha2 is tested here and against
    # quadrature in tests/design/test_functions.py.
    "eq14_alpha2_integral": sp.Integral,
    # V̇2 along the closed loop with the change of variables it is written in, (V2dot, {F1, F2}):
    # a derivation for check eq37 (tests/symbolic/test_lyapunov.py), not a law the simulator runs.
    "eq37_V2dot_derived": tuple,
}

TRANSLATED = [name for name in EQ_FUNCTIONS if name not in SKIPPED]


def _elements(result) -> list[sp.Expr]:
    """Scalar expressions of an Expr, a Matrix, or a tuple of those (eq3_motor)."""
    parts = result if isinstance(result, tuple) else (result,)
    out: list[sp.Expr] = []
    for part in parts:
        if isinstance(part, sp.MatrixBase):
            out.extend(part)            # row by row
        else:
            out.append(part)
    return out


def _casadi_function(expr: sp.Expr) -> tuple[list[sp.Symbol], ca.Function]:
    """Translate ``expr`` onto SX symbols (sorted free symbols) and wrap it in a Function."""
    free = sorted(expr.free_symbols, key=lambda s: s.name)
    sx = [ca.SX.sym(s.name) for s in free]
    out = lambdify_casadi(free, [expr])(*sx)[0]
    return free, ca.Function("f", sx, [ca.SX(out)])


def _random_point(rng, symbols) -> list[float]:
    """Positive parameters in [0.1, 3], real signals in [-2, 2]."""
    return [float(rng.uniform(0.1, 3.0)) if s.is_positive else float(rng.uniform(-2.0, 2.0))
            for s in symbols]


def _compare_with_sympy(name: str, rng) -> None:
    """Raise AssertionError if the CasADi translation of ``name`` differs from SymPy's evaluation."""
    for i, expr in enumerate(_elements(EQ_FUNCTIONS[name]())):
        free, f = _casadi_function(expr)
        reference = sp.lambdify(free, expr, "mpmath")
        got, want = [], []
        with mpmath.workprec(53):           # IEEE double precision, like CasADi
            for _ in range(N_POINTS):
                point = _random_point(rng, free)
                got.append(float(f.call(point)[0]))
                want.append(float(reference(*[mpmath.mpf(v) for v in point])))
        # Both sides are double-precision evaluations of the same formula; they differ only by
        # the order of operations (a few ulps, measured ≤ 3e-15 relative).  rtol 1e-12 leaves a
        # margin of ~300 for condition numbers yet catches any wrong coefficient; atol 1e-13
        # covers entries that cancel to ~0 (terms here are ≤ ~100, so a few ulps of them).
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-13,
                                   err_msg=f"{name} element {i}: {expr}")


def test_every_eq_function_is_classified():
    """Each eq* function returns an Expr, a Matrix or a tuple of Matrices, or is in SKIPPED."""
    assert len(EQ_FUNCTIONS) >= 35
    assert "eq3_motor" in TRANSLATED and "eq26_u" in TRANSLATED
    for name, func in EQ_FUNCTIONS.items():
        result = func()
        if name in SKIPPED:
            assert isinstance(result, SKIPPED[name]), name
        elif isinstance(result, tuple):
            assert all(isinstance(r, (sp.Expr, sp.MatrixBase)) for r in result), name
        else:
            assert isinstance(result, (sp.Expr, sp.MatrixBase)), name
            assert not result.has(sp.Integral), name


@pytest.mark.parametrize("name", TRANSLATED)
def test_translation_matches_sympy(name, rng):
    _compare_with_sympy(name, rng)


def test_comparison_catches_a_broken_printer(monkeypatch, rng):
    """Mutation check: printing ½ as 0.25 must make the (14) comparison fail."""
    monkeypatch.setattr(CasadiPrinter, "_print_Half", lambda self, expr: "0.25")
    with pytest.raises(AssertionError):
        _compare_with_sympy("eq14_h1", rng)      # h1 has ½ (k1 v_r)⁴ S11³


# --- numeric constants ----------------------------------------------------------------

def _translated_constant(c: sp.Expr) -> float:
    """The value CasADi computes for ``c * x`` at x = 1 (multiplying by 1.0 is exact)."""
    x = sp.Symbol("x", real=True)
    X = ca.SX.sym("X")
    out = lambdify_casadi([x], [c * x])(X)[0]
    return float(ca.Function("f", [X], [out])(1.0))


def assert_same_double(got: float, want: float) -> None:
    """Bit-for-bit equality of two doubles (sign of zero included)."""
    assert float(got).hex() == float(want).hex(), f"{got!r} != {want!r}"


CONSTANTS = [
    pytest.param(sp.Float(0.2613), 0.2613, id="0.2613"),
    pytest.param(sp.Float(-0.2613), -0.2613, id="-0.2613"),
    pytest.param(sp.Float(1e-10), 1e-10, id="1e-10"),
    pytest.param(sp.Float("62.55"), 62.55, id="62.55"),
    pytest.param(sp.Rational(7, 4), 1.75, id="Rational(7,4)"),
    pytest.param(sp.Rational(1, 3), 1 / 3, id="Rational(1,3)"),
    pytest.param(sp.pi, math.pi, id="pi"),
    pytest.param(sp.Float("0.12345678901234567", 17), float("0.12345678901234567"),
                 id="Float-17-digits"),
    pytest.param(sp.E, math.e, id="E"),
    pytest.param(sp.GoldenRatio, (1 + math.sqrt(5)) / 2, id="GoldenRatio"),
]


@pytest.mark.parametrize(("constant", "value"), CONSTANTS)
def test_constants_survive_exactly(constant, value):
    assert_same_double(float(constant), value)       # the oracle is the Python float itself
    assert_same_double(_translated_constant(constant), value)


def test_constant_check_catches_a_broken_printer(monkeypatch):
    """Mutation check: a printer rounding floats to 2 digits must fail the constant comparison."""
    monkeypatch.setattr(CasadiPrinter, "_print_Float",
                        lambda self, expr: repr(round(float(expr), 2)))
    with pytest.raises(AssertionError):
        assert_same_double(_translated_constant(sp.Float(0.2613)), 0.2613)


# --- Piecewise and logic ---------------------------------------------------------------

x, y = sp.symbols("x y", real=True)
D = 1e-9    # distance from a boundary, far above the ulp of the boundary values used

PIECEWISE = [
    pytest.param(sp.Piecewise((x, x < 1), (2 * x, True)),
                 [1 - D, 1.0, 1 + D], [0.0], id="strict<"),
    pytest.param(sp.Piecewise((x**2 + 5, x <= 0), (sp.sin(x), True)),
                 [-D, 0.0, D], [0.0], id="non-strict<="),
    pytest.param(sp.Piecewise((1, sp.And(x > 0, y < 1)), (2, sp.Or(x < -1, y >= 2)), (3, True)),
                 [-1 - D, -1.0, -1 + D, -D, 0.0, D, 3.0],
                 [-5.0, 1 - D, 1.0, 1 + D, 2 - D, 2.0, 2 + D], id="And-Or"),
    pytest.param(sp.Piecewise((x + 10, sp.Not(sp.And(x > 0, y > 0))), (y - 10, True)),
                 [-D, 0.0, D], [-D, 0.0, D], id="Not-And"),
    pytest.param(sp.Piecewise((x, sp.Xor(x < 0, y < 0)), (y, True)),
                 [-D, 0.0, D], [-D, 0.0, D], id="Xor"),
]


@pytest.mark.parametrize(("expr", "xs", "ys"), PIECEWISE)
def test_piecewise_picks_the_right_branch(expr, xs, ys):
    assert CasadiPrinter().doprint(expr).startswith("if_else(")
    free, f = _casadi_function(expr)
    assert free == sorted(expr.free_symbols, key=lambda s: s.name)
    got, want = [], []
    for xv, yv in itertools.product(xs, ys):
        point = {x: xv, y: yv}
        got.append(float(f.call([point[s] for s in free])[0]))
        # SymPy decides the condition exactly on the Float values.
        want.append(float(expr.subs({s: sp.Float(v) for s, v in point.items()})))
    assert len(set(want)) > 1, "the points must reach more than one branch"
    # The branch values differ by ≥ 1, so a wrong branch is a huge error; within a branch
    # both sides evaluate the same simple formula in double (≤ 1 ulp apart).
    np.testing.assert_allclose(got, want, rtol=1e-15, atol=0)


def test_piecewise_without_true_branch_is_refused():
    with pytest.raises(TranslationError, match="True"):
        lambdify_casadi([x], [sp.Piecewise((x, x < 0))])


# --- sinc ------------------------------------------------------------------------------

def _sinc_with_derivatives():
    X = ca.SX.sym("X")
    out = lambdify_casadi([x], [sp.sinc(x)])(X)[0]
    d1 = ca.jacobian(out, X)
    d2 = ca.jacobian(d1, X)
    return ca.Function("sinc", [X], [out, d1, d2])


def test_sinc_at_zero_is_finite_with_taylor_derivatives():
    value, d1, d2 = (float(v) for v in _sinc_with_derivatives()(0.0))
    # Taylor series 1 − x²/6 + x⁴/120: value 1, slope 0, curvature −1/3, all exact in double
    # up to the rounding of 1/3.
    assert value == 1.0
    assert d1 == 0.0
    np.testing.assert_allclose(d2, -1 / 3, rtol=1e-15, atol=0)


@pytest.mark.parametrize("x0", [-0.5, -1.0001e-4, -0.9999e-4, 1e-7, 0.9999e-4, 1.0001e-4, 2.0])
def test_sinc_matches_sin_over_x_on_both_sides_of_the_taylor_switch(x0):
    value, d1, _ = (float(v) for v in _sinc_with_derivatives()(x0))
    with mpmath.workdps(40):
        want_value = float(mpmath.sinc(x0))
        want_d1 = float(mpmath.diff(mpmath.sinc, mpmath.mpf(x0)))
    # Value: both branches are accurate to ~1 ulp.
    np.testing.assert_allclose(value, want_value, rtol=1e-15, atol=0)
    # Slope: AD of sin(x)/x just above the 1e-4 switch subtracts two terms of size 1/x ≈ 1e4,
    # so its absolute error is ~1e4 · 1e-16 ≈ 1e-12 (measured 5e-13).
    np.testing.assert_allclose(d1, want_d1, rtol=0, atol=2e-12)


def test_casadi_sinc_is_sinc():
    assert float(casadi_sinc(ca.DM(0.0))) == 1.0


# --- refusals --------------------------------------------------------------------------

@pytest.mark.parametrize(("expr", "name"), [
    (sp.gamma(x), "gamma"),
    (sp.besselj(0, x), "besselj"),
    (sp.floor(x) + 1, "floor"),
    (sp.Function("f")(x), "f"),
])
def test_unsupported_function_is_refused_by_name(expr, name):
    with pytest.raises(TranslationError, match=rf"'{name}'"):
        lambdify_casadi([x], [expr])


@pytest.mark.parametrize("expr", [
    sp.Integral(x * y, (y, 0, 1)),
    eq14_alpha2_integral(),
], ids=["Integral", "eq14_alpha2_integral"])
def test_integral_is_refused(expr):
    free = sorted(expr.free_symbols, key=lambda s: s.name)
    with pytest.raises(TranslationError, match="Integral"):
        lambdify_casadi(free, [expr])


# --- translate_chain -------------------------------------------------------------------

a, b, c = sp.symbols("a b c", real=True)


def test_translate_chain_evaluates_in_order():
    chain = [SimpleNamespace(symbol=a, expr=2 * x), SimpleNamespace(symbol=b, expr=a + sp.sin(x))]
    X = ca.SX.sym("X")
    values = translate_chain(chain, {x: X})
    f = ca.Function("f", [X], [values[a], values[b]])
    got = [float(v) for v in f(0.7)]
    # Plain double evaluation of the same two formulas.
    np.testing.assert_allclose(got, [1.4, 1.4 + math.sin(0.7)], rtol=1e-15, atol=0)


@pytest.mark.parametrize("chain, missing", [
    ([SimpleNamespace(symbol=b, expr=a + 1), SimpleNamespace(symbol=a, expr=2 * x)], "a"),
    ([SimpleNamespace(symbol=a, expr=2 * x), SimpleNamespace(symbol=b, expr=a + c)], "c"),
], ids=["defined-later", "never-defined"])
def test_translate_chain_refuses_use_before_definition(chain, missing):
    with pytest.raises(TranslationError, match=rf"\bb uses {missing}\b.*before it is defined"):
        translate_chain(chain, {x: ca.SX.sym("X")})


@pytest.mark.parametrize("constant", [sp.oo, -sp.oo, sp.zoo, sp.nan, sp.I])
def test_non_finite_constants_are_refused_up_front(constant):
    x = sp.Symbol("x")
    with pytest.raises(TranslationError, match="constant"):
        lambdify_casadi([x], [constant * x])
