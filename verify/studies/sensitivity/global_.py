"""Global sensitivity of the metrics: Morris and Sobol' indices (SALib) over the ranges of a TOML file.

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
>>> s = Scenario.load('paper')
>>> r = Ranges.from_dict({'ranges': {'k1': [2.0, 4.0], 'tau2': {'factor': 2.0}}})
>>> [(x.name, x.low, x.high, x.scale) for x in r.resolve(s)]
[('k1', 2.0, 4.0, 'linear'), ('tau2', 0.005, 0.02, 'log')]
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from ....design.errors import ScenarioError
from ....design.outdir import prepare_output_dir
from ....design.params import Gains, PhysicalParams
from ....design.scenario import Scenario, read_toml
from ....design.usertext import mpl_literal
from ...sim.batch import default_workers
from ...sim.budget import check_study
from ...sim.metrics import METRICS, UNITS, MetricOptions, axis_label
from .common import BATCH, _check_metrics, _metric_options, check_batchable, evaluate_in_batches

__all__ = ["Range", "Ranges", "DEFAULT_RANGES", "GLOBAL_METRICS", "METHODS", "DEFAULT_N",
           "GlobalSensitivity", "global_sensitivity"]

#: The shipped ranges file (``--ranges default``): every gain within ×/÷ 1.3, plus ``dummy``.
DEFAULT_RANGES = Path(__file__).parent.parent / "data" / "sensitivity_ranges.toml"
#: Metrics analysed by :func:`global_sensitivity` unless told otherwise.
GLOBAL_METRICS = ("rms_S11", "rms_S12", "rms_Sbar13", "settle_time", "max_u", "max_u_late",
                  "energy")
#: Global methods.
METHODS = ("morris", "sobol")
#: Default sample size per method: Morris trajectories; Sobol' base sample N
#: (N·(D + 2) runs).  With the default ranges (18 columns) that is 380 and 640
#: runs of the 60 s paper scenario, well under a minute on two cores.
DEFAULT_N = {"morris": 20, "sobol": 32}

_DUMMY = "dummy"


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
    try:
        ok = not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v) and (
            not positive or v > 0)
    except OverflowError:   # an integer beyond the float range
        ok = False
    if not ok:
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
            lines.append(f"{axis_label(name)}: mean "
                         f"{np.mean(self.Y[:, self.metrics.index(name)]):.4g}")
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
            ax.set_xlabel(f"μ* ({UNITS.get(name) or 'dimensionless'}; each range scaled to "
                          "[0, 1])" if sconf is None else "Sobol' index (dimensionless)",
                          fontsize="small")
            if ax is axes[0] or ax in axes[::ncol]:
                ax.set_ylabel("parameter", fontsize="small")
            ax.grid(True, axis="x", lw=0.4, alpha=0.6)
            ax.legend(fontsize="x-small", loc="lower right")
        for ax in axes[m:]:
            ax.set_visible(False)
        fig.suptitle(f"{self.method} global sensitivity, scenario "
                     f"{mpl_literal(repr(self.scenario))} "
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
        out = prepare_output_dir(out)   # OutputError (one line) when out cannot be used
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
        Any of :data:`~dsclab.verify.sim.metrics.METRICS` but ``diverged`` /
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
    opts = _metric_options(scenario, options)
    check_batchable(scenario)
    runs = n * (len(resolved) + (1 if method == "morris" else 2))   # Morris: D + 1, Saltelli: D + 2
    check_study(scenario, runs, field="--n", workers=workers or default_workers(), parallel=BATCH,
                detail=f"n = {n} x {runs // n} runs for {len(resolved)} parameters")
    problem = {"num_vars": len(resolved), "names": [r.name for r in resolved],
               "bounds": [r.bounds for r in resolved]}
    try:
        from SALib.analyze import morris as morris_analyze
        from SALib.analyze import sobol as sobol_analyze
        from SALib.sample import morris as morris_sample
        from SALib.sample import sobol as sobol_sample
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
