"""Sensitivity of the metrics to the gains: local (exact gradients) and global (Morris, Sobol').

Local
-----
:func:`local_sensitivity` differentiates every smooth metric
(:data:`~dsclab.verify.metrics.SMOOTH_METRICS`: rms S11, S12, S̄13 after T0,
the control energy, the final estimates â1..â4) with respect to every gain
(or physical parameter) by reverse-mode automatic differentiation through
the whole compiled rollout of :mod:`dsclab.verify.batch`.  The metrics are
written in CasADi as functions of the final accumulator (rms =
√(∫S²/(T − T0)), energy and â read off it), so the Jacobian ∂J/∂p of all
metrics comes from adjoint sweeps of :data:`ADJOINT_BLOCK` directions each,
run in parallel threads (8 metrics: two sweeps of 4).  One sweep returns the
derivative with respect to all 40 entries of ``q = (phys, gains, dt)`` at
once, so physical parameters cost nothing extra.  The result is reported as
normalized sensitivities ∂ln J/∂ln p = (p/J)·∂J/∂p (a 1 % larger p changes
J by about that many per cent), as a table and a tornado plot.  The
gradients agree with central finite differences of the same rollout to a
relative 10⁻⁵ (``tests/verify/test_sensitivity.py``).

Global
------
:func:`global_sensitivity` samples the parameters over the ranges of a TOML
file (:class:`Ranges`) with SALib (Morris elementary effects or Saltelli /
Sobol' indices, first order and total), evaluates every sample with the
batched runner and returns the indices with bootstrap confidence intervals
(SALib's resampling, seeded).  SALib is the reference implementation of
these estimators (Herman & Usher 2017) and its analyzers give the bootstrap
intervals directly, so nothing here re-implements an estimator.

Ranges file
-----------
A table ``[ranges]``; each key is a gain (``k1`` .. ``delta2``), a physical
parameter (``R`` .. ``dm2``) or ``dummy``, and each value one of ::

    k1 = [2.0, 4.0]                                 # uniform on [2, 4]
    gamma4 = { low = 1e-11, high = 1e-9, scale = "log" }   # log-uniform
    tau2 = { factor = 2.0 }                         # log-uniform on [p/2, 2p], p from the scenario

``dummy`` enters no equation: its index is the estimators' noise floor (an
index not clearly above it means "no detectable effect").  The shipped
default (:data:`DEFAULT_RANGES`, ``--ranges default``) varies every gain
log-uniformly within a factor 1.3 of the scenario's value, plus ``dummy``
(a factor 1.5 makes 6 % of the paper scenario's Morris runs diverge, all with
k3 near its top and k2, k4 high, which the censoring would blur).

Runs that diverge have NaN metrics, which the estimators cannot take: they
are replaced by the largest finite value of the metric over the sample (a
censored "worst"), counted in :attr:`GlobalSensitivity.n_diverged`, and the
0/1 ``diverged`` flag is analysed as one more metric.

Examples
--------
>>> from dsclab.design.scenario import Scenario
>>> from dsclab.verify.metrics import MetricOptions
>>> s = Scenario.load('paper').with_simulation(duration=1.0)
>>> loc = local_sensitivity(s, metrics=('rms_S11', 'energy'), options=MetricOptions(t0=0.5))
>>> loc.gradient.shape, loc.parameters[:2]
((2, 17), ('k1', 'k2'))
>>> bool(loc.normalized[1, 4] > 0)      # over the first second a larger k5 costs energy
True
>>> r = Ranges.from_dict({'ranges': {'k1': [2.0, 4.0], 'tau2': {'factor': 2.0}}})
>>> [(x.name, x.low, x.high, x.scale) for x in r.resolve(s)]
[('k1', 2.0, 4.0, 'linear'), ('tau2', 0.005, 0.02, 'log')]
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Mapping, Sequence

import casadi as ca
import numpy as np

from ..design.errors import ScenarioError
from ..design.functions import N_P, N_X
from ..design.params import Gains, PhysicalParams
from ..design.scenario import BUILTIN_SCENARIOS, Scenario, read_toml
from .cliargs import wants_progress
from .batch import BatchRunner, compiled_chunk, default_workers
from .errors import DivergenceError
from .metrics import _A, METRICS, N_ACC, SMOOTH_METRICS, UNITS, MetricOptions

__all__ = ["ADJOINT_BLOCK", "LocalSensitivity", "local_sensitivity", "metric_expressions",
           "check_batchable", "evaluate_in_batches",
           "Range", "Ranges", "DEFAULT_RANGES", "GLOBAL_METRICS", "METHODS", "DEFAULT_N",
           "GlobalSensitivity", "global_sensitivity", "report_summary",
           "add_sensitivity_parser", "cmd_sensitivity"]

#: Adjoint directions per reverse sweep (the compiled chunk carries ``adj1`` and ``adj4``).
ADJOINT_BLOCK = 4
#: The shipped ranges file (``--ranges default``): every gain within ×/÷ 1.3, plus ``dummy``.
DEFAULT_RANGES = Path(__file__).parent / "data" / "sensitivity_ranges.toml"
#: Metrics analysed by :func:`global_sensitivity` unless told otherwise.
GLOBAL_METRICS = ("rms_S11", "rms_S12", "rms_Sbar13", "settle_time", "max_u", "energy")
#: Global methods.
METHODS = ("morris", "sobol")
#: Default sample size per method: Morris trajectories; Sobol' base sample N
#: (N·(D + 2) runs).  With the default ranges (18 columns) that is 380 and 640
#: runs of the 60 s paper scenario, well under a minute on two cores.
DEFAULT_N = {"morris": 20, "sobol": 32}
#: Scenario evaluations per call of the batched runner (bounds the memory of the inputs).
BATCH = 64

_WRT = {"gains": (Gains.names(), 22), "physical": (PhysicalParams.names(), 0)}
_RMS = {"rms_S11": 0, "rms_S12": 1, "rms_Sbar13": 2}
_DUMMY = "dummy"
assert not set(Gains.names()) & set(PhysicalParams.names())


# --------------------------------------------------------------------------------------
# local sensitivity: reverse-mode AD through the rollout
# --------------------------------------------------------------------------------------

def metric_expressions(a, span, metrics: Sequence[str] = SMOOTH_METRICS):
    """The smooth metrics as expressions of the final accumulator ``a`` (CasADi or NumPy).

    ``span`` = T − T0, the length of the rms window.  Same definitions as
    :func:`~dsclab.verify.metrics.finalize`.

    Examples
    --------
    >>> import numpy as np
    >>> a = np.zeros(16); a[0] = 160.0; a[8] = 7.0; a[10:14] = [1, 2, 3, 4]
    >>> [float(v) for v in metric_expressions(a, 40.0, ('rms_S11', 'energy', 'ahat3'))]
    [2.0, 7.0, 3.0]
    """
    out = []
    for name in metrics:
        if name in _RMS:
            out.append(np.sqrt(a[_A["s2"].start + _RMS[name]] / span)
                       if isinstance(a, np.ndarray) else
                       ca.sqrt(a[_A["s2"].start + _RMS[name]] / span))
        elif name == "energy":
            out.append(a[_A["energy"].start])
        elif name in ("ahat1", "ahat2", "ahat3", "ahat4"):
            out.append(a[_A["ahat"].start + int(name[-1]) - 1])
        else:
            raise ScenarioError("metrics", f"smooth metrics ({', '.join(SMOOTH_METRICS)})", name)
    return ca.vertcat(*out) if not isinstance(a, np.ndarray) else np.array(out, dtype=float)


def _adjoint_chunk(schedule, controller, K: int) -> ca.Function:
    """The batch runner's chunk compiled with its reverse derivatives for 1 and 4 directions."""
    return compiled_chunk(schedule, controller, K, adjoints=(1, ADJOINT_BLOCK))


@lru_cache(maxsize=8)
def _sweep_function(schedule, controller, n_steps: int, K: int, metrics: tuple, blocks: int,
                    threads: int) -> ca.Function:
    """``sweep(X0, a0, q, E, mp, span, S[m×B·blocks]) -> (J, bad, t_bad, Sᵀ ∂J/∂q [40×B·blocks])``.

    One reverse sweep of B = :func:`_block` directions per block, the blocks
    mapped over ``threads`` threads (inputs but ``S`` are broadcast).
    """
    chunk = _adjoint_chunk(schedule, controller, K)
    X0, a0 = ca.MX.sym("X0", N_X), ca.MX.sym("a0", N_ACC)
    q, E = ca.MX.sym("q", N_P + 1), ca.MX.sym("E", 3, n_steps)
    mp, span = ca.MX.sym("mp", 3), ca.MX.sym("span")
    n = n_steps // K
    _, ae = chunk.mapaccum("chunks", n, [0, 1], [0, 1])(X0, a0, ca.repmat(q, 1, n), E,
                                                         ca.repmat(mp, 1, n))
    a = ae[:, -1]
    J = metric_expressions(a, span, metrics)
    S = ca.MX.sym("S", len(metrics), _block(len(metrics)))
    G = ca.jtimes(J, q, S, True)   # reverse mode: Jᵀ S, ADJOINT_BLOCK directions in one sweep
    fn = ca.Function("sensitivity_sweep", [X0, a0, q, E, mp, span, S],
                     [J, a[_A["bad"]], a[_A["t_bad"]], G],
                     ["X0", "a0", "q", "E", "mp", "span", "S"], ["J", "bad", "t_bad", "G"])
    return fn if blocks == 1 else fn.map(blocks, "thread", threads)


def _block(m: int) -> int:
    """Adjoint directions per sweep for ``m`` metrics: 1 for one metric, else :data:`ADJOINT_BLOCK`."""
    return 1 if m == 1 else ADJOINT_BLOCK


def check_batchable(scenario: Scenario) -> Scenario:
    """Refuse, in one line, a scenario the batched runner cannot run (cvodes, sampled-data).

    Examples
    --------
    >>> s = Scenario.load('paper')
    >>> check_batchable(s.with_simulation(integrator='cvodes'))
    Traceback (most recent call last):
    ...
    dsclab.design.errors.ScenarioError: simulation: expected integrator = 'rk4' and discretization = 'continuous' (the batched runner), got 'cvodes, continuous'
    """
    opts = scenario.simulation
    if opts.integrator != "rk4" or opts.discretization != "continuous":
        raise ScenarioError("simulation", "integrator = 'rk4' and discretization = 'continuous' "
                                          "(the batched runner)",
                            f"{opts.integrator}, {opts.discretization}")
    return scenario


def _metric_options(scenario: Scenario, options: MetricOptions | None) -> MetricOptions:
    opts = MetricOptions(max_abs=scenario.simulation.max_abs) if options is None else options
    if not opts.t0 < scenario.simulation.duration:
        raise ScenarioError("t0", f"less than the duration {scenario.simulation.duration:g} s "
                                  "(the rms window [t0, T] must not be empty)", opts.t0)
    return opts


def _check_metrics(metrics: Sequence[str], allowed: Sequence[str], what: str) -> tuple:
    metrics = tuple(metrics)
    bad = [m for m in metrics if m not in allowed]
    if bad or not metrics:
        raise ScenarioError("metrics", f"{what} ({', '.join(allowed)})",
                            bad[0] if bad else list(metrics))
    return metrics


def _prepared(scenario: Scenario, metrics: tuple, options: MetricOptions,
              workers: int | None) -> tuple[ca.Function, list]:
    """The (cached) sweep Function of ``scenario`` and its arguments."""
    runner = BatchRunner.for_scenario(scenario)
    m = len(metrics)
    blocks = math.ceil(m / _block(m))
    workers = default_workers() if workers is None else max(1, int(workers))
    fn = _sweep_function(scenario.reference, scenario.controller, runner.n_steps, runner.chunk,
                         metrics, blocks, min(workers, blocks))
    X0, a0, q, E, mp = runner.inputs(scenario, options)
    seeds = np.zeros((m, blocks * _block(m)))
    seeds[np.arange(m), np.arange(m)] = 1.0
    span = scenario.simulation.duration - options.t0
    return fn, [X0, a0, q, E, mp, span, seeds]


def _jacobian(fn: ca.Function, args: list, m: int,
              options: MetricOptions) -> tuple[np.ndarray, np.ndarray]:
    """(J[m], ∂J/∂q [m×40]) of one run: evaluate the sweep of :func:`_prepared`."""
    J, bad, t_bad, G = fn(*args)
    J = np.asarray(J, dtype=float)[:, 0]
    if float(np.asarray(bad).ravel()[0]):
        raise DivergenceError(time=float(np.asarray(t_bad).ravel()[0]), signal="the closed loop",
                              value=float("nan"), bound=options.max_abs,
                              hint="no gradient of a diverged run")
    G = np.asarray(G, dtype=float)[:, :m]          # column j: Sᵀ-seed j = metric j
    return J, G.T


@dataclass(frozen=True)
class LocalSensitivity:
    """Gradients of smooth metrics with respect to parameters, at one scenario.

    Attributes
    ----------
    metrics, parameters : tuple of str
        Row and column names.
    values : ndarray
        The metrics J (rows).
    point : ndarray
        The parameter values p (columns).
    gradient : ndarray
        ∂J/∂p (metrics × parameters), exact up to round-off.
    seconds, rollout_seconds : float
        Wall time of the gradient (all metrics, all parameters) and of one
        plain rollout of the same scenario, for comparison.
    """

    scenario: str
    metrics: tuple[str, ...]
    parameters: tuple[str, ...]
    values: np.ndarray
    point: np.ndarray
    gradient: np.ndarray
    t0: float
    duration: float
    seconds: float = 0.0
    rollout_seconds: float = 0.0

    @property
    def normalized(self) -> np.ndarray:
        """∂ln J/∂ln p = (p/J)·∂J/∂p (NaN where J = 0)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            J = np.where(self.values == 0.0, np.nan, self.values)
            return self.gradient * self.point[None, :] / J[:, None]

    def table(self, *, normalized: bool = True) -> str:
        """Parameters as rows, metrics as columns: ∂ln J/∂ln p (or ∂J/∂p).

        Examples
        --------
        >>> ls = LocalSensitivity('demo', ('energy',), ('k1', 'k2'), np.array([2.0]),
        ...                       np.array([1.0, 4.0]), np.array([[1.0, -0.25]]), 20.0, 60.0)
        >>> print(ls.table())        # doctest: +NORMALIZE_WHITESPACE
        normalized sensitivities d ln J / d ln p, scenario 'demo' (60 s, rms over t >= 20 s)
        parameter       value     energy
        J                        2
        k1                  1     +0.5
        k2                  4     -0.5
        """
        data = self.normalized if normalized else self.gradient
        what = ("normalized sensitivities d ln J / d ln p" if normalized
                else "gradients dJ/dp")
        w = max(10, *(len(m) + 1 for m in self.metrics))
        lines = [f"{what}, scenario {self.scenario!r} ({self.duration:g} s, rms over "
                 f"t >= {self.t0:g} s)",
                 f"{'parameter':<10}{'value':>10}  " + "".join(f"{m:<{w}}" for m in self.metrics),
                 f"{'J':<10}{'':>10}  " + "".join(f"{v:<{w}.4g}" for v in self.values)]
        for j, p in enumerate(self.parameters):
            lines.append(f"{p:<10}{self.point[j]:>10.4g}  "
                         + "".join(f"{data[i, j]:<+{w}.3g}" for i in range(len(self.metrics))))
        return "\n".join(line.rstrip() for line in lines)

    def ranking(self, metric: str, *, top: int = 3) -> list[tuple[str, float]]:
        """The ``top`` parameters with the largest |∂ln J/∂ln p| for ``metric``.

        Examples
        --------
        >>> ls = LocalSensitivity('demo', ('energy',), ('k1', 'k2'), np.array([2.0]),
        ...                       np.array([1.0, 4.0]), np.array([[1.0, -0.5]]), 20.0, 60.0)
        >>> ls.ranking('energy', top=1)
        [('k2', -1.0)]
        """
        row = self.normalized[self.metrics.index(metric)]
        order = np.argsort(-np.nan_to_num(np.abs(row), nan=-1.0), kind="stable")[:top]
        return [(self.parameters[j], float(row[j])) for j in order]

    def figure(self):
        """The tornado plot: per metric, bars of ∂ln J/∂ln p sorted by size (a Figure)."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        m = len(self.metrics)
        ncol = min(4, m)
        nrow = math.ceil(m / ncol)
        fig = Figure(figsize=(3.6 * ncol, 0.22 * len(self.parameters) * nrow + 1.2 * nrow + 0.6),
                     layout="constrained")
        FigureCanvasAgg(fig)
        axes = np.atleast_1d(fig.subplots(nrow, ncol, squeeze=False).ravel())
        S = self.normalized
        for i, name in enumerate(self.metrics):
            ax = axes[i]
            row = np.nan_to_num(S[i])
            order = np.argsort(np.abs(row), kind="stable")   # largest on top
            y = np.arange(len(order))
            ax.barh(y, row[order], color=np.where(row[order] >= 0, "C3", "C0"), height=0.7)
            ax.set_yticks(y, [self.parameters[j] for j in order], fontsize="small")
            ax.axvline(0.0, color="k", lw=0.6)
            lim = max(1e-12, float(np.max(np.abs(row))))
            ax.set_xlim(-1.15 * lim, 1.15 * lim)
            ax.set_title(f"{name} = {self.values[i]:.3g} {UNITS.get(name, '')}".rstrip(),
                         fontsize="medium")
            ax.set_xlabel("∂ln J / ∂ln p", fontsize="small")
            ax.grid(True, axis="x", lw=0.4, alpha=0.6)
        for ax in axes[m:]:
            ax.set_visible(False)
        fig.suptitle(f"local sensitivity (reverse-mode AD through the run), scenario "
                     f"{self.scenario!r}: a 1 % larger p changes J by ≈ bar %")
        return fig

    def tornado(self, path: str | Path) -> Path:
        """Write the tornado plot (:meth:`figure`) to ``path`` (PNG)."""
        path = Path(path)
        self.figure().savefig(path, dpi=130)
        return path

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: names, values, gradient and normalized sensitivities, timings."""
        def clean(x):
            return [[None if not np.isfinite(v) else float(v) for v in row] for row in x]
        return {"scenario": self.scenario, "duration": self.duration, "t0": self.t0,
                "metrics": list(self.metrics), "parameters": list(self.parameters),
                "values": [float(v) for v in self.values],
                "point": [float(v) for v in self.point],
                "gradient": clean(self.gradient), "normalized": clean(self.normalized),
                "seconds": self.seconds, "rollout_seconds": self.rollout_seconds}

    def save(self, out: str | Path) -> dict[str, Path]:
        """Write ``sensitivity_local.txt``, ``.json`` and ``tornado.png`` to ``out``."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        files = {"sensitivity_local.txt": out / "sensitivity_local.txt",
                 "sensitivity_local.json": out / "sensitivity_local.json"}
        files["sensitivity_local.txt"].write_text(self.report() + "\n", encoding="utf-8")
        files["sensitivity_local.json"].write_text(json.dumps(self.to_dict(), indent=2) + "\n",
                                                   encoding="utf-8")
        files["tornado.png"] = self.tornado(out / "tornado.png")
        return files

    def report(self) -> str:
        """The table, the cost, and the three largest parameters per metric."""
        lines = [self.table(), ""]
        if self.seconds:
            ratio = (f" = {self.seconds / self.rollout_seconds:.1f}x one rollout "
                     f"({self.rollout_seconds:.3f} s)" if self.rollout_seconds else "")
            lines.append(f"gradient of {len(self.metrics)} metrics w.r.t. all parameters by "
                         f"reverse-mode AD in {self.seconds:.3f} s{ratio}")
        for name in self.metrics:
            lines.append(f"  {name:<11} most sensitive to " + ", ".join(
                f"{p} ({s:+.2g})" for p, s in self.ranking(name)))
        return "\n".join(lines)


def local_sensitivity(scenario: Scenario, *, metrics: Sequence[str] = SMOOTH_METRICS,
                      wrt: str = "gains", options: MetricOptions | None = None,
                      workers: int | None = None) -> LocalSensitivity:
    """Exact gradients of smooth metrics w.r.t. the gains (or physical parameters).

    Parameters
    ----------
    scenario
        The run (RK4, continuous controller; any horizon that is a whole
        number of chunks, as for :class:`~dsclab.verify.batch.BatchRunner`).
    metrics
        A subset of :data:`~dsclab.verify.metrics.SMOOTH_METRICS`.
    wrt
        ``"gains"`` (17 columns), ``"physical"`` (22) or ``"all"`` (39); one
        reverse sweep yields all of them.
    options
        Metric settings (T0 of the rms window); default
        ``MetricOptions(max_abs=scenario.simulation.max_abs)``.
    workers
        Threads for the adjoint blocks (default: the machine's cores).

    Raises
    ------
    ScenarioError
        For an unknown metric or ``wrt``, or T0 ≥ the duration.
    DivergenceError
        When the run diverges (its gradient is meaningless).
    """
    if wrt not in ("gains", "physical", "all"):
        raise ScenarioError("wrt", "one of 'gains', 'physical', 'all'", wrt)
    metrics = _check_metrics(metrics, SMOOTH_METRICS, "smooth metrics")
    check_batchable(scenario)
    opts = _metric_options(scenario, options)
    runner = BatchRunner.for_scenario(scenario)
    fn, fargs = _prepared(scenario, metrics, opts, workers)   # built (compiled) once, cached
    t0 = time.perf_counter()
    J, G = _jacobian(fn, fargs, len(metrics), opts)
    seconds = time.perf_counter() - t0
    args = fargs[:5]
    t1 = time.perf_counter()
    runner.run(*args)
    rollout = time.perf_counter() - t1
    parts = ("physical", "gains") if wrt == "all" else (wrt,)
    names = tuple(n for w in parts for n in _WRT[w][0])
    cols = np.concatenate([np.arange(_WRT[w][1], _WRT[w][1] + len(_WRT[w][0])) for w in parts])
    point = np.asarray(args[2], dtype=float)[cols]
    return LocalSensitivity(scenario.name, metrics, names, J, point, G[:, cols], opts.t0,
                            scenario.simulation.duration, seconds, rollout)


# --------------------------------------------------------------------------------------
# global sensitivity: ranges file, SALib sampling and analysis over the batched runner
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Range:
    """One sampled parameter: name, section (``gains``, ``physical``, ``dummy``), bounds, scale.

    Examples
    --------
    >>> Range('k1', 'gains', 2.0, 8.0, 'log').to_unit(np.array([0.5]))
    array([4.])
    """

    name: str
    section: str
    low: float
    high: float
    scale: str = "linear"

    @property
    def bounds(self) -> list[float]:
        """The bounds SALib samples on (log10 of the bounds for a log scale)."""
        if self.scale == "log":
            return [math.log10(self.low), math.log10(self.high)]
        return [self.low, self.high]

    def from_sample(self, x: np.ndarray) -> np.ndarray:
        """Parameter values of SALib's samples ``x`` (in :attr:`bounds`)."""
        return np.power(10.0, x) if self.scale == "log" else np.asarray(x, dtype=float)

    def to_unit(self, u: np.ndarray) -> np.ndarray:
        """Parameter values at fractions ``u`` ∈ [0, 1] of the range."""
        lo, hi = self.bounds
        return self.from_sample(lo + (hi - lo) * np.asarray(u, dtype=float))


def _section(name: str) -> str | None:
    if name in Gains.names():
        return "gains"
    if name in PhysicalParams.names():
        return "physical"
    if name == _DUMMY:
        return "dummy"
    return None


def _num(fieldname: str, v: Any, *, positive: bool = True) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or (
            positive and v <= 0):
        raise ScenarioError(fieldname, "a positive number" if positive else "a number", v)
    return float(v)


@dataclass(frozen=True)
class Ranges:
    """The ranges of a global sensitivity study (see the module docstring for the format).

    Entries are kept as written; :meth:`resolve` turns relative ones
    (``factor``) into bounds around a scenario's values.

    Examples
    --------
    >>> Ranges.from_dict({'ranges': {'k1': [4.0, 2.0]}})
    Traceback (most recent call last):
    ...
    dsclab.design.errors.ScenarioError: ranges.k1: expected [low, high] with low < high, got [4.0, 2.0]
    >>> Ranges.from_dict({'ranges': {'kk': [1, 2]}})    # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    dsclab.design.errors.ScenarioError: ranges.kk: expected a gain (k1, ...), a physical parameter (R, ...) or 'dummy' (unknown parameter)
    """

    entries: tuple[tuple[str, Mapping[str, Any]], ...]
    source: str = "ranges"

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "ranges") -> "Ranges":
        """Validate a parsed document with a ``[ranges]`` table."""
        if not isinstance(data, Mapping):
            raise ScenarioError(source, "a table", type(data).__name__)
        unknown = [k for k in data if k != "ranges"]
        if unknown:
            raise ScenarioError(unknown[0], "only a [ranges] table", detail="unknown field")
        table = data.get("ranges")
        if not isinstance(table, Mapping) or not table:
            raise ScenarioError("ranges", "a non-empty table of parameter = [low, high]",
                                None if table is None else table,
                                detail="missing" if table is None else None)
        entries = []
        for name, spec in table.items():
            f = f"ranges.{name}"
            if _section(name) is None:
                raise ScenarioError(f, f"a gain ({Gains.names()[0]}, ...), a physical parameter "
                                       f"({PhysicalParams.names()[0]}, ...) or 'dummy'",
                                    detail="unknown parameter")
            positive = name != _DUMMY
            if isinstance(spec, list):
                if len(spec) != 2:
                    raise ScenarioError(f, "[low, high] (two numbers)", spec)
                lo, hi = (_num(f, v, positive=positive) for v in spec)
                if not lo < hi:
                    raise ScenarioError(f, "[low, high] with low < high", spec)
                entries.append((name, {"low": lo, "high": hi, "scale": "linear"}))
            elif isinstance(spec, Mapping):
                keys = set(spec)
                if keys == {"factor"}:
                    fac = _num(f"{f}.factor", spec["factor"])
                    if not fac > 1:
                        raise ScenarioError(f"{f}.factor", "a number > 1", spec["factor"])
                    if name == _DUMMY:
                        raise ScenarioError(f, "low and high for 'dummy' (it has no scenario "
                                               "value to scale)", dict(spec))
                    entries.append((name, {"factor": fac}))
                elif keys in ({"low", "high"}, {"low", "high", "scale"}):
                    scale = spec.get("scale", "linear")
                    if scale not in ("linear", "log"):
                        raise ScenarioError(f"{f}.scale", "'linear' or 'log'", scale)
                    positive = positive or scale == "log"
                    lo = _num(f"{f}.low", spec["low"], positive=positive)
                    hi = _num(f"{f}.high", spec["high"], positive=positive)
                    if not lo < hi:
                        raise ScenarioError(f, "low < high", dict(spec))
                    entries.append((name, {"low": lo, "high": hi, "scale": scale}))
                else:
                    raise ScenarioError(f, "{ low, high[, scale] } or { factor }", dict(spec))
            else:
                raise ScenarioError(f, "[low, high] or an inline table", spec)
        return cls(tuple(entries), source)

    @classmethod
    def load(cls, path: str | Path | None = None) -> "Ranges":
        """Read a ranges TOML file (``None`` or ``"default"``: :data:`DEFAULT_RANGES`)."""
        path = DEFAULT_RANGES if path is None or str(path) == "default" else Path(path)
        return cls.from_dict(read_toml(path, what="a readable ranges file"), source=str(path))

    @property
    def names(self) -> tuple[str, ...]:
        """Parameter names, in file order."""
        return tuple(n for n, _ in self.entries)

    def resolve(self, scenario: Scenario) -> tuple[Range, ...]:
        """Absolute :class:`Range` objects (``factor`` entries around ``scenario``'s values)."""
        out = []
        for name, spec in self.entries:
            section = _section(name)
            if "factor" in spec:
                p = getattr(getattr(scenario, section), name)
                out.append(Range(name, section, p / spec["factor"], p * spec["factor"], "log"))
            else:
                out.append(Range(name, section, spec["low"], spec["high"], spec["scale"]))
        return tuple(out)


def _apply(scenario: Scenario, ranges: Sequence[Range], row: np.ndarray) -> Scenario:
    gains = {r.name: float(v) for r, v in zip(ranges, row) if r.section == "gains"}
    phys = {r.name: float(v) for r, v in zip(ranges, row) if r.section == "physical"}
    changes = {}
    if gains:
        changes["gains"] = scenario.gains.replace(**gains)
    if phys:
        changes["physical"] = scenario.physical.replace(**phys)
    return scenario.replace(**changes) if changes else scenario


def evaluate_in_batches(scenarios: Sequence[Scenario], *, workers: int | None = None,
                        options: MetricOptions | None = None, progress: bool = False,
                        desc: str = "runs") -> list[dict]:
    """Metrics of many scenarios (same schedule and horizon), :data:`BATCH` at a time.

    :meth:`BatchRunner.evaluate` on slices of :data:`BATCH` scenarios, so the
    disturbance inputs of a large study never sit in memory at once (a 60 s
    run's are 1.4 MB), with an optional progress bar.
    """
    if not scenarios:
        return []
    check_batchable(scenarios[0])
    runner = BatchRunner.for_scenario(scenarios[0])
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(scenarios), unit="run", desc=desc, leave=False)
    rows: list[dict] = []
    try:
        for i in range(0, len(scenarios), BATCH):
            part = scenarios[i:i + BATCH]
            rows += runner.evaluate(part, workers=workers, options=options)
            if bar is not None:
                bar.update(len(part))
    finally:
        if bar is not None:
            bar.close()
    return rows


@dataclass
class GlobalSensitivity:
    """Indices of a Morris or Sobol' study, with bootstrap confidence intervals.

    Attributes
    ----------
    method : str
        ``"morris"`` or ``"sobol"``.
    ranges : tuple of Range
        What was sampled.
    metrics : tuple of str
        What was analysed (``diverged`` is appended when some runs diverged).
    indices : dict
        metric → index name → array over parameters.  Morris: ``mu_star``,
        ``mu_star_conf`` (half-width of the bootstrap interval), ``mu``,
        ``sigma``; Sobol': ``S1``, ``S1_conf``, ``ST``, ``ST_conf``.
    X, Y : ndarray
        The samples (parameter values, runs × parameters) and the metrics
        (runs × metrics, diverged runs censored, see the module docstring).
    n, seed, n_runs, n_diverged : int
    conf_level : float
    seconds : float
    """

    method: str
    scenario: str
    ranges: tuple
    metrics: tuple
    indices: dict
    X: np.ndarray
    Y: np.ndarray
    n: int
    seed: int
    n_runs: int
    n_diverged: int
    conf_level: float
    seconds: float
    files: dict = field(default_factory=dict)

    @property
    def parameters(self) -> tuple[str, ...]:
        """Parameter names (columns of :attr:`X`, entries of each index array)."""
        return tuple(r.name for r in self.ranges)

    def _keys(self) -> tuple[str, str, str | None, str | None]:
        return (("mu_star", "mu_star_conf", "sigma", None) if self.method == "morris"
                else ("ST", "ST_conf", "S1", "S1_conf"))

    def table(self) -> str:
        """One block per metric: the indices and their confidence half-widths."""
        main, conf, second, sconf = self._keys()
        pct = f"{100 * self.conf_level:g}%"
        head = (f"{self.method} sensitivity, scenario {self.scenario!r}: "
                f"{len(self.ranges)} parameters, n = {self.n}, {self.n_runs} runs, seed "
                f"{self.seed}" + (f", {self.n_diverged} diverged (censored)"
                                  if self.n_diverged else ""))
        lines = [head]
        for name in self.metrics:
            ind = self.indices[name]
            lines.append("")
            lines.append(f"{name} ({UNITS.get(name, '-')}): mean {np.mean(self.Y[:, self.metrics.index(name)]):.4g}")
            if self.method == "morris":
                lines.append(f"  {'parameter':<10}{'mu*':>11}{'±' + pct:>11}{'mu':>11}"
                             f"{'sigma':>11}{'rank':>6}")
            else:
                lines.append(f"  {'parameter':<10}{'ST':>9}{'±' + pct:>9}{'S1':>9}"
                             f"{'±' + pct:>9}{'rank':>6}")
            order = np.argsort(-np.nan_to_num(ind[main], nan=-np.inf), kind="stable")
            rank = np.empty(len(order), dtype=int)
            rank[order] = np.arange(1, len(order) + 1)
            for j, p in enumerate(self.parameters):
                if self.method == "morris":
                    lines.append(f"  {p:<10}{ind['mu_star'][j]:>11.3g}{ind['mu_star_conf'][j]:>11.2g}"
                                 f"{ind['mu'][j]:>11.3g}{ind['sigma'][j]:>11.3g}{rank[j]:>6}")
                else:
                    lines.append(f"  {p:<10}{ind['ST'][j]:>9.3f}{ind['ST_conf'][j]:>9.3f}"
                                 f"{ind['S1'][j]:>9.3f}{ind['S1_conf'][j]:>9.3f}{rank[j]:>6}")
        return "\n".join(lines)

    def report(self) -> str:
        """The table and the time taken."""
        return self.table() + f"\n\n{self.n_runs} runs in {self.seconds:.1f} s"

    def figure(self):
        """Bars of the main index per metric with the confidence intervals (a Figure)."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        main, conf, second, sconf = self._keys()
        m = len(self.metrics)
        ncol = min(4, m)
        nrow = math.ceil(m / ncol)
        fig = Figure(figsize=(3.6 * ncol, (0.25 * len(self.ranges) + 1.2) * nrow + 0.5),
                     layout="constrained")
        FigureCanvasAgg(fig)
        axes = fig.subplots(nrow, ncol, squeeze=False).ravel()
        y = np.arange(len(self.ranges))[::-1]
        for ax, name in zip(axes, self.metrics):
            ind = self.indices[name]
            if sconf is not None:   # Sobol': S1 next to ST
                ax.barh(y + 0.2, ind[second], 0.4, xerr=ind[sconf], color="C1", label=second,
                        error_kw={"lw": 0.7})
                ax.barh(y - 0.2, ind[main], 0.4, xerr=ind[conf], color="C0", label=main,
                        error_kw={"lw": 0.7})
            else:
                ax.barh(y, ind[main], 0.6, xerr=ind[conf], color="C0", label=main,
                        error_kw={"lw": 0.7})
            ax.set_yticks(y, self.parameters, fontsize="small")
            ax.set_title(name, fontsize="medium")
            ax.grid(True, axis="x", lw=0.4, alpha=0.6)
            ax.legend(fontsize="x-small", loc="lower right")
        for ax in axes[m:]:
            ax.set_visible(False)
        fig.suptitle(f"{self.method} global sensitivity, scenario {self.scenario!r} "
                     f"({self.n_runs} runs; bars: {100 * self.conf_level:g}% bootstrap intervals)")
        return fig

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: settings, ranges and every index (NaN as null)."""
        def clean(v):
            return [None if not np.isfinite(x) else float(x) for x in np.asarray(v, dtype=float)]
        return {"method": self.method, "scenario": self.scenario, "n": self.n, "seed": self.seed,
                "n_runs": self.n_runs, "n_diverged": self.n_diverged,
                "conf_level": self.conf_level, "seconds": self.seconds,
                "ranges": [{"name": r.name, "section": r.section, "low": r.low, "high": r.high,
                            "scale": r.scale} for r in self.ranges],
                "metrics": list(self.metrics),
                "indices": {m: {k: clean(v) for k, v in ind.items()}
                            for m, ind in self.indices.items()}}

    def save(self, out: str | Path) -> dict[str, Path]:
        """Write ``sensitivity_<method>.txt``, ``.json``, ``.png`` to ``out``."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        stem = f"sensitivity_{self.method}"
        files = {f"{stem}.txt": out / f"{stem}.txt", f"{stem}.json": out / f"{stem}.json",
                 f"{stem}.png": out / f"{stem}.png"}
        files[f"{stem}.txt"].write_text(self.report() + "\n", encoding="utf-8")
        files[f"{stem}.json"].write_text(json.dumps(self.to_dict(), indent=2) + "\n",
                                         encoding="utf-8")
        self.figure().savefig(files[f"{stem}.png"], dpi=130)
        self.files.update(files)
        return files


def _censor(Y: np.ndarray) -> np.ndarray:
    Y = Y.copy()
    for j in range(Y.shape[1]):
        col = Y[:, j]
        bad = ~np.isfinite(col)
        if bad.any():
            col[bad] = np.max(col[~bad]) if (~bad).any() else 0.0
    return Y


def global_sensitivity(scenario: Scenario, ranges: Ranges | str | Path | None = None, *,
                       method: str = "morris", n: int | None = None, seed: int = 0,
                       workers: int | None = None, metrics: Sequence[str] = GLOBAL_METRICS,
                       num_levels: int = 4, conf_level: float = 0.95, num_resamples: int = 1000,
                       options: MetricOptions | None = None,
                       progress: bool = False) -> GlobalSensitivity:
    """Morris or Sobol' indices of ``metrics`` over ``ranges``, by the batched runner.

    Parameters
    ----------
    scenario
        The base run; each sample replaces the sampled gains / physical parameters.
    ranges
        :class:`Ranges`, a ranges TOML path, or None / ``"default"`` for
        :data:`DEFAULT_RANGES`.
    method
        ``"morris"`` (``n`` trajectories of D + 1 runs, ``num_levels`` grid
        levels) or ``"sobol"`` (Saltelli's scheme with base sample ``n``, a
        power of 2: n·(D + 2) runs; first-order and total indices).
    n
        Sample size (default :data:`DEFAULT_N`).
    seed
        Seeds the sampler and the bootstrap.
    metrics
        Any of :data:`~dsclab.verify.metrics.METRICS` but ``diverged`` /
        ``diverged_time``.
    conf_level, num_resamples
        Of the bootstrap confidence intervals.

    Raises
    ------
    ScenarioError
        For a bad method, n, seed, metric or ranges file.
    """
    t_start = time.perf_counter()
    if method not in METHODS:
        raise ScenarioError("method", "one of 'morris', 'sobol'", method)
    n = DEFAULT_N[method] if n is None else n
    if isinstance(n, bool) or not isinstance(n, int) or n < 2:
        raise ScenarioError("n", "an integer >= 2", n)
    if method == "sobol" and n & (n - 1):
        raise ScenarioError("n", "a power of 2 for sobol (Saltelli's sequence)", n)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError("seed", "a non-negative integer", seed)
    allowed = tuple(m for m in METRICS if m not in ("diverged", "diverged_time"))
    metrics = _check_metrics(metrics, allowed, "metrics")
    if not isinstance(ranges, Ranges):
        ranges = Ranges.load(ranges)
    resolved = ranges.resolve(scenario)
    opts = MetricOptions(max_abs=scenario.simulation.max_abs) if options is None else options
    problem = {"num_vars": len(resolved), "names": [r.name for r in resolved],
               "bounds": [r.bounds for r in resolved]}
    try:
        from SALib.analyze import morris as morris_analyze, sobol as sobol_analyze
        from SALib.sample import morris as morris_sample, sobol as sobol_sample
    except ImportError:
        raise ScenarioError("method", "SALib installed for the global methods "
                                      "(pip install SALib)", method) from None
    if method == "morris":
        Xs = morris_sample.sample(problem, n, num_levels=num_levels, seed=seed)
    else:
        Xs = sobol_sample.sample(problem, n, calc_second_order=False, seed=seed)
    X = np.column_stack([r.from_sample(Xs[:, j]) for j, r in enumerate(resolved)])
    scenarios = [_apply(scenario, resolved, row) for row in X]
    rows = evaluate_in_batches(scenarios, workers=workers, options=opts, progress=progress,
                     desc=f"sensitivity {method}")
    div = np.array([r["diverged"] for r in rows], dtype=float)
    names = metrics + (("diverged",) if 0 < div.sum() < len(rows) else ())
    Y = _censor(np.array([[r[m] for m in names] for r in rows], dtype=float))
    indices = {}
    for j, name in enumerate(names):
        y = Y[:, j]
        if method == "morris":
            res = morris_analyze.analyze(problem, Xs, y, num_resamples=num_resamples,
                                         conf_level=conf_level, num_levels=num_levels, seed=seed)
            indices[name] = {k: np.asarray(res[k], dtype=float)
                             for k in ("mu_star", "mu_star_conf", "mu", "sigma")}
        else:
            with np.errstate(divide="ignore", invalid="ignore"):
                res = sobol_analyze.analyze(problem, y, calc_second_order=False,
                                            num_resamples=num_resamples, conf_level=conf_level,
                                            seed=seed)
            indices[name] = {k: np.asarray(res[k], dtype=float)
                             for k in ("S1", "S1_conf", "ST", "ST_conf")}
    return GlobalSensitivity(method, scenario.name, resolved, names, indices, X, Y, n, seed,
                             len(rows), int(div.sum()), conf_level,
                             time.perf_counter() - t_start)


# --------------------------------------------------------------------------------------
# report notebook, command line
# --------------------------------------------------------------------------------------

def report_summary(scenario: Scenario) -> str:
    """A few lines for the derivation report: the local sensitivity table of ``scenario``.

    One gradient of every smooth metric w.r.t. every gain (about 10 rollouts'
    worth of time); the global methods are left to ``dsclab sensitivity``.
    """
    if isinstance(scenario, (str, Path)):
        scenario = Scenario.load(scenario)
    try:
        loc = local_sensitivity(scenario)
    except (DivergenceError, ScenarioError, ValueError) as exc:
        return f"local sensitivity not available for this scenario: {exc}"
    return loc.report()


def add_sensitivity_parser(sub) -> Any:
    """Add the ``sensitivity`` subcommand to the subparsers ``sub`` of ``dsclab``; returns it.

    Examples
    --------
    >>> import argparse
    >>> p = argparse.ArgumentParser(); sub = p.add_subparsers(dest='command')
    >>> _ = add_sensitivity_parser(sub)
    >>> a = p.parse_args(['sensitivity', '--method', 'sobol', '--n', '64'])
    >>> a.method, a.n, a.seed, a.ranges, str(a.out)
    ('sobol', 64, 0, 'default', 'out/sensitivity')
    """
    import argparse

    from .cliargs import nonneg_float, nonneg_int, positive_int
    count = positive_int("integer")
    seed = nonneg_int("seed")
    nonneg = nonneg_float("seconds", unit="")

    p = sub.add_parser(
        "sensitivity", help="sensitivity of the metrics to the gains: local AD gradients, "
                            "Morris or Sobol' indices",
        description="--method local: exact gradients (reverse-mode AD through the whole run) of "
                    "every smooth metric w.r.t. every gain, as normalized sensitivities "
                    "d ln J / d ln p; writes DIR/sensitivity_local.txt, .json, tornado.png. "
                    "--method morris|sobol: global indices over the ranges of a TOML file "
                    "([ranges] k1 = [2.0, 4.0], gamma4 = {low = 1e-11, high = 1e-9, scale = "
                    "\"log\"}, tau2 = {factor = 2}), evaluated with the batched runner, with "
                    "bootstrap confidence intervals (SALib); writes DIR/sensitivity_METHOD.txt, "
                    ".json, .png.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--method", choices=("local",) + METHODS, default="local",
                   help="local gradients or a global method")
    p.add_argument("--scenario", default="paper", metavar="paper|FILE.toml",
                   help="built-in scenario (%s) or a scenario TOML file"
                        % ", ".join(BUILTIN_SCENARIOS))
    p.add_argument("--ranges", default="default", metavar="FILE.toml",
                   help="ranges of the global methods ('default': every gain within x/÷ 1.3 "
                        "of the scenario, plus a dummy)")
    p.add_argument("--n", type=count, default=None,
                   help="sample size: Morris trajectories or Sobol' base sample (power of 2) "
                        f"(default {DEFAULT_N['morris']} / {DEFAULT_N['sobol']})")
    p.add_argument("--seed", type=seed, default=0, help="seed of the sampler and the bootstrap")
    p.add_argument("--t0", type=nonneg, default=MetricOptions().t0, metavar="SECONDS",
                   help="start of the rms window (and of max |S|, the band)")
    p.add_argument("--workers", type=count, default=None,
                   help="threads (default: the machine's cores)")
    p.add_argument("--out", type=Path, default=Path("out/sensitivity"), metavar="DIR",
                   help="output directory")
    p.add_argument("--progress", choices=("auto", "on", "off"), default="auto",
                   help="progress bar on stderr (auto = when stderr is a terminal)")
    return p


def cmd_sensitivity(args) -> int:
    """Run ``dsclab sensitivity`` for parsed ``args``; returns the exit status.

    Bad input raises :class:`~dsclab.design.errors.ScenarioError` (``main``
    prints it in one line, status 2); a diverged run raises
    :class:`~dsclab.verify.errors.DivergenceError` (status 1).
    """
    scenario = Scenario.load(args.scenario)
    progress = wants_progress(args)
    t0 = getattr(args, "t0", MetricOptions().t0)
    if not t0 < scenario.simulation.duration:
        raise ScenarioError("--t0", f"less than the scenario's duration "
                                    f"{scenario.simulation.duration:g} s", t0)
    opts = MetricOptions(t0=t0, max_abs=scenario.simulation.max_abs)
    if args.method == "local":
        if args.n is not None:
            raise ScenarioError("--n", "no sample size with --method local (it is exact)", args.n)
        if args.ranges != "default":
            raise ScenarioError("--ranges", "no ranges with --method local", args.ranges)
        result = local_sensitivity(scenario, workers=args.workers, options=opts)
    else:
        ranges = Ranges.load(args.ranges)
        try:
            result = global_sensitivity(scenario, ranges, method=args.method, n=args.n,
                                        seed=args.seed, workers=args.workers, options=opts,
                                        progress=progress)
        except ScenarioError as exc:   # name the option, as the command line spells it
            if exc.field not in ("n", "seed", "method"):
                raise
            raise ScenarioError(f"--{exc.field}", exc.expected,
                                getattr(args, exc.field)) from None
    files = result.save(args.out)
    print(result.report())
    for p in files.values():
        print(f"wrote {p}")
    return 0
