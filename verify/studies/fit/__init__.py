"""``dsclab fit``: infer the constants the paper did not print from its own Fig. 2 and Fig. 3.

The modules, in the order the fit uses them:

- :mod:`.parameters`: what is free (δ1, δ2, x2f(0), x3f(0), z(0), ia(0), â(0), a time
  offset, and released printed constants with a prior);
- :mod:`.hypotheses`: the discrete choices (integrator, step, disturbance, hold);
- :mod:`.model`: the compiled rollout sampled at the figures' times, with exact
  forward sensitivities of the simulator's own step;
- :mod:`.residuals`: every digitized panel weighted by its reading uncertainty;
- :mod:`.solve`: one trust-region Levenberg–Marquardt fit with that Jacobian;
- :mod:`.search`: fit the base hypothesis from several starts, the others from its
  optimum, choose one that does not rest on its step, analyse, re-simulate with
  ``dsclab simulate``'s definitions;
- :mod:`.analysis`, :mod:`.result`, :mod:`.figures`: intervals, identifiability,
  verdicts, the report and the overlays.

Examples
--------
>>> from dsclab.verify.studies.fit import parse_release, default_hypotheses
>>> parse_release(['gamma4=50%']), len(default_hypotheses()) >= 2
({'gamma4': 0.5}, True)
"""

from .hypotheses import Hypothesis, default_hypotheses, load_hypotheses
from .parameters import RELEASABLE, ParameterSet, parse_release
from .result import OUTPUT_FILES, FitResult
from .search import fit

__all__ = ["fit", "FitResult", "Hypothesis", "default_hypotheses", "load_hypotheses",
           "parse_release", "ParameterSet", "RELEASABLE", "OUTPUT_FILES"]
