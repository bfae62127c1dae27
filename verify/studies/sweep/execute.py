"""Evaluating a sweep: blocks of runs, one compiled call each, here, in worker processes or Dask.

Every run is evaluated by the compiled batch runner of
:mod:`dsclab.verify.sim.batch` (the rollout with the metrics of
:mod:`dsclab.verify.sim.metrics` accumulated, parameters as inputs): a block of
runs is one call of ``run.map(n)`` (through a ``FunctionBuffer`` bound to NumPy
arrays), so nothing recompiles per point.  Blocks run in parallel in local
worker processes (forked on Linux when no other thread runs; a worker exits
when the sweep is killed), or on a Dask cluster (``scheduler``): each task
evaluates one block with the runner its worker process builds once (the
compiled library comes from the on-disk cache, ``$DSCLAB_CACHE_DIR``).

:func:`run_sweep` evaluates the runs not yet in ``results.csv`` (:mod:`.store`) and
draws the plots (:mod:`.plots`).

Examples
--------
>>> s = Scenario.load('paper-noise-free').with_simulation(duration=1.0)
>>> default_metric_options(s).t0, _default_block(s.simulation.n_steps, 10, workers=2)
(0.5, 3)
"""

from __future__ import annotations

import itertools
import json
import math
import re
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator, Sequence

import numpy as np

from ....design.scenario import Scenario
from ...sim.budget import check_study, check_window
from ...sim.metrics import METRICS, MetricOptions, limit_metrics
from ...sim.workers import process_pool, start_method
from .plots import plot_sweep
from .spec import (
    DaskMissingError,
    SchedulerError,
    SweepError,
    SweepSpec,
    _apply,
    seed_values,
    sweep_runs,
)
from .store import (
    FORMAT,
    SweepResult,
    _atomic_write,
    _columns,
    _csv_lines,
    _definition,
    _dir_lock,
    _fsync_write,
    _open_output,
    _row_text,
    _sha256,
    _versions,
    read_results,
)

__all__ = ["default_metric_options", "evaluate_block", "run_sweep", "check_scheduler_address",
           "SCHEDULER_TIMEOUT"]

#: Seconds to wait for a Dask scheduler to answer before :class:`SchedulerError`.
SCHEDULER_TIMEOUT = 10.0
_ADDRESS = re.compile(r"^(?:(?P<scheme>tcp|tls|ucx|ws|wss)://)?"
                      r"(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9](?:[A-Za-z0-9.-]*[A-Za-z0-9])?)"
                      r"(?::(?P<port>[0-9]{1,5}))?$")

_TARGET_BLOCK_SECONDS = 0.5     # aimed wall time of one compiled call
_SECONDS_PER_STEP = 1.0e-6      # measured cost of one RK4 step with the metrics (order of)


def default_metric_options(scenario: Scenario, *, t0: float | None = None) -> MetricOptions:
    """The metric options of a sweep: T0 = 20 s (half the run when it is shorter), the
    scenario's divergence bound.

    Examples
    --------
    >>> default_metric_options(Scenario.load('paper')).t0
    20.0
    >>> default_metric_options(Scenario.load('paper').with_simulation(duration=4.0)).t0
    2.0
    """
    duration = scenario.simulation.duration
    if t0 is None:
        t0 = MetricOptions().t0 if duration > MetricOptions().t0 else duration / 2
    return MetricOptions(t0=float(t0), max_abs=scenario.simulation.max_abs)


def check_scheduler_address(address: str) -> str:
    """Refuse, before any connection, a Dask scheduler address not of the form
    ``[tcp|tls|ucx|ws|wss://]HOST[:PORT]`` (HOST a name, an IPv4 or a bracketed IPv6
    address; PORT 1-65535).

    Raises
    ------
    SweepError
        One line naming ``--scheduler``.

    Examples
    --------
    >>> check_scheduler_address("tcp://10.0.0.5:8786")
    'tcp://10.0.0.5:8786'
    >>> check_scheduler_address("garbage:::")
    Traceback (most recent call last):
    ...
    dsclab.verify.studies.sweep.spec.SweepError: --scheduler: expected an address [tcp://]HOST[:PORT] (e.g. tcp://10.0.0.5:8786), got 'garbage:::'
    """
    text = address if isinstance(address, str) else ""
    m = _ADDRESS.match(text.strip())
    port = m.group("port") if m else None
    if m is None or (port is not None and not 1 <= int(port) <= 65535):
        raise SweepError("--scheduler", "an address [tcp://]HOST[:PORT] (e.g. "
                                        "tcp://10.0.0.5:8786)", address)
    return text.strip()


def _check_batchable(scenario: Scenario) -> None:
    opts = scenario.simulation
    if not scenario.batchable:
        raise SweepError("--scenario", "simulation.integrator = 'rk4' or 'auto', discretization = "
                         "'continuous' and no controller.sample_time (the batched runs use the "
                         "fixed-step compiled rollout)", f"{opts.integrator}, {opts.discretization}"
                         + (", controller.sample_time set" if scenario.controller.sampled.enabled
                            else ""))


# --------------------------------------------------------------------------------------
# evaluation (in this process, a worker process, or a Dask worker)
# --------------------------------------------------------------------------------------

class _Bound:
    """A Function with NumPy input and output arrays bound to it (a ``FunctionBuffer``).

    Calling through the buffer skips the conversion of the inputs to ``DM`` (for a
    60 s run, 180 000 disturbance samples: a quarter of the run's time).
    """

    def __init__(self, fn):
        self.fn = fn
        for i in range(fn.n_in()):
            if fn.nnz_in(i) != fn.numel_in(i):  # pragma: no cover (all inputs are dense)
                raise ValueError(f"{fn.name()}: input {i} is sparse")
        self.args = [np.zeros(fn.nnz_in(i)) for i in range(fn.n_in())]
        self.res = [np.zeros(fn.nnz_out(i)) for i in range(fn.n_out())]
        self.buf, self._evaluate = fn.buffer()
        for i, a in enumerate(self.args):
            self.buf.set_arg(i, memoryview(a))
        for i, r in enumerate(self.res):
            self.buf.set_res(i, memoryview(r))

    def __call__(self) -> None:
        self._evaluate()
        if self.buf.ret() != 0:
            raise RuntimeError(f"{self.fn.name()} returned error code {self.buf.ret()}")


class _BlockEvaluator:
    """A :class:`~dsclab.verify.sim.batch.BatchRunner` for one base scenario, with caches.

    The inputs are those of :meth:`BatchRunner.inputs`; the disturbance samples
    are cached per disturbance, the initial state per gain set, the mapped
    Function (bound to its arrays) per block size.
    """

    def __init__(self, base: Scenario):
        import threading

        from ...sim.batch import BatchRunner
        self.base = base
        self.runner = BatchRunner.for_scenario(base)
        self.metrics = (*METRICS, *limit_metrics(self.runner.limits))
        self._E: dict = {}
        self._X0: dict = {}
        self._lock = threading.Lock()
        self._local = threading.local()   # bound arrays per thread (Dask workers run threads)

    def _disturbance(self, s: Scenario) -> np.ndarray:
        """E = (t_k, τ_d(t_k)) for k = 0..N−1, flattened column by column."""
        key = s.disturbance
        with self._lock:
            E = self._E.get(key)
        if E is None:
            dt = s.simulation.dt
            t = np.arange(self.runner.n_steps + 1) * dt
            tau = s.disturbance.sample(t)
            E = np.vstack([t[:-1], tau[:, :-1]]).ravel(order="F")
            with self._lock:
                if len(self._E) >= 16:
                    self._E.pop(next(iter(self._E)))
                self._E[key] = E
        return E

    def _initial(self, s: Scenario) -> np.ndarray:
        from ....design.initial import initial_state
        key = s.gains
        with self._lock:
            X0 = self._X0.get(key)
        if X0 is None:
            X0 = initial_state(s)
            with self._lock:
                if len(self._X0) >= 256:
                    self._X0.pop(next(iter(self._X0)))
                self._X0[key] = X0
        return X0

    def __call__(self, tasks: Sequence[tuple], options: MetricOptions) -> list[tuple]:
        from ...sim.batch import N_ACC
        from ...sim.metrics import finalize, initial_accumulator
        from ...sim.simulation import parameter_vector
        if not tasks:
            return []
        scen = [_apply(self.base, g, p, s) for _, g, p, s in tasks]
        n = len(scen)
        dt = self.base.simulation.dt
        maps = self._local.__dict__.setdefault("maps", {})
        if n not in maps:
            run = self.runner.run
            maps[n] = _Bound(run if n == 1 else run.map(n, "thread", 1))
        f = maps[n]
        X0, a0, q, E, mp = (a.reshape((-1, n), order="F") for a in f.args)
        for j, sc in enumerate(scen):
            X0[:, j] = self._initial(sc)
            a0[:, j] = initial_accumulator(X0[:, j])
            q[:, j] = np.concatenate([parameter_vector(sc), [dt]])
            E[:, j] = self._disturbance(sc)      # run j's samples are contiguous
            mp[:, j] = options.vector()
        f()
        a_end = f.res[1].reshape((N_ACC, n), order="F")
        out = []
        for j, (index, *_rest) in enumerate(tasks):
            m = finalize(a_end[:, j], duration=self.runner.duration, t0=options.t0,
                         limits=self.runner.limits)
            out.append((int(index), [m[k] for k in self.metrics]))
        return out


_EVALUATORS: dict[str, _BlockEvaluator] = {}


def _evaluator(base: dict | Scenario) -> _BlockEvaluator:
    if isinstance(base, Scenario):
        scenario, base = base, base.to_dict()
    else:
        scenario = None
    key = json.dumps(base, sort_keys=True)
    if key not in _EVALUATORS:
        if len(_EVALUATORS) >= 4:
            _EVALUATORS.pop(next(iter(_EVALUATORS)))
        _EVALUATORS[key] = _BlockEvaluator(scenario or Scenario.from_dict(base))
    return _EVALUATORS[key]


def evaluate_block(base: dict, options: Sequence[float], tasks: Sequence[tuple]) -> list[tuple]:
    """Metrics of a block of runs in one compiled call: the function a worker runs.

    Parameters
    ----------
    base
        The base scenario as :meth:`Scenario.to_dict` (validated again here).
    options
        ``(t0, band, max_abs)`` of the metrics.
    tasks
        ``(index, gains, physical, seed)`` per run (:meth:`SweepRun.task`).

    Returns
    -------
    list of (index, [metric values in :data:`METRICS` order, then ``sat_u`` / ``sat_ia``
    for the limits the base scenario sets])

    Examples
    --------
    >>> s = Scenario.load('paper-noise-free').with_simulation(duration=1.0)
    >>> out = evaluate_block(s.to_dict(), (0.5, 0.1, 1e6), [(7, {'k1': 2.0}, {}, 0)])
    >>> out[0][0], len(out[0][1]) == len(METRICS)
    (7, True)
    """
    t0, band, max_abs = (float(v) for v in options)
    return _evaluator(base)(list(tasks), MetricOptions(t0=t0, band=band, max_abs=max_abs))


def _start_method() -> str:
    """``fork`` on Linux when this process runs no other thread (the workers inherit the
    loaded runner and ``__main__`` is not imported again), else ``spawn``."""
    return start_method()


def _local_blocks(base: Scenario, options: MetricOptions, blocks: list[list[tuple]],
                  workers: int) -> Iterator[list[tuple]]:
    """Evaluate blocks in this process (one worker) or in a pool of spawned processes."""
    opts = tuple(options.vector().tolist())
    if workers <= 1 or len(blocks) <= 1:
        ev = _evaluator(base)
        for b in blocks:
            yield ev(b, options)
        return
    from concurrent.futures import FIRST_COMPLETED, wait
    base_dict = base.to_dict()
    _evaluator(base)   # compile (or find in the cache) once, before the workers load it
    # the workers ignore Ctrl-C (the sweep handles it), exit with the sweep's process, and
    # build the compiled runner (or inherit it, when forked)
    pool = process_pool(min(workers, len(blocks)), method=_start_method(),
                        initializer=_evaluator, initargs=(base_dict,))
    try:
        pending = iter(blocks)
        running = {pool.submit(evaluate_block, base_dict, opts, b)
                   for b in itertools.islice(pending, 2 * workers)}
        while running:
            done, running = wait(running, return_when=FIRST_COMPLETED)
            for fut in done:
                nxt = next(pending, None)
                if nxt is not None:
                    running.add(pool.submit(evaluate_block, base_dict, opts, nxt))
                yield fut.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


@contextmanager
def _dask_client(scheduler) -> Iterator[Any]:
    """A ``distributed.Client`` for ``scheduler`` (an address or a Client), or None."""
    if scheduler is None:
        yield None
        return
    if hasattr(scheduler, "submit"):   # already a Client
        yield scheduler
        return
    try:
        from distributed import Client
    except ImportError:
        raise DaskMissingError("--scheduler needs dask.distributed, which is not installed "
                               "(pip install 'dask[distributed]')") from None
    try:
        client = Client(check_scheduler_address(scheduler), timeout=f"{SCHEDULER_TIMEOUT:g}s",
                        set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise SchedulerError(f"--scheduler {scheduler}: cannot connect ({first})") from None
    try:
        yield client
    finally:
        client.close()


def _dask_blocks(client, base: Scenario, options: MetricOptions,
                 blocks: list[list[tuple]]) -> Iterator[list[tuple]]:
    """Evaluate blocks as tasks on a Dask distributed cluster, yielding them as they finish."""
    from distributed import as_completed
    base_dict = base.to_dict()
    opts = tuple(options.vector().tolist())
    nthreads = max(1, sum(client.nthreads().values()))
    pending = iter(blocks)
    first = [client.submit(evaluate_block, base_dict, opts, b, pure=False)
             for b in itertools.islice(pending, 2 * nthreads)]
    ac = as_completed(first, loop=client.loop)
    for fut in ac:
        result = fut.result()
        fut.release()
        nxt = next(pending, None)
        if nxt is not None:
            ac.add(client.submit(evaluate_block, base_dict, opts, nxt, pure=False))
        yield result


def _default_block(n_steps: int, n_todo: int, workers: int) -> int:
    """Runs per compiled call: about 0.5 s of work, at least two blocks per worker."""
    b = int(min(64, max(1, round(_TARGET_BLOCK_SECONDS / (n_steps * _SECONDS_PER_STEP)))))
    return max(1, min(b, math.ceil(n_todo / (2 * max(1, workers)))))


# --------------------------------------------------------------------------------------
# the sweep
# --------------------------------------------------------------------------------------

def _progress_bar(enabled: bool, total: int, initial: int, desc: str):
    if not enabled:
        return None
    from tqdm import tqdm

    class _Bar(tqdm):
        monitor_interval = 0    # no monitor thread (worker processes are forked)
    return _Bar(total=total, initial=initial, unit="run", desc=desc, file=sys.stderr,
                leave=False, dynamic_ncols=True, smoothing=0.1,
                bar_format="{desc}: {percentage:3.0f}%|{bar}| {n}/{total} runs "
                           "[{elapsed}<{remaining}, {rate_fmt}]")


def run_sweep(scenario: Scenario, spec: SweepSpec, *, out: str | Path, workers: int | None = None,
              resume: bool = False, force: bool = False, seeds: int = 1, scheduler=None,
              progress: bool = False, block: int | None = None,
              metric_options: MetricOptions | None = None, plots: bool = True,
              command: Sequence[str] | None = None) -> SweepResult:
    """Run (or finish, ``resume``) the sweep ``spec`` of ``scenario`` into ``out``.

    Parameters
    ----------
    scenario
        The base scenario (fixed-step RK4, continuous controller).
    spec
        What is varied and how (:class:`SweepSpec`).
    out
        Output directory: ``results.csv``, ``meta.json``, ``plots/``.
    workers
        Local worker processes (default: the machine's cores; 1 runs in this process).
    resume
        Keep the complete rows of ``out/results.csv`` and evaluate the missing runs;
        the sweep must be the one in ``out/meta.json``.
    force
        Start over even when ``out/results.csv`` has rows.
    seeds
        Disturbance seeds per point (s0 .. s0+seeds−1).
    scheduler
        A Dask scheduler address (or a ``distributed.Client``): evaluate the blocks
        as tasks on that cluster instead of local processes.
    progress
        A progress bar with ETA on stderr.
    block
        Runs per compiled call (default: about 0.5 s of work, at most 64).
    metric_options
        Default :func:`default_metric_options`.
    plots
        Draw ``out/plots/*.png`` when the sweep is complete.
    command
        The command line, recorded in ``meta.json``.

    Raises
    ------
    SweepError
        Invalid options, an output directory holding results (without ``resume``
        or ``force``), or a resume of a different sweep.
    DaskMissingError, SchedulerError
        ``scheduler`` given without dask.distributed, or unreachable within
        :data:`SCHEDULER_TIMEOUT` seconds (a malformed address is a
        :class:`SweepError`, refused before connecting).
    BudgetError
        More runs than ``--max-runs``, inputs above ``--max-memory``, or an
        estimated time above ``--max-time`` (:mod:`dsclab.verify.sim.budget`),
        before any run is listed.
    """
    t_start = time.perf_counter()
    if not isinstance(spec, SweepSpec):
        raise SweepError("spec", "a SweepSpec", type(spec).__name__)
    _check_batchable(scenario)
    if workers is None:
        from ...sim.batch import default_workers
        workers = default_workers()
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise SweepError("--workers", "a positive integer", workers)
    if block is not None and (isinstance(block, bool) or not isinstance(block, (int, np.integer))
                              or block < 1):
        raise SweepError("--block", "a positive integer", block)
    if resume and force:
        raise SweepError("--resume", "either --resume or --force, not both")
    if scheduler is not None and not hasattr(scheduler, "submit"):
        check_scheduler_address(scheduler)
    options = metric_options or default_metric_options(scenario)
    check_window(scenario.simulation.duration, options.t0, scenario.simulation.dt, field="--t0")
    seed_list, note = seed_values(scenario, seeds)     # refuses a count above the budget
    notes = (note,) if note else ()
    check_study(scenario, spec.n_points * len(seed_list), field="--vary, --seeds",
                workers=workers if scheduler is None else 1, parallel=(block or 64) + 16,
                detail=f"{spec.n_points} points x {len(seed_list)} seeds")
    runs = sweep_runs(scenario, spec, seeds=seeds)
    columns = _columns(spec, limit_metrics(scenario.actuator if scenario.actuator.active
                                           else None))
    definition = _definition(scenario, spec, seed_list, options, columns, len(runs))
    digest = _sha256(definition)

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise SweepError("--out", "a directory", str(out))
    out.mkdir(parents=True, exist_ok=True)
    with _dir_lock(out), _dask_client(scheduler) as client:   # one sweep at a time in DIR
        results, meta_path, plot_dir = out / "results.csv", out / "meta.json", out / "plots"
        done, old_meta = _open_output(out, definition, digest, columns, runs, resume=resume,
                                      force=force)

        if client is not None:
            where = (scheduler if isinstance(scheduler, str) else
                     getattr(getattr(client, "scheduler", None), "address", "client"))
            backend = f"dask {where}"
        else:
            backend = "this process" if workers == 1 else f"local, {workers} processes"
        started = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        meta: dict[str, Any] = dict(old_meta or {})
        meta.update({
            "format": FORMAT, "scenario": scenario.name, "description": spec.describe(),
            "n_runs": len(runs), "definition_sha256": digest, "definition": definition,
            "status": "running", "created": meta.get("created", started)})
        invocation = {"started": started, "command": list(command) if command else None,
                      "argv": list(sys.argv), "backend": backend, "workers": int(workers),
                      "kept": len(done), "versions": _versions(scheduler is not None)}
        meta["invocations"] = list(meta.get("invocations", [])) + [invocation]
        _atomic_write(meta_path, json.dumps(meta, indent=2) + "\n")
        if not results.exists() or results.stat().st_size == 0:
            _atomic_write(results, _csv_lines([columns]))

        todo = [r for r in runs if r.index not in done]
        n_kept = len(done)
        if block is None:   # on Dask: enough blocks for a few workers
            block = _default_block(scenario.simulation.n_steps, len(todo),
                                   workers if scheduler is None else 4)
        blocks = [[r.task() for r in todo[i:i + block]] for i in range(0, len(todo), block)]
        bar = _progress_bar(progress, len(runs), n_kept, f"sweep {scenario.name}")
        evaluated = 0
        t_eval = time.perf_counter()
        try:
            gen = (_dask_blocks(client, scenario, options, blocks) if client is not None
                   else _local_blocks(scenario, options, blocks, workers))
            with open(results, "a", encoding="utf-8", newline="") as fh:
                try:
                    for res in gen:
                        rows = [_row_text(runs[i], m) for i, m in res]
                        _fsync_write(fh, _csv_lines(rows))
                        for row in rows:
                            done[int(row[0])] = row
                        evaluated += len(rows)
                        if bar is not None:
                            bar.update(len(rows))
                finally:
                    gen.close()
        finally:
            if bar is not None:
                bar.close()
            eval_seconds = time.perf_counter() - t_eval
            invocation.update(evaluated=evaluated, seconds=round(eval_seconds, 3))
            meta["n_done"] = len(done)
            meta["status"] = "complete" if len(done) == len(runs) else "incomplete"
            _atomic_write(meta_path, json.dumps(meta, indent=2) + "\n")

        # complete: the rows in index order
        missing = [i for i in range(len(runs)) if i not in done]
        if missing:  # pragma: no cover (every block returns all its runs)
            raise RuntimeError(f"sweep: runs {missing[:5]} were not evaluated")
        ordered = [done[i] for i in range(len(runs))]
        current = [int(r["index"]) for r in read_results(results)]
        if current != list(range(len(runs))):
            _atomic_write(results, _csv_lines([columns, *ordered]))
        n_params = len(spec.names)
        n_div = sum(1 for row in ordered if float(row[3 + n_params + METRICS.index("diverged")]))
        plot_paths: tuple[Path, ...] = ()
        if plots:
            drawn = plot_sweep(spec, read_results(results), plot_dir, scenario=scenario)
            plot_paths = tuple(drawn)
            if not drawn and spec.mode == "grid" and len(spec.axes) > 2:
                notes = notes + ("no plots for a grid of more than 2 parameters",)
        return SweepResult(out, results, meta_path, plot_paths, spec, scenario.name, len(runs),
                           n_kept, evaluated, n_div, time.perf_counter() - t_start, eval_seconds,
                           backend, seed_list, notes)
