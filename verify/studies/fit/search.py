"""``dsclab fit``: fit the base hypothesis, rank the others from its optimum, refine, analyse.

1. **Base fit.**  The first fixed-step hypothesis (the stated one in the default
   set) is fitted to convergence (at most ``max_evaluations`` residual
   evaluations) from the stated constants and from ``starts − 1`` seeded random
   starts (:func:`_starts`), in ``workers`` processes.
2. **Rank.**  Every other fixed-step hypothesis is fitted from the base optimum
   for ``screen`` evaluations: warm starts, so that the ranking compares the
   hypotheses near their optima rather than how far a short fit got.  An
   ``adaptive`` hypothesis has no sensitivities: it is simulated at the best
   point of the hypotheses without a disturbance, and ranked by that
   evaluation (said so in its row).
3. **Choose and refine.**  The best-ranked hypothesis whose fit does not rest
   on the integration error of its step (:func:`_rests_on_step`: re-simulated at
   half the step, its mean square ratio grows by at most
   :data:`STEP_SENSITIVE`) is chosen; those passed over are flagged in the
   table.  When it is not the base, it is fitted further from its ranked point
   (``max_evaluations // 2`` evaluations).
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

import dataclasses
import math
import sys
import time
from typing import Mapping, Sequence

import numpy as np

from ....design.errors import ScenarioError
from ....design.scenario import Scenario
from ..paper_data import compare, compares_with_paper
from ...sim.errors import DivergenceError, IntegratorError
from ...sim.simulation import simulate
from ...sim.workers import process_pool
from .analysis import PanelVerdict, estimates, shape_of
from .hypotheses import Hypothesis, default_hypotheses
from .model import SIGNALS
from .parameters import RELEASABLE, ParameterSet
from .residuals import Panels, mean_square_ratio
from .result import FitResult, HypothesisRow
from .solve import Problem, Solution, solve

__all__ = ["fit"]


def _solve_task(args) -> Solution:
    doc, hypothesis, release, until, start, max_evaluations, queue = args
    scenario = Scenario.from_dict(doc)   # a Scenario holds compiled callables: sent as data
    ps = ParameterSet.for_scenario(scenario, release=release)
    pb = Problem(scenario, hypothesis, ps, Panels.paper(until=until))
    report = None if queue is None else queue.put
    if start is not None and not pb.evaluate(start, jacobian=False).finite:
        # the run diverges at the warm start under this hypothesis: start from the stated point
        sol = solve(pb, ps.stated, max_evaluations=max_evaluations, on_evaluation=report)
        return dataclasses.replace(sol, message="the warm start diverged under this "
                                                "hypothesis, started from the stated constants; "
                                                + sol.message)
    return solve(pb, ps.stated if start is None else start, max_evaluations=max_evaluations,
                 on_evaluation=report)


class _Progress:
    """A bar over residual evaluations (fed from the worker processes through a queue)."""

    def __init__(self, total: int, enabled: bool, n_panels: int):
        self.bar = None
        self.n_panels = n_panels
        self.best = math.inf
        self.stage = ""
        self.queue = None
        self._manager = None
        if enabled:
            from tqdm import tqdm
            self.bar = tqdm(total=total, desc="dsclab fit", unit="eval", file=sys.stderr,
                            dynamic_ncols=True)

    def put(self, cost: float) -> None:
        """One residual evaluation with cost ``cost`` (serial runs call this directly)."""
        if self.bar is None:
            return
        self.best = min(self.best, cost)
        self.bar.update(1)
        self.bar.set_postfix_str(f"{self.stage}; best mean sq. ratio "
                                 f"{self.best / self.n_panels:.4g}")

    def set_stage(self, text: str) -> None:
        self.stage = text
        if self.bar is not None:
            self.bar.set_postfix_str(text)

    def worker_queue(self):
        """A queue the workers can put costs on (None without a bar)."""
        if self.bar is None:
            return None
        if self.queue is None:
            import multiprocessing
            self._manager = multiprocessing.Manager()
            self.queue = self._manager.Queue()
        return self.queue

    def drain(self) -> None:
        if self.queue is None:
            return
        import queue as _q
        while True:
            try:
                self.put(self.queue.get_nowait())
            except _q.Empty:
                return

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
        if self._manager is not None:
            self._manager.shutdown()


def _map(tasks, workers: int, progress: _Progress):
    """Run ``_solve_task`` over ``tasks`` (without their queue), in processes when
    ``workers`` > 1; keeps order."""
    if workers <= 1 or len(tasks) <= 1:
        out = []
        for t in tasks:
            # the bar takes the costs directly (it has the queue's ``put``)
            out.append(_solve_task((*t, progress if progress.bar is not None else None)))
        return out
    from concurrent.futures import wait
    q = progress.worker_queue()
    with process_pool(min(workers, len(tasks))) as pool:
        futures = [pool.submit(_solve_task, (*t, q)) for t in tasks]
        while not all(f.done() for f in futures):
            wait(futures, timeout=0.25)
            progress.drain()
        progress.drain()
        return [f.result() for f in futures]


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
        screen: int = 8, max_evaluations: int = 80, workers: int = 2,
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
        Starts of the base fit (≥ 1): the stated constants and ``starts − 1`` random
        points near them (:func:`_starts`, seeded by ``seed``).
    screen
        Residual evaluations of each other hypothesis' fit from the base optimum.
    max_evaluations
        Residual evaluations per start of the base fit (half of it to refine another
        hypothesis that ranks first).
    workers
        Processes (≥ 1).
    until
        Compare only the digitized points up to this time (s); default all of them, or
        those inside the scenario's run when it is shorter than 60 s.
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
    total = starts * max_evaluations + screen * (len(fixed) - 1)
    prog = _Progress(total, progress, len(panels.names))

    try:
        doc = scenario.to_dict()
        rng = np.random.default_rng(seed)
        base = fixed[0]
        # 1. the base hypothesis from several starts
        begin = _starts(Problem(scenario, base, ps, panels), rng, starts)
        prog.set_stage(f"base {base.name}")
        refined = _map([(doc, base, release, until, b, max_evaluations) for b in begin],
                       workers, prog)
        base_best = min(refined, key=lambda s: s.cost)
        # 2. every other hypothesis from the base optimum
        prog.set_stage("the other hypotheses")
        screened = [base_best] + _map([(doc, h, release, until, base_best.theta, screen)
                                       for h in fixed[1:]], workers, prog)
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
        # 3. the best-ranked hypothesis whose fit does not rest on its step; refined when it
        #    is not the base
        sensitive: dict = {}
        top = base_best
        for cand in sorted(screened, key=lambda s: s.cost):
            if cand is base_best or cand.cost >= base_best.cost:
                break
            sensitive[cand.hypothesis.name] = _rests_on_step(scenario, ps, cand)
            if not sensitive[cand.hypothesis.name]:
                top = cand
                break
        rows = [dataclasses.replace(r, step_sensitive=sensitive.get(r.hypothesis.name))
                for r in rows]
        if top is not base_best:
            prog.set_stage(f"refine {top.hypothesis.name}")
            refined = _map([(doc, top.hypothesis, release, until, top.theta,
                             max(1, max_evaluations // 2))], 1, prog)
        best = min(refined, key=lambda s: s.cost)
        # 3. analyse
        pb = Problem(scenario, best.hypothesis, ps, panels)
        at = pb.evaluate(best.theta, jacobian=True)
        est, ident = estimates(ps, panels, best.theta, at.r, at.J)
        prog.set_stage("analysis")
        scores = _release_scores(scenario, best, release, panels, until)
        prog.set_stage("re-simulation")
        # 4. re-simulate with the simulator's own definitions
        fitted = _fitted_scenario(scenario, ps, best)
        before_cmp, _, before_tr = _simulate_ratios(scenario)
        after_cmp, after_note, after_tr = _simulate_ratios(fitted)
        step = _step_check(fitted, after_cmp, before_tr, after_tr)
    finally:
        prog.close()
    verdicts = _verdicts(pb, best.theta, before_cmp, after_cmp, scores, panels)
    return FitResult(
        scenario=scenario, fitted=fitted, parameters=ps, hypotheses=rows, screened=screened,
        refined=refined, best=best, estimates=est, identifiability=ident,
        before=before_cmp, after=after_cmp, after_note=after_note, verdicts=verdicts,
        seconds=time.perf_counter() - t_start, options={
            "release": release, "starts": starts, "seed": seed, "screen": screen,
            "max_evaluations": max_evaluations, "workers": workers, "until": until},
        traces=(before_tr, after_tr), step_check=step)


#: Seconds per step of one residual evaluation and per step and sensitivity pass of a
#: Jacobian, by method, with a factor 2 of margin (measured on the paper's 60 s run: RK4 at
#: 1 ms 0.2 s and 2.3 s for two passes; Euler at 0.1 ms 0.4 s and 6.2 s).
_SECONDS = {"rk4": (7e-6, 4e-5), "euler": (2.5e-6, 1.1e-5)}


def _check_budget(ps: ParameterSet, panels: Panels, fixed, *, starts: int, screen: int,
                  max_evaluations: int, workers: int) -> None:
    """Refuse a fit over the time or run budget (``--max-time``, ``--max-runs``) up front.

    An upper bound: every evaluation counted with a Jacobian (``ceil(n/8)`` sensitivity
    passes over the run) for the base fit's starts, the other hypotheses' fits and a
    refinement of the costliest hypothesis, plus the analysis (a Jacobian with respect to
    every releasable parameter); the parallel parts divided by ``workers``.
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

    base = starts * cost(fixed[0], max_evaluations) / max(1, min(workers, starts))
    ranking = sum(cost(h, screen) for h in fixed[1:]) / max(1, min(workers, len(fixed) - 1))
    worst = max(fixed, key=lambda h: cost(h, 1))
    refine = cost(worst, max(1, max_evaluations // 2))
    analysis = steps[worst.name] * 7 * _SECONDS[worst.integrator][1]
    seconds = base + ranking + refine + analysis
    runs = len(fixed) * screen + starts * max_evaluations + 2
    hyps = f"{len(fixed)} hypothes{'is' if len(fixed) == 1 else 'es'}"
    check_runs(runs, field="--hypotheses, --starts, --max-evaluations",
               detail=f"{hyps} x {screen} + {starts} starts x {max_evaluations} evaluations")
    check_seconds(seconds, field="--hypotheses, --starts, --max-evaluations",
                  detail=f"{hyps}, the finest step "
                         f"{min(h.dt for h in fixed):g} s, {len(ps)} parameters")


#: The fitted run "depends on its step" when halving the step raises the mean square ratio
#: by more than this factor.
STEP_SENSITIVE = 1.5


def _rests_on_step(scenario: Scenario, ps: ParameterSet, sol: Solution) -> bool:
    """Whether the fit ``sol`` rests on the integration error of its hypothesis' step: its
    mean square ratio grows by more than :data:`STEP_SENSITIVE` at half the step."""
    s = sol.hypothesis.apply(ps.apply(scenario, sol.theta))
    cmp, _, _ = _simulate_ratios(s.with_simulation(dt=s.simulation.dt / 2))
    if cmp is None:
        return True
    return not mean_square_ratio(_ratios(cmp)) <= STEP_SENSITIVE * sol.mean_square_ratio


def _step_check(fitted: Scenario, after_cmp, before_tr, after_tr) -> dict:
    """The fitted constants re-simulated at half the step, and the peak voltages.

    A fit of a fixed-step hypothesis may rest on that step's integration error (a fast
    transient the step does not resolve); this says whether it does.
    """
    out: dict = {"dt": fitted.simulation.dt, "integrator": fitted.simulation.integrator}
    for key, tr in (("max_u_stated", before_tr), ("max_u_fitted", after_tr)):
        out[key] = float(np.nanmax(np.abs(tr.u))) if tr is not None else math.nan
    if after_cmp is None or fitted.simulation.integrator not in ("rk4", "euler"):
        return out
    half = fitted.with_simulation(dt=fitted.simulation.dt / 2)
    cmp, note, tr = _simulate_ratios(half)
    msr = mean_square_ratio(_ratios(after_cmp))
    out.update(dt_half=half.simulation.dt, msr=msr,
               msr_half=mean_square_ratio(_ratios(cmp)) if cmp is not None else math.inf,
               max_u_half=float(np.nanmax(np.abs(tr.u))) if tr is not None else math.nan,
               note_half=note)
    out["step_sensitive"] = bool(not out["msr_half"] <= STEP_SENSITIVE * msr)
    return out


def _starts(pb: Problem, rng, n: int) -> list:
    """The stated point and ``n − 1`` random ones: the stated point moved by a normal step of
    half a scale per parameter (clipped to the box), halved until the run does not diverge
    (at most 6 times; a start that still diverges is kept, the fit then says so)."""
    ps = pb.parameters
    out = [ps.stated]
    for _ in range(n - 1):
        step = 0.5 * rng.normal(size=len(ps)) * ps.scale
        for _ in range(6):
            theta = np.clip(ps.stated + step, ps.lower, ps.upper)
            if pb.evaluate(theta, jacobian=False).finite:
                break
            step = step / 2
        out.append(theta)
    return out


#: Stated assumptions that name a fitted constant (dropped from the fitted scenario's list).
_FITTED_WORDS = ("delta1", "delta2", "z(0)", "ia(0)", "ahat(0)", "x2f(0)", "x3f(0)")


def _fitted_scenario(scenario: Scenario, ps: ParameterSet, best: Solution) -> Scenario:
    """The stated scenario with the fitted constants, under the best hypothesis."""
    s = best.hypothesis.apply(ps.apply(scenario, best.theta))
    off = s.figure_time_offset
    if off > 0:   # the shifted figure times must stay inside the run
        dt = s.simulation.dt
        # the schedule ends at the paper's 60 s: hold its last values over the extra samples
        s = s.replace(reference=dataclasses.replace(s.reference, hold_last=True))
        s = s.with_simulation(duration=math.ceil((s.simulation.duration + off) / dt - 1e-9) * dt)
    return s.replace(name="paper-fitted",
                     description="Section IV of Park, Yoo, Park & Choi (2010) with the constants "
                                 "the paper does not print inferred from its Fig. 2 and Fig. 3 "
                                 "by dsclab fit",
                     assumptions=(f"inferred by dsclab fit (hypothesis "
                                  f"{best.hypothesis.name}): delta1, delta2, x2f(0), x3f(0), "
                                  f"z(0), ia(0), ahat(0) and the figure time offset; see the "
                                  f"fit report for intervals and what is not determined",
                                  *(a for a in scenario.assumptions
                                    if not any(k in a for k in _FITTED_WORDS))))


#: Largest relative change a "releasing X would remove it" suggestion may ask for.
MAX_RELEASE_CHANGE = 0.5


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
            par = ps_all.parameters[j]
            # the linearized best step, within ±MAX_RELEASE_CHANGE of the printed value
            limit = MAX_RELEASE_CHANGE * abs(par.stated)
            beta = float(np.clip(-float(c @ r) / cc, -limit, limit))
            after = float(np.sqrt(max((r + beta * c) @ (r + beta * c), 0.0)))
            if after < best_row[2]:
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
