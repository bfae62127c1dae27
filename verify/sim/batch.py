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
returns one metrics dict per scenario.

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
    N_ACC,
    MetricOptions,
    accumulator_step,
    finalize,
    initial_accumulator,
)
from .rollout import Rollout
from .simulation import parameter_vector

__all__ = ["BatchRunner", "chunk_size", "default_workers", "compiled_chunk"]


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


def _chunk_metrics_fn(schedule, controller, K: int) -> ca.Function:
    """``chunk(X0, a0, q, E[3×K], mp) -> (X_end, a_end)``: K RK4 steps and their metrics.

    One SX function advances the state and the accumulator together, so the
    samples never leave registers (no K-column trajectory is stored).
    """
    step = Rollout.build(schedule, chunk=K, controller=controller, force_vm=True).step_fn
    Z = ca.SX.sym("Z", N_X + N_ACC)
    q = ca.SX.sym("q", N_P + 1)
    e = ca.SX.sym("e", 3)
    mp = ca.SX.sym("mp", 3)
    X_next, Y = step(Z[:N_X], q, e)
    a_next = accumulator_step()(Z[N_X:], X_next, Y, e[0], q[N_P], mp)
    fused = ca.Function("step_metrics", [Z, q, e, mp], [ca.vertcat(X_next, a_next)],
                        {"cse": True})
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
def compiled_chunk(schedule, controller, K: int, *, adjoints: tuple = ()) -> ca.Function:
    """The compiled chunk (rollout + metrics, ``K`` steps) of ``schedule`` and ``controller``.

    ``adjoints`` lists numbers of reverse directions whose derivative functions
    (``adj<n>_chunk_metrics``) are compiled into the same library, where
    ``casadi.external`` finds them for reverse-mode AD through whole runs
    (:mod:`dsclab.verify.studies.sensitivity` uses 1 and 4).
    """
    fn = _chunk_metrics_fn(schedule, controller, K)
    functions = [fn] + [fn.reverse(int(n)) for n in adjoints]
    tag = (f"chunk_metrics{K}" + "".join(f"_adj{int(n)}" for n in adjoints)
           + ("" if controller is None or controller.kind == "dsc" else f"_{controller.kind}"))
    return compiled(functions, tag=tag)["chunk_metrics"]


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
    """

    n_steps: int
    chunk: int
    run: ca.Function
    duration: float

    @classmethod
    def for_scenario(cls, scenario: Scenario, *, adjoints: tuple = ()) -> "BatchRunner":
        """The runner for ``scenario``'s schedule, horizon and controller.

        ``adjoints``: reverse-direction counts compiled with the chunk (see
        :func:`compiled_chunk`), for gradients through the whole run.
        """
        opts = scenario.simulation
        if opts.integrator != "rk4" or opts.discretization != "continuous":
            raise ValueError("batched runs use the fixed-step RK4 rollout with the continuous "
                             "controller (simulation.integrator = 'rk4', discretization = "
                             "'continuous')")
        check_study(scenario, 1, field=STEP_FIELD)   # one run's inputs, before any graph of them
        return _runner(scenario.reference, scenario.controller, opts.n_steps, opts.duration,
                       tuple(adjoints))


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
        stacked = [np.column_stack([c[i] for c in cols]) if i != 3 else
                   np.hstack([c[3] for c in cols]) for i in range(5)]
        fn = self.run if n == 1 else _mapped(self.run, n, min(workers, n))
        _, a_end = fn(*stacked)
        a_end = np.asarray(a_end).reshape(N_ACC, n)
        t0 = (MetricOptions() if options is None else options).t0
        return [finalize(a_end[:, j], duration=self.duration, t0=t0) for j in range(n)]


@lru_cache(maxsize=8)
def _runner(schedule, controller, n: int, duration: float, adjoints: tuple) -> BatchRunner:
    """The :class:`BatchRunner` of one schedule, controller and horizon, built once.

    Studies call :meth:`BatchRunner.for_scenario` once per batch of runs (a Remark 5
    refinement round, a sweep block); reusing the runner reuses its ``run`` Function,
    so the mapped (threaded) copies of it in :func:`_mapped` are built once per size.
    """
    K = chunk_size(n)
    chunk = compiled_chunk(schedule, controller, K, adjoints=adjoints)
    X0 = ca.MX.sym("X0", N_X)
    a0 = ca.MX.sym("a0", N_ACC)
    q = ca.MX.sym("q", N_P + 1)
    E = ca.MX.sym("E", 3, n)
    mp = ca.MX.sym("mp", 3)
    Xe, ae = chunk.mapaccum("chunks", n // K, [0, 1], [0, 1])(
        X0, a0, ca.repmat(q, 1, n // K), E, ca.repmat(mp, 1, n // K))
    run = ca.Function("run", [X0, a0, q, E, mp], [Xe[:, -1], ae[:, -1]],
                      ["X0", "a0", "q", "E", "mp"], ["X_end", "a_end"])
    return BatchRunner(n, K, run, duration)
