"""The DSC closed loop in error coordinates about a straight line: f(e), its exact Jacobian, the operating point.

The reference robot (9) drives straight at constant speed ``v_r``
(ω_r = 0, v̇_r = 0).  The closed loop is not autonomous in the world frame
(the reference pose moves), so it is linearized in **error coordinates**

    e = (S11, S12, S̄13, v1, v2, ia1, ia2, x2f1, x2f2, x3f1, x3f2, â1, â2, â3, â4)

(15 states; 11 when the estimates are frozen).  S1 of (10) is the tracking
error in the robot's frame; the plant (7), (8) does not depend on the
posture and the controller (10)-(27) sees the postures only through S1, so
for constant (v_r, ω_r) the error dynamics ė = f(e) are time invariant and
independent of where the pair of robots is.  The world-frame Jacobian (18
states) has the same eigenvalues plus three zeros (translations and rotation
of the pair: SE(2) invariance; the rotation and the translation along the
path form a Jordan block), which say nothing about tracking; error
coordinates remove them.

f is built from the library's Functions, not restated: a state e is lifted
to a closed-loop state X with the robot at the origin, heading 0, and the
reference pose at x_r = S1 (the inverse of (10) at x13 = 0), X is advanced
by plant (6)-(8) + controller + reference (9), and Ṡ1 = (∂S1/∂X) Ẋ is the
exact derivative of the controller's own S1 output along it.  The Jacobian
A = ∂f/∂e (and B = ∂f/∂τ_d, ∂f/∂(v_r, ω_r)) is CasADi's exact one
(``casadi.jacobian``); :func:`control_linearization` recomputes it by
finite differences (:func:`control.linearize`) of the python-control closed
loop of :mod:`dsclab.design.pcontrol` in world coordinates, projected onto e.

**Operating point.**  Which point :func:`~dsclab.verify.studies.analyze.analyze`
uses (by default the one a run reaches, read from its trace) is the business
of :mod:`dsclab.verify.studies.operating_point`; this module finds the
equilibria.  Exact tracking (S1 = 0) is *not* an equilibrium of
the paper's controller: the σ-modification drives â1 towards 0 unless
v_r S11 = σ1 â1, so at equilibrium S11 = σ1 â1 / v_r > 0 — about 0.013 m
for the paper's gains at v_r = 0.5 m/s (Fig. 2 ends at S11 ≈ 0.012 m).  So
the point used is the equilibrium of f found numerically, wheel speeds
v1 = v2 = v_r / r (the kinematics (6): forward speed r (v1 + v2) / 2),
currents at the value that balances the damping, x2f = x̄2, x3f = x̄3, and

``ahat="states"`` (default)
    â kept as states at their σ-modification equilibrium (found by
    continuation, :func:`find_equilibrium`).  The slowest poles are then
    about −σ_i γ_i (i = 2, 3, 4): −0.005, −2.9e-8 and −3.0e-13 1/s for the
    paper's gains — negative, but the last two are 10⁷ s and 10¹² s time
    constants: the equilibrium values â3 ≈ 7, â4 ≈ 24 are not approached in
    a 60 s run (there â3 ≈ 0.03, â4 ≈ 4e-6).
``ahat=(â1, â2, â3, â4)``
    â frozen at these values (e.g. those at the end of a run: the default
    point of ``analyze``) and left out of e: the equilibrium and poles of the
    11 remaining states (Newton, started from the run's own state when
    :func:`find_equilibrium` is given one).

Examples
--------
>>> from dsclab.design.scenario import Scenario
>>> ed = error_dynamics(Scenario.paper(), ahat=(10.0, 0.0, 0.0, 0.0))
>>> ed.n, ed.labels[:3]
(11, ('S11', 'S12', 'Sbar13'))
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Sequence

import casadi as ca
import numpy as np

from ...design.functions import X_LAYOUT, controller_function, plant_function
from ...design.scenario import Scenario
from ...design.schedule import Schedule, Segment
from ...design.translate import lambdify_casadi
from ...symbolic.reference import eq9_reference
from ...symbolic.symbols import XR, ZR

__all__ = ["ERROR_STATES", "ErrorDynamics", "EquilibriumError", "error_dynamics",
           "find_equilibrium", "control_linearization", "straight_line"]

#: Error-coordinate state labels (the last four only when the estimates are states).
ERROR_STATES = ("S11", "S12", "Sbar13", "v1", "v2", "ia1", "ia2",
                "x2f1", "x2f2", "x3f1", "x3f2", "ahat1", "ahat2", "ahat3", "ahat4")
_N_FAST = 11


class EquilibriumError(RuntimeError):
    """No equilibrium of the error dynamics was found (Newton or the continuation failed).

    Examples
    --------
    >>> issubclass(EquilibriumError, RuntimeError)
    True
    """


def straight_line(v_r: float) -> Schedule:
    """The schedule v_r(t) = ``v_r``, ω_r = 0 (one segment, held after its end: v_r forever).

    Examples
    --------
    >>> straight_line(0.5).evaluate(123.0)
    (0.5, 0.0, 0.0)
    """
    return Schedule((Segment(0.0, 1.0, v_offset=float(v_r)),), hold_last=True)


@lru_cache(maxsize=1)
def _reference_rhs() -> ca.Function:
    """(9) as ``xr_dot(xr[3], zr[3])``, translated from :func:`eq9_reference`."""
    xr, zr = ca.SX.sym("xr", 3), ca.SX.sym("zr", 3)
    rhs = lambdify_casadi(list(XR) + list(ZR), list(eq9_reference()))(
        *[xr[i] for i in range(3)], *[zr[i] for i in range(3)])
    return ca.Function("xr_dot", [xr, zr], [ca.vertcat(*rhs)])


@dataclass(frozen=True, eq=False)
class ErrorDynamics:
    """ė = f(e, zr, τ_d) of the DSC closed loop in error coordinates (see module docstring).

    Attributes
    ----------
    f : casadi.Function
        ``f(e[n], zr[3], tau_d[2]) -> (edot[n], y[2])`` with
        ``zr = (v_r, ω_r, v̇_r)`` and ``y`` = (forward speed, turn rate) of
        the robot.
    jac : casadi.Function
        ``jac(e, zr, tau_d) -> (A[n×n], B_d[n×2], B_r[n×2], C[2×n])``, exact;
        ``B_r`` is ∂f/∂(v_r, ω_r).
    lift : casadi.Function
        ``lift(e) -> X[18]``, the closed-loop state (``X_LAYOUT``) with the
        robot at the origin, heading 0.
    project : casadi.Function
        ``project(X) -> T[n×18]``, ∂e/∂X at X (S1 rows: ∂S1/∂X of (10)).
    labels : tuple of str
        State labels (:data:`ERROR_STATES`, without the estimates if frozen).
    ahat : tuple of float or None
        The frozen estimates, or None when they are states.
    """

    f: ca.Function
    jac: ca.Function
    lift: ca.Function
    project: ca.Function
    labels: tuple
    ahat: tuple | None

    @property
    def n(self) -> int:
        """Number of error states (15, or 11 with frozen estimates)."""
        return len(self.labels)


def error_dynamics(scenario: Scenario, *, ahat: str | Sequence[float] = "states"
                   ) -> ErrorDynamics:
    """Build :class:`ErrorDynamics` for the scenario's physical parameters, gains and adaptation.

    Parameters
    ----------
    scenario
        Physical parameters, gains and ``controller.adaptation``.
    ahat
        ``"states"``, or four values at which the estimates are frozen.

    Raises
    ------
    ValueError
        For a backstepping scenario (only the DSC loop is analysed) or a
        malformed ``ahat``.

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> ed = error_dynamics(Scenario.paper())
    >>> ed.n, ed.f.name_in()
    (15, ['e', 'zr', 'tau_d'])
    >>> ed.lift([0.1, 0.2, 0.3] + [0.0] * 12).full().ravel()[7:10].tolist()   # x_r = S1
    [0.1, 0.2, 0.3]
    """
    if scenario.controller.kind != "dsc":
        raise ValueError(f"analyze linearizes the DSC closed loop; got controller.kind "
                         f"{scenario.controller.kind!r}")
    frozen = None
    if isinstance(ahat, str):
        if ahat != "states":
            raise ValueError(f"ahat: expected 'states' or four numbers, got {ahat!r}")
    else:
        frozen = tuple(float(a) for a in ahat)
        if len(frozen) != 4 or not all(np.isfinite(frozen)):
            raise ValueError(f"ahat: expected four finite numbers, got {ahat!r}")
    n = _N_FAST if frozen else len(ERROR_STATES)
    e = ca.SX.sym("e", n)
    zr = ca.SX.sym("zr", 3)
    tau_d = ca.SX.sym("tau_d", 2)
    xc = ca.vertcat(e[7:11], ca.DM(frozen) if frozen else e[11:15])
    X = ca.vertcat(ca.DM.zeros(3), e[3:7], e[0:3], xc)     # X_LAYOUT: x1, x2, x3, xr, xc

    Xs = ca.SX.sym("X", 18)
    L = X_LAYOUT
    ctrl = controller_function(scenario.controller)
    phys, gains = ca.DM(scenario.physical.vector()), ca.DM(scenario.gains.vector())

    def closed_loop(Xv):
        x1, x2, x3, xr, xcv = Xv[L["x1"]], Xv[L["x2"]], Xv[L["x3"]], Xv[L["xr"]], Xv[10:18]
        out = dict(zip(ctrl.name_out(), ctrl(x1, x2, x3, ca.vertcat(xr, zr), xcv, gains)))
        x1dot, x2dot, x3dot = plant_function()(x1, x2, x3, out["u"], tau_d, phys)
        Xdot = ca.vertcat(x1dot, x2dot, x3dot, _reference_rhs()(xr, zr), out["xc_dot"])
        return Xdot, out["S1"]

    S1_of_X = closed_loop(Xs)[1]
    keep = list(range(3, 7)) + list(range(10, 14)) + ([] if frozen else list(range(14, 18)))
    sel = np.zeros((n - 3, 18))
    sel[np.arange(n - 3), keep] = 1.0
    T = ca.vertcat(ca.jacobian(S1_of_X, Xs), ca.DM(sel))
    project = ca.Function("project", [Xs], [T], ["X"], ["T"])
    Xdot, _ = closed_loop(X)
    edot = ca.mtimes(project(X), Xdot)
    y = ca.vertcat(Xdot[0], Xdot[2])     # forward speed and turn rate (heading 0)
    f = ca.Function("error_dynamics", [e, zr, tau_d], [edot, y], ["e", "zr", "tau_d"],
                    ["edot", "y"])
    jac = ca.Function("error_jacobian", [e, zr, tau_d],
                      [ca.jacobian(edot, e), ca.jacobian(edot, tau_d),
                       ca.jacobian(edot, zr[0:2]), ca.jacobian(y, e)],
                      ["e", "zr", "tau_d"], ["A", "B_d", "B_r", "C"])
    lift = ca.Function("lift", [e], [X], ["e"], ["X"])
    labels = ERROR_STATES[:n]
    return ErrorDynamics(f, jac, lift, project, labels, frozen)


def _newton(fun, jac, z, *, tol, max_iter=60):
    """Damped Newton on fun(z) = 0 (backtracking on ‖fun‖); returns z or None."""
    r = fun(z)
    for _ in range(max_iter):
        if not np.all(np.isfinite(r)):
            return None
        try:
            step = np.linalg.solve(jac(z), r)
        except np.linalg.LinAlgError:
            return None
        norm, lam = np.linalg.norm(r), 1.0
        while lam > 1e-6:
            z_new = z - lam * step
            r_new = fun(z_new)
            if np.all(np.isfinite(r_new)) and np.linalg.norm(r_new) < norm:
                break
            lam /= 2
        else:
            return z if norm <= tol else None
        z, r = z_new, r_new
        small_step = np.abs(lam * step).max() <= 1e-13 * (1.0 + np.abs(z).max())
        if small_step or np.linalg.norm(r) <= tol * 1e-3:
            break
    return z if np.linalg.norm(r) <= tol else None


def find_equilibrium(ed: ErrorDynamics, scenario: Scenario, *, v_r: float,
                     tol: float = 1e-10, start: Sequence[float] | None = None) -> np.ndarray:
    """The equilibrium of ``ed`` on the straight line at ``v_r`` (see module docstring).

    Frozen estimates: damped Newton from S1 = 0, v1 = v2 = v_r / r, zero
    currents, x2f = x2, x3f = 0.  Estimates as states (σ-modification only):
    continuation in an extra leak κ ≥ 0 on the estimates, â̇_i / γ_i − κ â_i = 0
    (the other equations unchanged), from κ = 10⁶ (â ≈ 0) geometrically down to
    κ = 0 (the true â̇ = 0), each step corrected by damped Newton from the
    previous point; the estimate equations are divided by γ_i so that all rows
    are of one scale.  (The leak σ_i is tiny, so the estimates move far for a
    small change of κ near 0: the steps adapt.)

    Parameters
    ----------
    ed
        From :func:`error_dynamics`.
    scenario
        Supplies r (the wheel speed guess) and σ_i, γ_i.
    v_r
        Reference speed (m/s), non-zero.
    tol
        Bound on the 2-norm of the (scaled) residual.
    start
        Frozen estimates only: 11 fast states to start Newton from first (e.g. a
        run's state at the time the estimates were read); the default start
        above is tried when it fails.

    Raises
    ------
    EquilibriumError
        When Newton or the continuation fails, or the adaptation is not σ-modification
        with the estimates as states.

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> s = Scenario.paper()
    >>> ed = error_dynamics(s, ahat=(10.0, 0.0, 0.0, 0.0))
    >>> e = find_equilibrium(ed, s, v_r=0.5)
    >>> [round(float(v), 4) for v in e[3:5]]     # wheel speeds v_r / r
    [3.3333, 3.3333]
    """
    if v_r == 0.0:
        raise EquilibriumError("v_r = 0: a straight line needs a non-zero reference speed")
    zr = np.array([v_r, 0.0, 0.0])
    zero = np.zeros(2)
    w = v_r / scenario.physical.r
    fast0 = np.array([0.0, 0.0, 0.0, w, w, 0.0, 0.0, w, w, 0.0, 0.0])
    g = scenario.gains
    gam = np.array([g.gamma1, g.gamma2, g.gamma3, g.gamma4])
    sig = np.array([g.sigma1, g.sigma2, g.sigma3, g.sigma4])

    def raw(z):
        return np.asarray(ed.f(z, zr, zero)[0], dtype=float).ravel()

    def rawjac(z):
        return np.asarray(ed.jac(z, zr, zero)[0], dtype=float)

    if ed.ahat is not None:
        z = None
        if start is not None:
            guess = np.asarray(start, dtype=float).ravel()
            if guess.shape != fast0.shape or not np.all(np.isfinite(guess)):
                raise ValueError(f"start: expected {fast0.size} finite numbers, got {start!r}")
            z = _newton(raw, rawjac, guess, tol=tol)
        if z is None:
            z = _newton(raw, rawjac, fast0, tol=tol)
        if z is None:
            raise EquilibriumError(f"Newton found no equilibrium with â frozen at {ed.ahat}")
        return z
    if scenario.controller.adaptation != "sigma":
        raise EquilibriumError(
            f"the estimates have an isolated equilibrium only under σ-modification; "
            f"adaptation is {scenario.controller.adaptation!r} (freeze them: ahat=(...))")

    def hom(z, kappa):
        r = raw(z)
        r[11:] = r[11:] / gam - kappa * z[11:]
        return r

    def homjac(z, kappa):
        J = rawjac(z)
        J[11:] = J[11:] / gam[:, None]
        J[11:, 11:] -= kappa * np.eye(4)
        return J

    # start: the fast states with â = 0, then the estimates held near 0 by a large leak
    fast = _newton(lambda q: raw(np.concatenate([q, np.zeros(4)]))[:11],
                   lambda q: rawjac(np.concatenate([q, np.zeros(4)]))[:11, :11], fast0, tol=tol)
    kappa = 1e6
    z = None if fast is None else _newton(
        lambda q: hom(q, kappa), lambda q: homjac(q, kappa),
        np.concatenate([fast, np.zeros(4)]), tol=tol)
    if z is None:
        raise EquilibriumError("Newton failed at the start of the continuation (â = 0)")
    ratio = 0.3
    while kappa > 0.0:
        nxt = kappa * ratio if kappa * ratio > 1e-6 * sig.min() else 0.0
        cand = _newton(lambda q: hom(q, nxt), lambda q: homjac(q, nxt), z, tol=tol, max_iter=30)
        if cand is None:
            ratio = np.sqrt(ratio)
            if ratio > 0.999:
                raise EquilibriumError(f"continuation in the estimates stalled at an extra "
                                       f"leak of {kappa:.3g}")
            continue
        z, kappa, ratio = cand, nxt, max(ratio ** 2, 0.05)
    return z


def control_linearization(scenario: Scenario, ed: ErrorDynamics, e: np.ndarray, *,
                          v_r: float, eps: float = 1e-7, central: bool = True
                          ) -> tuple[np.ndarray, np.ndarray]:
    """A and B_d at ``e`` from :func:`control.linearize` of the python-control closed loop.

    The world-coordinate loop of :func:`dsclab.design.pcontrol.closed_loop_system`
    (straight-line schedule at ``v_r``, compiled CasADi functions inside) is
    linearized by finite differences at the lifted state X = ``ed.lift(e)``
    and projected onto the error coordinates: A_e = T A_X H with T = ∂e/∂X
    and H = ∂X/∂e.  The projection is exact at an equilibrium of e (there the
    terms with the derivative of T along Ẋ vanish: θ̇ = 0 and x_r − x1 is
    constant).

    Parameters
    ----------
    scenario, ed, e
        The loop, its error dynamics and the point (e.g. from :func:`find_equilibrium`).
    v_r
        Reference speed of the straight line (m/s).
    eps
        Finite-difference step.
    central
        :func:`control.linearize` differences forward, with an O(eps) error;
        with ``central`` it is called with ``+eps`` and ``-eps`` and the two
        averaged (central differences, O(eps²)).  The loop is strongly curved
        where the estimates are large (â4 ≈ 24 multiplies a quadratic form of
        the filter rates (x̄3 − x3f)/τ3): at the paper's σ-equilibrium forward
        differences with eps = 1e-6 are off by 5 % of max |A|, central ones
        with eps = 1e-7 by 2e-8.

    Returns
    -------
    A, B_d : numpy.ndarray
        (n × n) and (n × 2).

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> s = Scenario.paper()
    >>> ed = error_dynamics(s, ahat=(10.0, 0.0, 0.0, 0.0))
    >>> e = find_equilibrium(ed, s, v_r=0.5)
    >>> A, B = control_linearization(s, ed, e, v_r=0.5)
    >>> A.shape, B.shape
    ((11, 11), (11, 2))
    """
    import control

    from ...design.pcontrol import closed_loop_system

    cl = closed_loop_system(scenario.replace(reference=straight_line(v_r)), controller="dsc")
    X = np.asarray(ed.lift(e), dtype=float).ravel()
    x = cl.from_layout(X)
    steps = (eps, -eps) if central else (eps,)
    lins = [control.linearize(cl, x, np.zeros(2), eps=h) for h in steps]
    A_pc = sum(np.asarray(lin.A) for lin in lins) / len(lins)
    B_pc = sum(np.asarray(lin.B) for lin in lins) / len(lins)
    perm = cl.layout_order
    A_X, B_X = A_pc[np.ix_(perm, perm)], B_pc[perm]
    T = np.asarray(ed.project(X), dtype=float)
    return T @ A_X @ _lift_jacobian(ed), T @ B_X


def _lift_jacobian(ed: ErrorDynamics) -> np.ndarray:
    e = ca.SX.sym("e", ed.n)
    return np.asarray(ca.Function("H", [e], [ca.jacobian(ed.lift(e), e)])(np.zeros(ed.n)),
                      dtype=float)
