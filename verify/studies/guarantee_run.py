"""The bound of (39) against a run: V(t), V̇(t) and V̇ ≤ −2ζ(V − V_p) + ε along a trace.

V = V1 + V2 of (34), (35) and V_p of (39) (:mod:`dsclab.symbolic.guarantee_bounds`) are
compiled to CasADi (:func:`~dsclab.design.translate.lambdify_casadi`) and evaluated on
the trace's S1, S13, S2, S3, y2 = x2f − x̄2, y3 = x3f − x̄3 and ã = a − â.  V̇ is the
exact chain rule along the run: V written in the closed-loop state X through the
closed-loop Function's outputs, V̇ = ∂V/∂X · Ẋ(t, X, τ_d) + ∂V/∂t, Ẋ from the same
Function with the trace's τ_d.  (A finite difference of V(t) on the trace grid cannot
resolve it: with γ4 = 1e-10, ã4²/(2γ4) ≈ 1e12 changes by less than its rounding error
per step.)  The finite-difference V̇ (numpy.gradient, second order) is kept beside it
as a cross-check.

Examples
--------
>>> m = run_margin(np.array([0.0, 1.0]), V=np.array([2.0, 1.0]), Vp=np.zeros(2),
...                Vdot=np.array([-1.0, 0.5]), zeta=0.5, eps=1.0)
>>> round(m.worst, 6), m.t_worst, m.holds
(-0.5, 1.0, False)
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from ...design.functions import X_LAYOUT, Y_LAYOUT, closed_loop_function
from ...design.scenario import Scenario
from ...design.translate import lambdify_casadi
from ...symbolic import signals as sg
from ...symbolic.dynamics import eq2_m11, eq2_m12
from ...symbolic.guarantee_bounds import eq39_Vp
from ...symbolic.lyapunov import a3, a4, eq34_V1, eq35_V2
from ...symbolic.symbols import (
    GAINS,
    PHYSICAL,
    ahat1,
    ahat2,
    ahat3,
    ahat4,
    m11,
    m12,
    v_r,
)
from ..sim.simulation import parameter_vector
from ..sim.trace import Trace

__all__ = ["RunMargin", "lyapunov_along", "lyapunov_function", "run_margin"]

_ARGS = (sg.S11, sg.S12, sg.S13, sg.S21, sg.S22, sg.S31, sg.S32, sg.y21, sg.y22, sg.y31,
         sg.y32, ahat1, ahat2, ahat3, ahat4, v_r)


@lru_cache(maxsize=1)
def lyapunov_function() -> ca.Function:
    """``V(sig[16], a34[2], phys, gains) -> (V1, V2, Vp)``; sig = S1, S2, S3, y2, y3, â, v_r.

    Examples
    --------
    >>> lyapunov_function().size1_in(0)
    16
    """
    sig = ca.SX.sym("sig", len(_ARGS))
    a34 = ca.SX.sym("a34", 2)
    phys, gains = ca.SX.sym("phys", len(PHYSICAL)), ca.SX.sym("gains", len(GAINS))
    V2 = eq35_V2().subs({m11: eq2_m11(), m12: eq2_m12()})
    syms = [*_ARGS, a3, a4, *PHYSICAL, *GAINS]
    vals = [*ca.vertsplit(sig), a34[0], a34[1], *ca.vertsplit(phys), *ca.vertsplit(gains)]
    out = lambdify_casadi(syms, [eq34_V1(), V2, eq39_Vp()])(*vals)
    return ca.Function("V", [sig, a34, phys, gains], out, ["sig", "a34", "phys", "gains"],
                       ["V1", "V2", "Vp"])


@lru_cache(maxsize=16)
def _along(schedule, options) -> ca.Function:
    """``W(t, X, p, a34, tau_d) -> (V, Vp, V̇)`` through the closed-loop Function."""
    cl = closed_loop_function(schedule, options)
    t = ca.SX.sym("t")
    X = ca.SX.sym("X", cl.size1_in(1))
    p = ca.SX.sym("p", cl.size1_in(2))
    tau = ca.SX.sym("tau_d", 2)
    a34 = ca.SX.sym("a34", 2)
    Xdot, Y = cl(t, X, p, tau)
    L, M = X_LAYOUT, Y_LAYOUT
    S1, S13, S2, S3 = Y[M["S1"]], Y[M["S13"]], Y[M["S2"]], Y[M["S3"]]
    y2 = X[L["x2f"]] - Y[M["xbar2"]]
    y3 = X[L["x3f"]] - Y[M["xbar3"]]
    sig = ca.vertcat(S1[0], S1[1], S13, S2, S3, y2, y3, X[L["ahat"]], Y[M["zr"]][0])
    nphys = len(PHYSICAL)
    V1, V2, Vp = lyapunov_function()(sig, a34, p[:nphys], p[nphys:])
    V = V1 + V2
    Vdot = ca.jtimes(V, X, Xdot) + ca.jacobian(V, t)
    return ca.Function("V_along", [t, X, p, a34, tau], [V, Vp, Vdot])


def lyapunov_along(scenario: Scenario, trace: Trace) -> dict[str, np.ndarray]:
    """V, V_p, V̇ (chain rule) and V̇ (finite differences) on the trace's grid.

    Examples
    --------
    >>> callable(lyapunov_along)
    True
    """
    from .theorem1 import unknown_constants
    c = list(unknown_constants(scenario).values())
    f = _along(scenario.reference, scenario.controller)
    n = trace.n
    X = np.vstack([trace.x1, trace.x2, trace.x3, trace.ref[:3], trace.x2f, trace.x3f,
                   trace.ahat])
    p = parameter_vector(scenario)
    fm = f.map(n)
    V, Vp, Vdot = (np.asarray(v, dtype=float).ravel() for v in
                   fm(trace.t[None, :], X, np.tile(p[:, None], (1, n)),
                      np.tile(np.array(c[2:4])[:, None], (1, n)), trace.tau_d))
    fd = np.gradient(V, trace.t, edge_order=2) if n >= 3 else np.full(n, np.nan)
    return {"t": trace.t, "V": V, "Vp": Vp, "Vdot": Vdot, "Vdot_fd": fd}


@dataclass(frozen=True)
class RunMargin:
    """V̇ ≤ −2ζ(V − V_p) + ε along a run: the margin rhs − V̇ and its worst value.

    Attributes
    ----------
    worst
        min over the run of −2ζ(V − V_p) + ε − V̇ (negative: the inequality fails there).
    t_worst
        Where.
    holds
        ``worst ≥ −atol``.
    share_violated
        Fraction of samples with a margin below −atol.
    atol
        The tolerance.
    """

    worst: float
    t_worst: float
    holds: bool
    share_violated: float
    atol: float
    margin: np.ndarray

    def to_dict(self) -> dict:
        return {"worst": self.worst, "t_worst": self.t_worst, "holds": self.holds,
                "share_violated": self.share_violated, "atol": self.atol}


def run_margin(t, *, V, Vp, Vdot, zeta: float, eps: float, atol: float = 1e-9) -> RunMargin:
    """The margin of V̇ ≤ −2ζ(V − V_p) + ε at each sample, its minimum and where.

    Examples
    --------
    >>> m = run_margin(np.arange(3.0), V=np.ones(3), Vp=np.zeros(3), Vdot=-np.ones(3),
    ...                zeta=0.1, eps=0.0)
    >>> m.holds, round(m.worst, 6)
    (True, 0.8)
    """
    t, V, Vp, Vdot = (np.asarray(x, dtype=float) for x in (t, V, Vp, Vdot))
    margin = -2.0 * zeta * (V - Vp) + eps - Vdot
    ok = np.isfinite(margin)
    if not ok.any():
        return RunMargin(float("nan"), float("nan"), False, 1.0, atol, margin)
    i = int(np.nanargmin(np.where(ok, margin, np.inf)))
    worst = float(margin[i])
    share = float(np.mean(~ok | (margin < -atol)))
    return RunMargin(worst, float(t[i]), bool(worst >= -atol and ok.all()), share, atol, margin)
