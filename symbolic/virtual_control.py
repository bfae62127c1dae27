"""Virtual controls: x̄2 of (14) with h1, h2, α2, and x̄3 of (21).

α2 of (14) is the integral ∫₀¹ cos(−arctan(k1 S12 v_r) + η S13) dη.  Its closed
form is

    α2 = [sin(S13 − φ) + sin φ] / S13 = sinc(S13/2) · cos(S13/2 − φ)
       = sinc(S13/2) · (cos(S13/2) + a sin(S13/2)) / √(1 + a²),
    φ = arctan a,  a = k1 S12 v_r,

by the sum-to-product identity and cos φ = 1/√(1+a²), sin φ = a/√(1+a²).
The last form has no division by S13: SymPy's ``sinc`` is entire
(sinc(0) = 1) and the CasADi translator evaluates it with a Taylor branch near
zero, so α2 is finite, exact in the limit S13 → 0 and smooth for automatic
differentiation; it needs one sine–cosine pair of S13/2 and no arctangent.

Examples
--------
>>> import sympy as sp
>>> from dsclab.symbolic.virtual_control import eq14_alpha2
>>> from dsclab.symbolic.signals import S13
>>> sp.simplify(eq14_alpha2().subs(S13, 0))
1/sqrt(S12**2*k1**2*v_r**2 + 1)
"""

from __future__ import annotations

import sympy as sp

from .error_surfaces import eq13_heading_gain
from .regressors import eq19_Phi1
from .signals import (S11, S12, S13, S21, S22, Sb13, alpha1, alpha2, h1, h2)
from .symbols import (ahat1, ahat2, ahat3, delta1, k1, k2, k3, k4, omega_r,
                      v_r)

__all__ = [
    "eq14_alpha2", "eq14_alpha2_integral", "eq14_h1", "eq14_h2", "eq14_xbar2",
    "eq21_xbar3", "eta",
]

#: Integration variable of α2 in (14).
eta = sp.Symbol("eta", real=True)


def eq14_alpha2_integral() -> sp.Integral:
    """α2 as printed in (14): ∫₀¹ cos(−arctan(k1 S12 v_r) + η S13) dη (unevaluated).

    Examples
    --------
    >>> isinstance(eq14_alpha2_integral(), sp.Integral)
    True
    """
    return sp.Integral(sp.cos(-sp.atan(k1 * S12 * v_r) + eta * S13), (eta, 0, 1))


def eq14_alpha2() -> sp.Expr:
    """α2 of (14) in closed form, sinc(S13/2) (cos(S13/2) + a sin(S13/2)) / √(1 + a²), a = k1 S12 v_r.

    Examples
    --------
    >>> eq14_alpha2().has(sp.sinc), eq14_alpha2().has(sp.atan)
    (True, False)
    """
    a = k1 * S12 * v_r
    half = S13 / 2
    return sp.sinc(half) * (sp.cos(half) + a * sp.sin(half)) / sp.sqrt(1 + a**2)


def eq14_h1() -> sp.Expr:
    """h1 = â1 v_r cos S̄13 + k2 S11 + ½ (k1 v_r)⁴ S11³, (14).

    Examples
    --------
    >>> eq14_h1().has(ahat1)
    True
    """
    return ahat1 * v_r * sp.cos(Sb13) + k2 * S11 + sp.Rational(1, 2) * (k1 * v_r)**4 * S11**3


def eq14_h2() -> sp.Expr:
    """h2 = (1 + k1 v_r S11/(1 + (k1 S12 v_r)²))⁻¹ (â1 α2 v_r S12 + â2 (ω_r + α1) + k3 S13 + ½ S13³), (14).

    Examples
    --------
    >>> eq14_h2().has(alpha2)
    True
    """
    return (ahat1 * alpha2 * v_r * S12 + ahat2 * (omega_r + alpha1) + k3 * S13
            + sp.Rational(1, 2) * S13**3) / eq13_heading_gain()


def eq14_xbar2() -> sp.Matrix:
    """x̄2 = (h1 + h2, h1 − h2), (14).

    Examples
    --------
    >>> eq14_xbar2()[1]
    h1 - h2
    """
    return sp.Matrix([h1 + h2, h1 - h2])


def eq21_xbar3() -> sp.Matrix:
    """x̄3 = −k4 S2 − â3 Φ1 Φ1ᵀ S2 / (2 δ1²), (21).

    Examples
    --------
    >>> eq21_xbar3().shape
    (2, 1)
    """
    S2 = sp.Matrix([S21, S22])
    Phi1 = eq19_Phi1()
    return -k4 * S2 - ahat3 * Phi1 * Phi1.T * S2 / (2 * delta1**2)
