"""Tests of :mod:`dsclab.design.agreement`: CasADi against the SymPy chain, and the filters' start.

``translation`` holds for the Functions the simulator uses and is refuted for a
controller translated from a mutated chain and for a closed loop with two state
rates wired to each other.  ``eq16-initial`` / ``eq23-initial`` hold for the
simulator's xc(0) and are refuted for filters started at zero, for x̄3(0)
evaluated with x2f = 0 inside Φ1 (ẋ2f(0) ≠ 0), and for mutated chains.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from dsclab.design import agreement
from dsclab.design.functions import (controller_function, closed_loop_function,
                                     initial_state_function, lower_angle_differences)
from dsclab.design.scenario import Scenario
from dsclab.design.translate import translate_chain
from dsclab.symbolic import signals as sg
from dsclab.symbolic import symbols as s
from dsclab.symbolic.checking import REGISTRY, Verdict, run_check
from dsclab.symbolic.closed_loop import chain_map
from dsclab.symbolic.controller import (CONTROLLER_INPUTS, DIAGNOSTICS, U_OUT, XC_DOT,
                                        Definition, controller_chain)
from dsclab.symbolic.symbols import ADAPTATION


def _controller_from_chain(chain, options) -> ca.Function:
    """A controller Function with controller_function's signature, translated from ``chain``."""
    vectors, env = [], {}
    for name, syms in CONTROLLER_INPUTS.items():
        v = ca.SX.sym(name, len(syms))
        vectors.append(v)
        env.update({x: v[i] for i, x in enumerate(syms)})
    env.update({x: ca.DM(val) for x, val in zip(ADAPTATION, [*options.nu, *options.ahat_max])})
    values = translate_chain(lower_angle_differences(chain, [sg.Sb13]), env)
    outs = [ca.vertcat(*[values[x] for x in U_OUT]), ca.vertcat(*[values[x] for x in XC_DOT])]
    outs += [ca.vertcat(*[values[x] for x in g]) for g in DIAGNOSTICS.values()]
    return ca.Function("mutated", vectors, outs, list(CONTROLLER_INPUTS),
                       ["u", "xc_dot", *DIAGNOSTICS])


def _mutated_chain(kind, symbol, expr):
    return tuple(Definition(d.symbol, expr if d.symbol == symbol else d.expr, d.eq)
                 for d in controller_chain(kind))


@pytest.mark.parametrize("cid", ["translation", "eq16-initial", "eq23-initial"])
def test_holds(cid):
    r = run_check(REGISTRY[cid])
    assert r.verdict == Verdict.HOLDS, r.evidence


@pytest.mark.parametrize("kind, symbol, expr", [
    ("sigma", s.u2, -s.k5 * sg.S31),                                    # u2 wired to S31
    ("e-mod", sg.ahat1dot, chain_map("e-mod")[sg.ahat1dot] + 1e-6 * s.ahat1),   # a small leak
    ("projection", sg.ahat4dot, chain_map("sigma")[sg.ahat4dot]),       # projection dropped
], ids=["u2-wired-to-S31", "emod-small-leak", "projection-dropped"])
def test_translation_refuted_for_a_mutated_controller(kind, symbol, expr):
    options = agreement.CHECK_OPTIONS[kind]
    f = _controller_from_chain(_mutated_chain(kind, symbol, expr), options)
    out = agreement.check_translation(controllers={kind: f}, points=20)
    assert out.verdict == Verdict.REFUTED, out.evidence
    assert f"controller ({kind})" in out.evidence
    assert out.counterexample


def test_translation_refuted_for_a_miswired_closed_loop():
    g = closed_loop_function(Scenario.paper().reference, agreement.CHECK_OPTIONS["sigma"])
    t, X, p, tau_d = ca.SX.sym("t"), ca.SX.sym("X", 18), ca.SX.sym("p", 39), ca.SX.sym("tau_d", 2)
    Xdot, Y = g(t, X, p, tau_d)
    swapped = ca.vertcat(Xdot[0:3], Xdot[4], Xdot[3], Xdot[5:])   # x21, x22 rates exchanged
    bad = ca.Function("closed_loop", [t, X, p, tau_d], [swapped, Y])
    out = agreement.check_translation(closed_loops={"sigma": bad}, points=20)
    assert out.verdict == Verdict.REFUTED
    assert "x2_dot" in out.evidence


def _initial_with(xbar3_start_zero: bool = False, filters_zero: bool = False) -> ca.Function:
    f = controller_function()
    names = f.name_out()
    x1, x2, x3 = ca.SX.sym("x1", 3), ca.SX.sym("x2", 2), ca.SX.sym("x3", 2)
    ref, ahat0, gains = ca.SX.sym("ref", 6), ca.SX.sym("ahat0", 4), ca.SX.sym("gains", 17)
    xbar2 = f(x1, x2, x3, ref, ca.vertcat(ca.SX.zeros(4), ahat0), gains)[names.index("xbar2")]
    x2f0 = ca.SX.zeros(2) if xbar3_start_zero else xbar2
    xbar3 = f(x1, x2, x3, ref, ca.vertcat(x2f0, ca.SX.zeros(2), ahat0), gains)[names.index("xbar3")]
    xc0 = (ca.vertcat(ca.SX.zeros(4), ahat0) if filters_zero
           else ca.vertcat(xbar2, xbar3, ahat0))
    return ca.Function("initial_state", [x1, x2, x3, ref, ahat0, gains], [xc0])


def test_initial_rebuilt_function_holds():
    """The rebuilt start (as initial_state_function builds it) holds: the mutations below are the only change."""
    assert agreement.check_eq23_initial(initial_state=_initial_with(), points=5).verdict == Verdict.HOLDS


@pytest.mark.parametrize("cid, kwargs", [
    ("eq16-initial", {"initial_state": _initial_with(filters_zero=True)}),
    ("eq16-initial", {"chain": {**chain_map(), sg.xbar21: sg.h1 + s.x21 - s.x2f1}}),   # x̄2 reads x2f
    ("eq23-initial", {"initial_state": _initial_with(xbar3_start_zero=True)}),  # ẋ2f(0) ≠ 0 in Φ1
    ("eq23-initial", {"initial_state": _initial_with(filters_zero=True)}),
    ("eq23-initial", {"chain": {**chain_map(), sg.x2fdot1: (sg.xbar22 - s.x2f1) / s.tau2}}),
], ids=["x2f0-zero", "xbar2-reads-x2f", "xbar3-with-x2f-zero", "x3f0-zero", "x2f-rate-miswired"])
def test_initial_refuted(cid, kwargs):
    out = REGISTRY[cid].func(points=10, **kwargs)
    assert out.verdict == Verdict.REFUTED, out.evidence


def test_initial_counterexample_recomputed():
    """At the recorded point, the mutated start and the real one differ in x3f(0) (numpy)."""
    bad = _initial_with(xbar3_start_zero=True)
    out = agreement.check_eq23_initial(initial_state=bad, points=10)
    c = out.counterexample
    args = [np.array([c[f"{k}[{i}]"] for i in range(n)]) for k, n in
            (("x1", 3), ("x2", 2), ("x3", 2), ("ref", 6), ("ahat0", 4), ("gains", 17))]
    real = np.asarray(initial_state_function()(*args)).ravel()
    wrong = np.asarray(bad(*args)).ravel()
    np.testing.assert_allclose(real[:2], wrong[:2], rtol=1e-14)   # x2f(0) is unchanged
    assert not np.allclose(real[2:4], wrong[2:4], rtol=1e-9)


def test_sampler_ranges(rng):
    for kind, opts in agreement.CHECK_OPTIONS.items():
        p = agreement.sample_controller_inputs(rng, opts)
        assert (p["gains"] > 0).all() and p["ref"][3] > 0
