"""Differential flatness of the reference robot (9): the pose and z_r from the path (x_r(t), y_r(t)).

The unicycle (9), ẋ_r = v_r cos θ_r, ẏ_r = v_r sin θ_r, θ̇_r = ω_r, is
differentially flat with flat outputs (x_r, y_r): wherever the path moves
(ẋ_r² + ẏ_r² > 0), its heading and velocities are functions of the
derivatives of the flat outputs,

    θ_r = atan2(ẏ_r, ẋ_r),   v_r = √(ẋ_r² + ẏ_r²),
    ω_r = (ẋ_r ÿ_r − ẏ_r ẍ_r) / (ẋ_r² + ẏ_r²),   v̇_r = (ẋ_r ẍ_r + ẏ_r ÿ_r) / v_r,

and the higher derivatives the backstepping baseline needs (ω̇_r, v̈_r, ω̈_r,
v⃛_r, :mod:`dsclab.symbolic.backstepping`) follow by the chain rule, using
the derivatives of x_r, y_r up to the fourth.  This is the kinematic-car
example of python-control's ``flatsys`` module (``control.flatsys``, the
"vehicle steering" flat system) with the steering angle replaced by ω_r.

The derivatives are plain symbols (:data:`XR_DERIVATIVES`, :data:`YR_DERIVATIVES`:
x_r^(1) … x_r^(5)); :func:`flat_reference` substitutes a concrete path.

Examples
--------
>>> from dsclab.symbolic.flatness import flat_map, XR_DERIVATIVES as X, YR_DERIVATIVES as Y
>>> m = flat_map()
>>> m.v_r
sqrt(xr_d1**2 + yr_d1**2)
>>> m.omega_r.subs({X[0]: 1, Y[0]: 0, X[1]: 0, Y[1]: 2})
2
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from functools import lru_cache

import sympy as sp

from .checking import Finding, Verdict, check, matrix_identity
from .reference import eq9_reference
from .symbols import omega_r, t, theta_r, v_r

__all__ = ["XR_DERIVATIVES", "YR_DERIVATIVES", "FlatMap", "flat_map", "time_derivative",
           "flat_reference", "flat_zr", "check_eq9_flatness"]

#: ẋ_r, ẍ_r, … : the first five time derivatives of the flat output x_r.
XR_DERIVATIVES = sp.symbols("xr_d1:6", real=True)
#: ẏ_r, ÿ_r, … : the first five time derivatives of the flat output y_r.
YR_DERIVATIVES = sp.symbols("yr_d1:6", real=True)


@dataclass(frozen=True)
class FlatMap:
    """The reference robot's heading and velocities as functions of the flat outputs.

    Fields are SymPy expressions in :data:`XR_DERIVATIVES` and
    :data:`YR_DERIVATIVES` (or in ``t`` after :func:`flat_reference`).

    Examples
    --------
    >>> [f for f in FlatMap.__dataclass_fields__][:4]
    ['theta_r', 'v_r', 'omega_r', 'vdot_r']
    """

    theta_r: sp.Expr
    v_r: sp.Expr
    omega_r: sp.Expr
    vdot_r: sp.Expr
    omegadot_r: sp.Expr
    vddot_r: sp.Expr
    omegaddot_r: sp.Expr
    vdddot_r: sp.Expr

    def zr(self) -> tuple[sp.Expr, sp.Expr, sp.Expr]:
        """(v_r, ω_r, v̇_r): the reference inputs the DSC controller reads.

        Examples
        --------
        >>> len(flat_map().zr())
        3
        """
        return self.v_r, self.omega_r, self.vdot_r

    def ref_hi(self) -> tuple[sp.Expr, sp.Expr, sp.Expr, sp.Expr]:
        """(ω̇_r, v̈_r, ω̈_r, v⃛_r): what the backstepping baseline reads as ``ref_hi``.

        Examples
        --------
        >>> len(flat_map().ref_hi())
        4
        """
        return self.omegadot_r, self.vddot_r, self.omegaddot_r, self.vdddot_r

    def subs(self, mapping) -> "FlatMap":
        """Every field with ``mapping`` substituted."""
        return FlatMap(*(getattr(self, f.name).subs(mapping) for f in fields(self)))


def time_derivative(expr: sp.Expr) -> sp.Expr:
    """d/dt of an expression in the flat-output derivatives, by the chain rule.

    ``d x_r^(k) / dt = x_r^(k+1)`` (likewise for y_r), up to the fifth derivative.

    Examples
    --------
    >>> x1, x2 = XR_DERIVATIVES[:2]
    >>> time_derivative(x1**2)
    2*xr_d1*xr_d2
    """
    out = sp.Integer(0)
    for seq in (XR_DERIVATIVES, YR_DERIVATIVES):
        for k in range(len(seq) - 1):
            out += sp.diff(expr, seq[k]) * seq[k + 1]
        if expr.has(seq[-1]):
            raise ValueError(f"{seq[-1]} is the highest derivative this module knows")
    return out


@lru_cache(maxsize=1)
def flat_map() -> FlatMap:
    """θ_r, v_r, ω_r, v̇_r and the higher derivatives from the flat outputs (module docstring).

    v̇_r is written as (ẋ ẍ + ẏ ÿ)/v_r (the time derivative of v_r); ω̇_r,
    v̈_r, ω̈_r, v⃛_r are :func:`time_derivative` of ω_r and v̇_r.

    Examples
    --------
    >>> X, Y = XR_DERIVATIVES, YR_DERIVATIVES
    >>> flat_map().vdot_r.subs({X[0]: 3, Y[0]: 4, X[1]: 1, Y[1]: 0})
    3/5
    """
    xd, yd = XR_DERIVATIVES, YR_DERIVATIVES
    speed2 = xd[0] ** 2 + yd[0] ** 2
    theta = sp.atan2(yd[0], xd[0])
    v = sp.sqrt(speed2)
    omega = (xd[0] * yd[1] - yd[0] * xd[1]) / speed2
    vdot = (xd[0] * xd[1] + yd[0] * yd[1]) / v
    omegadot = time_derivative(omega)
    vddot = time_derivative(vdot)
    return FlatMap(theta, v, omega, vdot, omegadot, vddot,
                   time_derivative(omegadot), time_derivative(vddot))


def flat_reference(x: sp.Expr, y: sp.Expr, *, mapping: FlatMap | None = None) -> FlatMap:
    """The flat map applied to a path (x_r(t), y_r(t)) given as expressions in ``t``.

    Parameters
    ----------
    x, y
        The flat outputs as SymPy expressions in :data:`dsclab.symbolic.symbols.t`.
    mapping
        The map to apply (default :func:`flat_map`; a test passes a mutated one).

    Examples
    --------
    A circle of radius 2 at 0.5 m/s turns at ω_r = 0.25 rad/s:

    >>> w = sp.Rational(1, 4)
    >>> m = flat_reference(2 * sp.sin(w * t), 2 - 2 * sp.cos(w * t))
    >>> sp.simplify(m.v_r), sp.simplify(m.omega_r), sp.simplify(m.vdot_r)
    (1/2, 1/4, 0)
    """
    mapping = flat_map() if mapping is None else mapping
    subs = {}
    for seq, f in ((XR_DERIVATIVES, x), (YR_DERIVATIVES, y)):
        d = sp.sympify(f)
        for sym in seq:
            d = sp.diff(d, t)
            subs[sym] = d
    return mapping.subs(subs)


def flat_zr(x_derivatives, y_derivatives) -> tuple[sp.Expr, sp.Expr, sp.Expr]:
    """(v_r, ω_r, v̇_r) of the flat map from given (ẋ_r, ẍ_r) and (ẏ_r, ÿ_r) expressions.

    What a path reference compiles: only the first two derivatives are
    substituted (:func:`flat_reference` differentiates and substitutes all five).

    Examples
    --------
    >>> flat_zr([3, 0], [4, 5])
    (5, 3/5, 4)
    """
    xd, yd = XR_DERIVATIVES, YR_DERIVATIVES
    subs = {xd[0]: sp.sympify(x_derivatives[0]), xd[1]: sp.sympify(x_derivatives[1]),
            yd[0]: sp.sympify(y_derivatives[0]), yd[1]: sp.sympify(y_derivatives[1])}
    return tuple(e.xreplace(subs) for e in flat_map().zr())


@check("eq9-flatness", claim="the flat map θ_r = atan2(ẏ_r, ẋ_r), v_r = √(ẋ_r² + ẏ_r²), "
                             "ω_r = (ẋ_r ÿ_r − ẏ_r ẍ_r)/(ẋ_r² + ẏ_r²) satisfies the reference "
                             "robot (9) identically, and v̇_r is the time derivative of v_r",
       method="chain rule in the flat-output derivatives; (ẋ_r, ẏ_r, θ̇_r) − (9) at the map "
              "simplifies to 0 where ẋ_r² + ẏ_r² > 0 (a positive-speed parametrization)",
       order=9.2)
def check_eq9_flatness(*, mapping: FlatMap | None = None) -> Finding:
    """(9) holds identically along any path with the pose and velocities of the flat map.

    Parameters
    ----------
    mapping
        The map to check (default :func:`flat_map`).

    Examples
    --------
    >>> check_eq9_flatness().verdict.value
    'holds'
    """
    m = flat_map() if mapping is None else mapping
    xd, yd = XR_DERIVATIVES, YR_DERIVATIVES
    # positive speed: ẋ = s cos φ, ẏ = s sin φ with s > 0 (any other derivative free)
    s, phi = sp.Symbol("s", positive=True), sp.Symbol("phi", real=True)
    polar = {xd[0]: s * sp.cos(phi), yd[0]: s * sp.sin(phi)}
    rhs = eq9_reference().subs({v_r: m.v_r, theta_r: m.theta_r, omega_r: m.omega_r})
    lhs = sp.Matrix([xd[0], yd[0], time_derivative(m.theta_r), time_derivative(m.v_r)])
    rhs = sp.Matrix([*rhs, m.vdot_r])

    def polar_simplify(e):
        e = e.subs(polar)
        e = e.subs(sp.atan2(s * sp.sin(phi), s * sp.cos(phi)), phi)
        return sp.simplify(sp.expand_trig(e))

    lhs_p = lhs.applyfunc(polar_simplify)
    rhs_p = rhs.applyfunc(polar_simplify)
    f = matrix_identity(lhs_p, rhs_p)
    if f.verdict != Verdict.HOLDS:
        return f
    return Finding(Verdict.HOLDS, "with ẋ_r = s cos φ, ẏ_r = s sin φ (s > 0): ẋ_r = v_r cos θ_r, "
                                  "ẏ_r = v_r sin θ_r, θ̇_r = ω_r of (9) and d v_r/dt = v̇_r "
                                  "simplify to identities", refutes=f.refutes)
