"""Figures of ``dsclab tune``: convergence per start, and stated vs tuned runs (Fig. 2/3 style).

Both write a PNG and return its path; the scenario names reach the titles and
legends only through :func:`~dsclab.design.usertext.mpl_literal`.

Examples
--------
>>> fig = _figure(figsize=(2.0, 1.5))
>>> fig.get_size_inches().tolist(), fig.get_layout_engine().__class__.__name__
([2.0, 1.5], 'ConstrainedLayoutEngine')
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...design.usertext import mpl_literal

__all__ = ["before_after", "convergence"]


def _figure(**kw):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(layout="constrained", **kw)
    FigureCanvasAgg(fig)
    return fig


def convergence(result, path: str | Path) -> Path:
    """Objective of the accepted points vs iteration, one line per start; rejected trials as dots."""
    fig = _figure(figsize=(6.4, 4.0))
    ax = fig.subplots()
    for k in sorted({h.start for h in result.history}):
        acc = [h for h in result.history if h.start == k and h.accepted]
        rej = [h for h in result.history if h.start == k and not h.accepted
               and np.isfinite(h.objective)]
        (line,) = ax.plot([h.iteration for h in acc], [h.objective for h in acc], "o-", ms=3,
                          label=f"start {k}")
        if rej:
            ax.plot([h.iteration for h in rej], [h.objective for h in rej], "x",
                    color=line.get_color(), alpha=0.4, ms=4)
    ax.set_yscale("log")
    ax.set_xlabel("iteration")
    ax.set_ylabel(f"objective ({result.objective}, mean over training seeds)")
    ax.set_title(f"dsclab tune, scenario {mpl_literal(result.scenario)}: accepted (o) and "
                 "rejected (x) trials", fontsize="medium")
    ax.grid(True, lw=0.4, alpha=0.6)
    ax.legend(fontsize="small")
    path = Path(path)
    fig.savefig(path, dpi=120)
    return path


def before_after(stated, tuned, path: str | Path) -> Path:
    """S11, S12, S̄13 and u of the stated and the tuned gains, both with the scenario's seed."""
    from ..sim.simulation import simulate

    runs = [(f"stated gains ({mpl_literal(stated.name)})", simulate(stated), "C0"),
            (f"tuned gains ({mpl_literal(tuned.name)})", simulate(tuned), "C3")]
    fig = _figure(figsize=(10, 7))
    axes = fig.subplots(2, 2).ravel()
    titles = (("S11 (m)", 0), ("S12 (m)", 1), ("S̄13 (rad)", 2))
    for ax, (label, i) in zip(axes[:3], titles):
        for name, tr, color in runs:
            ax.plot(tr.t, tr.S1[i], color=color, lw=0.8, label=name)
        ax.set_ylabel(label)
        ax.set_title(f"tracking error {label.split()[0]}", fontsize="medium")
    ax = axes[3]
    for name, tr, color in runs:
        ax.plot(tr.t, tr.u[0], color=color, lw=0.7, label=f"{name}: u1")
        ax.plot(tr.t, tr.u[1], color=color, lw=0.7, ls="--", label=f"{name}: u2")
    ax.set_ylabel("u (V)")
    ax.set_title("control voltages", fontsize="medium")
    for ax in axes:
        ax.set_xlabel("time t (s)")
        ax.grid(True, lw=0.4, alpha=0.6)
        ax.legend(fontsize="x-small")
    fig.suptitle(f"stated vs tuned gains, disturbance seed {stated.disturbance.seed}")
    path = Path(path)
    fig.savefig(path, dpi=120)
    return path
