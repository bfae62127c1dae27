"""Mutation tests of the check ``eq6`` (:mod:`dsclab.symbolic.kinematics`).

The check compares (6) with q̇ solved from the rolling constraints; a typo in
(6) must be refuted with a counterexample, and the unmutated (6) passed through
the same keyword must hold.  At the counterexample the changed entry is
evaluated in plain floats against the rolling-without-slipping kinematics
ẋ = (r/2)(v1 + v2) cos θ, ẏ = (r/2)(v1 + v2) sin θ, θ̇ = r (v1 − v2)/(2R).
"""

from __future__ import annotations

import math

import pytest
import sympy as sp

from dsclab.symbolic.checking import REGISTRY, Verdict
from dsclab.symbolic.kinematics import check_eq6, eq6_kinematics
from dsclab.symbolic.symbols import R, r, x21, x22


def _rows(*entries):
    k = eq6_kinematics()
    return sp.Matrix([k[i] if e is None else e for i, e in enumerate(entries)])


MUTATIONS = [
    # (mutated (6), index of the changed entry, that entry in floats)
    pytest.param(lambda: _rows(None, None, r * (x21 + x22) / (2 * R)), 2,
                 lambda c: c["r"] * (c["x21"] + c["x22"]) / (2 * c["R"]),
                 id="heading-rate-wheel-sign"),
    pytest.param(lambda: _rows(eq6_kinematics()[1], eq6_kinematics()[0], None), 0,
                 lambda c: c["r"] * (c["x21"] + c["x22"]) / 2 * math.sin(c["x13"]),
                 id="cos-and-sin-rows-swapped"),
    pytest.param(lambda: _rows(None, None, r * (x21 - x22) / (4 * R)), 2,
                 lambda c: c["r"] * (c["x21"] - c["x22"]) / (4 * c["R"]), id="R-written-2R"),
]


def _rolling(c, i):
    """Entry i of q̇ from rolling without slipping, in floats (only entry i's symbols needed)."""
    if i == 2:
        return c["r"] * (c["x21"] - c["x22"]) / (2 * c["R"])
    v = c["r"] * (c["x21"] + c["x22"]) / 2
    return v * (math.cos(c["x13"]) if i == 0 else math.sin(c["x13"]))


def test_unmutated_expression_through_the_keyword_gives_the_recorded_verdict():
    """check_eq6(printed=(6)) holds, as recorded."""
    assert check_eq6(printed=eq6_kinematics()).verdict == REGISTRY["eq6"].expect == Verdict.HOLDS


@pytest.mark.parametrize("mutated, i, entry", MUTATIONS)
def test_eq6_mutation_is_refuted_and_the_point_separates(mutated, i, entry):
    """A typo in (6) is refuted; at the counterexample the typed entry ≠ the rolling kinematics."""
    f = check_eq6(printed=mutated())
    assert f.verdict == Verdict.REFUTED != REGISTRY["eq6"].expect, f.evidence
    assert f.counterexample
    c = f.counterexample
    assert abs(entry(c) - _rolling(c, i)) > 1e-6
