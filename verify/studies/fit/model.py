"""The fit's rollout: the closed loop sampled at the figures' times, with exact forward sensitivities.

A least-squares fit of the simulated curves to the digitized ones needs the
residuals *and* their Jacobian with respect to every fitted constant.  The
residuals are few per parameter (about 1 200 against 15 to 30 parameters), so
forward mode is the right direction: the state X and its sensitivity
S = ∂X/∂θ are integrated together, one step at a time, by the forward
directional derivative (``casadi.jtimes``) of the *same* step Function the
simulator compiles (:func:`~dsclab.verify.sim.rollout.rk4_step` or
:func:`~dsclab.verify.sim.rollout.euler_step` of
:func:`~dsclab.design.functions.closed_loop_function`).  :data:`DIRECTIONS`
sensitivity columns travel per pass; more parameters take more passes.

The trajectory stays on the simulator's fixed grid t_k = k·h, with the
disturbance τ_d(t_k) held over step k exactly as in
:func:`~dsclab.verify.sim.simulation.simulate`.  A sample at a time s that is not
on the grid (a figure time shifted by the fitted time offset) is the linear
interpolation between the grid points around it, as
:func:`~dsclab.verify.studies.paper_data.compare` reads a trace.  The path of Fig. 2(a) is
sampled on the grid every :data:`PATH_EVERY` seconds.

Runs advance between events with compiled chunks of 2^i steps
(:data:`CHUNK_POWERS`), so any gap costs at most 11 calls.

Examples
--------
>>> import numpy as np
>>> from dsclab.design.scenario import Scenario
>>> from dsclab.design.initial import initial_state
>>> from dsclab.verify.sim.simulation import parameter_vector
>>> s = Scenario.load('paper-noise-free')
>>> m = SampledModel.build(s.reference, s.controller, method='rk4')
>>> x0, q = initial_state(s), np.r_[parameter_vector(s), 1e-3]
>>> run = m.run(x0, q, np.zeros((2, 2001)), h=1e-3, sample_times=np.array([0.5, 1.0]),
...             horizon=2.0)
>>> run.values.shape, run.xy.shape
((2, 9), (2, 21))
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from ....design.compile import compiled
from ....design.functions import N_P, N_X, X_LAYOUT, Y_LAYOUT, closed_loop_function
from ...sim.rollout import euler_step, rk4_step

__all__ = ["SampledModel", "SampledRun", "SIGNALS", "DIRECTIONS", "PATH_EVERY", "CHUNK_POWERS",
           "METHODS"]

#: Sensitivity columns integrated per pass (one pass re-integrates the state too).
DIRECTIONS = 8
#: Seconds between the grid samples of the x–y path.
PATH_EVERY = 0.1
#: Compiled chunks of 2**i steps, i in this range.
CHUNK_POWERS = range(0, 11)
#: Fixed-step methods the fit can differentiate (the simulator's integrators of the same name).
METHODS = ("rk4", "euler")

#: Sampled signals, in column order: (name, block, row in X or Y).  The names are the
#: digitized columns of :mod:`dsclab.verify.studies.paper_data`.
SIGNALS = (
    ("S11_dsc", "Y", Y_LAYOUT["S1"].start), ("S12_dsc", "Y", Y_LAYOUT["S1"].start + 1),
    ("S13_dsc", "Y", Y_LAYOUT["S1"].start + 2),
    ("u1", "Y", Y_LAYOUT["u"].start), ("u2", "Y", Y_LAYOUT["u"].start + 1),
    ("a1hat", "X", X_LAYOUT["ahat"].start), ("a2hat", "X", X_LAYOUT["ahat"].start + 1),
    ("a3hat", "X", X_LAYOUT["ahat"].start + 2), ("a4hat", "X", X_LAYOUT["ahat"].start + 3),
)

_NA = N_X + 1            # the state and the time t
_NQ = N_P + 1            # (phys, gains, h)


@dataclass(frozen=True)
class SampledRun:
    """Signals at the sample times and the path, with their sensitivities.

    Attributes
    ----------
    values : ndarray, shape (n_samples, 9)
        :data:`SIGNALS` at the sample times.
    grad : ndarray, shape (n_samples, 9, n_theta), or None
        ∂values/∂θ (None when no sensitivities were asked).
    xy : ndarray, shape (2, n_path)
        x, y on the grid every :data:`PATH_EVERY` s from 0.
    dxy : ndarray, shape (2, n_path, n_theta), or None
        ∂xy/∂θ.
    finite : bool
        Whether every state stayed finite (a diverged run has NaN).
    """

    values: np.ndarray
    grad: np.ndarray | None
    xy: np.ndarray
    dxy: np.ndarray | None
    finite: bool


def _step_function(schedule, controller, method: str) -> ca.Function:
    f = closed_loop_function(schedule, controller)
    return (rk4_step if method == "rk4" else euler_step)(f)


@lru_cache(maxsize=4)
def _library(schedule, controller, method: str):
    if method not in METHODS:
        raise ValueError(f"method: expected one of {METHODS}, got {method!r}")
    step = _step_function(schedule, controller, method)
    f = closed_loop_function(schedule, controller)
    B = DIRECTIONS
    X, t = ca.SX.sym("X", N_X), ca.SX.sym("t")
    q, tau = ca.SX.sym("q", _NQ), ca.SX.sym("tau", 2)
    S, Q = ca.SX.sym("S", _NA, B), ca.SX.sym("Q", _NQ, B)
    Xn, _ = step(X, q, ca.vertcat(t, tau))
    xa_next = ca.vertcat(Xn, t + q[-1])
    z, dz = ca.vertcat(X, t, q), ca.vertcat(S, Q)
    dxa = ca.jtimes(xa_next, z, dz)
    Za = ca.vertcat(X, t, ca.vec(S))
    nom = ca.Function("fit_nom", [ca.vertcat(X, t), q, tau], [xa_next], {"cse": True})
    sens = ca.Function("fit_sens", [Za, q, ca.vec(Q), tau], [ca.vertcat(xa_next, ca.vec(dxa))],
                       {"cse": True})
    Y = f(t, X, q[:N_P], ca.DM.zeros(2))[1]
    out_nom = ca.Function("fit_out_nom", [ca.vertcat(X, t), q], [Y], {"cse": True})
    out_sens = ca.Function("fit_out_sens", [Za, q, ca.vec(Q)], [Y, ca.jtimes(Y, z, dz)],
                           {"cse": True})
    functions = [out_nom, out_sens]
    for i in CHUNK_POWERS:
        n = 2 ** i
        x0, qm = ca.MX.sym("x0", _NA), ca.MX.sym("q", _NQ)
        T = ca.MX.sym("T", 2, n)
        xs = nom.mapaccum("steps", n)(x0, ca.repmat(qm, 1, n), T)
        functions.append(ca.Function(f"fit_nom{n}", [x0, qm, T], [xs[:, -1]]))
        z0, Qm = ca.MX.sym("z0", _NA * (1 + B)), ca.MX.sym("Q", _NQ * B)
        zs = sens.mapaccum("steps", n)(z0, ca.repmat(qm, 1, n), ca.repmat(Qm, 1, n), T)
        functions.append(ca.Function(f"fit_sens{n}", [z0, qm, Qm, T], [zs[:, -1]]))
    tag = f"fit_{method}" + ("" if controller is None or controller.kind == "dsc"
                             else f"_{controller.kind}")
    return compiled(functions, tag=tag)


class _Fast:
    """A CasADi Function called through its zero-copy buffer (about 3 µs a call instead of
    about 130 µs through the Python binding's conversions); the outputs are reused
    arrays, so a caller that keeps one copies it."""

    def __init__(self, f: ca.Function):
        self.buf, self.eval = f.buffer()
        self.outs = [np.zeros(f.nnz_out(i)) for i in range(f.n_out())]
        for i, o in enumerate(self.outs):
            self.buf.set_res(i, memoryview(o))
        self._nnz = [f.nnz_in(i) for i in range(f.n_in())]
        self._keep: dict = {}          # the buffer only points at the arrays: keep them alive

    def __call__(self, *args):
        for i, a in enumerate(args):
            a = np.ascontiguousarray(a, dtype=float)
            if a.size != self._nnz[i]:
                raise ValueError(f"argument {i}: {a.size} numbers, expected {self._nnz[i]}")
            self._keep[i] = a
            self.buf.set_arg(i, memoryview(a))
        self.eval()
        return self.outs


@dataclass(frozen=True)
class SampledModel:
    """Compiled nominal and sensitivity chunks of one schedule, controller and method.

    Build with :meth:`build` (cached per process; the library is cached on disk).
    """

    method: str
    lib: object

    @classmethod
    def build(cls, schedule, controller=None, *, method: str = "rk4") -> "SampledModel":
        """The model of ``schedule`` under ``controller`` integrated by ``method``."""
        return cls(method, _library(schedule, controller, method))

    def _advance(self, z, q, Qv, tauT, k0: int, n: int, sens: bool):
        """``n`` grid steps from step index ``k0`` (``tauT`` is τ_d transposed, C order)."""
        k = k0
        for i in reversed(CHUNK_POWERS):
            size = 2 ** i
            while n >= size:
                T = tauT[k:k + size]
                if sens:
                    z = self._fast(f"fit_sens{size}")(z, q, Qv, T)[0].copy()
                else:
                    z = self._fast(f"fit_nom{size}")(z, q, T)[0].copy()
                k += size
                n -= size
        return z

    def _fast(self, name: str) -> "_Fast":
        cache = self.__dict__.setdefault("_fast_cache", {})
        if name not in cache:
            cache[name] = _Fast(self.lib[name])
        return cache[name]

    def run(self, x0, q, tau, *, h: float, sample_times, horizon: float, Qx=None, Qq=None,
            offset_column: int | None = None) -> SampledRun:
        """Integrate from X(0) = ``x0`` and sample.

        A sample at a time s between grid points t_m ≤ s < t_m+1 is the linear
        interpolation of the signals at t_m and t_m+1, exactly what
        :func:`~dsclab.verify.studies.paper_data.compare` does with a trace; its
        derivative with respect to the time offset is the slope between them.

        Parameters
        ----------
        x0 : array (18,)
            Initial closed-loop state.
        q : array (40,)
            (phys, gains, h); ``q[-1]`` must equal ``h``.
        tau : array (2, n)
            τ_d at the grid times k·h (at least every step that runs).
        h : float
            The grid step.
        sample_times : array
            Simulation times of the samples (increasing, ≥ 0).
        horizon : float
            Path samples run to this time.
        Qx, Qq : arrays (18, n_theta), (40, n_theta), optional
            ∂X(0)/∂θ and ∂q/∂θ; with them, the sensitivities are returned.
        offset_column : int, optional
            The θ column that shifts every sample time by +1 (a time offset).
        """
        q = np.asarray(q, float)
        sample_times = np.asarray(sample_times, float)
        sens = Qx is not None
        n_theta = Qx.shape[1] if sens else 0
        P = int(round(PATH_EVERY / h))
        n_path = int(np.floor(horizon / PATH_EVERY + 1e-9)) + 1
        m = np.floor(sample_times / h + 1e-9).astype(np.int64)
        w = sample_times / h - m
        w[np.abs(w) < 1e-9] = 0.0
        grid = sorted({*m.tolist(), *(m + 1).tolist()})
        slot = {g: i for i, g in enumerate(grid)}
        events = sorted({*(range(0, (n_path - 1) * P + 1, P)), *grid})
        if tau.shape[1] < max(events):
            raise ValueError(f"tau: {tau.shape[1]} columns, the run needs {max(events)}")
        tauT = np.ascontiguousarray(np.asarray(tau, float).T)
        q = np.ascontiguousarray(q)
        gv = np.full((len(grid), len(SIGNALS)), np.nan)
        gg = np.zeros((len(grid), len(SIGNALS), n_theta)) if sens else None
        xy = np.full((2, n_path), np.nan)
        dxy = np.zeros((2, n_path, n_theta)) if sens else None
        passes = range(0, n_theta, DIRECTIONS) if sens else [None]
        finite = True
        for b0 in passes:
            if b0 is None:
                z, Qv, nb = np.r_[x0, 0.0], None, 0
            else:
                nb = min(DIRECTIONS, n_theta - b0)
                S0 = np.zeros((_NA, DIRECTIONS))
                S0[:N_X, :nb] = Qx[:, b0:b0 + nb]
                Qb = np.zeros((_NQ, DIRECTIONS))
                Qb[:, :nb] = Qq[:, b0:b0 + nb]
                z, Qv = np.r_[x0, 0.0, S0.ravel(order="F")], Qb.ravel(order="F")
            k = 0
            for ev in events:
                z = self._advance(z, q, Qv, tauT, k, ev - k, b0 is not None)
                k = ev
                if not np.all(np.isfinite(z[:_NA])):
                    finite = False
                    break
                Sx = z[_NA:].reshape(_NA, DIRECTIONS, order="F") if b0 is not None else None
                if ev % P == 0 and ev // P < n_path:
                    xy[:, ev // P] = z[:2]
                    if Sx is not None:
                        dxy[:, ev // P, b0:b0 + nb] = Sx[:2, :nb]
                if ev in slot:
                    self._outputs(z, q, Qv, Sx, slot[ev], gv, gg, b0, nb)
            if not finite:
                break
        lo = np.array([slot[g] for g in m.tolist()], dtype=np.int64)
        hi = np.array([slot[g] for g in (m + 1).tolist()], dtype=np.int64)
        values = (1 - w)[:, None] * gv[lo] + w[:, None] * gv[hi]
        grad = None
        if sens:
            grad = (1 - w)[:, None, None] * gg[lo] + w[:, None, None] * gg[hi]
            if offset_column is not None:
                grad[:, :, offset_column] += (gv[hi] - gv[lo]) / h
        return SampledRun(values, grad, xy, dxy, finite)

    def _outputs(self, z, q, Qv, Sx, i, gv, gg, b0, nb):
        """The signals (and their sensitivities) at the current grid point into row ``i``."""
        if Sx is not None:
            Y, dY = self._fast("fit_out_sens")(z, q, Qv)
            dY = dY.reshape(-1, DIRECTIONS, order="F")
        else:
            Y = self._fast("fit_out_nom")(z, q)[0]
        for c, (_, block, row) in enumerate(SIGNALS):
            gv[i, c] = Y[row] if block == "Y" else z[row]
            if Sx is not None:
                gg[i, c, b0:b0 + nb] = (dY[row] if block == "Y" else Sx[row])[:nb]
