"""dsclab.verify — the closed loop run, studied and reported: simulation engine, studies, report, jobs, CLI.

Sub-packages, each importing only those before it:

- :mod:`dsclab.verify.sim`: the simulation engine (compiled rollout, batch runner,
  metrics, traces, controller library, C build; the compile cache is
  :mod:`dsclab.design.compile`);
- :mod:`dsclab.verify.studies`: what is learnt by running it (checks, sweeps,
  sensitivity, Monte Carlo, Remark 5, Remark 6, complexity, linear analysis);
- :mod:`dsclab.verify.report`: the paper's figures and data, and the derivation report;
- :mod:`dsclab.verify.run` and :mod:`dsclab.verify.paper`: the jobs (one simulation, the
  paper reproduction);
- :mod:`dsclab.verify.cli`: the ``dsclab`` command line, one module per subcommand.

Examples
--------
>>> from dsclab.verify import simulate
>>> callable(simulate)
True
"""

from .sim.errors import CompilerWarning, DivergenceError, DsclabWarning, IntegratorError
from .sim.simulation import simulate
from .sim.trace import Trace

__all__ = ["simulate", "Trace", "DivergenceError", "IntegratorError", "DsclabWarning", "CompilerWarning"]
