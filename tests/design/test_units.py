"""Tests of :mod:`dsclab.design.units`: inferred dimensions and the two Section IV unit checks."""

from __future__ import annotations

import numpy as np
import pytest
from sympy.physics import units as u
from sympy.physics.units.systems.si import dimsys_SI

from dsclab.design import units
from dsclab.design.scenario import Scenario
from dsclab.symbolic.checking import REGISTRY, Verdict, run_check

TORQUE = u.force * u.length


def same(a, b) -> bool:
    return dimsys_SI.equivalent_dims(a, b)


# --- inferred dimensions -----------------------------------------------------------------

def test_inferred_dimensions_of_a_few_parameters():
    dims = units.inferred_dimensions()
    assert same(dims["d11"], u.mass * u.length**2 / u.time)
    assert same(dims["d22"], u.mass * u.length**2 / u.time)
    assert same(dims["l_a"], u.voltage * u.time / u.current)
    assert same(dims["k_t"], TORQUE / u.current)
    assert same(dims["k_e"], u.voltage * u.time)          # V per (rad/s), radians are 1
    assert same(dims["r_a"], u.voltage / u.current)
    assert same(dims["I_c"], u.mass * u.length**2)
    assert same(dims["d_m"], TORQUE)
    # the geometry and masses are inferred too (only N is seeded)
    assert same(dims["R"], u.length) and same(dims["d"], u.length)
    assert same(dims["m_c"], u.mass) and same(dims["m_w"], u.mass)
    assert units.exponents(dims["n"]) == (0, 0, 0, 0)


def test_inferred_dimensions_cover_the_printed_table_and_are_cached():
    assert set(units.inferred_dimensions()) == set(units.PRINTED) == set(units.CORRECTED)
    assert units.inferred_dimensions() == units.inferred_dimensions()
    units.inferred_dimensions().clear()                  # a copy: the cache is not touched
    assert len(units.inferred_dimensions()) == 16


def test_printed_values_are_the_scenario_values():
    p = Scenario.load("paper").physical
    pairs = {"R": p.R, "d": p.d, "r": p.r, "m_c": p.m_c, "m_w": p.m_w, "I_c": p.I_c,
             "I_w": p.I_w, "I_m": p.I_m, "d11": p.d11, "d22": p.d22, "r_a": p.ra1,
             "l_a": p.la1, "k_e": p.ke1, "k_t": p.kt1, "n": p.n1, "d_m": p.dm1}
    assert {n: v[0] for n, v in units.PRINTED.items()} == pairs


def test_fig3a_voltage_matches_the_digitized_curve():
    from dsclab.verify.studies.paper_data import UNCERTAINTY, paper_curves
    c = paper_curves()
    u1_60 = float(c.fig3["u1"][np.argmin(abs(c.t - 60.0))])
    assert abs(u1_60 - units.FIG3A_FINAL_VOLTAGE["value"]) < 0.01
    assert units.FIG3A_FINAL_VOLTAGE["uncertainty"] == UNCERTAINTY["u1"]


# --- section4-units ----------------------------------------------------------------------

def test_section4_units_is_a_misprint_of_d11_d22_dm():
    f = units.check_section4_units()
    assert f.verdict == Verdict.MISPRINT
    assert f.corrected == "d11 = 5 N·m·s/rad; d22 = 5 N·m·s/rad; d_m = 0.5 N·m"
    for ok in ("l_a 'Ω-s'", "k_e 'V/rad/s'", "k_t 'oz-in/A'"):
        assert ok in f.evidence                            # dimensionally consistent as printed


def test_section4_units_holds_for_the_corrected_table():
    assert units.check_section4_units(printed=units.CORRECTED).verdict == Verdict.HOLDS


def test_section4_units_names_a_wrong_ra_unit():
    mutated = dict(units.CORRECTED) | {"r_a": (2.5, "H", u.henry)}
    f = units.check_section4_units(printed=mutated)
    assert f.verdict == Verdict.MISPRINT
    assert f.corrected == "r_a = 2.5 Ω"
    assert "r_a printed 'H'" in f.evidence


def test_section4_units_refuses_an_incomplete_table():
    table = dict(units.PRINTED)
    del table["n"]
    with pytest.raises(ValueError, match="must name exactly"):
        units.check_section4_units(printed=table)


# --- section4-kt -------------------------------------------------------------------------

def test_section4_kt_is_a_misprint():
    f = units.check_section4_kt()
    assert f.verdict == Verdict.MISPRINT
    assert f.corrected == "K_T = diag[0.2613, 0.2613] N·m/A"
    assert f.counterexample["u_as_read"] > 300.0
    assert abs(f.counterexample["u_N_m_per_A"] - 6.75) < 0.1


def test_section4_kt_holds_when_read_in_newton_metre_per_ampere():
    f = units.check_section4_kt(kt_unit=units.CORRECTED["k_t"][1:])
    assert f.verdict == Verdict.HOLDS


def test_section4_kt_refuses_a_unit_that_is_not_torque_per_current():
    with pytest.raises(ValueError, match="not a torque per current"):
        units.check_section4_kt(kt_unit=("N/A", u.newton / u.ampere))


def test_steady_state_voltages_recomputed_by_hand():
    # Section IV numbers; straight line, v_r = 0.5 m/s: z = v_r/r on both wheels, tau = D z,
    # i_a = tau/(N K_T), u = R_a i_a + N K_E z.
    z = 0.5 / 0.15                                          # rad/s
    tau = 5.0 * z                                           # N·m
    kt_oz_in = 0.2613 * 0.45359237 / 16 * 9.80665 * 0.0254  # oz = lb/16, g_n, in = 0.0254 m
    u_oz_in = 2.5 * tau / (62.55 * kt_oz_in) + 62.55 * 0.02 * z
    u_si = 2.5 * tau / (62.55 * 0.2613) + 62.55 * 0.02 * z
    ce = units.check_section4_kt().counterexample
    assert ce["k_t_as_read_in_N_m_per_A"] == pytest.approx(kt_oz_in, rel=1e-9)
    assert ce["u_as_read"] == pytest.approx(u_oz_in, rel=1e-9)
    assert ce["u_N_m_per_A"] == pytest.approx(u_si, rel=1e-9)


# --- registry ----------------------------------------------------------------------------

@pytest.mark.parametrize("cid", ["section4-units", "section4-kt"])
def test_registered_checks_give_their_expected_verdict(cid):
    result = run_check(REGISTRY[cid])
    assert result.as_expected, result.evidence
    assert result.expect == Verdict.MISPRINT


def test_section4_units_survives_a_parameter_that_drops_out():
    """With D = diag(d11, 0) d22 appears in no equation: its dimension is not fixed, so it is
    reported as undetermined instead of the check crashing to 'error'; d11 and d_m are still
    named."""
    equations = tuple((label, lhs.xreplace({units.s.d22: 0}), rhs.xreplace({units.s.d22: 0}))
                      for label, lhs, rhs in units._equations())
    f = units.check_section4_units(equations=equations)
    assert f.verdict == Verdict.MISPRINT, f.evidence
    assert "d22 not fixed by the equations" in f.evidence
    assert "d11 = 5 N·m·s/rad" in f.corrected and "d22" not in f.corrected
    assert run_check(REGISTRY["section4-units"], equations=equations).verdict == Verdict.MISPRINT
    assert units._inferred(equations)[2] == ("d22",)


def test_section4_units_corrected_expr_and_kt_refutes():
    """corrected_expr names the needed dimensions; section4-kt's refutes re-checks its point."""
    import sympy as sp
    f = units.check_section4_units()
    M, L, T = sp.symbols("M L T")
    assert f.corrected_expr == sp.And(sp.Eq(sp.Symbol("dim_d11"), M * L**2 / T),
                                      sp.Eq(sp.Symbol("dim_d22"), M * L**2 / T),
                                      sp.Eq(sp.Symbol("dim_d_m"), M * L**2 / T**2))
    k = units.check_section4_kt()
    assert k.refutes(k.counterexample)
    assert not k.refutes({**k.counterexample, "u_as_read": k.counterexample["u_fig3a"]})
