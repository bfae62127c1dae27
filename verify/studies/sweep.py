"""``dsclab sweep``: many runs over gains and physical parameters, streamed to disk, resumable.

A sweep varies one or more parameters (:data:`PARAMETERS`: every gain, ``sigma``
for σ1..σ4 together, every physical parameter), each over a set of values
(:func:`parse_axis`: ``lo:hi:n``, ``log:lo:hi:n`` or a list ``1,2,5``), either
one at a time (``oat``: each parameter alone, the others at the scenario's
values) or on the Cartesian product (``grid``), each point with the disturbance
seeds s0, s0+1, …, s0+N−1 (s0 is the scenario's seed; a scenario without
disturbance runs once per point).

Every run is evaluated by the compiled batch runner of
:mod:`dsclab.verify.sim.batch` (the rollout with the metrics of
:mod:`dsclab.verify.sim.metrics` accumulated, parameters as inputs): a block of
runs is one call of ``run.map(n)`` (through a ``FunctionBuffer`` bound to NumPy
arrays), so nothing recompiles per point.  Blocks run in parallel in local
worker processes (forked on Linux when no other thread runs; a worker exits
when the sweep is killed), or on a Dask cluster (``scheduler``): each task
evaluates one block with the runner its worker process builds once (the
compiled library comes from the on-disk cache, ``$DSCLAB_CACHE_DIR``).

Output directory::

    DIR/meta.json      the sweep's definition (scenario, parameters, values, seeds,
                       metric options), its SHA-256, versions, command line, status
    DIR/results.csv    one row per run: index, varied, the parameters, seed, metrics
    DIR/plots/*.png    one-at-a-time: metric vs parameter; 2-D grid: heatmaps

Runs have a stable index (point × seeds + seed number).  Finished blocks are
appended to ``results.csv`` as complete lines, flushed and fsync'ed; a line cut
short by a kill is dropped when the sweep is resumed (``resume=True``), which
keeps every complete row and evaluates only the missing indices.  When the
sweep is complete the file is rewritten in index order.  ``meta.json`` refuses
a resume with a different definition, and ``DIR/.lock`` a second process
writing to the same directory.

Examples
--------
>>> spec = SweepSpec.parse(["k1=1:5:3", "sigma=log:1e-4:1e-2:3"])
>>> spec.mode, [a.name for a in spec.axes], spec.axes[0].values, spec.n_points
('oat', ['k1', 'sigma'], (1.0, 3.0, 5.0), 6)
>>> from dsclab.design.scenario import Scenario
>>> s = Scenario.load('paper-noise-free').with_simulation(duration=1.0)
>>> runs = sweep_runs(s, spec)
>>> runs[1].varied, runs[1].params, runs[1].gains
('k1', {'k1': 3.0, 'sigma': 0.001}, {'k1': 3.0})
>>> import tempfile
>>> with tempfile.TemporaryDirectory() as d:
...     r = run_sweep(s, SweepSpec.parse(["k1=2,4"]), out=d, workers=1, plots=False)
...     rows = read_results(r.results)
>>> r.n_runs, [row['k1'] for row in rows], rows[0]['diverged']
(2, [2.0, 4.0], 0.0)
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import io
import itertools
import json
import math
import os
import platform
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Sequence

import numpy as np

from ...design.errors import ScenarioError
from ...design.params import Gains, PhysicalParams
from ...design.scenario import Scenario
from ..sim.metrics import METRICS, UNITS, MetricOptions

__all__ = ["SweepError", "DaskMissingError", "SchedulerError", "PARAMETERS", "KEY_METRICS",
           "Axis", "SweepSpec", "SweepRun", "SweepResult", "parse_axis", "sweep_runs",
           "seed_values", "default_metric_options", "evaluate_block", "run_sweep",
           "read_results", "plot_sweep"]

#: Parameters a sweep can vary: the gains, ``sigma`` (σ1..σ4 together), the physical parameters.
PARAMETERS = (*Gains.names(), "sigma", *PhysicalParams.names())
#: Metrics drawn in the plots.
KEY_METRICS = ("rms_S11", "max_u", "energy", "settle_time")
#: Sweep modes: one parameter at a time, or the Cartesian product.
MODES = ("oat", "grid")
#: Version of the layout of meta.json / results.csv.
FORMAT = 1

_GROUPS = {"sigma": ("sigma1", "sigma2", "sigma3", "sigma4")}
_TIME_CONSTANTS = ("tau2", "tau3")
_GREEK = (("γ", "gamma"), ("σ", "sigma"), ("τ", "tau"), ("δ", "delta"))
_MAX_VALUES = 100_000
_TARGET_BLOCK_SECONDS = 0.5     # aimed wall time of one compiled call
_SECONDS_PER_STEP = 1.0e-6      # measured cost of one RK4 step with the metrics (order of)
_DPI = 110


class SweepError(ScenarioError):
    """A sweep option is invalid, or the output directory holds another sweep.

    One line naming the option (``dsclab sweep`` exits with status 2).

    Examples
    --------
    >>> str(SweepError('--vary k1', 'lo <= hi', '5:1:3'))
    "--vary k1: expected lo <= hi, got '5:1:3'"
    """


class DaskMissingError(ImportError):
    """``scheduler`` was given but dask.distributed is not installed."""


class SchedulerError(ConnectionError):
    """The Dask scheduler could not be reached."""


# --------------------------------------------------------------------------------------
# what is varied
# --------------------------------------------------------------------------------------

def _canonical_name(text: str) -> str:
    name = text.strip()
    for greek, ascii_name in _GREEK:
        name = name.replace(greek, ascii_name)
    for prefix in ("gains.", "physical."):
        if name.startswith(prefix):
            name = name[len(prefix):]
    if name not in PARAMETERS:
        raise SweepError("--vary", "a gain (k1..k5, gamma1..gamma4, sigma, sigma1..sigma4, "
                         "tau2, tau3, delta1, delta2) or a physical parameter ("
                         + ", ".join(PhysicalParams.names()) + ")", text.strip(),
                         detail="unknown parameter")
    return name


def _number(field_: str, text: str, spec: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise SweepError(field_, "lo:hi:n, log:lo:hi:n or a list v1,v2,... of numbers", spec,
                         detail=f"{text.strip()!r} is not a number") from None
    if not math.isfinite(value):
        raise SweepError(field_, "finite values", spec)
    return value


@dataclass(frozen=True)
class Axis:
    """One varied parameter and its values.

    Attributes
    ----------
    name : str
        A name of :data:`PARAMETERS` (``sigma`` sets σ1..σ4 together).
    values : tuple of float
        The values, in the order they are run.
    spec : str
        The specification as given (``"1:5:5"``, ``"log:0.1:10:5"``, ``"1,2,5"``).
    log : bool
        Whether the values are log-spaced (plots use a log axis).

    Examples
    --------
    >>> a = parse_axis("tau2=log:0.001:0.1:3")
    >>> a.values, a.section, a.fields, a.log
    ((0.001, 0.01, 0.1), 'gains', ('tau2',), True)
    >>> a.base(Scenario.load('paper'))
    0.01
    """

    name: str
    values: tuple[float, ...]
    spec: str
    log: bool = False

    @property
    def section(self) -> str:
        """``"gains"`` or ``"physical"``."""
        return "physical" if self.name in PhysicalParams.names() else "gains"

    @property
    def fields(self) -> tuple[str, ...]:
        """The scenario fields this axis sets."""
        return _GROUPS.get(self.name, (self.name,))

    def base(self, scenario: Scenario) -> float:
        """The scenario's value (NaN for ``sigma`` when σ1..σ4 differ)."""
        table = getattr(scenario, self.section)
        vals = {float(getattr(table, f)) for f in self.fields}
        return vals.pop() if len(vals) == 1 else float("nan")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (for ``meta.json``)."""
        return {"name": self.name, "spec": self.spec, "log": self.log,
                "values": list(self.values)}


def parse_axis(text: str) -> Axis:
    """Parse ``NAME=SPEC``: ``lo:hi:n`` (linear), ``log:lo:hi:n`` (geometric) or ``v1,v2,...``.

    Every gain and physical parameter is positive, so every value must be; ``n``
    must be at least 1, ``lo <= hi`` (``lo = hi`` only with ``n = 1``), and a list
    must not repeat a value.

    Raises
    ------
    SweepError
        One line naming the parameter and what is wrong.

    Examples
    --------
    >>> parse_axis("k1=1:5:5").values
    (1.0, 2.0, 3.0, 4.0, 5.0)
    >>> parse_axis("kt1=0.2,0.25,0.3").values
    (0.2, 0.25, 0.3)
    >>> parse_axis("k9=1:2:2")
    Traceback (most recent call last):
    ...
    dsclab.verify.studies.sweep.SweepError: --vary: expected a gain (k1..k5, ...), got 'k9' (unknown ...)
    >>> parse_axis("tau2=0:0.1:3")
    Traceback (most recent call last):
    ...
    dsclab.verify.studies.sweep.SweepError: --vary tau2: expected positive values (tau2 is a time ...
    >>> parse_axis("k1=log:0:1:3")
    Traceback (most recent call last):
    ...
    dsclab.verify.studies.sweep.SweepError: --vary k1: expected lo > 0 for a log spec, got 'log:0:1:3'
    """
    if not isinstance(text, str) or "=" not in text:
        raise SweepError("--vary", "NAME=SPEC (SPEC: lo:hi:n, log:lo:hi:n or v1,v2,...)", text)
    raw_name, spec = text.split("=", 1)
    name = _canonical_name(raw_name)
    spec = spec.strip()
    where = f"--vary {name}"
    parts = spec.split(":")
    log = False
    if parts[0].strip().lower() == "log":
        log = True
        parts = parts[1:]
        if len(parts) != 3:
            raise SweepError(where, "log:lo:hi:n", spec)
    if len(parts) == 3:
        lo, hi = (_number(where, p, spec) for p in parts[:2])
        try:
            n = int(parts[2].strip())
        except ValueError:
            raise SweepError(where, "an integer number of values n in lo:hi:n", spec) from None
        if n < 1:
            raise SweepError(where, "n >= 1 values", spec)
        if n > _MAX_VALUES:
            raise SweepError(where, f"at most {_MAX_VALUES} values", spec)
        if lo > hi:
            raise SweepError(where, "lo <= hi", spec)
        if lo == hi and n > 1:
            raise SweepError(where, "lo < hi (or n = 1)", spec)
        if log and lo <= 0:
            raise SweepError(where, "lo > 0 for a log spec", spec)
        if n == 1:
            values = np.array([lo])
        else:
            values = np.geomspace(lo, hi, n) if log else np.linspace(lo, hi, n)
            values[0], values[-1] = lo, hi      # exact end points
    elif len(parts) == 1 and spec:
        items = [p for p in spec.split(",")]
        if any(not p.strip() for p in items):
            raise SweepError(where, "lo:hi:n, log:lo:hi:n or a list v1,v2,... of numbers",
                             spec)
        values = np.array([_number(where, p, spec) for p in items])
        if len(set(values.tolist())) != values.size:
            raise SweepError(where, "distinct values", spec)
    else:
        raise SweepError(where, "lo:hi:n, log:lo:hi:n or a list v1,v2,... of numbers", spec)
    if np.any(values <= 0):
        what = (f"{name} is a time constant, s" if name in _TIME_CONSTANTS
                else "every gain and physical parameter is positive")
        raise SweepError(where, f"positive values ({what})", spec)
    return Axis(name, tuple(float(v) for v in values), spec, log)


@dataclass(frozen=True)
class SweepSpec:
    """What a sweep varies (:class:`Axis` per parameter) and how (``oat`` or ``grid``).

    Examples
    --------
    >>> g = SweepSpec.parse(["k1=1,2", "k2=1,2,3"], mode="grid")
    >>> g.n_points, g.points()[:2]
    (6, [('grid', {'k1': 1.0, 'k2': 1.0}), ('grid', {'k1': 1.0, 'k2': 2.0})])
    >>> SweepSpec.parse(["sigma=1e-3,1e-2", "sigma2=1e-3,1e-2"])
    Traceback (most recent call last):
    ...
    dsclab.verify.studies.sweep.SweepError: --vary: expected each parameter varied once, got 'sigma2' (...)
    """

    axes: tuple[Axis, ...]
    mode: str = "oat"

    def __post_init__(self):
        if self.mode not in MODES:
            raise SweepError("--mode", "oat or grid", self.mode)
        if not self.axes:
            raise SweepError("--vary", "at least one NAME=SPEC")
        seen: dict[str, str] = {}
        for a in self.axes:
            for f in a.fields:
                if f in seen:
                    other = seen[f]
                    detail = ("given twice" if other == a.name else
                              f"{'sigma' if 'sigma' in (other, a.name) else other} sets "
                              "sigma1..sigma4")
                    raise SweepError("--vary", "each parameter varied once", a.name,
                                     detail=detail)
                seen[f] = a.name

    @classmethod
    def parse(cls, vary: Sequence[str] | str, *, mode: str = "oat") -> "SweepSpec":
        """From ``NAME=SPEC`` strings (:func:`parse_axis`)."""
        items = [vary] if isinstance(vary, str) else list(vary)
        return cls(tuple(parse_axis(v) for v in items), mode)

    @property
    def names(self) -> tuple[str, ...]:
        """The varied parameters, in order (also the parameter columns of results.csv)."""
        return tuple(a.name for a in self.axes)

    @property
    def n_points(self) -> int:
        """Number of parameter points (runs per seed)."""
        if self.mode == "oat":
            return sum(len(a.values) for a in self.axes)
        return math.prod(len(a.values) for a in self.axes)

    def points(self, scenario: Scenario | None = None) -> list[tuple[str, dict[str, float]]]:
        """(varied, {name: value}) per point, in index order.

        One-at-a-time points name the varied parameter and give the others at the
        scenario's values (NaN without a scenario); grid points are ``"grid"``.
        """
        if self.mode == "grid":
            return [("grid", dict(zip(self.names, combo)))
                    for combo in itertools.product(*(a.values for a in self.axes))]
        base = {a.name: (a.base(scenario) if scenario is not None else float("nan"))
                for a in self.axes}
        return [(a.name, {**base, a.name: v}) for a in self.axes for v in a.values]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (for ``meta.json``)."""
        return {"mode": self.mode, "vary": [a.to_dict() for a in self.axes]}

    def describe(self) -> str:
        """A short phrase: ``"3 parameters one at a time (5 values each)"``, ``"5 × 4 grid"``."""
        sizes = [len(a.values) for a in self.axes]
        if self.mode == "grid":
            return (" × ".join(map(str, sizes)) + " grid of " + ", ".join(self.names))
        each = (f"{sizes[0]} values each" if len(set(sizes)) == 1
                else "/".join(map(str, sizes)) + " values")
        n = len(self.axes)
        return (f"{n} parameter{'s' if n > 1 else ''} one at a time ({each}: "
                + ", ".join(self.names[:6]) + (", ..." if n > 6 else "") + ")")


@dataclass(frozen=True)
class SweepRun:
    """One run of a sweep: its index, point, seed and the scenario fields it changes.

    Attributes
    ----------
    index : int
        Stable position in the sweep: ``point * n_seeds + seed number``.
    varied : str
        The varied parameter (one-at-a-time) or ``"grid"``.
    params : dict
        Value of every varied parameter of the sweep at this point.
    seed : int
        Disturbance seed.
    gains, physical : dict
        Field → value set on the scenario.
    """

    index: int
    varied: str
    params: dict[str, float]
    seed: int
    gains: dict[str, float] = field(default_factory=dict)
    physical: dict[str, float] = field(default_factory=dict)

    def scenario(self, base: Scenario) -> Scenario:
        """``base`` with this run's parameters and seed.

        Examples
        --------
        >>> r = sweep_runs(Scenario.load('paper'), SweepSpec.parse("m_c=20,40"), seeds=2)[3]
        >>> r.index, r.seed, r.scenario(Scenario.load('paper')).physical.m_c
        (3, 1, 40.0)
        """
        return _apply(base, self.gains, self.physical, self.seed)

    def task(self) -> tuple:
        """The picklable ``(index, gains, physical, seed)`` sent to a worker."""
        return (self.index, dict(self.gains), dict(self.physical), self.seed)

    def key(self) -> tuple:
        """(varied, parameter values, seed): what a row of results.csv must repeat."""
        return (self.varied, tuple(self.params.values()), self.seed)


def _apply(base: Scenario, gains: dict, physical: dict, seed: int) -> Scenario:
    changes: dict[str, Any] = {}
    if gains:
        changes["gains"] = base.gains.replace(**gains)
    if physical:
        changes["physical"] = base.physical.replace(**physical)
    if seed != base.disturbance.seed:
        changes["disturbance"] = dataclasses.replace(base.disturbance, seed=int(seed))
    return base.replace(**changes) if changes else base


def seed_values(scenario: Scenario, seeds: int = 1) -> tuple[tuple[int, ...], str | None]:
    """The disturbance seeds of each point, and a note when ``seeds`` is ignored.

    Examples
    --------
    >>> seed_values(Scenario.load('paper'), 3)
    ((0, 1, 2), None)
    >>> seed_values(Scenario.load('paper-noise-free'), 3)[1]
    '--seeds 3 ignored: the scenario has no disturbance, so each point runs once'
    """
    if isinstance(seeds, bool) or not isinstance(seeds, (int, np.integer)) or seeds < 1:
        raise SweepError("--seeds", "a positive integer", seeds)
    dist = scenario.disturbance
    s0 = int(dist.seed)
    if dist.kind == "none" or dist.variance == 0.0:
        note = (None if seeds == 1 else
                f"--seeds {seeds} ignored: the scenario has no disturbance, so each point "
                "runs once")
        return (s0,), note
    return tuple(range(s0, s0 + int(seeds))), None


def sweep_runs(scenario: Scenario, spec: SweepSpec, *, seeds: int = 1) -> list[SweepRun]:
    """Every run of the sweep, in index order (points × seeds)."""
    seed_list, _ = seed_values(scenario, seeds)
    runs = []
    for p, (varied, params) in enumerate(spec.points(scenario)):
        changes: dict[str, dict[str, float]] = {"gains": {}, "physical": {}}
        for a in spec.axes:
            if spec.mode == "grid" or a.name == varied:
                for f in a.fields:
                    changes[a.section][f] = params[a.name]
        for j, s in enumerate(seed_list):
            runs.append(SweepRun(p * len(seed_list) + j, varied, dict(params), s,
                                 dict(changes["gains"]), dict(changes["physical"])))
    return runs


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


def _check_batchable(scenario: Scenario) -> None:
    opts = scenario.simulation
    if opts.integrator != "rk4" or opts.discretization != "continuous":
        raise SweepError("--scenario", "simulation.integrator = 'rk4' and discretization = "
                         "'continuous' (the batched runs use the fixed-step compiled rollout)",
                         f"{opts.integrator}, {opts.discretization}")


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

        from ..sim.batch import BatchRunner
        self.base = base
        self.runner = BatchRunner.for_scenario(base)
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
        from ...design.initial import initial_state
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
        from ..sim.batch import N_ACC
        from ..sim.metrics import finalize, initial_accumulator
        from ..sim.simulation import parameter_vector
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
            m = finalize(a_end[:, j], duration=self.runner.duration, t0=options.t0)
            out.append((int(index), [m[k] for k in METRICS]))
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
    list of (index, [metric values in :data:`METRICS` order])

    Examples
    --------
    >>> s = Scenario.load('paper-noise-free').with_simulation(duration=1.0)
    >>> out = evaluate_block(s.to_dict(), (0.5, 0.1, 1e6), [(7, {'k1': 2.0}, {}, 0)])
    >>> out[0][0], len(out[0][1]) == len(METRICS)
    (7, True)
    """
    t0, band, max_abs = (float(v) for v in options)
    return _evaluator(base)(list(tasks), MetricOptions(t0=t0, band=band, max_abs=max_abs))


def _alive(pid: int) -> bool:
    """Whether process ``pid`` runs (a zombie, killed but not yet reaped, does not)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # pragma: no cover (another user's process: it exists)
        return True
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):  # no /proc: trust kill(pid, 0)
        return True


def _watch_parent(parent: int, interval: float = 0.5) -> None:
    """Exit this worker process when the sweep's process is gone (e.g. it was killed)."""
    ppid = os.getppid()
    while True:
        time.sleep(interval)
        if os.getppid() != ppid or not _alive(parent):
            os._exit(1)


def _init_worker(base: dict, parent: int) -> None:
    """Process-pool initializer: ignore Ctrl-C (the sweep handles it), watch the sweep's
    process, build the compiled runner (or inherit it, when forked)."""
    import signal
    import threading
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True,
                     name="dsclab-sweep-watchdog").start()
    _evaluator(base)


def _start_method() -> str:
    """``fork`` on Linux when this process runs no other thread (the workers inherit the
    loaded runner and ``__main__`` is not imported again), else ``spawn``."""
    import threading
    if sys.platform.startswith("linux") and threading.active_count() == 1:
        return "fork"
    return "spawn"


def _local_blocks(base: Scenario, options: MetricOptions, blocks: list[list[tuple]],
                  workers: int) -> Iterator[list[tuple]]:
    """Evaluate blocks in this process (one worker) or in a pool of spawned processes."""
    opts = tuple(options.vector().tolist())
    if workers <= 1 or len(blocks) <= 1:
        ev = _evaluator(base)
        for b in blocks:
            yield ev(b, options)
        return
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    base_dict = base.to_dict()
    _evaluator(base)   # compile (or find in the cache) once, before the workers load it
    ctx = multiprocessing.get_context(_start_method())
    pool = ProcessPoolExecutor(max_workers=min(workers, len(blocks)), mp_context=ctx,
                               initializer=_init_worker, initargs=(base_dict, os.getpid()))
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
        client = Client(str(scheduler), timeout="20s", set_as_default=False)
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
# results.csv and meta.json
# --------------------------------------------------------------------------------------

def _columns(spec: SweepSpec) -> list[str]:
    return ["index", "varied", *spec.names, "seed", *METRICS]


def _fmt(v) -> str:
    return repr(float(v))


def _row_text(run: SweepRun, metrics: Sequence[float]) -> list[str]:
    return [str(run.index), run.varied, *(_fmt(v) for v in run.params.values()), str(run.seed),
            *(_fmt(v) for v in metrics)]


def _csv_lines(rows: Sequence[Sequence[str]]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows(rows)
    return buf.getvalue()


def _same(a: float, b: float) -> bool:
    return a == b or (a != a and b != b)


def _parse_row(fields: list[str], n_params: int) -> tuple[int, str, tuple, int, list[float]]:
    index = int(fields[0])
    params = tuple(float(v) for v in fields[2:2 + n_params])
    seed = int(fields[2 + n_params])
    metrics = [float(v) for v in fields[3 + n_params:]]
    return index, fields[1], params, seed, metrics


def read_results(path: str | Path) -> list[dict[str, Any]]:
    """The complete rows of a ``results.csv`` as dicts (``index``, ``seed`` int; ``varied`` str;
    the rest float), in file order; a line cut short at the end is left out."""
    path = Path(path)
    text = path.read_text(encoding="utf-8")
    if "\n" not in text:
        return []
    text = text[:text.rindex("\n") + 1]
    reader = csv.reader(io.StringIO(text))
    header = next(reader)
    rows = []
    for fields in reader:
        if len(fields) != len(header):
            continue
        row: dict[str, Any] = {}
        for name, v in zip(header, fields):
            row[name] = v if name == "varied" else (int(v) if name in ("index", "seed")
                                                    else float(v))
        rows.append(row)
    return rows


def _has_rows(results: Path) -> bool:
    """Whether ``results`` has anything after its header line."""
    if not results.exists():
        return False
    with open(results, "rb") as fh:
        fh.readline()
        return bool(fh.read(1))


def _fsync_write(fh, text: str) -> None:
    fh.write(text)
    fh.flush()
    os.fsync(fh.fileno())


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w", encoding="utf-8", newline="") as fh:
        _fsync_write(fh, text)
    os.replace(tmp, path)
    try:  # make the rename durable
        dfd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except OSError:  # pragma: no cover (directories cannot be opened on some systems)
        pass


def _load_rows(results: Path, columns: list[str], runs: list[SweepRun]) -> tuple[dict, bool]:
    """Complete, valid rows of an existing results.csv: index → fields; and whether the file
    must be rewritten (a partial last line or a duplicate was dropped)."""
    raw = results.read_bytes()
    cut = raw.rfind(b"\n") + 1
    dirty = cut != len(raw)
    try:
        text = raw[:cut].decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SweepError("--resume", "a results.csv written by dsclab sweep",
                         detail=f"{results}: {exc.reason} at byte {exc.start}") from None
    lines = list(csv.reader(io.StringIO(text)))
    if not lines:
        return {}, True
    if lines[0] != columns:
        raise SweepError("--resume", "results.csv with the columns of this sweep",
                         detail=f"{results} has the columns {','.join(lines[0])[:80]}...")
    n_params = len(columns) - 3 - len(METRICS)
    rows: dict[int, list[str]] = {}
    for lineno, fields in enumerate(lines[1:], start=2):
        try:
            if len(fields) != len(columns):
                raise ValueError("wrong number of fields")
            index, varied, params, seed, _ = _parse_row(fields, n_params)
        except ValueError as exc:
            raise SweepError("--resume", "complete rows in results.csv",
                             detail=f"line {lineno} of {results}: {exc}") from None
        if not 0 <= index < len(runs):
            raise SweepError("--resume", f"row indices 0..{len(runs) - 1}",
                             detail=f"line {lineno} of {results} has index {index}")
        want = runs[index]
        if (varied != want.varied or seed != want.seed
                or not all(map(_same, params, want.params.values()))):
            raise SweepError("--resume", "rows of the sweep recorded in meta.json",
                             detail=f"line {lineno} of {results} does not match run {index}")
        if index in rows:
            dirty = True
            continue
        rows[index] = fields
    return rows, dirty


def _versions(dask: bool) -> dict[str, str]:
    from importlib import metadata
    names = ["dsclab", "casadi", "numpy", "matplotlib"] + (["dask", "distributed"] if dask else [])
    out = {"python": platform.python_version(), "platform": platform.platform()}
    for n in names:
        try:
            out[n] = metadata.version(n)
        except metadata.PackageNotFoundError:
            out[n] = "not installed"
    return out


def _definition(scenario: Scenario, spec: SweepSpec, seeds: tuple[int, ...],
                options: MetricOptions, columns: list[str], n_runs: int) -> dict:
    return {"format": FORMAT, "scenario": scenario.to_dict(), **spec.to_dict(),
            "seeds": list(seeds), "metric_options": dataclasses.asdict(options),
            "columns": columns, "n_runs": n_runs}


def _sha256(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, separators=(",", ":"))
                          .encode()).hexdigest()


# --------------------------------------------------------------------------------------
# the sweep
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class SweepResult:
    """What :func:`run_sweep` did and wrote.

    Attributes
    ----------
    out, results, meta : Path
        The output directory, ``results.csv`` and ``meta.json``.
    plots : tuple of Path
        PNGs written under ``out/plots``.
    spec : SweepSpec
    scenario : str
        The base scenario's name.
    n_runs, n_kept, n_evaluated, n_diverged : int
        Runs in the sweep; complete rows found (``resume``); runs evaluated now;
        diverged runs in the whole sweep.
    seconds : float
        Wall time of this call (validation, evaluation, plots).
    eval_seconds : float
        Wall time of the evaluation alone (worker start-up included).
    backend : str
        ``"local, N processes"``, ``"this process"`` or ``"dask ADDRESS"``.
    seeds : tuple of int
    notes : tuple of str
    """

    out: Path
    results: Path
    meta: Path
    plots: tuple[Path, ...]
    spec: SweepSpec
    scenario: str
    n_runs: int
    n_kept: int
    n_evaluated: int
    n_diverged: int
    seconds: float
    eval_seconds: float
    backend: str
    seeds: tuple[int, ...] = (0,)
    notes: tuple[str, ...] = ()

    def rows(self) -> list[dict[str, Any]]:
        """The rows of ``results.csv`` (:func:`read_results`)."""
        return read_results(self.results)

    def summary_lines(self) -> list[str]:
        """Per varied parameter: the range of the key metrics and the diverged runs."""
        rows = self.rows()
        lines = []
        groups = ([(a.name, [r for r in rows if r["varied"] == a.name]) for a in self.spec.axes]
                  if self.spec.mode == "oat" else [("grid", rows)])
        for name, sel in groups:
            if not sel:
                continue
            parts = []
            for m in KEY_METRICS:
                v = np.array([r[m] for r in sel], dtype=float)
                v = v[np.isfinite(v)]
                if v.size:
                    parts.append(f"{m} {v.min():.4g}..{v.max():.4g} {UNITS[m]}")
            div = sum(1 for r in sel if r["diverged"])
            parts.append(f"diverged {div}/{len(sel)}")
            lines.append(f"  {name:8s} " + ", ".join(parts))
        return lines

    def report(self) -> str:
        """A few lines for the terminal."""
        rate = self.n_evaluated / self.eval_seconds if self.eval_seconds > 0 else float("inf")
        n_seeds = len(self.seeds)
        head = (f"dsclab sweep: {self.n_runs} runs ({self.spec.describe()}; {n_seeds} "
                f"seed{'s' if n_seeds > 1 else ''}) of scenario {self.scenario!r}: "
                f"{self.n_evaluated} evaluated in {self.eval_seconds:.1f} s ({rate:.1f} runs/s, "
                f"{self.backend})" + (f", {self.n_kept} kept from an earlier run"
                                      if self.n_kept else "")
                + f"; {self.n_diverged} diverged; {self.seconds:.1f} s in all")
        lines = [head, *[f"  note: {n}" for n in self.notes], *self.summary_lines(),
                 f"  {self.results}", f"  {self.meta}"]
        lines += [f"  {p}" for p in self.plots]
        return "\n".join(lines)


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


class _dir_lock:
    """An exclusive POSIX record lock on ``DIR/.lock`` while a sweep writes to ``DIR``.

    The lock belongs to this process (worker processes do not inherit it) and is
    released when the process ends, however it ends.
    """

    def __init__(self, out: Path):
        self.path = out / ".lock"
        self.fd: int | None = None

    def __enter__(self):
        try:
            import fcntl
        except ImportError:  # pragma: no cover (not POSIX: no lock)
            return self
        self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.lockf(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            other = os.pread(self.fd, 32, 0).decode(errors="replace").strip() or "?"
            os.close(self.fd)
            self.fd = None
            raise SweepError("--out", "a directory no other sweep is writing to",
                             str(self.path.parent), detail=f"a sweep (pid {other}) is running "
                                                          "there") from None
        os.ftruncate(self.fd, 0)
        os.pwrite(self.fd, str(os.getpid()).encode(), 0)
        return self

    def __exit__(self, *exc):
        if self.fd is not None:
            os.close(self.fd)     # releases the lock
            self.fd = None
        return False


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
        ``scheduler`` given without dask.distributed, or unreachable.
    """
    t_start = time.perf_counter()
    if not isinstance(spec, SweepSpec):
        raise SweepError("spec", "a SweepSpec", type(spec).__name__)
    _check_batchable(scenario)
    if workers is None:
        from ..sim.batch import default_workers
        workers = default_workers()
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise SweepError("--workers", "a positive integer", workers)
    if block is not None and (isinstance(block, bool) or not isinstance(block, (int, np.integer))
                              or block < 1):
        raise SweepError("--block", "a positive integer", block)
    if resume and force:
        raise SweepError("--resume", "either --resume or --force, not both")
    seed_list, note = seed_values(scenario, seeds)
    notes = (note,) if note else ()
    options = metric_options or default_metric_options(scenario)
    runs = sweep_runs(scenario, spec, seeds=seeds)
    columns = _columns(spec)
    definition = _definition(scenario, spec, seed_list, options, columns, len(runs))
    digest = _sha256(definition)

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise SweepError("--out", "a directory", str(out))
    out.mkdir(parents=True, exist_ok=True)
    with _dir_lock(out), _dask_client(scheduler) as client:   # one sweep at a time in DIR
        results, meta_path, plot_dir = out / "results.csv", out / "meta.json", out / "plots"
        for stale in out.glob(".*.tmp"):
            stale.unlink(missing_ok=True)
        has_rows = _has_rows(results)
        old_meta = None
        if meta_path.exists():
            try:
                old_meta = json.loads(meta_path.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                old_meta = None
        done: dict[int, list[str]] = {}
        if has_rows and resume:
            if old_meta is None or "definition_sha256" not in old_meta:
                raise SweepError("--resume", "a readable meta.json next to results.csv",
                                 detail=f"{meta_path} is missing or unreadable; use --force to "
                                        "start over")
            if old_meta["definition_sha256"] != digest:
                old = old_meta.get("definition", {})
                diff = [k for k in definition
                        if old.get(k) != json.loads(json.dumps(definition[k]))]
                raise SweepError("--resume", f"the sweep recorded in {meta_path}",
                                 detail="this one differs in " + (", ".join(diff) or "its hash")
                                        + "; use --force to start over")
            done, dirty = _load_rows(results, columns, runs)
            if dirty:   # drop a partial last line (or a duplicate): rewrite the complete rows
                _atomic_write(results, _csv_lines([columns, *(done[i] for i in sorted(done))]))
        elif has_rows and not force:
            raise SweepError("--out", "a directory without results, --resume to finish the sweep "
                             "or --force to start over", detail=f"{results} exists")
        if force or not (has_rows and resume):
            for p in (results, meta_path):
                p.unlink(missing_ok=True)
            if plot_dir.is_dir():
                for p in plot_dir.glob("*.png"):
                    p.unlink()
            old_meta = None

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


# --------------------------------------------------------------------------------------
# plots
# --------------------------------------------------------------------------------------

def _new_figure(nrows: int, ncols: int, size, *, layout: str | None = "constrained"):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=size, layout=layout)
    FigureCanvasAgg(fig)
    return fig, np.atleast_1d(fig.subplots(nrows, ncols)).ravel()


def _line_figure(size):
    """A 2×2 figure with fixed margins (constrained layout costs more than the drawing)."""
    fig, axes = _new_figure(2, 2, size, layout=None)
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.08, top=0.93, wspace=0.25, hspace=0.28)
    return fig, axes


def _label(m: str) -> str:
    return f"{m} ({UNITS[m]})" if UNITS[m] != "-" else m


def _log_x(ax, values, *, at_most: int = 6) -> None:
    """Log x axis with ticks at (some of) the swept values, labelled plainly."""
    from matplotlib.ticker import NullFormatter
    vals = sorted({float(v) for v in values if np.isfinite(v) and v > 0})
    ax.set_xscale("log")
    if vals:
        step = max(1, math.ceil(len(vals) / at_most))
        ticks = vals[::step] if vals[::step][-1] == vals[-1] else vals[::step] + [vals[-1]]
        ax.set_xticks(ticks, [f"{v:.3g}" for v in ticks])
    ax.xaxis.set_minor_formatter(NullFormatter())


def _floor_span(ax, y, rel: float = 1e-3) -> None:
    """Show a nearly constant metric as flat (y span at least ``rel`` of its size)."""
    y = np.asarray(y, dtype=float)
    y = y[np.isfinite(y)]
    if y.size == 0:
        return
    mid, span = 0.5 * (y.max() + y.min()), y.max() - y.min()
    need = rel * max(abs(mid), 1e-300)
    if span < need:
        ax.set_ylim(mid - need, mid + need)
    ax.ticklabel_format(axis="y", useOffset=False)


def _oat_figure(axis: Axis, rows: list[dict], base: float, title: str):
    fig, axes = _line_figure((10, 7))
    x = np.array([r[axis.name] for r in rows], dtype=float)
    div = np.array([bool(r["diverged"]) for r in rows])
    xs = np.array(sorted(set(x.tolist())))
    for ax, m in zip(axes, KEY_METRICS):
        y = np.array([r[m] for r in rows], dtype=float)
        ok = np.isfinite(y)
        ax.plot(x[ok], y[ok], ".", color="0.55", ms=4, label="each seed" if len(x) > len(xs)
                else None)
        mean = np.array([np.nanmean(y[(x == v)]) if np.any(ok & (x == v)) else np.nan
                         for v in xs])
        ax.plot(xs, mean, "-o", color="C0", ms=4, lw=1.4, label="mean over seeds"
                if len(x) > len(xs) else m)
        if div.any():
            ax.plot(x[div], np.full(div.sum(), 0.03), "x", color="C3", ms=7, mew=1.6,
                    transform=ax.get_xaxis_transform(), label="diverged", clip_on=False)
        if np.isfinite(base):
            ax.axvline(base, color="0.3", ls=":", lw=1, label="scenario value")
        if axis.log:
            _log_x(ax, xs)
        _floor_span(ax, y)
        ax.set_xlabel(axis.name)
        ax.set_ylabel(_label(m))
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8, loc="best")
    fig.suptitle(title)
    return fig


def _overview_figure(spec: SweepSpec, rows: list[dict], scenario: Scenario, title: str):
    fig, axes = _line_figure((11, 8))
    for ax, m in zip(axes, KEY_METRICS):
        ratios: list[float] = []
        for k, a in enumerate(spec.axes):
            base = a.base(scenario)
            sel = [r for r in rows if r["varied"] == a.name]
            xs = np.array(sorted({r[a.name] for r in sel}))
            if not np.isfinite(base) or base <= 0 or xs.size == 0:
                continue
            y = np.array([np.nanmean([r[m] for r in sel if r[a.name] == v])
                          if any(np.isfinite(r[m]) for r in sel if r[a.name] == v) else np.nan
                          for v in xs])
            ax.plot(xs / base, y, marker="o", ms=3, lw=1.1, color=f"C{k % 10}",
                    ls=("-", "--", ":")[(k // 10) % 3], label=a.name)
            ratios += (xs / base).tolist()
        _log_x(ax, [float(f"{v:.3g}") for v in ratios] + [1.0], at_most=7)
        ax.axvline(1.0, color="0.3", ls=":", lw=1)
        ax.set_xlabel("value / scenario value")
        ax.set_ylabel(_label(m))
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7, ncol=2, loc="best")
    fig.suptitle(title)
    return fig


def _grid_figure(a: Axis, b: Axis, rows: list[dict], title: str):
    fig, axes = _new_figure(2, 2, (11, 8.5))
    ia = {v: i for i, v in enumerate(a.values)}
    ib = {v: i for i, v in enumerate(b.values)}
    div = np.zeros((len(b.values), len(a.values)))
    for r in rows:
        div[ib[r[b.name]], ia[r[a.name]]] += bool(r["diverged"])
    for ax, m in zip(axes, KEY_METRICS):
        tot = np.zeros_like(div)
        cnt = np.zeros_like(div)
        for r in rows:
            v = r[m]
            if np.isfinite(v):
                tot[ib[r[b.name]], ia[r[a.name]]] += v
                cnt[ib[r[b.name]], ia[r[a.name]]] += 1
        with np.errstate(invalid="ignore", divide="ignore"):
            z = np.where(cnt > 0, tot / np.maximum(cnt, 1), np.nan)
        mesh = ax.pcolormesh(np.arange(len(a.values) + 1) - 0.5,
                             np.arange(len(b.values) + 1) - 0.5,
                             np.ma.masked_invalid(z), shading="flat", cmap="viridis")
        fig.colorbar(mesh, ax=ax, label=_label(m))
        jj, ii = np.nonzero(div)
        if jj.size:
            ax.plot(ii, jj, "x", color="C3", ms=8, mew=1.8)
        for axis_obj, setter, ticks in ((a, ax.set_xticks, len(a.values)),
                                        (b, ax.set_yticks, len(b.values))):
            step = max(1, ticks // 8)
            idx = list(range(0, ticks, step))
            setter(idx, [f"{axis_obj.values[i]:.3g}" for i in idx])
        ax.set_xlabel(a.name + (" (log-spaced)" if a.log else ""))
        ax.set_ylabel(b.name + (" (log-spaced)" if b.log else ""))
    n_seeds = max(1, round(len(rows) / div.size))
    fig.suptitle(title + (f" (mean over {n_seeds} seeds)" if n_seeds > 1 else "")
                 + ("; ×: diverged (in any seed)" if div.any() else ""))
    return fig


def _panels_figure(spec: SweepSpec, rows: list[dict], scenario: Scenario, metric: str,
                   title: str):
    """One small panel per parameter: ``metric`` against the parameter."""
    n = len(spec.axes)
    ncols = min(n, 5)
    nrows = math.ceil(n / ncols)
    fig, axes = _new_figure(nrows, ncols, (2.6 * ncols + 0.6, 2.1 * nrows + 0.8),
                            layout=None)
    fig.subplots_adjust(left=0.06, right=0.99, bottom=0.07, top=1 - 0.8 / (2.1 * nrows + 0.8),
                        wspace=0.35, hspace=0.55)
    for ax, a in zip(axes, spec.axes):
        sel = [r for r in rows if r["varied"] in (a.name, "grid")]
        xs = np.array(sorted({r[a.name] for r in sel}))
        y = np.array([np.nanmean([r[metric] for r in sel if r[a.name] == v])
                      if any(np.isfinite(r[metric]) for r in sel if r[a.name] == v) else np.nan
                      for v in xs])
        ax.plot(xs, y, marker="o", ms=3, lw=1.1)
        bad = [r[a.name] for r in sel if r["diverged"]]
        if bad:
            ax.plot(bad, np.full(len(bad), 0.05), "x", color="C3", ms=6, mew=1.4,
                    transform=ax.get_xaxis_transform(), clip_on=False)
        base = a.base(scenario)
        if np.isfinite(base):
            ax.axvline(base, color="0.3", ls=":", lw=1)
        if a.log:
            _log_x(ax, xs, at_most=3)
        _floor_span(ax, y)
        ax.set_title(a.name, fontsize=9)
        ax.tick_params(labelsize=7)
        ax.grid(True, alpha=0.3)
    for ax in axes[n:]:
        ax.set_visible(False)
    fig.suptitle(f"{title}: {_label(metric)} (dotted: scenario value; x: diverged)",
                 fontsize=10)
    return fig


def plot_sweep(spec: SweepSpec, rows: list[dict], out: str | Path, *,
               scenario: Scenario, detail: bool = True) -> list[Path]:
    """Draw the sweep's plots into ``out`` (created); returns the PNGs written.

    One-at-a-time (and a grid of one parameter): with ``detail``, ``oat_NAME.png``
    per parameter, :data:`KEY_METRICS` against the parameter (each seed as a dot,
    the mean over seeds as a line, diverged runs as red crosses at the bottom,
    the scenario's value dotted; log axis for ``log:`` specs); with several
    parameters also ``oat_overview.png`` (every parameter against value /
    scenario value, the key metrics) and ``oat_panels.png`` (one small panel of
    rms_S11 per parameter).  A grid of two parameters: ``grid_A_B.png``,
    heatmaps of the key metrics (mean over seeds; diverged cells crossed).
    Larger grids are not drawn.
    """
    out = Path(out)
    written: list[Path] = []
    title = f"sweep of scenario {scenario.name!r}"
    if spec.mode == "grid" and len(spec.axes) == 2:
        a, b = spec.axes
        out.mkdir(parents=True, exist_ok=True)
        path = out / f"grid_{a.name}_{b.name}.png"
        _grid_figure(a, b, rows, f"{title}: {a.name} × {b.name}").savefig(path, dpi=_DPI)
        return [path]
    if spec.mode == "grid" and len(spec.axes) > 2:
        return []
    out.mkdir(parents=True, exist_ok=True)
    for a in spec.axes if detail else ():
        sel = [r for r in rows if r["varied"] in (a.name, "grid")]
        if not sel:
            continue
        path = out / f"oat_{a.name}.png"
        _oat_figure(a, sel, a.base(scenario), f"{title}: {a.name} varied alone"
                    ).savefig(path, dpi=_DPI)
        written.append(path)
    if len(spec.axes) > 1:
        path = out / "oat_overview.png"
        _overview_figure(spec, rows, scenario, f"{title}: one parameter at a time"
                         ).savefig(path, dpi=_DPI)
        written.append(path)
        path = out / "oat_panels.png"
        _panels_figure(spec, rows, scenario, "rms_S11", title).savefig(path, dpi=_DPI)
        written.append(path)
    return written


# --------------------------------------------------------------------------------------
# command line and main job
# --------------------------------------------------------------------------------------

