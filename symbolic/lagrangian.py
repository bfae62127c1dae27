"""An independent derivation of M and C(q̇) z of (2) from the Lagrangian.

The robot is rebuilt from its geometry with :mod:`sympy.physics.mechanics`,
without using any formula of the paper:

- frames: ``N`` inertial; ``B`` the body, yawed by θ about ``N.z`` (``B.x``
  forward, ``B.y`` to the *left*); ``W_R``, ``W_L`` the wheels, spun by
  φ_R, φ_L about the axle ``B.y``;
- points: P0 = (x, y), the axle midpoint; Pc = P0 + d ``B.x``, the body's
  centre of mass; the wheel centres P0 − R ``B.y`` (right wheel) and
  P0 + R ``B.y`` (left wheel); the contact points, r below the wheel centres;
- bodies: the platform (mass m_c at Pc, yaw inertia I_c about the vertical
  through Pc) and each wheel with its motor (mass m_w at its wheel centre,
  inertia I_w about the axle and I_m about a diameter);
- generalized coordinates q = (x, y, θ, φ_R, φ_L); the independent speeds are
  z = (φ̇_R, φ̇_L) = (v1, v2);
- inputs: the motor torques τ1, τ2 act on the wheels about ``B.y``, with their
  reactions on the platform.

The nonholonomic constraints are *derived*, not typed in: they are the
velocities of the two contact points along ``B.x`` (pure rolling) and the
lateral velocity of P0 (no side slip), A(q) q̇ = 0 with A 3×5.  Solving them
for (ẋ, ẏ, θ̇) gives the admissible velocities q̇ = S(q) z.

Method (projection, no multipliers): :class:`~sympy.physics.mechanics.LagrangesMethod`
forms the *unconstrained* Lagrange equations M̄(q) q̈ = F(q, q̇, τ) of the
kinetic energy T (the robot moves in the plane: no potential energy).  The
constraint forces Aᵀλ drop out on multiplying by Sᵀ, because A S = 0; with
q̇ = S z and q̈ = S ż + Ṡ z this gives

    Sᵀ M̄ S ż + Sᵀ (M̄ Ṡ z − F|τ=0) = Sᵀ (∂F/∂τ) τ,

i.e. M = Sᵀ M̄ S, C(q̇) z = Sᵀ (M̄ Ṡ z − F|τ=0), and the input gain Sᵀ ∂F/∂τ,
which comes out as the identity — the form τ = M ż + C(q̇) z of (2).  (The
damping D z and the disturbance τ_d of (2) are modelling assumptions, not
consequences of the Lagrangian, and are not derived here.)  Trigonometric
terms are reduced with sin² + cos² = 1 polynomial remainders only, which
keeps the derivation at about a second.

:func:`check_eq2_lagrange` compares the result with the paper's M and
C(q̇) z; the paper's formulas are used *only* there, as the defaults.

Examples
--------
>>> from dsclab.symbolic.lagrangian import lagrange_M, lagrange_model
>>> lagrange_M().is_symmetric()
True
>>> lagrange_model().input_gain
Matrix([
[1, 0],
[0, 1]])
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import NamedTuple

import sympy as sp
from sympy.core.function import AppliedUndef
from sympy.physics.mechanics import (LagrangesMethod, Point, ReferenceFrame, RigidBody,
                                     dynamicsymbols, inertia)

from .checking import Finding, Verdict, check, fmt, matrix_identity
from .dynamics import eq2_C, eq2_M
from .symbols import I_c, I_m, I_w, R, d, m_c, m_w, r, x13, x21, x22

__all__ = ["LagrangeModel", "lagrange_model", "lagrange_M", "lagrange_Cz",
           "check_eq2_lagrange"]

#: Names of the generalized coordinates, in the order of the columns of A and rows of S.
COORDINATES = ("x", "y", "theta", "phi_R", "phi_L")


@dataclass(frozen=True)
class LagrangeModel:
    """The result of the derivation, in the symbols of :mod:`dsclab.symbolic.symbols`.

    θ is written ``x13`` and the wheel speeds (φ̇_R, φ̇_L) are ``x21``, ``x22``.

    Parameters
    ----------
    M
        2×2 inertia matrix Sᵀ M̄ S in the wheel speeds.
    Cz
        2×1 Coriolis/centripetal vector C(q̇) z = Sᵀ (M̄ Ṡ z − F|τ=0).
    S
        5×2 admissible-velocity matrix, q̇ = S(q) z, rows ordered as ``coordinates``.
    A
        3×5 constraint matrix, A(q) q̇ = 0: rows no side slip of P0, rolling of
        the right wheel, rolling of the left wheel.
    input_gain
        2×2 matrix Sᵀ ∂F/∂τ multiplying (τ1, τ2) in the projected equations.
    slip
        3×2 velocities of the contact points at q̇ = S z (columns right, left
        wheel; rows along ``B.x``, ``B.y``, ``N.z``): all zero, so the three rows
        of A are the whole rolling-without-slipping condition.
    coordinates
        Names of the generalized coordinates.

    Examples
    --------
    >>> m = lagrange_model()
    >>> m.S.shape, m.A.shape, (m.A * m.S).applyfunc(sp.trigsimp).is_zero_matrix
    ((5, 2), (3, 5), True)
    """

    M: sp.ImmutableMatrix
    Cz: sp.ImmutableMatrix
    S: sp.ImmutableMatrix
    A: sp.ImmutableMatrix
    input_gain: sp.ImmutableMatrix
    slip: sp.ImmutableMatrix
    coordinates: tuple[str, ...] = COORDINATES


class _Geometry(NamedTuple):
    q: sp.Matrix            # generalized coordinates (dynamicsymbols)
    z: sp.Matrix            # independent speeds (dynamicsymbols)
    tau: sp.Matrix          # wheel torques
    N: ReferenceFrame
    B: ReferenceFrame
    bodies: tuple           # platform, right wheel, left wheel
    P0: Point               # axle midpoint
    contacts: tuple         # contact points of the right and left wheel
    forces: list            # (frame, torque) pairs for LagrangesMethod


def _reduce_trig(expr: sp.Expr, angles) -> sp.Expr:
    """Reduce numerator and denominator of ``expr`` modulo sin²a + cos²a − 1.

    A polynomial remainder in sin a, for each angle a: cheaper and more
    predictable than ``trigsimp`` on these rational-in-sin/cos expressions.

    Examples
    --------
    >>> a, b = sp.symbols('a b')
    >>> _reduce_trig(3*sp.sin(a)**2 + 3*sp.cos(a)**2 + sp.sin(a), [a])
    sin(a) + 3
    >>> _reduce_trig(b / (2*sp.sin(a)**2 + 2*sp.cos(a)**2), [a])
    b/2
    """
    def reduce(poly):
        poly = sp.expand(poly)
        for a in angles:
            c, s = sp.Dummy("c"), sp.Dummy("s")
            poly = poly.subs({sp.cos(a): c, sp.sin(a): s})
            if poly.has(s):
                poly = sp.rem(poly, s**2 + c**2 - 1, s)
            poly = sp.expand(poly).subs({c: sp.cos(a), s: sp.sin(a)})
        return poly

    num, den = sp.fraction(sp.together(expr))
    return sp.expand(reduce(num) / reduce(den))


@lru_cache(maxsize=1)
def _geometry() -> _Geometry:
    """Frames, points, bodies and torques of the two-wheeled robot.

    Examples
    --------
    >>> len(_geometry().bodies)
    3
    """
    x, y, th, phi_R, phi_L = dynamicsymbols("x y theta phi_R phi_L")
    z_R, z_L = dynamicsymbols("z_R z_L")
    tau1, tau2 = sp.symbols("tau_1 tau_2", real=True)

    N = ReferenceFrame("N")
    B = N.orientnew("B", "Axis", (th, N.z))              # B.x forward, B.y left
    W_R = B.orientnew("W_R", "Axis", (phi_R, B.y))       # spin about the axle
    W_L = B.orientnew("W_L", "Axis", (phi_L, B.y))

    O = Point("O")
    O.set_vel(N, 0)
    P0 = O.locatenew("P0", x * N.x + y * N.y)
    P0.set_vel(N, P0.pos_from(O).dt(N))
    Pc = P0.locatenew("Pc", d * B.x)
    Pc.v2pt_theory(P0, N, B)
    # The right wheel is on the −B.y side: forward travel of the right wheel
    # then turns the robot to the left, θ̇ > 0 for v1 > v2 as in (1).
    C_R = P0.locatenew("C_R", -R * B.y)
    C_L = P0.locatenew("C_L", R * B.y)
    C_R.v2pt_theory(P0, N, B)
    C_L.v2pt_theory(P0, N, B)
    G_R = C_R.locatenew("G_R", -r * N.z)                 # contact points, on the wheels
    G_L = C_L.locatenew("G_L", -r * N.z)
    G_R.v2pt_theory(C_R, N, W_R)
    G_L.v2pt_theory(C_L, N, W_L)

    # The platform only yaws about N.z, so only its yaw inertia I_c enters T.
    platform = RigidBody("platform", Pc, B, m_c, (inertia(B, 0, 0, I_c), Pc))
    # Each wheel+motor: axisymmetric about its axle W.y (I_w), I_m about any diameter.
    wheel_R = RigidBody("wheel_R", C_R, W_R, m_w, (inertia(W_R, I_m, I_w, I_m), C_R))
    wheel_L = RigidBody("wheel_L", C_L, W_L, m_w, (inertia(W_L, I_m, I_w, I_m), C_L))

    # Motor torques on the wheels about the axle; the stators react on the platform.
    forces = [(W_R, tau1 * B.y), (W_L, tau2 * B.y), (B, -(tau1 + tau2) * B.y)]
    return _Geometry(sp.Matrix([x, y, th, phi_R, phi_L]), sp.Matrix([z_R, z_L]),
                     sp.Matrix([tau1, tau2]), N, B, (platform, wheel_R, wheel_L), P0,
                     (G_R, G_L), forces)


def _to_state_symbols(expr, g: _Geometry):
    """θ(t) → x13, z_R(t) → x21, z_L(t) → x22, factored; fail if a dynamicsymbol is left."""
    th = g.q[2]
    out = sp.ImmutableMatrix(expr).xreplace({g.z[0]: x21, g.z[1]: x22}).subs(th, x13)
    out = out.applyfunc(sp.factor)
    left = out.atoms(AppliedUndef, sp.Derivative)
    if left:
        raise RuntimeError(f"derivation left time-dependent terms: {sorted(map(str, left))}")
    return out


@lru_cache(maxsize=1)
def lagrange_model() -> LagrangeModel:
    """Derive M, C(q̇) z, S(q) and A(q) from the geometry (cached; about 1 s).

    Returns
    -------
    LagrangeModel
        See the module docstring for the method.

    Examples
    --------
    >>> lagrange_model().S[2, :]
    Matrix([[r/(2*R), -r/(2*R)]])
    >>> lagrange_model().A[0, :3]
    Matrix([[-sin(x13), cos(x13), 0]])
    """
    g = _geometry()
    t = dynamicsymbols._t
    q, z = g.q, g.z
    qd = q.diff(t)
    th = q[2]
    N, B = g.N, g.B

    # Kinetic energy of platform and wheels (no potential energy in the plane).
    T = _reduce_trig(sum((b.kinetic_energy(N) for b in g.bodies), sp.S.Zero), q[2:])

    # Constraints, read off the velocities: rolling of each wheel (contact point
    # has no forward velocity) and no side slip of P0.
    G_R, G_L = g.contacts
    cons = sp.Matrix([g.P0.vel(N).dot(B.y), G_R.vel(N).dot(B.x), G_L.vel(N).dot(B.x)])
    A = cons.jacobian(qd).applyfunc(lambda e: sp.factor(_reduce_trig(e, [th])))

    # Admissible velocities: solve A q̇ = 0 for (ẋ, ẏ, θ̇) in terms of z = (φ̇_R, φ̇_L).
    sol = sp.solve(list(A * qd), list(qd[:3]), dict=True)[0]
    qd_of_z = sp.Matrix([sol[v] for v in qd[:3]] + list(qd[3:])).xreplace(
        {qd[3]: z[0], qd[4]: z[1]})
    S = qd_of_z.jacobian(z).applyfunc(lambda e: sp.factor(_reduce_trig(e, [th])))
    on_S = dict(zip(qd, S * z))

    # Unconstrained Lagrange equations M̄ q̈ = F, then the projection on S.
    lm = LagrangesMethod(T, list(q), forcelist=g.forces, frame=N)
    lm.form_lagranges_equations()
    Mbar, F = lm.mass_matrix, lm.forcing
    S_dot = S.diff(t).xreplace(on_S)
    rest = S.T * (Mbar * S_dot * z - F.xreplace(on_S))

    def tidy(e):
        return sp.factor(_reduce_trig(e, [th]))

    M = (S.T * Mbar * S).applyfunc(tidy)
    gain = (-rest.jacobian(g.tau)).applyfunc(tidy)
    Cz = rest.xreplace({g.tau[0]: 0, g.tau[1]: 0}).applyfunc(tidy)
    slip = sp.Matrix.hstack(*[
        sp.Matrix([G.vel(N).xreplace(on_S).dot(e) for e in (B.x, B.y, N.z)])
        for G in (G_R, G_L)]).applyfunc(tidy)

    return LagrangeModel(M=_to_state_symbols(M, g), Cz=_to_state_symbols(Cz, g),
                         S=_to_state_symbols(S, g), A=_to_state_symbols(A, g),
                         input_gain=_to_state_symbols(gain, g),
                         slip=_to_state_symbols(slip, g))


def lagrange_M() -> sp.Matrix:
    """The inertia matrix M of (2), as derived from the Lagrangian (a fresh copy).

    Examples
    --------
    >>> from dsclab.symbolic.symbols import m_w
    >>> lagrange_M()[0, 1].has(m_w)   # the wheel masses cancel from m12
    False
    """
    return sp.Matrix(lagrange_model().M)


def lagrange_Cz() -> sp.Matrix:
    """The Coriolis/centripetal vector C(q̇) z of (2), derived, in x21 = v1, x22 = v2.

    Examples
    --------
    >>> lagrange_Cz()
    Matrix([
    [ d*m_c*r**3*x22*(x21 - x22)/(4*R**2)],
    [-d*m_c*r**3*x21*(x21 - x22)/(4*R**2)]])
    """
    return sp.Matrix(lagrange_model().Cz)


@check("eq2-lagrange",
       claim="M and C(q̇) of (2) (m11, m12, m, I and the Coriolis term) follow from the "
             "Lagrangian of the two-wheeled robot with its no-side-slip and rolling "
             "constraints",
       method="sympy.physics.mechanics: kinetic energy of body and wheels, Lagrange's "
              "equations projected on the admissible velocities; entries compared by "
              "simplification",
       order=2.2)
def check_eq2_lagrange(*, M: sp.Matrix | None = None, Cz: sp.Matrix | None = None) -> Finding:
    """Compare the derived M and C(q̇) z with those of (2).

    C(q̇) as a matrix is not unique (any C' with C' z = C z gives the same
    equations), so only the vector C(q̇) z is compared.  The input gain of the
    projected equations must also be the identity, as (2) writes τ unscaled.

    Parameters
    ----------
    M
        The inertia matrix to check; default (2)'s ``eq2_M()``.
    Cz
        The Coriolis vector to check, in x21, x22; default ``eq2_C() * [x21, x22]``.

    Returns
    -------
    Finding
        ``holds`` when every entry difference simplifies to 0; ``refuted`` with
        a numeric counterexample otherwise.

    Examples
    --------
    >>> check_eq2_lagrange().verdict.value
    'holds'
    >>> check_eq2_lagrange(Cz=2 * lagrange_Cz()).verdict.value
    'refuted'
    """
    M = eq2_M() if M is None else sp.Matrix(M)
    Cz = eq2_C() * sp.Matrix([x21, x22]) if Cz is None else sp.Matrix(Cz)
    model = lagrange_model()
    comparisons = (
        ("M (entries m11 at (1,1), (2,2); m12 at (1,2), (2,1))", model.M, M),
        ("C(q̇) z (both rows)", model.Cz, Cz),
        ("input gain Sᵀ ∂F/∂τ vs the identity of (2)", model.input_gain, sp.eye(2)),
    )
    weakest = None
    for what, derived, claimed in comparisons:
        f = matrix_identity(derived, claimed)
        if f.verdict != Verdict.HOLDS:
            f = Finding(f.verdict, f"derived vs checked {what}: {f.evidence}",
                        counterexample=f.counterexample)
            if f.verdict == Verdict.REFUTED:
                return f
            weakest = weakest or f
    if weakest is not None:
        return weakest
    m11, m12 = model.M[0, 0], model.M[0, 1]
    return Finding(Verdict.HOLDS,
                   "Lagrange's equations of T(platform + 2 wheels), projected on q̇ = S(q) z, "
                   "give M ż + C(q̇) z = τ; matched entry by entry (difference simplifies "
                   f"to 0): m11 = M[1,1] = M[2,2] = {fmt(m11)}, m12 = M[1,2] = M[2,1] = "
                   f"{fmt(m12)}, and C z = [{fmt(model.Cz[0])}, {fmt(model.Cz[1])}]; "
                   "input gain Sᵀ ∂F/∂τ = I")
