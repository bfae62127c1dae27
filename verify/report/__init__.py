"""dsclab.verify.report — the paper reproduced and explained: Fig. 2 and Fig. 3 and the derivation report (notebook and HTML page).

Public names (imported on first use):

- :func:`fig2`, :func:`fig3`, :func:`save_figures` — the paper's figures from a trace;
- the digitized curves and the rms difference per panel are in
  :mod:`dsclab.verify.studies.paper_data` (:func:`~dsclab.verify.studies.paper_data.compare`);
- :func:`build_report` (``dsclab report``) — executes the notebook source
  ``derivation.py`` and renders :func:`render_html`; display objects in ``notebook``.

Examples
--------
>>> from dsclab.verify import report
>>> report.build_report.__module__
'dsclab.verify.report.build'
"""

from ..sim.lazy import lazy_exports

_EXPORTS = {
    "fig2": "figures", "fig3": "figures", "save_figures": "figures",
    "build_report": "build", "ReportResult": "build", "ReportError": "build",
    "render_html": "html_page",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
