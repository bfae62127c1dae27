"""Robustness: Monte Carlo over the physical parameters and the disturbance seed.

:func:`montecarlo` draws ``n`` variants of a scenario: every physical
parameter p of :class:`~dsclab.design.params.PhysicalParams` becomes
p·(1 + U(−spread, spread)), independently, and the disturbance gets a new
seed (the controller's gains stay as designed — the question is how the
paper's design copes with a robot that is not the one it was tuned for).
All variants are evaluated with the batched runner; the result gives

* histograms of the metrics (:meth:`MonteCarlo.figure`); a metric that takes
  the same value in every run (:func:`~dsclab.verify.sim.metrics.constant_metrics`:
  max |u| is the spike at t = 0, which depends on neither the robot nor the
  disturbance) is not drawn: its panel is greyed and says so, as does the report,
* the fraction of runs that stay within the tracking band: not diverged, and
  max |S11|, max |S12| ≤ ``band`` over t ≥ T0 (the same T0 as the rms),
* the worst cases (largest rms position error √(rms S11² + rms S12²); diverged
  runs first, earliest divergence first), written out as scenario files that
  reproduce them: ``dsclab simulate --scenario worst-01.toml`` or
  :func:`~dsclab.verify.sim.simulation.simulate` + :func:`~dsclab.verify.sim.metrics.trace_metrics`
  give the same metrics (to round-off, ≤ 1e-12 relative in the tests).

The draws come from ``numpy.random.default_rng(seed)``: factors first
(n × 22, in :meth:`PhysicalParams.names` order), then the n disturbance
seeds, so the same ``seed`` gives the same study.

Examples
--------
>>> parse_spread("20%"), parse_spread(0.05), parse_spread("0.3")
(0.2, 0.05, 0.3)
>>> parse_spread("120%")
Traceback (most recent call last):
...
dsclab.design.errors.ScenarioError: --spread: expected a fraction in [0, 1) such as 0.2 or '20%', got '120%'
>>> from dsclab.design.scenario import Scenario
>>> s = Scenario.load('paper').with_simulation(duration=1.0)
>>> variants, factors, seeds = perturbed_scenarios(s, n=3, spread=0.1, seed=7)
>>> factors.shape, bool(np.all(np.abs(factors - 1) <= 0.1)), len(set(seeds))
((3, 22), True, 3)
>>> mc = montecarlo(s, n=4, spread=0.1, seed=1, options=MetricOptions(t0=0.5), worst=1)
>>> mc.n, len(mc.rows), 0.0 <= mc.fraction_in_band <= 1.0
(4, 4, True)
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ...design.errors import ScenarioError
from ...design.outdir import prepare_output_dir
from ...design.params import PhysicalParams
from ...design.scenario import Scenario
from ...design.usertext import mpl_literal
from ..sim.batch import default_workers
from ..sim.budget import check_study, check_window
from ..sim.metrics import UNITS, Constant, MetricOptions, constant_metrics, position_error
from .sensitivity import check_batchable, evaluate_in_batches
from .sensitivity.common import BATCH

__all__ = ["parse_spread", "perturbed_scenarios", "MonteCarlo", "montecarlo",
           "HISTOGRAM_METRICS"]

#: Metrics drawn as histograms (``max_pos`` = max(max |S11|, max |S12|) after T0, against the
#: band; ``max_u``, ``max_ia`` over the whole run, ``*_late`` over t ≥ T0).
HISTOGRAM_METRICS = ("rms_S11", "rms_S12", "rms_Sbar13", "max_pos", "settle_time", "max_u",
                     "max_u_late", "energy", "max_ia", "max_ia_late")
_UNITS = {**UNITS, "max_pos": "m"}
_SEED_MAX = 2**31 - 1


def parse_spread(value) -> float:
    """A spread as a fraction: ``"20%"``, ``"0.2"`` or ``0.2`` → 0.2, in [0, 1).

    Raises
    ------
    ScenarioError
        Naming ``--spread``, for anything else (a spread of 100 % or more
        would allow non-positive parameters).
    """
    got = value
    try:
        if isinstance(value, bool):
            raise ValueError
        if isinstance(value, str):
            text = value.strip()
            frac = float(text[:-1]) / 100.0 if text.endswith("%") else float(text)
        elif isinstance(value, (int, float)):
            frac = float(value)
        else:
            raise ValueError
    except ValueError:
        frac = float("nan")
    if not (math.isfinite(frac) and 0.0 <= frac < 1.0):
        raise ScenarioError("--spread", "a fraction in [0, 1) such as 0.2 or '20%'", got)
    return round(frac, 12)


def perturbed_scenarios(scenario: Scenario, *, n: int, spread: float, seed: int = 0
                        ) -> tuple[list[Scenario], np.ndarray, np.ndarray]:
    """``n`` variants of ``scenario`` (physical parameters × (1 ± spread), new disturbance seeds).

    Returns
    -------
    scenarios, factors (n × 22), seeds (n,)
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ScenarioError("--n", "a positive integer", n)
    spread = parse_spread(spread)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError("--seed", "a non-negative integer", seed)
    rng = np.random.default_rng(seed)
    names = PhysicalParams.names()
    factors = 1.0 + rng.uniform(-spread, spread, size=(n, len(names)))
    seeds = rng.integers(0, _SEED_MAX, size=n)
    return [_variant(scenario, factors[i], int(seeds[i])) for i in range(n)], factors, seeds


@dataclass
class MonteCarlo:
    """A Monte Carlo study (see :func:`montecarlo`).

    Attributes
    ----------
    rows : list of dict
        Metrics per run (:func:`~dsclab.verify.sim.metrics.finalize`), plus
        ``max_pos`` and ``in_band``.
    factors, seeds : ndarray
        The draws (n × 22 factors on the physical parameters; disturbance seeds).
    nominal : dict
        The metrics of the unperturbed scenario.
    worst : list of int
        Run indices, worst first.
    """

    scenario: Scenario
    n: int
    spread: float
    seed: int
    band: float
    options: MetricOptions
    rows: list
    factors: np.ndarray
    seeds: np.ndarray
    nominal: dict
    worst: list
    seconds: float
    files: dict = field(default_factory=dict)

    @property
    def diverged(self) -> int:
        """Number of runs that diverged."""
        return int(sum(r["diverged"] for r in self.rows))

    @property
    def fraction_in_band(self) -> float:
        """Fraction of runs that did not diverge and kept max |S11|, |S12| ≤ band after T0."""
        return float(np.mean([r["in_band"] for r in self.rows]))

    def values(self, metric: str) -> np.ndarray:
        """``metric`` over the runs (NaN for diverged runs)."""
        return np.array([r[metric] for r in self.rows], dtype=float)

    def statistics(self) -> dict[str, dict[str, float]]:
        """Per metric of :data:`HISTOGRAM_METRICS`: mean, std, min, p5, median, p95, max (finite runs)."""
        out = {}
        for m in HISTOGRAM_METRICS:
            v = self.values(m)
            v = v[np.isfinite(v)]
            if v.size == 0:
                out[m] = {k: float("nan") for k in ("mean", "std", "min", "p5", "median", "p95",
                                                    "max")}
                continue
            out[m] = {"mean": float(v.mean()), "std": float(v.std()), "min": float(v.min()),
                      "p5": float(np.percentile(v, 5)), "median": float(np.median(v)),
                      "p95": float(np.percentile(v, 95)), "max": float(v.max())}
        return out

    def constant(self) -> dict[str, Constant]:
        """The metrics of :data:`HISTOGRAM_METRICS` with one value in every run (not drawn)."""
        return constant_metrics(self.rows, HISTOGRAM_METRICS)

    def drivers(self, metric: str = "rms_pos", *, top: int = 3) -> list[tuple[str, float]]:
        """The physical parameters most rank-correlated (Spearman) with ``metric`` over the runs.

        ``"rms_pos"`` is √(rms S11² + rms S12²).  Diverged runs count as the worst.
        """
        from scipy.stats import spearmanr
        y = (np.array([position_error(r) for r in self.rows]) if metric == "rms_pos"
             else self.values(metric))
        y = np.where(np.isfinite(y), y, np.inf)
        if self.n < 3 or np.all(y == y[0]):
            return []
        rho = np.array([spearmanr(self.factors[:, j], y)[0]
                        for j in range(self.factors.shape[1])])
        rho = np.nan_to_num(rho)
        order = np.argsort(-np.abs(rho), kind="stable")[:top]
        return [(PhysicalParams.names()[j], float(rho[j])) for j in order]

    def worst_scenario(self, rank: int) -> Scenario:
        """The scenario of the ``rank``-th worst run (0 = worst), named and described."""
        i = self.worst[rank]
        r = self.rows[i]
        s = self.scenario
        variant = _variant(s, self.factors[i], int(self.seeds[i]))
        what = (f"diverged at t = {r['diverged_time']:g} s" if r["diverged"] else
                f"rms S11 {r['rms_S11']:.6g} m, rms S12 {r['rms_S12']:.6g} m, rms Sbar13 "
                f"{r['rms_Sbar13']:.6g} rad after {self.options.t0:g} s, max |u| "
                f"{r['max_u_late']:.6g} V at t = {r['t_max_u_late']:.6g} s after "
                f"{self.options.t0:g} s ({r['max_u']:.6g} V over the whole run)")
        return variant.replace(
            name=f"{s.name}-montecarlo-worst-{rank + 1:02d}",
            description=(f"worst case {rank + 1} of dsclab montecarlo --scenario {s.name} --n "
                         f"{self.n} --spread {100 * self.spread:g}% --seed {self.seed}: run {i}, "
                         f"{what}"),
            assumptions=s.assumptions + (
                f"this variant: the physical parameters of {s.name} times factors in "
                f"[1 - {self.spread:g}, 1 + {self.spread:g}], and disturbance seed "
                f"{int(self.seeds[i])} (in place of any seed named above)",))

    def write_worst(self, out: str | Path, k: int | None = None) -> dict[str, Path]:
        """Write the ``k`` worst runs as ``worst-01.toml`` .. (and their metrics as ``.json``)."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        k = len(self.worst) if k is None else min(k, len(self.worst))
        files = {}
        for rank in range(k):
            stem = f"worst-{rank + 1:02d}"
            self.worst_scenario(rank).to_toml(out / f"{stem}.toml")
            files[f"{stem}.toml"] = out / f"{stem}.toml"
            row = {m: (None if isinstance(v, float) and not math.isfinite(v) else v)
                   for m, v in self.rows[self.worst[rank]].items()}
            files[f"{stem}.json"] = out / f"{stem}.json"
            files[f"{stem}.json"].write_text(json.dumps(
                {"run": self.worst[rank], "metrics": row,
                 "options": {"t0": self.options.t0, "band": self.options.band,
                             "max_abs": self.options.max_abs}}, indent=2) + "\n",
                encoding="utf-8")
        return files

    def report(self) -> str:
        """Summary lines: settings, fraction in band, statistics, the worst cases."""
        st = self.statistics()
        lines = [f"Monte Carlo, scenario {self.scenario.name!r}: {self.n} runs, every physical "
                 f"parameter x (1 ± U({100 * self.spread:g}%)), new disturbance seeds "
                 f"(seed {self.seed}); {self.seconds:.1f} s",
                 f"  within the tracking band (max |S11|, |S12| <= {self.band:g} m after "
                 f"{self.options.t0:g} s, not diverged): {self.fraction_in_band:.1%} "
                 f"({sum(r['in_band'] for r in self.rows)}/{self.n}); diverged: {self.diverged}",
                 f"  {'metric':<12}{'nominal':>10}{'mean':>10}{'std':>10}{'p5':>10}"
                 f"{'median':>10}{'p95':>10}{'max':>10}"]
        const = self.constant()
        for m in HISTOGRAM_METRICS:
            s = st[m]
            lines.append(f"  {m:<12}{self.nominal[m]:>10.4g}{s['mean']:>10.4g}{s['std']:>10.3g}"
                         f"{s['p5']:>10.4g}{s['median']:>10.4g}{s['p95']:>10.4g}{s['max']:>10.4g}"
                         + ("  (constant)" if m in const else ""))
        for m, c in const.items():
            lines.append(f"  {m}: {c.note()}; its histogram is not drawn")
        nom = self.nominal
        if not nom["diverged"]:
            lines.append(f"  nominal peaks after {self.options.t0:g} s: max |u| "
                         f"{nom['max_u_late']:.4g} V at t = {nom['t_max_u_late']:.4g} s, max |i_a| "
                         f"{nom['max_ia_late']:.4g} A at t = {nom['t_max_ia_late']:.4g} s (whole "
                         f"run: {nom['max_u']:.4g} V at t = {nom['t_max_u']:.4g} s, "
                         f"{nom['max_ia']:.4g} A at t = {nom['t_max_ia']:.4g} s)")
        drv = self.drivers()
        if drv:
            lines.append("  rms position error most rank-correlated with "
                         + ", ".join(f"{p} ({r:+.2f})" for p, r in drv)
                         + " (Spearman, over the runs)")
        lines.append("  worst cases (largest rms position error):")
        shown = [PhysicalParams.names().index(p) for p, _ in drv] or list(range(3))
        for rank, i in enumerate(self.worst):
            r = self.rows[i]
            dev = ", ".join(f"{PhysicalParams.names()[j]} {100 * (self.factors[i, j] - 1):+.0f}%"
                            for j in shown)
            what = (f"diverged at {r['diverged_time']:g} s" if r["diverged"] else
                    f"rms pos {position_error(r):.4g} m, max pos {r['max_pos']:.3g} m, max |u| "
                    f"after {self.options.t0:g} s {r['max_u_late']:.3g} V")
            lines.append(f"    {rank + 1}. run {i:<4} {what}; {dev}")
        lines += [f"  wrote {p}" for p in self.files.values()]
        return "\n".join(lines)

    def figure(self):
        """Histograms of :data:`HISTOGRAM_METRICS`, nominal value and band marked (a Figure)."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        fig = Figure(figsize=(16, 6.5), layout="constrained")
        FigureCanvasAgg(fig)
        axes = fig.subplots(2, 5).ravel()
        const = self.constant()
        for ax, m in zip(axes, HISTOGRAM_METRICS):
            unit = _UNITS.get(m, "")
            ax.set_xlabel(f"{m} ({unit or 'dimensionless'})", fontsize="small")
            ax.set_ylabel("runs", fontsize="small")
            ax.set_title(m, fontsize="medium")
            if m in const:
                ax.set_ylabel("")
                ax.set_facecolor("0.93")
                ax.set_xticks([])
                ax.set_yticks([])
                ax.text(0.5, 0.5, const[m].note().replace(" in ", "\nin ", 1)
                        .replace(" (", "\n(", 1) + "\nnot drawn", transform=ax.transAxes,
                        ha="center", va="center", color="0.3", fontsize="small")
                continue
            v = self.values(m)
            v = v[np.isfinite(v)]
            if v.size:
                ax.hist(v, bins=min(30, max(5, int(np.sqrt(v.size)) + 1)), color="C0", alpha=0.8)
            ax.axvline(self.nominal[m], color="k", lw=1.2, ls="--", label="nominal")
            if m == "max_pos":
                ax.axvline(self.band, color="C3", lw=1.2, label=f"band {self.band:g} m")
            ax.legend(fontsize="x-small")
            ax.grid(True, lw=0.4, alpha=0.6)
        fig.suptitle(f"Monte Carlo, {mpl_literal(self.scenario.name)}: {self.n} runs, "
                     "physical parameters "
                     f"± {100 * self.spread:g}% and disturbance seeds; {self.fraction_in_band:.0%} "
                     f"within the band, {self.diverged} diverged")
        return fig

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: settings, statistics, fraction in band, every run's draws and metrics."""
        def clean(d):
            return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                    for k, v in d.items()}
        return {"scenario": self.scenario.name, "n": self.n, "spread": self.spread,
                "seed": self.seed, "band": self.band, "t0": self.options.t0,
                "fraction_in_band": self.fraction_in_band, "diverged": self.diverged,
                "seconds": self.seconds, "nominal": clean(self.nominal),
                "statistics": {m: clean(s) for m, s in self.statistics().items()},
                "constant": {m: {"value": c.value, "n": c.n, "time": c.time, "note": c.note()}
                             for m, c in self.constant().items()},
                "drivers": [{"parameter": p, "spearman": rho} for p, rho in self.drivers()],
                "worst": list(self.worst), "parameters": list(PhysicalParams.names()),
                "runs": [{"factors": [float(f) for f in self.factors[i]],
                          "seed": int(self.seeds[i]), "metrics": clean(r)}
                         for i, r in enumerate(self.rows)]}

    def save(self, out: str | Path, *, worst: int | None = None) -> dict[str, Path]:
        """Write ``montecarlo.txt``, ``.json``, ``.png`` and the worst cases to ``out``."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        files = {"montecarlo.json": out / "montecarlo.json", "montecarlo.png": out / "montecarlo.png"}
        files["montecarlo.json"].write_text(json.dumps(self.to_dict(), indent=2) + "\n",
                                            encoding="utf-8")
        self.figure().savefig(files["montecarlo.png"], dpi=130)
        files.update(self.write_worst(out, worst))
        files["montecarlo.txt"] = out / "montecarlo.txt"
        self.files.update(files)
        files["montecarlo.txt"].write_text(self.report() + "\n", encoding="utf-8")
        return files


def _variant(scenario: Scenario, factors: np.ndarray, seed: int) -> Scenario:
    """``scenario`` with its physical parameters times ``factors`` and disturbance seed ``seed``."""
    names = PhysicalParams.names()
    phys = PhysicalParams(**dict(zip(names, (float(v) for v in scenario.physical.vector()
                                             * factors))))
    return scenario.replace(physical=phys,
                            disturbance=dataclasses.replace(scenario.disturbance, seed=seed))


def _augment(row: dict, band: float) -> dict:
    row = dict(row)
    row["max_pos"] = max(row["max_S11"], row["max_S12"])
    row["in_band"] = bool(not row["diverged"] and row["max_pos"] <= band)
    return row


def montecarlo(scenario: Scenario, *, n: int = 200, spread: float | str = 0.2, seed: int = 0,
               band: float = 0.1, workers: int | None = None, worst: int = 5,
               options: MetricOptions | None = None, out: str | Path | None = None,
               progress: bool = False) -> MonteCarlo:
    """Run ``n`` perturbed variants of ``scenario`` with the batched runner.

    Parameters
    ----------
    n, spread, seed
        Number of runs, relative spread of every physical parameter (0.2 or
        ``"20%"``), seed of the draws.
    band
        Tracking band (m) on max |S11|, |S12| after T0.
    worst
        How many worst cases to keep (and write, with ``out``).
    options
        Metric settings (T0); the band given here wins over ``options.band``.
    out
        If given, :meth:`MonteCarlo.save` writes everything there.
    """
    t_start = time.perf_counter()
    check_batchable(scenario)
    if isinstance(band, bool) or not isinstance(band, (int, float)) or not (
            math.isfinite(band) and band > 0):
        raise ScenarioError("--band", "a positive number of metres", band)
    if isinstance(worst, bool) or not isinstance(worst, int) or worst < 0:
        raise ScenarioError("worst", "a non-negative integer", worst)
    base = MetricOptions(max_abs=scenario.simulation.max_abs) if options is None else options
    opts = MetricOptions(t0=base.t0, band=float(band), max_abs=base.max_abs)
    check_window(scenario.simulation.duration, opts.t0, scenario.simulation.dt, field="t0")
    if not isinstance(n, bool) and isinstance(n, int):   # a bad n is refused just below
        check_study(scenario, n + 1, field="--n", workers=workers or default_workers(),
                    parallel=BATCH)
    spread = parse_spread(spread)
    if out is not None:   # claimed before the runs: a bad out costs nothing
        prepare_output_dir(out)
    variants, factors, seeds = perturbed_scenarios(scenario, n=n, spread=spread, seed=seed)
    rows = evaluate_in_batches([scenario] + variants, workers=workers, options=opts, progress=progress,
                     desc="montecarlo")
    nominal = _augment(rows[0], band)
    rows = [_augment(r, band) for r in rows[1:]]

    def badness(i):
        r = rows[i]
        if r["diverged"]:
            return (1, -r["diverged_time"])
        return (0, position_error(r))
    order = sorted(range(n), key=badness, reverse=True)[:worst]
    mc = MonteCarlo(scenario, n, spread, seed, float(band), opts, rows, factors, seeds, nominal,
                    order, 0.0)
    mc.seconds = time.perf_counter() - t_start
    if out is not None:
        mc.save(out)
    return mc
