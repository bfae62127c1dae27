"""``dsclab sweep``: many runs over gains and physical parameters, streamed to disk, resumable.

What is varied is in :mod:`.spec`, ``results.csv`` / ``meta.json`` and resuming in
:mod:`.store`, the evaluation (this process, worker processes or Dask) and
:func:`run_sweep` in :mod:`.execute`, the figures in :mod:`.plots`.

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

from .execute import default_metric_options, evaluate_block, run_sweep
from .plots import plot_sweep
from .spec import (
                   KEY_METRICS,
                   PARAMETERS,
                   Axis,
                   DaskMissingError,
                   SchedulerError,
                   SweepError,
                   SweepRun,
                   SweepSpec,
                   parse_axis,
                   seed_values,
                   sweep_runs,
)
from .store import SweepResult, read_results

__all__ = ["SweepError", "DaskMissingError", "SchedulerError", "PARAMETERS", "KEY_METRICS",
           "Axis", "SweepSpec", "SweepRun", "SweepResult", "parse_axis", "sweep_runs",
           "seed_values", "default_metric_options", "evaluate_block", "run_sweep",
           "read_results", "plot_sweep"]
