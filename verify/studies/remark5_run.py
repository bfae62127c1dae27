"""The runs of the Remark 5 study: coarse sweeps, batched refinement, replication over seeds.

:func:`run_study` is the engine behind
:func:`dsclab.verify.studies.remark5.remark5_study` (which validates the
options and adds the dt/10 checks).  Every run goes through one cache keyed by
(parameter, value, seed), so a value is never run twice (a sweep's own nominal
value is the scenario's run, shared by every sweep), and every stage is one or
a few calls of the batched runner: the coarse grid and the rounds of
:func:`dsclab.verify.studies.refine.refine` on the scenario's disturbance seed
(each round one call for all pieces together), then the other seeds on the
values the report states (:meth:`PieceResult.reported
<dsclab.verify.studies.remark5_piece.PieceResult.reported>`: the scenario's
value, the smallest error, the limit).  A value fails when any of its seeds
fails, so a replicate that fails sends the study into another pass (refine,
judge, replicate) until nothing changes.

Examples
--------
>>> from dsclab.design.scenario import Scenario
>>> from dsclab.verify.sim.metrics import MetricOptions
>>> from dsclab.verify.studies.remark5 import Piece
>>> s = Scenario.load('paper').with_simulation(duration=1.0)
>>> st = run_study(s, [(Piece('k1', 'increase'), 3.0, [1.0, 3.0, 9.0])], seeds=(0,),
...                options=MetricOptions(t0=0.5), refine=False)
>>> st.runs                # base + 2 values: k1 = 3 is the base run itself
{'coarse': 3, 'replicate': 0, 'refine': 0}
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np

from ...design.errors import ScenarioError
from ...design.scenario import Scenario
from ..sim.metrics import MetricOptions, position_error
from .refine import DEFAULT_REL_TOL, MinimumSearch, TransitionSearch, local_minima
from .refine import refine as refine_searches
from .refine import transitions as find_transitions
from .sensitivity import evaluate_in_batches

__all__ = ["run_study", "PASSES"]

#: Passes of refinement: a pass refines what the data so far show (a minimum found
#: while bisecting a transition is refined in the next pass).
PASSES = 6


def _searches(xs: list, objective, *, x_tol: float, rel_tol: float, flat_tol: float) -> list:
    """The searches the sampled curve still needs: unlocated minima and transitions.

    ``xs`` sorted; ``objective(x)`` the scenario seed's error, NaN where a seed fails.
    A minimum is refined when both neighbours converge (else the transition
    search covers it) and one of them is more than ``rel_tol`` above it (else it
    is flat); not at all on a curve flatter than ``flat_tol``.
    """
    ys = [objective(v) for v in xs]
    tol = 1.0 + x_tol * (1.0 + 1e-9)
    fin = [y for y in ys if math.isfinite(y)]
    flat = not fin or (max(fin) - min(fin)) < flat_tol * min(fin)
    out: list = []
    for i in ([] if flat else local_minima(xs, ys)):
        if (math.isfinite(ys[i - 1]) and math.isfinite(ys[i + 1])
                and max(ys[i - 1], ys[i + 1]) > ys[i] * (1.0 + rel_tol)
                and max(xs[i + 1] / xs[i], xs[i] / xs[i - 1]) > tol):
            out.append(MinimumSearch(xs[i - 1], xs[i], xs[i + 1], ys[i - 1], ys[i], ys[i + 1],
                                     rel_tol=x_tol))
    for i, j in find_transitions(ys):
        if max(xs[i] / xs[j], xs[j] / xs[i]) > tol:
            out.append(TransitionSearch(xs[i], ys[i], xs[j], rel_tol=x_tol))
    return out


def _variant(scenario: Scenario, parameter: str | None, value: float | None,
             seed: int) -> Scenario:
    s = scenario
    if seed != scenario.disturbance.seed:
        s = s.replace(disturbance=dataclasses.replace(s.disturbance, seed=seed))
    if parameter is not None:
        s = s.replace(gains=s.gains.replace(**{parameter: float(value)}))
    return s


def run_study(scenario: Scenario, sweeps: Sequence[tuple], *, seeds: Sequence[int],
              workers: int | None = None, options: MetricOptions | None = None,
              progress: bool = False, u_limit: float | None = None, refine: bool = True,
              x_tol: float = DEFAULT_REL_TOL, rel_tol: float = 0.01, flat_tol: float = 0.02):
    """Run and judge the sweeps ``(piece, nominal, coarse values in Remark 5's order)``.

    Returns a :class:`~dsclab.verify.studies.remark5.Remark5Study` with
    ``runs`` = runs per stage; ``seconds`` and the dt/10 checks are the caller's.
    """
    from .remark5 import PieceResult, Remark5Study, Verdict, judge
    seeds = tuple(int(s) for s in seeds)
    s0 = seeds[0]
    nominal_of = {p.parameter: float(nominal) for p, nominal, _ in sweeps}
    cache: dict[tuple, dict] = {}

    def canon(it):          # a sweep's own nominal value is the scenario itself: run it once
        k, v, s = it
        return (None, None, s) if k is not None and v == nominal_of.get(k) else it

    def run(items, desc):
        items = list(dict.fromkeys(items))
        todo = list(dict.fromkeys(canon(it) for it in items
                                  if it not in cache and canon(it) not in cache))
        rows = evaluate_in_batches([_variant(scenario, *it) for it in todo], workers=workers,
                                   options=options, progress=progress, desc=desc)
        cache.update(zip(todo, rows))
        for it in items:
            cache.setdefault(it, cache[canon(it)])
        return len(todo)

    base_key = (None, None, s0)
    counts = {"coarse": run([base_key] + [(p.parameter, float(v), s0)
                                          for p, _, vals in sweeps for v in vals],
                            "Remark 5 sweeps"), "replicate": 0, "refine": 0}
    base = cache[base_key]
    if base["diverged"]:
        raise ScenarioError("scenario", "a scenario whose own run converges", scenario.name,
                            detail=f"it diverges at t = {base['diverged_time']:g} s")
    limit = 2.0 * base["max_u"] if u_limit is None else float(u_limit)

    def fails(r):
        return bool(r["diverged"]) or r["max_u"] > limit

    def objective(parameter, value):
        """The scenario seed's error; NaN where any seed run so far fails."""
        rs = [cache[(parameter, value, s)] for s in seeds if (parameter, value, s) in cache]
        return math.nan if any(fails(r) for r in rs) else position_error(rs[0])

    def evaluate(values, params):
        counts["refine"] += run([(k, float(v), s0) for v, k in zip(values, params)],
                                "Remark 5 refinement")
        return np.array([objective(k, float(v)) for v, k in zip(values, params)])

    def judged():
        out = []
        for p, nominal, vals in sweeps:
            coarse = {float(v) for v in vals}
            xs = sorted({k[1] for k in cache if k[0] == p.parameter},
                        reverse=p.direction == "decrease")
            runs = [{s: cache[(p.parameter, v, s)] for s in seeds
                     if (p.parameter, v, s) in cache} for v in xs]
            res = PieceResult(p, nominal, np.array(xs), runs, seeds,
                              np.array([v in coarse for v in xs]),
                              Verdict("refuted", None, None, None), limit,
                              x_tol if refine else None, judge_tol=(rel_tol, flat_tol))
            res.verdict = judge(res.values, res.sweep_error, diverged=res.diverged,
                                saturated=res.saturated, rel_tol=rel_tol, flat_tol=flat_tol)
            out.append(res)
        return out

    # refine on the scenario's seed, then replicate what the report states; a replicate
    # that fails makes its value fail, so the next pass re-locates and re-replicates
    results = []
    for _ in range(PASSES + 1):
        searches, keys = [], []
        for p, _, _ in (sweeps if refine else ()):
            new = _searches(sorted({k[1] for k in cache if k[0] == p.parameter}),
                            lambda v, q=p.parameter: objective(q, v),
                            x_tol=x_tol, rel_tol=rel_tol, flat_tol=flat_tol)
            searches += new
            keys += [p.parameter] * len(new)
        if searches:
            refine_searches(searches, evaluate, keys=keys)
        results = judged()
        n = run([(res.piece.parameter, float(res.values[i]), s) for res in results
                 for i in res.reported() for s in seeds[1:]], "Remark 5 seeds")
        counts["replicate"] += n
        if not searches and n == 0:
            break
    results = judged()
    return Remark5Study(scenario.name, results, base, limit, options.t0 if options else 20.0,
                        0.0, sum(counts.values()), seeds=seeds, x_tol=x_tol if refine else None,
                        runs=counts, rel_tol=rel_tol, flat_tol=flat_tol)
