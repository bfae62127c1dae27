"""The actuator-limit laws of dsclab.symbolic.saturation: clamp, freeze factor, current limit.

Each law is checked on values that must flip it (beyond / within the limit), and a copy
without the law (identity in place of the clamp, 1 in place of the freeze factor) must
fail the same check: the checks can fail.
"""

import pytest
import sympy as sp

from dsclab.symbolic import signals as sg
from dsclab.symbolic.backstepping import backstepping_chain
from dsclab.symbolic.controller import controller_chain
from dsclab.symbolic.saturation import (AHAT_DOT, FREEZE, U_CMD, U_MAX, limited_chain,
                                        limits_current, limits_freeze, limits_sat)
from dsclab.symbolic.symbols import u1, u2

LIMIT = 12


def _clamps(sat) -> bool:
    """Whether ``sat(u, m)`` clamps a value beyond the limit and passes one within it."""
    cases = {30: 12, -30: -12, 12: 12, -12: -12, 5: 5, -11.5: -11.5, 0: 0}
    m = U_MAX[0]
    return all(sat(sp.nsimplify(u), m).subs(m, LIMIT) == sp.nsimplify(want)
               for u, want in cases.items())


def test_sat_clamps_beyond_and_passes_within():
    assert _clamps(limits_sat)


def test_a_copy_without_the_clamp_fails_the_check():
    assert not _clamps(lambda u, m: u)


def _freezes(factor) -> bool:
    lims = {U_MAX[0]: LIMIT, U_MAX[1]: LIMIT}
    beyond = [(13, 0), (0, -12.5), (-20, 20)]
    within = [(11.9, -11.9), (12, -12), (0, 0)]
    return (all(factor.subs({**lims, U_CMD[0]: a, U_CMD[1]: b}) == 0 for a, b in beyond)
            and all(factor.subs({**lims, U_CMD[0]: a, U_CMD[1]: b}) == 1 for a, b in within))


def test_freeze_factor_is_zero_exactly_while_a_limit_is_active():
    assert _freezes(limits_freeze())


def test_a_factor_that_never_freezes_fails_the_check():
    assert not _freezes(sp.Integer(1))


@pytest.mark.parametrize("iadot, ia, want", [
    (5, 2, 0), (5, 2.5, 0), (-5, 2, -5),          # at +i_max: held when pushed further out
    (-5, -2, 0), (5, -2, 5),                       # at -i_max
    (5, 1.9, 5), (-5, 0, -5),                      # inside: unchanged
])
def test_current_limit_holds_the_current_at_the_limit_only_when_pushed_out(iadot, ia, want):
    d, i = sp.symbols("d i", real=True)
    assert limits_current(d, i, 2).subs({d: iadot, i: sp.nsimplify(ia)}) == want


def test_limited_chain_defines_u_as_the_clamp_of_the_eq26_command():
    base = controller_chain()
    chain = limited_chain(base, clamp=True)
    defs = {d.symbol: d for d in chain}
    eq26 = {d.symbol: d.expr for d in base if d.eq == "eq26"}
    assert defs[U_CMD[0]].expr == eq26[u1] and defs[U_CMD[1]].expr == eq26[u2]
    assert defs[u1].expr == limits_sat(U_CMD[0], U_MAX[0]) and defs[u1].eq == "limits_sat"
    # no freeze: the adaptation laws are untouched
    assert all(defs[s].expr == {d.symbol: d.expr for d in base}[s] for s in AHAT_DOT)
    assert FREEZE not in defs


def test_limited_chain_with_freeze_multiplies_every_adaptation_law():
    base = {d.symbol: d.expr for d in controller_chain()}
    chain = limited_chain(controller_chain(), clamp=True, freeze=True)
    names = [d.symbol for d in chain]
    assert names.index(FREEZE) > names.index(u2)
    for s in AHAT_DOT:
        d = chain[names.index(s)]
        raw = chain[names.index(s) - 1]
        assert d.eq == "limits_freeze" and d.expr == FREEZE * raw.symbol
        assert raw.expr == base[s] and names.index(FREEZE) < names.index(raw.symbol) + 1


def test_chain_order_is_kept_for_everything_else():
    chain = limited_chain(controller_chain(), clamp=True, freeze=True)
    kept = [d.symbol for d in chain if d.symbol in {e.symbol for e in controller_chain()}]
    assert kept == [d.symbol for d in controller_chain()]
    assert chain[0].symbol == sg.S11


def test_freeze_is_refused_where_the_laws_come_before_u():
    with pytest.raises(ValueError, match="must follow"):
        limited_chain(backstepping_chain(), clamp=True, freeze=True)
    assert len(limited_chain(backstepping_chain(), clamp=True)) == len(backstepping_chain()) + 2
    with pytest.raises(ValueError, match="clamp=True"):
        limited_chain(controller_chain(), clamp=False, freeze=True)
