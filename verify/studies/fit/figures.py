"""Overlays of ``dsclab fit``: Fig. 2 and Fig. 3 with the stated, the fitted and the paper's curves.

The paper's curves are the packaged digitized points (dots, with their reading
uncertainty as error bars); the stated-assumption run is grey, the fitted run
red.  The fitted run is drawn against figure time, i.e. shifted by its fitted
``figure_time_offset``.

Examples
--------
>>> fig = _figure(figsize=(2.0, 1.5))
>>> fig.get_layout_engine().__class__.__name__
'ConstrainedLayoutEngine'
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..paper_data import UNCERTAINTY, paper_curves

__all__ = ["overlay_fig2", "overlay_fig3"]

_STYLE = (("stated constants", "0.55", 1.0), ("fitted constants", "C3", 0.9))


def _figure(**kw):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(layout="constrained", **kw)
    FigureCanvasAgg(fig)
    return fig


def _time(trace) -> np.ndarray:
    """The trace's time axis in figure time (minus its figure_time_offset)."""
    return trace.t - float(trace.meta.get("figure_time_offset", 0.0))


def _panel(ax, traces, signal, row, column, title, *, scale=1.0):
    c = paper_curves()
    for tr, (label, color, lw) in zip(traces, _STYLE):
        if tr is not None:
            ax.plot(_time(tr), getattr(tr, signal)[row] / scale, color=color, lw=lw, label=label)
    t, y = c.series(column)
    ax.errorbar(t, y / scale, yerr=UNCERTAINTY[column] / scale, fmt="o", ms=2.2, color="k",
                elinewidth=0.6, label="paper (digitized)")
    ax.set_title(title, fontsize="medium")
    ax.set_xlabel("time t (s)")
    ax.grid(True, lw=0.4, alpha=0.6)


def _clip_to_paper(ax, traces, row: int, column: str) -> None:
    """Limit a voltage panel to the digitized range (with a margin): the first milliseconds'
    peak, which the figure cannot show, would flatten everything else; the title says it."""
    _, y = paper_curves().series(column)
    lo, hi = float(np.min(y)), float(np.max(y))
    pad = 0.3 * (hi - lo) + 1.0
    ax.set_ylim(lo - pad, hi + pad)
    peaks = [float(np.nanmax(np.abs(tr.u[row]))) for tr in traces if tr is not None]
    if peaks and max(peaks) > hi + pad:
        ax.set_title(ax.get_title() + "  (peaks |u| " + ", ".join(f"{p:.3g}" for p in peaks)
                     + " V off the axis)", fontsize="medium")


def overlay_fig2(traces, path: str | Path) -> Path:
    """Fig. 2: the x–y path and S11, S12, S̄13."""
    c = paper_curves()
    fig = _figure(figsize=(11, 7.5))
    axes = fig.subplots(2, 2).ravel()
    ax = axes[0]
    for tr, (label, color, lw) in zip(traces, _STYLE):
        if tr is not None:
            ax.plot(tr.x1[0], tr.x1[1], color=color, lw=lw, label=label)
    ref = next((tr for tr in traces if tr is not None), None)
    if ref is not None:
        ax.plot(ref.ref[0], ref.ref[1], color="C0", lw=0.8, ls="-.", label="reference")
    ax.plot(c.path[0], c.path[1], "o", ms=2.2, color="k", label="paper (digitized)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("Fig. 2(a): path", fontsize="medium")
    ax.grid(True, lw=0.4, alpha=0.6)
    for ax, (i, col, title) in zip(axes[1:], ((0, "S11_dsc", "Fig. 2(b): S11 (m)"),
                                              (1, "S12_dsc", "Fig. 2(c): S12 (m)"),
                                              (2, "S13_dsc", "Fig. 2(d): S̄13"))):
        _panel(ax, traces, "S1", i, col, title)
    for ax in axes:
        ax.legend(fontsize="x-small")
    fig.suptitle("dsclab fit: Fig. 2 with the stated and the fitted constants")
    path = Path(path)
    fig.savefig(path, dpi=120)
    return path


def overlay_fig3(traces, path: str | Path) -> Path:
    """Fig. 3: u1, u2, â1, â2, â3 and â4 (×1e-5)."""
    fig = _figure(figsize=(11, 10))
    axes = fig.subplots(3, 2).ravel()
    spec = (("u", 0, "u1", "Fig. 3(a): u1 (V)", 1.0), ("u", 1, "u2", "Fig. 3(a): u2 (V)", 1.0),
            ("ahat", 0, "a1hat", "Fig. 3(b): â1", 1.0), ("ahat", 1, "a2hat", "Fig. 3(b): â2", 1.0),
            ("ahat", 2, "a3hat", "Fig. 3(c): â3", 1.0),
            ("ahat", 3, "a4hat", "Fig. 3(d): â4 (×1e-5)", 1e-5))
    for ax, (sig, row, col, title, scale) in zip(axes, spec):
        _panel(ax, traces, sig, row, col, title, scale=scale)
        if sig == "u":
            _clip_to_paper(ax, traces, row, col)
        ax.legend(fontsize="x-small")
    fig.suptitle("dsclab fit: Fig. 3 with the stated and the fitted constants")
    path = Path(path)
    fig.savefig(path, dpi=120)
    return path
