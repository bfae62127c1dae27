"""Remark 6 checks: e-modification and projection in the proof of Theorem 1."""

import sympy as sp

from dsclab.symbolic.adaptation import remark6_leakage
from dsclab.symbolic.checking import Verdict
from dsclab.symbolic.remark6 import (_AHAT, _AMAX, chain_laws, check_remark6_emod,
                                     check_remark6_projection, remainders, updates)


def test_sigma_remainder_is_sigma_atilde_ahat():
    R = remainders(chain_laws("sigma"))
    from dsclab.symbolic.lyapunov import a3
    from dsclab.symbolic.symbols import ahat3, sigma3
    assert sp.expand(R[2] - sigma3 * (a3 - ahat3) * ahat3) == 0


def test_emod_refuted_with_counterexample_on_e_zero():
    f = check_remark6_emod()
    assert f.verdict == Verdict.REFUTED
    assert f.refutes(f.counterexample)
    assert f.counterexample["Vdot"] == 0.0 and f.counterexample["rhs_of_39"] < 0
    # far from e = 0 the recorded refutation does not apply
    assert not f.refutes({**f.counterexample, "S11": 1.0})


def test_emod_check_accepts_a_constant_leakage():
    # the σ law fed to the e-mod check: constant decay, the σ step survives
    f = check_remark6_emod(laws=chain_laws("sigma"))
    assert f.verdict == Verdict.HOLDS_IF


def test_emod_with_flipped_leakage_fails_the_bound():
    flipped = [u + lk for u, lk in zip(updates(), remark6_leakage("e-mod"))]
    f = check_remark6_emod(laws=flipped)
    assert f.verdict == Verdict.REFUTED
    assert "leakage bound fails" in f.evidence
    assert f.refutes(f.counterexample)


def test_projection_holds_if_box_contains_true_values():
    f = check_remark6_projection()
    assert f.verdict == Verdict.HOLDS_IF
    assert len(f.condition_expr.args) == 4


def _projected(outward_sign: int):
    out = []
    for u, a, am in zip(updates(), _AHAT, _AMAX):
        if outward_sign > 0:
            cond = sp.Or(sp.And(a >= am, u > 0), sp.And(a <= 0, u < 0), evaluate=False)
        else:   # reversed: stops the inward updates
            cond = sp.Or(sp.And(a >= am, u < 0), sp.And(a <= 0, u > 0), evaluate=False)
        out.append(sp.Piecewise((0, cond), (u, True), evaluate=False))
    return out


def test_projection_rebuilt_law_agrees_with_chain():
    assert check_remark6_projection(laws=_projected(+1)).verdict == Verdict.HOLDS_IF


def test_reversed_projection_refuted():
    f = check_remark6_projection(laws=_projected(-1))
    assert f.verdict == Verdict.REFUTED
    assert f.refutes(f.counterexample)
    assert f.counterexample["R1"] > 0
