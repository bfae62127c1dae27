"""Tests of dsclab.symbolic.flatness: the flat map of the reference robot (9)."""

from __future__ import annotations

import dataclasses

import sympy as sp

from dsclab.symbolic.checking import Verdict
from dsclab.symbolic.flatness import (XR_DERIVATIVES, YR_DERIVATIVES, check_eq9_flatness,
                                      flat_map, flat_reference, time_derivative)
from dsclab.symbolic.symbols import t


def test_the_flat_map_satisfies_eq9():
    assert check_eq9_flatness().verdict == Verdict.HOLDS


def test_a_mutated_map_is_refuted():
    m = flat_map()
    for name, wrong in (("omega_r", m.omega_r * sp.Rational(101, 100)),
                        ("v_r", m.v_r + sp.Rational(1, 100)),
                        ("theta_r", m.theta_r + sp.Rational(1, 100)),
                        ("vdot_r", -m.vdot_r)):
        f = check_eq9_flatness(mapping=dataclasses.replace(m, **{name: wrong}))
        assert f.verdict == Verdict.REFUTED, name


def test_higher_derivatives_are_time_derivatives_on_a_concrete_path():
    """ω̇_r, v̈_r, ω̈_r, v⃛_r of the map equal d/dt of ω_r and v̇_r along a path (exactly)."""
    x, y = t + sp.sin(t) / 3, sp.cos(t) / 2 + t ** 2 / 10
    m = flat_reference(x, y)
    point = {t: sp.Rational(7, 10)}
    pairs = [(m.omegadot_r, sp.diff(m.omega_r, t)), (m.vddot_r, sp.diff(m.vdot_r, t)),
             (m.omegaddot_r, sp.diff(m.omega_r, t, 2)), (m.vdddot_r, sp.diff(m.vdot_r, t, 2)),
             (m.vdot_r, sp.diff(m.v_r, t))]
    for got, want in pairs:
        assert abs(float((got - want).subs(point).evalf(30))) < 1e-25
    # and the comparison can fail: ω̇_r is not ω_r's second derivative
    assert abs(float((m.omegadot_r - sp.diff(m.omega_r, t, 2)).subs(point))) > 1e-3


def test_time_derivative_is_the_chain_rule():
    x1, x2, x3 = XR_DERIVATIVES[:3]
    y1 = YR_DERIVATIVES[0]
    assert sp.expand(time_derivative(x1 * x2 + y1)) == sp.expand(x2 ** 2 + x1 * x3
                                                                 + YR_DERIVATIVES[1])


def test_circle_has_constant_speed_and_turn_rate():
    w = sp.Rational(1, 4)
    m = flat_reference(2 * sp.sin(w * t), -2 * sp.cos(w * t))
    assert sp.simplify(m.v_r - sp.Rational(1, 2)) == 0
    assert sp.simplify(m.omega_r - w) == 0
    assert all(sp.simplify(e) == 0 for e in (m.vdot_r, *m.ref_hi()))
