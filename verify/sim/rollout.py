"""The compiled rollout: fixed-step RK4 (or explicit Euler) over plant + controller + reference.

One RK4 step (:func:`rk4_step`, or one forward Euler step, :func:`euler_step`) is built
in CasADi SX from :func:`dsclab.design.functions.closed_loop_function`
(so common subexpressions of the four stages and the diagnostics are shared),
then repeated ``chunk`` times with ``mapaccum`` and compiled to C.  The whole
run is the chunk function applied ``n_chunks`` times (:meth:`Rollout.full`),
one CasADi Function; :func:`dsclab.verify.sim.simulation.simulate` calls the chunks
one by one so that it can show progress and stop at the first divergence.

Inputs of the chunk function ``rk4_chunk(X0[18], q[40], E[3×K]) -> (X[18×K], Y[17×K])``
(``euler_chunk`` for ``method="euler"``):
``q = (phys, gains, dt)``; column k of ``E`` is ``(t_k, τ_d1, τ_d2)`` (the
disturbance is held over the step); column k of ``X`` is the state at
``t_k + dt``; column k of ``Y`` holds the outputs at ``t_k``.

Examples
--------
>>> from dsclab.design.scenario import Scenario
>>> r = Rollout.build(Scenario.paper().reference, chunk=10)
>>> r.chunk_fn.size_in(2)
(3, 10)
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca

from ...design.compile import CompiledLibrary, compiled
from ...design.discrete import controller_step_function, rk4, sampled_step_function
from ...design.functions import N_P, N_X, closed_loop_function
from ...design.schedule import Schedule

__all__ = ["rk4_step", "euler_step", "Rollout", "DEFAULT_CHUNK", "METHODS"]

#: Steps per compiled chunk (1 s at the paper's 1 ms).
DEFAULT_CHUNK = 1000
#: Fixed-step methods of :meth:`Rollout.build` (the continuous controller only).
METHODS = ("rk4", "euler")


def rk4_step(f: ca.Function) -> ca.Function:
    """One classical RK4 step of ``f(t, X, p, tau_d) -> (Xdot, Y)``.

    Returns ``rk4_step(X[18], q[40], e[3]) -> (X_next[18], Y[17])`` with
    ``q = (p, dt)`` and ``e = (t, τ_d1, τ_d2)``; ``Y`` is evaluated at ``(t, X)``.

    Examples
    --------
    >>> import casadi as ca
    >>> t, x, p, d = ca.SX.sym('t'), ca.SX.sym('x'), ca.SX.sym('p', 0), ca.SX.sym('d', 2)
    >>> f = ca.Function('f', [t, x, p, d], [-x, x])
    >>> step = rk4_step(f)
    >>> round(float(step(1.0, [0.1], [0, 0, 0])[0]), 10)   # exp(-0.1) to 4th order
    0.9048375
    """
    nx, npar = f.size1_in(1), f.size1_in(2)
    X = ca.SX.sym("X", nx)
    q = ca.SX.sym("q", npar + 1)
    e = ca.SX.sym("e", 3)
    p, h = q[:npar], q[npar]
    t, tau_d = e[0], e[1:3]
    k1, Y = f(t, X, p, tau_d)
    X_next = rk4(lambda tt, z: f(tt, z, p, tau_d)[0], t, X, h, k1=k1)
    # cse: merge the identical subexpressions of the four stages (halves the cost).
    return ca.Function("rk4_step", [X, q, e], [X_next, Y], ["X", "q", "e"], ["X_next", "Y"],
                       {"cse": True})


def euler_step(f: ca.Function) -> ca.Function:
    """One explicit (forward) Euler step of ``f(t, X, p, tau_d) -> (Xdot, Y)``.

    Returns ``euler_step(X[18], q[40], e[3]) -> (X_next[18], Y[17])`` with
    ``X_next = X + dt·f(t, X)``, the same signature as :func:`rk4_step`.

    Examples
    --------
    >>> import casadi as ca
    >>> t, x, p, d = ca.SX.sym('t'), ca.SX.sym('x'), ca.SX.sym('p', 0), ca.SX.sym('d', 2)
    >>> f = ca.Function('f', [t, x, p, d], [-x, x])
    >>> float(euler_step(f)(1.0, [0.1], [0, 0, 0])[0])   # 1 - 0.1
    0.9
    """
    nx, npar = f.size1_in(1), f.size1_in(2)
    X = ca.SX.sym("X", nx)
    q = ca.SX.sym("q", npar + 1)
    e = ca.SX.sym("e", 3)
    p, h = q[:npar], q[npar]
    Xdot, Y = f(e[0], X, p, e[1:3])
    return ca.Function("euler_step", [X, q, e], [X + h * Xdot, Y], ["X", "q", "e"],
                       ["X_next", "Y"], {"cse": True})


@dataclass(frozen=True)
class Rollout:
    """The RK4 chunk function of one schedule, compiled (or in the VM).

    Attributes
    ----------
    chunk : int
        Steps per call of :attr:`chunk_fn`.
    step_fn, chunk_fn : casadi.Function
        One step (SX, uncompiled) and ``chunk`` steps (compiled when possible).
    outputs_fn : casadi.Function
        ``Y = outputs(t, X, p)`` (compiled), for integrators other than RK4.
    method : str
        ``"rk4"`` or ``"euler"``: the fixed step of the continuous controller
        (``"rk4"`` for the sampled-data steps, whose plant is always RK4).
    binary : CompiledLibrary
        Where the compiled functions come from.
    """

    chunk: int
    step_fn: ca.Function
    chunk_fn: ca.Function
    outputs_fn: ca.Function
    closed_loop: ca.Function
    binary: CompiledLibrary
    method: str = "rk4"

    @classmethod
    def build(cls, schedule: Schedule, *, chunk: int = DEFAULT_CHUNK, force_vm: bool = False,
              discretization: str = "continuous", controller_lib: str | None = None,
              controller=None, method: str = "rk4", limits=None) -> "Rollout":
        """Build (or fetch from the cache) the compiled rollout of ``schedule``.

        Parameters
        ----------
        discretization
            ``"continuous"`` (controller states integrated with the plant by
            RK4) or ``"euler"`` / ``"rk4"``: the sampled-data step of
            :func:`dsclab.design.discrete.sampled_step_function`.
        controller_lib
            A shared library written by ``dsclab codegen``: its compiled
            ``dsc_controller_step`` is called through ``casadi.external`` in
            place of the in-process controller (sampled-data; the rest of the
            loop runs in CasADi's virtual machine, calling the library).
        controller
            :class:`~dsclab.design.scenario.ControllerOptions` (DSC or
            backstepping, adaptation scheme); default the paper's DSC.
        method
            ``"rk4"`` (:func:`rk4_step`) or ``"euler"`` (:func:`euler_step`,
            compiled under its own tag), for the continuous controller only.
        limits
            :class:`~dsclab.design.limits.ActuatorLimits` of the scenario
            (``scenario.actuator``): the voltage clamp and frozen adaptation in
            the controller, the current limit in the plant, on every path.  A
            controller library brings its own clamp (the one it was generated
            with); the plant's current limit is applied around it.  None or
            no limit: the unlimited loop (the same cached build).

        Raises
        ------
        ValueError
            For an unknown ``method``, or ``"euler"`` with a sampled-data
            discretization or a controller library.

        Examples
        --------
        >>> from dsclab.design.scenario import Scenario
        >>> Rollout.build(Scenario.paper().reference, chunk=10, method="euler").chunk_fn.name()
        'euler_chunk'
        """
        if method not in METHODS:
            raise ValueError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
        if method != "rk4" and (discretization != "continuous" or controller_lib is not None):
            raise ValueError(f"method {method!r} integrates the continuous controller only "
                             "(a sampled-data controller runs with a plant integrated by rk4)")
        if limits is not None and not limits.active:
            limits = None
        return _build(schedule, chunk, force_vm, discretization,
                      None if controller_lib is None else str(controller_lib), controller,
                      method, limits)

    def full(self, n_chunks: int) -> ca.Function:
        """The whole run as one Function: ``rollout(X0, q, E[3×(n_chunks·chunk)]) -> (X, Y)``.

        Examples
        --------
        >>> from dsclab.design.scenario import Scenario
        >>> r = Rollout.build(Scenario.paper().reference, chunk=10)
        >>> r.full(3).size_in(2)
        (3, 30)
        """
        X0 = ca.MX.sym("X0", N_X)
        q = ca.MX.sym("q", N_P + 1)
        E = ca.MX.sym("E", 3, n_chunks * self.chunk)
        acc = self.chunk_fn.mapaccum("chunks", n_chunks)
        # mapaccum feeds back the last column of the chunk's state output.
        Xs, Ys = acc(X0, ca.repmat(q, 1, n_chunks), E)
        return ca.Function("rollout", [X0, q, E], [Xs, Ys], ["X0", "q", "E"], ["X", "Y"])


@lru_cache(maxsize=8)
def _build(schedule: Schedule, chunk: int, force_vm: bool, discretization: str,
           controller_lib: str | None, controller, method: str, limits=None) -> Rollout:
    f = closed_loop_function(schedule, controller, limits=limits)
    if controller_lib is not None:
        from .controller_lib import load_controller_library
        step = sampled_step_function(schedule, load_controller_library(controller_lib).step,
                                     limits=limits)
    elif discretization == "continuous":
        step = euler_step(f) if method == "euler" else rk4_step(f)
    else:
        step = sampled_step_function(
            schedule, controller_step_function(discretization=discretization,
                                               options=controller, limits=limits),
            limits=limits).expand()
    X0 = ca.MX.sym("X0", N_X)
    q = ca.MX.sym("q", N_P + 1)
    E = ca.MX.sym("E", 3, chunk)
    Xs, Ys = step.mapaccum("steps", chunk)(X0, ca.repmat(q, 1, chunk), E)
    chunk_name = f"{method}_chunk"
    chunk_fn = ca.Function(chunk_name, [X0, q, E], [Xs, Ys], ["X0", "q", "E"], ["X", "Y"])
    t, X, p = ca.SX.sym("t"), ca.SX.sym("X", N_X), ca.SX.sym("p", N_P)
    outputs = ca.Function("outputs", [t, X, p], [f(t, X, p, ca.DM.zeros(2))[1]],
                          ["t", "X", "p"], ["Y"])
    if controller_lib is not None:  # the external call cannot be inlined into generated C
        lib = compiled([outputs], tag="outputs", force_vm=force_vm)
        return Rollout(chunk, step, chunk_fn, lib["outputs"], f, lib)
    tag = f"rollout{chunk}" + ("" if discretization == "continuous" else f"_{discretization}")
    if method != "rk4":
        tag += f"_{method}"
    if controller is not None and controller.kind != "dsc":
        tag += f"_{controller.kind}"
    if limits is not None:  # the cache key hashes the source; the tag only names the entry
        tag += "_limits"
    lib = compiled([chunk_fn, outputs], tag=tag, force_vm=force_vm)
    return Rollout(chunk, step, lib[chunk_name], lib["outputs"], f, lib, method)
