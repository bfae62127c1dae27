"""The figure of the Remark 5 study (``remark5.png``): one panel per piece.

Each panel plots the rms position error on the scenario's disturbance seed
(the curve the verdict is read off) against the swept gain (both axes
logarithmic and labelled), coarse values as circles, the values the report
states with the spread over the seeds (± sd, usually smaller than the marker,
around the seed mean), refined values as small
dots, saturated values as squares at their error, diverged values as crosses
along the top; the scenario's value is a dashed line, the located smallest
error a star with its bracket, and a limit set by a failure a shaded band
between the last working and the first failing value.

Examples
--------
>>> from dsclab.design.scenario import Scenario
>>> from dsclab.verify.sim.metrics import MetricOptions
>>> from dsclab.verify.studies.remark5 import PIECES, remark5_study
>>> st = remark5_study(Scenario.load('paper').with_simulation(duration=1.0), points=3,
...                    pieces=PIECES[:1], options=MetricOptions(t0=0.5), fine_check=False,
...                    seeds=1, refine=False)
>>> len(remark5_figure(st).axes)
2
"""

from __future__ import annotations

import math

import numpy as np

from ...design.usertext import mpl_literal

__all__ = ["remark5_figure"]

_COLOURS = {"coarse": "#1f77b4", "refined": "#2ca02c", "saturated": "#ff7f0e",
            "diverged": "#d62728", "best": "#e6b800", "limit": "#d62728",
            "scenario": "0.45"}
_KIND = {"holds": "#2ca02c", "holds up to": "#1f77b4", "no effect": "0.4", "refuted": "#d62728"}


def _xlabel(piece) -> str:
    unit = " (s)" if piece.parameter.startswith("tau") else " (paper's units)"
    return f"{piece.label}{unit}"


def _panel(ax, p, u_limit: float) -> None:
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    x, e, sd, c = p.values, p.sweep_error, p.sd, p.coarse
    div, sat, ok = p.diverged, p.saturated, p.ok
    order = np.argsort(x)
    fin = order[np.isfinite(e[order]) & ~div[order]]
    ax.plot(x[fin], e[fin], color=_COLOURS["coarse"], lw=0.9, zorder=2)
    m = ok & c
    ax.plot(x[m], e[m], "o", ms=4.5, color=_COLOURS["coarse"], zorder=3)
    m = ok & ~c
    ax.plot(x[m], e[m], ".", ms=5, color=_COLOURS["refined"], zorder=4)
    m = ok & np.isfinite(sd)             # the replicated (stated) values: mean ± sd
    ax.errorbar(x[m], p.error[m], yerr=sd[m], fmt="none", ecolor="k", capsize=2, zorder=5)
    m = sat & np.isfinite(e)
    ax.plot(x[m], e[m], "s", ms=5, color=_COLOURS["saturated"], zorder=4)
    if div.any():
        ax.plot(x[div], np.full(div.sum(), 0.95), "x", ms=6, mew=1.4,
                color=_COLOURS["diverged"], transform=ax.get_xaxis_transform(), zorder=4)
    ax.axvline(p.nominal, color=_COLOURS["scenario"], ls="--", lw=0.9, zorder=1)
    v = p.verdict
    if v.best is not None and v.kind != "no effect":
        b = v.best
        lo, hi = p.bracket(b)
        if b in (0, len(x) - 1):           # at an end of the sweep: no bracket
            lo = hi = x[b]
        ax.errorbar([x[b]], [e[b]], xerr=[[x[b] - lo], [hi - x[b]]], fmt="*", ms=12,
                    color=_COLOURS["best"], mec="k", mew=0.6, ecolor="k", elinewidth=1.2,
                    capsize=3, zorder=5)
    if v.limit is not None and v.failure in ("diverged", "saturated") and v.limit + 1 < len(x):
        a, b = sorted((x[v.limit], x[v.limit + 1]))
        ax.axvspan(a, b, color=_COLOURS["limit"], alpha=0.25, lw=0, zorder=0)
        ax.axvline(x[v.limit], color=_COLOURS["limit"], lw=1.0, zorder=1)
    ax.set_xscale("log")
    ax.set_yscale("log")
    good = e[np.isfinite(e)]
    if good.size and good.max() < 1.2 * good.min():   # a flat curve: show ±20 %, not noise
        mid = math.sqrt(good.max() * good.min())
        ax.set_ylim(mid / 1.2, mid * 1.2)
    lo, hi = ax.get_ylim()
    subs = (1.0, 2.0, 5.0) if hi / lo > 4 else (1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0)
    ax.yaxis.set_major_locator(LogLocator(base=10.0, subs=subs))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda y, _: f"{y:.3g}"))
    ax.yaxis.set_minor_formatter(NullFormatter())
    ax.tick_params(labelsize="x-small", which="both")
    ax.set_xlabel(_xlabel(p.piece) + ("  →  Remark 5" if p.piece.direction == "increase"
                                      else "  ←  Remark 5"), fontsize="small")
    ax.set_ylabel("rms position error (m)", fontsize="small")
    head = v.kind
    stated = v.kind == "holds up to" or (v.kind == "no effect"
                                         and v.failure in ("diverged", "saturated"))
    if v.limit is not None and stated:
        head += f" {x[v.limit]:.3g}"
    if v.failure and (stated or v.kind == "refuted"):
        head += f" ({v.failure})"
    ax.set_title(f"{p.piece.label} {p.piece.arrow}: {head}", fontsize="medium",
                 color=_KIND[v.kind])
    ax.grid(True, which="major", lw=0.4, alpha=0.6)
    ax.grid(True, which="minor", lw=0.2, alpha=0.4)


def remark5_figure(study):
    """The panels of ``study`` (a :class:`~dsclab.verify.studies.remark5.Remark5Study`)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    n = len(study.pieces)
    cols = min(4, n + 1)
    rows = math.ceil((n + 1) / cols)
    fig = Figure(figsize=(4.6 * cols, 3.6 * rows + 0.6), layout="constrained")
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(rows, cols)).ravel()
    for ax, p in zip(axes, study.pieces):
        _panel(ax, p, study.u_limit)
    leg = axes[n]
    leg.axis("off")
    k = len(study.seeds)
    handles = [
        Line2D([], [], color=_COLOURS["coarse"], marker="o", label="coarse grid"),
        Line2D([], [], color=_COLOURS["refined"], marker=".", ls="none", ms=8,
               label="added by the refinement"),
        Line2D([], [], color="k", marker="|", ls="none", ms=8,
               label=f"stated values: ± sd over {k} seed{'s' if k > 1 else ''} "
                     "(mostly under the marker)"),
        Line2D([], [], color=_COLOURS["best"], marker="*", mec="k", ls="-", ms=12,
               label="smallest error, bar: its bracket (none at an end)"),
        Patch(color=_COLOURS["limit"], alpha=0.25, label="limit: last working → first failing"),
        Line2D([], [], color=_COLOURS["saturated"], marker="s", ls="none",
               label=f"saturated: max |u| > {study.u_limit:.3g} V"),
        Line2D([], [], color=_COLOURS["diverged"], marker="x", ls="none", mew=1.4,
               label="diverged (any seed)"),
        Line2D([], [], color=_COLOURS["scenario"], ls="--", label="scenario's value")]
    leg.legend(handles=handles, loc="center", fontsize="small", frameon=False)
    for ax in axes[n + 1:]:
        ax.axis("off")
    tol = ("refined to within " f"{100 * study.x_tol:g} %" if study.x_tol is not None
           else "not refined")
    fig.suptitle(f"Remark 5 by simulation ({mpl_literal(study.scenario)}): increasing k, γ and "
                 f"decreasing τ, σ should reduce the rms position error after {study.t0:g} s "
                 f"(curves: seed {study.seeds[0]}; stated values: mean of {k} seed"
                 f"{'s' if k > 1 else ''}; {tol}; "
                 "k, γ, σ in the paper's units)")
    return fig
