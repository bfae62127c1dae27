"""p1 = sup‖Ξ1‖ on A1 and p2 = sup‖Ξ2‖ on A2 (after (38)), by multi-start IPOPT.

Ξ1 = −dx̄2/dt is :func:`~dsclab.symbolic.boundary_layer.eq30_Xi1` (in S1, S2, y2, â1,
â2 and the reference v_r, ω_r, v̇_r, ω̇_r, v̈_r).  Ξ2 = −dx̄3/dt is
:func:`~dsclab.symbolic.boundary_layer.eq31_Xi2` with its rates filled in along the
closed loop, each from the symbolic layer: x2 = S2 + y2 + x̄2 and x3 = S3 + y3 + x̄3
(:func:`~dsclab.symbolic.closed_loop.state_in_errors`), ẋ2f and â̇3 from the chain
(:func:`~dsclab.symbolic.closed_loop.controller_rates`), ẋ2 from the plant (7)
(:func:`~dsclab.symbolic.closed_loop.closed_loop_rates`, τ_d inside
Assumption 1's box |τ_di| ≤ d_mi), Ṡ2 by the chain rule of the chain's (17) and
ẍ2f = d/dt of the filter (16) with dx̄2/dt = −Ξ1.  The pieces are translated to
CasADi by :func:`~dsclab.design.translate.lambdify_casadi` and composed there.

The sets: A1 = {(1/r)(S11² + S12²) + (R/r)S13² + S2ᵀ(M⁻¹NK_T)⁻¹S2 + ‖y2‖² + ã1²/γ1 + ã2²/γ2
≤ 2μ} (9 variables) and A2 as corrected by check ``eq39-sets`` (S2, not S3, in the
(M⁻¹NK_T)⁻¹ form; plus S3ᵀL_aS3, ‖y3‖², ã3²/γ3: 14 variables).  Each is the image of
the unit ball under z = √(2μ) Q^(−1/2) w, so IPOPT works on ‖w‖² ≤ 1.  The reference
values range over the box spanned by their values on a time grid of the run (a box
contains every time's values, so its sup is ≥ the sup over the run).  What IPOPT finds
is a point of the set: its ‖Ξ‖ is a numeric *lower* bound on the sup.

Examples
--------
>>> from dsclab.design.scenario import Scenario
>>> b = reference_box(Scenario.paper())
>>> [round(float(x), 3) for x in b[1][:2]]     # max v_r, max ω_r over the run
[0.5, 0.1]
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np
import sympy as sp

from ...design.functions import reference_derivatives
from ...design.scenario import Scenario
from ...design.translate import lambdify_casadi
from ...symbolic import signals as sg
from ...symbolic.boundary_layer import eq30_Xi1, eq31_Xi2, xbar2_explicit
from ...symbolic.closed_loop import (
    chain_map,
    closed_loop_rates,
    controller_rates,
    state_in_errors,
    total_derivative,
)
from ...symbolic.dynamics import eq2_m11, eq2_m12
from ...symbolic.lyapunov import plant_P
from ...symbolic.symbols import (
    GAINS,
    PHYSICAL,
    ahat1,
    ahat2,
    ahat3,
    m11,
    m12,
    omega_r,
    omegadot_r,
    tau_d1,
    tau_d2,
    v_r,
    vddot_r,
    vdot_r,
    x2f1,
    x2f2,
    x21,
    x22,
    x31,
    x32,
)

__all__ = ["REF_NAMES", "PBound", "reference_box", "set_matrix", "sup_xi", "xi_functions"]

#: The reference quantities Ξ1, Ξ2 depend on, in the order of the box.
REF = (v_r, omega_r, vdot_r, omegadot_r, vddot_r)
REF_NAMES = tuple(s.name for s in REF)
_S1 = (sg.S11, sg.S12, sg.S13)
_S2 = (sg.S21, sg.S22)
_S3 = (sg.S31, sg.S32)
_Y2 = (sg.y21, sg.y22)
_Y3 = (sg.y31, sg.y32)
#: Variables of A1 and of A2 (â in place of ã: ã = a − â).
A1_VARS = _S1 + _S2 + _Y2 + (ahat1, ahat2)
A2_VARS = _S1 + _S2 + _S3 + _Y2 + _Y3 + (ahat1, ahat2, ahat3)


def _dot(s: sp.Symbol) -> sp.Symbol:
    """The rate symbol eq31_Xi2 writes for ``s`` (``<name>_dot``, real)."""
    return sp.Symbol(f"{s.name}_dot", real=True)


@lru_cache(maxsize=1)
def xi_functions() -> tuple[ca.Function, ca.Function]:
    """``Xi1(z[9], ref[5], phys, gains)`` and ``Xi2(z[14], ref[5], tau_d[2], phys, gains)``.

    ``z`` are the variables of A1 (S1, S2, y2, â1, â2) and of A2 (S1, S2, S3, y2, y3,
    â1..â3); ``ref`` = (v_r, ω_r, v̇_r, ω̇_r, v̈_r).

    Examples
    --------
    >>> f1, f2 = xi_functions()
    >>> f1.size1_out(0), f2.size1_out(0), f2.size1_in(0)
    (2, 2, 14)
    """
    z = ca.SX.sym("z", len(A2_VARS))
    ref = ca.SX.sym("ref", len(REF))
    tau = ca.SX.sym("tau_d", 2)
    phys = ca.SX.sym("phys", len(PHYSICAL))
    gains = ca.SX.sym("gains", len(GAINS))
    env = {**dict(zip(A2_VARS, ca.vertsplit(z))), **dict(zip(REF, ca.vertsplit(ref))),
           tau_d1: tau[0], tau_d2: tau[1], **dict(zip(PHYSICAL, ca.vertsplit(phys))),
           **dict(zip(GAINS, ca.vertsplit(gains)))}

    def num(exprs):
        exprs = [sp.sympify(e) for e in exprs]
        syms = sorted(set().union(*(e.free_symbols for e in exprs)), key=lambda s: s.name)
        missing = [s for s in syms if s not in env]
        if missing:
            raise ValueError(f"unbound symbols {missing} in a Ξ piece")
        return lambdify_casadi(syms, exprs)(*[env[s] for s in syms])

    xb2 = num(list(xbar2_explicit()))
    env.update({sg.xbar21: xb2[0], sg.xbar22: xb2[1]})
    st = state_in_errors()
    env.update(zip((x21, x22, x2f1, x2f2), num([st[x21], st[x22], st[x2f1], st[x2f2]])))
    rc = controller_rates()
    x2fd = num([rc[x2f1], rc[x2f2]])            # (16): (x̄2 − x2f)/τ2 = −y2/τ2
    env.update({sg.x2fdot1: x2fd[0], sg.x2fdot2: x2fd[1]})
    Xi1 = ca.vertcat(*num(list(eq30_Xi1())))
    # x̄3 of the chain (21) → x3 = S3 + y3 + x̄3
    cm = chain_map()
    xb3 = num([cm[sg.xbar31], cm[sg.xbar32]])
    env.update({sg.xbar31: xb3[0], sg.xbar32: xb3[1]})
    env.update(zip((x31, x32), num([st[x31], st[x32]])))
    plant = closed_loop_rates(control=False, m11=m11, m12=m12)
    env.update(zip((m11, m12), num([eq2_m11(), eq2_m12()])))
    x2dot = num([plant[x21], plant[x22]])
    # the filter's rate differentiated: dx̄2/dt = −Ξ1, dx2f/dt = ẋ2f
    rates = {sg.xbar21: -Xi1[0], sg.xbar22: -Xi1[1], x2f1: x2fd[0], x2f2: x2fd[1]}
    x2fdd = []
    for x in (x2f1, x2f2):
        d = [sp.diff(rc[x], s) for s in rates]
        x2fdd.append(sum((di * v for di, v in zip(num(d), rates.values())), ca.SX(0)))
    S2rate = total_derivative(sp.Matrix([cm[sg.S21], cm[sg.S22]]),
                              {x21: _dot(x21), x22: _dot(x22), x2f1: sg.x2fdot1,
                               x2f2: sg.x2fdot2})
    env.update({_dot(x21): x2dot[0], _dot(x22): x2dot[1],
                _dot(sg.x2fdot1): x2fdd[0], _dot(sg.x2fdot2): x2fdd[1]})
    env.update(zip((_dot(sg.S21), _dot(sg.S22)), num(list(S2rate))))
    env[_dot(ahat3)] = num([cm[sg.ahat3dot]])[0]
    Xi2 = ca.vertcat(*num(list(eq31_Xi2())))
    z1 = ca.SX.sym("z1", len(A1_VARS))
    # A1's variables sit at their places in A2's order; the rest do not enter Ξ1
    idx = [A2_VARS.index(v) for v in A1_VARS]
    zfull = ca.SX.zeros(len(A2_VARS))
    for i, j in enumerate(idx):
        zfull[j] = z1[i]
    f1 = ca.Function("Xi1", [z, ref, phys, gains], [Xi1])
    f1 = ca.Function("Xi1", [z1, ref, phys, gains], [f1(zfull, ref, phys, gains)],
                     ["z", "ref", "phys", "gains"], ["Xi1"])
    f2 = ca.Function("Xi2", [z, ref, tau, phys, gains], [Xi2],
                     ["z", "ref", "tau_d", "phys", "gains"], ["Xi2"])
    return f1, f2


@lru_cache(maxsize=1)
def _plant_P():
    return sp.lambdify(list(PHYSICAL), plant_P().subs({m11: eq2_m11(), m12: eq2_m12()}).tolist(),
                       modules="math")


def set_matrix(scenario: Scenario, which: int) -> np.ndarray:
    """Q of A_which = {zᵀQz ≤ 2μ} (z: the set's variables with ã in place of â).

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> set_matrix(Scenario.paper(), 1).shape, set_matrix(Scenario.paper(), 2).shape
    ((9, 9), (14, 14))
    """
    P = scenario.physical
    G = scenario.gains
    Pm = np.asarray(_plant_P()(*(float(x) for x in P.vector())), dtype=float)
    S1 = np.diag([1 / P.r, 1 / P.r, P.R / P.r])
    if which == 1:
        blocks = [S1, Pm, np.eye(2), np.diag([1 / G.gamma1, 1 / G.gamma2])]
    else:
        blocks = [S1, Pm, np.diag([P.la1, P.la2]), np.eye(4),
                  np.diag([1 / G.gamma1, 1 / G.gamma2, 1 / G.gamma3])]
    n = sum(b.shape[0] for b in blocks)
    Q = np.zeros((n, n))
    i = 0
    for b in blocks:
        k = b.shape[0]
        Q[i:i + k, i:i + k] = b
        i += k
    return 0.5 * (Q + Q.T)


def reference_box(scenario: Scenario, *, n: int = 4001) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) of (v_r, ω_r, v̇_r, ω̇_r, v̈_r) on a grid of ``n`` times over the run.

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> lo, hi = reference_box(Scenario.paper())
    >>> bool(lo[0] <= 0.0 < hi[0])
    True
    """
    t = np.linspace(0.0, scenario.simulation.duration, n)
    low = np.array([scenario.reference.evaluate(float(x)) for x in t]).T       # v, ω, v̇
    hi_f = reference_derivatives(scenario.reference).map(n)
    high = np.asarray(hi_f(t[None, :]), dtype=float)                         # ω̇, v̈, ω̈, v⃛
    vals = np.vstack([low, high[:2]])
    return vals.min(axis=1), vals.max(axis=1)


@dataclass(frozen=True)
class PBound:
    """A numeric lower bound on sup‖Ξ_i‖ over A_i.

    Attributes
    ----------
    which
        1 or 2.
    value
        The best ‖Ξ_i‖ found (``inf`` when Ξ1 is unbounded on A_i: μ ≥ μ*).
    method
        How it was found, in words.
    starts, seed
        IPOPT starts and the seed of their start points.
    argmax
        The maximizing point (variable name → value), empty when ``value`` is inf.
    reason
        Why the value is inf, else "".
    """

    which: int
    value: float
    method: str
    starts: int
    seed: int
    argmax: dict
    reason: str = ""

    def describe(self) -> str:
        """``p1 ≥ X (numeric lower bound on the sup: best of N IPOPT starts)``."""
        if math.isinf(self.value):
            return f"p{self.which} = ∞ (unbounded: {self.reason})"
        return (f"p{self.which} ≥ {self.value:.4g} (numeric lower bound on the sup: best of "
                f"{self.starts} IPOPT starts, seed {self.seed})")

    def to_dict(self) -> dict:
        return {"which": self.which, "value": None if math.isinf(self.value) else self.value,
                "unbounded": math.isinf(self.value), "method": self.method,
                "starts": self.starts, "seed": self.seed, "argmax": dict(self.argmax),
                "reason": self.reason}


@lru_cache(maxsize=4)
def _solver(which: int):
    """IPOPT maximizing ‖Ξ_which‖² over w ∈ unit ball, box parameters s, q ∈ [0,1]×[−1,1]."""
    f1, f2 = xi_functions()
    n = len(A1_VARS) if which == 1 else len(A2_VARS)
    w = ca.SX.sym("w", n)
    s = ca.SX.sym("s", len(REF))
    q = ca.SX.sym("q", 2)
    T = ca.SX.sym("T", n, n)               # √(2μ) Q^(−1/2)
    a = ca.SX.sym("a", n)                  # offset: â = a − ã on the ã rows, 0 elsewhere
    sign = ca.SX.sym("sign", n)            # −1 on the ã rows (â = a − ã), +1 elsewhere
    lo, hi = ca.SX.sym("lo", len(REF)), ca.SX.sym("hi", len(REF))
    dm = ca.SX.sym("dm", 2)
    phys, gains = ca.SX.sym("phys", len(PHYSICAL)), ca.SX.sym("gains", len(GAINS))
    z = a + sign * ca.mtimes(T, w)
    ref = lo + (hi - lo) * s
    xi = f1(z, ref, phys, gains) if which == 1 else f2(z, ref, dm * q, phys, gains)
    x = ca.vertcat(w, s, q)
    p = ca.vertcat(ca.vec(T), a, sign, lo, hi, dm, phys, gains)
    n2 = ca.sumsqr(xi)
    obj = -ca.log(1e-30 + n2)            # same maximizer as ‖Ξ‖², scaled for IPOPT
    nlp = {"x": x, "p": p, "f": obj, "g": ca.sumsqr(w)}
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
            "show_eval_warnings": False,
            "ipopt.max_iter": 300, "ipopt.tol": 1e-8,
            "ipopt.hessian_approximation": "limited-memory"}
    solver = ca.nlpsol(f"sup_xi{which}", "ipopt", nlp, opts)
    value = ca.Function("xi_norm2", [x, p], [n2])
    return solver, value, n


def sup_xi(scenario: Scenario, which: int, *, mu: float, mu_star: float, starts: int = 8,
           seed: int = 0) -> PBound:
    """Numeric lower bound on sup‖Ξ_which‖ over A_which at level ``mu``.

    For ``mu ≥ mu_star`` the set meets the zero set of h2's denominator (check
    ``eq38-p1p2``): Ξ1 (and Ξ2, which contains it) is unbounded there, no optimization.

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> sup_xi(Scenario.paper(), 1, mu=2.0, mu_star=1.48).describe()[:8]
    'p1 = ∞ ('
    """
    if not mu > 0:
        raise ValueError(f"mu must be > 0, got {mu!r}")
    if mu >= mu_star:
        return PBound(which, math.inf, "none (unbounded)", 0, seed, {},
                      f"μ = {mu:.4g} ≥ μ* = {mu_star:.4g}: A{which} meets the zero set of h2's "
                      "denominator (eq38-p1p2), so Ξ1 is unbounded on it")
    solver, value, n = _solver(which)
    Q = set_matrix(scenario, which)
    lam, U = np.linalg.eigh(Q)
    T = math.sqrt(2 * mu) * (U / np.sqrt(lam)) @ U.T
    names = A1_VARS if which == 1 else A2_VARS
    from .theorem1 import unknown_constants
    consts = list(unknown_constants(scenario).values())
    amap = {ahat1: consts[0], ahat2: consts[1], ahat3: consts[2]}
    a = np.array([amap.get(v, 0.0) for v in names])
    sign = np.array([-1.0 if v in amap else 1.0 for v in names])
    lo, hi = reference_box(scenario)
    dm = np.array([scenario.physical.dm1, scenario.physical.dm2], dtype=float)
    p = np.concatenate([T.ravel(order="F"), a, sign, lo, hi, dm,
                        np.asarray(scenario.physical.vector(), float),
                        np.asarray(scenario.gains.vector(), float)])
    rng = np.random.default_rng(seed)
    lbx = np.concatenate([-np.ones(n), np.zeros(len(REF)), -np.ones(2)])
    ubx = np.concatenate([np.ones(n), np.ones(len(REF)), np.ones(2)])
    best, best_x = -math.inf, None
    for _ in range(starts):
        d = rng.normal(size=n)
        w0 = d / np.linalg.norm(d) * rng.uniform() ** (1 / n)
        x0 = np.concatenate([w0, rng.uniform(size=len(REF)), rng.uniform(-1, 1, size=2)])
        for x in (x0,):
            v0 = float(value(x, p))
            if math.isfinite(v0) and v0 > best:
                best, best_x = v0, x
        sol = solver(x0=x0, p=p, lbx=lbx, ubx=ubx, lbg=-np.inf, ubg=1.0)
        x = np.asarray(sol["x"], dtype=float).ravel()
        x[:n] /= max(1.0, float(np.linalg.norm(x[:n])))    # IPOPT's constraint tolerance
        x[n:] = np.clip(x[n:], lbx[n:], ubx[n:])
        v = float(value(x, p))
        if math.isfinite(v) and v > best:
            best, best_x = v, x
    if best_x is None:
        raise ValueError(f"mu = {mu!r}: no start gave a finite ‖Ξ{which}‖ on A{which} (a set of "
                         f"radius √(2μ) = {math.sqrt(2 * mu):.3g} loses every digit in floating "
                         "point)")
    w = best_x[:n]
    z = a + sign * (T @ w)
    arg = {v.name: float(x) for v, x in zip(names, z)}
    arg.update({k: float(lo[i] + (hi[i] - lo[i]) * best_x[n + i]) for i, k in enumerate(REF_NAMES)})
    if which == 2:
        arg.update({"tau_d1": float(dm[0] * best_x[-2]), "tau_d2": float(dm[1] * best_x[-1])})
    method = (f"IPOPT (CasADi nlpsol, limited-memory Hessian) maximizing ‖Ξ{which}‖² over "
              f"A{which} = √(2μ)Q^(-1/2)·(unit ball), the reference in its box over the run"
              + (", τ_d in Assumption 1's box |τ_di| ≤ d_mi" if which == 2 else "")
              + f"; best of {starts} seeded starts (seed {seed})")
    return PBound(which, math.sqrt(max(best, 0.0)), method, starts, seed, arg)
