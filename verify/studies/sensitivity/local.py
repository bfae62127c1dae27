"""Local sensitivity of the smooth metrics: exact gradients by reverse-mode AD through the run.

:func:`local_sensitivity` differentiates every smooth metric
(:data:`~dsclab.verify.sim.metrics.SMOOTH_METRICS`: rms S11, S12, S̄13 after T0,
the control energy, the final estimates â1..â4) with respect to every gain
(or physical parameter) by reverse-mode automatic differentiation through
the whole compiled rollout of :mod:`dsclab.verify.sim.batch`.  The metrics are
written in CasADi as functions of the final accumulator (rms =
√(∫S²/(T − T0)), energy and â read off it), so the Jacobian ∂J/∂p of all
metrics comes from one forward pass that keeps the state before every step
(the checkpoints, 144 B per step) and reverse passes of :data:`ADJOINT_BLOCK`
directions each over them, last step first, in parallel threads (8 metrics: two
blocks of 4; :func:`~dsclab.verify.sim.batch.compiled_gradient`): no step is
integrated twice.  One reverse pass returns the derivative with respect to all
40 entries of ``q = (phys, gains, dt)`` at once, so physical parameters cost
nothing extra.  The result is reported as
normalized sensitivities ∂ln J/∂ln p = (p/J)·∂J/∂p (a 1 % larger p changes
J by about that many per cent), as a table and a tornado plot.  The
gradients agree with central finite differences of the same rollout to a
relative 10⁻⁵ (``tests/verify/studies/test_sensitivity.py``).

A metric whose normalized sensitivities are all at most :data:`ZERO_ATOL`
(its gradient is zero to round-off: nothing in the parameters moves it) is
said so in the report and drawn greyed in the tornado plot; parameters that
move no metric by more than that are listed (:meth:`LocalSensitivity.zero_metrics`,
:meth:`LocalSensitivity.inert_parameters`).  The peaks max |u|, max |i_a| and
their late versions are not smooth and have no gradient here: the sweep and
the global methods cover them.

Examples
--------
>>> from dsclab.design.scenario import Scenario
>>> from dsclab.verify.sim.metrics import MetricOptions
>>> s = Scenario.load('paper').with_simulation(duration=1.0)
>>> loc = local_sensitivity(s, metrics=('rms_S11', 'energy'), options=MetricOptions(t0=0.5))
>>> loc.gradient.shape, loc.parameters[:2]
((2, 17), ('k1', 'k2'))
>>> bool(loc.normalized[1, 4] > 0)      # over the first second a larger k5 costs energy
True
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, Sequence

import casadi as ca
import numpy as np

from ....design.errors import ScenarioError
from ....design.functions import N_P, N_X, X_LAYOUT
from ....design.outdir import prepare_output_dir
from ....design.params import Gains, PhysicalParams
from ....design.scenario import Scenario
from ....design.usertext import mpl_literal
from ...sim.batch import GRADIENT_SLOTS, BatchRunner, compiled_gradient, default_workers
from ...sim.budget import check_gradient
from ...sim.errors import DivergenceError
from ...sim.metrics import _A, N_ACC, SMOOTH_METRICS, MetricOptions, with_unit
from .common import _check_metrics, _metric_options, check_batchable

__all__ = ["ADJOINT_BLOCK", "ZERO_ATOL", "LocalSensitivity", "local_sensitivity", "metric_expressions",
           "metric_gradients", "initial_state_jacobian", "report_summary"]

#: Adjoint directions per reverse pass (the gradient library carries reverse chunks of 1 and 4).
ADJOINT_BLOCK = 4
#: A normalized sensitivity |∂ln J/∂ln p| at most this counts as zero (round-off of the
#: adjoint sweep is ~1e-12 relative; a 1 % change of p then moves J by < 1e-11).
ZERO_ATOL = 1e-9

_WRT = {"gains": (Gains.names(), 22), "physical": (PhysicalParams.names(), 0)}
_RMS = {"rms_S11": 0, "rms_S12": 1, "rms_Sbar13": 2}


# --------------------------------------------------------------------------------------
# local sensitivity: reverse-mode AD through the rollout
# --------------------------------------------------------------------------------------

def metric_expressions(a, span, metrics: Sequence[str] = SMOOTH_METRICS):
    """The smooth metrics as expressions of the final accumulator ``a`` (CasADi or NumPy).

    ``span`` = T − T0, the length of the rms window.  Same definitions as
    :func:`~dsclab.verify.sim.metrics.finalize`.

    Examples
    --------
    >>> import numpy as np
    >>> a = np.zeros(N_ACC); a[0] = 160.0; a[8] = 7.0; a[10:14] = [1, 2, 3, 4]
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


@lru_cache(maxsize=8)
def _sweep_function(schedule, controller, n_steps: int, K: int, metrics: tuple, blocks: int,
                    threads: int, with_x0: bool = False) -> ca.Function:
    """``sweep(X0, a0, q, E, mp, span, S[m×B·blocks]) -> (J, bad, t_bad, Sᵀ ∂J/∂q [40×B·blocks])``.

    One forward pass that keeps the state before every step (the checkpoints,
    :func:`~dsclab.verify.sim.batch.checkpoint_bytes`), then one reverse pass of
    B = :func:`_block` directions per block over the checkpoints in reverse time
    order, the blocks in ``threads`` parallel threads chunk by chunk: no step is
    integrated twice (each reverse step re-evaluates its own step in registers).
    """
    grad = compiled_gradient(schedule, controller, K)
    B = _block(len(metrics))
    X0, a0 = ca.MX.sym("X0", N_X), ca.MX.sym("a0", N_ACC)
    q, E = ca.MX.sym("q", N_P + 1), ca.MX.sym("E", 3, n_steps)
    mp, span = ca.MX.sym("mp", 3), ca.MX.sym("span")
    S = ca.MX.sym("S", len(metrics), B * blocks)
    n = n_steps // K
    # chunk by chunk, each keeping its own checkpoints (a mapaccum would copy them once
    # per level of its nesting)
    X, a, checkpoints = X0, a0, []
    for c in range(n):
        X, a, Xc = grad.forward(X, a, q, E[:, c * K:(c + 1) * K], mp)
        checkpoints.append(Xc)
    a_sym, span_sym = ca.MX.sym("a", N_ACC), ca.MX.sym("span")
    J_sym = metric_expressions(a_sym, span_sym, metrics)
    seeds = ca.Function("metric_seeds", [a_sym, span_sym, S],
                        [J_sym, ca.jtimes(J_sym, a_sym, S, True)])
    J, seed = seeds(a, span, S)                       # seed: the adjoint of the final accumulator
    ahat = list(range(_A["ahat"].start, _A["ahat"].stop))
    # â at the end is the final state's â: its adjoint seeds the state; the sums' adjoints
    # (GRADIENT_SLOTS) stay constant through the run
    lam = ca.vertcat(ca.MX.zeros(X_LAYOUT["ahat"].start, B * blocks), seed[ahat, :],
                     ca.MX.zeros(N_X - X_LAYOUT["ahat"].stop, B * blocks))
    C = seed[list(GRADIENT_SLOTS), :]
    W = ca.vertcat(lam, ca.MX.zeros(N_P + 1, B * blocks))
    W = ca.horzcat(*[ca.vec(W[:, j * B:(j + 1) * B]) for j in range(blocks)])
    rev = grad.reverse[B]
    per_chunk = rev
    if blocks > 1:      # the blocks of directions in parallel threads, chunk by chunk
        mapped = rev.map(blocks, "thread", threads)
        args = [ca.MX.sym("W", rev.size1_in(0), blocks), ca.MX.sym("X", N_X, K),
                ca.MX.sym("q", N_P + 1), ca.MX.sym("E", 3, K), ca.MX.sym("mp", 3),
                ca.MX.sym("C", len(GRADIENT_SLOTS), B * blocks)]
        per_chunk = ca.Function("reverse_blocks", args, [mapped(*args)])   # broadcasts X, E
    # last chunk first, each reading its own checkpoints (no reversed copy of the run)
    for c in range(n - 1, -1, -1):
        W = per_chunk(W, checkpoints[c], q, E[:, c * K:(c + 1) * K], mp, C)
    G = ca.horzcat(*[ca.reshape(W[:, j], N_X + N_P + 1, B)[N_X:, :] for j in range(blocks)])
    if with_x0:     # also Sᵀ ∂J/∂X0, the adjoint of the initial state (for gains that set X0)
        L = ca.horzcat(*[ca.reshape(W[:, j], N_X + N_P + 1, B)[:N_X, :] for j in range(blocks)])
        return ca.Function("sensitivity_sweep_x0", [X0, a0, q, E, mp, span, S],
                           [J, a[_A["bad"]], a[_A["t_bad"]], G, L],
                           ["X0", "a0", "q", "E", "mp", "span", "S"],
                           ["J", "bad", "t_bad", "G", "L"])
    return ca.Function("sensitivity_sweep", [X0, a0, q, E, mp, span, S],
                       [J, a[_A["bad"]], a[_A["t_bad"]], G],
                       ["X0", "a0", "q", "E", "mp", "span", "S"], ["J", "bad", "t_bad", "G"])


def _block(m: int) -> int:
    """Adjoint directions per sweep for ``m`` metrics: 1 for one metric, else :data:`ADJOINT_BLOCK`."""
    return 1 if m == 1 else ADJOINT_BLOCK


def _prepared(scenario: Scenario, metrics: tuple, options: MetricOptions,
              workers: int | None, *, with_x0: bool = False) -> tuple[ca.Function, list]:
    """The (cached) sweep Function of ``scenario`` and its arguments (``with_x0``: it also
    returns the adjoint of the initial state)."""
    runner = BatchRunner.for_scenario(scenario)
    m = len(metrics)
    blocks = math.ceil(m / _block(m))
    workers = default_workers() if workers is None else max(1, int(workers))
    fn = _sweep_function(scenario.reference, scenario.controller, runner.n_steps, runner.chunk,
                         metrics, blocks, min(workers, blocks), with_x0)
    X0, a0, q, E, mp = runner.inputs(scenario, options)
    seeds = np.zeros((m, blocks * _block(m)))
    seeds[np.arange(m), np.arange(m)] = 1.0
    span = scenario.simulation.duration - options.t0
    return fn, [X0, a0, q, E, mp, span, seeds]


def _jacobian(fn: ca.Function, args: list, m: int,
              options: MetricOptions) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(J[m], ∂J/∂q [m×40], ∂J/∂X0 [m×18] or None) of one run: evaluate the sweep of
    :func:`_prepared` (the last only for a sweep built ``with_x0``)."""
    out = fn(*args)
    J, bad, t_bad, G = out[:4]
    J = np.asarray(J, dtype=float)[:, 0]
    if float(np.asarray(bad).ravel()[0]):
        raise DivergenceError(time=float(np.asarray(t_bad).ravel()[0]), signal="the closed loop",
                              value=float("nan"), bound=options.max_abs,
                              hint="no gradient of a diverged run")
    G = np.asarray(G, dtype=float)[:, :m]          # column j: Sᵀ-seed j = metric j
    L = np.asarray(out[4], dtype=float)[:, :m].T if len(out) > 4 else None
    return J, G.T, L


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

    def zero_metrics(self, *, atol: float = ZERO_ATOL) -> tuple[str, ...]:
        """Metrics whose every normalized sensitivity is at most ``atol`` (gradient ≈ 0).

        Examples
        --------
        >>> ls = LocalSensitivity('demo', ('energy', 'ahat4'), ('k1', 'k2'), np.array([2.0, 1.0]),
        ...                       np.array([1.0, 4.0]), np.array([[1.0, 0.0], [0.0, 1e-14]]),
        ...                       20.0, 60.0)
        >>> ls.zero_metrics(), ls.inert_parameters()
        (('ahat4',), ('k2',))
        """
        S = np.nan_to_num(np.abs(self.normalized), nan=0.0)
        return tuple(m for i, m in enumerate(self.metrics) if np.all(S[i] <= atol))

    def inert_parameters(self, *, atol: float = ZERO_ATOL) -> tuple[str, ...]:
        """Parameters whose normalized sensitivity is at most ``atol`` for every metric."""
        S = np.nan_to_num(np.abs(self.normalized), nan=0.0)
        return tuple(p for j, p in enumerate(self.parameters) if np.all(S[:, j] <= atol))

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
        zero = self.zero_metrics()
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
            ax.set_title(with_unit(f"{name} = {self.values[i]:.3g}", name), fontsize="medium")
            ax.set_xlabel("∂ln J / ∂ln p (dimensionless)", fontsize="small")
            if i % ncol == 0:
                ax.set_ylabel("parameter", fontsize="small")
            ax.grid(True, axis="x", lw=0.4, alpha=0.6)
            if name in zero:
                ax.set_facecolor("0.93")
                ax.text(0.5, 0.5, f"gradient zero\n(|∂ln J/∂ln p| ≤ {ZERO_ATOL:g}\nfor every "
                        "parameter)", transform=ax.transAxes, ha="center", va="center",
                        color="0.35", fontsize="small")
        for ax in axes[m:]:
            ax.set_visible(False)
        fig.suptitle(f"local sensitivity (reverse-mode AD through the run), scenario "
                     f"{mpl_literal(repr(self.scenario))}: a 1 % larger p changes J by ≈ bar %")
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
                "seconds": self.seconds, "rollout_seconds": self.rollout_seconds,
                "zero_atol": ZERO_ATOL, "zero_gradient": list(self.zero_metrics()),
                "negligible_parameters": list(self.inert_parameters())}

    def save(self, out: str | Path) -> dict[str, Path]:
        """Write ``sensitivity_local.txt``, ``.json`` and ``tornado.png`` to ``out``."""
        out = prepare_output_dir(out)   # OutputError (one line) when out cannot be used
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
        zero = self.zero_metrics()
        for name in self.metrics:
            if name in zero:
                lines.append(f"  {name:<11} gradient zero: |d ln J / d ln p| <= {ZERO_ATOL:g} "
                             "for every parameter (no parameter moves it)")
                continue
            lines.append(f"  {name:<11} most sensitive to " + ", ".join(
                f"{p} ({s:+.2g})" for p, s in self.ranking(name)))
        inert = self.inert_parameters()
        if inert:
            lines.append(f"  negligible parameters (|d ln J / d ln p| <= {ZERO_ATOL:g} for every "
                         "metric): " + ", ".join(inert))
        return "\n".join(lines)


def local_sensitivity(scenario: Scenario, *, metrics: Sequence[str] = SMOOTH_METRICS,
                      wrt: str = "gains", options: MetricOptions | None = None,
                      workers: int | None = None) -> LocalSensitivity:
    """Exact gradients of smooth metrics w.r.t. the gains (or physical parameters).

    Parameters
    ----------
    scenario
        The run (RK4, continuous controller; any horizon that is a whole
        number of chunks, as for :class:`~dsclab.verify.sim.batch.BatchRunner`).
    metrics
        A subset of :data:`~dsclab.verify.sim.metrics.SMOOTH_METRICS`.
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
    if scenario.actuator.active:   # the reverse sweep differentiates the unconstrained loop
        raise ScenarioError("actuator", "no [actuator] limits for the local sensitivity (its "
                            "gradients are those of the unconstrained loop; use --method morris "
                            "or sobol, which run the limits)", "limits set")
    opts = _metric_options(scenario, options)
    check_gradient(scenario, blocks=math.ceil(len(metrics) / _block(len(metrics))))
    runner = BatchRunner.for_scenario(scenario)
    # built (compiled) once, cached; with the adjoint of X(0), which the gains set
    fn, fargs = _prepared(scenario, metrics, opts, workers, with_x0=True)
    t0 = time.perf_counter()
    J, G, L = _jacobian(fn, fargs, len(metrics), opts)
    start, n_g = _WRT["gains"][1], len(Gains.names())
    G[:, start:start + n_g] += L @ initial_state_jacobian(scenario)   # the total derivative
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
# report notebook
# --------------------------------------------------------------------------------------

def report_summary(scenario: Scenario) -> str:
    """A few lines for the derivation report: the local sensitivity table of ``scenario``.

    One gradient of every smooth metric w.r.t. every gain (about 6 to 8 rollouts'
    worth of time on 2 cores); the global methods are left to ``dsclab sensitivity``.
    """
    if isinstance(scenario, (str, Path)):
        scenario = Scenario.load(scenario)
    try:
        loc = local_sensitivity(scenario)
    except (DivergenceError, ScenarioError, ValueError) as exc:
        return f"local sensitivity not available for this scenario: {exc}"
    return loc.report()


# --------------------------------------------------------------------------------------
# a small public helper for optimizers (the tuner of ``dsclab tune``)
# --------------------------------------------------------------------------------------

def metric_gradients(scenario: Scenario, metrics: Sequence[str], *,
                     options: MetricOptions | None = None,
                     workers: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(J, dJ/dgains) of smooth ``metrics`` for one run, total derivative: through q *and* X(0).

    The gains set the filters' initial state (x2f(0) = x̄2(0), x3f(0) = x̄3(0), which
    depend on k1..k5): the total derivative is ∂J/∂gains + (∂J/∂X0)·(∂X0/∂gains), with
    ∂J/∂X0 the adjoint of the initial state from the same reverse sweep as
    :func:`local_sensitivity` (one checkpointed forward pass + reverse passes) and
    ∂X0/∂gains exact from CasADi (the DSC controller; central differences of the
    closed-form initial state otherwise).  ``dJ/dgains`` is ``len(metrics) × 17``
    with the columns in :meth:`~dsclab.design.params.Gains.names` order.

    Raises
    ------
    ScenarioError
        For an unknown metric, or a scenario the batched runner cannot run.
    DivergenceError
        When the run diverges.

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> s = Scenario.load('paper').with_simulation(duration=1.0)
    >>> J, G = metric_gradients(s, ('rms_S11',), options=MetricOptions(t0=0.5))
    >>> J.shape, G.shape
    ((1,), (1, 17))
    """
    metrics = _check_metrics(metrics, SMOOTH_METRICS, "smooth metrics")
    check_batchable(scenario)
    opts = _metric_options(scenario, options)
    fn, fargs = _prepared(scenario, metrics, opts, workers, with_x0=True)
    J, G, L = _jacobian(fn, fargs, len(metrics), opts)
    start, n_g = _WRT["gains"][1], len(Gains.names())
    return J, G[:, start:start + n_g] + L @ initial_state_jacobian(scenario)


def initial_state_jacobian(scenario: Scenario) -> np.ndarray:
    """∂X(0)/∂gains (18 × 17): how the gains move the initial state the simulator builds.

    Only the filter states depend on the gains, through
    :func:`~dsclab.design.initial.initial_controller_state`: a filter state left out
    of the scenario starts on its input (x2f(0) = x̄2(0), x3f(0) = x̄3(0)) and moves
    with the gains; one the scenario gives (``initial.x2f``, ``initial.x3f``) does not.

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> D = initial_state_jacobian(Scenario.paper())
    >>> D.shape, bool(np.all(D[:10] == 0)), bool(np.any(D[10:14] != 0))
    ((18, 17), True, True)
    """
    from ....design.initial import initial_controller_state, initial_state
    g0 = np.asarray(scenario.gains.vector(), dtype=float)
    if scenario.controller.kind == "dsc":
        g = ca.MX.sym("g", g0.size)
        xc0 = initial_controller_state(scenario, g)
        D = np.zeros((N_X, g0.size))
        D[X_LAYOUT["x2f"].start:, :] = np.asarray(
            ca.Function("dxc0", [g], [ca.jacobian(xc0, g)])(g0), dtype=float)
        return D
    D = np.zeros((N_X, g0.size))
    names = Gains.names()
    for j, name in enumerate(names):
        h = 1e-6 * max(1.0, abs(g0[j]))
        up = scenario.replace(gains=scenario.gains.replace(**{name: g0[j] + h}))
        dn = scenario.replace(gains=scenario.gains.replace(**{name: max(g0[j] - h, g0[j] * 0.5)}))
        D[:, j] = (initial_state(up) - initial_state(dn)) / (g0[j] + h - max(g0[j] - h, g0[j] * 0.5))
    return D
