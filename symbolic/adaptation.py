"""Adaptation laws (15), (22), (27), with σ-modification, and the alternatives of Remark 6.

:func:`adaptation_laws` returns the four laws for one robustifying scheme:

``"sigma"``
    the paper's σ-modification, −σ_j γ_j â_j;
``"e-mod"``
    e-modification (Narendra & Annaswamy): −ν_j γ_j ‖e_j‖ â_j, with e = S1
    = (S11, S12, S13) for â1, â2, S2 for â3 and S3 for â4;
``"projection"``
    the unmodified update γ_j τ_j, projected so that â_j stays in [0, â_max,j]:
    it is set to 0 when â_j ≥ â_max,j and the update points outwards, or
    â_j ≤ 0 and it points below 0.

Examples
--------
>>> from dsclab.symbolic.adaptation import eq15_ahat_dot
>>> len(eq15_ahat_dot())
2
"""

from __future__ import annotations

import sympy as sp

from .regressors import eq19_Phi1, eq20_Phi2
from .signals import (S11, S12, S13, S21, S22, S31, S32, Sb13, alpha1, alpha2)
from .symbols import (ahat1, ahat2, ahat3, ahat4, ahat_max1, ahat_max2, ahat_max3,
                      ahat_max4, delta1, delta2, gamma1, gamma2, gamma3, gamma4, nu1,
                      nu2, nu3, nu4, omega_r, sigma1, sigma2, sigma3, sigma4, v_r)

__all__ = ["eq15_ahat_dot", "eq22_ahat3_dot", "eq27_ahat4_dot", "adaptation_laws",
           "ADAPTATION_KINDS", "remark6_leakage"]

#: The schemes of Remark 6 (σ-modification is the paper's).
ADAPTATION_KINDS = ("sigma", "e-mod", "projection")


def eq15_ahat_dot() -> sp.Matrix:
    """(â̇1, â̇2) of (15).

    Examples
    --------
    >>> eq15_ahat_dot()[1].has(alpha1)
    True
    """
    return sp.Matrix([
        gamma1 * (v_r * S11 * sp.cos(Sb13) + alpha2 * v_r * S12 * S13) - sigma1 * gamma1 * ahat1,
        gamma2 * (omega_r + alpha1) * S13 - sigma2 * gamma2 * ahat2,
    ])


def eq22_ahat3_dot() -> sp.Expr:
    """â̇3 = γ3 S2ᵀΦ1Φ1ᵀS2 / (2δ1²) − σ3 γ3 â3, (22).

    Examples
    --------
    >>> eq22_ahat3_dot().has(delta1)
    True
    """
    S2 = sp.Matrix([S21, S22])
    Phi1 = eq19_Phi1()
    quad = (S2.T * Phi1 * Phi1.T * S2)[0, 0]
    return gamma3 * quad / (2 * delta1**2) - sigma3 * gamma3 * ahat3


def eq27_ahat4_dot() -> sp.Expr:
    """â̇4 = γ4 S3ᵀΦ2Φ2ᵀS3 / (2δ2²) − σ4 γ4 â4, (27).

    Examples
    --------
    >>> eq27_ahat4_dot().has(delta2)
    True
    """
    S3 = sp.Matrix([S31, S32])
    Phi2 = eq20_Phi2()
    quad = (S3.T * Phi2 * Phi2.T * S3)[0, 0]
    return gamma4 * quad / (2 * delta2**2) - sigma4 * gamma4 * ahat4


def remark6_leakage(kind: str) -> tuple:
    """The robustifying term subtracted from γ_j τ_j in law j = 1..4, for ``kind``.

    Examples
    --------
    >>> remark6_leakage("sigma")[0]
    ahat1*gamma1*sigma1
    >>> remark6_leakage("projection")
    (0, 0, 0, 0)
    """
    if kind not in ADAPTATION_KINDS:
        raise ValueError(f"adaptation: expected one of {', '.join(ADAPTATION_KINDS)}, got {kind!r}")
    ahat = (ahat1, ahat2, ahat3, ahat4)
    gam = (gamma1, gamma2, gamma3, gamma4)
    if kind == "sigma":
        return tuple(s * g * a for s, g, a in zip((sigma1, sigma2, sigma3, sigma4), gam, ahat))
    if kind == "e-mod":
        e1 = sp.sqrt(S11**2 + S12**2 + S13**2)
        e2 = sp.sqrt(S21**2 + S22**2)
        e3 = sp.sqrt(S31**2 + S32**2)
        return tuple(n * g * e * a for n, g, e, a in
                     zip((nu1, nu2, nu3, nu4), gam, (e1, e1, e2, e3), ahat))
    return (sp.S.Zero,) * 4


def adaptation_laws(kind: str = "sigma") -> tuple:
    """(â̇1, â̇2, â̇3, â̇4) of (15), (22), (27) with the scheme ``kind`` of Remark 6.

    With ``"sigma"`` these are exactly :func:`eq15_ahat_dot`,
    :func:`eq22_ahat3_dot`, :func:`eq27_ahat4_dot`.

    Examples
    --------
    >>> adaptation_laws("sigma")[2] == eq22_ahat3_dot()
    True
    >>> adaptation_laws("projection")[0].has(ahat_max1)
    True
    """
    sigma_laws = (*eq15_ahat_dot(), eq22_ahat3_dot(), eq27_ahat4_dot())
    ahat = (ahat1, ahat2, ahat3, ahat4)
    gam = (gamma1, gamma2, gamma3, gamma4)
    sig = (sigma1, sigma2, sigma3, sigma4)
    # the update without leakage, γ_j τ_j, read off the paper's laws
    update = [law + s * g * a for law, s, g, a in zip(sigma_laws, sig, gam, ahat)]
    if kind == "sigma":
        return sigma_laws
    if kind == "e-mod":
        return tuple(u - lk for u, lk in zip(update, remark6_leakage("e-mod")))
    remark6_leakage(kind)  # validates
    out = []
    for u, a, amax in zip(update, ahat, (ahat_max1, ahat_max2, ahat_max3, ahat_max4)):
        outward = sp.Or(sp.And(a >= amax, u > 0), sp.And(a <= 0, u < 0), evaluate=False)
        out.append(sp.Piecewise((0, outward), (u, True), evaluate=False))
    return tuple(out)
