"""``dsclab tune``: gains designed with exact gradients through the compiled rollout.

:func:`tune` minimizes a run metric after T0 (default: the rms position error
√(rms_S11² + rms_S12²)), averaged over ``seeds`` disturbance seeds that are *not*
the scenario's own (seed + 1 … seed + ``seeds``), over a chosen subset of the
gains, in log space, subject to

- a box: each varied gain within ×/÷ ``bounds_factor`` (default
  :data:`BOUNDS_FACTOR` = 5) of the scenario's value;
- τ2, τ3 ≥ :data:`TAU_MARGIN` · dt / :data:`RK4_LIMIT` (RK4's real-axis stability
  limit dt/τ ≤ 2.785, with a factor 2 of margin);
- max |u| over the whole run ≤ ``u_max`` (default: the scenario's own whole-run
  peak at its stated gains and its seed) on every training seed, and every peak
  after the spike u(0) (those the disturbance moves) at least :data:`PEAK_MARGIN`
  (1 %) below it, so that fresh seeds stay below u_max too;
- no divergence.

Method: a projected BFGS in log space with a feasibility-checking backtracking
line search.  The gradient of the averaged objective is the chain rule over the
exact reverse-mode gradients of the smooth metrics
(:func:`~dsclab.verify.studies.sensitivity.local.metric_gradients`).  max |u|
is not smooth and the gradient library seeds no interior time, so it is not
given to a smooth solver: a trial point is accepted only when the batched runner
(:class:`~dsclab.verify.sim.batch.BatchRunner`) reports that none of its training
runs diverged, that their whole-run max |u| ≤ ``u_max``, and that the objective
decreased by Armijo's rule.  On the paper's scenarios the whole-run peak is the
spike at t = 0, u(0), a closed-form function of the gains and the initial
state: its exact Jacobian (CasADi) is used to project the search direction
onto the tangent of the active spike constraint and to pull a trial back onto
|u_i(0)| ≤ u_max (a Rosen gradient-projection step), so the search can slide
along that constraint instead of stalling on it.  scipy's L-BFGS-B or IPOPT
would evaluate trial points that diverge or break the peak bound and need the
peak as a smooth function of all time, which it is not; hence this method.

Multi-start: the scenario's gains plus ``starts − 1`` seeded random points,
log-uniform in the box, pulled onto the spike constraint and kept if feasible.
The best point is validated by re-simulating both gain sets with the scenario's
own seed (out of sample for the objective) and with ``validation_seeds`` fresh
seeds (after the training seeds).

Examples
--------
>>> from dsclab.design.scenario import Scenario
>>> s = Scenario.load('paper').with_simulation(duration=2.0)
>>> res = tune(s, vary=('k1', 'k2'), t0=1.0, seeds=1, starts=1, max_iter=2, validation_seeds=1)
>>> res.objective_after <= res.objective_before, res.tuned_scenario.name
(True, 'paper-tuned')
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from functools import lru_cache

import casadi as ca
import numpy as np

from ...design.errors import ScenarioError
from ...design.functions import controller_function
from ...design.initial import initial_controller_state
from ...design.params import Gains
from ...design.scenario import Scenario
from ..sim.batch import BatchRunner
from ..sim.errors import DivergenceError
from ..sim.metrics import MetricOptions, position_error
from .sensitivity.common import check_batchable
from .sensitivity.local import metric_gradients
from .tune_result import TuneResult, Validation
from .tune_search import PEAK_MARGIN, minimize_start, random_starts

__all__ = [
    "BOUNDS_FACTOR",
    "DEFAULT_VARY",
    "OBJECTIVES",
    "PEAK_MARGIN",
    "RK4_LIMIT",
    "TAU_MARGIN",
    "Objective",
    "TuneInfeasibleError",
    "tau_floor",
    "tune",
]

#: Objectives: the rms position error and the smooth run metrics (after T0; energy: whole run).
OBJECTIVES = ("rms_pos", "rms_S11", "rms_S12", "rms_Sbar13", "energy")
#: Gains varied by default: the surface gains, the two fast adaptation rates and the filters
#: (γ3, γ4, σ's and δ's barely move the error on the paper's horizon).
DEFAULT_VARY = ("k1", "k2", "k3", "k4", "k5", "gamma1", "gamma2", "tau2", "tau3")
#: Default box: each varied gain within ×/÷ this factor of the scenario's value.
BOUNDS_FACTOR = 5.0
#: RK4's stability limit on the negative real axis, h·|λ| ≤ 2.785.
RK4_LIMIT = 2.785
#: Margin on that limit for the filter constants: τ ≥ TAU_MARGIN · dt / RK4_LIMIT.
TAU_MARGIN = 2.0
class TuneInfeasibleError(RuntimeError):
    """No feasible point was found: carries the best infeasible point and the binding constraint."""

    def __init__(self, message: str, *, gains: dict | None = None, constraint: str = ""):
        super().__init__(message)
        self.gains = gains or {}
        self.constraint = constraint


def tau_floor(dt: float) -> float:
    """The smallest τ2, τ3 allowed for step ``dt``: TAU_MARGIN·dt/RK4_LIMIT.

    Examples
    --------
    >>> round(tau_floor(0.001), 6)
    0.000718
    """
    return TAU_MARGIN * dt / RK4_LIMIT


@lru_cache(maxsize=8)
def _spike_function(scenario: Scenario) -> ca.Function:
    """``u0(gains) -> (u(0) [2], ∂u(0)/∂gains [2×17])``: the first sample's voltage, exact.

    xc(0) is :func:`~dsclab.design.initial.initial_controller_state`: a filter state
    the scenario gives (``initial.x2f``, ``initial.x3f``) holds, one left out moves
    with the gains.  Keyed on the whole scenario (its controller, initial table and
    reference at t = 0 are what u(0) depends on besides the gains).
    """
    ini = scenario.initial
    ref0 = [*ini.reference, *scenario.reference.evaluate(0.0)]
    g = ca.MX.sym("g", len(Gains.names()))
    xc0 = initial_controller_state(scenario, g)
    x1, x2, x3 = (list(v) for v in (ini.robot, ini.wheel_velocity, ini.current))
    u = controller_function(scenario.controller)(x1, x2, x3, ref0, xc0, g)[0]
    return ca.Function("u0", [g], [u, ca.jacobian(u, g)])


class Objective:
    """The seed-averaged objective of :func:`tune`, its exact gradient and its constraints.

    ``x`` is the vector of ln(gain) of the ``vary`` gains; every other gain stays at
    the scenario's value.

    Examples
    --------
    >>> from dsclab.design.scenario import Scenario
    >>> s = Scenario.load('paper').with_simulation(duration=1.0)
    >>> ob = Objective(s, ('k1',), seeds=(1,), options=MetricOptions(t0=0.5))
    >>> f, g = ob.gradient(ob.x0)
    >>> g.shape, bool(f > 0)
    ((1,), True)
    """

    def __init__(self, scenario: Scenario, vary: Sequence[str], *, seeds: Sequence[int],
                 objective: str = "rms_pos", energy_weight: float = 0.0,
                 options: MetricOptions | None = None, workers: int | None = None):
        self.scenario = scenario
        self.vary = tuple(vary)
        self.names = Gains.names()
        self.idx = np.array([self.names.index(v) for v in self.vary], dtype=int)
        self.seeds = tuple(int(s) for s in seeds)
        self.objective = objective
        self.energy_weight = float(energy_weight)
        self.options = options or MetricOptions(max_abs=scenario.simulation.max_abs)
        self.workers = workers
        self.base = np.asarray(scenario.gains.vector(), dtype=float)
        self.x0 = np.log(self.base[self.idx])
        self._spike = (None if scenario.controller.kind != "dsc" else
                       _spike_function(scenario))
        self.runs = 0
        self.gradients = 0

    # -- the gain sets -----------------------------------------------------------------
    def gains(self, x: np.ndarray) -> Gains:
        """The scenario's gains with the varied ones set to exp(x)."""
        v = self.base.copy()
        v[self.idx] = np.exp(np.asarray(x, dtype=float))
        return dataclasses.replace(self.scenario.gains, **dict(zip(self.names, map(float, v))))

    def scenario_at(self, x: np.ndarray, seed: int) -> Scenario:
        """The scenario with gains exp(x) and disturbance seed ``seed``."""
        return self.scenario.replace(gains=self.gains(x),
                                     disturbance=dataclasses.replace(self.scenario.disturbance,
                                                                     seed=int(seed)))

    # -- values ------------------------------------------------------------------------
    def value(self, row: dict) -> float:
        """The objective of one run's metrics row."""
        if self.objective == "rms_pos":
            f = position_error(row)
        else:
            f = float(row[self.objective])
        return f + self.energy_weight * float(row["energy"])

    def metrics(self) -> tuple[str, ...]:
        """The smooth metrics the gradient needs."""
        base = ("rms_S11", "rms_S12") if self.objective == "rms_pos" else (self.objective,)
        if self.energy_weight and "energy" not in base:
            base = base + ("energy",)
        return base

    def evaluate(self, x: np.ndarray, seeds: Sequence[int] | None = None) -> dict:
        """Batched runs at ``x`` on ``seeds`` (default: the training seeds).

        Returns ``{"f": mean objective (inf if any diverged), "max_u": max over the runs,
        "diverged": any, "rows": the metrics rows}``.
        """
        seeds = self.seeds if seeds is None else tuple(seeds)
        runner = BatchRunner.for_scenario(self.scenario)
        rows = runner.evaluate([self.scenario_at(x, s) for s in seeds], workers=self.workers,
                               options=self.options)
        self.runs += len(rows)
        diverged = any(r["diverged"] for r in rows)
        f = math.inf if diverged else float(np.mean([self.value(r) for r in rows]))
        max_u = max(float(r["max_u"]) if np.isfinite(r["max_u"]) else math.inf for r in rows)
        return {"f": f, "max_u": math.inf if diverged else max_u, "diverged": diverged,
                "rows": rows}

    def gradient(self, x: np.ndarray, *, scale: np.ndarray | None = None) -> tuple[float, np.ndarray]:
        """(f, ∂f/∂x): the seed-averaged objective and its exact gradient w.r.t. ln(gains).

        ``scale`` multiplies the gradient's columns (for tests: a deliberately wrong one).

        Raises
        ------
        DivergenceError
            When a training run diverges.
        """
        metrics = self.metrics()
        f_sum, g_sum = 0.0, np.zeros(len(self.names))
        for s in self.seeds:
            J, G = metric_gradients(self.scenario_at(x, s), metrics, options=self.options,
                                    workers=self.workers)
            self.gradients += 1
            row = dict(zip(metrics, J))
            if self.objective == "rms_pos":
                rp = math.hypot(row["rms_S11"], row["rms_S12"])
                f = rp
                dg = (row["rms_S11"] * G[0] + row["rms_S12"] * G[1]) / max(rp, 1e-300)
            else:
                f, dg = row[self.objective], G[0].copy()
            if self.energy_weight:
                k = metrics.index("energy")
                f += self.energy_weight * row["energy"]
                dg = dg + self.energy_weight * G[k]
            f_sum += f
            g_sum += dg
        n = len(self.seeds)
        gains = np.exp(np.asarray(x, dtype=float))
        g = g_sum[self.idx] * gains / n                       # chain rule: ∂/∂ln g = g ∂/∂g
        if scale is not None:
            g = g * np.asarray(scale, dtype=float)
        return f_sum / n, g

    def interior_peak(self, x: np.ndarray) -> float:
        """max |u| over t ≥ dt (every sample but the first) on the training seeds (inf if diverged)."""
        dt = self.scenario.simulation.dt
        opts = dataclasses.replace(self.options, t0=1.5 * dt)
        rows = BatchRunner.for_scenario(self.scenario).evaluate(
            [self.scenario_at(x, s) for s in self.seeds], workers=self.workers, options=opts)
        self.runs += len(rows)
        if any(r["diverged"] for r in rows):
            return math.inf
        return max(float(r["max_u_late"]) for r in rows)

    # -- the spike at t = 0 ------------------------------------------------------------
    def spike(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(|u(0)| [2], ∂|u(0)|/∂x [2×len(vary)]); zeros when the controller is not the DSC."""
        if self._spike is None:
            return np.zeros(2), np.zeros((2, len(self.vary)))
        full = self.base.copy()
        full[self.idx] = np.exp(np.asarray(x, dtype=float))
        u, J = self._spike(full)
        u = np.asarray(u, dtype=float).ravel()
        J = np.asarray(J, dtype=float)[:, self.idx] * full[self.idx][None, :]
        return np.abs(u), np.sign(u)[:, None] * J


def _check(scenario, vary, objective, energy_weight, seeds, u_max, bounds_factor, starts,
           max_iter, validation_seeds) -> tuple[str, ...]:
    names = Gains.names()
    vary = DEFAULT_VARY if vary is None else tuple(vary)
    bad = [v for v in vary if v not in names]
    if bad or not vary:
        raise ScenarioError("vary", f"gain names ({', '.join(names)})", bad[0] if bad else "")
    if len(set(vary)) != len(vary):
        raise ScenarioError("vary", "each gain once", ",".join(vary))
    if objective not in OBJECTIVES:
        raise ScenarioError("objective", f"one of {', '.join(OBJECTIVES)}", objective)
    for name, v in (("seeds", seeds), ("starts", starts), ("max_iter", max_iter)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise ScenarioError(name, "a positive integer", v)
    if isinstance(validation_seeds, bool) or not isinstance(validation_seeds, int) or validation_seeds < 0:
        raise ScenarioError("validation_seeds", "a non-negative integer", validation_seeds)
    if u_max is not None and not (math.isfinite(u_max) and u_max > 0):
        raise ScenarioError("u_max", "a positive number of volts", u_max)
    if not (math.isfinite(energy_weight) and energy_weight >= 0):
        raise ScenarioError("energy_weight", "a non-negative number", energy_weight)
    if not (math.isfinite(bounds_factor) and bounds_factor > 1):
        raise ScenarioError("bounds_factor", "a number > 1", bounds_factor)
    check_batchable(scenario)
    return vary


def _check_budget(scenario: Scenario, *, starts: int, max_iter: int, seeds: int,
                  validation_seeds: int, workers: int | None) -> None:
    """Refuse a tune over the run, memory or time budget (``--max-runs``, ``--max-time``, …).

    An upper bound of the runs: per start and iteration one gradient (counted as 8
    rollouts: one forward pass with checkpoints and the reverse passes) and up to
    :data:`~dsclab.verify.studies.tune_search._TRIALS` line-search trials, each on every
    training seed; plus the random starts' sampling (4 candidates per start) and the
    validation of both gain sets on the scenario's seed and the fresh ones.
    """
    from ..sim.batch import default_workers
    from ..sim.budget import check_gradient, check_study
    from .tune_search import _TRIALS
    runs = (starts * max_iter * seeds * (8 + _TRIALS) + 4 * starts * seeds
            + 2 * (1 + validation_seeds))
    check_study(scenario, runs, field="--starts, --max-iter, --seeds",
                workers=workers or default_workers(), parallel=max(seeds, 1 + validation_seeds),
                detail=f"at most {starts} starts x {max_iter} iterations x {seeds} seeds x "
                       f"({_TRIALS} trials + a gradient of about 8 rollouts)")
    check_gradient(scenario, blocks=1)


def tune(scenario: Scenario, *, vary: Sequence[str] | None = None, objective: str = "rms_pos",
         energy_weight: float = 0.0, seeds: int = 2, u_max: float | None = None,
         bounds_factor: float = BOUNDS_FACTOR, starts: int = 3, max_iter: int = 25,
         validation_seeds: int = 5, certified: bool = False, seed: int = 0,
         t0: float | None = None, progress: bool = False,
         workers: int | None = None) -> TuneResult:
    """Design gains that minimize a run metric, with exact gradients (see the module docstring).

    Parameters
    ----------
    scenario
        The run (RK4, continuous controller: what the batched runner runs).
    vary
        Gain names to tune; None = :data:`DEFAULT_VARY`.
    objective, energy_weight
        One of :data:`OBJECTIVES`, plus ``energy_weight`` · energy.
    seeds
        Training disturbance seeds: the scenario's seed + 1 … + ``seeds``.
    u_max
        Bound on the whole-run max |u| (V); None = the scenario's own peak at its
        stated gains with its own seed.
    bounds_factor
        The box: ×/÷ this factor of each scenario value (τ2, τ3 also ≥ :func:`tau_floor`).
    starts, max_iter
        Starts (the scenario's gains first) and iterations per start.
    validation_seeds
        Fresh seeds (after the training ones) for the validation re-simulation.
    certified
        Optimize Theorem 1's guarantee instead and return its
        :class:`~dsclab.verify.studies.tune_certified.CertifiedResult`
        (:func:`~dsclab.verify.studies.tune_certified.tune_certified`; uses ``starts``,
        ``seed``, ``progress`` only).
    seed
        Seed of the random starts.
    t0
        Start of the rms window (default 20 s, as :class:`MetricOptions`).

    Raises
    ------
    ScenarioError
        For bad options (the field named).
    TuneInfeasibleError
        When no start is feasible (the best infeasible point and the binding constraint).
    """
    if certified:
        from .tune_certified import tune_certified
        return tune_certified(scenario, starts=starts, seed=seed, progress=progress)
    vary = _check(scenario, vary, objective, energy_weight, seeds, u_max, bounds_factor, starts,
                  max_iter, validation_seeds)
    _check_budget(scenario, starts=starts, max_iter=max_iter, seeds=seeds,
                  validation_seeds=validation_seeds, workers=workers)
    wall = time.perf_counter()
    opts = MetricOptions(max_abs=scenario.simulation.max_abs,
                         **({} if t0 is None else {"t0": float(t0)}))
    s0 = scenario.disturbance.seed
    train = tuple(s0 + k for k in range(1, seeds + 1))
    fresh = tuple(s0 + seeds + k for k in range(1, validation_seeds + 1))
    ob = Objective(scenario, vary, seeds=train, objective=objective, energy_weight=energy_weight,
                   options=opts, workers=workers)
    own = ob.evaluate(ob.x0, seeds=(s0,))
    if own["diverged"]:
        raise DivergenceError(time=float(own["rows"][0]["diverged_time"]), signal="the closed loop",
                              value=float("nan"), bound=opts.max_abs,
                              hint="the scenario diverges at its stated gains: nothing to tune from")
    u_lim = float(own["max_u"]) if u_max is None else float(u_max)
    lo = ob.x0 - math.log(bounds_factor)
    hi = ob.x0 + math.log(bounds_factor)
    floor = math.log(tau_floor(scenario.simulation.dt))
    for j, name in enumerate(vary):
        if name in ("tau2", "tau3"):
            lo[j] = max(lo[j], floor)
            hi[j] = max(hi[j], lo[j])
    x_start = np.clip(ob.x0, lo, hi)
    points = [x_start] + random_starts(ob, lo, hi, u_lim, starts - 1, seed)
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(points) * max_iter, unit="iteration", desc="tune", leave=False)
    history: list = []
    outcomes = []
    try:
        for k, p in enumerate(points):
            outcomes.append(minimize_start(ob, p, lo, hi, u_max=u_lim, max_iter=max_iter, start=k,
                                      history=history,
                                      tick=(lambda: bar.update(1)) if bar else (lambda: None)))
    finally:
        if bar is not None:
            bar.close()
    feasible = [o for o in outcomes if o.gains_after is not None]
    if not feasible:
        best = min(outcomes, key=lambda o: o.max_u_before)
        raise TuneInfeasibleError(
            f"no feasible start: the best, {_fmt(best.gains_before, vary)}, has "
            f"max|u| = {best.max_u_before:.4g} V > u_max = {u_lim:.4g} V (binding: max|u| <= u_max)"
            if math.isfinite(best.max_u_before) else
            f"no feasible start: every start diverged (binding: no divergence), e.g. "
            f"{_fmt(best.gains_before, vary)}",
            gains=best.gains_before, constraint="max_u" if math.isfinite(best.max_u_before)
            else "diverged")
    best = min(feasible, key=lambda o: o.objective_after)
    tuned = dataclasses.replace(scenario.gains, **best.gains_after)
    x_best = np.log(np.array([best.gains_after[v] for v in vary]))
    validation = _validate(ob, ob.x0, x_best, s0, fresh, u_lim)
    c, _ = ob.spike(x_best)
    constraints = {"u_max": u_lim, "max_u_train": best.max_u_after,
                   "spike_u0": float(np.max(c)), "later_peak_train": ob.interior_peak(x_best),
                   "peak_margin": PEAK_MARGIN, "tau_floor": tau_floor(scenario.simulation.dt),
                   "bounds_factor": float(bounds_factor),
                   "at_lower_bound": [v for j, v in enumerate(vary) if x_best[j] <= lo[j] + 1e-9],
                   "at_upper_bound": [v for j, v in enumerate(vary) if x_best[j] >= hi[j] - 1e-9]}
    f_before = outcomes[0].objective_before
    name = f"{scenario.name}-tuned"
    tuned_scenario = scenario.replace(
        name=name, gains=tuned,
        description=f"{scenario.name} with gains tuned by dsclab tune ({objective}, "
                    f"{len(train)} training seeds)")
    return TuneResult(scenario=scenario.name, vary=vary, objective=objective,
                      energy_weight=float(energy_weight), t0=opts.t0, train_seeds=train,
                      validation_seeds=fresh, own_seed=s0,
                      gains_before=scenario.gains.to_dict(), gains_after=tuned.to_dict(),
                      objective_before=f_before, objective_after=best.objective_after,
                      history=tuple(history), starts=tuple(outcomes),
                      constraints=constraints, validation=validation,
                      wall_seconds=time.perf_counter() - wall, runs=ob.runs,
                      gradients=ob.gradients, tuned_scenario=tuned_scenario,
                      base_scenario=scenario)


def _fmt(gains: dict, vary) -> str:
    return ", ".join(f"{v} = {gains[v]:.4g}" for v in vary)


def _validate(ob: Objective, x_before, x_after, own: int, fresh: tuple,
              u_max: float) -> Validation:
    """Both gain sets re-simulated with the scenario's seed and with the fresh seeds."""
    out = {}
    for label, x in (("stated", x_before), ("tuned", x_after)):
        ev_own = ob.evaluate(x, seeds=(own,))
        row = ev_own["rows"][0]
        rp_own = math.inf if ev_own["diverged"] else position_error(row)
        entry = {"rms_pos_own": rp_own, "max_u_own": ev_own["max_u"],
                 "objective_own": ev_own["f"]}
        if fresh:
            ev = ob.evaluate(x, seeds=fresh)
            rp = np.array([math.inf if r["diverged"] else position_error(r) for r in ev["rows"]])
            mu = np.array([r["max_u"] for r in ev["rows"]], dtype=float)
            entry.update(rms_pos_mean=float(rp.mean()), rms_pos_std=float(rp.std(ddof=1))
                         if rp.size > 1 else 0.0, max_u_mean=float(mu.mean()),
                         max_u_std=float(mu.std(ddof=1)) if mu.size > 1 else 0.0,
                         max_u_max=float(mu.max()),
                         diverged=int(sum(r["diverged"] for r in ev["rows"])),
                         over_u_max=int(np.sum(~(mu <= u_max))))
        out[label] = entry
    st, tu = out["stated"]["rms_pos_own"], out["tuned"]["rms_pos_own"]
    return Validation(own_seed=own, fresh_seeds=fresh, stated=out["stated"], tuned=out["tuned"],
                      factor=tu / st if st > 0 else math.nan)
