"""``dsclab fit``: fit the base hypothesis, rank the others from its optimum, refine, analyse.

1. **Base fit.**  The first fixed-step hypothesis (the stated one in the default
   set) is fitted to convergence (at most ``max_evaluations`` residual
   evaluations) from the stated constants and from ``starts − 1`` seeded random
   starts (the stated point moved by a normal step of one scale per parameter,
   clipped to the box), in ``workers`` processes.
2. **Rank.**  Every other fixed-step hypothesis is fitted from the base optimum
   for ``screen`` evaluations: warm starts, so that the ranking compares the
   hypotheses near their optima rather than how far a short fit got.  An
   ``adaptive`` hypothesis has no sensitivities: it is simulated at the best
   point of the hypotheses without a disturbance, and ranked by that
   evaluation (said so in its row).
3. **Refine.**  When another hypothesis ranks first, it is fitted to
   convergence from its ranked point.
4. **Analyse.**  Intervals and identifiability at the optimum
   (:mod:`~dsclab.verify.studies.fit.analysis`), and per panel the released
   parameter that would remove most of what remains (one more Jacobian, with
   respect to every releasable parameter).
5. **Re-simulate.**  The stated and the fitted scenario are run by
   :func:`~dsclab.verify.sim.simulation.simulate` and compared by
   :func:`~dsclab.verify.studies.paper_data.compare`: the before/after ratios the
   result reports are those of the simulator, not of the fit's own rollout.

Examples
--------
>>> from dsclab.design.scenario import Scenario
>>> from dsclab.verify.studies.fit.hypotheses import Hypothesis
>>> r = fit(Scenario.load('paper'), hypotheses=[Hypothesis('rk4-10ms', 'rk4', 0.01, False)],
...         until=2.0, screen=2, max_evaluations=3, starts=1, workers=1)
>>> r.best.hypothesis.name, r.fitted.name
('rk4-10ms', 'paper-fitted')
"""

from __future__ import annotations

import math
import multiprocessing
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Mapping, Sequence

import numpy as np

from ....design.errors import ScenarioError
from ....design.scenario import Scenario
from ..paper_data import compare, compares_with_paper
from ...sim.errors import DivergenceError, IntegratorError
from ...sim.simulation import simulate
from .analysis import PanelVerdict, estimates, shape_of
from .hypotheses import Hypothesis, default_hypotheses
from .model import SIGNALS
from .parameters import RELEASABLE, ParameterSet
from .residuals import Panels, mean_square_ratio
from .result import FitResult, HypothesisRow
from .solve import Problem, Solution, solve

__all__ = ["fit", "FitInputError"]

FitInputError = ScenarioError


def _start_method() -> str:
    if sys.platform.startswith("linux") and threading.active_count() == 1:
        return "fork"
    return "spawn"


def _solve_task(args) -> Solution:
    doc, hypothesis, release, until, start, max_evaluations = args
    scenario = Scenario.from_dict(doc)   # a Scenario holds compiled callables: sent as data
    ps = ParameterSet.for_scenario(scenario, release=release)
    pb = Problem(scenario, hypothesis, ps, Panels.paper(until=until))
    return solve(pb, ps.stated if start is None else start, max_evaluations=max_evaluations)


def _map(tasks, workers: int, done=None):
    """Run ``_solve_task`` over ``tasks``, in processes when ``workers`` > 1; keeps order."""
    if workers <= 1 or len(tasks) <= 1:
        out = []
        for t in tasks:
            out.append(_solve_task(t))
            if done is not None:
                done(out[-1])
        return out
    with ProcessPoolExecutor(max_workers=min(workers, len(tasks)),
                             mp_context=multiprocessing.get_context(_start_method())) as pool:
        futures = [pool.submit(_solve_task, t) for t in tasks]
        out = []
        for f in futures:
            out.append(f.result())
            if done is not None:
                done(out[-1])
        return out


def _simulate_ratios(scenario: Scenario):
    """(comparison, note, trace): the simulator's comparison with the paper, or why there is
    none."""
    try:
        trace = simulate(scenario)
    except (DivergenceError, IntegratorError) as exc:
        return None, str(exc).splitlines()[0], None
    return compare(trace), "", trace


def _ratios(comparison) -> dict:
    return {r.panel: r.ratio for r in comparison.rows if r.n > 0}


def fit(scenario: Scenario, *, release: Mapping[str, float] | None = None,
        hypotheses: Sequence[Hypothesis] | None = None, starts: int = 2, seed: int = 0,
        screen: int = 10, max_evaluations: int = 60, workers: int = 2,
        until: float | None = None, progress: bool = False) -> FitResult:
    """Fit the unstated constants of ``scenario`` to the digitized Fig. 2 and Fig. 3.

    Parameters
    ----------
    scenario
        Must track the paper's reference from the paper's posture
        (:func:`~dsclab.verify.studies.paper_data.compares_with_paper`).
    release
        name → relative prior of printed constants to free as well
        (:func:`~dsclab.verify.studies.fit.parameters.parse_release`).
    hypotheses
        Default :func:`~dsclab.verify.studies.fit.hypotheses.default_hypotheses`.
    starts
        Starts of the refinement (≥ 1); ``seed`` seeds the random ones.
    screen, max_evaluations
        Residual evaluations per screening fit and per refinement start.
    workers
        Processes (≥ 1).
    until
        Compare only the digitized points up to this time (s); default all.
    progress
        A progress bar on stderr.

    Raises
    ------
    ScenarioError
        For a scenario that does not track the paper's task, or a bad option.
    """
    if not compares_with_paper(scenario):
        raise ScenarioError("scenario", "the paper's reference and initial posture (the "
                            "digitized figures belong to that run)", scenario.name)
    for name, v, lo in (("starts", starts, 1), ("screen", screen, 1),
                        ("max_evaluations", max_evaluations, 1), ("workers", workers, 1)):
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise ScenarioError(name, f"an integer >= {lo}", v)
    if until is not None and (isinstance(until, bool) or not isinstance(until, (int, float))
                              or not math.isfinite(until) or until < 1.0):
        raise ScenarioError("until", "a time of at least 1 s", until)
    # compare only what the stated run covers (as compare() does)
    duration = float(scenario.simulation.duration)
    if until is None and duration < 60.0:
        until = duration
    elif until is not None:
        until = min(float(until), duration)
    if until is not None and until < 1.0:
        raise ScenarioError("simulation.duration", "a run of at least 1 s to compare with the "
                            "figures", duration)
    release = dict(release or {})
    hyps = list(default_hypotheses() if hypotheses is None else hypotheses)
    fixed = [h for h in hyps if h.fixed_step]
    if not fixed:
        raise ScenarioError("hypotheses", "at least one rk4 or euler hypothesis (the adaptive "
                            "one is evaluated at their best point)", [h.name for h in hyps])
    t_start = time.perf_counter()
    ps = ParameterSet.for_scenario(scenario, release=release)
    panels = Panels.paper(until=until)
    _check_budget(ps, panels, fixed, starts=starts, screen=screen,
                  max_evaluations=max_evaluations, workers=workers)
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=starts + len(fixed) + 3, desc="dsclab fit", unit="fit", file=sys.stderr,
                   dynamic_ncols=True)

    def tick(sol=None, text=""):
        if bar is not None:
            bar.update(1)
            if sol is not None:
                bar.set_postfix_str(f"{sol.hypothesis.name}: {sol.mean_square_ratio:.3g}")
            elif text:
                bar.set_postfix_str(text)

    try:
        doc = scenario.to_dict()
        rng = np.random.default_rng(seed)
        base = fixed[0]
        # 1. the base hypothesis from several starts
        begin = [ps.stated] + [np.clip(ps.stated + rng.normal(size=len(ps)) * ps.scale,
                                       ps.lower, ps.upper) for _ in range(starts - 1)]
        refined = _map([(doc, base, release, until, b, max_evaluations) for b in begin],
                       workers, tick)
        base_best = min(refined, key=lambda s: s.cost)
        # 2. every other hypothesis from the base optimum
        screened = [base_best] + _map([(doc, h, release, until, base_best.theta, screen)
                                       for h in fixed[1:]], workers, tick)
        n = len(refined)
        rows = [HypothesisRow.from_solution(
            base_best, note=f"base: best of {n} start{'s' if n != 1 else ''}")]
        rows += [HypothesisRow.from_solution(s, note=f"from the base optimum, {screen} "
                                             "evaluations at most") for s in screened[1:]]
        clean = [s for s in screened if not s.hypothesis.disturbance] or screened
        clean_best = min(clean, key=lambda s: s.cost)
        for h in hyps:
            if h.fixed_step:
                continue
            fitted = h.apply(ps.apply(scenario, clean_best.theta))
            cmp, note, _ = _simulate_ratios(fitted)
            ratios = _ratios(cmp) if cmp is not None else {}
            rows.append(HypothesisRow(h, mean_square_ratio(ratios) if ratios else math.inf,
                                      ratios, 0, False, False,
                                      f"evaluated at the point of {clean_best.hypothesis.name}"
                                      + (f"; {note}" if note else "")))
        # 3. refine the best-ranked one when it is not the base
        top = min(screened, key=lambda s: s.cost)
        if top is not base_best:
            refined = _map([(doc, top.hypothesis, release, until, top.theta,
                             max_evaluations)], 1, tick)
        else:
            tick(text="base ranks first")
        best = min(refined, key=lambda s: s.cost)
        # 3. analyse
        pb = Problem(scenario, best.hypothesis, ps, panels)
        at = pb.evaluate(best.theta, jacobian=True)
        est, ident = estimates(ps, panels, best.theta, at.r, at.J)
        tick(text="analysis")
        scores = _release_scores(scenario, best, release, panels, until)
        tick(text="re-simulation")
        # 4. re-simulate with the simulator's own definitions
        fitted = _fitted_scenario(scenario, ps, best)
        before_cmp, _, before_tr = _simulate_ratios(scenario)
        after_cmp, after_note, after_tr = _simulate_ratios(fitted)
        tick()
    finally:
        if bar is not None:
            bar.close()
    verdicts = _verdicts(pb, best.theta, before_cmp, after_cmp, scores, panels)
    return FitResult(
        scenario=scenario, fitted=fitted, parameters=ps, hypotheses=rows, screened=screened,
        refined=refined, best=best, estimates=est, identifiability=ident,
        before=before_cmp, after=after_cmp, after_note=after_note, verdicts=verdicts,
        seconds=time.perf_counter() - t_start, options={
            "release": release, "starts": starts, "seed": seed, "screen": screen,
            "max_evaluations": max_evaluations, "workers": workers, "until": until},
        traces=(before_tr, after_tr))


#: Seconds per step of one residual evaluation and per step and sensitivity pass of a
#: Jacobian, by method, with a factor 2 of margin (measured on the paper's 60 s run: RK4 at
#: 1 ms 0.2 s and 2.3 s for two passes; Euler at 0.1 ms 0.4 s and 6.2 s).
_SECONDS = {"rk4": (7e-6, 4e-5), "euler": (2.5e-6, 1.1e-5)}


def _check_budget(ps: ParameterSet, panels: Panels, fixed, *, starts: int, screen: int,
                  max_evaluations: int, workers: int) -> None:
    """Refuse a fit over the time or run budget (``--max-time``, ``--max-runs``) up front.

    An upper bound: every evaluation of the screening and of every refinement start
    counted with a Jacobian (``ceil(n/8)`` sensitivity passes over the run), plus the
    analysis (a Jacobian with respect to every releasable parameter) and the two
    re-simulations; the parallel part divided by ``workers``.
    """
    from ...sim.budget import check_runs, check_seconds
    from .model import DIRECTIONS
    from .parameters import OFFSET_BOUND as _OB
    horizon = float(panels.sample_times[-1]) + _OB
    passes = -(-len(ps) // DIRECTIONS)
    steps = {h.name: horizon / h.dt for h in fixed}

    def cost(h, evals):
        nominal, per_pass = _SECONDS[h.integrator]
        return steps[h.name] * evals * (nominal + passes * per_pass)

    screening = sum(cost(h, screen) for h in fixed)
    worst = max(fixed, key=lambda h: cost(h, 1))
    refine = starts * cost(worst, max_evaluations)
    analysis = steps[worst.name] * 7 * _SECONDS[worst.integrator][1]
    seconds = (screening + refine) / max(1, min(workers, len(fixed))) + analysis
    runs = len(fixed) * screen + starts * max_evaluations + 2
    hyps = f"{len(fixed)} hypothes{'is' if len(fixed) == 1 else 'es'}"
    check_runs(runs, field="--hypotheses, --starts, --max-evaluations",
               detail=f"{hyps} x {screen} + {starts} starts x {max_evaluations} evaluations")
    check_seconds(seconds, field="--hypotheses, --starts, --max-evaluations",
                  detail=f"{hyps}, the finest step "
                         f"{min(h.dt for h in fixed):g} s, {len(ps)} parameters")


def _fitted_scenario(scenario: Scenario, ps: ParameterSet, best: Solution) -> Scenario:
    """The stated scenario with the fitted constants, under the best hypothesis."""
    s = best.hypothesis.apply(ps.apply(scenario, best.theta))
    off = s.figure_time_offset
    if off > 0:   # the shifted figure times must stay inside the run
        dt = s.simulation.dt
        s = s.with_simulation(duration=math.ceil((s.simulation.duration + off) / dt - 1e-9) * dt)
    return s.replace(name="paper-fitted",
                     description="Section IV of Park, Yoo, Park & Choi (2010) with the constants "
                                 "the paper does not print inferred from its Fig. 2 and Fig. 3 "
                                 "by dsclab fit",
                     assumptions=(f"inferred by dsclab fit (hypothesis "
                                  f"{best.hypothesis.name}): delta1, delta2, x2f(0), x3f(0), "
                                  f"z(0), ia(0), ahat(0) and the figure time offset; see the "
                                  f"fit report for intervals and what is not determined",
                                  *scenario.assumptions))


def _release_scores(scenario, best: Solution, release, panels: Panels, until) -> dict:
    """panel → (name, relative change, predicted ratio) of the best single released parameter."""
    extra = {n: 0.2 for n in RELEASABLE if n not in release}
    ps_all = ParameterSet.for_scenario(scenario, release={**release, **extra})
    n0 = len(best.theta)
    theta = np.r_[best.theta, ps_all.stated[n0:]]
    pb = Problem(scenario, best.hypothesis, ps_all, panels)
    res = pb.evaluate(theta, jacobian=True)
    out, o = {}, 0
    for name in panels.names:
        n = panels.count(name)
        r, J = res.r[o:o + n], res.J[o:o + n]
        o += n
        base = float(np.sqrt(r @ r))
        best_row = ("", math.nan, base)
        for j in range(n0, len(ps_all)):
            c = J[:, j]
            cc = float(c @ c)
            if cc == 0:
                continue
            beta = -float(c @ r) / cc
            after = float(np.sqrt(max((r + beta * c) @ (r + beta * c), 0.0)))
            if after < best_row[2]:
                par = ps_all.parameters[j]
                best_row = (par.name, beta / par.stated if par.stated else math.nan, after)
        out[name] = best_row if best_row[2] <= 0.9 * base else ("", math.nan, base)
    return out


def _verdicts(pb: Problem, theta, before, after, scores, panels: Panels) -> list[PanelVerdict]:
    x0, q, _, _, offset = pb.parameters.rollout_inputs(theta, pb.h)
    run = pb.model.run(x0, q, pb.tau, h=pb.h, sample_times=panels.sample_times + offset,
                       horizon=pb.path_horizon)
    b = _ratios(before) if before is not None else {}
    a = _ratios(after) if after is not None else {}
    out = []
    for i, name in enumerate(panels.names):
        ra, rb = a.get(name, math.nan), b.get(name, math.nan)
        explained = bool(ra <= 3.0)
        shape, value, frac = ("", math.nan, 0.0)
        if not explained and name != "path":
            j = [n for n, _, _ in SIGNALS].index(name)
            ok = ~np.isnan(panels.digitized[:, j])
            d = run.values[ok, j] - panels.digitized[ok, j]
            shape, value, frac = shape_of(d, panels.sample_times[ok], run.values[ok, j])
        rel, change, pred = scores.get(name, ("", math.nan, math.nan))
        if explained:
            rel, change, pred = "", math.nan, math.nan
        out.append(PanelVerdict(name, rb, ra, explained, shape, value, frac, rel, change, pred))
    return out
