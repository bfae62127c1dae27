"""Many runs in one compiled call: the rollout with the metrics accumulated, mapped over runs.

:class:`BatchRunner` builds, for one reference schedule and horizon, the
Function ``run(X0, a0, q, E, mp) -> (X_end, a_end)``: the RK4 rollout of
:mod:`dsclab.verify.sim.rollout` chunk by chunk, with the metric accumulator of
:mod:`dsclab.verify.sim.metrics` folded over every sample, so nothing but the
final state and accumulator leaves the call.  The chunk (rollout + metrics,
``K`` steps) is compiled to C once; the parameters ``q = (phys, gains, dt)``
are inputs, so no parameter set recompiles anything.  ``run.map(n,
"thread", workers)`` evaluates ``n`` runs in parallel threads of one process.

:meth:`BatchRunner.evaluate` takes a list of scenarios that share the
schedule and horizon (e.g. a sweep over gains or physical parameters) and
returns one metrics dict per scenario; it advances the batch in segments of
about :data:`SEGMENT_SECONDS` and leaves out the runs that diverged.

:func:`compiled_gradient` compiles, for reverse-mode gradients through whole
runs, a forward chunk that also returns the state before every step (the
checkpoints, :func:`checkpoint_bytes`) and reverse chunks that walk those steps
backwards for 1 or 4 adjoint directions, differentiating only the state and the
sums the smooth metrics read, and only w.r.t. the state and ``q``.

Examples
--------
>>> from dsclab.design.scenario import Scenario
>>> s = Scenario.load('paper-noise-free').with_simulation(duration=2.0)
>>> runner = BatchRunner.for_scenario(s)
>>> rows = runner.evaluate([s, s.replace(gains=s.gains.replace(k1=4.0))])
>>> rows[0]['energy'] == rows[1]['energy'], rows[0]['diverged']
(False, 0.0)
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import lru_cache
from typing import Sequence

import casadi as ca
import numpy as np

from ...design.compile import compiled
from ...design.functions import N_P, N_X
from ...design.initial import initial_state
from ...design.scenario import Scenario
from .budget import STEP_FIELD, check_memory, check_study
from .metrics import (
    _A,
    N_ACC,
    MetricOptions,
    accumulator_step,
    finalize,
    initial_accumulator,
)
from .rollout import Rollout
from .simulation import parameter_vector

__all__ = ["BatchRunner", "chunk_size", "default_workers", "compiled_chunk", "GradientChunks",
           "compiled_gradient", "GRADIENT_SLOTS", "checkpoint_bytes", "SEGMENT_SECONDS"]


#: Simulated seconds per segment of :meth:`BatchRunner.evaluate` (runs that diverged stop
#: at the end of their segment).
SEGMENT_SECONDS = 5.0


def default_workers() -> int:
    """Threads for batched runs: the machine's cores (at least 1)."""
    return max(1, os.cpu_count() or 1)


def chunk_size(n_steps: int, *, target: int = 1000) -> int:
    """The largest divisor of ``n_steps`` not above ``target`` (chunks must tile the run).

    Examples
    --------
    >>> chunk_size(60000), chunk_size(7)
    (1000, 7)
    """
    for k in range(min(target, n_steps), 0, -1):
        if n_steps % k == 0:
            return k
    return 1


def _fused_step(schedule, controller, K: int, limits=None) -> ca.Function:
    """``step_metrics(Z[18+N_ACC], q, e, mp) -> Z_next``: one RK4 step and its metric update (SX)."""
    step = Rollout.build(schedule, chunk=K, controller=controller, force_vm=True,
                         limits=limits).step_fn
    Z = ca.SX.sym("Z", N_X + N_ACC)
    q = ca.SX.sym("q", N_P + 1)
    e = ca.SX.sym("e", 3)
    mp = ca.SX.sym("mp", 3)
    X_next, Y = step(Z[:N_X], q, e)
    a_next = accumulator_step(limits)(Z[N_X:], X_next, Y, e[0], q[N_P], mp)
    return ca.Function("step_metrics", [Z, q, e, mp], [ca.vertcat(X_next, a_next)],
                       {"cse": True})


def _chunk_metrics_fn(schedule, controller, K: int, limits=None) -> ca.Function:
    """``chunk(X0, a0, q, E[3×K], mp) -> (X_end, a_end)``: K RK4 steps and their metrics.

    One SX function advances the state and the accumulator together, so the
    samples never leave registers (no K-column trajectory is stored).
    """
    fused = _fused_step(schedule, controller, K, limits)
    Z0 = ca.MX.sym("Z0", N_X + N_ACC)
    qm = ca.MX.sym("q", N_P + 1)
    E = ca.MX.sym("E", 3, K)
    mpm = ca.MX.sym("mp", 3)
    Zs = fused.mapaccum("steps", K)(Z0, ca.repmat(qm, 1, K), E, ca.repmat(mpm, 1, K))
    X0, a0 = ca.MX.sym("X0", N_X), ca.MX.sym("a0", N_ACC)
    Zend = ca.Function("inner", [Z0, qm, E, mpm], [Zs[:, -1]])(ca.vertcat(X0, a0), qm, E, mpm)
    return ca.Function("chunk_metrics", [X0, a0, qm, E, mpm], [Zend[:N_X], Zend[N_X:]],
                       ["X0", "a0", "q", "E", "mp"], ["X_end", "a_end"])


@lru_cache(maxsize=8)
def compiled_chunk(schedule, controller, K: int, *, adjoints: tuple = (),
                   limits=None) -> ca.Function:
    """The compiled chunk (rollout + metrics, ``K`` steps) of ``schedule`` and ``controller``.

    ``adjoints`` lists numbers of reverse directions whose derivative functions
    (``adj<n>_chunk_metrics``) are compiled into the same library, where
    ``casadi.external`` finds them for reverse-mode AD through whole runs.
    Each such adjoint re-integrates its chunk; the sensitivity study uses the
    checkpointing :func:`compiled_gradient` instead.  ``limits``
    (:class:`~dsclab.design.limits.ActuatorLimits`, or None) clamps the loop
    and counts the ``sat_u`` / ``sat_ia`` slots of the accumulator.
    """
    fn = _chunk_metrics_fn(schedule, controller, K, limits)
    functions = [fn] + [fn.reverse(int(n)) for n in adjoints]
    tag = (f"chunk_metrics{K}" + "".join(f"_adj{int(n)}" for n in adjoints)
           + ("" if controller is None or controller.kind == "dsc" else f"_{controller.kind}")
           + ("" if limits is None else "_limits"))
    return compiled(functions, tag=tag)["chunk_metrics"]


#: Accumulator slots a smooth metric reads besides the estimates: ∫S² (3) and the energy.
#: Their adjoints are constant through the run (each slot is a plain sum), so the reverse
#: pass carries them as the constant input ``C`` instead of as state.
GRADIENT_SLOTS = (_A["s2"].start, _A["s2"].start + 1, _A["s2"].start + 2, _A["energy"].start)


@dataclass(frozen=True)
class GradientChunks:
    """The compiled forward and reverse chunks of reverse-mode gradients through whole runs.

    Attributes
    ----------
    chunk : int
        Steps per chunk ``K``.
    forward : casadi.Function
        ``forward(X0, a0, q, E[3×K], mp) -> (X_end, a_end, X[18×K])``: the batch
        runner's chunk that also returns the state before every step (column k: the
        state at t_k, the first column is ``X0``): the checkpoints.
    reverse : dict
        Directions ``D`` → ``reverse(W, X[18×K], q, E[3×K], mp, C[4×D]) -> W_end``:
        the adjoint of one chunk's ``K`` steps, last step first (``X`` and ``E`` as
        the forward chunk had them: its checkpoints and its inputs).  ``W = vec([λ_X;
        g])`` (58×D): the adjoint of the state (18 rows) and the gradient w.r.t. ``q``
        summed so far (40 rows); ``C`` holds the constant adjoints of the
        :data:`GRADIENT_SLOTS`.  Only these outputs are compiled: no derivative
        w.r.t. ``E`` or ``mp``, no adjoint of the outputs ``Y``.
    compile_seconds : float
        Code generation and gcc time spent in this process (0 when the library came
        from the cache).
    """

    chunk: int
    forward: ca.Function
    reverse: dict
    compile_seconds: float = 0.0


def _reverse_step_fn(schedule, controller, K: int, D: int) -> ca.Function:
    """One step's vector-Jacobian product for ``D`` directions, seeded on the state only.

    ``rstep(W[58·D], X, q, e, mp, C[4×D]) -> W_next``.  The smooth metrics read the
    final accumulator through sums (∫S², energy: their adjoint is the constant ``C``)
    and the estimates (equal to the final state's â): every other slot of the
    accumulator has a zero adjoint, so the step is differentiated with the
    accumulator's old value set to zero, and the result does not depend on it.
    """
    step = Rollout.build(schedule, chunk=K, controller=controller, force_vm=True).step_fn
    X = ca.SX.sym("X", N_X)
    q = ca.SX.sym("q", N_P + 1)
    e = ca.SX.sym("e", 3)
    mp = ca.SX.sym("mp", 3)
    X_next, Y = step(X, q, e)
    a_next = accumulator_step()(ca.SX.zeros(N_ACC), X_next, Y, e[0], q[N_P], mp)
    W = ca.SX.sym("W", (N_X + N_P + 1) * D)
    C = ca.SX.sym("C", len(GRADIENT_SLOTS), D)
    Wm = ca.reshape(W, N_X + N_P + 1, D)
    out = ca.vertcat(X_next, ca.vertcat(*[a_next[k] for k in GRADIENT_SLOTS]))
    seed = ca.vertcat(Wm[:N_X, :], C)
    vjp = ca.jtimes(out, ca.vertcat(X, q), seed, True)      # (18 + 40) × D, reverse mode
    W_next = ca.vec(ca.vertcat(vjp[:N_X, :], Wm[N_X:, :] + vjp[N_X:, :]))
    return ca.Function(f"rstep{D}", [W, X, q, e, mp, C], [W_next], {"cse": True})


@lru_cache(maxsize=8)
def compiled_gradient(schedule, controller, K: int, *,
                      directions: tuple = (1, 4)) -> GradientChunks:
    """The forward (checkpointing) and reverse chunks of ``schedule``, compiled in one library.

    One library per ``(schedule, controller, K, directions)``, cached on disk like
    every compiled function (-O3, :data:`~dsclab.design.compile.CFLAGS`): about 15 s
    of gcc on a cold cache for the paper's schedule and the default directions (up
    to a minute on a loaded machine).

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> s = Scenario.load('paper')
    >>> g = compiled_gradient(s.reference, s.controller, 1000)
    >>> g.forward.size_out(2), g.reverse[4].size_in(0), sorted(g.reverse)
    ((18, 1000), (232, 1), [1, 4])
    """
    fused = _fused_step(schedule, controller, K)
    X0, a0 = ca.MX.sym("X0", N_X), ca.MX.sym("a0", N_ACC)
    qm, mpm = ca.MX.sym("q", N_P + 1), ca.MX.sym("mp", 3)
    E = ca.MX.sym("E", 3, K)
    Zs = fused.mapaccum("steps", K)(ca.vertcat(X0, a0), ca.repmat(qm, 1, K), E,
                                    ca.repmat(mpm, 1, K))
    before = ca.horzcat(X0, Zs[:N_X, :K - 1])         # the state before each step
    forward = ca.Function("grad_forward", [X0, a0, qm, E, mpm],
                          [Zs[:N_X, -1], Zs[N_X:, -1], before],
                          ["X0", "a0", "q", "E", "mp"], ["X_end", "a_end", "X"])
    functions = [forward]
    for D in directions:
        rstep = _reverse_step_fn(schedule, controller, K, int(D))
        W = ca.MX.sym("W", rstep.size1_in(0))
        Xc, Ec = ca.MX.sym("X", N_X, K), ca.MX.sym("E", 3, K)
        C = ca.MX.sym("C", len(GRADIENT_SLOTS), int(D))
        # last step first: the chunk's columns are reversed here, inside the compiled code
        Ws = rstep.mapaccum("rsteps", K)(W, Xc[:, ::-1], ca.repmat(qm, 1, K), Ec[:, ::-1],
                                         ca.repmat(mpm, 1, K), ca.repmat(C, 1, K))
        functions.append(ca.Function(f"grad_reverse{int(D)}", [W, Xc, qm, Ec, mpm, C],
                                     [Ws[:, -1]], ["W", "X", "q", "E", "mp", "C"], ["W_end"]))
    tag = (f"grad{K}" + "".join(f"_r{int(D)}" for D in directions)
           + ("" if controller is None or controller.kind == "dsc" else f"_{controller.kind}"))
    lib = compiled(functions, tag=tag)
    return GradientChunks(K, lib["grad_forward"],
                          {int(D): lib[f"grad_reverse{int(D)}"] for D in directions},
                          lib.compile_seconds)


def checkpoint_bytes(n_steps: int) -> int:
    """Bytes of the checkpoints of one gradient: the 18 states before every step, 8 B each.

    The reverse pass reads them (and the inputs ``E`` the caller holds) chunk by
    chunk, last chunk first, without copying the whole run.

    Examples
    --------
    >>> checkpoint_bytes(60000)
    8640000
    """
    return N_X * 8 * int(n_steps)


_MAPS: dict = {}


def _mapped(run: ca.Function, n: int, workers: int) -> ca.Function:
    """``run.map(n, "thread", workers)``, built once per size (building one takes ~0.4 s)."""
    key = (id(run), n, workers)
    if key not in _MAPS:
        if len(_MAPS) > 32:
            _MAPS.clear()
        _MAPS[key] = (run, run.map(n, "thread", workers))
    return _MAPS[key][1]


@dataclass(frozen=True)
class BatchRunner:
    """The compiled metrics rollout of one schedule and horizon.

    Attributes
    ----------
    n_steps, chunk : int
        Steps per run and per compiled chunk.
    run : casadi.Function
        ``run(X0, a0, q, E[3×n_steps], mp) -> (X_end, a_end)`` for one run.
    segment : casadi.Function or None
        The same over ``segment_steps`` steps (about :data:`SEGMENT_SECONDS`, a whole
        number of chunks): :meth:`evaluate` advances a batch segment by segment and
        drops the runs that diverged (None when one segment is the whole run).
    limits : ActuatorLimits or None
        The actuator limits compiled into the loop (every scenario evaluated
        must have them); :meth:`evaluate` then adds ``sat_u`` / ``sat_ia``.
    """

    n_steps: int
    chunk: int
    run: ca.Function
    duration: float
    segment: ca.Function | None = None
    segment_steps: int = 0
    limits: object = None

    @classmethod
    def for_scenario(cls, scenario: Scenario, *, adjoints: tuple = ()) -> "BatchRunner":
        """The runner for ``scenario``'s schedule, horizon and controller.

        ``adjoints``: reverse-direction counts compiled with the chunk (see
        :func:`compiled_chunk`), for gradients through the whole run.
        """
        opts = scenario.simulation
        if not scenario.batchable:
            raise ValueError("batched runs use the fixed-step RK4 rollout with the continuous "
                             "controller (simulation.integrator = 'rk4' or 'auto', "
                             "discretization = 'continuous', no controller.sample_time)")
        check_study(scenario, 1, field=STEP_FIELD)   # one run's inputs, before any graph of them
        limits = scenario.actuator if scenario.actuator.active else None
        return _runner(scenario.reference, scenario.controller, opts.n_steps, opts.duration,
                       tuple(adjoints), limits)


    def inputs(self, scenario: Scenario, options: MetricOptions | None = None) -> list:
        """(X0, a0, q, E, mp) of one run of ``scenario``."""
        opts = MetricOptions(max_abs=scenario.simulation.max_abs) if options is None else options
        dt = scenario.simulation.dt
        t = np.arange(self.n_steps + 1) * dt
        tau = scenario.disturbance.sample(t)
        E = np.vstack([t[:-1], tau[:, :-1]])
        X0 = initial_state(scenario)
        q = np.concatenate([parameter_vector(scenario), [dt]])
        return [X0, initial_accumulator(X0), q, E, opts.vector()]

    def evaluate(self, scenarios: Sequence[Scenario], *, workers: int | None = None,
                 options: MetricOptions | None = None) -> list[dict]:
        """Metrics of each scenario (all with this runner's schedule and horizon), in order."""
        if not scenarios:
            return []
        workers = default_workers() if workers is None else max(1, int(workers))
        check_memory(2.0 * len(scenarios) * 3 * 8 * (self.n_steps + 1), field=STEP_FIELD,
                     what="the inputs of one batched call",
                     detail=f"{len(scenarios)} runs x {self.n_steps + 1} samples x 3 rows x 8 B, "
                            "twice (per run and stacked)")
        cols = [self.inputs(s, options) for s in scenarios]
        n = len(cols)
        t0 = (MetricOptions() if options is None else options).t0
        if n == 1 or self.segment is None:
            stacked = [np.column_stack([c[i] for c in cols]) if i != 3 else
                       np.hstack([c[3] for c in cols]) for i in range(5)]
            fn = self.run if n == 1 else _mapped(self.run, n, min(workers, n))
            _, a_end = fn(*stacked)
            a_end = np.asarray(a_end).reshape(N_ACC, n)
        else:
            a_end = self._segments(cols, workers)
        return [finalize(a_end[:, j], duration=self.duration, t0=t0, limits=self.limits)
                for j in range(n)]

    def _segments(self, cols: list, workers: int) -> np.ndarray:
        """Final accumulators of the runs ``cols``, advanced segment by segment.

        After each segment the runs whose accumulator flags a divergence are left
        out: their metrics are NaN whatever happens next, and their ``diverged`` and
        ``diverged_time`` are already final (set once, at the first bad sample).  The
        runs that go on compute exactly what :attr:`run` computes (the same chunks in
        the same order).
        """
        n = len(cols)
        X = np.column_stack([c[0] for c in cols])
        A = np.column_stack([c[1] for c in cols])
        Q = np.column_stack([c[2] for c in cols])
        MP = np.column_stack([c[4] for c in cols])
        active = np.arange(n)
        L = self.segment_steps
        for start in range(0, self.n_steps, L):
            k = active.size
            E = np.hstack([cols[j][3][:, start:start + L] for j in active])
            fn = self.segment if k == 1 else _mapped(self.segment, k, min(workers, k))
            X_end, a_end = fn(X[:, active], A[:, active], Q[:, active], E, MP[:, active])
            X[:, active] = np.asarray(X_end).reshape(N_X, k)
            A[:, active] = np.asarray(a_end).reshape(N_ACC, k)
            active = active[A[_A["bad"].start, active] == 0.0]
            if active.size == 0:
                break
        return A


@lru_cache(maxsize=8)
def _runner(schedule, controller, n: int, duration: float, adjoints: tuple,
            limits=None) -> BatchRunner:
    """The :class:`BatchRunner` of one schedule, controller and horizon, built once.

    Studies call :meth:`BatchRunner.for_scenario` once per batch of runs (a Remark 5
    refinement round, a sweep block); reusing the runner reuses its ``run`` Function,
    so the mapped (threaded) copies of it in :func:`_mapped` are built once per size.
    """
    K = chunk_size(n)
    chunk = compiled_chunk(schedule, controller, K, adjoints=adjoints, limits=limits)
    n_chunks = n // K
    # a segment of about SEGMENT_SECONDS, a whole number of chunks that tiles the run
    # (none when the best divisor is under half of that: many tiny segments cost more)
    target = max(1, round(SEGMENT_SECONDS * n_chunks / duration))
    per = chunk_size(n_chunks, target=target)
    segment = (None if per >= n_chunks or 2 * per < target
               else _chunks_run(chunk, per, K, "segment"))
    return BatchRunner(n, K, _chunks_run(chunk, n_chunks, K, "run"), duration, segment,
                       per * K, limits)


def _chunks_run(chunk: ca.Function, n_chunks: int, K: int, name: str) -> ca.Function:
    """``name(X0, a0, q, E[3×n_chunks·K], mp) -> (X_end, a_end)``: ``n_chunks`` chunks in a row."""
    n = n_chunks * K
    X0 = ca.MX.sym("X0", N_X)
    a0 = ca.MX.sym("a0", N_ACC)
    q = ca.MX.sym("q", N_P + 1)
    E = ca.MX.sym("E", 3, n)
    mp = ca.MX.sym("mp", 3)
    Xe, ae = chunk.mapaccum("chunks", n_chunks, [0, 1], [0, 1])(
        X0, a0, ca.repmat(q, 1, n_chunks), E, ca.repmat(mp, 1, n_chunks))
    return ca.Function(name, [X0, a0, q, E, mp], [Xe[:, -1], ae[:, -1]],
                       ["X0", "a0", "q", "E", "mp"], ["X_end", "a_end"])
