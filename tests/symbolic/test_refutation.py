"""Tests for :mod:`dsclab.symbolic.refutation`: does a point violate a claim?"""

from __future__ import annotations

import sympy as sp

from dsclab.symbolic.refutation import differs_at, identity_refutes, slack_refutes

x, y = sp.symbols("x y", real=True)


def test_identity_refutes_relative_to_the_scale():
    f = identity_refutes(x - y, sp.Abs(x) + sp.Abs(y), 1e-9)
    assert f({"x": 1.0, "y": 1.0 + 1e-12}) is False
    assert f({"x": 1.0, "y": 1.1}) is True
    assert f({"x": 1.0}) is False                     # a point that misses y does not refute


def test_slack_refutes_only_below_minus_atol():
    f = slack_refutes(x, 1e-9)
    assert f({"x": -1e-3}) is True and f({"x": -1e-12}) is False and f({"x": 2.0}) is False
    assert slack_refutes(sp.sqrt(x), 0.0)({"x": -4.0}) is False   # complex: not judged


def test_differs_at_matrices_and_shapes():
    assert differs_at(sp.Matrix([x, y]), sp.Matrix([x, 2 * y]))({"x": 1.0, "y": 1.0}) is True
    assert differs_at(sp.Matrix([x, y]), sp.Matrix([x, y]))({"x": 1.0, "y": 1.0}) is False
    assert differs_at(sp.Matrix([x]), sp.Matrix([x, y]))({}) is True   # shapes differ
    assert differs_at(1 / x, 1 / x)({"x": 0.0}) is False               # not evaluable there
