"""The assembled controller of Section III-A as the paper prints it, in controller inputs.

This module is the one deliberate second statement of the controller.  It is
typed from the paper's text, matrix by matrix — (10), (12), (13), (14) with α2
as the printed integral, (15), (16) with the filter rate of (19), (17), (19),
(21), (22), (23) with the rate of (20), (24), (20), (26), (27) and the
Remark 6 alternatives as dsclab defines them (e-modification and projection,
see :mod:`dsclab.symbolic.adaptation`) — and it does **not** import the
building blocks the controller chain is made of (error surfaces, virtual
controls, filters, regressors, control law, adaptation laws, the chain).
Every function returns its quantity fully in the controller inputs
(:data:`~dsclab.symbolic.controller.CONTROLLER_INPUTS`: x1, x2, x3, the
reference x_r, y_r, θ_r, v_r, ω_r, v̇_r, the controller state x2f, x3f, â and
the gains) and the Remark 6 constants ν, â_max; no intermediate signal is
left as a symbol.

It is used only by the checks of :mod:`dsclab.symbolic.assembly`, which compare
each quantity of the chain with the form printed here.  No numeric back end
reads it.

Examples
--------
>>> import sympy as sp
>>> from dsclab.symbolic import printed
>>> printed.eq17_S2()[0]
x21 - x2f1
>>> isinstance(printed.eq14_alpha2(), sp.Integral)
True
"""

from __future__ import annotations

import sympy as sp

from .symbols import (ahat1, ahat2, ahat3, ahat4, ahat_max1, ahat_max2, ahat_max3, ahat_max4,
                      delta1, delta2, gamma1, gamma2, gamma3, gamma4, k1, k2, k3, k4, k5,
                      nu1, nu2, nu3, nu4, omega_r, sigma1, sigma2, sigma3, sigma4, tau2, tau3,
                      theta_r, v_r, vdot_r, x11, x12, x13, x21, x22, x2f1, x2f2, x31, x32,
                      x3f1, x3f2, x_r, y_r)

__all__ = [
    "ETA", "eq10_S1", "eq12_S13", "eq13_alpha1", "eq14_alpha2", "eq14_h1", "eq14_h2",
    "eq14_xbar2", "eq15_updates", "eq15_laws", "eq16_x2f_dot", "eq16_x2f_initial", "eq17_S2",
    "eq19_Phi1", "eq21_xbar3", "eq22_update", "eq22_law", "eq23_x3f_dot",
    "eq23_x3f_initial", "eq24_S3", "eq20_Phi2", "eq26_u", "eq27_update", "eq27_law",
    "remark6_laws", "PRINTED_KINDS",
]

#: The integration variable η of α2 in (14).
ETA = sp.Symbol("eta", real=True)
#: The adaptation schemes printed here: the paper's σ-modification and Remark 6's two.
PRINTED_KINDS = ("sigma", "e-mod", "projection")


# --- Step 1: (10)-(16) -------------------------------------------------------

def eq10_S1() -> sp.Matrix:
    """(S11, S12, S̄13) of (10): the rotation by x13 of the pose error.

    Examples
    --------
    >>> eq10_S1()[2]
    theta_r - x13
    """
    rot = sp.Matrix([[sp.cos(x13), sp.sin(x13), 0],
                     [-sp.sin(x13), sp.cos(x13), 0],
                     [0, 0, 1]])
    return rot * sp.Matrix([x_r - x11, y_r - x12, theta_r - x13])


def eq12_S13() -> sp.Expr:
    """S13 = S̄13 + arctan(k1 S12 v_r), (12).

    Examples
    --------
    >>> eq12_S13().has(sp.atan)
    True
    """
    S11, S12, Sb13 = eq10_S1()
    return Sb13 + sp.atan(k1 * S12 * v_r)


def eq13_alpha1() -> sp.Expr:
    """α1 = (k1 v_r² sin S̄13 + k1 S12 v̇_r)/(1 + (k1 S12 v_r)²), printed after (13).

    Examples
    --------
    >>> eq13_alpha1().has(vdot_r)
    True
    """
    S11, S12, Sb13 = eq10_S1()
    return (k1 * v_r**2 * sp.sin(Sb13) + k1 * S12 * vdot_r) / (1 + (k1 * S12 * v_r)**2)


def eq14_alpha2() -> sp.Integral:
    """α2 = ∫₀¹ cos(−arctan(k1 S12 v_r) + η S13) dη, (14), unevaluated as printed.

    Examples
    --------
    >>> eq14_alpha2().limits[0]
    (eta, 0, 1)
    """
    S11, S12, Sb13 = eq10_S1()
    return sp.Integral(sp.cos(-sp.atan(k1 * S12 * v_r) + ETA * eq12_S13()), (ETA, 0, 1))


def eq14_h1() -> sp.Expr:
    """h1 = â1 v_r cos S̄13 + k2 S11 + ½ (k1 v_r)⁴ S11³, (14).

    Examples
    --------
    >>> eq14_h1().has(ahat1, k2)
    True
    """
    S11, S12, Sb13 = eq10_S1()
    return ahat1 * v_r * sp.cos(Sb13) + k2 * S11 + sp.Rational(1, 2) * (k1 * v_r)**4 * S11**3


def eq14_h2() -> sp.Expr:
    """h2 = (1 + k1 v_r S11/(1 + (k1 S12 v_r)²))⁻¹ (â1 α2 v_r S12 + â2 (ω_r + α1) + k3 S13 + ½ S13³), (14).

    Examples
    --------
    >>> eq14_h2().has(sp.Integral)
    True
    """
    S11, S12, Sb13 = eq10_S1()
    S13 = eq12_S13()
    gain = 1 + k1 * v_r * S11 / (1 + (k1 * S12 * v_r)**2)
    return gain**-1 * (ahat1 * eq14_alpha2() * v_r * S12 + ahat2 * (omega_r + eq13_alpha1())
                       + k3 * S13 + sp.Rational(1, 2) * S13**3)


def eq14_xbar2() -> sp.Matrix:
    """x̄2 = (h1 + h2, h1 − h2)ᵀ, (14).

    Examples
    --------
    >>> eq14_xbar2().shape
    (2, 1)
    """
    h1, h2 = eq14_h1(), eq14_h2()
    return sp.Matrix([h1 + h2, h1 - h2])


def eq15_updates() -> sp.Matrix:
    """The updates of (15) without the σ-term: v_r S11 cos S̄13 + α2 v_r S12 S13 and (ω_r + α1) S13.

    Examples
    --------
    >>> eq15_updates().shape
    (2, 1)
    """
    S11, S12, Sb13 = eq10_S1()
    S13 = eq12_S13()
    return sp.Matrix([v_r * S11 * sp.cos(Sb13) + eq14_alpha2() * v_r * S12 * S13,
                      (omega_r + eq13_alpha1()) * S13])


def eq15_laws() -> sp.Matrix:
    """(â̇1, â̇2) of (15): γ_j (update) − σ_j γ_j â_j.

    Examples
    --------
    >>> eq15_laws()[1].has(sigma2)
    True
    """
    tau = eq15_updates()
    return sp.Matrix([gamma1 * tau[0] - sigma1 * gamma1 * ahat1,
                      gamma2 * tau[1] - sigma2 * gamma2 * ahat2])


def eq16_x2f_dot() -> sp.Matrix:
    """ẋ2f of (16), τ2 ẋ2f + x2f = x̄2, in the form printed under (19): (x̄2 − x2f)/τ2.

    Examples
    --------
    >>> eq16_x2f_dot().has(tau2)
    True
    """
    xbar2 = eq14_xbar2()
    return sp.Matrix([(xbar2[0] - x2f1) / tau2, (xbar2[1] - x2f2) / tau2])


def eq16_x2f_initial() -> sp.Matrix:
    """x2f(0) = x̄2(0), (16): the filter starts on its input (x̄2 at the initial inputs).

    Examples
    --------
    >>> eq16_x2f_initial() == eq14_xbar2()
    True
    """
    return eq14_xbar2()


# --- Step 2: (17)-(23) -------------------------------------------------------

def eq17_S2() -> sp.Matrix:
    """S2 = x2 − x2f, (17).

    Examples
    --------
    >>> eq17_S2()[1]
    x22 - x2f2
    """
    return sp.Matrix([x21 - x2f1, x22 - x2f2])


def eq19_Phi1() -> sp.Matrix:
    """Φ1 (2×10) of (19), with ẋ2f1, ẋ2f2 as printed there, (x̄2i − x2fi)/τ2.

    Examples
    --------
    >>> eq19_Phi1()[0, 8], eq19_Phi1()[1, 1]
    (1, x21*(x21 - x22))
    """
    f1, f2 = eq16_x2f_dot()
    w = x21 - x22
    return sp.Matrix([
        [-w * x22, 0, -x21, 0, -f1, -f2, 0, 0, 1, 0],
        [0, w * x21, 0, -x22, 0, 0, -f2, -f1, 0, 1],
    ])


def eq21_xbar3() -> sp.Matrix:
    """x̄3 = −k4 S2 − â3 Φ1 Φ1ᵀ S2/(2 δ1²), (21).

    Examples
    --------
    >>> eq21_xbar3().shape
    (2, 1)
    """
    S2, Phi1 = eq17_S2(), eq19_Phi1()
    return -k4 * S2 - ahat3 * Phi1 * Phi1.T * S2 / (2 * delta1**2)


def eq22_update() -> sp.Expr:
    """S2ᵀ Φ1 Φ1ᵀ S2/(2 δ1²), the update of (22) without the σ-term.

    Examples
    --------
    >>> eq22_update().has(delta1)
    True
    """
    S2, Phi1 = eq17_S2(), eq19_Phi1()
    return (S2.T * Phi1 * Phi1.T * S2)[0, 0] / (2 * delta1**2)


def eq22_law() -> sp.Expr:
    """â̇3 = γ3 S2ᵀΦ1Φ1ᵀS2/(2 δ1²) − σ3 γ3 â3, (22).

    Examples
    --------
    >>> eq22_law().has(sigma3)
    True
    """
    return gamma3 * eq22_update() - sigma3 * gamma3 * ahat3


def eq23_x3f_dot() -> sp.Matrix:
    """ẋ3f of (23), τ3 ẋ3f + x3f = x̄3, in the form printed under (20): (x̄3 − x3f)/τ3.

    Examples
    --------
    >>> eq23_x3f_dot().has(tau3)
    True
    """
    xbar3 = eq21_xbar3()
    return sp.Matrix([(xbar3[0] - x3f1) / tau3, (xbar3[1] - x3f2) / tau3])


def eq23_x3f_initial() -> sp.Matrix:
    """x3f(0) = x̄3(0), (23), with x2f(0) = x̄2(0) of (16) inside x̄3 (through ẋ2f of Φ1).

    Examples
    --------
    >>> eq23_x3f_initial().has(x2f1)
    False
    """
    xbar2 = eq16_x2f_initial()
    return eq21_xbar3().subs({x2f1: xbar2[0], x2f2: xbar2[1]}, simultaneous=True)


# --- Step 3: (24)-(27) -------------------------------------------------------

def eq24_S3() -> sp.Matrix:
    """S3 = x3 − x3f, (24).

    Examples
    --------
    >>> eq24_S3()[0]
    x31 - x3f1
    """
    return sp.Matrix([x31 - x3f1, x32 - x3f2])


def eq20_Phi2() -> sp.Matrix:
    """Φ2 (2×6) of (20), with ẋ3f1, ẋ3f2 as printed there, (x̄3i − x3fi)/τ3.

    Examples
    --------
    >>> eq20_Phi2()[0, 0]
    -x31
    """
    f1, f2 = eq23_x3f_dot()
    return sp.Matrix([
        [-x31, 0, -x21, 0, -f1, 0],
        [0, -x32, 0, -x22, 0, -f2],
    ])


def eq26_u() -> sp.Matrix:
    """u = −k5 S3 − â4 Φ2 Φ2ᵀ S3/(2 δ2²), (26).

    Examples
    --------
    >>> eq26_u().has(k5, delta2)
    True
    """
    S3, Phi2 = eq24_S3(), eq20_Phi2()
    return -k5 * S3 - ahat4 * Phi2 * Phi2.T * S3 / (2 * delta2**2)


def eq27_update() -> sp.Expr:
    """S3ᵀ Φ2 Φ2ᵀ S3/(2 δ2²), the update of (27) without the σ-term.

    Examples
    --------
    >>> eq27_update().has(delta2)
    True
    """
    S3, Phi2 = eq24_S3(), eq20_Phi2()
    return (S3.T * Phi2 * Phi2.T * S3)[0, 0] / (2 * delta2**2)


def eq27_law() -> sp.Expr:
    """â̇4 = γ4 S3ᵀΦ2Φ2ᵀS3/(2 δ2²) − σ4 γ4 â4, (27).

    Examples
    --------
    >>> eq27_law().has(sigma4)
    True
    """
    return gamma4 * eq27_update() - sigma4 * gamma4 * ahat4


# --- Remark 6 ------------------------------------------------------------------

def remark6_laws(kind: str) -> sp.Matrix:
    """(â̇1, â̇2, â̇3, â̇4) with the robustifying term ``kind`` in place of the σ-term.

    ``"sigma"``: (15), (22), (27).  ``"e-mod"``: γ_j τ_j − ν_j γ_j ‖e_j‖ â_j with
    e = (S11, S12, S13) for â1, â2, e = S2 for â3, e = S3 for â4.  ``"projection"``:
    γ_j τ_j, set to 0 when â_j ≥ â_max,j and γ_j τ_j > 0, or â_j ≤ 0 and γ_j τ_j < 0.
    Here τ_j is the update of (15), (22), (27) without its σ-term.

    Examples
    --------
    >>> remark6_laws("e-mod")[2].has(nu3)
    True
    >>> remark6_laws("projection")[3].is_Piecewise
    True
    """
    if kind not in PRINTED_KINDS:
        raise ValueError(f"adaptation: expected one of {', '.join(PRINTED_KINDS)}, got {kind!r}")
    if kind == "sigma":
        return sp.Matrix([*eq15_laws(), eq22_law(), eq27_law()])
    gam = (gamma1, gamma2, gamma3, gamma4)
    ahat = (ahat1, ahat2, ahat3, ahat4)
    update = [g * tau for g, tau in zip(gam, [*eq15_updates(), eq22_update(), eq27_update()])]
    if kind == "e-mod":
        S11, S12, _ = eq10_S1()
        S2, S3 = eq17_S2(), eq24_S3()
        e1 = sp.sqrt(S11**2 + S12**2 + eq12_S13()**2)
        e2 = sp.sqrt(S2[0]**2 + S2[1]**2)
        e3 = sp.sqrt(S3[0]**2 + S3[1]**2)
        return sp.Matrix([u - n * g * e * a for u, n, g, e, a in
                          zip(update, (nu1, nu2, nu3, nu4), gam, (e1, e1, e2, e3), ahat)])
    laws = []
    for u, a, amax in zip(update, ahat, (ahat_max1, ahat_max2, ahat_max3, ahat_max4)):
        stop = sp.Or(sp.And(a >= amax, u > 0), sp.And(a <= 0, u < 0), evaluate=False)
        laws.append(sp.Piecewise((0, stop), (u, True), evaluate=False))
    return sp.Matrix(laws)
