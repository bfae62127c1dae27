"""Sensitivity of the metrics to the gains: local gradients by reverse-mode AD and global Morris / Sobol' indices.

Local in :mod:`.local`, global (SALib, ranges files) in :mod:`.global_`, the helpers
both use in :mod:`.common`; the command line is :mod:`dsclab.verify.cli.sensitivity`.

Examples
--------
>>> from dsclab.verify.studies import sensitivity
>>> sensitivity.local_sensitivity.__module__, sensitivity.global_sensitivity.__module__
('dsclab.verify.studies.sensitivity.local', 'dsclab.verify.studies.sensitivity.global_')
>>> sensitivity.DEFAULT_RANGES.name, sensitivity.DEFAULT_RANGES.is_file()
('sensitivity_ranges.toml', True)
"""

from .common import check_batchable, evaluate_in_batches
from .global_ import (
                      DEFAULT_N,
                      DEFAULT_RANGES,
                      GLOBAL_METRICS,
                      METHODS,
                      GlobalSensitivity,
                      Range,
                      Ranges,
                      global_sensitivity,
)
from .local import (
                      ADJOINT_BLOCK,
                      LocalSensitivity,
                      local_sensitivity,
                      metric_expressions,
                      report_summary,
)

__all__ = ["ADJOINT_BLOCK", "LocalSensitivity", "local_sensitivity", "metric_expressions",
           "check_batchable", "evaluate_in_batches",
           "Range", "Ranges", "DEFAULT_RANGES", "GLOBAL_METRICS", "METHODS", "DEFAULT_N",
           "GlobalSensitivity", "global_sensitivity", "report_summary"]
