"""dsclab.verify.sim — the simulation engine: compiled rollout, batch runner, metrics, traces, controller library and C build.

Public names (imported on first use):

- :func:`simulate`, :class:`Trace`, :class:`Rollout` — one closed-loop run;
- :class:`BatchRunner`, :class:`MetricOptions`, :data:`METRICS` — many runs, metrics compiled;
- :func:`constant_metrics` — which metrics did not vary over a study's runs (one criterion);
- :func:`load_controller_library`, :func:`build`, :func:`run_harness` — generated C in the loop;
- :class:`DivergenceError`, :class:`IntegratorError`, :class:`DsclabWarning`, :class:`CompilerWarning`.

Examples
--------
>>> from dsclab.verify import sim
>>> sim.simulate.__module__
'dsclab.verify.sim.simulation'
"""

from .lazy import lazy_exports

_EXPORTS = {
    "simulate": "simulation", "initial_state": "simulation", "parameter_vector": "simulation",
    "Trace": "trace", "SIGNALS": "trace",
    "Rollout": "rollout", "rk4_step": "rollout",
    "BatchRunner": "batch", "default_workers": "batch",
    "MetricOptions": "metrics", "METRICS": "metrics", "SMOOTH_METRICS": "metrics",
    "trace_metrics": "metrics", "constant_metrics": "metrics", "Constant": "metrics",
    "UNITS": "metrics", "axis_label": "metrics",
    "ControllerLibrary": "controller_lib", "load_controller_library": "controller_lib",
    "build": "cbuild", "run_harness": "cbuild", "float_error": "cbuild", "ns_per_call": "cbuild",
    "DivergenceError": "errors", "IntegratorError": "errors", "DsclabWarning": "errors", "CompilerWarning": "errors",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
