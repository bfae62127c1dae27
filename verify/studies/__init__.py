"""dsclab.verify.studies — what is learnt by running the design: derivation checks, gain sweeps, sensitivity, Monte Carlo, Remarks 3, 5 and 6, and the linear analysis.

Each study is a library function that takes a ``Scenario`` and keyword options and
returns a result object (``.report()`` or ``.table()``, ``.save(dir)``, ``.plot()``);
its command-line module in :mod:`dsclab.verify.cli` parses arguments and maps errors
to exit statuses.  Public names (imported on first use):

- :func:`run_checks` (``dsclab check``), :func:`run_sweep` (``dsclab sweep``),
  :func:`local_sensitivity` and :func:`global_sensitivity` (``dsclab sensitivity``),
  :func:`montecarlo` (``dsclab montecarlo``), :func:`complexity` (``dsclab complexity``,
  Remark 3), :func:`analyze` (``dsclab analyze``), :func:`remark5_study` (Remark 5),
  :func:`adaptation_study` (Remark 6), :func:`fit` (``dsclab fit``);
- :func:`paper_curves`, :func:`compare` — the digitized Fig. 2 and Fig. 3 and the rms
  difference of a run to them, per panel (:mod:`~dsclab.verify.studies.paper_data`).

Examples
--------
>>> from dsclab.verify import studies
>>> studies.run_checks.__module__
'dsclab.verify.studies.checks'
"""

from ..sim.lazy import lazy_exports

_EXPORTS = {
    "run_checks": "checks", "CheckReport": "checks", "UnknownCheckError": "checks",
    "run_sweep": "sweep", "SweepSpec": "sweep", "SweepResult": "sweep", "parse_axis": "sweep",
    "read_results": "sweep", "plot_sweep": "sweep", "SweepError": "sweep",
    "local_sensitivity": "sensitivity", "LocalSensitivity": "sensitivity",
    "global_sensitivity": "sensitivity", "GlobalSensitivity": "sensitivity",
    "Ranges": "sensitivity",
    "montecarlo": "montecarlo", "MonteCarlo": "montecarlo",
    "complexity": "complexity", "ComplexityTable": "complexity",
    "analyze": "analyze", "Analysis": "analyze", "EquilibriumError": "error_dynamics",
    "error_dynamics": "error_dynamics", "find_equilibrium": "error_dynamics",
    "remark5_study": "remark5", "Remark5Study": "remark5",
    "adaptation_study": "adaptation", "AdaptationStudy": "adaptation",
    "fit": "fit", "FitResult": "fit",
    "paper_curves": "paper_data", "compare": "paper_data", "PaperCurves": "paper_data",
    "Comparison": "paper_data",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
