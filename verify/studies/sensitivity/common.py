"""Helpers shared by the local and global sensitivity studies: input checks and batched evaluation.

:func:`check_batchable` refuses, in one line, a scenario the batched runner of
:mod:`dsclab.verify.sim.batch` cannot run; :func:`evaluate_in_batches` runs the
metrics of many scenarios :data:`BATCH` at a time (also used by the Monte Carlo
and Remark 5 studies).

Examples
--------
>>> from dsclab.design.scenario import Scenario
>>> check_batchable(Scenario.load('paper')).simulation.integrator
'auto'
"""

from __future__ import annotations

from typing import Sequence

from ....design.errors import ScenarioError
from ....design.params import Gains, PhysicalParams
from ....design.scenario import Scenario
from ...sim.batch import BatchRunner
from ...sim.budget import check_window
from ...sim.metrics import MetricOptions

__all__ = ["BATCH", "check_batchable", "evaluate_in_batches"]

#: Scenario evaluations per call of the batched runner (bounds the memory of the inputs).
BATCH = 64

# local columns and global ranges name a parameter by its bare name: no clashes
assert not set(Gains.names()) & set(PhysicalParams.names())


def check_batchable(scenario: Scenario) -> Scenario:
    """Refuse, in one line, a scenario the batched runner cannot run (cvodes, sampled-data).

    Examples
    --------
    >>> s = Scenario.load('paper')
    >>> check_batchable(s.with_simulation(integrator='cvodes'))
    Traceback (most recent call last):
    ...
    dsclab.design.errors.ScenarioError: simulation: expected integrator = 'rk4' or 'auto' and discretization = 'continuous' (the batched runner), got 'cvodes, continuous'
    """
    opts = scenario.simulation
    if not scenario.batchable:
        raise ScenarioError("simulation", "integrator = 'rk4' or 'auto' and discretization = "
                                          "'continuous' (the batched runner)",
                            f"{opts.integrator}, {opts.discretization}"
                            + (", controller.sample_time set" if scenario.controller.sampled.enabled
                               else ""))
    return scenario


def _metric_options(scenario: Scenario, options: MetricOptions | None) -> MetricOptions:
    opts = MetricOptions(max_abs=scenario.simulation.max_abs) if options is None else options
    check_window(scenario.simulation.duration, opts.t0, scenario.simulation.dt, field="t0")
    return opts


def _check_metrics(metrics: Sequence[str], allowed: Sequence[str], what: str) -> tuple:
    metrics = tuple(metrics)
    bad = [m for m in metrics if m not in allowed]
    if bad or not metrics:
        raise ScenarioError("metrics", f"{what} ({', '.join(allowed)})",
                            bad[0] if bad else list(metrics))
    return metrics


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
