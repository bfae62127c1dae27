"""Tests for :mod:`dsclab.symbolic.closed_loop`: the chain and the plant as the simulator uses them."""

from __future__ import annotations

import pytest
import sympy as sp

from dsclab.symbolic import signals as sg
from dsclab.symbolic.adaptation import ADAPTATION_KINDS
from dsclab.symbolic.closed_loop import (assemble, chain_map, closed_loop_rates, eq11_derived,
                                         state_in_errors, surface_inverse)
from dsclab.symbolic.controller import XC_DOT, controller_chain
from dsclab.symbolic.plant import plant_rhs
from dsclab.symbolic.symbols import U, X1, X2, X3, XC, theta_r, x21, x22, x2f1


def _by_subs(expr, chain, keep=()):
    """The definition of assembling: substitute the chain, last definition first."""
    for sym, definition in reversed(list(chain.items())):
        if sym not in keep:
            expr = expr.subs(sym, definition)
    return expr


@pytest.mark.parametrize("kind", ADAPTATION_KINDS)
def test_assemble_equals_substituting_the_chain_last_first(kind):
    cm = chain_map(kind)
    for sym in cm:
        assert assemble(sym, adaptation=kind) == _by_subs(sym, cm), (kind, sym)
    keep = (sg.h1, sg.h2, sg.S21, sg.S22)
    for sym in (sg.xbar21, sg.xbar31, sg.ahat3dot):
        assert assemble(sym, adaptation=kind, keep=keep) == _by_subs(sym, cm, keep), sym


def test_a_chain_override_is_used_everywhere():
    """A mutated chain (S2's rows swapped) reaches assemble, the rates and the inverses."""
    cm = chain_map()
    cm[sg.S21], cm[sg.S22] = cm[sg.S22], cm[sg.S21]
    assert assemble(sg.S21, chain=cm) == x22 - sp.Symbol("x2f2", real=True)
    assert state_in_errors(chain=cm)[x22] != state_in_errors()[x22]
    bad = chain_map()
    bad[sg.Sb13] = -bad[sg.Sb13]
    assert surface_inverse(chain=bad)[theta_r] != surface_inverse()[theta_r]
    assert eq11_derived(chain=bad) != eq11_derived()


def test_closed_loop_rates_are_the_plant_and_the_chain():
    chain = {d.symbol: d.expr for d in controller_chain()}
    rates = closed_loop_rates(control=False)
    assert [rates[x] for x in X1 + X2 + X3] == list(plant_rhs())
    assert [rates[x] for x in XC] == [chain[s] for s in XC_DOT]
    closed = closed_loop_rates()
    u = {s: chain[s] for s in U}
    assert [closed[x] for x in X3] == [rates[x].subs(u) for x in X3]


def test_state_in_errors_comes_from_the_chain():
    """x2 = S2 + y2 + x̄2 follows from (17) and (28); break (17) and it changes."""
    assert state_in_errors()[x21] == sg.S21 + sg.y21 + sg.xbar21
    cm = chain_map()
    cm[sg.S21] = x2f1 - x21                     # the sign of S21 flipped
    assert state_in_errors(chain=cm)[x21] == -sg.S21 + sg.y21 + sg.xbar21
