"""Units of Section IV: dimensions inferred from the model, and two checks of the printed units.

The dimension of every physical parameter is *inferred*, not typed in: each state
and signal gets its known dimension (q = (x, y, θ): length, length, 1; z: 1/time;
i_a: current; u: voltage; τ, τ_d: torque), every parameter gets an unknown exponent
vector over (M, L, T, I), and every sum in (1), (2), (5) and Assumption 1 must be
dimensionally homogeneous (both sides of each equation, all terms of each sum, the
argument of cos, sin dimensionless).  The resulting linear equations are solved
with SymPy; the only seed is N dimensionless (the gear ratio of (4) is a ratio,
and (5) alone cannot tell N from K_T, K_E).  Radians count as 1, as in SI.

Two checks compare the paper's printed units with the model:

- ``section4-units``: printed units (:data:`PRINTED`) against the inferred dimensions;
- ``section4-kt``: the magnitude of K_T, from the steady-state voltage on the final
  straight line, against the voltage of Fig. 3(a) at t = 60 s.

Examples
--------
>>> from dsclab.design.units import inferred_dimensions, dimension_text
>>> dimension_text(inferred_dimensions()['d11'])
'M L² T⁻¹'
>>> check_section4_units().verdict.value
'misprint'
"""

from __future__ import annotations

import functools
from types import MappingProxyType
from typing import Mapping

import sympy as sp
from sympy.physics import units as u
from sympy.physics.units.systems.si import SI, dimsys_SI

from ..symbolic import symbols as s
from ..symbolic.actuator import eq5_torque, eq5_voltage, iadot, tau_wheel
from ..symbolic.checking import Finding, Verdict, check, fmt
from ..symbolic.dynamics import eq2_C, eq2_D, eq2_M, eq2_tau_d
from ..symbolic.kinematics import eq1_J
from .scenario import Scenario

__all__ = ["BASE", "PRINTED", "CORRECTED", "FIG3A_FINAL_VOLTAGE", "OUNCE_FORCE",
           "inferred_dimensions", "unit_dimension", "exponents", "dimension_text",
           "steady_state_voltage", "check_section4_units", "check_section4_kt"]

#: The base dimensions, in the order of every exponent vector.
BASE = (u.mass, u.length, u.time, u.current)
#: Ounce-force (avoirdupois ounce = pound/16, times standard gravity); SymPy has no ounce.
OUNCE_FORCE = u.pound / 16 * u.acceleration_due_to_gravity
_TORQUE, _KGM2 = u.newton * u.meter, u.kilogram * u.meter**2
_KT_SI = ("N·m/A", _TORQUE / u.ampere)

#: Section IV as printed: name → (value, printed unit, SymPy unit).  "V/rad/s" is read
#: as V per (rad/s); N is printed without a unit.
PRINTED: Mapping[str, tuple[float, str, sp.Expr]] = MappingProxyType({
    "R": (0.75, "m", u.meter), "d": (0.3, "m", u.meter), "r": (0.15, "m", u.meter),
    "m_c": (30.0, "kg", u.kilogram), "m_w": (1.0, "kg", u.kilogram),
    "I_c": (15.625, "kg·m²", _KGM2), "I_w": (0.005, "kg·m²", _KGM2),
    "I_m": (0.0025, "kg·m²", _KGM2),
    "d11": (5.0, "m", u.meter), "d22": (5.0, "m", u.meter),
    "r_a": (2.5, "Ω", u.ohm), "l_a": (0.048, "Ω-s", u.ohm * u.second),
    "k_e": (0.02, "V/rad/s", u.volt / (u.radian / u.second)),
    "k_t": (0.2613, "oz-in/A", OUNCE_FORCE * u.inch / u.ampere),
    "n": (62.55, "", sp.Integer(1)), "d_m": (0.5, "N", u.newton),
})

#: The table in the SI units the model needs (values unchanged): the correction of both checks.
CORRECTED: Mapping[str, tuple[float, str, sp.Expr]] = MappingProxyType(dict(PRINTED) | {
    "d11": (5.0, "N·m·s/rad", _TORQUE * u.second / u.radian),
    "d22": (5.0, "N·m·s/rad", _TORQUE * u.second / u.radian),
    "l_a": (0.048, "H", u.henry), "k_e": (0.02, "V·s/rad", u.volt * u.second / u.radian),
    "k_t": (0.2613,) + _KT_SI, "d_m": (0.5, "N·m", _TORQUE),
})

#: u1 = u2 at t = 60 s read from Fig. 3(a) (``verify/studies/data/fig3_digitized.csv``: 6.748 V;
#: 6.76-6.77 V over 58.5-59.5 s), with its reading uncertainty, in volts.
FIG3A_FINAL_VOLTAGE = MappingProxyType({"value": 6.75, "uncertainty": 0.1})

#: Paper name → the symbols of :mod:`dsclab.symbolic.symbols` it stands for.
_GROUPS = {
    "R": (s.R,), "d": (s.d,), "r": (s.r,), "m_c": (s.m_c,), "m_w": (s.m_w,),
    "I_c": (s.I_c,), "I_w": (s.I_w,), "I_m": (s.I_m,), "d11": (s.d11,), "d22": (s.d22,),
    "r_a": (s.r_a1, s.r_a2), "l_a": (s.l_a1, s.l_a2), "k_e": (s.k_e1, s.k_e2),
    "k_t": (s.k_t1, s.k_t2), "n": (s.n1, s.n2), "d_m": (s.d_m1, s.d_m2),
}
_RATES = {x: sp.Derivative(x, s.t) for x in s.X1 + s.X2 + s.X3}


def exponents(dim) -> tuple[int, ...]:
    """Exponents of a SymPy ``Dimension`` over :data:`BASE` = (M, L, T, I).

    Examples
    --------
    >>> exponents(u.voltage)
    (1, 2, -3, -1)
    """
    deps = dimsys_SI.get_dimensional_dependencies(dim)
    if not set(deps) <= set(BASE):
        raise ValueError(f"{dim} has base dimensions outside M, L, T, I: {deps}")
    return tuple(int(deps.get(b, 0)) for b in BASE)


def unit_dimension(unit: sp.Expr) -> u.Dimension:
    """The dimension of a SymPy unit expression in SI (radians are 1).

    Examples
    --------
    >>> exponents(unit_dimension(u.ohm * u.second)) == exponents(unit_dimension(u.henry))
    True
    """
    return u.Dimension(SI.get_dimensional_expr(sp.sympify(unit)))


def dimension_text(dim) -> str:
    """``'M L² T⁻¹'``-style text of a dimension (``'1'`` when dimensionless).

    Examples
    --------
    >>> dimension_text(u.force), dimension_text(u.Dimension(1))
    ('M L T⁻²', '1')
    """
    sup = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")
    parts = [b + ("" if k == 1 else str(k).translate(sup))
             for b, k in zip("MLTI", exponents(dim)) if k]
    return " ".join(parts) or "1"


def _equations() -> list[tuple[str, sp.Expr, sp.Expr]]:
    """(label, lhs, rhs) of (1), (2), (5) and Assumption 1; rates as ``Derivative(x, t)``."""
    z, zdot = sp.Matrix(s.X2), sp.Matrix([_RATES[x] for x in s.X2])
    eq1, eq2 = eq1_J() * z, eq2_M() * zdot + eq2_C() * z + eq2_D() * z + eq2_tau_d()
    volt = eq5_voltage().xreplace({iadot[j]: _RATES[s.X3[j]] for j in range(2)})
    out = [(f"(1) row {i + 1}", _RATES[s.X1[i]], eq1[i]) for i in range(3)]
    for i in range(2):
        out += [(f"(2) row {i + 1}", tau_wheel[i], eq2[i]),
                (f"(5) torque {i + 1}", tau_wheel[i], eq5_torque()[i]),
                (f"(5) voltage {i + 1}", s.U[i], volt[i]),
                (f"Assumption 1, i = {i + 1}", sp.Abs(s.TAU_D[i]), (s.d_m1, s.d_m2)[i])]
    return out


def _dim(expr: sp.Expr, env: dict, constraints: list) -> sp.Matrix:
    """Exponent vector of ``expr``; appends the homogeneity constraints its sums impose."""
    if expr.is_Number:
        return sp.zeros(4, 1)
    if expr.is_Symbol:
        return env[expr]
    if isinstance(expr, sp.Derivative):
        return _dim(expr.expr, env, constraints) - sum(
            (n * _dim(v, env, constraints) for v, n in expr.variable_count), sp.zeros(4, 1))
    if expr.is_Add:
        terms = [_dim(a, env, constraints) for a in expr.args]
        constraints += [e for t in terms[1:] for e in t - terms[0]]
        return terms[0]
    if expr.is_Mul:
        return sum((_dim(a, env, constraints) for a in expr.args), sp.zeros(4, 1))
    if expr.is_Pow and expr.exp.is_Rational:
        return expr.exp * _dim(expr.base, env, constraints)
    if isinstance(expr, sp.Abs):
        return _dim(expr.args[0], env, constraints)
    # cos, sin, exp, a non-rational power: every argument must be dimensionless
    for a in expr.args:
        constraints += list(_dim(a, env, constraints))
    return sp.zeros(4, 1)


Equations = tuple[tuple[str, sp.Expr, sp.Expr], ...]


@functools.lru_cache(maxsize=8)
def _inferred(equations: Equations | None = None) -> tuple[dict, int, tuple[str, ...]]:
    """(dimensions of the parameters the equations fix, constraint count, names left free)."""
    equations = tuple(_equations()) if equations is None else equations
    known = {x: u.length for x in s.X1[:2]} | {s.X1[2]: u.Dimension(1), s.t: u.time}
    known |= {x: 1 / u.time for x in s.X2} | {x: u.current for x in s.X3}
    known |= {x: u.voltage for x in s.U}
    known |= {x: u.force * u.length for x in tuple(tau_wheel) + s.TAU_D}
    known |= {s.n1: u.Dimension(1), s.n2: u.Dimension(1)}          # the seed: N is a ratio
    env = {x: sp.Matrix(exponents(d)) for x, d in known.items()}
    unknowns = []
    for p in s.PHYSICAL:
        if p not in env:
            env[p] = sp.Matrix(sp.symbols(f"e_{p.name}_:4"))
            unknowns += list(env[p])
    constraints = []
    for _, lhs, rhs in equations:
        constraints += list(_dim(lhs, env, constraints) - _dim(rhs, env, constraints))
    solutions = sp.linsolve(constraints, unknowns)
    if not solutions:
        raise ValueError("(1), (2), (5), Assumption 1 are not dimensionally homogeneous for "
                         "any dimensions of the parameters")
    sol = dict(zip(unknowns, next(iter(solutions))))
    dims, free = {}, []
    for name, syms in _GROUPS.items():
        vecs = {tuple(env[p].xreplace(sol)) for p in syms}
        if any(e.free_symbols for v in vecs for e in v):   # a parameter the model leaves open
            free.append(name)
            continue
        if len(vecs) != 1:
            raise ValueError(f"{name}: the wheels disagree: {vecs}")
        dims[name] = u.Dimension(sp.Mul(*(b.name**int(k) for b, k in zip(BASE, vecs.pop()))))
    return dims, len(set(constraints) - {0}), tuple(free)


def inferred_dimensions() -> dict[str, u.Dimension]:
    """Paper name → dimension of each physical parameter, inferred by homogeneity (cached).

    Examples
    --------
    >>> dims = inferred_dimensions()
    >>> dimension_text(dims['k_t']), dimension_text(dims['n'])
    ('M L² T⁻² I⁻¹', '1')
    """
    dims, _, free = _inferred()
    if free:
        raise ValueError(f"(1), (2), (5), Assumption 1 do not fix the dimensions of {free}")
    return dict(dims)


@check("section4-units",
       claim="The units printed with the Section IV parameters are consistent with the "
             "model (1)–(5)",
       method="dimensional analysis: dimensions inferred from (1), (2), (5) and Assumption 1 "
              "by homogeneity, compared with sympy.physics.units of the printed units",
       order=40.0)
def check_section4_units(*, printed: Mapping[str, tuple] = PRINTED,
                         equations: Equations | None = None) -> Finding:
    """Compare the printed units of Section IV with the inferred dimensions.

    Parameters
    ----------
    printed
        name → (value, unit text, SymPy unit), for every name of :func:`inferred_dimensions`.
    equations
        (label, lhs, rhs) of the model whose homogeneity fixes the dimensions (default:
        (1), (2), (5) and Assumption 1).  A parameter they do not fix (one that drops out)
        is reported as undetermined, not compared.

    Examples
    --------
    >>> check_section4_units(printed=CORRECTED).verdict.value
    'holds'
    """
    dims, n_constraints, free = _inferred(None if equations is None else tuple(equations))
    if set(printed) != set(_GROUPS):
        raise ValueError(f"printed table must name exactly {sorted(_GROUPS)}")
    shown = {n: unit_dimension(printed[n][2]) for n in dims}
    bad = [n for n in dims if exponents(shown[n]) != exponents(dims[n])]
    good = ", ".join(f"{n} '{printed[n][1] or 1}'" for n in dims if n not in bad)
    evidence = (f"the dimensions of {len(dims)} parameters follow from {n_constraints} "
                "homogeneity constraints of (1), (2), (5), Assumption 1 (seed: N dimensionless)"
                + (f"; {', '.join(free)} not fixed by the equations (they drop out): their "
                   "printed units are not compared" if free else "")
                + f"; {len(dims) - len(bad)} printed units agree ({good}; radians count as 1)")
    if not bad:
        return Finding(Verdict.HOLDS, evidence)

    def fix(n):
        ok = exponents(unit_dimension(CORRECTED[n][2])) == exponents(dims[n])
        return f"{n} = {printed[n][0]:g} {CORRECTED[n][1] if ok else dimension_text(dims[n])}"
    wrong = "; ".join(f"{n} printed '{printed[n][1]}' ({dimension_text(shown[n])}), needs "
                      f"{dimension_text(dims[n])}" for n in bad)
    return Finding(Verdict.MISPRINT, f"{evidence}; {len(bad)} do not: {wrong}",
                   corrected="; ".join(fix(n) for n in bad),
                   corrected_expr=sp.And(*[sp.Eq(sp.Symbol(f"dim_{n}"), _dim_expr(dims[n]))
                                           for n in bad]))


def _dim_expr(dim) -> sp.Expr:
    """A dimension as a product of the base symbols M, L, T, I (for corrected_expr)."""
    return sp.Mul(*(sp.Symbol(b) ** k for b, k in zip("MLTI", exponents(dim))))


@functools.cache
def steady_state_voltage() -> tuple[sp.Expr, sp.Expr]:
    """(u1, u2) on a straight line at constant speed v_r, solved from (1), (2), (5).

    Heading θ = 0, ẋ = v_r, ẏ = θ̇ = 0 (ω_r = 0), ż = 0, i̇_a = 0, τ_d = 0.

    Examples
    --------
    >>> steady_state_voltage()[0]
    v_r*(d_11*r_a1 + k_e1*k_t1*n_1**2)/(k_t1*n_1*r)
    """
    rest = {_RATES[s.x11]: s.v_r, _RATES[s.x12]: 0, _RATES[s.x13]: 0, s.x13: 0}
    rest |= {_RATES[x]: 0 for x in s.X2 + s.X3} | {x: 0 for x in s.TAU_D}
    eqs = [lhs.xreplace(rest) - rhs.xreplace(rest)
           for label, lhs, rhs in _equations() if not label.startswith("Assumption")]
    sols = sp.solve([e for e in eqs if e != 0], s.X2 + s.X3 + s.U + tuple(tau_wheel), dict=True)
    if len(sols) != 1:
        raise ValueError(f"expected one steady state, got {len(sols)}")
    return tuple(sp.simplify(sols[0][x]) for x in s.U)


@check("section4-kt", claim="K_T = 0.2613 is in oz-in/A as printed",
       method="steady state of (2), (5) on the straight line of the last 10 s (z = v_r/r, "
              "ż = 0, i̇_a = 0, τ_d = 0) solved symbolically for u, evaluated with K_T read in "
              "the printed unit and in N·m/A, compared with u(60 s) of Fig. 3(a)",
       order=40.1)
def check_section4_kt(*, kt_unit: tuple[str, sp.Expr] = PRINTED["k_t"][1:]) -> Finding:
    """Which unit of K_T reproduces the final voltage of Fig. 3(a).

    Parameters
    ----------
    kt_unit
        (text, SymPy unit) the value 0.2613 is read in; a torque per current.

    Examples
    --------
    >>> f = check_section4_kt()
    >>> ce = f.counterexample
    >>> f.verdict.value, round(ce['u_as_read']), round(ce['u_N_m_per_A'], 2)
    ('misprint', 365, 6.72)
    >>> check_section4_kt(kt_unit=('N·m/A', u.newton * u.meter / u.ampere)).verdict.value
    'holds'
    """
    scen = Scenario.load("paper")
    v_r, omega_r, vdot_r = scen.reference.evaluate(scen.simulation.duration - 5.0)
    if omega_r != 0 or vdot_r != 0:
        raise ValueError("the paper scenario does not end on a straight line at constant speed")
    values = dict(zip(scen.physical.symbols(), scen.physical.to_dict().values())) | {s.v_r: v_r}
    text, unit = kt_unit
    factor = u.convert_to(unit, _KT_SI[1]) / _KT_SI[1]
    if not factor.is_number:
        raise ValueError(f"K_T unit {text!r} is not a torque per current")
    u1, kt, factor = steady_state_voltage()[0], values[s.k_t1], float(factor)
    u_read, u_si = (float(u1.xreplace(values | {s.k_t1: k})) for k in (kt * factor, kt))
    fig, tol = FIG3A_FINAL_VOLTAGE["value"], FIG3A_FINAL_VOLTAGE["uncertainty"]
    numbers = {"k_t": kt, "k_t_as_read_in_N_m_per_A": kt * factor, "v_r": v_r,
               "r": values[s.r], "d11": values[s.d11], "r_a": values[s.r_a1],
               "n": values[s.n1], "k_e": values[s.k_e1],
               "u_as_read": u_read, "u_N_m_per_A": u_si, "u_fig3a": fig}
    evidence = (f"u1 = {fmt(u1)} (solved from (1), (2), (5)); with the Section IV numbers of the "
                f"paper scenario and v_r = {v_r:g} m/s: K_T = {kt:g} {text} = "
                f"{kt * factor:.4g} N·m/A gives u = {u_read:.4g} V, K_T = {kt:g} N·m/A "
                f"gives u = {u_si:.4g} V; Fig. 3(a) at t = 60 s: {fig:g} ± {tol:g} V")
    if abs(u_read - fig) <= tol:
        return Finding(Verdict.HOLDS, evidence)

    def refutes(point) -> bool:            # the voltage as read misses Fig. 3(a)
        return abs(float(point["u_as_read"]) - float(point["u_fig3a"])) > tol
    if abs(u_si - fig) <= tol:
        return Finding(Verdict.MISPRINT, evidence + " (the operating point of the paper's own "
                       "run: in range)", counterexample=numbers,
                       corrected=f"K_T = diag[{kt:g}, {kt:g}] N·m/A",
                       corrected_expr=sp.Eq(s.k_t1, sp.Float(kt) * _KT_SI[1]),
                       refutes=refutes)
    return Finding(Verdict.REFUTED, evidence + "; neither reading matches",
                   counterexample=numbers, refutes=refutes)
