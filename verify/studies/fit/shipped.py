"""The fit shipped with dsclab: ``paper-fitted`` and what ``dsclab fit`` found when it wrote it.

``dsclab fit --scenario paper`` writes ``paper-fitted.toml`` and ``fit.json``; the
package ships both (``design/scenarios/paper-fitted.toml`` and
``verify/studies/data/paper-fitted.fit.json``), so that ``dsclab paper`` and the
report can show the inferred constants, their intervals and what the figures
cannot determine without re-running the fit (minutes).  ``tests/verify/studies/
test_fit_shipped.py`` checks that the two agree with each other and that
re-simulating ``paper-fitted`` reproduces the reduction the JSON states.

Examples
--------
>>> info = shipped_fit()
>>> info['fitted_scenario'], sorted(info['mean_square_ratio'])
('paper-fitted', ['fitted', 'reduction', 'stated'])
"""

from __future__ import annotations

import functools
import json
from pathlib import Path

__all__ = ["shipped_fit", "SHIPPED_JSON"]

#: The fit.json written together with the shipped ``paper-fitted.toml``.
SHIPPED_JSON = Path(__file__).resolve().parent.parent / "data" / "paper-fitted.fit.json"


@functools.cache
def shipped_fit() -> dict:
    """The shipped fit.json as a dict (see :meth:`~dsclab.verify.studies.fit.result.FitResult.to_dict`)."""
    return json.loads(SHIPPED_JSON.read_text(encoding="utf-8"))
