"""The drive figure of any run: voltages and currents against their limits, wheel speeds, error.

Fig. 2 and Fig. 3 follow the paper's layout; a run of one's own robot also
needs what the drives see.  :func:`drive_figure` draws, for any trace,

(a) the applied motor voltages u1, u2 with the scenario's ``actuator.u_max``
    as dashed lines, and the time at the limit in the legend;
(b) the armature currents i_a1, i_a2 with ``actuator.i_max``;
(c) the wheel angular velocities v1, v2;
(d) the position error ‖(x − x_r, y − y_r)‖ on a log scale, its rms after
    ``t_settle`` written in the title of the panel.

Without limits (the paper's theory) the dashed lines are absent and the
title says "no actuator limits".  Scenario names reach the figure only
through :func:`dsclab.design.usertext.mpl_literal`.

Examples
--------
>>> import numpy as np
>>> from dsclab.verify.sim.trace import Trace
>>> tr = Trace.empty(61); tr.t[:] = np.linspace(0, 60, 61)
>>> for k in ('x1', 'x2', 'x3', 'ref', 'u', 'S1'):
...     getattr(tr, k)[:] = 0.0
>>> tr.u[0] = np.linspace(-20, 20, 61)
>>> fig = drive_figure(tr, u_max=(12.0, 12.0))
>>> [ax.get_title(loc='left') for ax in fig.axes][:2]
['(a) motor voltages', '(b) armature currents']
>>> [ln.get_label() for ln in fig.axes[0].get_lines()][:3]
['u1 (at the limit 43% of the time)', 'u2', 'u_max = ±12 V']
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ...design.usertext import mpl_literal
from ..sim.limits import CURRENT_RTOL, VOLTAGE_RTOL, at_limit
from ..sim.metrics import position_error_series
from ..sim.trace import DPI, Trace

__all__ = ["drive_figure"]

def _limits(ax, trace: Trace, values: np.ndarray, names: tuple[str, str],
            limit: tuple[float, float] | None, unit: str, symbol: str,
            rtol: float = VOLTAGE_RTOL) -> None:
    for i, (name, color) in enumerate(zip(names, ("C0", "C1"))):
        label = name
        if limit is not None:
            # the rule of the trace's ``limits`` (dsclab.verify.sim.limits), so both agree
            frac = float(np.mean(at_limit(values[i], limit[i], rtol=rtol)))
            if frac > 0:
                label += f" (at the limit {100 * frac:.2g}% of the time)"
        ax.plot(trace.t, values[i], color=color, lw=1.2 if i else 1.6,
                ls="-" if i == 0 else "-.", label=label)
    if limit is None:
        return
    same = limit[0] == limit[1]
    for i in range(1 if same else 2):
        text = (f"{symbol} = ±{limit[0]:g} {unit}" if same
                else f"{symbol},{i + 1} = ±{limit[i]:g} {unit}")
        for sign in (1, -1):
            ax.axhline(sign * limit[i], color="k" if same else ("C0", "C1")[i], ls="--",
                       lw=0.9, label=text if sign == 1 else None)


def drive_figure(trace: Trace, *, u_max: tuple[float, float] | None = None,
                 i_max: tuple[float, float] | None = None, t_settle: float = 20.0,
                 path: str | Path | None = None) -> Figure:
    """Voltages and currents against their limits, wheel velocities, position error (2×2).

    Parameters
    ----------
    trace
        The run (``u``, ``x2``, ``x3``, ``x1``, ``ref`` are drawn).
    u_max, i_max
        The scenario's ``actuator.u_max`` and ``actuator.i_max`` (None: not limited).
    t_settle
        Start (s) of the window whose rms position error the panel (d) title states
        (the whole run when the trace is shorter).
    path
        If given, also save the figure there as PNG (dpi :data:`DPI`).

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(12, 8.2), layout="constrained")
    FigureCanvasAgg(fig)
    a, b, c, d = fig.subplots(2, 2).ravel()
    meta = trace.meta
    limited = u_max is not None or i_max is not None
    fig.suptitle(f"Drives: scenario {mpl_literal(str(meta.get('scenario', '(unnamed)')))}"
                 + ("" if limited else " (no actuator limits)"))
    _limits(a, trace, trace.u, ("u1", "u2"), u_max, "V", "u_max")
    _limits(b, trace, trace.x3, ("i_a1", "i_a2"), i_max, "A", "i_max", rtol=CURRENT_RTOL)
    _limits(c, trace, trace.x2, ("v1", "v2"), None, "", "")
    err = position_error_series(trace)
    d.semilogy(trace.t, np.maximum(err, 1e-12), color="C0", lw=1.4, label="position error")
    late = trace.t >= t_settle if trace.t.size and trace.t[-1] > t_settle else slice(None)
    window = f"t ≥ {t_settle:g} s" if not isinstance(late, slice) else "whole run"
    rms = float(np.sqrt(np.mean(err[late] ** 2))) if err.size else float("nan")
    for ax, title, ylabel in ((a, "(a) motor voltages", "u (V)"),
                              (b, "(b) armature currents", "i_a (A)"),
                              (c, "(c) wheel angular velocities", "v (rad/s)"),
                              (d, f"(d) position error (rms {rms:.3g} m, {window})",
                               "‖(x − x_r, y − y_r)‖ (m)")):
        ax.set_title(title, loc="left")
        ax.set_xlabel("time t (s)")
        ax.set_ylabel(ylabel)
        ax.grid(True, lw=0.4, alpha=0.6)
        ax.legend(loc="best", fontsize="small")
        if trace.t.size:
            ax.set_xlim(0.0, float(np.nanmax(trace.t)))
    if path is not None:
        fig.savefig(path, dpi=DPI)
    return fig
