"""Mutation tests of the checks ``eq11`` and ``eq13`` (:mod:`dsclab.symbolic.error_surfaces`).

A check that cannot fail is a defect.  Each test hands a check a plausibly
mistyped copy of the printed equation through its keyword argument and asserts
that the verdict leaves the recorded one (``holds``) for ``refuted``, with a
counterexample.  The unmutated expression passed through the same keyword gives
the recorded verdict, so a flip is due to the mutation, not to the keyword
being ignored.  Each mutation changes one term by a known amount; that amount
is evaluated in plain floats at the reported counterexample, which shows the
point really separates the mutated equation from the paper's (whose own check
holds).
"""

from __future__ import annotations

import math

import pytest
import sympy as sp

from dsclab.symbolic.checking import REGISTRY, Verdict
from dsclab.symbolic.error_surfaces import (check_eq11, check_eq13, eq11_error_dynamics,
                                            eq13_alpha1, eq13_heading_gain, eq13_S13_dot)
from dsclab.symbolic.signals import S11, S12, Sb13
from dsclab.symbolic.symbols import R, k1, omega_r, r, v_r, vdot_r, x21, x22


def _w(c):
    """θ̇ = r (x21 − x22) / (2R) in floats."""
    return c["r"] * (c["x21"] - c["x22"]) / (2 * c["R"])


def _row(i: int, expr: sp.Expr) -> sp.Matrix:
    printed = eq11_error_dynamics()
    printed[i] = expr
    return printed


_W = r / (2 * R) * (x21 - x22)

#: (id, mutated (11), printed − mutated... as mutated − paper in floats at a point).
EQ11_MUTATIONS = [
    pytest.param(lambda: _row(0, _W * S12 - r / 2 * (x21 + x22) - v_r * sp.cos(Sb13)),
                 lambda c: -2 * c["v_r"] * math.cos(c["Sbar13"]), id="cos-term-sign-flipped"),
    pytest.param(lambda: _row(1, _W * S11 + v_r * sp.sin(Sb13)),
                 lambda c: 2 * _w(c) * c["S11"], id="omega-S11-sign-flipped"),
    pytest.param(lambda: _row(0, _W * S12 - r * (x21 + x22) + v_r * sp.cos(Sb13)),
                 lambda c: -c["r"] * (c["x21"] + c["x22"]) / 2, id="r-over-2-written-r"),
    pytest.param(lambda: _row(2, omega_r - r / (2 * R) * (x22 - x21)),
                 lambda c: 2 * _w(c), id="wheel-indices-swapped-in-heading-rate"),
    pytest.param(lambda: _row(1, -_W * S11),
                 lambda c: -c["v_r"] * math.sin(c["Sbar13"]), id="v_r-sin-term-dropped"),
]


def _s13_dot(gain=None, alpha1=None) -> sp.Expr:
    gain = eq13_heading_gain() if gain is None else gain
    alpha1 = eq13_alpha1() if alpha1 is None else alpha1
    return omega_r - r * (x21 - x22) / (2 * R) * gain + alpha1


def _q(c):
    """1 + (k1 S12 v_r)² in floats."""
    return 1 + (c["k1"] * c["S12"] * c["v_r"])**2


EQ13_MUTATIONS = [
    pytest.param(lambda: _s13_dot(alpha1=sp.Integer(0)),
                 lambda c: -(c["k1"] * c["v_r"]**2 * math.sin(c["Sbar13"])
                             + c["k1"] * c["S12"] * c["vdot_r"]) / _q(c), id="alpha1-dropped"),
    pytest.param(lambda: _s13_dot(gain=eq13_heading_gain().subs(S11, S12)),
                 lambda c: -_w(c) * c["k1"] * c["v_r"] * (c["S12"] - c["S11"]) / _q(c),
                 id="S11-read-S12-in-heading-gain"),
    pytest.param(lambda: _s13_dot(alpha1=(k1 * v_r**2 * sp.sin(Sb13) - k1 * S12 * vdot_r)
                                  / (1 + (k1 * S12 * v_r)**2)),
                 lambda c: -2 * c["k1"] * c["S12"] * c["vdot_r"] / _q(c), id="vdot_r-term-sign"),
    pytest.param(lambda: _s13_dot(alpha1=(k1 * v_r * sp.sin(Sb13) + k1 * S12 * vdot_r)
                                  / (1 + (k1 * S12 * v_r)**2)),
                 lambda c: c["k1"] * (c["v_r"] - c["v_r"]**2) * math.sin(c["Sbar13"]) / _q(c),
                 id="v_r-squared-written-v_r"),
]


@pytest.mark.parametrize("cid, run", [
    pytest.param("eq11", lambda: check_eq11(printed=eq11_error_dynamics()), id="eq11"),
    pytest.param("eq13", lambda: check_eq13(printed=eq13_S13_dot()), id="eq13"),
])
def test_unmutated_expression_through_the_keyword_gives_the_recorded_verdict(cid, run):
    """The paper's expression passed explicitly reproduces the registry's verdict (holds)."""
    assert run().verdict == REGISTRY[cid].expect == Verdict.HOLDS


@pytest.mark.parametrize("mutated, delta", EQ11_MUTATIONS)
def test_eq11_mutation_is_refuted_at_a_separating_point(mutated, delta):
    """A one-term typo in (11) is refuted; at the counterexample the typo's term is non-zero."""
    f = check_eq11(printed=mutated())
    assert f.verdict == Verdict.REFUTED != REGISTRY["eq11"].expect, f.evidence
    assert f.counterexample
    assert abs(delta(f.counterexample)) > 1e-6


@pytest.mark.parametrize("mutated, delta", EQ13_MUTATIONS)
def test_eq13_mutation_is_refuted_at_a_separating_point(mutated, delta):
    """A one-term typo in (13) is refuted; at the counterexample the typo's term is non-zero."""
    f = check_eq13(printed=mutated())
    assert f.verdict == Verdict.REFUTED != REGISTRY["eq13"].expect, f.evidence
    assert f.counterexample
    assert abs(delta(f.counterexample)) > 1e-6
