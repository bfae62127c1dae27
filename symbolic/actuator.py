"""DC-motor model, (3)-(5), and its state-space form (8).

Examples
--------
>>> from dsclab.symbolic.actuator import eq8_actuator
>>> eq8_actuator().shape
(2, 1)
"""

from __future__ import annotations

import sympy as sp

from .checking import Finding, Verdict, check, matrix_identity
from .symbols import (k_e1, k_e2, k_t1, k_t2, l_a1, l_a2, n1, n2, r_a1, r_a2,
                      u1, u2, x21, x22, x31, x32)

__all__ = [
    "K_T", "K_E", "R_a", "L_a", "N", "eq3_motor", "eq4_gear", "eq5_torque",
    "eq5_voltage", "eq8_actuator", "thetadot_m", "iadot", "tau_wheel",
    "check_eq5", "check_eq8",
]

#: Motor-side angular velocities θ̇_m and current derivatives, used by (3)-(5).
thetadot_m = sp.Matrix(sp.symbols("thetadot_m1 thetadot_m2", real=True))
iadot = sp.Matrix(sp.symbols("iadot_1 iadot_2", real=True))
#: Wheel torques τ of (2), as free symbols for (4).
tau_wheel = sp.Matrix(sp.symbols("tau_1 tau_2", real=True))


def K_T() -> sp.Matrix:
    """Torque constants K_T = diag(k_t1, k_t2), (3)."""
    return sp.diag(k_t1, k_t2)


def K_E() -> sp.Matrix:
    """Back-EMF constants K_E = diag(k_e1, k_e2), (3)."""
    return sp.diag(k_e1, k_e2)


def R_a() -> sp.Matrix:
    """Armature resistances R_a = diag(r_a1, r_a2), (3)."""
    return sp.diag(r_a1, r_a2)


def L_a() -> sp.Matrix:
    """Armature inductances L_a = diag(l_a1, l_a2), (3)."""
    return sp.diag(l_a1, l_a2)


def N() -> sp.Matrix:
    """Gear ratios N = diag(n1, n2), (4)-(5)."""
    return sp.diag(n1, n2)


def eq3_motor() -> tuple[sp.Matrix, sp.Matrix]:
    """Motor torque τ_m = K_T i_a and voltage u = R_a i_a + L_a i̇_a + K_E θ̇_m, (3).

    Returns
    -------
    tau_m, u
        Both in motor-side variables (``thetadot_m``, ``iadot``).

    Examples
    --------
    >>> tau_m, u = eq3_motor()
    >>> tau_m[0]
    k_t1*x31
    """
    ia = sp.Matrix([x31, x32])
    return K_T() * ia, R_a() * ia + L_a() * iadot + K_E() * thetadot_m


def eq4_gear() -> dict[sp.Symbol, sp.Expr]:
    """Gear relations of (4): θ̇_mj = n_j v_j and τ_j = n_j τ_mj.

    Returns
    -------
    dict
        Substitution {θ̇_mj: n_j v_j, τ_j: n_j τ_mj(i_a)}.

    Examples
    --------
    >>> sorted(str(k) for k in eq4_gear())
    ['tau_1', 'tau_2', 'thetadot_m1', 'thetadot_m2']
    """
    tau_m, _ = eq3_motor()
    return {
        thetadot_m[0]: n1 * x21, thetadot_m[1]: n2 * x22,
        tau_wheel[0]: n1 * tau_m[0], tau_wheel[1]: n2 * tau_m[1],
    }


def eq5_torque() -> sp.Matrix:
    """Wheel torque τ = N K_T i_a, first line of (5).

    Examples
    --------
    >>> eq5_torque()[1]
    k_t2*n_2*x32
    """
    return N() * K_T() * sp.Matrix([x31, x32])


def eq5_voltage() -> sp.Matrix:
    """Voltage u = R_a i_a + L_a i̇_a + N K_E z, second line of (5).

    Examples
    --------
    >>> eq5_voltage()[0]
    iadot_1*l_a1 + k_e1*n_1*x21 + r_a1*x31
    """
    ia = sp.Matrix([x31, x32])
    return R_a() * ia + L_a() * iadot + N() * K_E() * sp.Matrix([x21, x22])


def eq8_actuator() -> sp.Matrix:
    """ẋ3 = L_a⁻¹(u − R_a x3 − N K_E x2), (8).

    Examples
    --------
    >>> eq8_actuator()[0]
    (-k_e1*n_1*x21 - r_a1*x31 + u1)/l_a1
    """
    u = sp.Matrix([u1, u2])
    x2 = sp.Matrix([x21, x22])
    x3 = sp.Matrix([x31, x32])
    return L_a().inv() * (u - R_a() * x3 - N() * K_E() * x2)


# --- checks ------------------------------------------------------------------

@check("eq5", claim="(5) follows from the motor model (3) and the gear relations (4)",
       method="substitute θ̇_m = N z and τ = N τ_m of (4) into (3); compare entry by entry",
       order=5.0)
def check_eq5(*, torque: sp.Matrix | None = None, voltage: sp.Matrix | None = None) -> Finding:
    """(5) from (3) and (4).

    Examples
    --------
    >>> check_eq5().verdict.value
    'holds'
    """
    torque = eq5_torque() if torque is None else torque
    voltage = eq5_voltage() if voltage is None else voltage
    gear = eq4_gear()
    tau_m, u = eq3_motor()
    derived_tau = tau_wheel.subs(gear)             # τ_j = n_j τ_mj
    derived_u = u.subs(gear)                       # θ̇_mj = n_j v_j
    f = matrix_identity(sp.Matrix.vstack(torque, voltage), sp.Matrix.vstack(derived_tau, derived_u))
    return f if f.verdict != Verdict.HOLDS else Finding(
        Verdict.HOLDS, "τ = N K_T i_a and u = R_a i_a + L_a i̇_a + N K_E z equal (3) with (4) "
                       "substituted, entry by entry")


@check("eq8", claim="(8) is the voltage equation of (5) solved for i̇_a with x2 = z, x3 = i_a",
       method="solve (5) for i̇_a symbolically and compare with (8)", order=8.0)
def check_eq8(*, printed: sp.Matrix | None = None) -> Finding:
    """(8) from (5).

    Examples
    --------
    >>> check_eq8().verdict.value
    'holds'
    """
    printed = eq8_actuator() if printed is None else printed
    sol = sp.solve(list(eq5_voltage() - sp.Matrix([u1, u2])), list(iadot), dict=True)[0]
    return matrix_identity(printed, sp.Matrix([sol[iadot[0]], sol[iadot[1]]]))
