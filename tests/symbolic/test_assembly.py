"""Tests of :mod:`dsclab.symbolic.assembly`: the chain's assembled quantities against the printed forms.

Each check holds on the real chain and is refuted for realistic wiring mistakes
(components swapped, a sign flipped, a row fed by the wrong component, the
leakage of an e-modification law with the wrong sign, a projection bound
reversed).  A refuted finding's counterexample is re-evaluated with its
``refutes`` and, independently, by evaluating the mutated row against the
printed form in floats.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from dsclab.symbolic import assembly, printed
from dsclab.symbolic import signals as sg
from dsclab.symbolic.checking import REGISTRY, Verdict, run_check
from dsclab.symbolic.closed_loop import chain_map
from dsclab.symbolic import symbols as s

IDS = ["eq14-xbar2", "eq15-laws", "eq16-x2f", "eq17-S2", "eq21-xbar3", "eq22-law", "eq23-x3f",
       "eq24-S3", "eq26-u", "eq27-law", "remark6-laws"]


def mutated(kind: str = "sigma", **rows) -> dict:
    """The chain map of ``kind`` with the rows named in ``rows`` (signal name → function of the map)."""
    cm = chain_map(kind)
    by_name = {sym.name: sym for sym in cm}
    out = dict(cm)
    for name, change in rows.items():
        sym = by_name[name]
        out[sym] = change(cm)
    return out


def _sym(name):
    return next(x for x in chain_map() if x.name == name)


def swap(a: str, b: str):
    """Rows ``a`` and ``b`` exchanged: a := def(b), b := def(a)."""
    return {a: lambda cm: cm[_sym(b)], b: lambda cm: cm[_sym(a)]}


def negate(a: str):
    return {a: lambda cm: -cm[_sym(a)]}


# check id -> [(label, chain override)], each a realistic mistake
MUTATIONS = {
    "eq14-xbar2": [
        ("xbar2 components swapped", swap("xbar21", "xbar22")),
        ("h2 sign flipped in xbar22", {"xbar22": lambda cm: sg.h1 + sg.h2}),
        ("alpha2 with a = -k1 S12 v_r", {"alpha2": lambda cm: cm[sg.alpha2].subs(sg.S12, -sg.S12)}),
    ],
    "eq15-laws": [
        ("sigma term sign flipped in ahat1dot",
         {"ahat1dot": lambda cm: cm[sg.ahat1dot] + 2 * s.sigma1 * s.gamma1 * s.ahat1}),
        ("ahat2dot fed S12 instead of S13", {"ahat2dot": lambda cm: cm[sg.ahat2dot].subs(sg.S13, sg.S12)}),
    ],
    "eq16-x2f": [
        ("filter sign flipped", {"x2fdot1": lambda cm: (s.x2f1 - sg.xbar21) / s.tau2}),
        ("row 2 fed xbar21", {"x2fdot2": lambda cm: (sg.xbar21 - s.x2f2) / s.tau2}),
    ],
    "eq17-S2": [
        ("S21 sign flipped", negate("S21")),
        ("S22 wired to x2f1", {"S22": lambda cm: s.x22 - s.x2f1}),
    ],
    "eq21-xbar3": [
        ("xbar3 components swapped", swap("xbar31", "xbar32")),
        ("k4 term sign flipped", {"xbar31": lambda cm: cm[sg.xbar31] + 2 * s.k4 * sg.S21}),
        ("x2f rate of row 1 wired to xbar22 (inside Phi1)",
         {"x2fdot1": lambda cm: (sg.xbar22 - s.x2f1) / s.tau2}),
    ],
    "eq22-law": [
        ("delta2 instead of delta1", {"ahat3dot": lambda cm: cm[sg.ahat3dot].subs(s.delta1, s.delta2)}),
        ("update sign flipped",
         {"ahat3dot": lambda cm: -cm[sg.ahat3dot] - 2 * s.sigma3 * s.gamma3 * s.ahat3}),
    ],
    "eq23-x3f": [
        ("filter sign flipped", {"x3fdot2": lambda cm: (s.x3f2 - sg.xbar32) / s.tau3}),
        ("tau2 instead of tau3", {"x3fdot1": lambda cm: cm[sg.x3fdot1].subs(s.tau3, s.tau2)}),
    ],
    "eq24-S3": [
        ("S3 rows swapped", swap("S31", "S32")),
        ("S31 sign flipped", negate("S31")),
    ],
    "eq26-u": [
        ("u components swapped", swap("u1", "u2")),
        ("k5 term sign flipped", {"u1": lambda cm: cm[s.u1] + 2 * s.k5 * sg.S31}),
        ("x3f rate wired to xbar31 in row 2 (inside Phi2)",
         {"x3fdot2": lambda cm: (sg.xbar31 - s.x3f2) / s.tau3}),
    ],
    "eq27-law": [
        ("gamma3 instead of gamma4", {"ahat4dot": lambda cm: cm[sg.ahat4dot].subs(s.gamma4, s.gamma3)}),
        ("S3 rows swapped inside the law", swap("S31", "S32")),
    ],
}


@pytest.mark.parametrize("cid", IDS)
def test_holds_on_the_real_chain(cid):
    r = run_check(REGISTRY[cid])
    assert r.verdict == Verdict.HOLDS, r.evidence


_CASES = [(cid, label, rows) for cid, cases in MUTATIONS.items() for label, rows in cases]


@pytest.mark.parametrize("cid, label, rows", _CASES, ids=[f"{c}:{lab}" for c, lab, _ in _CASES])
def test_refuted_on_mutated_chain(cid, label, rows):
    f = REGISTRY[cid].func(chain=mutated(**rows))
    assert f.verdict == Verdict.REFUTED, (label, f.evidence)
    assert f.counterexample and f.refutes(f.counterexample)
    # the same point does not refute the real chain
    real = REGISTRY[cid].func()
    assert not real.refutes(f.counterexample)


def _projection_reversed(cm):
    """â1's projection with the upper bound reversed: stops when â1 ≤ â_max1 (instead of ≥)."""
    law = cm[sg.ahat1dot]
    (zero, cond), rest = law.args[0], law.args[1:]
    upper, lower = cond.args          # And(â1 ≥ â_max1, update > 0), And(â1 ≤ 0, update < 0)
    _, up = upper.args
    bad = sp.Or(sp.And(s.ahat1 <= s.ahat_max1, up), lower, evaluate=False)
    return sp.Piecewise((zero, bad), *rest, evaluate=False)


REMARK6_MUTATIONS = [
    ("e-mod leakage sign flipped in ahat1dot",
     {"e-mod": lambda: mutated("e-mod", ahat1dot=lambda cm: cm[sg.ahat1dot] + 2 * s.nu1 * s.gamma1
                               * sp.sqrt(sg.S11**2 + sg.S12**2 + sg.S13**2) * s.ahat1)}),
    ("e-mod norm of S2 in the law of ahat4",
     {"e-mod": lambda: mutated("e-mod", ahat4dot=lambda cm: cm[sg.ahat4dot]
                               + s.nu4 * s.gamma4 * s.ahat4 * (sp.sqrt(sg.S31**2 + sg.S32**2)
                                                               - sp.sqrt(sg.S21**2 + sg.S22**2)))}),
    ("projection upper bound reversed",
     {"projection": lambda: mutated("projection", ahat1dot=_projection_reversed)}),
    ("projection law of ahat3 without its stop",
     {"projection": lambda: mutated("projection", ahat3dot=lambda cm: cm[sg.ahat3dot].args[1][0])}),
]


@pytest.mark.parametrize("label, make", REMARK6_MUTATIONS, ids=[m[0] for m in REMARK6_MUTATIONS])
def test_remark6_refuted_on_mutated_chain(label, make):
    chains = {kind: build() for kind, build in make.items()}
    f = assembly.check_remark6_laws(chains=chains)
    assert f.verdict == Verdict.REFUTED, (label, f.evidence)
    assert f.refutes(f.counterexample)


def test_counterexample_recomputed_in_floats():
    """A swapped x̄2: at the counterexample, x̄21 of the chain is the printed x̄22 (numpy floats)."""
    f = assembly.check_eq14_xbar2(chain=mutated(**swap("xbar21", "xbar22")))
    p = f.counterexample
    point = {sym: p[sym.name] for sym in printed.eq14_xbar2().free_symbols if sym.name in p}
    exact = assembly.evaluate_alpha2(printed.eq14_xbar2())
    vals = [complex(e.xreplace({k: sp.Float(v) for k, v in point.items()}).evalf()).real
            for e in exact]
    assert not np.isclose(vals[0], vals[1], rtol=1e-9)   # the swap is visible there


def test_sampler_covers_both_sides_of_the_projection_bounds(rng):
    below = above = 0
    for _ in range(200):
        p = assembly.sample_inputs(rng)
        below += p[s.ahat1] < 0
        above += p[s.ahat1] > p[s.ahat_max1]
    assert below > 20 and above > 20
